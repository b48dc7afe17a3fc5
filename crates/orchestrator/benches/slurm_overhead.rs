//! The Slurm backend's per-job overhead on the one-node cluster of `scripts/setup-slurm.sh`,
//! against the local backend in the same run, alternating: a job that does nothing (`true`),
//! one at a time, from submission to the loop holding its result. For Slurm also its parts:
//! submission to start (Slurm's own SubmitTime -> StartTime, whole seconds) and the program's end
//! (its exit_status file) to the loop collecting it (the poll interval shows here).
//!
//! `cargo bench -p anybipe-orchestrator --bench slurm_overhead [-- JOBS POLL_S]` (default 10, 0.5).
use anybipe_orchestrator::config::SlurmConfig;
use anybipe_orchestrator::{Job, LocalProcesses, Scheduler, SlurmScheduler};
use std::path::Path;
use std::time::{Duration, Instant, SystemTime};

fn job(log_dir: &Path) -> Job {
    Job {
        name: "nothing".into(),
        program: "/bin/true".into(),
        args: vec![],
        threads: 1,
        time_limit: Some(Duration::from_secs(60)),
        log_dir: log_dir.to_path_buf(),
        env: vec![],
        pass_env: vec![],
        inherit_env: false,
        gpu: false,
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let n = args.first().copied().unwrap_or(10.0) as usize;
    let poll_s = args.get(1).copied().unwrap_or(0.5);
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let up = std::process::Command::new(root.join("scripts/setup-slurm.sh"))
        .output()
        .expect("scripts/setup-slurm.sh runs");
    assert!(
        up.status.success(),
        "Slurm could not be started: {}",
        String::from_utf8_lossy(&up.stderr)
    );
    let run = std::env::temp_dir().join(format!("anybipe-slurm-bench-{}", std::process::id()));
    std::fs::create_dir_all(&run).unwrap();
    let cfg = SlurmConfig {
        poll_s,
        mem_per_cpu_mb: 256,
        ..SlurmConfig::default()
    };
    let (mut slurm, probe) = SlurmScheduler::new(&cfg, &run, Path::new("/bin/true"), 1).unwrap();
    let mut local = LocalProcesses::new(1, vec![]);
    let (mut s_total, mut s_start, mut s_collect, mut l_total) = (vec![], vec![], vec![], vec![]);
    for i in 0..n {
        let logs = run.join(format!("local{i}"));
        let t0 = Instant::now();
        local.submit(job(&logs));
        local.next_done().unwrap();
        l_total.push(t0.elapsed().as_secs_f64());

        let logs = run.join(format!("slurm{i}"));
        let t0 = Instant::now();
        slurm.submit(job(&logs));
        let d = slurm.next_done().unwrap();
        let now = SystemTime::now();
        assert!(d.outcome.is_success(), "{:?}", d.outcome);
        s_total.push(t0.elapsed().as_secs_f64());
        s_start.push(d.queued.as_secs_f64());
        let ended = std::fs::metadata(logs.join("exit_status"))
            .unwrap()
            .modified()
            .unwrap();
        s_collect.push(now.duration_since(ended).unwrap_or_default().as_secs_f64());
    }
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_default();
    println!(
        "per-job overhead, {n} jobs of `true` one at a time, alternating backends; poll {poll_s} s; CPU {cpu}"
    );
    println!(
        "probe at start: {:.1} s in the queue, {:.2} s submission to answer",
        probe.queued.as_secs_f64(),
        probe.total.as_secs_f64()
    );
    let (lm, sm) = (median(l_total), median(s_total.clone()));
    println!("local: submission to result, median {:.3} s", lm);
    println!(
        "slurm: submission to result, median {:.3} s (max {:.3} s), {:.0}x the local backend's",
        sm,
        s_total.iter().cloned().fold(0.0, f64::max),
        sm / lm.max(1e-9)
    );
    println!(
        "slurm: submission to start (Slurm's whole seconds), median {:.1} s",
        median(s_start)
    );
    println!(
        "slurm: end (exit_status written) to collected, median {:.3} s",
        median(s_collect)
    );
}
