//! `anybipe deploy --robot unitree` over a real network path, as on a robot's Ethernet segment:
//! two network namespaces joined by a veth pair (192.168.123.0/24, the addresses only inside the
//! namespaces), DDS discovery by multicast (not loopback's unicast), the stand-in robot
//! (`scripts/unitree_standin.py`, Unitree's Python SDK on CycloneDDS) in one and the deploy in
//! the other. Then the link goes down mid-run: the watchdog takes the deploy to damping. Needs
//! root (`ip netns`), as the rest of the suite has; a test fails, never skips.
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::Duration;

#[path = "../../../dev/paths.rs"]
mod paths;
use paths::repo;

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Runs `ip <args>`; panics with its output when it fails.
fn ip(args: &[&str]) {
    let o = Command::new("ip").args(args).output().expect("ip runs");
    assert!(o.status.success(), "ip {}: {}", args.join(" "), text(&o));
}

/// Two namespaces and the veth pair between them, removed on drop.
struct Segment {
    robot_ns: String,
    host_ns: String,
    robot_if: String,
    host_if: String,
}

impl Segment {
    fn new(tag: &str) -> Self {
        let id = std::process::id() % 100_000;
        let s = Self {
            robot_ns: format!("abp-{tag}-robot-{id}"),
            host_ns: format!("abp-{tag}-host-{id}"),
            // Interface names are at most 15 bytes.
            robot_if: format!("abr{tag}{id}"),
            host_if: format!("abh{tag}{id}"),
        };
        ip(&["netns", "add", &s.robot_ns]);
        ip(&["netns", "add", &s.host_ns]);
        ip(&[
            "link",
            "add",
            &s.robot_if,
            "netns",
            &s.robot_ns,
            "type",
            "veth",
            "peer",
            "name",
            &s.host_if,
            "netns",
            &s.host_ns,
        ]);
        for (ns, dev, addr) in [
            (&s.robot_ns, &s.robot_if, "192.168.123.161/24"),
            (&s.host_ns, &s.host_if, "192.168.123.99/24"),
        ] {
            ip(&["-n", ns, "addr", "add", addr, "dev", dev]);
            ip(&["-n", ns, "link", "set", "lo", "up"]);
            ip(&["-n", ns, "link", "set", dev, "up"]);
            // DDS discovery goes to 239.255.0.1: multicast leaves by the segment's interface.
            ip(&["-n", ns, "route", "add", "224.0.0.0/4", "dev", dev]);
        }
        s
    }

    /// The stand-in robot in the robot's namespace, on its interface, domain 0 (a robot's).
    fn standin(&self, seconds: f64, dir: &Path) -> Child {
        let setup = Command::new(repo().join("scripts/setup-unitree-standin.sh"))
            .output()
            .unwrap();
        assert!(setup.status.success(), "{}", text(&setup));
        let log = std::fs::File::create(dir.join("standin.log")).unwrap();
        Command::new("ip")
            .args(["netns", "exec", &self.robot_ns])
            .arg(repo().join(".venv-unitree/bin/python"))
            .arg(repo().join("scripts/unitree_standin.py"))
            .arg("--robot")
            .arg(repo().join("robots/h1/robot.toml"))
            .args(["--domain", "0", "--interface", &self.robot_if])
            .args(["--duration", &seconds.to_string()])
            .arg("--status")
            .arg(dir.join("standin.json"))
            .stdout(log.try_clone().unwrap())
            .stderr(log)
            .spawn()
            .expect("the stand-in starts")
    }

    /// `anybipe deploy` of `policy` in the host's namespace, on its interface.
    fn deploy(&self, policy: &Path, seconds: &str, log: &Path) -> Child {
        Command::new("ip")
            .args(["netns", "exec", &self.host_ns])
            .arg(env!("CARGO_BIN_EXE_anybipe"))
            .arg("deploy")
            .arg(policy)
            .args(["--task", "tasks/h1_flat.toml", "--robot", "unitree"])
            .args(["--interface", &self.host_if, "--domain", "0"])
            .args(["--unapproved", "--no-confirm", "--duration", seconds])
            .arg("--log")
            .arg(log)
            .current_dir(repo())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("the deploy starts")
    }
}

impl Drop for Segment {
    fn drop(&mut self) {
        // Deleting a namespace removes its end of the pair, and with it the other.
        for ns in [&self.robot_ns, &self.host_ns] {
            let _ = Command::new("ip").args(["netns", "del", ns]).output();
        }
    }
}

/// An H1 policy that holds the default pose (zero actions), in the task's observation layout.
fn hold_policy(dir: &Path) -> PathBuf {
    let (task, robot) = anybipe_sim::TaskConfig::load(&repo().join("tasks/h1_flat.toml")).unwrap();
    let model =
        anybipe_sim::RobotModel::build(&task, &robot, &anybipe_sim::Terrain::new(&task.terrain))
            .unwrap();
    let layout = anybipe_sim::ObsLayout::new(&task, &model);
    let (n, m) = (layout.policy.len(), model.joints.len());
    let path = dir.join("hold.onnx");
    anybipe_policy::export_linear(&path, &layout.policy, n, &vec![0.0; n * m], &vec![0.0; m])
        .unwrap();
    path
}

fn out(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn status(dir: &Path, mut standin: Child) -> serde_json::Value {
    // SAFETY: a signal to our own child (ip netns exec execs the stand-in in place).
    unsafe { libc::kill(standin.id() as i32, libc::SIGTERM) };
    let st = standin.wait().unwrap();
    assert!(st.success(), "the stand-in failed: {st}");
    serde_json::from_str(&std::fs::read_to_string(dir.join("standin.json")).unwrap()).unwrap()
}

#[test]
fn deploy_finds_the_robot_by_multicast_across_a_veth_pair_and_damps_when_the_link_goes_down() {
    let dir = out("netns");
    let seg = Segment::new("n");
    let policy = hold_policy(&dir);
    // The full run: discovery across the pair, damping, the ramp, the policy, the planned end.
    let standin = seg.standin(40.0, &dir);
    let o = seg
        .deploy(&policy, "6", &dir.join("run.mcap"))
        .wait_with_output()
        .unwrap();
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("ramp -> policy") && t.contains("ended as planned (damping)"),
        "{t}"
    );
    // The link goes down while the policy drives: the watchdog stops the deploy in damping.
    let child = seg.deploy(&policy, "30", &dir.join("down.mcap"));
    std::thread::sleep(Duration::from_secs(10));
    ip(&["-n", &seg.robot_ns, "link", "set", &seg.robot_if, "down"]);
    let o = child.wait_with_output().unwrap();
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    let line = t
        .lines()
        .find(|l| l.contains("-> stopped: stale state"))
        .unwrap_or_else(|| panic!("no watchdog stop: {t}"));
    // "the newest state is N ms old (watchdog 100 ms)", N rounded to the ms: past the watchdog
    // by at most one control period (20 ms).
    let ms: f64 = line
        .split("state is ")
        .nth(1)
        .and_then(|r| r.split(" ms").next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("{line}"));
    assert!((100.0..=120.0).contains(&ms), "{line}");
    let seen = status(&dir, standin);
    assert_eq!(seen["rejected"], 0, "{seen}");
    assert!(seen["accepted"].as_u64().unwrap() > 100, "{seen}");
}
