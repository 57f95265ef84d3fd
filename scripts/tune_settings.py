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

``--comparison`` (with ``--base rule``, no rules) runs the settings as a variant of the
comparison's ``falcon-auto`` instead (``compare_gym.run_one``: its budget, its grid of
evaluations at the step, 100 final episodes) and prints each seed's final return and steps
to threshold, and on the tabular tasks their exact values (``exact_returns.py``), then the
means and medians::

    python scripts/tune_settings.py taxi --comparison --set '{"exploration.epsilon_decay": 0.00019}' --seeds 100,101,102,103,104

``--label NAME --out FILE`` appends each run's record, named ``NAME``, to a runs file that
``baselines_table.py`` prints.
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


def run_comparison(name: str, overrides: Dict[str, Any], seeds: List[int], label: Optional[str] = None, out: Optional[pathlib.Path] = None) -> None:
    """The settings rule with ``overrides`` as a ``falcon-auto`` variant of the comparison,
    named ``label`` in the records appended to ``out`` (``compare_gym.py``'s runs file
    format, for ``baselines_table.py``)."""
    import statistics

    import exact_returns

    variant = label or "falcon-auto-tuning"
    if variant in compare_gym.FALCON_VARIANTS:
        raise SystemExit(f"--label {variant!r} is a variant of compare_gym.py already")
    nested: Dict[str, Dict[str, Any]] = {}
    for key, value in overrides.items():
        section, dot, entry = key.partition(".")
        if not dot:
            raise SystemExit(f"--comparison takes section.name keys, got {key!r}")
        nested.setdefault(section, {})[entry] = value
    compare_gym.FALCON_VARIANTS[variant] = (False, None)
    compare_gym.AUTO_OVERRIDES[variant] = nested
    task = compare_gym.TASKS[name]
    model = exact_returns.Model({"env_id": task.env_id, "make_kwargs": task.make_kwargs}) if name in exact_returns.DISCRETE else None
    never = float("inf")
    rows = []
    for seed in seeds:
        r = compare_gym.run_one(name, variant, seed, 20, 100)
        if out is not None:
            compare_gym.append_line(out, r)
        exact = [[steps, model.expected_return(policy)] for (steps, _), policy in zip(r["curve"], r["policies"])] if model else None
        rows.append((r["final"], r["steps_to_threshold"], exact and exact[-1][1], exact and compare_gym.steps_to(exact, task.threshold)))
        print(f"seed {seed}: final {r['final']:.4g}, steps to threshold {r['steps_to_threshold']}"
              + (f"; exact final {exact[-1][1]:.4f}, exact steps {rows[-1][3]}" if model else "") + f", {r['nodes']} nodes", flush=True)
    median = lambda xs: statistics.median(never if x is None else x for x in xs)  # noqa: E731
    print(f"mean final {statistics.fmean(r[0] for r in rows):.4g}, median steps {median(r[1] for r in rows)}"
          + (f"; exact: mean final {statistics.fmean(r[2] for r in rows):.4f}, median steps {median(r[3] for r in rows)}" if model else ""))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("task", choices=sorted(compare_gym.TASKS))
    p.add_argument("--base", choices=["task", "rule"], default="rule")
    p.add_argument("--rules", choices=["full", "partial", "wrong"], help="insert this rule set of the task")
    p.add_argument("--set", default="{}", help="overrides as JSON")
    p.add_argument("--seeds", default="100,101,102")
    p.add_argument("--budget", type=int)
    p.add_argument("--eval-episodes", type=int, default=20)
    p.add_argument("--comparison", action="store_true", help="run as a falcon-auto variant on the comparison's grid (see above)")
    p.add_argument("--label", help="with --comparison: the variant's name in the records (default falcon-auto-tuning)")
    p.add_argument("--out", type=pathlib.Path, help="with --comparison: append each run's record to this runs file")
    args = p.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    if any(s not in compare_gym.TUNING_SEEDS for s in seeds):
        raise SystemExit(f"tuning seeds are {list(compare_gym.TUNING_SEEDS)}")
    if args.comparison:
        if args.base != "rule" or args.rules or args.budget:
            raise SystemExit("--comparison runs the settings rule without rules, at the comparison's budget")
        run_comparison(args.task, json.loads(args.set), seeds, args.label, args.out)
        return
    if args.label or args.out:
        raise SystemExit("--label and --out go with --comparison")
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
