"""Who decides on CartPole once learning starts: the rule nodes or the nodes learning commits?

    python scripts/diagnose_cartpole_rules.py --seeds 10 --steps 10000
    python scripts/diagnose_cartpole_rules.py --seeds 3 --set '{"rule_choice_bonus": 1.0}'

Trains the CartPole-v1 agent of ``crates/tdfalcon-py/examples/gym_tasks.py`` with its rule set
(and the settings of ``--set`` on top), by the loop ``tdfalcon.train`` runs (act in the next
state, then learn the transition with the node that decided it, as ``learn`` reports), and at
each checkpoint runs 10 greedy episodes on a copy of the agent (epsilon 0, so the copy's random
draws never touch the trained agent), recording for every greedy step which node decided
(rule or learned, by ``provenance``), whether a learned node's action agrees with what the rules
alone would do in that state, and the Q of the deciding learned nodes. Also counts the
learning presentations each kind of node took. Prints one line per seed and checkpoint
(docs/results/gymnasium.md, "Keeping the rules").
"""

from __future__ import annotations

import argparse
import collections
import json
import pathlib
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent / "crates" / "tdfalcon-py" / "examples"))

import gym_tasks  # noqa: E402
import tdfalcon  # noqa: E402
from tdfalcon.training import EVAL_SEED_OFFSET  # noqa: E402


def greedy_trace(agent, rules_only, env, episodes, seed):
    """Greedy episodes of a copy of ``agent``: mean return and who decided."""
    a = agent.copy()
    a.epsilon = 0.0
    returns, who, learned_q = [], collections.Counter(), []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + EVAL_SEED_OFFSET + k)
        total = 0.0
        while True:
            action, d = a.act(obs, None, return_info=True)
            if d["node"] is None:
                who["none"] += 1
            else:
                kind = a.provenance(d["node"])[0]
                who[kind] += 1
                if kind == "learned":
                    learned_q.append(a.node_q(d["node"]))
                    rule_action = rules_only.greedy(obs)
                    if rule_action is not None:
                        who["agree" if rule_action == action else "disagree"] += 1
            obs, r, term, trunc, _ = env.step(action)
            total += float(r)
            if term or trunc:
                break
        returns.append(total)
    return float(np.mean(returns)), who, learned_q


def run(seed, steps, settings, checkpoints):
    task = gym_tasks.TASKS["cartpole"]
    env, eval_env = task.make(), task.make()
    agent = task.make_agent(env, seed, True, settings)
    rules_only = agent.copy()
    scale = tdfalcon.rewards.scaling_for(task.scaling(), float(agent.params["td"]["discount"]))
    took = collections.Counter()
    marks = sorted(checkpoints)
    env_steps = 0

    def report():
        ret, who, learned_q = greedy_trace(agent, rules_only, eval_env, 10, seed)
        decided = who["rule"] + who["learned"] + who["none"]
        judged = who["agree"] + who["disagree"]
        rules = [n for n in range(agent.node_count) if agent.provenance(n)[0] == "rule"]
        print(json.dumps(dict(
            seed=seed, steps=env_steps, greedy_return=round(ret, 1), nodes=agent.node_count,
            learned_decides=round(who["learned"] / max(decided, 1), 3),
            learned_agrees_with_rules=round(who["agree"] / judged, 3) if judged else None,
            deciding_learned_q=[round(min(learned_q), 3), round(float(np.mean(learned_q)), 3)] if learned_q else None,
            rule_q=[round(agent.node_q(n), 3) for n in rules],
            rule_boxes_unchanged=all(list(agent.weights(n, 0)) == list(rules_only.weights(n, 0)) for n in rules),
            presentations=dict(took),
        )), flush=True)

    if marks and marks[0] == 0:
        report()
        marks.pop(0)
    obs, _ = env.reset(seed=seed)
    while env_steps < steps:
        action, how = agent.act(obs, return_info=True)
        while True:
            nxt, r, term, trunc, _ = env.step(action)
            env_steps += 1
            done = term or trunc or env_steps >= steps
            nxt_action, nxt_how = (None, None) if done else agent.act(nxt, return_info=True)
            rep = agent.learn(obs, action, scale(float(r), bool(term)), nxt, bool(term), next_action=nxt_action,
                              decided_by=how["node"])
            took[agent.provenance(rep["node"])[0] + (" (committed)" if rep["committed"] else "")] += 1
            while marks and env_steps >= marks[0]:
                marks.pop(0)
                report()
            if done:
                break
            obs, action, how = nxt, nxt_action, nxt_how
        agent.end_trial()
        obs, _ = env.reset()


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--steps", type=int, default=10_000)
    p.add_argument("--checkpoints", default="0,1000,10000")
    p.add_argument("--set", default="{}", help="agent settings (JSON) on top of the task's, e.g. gym_tasks.RULES_KEEP")
    args = p.parse_args()
    for seed in range(args.seeds):
        run(seed, args.steps, json.loads(args.set), [int(c) for c in args.checkpoints.split(",")])


if __name__ == "__main__":
    main()
