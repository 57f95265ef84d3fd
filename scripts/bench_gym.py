"""Wall-clock speed of TD-FALCON training on CartPole-v1 from Python, beside the environment's
own step and Stable-Baselines3 DQN / PPO (docs/results/gymnasium-speed.md).

    python scripts/bench_gym.py                      # tdfalcon only
    python scripts/bench_gym.py --sb3-python /path/to/venv/bin/python   # and SB3 (torch)

Measured, each ``--repeats`` times (the median is reported, every repeat is printed):

- ``train``: ``tdfalcon.train`` for ``--steps`` environment steps on ``gym.make("CartPole-v1")``
  wrapped in a ``FalconObservation`` (the settings of examples/gym_tasks.py).
- ``train-16``: the same on ``gym.make_vec("CartPole-v1", num_envs=16,
  vectorization_mode="vector_entry_point")``, at each ``--vigilance`` (more nodes at higher).
- ``env-16``: the numpy-vectorised CartPole of 16 copies alone, stepped with random actions
  and nothing learning: the most environment steps a second any learner can reach on it here.
- ``python-loop``: the loop a user writes by hand, ``begin_episode`` / ``step`` through a
  wrapper with the numpy encoder (``SpaceEncoder.encode``), the same steps.

The environment's own time is added up inside it (a wrapper around ``gym.make``'s
environment, or around the vector environment); the overhead per step is the rest of the wall
time divided by the steps: the Python loop, the encoding and the agent's learning, and the
timing wrapper's own cost (printed first).
- ``sb3-dqn``, ``sb3-ppo``, ``sb3-ppo-16``: ``model.learn(total_timesteps)`` of SB3 with its
  defaults on CartPole-v1 (one torch thread), in a separate interpreter that has SB3.

Every line has the load average (1 minute) before and after: the machine may be shared. The
vector rows also give steps per second of the process's CPU time (``time.process_time``),
which depends less on what else the machine runs.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np


def load() -> float:
    return os.getloadavg()[0]


NAMES = ["CartPosition", "CartVelocity", "PoleAngle", "PoleAngularVelocity"]
BOUNDS = {"CartPosition": (-2.4, 2.4), "CartVelocity": (-3.0, 3.0), "PoleAngle": (-0.21, 0.21),
          "PoleAngularVelocity": (-3.5, 3.5)}
#: The CartPole settings of examples/gym_tasks.py (docs/results/gymnasium.md).
SETTINGS = dict(state={"vigilance": 0.85}, discount=0.9, epsilon_decay=0.0001)


def timed_classes():
    """A Gymnasium wrapper and a vector wrapper that add up the time spent inside the wrapped
    environment's ``step`` and ``reset`` (their own cost, :func:`timing_cost`, is left in the
    overhead they report)."""
    import gymnasium as gym

    class TimedEnv(gym.Wrapper):
        inside = 0.0

        def step(self, action):
            t = time.perf_counter()
            out = self.env.step(action)
            self.inside += time.perf_counter() - t
            return out

        def reset(self, **kwargs):
            t = time.perf_counter()
            out = self.env.reset(**kwargs)
            self.inside += time.perf_counter() - t
            return out

    class TimedVector(gym.vector.VectorWrapper):
        inside = 0.0
        step = TimedEnv.step
        reset = TimedEnv.reset

    return TimedEnv, TimedVector


def timing_cost(calls: int = 200_000) -> float:
    """Microseconds the timing wrapper adds to a call (counted in the overhead it reports)."""
    import gymnasium as gym

    class Nothing(gym.Env):
        action_space = gym.spaces.Discrete(2)
        observation_space = gym.spaces.Discrete(2)
        result = (0, 0.0, False, False, {})

        def step(self, action):
            return self.result

    TimedEnv, _ = timed_classes()
    bare, timed_env = Nothing(), TimedEnv(Nothing())
    t = time.perf_counter()
    for _ in range(calls):
        bare.step(0)
    plain = time.perf_counter() - t
    t = time.perf_counter()
    for _ in range(calls):
        timed_env.step(0)
    return (time.perf_counter() - t - plain) / calls * 1e6


def falcon_agent(seed: int, vigilance: float):
    """The agent and a FalconObservation of CartPole-v1 whose inner environment is timed."""
    import gymnasium as gym
    import tdfalcon

    TimedEnv, _ = timed_classes()
    timed_env = TimedEnv(gym.make("CartPole-v1"))
    env = tdfalcon.FalconObservation(timed_env, names=NAMES, bounds=BOUNDS)
    settings = dict(SETTINGS, state={"vigilance": vigilance})
    return tdfalcon.agent_for(env, seed=seed, **settings), env, timed_env


def learning_step_us(agent, calls: int = 20_000) -> float:
    """Microseconds of one fused ``agent.step`` (act and learn) of the trained agent on a
    CartPole transition (a copy of it, so that the run is left as it was): what the loop
    costs at least per step, the learning itself."""
    import timeit

    agent = agent.copy()
    x = np.full(agent.state_width, 0.5, dtype=np.float32)
    y = np.linspace(0.3, 0.7, agent.state_width, dtype=np.float32)
    agent.begin_episode(x)
    return min(timeit.repeat(lambda: agent.step(0.05, y, False, False), number=calls, repeat=3)) / calls * 1e6


def measured(steps: int, wall: float, env, agent, episodes: int) -> dict:
    return {"steps_per_s": steps / wall, "overhead_us": (wall - env.inside) / steps * 1e6,
            "env_us": env.inside / steps * 1e6, "nodes": agent.node_count, "episodes": episodes,
            "learning_step_us": learning_step_us(agent)}


def train_single(steps: int, seed: int, vigilance: float) -> dict:
    import tdfalcon
    from tdfalcon.rewards import DiscountedMinMax

    agent, wrapped, env = falcon_agent(seed, vigilance)
    start = time.perf_counter()
    h = tdfalcon.train(agent, wrapped, 10**9, max_env_steps=steps, seed=seed, eval_episodes=0, progress=False,
                       reward_scaling=DiscountedMinMax(0.0, 1.0))
    return measured(steps, time.perf_counter() - start, env, agent, len(h))


def python_loop(steps: int, seed: int, vigilance: float) -> dict:
    import gymnasium as gym

    from tdfalcon.rewards import DiscountedMinMax

    agent, wrapped, env = falcon_agent(seed, vigilance)
    encoder = wrapped.encoder

    class NumpyEncoded(gym.ObservationWrapper):
        def observation(self, observation):
            return encoder.encode(observation)

    wrapped_env = NumpyEncoded(env)
    scale = DiscountedMinMax(0.0, 1.0, 0.9)
    taken = episodes = 0
    start = time.perf_counter()
    obs, info = wrapped_env.reset(seed=seed)
    while taken < steps:
        action = agent.begin_episode(obs, info.get("action_mask"))
        while action is not None:
            obs, reward, terminated, truncated, info = wrapped_env.step(action)
            taken += 1
            action = agent.step(scale(float(reward), terminated), obs, terminated, truncated or taken >= steps,
                                info.get("action_mask"))
        agent.end_trial()
        episodes += 1
        if taken < steps:
            obs, info = wrapped_env.reset()
    return measured(steps, time.perf_counter() - start, env, agent, episodes)


def train_vector(steps: int, n: int, seed: int, vigilance: float) -> dict:
    import gymnasium as gym
    import tdfalcon
    from tdfalcon.rewards import DiscountedMinMax

    agent, wrapped, _ = falcon_agent(seed, vigilance)
    _, TimedVector = timed_classes()
    envs = TimedVector(gym.make_vec("CartPole-v1", num_envs=n, vectorization_mode="vector_entry_point"))
    start, cpu = time.perf_counter(), time.process_time()
    h = tdfalcon.train(agent, envs, 10**9, max_env_steps=steps, seed=seed, eval_episodes=0, progress=False,
                       reward_scaling=DiscountedMinMax(0.0, 1.0), encoder=wrapped.encoder)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    return dict(measured(steps, wall, envs, agent, len(h)), steps_per_cpu_s=steps / cpu)


def env_vector(steps: int, n: int, seed: int) -> dict:
    """The vector environment alone: random actions drawn beforehand, its own autoreset."""
    import gymnasium as gym

    envs = gym.make_vec("CartPole-v1", num_envs=n, vectorization_mode="vector_entry_point")
    calls = steps // n
    actions = np.random.default_rng(seed).integers(0, 2, size=(calls, n))
    start, cpu = time.perf_counter(), time.process_time()
    envs.reset(seed=seed)
    for a in actions:
        envs.step(a)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    return {"steps_per_s": calls * n / wall, "steps_per_cpu_s": calls * n / cpu,
            "env_us": wall / (calls * n) * 1e6}


def sb3(algo: str, steps: int, seed: int) -> dict:
    import torch
    from stable_baselines3 import DQN, PPO
    from stable_baselines3.common.env_util import make_vec_env

    torch.set_num_threads(1)
    if algo == "sb3-dqn":
        model = DQN("MlpPolicy", "CartPole-v1", seed=seed, device="cpu")
    elif algo == "sb3-ppo":
        model = PPO("MlpPolicy", "CartPole-v1", seed=seed, device="cpu")
    else:
        model = PPO("MlpPolicy", make_vec_env("CartPole-v1", n_envs=16, seed=seed), seed=seed, device="cpu")
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    return {"steps_per_s": steps / (time.perf_counter() - start)}


def timed(name: str, f, *args) -> dict:
    before = load()
    result = f(*args)
    result.update(name=name, load_before=before, load_after=load())
    print(json.dumps(result), flush=True)
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=200_000, help="environment steps of each training run")
    parser.add_argument("--sb3-steps", type=int, default=50_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--sb3-repeats", type=int, default=1)
    parser.add_argument("--vigilance", type=float, nargs="+", default=[0.85, 0.9],
                        help="state vigilances of the vector runs (0.85: the docs' setting)")
    parser.add_argument("--sb3-python", help="an interpreter with stable-baselines3 and torch")
    parser.add_argument("--vector-only", action="store_true",
                        help="only the rows of the vector environment (env-16 and train-16)")
    parser.add_argument("--only", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.only:
        print(json.dumps(timed(args.only, sb3, args.only, args.sb3_steps, 0)))
        return
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    results = []
    cost = timing_cost()
    print(f"timing wrapper: {cost:.2f} µs a call (left in the overheads)", flush=True)
    for r in range(args.repeats):
        if not args.vector_only:
            results.append(timed("train", train_single, args.steps, r, 0.85))
            results.append(timed("python-loop", python_loop, args.steps, r, 0.85))
        results.append(timed("env-16 alone, random actions", env_vector, args.steps, 16, r))
        for v in args.vigilance:
            results.append(timed(f"train-16 (vigilance {v})", train_vector, args.steps, 16, r, v))
    if args.sb3_python:
        for algo in ("sb3-dqn", "sb3-ppo", "sb3-ppo-16"):
            for r in range(args.sb3_repeats):
                out = subprocess.run([args.sb3_python, __file__, "--only", algo, "--sb3-steps", str(args.sb3_steps)],
                                     capture_output=True, text=True, check=True, env=dict(os.environ, OMP_NUM_THREADS="1"))
                line = out.stdout.strip().splitlines()[-1]
                print(line, flush=True)
                results.append(json.loads(line))
    print("\n| run | steps/s | steps/CPU-s | overhead µs/step | of which agent.step µs | env µs/step | nodes "
          "| load (1 min) |")
    print("|---|---|---|---|---|---|---|---|")
    for name in dict.fromkeys(r["name"] for r in results):
        rows = [r for r in results if r["name"] == name]
        loads = [x for r in rows for x in (r["load_before"], r["load_after"])]

        def cell(key, form):
            return form.format(statistics.median(r[key] for r in rows)) if key in rows[0] else "–"

        print(f"| {name} | {cell('steps_per_s', '{:,.0f}')} | {cell('steps_per_cpu_s', '{:,.0f}')} | "
              f"{cell('overhead_us', '{:.2f}')} | "
              f"{cell('learning_step_us', '{:.2f}')} | {cell('env_us', '{:.2f}')} | {cell('nodes', '{:.0f}')} | {min(loads):.1f}–{max(loads):.1f} |")


if __name__ == "__main__":
    main()
