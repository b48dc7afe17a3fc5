//! The report's terminal summary: the same figures as the page, in plain text.
use super::data::ReportData;
use super::num;

/// The summary, ending with a newline.
pub fn render_text(d: &ReportData) -> String {
    let mut s = format!(
        "run {} ({}; supervisor {}; {:.0} s in recorded stages, {:.0} s training)\n",
        d.dir.display(),
        if d.finished {
            "finished"
        } else {
            "not finished"
        },
        d.supervisor,
        d.total_elapsed_s,
        d.training_elapsed_s
    );
    s.push_str(
        "iteration  SR before/after  E_train max (mean)   best          passed SA   lights\n",
    );
    for it in &d.iterations {
        let e = it
            .e_train_max_mean()
            .map_or("-".into(), |(m, a)| format!("{m:.4} ({a:.4})"));
        let lights: Vec<String> = it
            .candidates
            .iter()
            .filter_map(|c| {
                let r = &c.record;
                r.light_text().map(|l| format!("{}={l}", r.name))
            })
            .collect();
        s.push_str(&format!(
            "{:>9}  {:>6.0} % /{:>4.0} %  {:<19}  {:<12}  {:<10}  {}\n",
            it.index,
            100.0 * it.success_rate.0,
            100.0 * it.success_rate.1,
            e,
            it.best.as_deref().unwrap_or("-"),
            it.best_safe.as_deref().unwrap_or("none"),
            if lights.is_empty() {
                "-".into()
            } else {
                lights.join(" ")
            }
        ));
    }
    s.push_str(&format!(
        "human-engineered reward: E_train {} ({})\n",
        d.reference_e_train
            .map_or("-".into(), |e| format!("{e:.4}")),
        d.reference_summary()
    ));
    s.push_str(&format!(
        "training iterations: {} of {} at the fixed full length\n",
        d.training_iterations, d.fixed_iterations
    ));
    for c in d.comparisons.iter().skip(1) {
        s.push_str(&format!(
            "{}: supervisor {}, training {:.0} s, {} iterations, best E_train {} (this run: {:.0} s, best E_train {})\n",
            c.label,
            c.supervisor,
            c.training_elapsed_s,
            c.training_iterations,
            num(c.best_e_train, 4),
            d.training_elapsed_s,
            num(d.best_e_train(), 4)
        ));
    }
    match &d.shown {
        Some((i, name, true)) => s.push_str(&format!(
            "best policy: iteration {i} {name} (passed SA): best/policy.onnx\n"
        )),
        Some((i, name, false)) => s.push_str(&format!(
            "no candidate passed SA; best evaluated by score: iteration {i} {name}\n"
        )),
        None => s.push_str("no candidate was evaluated yet\n"),
    }
    if let Some(g) = &d.shown_gait {
        s.push_str(&format!("  it {}\n", g.describe()));
    }
    if let Some(k) = d.shown_video {
        let v = &d.videos[k];
        s.push_str(&format!(
            "  watch it: {} ({:.0} s; tracked {:.2} of {:.2} m/s)\n",
            d.dir.join(&v.src).display(),
            v.info.duration_s,
            v.info.tracked_vx,
            v.info.commanded_vx
        ));
    }
    s
}
