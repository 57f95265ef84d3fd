"""What a tabular learner does on CartPole-v1 in 100 000 steps: Q-learning on a fixed grid
(docs/results/gymnasium-settings.md, "CartPole and tabular learning").

    python scripts/cartpole_grid_q.py --grid 6,6,6,6 --seeds 0-9 >> docs/gymnasium/cartpole-grid-q.jsonl
    python scripts/cartpole_grid_q.py --grid 3,3,6,12 --alpha 0.1 --seeds 100,101,102
    python scripts/cartpole_grid_q.py --table docs/gymnasium/cartpole-grid-q.jsonl

The observation is cut into a grid of equal cells within the bounds TD-FALCON's encoder uses
(``examples/gym_tasks.py``; values outside are clipped to the edge cells), ``--grid`` cells
per attribute (cart position, cart velocity, pole angle, pole angular velocity). Tabular
Q-learning as the comparison's baseline (Q initialised to 0, ties broken uniformly, the raw
reward, discount 0.99, ε from 1 to 0.05 over half the budget, constant learning rate), with
the comparison's evaluations: 20 greedy episodes every 10 000 steps, 100 after the budget,
from the same starts (``compare_gym.greedy_eval``). One JSON line per seed, then one for the
grid; ``--table`` prints the table of such lines.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import statistics
from typing import Any, Dict, List

#: The encoder's bounds of the four attributes (examples/gym_tasks.py).
BOUNDS = [(-2.4, 2.4), (-3.0, 3.0), (-0.21, 0.21), (-3.5, 3.5)]


def run(grid: List[int], alpha: float, seed: int, budget: int = 100_000, every: int = 10_000) -> Dict[str, Any]:
    # Imported here: printing the table needs neither Gymnasium nor numpy.
    import gymnasium as gym
    import numpy as np

    import compare_gym

    bounds = np.array(BOUNDS)
    cells = np.array(grid)
    lows, widths = bounds[:, 0], bounds[:, 1] - bounds[:, 0]

    def cell(obs: np.ndarray) -> int:
        index = np.clip(((obs - lows) / widths * cells).astype(int), 0, cells - 1)
        return int(np.ravel_multi_index(index, cells))

    q = np.zeros((int(cells.prod()), 2))
    rng = np.random.default_rng(seed)
    env, eval_env = gym.make("CartPole-v1"), gym.make("CartPole-v1")
    env.action_space.seed(seed)
    curve: List[List[float]] = []

    def policy(obs, info, eval_rng):
        return compare_gym.random_argmax(q[cell(obs)], eval_rng)

    obs, _ = env.reset(seed=seed)
    s = cell(obs)
    for step in range(1, budget + 1):
        eps = max(0.05, 1.0 - 0.95 * step / (0.5 * budget))
        a = int(rng.integers(2)) if rng.random() < eps else compare_gym.random_argmax(q[s], rng)
        obs, r, term, trunc, _ = env.step(a)
        s2 = cell(obs)
        target = r if term else r + 0.99 * q[s2].max()
        q[s, a] += alpha * (target - q[s, a])
        s = s2
        if term or trunc:
            obs, _ = env.reset()
            s = cell(obs)
        if step % every == 0:
            curve.append([step, compare_gym.greedy_eval(policy, eval_env, 100 if step == budget else 20, seed)])
    reached = next((st for st, v in curve if v >= 475.0), None)
    return dict(grid=grid, alpha=alpha, seed=seed, curve=curve, final=curve[-1][1], best=max(v for _, v in curve), steps_to_threshold=reached)


def table(path: pathlib.Path) -> None:
    """The table of the per-seed lines in ``path``, one row per grid and learning rate."""
    groups: Dict[tuple, List[dict]] = {}
    for line in path.read_text().splitlines():
        r = json.loads(line)
        if "curve" in r:
            groups.setdefault((tuple(r["grid"]), r["alpha"]), []).append(r)
    print("| grid (cells per attribute) | α | seeds | final (mean ± sd) | final range | final ≥ 475 | reached 475 | median steps to 475 |")
    print("|---|---|---|---|---|---|---|---|")
    for (grid, alpha), rs in groups.items():
        finals = [r["final"] for r in rs]
        steps = sorted(r["steps_to_threshold"] if r["steps_to_threshold"] is not None else float("inf") for r in rs)
        median = statistics.median(steps)
        reached = sum(s != float("inf") for s in steps)
        print(
            f"| {' × '.join(map(str, grid))} | {alpha} | {', '.join(str(r['seed']) for r in rs)} | "
            f"{statistics.fmean(finals):.1f} ± {statistics.stdev(finals):.1f} | {min(finals):.1f}–{max(finals):.1f} | "
            f"{sum(f >= 475.0 for f in finals)}/{len(rs)} | {reached}/{len(rs)} | {'never' if median == float('inf') else f'{median:.0f}'} |"
        )


def seed_list(text: str) -> List[int]:
    if "-" in text:
        lo, hi = text.split("-")
        return list(range(int(lo), int(hi) + 1))
    return [int(s) for s in text.split(",")]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--grid", default="6,6,6,6", help="cells per attribute, four integers")
    p.add_argument("--alpha", type=float, default=0.1)
    p.add_argument("--seeds", default="100,101,102", help="a list (0,1,2) or a range (0-9)")
    p.add_argument("--table", type=pathlib.Path, help="print the table of this file's lines instead of running")
    args = p.parse_args()
    if args.table:
        table(args.table)
        return
    grid = [int(c) for c in args.grid.split(",")]
    if len(grid) != 4 or min(grid) < 1:
        raise SystemExit(f"--grid needs four positive integers, got {args.grid!r}")
    finals = []
    for seed in seed_list(args.seeds):
        r = run(grid, args.alpha, seed)
        finals.append(r["final"])
        print(json.dumps(r), flush=True)
    print(json.dumps(dict(grid=grid, alpha=args.alpha, mean_final=statistics.fmean(finals), finals_at_475=sum(f >= 475.0 for f in finals), seeds=len(finals))))


if __name__ == "__main__":
    main()
