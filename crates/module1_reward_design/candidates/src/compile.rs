//! From a validated candidate to a cdylib: a generated wrapper crate (C-ABI entry points,
//! `catch_unwind` around every term) compiled by `rustc` against the state catalog alone, in a
//! scratch folder per candidate, with time and memory limits on the compiler.
use crate::diagnostics::{self, CANDIDATE_FILE, Summary};
use crate::error::CandidateError;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Version of the C ABI between the wrapper and the loader; bump on any change of the entry points.
pub const ABI_VERSION: u32 = 2;
/// The compiled library's file name inside a candidate folder.
pub const LIBRARY_FILE: &str = "libreward.so";
/// Wall-clock limit of one rustc run (const evaluation can loop).
const RUSTC_TIMEOUT: Duration = Duration::from_secs(120);
/// Address-space limit of one rustc run.
const RUSTC_MEMORY: u64 = 4 << 30;

/// The state crate's sources, embedded so that a candidate compiles against exactly the `State` this
/// binary was built with (a test checks the list against the crate's folder).
pub const STATE_SOURCES: &[(&str, &str)] = &[
    ("lib.rs", include_str!("../../../core/state/src/lib.rs")),
    (
        "layout.rs",
        include_str!("../../../core/state/src/layout.rs"),
    ),
    (
        "reward.rs",
        include_str!("../../../core/state/src/reward.rs"),
    ),
    ("state.rs", include_str!("../../../core/state/src/state.rs")),
    ("table.rs", include_str!("../../../core/state/src/table.rs")),
];

/// The rustc that compiles candidates: the same compiler release that built this binary, since
/// `&State` (with its `Vec`s) crosses the library boundary.
#[derive(Debug, Clone)]
pub struct Toolchain {
    /// The compiler binary itself (not a rustup proxy).
    pub rustc: PathBuf,
    /// `rustc -vV`'s commit hash.
    pub commit: String,
    /// `rustc --print sysroot`: the standard library and the compiler's own libraries.
    pub sysroot: PathBuf,
}

impl Toolchain {
    /// Finds rustc (`$ANYBIPE_RUSTC`, else `rustc` on PATH) and checks it is the one that built anybipe.
    pub fn find() -> Result<Self, CandidateError> {
        let proxy = std::env::var_os("ANYBIPE_RUSTC").unwrap_or_else(|| "rustc".into());
        let run = |args: &[&str]| -> Result<String, CandidateError> {
            let out = Command::new(&proxy).args(args).output().map_err(|e| {
                CandidateError::Toolchain(format!(
                    "cannot run `{}` ({e}); reward candidates are compiled with the Rust toolchain that built anybipe: install it with rustup, or set ANYBIPE_RUSTC",
                    PathBuf::from(&proxy).display()
                ))
            })?;
            Ok(String::from_utf8_lossy(&out.stdout).into_owned())
        };
        let version = run(&["-vV"])?;
        let commit = version
            .lines()
            .find_map(|l| l.strip_prefix("commit-hash: "))
            .unwrap_or("")
            .to_string();
        let built_with = env!("ANYBIPE_RUSTC_COMMIT");
        if !built_with.is_empty() && commit != built_with {
            return Err(CandidateError::Toolchain(format!(
                "`{}` is commit {commit:?}, but anybipe was built by rustc commit {built_with:?}; candidates must be compiled by the same compiler (set ANYBIPE_RUSTC to it)",
                PathBuf::from(&proxy).display()
            )));
        }
        let sysroot = PathBuf::from(run(&["--print", "sysroot"])?.trim());
        let real = sysroot.join("bin/rustc");
        let rustc = if real.is_file() {
            real
        } else {
            PathBuf::from(proxy)
        };
        Ok(Self {
            rustc,
            commit,
            sysroot,
        })
    }
}

/// The compiled state catalog (an rlib) that candidates link against, cached in a folder.
#[derive(Debug, Clone)]
pub struct StateLib {
    /// Folder holding `libanybipe_state.rlib`.
    pub dir: PathBuf,
    /// The rlib itself.
    pub rlib: PathBuf,
}

