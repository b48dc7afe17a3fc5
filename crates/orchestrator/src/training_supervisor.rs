//! The training supervisor: how long each candidate trains. Successive halving on E_train: every
//! runnable candidate trains to the first rung, the better share continues to the next, and so on
//! until the survivors reach the full length; a candidate that has diverged (non-finite values, a
//! collapsed action std, episodes stuck at their minimum length) stops at the rung where it is seen.
//! `Fixed` trains everyone to the full length (the paper's setting).
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// How training length is decided.
#[derive(Debug, Clone, PartialEq)]
pub enum Supervision {
    /// Everyone trains `iterations`.
    Fixed,
    /// Successive halving over `rungs` rungs, keeping `keep` (0..1] of the candidates at each;
    /// with `wave` > 1 (the jobs that run at once), the survivors are rounded up to fill their
    /// last wave: a candidate that would leave a slot idle continues at no cost in wall time.
    Halving {
        rungs: usize,
        keep: f64,
        wave: usize,
    },
}

/// Thresholds of the early stops.
#[derive(Debug, Clone, PartialEq)]
pub struct Divergence {
    /// An action std below this has collapsed.
    pub min_std: f64,
    /// A mean episode length (steps) at or below this is "stuck at the minimum".
    pub min_episode_steps: f64,
}

impl Default for Divergence {
    fn default() -> Self {
        Self {
            min_std: 0.02,
            min_episode_steps: 5.0,
        }
    }
}

/// What a candidate's training showed at the end of a rung.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    /// E_train per episode (the monitor's success), if the run produced one.
    pub e_train: Option<f64>,
    /// Mean action std of the policy.
    pub noise_std: f64,
    /// Mean episode length (steps).
    pub episode_steps: f64,
    /// Whether any logged value went non-finite.
    pub non_finite: bool,
}

/// The decision for one candidate after a rung.
#[derive(Debug, Clone, PartialEq)]
pub enum Decision {
    /// Train on to this iteration.
    Continue(usize),
    /// Done: it reached the full length.
    Complete,
    /// Stopped early, and why (goes into the report and the feedback).
    Stopped(Stop),
}

/// Why the supervisor stopped a training before its full length.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "by")]
pub enum Stop {
    /// It diverged (seen at the end of a rung).
    Diverged { why: Diverged },
    /// Successive halving kept better ones: its E_train and rank at the end of the rung.
    Halving {
        iteration: usize,
        e_train: f64,
        rank: usize,
    },
}

/// How a training diverged.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "sign")]
pub enum Diverged {
    /// A loss, the action noise or the reward went NaN or infinite.
    NonFinite,
    /// The action std fell below `[loop] divergence_min_std`.
    StdCollapsed { std: f64, min_std: f64 },
    /// Episodes at or below `[loop] divergence_min_episode_steps`: the robot falls at once.
    EpisodesStuck { steps: f64 },
}

impl std::fmt::Display for Diverged {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Diverged::NonFinite => write!(f, "diverged: non-finite values in training"),
            Diverged::StdCollapsed { std, min_std } => write!(
                f,
                "diverged: the action std collapsed to {std:.4} (< {min_std})"
            ),
            Diverged::EpisodesStuck { steps } => write!(
                f,
                "diverged: episodes stuck at {steps:.1} steps (the robot falls at once)"
            ),
        }
    }
}

impl std::fmt::Display for Stop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Stop::Diverged { why } => write!(f, "{why}"),
            Stop::Halving {
                iteration,
                e_train,
                rank,
            } => write!(
                f,
                "stopped at iteration {iteration} by successive halving (E_train {e_train:.3}, rank {rank} of the rung)"
            ),
        }
    }
}

/// Iteration counts of the rungs: geometric, ending at `total` (`Fixed`: just `total`).
pub fn rungs(s: &Supervision, total: usize) -> Vec<usize> {
    match s {
        Supervision::Fixed => vec![total],
        Supervision::Halving { rungs, .. } => {
            let r = (*rungs).max(1);
            let mut out: Vec<usize> = (0..r)
                .map(|k| ((total as f64) / 2f64.powi((r - 1 - k) as i32)).ceil() as usize)
                .map(|x| x.clamp(1, total))
                .collect();
            out.dedup();
            out
        }
    }
}

/// How many of `n` candidates (none diverged) continue past a rung that is not the last.
pub fn survivors(s: &Supervision, n: usize) -> usize {
    match s {
        Supervision::Fixed => n,
        Supervision::Halving { keep, wave, .. } => {
            let k = ((keep.clamp(0.0, 1.0) * n as f64).ceil() as usize).max(1);
            let w = (*wave).max(1);
            (k.div_ceil(w) * w).min(n)
        }
    }
}

/// Why a run counts as diverged, if it does.
pub fn diverged(p: &Progress, d: &Divergence) -> Option<Diverged> {
    if p.non_finite || !p.noise_std.is_finite() || p.e_train.is_some_and(|e| !e.is_finite()) {
        return Some(Diverged::NonFinite);
    }
    if p.noise_std < d.min_std {
        return Some(Diverged::StdCollapsed {
            std: p.noise_std,
            min_std: d.min_std,
        });
    }
    if p.episode_steps <= d.min_episode_steps {
        return Some(Diverged::EpisodesStuck {
            steps: p.episode_steps,
        });
    }
    None
}

