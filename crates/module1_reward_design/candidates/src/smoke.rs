//! The smoke check: a candidate's terms on a short random-action rollout, before any training.
//! Panics and non-finite values stop the candidate; constant and dominant terms are warnings.
use anybipe_rng::Rng;
use anybipe_runfiles::round::{Category, Warning};
use anybipe_sim::LocomotionEnv;
use anybipe_state::{RewardFn, State};
use serde::{Deserialize, Serialize};
use std::sync::{Arc, Mutex};

/// How long and how wide the rollout is.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct SmokeSettings {
    /// Policy steps.
    pub steps: usize,
    /// Envs stepped side by side.
    pub envs: usize,
    /// Seed of the actions and the env.
    pub seed: u64,
}

impl Default for SmokeSettings {
    fn default() -> Self {
        Self {
            steps: 300,
            envs: 8,
            seed: 1,
        }
    }
}

/// A term is "dominant" when its mean magnitude exceeds the median of the others' by this factor.
pub const DOMINANCE_RATIO: f64 = 1000.0;

use anybipe_runfiles::round::{SmokeReport, TermStats};

#[derive(Clone, Copy)]
struct Acc {
    n: usize,
    sum: f64,
    sum_abs: f64,
    min: f64,
    max: f64,
}

/// Wraps the candidate as the env's reward, so that it sees exactly the states training gives it
/// (evaluated inside the step, before the env's end-of-step bookkeeping), and records every value.
struct Recording {
    inner: Arc<dyn RewardFn>,
    names: Vec<String>,
    tally: Mutex<Tally>,
}

/// Per-term accumulators, evaluations so far, and the problem that stopped the rollout.
#[derive(Clone, Default)]
struct Tally {
    acc: Vec<Acc>,
    evaluations: usize,
    problem: Option<(Category, String)>,
}

impl RewardFn for Recording {
    fn term_names(&self) -> Vec<String> {
        self.names.clone()
    }

    fn evaluate(&self, state: &State, out: &mut [f32]) {
        self.inner.evaluate(state, out);
        let Ok(mut guard) = self.tally.lock() else {
            return;
        };
        let Tally {
            acc,
            evaluations,
            problem,
        } = &mut *guard;
        *evaluations += 1;
        if problem.is_some() {
            return;
        }
        let at = format!(
            "evaluation {evaluations}, episode step {}",
            state.episode_step
        );
        if let Some(f) = self.inner.failure() {
            *problem = Some((Category::Panic, format!("{f} ({at})")));
            return;
        }
        for (t, (&v, a)) in out.iter().zip(acc.iter_mut()).enumerate() {
            if !v.is_finite() {
                *problem = Some((
                    Category::NonFinite,
                    format!(
                        "term `{}` returned {v} ({at}); guard divisions, logarithms and square roots",
                        self.names[t]
                    ),
                ));
                return;
            }
            let v = f64::from(v);
            a.n += 1;
            a.sum += v;
            a.sum_abs += v.abs();
            a.min = a.min.min(v);
            a.max = a.max.max(v);
        }
    }
}

/// Runs `reward` as `env`'s reward on `settings.steps` steps of uniform random actions. The env's
/// reward is left unset afterwards.
pub fn smoke_check(
    reward: Arc<dyn RewardFn>,
    env: &mut LocomotionEnv,
    settings: SmokeSettings,
) -> SmokeReport {
    let names = reward.term_names();
    let empty = Acc {
        n: 0,
        sum: 0.0,
        sum_abs: 0.0,
        min: f64::INFINITY,
        max: f64::NEG_INFINITY,
    };
    let recording = Arc::new(Recording {
        inner: reward,
        names: names.clone(),
        tally: Mutex::new(Tally {
            acc: vec![empty; names.len()],
            evaluations: 0,
            problem: None,
        }),
    });
    env.set_reward(Some(recording.clone()));
    let mut rng = Rng::new(settings.seed, 7);
    let n_actions = env.num_envs() * env.num_actions();
    for _ in 0..settings.steps {
        let actions = rng.uniform_vec(n_actions, -1.0, 1.0);
        env.step(&actions);
        if recording.tally.lock().map_or(true, |t| t.problem.is_some()) {
            break;
        }
    }
    env.set_reward(None);
    let Tally {
        acc,
        evaluations,
        problem,
    } = recording
        .tally
        .lock()
        .map(|t| t.clone())
        .unwrap_or_default();
    let terms: Vec<TermStats> = names
        .iter()
        .zip(&acc)
        .map(|(name, a)| {
            let n = a.n.max(1) as f64;
            TermStats {
                name: name.clone(),
                mean: a.sum / n,
                min: if a.n > 0 { a.min } else { 0.0 },
                max: if a.n > 0 { a.max } else { 0.0 },
                mean_abs: a.sum_abs / n,
            }
        })
        .collect();
    let (category, problem) = match problem {
        Some((c, p)) => (c, Some(p)),
        None => (Category::Runnable, None),
    };
    let warnings = if category == Category::Runnable {
        warnings(&terms)
    } else {
        Vec::new()
    };
    SmokeReport {
        category,
        problem,
        terms,
        warnings,
        evaluations,
    }
}

fn warnings(terms: &[TermStats]) -> Vec<Warning> {
    let mut out = Vec::new();
    for t in terms {
        if t.max - t.min <= 1e-9 * t.mean_abs.max(1e-30) {
            out.push(Warning {
                term: t.name.clone(),
                kind: "constant".into(),
                message: format!(
                    "term `{}` was {} at every step: a constant only shifts the reward; keep it only as a deliberate alive bonus, otherwise rewrite or drop it",
                    t.name, t.mean as f32
                ),
            });
        }
    }
    for (i, t) in terms.iter().enumerate() {
        let mut others: Vec<f64> = terms
            .iter()
            .enumerate()
            .filter(|&(j, o)| j != i && o.mean_abs > 0.0)
            .map(|(_, o)| o.mean_abs)
            .collect();
        if others.is_empty() {
            continue;
        }
        others.sort_by(f64::total_cmp);
        let median = others[others.len() / 2];
        if t.mean_abs > DOMINANCE_RATIO * median {
            out.push(Warning {
                term: t.name.clone(),
                kind: "dominant".into(),
                message: format!(
                    "term `{}` averages {:.3e} in magnitude, {:.0}x the median of the other terms ({:.3e}): it drowns them; rescale it (a missing scale?)",
                    t.name,
                    t.mean_abs,
                    t.mean_abs / median,
                    median
                ),
            });
        }
    }
    out
}
