//! The worker's self-restriction, entered before any untrusted library is loaded: resource limits
//! (CPU time, address space, file size, no core files), landlock (nothing readable but the
//! policy's inputs, the files this process has already mapped and a few devices; nothing writable
//! but the worker's own folder) and seccomp (no sockets, no new processes, no signals to others,
//! no namespaces, no io_uring). The only way to a [`Sandboxed`] token is [`enter`], and loading a
//! candidate needs one. [`confine_child`] puts the same file rules on a child process (the
//! compiler, which `include_str!` would otherwise let read any file). Entering also empties the
//! process's environment ([`crate::environment`]).
use crate::error::CandidateError;
use std::path::PathBuf;
use std::process::Command;

/// Devices any process may need: reading `/dev/null`, random bytes.
pub const DEVICES: &[&str] = &["/dev/null", "/dev/urandom", "/dev/zero"];

/// What the sandbox allows.
#[derive(Debug, Clone)]
pub struct Policy {
    /// Folders that stay writable (the worker's output folder); they are readable too.
    pub writable: Vec<PathBuf>,
    /// Files and folders that stay readable: the inputs the process still has to open (task,
    /// robot, model, policy). Everything else is unreadable, except the files the process has
    /// already mapped (its own binary and shared libraries) and [`DEVICES`].
    pub readable: Vec<PathBuf>,
    /// CPU-time limit of the whole process (s); SIGXCPU ends it.
    pub cpu_seconds: u64,
    /// Address-space limit (bytes).
    pub address_space: u64,
    /// Largest file the process may write (bytes).
    pub max_file_size: u64,
    /// Refuse unless the process has a single thread. Landlock restricts the calling thread and
    /// the threads it starts later, not threads already running: enter the sandbox before any pool
    /// exists. (Test harnesses run tests on a second thread and turn this off.)
    pub require_single_thread: bool,
}

/// Proof that the calling process has restricted itself; what was enforced.
#[derive(Debug)]
pub struct Sandboxed {
    /// Landlock's verdict: `fully enforced` or `partially enforced` (older kernels).
    pub landlock: String,
    /// Everything left readable, in the order the rules were added: the policy's writable and
    /// readable paths, the mapped files, the devices.
    pub readable: Vec<PathBuf>,
}

impl Sandboxed {
    /// One line for the operator: what the process can still read and write.
    pub fn describe(&self, writable: &[PathBuf]) -> String {
        let besides = self
            .readable
            .iter()
            .filter(|p| !writable.contains(p))
            .count();
        format!(
            "landlock {}; writable: {}; readable besides: {} paths (inputs, mapped libraries, {})",
            self.landlock,
            writable
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", "),
            besides,
            DEVICES.join(", ")
        )
    }
}

/// The files this process has mapped (its binary, its shared libraries): already in memory, so
/// reading them again discloses nothing, and the dynamic loader may reopen them.
pub fn mapped_files() -> Vec<PathBuf> {
    let Ok(maps) = std::fs::read_to_string("/proc/self/maps") else {
        return Vec::new();
    };
    let mut files: Vec<PathBuf> = Vec::new();
    for line in maps.lines() {
        // address perms offset dev inode path
        let Some(path) = line.split_whitespace().nth(5) else {
            continue;
        };
        if path.starts_with('/') && !line.ends_with("(deleted)") {
            let p = PathBuf::from(path);
            if !files.contains(&p) {
                files.push(p);
            }
        }
    }
    files
}

/// Rules of a process that runs code it does not trust: what it may read and write.
#[derive(Debug, Clone, Default)]
pub struct FileRules {
    /// Readable (files or folders, with everything beneath).
    pub read: Vec<PathBuf>,
    /// Readable and writable.
    pub write: Vec<PathBuf>,
}

/// Puts `rules` on a child before it runs: landlock, entered between fork and exec, so the
/// program (and everything it starts) can open nothing else. The rule set is built here, in the
/// parent; the child only makes two system calls. Fails closed where landlock is missing.
pub fn confine_child(cmd: &mut Command, rules: &FileRules) -> Result<(), CandidateError> {
    imp::confine_child(cmd, rules)
}

/// Restricts the calling process for good. On systems other than Linux this is an error that says
/// there is no sandbox; on Linux without landlock it is an error too (fail closed).
pub fn enter(policy: &Policy) -> Result<Sandboxed, CandidateError> {
    imp::enter(policy)
}

