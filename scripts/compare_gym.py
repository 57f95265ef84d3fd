"""TD-FALCON (with and without rules) against tabular Q-learning and Stable-Baselines3 DQN.

Same tasks, same environment-step budgets, same greedy evaluations, 10 seeds each:

    pip install -r scripts/requirements-compare.txt   # stable-baselines3, torch (CPU), matplotlib
    pip install ./crates/tdfalcon-py
    python scripts/compare_gym.py --out compare-gym                     # everything
    python scripts/compare_gym.py --algos falcon,falcon-rules,qlearning  # no torch needed
    python scripts/compare_gym.py --tasks cartpole --seeds 1 --scale 0.02 --algos dqn  # smoke

Tasks and their budgets, FALCON's settings and rule sets are those of
``crates/tdfalcon-py/examples/gym_tasks.py``. Budgets are the rl-baselines3-zoo DQN
``n_timesteps`` where the zoo has the task (CartPole-v1 2e5, MountainCar-v0 1.2e5), and the
example's otherwise. DQN uses the zoo's hyperparameters for CartPole-v1 and MountainCar-v0
(``hyperparams/dqn.yml``); the zoo has no DQN entry for CliffWalking or FrozenLake, so those
run with SB3's DQN defaults (the one-hot observation SB3 makes of a Discrete space).
Tabular Q-learning (discrete tasks only): alpha 0.1, gamma 0.99, epsilon from 1 to 0.05
linearly over the first half of the budget, Q initialised to 0.

Every ``budget / points`` steps each learner is evaluated greedily for ``--eval-episodes``
episodes from the same starts (``tdfalcon.training.EVAL_SEED_OFFSET``); the last evaluation
has ``--final-episodes`` (100). Written to ``--out``: ``runs.jsonl`` (one line per run: the
curve, final return, steps to the threshold, wall time, model size), ``table.md`` and, with
matplotlib, ``curves-<task>.png``.

Wall time counts training and the evaluations. Model size: FALCON's agent file (binary),
the Q table as float64, DQN's parameters as float32 (online network only).
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import sys
import time
from typing import Any, Callable, Dict, List, Optional

import gymnasium as gym
import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "crates" / "tdfalcon-py" / "examples"))

import gym_tasks  # noqa: E402
import tdfalcon  # noqa: E402
from tdfalcon.training import EVAL_SEED_OFFSET  # noqa: E402

ALGOS = ["falcon", "falcon-rules", "falcon-rules-keep", "falcon-rules-refine", "qlearning", "dqn"]

#: FALCON's variants: (rules inserted, settings on top of the task's).
FALCON_VARIANTS: Dict[str, Any] = {
    "falcon": (False, {}),
    "falcon-rules": (True, {}),
    "falcon-rules-keep": (True, gym_tasks.RULES_KEEP),
    "falcon-rules-refine": (True, gym_tasks.RULES_REFINE),
}

#: rl-baselines3-zoo hyperparams/dqn.yml (policy MlpPolicy).
ZOO_DQN: Dict[str, Dict[str, Any]] = {
    "CartPole-v1": dict(
        learning_rate=2.5e-4, batch_size=512, buffer_size=100_000, learning_starts=0, gamma=0.99,
        target_update_interval=5000, train_freq=16, gradient_steps=4, exploration_fraction=0.06,
        exploration_final_eps=0.11,
    ),
    "MountainCar-v0": dict(
        learning_rate=4e-3, batch_size=128, buffer_size=10_000, learning_starts=1000, gamma=0.98,
        target_update_interval=5000, train_freq=16, gradient_steps=8, exploration_fraction=0.2,
        exploration_final_eps=0.07, policy_kwargs=dict(net_arch=[256, 256]),
    ),
}


def greedy_eval(policy: Callable[[Any, Dict[str, Any]], int], env: gym.Env, episodes: int, seed: int, max_steps: int = 10_000) -> float:
    """Mean return of ``policy(obs, info)`` over ``episodes`` greedy episodes from fixed starts."""
    total = []
    for k in range(episodes):
        obs, info = env.reset(seed=seed + EVAL_SEED_OFFSET + k)
        ret, steps, done = 0.0, 0, False
        while not done:
            obs, r, term, trunc, info = env.step(policy(obs, info))
            ret += float(r)
            steps += 1
            done = term or trunc or steps >= max_steps
        total.append(ret)
    return float(np.mean(total))


class Schedule:
    """When to evaluate: every ``budget / points`` steps, and at the end."""

    def __init__(self, budget: int, points: int) -> None:
        self.marks = [int(round(budget * (i + 1) / points)) for i in range(points)]
        self.next = 0

    def due(self, steps: int) -> bool:
        if self.next < len(self.marks) and steps >= self.marks[self.next]:
            while self.next < len(self.marks) and steps >= self.marks[self.next]:
                self.next += 1
            return True
        return False


def run_falcon(task, seed, budget, points, eval_episodes, final_episodes, rules: bool, extra=None):
    env = task.make()
    eval_env = task.make()
    agent = task.make_agent(env, seed, rules, extra)
    curve: List[List[float]] = []
    schedule = Schedule(budget, points)
    if rules:
        # What the rules alone do, before any training step.
        curve.append([0, tdfalcon.evaluate(agent, eval_env, eval_episodes, seed=seed)["mean_return"]])

    def on_record(record):
        if record["kind"] == "episode" and schedule.due(record["env_steps"]):
            n = final_episodes if record["env_steps"] >= budget else eval_episodes
            curve.append([record["env_steps"], tdfalcon.evaluate(agent, eval_env, n, seed=seed)["mean_return"]])

    start = time.perf_counter()
    tdfalcon.train(agent, env, 10**9, eval_episodes=0, callbacks=[on_record], reward_scaling=task.scaling(), seed=seed, max_env_steps=budget, progress=False)
    seconds = time.perf_counter() - start
    return curve, seconds, len(agent.to_bytes()), {"nodes": agent.node_count}


def run_qlearning(task, seed, budget, points, eval_episodes, final_episodes):
    env = gym.make(task.env_id, **task.make_kwargs)
    eval_env = gym.make(task.env_id, **task.make_kwargs)
    n_s, n_a = env.observation_space.n, env.action_space.n
    q = np.zeros((n_s, n_a))
    rng = np.random.default_rng(seed)
    alpha, gamma = 0.1, 0.99
    curve: List[List[float]] = []
    schedule = Schedule(budget, points)
    policy = lambda obs, info: int(np.argmax(q[obs]))  # noqa: E731
    steps = 0
    start = time.perf_counter()
    obs, info = env.reset(seed=seed)
    while steps < budget:
        eps = max(0.05, 1.0 - 0.95 * steps / (0.5 * budget))
        a = int(rng.integers(n_a)) if rng.random() < eps else int(np.argmax(q[obs]))
        nxt, r, term, trunc, info = env.step(a)
        steps += 1
        target = r if term else r + gamma * q[nxt].max()
        q[obs, a] += alpha * (target - q[obs, a])
        obs = nxt
        if term or trunc or steps >= budget:
            if schedule.due(steps):
                n = final_episodes if steps >= budget else eval_episodes
                curve.append([steps, greedy_eval(policy, eval_env, n, seed)])
            obs, info = env.reset()
    return curve, time.perf_counter() - start, q.nbytes, {}


def run_dqn(task, seed, budget, points, eval_episodes, final_episodes):
    from stable_baselines3 import DQN
    from stable_baselines3.common.callbacks import BaseCallback

    env = gym.make(task.env_id, **task.make_kwargs)
    eval_env = gym.make(task.env_id, **task.make_kwargs)
    params = dict(ZOO_DQN.get(task.env_id, {}))
    model = DQN("MlpPolicy", env, seed=seed, verbose=0, device="cpu", **params)
    curve: List[List[float]] = []
    schedule = Schedule(budget, points)

    def policy(obs, info):
        return int(model.predict(obs, deterministic=True)[0])

    class Evaluate(BaseCallback):
        def _on_step(self) -> bool:
            if schedule.due(self.num_timesteps):
                n = final_episodes if self.num_timesteps >= budget else eval_episodes
                curve.append([self.num_timesteps, greedy_eval(policy, eval_env, n, seed)])
            return True

    start = time.perf_counter()
    model.learn(total_timesteps=budget, callback=Evaluate())
    seconds = time.perf_counter() - start
    size = 4 * sum(p.numel() for p in model.q_net.parameters())
    return curve, seconds, size, {"zoo": task.env_id in ZOO_DQN}


def steps_to(curve: List[List[float]], threshold: float) -> Optional[int]:
    for steps, value in curve:
        if value >= threshold:
            return int(steps)
    return None


def auc(curve: List[List[float]], budget: int) -> float:
    """Mean greedy return over training (trapezoid over env steps, from the first point)."""
    if len(curve) < 2:
        return curve[0][1] if curve else float("nan")
    xs = np.array([c[0] for c in curve], dtype=float)
    ys = np.array([c[1] for c in curve], dtype=float)
    return float(np.trapezoid(ys, xs) / (xs[-1] - xs[0])) if xs[-1] > xs[0] else float(ys[-1])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tasks", default=",".join(gym_tasks.TASKS))
    p.add_argument("--algos", default=",".join(ALGOS))
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--seed-list", help="comma-separated seeds to run instead of 0..seeds-1 (to split a task's seeds between processes)")
    p.add_argument("--scale", type=float, default=1.0, help="fraction of each budget (smoke tests)")
    p.add_argument("--points", type=int, default=20, help="evaluations per run")
    p.add_argument("--eval-episodes", type=int, default=20)
    p.add_argument("--final-episodes", type=int, default=100)
    p.add_argument("--out", default="compare-gym")
    args = p.parse_args()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs_path = out / "runs.jsonl"
    done = set()
    if runs_path.exists():
        for line in runs_path.read_text().splitlines():
            r = json.loads(line)
            done.add((r["task"], r["algo"], r["seed"], r["budget"]))
    seeds = [int(s) for s in args.seed_list.split(",")] if args.seed_list else list(range(args.seeds))
    for name in args.tasks.split(","):
        task = gym_tasks.TASKS[name]
        budget = max(1, int(task.steps * args.scale))
        for algo in args.algos.split(","):
            if algo == "qlearning" and not task.discrete:
                continue
            for seed in seeds:
                if (name, algo, seed, budget) in done:
                    continue
                if algo in FALCON_VARIANTS:
                    rules, extra = FALCON_VARIANTS[algo]
                    result = run_falcon(task, seed, budget, args.points, args.eval_episodes, args.final_episodes, rules, extra)
                elif algo == "qlearning":
                    result = run_qlearning(task, seed, budget, args.points, args.eval_episodes, args.final_episodes)
                elif algo == "dqn":
                    result = run_dqn(task, seed, budget, args.points, args.eval_episodes, args.final_episodes)
                else:
                    raise SystemExit(f"unknown algorithm {algo} (expected {', '.join(ALGOS)})")
                curve, seconds, size, extra = result
                record = dict(
                    task=name, env_id=task.env_id, algo=algo, seed=seed, budget=budget, curve=curve,
                    final=curve[-1][1] if curve else None, auc=auc(curve, budget),
                    steps_to_threshold=steps_to(curve, task.threshold), threshold=task.threshold,
                    seconds=seconds, model_bytes=size, **extra,
                )
                with runs_path.open("a") as f:
                    f.write(json.dumps(record) + "\n")
                print(f"{name:20} {algo:13} seed {seed}: final {record['final']:.3f}, to threshold {record['steps_to_threshold']}, {seconds:.1f} s", flush=True)
    summarise(runs_path, out)


def summarise(runs_path: pathlib.Path, out: pathlib.Path) -> None:
    runs = [json.loads(line) for line in runs_path.read_text().splitlines()]
    groups: Dict[tuple, List[dict]] = {}
    for r in runs:
        groups.setdefault((r["task"], r["algo"], r["budget"]), []).append(r)
    lines = [
        "| task | algorithm | seeds | budget | final return (mean ± sd) | AUC | solved (seeds) | steps to threshold (median of solved) | wall time s (mean) | model size (bytes, mean) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (task, algo, budget), rs in sorted(groups.items()):
        finals = np.array([r["final"] for r in rs], dtype=float)
        solved = [r["steps_to_threshold"] for r in rs if r["steps_to_threshold"] is not None]
        med = f"{int(np.median(solved))}" if solved else "—"
        lines.append(
            f"| {task} | {algo} | {len(rs)} | {budget} | {finals.mean():.3f} ± {finals.std():.3f} | "
            f"{np.mean([r['auc'] for r in rs]):.3f} | {len(solved)}/{len(rs)} (≥ {rs[0]['threshold']}) | {med} | "
            f"{np.mean([r['seconds'] for r in rs]):.1f} | {int(np.mean([r['model_bytes'] for r in rs]))} |"
        )
    (out / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("(matplotlib not installed: no plots)")
        return
    for task in sorted({k[0] for k in groups}):
        fig, ax = plt.subplots(figsize=(6, 4))
        threshold = None
        for (t, algo, budget), rs in sorted(groups.items()):
            if t != task:
                continue
            threshold = rs[0]["threshold"]
            xs = sorted({c[0] for r in rs for c in r["curve"]})
            grid = np.array(xs, dtype=float)
            ys = np.array([np.interp(grid, [c[0] for c in r["curve"]], [c[1] for c in r["curve"]]) for r in rs])
            mean, sd = ys.mean(axis=0), ys.std(axis=0)
            ax.plot(grid, mean, label=f"{algo} ({len(rs)} seeds)")
            ax.fill_between(grid, mean - sd, mean + sd, alpha=0.2)
        ax.axhline(threshold, color="grey", linestyle=":", linewidth=1, label="threshold")
        ax.set_xlabel("environment steps")
        ax.set_ylabel("greedy return")
        ax.set_title(task)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / f"curves-{task}.png", dpi=120)
        plt.close(fig)


if __name__ == "__main__":
    main()
