"""TD-FALCON settings tried on the tuning seeds (docs/results/gymnasium-settings.md).

    python scripts/tune_settings.py cartpole --base rule --set '{"state.beta": 0.1}'
    python scripts/tune_settings.py cartpole --base task --set '{"selection": "per-action-evaluation"}' --seeds 100,101 --eval-episodes 10
    python scripts/tune_settings.py cartpole --base task --rules full --set '{"rule_choice_bonus": 1.0, "credit_deciding_node": "never", "rule_trust": true}' --seeds 100 --budget 20000 --eval-episodes 10

``--base task`` starts from the task's own settings (``examples/gym_tasks.py``; with
``--rules``, its rules settings), ``--base rule`` from :func:`tdfalcon.settings_for`.
``--set`` overrides them: a key ``section.name`` sets one entry of a section
(``"state.vigilance"``), any other key a keyword of ``agent_for`` as it stands. Each seed
trains for ``--budget`` steps (default: the task's; CartPole 100 000) and is evaluated
greedily for ``--eval-episodes`` episodes every tenth of the budget and at the end. Prints
one line per seed (the evaluations, the best, the final, the node count). Only the tuning
seeds (``compare_gym.TUNING_SEEDS``) are accepted.
"""

from __future__ import annotations

import argparse
import copy
import json
import pathlib
from typing import Any, Dict, List, Optional

import compare_gym
import tdfalcon


def settings(task, base: str, rules: bool, budget: int, overrides: Dict[str, Any]) -> Dict[str, Any]:
    """The base settings of ``task`` with ``overrides`` applied."""
    env = task.make()
    if base == "rule":
        out = tdfalcon.settings_for(env, budget, task.scaling())
    else:
        out = copy.deepcopy(task.rules_agent if rules else task.agent)
    for key, value in overrides.items():
        section, dot, name = key.partition(".")
        if dot:
            out[section] = dict(out.get(section, {}), **{name: value})
        else:
            out[key] = value
    return out


def run(task, agent_settings: Dict[str, Any], seed: int, budget: int, eval_episodes: int, rule_file: Optional[pathlib.Path]) -> Dict[str, Any]:
    env, eval_env = task.make(), task.make()
    agent = tdfalcon.agent_for(env, seed=seed, **agent_settings)
    if rule_file is not None:
        agent.insert_rules(rule_file, schema=env.schema)
    every = budget // 10
    curve: List[List[float]] = []
    due = [every]

    def on_record(record):
        if record["kind"] == "episode" and due[0] <= record["env_steps"] < budget:
            due[0] += every
            curve.append([record["env_steps"], tdfalcon.evaluate(agent, eval_env, eval_episodes, seed=seed)["mean_return"]])

    tdfalcon.train(agent, env, 10**9, eval_episodes=0, callbacks=[on_record], reward_scaling=task.scaling(), seed=seed, max_env_steps=budget, progress=False)
    curve.append([budget, tdfalcon.evaluate(agent, eval_env, eval_episodes, seed=seed)["mean_return"]])
    return dict(curve=curve, best=max(v for _, v in curve), final=curve[-1][1], nodes=agent.node_count)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("task", choices=sorted(compare_gym.TASKS))
    p.add_argument("--base", choices=["task", "rule"], default="rule")
    p.add_argument("--rules", choices=["full", "partial", "wrong"], help="insert this rule set of the task")
    p.add_argument("--set", default="{}", help="overrides as JSON")
    p.add_argument("--seeds", default="100,101,102")
    p.add_argument("--budget", type=int)
    p.add_argument("--eval-episodes", type=int, default=20)
    args = p.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    if any(s not in compare_gym.TUNING_SEEDS for s in seeds):
        raise SystemExit(f"tuning seeds are {list(compare_gym.TUNING_SEEDS)}")
    task = compare_gym.TASKS[args.task]
    budget = args.budget or compare_gym.AUTO_BUDGETS.get(args.task, task.steps)
    agent_settings = settings(task, args.base, args.rules is not None, budget, json.loads(args.set))
    rule_file = task.rule_file(args.rules) if args.rules else None
    for seed in seeds:
        r = run(task, agent_settings, seed, budget, args.eval_episodes, rule_file)
        points = ", ".join(f"{s}: {v:.4g}" for s, v in r["curve"])
        print(f"seed {seed}: best {r['best']:.4g}, final {r['final']:.4g}, {r['nodes']} nodes ({points})", flush=True)


if __name__ == "__main__":
    main()
