#!/usr/bin/env python3
"""The degradation benchmark's table and plot from a `tdfalcon experiment` folder run with
the schemes AV, P1-AV, P1-wrongK.D-AV and P1-dropK.D-AV (docs/results/imperfect-knowledge.md).
Per corrupted set: success % at 200 / 1000 / 3000 trials (mean ± 95 % CI over runs), AUC over
trials 1-1000, runs below 80 % at 3000. The plot (SVG, no dependencies): AUC 1-1000 against k
for wrong and dropped rules (one point per draw, the line through the means), AV as a line.
usage: scripts/degradation_plot.py FOLDER OUT.svg [TITLE]"""
import csv
import math
import re
import sys
from collections import defaultdict


def mean_ci(v):
    n = len(v)
    m = sum(v) / n
    if n < 2:
        return m, 0.0
    sd = math.sqrt(sum((x - m) ** 2 for x in v) / (n - 1))
    return m, 2.045 * sd / math.sqrt(n) if n == 30 else 1.96 * sd / math.sqrt(n)


def load(folder):
    runs = defaultdict(lambda: defaultdict(dict))
    with open(f"{folder}/curves.csv") as f:
        for row in csv.DictReader(f):
            runs[row["scheme"]][int(row["run"])][int(row["trial"])] = 100 * float(row["success_rate"])
    return runs


def stats(per_run):
    out = {}
    for t in (200, 1000, 3000):
        out[t] = mean_ci([r[t] for r in per_run.values()])
    out["auc"] = mean_ci([sum(r[t] for t in r if t <= 1000) / len([t for t in r if t <= 1000])
                          for r in per_run.values()])
    out["collapsed"] = sum(1 for r in per_run.values() if r[max(r)] < 80)
    return out


def kind_k_draw(name):
    if name == "P1-AV":
        return ("wrong", 0, 0)
    m = re.fullmatch(r"P1-(wrong|drop)(\d+)\.(\d+)-AV", name)
    return (m.group(1), int(m.group(2)), int(m.group(3))) if m else None


def main():
    folder, out = sys.argv[1], sys.argv[2]
    title = sys.argv[3] if len(sys.argv) > 3 else folder
    runs = load(folder)
    s = {name: stats(r) for name, r in runs.items()}
    av = s["AV"]
    f = lambda ci: f"{ci[0]:.1f} ± {ci[1]:.1f}"
    print("| set | k | draw | 200 | 1000 | 3000 | AUC 1-1000 | collapsed (<80 %) |")
    print("|---|---|---|---|---|---|---|---|")
    print(f"| AV (no rules) | | | {f(av[200])} | {f(av[1000])} | {f(av[3000])} | {f(av['auc'])} | {av['collapsed']} of 30 |")
    points = defaultdict(list)
    for name in sorted(s, key=lambda n: (kind_k_draw(n) or ("z", 99, 0))):
        kkd = kind_k_draw(name)
        if kkd is None:
            continue
        kind, k, d = kkd
        st = s[name]
        label = "P1 (k = 0)" if k == 0 else f"{kind}"
        print(f"| {label} | {k} | {d or ''} | {f(st[200])} | {f(st[1000])} | {f(st[3000])} | {f(st['auc'])} | {st['collapsed']} of 30 |")
        points[kind].append((k, st["auc"][0]))
        if k == 0:
            points["drop"].append((k, st["auc"][0]))
    # SVG
    W, H, L, R, T, B = 560, 360, 60, 20, 40, 50
    x = lambda k: L + (W - L - R) * k / 8
    y = lambda v: T + (H - T - B) * (100 - v) / 100
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="12">',
             f'<rect width="{W}" height="{H}" fill="white"/>',
             f'<text x="{W/2}" y="20" text-anchor="middle" font-size="14">{title}</text>']
    for v in range(0, 101, 20):
        parts.append(f'<line x1="{L}" y1="{y(v)}" x2="{W-R}" y2="{y(v)}" stroke="#ddd"/>')
        parts.append(f'<text x="{L-6}" y="{y(v)+4}" text-anchor="end">{v}</text>')
    for k in range(0, 9):
        parts.append(f'<text x="{x(k)}" y="{H-B+16}" text-anchor="middle">{k}</text>')
    parts.append(f'<text x="{W/2}" y="{H-12}" text-anchor="middle">k (of P1\'s 8 rules)</text>')
    parts.append(f'<text x="16" y="{H/2}" text-anchor="middle" transform="rotate(-90 16 {H/2})">success % AUC, trials 1-1000</text>')
    parts.append(f'<line x1="{L}" y1="{y(av["auc"][0])}" x2="{W-R}" y2="{y(av["auc"][0])}" stroke="#555" stroke-dasharray="6 4"/>')
    parts.append(f'<text x="{W-R-4}" y="{y(av["auc"][0])-6}" text-anchor="end" fill="#555">AV (no rules)</text>')
    colours = {"wrong": "#d62728", "drop": "#1f77b4"}
    for i, (kind, pts) in enumerate(sorted(points.items())):
        c = colours[kind]
        by_k = defaultdict(list)
        for k, v in pts:
            by_k[k].append(v)
            parts.append(f'<circle cx="{x(k) + (4 if kind == "drop" else -4)}" cy="{y(v)}" r="3" fill="{c}" fill-opacity="0.6"/>')
        line = " ".join(f"{x(k)},{y(sum(v)/len(v))}" for k, v in sorted(by_k.items()))
        parts.append(f'<polyline points="{line}" fill="none" stroke="{c}" stroke-width="2"/>')
        name = "wrong action" if kind == "wrong" else "rule dropped"
        parts.append(f'<text x="{L+10}" y="{y(8) - 16*i}" fill="{c}">{name}</text>')
    parts.append("</svg>")
    with open(out, "w") as fh:
        fh.write("\n".join(parts) + "\n")


main()
