"""What a tabular learner does on the continuous tasks within their budgets: Q-learning on a
fixed grid (docs/results/gymnasium-settings.md, "The continuous tasks and tabular learning").

    python scripts/grid_q.py cartpole --grid 6,6,6,6 --seeds 0-9 >> docs/gymnasium/cartpole-grid-q.jsonl
    python scripts/grid_q.py cartpole --grid 3,3,6,12 --alpha 0.1 --seeds 100,101,102
    python scripts/grid_q.py mountaincar --grid 20,20 --seeds 100,101,102
    python scripts/grid_q.py --table docs/gymnasium/cartpole-grid-q.jsonl

The observation is cut into a grid of equal cells within the bounds TD-FALCON's encoder uses
(``examples/gym_tasks.py``: CartPole's declared bounds, MountainCar's observation space;
values outside are clipped to the edge cells), ``--grid`` cells per attribute in the order of
the observation. Tabular Q-learning as the comparison's baseline (Q initialised to 0, ties
broken uniformly, the raw reward, discount 0.99, ε from 1 (``--epsilon-start``) to 0.05 over half the budget,
constant learning rate): ``compare_gym.run_qlearning`` itself, with 20 greedy episodes every
tenth of the budget (at that step, inside the episode under way) and 100 after it. One JSON line per
seed, then one for the grid; ``--table`` prints the table of such lines.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import statistics
from typing import Any, Dict, List

#: Per task: the environment, its attributes' names and the encoder's bounds of them
#: (examples/gym_tasks.py), the budget and the threshold of the goals.
TASKS: Dict[str, Dict[str, Any]] = {
    "cartpole": dict(env_id="CartPole-v1", attributes=["cart position", "cart velocity", "pole angle", "pole angular velocity"], bounds=[(-2.4, 2.4), (-3.0, 3.0), (-0.21, 0.21), (-3.5, 3.5)], budget=100_000, threshold=475.0),
    "mountaincar": dict(env_id="MountainCar-v0", attributes=["position", "velocity"], bounds=[(-1.2, 0.6), (-0.07, 0.07)], budget=120_000, threshold=-110.0),
}


def run(task: str, grid: List[int], alpha: float, seed: int, epsilon_start: float = 1.0) -> Dict[str, Any]:
    """The comparison's tabular Q-learning (``compare_gym.run_qlearning``) on the cells of
    ``grid``, evaluated every tenth of the budget."""
    # Imported here: printing the table needs neither Gymnasium nor numpy.
    import gymnasium as gym
    import numpy as np

    import compare_gym

    spec = TASKS[task]
    bounds = np.array(spec["bounds"])
    cells = np.array(grid)
    lows, widths = bounds[:, 0], bounds[:, 1] - bounds[:, 0]

    class Cells(gym.ObservationWrapper):
        """The index of the grid cell holding the observation (edge cells past the bounds)."""

        def __init__(self, env: gym.Env) -> None:
            super().__init__(env)
            self.observation_space = gym.spaces.Discrete(int(cells.prod()))

        def observation(self, obs: np.ndarray) -> int:
            index = np.clip(((obs - lows) / widths * cells).astype(int), 0, cells - 1)
            return int(np.ravel_multi_index(index, cells))

    budget = spec["budget"]
    hp = dict(alpha=alpha, gamma=0.99, epsilon_start=epsilon_start, epsilon_final=0.05, epsilon_fraction=0.5)
    result = compare_gym.run_qlearning(lambda: Cells(gym.make(spec["env_id"])), seed, budget, budget // 10, 20, 100, hp)
    curve = result["curve"]
    reached = next((st for st, v in curve if v >= spec["threshold"]), None)
    return dict(
        task=task, grid=grid, alpha=alpha, epsilon_start=epsilon_start, seed=seed, curve=curve, final=curve[-1][1],
        best=max(v for _, v in curve), steps_to_threshold=reached, hyperparams=result["hyperparams"], versions=compare_gym.versions(),
    )


def table(path: pathlib.Path) -> None:
    """The table of the per-seed lines in ``path``, one row per grid and learning rate."""
    groups: Dict[tuple, List[dict]] = {}
    for line in path.read_text().splitlines():
        r = json.loads(line)
        if "curve" in r:
            groups.setdefault((r["task"], tuple(r["grid"]), r["alpha"], r.get("epsilon_start", 1.0)), []).append(r)
    print("| task | grid (cells per attribute) | α | ε start | seeds | final (mean ± sd) | final range | final at threshold | reached threshold | median steps to threshold |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for (task, grid, alpha, epsilon_start), rs in groups.items():
        threshold = TASKS[task]["threshold"]
        finals = [r["final"] for r in rs]
        steps = sorted(r["steps_to_threshold"] if r["steps_to_threshold"] is not None else float("inf") for r in rs)
        median = statistics.median(steps)
        reached = sum(s != float("inf") for s in steps)
        print(
            f"| {task} | {' × '.join(map(str, grid))} | {alpha} | {epsilon_start} | {', '.join(str(r['seed']) for r in rs)} | "
            f"{statistics.fmean(finals):.1f} ± {statistics.stdev(finals):.1f} | {min(finals):.1f}–{max(finals):.1f} | "
            f"{sum(f >= threshold for f in finals)}/{len(rs)} | {reached}/{len(rs)} | {'never' if median == float('inf') else f'{median:.0f}'} |"
        )


def seed_list(text: str) -> List[int]:
    if "-" in text:
        lo, hi = text.split("-")
        return list(range(int(lo), int(hi) + 1))
    return [int(s) for s in text.split(",")]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("task", nargs="?", choices=sorted(TASKS))
    p.add_argument("--grid", help="cells per attribute, comma-separated")
    p.add_argument("--alpha", type=float, default=0.1)
    p.add_argument("--epsilon-start", type=float, default=1.0, help="ε at the start (falling to 0.05 over half the budget; 0.05: constant)")
    p.add_argument("--seeds", default="100,101,102", help="a list (0,1,2) or a range (0-9)")
    p.add_argument("--table", type=pathlib.Path, help="print the table of this file's lines instead of running")
    args = p.parse_args()
    if args.table:
        table(args.table)
        return
    if args.task is None or args.grid is None:
        raise SystemExit("give a task and --grid (or --table FILE)")
    grid = [int(c) for c in args.grid.split(",")]
    width = len(TASKS[args.task]["bounds"])
    if len(grid) != width or min(grid) < 1:
        raise SystemExit(f"--grid needs {width} positive integers for {args.task}, got {args.grid!r}")
    finals = []
    for seed in seed_list(args.seeds):
        r = run(args.task, grid, args.alpha, seed, args.epsilon_start)
        finals.append(r["final"])
        print(json.dumps(r), flush=True)
    threshold = TASKS[args.task]["threshold"]
    print(json.dumps(dict(task=args.task, grid=grid, alpha=args.alpha, mean_final=statistics.fmean(finals), finals_at_threshold=sum(f >= threshold for f in finals), seeds=len(finals))))


if __name__ == "__main__":
    main()