#[cfg(not(target_os = "linux"))]
mod imp {
    use super::*;
    const NONE: &str = "there is no sandbox on this system (landlock and seccomp are Linux only): reward candidates can only be run on Linux";
    pub fn enter(_policy: &Policy) -> Result<Sandboxed, CandidateError> {
        Err(CandidateError::Sandbox(NONE.into()))
    }
    pub fn confine_child(_cmd: &mut Command, _rules: &FileRules) -> Result<(), CandidateError> {
        Err(CandidateError::Sandbox(NONE.into()))
    }
}

#[cfg(target_os = "linux")]
mod imp {
    use super::*;
    use crate::limits::set_limit;
    use landlock::{
        ABI, Access, AccessFs, Ruleset, RulesetAttr, RulesetCreatedAttr, RulesetStatus,
        path_beneath_rules,
    };
    use seccompiler::{
        SeccompAction, SeccompCmpArgLen, SeccompCmpOp, SeccompCondition, SeccompFilter,
        SeccompRule, TargetArch,
    };
    use std::collections::BTreeMap;

    fn err(what: &str, e: impl std::fmt::Display) -> CandidateError {
        CandidateError::Sandbox(format!("{what}: {e}"))
    }

    fn thread_count() -> Option<usize> {
        let status = std::fs::read_to_string("/proc/self/status").ok()?;
        status
            .lines()
            .find_map(|l| l.strip_prefix("Threads:"))
            .and_then(|n| n.trim().parse().ok())
    }

    pub fn enter(policy: &Policy) -> Result<Sandboxed, CandidateError> {
        if policy.require_single_thread
            && let Some(n) = thread_count().filter(|&n| n != 1)
        {
            return Err(CandidateError::Sandbox(format!(
                "the process already runs {n} threads; enter the sandbox before starting any (landlock would not cover them)"
            )));
        }
        let rl = |e| err("setrlimit", e);
        set_limit(libc::RLIMIT_CORE, 0, 0).map_err(rl)?;
        set_limit(
            libc::RLIMIT_CPU,
            policy.cpu_seconds,
            policy.cpu_seconds.saturating_add(1),
        )
        .map_err(rl)?;
        set_limit(libc::RLIMIT_AS, policy.address_space, policy.address_space).map_err(rl)?;
        set_limit(
            libc::RLIMIT_FSIZE,
            policy.max_file_size,
            policy.max_file_size,
        )
        .map_err(rl)?;
        // SAFETY: prctl with constant arguments.
        if unsafe { libc::prctl(libc::PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) } != 0 {
            return Err(err("no_new_privs", std::io::Error::last_os_error()));
        }
        // SAFETY: with `require_single_thread` there is no other thread; without it (test
        // harnesses) the caller runs no other thread that touches the environment.
        unsafe { crate::environment::clear_all() };
        let mut read = policy.readable.clone();
        read.extend(mapped_files());
        read.extend(DEVICES.iter().map(PathBuf::from));
        let rules = FileRules {
            read,
            write: policy.writable.clone(),
        };
        let status = ruleset(&rules)?
            .restrict_self()
            .map_err(|e| err("landlock", e))?;
        let landlock = verdict(status.ruleset)?;
        restrict_syscalls()?;
        let mut readable = rules.write;
        readable.extend(rules.read);
        Ok(Sandboxed { landlock, readable })
    }

    /// A landlock rule set that handles every file access: `read` may be read (and executed),
    /// `write` read and written, nothing else touched. Paths that do not exist are left out.
    fn ruleset(rules: &FileRules) -> Result<landlock::RulesetCreated, CandidateError> {
        let abi = ABI::V3;
        Ruleset::default()
            .handle_access(AccessFs::from_all(abi))
            .and_then(|r| r.create())
            .and_then(|r| r.add_rules(path_beneath_rules(&rules.read, AccessFs::from_read(abi))))
            .and_then(|r| r.add_rules(path_beneath_rules(&rules.write, AccessFs::from_all(abi))))
            .map_err(|e| err("landlock", e))
    }

