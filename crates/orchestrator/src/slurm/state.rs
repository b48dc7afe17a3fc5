//! What Slurm says about a job, parsed from its own commands' text: `squeue`'s one line per job
//! (the format [`SQUEUE_FORMAT`] asks for) while it is known, `scontrol show job -o` for its end
//! (exit code included), and the end state mapped to the loop's causes ([`Outcome`]).
use crate::scheduler::Outcome;
use std::time::Duration;

/// The `squeue --format` the backend reads: id, state, reason, time used, submit and start time.
pub const SQUEUE_FORMAT: &str = "%i|%T|%r|%M|%V|%S";

/// One job as `squeue` or `scontrol` describes it.
#[derive(Debug, Clone, PartialEq)]
pub struct JobInfo {
    pub id: u64,
    /// `JobState` (`PENDING`, `RUNNING`, `COMPLETED`, `FAILED`, `TIMEOUT`, ...).
    pub state: String,
    /// Why it waits or how it ended (`Resources`, `NonZeroExitCode`, `None`).
    pub reason: String,
    /// Time it has run.
    pub run_time: Duration,
    /// Seconds from submission to start, once it started.
    pub queued_s: Option<f64>,
    /// `ExitCode=<status>:<signal>` (scontrol only).
    pub exit: Option<(i32, i32)>,
}

impl JobInfo {
    /// Waiting to run (or to be requeued).
    pub fn is_pending(&self) -> bool {
        matches!(
            self.state.as_str(),
            "PENDING" | "REQUEUED" | "REQUEUE_HOLD" | "REQUEUE_FED" | "RESV_DEL_HOLD" | "SUSPENDED"
        )
    }

    /// Running, or ending (its processes are being cleaned up; the end state follows).
    pub fn is_active(&self) -> bool {
        self.is_pending()
            || matches!(
                self.state.as_str(),
                "RUNNING" | "CONFIGURING" | "COMPLETING" | "RESIZING" | "SIGNALING" | "STAGE_OUT"
            )
    }
}

/// `[D-]HH:MM:SS`, `MM:SS` or `SS` (Slurm's elapsed times); `INVALID` and the like: none.
pub fn parse_elapsed(s: &str) -> Option<Duration> {
    let (days, rest) = match s.split_once('-') {
        Some((d, r)) => (d.parse::<u64>().ok()?, r),
        None => (0, s),
    };
    let parts: Vec<u64> = rest
        .split(':')
        .map(|p| p.parse::<u64>().ok())
        .collect::<Option<_>>()?;
    let secs = match parts[..] {
        [h, m, s] => h * 3600 + m * 60 + s,
        [m, s] => m * 60 + s,
        [s] => s,
        _ => return None,
    };
    Some(Duration::from_secs(days * 86_400 + secs))
}

/// Seconds of a `YYYY-MM-DDTHH:MM:SS` time (the controller's local time, as both submit and
/// start are, so their difference is exact); `Unknown`, `N/A`: none.
pub fn parse_time(s: &str) -> Option<i64> {
    let (date, time) = s.split_once('T')?;
    let d: Vec<i64> = date
        .split('-')
        .map(|p| p.parse().ok())
        .collect::<Option<_>>()?;
    let t: Vec<i64> = time
        .split(':')
        .map(|p| p.parse().ok())
        .collect::<Option<_>>()?;
    let ([y, mo, da], [h, mi, se]) = (d[..].try_into().ok()?, t[..].try_into().ok()?);
    if !(1..=12).contains(&mo) || !(1..=31).contains(&da) || h > 23 || mi > 59 || se > 60 {
        return None;
    }
    // Days from the civil date (Howard Hinnant's algorithm), 1970-01-01 = 0.
    let y = if mo <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (mo + 9) % 12;
    let doy = (153 * mp + 2) / 5 + da - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    Some(days * 86_400 + h * 3600 + mi * 60 + se)
}

fn queued(submit: &str, start: &str) -> Option<f64> {
    let (a, b) = (parse_time(submit)?, parse_time(start)?);
    (b >= a).then(|| (b - a) as f64)
}

