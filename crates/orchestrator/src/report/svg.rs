//! Line charts as inline SVG (no scripts, no external files): the training curves of a run.

/// Colours of the series, cycled.
const COLOURS: [&str; 8] = [
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf",
];

/// Escapes text for HTML and SVG.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A chart of `series` (name, points) with axis labels; `None` when there is nothing to draw.
pub fn line_chart(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(String, Vec<(i64, f32)>)],
) -> Option<String> {
    let points: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|(_, p)| p.iter())
        .filter(|p| p.1.is_finite())
        .map(|&(x, y)| (x as f64, f64::from(y)))
        .collect();
    if points.is_empty() {
        return None;
    }
    let (w, h, left, right, top, bottom) = (640.0, 300.0, 60.0, 150.0, 28.0, 40.0);
    let (x0, x1) = points
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (mut y0, mut y1) = points
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
    if y1 - y0 < 1e-9 {
        y0 -= 0.5;
        y1 += 0.5;
    }
    let x1 = if x1 > x0 { x1 } else { x0 + 1.0 };
    let px = |x: f64| left + (x - x0) / (x1 - x0) * (w - left - right);
    let py = |y: f64| top + (1.0 - (y - y0) / (y1 - y0)) * (h - top - bottom);
    let mut s = format!(
        r#"<svg class="chart" xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" role="img" aria-label="{t}"><title>{t}</title>"#,
        t = escape(title)
    );
    s.push_str(&format!(
        r#"<text x="{}" y="18" font-size="14" font-weight="bold">{}</text>"#,
        left,
        escape(title)
    ));
    // Axes with five ticks each.
    s.push_str(&format!(
        r##"<g stroke="#888" stroke-width="1"><line x1="{l}" y1="{b}" x2="{r}" y2="{b}"/><line x1="{l}" y1="{t}" x2="{l}" y2="{b}"/></g>"##,
        l = left,
        r = w - right,
        t = top,
        b = h - bottom
    ));
    // Enough decimals that the five ticks of each axis differ.
    let digits = |range: f64| (2.0 - range.log10().floor()).clamp(0.0, 6.0) as usize;
    let (dx, dy) = (digits(x1 - x0), digits(y1 - y0));
    for k in 0..=4 {
        let f = k as f64 / 4.0;
        let (xv, yv) = (x0 + f * (x1 - x0), y0 + f * (y1 - y0));
        s.push_str(&format!(
            r#"<text x="{:.1}" y="{:.1}" font-size="10" text-anchor="middle">{:.dx$}</text>"#,
            px(xv),
            h - bottom + 14.0,
            xv
        ));
        s.push_str(&format!(
            r#"<text x="{:.1}" y="{:.1}" font-size="10" text-anchor="end">{:.dy$}</text>"#,
            left - 4.0,
            py(yv) + 3.0,
            yv
        ));
    }
    s.push_str(&format!(
        r#"<text x="{:.1}" y="{:.1}" font-size="11" text-anchor="middle">{}</text>"#,
        (left + w - right) / 2.0,
        h - 6.0,
        escape(x_label)
    ));
    s.push_str(&format!(
        r#"<text x="12" y="{:.1}" font-size="11" text-anchor="middle" transform="rotate(-90 12 {:.1})">{}</text>"#,
        (top + h - bottom) / 2.0,
        (top + h - bottom) / 2.0,
        escape(y_label)
    ));
    for (k, (name, pts)) in series.iter().enumerate() {
        let colour = COLOURS[k % COLOURS.len()];
        let line: Vec<String> = pts
            .iter()
            .filter(|p| p.1.is_finite())
            .map(|&(x, y)| format!("{:.1},{:.1}", px(x as f64), py(f64::from(y))))
            .collect();
        if line.is_empty() {
            continue;
        }
        s.push_str(&format!(
            r#"<polyline class="series" data-series="{n}" fill="none" stroke="{colour}" stroke-width="1.5" points="{}"><title>{n}</title></polyline>"#,
            line.join(" "),
            n = escape(name)
        ));
        let ly = top + 14.0 * k as f64;
        s.push_str(&format!(
            r#"<rect x="{:.1}" y="{:.1}" width="10" height="3" fill="{colour}"/><text x="{:.1}" y="{:.1}" font-size="10">{}</text>"#,
            w - right + 10.0,
            ly + 4.0,
            w - right + 24.0,
            ly + 8.0,
            escape(name)
        ));
    }
    s.push_str("</svg>");
    Some(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_one_polyline_per_series_and_escapes_names() {
        let svg = line_chart(
            "E_train",
            "iteration",
            "E_train",
            &[
                ("a<b".into(), vec![(0, 0.0), (10, 0.5)]),
                ("c".into(), vec![(0, 0.1), (10, f32::NAN), (20, 0.2)]),
                ("empty".into(), vec![]),
            ],
        )
        .unwrap();
        assert_eq!(svg.matches("<polyline").count(), 2);
        assert!(svg.contains("a&lt;b") && !svg.contains("a<b"));
        assert!(line_chart("x", "x", "y", &[("a".into(), vec![])]).is_none());
    }
}
