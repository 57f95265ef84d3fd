"""The exact expected return of each run's final greedy policy on the discrete tasks, computed
from the task's model, beside the sampled final return of docs/results/gymnasium-baselines.md.

    python scripts/exact_returns.py docs/gymnasium/baselines-runs.jsonl --tasks frozenlake-slippery,taxi

The table's final return is a sample: 100 greedy episodes whose starts and slips are seeded
``seed + EVAL_SEED_OFFSET + k``, so run seeds 0-9 share 91 of their 100 episodes and the
spread over seeds leaves the sample's own error out. Gymnasium's toy-text environments carry
their model (``env.unwrapped.P`` and the start distribution), so the expected return of a
stationary policy within the time limit is a finite-horizon sum, with no noise.

A run's policies are its record's ``policies``: at each evaluation of its curve, the actions
the greedy evaluation may take in each state (chosen uniformly where there are several). A
record stored before ``compare_gym.py`` wrote that field is run again (TD-FALCON and
Q-learning, seconds each); the new run's curve must equal the stored one exactly, or the
script stops. On a task whose transitions and start are deterministic (FrozenLake without
slips, CliffWalking) a deterministic policy's evaluation is exact already, so a DQN or PPO
record without the field keeps its own curve there; elsewhere it is counted as missing. Each
policy is also replayed on the run's own evaluation episodes, which must give the stored
value of that evaluation exactly (the check that the recorded policy is the one evaluated).
"Steps to threshold, exact" is the first evaluation whose policy's expected return is at or
above the task's threshold; its median over seeds counts a seed that never got there as
never, as the table's does. Taxi's registered threshold, 8, is above its optimum (7.93), so
every task also gets a threshold the optimum can reach: within 5 % of it, ``optimum -
0.05 |optimum|``.

Two references per task: the best stationary policy for the agents' discount 0.99 (value
iteration, evaluated like the runs) and the optimum within the time limit (a policy that may
change with the steps left; no stationary policy does better).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import statistics
import sys
from typing import Dict, List, Optional, Sequence, Tuple

import gymnasium as gym
import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import baselines_table  # noqa: E402
import compare_gym  # noqa: E402

DISCRETE = ("frozenlake", "frozenlake-slippery", "cliffwalking", "taxi", "frozenlake8x8")


class Model:
    """A toy-text task's transitions as arrays: ``next[s, a, j]`` with probability
    ``prob[s, a, j]``, reward ``reward[s, a, j]`` and ``ends[s, a, j]``; the start distribution;
    the time limit."""

    def __init__(self, record: dict) -> None:
        env = gym.make(record["env_id"], **record["make_kwargs"])
        base = env.unwrapped
        self.horizon = int(env.spec.max_episode_steps)
        self.start = np.asarray(base.initial_state_distrib, dtype=float)
        table = base.P
        n_s, n_a = len(table), len(table[0])
        width = max(len(table[s][a]) for s in range(n_s) for a in range(n_a))
        self.prob = np.zeros((n_s, n_a, width))
        self.next = np.zeros((n_s, n_a, width), dtype=int)
        self.reward = np.zeros((n_s, n_a, width))
        self.ends = np.zeros((n_s, n_a, width), dtype=bool)
        for s in range(n_s):
            for a in range(n_a):
                for j, (p, s2, r, done) in enumerate(table[s][a]):
                    self.prob[s, a, j], self.next[s, a, j], self.reward[s, a, j], self.ends[s, a, j] = p, s2, r, done
        self.env = env
        #: One outcome for every move and one start: a deterministic policy's episodes are all alike.
        self.deterministic = bool((self.prob[..., 0] == 1.0).all() and (self.start == 1.0).any())

    def q_backup(self, v: np.ndarray, gamma: float = 1.0) -> np.ndarray:
        """Q(s, a) = E[r + gamma v(s')], v(s') counted only where the step does not end."""
        return (self.prob * (self.reward + gamma * np.where(self.ends, 0.0, v[self.next]))).sum(-1)

    def state_values(self, policy: Optional[Sequence[Sequence[int]]] = None) -> np.ndarray:
        """Each state's expected return within the time limit under ``policy`` (uniform among
        ``policy[s]``), or the best one with ``None``."""
        pi = None
        if policy is not None:
            pi = np.zeros(self.prob.shape[:2])
            for s, actions in enumerate(policy):
                pi[s, actions] = 1.0 / len(actions)
        v = np.zeros(self.prob.shape[0])
        for _ in range(self.horizon):
            q = self.q_backup(v)
            v = q.max(-1) if pi is None else (pi * q).sum(-1)
        return v

    def expected_return(self, policy: Sequence[Sequence[int]]) -> float:
        """The expected undiscounted return within the time limit of a stationary policy that
        picks uniformly among ``policy[s]``."""
        return float(self.start @ self.state_values(policy))

    def optimum(self) -> float:
        """The best expected return within the time limit (a policy of the steps left)."""
        return float(self.start @ self.state_values())

    def discounted_optimal_q(self, gamma: float = 0.99) -> np.ndarray:
        """The optimal Q for ``gamma``, with no time limit (value iteration)."""
        v = np.zeros(self.prob.shape[0])
        for _ in range(100_000):
            q = self.q_backup(v, gamma)
            if np.abs(q.max(-1) - v).max() < 1e-13:
                break
            v = q.max(-1)
        return q

    def discounted_optimal_policy(self, gamma: float = 0.99) -> List[List[int]]:
        """The greedy policy of the optimal Q for ``gamma``, ties kept."""
        return [np.flatnonzero(row >= row.max() - 1e-9).tolist() for row in self.discounted_optimal_q(gamma)]

    def replay(self, policy: Sequence[Sequence[int]], episodes: int, seed: int) -> float:
        """The policy's mean return on a run's evaluation episodes (the draws among several
        actions as the evaluations make them)."""

        def act(obs, info, rng):
            actions = policy[int(obs)]
            return actions[0] if len(actions) == 1 else actions[rng.integers(len(actions))]

        return compare_gym.greedy_eval(act, self.env, episodes, seed)


def policies_of(record: dict) -> Optional[List[List[List[int]]]]:
    """The record's policies, one per evaluation; a TD-FALCON or Q-learning run without them is
    run again."""
    if "policies" in record:
        return record["policies"]
    if record["algo"] in ("dqn", "ppo"):
        return None
    if record["algo"] != "qlearning" and compare_gym.falcon_algo(record["algo"]) is None:
        return None
    again = compare_gym.run_one(record["task"], record["algo"], record["seed"], record["eval_episodes"], record["final_episodes"])
    if again["curve"] != record["curve"]:
        raise SystemExit(f"{record['task']} {record['algo']} seed {record['seed']}: the run again gives another curve")
    return again["policies"]


def exact_curve(model: Model, record: dict) -> Optional[List[Tuple[int, float]]]:
    """The run's curve with each evaluation's exact expected return, after checking that each
    recorded policy replays to the stored value."""
    policies = policies_of(record)
    if policies is None:
        return record["curve"] if model.deterministic and record["algo"] in ("dqn", "ppo") else None
    curve = []
    for i, ((steps, value), policy) in enumerate(zip(record["curve"], policies)):
        episodes = record["final_episodes"] if i == len(policies) - 1 else record["eval_episodes"]
        if model.replay(policy, episodes, record["seed"]) != value:
            raise SystemExit(f"{record['task']} {record['algo']} seed {record['seed']}: the policy of evaluation {i} does not replay to the stored value")
        curve.append((steps, model.expected_return(policy)))
    return curve


def second_half(record: dict) -> float:
    """The mean exact return of a run's evaluations from half its budget on (the final one
    included): how good its policy is while it keeps learning, where the final return is one
    snapshot of it."""
    values = [value for steps, value in record["curve"] if steps >= record["budget"] / 2]
    return statistics.fmean(values)


def detail(model: Model, record: dict, values: bool = False) -> None:
    """One run: its exact curve, and where its final policy falls short of the optimum; with
    ``values``, the Q the run's final agent reads in those states (see :func:`print_values`)."""
    curve = exact_curve(model, record)
    if curve is None:
        raise SystemExit(f"{record['task']} {record['algo']} seed {record['seed']} has no policies")
    print(f"{record['task']} {record['algo']} seed {record['seed']}")
    print("exact curve: " + ", ".join(f"{steps}: {value:.3f}" for steps, value in curve))
    policy = policies_of(record)[-1]
    best = model.state_values()
    loss = best - model.state_values(policy)
    starts = np.flatnonzero(model.start > 0)
    short = starts[loss[starts] > 1e-9]
    print(f"starts below the optimum: {len(short)} of {len(starts)}" + (f" (losses {', '.join(f'{x:g}' for x in sorted(loss[short]))})" if len(short) else ""))
    q = model.q_backup(best)
    wrong = [s for s, actions in enumerate(policy) if all(q[s, a] < q[s].max() - 1e-6 for a in actions)]
    print(f"states whose every greedy action is below the best: {len(wrong)}")
    if values:
        print_values(model, record, wrong)