/// One line of `squeue --noheader --format=SQUEUE_FORMAT`.
pub fn parse_squeue_line(line: &str) -> Option<JobInfo> {
    let f: Vec<&str> = line.trim().split('|').collect();
    let [id, state, reason, used, submit, start] = f[..] else {
        return None;
    };
    let running = !matches!(state, "PENDING");
    Some(JobInfo {
        // An array or het job's `123_4` / `123+0` is not ours; its base id is.
        id: id.split(['_', '+']).next()?.parse().ok()?,
        state: state.to_string(),
        reason: reason.to_string(),
        run_time: parse_elapsed(used).unwrap_or_default(),
        queued_s: running.then(|| queued(submit, start)).flatten(),
        exit: None,
    })
}

/// `scontrol show job -o <id>`: one line of `Key=Value` words (a value may hold spaces, as a
/// path can: a word that does not start a new key belongs to the value before it).
pub fn parse_scontrol(line: &str) -> Option<JobInfo> {
    let mut fields: Vec<(&str, String)> = Vec::new();
    for word in line.split_whitespace() {
        let key = word.split_once('=').map(|(k, _)| k).filter(|k| {
            !k.is_empty()
                && k.chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == ':' || c == '/')
        });
        match (key, fields.last_mut()) {
            (Some(k), _) => fields.push((k, word[k.len() + 1..].to_string())),
            (None, Some((_, v))) => {
                v.push(' ');
                v.push_str(word);
            }
            (None, None) => {}
        }
    }
    let get = |k: &str| {
        fields
            .iter()
            .find(|(f, _)| *f == k)
            .map(|(_, v)| v.as_str())
    };
    let exit = get("ExitCode").and_then(|e| {
        let (a, b) = e.split_once(':')?;
        Some((a.parse().ok()?, b.parse().ok()?))
    });
    let state = get("JobState")?.to_string();
    Some(JobInfo {
        id: get("JobId")?.parse().ok()?,
        reason: get("Reason").unwrap_or("None").to_string(),
        run_time: get("RunTime").and_then(parse_elapsed).unwrap_or_default(),
        queued_s: (state != "PENDING")
            .then(|| queued(get("SubmitTime")?, get("StartTime")?))
            .flatten(),
        state,
        exit,
    })
}

/// What the job's batch script wrote when its program ended (`exit_status`): `code N` or
/// `signal N`.
pub fn parse_exit_file(text: &str) -> Option<Outcome> {
    let (kind, n) = text.trim().split_once(' ')?;
    let n: i32 = n.trim().parse().ok()?;
    match kind {
        "code" if n == 0 => Some(Outcome::Finished),
        "code" => Some(Outcome::Failed { code: n }),
        "signal" => Some(Outcome::Killed { signal: n }),
        _ => None,
    }
}

