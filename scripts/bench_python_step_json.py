"""The Python step of `tdfalcon bench`: `act` + `learn` through the bindings, as JSON lines.

    python scripts/bench_python_step_json.py [--trials 3000] [--episodes 200] [--chunks 5]
        [--repeats 5] [--only NAME,...]

An agent (default preset, seed 0) first trains on the minefield with `run_episode` (the
library's loop) to its usual size; then the script replays, from Python, the transitions of
`--episodes` recorded minefield episodes (about 16 steps each; numpy float32 observations
and int8 masks, as a Gymnasium user passes them). A pass is `--chunks` replays, each from a fresh copy of the trained agent (the
copy is not timed), so every pass does the same work on a network of the usual size (the
replayed transitions, whose actions are not the agent's, grow it: 35 nodes become about 50
in 200 episodes, 70 in 1000); the variants take turns, one pass each per round, so that the
machine's load falls on all alike. It prints one JSON object per line in the format of `tdfalcon bench --json`, the
median over `--repeats` rounds of the time per step (and, as `min_ns_per_op`, the fastest
round, the one least disturbed by other work on a loaded machine):

- `python_act_learn`: `act(obs, mask)` then `learn(obs, action, reward, next_obs,
  terminated, next_action_mask=...)` of the same transition (the order of earlier versions
  of this script; `learn` cannot reuse the selection of `act(next_obs)` here).
- `python_loop_act_learn`: the loop of `tdfalcon.train` and of the library: `act(next_obs,
  next_mask)` first, then `learn(..., next_action_mask=..., next_action=...)`.
- `python_step`: the fused loop, `begin_episode(obs, mask)` once an episode and then one
  `step(reward, next_obs, terminated, truncated, next_mask)` a step (the library's loop, one
  call a step).
- `python_run_episode_step`: a step of `run_episode` (the loop and the environment in Rust),
  for comparison.

The actions the agent picks are not the recorded ones, so the replayed transitions only
stand for the work of a step; the tests check that the loops give identical results on real
episodes. Timings depend on the machine's load: say what it was (`uptime`). `--profile N`
runs only the named variant N passes of one replay, untimed, on the trained agent itself (for `perf` or
callgrind: the instructions of N passes less those of 0, over N times the steps of a pass it
prints, are the instructions of a step).
"""

import argparse
import json
import statistics
import time

import numpy as np

import tdfalcon


def recorded_episodes(env, seeds):
    """Per seed: (obs, mask, [(reward, next_obs, terminated, truncated, next_mask), ...])."""
    episodes = []
    steps = 0
    for seed in seeds:
        obs, mask, _ = env.reset(seed)
        first = (obs, mask)
        transitions = []
        while True:
            action = int(np.flatnonzero(mask)[steps % int(mask.sum())])
            nxt, reward, terminated, truncated, next_mask, _ = env.step(action)
            steps += 1
            transitions.append((float(reward), nxt, bool(terminated), bool(truncated), next_mask))
            if terminated or truncated:
                break
            mask = next_mask
        episodes.append((*first, transitions))
    return episodes


def act_learn(agent, episodes):
    """`act` in a state, then `learn` of the transition out of it."""
    for obs, mask, transitions in episodes:
        for reward, nxt, terminated, _, next_mask in transitions:
            action = agent.act(obs, mask)
            agent.learn(obs, action, reward, nxt, terminated, next_action_mask=next_mask)
            obs, mask = nxt, next_mask


def loop_act_learn(agent, episodes):
    """`act` in the next state, then `learn` of the transition into it: the order of `train`'s
    loop before it made the fused call (without `decided_by`, as it then was)."""
    for obs, mask, transitions in episodes:
        action = agent.act(obs, mask)
        for reward, nxt, terminated, truncated, next_mask in transitions:
            done = terminated or truncated
            next_action = None if done else agent.act(nxt, next_mask)
            agent.learn(obs, action, reward, nxt, terminated, next_action_mask=next_mask,
                        next_action=next_action)
            obs, action = nxt, next_action


def fused_step(agent, episodes):
    """`begin_episode`, then one `step` a transition."""
    for obs, mask, transitions in episodes:
        agent.begin_episode(obs, mask)
        for reward, nxt, terminated, truncated, next_mask in transitions:
            agent.step(reward, nxt, terminated, truncated, next_mask)


VARIANTS = {
    "python_act_learn": act_learn,
    "python_loop_act_learn": loop_act_learn,
    "python_step": fused_step,
}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--trials", type=int, default=3000)
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--chunks", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--only", default=None, help="comma-separated names (default: all)")
    parser.add_argument("--profile", type=int, default=None, metavar="PASSES")
    args = parser.parse_args()
    names = list(VARIANTS) + ["python_run_episode_step"]
    if args.only:
        names = [n for n in args.only.split(",") if n]
        unknown = sorted(set(names) - set(VARIANTS) - {"python_run_episode_step"})
        if unknown:
            parser.error(f"unknown names {unknown} (expected {sorted(VARIANTS)} or python_run_episode_step)")
    env = tdfalcon.Minefield()
    trained = tdfalcon.TDFalcon(seed=0)
    for s in range(args.trials):
        trained.run_episode(env, seed=s)
    nodes = trained.node_count
    episodes = recorded_episodes(env, range(10_000, 10_000 + args.episodes))
    steps = sum(len(t) for _, _, t in episodes)

    def run_episodes(agent, _episodes):
        return sum(agent.run_episode(env, seed=s)["steps"] for s in range(20_000, 20_000 + args.episodes))

    def timed(variant):
        """A pass: `--chunks` replays, each from a fresh (untimed) copy; time per step."""
        def one_pass():
            seconds, done = 0.0, 0
            for _ in range(args.chunks):
                agent = trained.copy()
                start = time.perf_counter()
                ran = variant(agent, episodes)
                seconds += time.perf_counter() - start
                done += steps if ran is None else ran
            return seconds / done, done
        return one_pass

    if args.profile is not None:
        if len(names) != 1:
            parser.error("--profile needs --only with one name")
        for _ in range(args.profile):
            if names[0] == "python_run_episode_step":
                steps = run_episodes(trained, episodes)
            else:
                VARIANTS[names[0]](trained, episodes)
        print(json.dumps({"name": names[0], "passes": args.profile, "steps_per_pass": steps}))
        return

    if not hasattr(trained, "step"):
        names = [n for n in names if n != "python_step"]  # an older build, without the fused step
    passes = {n: timed(run_episodes if n == "python_run_episode_step" else VARIANTS[n]) for n in names}
    # Round-robin, so that a change of the machine's load falls on every variant alike.
    samples = {n: [] for n in names}
    for _ in range(args.repeats):
        for name in names:
            samples[name].append(passes[name]())
    for name in names:
        ns = statistics.median(t for t, _ in samples[name]) * 1e9
        fastest = min(t for t, _ in samples[name]) * 1e9
        print(json.dumps({"name": name, "nodes": nodes, "ns_per_op": ns, "ns_per_node": ns / nodes,
                          "min_ns_per_op": fastest, "iterations": samples[name][0][1],
                          "repeats": args.repeats}), flush=True)


if __name__ == "__main__":
    main()
