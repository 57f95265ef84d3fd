#!/usr/bin/env python3
"""Compare two `tdfalcon experiment` output folders entry by entry (docs/results/knowledge.md).

For every scheme present in both and every checkpoint of the reproduction table (200, 600,
1000, 2000, 3000), print success %, normalized step and nodes of OLD and NEW, each mean ± 95 %
CI (Student t over runs), the change, and whether the change is worse than OLD's CI (success
lower, normalized step higher) or nodes grew by more than 20 %.

Usage: scripts/compare_runs.py OLD_DIR NEW_DIR
"""

import csv
import math
import sys
from collections import defaultdict

CHECKPOINTS = [200, 600, 1000, 2000, 3000]
T95 = {29: 2.045}


def t95(df):
    return T95.get(df, 1.96 if df > 120 else 2.0)


def load(folder):
    data = defaultdict(lambda: defaultdict(list))
    with open(f"{folder}/curves.csv") as f:
        for row in csv.DictReader(f):
            key = (row["scheme"], int(row["trial"]))
            data[key]["success"].append(float(row["success_rate"]) * 100)
            if row["normalized_step"]:
                data[key]["step"].append(float(row["normalized_step"]))
            data[key]["nodes"].append(float(row["nodes"]))
    return data


def mean_ci(values):
    n = len(values)
    m = sum(values) / n
    if n < 2:
        return m, 0.0
    var = sum((v - m) ** 2 for v in values) / (n - 1)
    return m, t95(n - 1) * math.sqrt(var / n)


def main():
    old, new = load(sys.argv[1]), load(sys.argv[2])
    schemes = sorted({s for s, _ in old if (s, 200) in new}, key=lambda s: list(dict.fromkeys(k[0] for k in old)).index(s))
    worse = 0
    print("| scheme | trial | success old → new | step old → new | nodes old → new | verdict |")
    print("|---|---|---|---|---|---|")
    for s in schemes:
        for t in CHECKPOINTS:
            if (s, t) not in old or (s, t) not in new:
                continue
            o, n = old[(s, t)], new[(s, t)]
            so, sn = mean_ci(o["success"]), mean_ci(n["success"])
            po, pn = mean_ci(o["step"]), mean_ci(n["step"])
            no, nn = mean_ci(o["nodes"]), mean_ci(n["nodes"])
            flags = []
            if sn[0] < so[0] - so[1]:
                flags.append("success worse than CI")
            if pn[0] > po[0] + po[1]:
                flags.append("step worse than CI")
            if nn[0] > 1.2 * no[0]:
                flags.append("nodes +>20 %")
            worse += bool(flags)
            print(
                f"| {s} | {t} | {so[0]:.1f} ± {so[1]:.1f} → {sn[0]:.1f} ± {sn[1]:.1f} ({sn[0]-so[0]:+.1f}) "
                f"| {po[0]:.2f} ± {po[1]:.2f} → {pn[0]:.2f} ± {pn[1]:.2f} ({pn[0]-po[0]:+.2f}) "
                f"| {no[0]:.1f} → {nn[0]:.1f} ({100*(nn[0]/no[0]-1):+.0f} %) | {'; '.join(flags) or 'ok'} |"
            )
    print(f"\nentries worse: {worse}")


if __name__ == "__main__":
    main()
