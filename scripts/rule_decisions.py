"""How often each inserted rule decides while a TD-FALCON variant of compare_gym.py learns.

    python scripts/rule_decisions.py cartpole falcon-auto-rules wrong --seeds 100,101
    python scripts/rule_decisions.py cartpole falcon-auto-rules-alternatives full

Trains the variant (its settings and budget as ``compare_gym.py`` runs it) with the task's
rule set and prints, every tenth of the budget, each rule's exploiting decisions so far (the
``selections`` of the refinement report). A rule whose count stops growing has lost its say.
Only the tuning seeds (``compare_gym.TUNING_SEEDS``) are accepted.
"""

from __future__ import annotations

import argparse

import compare_gym
import gym_tasks
import tdfalcon


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("task", choices=[n for n, t in compare_gym.TASKS.items() if t.rules])
    p.add_argument("variant", choices=[v for v, (rules, _) in compare_gym.FALCON_VARIANTS.items() if rules])
    p.add_argument("rule_set", choices=gym_tasks.RULE_SETS)
    p.add_argument("--seeds", default="100,101")
    args = p.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    if any(s not in compare_gym.TUNING_SEEDS for s in seeds):
        raise SystemExit(f"tuning seeds are {list(compare_gym.TUNING_SEEDS)}")
    task = compare_gym.TASKS[args.task]
    budget = compare_gym.falcon_budget(args.task, args.variant)
    for seed in seeds:
        env = task.make()
        agent, _ = compare_gym.falcon_agent(task, env, seed, budget, args.variant, args.rule_set)
        names = [r["rule"] for r in agent.refinement_report()]
        print(f"seed {seed}: steps, then the decisions of {', '.join(names)}")
        marks = [budget * k // 10 for k in range(1, 10)]

        def on_record(record):
            if record["kind"] == "episode" and marks and record["env_steps"] >= marks[0]:
                del marks[0]
                counts = [r["selections"] for r in agent.refinement_report()]
                print(f"  {record['env_steps']:>7} {' '.join(f'{c:>6}' for c in counts)}", flush=True)

        tdfalcon.train(agent, env, 10**9, eval_episodes=0, callbacks=[on_record], reward_scaling=task.scaling(), seed=seed, max_env_steps=budget, progress=False)
        counts = [r["selections"] for r in agent.refinement_report()]
        print(f"  {budget:>7} {' '.join(f'{c:>6}' for c in counts)}")


if __name__ == "__main__":
    main()