/// The loop's cause for a job that ended in Slurm `info` (the batch script's own record first,
/// where Slurm's state does not say more), with its time limit.
pub fn outcome(info: &JobInfo, own: Option<Outcome>, limit: Option<Duration>) -> Outcome {
    let lost = |what: &str| Outcome::Lost {
        how: format!(
            "{what} (Slurm job {} {}, reason {})",
            info.id, info.state, info.reason
        ),
    };
    match info.state.as_str() {
        "COMPLETED" => own.unwrap_or(Outcome::Finished),
        "FAILED" => own.unwrap_or(match info.exit {
            Some((0, s)) if s != 0 => Outcome::Killed { signal: s },
            Some((c, _)) if c != 0 => Outcome::Failed { code: c },
            _ => Outcome::Failed { code: -1 },
        }),
        "TIMEOUT" | "DEADLINE" => Outcome::TimedOut {
            limit: limit.unwrap_or(info.run_time),
        },
        "OUT_OF_MEMORY" => Outcome::OutOfMemory,
        "CANCELLED" => lost("cancelled outside the loop"),
        "NODE_FAIL" => lost("its node failed"),
        "PREEMPTED" => lost("preempted by another job"),
        "BOOT_FAIL" => lost("its node did not boot"),
        _ => lost("ended"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn squeue_and_scontrol_lines_parse() {
        let j = parse_squeue_line("42|RUNNING|None|1:05|2026-12-18T04:00:00|2026-12-18T04:00:02")
            .unwrap();
        assert_eq!(
            (j.id, j.state.as_str(), j.run_time, j.queued_s),
            (42, "RUNNING", Duration::from_secs(65), Some(2.0))
        );
        assert!(j.is_active() && !j.is_pending());
        let p = parse_squeue_line("43|PENDING|Resources|0:00|2026-12-18T04:00:00|N/A").unwrap();
        assert!(p.is_pending() && p.queued_s.is_none());
        assert!(parse_squeue_line("garbage").is_none());
        let line = "JobId=7 JobName=train_c 00 UserId=root(0) JobState=FAILED Reason=NonZeroExitCode Dependency=(null) ExitCode=3:0 RunTime=00:00:04 TimeLimit=00:15:00 SubmitTime=2026-12-18T03:59:59 StartTime=2026-12-18T04:00:01 StdOut=/runs/a b/stdout.log";
        let j = parse_scontrol(line).unwrap();
        assert_eq!(j.exit, Some((3, 0)));
        assert_eq!(j.queued_s, Some(2.0));
        assert_eq!(outcome(&j, None, None), Outcome::Failed { code: 3 });
        let killed = JobInfo {
            exit: Some((0, 9)),
            ..j.clone()
        };
        assert_eq!(outcome(&killed, None, None), Outcome::Killed { signal: 9 });
        for (state, want) in [
            ("OUT_OF_MEMORY", "out of memory"),
            ("NODE_FAIL", "its node failed"),
            ("PREEMPTED", "preempted"),
            ("CANCELLED", "cancelled outside the loop"),
        ] {
            let j = JobInfo {
                state: state.into(),
                ..j.clone()
            };
            let d = outcome(&j, None, None).describe();
            assert!(d.contains(want), "{state}: {d}");
        }
        let t = JobInfo {
            state: "TIMEOUT".into(),
            ..j.clone()
        };
        assert_eq!(
            outcome(&t, None, Some(Duration::from_secs(60))),
            Outcome::TimedOut {
                limit: Duration::from_secs(60)
            }
        );
        assert_eq!(parse_exit_file("code 0\n"), Some(Outcome::Finished));
        assert_eq!(
            parse_exit_file("signal 11"),
            Some(Outcome::Killed { signal: 11 })
        );
        assert_eq!(parse_exit_file("?"), None);
    }

    #[test]
    fn civil_times_count_seconds_from_the_epoch() {
        assert_eq!(parse_time("1970-01-01T00:00:00"), Some(0));
        assert_eq!(parse_time("2000-03-01T00:00:00"), Some(951_868_800));
        assert_eq!(parse_time("2026-12-18T04:05:06"), Some(1_797_566_706));
        assert_eq!(parse_time("Unknown"), None);
        assert_eq!(parse_time("2026-13-01T00:00:00"), None);
    }

    proptest! {
        #[test]
        fn elapsed_times_round_trip(d in 0u64..400, h in 0u64..24, m in 0u64..60, s in 0u64..60) {
            let text = if d > 0 { format!("{d}-{h:02}:{m:02}:{s:02}") } else { format!("{h:02}:{m:02}:{s:02}") };
            prop_assert_eq!(parse_elapsed(&text), Some(Duration::from_secs(d * 86_400 + h * 3600 + m * 60 + s)));
        }

        #[test]
        fn one_second_later_is_one_more(secs in 0i64..4_000_000_000) {
            // Format `secs` as a civil time by stepping days, then check parse_time inverts it.
            let days = secs.div_euclid(86_400);
            let rem = secs.rem_euclid(86_400);
            let z = days + 719_468;
            let era = z.div_euclid(146_097);
            let doe = z - era * 146_097;
            let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
            let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
            let mp = (5 * doy + 2) / 153;
            let d = doy - (153 * mp + 2) / 5 + 1;
            let m = if mp < 10 { mp + 3 } else { mp - 9 };
            let y = yoe + era * 400 + i64::from(m <= 2);
            let text = format!("{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}", rem / 3600, rem / 60 % 60, rem % 60);
            prop_assert_eq!(parse_time(&text), Some(secs));
        }

        #[test]
        fn scontrol_lines_never_panic_and_keep_their_id(id in 1u64..10_000_000, junk in "[ -~]{0,60}") {
            let line = format!("JobId={id} JobState=RUNNING {junk}");
            let j = parse_scontrol(&line);
            prop_assert!(j.is_some_and(|j| j.id == id));
            let _ = parse_squeue_line(&junk);
        }
    }
}
