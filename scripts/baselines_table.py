"""The table of docs/results/gymnasium-baselines.md from compare_gym.py's runs.jsonl.

    python scripts/baselines_table.py docs/gymnasium/baselines-runs.jsonl

One row per task and algorithm: seeds, budget, final greedy return (mean ± sd over seeds,
``--final-episodes`` episodes each), how many seeds reached the threshold after learning began,
the median over all seeds of the steps to it (a seed that never reached it counts as never, so
the median is "never" when fewer than half did), the rule set's return before learning (its
own column, never counted as reaching the threshold), mean wall time, and where the settings
come from. ``--per-seed`` adds a table of every seed's final return.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import statistics
from typing import Dict, List

ORDER = ["falcon", "falcon-rules", "falcon-rules-keep", "qlearning", "dqn", "ppo"]


def median_steps(rs: List[dict]) -> str:
    values = sorted(r["steps_to_threshold"] if r["steps_to_threshold"] is not None else float("inf") for r in rs)
    m = statistics.median(values)
    return "never" if m == float("inf") else f"{m:.0f}"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", type=pathlib.Path)
    p.add_argument("--per-seed", action="store_true")
    args = p.parse_args()
    runs = [json.loads(line) for line in args.runs.read_text().splitlines() if line.strip()]
    groups: Dict[tuple, List[dict]] = {}
    for r in runs:
        groups.setdefault((r["task"], r["algo"]), []).append(r)
    tasks = list(dict.fromkeys(r["task"] for r in runs))
    print("| task | algorithm | seeds | budget | final return (mean ± sd) | reached threshold | median steps to threshold | rules alone (mean) | wall s (mean) | settings |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for task in tasks:
        for algo in ORDER:
            rs = sorted(groups.get((task, algo), []), key=lambda r: r["seed"])
            if not rs:
                continue
            finals = [r["final"] for r in rs]
            sd = statistics.pstdev(finals)
            reached = sum(r["steps_to_threshold"] is not None for r in rs)
            alone = [r["rules_alone"] for r in rs if "rules_alone" in r]
            budgets = sorted({r["budget"] for r in rs})
            print(
                f"| {task} | {algo} | {len(rs)} | {'/'.join(str(b) for b in budgets)} | {statistics.fmean(finals):.3f} ± {sd:.3f} | "
                f"{reached}/{len(rs)} (≥ {rs[0]['threshold']:g}) | {median_steps(rs)} | "
                f"{f'{statistics.fmean(alone):.3f}' if alone else '—'} | {statistics.fmean(r['seconds'] for r in rs):.1f} | {rs[0]['source'].split(' @ ')[0]} |"
            )
    if args.per_seed:
        print("\n| task | algorithm | final return by seed |")
        print("|---|---|---|")
        for task in tasks:
            for algo in ORDER:
                rs = sorted(groups.get((task, algo), []), key=lambda r: r["seed"])
                if rs:
                    values = " ".join(f"{r['seed']}: {r['final']:.3g}" for r in rs)
                    print(f"| {task} | {algo} | {values} |")


if __name__ == "__main__":
    main()
