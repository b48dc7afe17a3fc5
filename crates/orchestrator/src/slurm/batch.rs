//! A stage job as a Slurm batch job: the script a node runs (the program, then its exit status
//! written to `exit_status` beside its logs, where the loop reads it even after Slurm forgot the
//! job) and the `sbatch` options (threads, memory, time limit, GPUs, the user's partition,
//! account, qos and extra options).
use crate::config::SlurmConfig;
use crate::scheduler::Job;
use std::path::Path;

/// The file the batch script writes when the program ends: `code N` or `signal N`.
pub const EXIT_FILE: &str = "exit_status";
/// The batch script beside the job's logs.
pub const SCRIPT_FILE: &str = "job.sbatch";

/// `s` quoted for a POSIX shell (single quotes; a single quote becomes `'\''`).
pub fn shell_quote(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./:=,+@%".contains(c))
    {
        return s.to_string();
    }
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// Slurm's `--time` for a limit: whole minutes, rounded up (Slurm's own granularity; the loop
/// enforces the exact limit itself).
pub fn time_option(limit: std::time::Duration) -> String {
    let minutes = limit.as_secs().div_ceil(60).max(1);
    format!("--time={minutes}")
}

/// The batch script of `job`.
pub fn script(job: &Job) -> String {
    let mut cmd = shell_quote(&job.program.display().to_string());
    for a in &job.args {
        cmd.push(' ');
        cmd.push_str(&shell_quote(a));
    }
    let exit = shell_quote(&job.log_dir.join(EXIT_FILE).display().to_string());
    format!(
        "#!/bin/bash\n\
         # anybipe stage job `{name}`, written by the loop; Slurm runs it on a node.\n\
         {cmd}\n\
         code=$?\n\
         # The exit status for the loop, written atomically (bash gives 128+N for signal N).\n\
         if [ \"$code\" -gt 128 ]; then status=\"signal $((code - 128))\"; else status=\"code $code\"; fi\n\
         printf '%s\\n' \"$status\" > {exit}.part && mv -f {exit}.part {exit}\n\
         exit \"$code\"\n",
        name = job.name.replace('\n', " "),
    )
}

/// The `sbatch` arguments of `job` (before the script's path), with `node_cpus` the most CPUs a
/// node of the partition has (a job that asks for more is given that many) and `export` the
/// variable names the job sees (their values come from sbatch's own environment, never from
/// the command line or the script: a design stage's LLM key is one of them).
pub fn sbatch_args(
    job: &Job,
    cfg: &SlurmConfig,
    cwd: &Path,
    node_cpus: Option<usize>,
    export: &[String],
) -> Vec<String> {
    let cpus = node_cpus.map_or(job.threads.max(1), |n| job.threads.clamp(1, n.max(1)));
    let mut a = vec![
        "--parsable".to_string(),
        format!("--job-name=anybipe:{}", job.name),
        "--nodes=1".into(),
        "--ntasks=1".into(),
        format!("--cpus-per-task={cpus}"),
        format!("--chdir={}", cwd.display()),
        format!("--output={}", job.log_dir.join("stdout.log").display()),
        format!("--error={}", job.log_dir.join("stderr.log").display()),
        if job.inherit_env {
            "--export=ALL".into()
        } else {
            format!("--export={}", export.join(","))
        },
    ];
    if cfg.mem_per_cpu_mb > 0 {
        a.push(format!("--mem-per-cpu={}", cfg.mem_per_cpu_mb));
    }
    if let Some(limit) = job.time_limit {
        a.push(time_option(limit));
    }
    if job.gpu && cfg.gpus > 0 {
        a.push(format!("--gres=gpu:{}", cfg.gpus));
    }
    for (flag, v) in [
        ("--partition", &cfg.partition),
        ("--account", &cfg.account),
        ("--qos", &cfg.qos),
    ] {
        if !v.is_empty() {
            a.push(format!("{flag}={v}"));
        }
    }
    a.extend(cfg.extra.iter().cloned());
    a
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::time::Duration;

    fn job() -> Job {
        Job {
            name: "train_c00".into(),
            program: "/opt/any bipe/anybipe".into(),
            args: vec!["train".into(), "--out=/runs/it's here".into()],
            threads: 4,
            time_limit: Some(Duration::from_secs(61)),
            log_dir: "/runs/r/logs/train_c00".into(),
            env: vec![],
            pass_env: vec![],
            inherit_env: false,
            gpu: true,
        }
    }

    #[test]
    fn options_carry_the_jobs_needs_and_the_users_settings() {
        let cfg = SlurmConfig {
            partition: "cpu".into(),
            qos: "short".into(),
            gpus: 1,
            extra: vec!["--constraint=avx2".into()],
            ..SlurmConfig::default()
        };
        let a = sbatch_args(
            &job(),
            &cfg,
            Path::new("/work"),
            Some(2),
            &["PATH".into(), "ANYBIPE_THREADS".into()],
        );
        for want in [
            "--cpus-per-task=2",
            "--time=2",
            "--gres=gpu:1",
            "--partition=cpu",
            "--qos=short",
            "--constraint=avx2",
            "--export=PATH,ANYBIPE_THREADS",
            "--mem-per-cpu=2048",
            "--output=/runs/r/logs/train_c00/stdout.log",
        ] {
            assert!(a.iter().any(|x| x == want), "{want} in {a:?}");
        }
        assert!(!a.iter().any(|x| x.starts_with("--account")));
        let s = script(&job());
        assert!(
            s.contains("'/opt/any bipe/anybipe' train '--out=/runs/it'\\''s here'"),
            "{s}"
        );
        assert!(s.contains("/runs/r/logs/train_c00/exit_status.part"), "{s}");
    }

    #[test]
    fn quoted_words_come_back_whole_from_a_real_shell() {
        for w in [
            "plain",
            "two words",
            "it's",
            "$HOME",
            "a\"b",
            "",
            "-x",
            "tab\there",
            "back\\slash",
        ] {
            let out = std::process::Command::new("sh")
                .arg("-c")
                .arg(format!("printf '%s' {}", shell_quote(w)))
                .output()
                .unwrap();
            assert_eq!(String::from_utf8_lossy(&out.stdout), w);
        }
    }

    proptest! {
        #[test]
        fn time_limits_round_up_to_whole_minutes(secs in 0u64..1_000_000) {
            let t = time_option(Duration::from_secs(secs));
            let m: u64 = t.trim_start_matches("--time=").parse().unwrap();
            prop_assert!(m * 60 >= secs && m >= 1 && (m == 1 || (m - 1) * 60 < secs));
        }

        #[test]
        fn quoting_never_leaves_an_unquoted_special(s in "[ -~]{0,30}") {
            let q = shell_quote(&s);
            let bare = !q.starts_with('\'');
            prop_assert!(!bare || q.chars().all(|c| c.is_ascii_alphanumeric() || "-_./:=,+@%".contains(c)));
        }
    }
}
