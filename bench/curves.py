#!/usr/bin/env python3
"""Learning curves of `anybipe train` logs against env steps: a Markdown table of E_train per episode
at common env-step marks and an SVG plot (no dependencies).

    bench/curves.py --svg out.svg --steps-per-iteration 6144 base=/tmp/a.log 3072:envs128=/tmp/b.log

Each run is `[<env steps per iteration>:]<label>=<log file>`; the default steps per iteration is
--steps-per-iteration (num_envs x num_steps_per_env of the task). The logs are what `anybipe train`
prints ("it <n> ... success <E_train> ... wall <s> s" every 10 iterations)."""
import argparse
import re

LINE = re.compile(r"^it\s+(\d+)\s.*success ([0-9.]+).*wall\s+([0-9.]+) s")


def read(path):
    out = []
    with open(path) as f:
        for line in f:
            m = LINE.match(line)
            if m:
                out.append((int(m.group(1)), float(m.group(2)), float(m.group(3))))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--steps-per-iteration", type=int, default=6144)
    ap.add_argument("--marks", default="2,4,6,8,10,12,14,16", help="env-step marks in millions")
    ap.add_argument("--svg")
    a = ap.parse_args()
    runs = []
    for spec in a.runs:
        label, path = spec.split("=", 1)
        spi = a.steps_per_iteration
        if ":" in label:
            spi, label = label.split(":", 1)
            spi = int(spi)
        pts = [(it * spi / 1e6, e) for it, e, _ in read(path)]
        runs.append((label, pts))
    marks = [float(m) for m in a.marks.split(",")]
    print("| env steps (M) | " + " | ".join(l for l, _ in runs) + " |")
    print("|---" * (len(runs) + 1) + "|")
    for m in marks:
        row = []
        for _, pts in runs:
            before = [e for s, e in pts if s <= m]
            row.append(f"{before[-1]:.3f}" if before and pts[-1][0] >= m else "-")
        print(f"| {m:g} | " + " | ".join(row) + " |")
    if a.svg:
        # One colour per condition (the label before its first "_"), one dash pattern per run of
        # it (the seeds), the legend right of the plot.
        w, h, pad, legend = 780, 360, 40, 150
        xmax = max(max((s for s, _ in p), default=1) for _, p in runs)
        colours = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"]
        dashes = ["", "6 3", "2 2", "8 3 2 3"]
        groups = list(dict.fromkeys(l.split("_")[0] for l, _ in runs))
        parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">',
                 f'<rect width="{w}" height="{h}" fill="white"/>']
        right = w - pad - legend
        x = lambda s: pad + (right - pad) * s / xmax
        y = lambda e: h - pad - (h - 2 * pad) * e / 0.7
        parts.append(f'<line x1="{pad}" y1="{y(0)}" x2="{right}" y2="{y(0)}" stroke="black"/>')
        parts.append(f'<line x1="{pad}" y1="{y(0)}" x2="{pad}" y2="{y(0.7)}" stroke="black"/>')
        parts.append(f'<line x1="{pad}" y1="{y(0.6)}" x2="{right}" y2="{y(0.6)}" stroke="#999" stroke-dasharray="4"/>')
        parts.append(f'<text x="{right - 80}" y="{y(0.6) - 4}">E_train 0.6</text>')
        for e in (0.0, 0.2, 0.4, 0.6):
            parts.append(f'<text x="4" y="{y(e) + 4}">{e:.1f}</text>')
        step = 2 if xmax > 8 else (1 if xmax > 2 else 0.5)
        s = 0
        while s <= xmax:
            parts.append(f'<text x="{x(s) - 6}" y="{h - pad + 16}">{s:g}</text>')
            s += step
        parts.append(f'<text x="{(pad + right) / 2 - 60}" y="{h - 6}">env steps (millions)</text>')
        seen = {}
        for i, (label, pts) in enumerate(runs):
            g = label.split("_")[0]
            c = colours[groups.index(g) % len(colours)]
            k = seen.get(g, 0)
            seen[g] = k + 1
            dash = dashes[k % len(dashes)]
            style = f' stroke-dasharray="{dash}"' if dash else ""
            d = " ".join(f"{x(s):.1f},{y(e):.1f}" for s, e in pts)
            parts.append(f'<polyline fill="none" stroke="{c}" stroke-width="1.5"{style} points="{d}"/>')
            ly = pad + 16 * i
            parts.append(f'<line x1="{right + 12}" y1="{ly - 4}" x2="{right + 36}" y2="{ly - 4}" stroke="{c}" stroke-width="1.5"{style}/>')
            parts.append(f'<text x="{right + 42}" y="{ly}" fill="{c}">{label}</text>')
        parts.append("</svg>")
        with open(a.svg, "w") as f:
            f.write("\n".join(parts))


if __name__ == "__main__":
    main()
