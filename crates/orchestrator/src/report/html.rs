//! The report as one HTML page (inline CSS and SVG, no scripts, no fetches) and the videos of
//! the run folder it sits in, referenced relatively: the folder is what a person copies.
use super::data::{CandidateRow, IterationRow, ReportData, VideoRow};
use super::num;
use super::svg::{escape, line_chart};
use crate::manifest::CandidateRecord;

const STYLE: &str = "body{font-family:sans-serif;margin:24px;max-width:1100px;color:#222}\
table{border-collapse:collapse;margin:8px 0 16px}th,td{border:1px solid #ccc;padding:3px 8px;font-size:13px}\
th{background:#f0f0f0}td.num{text-align:right;font-variant-numeric:tabular-nums}\
.light{display:inline-block;padding:1px 8px;border-radius:8px;color:#fff;font-size:12px}\
.green{background:#2e8b3e}.yellow{background:#c9a400}.red{background:#c0392b}.none{background:#999}\
pre{background:#f7f7f7;border:1px solid #ddd;padding:8px;overflow:auto;font-size:12px}\
.chart{display:block;margin:6px 0 14px}\
#gait.walks{color:#2e8b3e;font-weight:bold}#gait.stands{color:#c0392b;font-weight:bold}\
.videos{display:flex;flex-wrap:wrap;gap:16px}figure{margin:0}figcaption{font-size:12px;max-width:480px}\
.watch{display:flex;gap:16px;align-items:flex-start}";

/// A video with what it shows: commanded against tracked forward velocity over its span.
fn video_figure(v: &VideoRow, width: u32, id: &str) -> String {
    let i = &v.info;
    format!(
        "<figure{id}><video src=\"{}\" width=\"{width}\" controls muted loop autoplay playsinline preload=\"auto\"></video><figcaption><b>{}</b>: {}, {:.0} s shown: command {:.2} m/s, tracked {:.2} m/s ({:.0} %; base pose: {})</figcaption></figure>",
        escape(&v.src),
        escape(&v.label),
        escape(&i.source),
        i.duration_s,
        i.commanded_vx,
        i.tracked_vx,
        if i.commanded_vx.abs() > 1e-9 {
            100.0 * i.tracked_vx / i.commanded_vx
        } else {
            0.0
        },
        escape(&i.base_pose),
    )
}

/// The shown policy's video with its velocities in a table beside it.
fn watch(v: &VideoRow, gait: Option<&anybipe_runfiles::evaluation::Gait>) -> String {
    let i = &v.info;
    let mut rows = format!(
        "<tr><th></th><th>forward velocity</th></tr><tr><td>commanded (video's {:.0} s)</td><td class=\"num\">{:.2} m/s</td></tr><tr><td>tracked (video's {:.0} s)</td><td class=\"num\">{:.2} m/s</td></tr>",
        i.duration_s, i.commanded_vx, i.duration_s, i.tracked_vx
    );
    if let Some(g) = gait {
        rows.push_str(&format!(
            "<tr><td colspan=\"2\">whole twin run: it {}</td></tr>",
            escape(&g.describe())
        ));
    }
    format!(
        "<div class=\"watch\">{}<table id=\"best-velocity\">{rows}</table></div>",
        video_figure(v, i.width.min(640), " id=\"best-video\"")
    )
}