/// Decisions after rung `rung` (an index into `rungs`) for the candidates that trained it.
/// Survivors of halving are the best `ceil(keep * n)` by E_train among the non-diverged; ties keep
/// the earlier name, so decisions are deterministic.
pub fn decide(
    s: &Supervision,
    d: &Divergence,
    rungs: &[usize],
    rung: usize,
    progress: &BTreeMap<String, Progress>,
) -> BTreeMap<String, Decision> {
    let mut out = BTreeMap::new();
    let mut alive: Vec<(&String, f64)> = Vec::new();
    for (name, p) in progress {
        match diverged(p, d) {
            Some(why) => {
                out.insert(name.clone(), Decision::Stopped(Stop::Diverged { why }));
            }
            None => alive.push((name, p.e_train.unwrap_or(f64::NEG_INFINITY))),
        }
    }
    let last = rung + 1 >= rungs.len();
    if last {
        for (name, _) in alive {
            out.insert(name.clone(), Decision::Complete);
        }
        return out;
    }
    let keep = survivors(s, alive.len());
    // Best first; equal scores keep name order (the sort is stable over the name-ordered map).
    alive.sort_by(|a, b| b.1.partial_cmp(&a.1).unwrap_or(std::cmp::Ordering::Equal));
    for (k, (name, score)) in alive.into_iter().enumerate() {
        let decision = if k < keep {
            Decision::Continue(rungs[rung + 1])
        } else {
            Decision::Stopped(Stop::Halving {
                iteration: rungs[rung],
                e_train: score,
                rank: k + 1,
            })
        };
        out.insert(name.clone(), decision);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(e: f64) -> Progress {
        Progress {
            e_train: Some(e),
            noise_std: 0.5,
            episode_steps: 300.0,
            non_finite: false,
        }
    }

    #[test]
    fn rungs_are_geometric_and_end_at_the_full_length() {
        let h = Supervision::Halving {
            rungs: 3,
            keep: 0.5,
            wave: 1,
        };
        assert_eq!(rungs(&h, 1000), [250, 500, 1000]);
        assert_eq!(rungs(&h, 3), [1, 2, 3]);
        assert_eq!(rungs(&h, 1), [1]);
        assert_eq!(rungs(&Supervision::Fixed, 1000), [1000]);
    }

    #[test]
    fn the_better_half_continues_and_the_diverged_stop() {
        let h = Supervision::Halving {
            rungs: 3,
            keep: 0.5,
            wave: 1,
        };
        let r = rungs(&h, 800);
        let mut prog: BTreeMap<String, Progress> =
            [("a", 0.1), ("b", 0.4), ("c", 0.3), ("d", 0.2), ("e", 0.4)]
                .iter()
                .map(|(n, e)| (n.to_string(), p(*e)))
                .collect();
        prog.get_mut("e").unwrap().noise_std = 0.001;
        let d = decide(&h, &Divergence::default(), &r, 0, &prog);
        assert!(matches!(&d["e"], Decision::Stopped(w) if w.to_string().contains("std collapsed")));
        // Of a, b, c, d: the best ceil(0.5 * 4) = 2 go on to iteration 400.
        assert_eq!(d["b"], Decision::Continue(400));
        assert_eq!(d["c"], Decision::Continue(400));
        assert!(
            matches!(&d["a"], Decision::Stopped(w) if w.to_string().contains("successive halving"))
        );
        assert!(matches!(&d["d"], Decision::Stopped(_)));
        // At the last rung everyone alive is complete.
        let last = decide(&h, &Divergence::default(), &r, 2, &prog);
        assert_eq!(last["a"], Decision::Complete);
        let mut stuck = p(0.0);
        stuck.episode_steps = 3.0;
        let nan = Progress {
            non_finite: true,
            ..p(0.5)
        };
        let prog = BTreeMap::from([("s".to_string(), stuck), ("n".to_string(), nan)]);
        let d = decide(
            &Supervision::Fixed,
            &Divergence::default(),
            &[100],
            0,
            &prog,
        );
        assert!(matches!(&d["s"], Decision::Stopped(w) if w.to_string().contains("stuck")));
        assert!(matches!(&d["n"], Decision::Stopped(w) if w.to_string().contains("non-finite")));
        assert_eq!(
            d["n"],
            Decision::Stopped(Stop::Diverged {
                why: Diverged::NonFinite
            })
        );
    }

    #[test]
    fn survivors_fill_the_last_wave_when_asked() {
        let h = |keep, wave| Supervision::Halving {
            rungs: 2,
            keep,
            wave,
        };
        assert_eq!(survivors(&h(0.5, 1), 4), 2);
        assert_eq!(survivors(&h(0.75, 1), 4), 3);
        // Two jobs at once: 3 survivors would take two waves anyway, so the fourth goes on too.
        assert_eq!(survivors(&h(0.75, 2), 4), 4);
        assert_eq!(survivors(&h(0.5, 2), 4), 2);
        assert_eq!(survivors(&h(0.25, 2), 5), 2);
        assert_eq!(survivors(&h(0.5, 4), 3), 3, "never more than there are");
        assert_eq!(survivors(&Supervision::Fixed, 7), 7);
    }

    #[test]
    fn fixed_training_keeps_everyone_to_the_end() {
        let prog = BTreeMap::from([("a".to_string(), p(0.1)), ("b".to_string(), p(0.9))]);
        let d = decide(
            &Supervision::Fixed,
            &Divergence::default(),
            &[1000],
            0,
            &prog,
        );
        assert!(d.values().all(|x| *x == Decision::Complete));
    }
}
