//! The `anybipe` binary as a user runs it (real processes, real files): `anybipe run` on a one-node
//! Slurm cluster: batch jobs, and a resume that adopts a running one.
mod common;
use common::*;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Starts the one-node Slurm cluster and writes, in a fresh folder `name`, a point-foot task whose
/// one-iteration loop runs on it (`loop_keys` and `slurm_keys` added to `[loop]` and
/// `[loop.slurm]`); returns the folder and the task file.
fn slurm_task(name: &str, loop_keys: &str, slurm_keys: &str) -> (String, PathBuf) {
    let up = Command::new(repo().join("scripts/setup-slurm.sh"))
        .output()
        .unwrap();
    assert!(
        up.status.success(),
        "Slurm could not be started: {}",
        text(&up)
    );
    // The daemons it may have started must not keep its lock: the next caller (the other Slurm
    // test, a second CI run) would wait on it for ever. A parallel caller holds it for seconds.
    let lock = Command::new("flock")
        .args(["-w", "120", "/tmp/anybipe-setup-slurm.lock", "true"])
        .output()
        .unwrap();
    assert!(
        lock.status.success(),
        "setup-slurm.sh left its lock held (by a daemon it started?): {}",
        text(&lock)
    );
    let dir = tmp(name);
    std::fs::create_dir_all(&dir).unwrap();
    let task = Path::new(&dir).join("task.toml");
    let toml = pointfoot_task_with()
        + "\n[loop]\nscheduler = \"slurm\"\nreference_first = false\niterations = 1\nenvs = 8\n"
        + loop_keys
        + "\n[loop.slurm]\npoll_s = 0.5\nmem_per_cpu_mb = 1024\n"
        + slurm_keys
        + "\n[twin]\nschedule = [{ duration_s = 0.2, command = [0.0, 0.0, 0.0] }]\n";
    std::fs::write(&task, toml).unwrap();
    (dir, task)
}

#[test]
fn run_on_a_slurm_cluster_submits_every_stage_as_a_batch_job_and_leaves_none_behind() {
    let (dir, task) = slurm_task(
        "cli_run_slurm",
        "k = 2\nc_bs = 0.5\ntrain_iterations = 4\n",
        "max_jobs = 2\n",
    );
    let out = format!("{dir}/run");
    let o = anybipe(&["run", task.to_str().unwrap(), "--out", out.as_str()]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("scheduler: Slurm") && t.contains("the probe job waited"),
        "{t}"
    );
    let run = Path::new(&out);
    // Every stage job went through sbatch: its batch script and its exit status are beside its logs.
    for job in [
        "iter_0/logs/design",
        "iter_0/logs/train_offline00",
        "iter_0/logs/train_offline01",
    ] {
        let d = run.join(job);
        assert!(d.join("job.sbatch").is_file(), "{}", d.display());
        assert_eq!(
            std::fs::read_to_string(d.join("exit_status"))
                .unwrap()
                .trim(),
            "code 0",
            "{job}"
        );
    }
    let costs: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("costs.json")).unwrap()).unwrap();
    let stages: Vec<&str> = costs["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j["stage"].as_str().unwrap())
        .collect();
    assert!(
        stages.contains(&"design") && stages.contains(&"train") && stages.contains(&"eval"),
        "{stages:?}"
    );
    // Nothing is left in the queue for a resume to adopt, and the report was written.
    let left: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("slurm_jobs.json")).unwrap()).unwrap();
    assert_eq!(left["jobs"].as_array().unwrap().len(), 0, "{left}");
    assert!(run.join("report.html").is_file());
}

#[test]
fn resume_after_a_kill_9_on_slurm_adopts_the_running_training_instead_of_submitting_it_again() {
    // One candidate, trained long enough (tens of seconds) to be killed in the middle.
    let (dir, task) = slurm_task(
        "cli_run_slurm_resume",
        "k = 1\nc_bs = 1.0\ntrain_iterations = 300\nsupervisor = \"fixed\"\nrungs = 1\n",
        "",
    );
    let out = format!("{dir}/run");
    let mut loop_ = Command::new(env!("CARGO_BIN_EXE_anybipe"))
        .args(["run", task.to_str().unwrap(), "--out", &out])
        .current_dir(repo())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let run = Path::new(&out);
    let ledger = run.join("slurm_jobs.json");
    let t0 = std::time::Instant::now();
    // Wait until the training's job runs and has written progress.
    let id = loop {
        assert!(t0.elapsed().as_secs() < 300, "the training never ran");
        std::thread::sleep(std::time::Duration::from_millis(200));
        let Some(jobs) = std::fs::read(&ledger)
            .ok()
            .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
        else {
            continue;
        };
        let train = jobs["jobs"]
            .as_array()
            .unwrap()
            .iter()
            .find(|j| j["name"].as_str().unwrap().starts_with("train_"))
            .cloned();
        let progressed =
            std::fs::read_to_string(run.join("iter_0/logs/train_offline00/stdout.log"))
                .is_ok_and(|l| l.contains("iteration"));
        if let (Some(j), true) = (train, progressed) {
            break j["slurm_id"].as_u64().unwrap();
        }
    };
    // kill -9: the loop cannot cancel anything on its way out.
    loop_.kill().unwrap();
    loop_.wait().unwrap();
    let state = Command::new("scontrol")
        .args(["show", "job", "-o", &id.to_string()])
        .output()
        .unwrap();
    assert!(
        String::from_utf8_lossy(&state.stdout).contains("JobState=RUNNING"),
        "the killed loop's training runs on: {}",
        text(&state)
    );
    let o = anybipe(&["run", "--resume", &out]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains(&format!(
            "adopted 1 Slurm job(s) of the earlier loop instead of submitting them again: [{id}]"
        )),
        "{t}"
    );
    // The adopted training ran once, to its end, and the loop went on from it.
    assert_eq!(
        std::fs::read_to_string(run.join("iter_0/logs/train_offline00/exit_status"))
            .unwrap()
            .trim(),
        "code 0"
    );
    assert!(
        run.join("iter_0/train/offline00/policy.onnx").is_file() || run.join("best").is_dir(),
        "{t}"
    );
    let left: serde_json::Value = serde_json::from_slice(&std::fs::read(&ledger).unwrap()).unwrap();
    assert_eq!(left["jobs"].as_array().unwrap().len(), 0, "{left}");
}