impl StateLib {
    /// Compiles the embedded state crate into `dir` unless a build for this compiler and layout is there.
    pub fn prepare(tc: &Toolchain, dir: &Path) -> Result<Self, CandidateError> {
        let io = |e: std::io::Error| CandidateError::io(dir, e);
        // Absolute: rustc runs in each candidate's folder and finds the library by this path.
        let dir = &std::path::absolute(dir).map_err(io)?;
        let stamp = format!(
            "{} {:016x}\n",
            tc.commit,
            anybipe_state::layout_fingerprint()
        );
        let rlib = dir.join("libanybipe_state.rlib");
        let stamp_path = dir.join("stamp");
        if rlib.is_file() && std::fs::read_to_string(&stamp_path).is_ok_and(|s| s == stamp) {
            return Ok(Self {
                dir: dir.to_path_buf(),
                rlib,
            });
        }
        // Built in a folder of this process and moved into place, so that a build killed half
        // way (or one running beside it) never leaves a partial library where this one looks.
        let work = dir.join(format!("build-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&work);
        let src = work.join("src");
        std::fs::create_dir_all(&src).map_err(io)?;
        for (name, text) in STATE_SOURCES {
            std::fs::write(src.join(name), text).map_err(io)?;
        }
        let built = work.join("libanybipe_state.rlib");
        let mut cmd = Command::new(&tc.rustc);
        cmd.args([
            "--edition",
            "2024",
            "--crate-type",
            "rlib",
            "--crate-name",
            "anybipe_state",
        ])
        .args(["-C", "opt-level=2", "--cap-lints", "allow", "-o"])
        .arg(&built)
        .arg(src.join("lib.rs"));
        crate::limits::on_spawn(&mut cmd, RUSTC_TIMEOUT.as_secs(), RUSTC_MEMORY);
        let out = cmd.output().map_err(io)?;
        if out.status.success() {
            std::fs::rename(&built, &rlib).map_err(io)?;
        }
        let _ = std::fs::remove_dir_all(&work);
        if !out.status.success() {
            return Err(CandidateError::Toolchain(format!(
                "compiling the state catalog in {} failed: {}",
                dir.display(),
                String::from_utf8_lossy(&out.stderr)
            )));
        }
        std::fs::write(&stamp_path, stamp).map_err(io)?;
        Ok(Self {
            dir: dir.to_path_buf(),
            rlib,
        })
    }
}

/// The result of compiling one candidate.
#[derive(Debug, Clone)]
pub struct CompileOutcome {
    /// The library, when rustc succeeded.
    pub library: Option<PathBuf>,
    /// What rustc said.
    pub summary: Summary,
    /// Wall time of the rustc run (s).
    pub seconds: f64,
}

/// The wrapper crate's root: entry points around the candidate's terms.
pub fn wrapper_source(terms: &[String]) -> String {
    let names = terms.join("\n");
    let fns: Vec<String> = terms.iter().map(|t| format!("candidate::{t}")).collect();
    format!(
        r#"//! Generated by anybipe: C-ABI entry points around the reward candidate in {CANDIDATE_FILE}.
use anybipe_state::State;
use std::cell::RefCell;
use std::panic::{{AssertUnwindSafe, catch_unwind}};
use std::sync::atomic::{{AtomicI64, Ordering}};

#[allow(dead_code, unused_imports)]
#[path = "{CANDIDATE_FILE}"]
mod candidate;

const NAMES: &[u8] = b"{names}";
const TERMS: [fn(&State) -> f32; {n}] = [{fns}];

thread_local! {{
    static PANIC: RefCell<String> = const {{ RefCell::new(String::new()) }};
}}

/// The term being evaluated (-1: none), so that a worker killed for its CPU time can say which.
static CURRENT: AtomicI64 = AtomicI64::new(-1);

/// Index of the term being evaluated now, or -1 (a plain atomic load: safe in a signal handler).
#[unsafe(no_mangle)]
pub extern "C" fn anybipe_reward_current_term() -> i64 {{
    CURRENT.load(Ordering::Relaxed)
}}

#[unsafe(no_mangle)]
pub extern "C" fn anybipe_reward_abi() -> u32 {{
    {ABI_VERSION}
}}

#[unsafe(no_mangle)]
pub extern "C" fn anybipe_reward_layout() -> u64 {{
    anybipe_state::layout_fingerprint()
}}

/// Newline-separated term names; `len` receives their length in bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn anybipe_reward_names(len: *mut usize) -> *const u8 {{
    unsafe {{ *len = NAMES.len() }};
    NAMES.as_ptr()
}}

/// Keeps panic messages for the loader instead of printing them.
#[unsafe(no_mangle)]
pub extern "C" fn anybipe_reward_init() {{
    std::panic::set_hook(Box::new(|info| {{
        let msg = info.to_string();
        PANIC.with(|p| *p.borrow_mut() = msg);
    }}));
}}

/// Evaluates every term into `out`; returns -1, or the index of the first term that panicked
/// (a panicked term's output is NaN).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn anybipe_reward_evaluate(state: *const State, out: *mut f32, n: usize) -> i64 {{
    let state = unsafe {{ &*state }};
    let out = unsafe {{ std::slice::from_raw_parts_mut(out, n) }};
    let mut failed = -1;
    for (i, (o, term)) in out.iter_mut().zip(TERMS.iter()).enumerate() {{
        CURRENT.store(i as i64, Ordering::Relaxed);
        match catch_unwind(AssertUnwindSafe(|| term(state))) {{
            Ok(v) => *o = v,
            Err(_) => {{
                *o = f32::NAN;
                if failed < 0 {{
                    failed = i as i64;
                }}
            }}
        }}
    }}
    CURRENT.store(-1, Ordering::Relaxed);
    failed
}}

/// Copies the last panic message of this thread into `buf`; returns its full length.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn anybipe_reward_last_panic(buf: *mut u8, cap: usize) -> usize {{
    PANIC.with(|p| {{
        let p = p.borrow();
        let n = p.len().min(cap);
        unsafe {{ std::ptr::copy_nonoverlapping(p.as_ptr(), buf, n) }};
        p.len()
    }})
}}
"#,
        n = terms.len(),
        fns = fns.join(", "),
    )
}

