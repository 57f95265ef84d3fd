"""Tabular Q-learning whose cells split where the TD error says the value differs: what a
table with learned resolution does on the continuous tasks within their budgets
(docs/results/gymnasium-settings.md, "State splitting"). TD-FALCON's own option is
``split`` (the ``falcon-auto-split`` variant of ``compare_gym.py``).

    python scripts/split_q.py cartpole --split-t 3 --bins 8 --alpha 0.2 --min-width 0.03 --seeds 0-9
    python scripts/split_q.py mountaincar --split-t 2 --bins 8 --alpha 0.5 --epsilon-start 0.05 --seeds 0-9
    python scripts/split_q.py --table docs/gymnasium/split-q.jsonl

The state space is the box of TD-FALCON's encoder bounds (``grid_q.TASKS``; values outside
are clipped to it), cut into ``--grid`` equal cells to begin with (one cell by default). Each
cell holds a Q value per action and is learned by the comparison's Q-learning
(``compare_gym.run_qlearning``: Q initialised to 0, ties broken uniformly, the raw reward,
discount ``--gamma`` 0.99, ε from ``--epsilon-start`` 1 to 0.05 over half the budget, a
constant learning rate), and evaluated as ``grid_q.py`` evaluates a grid (20 greedy episodes
every tenth of the budget, 100 after it).

A cell splits in two along one attribute when the TD errors of its updates say that two parts
are worth different amounts. For every attribute the cell counts, per bin of ``--bins``
equal bins of its side, the TD errors of its updates (of every action) since it was made:
their number, sum and sum of squares. Every ``--min-visits`` updates the cut at each inner
bin boundary with at least ``--min-visits`` updates on both sides is scored by Welch's
statistic ``|mean_low − mean_high| / sqrt(var_low / n_low + var_high / n_high)``, and the best
is made if it exceeds ``--split-t``. Each part starts from the cell's Q of each action plus
the mean TD error of that action's updates in the part, with no statistics. A cell whose bins
would be narrower than ``--min-width`` (a fraction of the attribute's range) is not cut along
that attribute, and no cut is made past ``--max-cells`` cells. ``--average`` lets greedy
policies read an exponential average of each Q over its updates instead of the Q itself;
``--freeze-after`` stops cutting after that fraction of the budget.

It is a measurement of the idea written apart from TD-FALCON's network: cells here partition
the state space (a k-d tree) and hold every action's Q, so all actions share one partition.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import statistics
from typing import Any, Dict, List

import grid_q

#: numpy, imported when a run starts: printing the table needs neither Gymnasium nor numpy.
np: Any = None


class SplitTable:
    """Q values on a k-d tree of cells over the unit box, split by the TD-error test."""

    def __init__(self, dims: int, actions: int, grid: List[int], split_t: float, min_visits: int, min_width: float, max_cells: int, bins: int, average: float = 1.0) -> None:
        self.dims, self.actions, self.bins, self.average = dims, actions, bins, average
        self.split_t, self.min_visits, self.min_width, self.max_cells = split_t, min_visits, min_width, max_cells
        self.attr: List[int] = []  # split attribute of an inner node, -1 for a cell
        self.cut: List[float] = []
        self.low_child: List[int] = []
        self.lo: List[np.ndarray] = []
        self.hi: List[np.ndarray] = []
        self.q: List[np.ndarray] = []
        self.q_avg: List[np.ndarray] = []  # exponential average of each Q over its updates
        self.rate_n: List[np.ndarray] = []  # 1 + sign changes of each action's TD error (Kesten)
        self.last_sign: List[np.ndarray] = []
        self.stats: List[np.ndarray] = []  # [dims, bins, 3 (count, sum, sum of squares)]
        self.action_sums: List[np.ndarray] = []  # [dims, bins, actions, 2 (count, sum)]
        root = self._new(np.zeros(dims), np.ones(dims), np.zeros(actions))
        self.cells = 1
        self.updates_since_test: Dict[int, int] = {}
        #: Whether cuts are still made (``--freeze-after``).
        self.cutting = True
        # The starting grid: split the root evenly, one attribute after the other.
        for d, n in enumerate(grid):
            for leaf in [i for i in range(len(self.attr)) if self.attr[i] < 0]:
                self._split_even(leaf, d, n)
        del root

    def _new(self, lo: np.ndarray, hi: np.ndarray, q: np.ndarray) -> int:
        self.attr.append(-1)
        self.cut.append(0.0)
        self.low_child.append(-1)
        self.lo.append(lo)
        self.hi.append(hi)
        self.q.append(q.copy())
        self.q_avg.append(q.copy())
        self.rate_n.append(np.ones(self.actions))
        self.last_sign.append(np.zeros(self.actions))
        self.stats.append(np.zeros((self.dims, self.bins, 3)))
        self.action_sums.append(np.zeros((self.dims, self.bins, self.actions, 2)))
        return len(self.attr) - 1

    def _split_even(self, node: int, d: int, n: int) -> None:
        """Cut ``node`` into ``n`` equal slices along ``d`` (a chain of binary splits)."""
        if n <= 1:
            return
        lo, hi = self.lo[node][d], self.hi[node][d]
        cut = lo + (hi - lo) * (n // 2) / n
        low, high = self._split_at(node, d, cut, self.q[node], self.q[node])
        self._split_even(low, d, n // 2)
        self._split_even(high, d, n - n // 2)

    def _split_at(self, node: int, d: int, cut: float, q_low: np.ndarray, q_high: np.ndarray):
        lo_hi = self.hi[node].copy()
        lo_hi[d] = cut
        hi_lo = self.lo[node].copy()
        hi_lo[d] = cut
        low = self._new(self.lo[node].copy(), lo_hi, q_low)
        high = self._new(hi_lo, self.hi[node].copy(), q_high)
        assert high == low + 1
        self.attr[node], self.cut[node], self.low_child[node] = d, cut, low
        self.cells += 1
        return low, high

    def cell(self, x: np.ndarray) -> int:
        node = 0
        while self.attr[node] >= 0:
            node = self.low_child[node] + (x[self.attr[node]] >= self.cut[node])
        return node

    def update(self, c: int, x: np.ndarray, a: int, delta: float, alpha: float) -> None:
        """Learn ``delta`` at rate ``alpha``; a negative ``alpha`` is Kesten's rate
        ``max(-alpha, 1/n)``, ``n`` one more than the sign changes of the pair's TD errors."""
        if alpha < 0:
            sign = np.sign(delta)
            if sign != 0 and self.last_sign[c][a] != 0 and sign != self.last_sign[c][a]:
                self.rate_n[c][a] += 1
            if sign != 0:
                self.last_sign[c][a] = sign
            alpha = max(-alpha, 1.0 / self.rate_n[c][a])
        self.q[c][a] += alpha * delta
        self.q_avg[c][a] += self.average * (self.q[c][a] - self.q_avg[c][a])
        lo, hi = self.lo[c], self.hi[c]
        b = np.clip(((x - lo) / (hi - lo) * self.bins).astype(int), 0, self.bins - 1)
        rows = np.arange(self.dims)
        st = self.stats[c]
        st[rows, b, 0] += 1
        st[rows, b, 1] += delta
        st[rows, b, 2] += delta * delta
        self.action_sums[c][rows, b, a, 0] += 1
        self.action_sums[c][rows, b, a, 1] += delta
        self.updates_since_test[c] = self.updates_since_test.get(c, 0) + 1
        if self.cutting and self.cells < self.max_cells and self.updates_since_test[c] >= self.min_visits:
            self.updates_since_test[c] = 0
            self._maybe_split(c)

    def _maybe_split(self, c: int) -> None:
        """Split ``c`` at the bin boundary with the largest Welch statistic, if it passes."""
        low = np.cumsum(self.stats[c], axis=1)[:, :-1]  # [dims, cuts, 3]: bins below each cut
        high = self.stats[c].sum(axis=1, keepdims=True) - low
        n_l, n_h = low[..., 0], high[..., 0]
        ok = (n_l >= self.min_visits) & (n_h >= self.min_visits)
        ok &= ((self.hi[c] - self.lo[c]) / self.bins >= self.min_width)[:, None]
        if not ok.any():
            return

        def mean_var(part, n):
            n1 = np.maximum(n, 1)
            mean = part[..., 1] / n1
            return mean, np.maximum(part[..., 2] / n1 - mean**2, 1e-12) * n1 / np.maximum(n1 - 1, 1)

        m_l, v_l = mean_var(low, n_l)
        m_h, v_h = mean_var(high, n_h)
        t = np.where(ok, np.abs(m_l - m_h) / np.sqrt(v_l / np.maximum(n_l, 1) + v_h / np.maximum(n_h, 1)), 0.0)
        d, k = np.unravel_index(int(np.argmax(t)), t.shape)
        if t[d, k] <= self.split_t:
            return
        sums = self.action_sums[c][d]  # [bins, actions, 2]
        below, above = sums[: k + 1].sum(axis=0), sums[k + 1 :].sum(axis=0)

        def correction(part):
            return np.where(part[:, 0] > 0, part[:, 1] / np.maximum(part[:, 0], 1), 0.0)

        base, base_avg = self.q[c], self.q_avg[c]
        cut = self.lo[c][d] + (self.hi[c][d] - self.lo[c][d]) * (k + 1) / self.bins
        low, high = self._split_at(c, int(d), cut, base + correction(below), base + correction(above))
        self.q_avg[low], self.q_avg[high] = base_avg + correction(below), base_avg + correction(above)