    pub fn confine_child(cmd: &mut Command, rules: &FileRules) -> Result<(), CandidateError> {
        use std::os::fd::AsRawFd;
        use std::os::unix::process::CommandExt;
        let fd: Option<std::os::fd::OwnedFd> = ruleset(rules)?.into();
        let fd = fd.ok_or_else(|| {
            CandidateError::Sandbox(
                "landlock is not available on this kernel (needs Linux 5.13+ with landlock enabled); refusing to compile untrusted code".into(),
            )
        })?;
        // SAFETY: the closure runs between fork and exec and makes only two system calls (prctl
        // and landlock_restrict_self) on a descriptor the closure owns; no allocation, no lock.
        unsafe {
            cmd.pre_exec(move || {
                if libc::prctl(libc::PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                if libc::syscall(libc::SYS_landlock_restrict_self, fd.as_raw_fd(), 0) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        Ok(())
    }

    fn verdict(status: RulesetStatus) -> Result<String, CandidateError> {
        match status {
            RulesetStatus::FullyEnforced => Ok("fully enforced".into()),
            RulesetStatus::PartiallyEnforced => Ok("partially enforced".into()),
            RulesetStatus::NotEnforced => Err(CandidateError::Sandbox(
                "landlock is not enforced by this kernel (needs Linux 5.13+ with landlock enabled); refusing to load untrusted code".into(),
            )),
        }
    }

    fn cond(arg: u8, op: SeccompCmpOp, value: u64) -> Result<SeccompCondition, CandidateError> {
        SeccompCondition::new(arg, SeccompCmpArgLen::Qword, op, value)
            .map_err(|e| err("seccomp", e))
    }

    fn install(rules: BTreeMap<i64, Vec<SeccompRule>>, errno: i32) -> Result<(), CandidateError> {
        let arch = TargetArch::try_from(std::env::consts::ARCH).map_err(|e| err("seccomp", e))?;
        let filter = SeccompFilter::new(
            rules,
            SeccompAction::Allow,
            SeccompAction::Errno(errno as u32),
            arch,
        )
        .map_err(|e| err("seccomp", e))?;
        let program: seccompiler::BpfProgram = filter.try_into().map_err(|e| err("seccomp", e))?;
        seccompiler::apply_filter_all_threads(&program).map_err(|e| err("seccomp", e))
    }

    fn restrict_syscalls() -> Result<(), CandidateError> {
        // clone3 answers "not implemented", so that libc falls back to clone, whose flags we can see.
        install(BTreeMap::from([(libc::SYS_clone3, vec![])]), libc::ENOSYS)?;
        let pid = std::process::id() as u64;
        let mut rules: BTreeMap<i64, Vec<SeccompRule>> = BTreeMap::new();
        for nr in [
            libc::SYS_socket,
            libc::SYS_socketpair,
            libc::SYS_connect,
            libc::SYS_bind,
            libc::SYS_listen,
            libc::SYS_accept,
            libc::SYS_accept4,
            libc::SYS_execve,
            libc::SYS_execveat,
            libc::SYS_fork,
            libc::SYS_vfork,
            libc::SYS_ptrace,
            libc::SYS_process_vm_readv,
            libc::SYS_process_vm_writev,
            libc::SYS_unshare,
            libc::SYS_setns,
            libc::SYS_mount,
            libc::SYS_umount2,
            libc::SYS_chroot,
            libc::SYS_pivot_root,
            libc::SYS_io_uring_setup,
            libc::SYS_bpf,
            libc::SYS_perf_event_open,
            libc::SYS_userfaultfd,
            libc::SYS_keyctl,
            libc::SYS_add_key,
            libc::SYS_request_key,
            libc::SYS_personality,
        ] {
            rules.insert(nr, vec![]);
        }
        // clone without CLONE_THREAD makes a process; threads stay allowed.
        let thread = libc::CLONE_THREAD as u64;
        rules.insert(
            libc::SYS_clone,
            vec![
                SeccompRule::new(vec![cond(0, SeccompCmpOp::MaskedEq(thread), 0)?])
                    .map_err(|e| err("seccomp", e))?,
            ],
        );
        // Signals only to ourselves (abort() sends SIGABRT to its own thread).
        for nr in [libc::SYS_kill, libc::SYS_tgkill] {
            rules.insert(
                nr,
                vec![
                    SeccompRule::new(vec![cond(0, SeccompCmpOp::Ne, pid)?])
                        .map_err(|e| err("seccomp", e))?,
                ],
            );
        }
        install(rules, libc::EPERM)
    }
}
