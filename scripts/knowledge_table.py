#!/usr/bin/env python3
"""Summarise `tdfalcon experiment` folders (curves.csv): per scheme, success % (mean ± 95 % CI
over runs) at 200, 1000 and 3000 trials, the area under the success curve over trials 1-1000,
the runs below 80 % at the last checkpoint, and the per-run finals.
usage: scripts/knowledge_table.py FOLDER [FOLDER...] [--finals] [--label HEADER=VALUE]

--label names the first column HEADER and fills it with VALUE instead of the folder's name
(the tables of docs/results/imperfect-knowledge.md use `--label 'preset=`trust`'`)."""
import csv
import math
import sys
from collections import defaultdict

T95 = {29: 2.045}


def mean_ci(values):
    n = len(values)
    m = sum(values) / n
    if n < 2:
        return m, 0.0
    var = sum((v - m) ** 2 for v in values) / (n - 1)
    t = T95.get(n - 1, 1.96 if n > 120 else 2.0)
    return m, t * math.sqrt(var / n)


def load(folder):
    runs = defaultdict(lambda: defaultdict(dict))
    order = []
    with open(f"{folder}/curves.csv") as f:
        for row in csv.DictReader(f):
            s = row["scheme"]
            if s not in order:
                order.append(s)
            runs[s][int(row["run"])][int(row["trial"])] = 100 * float(row["success_rate"])
    return order, runs


def main():
    argv = sys.argv[1:]
    label = None
    if "--label" in argv:
        i = argv.index("--label")
        header, _, value = argv[i + 1].partition("=")
        label = (header, value)
        del argv[i:i + 2]
    args = [a for a in argv if not a.startswith("--")]
    finals = "--finals" in argv
    print(f"| {label[0] if label else 'folder'} | scheme | 200 | 1000 | 3000 | AUC 1-1000 | collapsed (<80 %) | worst |")
    print("|---|---|---|---|---|---|---|---|")
    for folder in args:
        order, runs = load(folder)
        for s in order:
            per_run = runs[s]
            last = max(next(iter(per_run.values())).keys())
            cells = []
            for t in (200, 1000, 3000):
                if t <= last:
                    m, c = mean_ci([r[t] for r in per_run.values()])
                    cells.append(f"{m:.1f} ± {c:.1f}")
                else:
                    cells.append("")
            auc = [sum(r[t] for t in r if t <= 1000) / len([t for t in r if t <= 1000])
                   for r in per_run.values()]
            m, c = mean_ci(auc)
            fin = [r[last] for r in per_run.values()]
            collapsed = sum(1 for v in fin if v < 80)
            first = label[1] if label else folder.rstrip("/").split("/")[-1]
            print(f"| {first} | {s} | {' | '.join(cells)} | {m:.1f} ± {c:.1f} "
                  f"| {collapsed} of {len(fin)} | {min(fin):.1f} |")
            if finals:
                print("  finals: " + " ".join(f"{k}:{per_run[k][last]:.0f}" for k in sorted(per_run)))


main()