def episode_ends(policy, env, episodes: int, seed: int) -> Dict[str, int]:
    """How the episodes of ``compare_gym.greedy_eval`` (the same starts and draws) end on
    CartPole: the cart off the track, the pole past its angle, or the time limit."""
    import compare_gym

    ends = {"cart": 0, "pole": 0, "time limit": 0}
    for k in range(episodes):
        rng = np.random.default_rng((seed, k))
        obs, info = env.reset(seed=seed + compare_gym.EVAL_SEED_OFFSET + k)
        while True:
            obs, _, term, trunc, info = env.step(policy(obs, info, rng))
            if term:
                ends["cart" if abs(obs[0]) > 2.4 else "pole"] += 1
                break
            if trunc:
                ends["time limit"] += 1
                break
    return ends


def run(task: str, grid: List[int], alpha: float, seed: int, split_t: float, min_visits: int, min_width: float, max_cells: int, bins: int = 4, epsilon_start: float = 1.0, average: float = 1.0, gamma: float = 0.99, freeze_after: float = 1.0) -> Dict[str, Any]:
    """Q-learning on a :class:`SplitTable`, evaluated as ``grid_q.run`` evaluates a grid."""
    global np
    import gymnasium as gym
    import numpy

    import compare_gym

    np = numpy
    spec = grid_q.TASKS[task]
    bounds = np.array(spec["bounds"])
    lows, widths = bounds[:, 0], bounds[:, 1] - bounds[:, 0]
    budget = spec["budget"]
    eps1, decay_steps = 0.05, 0.5 * budget
    env, eval_env = gym.make(spec["env_id"]), gym.make(spec["env_id"])
    n_a = env.action_space.n
    table = SplitTable(len(bounds), n_a, grid, split_t, min_visits, min_width, max_cells, bins, average)
    rng = np.random.default_rng(seed)

    def unit(obs: np.ndarray) -> np.ndarray:
        return np.clip((np.asarray(obs, dtype=float) - lows) / widths, 0.0, 1.0)

    def policy(obs, info, eval_rng):
        return compare_gym.random_argmax(table.q_avg[table.cell(unit(obs))], eval_rng)

    curve: List[List[float]] = []
    cells: List[List[int]] = []
    marks = compare_gym.Marks(budget // 10, budget)

    def evaluate(episodes: int, at: int) -> None:
        curve.append([at, compare_gym.greedy_eval(policy, eval_env, episodes, seed)])
        cells.append([at, table.cells])

    steps = 0
    obs, _ = env.reset(seed=seed)
    x = unit(obs)
    c = table.cell(x)
    while steps < budget:
        eps = max(eps1, epsilon_start - (epsilon_start - eps1) * steps / decay_steps)
        table.cutting = steps < freeze_after * budget
        a = int(rng.integers(n_a)) if rng.random() < eps else compare_gym.random_argmax(table.q[c], rng)
        nxt, r, term, trunc, _ = env.step(a)
        steps += 1
        x2 = unit(nxt)
        c2 = table.cell(x2)
        target = r if term else r + gamma * table.q[c2].max()
        table.update(c, x, a, target - table.q[c][a], alpha)
        if table.attr[c2] >= 0:  # the next state's cell was just split
            c2 = table.cell(x2)
        x, c = x2, c2
        if steps < budget and marks.due(steps):
            evaluate(20, steps)
        if term or trunc:
            obs, _ = env.reset()
            x = unit(obs)
            c = table.cell(x)
    evaluate(100, budget)
    ends = episode_ends(policy, eval_env, 100, seed) if task == "cartpole" else None
    reached = next((st for st, v in curve if v >= spec["threshold"]), None)
    return dict(
        task=task, grid=grid, alpha=alpha, gamma=gamma, epsilon_start=epsilon_start, seed=seed, curve=curve, final=curve[-1][1],
        best=max(v for _, v in curve), steps_to_threshold=reached, cells=cells,
        splits_per_attribute=np.bincount([d for d in table.attr if d >= 0], minlength=len(bounds)).tolist(), final_episode_ends=ends,
        split=dict(split_t=split_t, min_visits=min_visits, min_width=min_width, max_cells=max_cells, bins=bins, average=average, freeze_after=freeze_after),
        versions=compare_gym.versions(),
    )


def table(path: pathlib.Path, per_seed: bool = False) -> None:
    """The table of the per-seed lines in ``path``, one row per setting; with ``per_seed``,
    then one row per run: its cuts per attribute and how its final episodes ended."""
    groups: Dict[str, List[dict]] = {}
    for line in path.read_text().splitlines():
        r = json.loads(line)
        key = json.dumps([r["task"], r["grid"], r["alpha"], r["gamma"], r["epsilon_start"], r["split"]])
        groups.setdefault(key, []).append(r)
    print("| task | split statistic | bins | updates between tests | narrowest bin | α | γ | greedy on the average (rate) | cuts until | ε start | seeds | final (mean ± sd) | final range | final at threshold | reached threshold | median steps to threshold | cells at the end |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for rs in groups.values():
        r0 = rs[0]
        threshold = grid_q.TASKS[r0["task"]]["threshold"]
        finals = [r["final"] for r in rs]
        steps = sorted(r["steps_to_threshold"] if r["steps_to_threshold"] is not None else float("inf") for r in rs)
        median = statistics.median(steps)
        cells = [r["cells"][-1][1] for r in rs]
        sp = r0["split"]
        alpha = f"Kesten, floor {-r0['alpha']}" if r0["alpha"] < 0 else r0["alpha"]
        freeze = sp.get("freeze_after", 1.0)
        until = "the end" if freeze >= 1 else f"{freeze:g} of the budget"
        print(
            f"| {r0['task']} | {sp['split_t']} | {sp['bins']} | {sp['min_visits']} | {sp['min_width']:.3g} | {alpha} | {r0['gamma']} | {'no' if sp['average'] == 1 else sp['average']} | {until} | {r0['epsilon_start']} | {', '.join(str(r['seed']) for r in rs)} | "
            f"{statistics.fmean(finals):.1f} ± {statistics.stdev(finals):.1f} | {min(finals):.1f}–{max(finals):.1f} | "
            f"{sum(f >= threshold for f in finals)}/{len(rs)} | {sum(s != float('inf') for s in steps)}/{len(rs)} | "
            f"{'never' if median == float('inf') else f'{median:.0f}'} | {min(cells)}–{max(cells)} |"
        )

    if per_seed:
        print("\n| task | seed | final | steps to threshold | cells | cuts per attribute | final episodes ending by cart, pole, time limit |")
        print("|---|---|---|---|---|---|---|")
        for rs in groups.values():
            for r in sorted(rs, key=lambda r: r["seed"]):
                names = grid_q.TASKS[r["task"]]["attributes"]
                cuts = ", ".join(f"{n} {c}" for n, c in zip(names, r["splits_per_attribute"]))
                ends = r.get("final_episode_ends")
                ends_text = f"{ends['cart']}, {ends['pole']}, {ends['time limit']}" if ends else "—"
                print(f"| {r['task']} | {r['seed']} | {r['final']:.1f} | {r['steps_to_threshold'] or 'never'} | {r['cells'][-1][1]} | {cuts} | {ends_text} |")

def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("task", nargs="?", choices=sorted(grid_q.TASKS))
    p.add_argument("--grid", help="cells per attribute to begin with, comma-separated (default: one cell)")
    p.add_argument("--alpha", type=float, default=0.1, help="learning rate; negative: Kesten's rate with this floor")
    p.add_argument("--epsilon-start", type=float, default=1.0)
    p.add_argument("--gamma", type=float, default=0.99)
    p.add_argument("--split-t", type=float, default=4.0, help="the Welch statistic a split needs")
    p.add_argument("--min-visits", type=int, default=100, help="updates each half needs before a split is tested")
    p.add_argument("--min-width", type=float, default=1 / 64, help="narrowest bin, as a fraction of the attribute's range")
    p.add_argument("--max-cells", type=int, default=4096)
    p.add_argument("--bins", type=int, default=4, help="candidate cuts per attribute: the bin boundaries of a cell's side")
    p.add_argument("--average", type=float, default=1.0, help="greedy policies read an average of each Q over its updates, at this rate (1: the Q itself)")
    p.add_argument("--freeze-after", type=float, default=1.0, help="no cut after this fraction of the budget")
    p.add_argument("--seeds", default="100,101,102")
    p.add_argument("--table", type=pathlib.Path, help="print the table of this file's lines instead of running")
    p.add_argument("--per-seed", action="store_true", help="with --table: each run's cuts and final episodes too")
    args = p.parse_args()
    if args.table:
        table(args.table, args.per_seed)
        return
    if args.task is None:
        raise SystemExit("give a task (or --table FILE)")
    width = len(grid_q.TASKS[args.task]["bounds"])
    grid = [int(c) for c in args.grid.split(",")] if args.grid else [1] * width
    if len(grid) != width or min(grid) < 1:
        raise SystemExit(f"--grid needs {width} positive integers for {args.task}, got {args.grid!r}")
    for seed in grid_q.seed_list(args.seeds):
        r = run(args.task, grid, args.alpha, seed, args.split_t, args.min_visits, args.min_width, args.max_cells, args.bins, args.epsilon_start, args.average, args.gamma, args.freeze_after)
        print(json.dumps(r), flush=True)


if __name__ == "__main__":
    main()
