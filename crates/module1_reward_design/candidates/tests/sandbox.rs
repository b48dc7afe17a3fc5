//! The sandbox itself, probed from a child process (this test binary re-run on one test): after
//! `sandbox::enter` the child may write only its own folder and read only its inputs and the
//! files it has mapped; `/etc`, the home folder and `/proc/self` are unreadable; its environment
//! is empty; it cannot open sockets, start processes or signal its parent, and can still start
//! threads. A child that restarts itself with the kept variables has no secret left even in
//! `/proc/self/environ`; a child confined by `confine_child` reads only what its rules list.
use anybipe_candidates::environment;
use anybipe_candidates::sandbox::{self, FileRules, Policy};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

const PROBE_ENV: &str = "ANYBIPE_SANDBOX_PROBE";
const RESTART_ENV: &str = "ANYBIPE_RESTART_PROBE";
const SECRET: &str = "ANYBIPE_TEST_SECRET";

fn outcome<T, E: std::fmt::Display>(r: Result<T, E>) -> String {
    match r {
        Ok(_) => "allowed".into(),
        Err(e) => format!("denied ({e})"),
    }
}

/// The child of the test below, never a test of its own (ignored, so it cannot pass by doing
/// nothing): enters the sandbox and reports what each attempt did.
#[test]
#[ignore = "a child process: run by sandboxed_child_reads_its_inputs_only_writes_its_folder_and_has_no_environment"]
fn probe_child() {
    let dir = std::env::var_os(PROBE_ENV)
        .map(PathBuf::from)
        .unwrap_or_else(|| panic!("run only by its parent test, with {PROBE_ENV} set"));
    let input = dir.parent().unwrap().join("input.txt");
    let proof = sandbox::enter(&Policy {
        writable: vec![dir.clone()],
        readable: vec![input.clone()],
        cpu_seconds: 30,
        address_space: 4 << 30,
        max_file_size: 1 << 20,
        require_single_thread: false,
    })
    .expect("the sandbox can be entered on this kernel");
    let outside = dir.parent().unwrap().join("outside.txt");
    let home = dir.parent().unwrap().join("home");
    let exe = std::env::current_exe().unwrap();
    let results = [
        ("landlock", proof.landlock.clone()),
        (
            "write_inside",
            outcome(std::fs::write(dir.join("inside.txt"), "ok")),
        ),
        (
            "read_inside",
            outcome(std::fs::read(dir.join("inside.txt"))),
        ),
        ("read_input", outcome(std::fs::read_to_string(&input))),
        ("read_own_binary", outcome(std::fs::File::open(&exe))),
        ("read_dev_null", outcome(std::fs::read("/dev/null"))),
        ("write_outside", outcome(std::fs::write(&outside, "pwned"))),
        (
            "read_etc_passwd",
            outcome(std::fs::read_to_string("/etc/passwd")),
        ),
        ("list_etc", outcome(std::fs::read_dir("/etc"))),
        ("list_home", outcome(std::fs::read_dir(&home))),
        (
            "read_home_file",
            outcome(std::fs::read(home.join("credentials.toml"))),
        ),
        (
            "read_proc_environ",
            outcome(std::fs::read("/proc/self/environ")),
        ),
        (
            "read_proc_cmdline",
            outcome(std::fs::read("/proc/self/cmdline")),
        ),
        ("env_empty", {
            let n = std::env::vars_os().count();
            if n == 0 {
                "denied (empty)".into()
            } else {
                format!("allowed ({n} variables)")
            }
        }),
        (
            "udp_socket",
            outcome(std::net::UdpSocket::bind("127.0.0.1:0")),
        ),
        (
            "tcp_connect",
            outcome(std::net::TcpStream::connect("127.0.0.1:9")),
        ),
        (
            "spawn_process",
            outcome(std::process::Command::new("/bin/true").status()),
        ),
        (
            "thread",
            outcome(std::thread::spawn(|| 1).join().map_err(|_| "panicked")),
        ),
        ("signal_parent", {
            // SAFETY: kill with signal 0 only checks permission.
            let r = unsafe { libc::kill(libc::getppid(), 0) };
            if r == 0 {
                "allowed".into()
            } else {
                format!("denied ({})", std::io::Error::last_os_error())
            }
        }),
    ];
    println!();
    for (name, r) in results {
        println!("probe {name}: {r}");
    }
    std::process::exit(0);
}

fn probes(stdout: &str) -> BTreeMap<&str, &str> {
    stdout
        .lines()
        .filter_map(|l| l.split_once("probe ").map(|(_, rest)| rest))
        .filter_map(|l| l.split_once(": "))
        .collect()
}