/// System folders the compiler and the linker it starts read: programs, libraries, the loader's
/// configuration. No home folder, no `/etc` beyond the loader's files, no `/proc`.
const SYSTEM_READ: &[&str] = &[
    "/usr",
    "/lib",
    "/lib64",
    "/bin",
    "/etc/ld.so.cache",
    "/etc/ld.so.conf",
    "/etc/ld.so.conf.d",
    "/etc/alternatives",
];

/// What rustc may touch when it compiles a candidate in `dir`.
pub fn compiler_rules(tc: &Toolchain, state: &StateLib, dir: &Path) -> crate::sandbox::FileRules {
    let mut read: Vec<PathBuf> = SYSTEM_READ.iter().map(PathBuf::from).collect();
    read.extend(crate::sandbox::DEVICES.iter().map(PathBuf::from));
    read.push(tc.sysroot.clone());
    read.push(tc.rustc.clone());
    read.push(state.dir.clone());
    crate::sandbox::FileRules {
        read,
        write: vec![dir.to_path_buf(), PathBuf::from("/dev/null")],
    }
}

/// Writes the candidate and its wrapper into `dir` and compiles them to `dir/libreward.so`.
pub fn compile(
    tc: &Toolchain,
    state: &StateLib,
    dir: &Path,
    source: &str,
    terms: &[String],
) -> Result<CompileOutcome, CandidateError> {
    let io = |e: std::io::Error| CandidateError::io(dir, e);
    // Absolute: rustc runs inside `dir`, where a relative path would name `dir/dir`.
    let dir = &std::path::absolute(dir).map_err(io)?;
    std::fs::create_dir_all(dir).map_err(io)?;
    std::fs::write(dir.join(CANDIDATE_FILE), source).map_err(io)?;
    std::fs::write(dir.join("lib.rs"), wrapper_source(terms)).map_err(io)?;
    let library = dir.join(LIBRARY_FILE);
    let _ = std::fs::remove_file(&library);
    let start = Instant::now();
    let mut cmd = Command::new(&tc.rustc);
    // rustc reads the files `include_str!`/`#[path]` name: it runs with a cleared environment
    // (PATH finds the linker) and may read only the toolchain, the system's programs and
    // libraries, the state library and the candidate's folder (also its TMPDIR).
    cmd.current_dir(dir)
        .env_clear()
        .env("PATH", std::env::var_os("PATH").unwrap_or_default())
        .env("TMPDIR", dir)
        .args([
            "--edition",
            "2021",
            "--crate-type",
            "cdylib",
            "--crate-name",
            "reward",
        ])
        .args([
            "-C",
            "opt-level=2",
            "-C",
            "overflow-checks=on",
            "-C",
            "panic=unwind",
        ])
        .args(["-C", "debuginfo=0", "--error-format=json"])
        .arg("--extern")
        .arg(format!("anybipe_state={}", state.rlib.display()))
        .arg("-L")
        .arg(format!("dependency={}", state.dir.display()))
        .args(["-o", LIBRARY_FILE, "lib.rs"])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    crate::limits::on_spawn(&mut cmd, RUSTC_TIMEOUT.as_secs(), RUSTC_MEMORY);
    crate::sandbox::confine_child(&mut cmd, &compiler_rules(tc, state, dir))?;
    let output = crate::limits::run_with_timeout(cmd, RUSTC_TIMEOUT).map_err(io)?;
    let seconds = start.elapsed().as_secs_f64();
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    std::fs::write(dir.join("rustc.json"), &stderr).map_err(io)?;
    let mut summary = diagnostics::summarise(&stderr);
    if output.timed_out {
        summary.errors += 1;
        summary.text.push_str(&format!(
            "error: rustc did not finish within {} s (a constant that takes forever to evaluate?)\n",
            RUSTC_TIMEOUT.as_secs()
        ));
    } else if !output.status_ok && summary.errors == 0 {
        summary.errors += 1;
        summary.text.push_str(&format!(
            "error: rustc failed without a diagnostic ({}): {}\n",
            output.status,
            stderr.lines().rev().take(5).collect::<Vec<_>>().join(" / ")
        ));
    }
    let ok = output.status_ok && !output.timed_out && library.is_file();
    Ok(CompileOutcome {
        library: ok.then_some(library),
        summary,
        seconds,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_state_source_file_is_embedded() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../core/state/src");
        let mut files: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        files.sort();
        let mut embedded: Vec<String> = STATE_SOURCES.iter().map(|(n, _)| n.to_string()).collect();
        embedded.sort();
        assert_eq!(
            files, embedded,
            "add new files of anybipe-state to STATE_SOURCES"
        );
    }

    #[test]
    fn wrapper_lists_terms_in_order() {
        let w = wrapper_source(&["a".into(), "b_c".into()]);
        assert!(w.contains("const NAMES: &[u8] = b\"a\nb_c\";"));
        assert!(w.contains("[fn(&State) -> f32; 2] = [candidate::a, candidate::b_c]"));
    }
}
