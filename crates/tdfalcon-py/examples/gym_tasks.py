"""TD-FALCON on Gymnasium tasks, without rules and with a short rule set (docs/results/gymnasium.md).

    python examples/gym_tasks.py cartpole --rules --episodes 300
    python examples/gym_tasks.py frozenlake-slippery --steps 20000 --seed 3

Each task below says how its observations are named and bounded, how its rewards reach
[0, 1], which agent settings it uses and what return counts as solved. The rule files are in
``examples/rules/``. ``scripts/compare_gym.py`` imports these definitions.
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import time
from typing import Any, Callable, Dict, Optional

import gymnasium as gym

import tdfalcon
from tdfalcon.rewards import DiscountedMinMax, RewardScaling, Unit

RULES = pathlib.Path(__file__).resolve().parent / "rules"

#: A task's rule sets: the full set, and imperfect variants of it written beside it where a
#: task has them (``cartpole-partial.rules`` and so on; docs/results/gymnasium.md,
#: "Imperfect rules"): ``partial`` keeps some of the rules and leaves the states of the others
#: uncovered, ``wrong`` reverses the action of one rule.
RULE_SETS = ("full", "partial", "wrong")


@dataclasses.dataclass
class Task:
    """One Gymnasium task set up for TD-FALCON."""

    env_id: str
    make_kwargs: Dict[str, Any]
    wrap: Dict[str, Any]
    scaling: Callable[[], RewardScaling]
    agent: Dict[str, Any]
    rules_agent: Dict[str, Any]
    rules: str
    threshold: float
    steps: int
    discrete: bool

    def make(self) -> tdfalcon.FalconObservation:
        return tdfalcon.FalconObservation(gym.make(self.env_id, **self.make_kwargs), **self.wrap)

    def rule_file(self, rule_set: str = "full") -> pathlib.Path:
        """The file of one of the task's rule sets: ``"full"`` (:attr:`rules`) or an imperfect
        variant beside it, ``"partial"`` or ``"wrong"`` (:data:`RULE_SETS`)."""
        if rule_set not in RULE_SETS:
            raise ValueError(f"unknown rule set {rule_set!r} (expected one of {', '.join(RULE_SETS)})")
        if rule_set == "full":
            return RULES / self.rules
        return RULES / f"{pathlib.Path(self.rules).stem}-{rule_set}.rules"

    def make_agent(self, env, seed: int, rules: bool, extra: Optional[Dict[str, Any]] = None, rule_set: str = "full"):
        """The task's agent (with its rule set ``rule_set`` when ``rules``); ``extra``
        overrides settings on top of the task's (e.g. :data:`RULES_KEEP`)."""
        settings = dict(self.rules_agent if rules else self.agent, **(extra or {}))
        agent = tdfalcon.agent_for(env, seed=seed, **settings)
        if rules:
            agent.insert_rules(self.rule_file(rule_set), schema=env.schema)
        return agent


# Fine state nodes for continuous observations (the minefield's vigilance 0.2 lumps them into
# a handful), a slower epsilon decay, and for rules no state performance vigilance: a rule's
# box leaves most attributes open, so it matches a state's vector only partly and would never
# answer at the baseline vigilance (it still answers only where its box covers the state).
CONTINUOUS = dict(state={"vigilance": 0.85}, discount=0.9, epsilon_decay=0.0001)
CONTINUOUS_RULES = dict(CONTINUOUS, performance_vigilance_state=0.0)


# Keeping inserted rules while learning (docs/results/gymnasium.md, "Keeping the rules"). Without
# these, the small specific nodes that learning commits out-compete the broad rule boxes in
# direct code access (every Q is near 1, so the choice function's preference for specific
# templates decides), and on CartPole and MountainCar learning destroys what the rules knew.
#: A rule node that answers for the state decides over every learned node. No credit of the
#: deciding node: with it, the first failure a broad rule decides (every box that covers half
#: of CartPole's states holds states past saving) sets the rule's Q to the terminal target and
#: silences it for good.
RULES_KEEP = dict(rule_choice_bonus=1.0, credit_deciding_node="never")
#: RULES_KEEP, and a rule node whose antecedent holds also learns the transitions of its
#: action (its Q is refined) with its box kept as inserted.
RULES_REFINE = dict(RULES_KEEP, rule_learning_match="constrained", rule_state_learning_rate=0.0)
#: RULES_KEEP with rule trust labelled by each decision's TD error (docs/results/imperfect-knowledge.md,
#: "Evidence without a success signal"): a rule whose decisions are followed by TD targets far
#: below its Q (a failure right after it) loses its say; the outcome labels of the minefield
#: would count every CartPole episode as a failure.
RULES_TRUST = dict(RULES_KEEP, trust={"rule_trust": True, "evidence": "td-error"})
#: Rules kept under per-action evaluation (the settings of ``tdfalcon.settings_for``): a trusted
#: rule answers where its antecedent holds and its action is taken there (its Q plus the choice
#: bonus of 1 exceeds every action's), and learning decides everywhere else; trust as in
#: RULES_TRUST.
RULES_OFFER = dict(
    knowledge={"rule_choice_bonus": 1.0, "rule_match": "constrained"},
    learning={"credit_deciding_node": "never"},
    trust={"rule_trust": True, "evidence": "td-error"},
)


