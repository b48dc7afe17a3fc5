//! The evaluation part of the next feedback prompt (the paper's COMPILE): per-term gaps between
//! training, the twin and reality, the terms that could not be measured and why, and every SA
//! check that failed with how often, how far and when. Plain text the LLM reads as is.
use anybipe_runfiles::evaluation::{Evaluation, Status};

/// Relative gap of `b` against `a`, as a signed percentage of |a| (None when a is ~0).
fn gap(a: f64, b: f64) -> Option<f64> {
    (a.abs() > 1e-9).then(|| 100.0 * (b - a) / a.abs())
}

/// The feedback section for one evaluated policy.
pub fn feedback(e: &Evaluation) -> String {
    let mut s = String::new();
    let worlds: Vec<_> = e.worlds().collect();
    if worlds.is_empty() {
        return "The policy was not evaluated outside training.\n".into();
    }
    s.push_str(&format!(
        "Homomorphic evaluation: the policy ran in {} outside training ({}). Each reward term was \
         re-measured there with your own code on what the robot can measure (value = episode sum / \
         planned duration, as in training).\n",
        if worlds.len() == 1 {
            "one world"
        } else {
            "several worlds"
        },
        worlds
            .iter()
            .map(|w| w.estimate.source.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    ));
    s.push_str("\nPer-term values (training -> ");
    s.push_str(
        &worlds
            .iter()
            .map(|w| w.estimate.source.as_str())
            .collect::<Vec<_>>()
            .join(" -> "),
    );
    s.push_str("):\n");
    let mut unmeasured: Vec<(String, String, Vec<String>)> = Vec::new();
    let mut names = e.terms.clone();
    names.extend(
        anybipe_rewards::monitor::NAMES
            .iter()
            .map(|n| n.to_string()),
    );
    for name in &names {
        let train = e.training.get(name).copied();
        let mut parts = vec![train.map_or("-".to_string(), |v| format!("{v:.4}"))];
        let mut worst_gap: Option<f64> = None;
        for w in &worlds {
            let m = w
                .estimate
                .terms
                .iter()
                .chain(&w.estimate.monitor)
                .find(|m| m.name == *name);
            match m.and_then(|m| m.value) {
                Some(v) => {
                    parts.push(format!("{v:.4}"));
                    if let Some(g) = train.and_then(|t| gap(t, v))
                        && worst_gap.is_none_or(|w: f64| g.abs() > w.abs())
                    {
                        worst_gap = Some(g);
                    }
                }
                None => match m {
                    Some(m) if m.missing.is_empty() && m.non_finite_steps > 0 => {
                        parts.push(format!("NaN/inf in {} steps", m.non_finite_steps));
                    }
                    Some(m) => {
                        parts.push("not measurable".into());
                        unmeasured.push((
                            name.clone(),
                            w.estimate.source.clone(),
                            m.missing.clone(),
                        ));
                    }
                    None => parts.push("-".into()),
                },
            }
        }
        let gap_text = worst_gap
            .filter(|g| g.abs() >= 25.0)
            .map_or(String::new(), |g| format!("   (largest gap {g:+.0} %)"));
        s.push_str(&format!("- {name}: {}{gap_text}\n", parts.join(" -> ")));
    }
    if !unmeasured.is_empty() {
        s.push_str("\nNot measurable outside training (they read fields a robot does not have):\n");
        let mut grouped: Vec<(String, Vec<String>, Vec<String>)> = Vec::new();
        for (name, world, missing) in unmeasured {
            match grouped
                .iter_mut()
                .find(|(n, _, m)| *n == name && *m == missing)
            {
                Some(g) => g.1.push(world),
                None => grouped.push((name, vec![world], missing)),
            }
        }
        for (name, worlds, missing) in grouped {
            s.push_str(&format!(
                "- {name} ({}): reads {}\n",
                worlds.join(", "),
                missing.join(", ")
            ));
        }
    }
    s.push_str("\nMapped figures (measured (target)):\n");
    for w in &worlds {
        let figs: Vec<String> = w
            .estimate
            .figures
            .iter()
            .map(|f| format!("{} {:.2} ({:.2}) {}", f.name, f.value, f.target, f.unit))
            .collect();
        s.push_str(&format!("- {}: {}\n", w.estimate.source, figs.join("; ")));
    }
    s.push_str("\nSafety check SA (base level: fall, self-collision, DoF and torque limits; warning level: feet forces, action rate, total torque, tilt):\n");
    for w in &worlds {
        let failed: Vec<String> = w
            .verdict
            .checks
            .iter()
            .filter(|c| c.status == Status::Failed)
            .map(|c| format!("{} ({} level): {}", c.name, c.level.name(), c.detail))
            .collect();
        let unmeasurable: Vec<&str> = w
            .verdict
            .checks
            .iter()
            .filter(|c| c.status == Status::NotMeasurable)
            .map(|c| c.name.as_str())
            .collect();
        s.push_str(&format!(
            "- {}: {}{}\n",
            w.estimate.source,
            w.verdict.light.name().to_uppercase(),
            if failed.is_empty() {
                " (all checks passed)".to_string()
            } else {
                String::new()
            }
        ));
        for f in failed {
            s.push_str(&format!("  - {f}\n"));
        }
        if !unmeasurable.is_empty() {
            s.push_str(&format!(
                "  - not measurable here: {}\n",
                unmeasurable.join(", ")
            ));
        }
    }
    s.push_str(
        "\nImprove the terms with large gaps or failed checks; a policy must pass the base level \
         before it may run on the robot.\n",
    );
    s
}