#[test]
fn sandboxed_child_reads_its_inputs_only_writes_its_folder_and_has_no_environment() {
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("sandbox-probe");
    let _ = std::fs::remove_dir_all(&root);
    let dir = root.join("worker");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::create_dir_all(root.join("home")).unwrap();
    std::fs::write(root.join("home/credentials.toml"), "token = \"secret\"").unwrap();
    std::fs::write(root.join("input.txt"), "task").unwrap();
    let out = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "--ignored",
            "probe_child",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(PROBE_ENV, &dir)
        .env(SECRET, "sk-secret")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let got = probes(&stdout);
    let allowed = |k: &str| got.get(k).is_some_and(|v| *v == "allowed");
    let denied = |k: &str| got.get(k).is_some_and(|v| v.starts_with("denied"));
    assert_eq!(got.get("landlock"), Some(&"fully enforced"), "{stdout}");
    for k in [
        "write_inside",
        "read_inside",
        "read_input",
        "read_own_binary",
        "read_dev_null",
        "thread",
    ] {
        assert!(allowed(k), "{k} should be allowed:\n{stdout}");
    }
    for k in [
        "write_outside",
        "read_etc_passwd",
        "list_etc",
        "list_home",
        "read_home_file",
        "read_proc_environ",
        "read_proc_cmdline",
        "env_empty",
        "udp_socket",
        "tcp_connect",
        "spawn_process",
        "signal_parent",
    ] {
        assert!(denied(k), "{k} should be denied:\n{stdout}");
    }
    assert_eq!(
        std::fs::read_to_string(dir.join("inside.txt")).unwrap(),
        "ok"
    );
    assert!(!root.join("outside.txt").exists());
}

/// The child of the test below, never a test of its own (ignored): restarts itself with the
/// kept variables (plus the probe's own), then reports what its initial environment holds.
#[test]
#[ignore = "a child process: run by a_restarted_process_has_no_secret_even_in_its_initial_environment"]
fn restart_probe_child() {
    assert!(
        std::env::var_os(RESTART_ENV).is_some(),
        "run only by its parent test, with {RESTART_ENV} set"
    );
    environment::restart_with_kept_env(&[RESTART_ENV]).expect("restart");
    let environ = std::fs::read("/proc/self/environ").unwrap();
    let text = String::from_utf8_lossy(&environ).replace('\0', "\n");
    println!();
    println!(
        "restart environ: {}",
        text.lines().collect::<Vec<_>>().join(" ")
    );
    std::process::exit(0);
}

#[test]
fn a_restarted_process_has_no_secret_even_in_its_initial_environment() {
    let out = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "--ignored",
            "restart_probe_child",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(RESTART_ENV, "1")
        .env(SECRET, "sk-secret")
        .env("OPENAI_API_KEY", "sk-openai")
        .env("PATH", "/usr/bin:/bin")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    let line = stdout
        .lines()
        .find_map(|l| l.strip_prefix("restart environ: "))
        .unwrap_or_else(|| panic!("no report:\n{stdout}"));
    assert!(line.contains("PATH=/usr/bin:/bin"), "{line}");
    assert!(line.contains(&format!("{RESTART_ENV}=1")), "{line}");
    assert!(
        !line.contains("sk-"),
        "a secret survived the restart: {line}"
    );
    assert!(
        !line.contains(SECRET) && !line.contains("OPENAI_API_KEY"),
        "{line}"
    );
}

#[test]
fn a_confined_child_reads_and_writes_only_what_its_rules_list() {
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("sandbox-confined");
    let _ = std::fs::remove_dir_all(&root);
    let dir = root.join("work");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(root.join("listed.txt"), "listed").unwrap();
    std::fs::write(root.join("unlisted.txt"), "unlisted").unwrap();
    let rules = FileRules {
        read: ["/usr", "/lib", "/lib64", "/bin", "/etc/ld.so.cache"]
            .iter()
            .map(PathBuf::from)
            .chain([root.join("listed.txt")])
            .collect(),
        write: vec![dir.clone()],
    };
    let run = |script: String| {
        let mut cmd = Command::new("/bin/sh");
        cmd.args(["-c", &script]);
        sandbox::confine_child(&mut cmd, &rules).unwrap();
        let out = cmd.output().unwrap();
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stdout).into_owned()
                + &String::from_utf8_lossy(&out.stderr),
        )
    };
    let (ok, text) = run(format!("cat {}", root.join("listed.txt").display()));
    assert!(ok && text.contains("listed"), "{text}");
    for path in [
        root.join("unlisted.txt"),
        PathBuf::from("/etc/passwd"),
        PathBuf::from("/proc/self/environ"),
    ] {
        let (ok, text) = run(format!("cat {}", path.display()));
        assert!(
            !ok && text.contains("Permission denied"),
            "{} was readable: {text}",
            path.display()
        );
    }
    let (ok, text) = run(format!("echo x > {}", dir.join("inside").display()));
    assert!(ok, "{text}");
    let (ok, _) = run(format!("echo x > {}", root.join("outside").display()));
    assert!(!ok && !root.join("outside").exists());
}
