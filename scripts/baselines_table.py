"""The table of docs/results/gymnasium-baselines.md from compare_gym.py's runs files.

    python scripts/baselines_table.py docs/gymnasium/baselines-runs.jsonl \
        --stored docs/gymnasium/runs.jsonl --per-seed

One row per task and algorithm: seeds, budget, final greedy return (mean ± sd over seeds,
100 episodes each), how many seeds reached the threshold after learning began (an evaluation
at step 0, the rules alone, never counts), the median over all seeds of the steps to it (a
seed that never reached it counts as never, so the median is "never" when fewer than half
did), the rule set's return before learning (its own column), mean wall time, and where the
settings come from.

``--nodes`` adds the range of TD-FALCON's node counts at the end (and each seed's, with
``--per-seed``).

``--stored FILE``: TD-FALCON's rows of the tasks FILE has are taken from it, all seeds (the
records docs/results/gymnasium.md reports, same settings and seeds); the runs of the first file with
the same task, algorithm and seed are printed beside them as a reproduction check.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import statistics
from typing import Dict, List, Optional

ORDER = ["falcon", "falcon-auto", "falcon-auto-untried", "falcon-auto-constant", "falcon-auto-traces", "falcon-auto-watkins", "falcon-auto-terminal-td", "falcon-auto-replay", "falcon-auto-replay-4", "falcon-auto-replay-direct", "falcon-auto-split", "falcon-auto-split-direct", "falcon-auto-rules-split", "falcon-rules", "falcon-rules-keep", "qlearning", "dqn", "ppo"]


def load(path: pathlib.Path, seeds: int) -> List[dict]:
    return [r for r in map(json.loads, path.read_text().splitlines()) if r["seed"] < seeds]


def steps_to_threshold(r: dict) -> Optional[int]:
    """First evaluation after learning began at or above the threshold."""
    for steps, value in r["curve"]:
        if steps > 0 and value >= r["threshold"]:
            return int(steps)
    return None


def rules_alone(r: dict) -> Optional[float]:
    if "rules_alone" in r:
        return r["rules_alone"]
    if r["algo"].startswith("falcon-rules") and r["curve"] and r["curve"][0][0] == 0:
        return r["curve"][0][1]  # stored records: the 20-episode evaluation at step 0
    return None


def wanted(key: tuple, tasks: Optional[str], algos: Optional[str]) -> bool:
    """Whether (task, algorithm) passes the --tasks and --algos filters."""
    task, algo = key
    if tasks and task not in tasks.split(","):
        return False
    if algos:
        return any(algo.startswith(a[:-1]) if a.endswith("*") else algo == a for a in algos.split(","))
    return True


def mean_sd(values: List[float]) -> str:
    """Mean ± standard deviation over seeds (one value: the value)."""
    mean = statistics.fmean(values)
    return f"{mean:.3f} ± {statistics.pstdev(values):.3f}" if len(values) > 1 else f"{mean:.3f}"


def median_steps(rs: List[dict]) -> str:
    m = statistics.median(s if s is not None else float("inf") for s in map(steps_to_threshold, rs))
    return "never" if m == float("inf") else f"{m:.0f}"


def node_range(rs: List[dict]) -> str:
    """The least and the most nodes of TD-FALCON runs at the end (— for other algorithms)."""
    nodes = [r["nodes"] for r in rs if r.get("nodes") is not None]
    return f"{min(nodes)}–{max(nodes)}" if nodes else "—"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", type=pathlib.Path)
    p.add_argument("--stored", type=pathlib.Path)
    p.add_argument("--per-seed", action="store_true")
    p.add_argument("--seeds", type=int, default=10, help="only seeds 0..N-1 (the reported ones)")
    p.add_argument("--tasks", help="only these tasks (comma-separated)")
    p.add_argument("--algos", help="only these algorithms (comma-separated; a name ending in * is a prefix)")
    p.add_argument("--nodes", action="store_true", help="add TD-FALCON's node counts at the end (the range over seeds; per seed with --per-seed)")
    args = p.parse_args()
    runs = load(args.runs, args.seeds)
    groups: Dict[tuple, List[dict]] = {}
    for r in runs:
        groups.setdefault((r["task"], r["algo"]), []).append(r)
    checks = []
    if args.stored:
        stored: Dict[tuple, List[dict]] = {}
        for r in load(args.stored, args.seeds):
            if r["algo"].startswith("falcon"):
                stored.setdefault((r["task"], r["algo"]), []).append(dict(r, source="stored: " + str(args.stored)))
        for key, rs in stored.items():
            by_seed = {r["seed"]: r for r in rs}
            for fresh in groups.get(key, []) if wanted(key, args.tasks, args.algos) else []:
                old = by_seed.get(fresh["seed"])
                checks.append((key, fresh["seed"], fresh["final"], old["final"] if old else None))
            # Stored rows of the fixed order, or of any algorithm --algos names.
            if key[1] in ORDER or args.algos and wanted(key, None, args.algos):
                groups[key] = rs
    groups = {key: rs for key, rs in groups.items() if wanted(key, args.tasks, args.algos)}
    tasks = list(dict.fromkeys(r["task"] for rs in groups.values() for r in rs))
    # The algorithms of ORDER first, then any other (rule-set variants such as
    # falcon-rules-keep:partial) in name order.
    algos = ORDER + sorted({algo for _, algo in groups} - set(ORDER))
    nodes_head = " nodes at the end |" if args.nodes else ""
    print(f"| task | algorithm | seeds | budget | final return (mean ± sd) | reached threshold | median steps to threshold | rules alone (mean) | wall s (mean) | settings |{nodes_head}")
    print("|---|---|---|---|---|---|---|---|---|---|" + ("---|" if args.nodes else ""))
    for task in tasks:
        for algo in algos:
            rs = sorted(groups.get((task, algo), []), key=lambda r: r["seed"])
            if not rs:
                continue
            finals = [r["final"] for r in rs]
            reached = sum(steps_to_threshold(r) is not None for r in rs)
            alone = [a for a in map(rules_alone, rs) if a is not None]
            budgets = sorted({r["budget"] for r in rs})
            print(
                f"| {task} | {algo} | {len(rs)} | {'/'.join(str(b) for b in budgets)} | {mean_sd(finals)} | "
                f"{reached}/{len(rs)} (≥ {rs[0]['threshold']:g}) | {median_steps(rs)} | "
                f"{f'{statistics.fmean(alone):.3f}' if alone else '—'} | {statistics.fmean(r['seconds'] for r in rs):.1f} | {rs[0].get('source', '').split(' @ ')[0]} |"
                + (f" {node_range(rs)} |" if args.nodes else "")
            )
    if args.per_seed:
        print("\n| task | algorithm | final return by seed (steps to threshold) |")
        print("|---|---|---|")
        for task in tasks:
            for algo in algos:
                rs = sorted(groups.get((task, algo), []), key=lambda r: r["seed"])
                if rs:
                    nodes = (lambda r: f", {r['nodes']} nodes" if r.get("nodes") is not None else "") if args.nodes else (lambda r: "")
                    values = ", ".join(f"{r['seed']}: {r['final']:.3g} ({steps_to_threshold(r) or 'never'}{nodes(r)})" for r in rs)
                    print(f"| {task} | {algo} | {values} |")
    if checks:
        print("\n| task | algorithm | seed | final, run again | final, stored |")
        print("|---|---|---|---|---|")
        for (task, algo), seed, new, old in sorted(checks):
            print(f"| {task} | {algo} | {seed} | {new:.3f} | {'—' if old is None else f'{old:.3f}'} |")


if __name__ == "__main__":
    main()