def print_values(model: Model, record: dict, states: List[int]) -> None:
    """Train the run's TD-FALCON agent again (its variant, seed and budget; evaluations do not
    change what it learns) and print, in each of ``states``, its ``q_values`` beside the
    optimal Q for the agent's discount in the same scale (``DiscountedMinMax``: ``((1 - γ) Q
    - low) / (high - low)``)."""
    import tdfalcon
    from tdfalcon.rewards import DiscountedMinMax

    falcon = compare_gym.falcon_algo(record["algo"])
    if falcon is None:
        raise SystemExit("--values is for a TD-FALCON run")
    task = compare_gym.TASKS[record["task"]]
    env = task.make()
    agent, _ = compare_gym.falcon_agent(task, env, record["seed"], record["budget"], *falcon)
    tdfalcon.train(agent, env, 10**9, eval_episodes=0, reward_scaling=task.scaling(), seed=record["seed"],
                   max_env_steps=record["budget"], progress=False, **compare_gym.AUTO_TRAIN.get(falcon[0], {}))
    scaling, gamma = task.scaling(), float(agent.params["td"]["discount"])
    if not isinstance(scaling, DiscountedMinMax):
        raise SystemExit(f"--values needs a DiscountedMinMax scaling, {record['task']} has {scaling!r}")
    optimal = ((1 - gamma) * model.discounted_optimal_q(gamma) - scaling.low) / (scaling.high - scaling.low)
    decode = getattr(env.unwrapped, "decode", None)
    for s in states:
        where = f" {list(decode(s))}" if decode else ""
        print(f"state {s}{where}: agent Q {[round(float(x), 5) for x in agent.q_values(env.observation(s))]}, "
              f"optimal Q {[round(float(x), 5) for x in optimal[s]]}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", type=pathlib.Path, help="a compare_gym.py runs file")
    p.add_argument("--tasks", default=",".join(DISCRETE))
    p.add_argument("--algos", help="comma-separated (default: every algorithm of the file)")
    p.add_argument("--seeds", type=int, default=10, help="seeds 0..N-1")
    p.add_argument("--detail", metavar="ALGO:SEED", help="one run of the one task of --tasks: its exact curve and where its final policy loses")
    p.add_argument("--values", action="store_true", help="with --detail of a TD-FALCON run: train its agent again and print its Q in those states")
    args = p.parse_args()
    tasks = args.tasks.split(",")
    if args.detail:
        algo, seed = args.detail.rsplit(":", 1)
        run = [r for r in map(json.loads, args.runs.read_text().splitlines()) if r["task"] == tasks[0] and r["algo"] == algo and r["seed"] == int(seed)]
        if len(tasks) != 1 or len(run) != 1:
            raise SystemExit("--detail needs one task in --tasks and one run of it in the file")
        detail(Model(run[0]), run[0], args.values)
        return
    records = [r for r in map(json.loads, args.runs.read_text().splitlines()) if r["task"] in tasks and r["seed"] < args.seeds]
    if args.algos:
        records = [r for r in records if r["algo"] in args.algos.split(",")]
    groups: Dict[tuple, List[dict]] = {}
    for r in records:
        groups.setdefault((r["task"], r["algo"]), []).append(r)
    print("| task | algorithm | runs | final, sampled (mean ± sd) | final, exact (mean ± sd) | exact, worst – best run | exact, second half (mean ± sd) | median steps to threshold, sampled | median steps, exact | median steps to within 5 % of the optimum, exact |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for task in tasks:
        keys = sorted((k for k in groups if k[0] == task), key=lambda k: baselines_table.ORDER.index(k[1]) if k[1] in baselines_table.ORDER else len(baselines_table.ORDER))
        if not keys:
            continue
        model = Model(groups[keys[0]][0])
        optimum = model.optimum()
        near = optimum - 0.05 * abs(optimum)
        for key in keys:
            runs = sorted(groups[key], key=lambda r: r["seed"])
            exact = [dict(r, curve=c) for r in runs if (c := exact_curve(model, r)) is not None]
            finals = [r["curve"][-1][1] for r in exact]
            cells = (
                (baselines_table.mean_sd(finals), f"{min(finals):.3f} – {max(finals):.3f}", baselines_table.mean_sd([second_half(r) for r in exact]),
                 baselines_table.median_steps(exact), baselines_table.median_steps([dict(r, threshold=near) for r in exact]))
                if exact else ("—",) * 5
            )
            count = f"{len(runs)}" + (f" ({len(runs) - len(exact)} without policies)" if len(exact) < len(runs) else "")
            print(f"| {task} | {key[1]} | {count} | {baselines_table.mean_sd([r['final'] for r in runs])} | {' | '.join(cells[:3])} | {baselines_table.median_steps(runs)} | {' | '.join(cells[3:])} |")
        print(f"| {task} | the best policy for γ 0.99 | — | — | {model.expected_return(model.discounted_optimal_policy()):.3f} | — | — | — | — | — |")
        print(f"| {task} | the optimum within the time limit (within 5 %: {near:.3f}) | — | — | {optimum:.3f} | — | — | — | — | — |")


if __name__ == "__main__":
    main()
