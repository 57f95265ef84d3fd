"""The Python step of `tdfalcon bench`: `act` + `learn` through the bindings, as JSON lines.

    python scripts/bench_python_step_json.py [--trials 3000] [--repeats 5]

An agent (default preset, seed 0) first trains on the minefield with `run_episode` (the
library's loop) to its usual size; then the script replays, from Python, the transitions of
recorded minefield episodes: each step is one `act` in the state and one `learn` of the
transition (numpy arrays and int8 masks, as a Gymnasium user passes them). It prints one JSON
object per line in the format of `tdfalcon bench --json`: `python_act_learn` (the median over
`--repeats` passes of time per step) and `python_run_episode_step` (a step of `run_episode`,
the loop in Rust, for comparison). Timings depend on the machine's load: say what it was.
"""

import argparse
import json
import statistics
import time

import numpy as np

import tdfalcon


def recorded_transitions(env, seeds):
    """(obs, mask, reward, next_obs, terminated, next_mask) of greedy-ish minefield episodes."""
    out = []
    for seed in seeds:
        obs, mask, _ = env.reset(seed)
        while True:
            action = int(np.flatnonzero(mask)[len(out) % int(mask.sum())])
            nxt, reward, terminated, truncated, next_mask, _ = env.step(action)
            out.append((obs, mask, float(reward), nxt, bool(terminated), next_mask))
            if terminated or truncated:
                break
            obs, mask = nxt, next_mask
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--trials", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    env = tdfalcon.Minefield()
    agent = tdfalcon.TDFalcon(seed=0)
    for s in range(args.trials):
        agent.run_episode(env, seed=s)
    nodes = agent.node_count
    transitions = recorded_transitions(env, range(10_000, 10_200))

    def act_learn_pass():
        start = time.perf_counter()
        for obs, mask, reward, nxt, terminated, next_mask in transitions:
            action = agent.act(obs, mask)
            agent.learn(obs, action, reward, nxt, terminated, next_action_mask=next_mask)
        return (time.perf_counter() - start) / len(transitions), len(transitions)

    def run_episode_pass():
        steps = 0
        start = time.perf_counter()
        for s in range(20_000, 20_200):
            steps += agent.run_episode(env, seed=s)["steps"]
        return (time.perf_counter() - start) / steps, steps

    for name, one_pass in [("python_act_learn", act_learn_pass), ("python_run_episode_step", run_episode_pass)]:
        samples = [one_pass() for _ in range(args.repeats)]
        ns = statistics.median(t for t, _ in samples) * 1e9
        print(json.dumps({"name": name, "nodes": nodes, "ns_per_op": ns, "ns_per_node": ns / nodes,
                          "iterations": samples[0][1], "repeats": args.repeats}))


if __name__ == "__main__":
    main()
