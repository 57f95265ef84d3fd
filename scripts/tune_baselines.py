"""The tuning sweep of the baselines on the tasks rl-baselines3-zoo has no entry for.

    python scripts/tune_baselines.py --out docs/gymnasium/baselines-tuning.jsonl
    python scripts/tune_baselines.py --algos qlearning --tasks taxi
    python scripts/tune_baselines.py --table --out docs/gymnasium/baselines-tuning.jsonl
    python scripts/tune_baselines.py --algos dqn --tasks frozenlake --halving zoo-space

Every setting of ``compare_gym.QLEARNING_GRID`` (tabular Q-learning) and
``compare_gym.DQN_GRID`` (SB3 DQN) runs on the tuning seeds (``compare_gym.TUNING_SEEDS``,
100-104, never reported) with the task's budget and evaluations, one line per run in
``--out``. The choice per task and algorithm: the largest mean final return over the tuning
seeds, ties broken by the smaller median steps to threshold (a seed that never reached it
counts as never), then by the smaller mean steps (never counting as the budget), then by
name, among the settings run on every tuning seed. The choices are printed as
``compare_gym.TUNED``, where they are copied. ``--halving PREFIX`` runs the settings named
``PREFIX-*`` (``compare_gym.zoo_dqn_space``) by successive halving over the seeds instead:
all on seed 100, the best 4 also on 101-102, the best of those also on 103-104 (ties broken
by name), so that only that one can be chosen.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import statistics
from typing import Dict, List



def median_steps(runs: List[dict]) -> float:
    """Median steps to threshold over runs, a run that never reached it counting as never."""
    return statistics.median(r["steps_to_threshold"] if r["steps_to_threshold"] is not None else float("inf") for r in runs)


def rank_key(runs: List[dict]) -> tuple:
    """The choice's order: the largest mean final return, then the smaller median steps to
    threshold, then the smaller mean steps (a run that never reached it counting as its
    budget); a tie left after that goes to the first setting by name."""
    mean_steps = statistics.fmean(r["steps_to_threshold"] if r["steps_to_threshold"] is not None else r["budget"] for r in runs)
    return (-round(statistics.fmean(r["final"] for r in runs), 9), median_steps(runs), mean_steps)


def choose(runs: List[dict]) -> Dict[str, Dict[str, str]]:
    """The best setting per task and algorithm among those run on all its tuning seeds (a
    setting that successive halving left on fewer seeds is shown, not chosen)."""
    groups: Dict[tuple, List[dict]] = {}
    for r in runs:
        groups.setdefault((r["task"], r["algo"], r["hyperparams"]["setting"]), []).append(r)
    full: Dict[tuple, int] = {}
    for (task, algo, _), rs in groups.items():
        full[(task, algo)] = max(full.get((task, algo), 0), len(rs))
    best: Dict[tuple, tuple] = {}
    print("| task | algorithm | setting | seeds | final (mean) | reached | median steps to threshold |")
    print("|---|---|---|---|---|---|---|")
    for (task, algo, setting), rs in sorted(groups.items()):
        mean = statistics.fmean(r["final"] for r in rs)
        med = median_steps(rs)
        reached = sum(r["steps_to_threshold"] is not None for r in rs)
        print(f"| {task} | {algo} | {setting} | {len(rs)} | {mean:.3f} | {reached}/{len(rs)} | {med if med != float('inf') else 'never'} |")
        key = rank_key(rs)
        if len(rs) == full[(task, algo)] and ((task, algo) not in best or key < best[(task, algo)][0]):
            best[(task, algo)] = (key, setting)
    tuned: Dict[str, Dict[str, str]] = {}
    for (task, algo), (_, setting) in sorted(best.items()):
        tuned.setdefault(task, {})[algo] = setting
    return tuned


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tasks", help="comma-separated (default: every discrete task)")
    p.add_argument("--algos", default="qlearning,dqn")
    p.add_argument("--settings", help="comma-separated grid settings (default: the whole grid)")
    p.add_argument("--halving", metavar="PREFIX",
                   help="successive halving over the settings named PREFIX-*: all on the first tuning seed, "
                        "the best 4 on the next two, the best 1 on the last two")
    p.add_argument("--seed-list", help="comma-separated tuning seeds (default: all of them)")
    p.add_argument("--eval-episodes", type=int, default=20)
    p.add_argument("--final-episodes", type=int, default=100)
    p.add_argument("--out", default="baselines-tuning.jsonl")
    p.add_argument("--summary", action="store_true", help="only print the table and the choices of --out")
    p.add_argument("--table", action="store_true", help="only print the table of --out (docs/results/gymnasium-baselines.md)")
    args = p.parse_args()
    out = pathlib.Path(args.out)
    runs = [json.loads(line) for line in out.read_text().splitlines()] if out.exists() else []
    if args.halving:
        run_halving(args, out, runs)
    elif not (args.summary or args.table):
        run_sweep(args, out, runs)
    tuned = choose([r for r in runs if r["algo"] in args.algos.split(",")])
    if not args.table:
        print("\nTUNED =", json.dumps(tuned, indent=4))


def run_halving(args: argparse.Namespace, out: pathlib.Path, runs: List[dict]) -> None:
    """Successive halving over the tuning seeds: every DQN setting of
    ``compare_gym.DQN_SPACE`` named ``PREFIX-*`` on seed 100, the best 4 (by :func:`rank_key`
    on the seeds run so far) also on 101 and 102, the best of those also on 103 and 104, so
    that it can be chosen beside the settings run on all five."""
    import compare_gym

    if args.algos != "dqn" or not args.tasks:
        raise SystemExit("--halving draws DQN settings: give --algos dqn and --tasks")
    seeds = list(compare_gym.TUNING_SEEDS)
    stages = [(seeds[:1], None), (seeds[1:3], 4), (seeds[3:], 1)]
    for task in args.tasks.split(","):
        alive = [name for name in compare_gym.DQN_SPACE if name.startswith(args.halving + "-")]
        so_far: List[int] = []
        for stage_seeds, keep in stages:
            if keep is not None:
                ran = {name: [r for r in runs if (r["task"], r["algo"], r["hyperparams"]["setting"]) == (task, "dqn", name)
                              and r["seed"] in so_far] for name in alive}
                alive = sorted(alive, key=lambda name: (rank_key(ran[name]), name))[:keep]
            run_cells(args, out, runs, task, "dqn", alive, stage_seeds)
            so_far += stage_seeds


def run_sweep(args: argparse.Namespace, out: pathlib.Path, runs: List[dict]) -> None:
    """Run every setting of ``--settings`` (default: the algorithm's grid) on every seed of
    ``--seed-list`` (default: all tuning seeds) not yet in ``out``. (Imports the comparison,
    and with it Gymnasium, only here: printing the table needs neither.)"""
    import compare_gym

    grids = {"qlearning": compare_gym.QLEARNING_GRID, "dqn": compare_gym.DQN_GRID}
    tasks = args.tasks or ",".join(name for name, task in compare_gym.TASKS.items() if task.discrete)
    seeds = [int(s) for s in args.seed_list.split(",")] if args.seed_list else list(compare_gym.TUNING_SEEDS)
    if any(s not in compare_gym.TUNING_SEEDS for s in seeds):
        raise SystemExit(f"tuning seeds are {list(compare_gym.TUNING_SEEDS)}")
    for task in tasks.split(","):
        for algo in args.algos.split(","):
            settings = args.settings.split(",") if args.settings else list(grids[algo])
            run_cells(args, out, runs, task, algo, settings, seeds)


def run_cells(args: argparse.Namespace, out: pathlib.Path, runs: List[dict], task: str, algo: str,
              settings: List[str], seeds: List[int]) -> None:
    """Run each (setting, seed) not yet in ``runs``, appending to ``out`` and ``runs``."""
    import compare_gym

    done = {(r["task"], r["algo"], r["hyperparams"]["setting"], r["seed"]) for r in runs}
    for setting in settings:
        for seed in seeds:
            if (task, algo, setting, seed) in done:
                continue
            r = compare_gym.run_one(task, algo, seed, args.eval_episodes, args.final_episodes, setting=setting)
            compare_gym.append_line(out, r)
            runs.append(r)
            print(f"{task:20} {algo:10} {setting:26} seed {seed}: final {r['final']:.3f}, to threshold {r['steps_to_threshold']}, {r['seconds']:.1f} s", flush=True)


if __name__ == "__main__":
    main()
