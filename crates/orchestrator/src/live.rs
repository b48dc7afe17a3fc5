//! What the loop tells the terminal while it runs: one line per event, and a live view of the
//! jobs running now (per candidate: stage, training progress, env-steps/s) with an estimate of the
//! time left in the iteration's training. The binary draws it (progress bars); the loop only
//! collects it.
use crate::costs::JobKind;
use anybipe_runfiles::Progress;

/// One running job.
#[derive(Debug, Clone, PartialEq)]
pub struct JobView {
    /// The candidate (or `reference`, or `design` for a design round).
    pub name: String,
    pub stage: JobKind,
    /// Seconds it has run.
    pub elapsed_s: f64,
    /// For trainings: the iteration it trains to, and its last `progress.json` (none before its
    /// first iteration ends).
    pub target: Option<usize>,
    pub progress: Option<Progress>,
}

/// The live view at one moment.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveView {
    /// Iteration of Algorithm 1 (`None`: the reference reward's training).
    pub iteration: Option<usize>,
    pub jobs: Vec<JobView>,
    /// Jobs waiting for room.
    pub queued: usize,
    /// Estimated seconds left in this iteration's training (see [`training_eta`]); `None`
    /// before any running training reported its pace.
    pub eta_s: Option<f64>,
}

/// Where the loop reports.
pub trait Observer {
    /// A stage started or ended.
    fn event(&mut self, line: &str);
    /// The jobs running now (called about twice a second while jobs run).
    fn live(&mut self, view: &LiveView);
}

/// An observer that prints events and ignores the live view (tests, logs).
pub struct Lines<F: FnMut(&str)>(pub F);

impl<F: FnMut(&str)> Observer for Lines<F> {
    fn event(&mut self, line: &str) {
        (self.0)(line)
    }
    fn live(&mut self, _: &LiveView) {}
}

/// Seconds left in an iteration's training: the training iterations still to run (in the running
/// and queued jobs of this rung, `queued_iterations`, and in the later rungs, `later_iterations`)
/// at the mean pace (s per training iteration) of the running jobs, spread over as many jobs as
/// run at once. `None` when no running training has reported its pace yet.
pub fn training_eta(
    jobs: &[JobView],
    queued_iterations: usize,
    later_iterations: usize,
) -> Option<f64> {
    let paces: Vec<(f64, usize)> = jobs
        .iter()
        .filter_map(|j| {
            let p = j.progress.as_ref()?;
            let target = j.target?;
            let left = target.saturating_sub(p.iteration);
            let pace = p.eta_s / (p.max_iterations.saturating_sub(p.iteration)).max(1) as f64;
            (pace.is_finite() && pace > 0.0).then_some((pace, left))
        })
        .collect();
    if paces.is_empty() {
        return None;
    }
    let pace = paces.iter().map(|p| p.0).sum::<f64>() / paces.len() as f64;
    let running = jobs
        .iter()
        .filter(|j| j.stage == JobKind::Train)
        .count()
        .max(1);
    // Running jobs without a reported pace yet still have their whole target to go.
    let unreported: usize = jobs
        .iter()
        .filter(|j| j.stage == JobKind::Train && j.progress.is_none())
        .filter_map(|j| j.target)
        .sum();
    let left: usize = paces.iter().map(|p| p.1).sum::<usize>()
        + unreported
        + queued_iterations
        + later_iterations;
    Some(pace * left as f64 / running as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn train(it: usize, target: usize, eta_s: f64) -> JobView {
        JobView {
            name: "c".into(),
            stage: JobKind::Train,
            elapsed_s: 1.0,
            target: Some(target),
            progress: Some(Progress {
                iteration: it,
                max_iterations: target,
                env_steps_per_s: 1.0,
                mean_reward: 0.0,
                mean_episode_length: 0.0,
                mean_success: 0.0,
                eta_s,
            }),
        }
    }

    #[test]
    fn eta_spreads_the_work_left_over_the_jobs_running_at_once() {
        // Two jobs at 0.5 s per iteration, 100 and 50 iterations left, 200 queued, 100 later.
        let jobs = [train(100, 200, 50.0), train(150, 200, 25.0)];
        let eta = training_eta(&jobs, 200, 100).unwrap();
        assert!((eta - 0.5 * 450.0 / 2.0).abs() < 1e-9, "{eta}");
        assert_eq!(training_eta(&[], 10, 0), None);
    }
}