fn light_badge(c: &CandidateRecord) -> String {
    match (c.light, &c.evaluation_error) {
        (Some(l), _) => format!(r#"<span class="light {0}">{0}</span>"#, l.name()),
        (None, Some(why)) => format!(r#"<span class="light none">{}</span>"#, escape(why)),
        (None, None) => r#"<span class="light none">not evaluated</span>"#.into(),
    }
}

/// A Markdown table (as `Evaluation::table2` writes it) in HTML; other lines become paragraphs.
pub fn markdown_tables(md: &str) -> String {
    let mut out = String::new();
    let mut in_table = false;
    let mut header = true;
    for line in md.lines() {
        let t = line.trim();
        if t.starts_with('|') {
            let cells: Vec<&str> = t.trim_matches('|').split('|').map(str::trim).collect();
            if cells
                .iter()
                .all(|c| !c.is_empty() && c.chars().all(|ch| "-:".contains(ch)))
            {
                continue; // the alignment row
            }
            if !in_table {
                out.push_str("<table>");
                in_table = true;
                header = true;
            }
            let tag = if header { "th" } else { "td" };
            out.push_str("<tr>");
            for (k, c) in cells.iter().enumerate() {
                let class = if tag == "td" && k > 0 {
                    r#" class="num""#
                } else {
                    ""
                };
                out.push_str(&format!("<{tag}{class}>{}</{tag}>", escape(c)));
            }
            out.push_str("</tr>");
            header = false;
        } else {
            if in_table {
                out.push_str("</table>");
                in_table = false;
            }
            if !t.is_empty() {
                out.push_str(&format!("<p>{}</p>", escape(t)));
            }
        }
    }
    if in_table {
        out.push_str("</table>");
    }
    out
}

fn candidate_row(i: usize, row: &CandidateRow) -> String {
    let c = &row.record;
    format!(
        "<tr><td>{i}</td><td>{}</td><td>{}</td><td class=\"num\">{}</td><td>{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td><td>{}</td><td>{}</td></tr>",
        escape(&c.name),
        escape(&c.category),
        c.trained_to,
        escape(&c.training.to_string()),
        num(c.e_train, 4),
        num(c.score, 4),
        light_badge(c),
        escape(c.reality.as_deref().unwrap_or("-"))
    )
}

/// The whole page.
pub fn render_html(d: &ReportData) -> String {
    let mut h = format!(
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>anybipe run report: {t}</title><style>{STYLE}</style></head><body>",
        t = escape(&d.dir.display().to_string())
    );
    h.push_str(&format!(
        "<h1>anybipe run report</h1><p>Run folder <code>{}</code>: {} iteration(s), {}; supervisor <b>{}</b>; {:.0} s elapsed in recorded stages ({:.0} s training).</p>",
        escape(&d.dir.display().to_string()),
        d.iterations.len(),
        if d.finished { "finished" } else { "not finished (resume it with <code>anybipe run --resume</code>)" },
        escape(&d.supervisor),
        d.total_elapsed_s,
        d.training_elapsed_s
    ));
    let gait = match &d.shown_gait {
        Some(g) => format!(
            " <span id=\"gait\" class=\"{}\">It {}.</span>",
            if g.walks() { "walks" } else { "stands" },
            escape(&g.describe())
        ),
        None if d.shown.is_some() => {
            " <span id=\"gait\">Its forward tracking was not measured in the twin.</span>".into()
        }
        None => String::new(),
    };
    match &d.shown {
        Some((i, name, true)) => h.push_str(&format!(
            "<p id=\"best\">Best policy: iteration {i}, candidate <b>{}</b>, passed SA (<code>best/policy.onnx</code>, <code>best/reward.rs</code>).{gait}</p>",
            escape(name)
        )),
        Some((i, name, false)) => h.push_str(&format!(
            "<p id=\"best\">No candidate passed SA's base level: nothing is deployable. Shown below: the best evaluated by score, iteration {i}, candidate <b>{}</b>.{gait}</p>",
            escape(name)
        )),
        None => h.push_str("<p id=\"best\">No candidate was evaluated yet.</p>"),
    }
    if let Some(k) = d.shown_video {
        h.push_str(&watch(&d.videos[k], d.shown_gait.as_ref()));
    }

    // Table 5.
    h.push_str("<h2>E_train per iteration (the paper's Table 5)</h2><table id=\"table5\"><tr><th>iteration</th><th>candidates from</th><th>SR before / after repair</th><th>E_train max (mean)</th><th>best by score</th><th>best passing SA</th></tr>");
    for it in &d.iterations {
        let e = it
            .e_train_max_mean()
            .map_or("-".into(), |(m, a)| format!("{m:.4} ({a:.4})"));
        h.push_str(&format!(
            "<tr><td>{}</td><td>{}</td><td class=\"num\">{:.0} % / {:.0} %</td><td class=\"num\">{e}</td><td>{}</td><td>{}</td></tr>",
            it.index,
            escape(&it.source),
            100.0 * it.success_rate.0,
            100.0 * it.success_rate.1,
            escape(it.best.as_deref().unwrap_or("-")),
            escape(it.best_safe.as_deref().unwrap_or("none"))
        ));
    }
    h.push_str(&format!(
        "<tr><td colspan=\"3\">human-engineered reward (R_ref)</td><td class=\"num\">{}</td><td colspan=\"2\">{}</td></tr></table>",
        num(d.reference_e_train, 4),
        escape(&d.reference_summary())
    ));

    h.push_str(&steering_table(&d.iterations, &d.first_round_reads()));

    // SA lights per candidate.
    h.push_str("<h2>Candidates and SA lights</h2><table id=\"candidates\"><tr><th>iteration</th><th>candidate</th><th>category</th><th>trained to</th><th>training ended</th><th>E_train</th><th>score</th><th>SA</th><th>reality</th></tr>");
    for it in &d.iterations {
        for c in &it.candidates {
            h.push_str(&candidate_row(it.index, c));
        }
    }
    h.push_str("</table>");

    // One video per evaluated policy.
    h.push_str("<h2>Videos of the evaluated policies</h2><div id=\"videos\" class=\"videos\">");
    if d.videos.is_empty() {
        h.push_str("<p>No videos: none was rendered (<code>[loop] videos</code>, ffmpeg and an offscreen OpenGL: <code>scripts/setup-video.sh</code>; the render jobs' logs say why).</p>");
    }
    for v in &d.videos {
        h.push_str(&video_figure(v, 320, ""));
    }
    h.push_str("</div>");

    // Table 2.
    h.push_str("<h2>Table 2 of the policy shown</h2><div id=\"table2\">");
    match &d.table2 {
        Some(md) => h.push_str(&markdown_tables(md)),
        None => h.push_str("<p>No evaluation of it was found.</p>"),
    }
    h.push_str("</div>");

    // Curves.
    h.push_str("<h2>Training curves</h2><div id=\"curves\">");
    for it in &d.iterations {
        let mut series: Vec<(String, Vec<(i64, f32)>)> = it
            .candidates
            .iter()
            .filter(|c| !c.curve.is_empty())
            .map(|c| (c.record.name.clone(), c.curve.clone()))
            .collect();
        if !d.reference_curve.is_empty() {
            series.push(("R_ref".into(), d.reference_curve.clone()));
        }
        match line_chart(
            &format!("iteration {}: E_train per episode", it.index),
            "training iteration",
            "E_train",
            &series,
        ) {
            Some(svg) => h.push_str(&svg),
            None => h.push_str(&format!("<p>iteration {}: no training logs.</p>", it.index)),
        }
    }
    h.push_str("</div>");

    // Supervisor.
    h.push_str(&format!(
        "<h2>Training supervisor</h2><p>Training iterations run: {} of the {} that the fixed full length would have run for these candidates ({:.0} % fewer).</p>",
        d.training_iterations,
        d.fixed_iterations,
        if d.fixed_iterations > 0 {
            100.0 * (1.0 - d.training_iterations as f64 / d.fixed_iterations as f64)
        } else {
            0.0
        }
    ));
    h.push_str("<table id=\"supervisor\"><tr><th>run</th><th>supervisor</th><th>training elapsed (s)</th><th>training iterations</th><th>best E_train</th></tr>");
    for c in &d.comparisons {
        h.push_str(&format!(
            "<tr><td>{}</td><td>{}</td><td class=\"num\">{:.0}</td><td class=\"num\">{}</td><td class=\"num\">{}</td></tr>",
            escape(&c.label),
            escape(&c.supervisor),
            c.training_elapsed_s,
            c.training_iterations,
            num(c.best_e_train, 4)
        ));
    }
    h.push_str("</table>");

    // Costs.
    h.push_str("<h2>Time and token cost per stage</h2><table id=\"costs\"><tr><th>scope</th><th>stage</th><th>jobs</th><th>elapsed (s)</th><th>sum of job times (s)</th></tr>");
    for r in &d.stages {
        h.push_str(&format!(
            "<tr><td>{}</td><td>{}</td><td class=\"num\">{}</td><td class=\"num\">{:.1}</td><td class=\"num\">{:.1}</td></tr>",
            escape(&r.scope),
            escape(r.stage.name()),
            r.jobs,
            r.elapsed_s,
            r.job_s
        ));
    }
    h.push_str("</table><table id=\"tokens\"><tr><th>iteration</th><th>prompt tokens</th><th>completion tokens</th><th>replayed answers</th><th>USD</th></tr>");
    for it in &d.iterations {
        match it.tokens {
            Some((p, c, r, usd)) => h.push_str(&format!(
                "<tr><td>{}</td><td class=\"num\">{p}</td><td class=\"num\">{c}</td><td class=\"num\">{r}</td><td class=\"num\">{usd:.4}</td></tr>",
                it.index
            )),
            None => h.push_str(&format!(
                "<tr><td>{}</td><td colspan=\"4\">no LLM asked ({})</td></tr>",
                it.index,
                escape(&it.source)
            )),
        }
    }
    h.push_str("</table>");

    h.push_str("<h2>Reward code of the policy shown</h2>");
    match &d.code {
        Some(code) => h.push_str(&format!(
            "<pre id=\"code\"><code>{}</code></pre>",
            escape(code)
        )),
        None => h.push_str("<p>No reward source was found.</p>"),
    }
    h.push_str(&format!(
        "<h2>Configuration</h2><pre id=\"config\">{}</pre></body></html>\n",
        escape(&d.config)
    ));
    h
}

/// Per iteration: what the evaluation its design read asked for (SA's failed checks, the twin's
/// tracking) and what the round changed in answer: reward terms and the trainings' smoothness.
fn steering_table(iterations: &[IterationRow], first_reads: &str) -> String {
    let mut h = String::from(
        "<h2>What SA asked and how the loop answered</h2><table id=\"steering\"><tr><th>iteration</th><th>evaluation it read</th><th>failed SA checks</th><th>forward tracking</th><th>what the round changed</th></tr>",
    );
    for it in iterations {
        let read = if it.index == 0 {
            first_reads.to_string()
        } else {
            format!("iteration {}'s best", it.index - 1)
        };
        let (checks, tracking, mut answers) = match &it.steering {
            Some(s) => (
                if s.failed_checks.is_empty() {
                    "none".to_string()
                } else {
                    s.failed_checks.join(", ")
                },
                s.forward_tracking
                    .map_or("-".into(), |r| format!("{:.0} %", 100.0 * r)),
                s.answers.clone(),
            ),
            None => ("no evaluation".into(), "-".into(), Vec::new()),
        };
        if let Some(a) = &it.smoothness {
            answers.push(format!(
                "trainings with CAPS smoothness {}: {}",
                a.coef, a.reason
            ));
        }
        let changed = if answers.is_empty() {
            "nothing in answer".to_string()
        } else {
            let items: String = answers
                .iter()
                .map(|a| format!("<li>{}</li>", escape(a)))
                .collect();
            format!("<ul>{items}</ul>")
        };
        h.push_str(&format!(
            "<tr><td>{}</td><td>{}</td><td>{}</td><td class=\"num\">{}</td><td>{}</td></tr>",
            it.index,
            escape(&read),
            escape(&checks),
            escape(&tracking),
            changed
        ));
    }
    h.push_str("</table>");
    h
}

#[cfg(test)]
mod tests {
    use super::*;
    use anybipe_runfiles::round::{SmoothnessAnswer, SteeringReport};

    fn iteration(index: usize, steering: Option<SteeringReport>) -> IterationRow {
        IterationRow {
            index,
            source: "offline designer (no LLM)".into(),
            success_rate: (1.0, 1.0),
            candidates: Vec::new(),
            best: None,
            best_safe: None,
            tokens: None,
            steering,
            smoothness: None,
        }
    }

    #[test]
    fn the_steering_table_shows_each_failed_check_and_the_answer_of_the_next_round() {
        let mut first = iteration(
            0,
            Some(SteeringReport {
                failed_checks: vec!["torque_limits".into(), "action_rate".into()],
                forward_tracking: Some(0.91),
                answers: vec![
                    "SA's torque_limits check failed: added torque_limits from the library".into(),
                    "SA's action_rate check failed: action_rate scaled up x3".into(),
                ],
            }),
        );
        first.smoothness = Some(SmoothnessAnswer {
            coef: 0.05,
            reason: "SA's action_rate check failed".into(),
        });
        let second = iteration(
            1,
            Some(SteeringReport {
                failed_checks: Vec::new(),
                forward_tracking: None,
                answers: Vec::new(),
            }),
        );
        let html = steering_table(&[first, second, iteration(2, None)], "R_ref's");
        assert_eq!(html.matches("<tr>").count(), 4, "{html}");
        let row = |i: usize| html.split("<tr>").nth(i + 2).unwrap();
        assert!(row(0).contains("R_ref's") && row(0).contains("torque_limits, action_rate"));
        assert!(row(0).contains("<li>SA's torque_limits check failed: added torque_limits"));
        assert!(row(0).contains("<li>trainings with CAPS smoothness 0.05"));
        assert!(row(0).contains("91 %"));
        assert!(row(1).contains("iteration 0's best") && row(1).contains("nothing in answer"));
        assert!(row(1).contains("<td>none</td>"));
        assert!(row(2).contains("no evaluation"));
    }

    #[test]
    fn markdown_tables_become_html_tables() {
        let html = markdown_tables(
            "| term | training |\n|---|---:|\n| a<b | 1.0 |\n\ntext\n| x |\n|---|\n| y |\n",
        );
        assert_eq!(html.matches("<table>").count(), 2);
        assert!(
            html.contains("<th>term</th>")
                && html.contains("<td>a&lt;b</td><td class=\"num\">1.0</td>")
        );
        assert!(html.contains("<p>text</p>"));
    }
}
