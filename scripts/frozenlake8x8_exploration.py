"""Why the settings rule fails on FrozenLake 8 × 8 (docs/results/gymnasium-settings.md,
"Outside the table: FrozenLake 8 × 8"): how often training reaches the goal, under the rule
and under the rule with ε held at 1 (a uniformly random policy), per seed.

    python scripts/frozenlake8x8_exploration.py --seeds 0,1,2

Prints one line per seed and setting: training episodes, their mean length, the episodes
that reached the goal and the environment step of the first.
"""

from __future__ import annotations

import argparse

import compare_gym
import tdfalcon

BUDGET = 100_000


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", default="0,1,2")
    args = p.parse_args()
    task = compare_gym.TASKS["frozenlake8x8"]
    for seed in (int(s) for s in args.seeds.split(",")):
        for name, random_policy in (("rule", False), ("rule, epsilon 1", True)):
            env = task.make()
            settings = tdfalcon.settings_for(env, BUDGET, task.scaling())
            if random_policy:
                settings["exploration"] = dict(settings["exploration"], epsilon_floor=1.0, epsilon_decay=0.0)
            agent = tdfalcon.agent_for(env, seed=seed, **settings)
            history = tdfalcon.train(agent, env, 10**9, eval_episodes=0, reward_scaling=task.scaling(), seed=seed, max_env_steps=BUDGET, progress=False)
            episodes = history.episodes
            reached = [e for e in episodes if e["return"] > 0]
            first = reached[0]["env_steps"] if reached else None
            print(f"seed {seed}, {name}: {len(episodes)} episodes, mean length {BUDGET / len(episodes):.0f}, goal reached in {len(reached)}, first at step {first}")


if __name__ == "__main__":
    main()