def tabular(steps: int) -> Dict[str, Any]:
    """One-hot cells: every cell its own node (vigilance 1); every node may answer whatever
    its Q (no reward performance vigilance: with the default 0.5 a cell whose value has
    fallen below 0.5 would never be chosen again); and the tabular Q-learning baseline's
    discount and exploration, epsilon from 1 to 0.05 linearly over the first half of the
    budget."""
    return dict(
        state={"vigilance": 1.0},
        performance_vigilance_reward=0.0,
        discount=0.99,
        epsilon_start=1.0,
        epsilon_floor=0.05,
        epsilon_decay=0.95 / (0.5 * steps),
    )


def tabular_rules(steps: int) -> Dict[str, Any]:
    return dict(tabular(steps), performance_vigilance_state=0.0)


CELLS4x12 = {"Cell": [f"c{i}" for i in range(48)]}
CELLS4x4 = {"Cell": [f"c{i}" for i in range(16)]}

TASKS: Dict[str, Task] = {
    "cartpole": Task(
        "CartPole-v1",
        {},
        dict(
            names=["CartPosition", "CartVelocity", "PoleAngle", "PoleAngularVelocity"],
            bounds={"CartPosition": (-2.4, 2.4), "CartVelocity": (-3.0, 3.0), "PoleAngle": (-0.21, 0.21), "PoleAngularVelocity": (-3.5, 3.5)},
            actions=["Left", "Right"],
            action_name="Push",
        ),
        lambda: DiscountedMinMax(0.0, 1.0),
        CONTINUOUS,
        CONTINUOUS_RULES,
        "cartpole.rules",
        475.0,
        200_000,
        False,
    ),
    "mountaincar": Task(
        "MountainCar-v0",
        {},
        dict(names=["Position", "Velocity"], actions=["Left", "Coast", "Right"], action_name="Accelerate"),
        lambda: DiscountedMinMax(-1.0, 0.0),
        dict(CONTINUOUS, discount=0.98),
        dict(CONTINUOUS_RULES, discount=0.98),
        "mountaincar.rules",
        -110.0,
        120_000,
        False,
    ),
    "cliffwalking": Task(
        "CliffWalking-v1",
        # The task has no time limit; a greedy policy that loops would never end an episode.
        {"max_episode_steps": 200},
        dict(names=["Cell"], values=CELLS4x12, actions=["Up", "Right", "Down", "Left"], action_name="Move"),
        lambda: DiscountedMinMax(-100.0, 0.0),
        tabular(50_000),
        tabular_rules(50_000),
        "cliffwalking.rules",
        -13.0,
        50_000,
        True,
    ),
    "frozenlake": Task(
        "FrozenLake-v1",
        {"is_slippery": False},
        dict(names=["Cell"], values=CELLS4x4, actions=["Left", "Down", "Right", "Up"], action_name="Move"),
        Unit,
        tabular(20_000),
        tabular_rules(20_000),
        "frozenlake.rules",
        1.0,
        20_000,
        True,
    ),
    "frozenlake-slippery": Task(
        "FrozenLake-v1",
        {"is_slippery": True},
        dict(names=["Cell"], values=CELLS4x4, actions=["Left", "Down", "Right", "Up"], action_name="Move"),
        Unit,
        tabular(100_000),
        tabular_rules(100_000),
        "frozenlake-slippery.rules",
        0.7,
        100_000,
        True,
    ),
}


def run(task: Task, seed: int, rules: bool, steps: Optional[int] = None, eval_every: int = 20, eval_episodes: int = 20, progress: bool = True, episodes: int = 10**9, extra: Optional[Dict[str, Any]] = None, rule_set: str = "full"):
    """Train one agent; returns (agent, history, seconds)."""
    env = task.make()
    agent = task.make_agent(env, seed, rules, extra, rule_set)
    start = time.perf_counter()
    history = tdfalcon.train(
        agent,
        env,
        episodes,
        eval_every=eval_every,
        eval_episodes=eval_episodes,
        reward_scaling=task.scaling(),
        seed=seed,
        max_env_steps=steps or task.steps,
        progress=progress,
    )
    return agent, history, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("task", choices=sorted(TASKS))
    parser.add_argument("--rules", action="store_true", help="insert the task's rule set first")
    parser.add_argument("--rule-set", choices=RULE_SETS, default="full", help="with --rules: the full set or an imperfect variant of it (cartpole and mountaincar)")
    parser.add_argument("--keep", choices=["keep", "refine"], help="with --rules: keep the rules while learning (RULES_KEEP) or keep and refine them (RULES_REFINE)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, help="training env steps (default: the task's budget)")
    parser.add_argument("--episodes", type=int, default=10**9, help="at most this many training episodes")
    parser.add_argument("--eval-every", type=int, default=20)
    parser.add_argument("--eval-episodes", type=int, default=20)
    args = parser.parse_args()
    task = TASKS[args.task]
    extra = {"keep": RULES_KEEP, "refine": RULES_REFINE}.get(args.keep) if args.rules else None
    env = task.make()
    print(env.schema)
    if args.rules:
        probe = task.make_agent(env, args.seed, True, extra, args.rule_set)
        print(f"rules inserted: {probe.node_count} nodes; greedy before training:", tdfalcon.evaluate(probe, env, args.eval_episodes, seed=args.seed)["mean_return"])
    agent, history, seconds = run(task, args.seed, args.rules, args.steps, args.eval_every, args.eval_episodes, episodes=args.episodes, extra=extra, rule_set=args.rule_set)
    for e in history.evaluations[-5:]:
        print(f"after {e['env_steps']:>7} steps ({e['episode']} episodes): greedy return {e['mean_return']:.3f}, {e['nodes']} nodes")
    print(f"{history.env_steps} steps in {seconds:.1f} s; {agent.node_count} nodes; threshold {task.threshold}")


if __name__ == "__main__":
    main()
