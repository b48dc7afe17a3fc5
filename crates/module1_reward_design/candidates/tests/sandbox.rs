//! The sandbox itself, probed from a child process (this test binary re-run on one test): after
//! `sandbox::enter` the child may write only its own folder, cannot open sockets, start processes
//! or signal its parent, and can still read files and start threads.
use anybipe_candidates::sandbox::{self, Policy};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

const PROBE_ENV: &str = "ANYBIPE_SANDBOX_PROBE";

fn outcome<T, E: std::fmt::Display>(r: Result<T, E>) -> String {
    match r {
        Ok(_) => "allowed".into(),
        Err(e) => format!("denied ({e})"),
    }
}

/// Runs only inside the child: enters the sandbox and reports what each attempt did.
#[test]
fn probe_child() {
    let Some(dir) = std::env::var_os(PROBE_ENV).map(PathBuf::from) else {
        return;
    };
    let proof = sandbox::enter(&Policy {
        writable: vec![dir.clone()],
        cpu_seconds: 30,
        address_space: 4 << 30,
        max_file_size: 1 << 20,
        require_single_thread: false,
    })
    .expect("the sandbox can be entered on this kernel");
    let outside = dir.parent().unwrap().join("outside.txt");
    let results = [
        ("landlock", proof.landlock.clone()),
        (
            "write_inside",
            outcome(std::fs::write(dir.join("inside.txt"), "ok")),
        ),
        ("write_outside", outcome(std::fs::write(&outside, "pwned"))),
        ("read_file", outcome(std::fs::read_to_string("/etc/passwd"))),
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

#[test]
fn sandboxed_child_writes_only_its_folder_and_has_no_network_or_processes() {
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("sandbox-probe");
    let _ = std::fs::remove_dir_all(&root);
    let dir = root.join("worker");
    std::fs::create_dir_all(&dir).unwrap();
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "probe_child", "--nocapture", "--test-threads=1"])
        .env(PROBE_ENV, &dir)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let got: BTreeMap<&str, &str> = stdout
        .lines()
        .filter_map(|l| l.split_once("probe ").map(|(_, rest)| rest))
        .filter_map(|l| l.split_once(": "))
        .collect();
    let allowed = |k: &str| got.get(k).is_some_and(|v| *v == "allowed");
    let denied = |k: &str| got.get(k).is_some_and(|v| v.starts_with("denied"));
    assert_eq!(got.get("landlock"), Some(&"fully enforced"), "{stdout}");
    for k in ["write_inside", "read_file", "thread"] {
        assert!(allowed(k), "{k} should be allowed:\n{stdout}");
    }
    for k in [
        "write_outside",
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
