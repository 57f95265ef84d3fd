"""TD-FALCON (without rules, with rules) against baselines set up as their authors publish them.

    pip install -r scripts/requirements-compare.txt
    pip install --no-build-isolation ./crates/tdfalcon-py
    python scripts/compare_gym.py --out docs/gymnasium/baselines-runs.jsonl  # everything, seeds 0-9
    python scripts/compare_gym.py --tasks cartpole --algos dqn,ppo --seed-list 0
    python scripts/compare_gym.py --check-zoo PATH/TO/rl-baselines3-zoo  # the copies below

Algorithms (docs/results/gymnasium-baselines.md):

- ``falcon``, ``falcon-rules``, ``falcon-rules-keep``: TD-FALCON with the settings and
  budgets of ``crates/tdfalcon-py/examples/gym_tasks.py`` (docs/results/gymnasium.md); Taxi-v4
  (Gymnasium 1.4's Taxi; v3 is deprecated there) added here with the same settings rule as
  the other one-hot tasks, and no rule set. A rules run also records ``rules_alone``, the
  rule set's greedy return over ``--final-episodes`` episodes before any learning step; that
  evaluation is never counted as reaching the threshold.
- ``falcon-auto``: TD-FALCON without rules, its settings from :func:`tdfalcon.settings_for`
  (the same rule on every task: the task's spaces, reward scaling and budget).
- ``falcon-auto-untried``: ``falcon-auto`` with ``selection.untried_actions = "initial-q"``
  (:data:`AUTO_OVERRIDES`).
- ``falcon-auto-constant``: ``falcon-auto`` with the constant learning rate 0.5 of the
  ``default`` preset instead of the rule's per-node rate.
- ``falcon-auto-traces``: ``falcon-auto`` with eligibility traces, ``td.trace_decay = 0.5``.
- ``falcon-auto-watkins``: ``falcon-auto-traces`` with the traces cut at every action that
  was not an exploited decision (``td.trace_cut = "watkins"``, Watkins's Q(λ)).
- ``falcon-auto-replay``: ``falcon-auto`` with experience replay, ``tdfalcon.train(...,
  replay=1)``, and ``td.terminal_update = "td"`` (:data:`AUTO_TRAIN`); ``-replay-4`` four
  replays a step; ``-replay-direct`` replay with the rule's terminal update;
  ``-terminal-td`` the terminal update alone (the tuning runs, ``--tuning``).
- ``falcon-auto-split``: ``falcon-auto`` with state splitting (``split.statistic = 3``, which
  needs ``state.vigilance = 0`` and ``performance.coverage = 1``) and ``td.terminal_update =
  "td"``, on the tasks with numeric states (docs/results/gymnasium-settings.md, "State
  splitting"); ``-split-direct`` with the rule's terminal update.
- ``falcon-rules-trust``: ``falcon-rules-keep`` with rule trust labelled by each decision's
  TD error (``gym_tasks.RULES_TRUST``).
- ``falcon-auto-rules``: the rules inserted into ``falcon-auto``'s agent and kept under its
  per-action evaluation, with the same trust (``gym_tasks.RULES_OFFER``), and eligibility
  traces ``td.trace_decay = 0.5`` (chosen on the tuning seeds,
  docs/results/imperfect-knowledge.md).
- ``falcon-auto-rules-split``: the rules inserted into ``falcon-auto-split``'s agent, kept as
  ``falcon-auto-rules`` keeps them (no traces).
- ``falcon-auto-rules-alternatives``: ``falcon-auto-rules`` with the trust evidence
  ``"alternatives"`` (a decision refuted against the other actions' values) at margin 0.25.
- ``falcon-rules:partial``, ``falcon-rules-keep:wrong`` and so on: a rules variant with an
  imperfect rule set of the task (``gym_tasks.RULE_SETS``; CartPole and MountainCar have
  them), written ``examples/rules/<task>-<set>.rules``.
- ``dqn``, ``ppo``: Stable-Baselines3 with rl-baselines3-zoo's hyperparameters where the zoo
  has the task (:data:`ZOO`, copied from the zoo's ``hyperparams/*.yml`` at
  :data:`ZOO_COMMIT`; ``n_timesteps`` is the budget, ``n_envs`` and ``normalize`` build the
  vectorised environment the zoo builds). Elsewhere DQN takes the setting chosen by
  ``scripts/tune_baselines.py`` on the tuning seeds (:data:`TUNED`).
- ``qlearning`` (discrete tasks): tabular Q-learning, Q initialised to 0, ties between
  equal values broken uniformly at random (acting and evaluating), ε linear from 1 to 0.05
  over a fraction of the budget; learning rate and that fraction from :data:`TUNED`.

Every ``EVAL_EVERY[task]`` environment steps (the same grid for every algorithm of a task),
at that step, inside the training episode under way (``tdfalcon.train``'s
``eval_every_steps`` for TD-FALCON, SB3's callback, Q-learning's loop), the greedy policy is
evaluated for ``--eval-episodes`` episodes from fixed starts
(``seed + tdfalcon.training.EVAL_SEED_OFFSET + k``); after the budget, for
``--final-episodes``. "Steps to threshold" is the first evaluation after learning began at or
above the task's threshold. Each run appends one line to ``--out`` (a JSON-lines file): the curve,
final return, the algorithm's hyperparameters, where they come from, and package versions;
on a task with a ``Discrete`` observation space also ``policies``, the actions each
evaluation's greedy policy may take in each state (``scripts/exact_returns.py`` computes their
exact expected returns from the task's model). ``scripts/baselines_table.py`` makes the table
of it.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import pathlib
import platform
import sys
import time
from typing import Any, Callable, Dict, List, Optional, Tuple

import gymnasium as gym
import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "crates" / "tdfalcon-py" / "examples"))

import gym_tasks  # noqa: E402
import tdfalcon  # noqa: E402
from tdfalcon.rewards import DiscountedMinMax  # noqa: E402
from tdfalcon.training import EVAL_SEED_OFFSET  # noqa: E402

#: The rl-baselines3-zoo commit the entries of ZOO are copied from.
ZOO_COMMIT = "22e3ff2450fd92033f7f032915e1f64894a09584"

#: (algorithm, env id) -> the zoo's entry, as written in hyperparams/<algo>.yml (strings kept as
#: the zoo writes them: "lin_X" is a linear schedule from X to 0, policy_kwargs is evaluated).
ZOO: Dict[Tuple[str, str], Dict[str, Any]] = {
    ("dqn", "CartPole-v1"): {
        "n_timesteps": 5e4, "policy": "MlpPolicy", "learning_rate": 2.3e-3, "batch_size": 64,
        "buffer_size": 100000, "learning_starts": 1000, "gamma": 0.99, "target_update_interval": 10,
        "train_freq": 256, "gradient_steps": 128, "exploration_fraction": 0.16,
        "exploration_final_eps": 0.04, "policy_kwargs": "dict(net_arch=[256, 256])",
    },
    ("dqn", "MountainCar-v0"): {
        "n_timesteps": 1.2e5, "policy": "MlpPolicy", "learning_rate": 4e-3, "batch_size": 128,
        "buffer_size": 10000, "learning_starts": 1000, "gamma": 0.98, "target_update_interval": 600,
        "train_freq": 16, "gradient_steps": 8, "exploration_fraction": 0.2,
        "exploration_final_eps": 0.07, "policy_kwargs": "dict(net_arch=[256, 256])",
    },
    ("dqn", "Acrobot-v1"): {
        "n_timesteps": 1e5, "policy": "MlpPolicy", "learning_rate": 6.3e-4, "batch_size": 128,
        "buffer_size": 50000, "learning_starts": 0, "gamma": 0.99, "target_update_interval": 250,
        "train_freq": 4, "gradient_steps": -1, "exploration_fraction": 0.12,
        "exploration_final_eps": 0.1, "policy_kwargs": "dict(net_arch=[256, 256])",
    },
    ("ppo", "CartPole-v1"): {
        "n_envs": 8, "n_timesteps": 1e5, "policy": "MlpPolicy", "n_steps": 32, "batch_size": 256,
        "gae_lambda": 0.8, "gamma": 0.98, "n_epochs": 20, "ent_coef": 0.0,
        "learning_rate": "lin_0.001", "clip_range": "lin_0.2",
    },
}

#: The DQN settings tried on the tasks the zoo has no entry for (scripts/tune_baselines.py).
#: Each is a whole SB3 DQN configuration: SB3's defaults, and the zoo's entries for the small
#: discrete-action tasks (CartPole-v1; Acrobot-v1, the same as LunarLander-v3), with their
#: exploration stretched over half the budget as in tabular Q-learning's first schedule.
DQN_GRID: Dict[str, Dict[str, Any]] = {
    "sb3-default": {"policy": "MlpPolicy"},
    "zoo-cartpole": {k: v for k, v in ZOO[("dqn", "CartPole-v1")].items() if k != "n_timesteps"},
    "zoo-cartpole-explore-half": dict(
        {k: v for k, v in ZOO[("dqn", "CartPole-v1")].items() if k != "n_timesteps"},
        exploration_fraction=0.5, exploration_final_eps=0.05,
    ),
    "zoo-acrobot": {k: v for k, v in ZOO[("dqn", "Acrobot-v1")].items() if k != "n_timesteps"},
}


def zoo_dqn_space(count: int, seed: int = 0) -> Dict[str, Dict[str, Any]]:
    """``count`` DQN settings drawn from rl-baselines3-zoo's own search space for DQN
    (``sample_dqn_params`` in ``rl_zoo3/hyperparams_opt.py`` at :data:`ZOO_COMMIT`, converted
    as its ``convert_offpolicy_params`` does), independently and uniformly as Optuna's random
    sampler draws them, and as the first 10 trials of the zoo's default TPE sampler are drawn;
    what the space leaves out is SB3's default. Named ``zoo-space-NN``."""
    rng = np.random.default_rng(seed)

    def log_uniform(low: float, high: float) -> float:
        return float(np.exp(rng.uniform(np.log(low), np.log(high))))

    def log_int(low: int, high: int) -> int:
        # Optuna's integer on a log scale: uniform in log space over [low - 0.5, high + 0.5].
        return int(min(high, max(low, round(log_uniform(low - 0.5, high + 0.5)))))

    out: Dict[str, Dict[str, Any]] = {}
    for i in range(count):
        one_minus_gamma = log_uniform(0.0001, 0.03)
        batch_size_pow = int(rng.integers(2, 12))
        learning_rate = log_uniform(1e-5, 0.002)
        train_freq = int(rng.integers(1, 11))
        subsample_steps = int(rng.integers(1, min(train_freq, 8) + 1))
        exploration_final_eps = float(rng.uniform(0.0, 0.2))
        exploration_fraction = float(rng.uniform(0.0, 0.5))
        target_update_interval = log_int(1, 20000)
        net_arch = ["small", "medium", "big"][int(rng.integers(3))]
        out[f"zoo-space-{i:02d}"] = {
            "policy": "MlpPolicy", "gamma": 1 - one_minus_gamma, "batch_size": 2**batch_size_pow,
            "learning_rate": learning_rate, "train_freq": train_freq,
            "gradient_steps": max(train_freq // subsample_steps, 1),
            "exploration_final_eps": exploration_final_eps, "exploration_fraction": exploration_fraction,
            "target_update_interval": target_update_interval,
            "policy_kwargs": {"net_arch": {"small": [64, 64], "medium": [256, 256], "big": [400, 300]}[net_arch]},
        }
    return out


#: The zoo's search space, 16 draws (``scripts/tune_baselines.py --halving zoo-space``): with
#: the four settings above, 20 DQN settings tried, as many as TD-FALCON's settings rule was
#: chosen from on a discrete task (19-22).
DQN_SPACE: Dict[str, Dict[str, Any]] = zoo_dqn_space(16)

#: Every DQN setting by name.
DQN_SETTINGS: Dict[str, Dict[str, Any]] = {**DQN_GRID, **DQN_SPACE}

#: Tabular Q-learning settings tried (learning rate, fraction of the budget over which ε falls
#: from 1 to 0.05): 21 settings, as many as TD-FALCON's settings rule was chosen from on a
#: discrete task (6-9 settings and 13 learning-rate schedules,
#: docs/results/gymnasium-settings.md). "a0.1-f0.5" is the baseline docs/results/gymnasium.md
#: used before tuning.
QLEARNING_GRID: Dict[str, Dict[str, float]] = {
    f"a{a}-f{f}": {"alpha": a, "gamma": 0.99, "epsilon_start": 1.0, "epsilon_final": 0.05, "epsilon_fraction": f}
    for a in (0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 1.0)
    for f in (0.1, 0.25, 0.5)
}

#: The settings scripts/tune_baselines.py chose on the tuning seeds 100-104
#: (docs/gymnasium/baselines-tuning.jsonl): task -> {algorithm: setting name}.
TUNED: Dict[str, Dict[str, str]] = {
    "cliffwalking": {"qlearning": "a0.5-f0.1", "dqn": "zoo-space-05"},
    "frozenlake": {"qlearning": "a0.02-f0.25", "dqn": "zoo-acrobot"},
    "frozenlake-slippery": {"qlearning": "a0.1-f0.25", "dqn": "zoo-acrobot"},
    "taxi": {"qlearning": "a0.2-f0.1", "dqn": "zoo-acrobot"},
    "frozenlake8x8": {"qlearning": "a0.02-f0.5"},
}

#: Seeds reserved for tuning: never reported.
TUNING_SEEDS = range(100, 105)

TAXI = gym_tasks.Task(
    "Taxi-v4",
    {},
    dict(names=["State"], actions=["South", "North", "East", "West", "Pickup", "Dropoff"], action_name="Taxi"),
    lambda: DiscountedMinMax(-10.0, 20.0),
    gym_tasks.tabular(100_000),
    gym_tasks.tabular_rules(100_000),
    "",  # no rule set
    8.0,  # gymnasium.spec("Taxi-v4").reward_threshold
    100_000,
    True,
)
#: A check task outside the table of docs/results/gymnasium.md, for the settings rule
#: (docs/results/gymnasium-settings.md): Acrobot-v1 unchanged, its observation bounds the
#: space's, the continuous tasks' settings for ``falcon``, the zoo's DQN budget.
ACROBOT = gym_tasks.Task(
    "Acrobot-v1",
    {},
    dict(actions=["Left", "None", "Right"], action_name="Torque"),
    lambda: DiscountedMinMax(-1.0, 0.0),
    gym_tasks.CONTINUOUS,
    gym_tasks.CONTINUOUS_RULES,
    "",  # no rule set
    -100.0,  # gymnasium.spec("Acrobot-v1").reward_threshold
    100_000,
    False,
)
#: A second check task outside the table, discrete: FrozenLake-v1 on its 8 × 8 map, not
#: slippery (one reward, at the goal 14 moves from the start), the largest discrete budget of
#: the table.
FROZENLAKE8X8 = gym_tasks.Task(
    "FrozenLake-v1",
    {"map_name": "8x8", "is_slippery": False},
    dict(names=["Cell"], actions=["Left", "Down", "Right", "Up"], action_name="Move"),
    gym_tasks.Unit,
    gym_tasks.tabular(100_000),
    gym_tasks.tabular_rules(100_000),
    "",  # no rule set
    1.0,  # the optimum
    100_000,
    True,
)
TASKS: Dict[str, gym_tasks.Task] = dict(gym_tasks.TASKS, taxi=TAXI, acrobot=ACROBOT, frozenlake8x8=FROZENLAKE8X8)

#: Evaluation interval per task: the smallest budget of any algorithm on it / 20.
EVAL_EVERY = {
    "cartpole": 2_500,
    "mountaincar": 6_000,
    "cliffwalking": 2_500,
    "frozenlake": 1_000,
    "frozenlake-slippery": 5_000,
    "taxi": 5_000,
    "acrobot": 5_000,
    "frozenlake8x8": 5_000,
}

ALGOS = ["falcon", "falcon-rules", "falcon-rules-keep", "qlearning", "dqn", "ppo"]
#: TD-FALCON variants: (rules inserted, settings over the task's own). ``None`` for the
#: settings: those of :func:`tdfalcon.settings_for` (the task's spaces, scaling and budget)
#: instead of the task's.
FALCON_VARIANTS: Dict[str, Tuple[bool, Optional[Dict[str, Any]]]] = {
    "falcon": (False, {}),
    "falcon-auto": (False, None),
    "falcon-auto-untried": (False, None),
    "falcon-auto-constant": (False, None),
    "falcon-auto-traces": (False, None),
    "falcon-auto-watkins": (False, None),
    "falcon-auto-terminal-td": (False, None),
    "falcon-auto-replay": (False, None),
    "falcon-auto-replay-4": (False, None),
    "falcon-auto-replay-direct": (False, None),
    "falcon-auto-split": (False, None),
    "falcon-auto-split-direct": (False, None),
    "falcon-rules": (True, {}),
    "falcon-rules-keep": (True, gym_tasks.RULES_KEEP),
    "falcon-rules-refine": (True, gym_tasks.RULES_REFINE),
    "falcon-rules-trust": (True, gym_tasks.RULES_TRUST),
    "falcon-auto-rules": (True, None),
    "falcon-auto-rules-alternatives": (True, None),
    "falcon-auto-rules-split": (True, None),
}
#: State splitting and the settings it needs (docs/results/gymnasium-settings.md, "State
#: splitting").
SPLIT: Dict[str, Dict[str, Any]] = {"split": {"statistic": 3.0}, "state": {"vigilance": 0.0}, "performance": {"coverage": 1.0}}
#: Options on top of settings_for's, per variant whose settings are settings_for's:
#: ``falcon-auto-untried`` counts the actions no node answers for at the initial Q, with random
#: tie-breaking (docs/results/gymnasium-settings.md, "Outside the table: FrozenLake 8 × 8");
#: ``falcon-auto-constant`` has the preset's constant learning rate (ibid., "Per-node learning
#: rates").
AUTO_OVERRIDES: Dict[str, Dict[str, Dict[str, Any]]] = {
    "falcon-auto-untried": {"selection": {"untried_actions": "initial-q"}},
    "falcon-auto-constant": {"td": {"learning_rate_schedule": "constant", "learning_rate": 0.5}},
    "falcon-auto-traces": {"td": {"trace_decay": 0.5}},
    "falcon-auto-watkins": {"td": {"trace_decay": 0.5, "trace_cut": "watkins"}},
    "falcon-auto-terminal-td": {"td": {"terminal_update": "td"}},
    "falcon-auto-replay": {"td": {"terminal_update": "td"}},
    "falcon-auto-replay-4": {"td": {"terminal_update": "td"}},
    "falcon-auto-split": dict(SPLIT, td={"terminal_update": "td"}),
    "falcon-auto-split-direct": SPLIT,
    "falcon-auto-rules": dict(gym_tasks.RULES_OFFER, td={"trace_decay": 0.5}),
    "falcon-auto-rules-split": dict(gym_tasks.RULES_OFFER, **SPLIT, td={"terminal_update": "td"}),
    "falcon-auto-rules-alternatives": dict(
        gym_tasks.RULES_OFFER,
        td={"trace_decay": 0.5},
        trust=dict(gym_tasks.RULES_OFFER["trust"], evidence="alternatives", refutation_margin=0.25),
    ),
}
#: Options of ``tdfalcon.train`` per variant: experience replay, one or four stored
#: transitions learned again after every step (docs/results/gymnasium-settings.md,
#: "Experience replay"); ``-direct`` keeps the rule's terminal update.
AUTO_TRAIN: Dict[str, Dict[str, Any]] = {
    "falcon-auto-replay": {"replay": 1},
    "falcon-auto-replay-4": {"replay": 4},
    "falcon-auto-replay-direct": {"replay": 1},
}
#: Budgets of the settings_for variant where they differ from the task's: CartPole-v1's
#: 100 000 steps, within which the goal asks for 475 (the rule's ε schedule spans half the
#: budget).
AUTO_BUDGETS = {"cartpole": 100_000}


def versions() -> Dict[str, Optional[str]]:
    """Package versions of this run (None: not installed)."""
    out: Dict[str, Optional[str]] = {"python": platform.python_version(), "gymnasium": gym.__version__, "numpy": np.__version__, "tdfalcon": tdfalcon.__version__}
    for name, module in [("stable_baselines3", "stable_baselines3"), ("torch", "torch")]:
        try:
            out[name] = __import__(module).__version__
        except ImportError:
            out[name] = None
    return out


class Marks:
    """The evaluation grid: every ``every`` steps below ``budget``."""

    def __init__(self, every: int, budget: int) -> None:
        self.marks = list(range(every, budget, every))
        self.next = 0

    def due(self, steps: int) -> bool:
        if self.next < len(self.marks) and steps >= self.marks[self.next]:
            while self.next < len(self.marks) and steps >= self.marks[self.next]:
                self.next += 1
            return True
        return False


def greedy_eval(policy: Callable[[Any, Dict[str, Any], np.random.Generator], int], env: gym.Env, episodes: int, seed: int) -> float:
    """Mean return of ``policy(obs, info, rng)`` over ``episodes`` episodes from the fixed
    starts; ``rng`` is seeded for the episode alone (as ``tdfalcon.evaluate`` does)."""
    total = []
    for k in range(episodes):
        rng = np.random.default_rng((seed, k))
        obs, info = env.reset(seed=seed + EVAL_SEED_OFFSET + k)
        ret, done = 0.0, False
        while not done:
            obs, r, term, trunc, info = env.step(policy(obs, info, rng))
            ret += float(r)
            done = term or trunc
        total.append(ret)
    return float(np.mean(total))


def batched_eval(act: Callable[[np.ndarray], np.ndarray], env_fn: Callable[[], gym.Env], episodes: int, seed: int) -> float:
    """:func:`greedy_eval` for a deterministic batched policy ``act(observations) -> actions``:
    the episodes run side by side, one call per step for all of them."""
    envs = [env_fn() for _ in range(episodes)]
    obs = [e.reset(seed=seed + EVAL_SEED_OFFSET + k)[0] for k, e in enumerate(envs)]
    returns = np.zeros(episodes)
    live = list(range(episodes))
    while live:
        actions = act(np.stack([obs[i] for i in live]))
        still = []
        for i, a in zip(live, actions):
            obs[i], r, term, trunc, _ = envs[i].step(int(a))
            returns[i] += float(r)
            if not (term or trunc):
                still.append(i)
        live = still
    return float(returns.mean())


def random_argmax(values: np.ndarray, rng: np.random.Generator) -> int:
    """An index of the largest value, uniform among ties."""
    best = np.flatnonzero(values == values.max())
    return int(best[0] if best.size == 1 else best[rng.integers(best.size)])


# ----------------------------------------------------------------------------- FALCON


def falcon_algo(algo: str) -> Optional[Tuple[str, str]]:
    """``(variant, rule set)`` of a TD-FALCON algorithm name, ``VARIANT`` or
    ``VARIANT:RULE_SET`` (``falcon-rules-keep:partial``: :data:`gym_tasks.RULE_SETS`), or
    ``None`` for another algorithm."""
    variant, _, rule_set = algo.partition(":")
    if variant not in FALCON_VARIANTS:
        return None
    if rule_set and (not FALCON_VARIANTS[variant][0] or rule_set not in gym_tasks.RULE_SETS):
        raise SystemExit(f"{algo}: a rule set ({', '.join(gym_tasks.RULE_SETS)}) goes with a variant that has rules")
    return variant, rule_set or "full"


def falcon_budget(name: str, variant: str) -> int:
    """The training budget of a TD-FALCON variant on task ``name``: the settings rule's
    (:data:`AUTO_BUDGETS`) for a variant with settings_for's settings, else the task's."""
    task = TASKS[name]
    return AUTO_BUDGETS.get(name, task.steps) if FALCON_VARIANTS[variant][1] is None else task.steps


def falcon_agent(task: gym_tasks.Task, env, seed: int, budget: int, variant: str, rule_set: str = "full"):
    """A fresh agent of a TD-FALCON variant (with the task's rule set ``rule_set`` when the
    variant has rules) and the settings it was made with."""
    rules, extra = FALCON_VARIANTS[variant]
    if extra is None:
        settings = tdfalcon.settings_for(env, budget, task.scaling())
        for section, values in AUTO_OVERRIDES.get(variant, {}).items():
            settings[section] = dict(settings.get(section, {}), **values)
        agent = tdfalcon.agent_for(env, seed=seed, **settings)
        if rules:
            agent.insert_rules(task.rule_file(rule_set), schema=env.schema)
    else:
        settings = dict(task.rules_agent if rules else task.agent, **extra)
        agent = task.make_agent(env, seed, rules, extra, rule_set)
    return agent, settings


def falcon_policy(agent, env: tdfalcon.FalconObservation) -> List[List[int]]:
    """The actions ``tdfalcon.evaluate`` may take in each state of a ``Discrete`` observation
    space: the greedy one, or every feasible one (chosen uniformly) where no node answers."""
    base, n = env.unwrapped, agent.action_count
    table = []
    for s in range(env.env.observation_space.n):
        mask = np.asarray(base.action_mask(s), dtype=bool) if hasattr(base, "action_mask") else None
        a = agent.greedy(env.observation(s), mask)
        table.append([a] if a is not None else (np.flatnonzero(mask).tolist() if mask is not None and mask.any() else list(range(n))))
    return table


def run_falcon(task: gym_tasks.Task, seed: int, budget: int, every: int, eval_episodes: int, final_episodes: int, variant: str, rule_set: str = "full") -> Dict[str, Any]:
    env, eval_env = task.make(), task.make()
    rules, extra = FALCON_VARIANTS[variant]
    agent, settings = falcon_agent(task, env, seed, budget, variant, rule_set)
    out: Dict[str, Any] = {}
    if rules:
        out["rules_alone"] = tdfalcon.evaluate(agent, eval_env, final_episodes, seed=seed)["mean_return"]
    curve: List[List[float]] = []
    policies: List[List[List[int]]] = []
    tabular = isinstance(eval_env.env.observation_space, gym.spaces.Discrete)

    def on_record(record):
        # train's evaluations at every `every` steps, at the step (the end's is replaced below
        # by the final evaluation over final_episodes).
        if record["kind"] == "eval" and record["env_steps"] < budget:
            curve.append([record["env_steps"], record["mean_return"]])
            if tabular:
                policies.append(falcon_policy(agent, eval_env))

    start = time.perf_counter()
    train_options = AUTO_TRAIN.get(variant, {})
    tdfalcon.train(agent, env, 10**9, eval_every_steps=every, eval_episodes=eval_episodes, eval_env=eval_env, callbacks=[on_record],
                   reward_scaling=task.scaling(), seed=seed, max_env_steps=budget, progress=False, **train_options)
    seconds = time.perf_counter() - start
    curve.append([budget, tdfalcon.evaluate(agent, eval_env, final_episodes, seed=seed)["mean_return"]])
    if tabular:
        policies.append(falcon_policy(agent, eval_env))
    if tabular:
        out["policies"] = policies
    out.update(
        curve=curve, seconds=seconds, model_bytes=len(agent.to_bytes()), nodes=agent.node_count,
        hyperparams=dict(settings=settings, params=agent.params, reward_scaling=repr(task.scaling()), rules=task.rule_file(rule_set).name if rules else None,
                         **({"train": train_options} if train_options else {})),
        source=(
            "tdfalcon.settings_for (docs/results/gymnasium-settings.md)" + (f", with {AUTO_OVERRIDES[variant]}" if variant in AUTO_OVERRIDES else "")
            + (f", train {train_options}" if train_options else "") if extra is None
            else "crates/tdfalcon-py/examples/gym_tasks.py (docs/results/gymnasium.md)" if task is not TAXI
            else "scripts/compare_gym.py TAXI (gym_tasks.tabular)"
        ),
    )
    return out


# ----------------------------------------------------------------------------- Q-learning


def run_qlearning(make_env: Callable[[], gym.Env], seed: int, budget: int, every: int, eval_episodes: int, final_episodes: int, hp: Dict[str, Any]) -> Dict[str, Any]:
    """Tabular Q-learning on the environments ``make_env`` makes (a ``Discrete`` observation
    space), with the settings ``hp`` (as :data:`QLEARNING_GRID`'s), evaluated on the task's
    grid (:class:`Marks`, :func:`greedy_eval`). ``scripts/grid_q.py`` runs it on cells of a
    continuous task."""
    env = make_env()
    eval_env = make_env()
    n_s, n_a = env.observation_space.n, env.action_space.n
    q = np.zeros((n_s, n_a))
    rng = np.random.default_rng(seed)
    alpha, gamma = hp["alpha"], hp["gamma"]
    eps0, eps1, decay_steps = hp["epsilon_start"], hp["epsilon_final"], hp["epsilon_fraction"] * budget
    curve: List[List[float]] = []
    marks = Marks(every, budget)

    def policy(obs, info, eval_rng):
        return random_argmax(q[obs], eval_rng)

    policies: List[List[List[int]]] = []

    def evaluate(episodes: int, at: int) -> None:
        curve.append([at, greedy_eval(policy, eval_env, episodes, seed)])
        policies.append([np.flatnonzero(row == row.max()).tolist() for row in q])

    steps = 0
    start = time.perf_counter()
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    while steps < budget:
        eps = max(eps1, eps0 - (eps0 - eps1) * steps / decay_steps)
        a = int(rng.integers(n_a)) if rng.random() < eps else random_argmax(q[obs], rng)
        nxt, r, term, trunc, _ = env.step(a)
        steps += 1
        target = r if term else r + gamma * q[nxt].max()
        q[obs, a] += alpha * (target - q[obs, a])
        obs = nxt
        if steps < budget and marks.due(steps):
            evaluate(eval_episodes, steps)
        if term or trunc:
            obs, _ = env.reset()
    seconds = time.perf_counter() - start
    evaluate(final_episodes, budget)
    return dict(curve=curve, policies=policies, seconds=seconds, model_bytes=q.nbytes, hyperparams=dict(hp, q_init=0.0, tie_breaking="uniform random"))


# ----------------------------------------------------------------------------- SB3


def sb3_kwargs(entry: Dict[str, Any]) -> Tuple[Dict[str, Any], int, Any]:
    """The zoo's preprocessing of one hyperparameter entry: the model's keyword arguments,
    n_envs, and the normalize setting (False, or VecNormalize's keyword arguments)."""
    kwargs = dict(entry)
    kwargs.pop("n_timesteps", None)
    n_envs = int(kwargs.pop("n_envs", 1))
    normalize = kwargs.pop("normalize", False)
    for unsupported in ("env_wrapper", "frame_stack", "vec_env_wrapper", "callback"):
        if unsupported in kwargs:
            raise SystemExit(f"zoo entry uses {unsupported}, which compare_gym.py does not build")
    for key in ("learning_rate", "clip_range", "clip_range_vf"):
        if isinstance(kwargs.get(key), str):
            kind, initial = kwargs[key].split("_")
            if kind != "lin":
                raise SystemExit(f"unknown schedule {kwargs[key]!r} for {key}")
            kwargs[key] = (lambda x: lambda progress_remaining: progress_remaining * x)(float(initial))
    if isinstance(kwargs.get("policy_kwargs"), str):
        kwargs["policy_kwargs"] = eval(kwargs["policy_kwargs"], {"__builtins__": {}}, {"dict": dict})
    if isinstance(normalize, str):
        normalize = eval(normalize, {"__builtins__": {}}, {"dict": dict})
    if normalize is True:
        normalize = {}
    if isinstance(normalize, dict) and "gamma" in kwargs:
        normalize = dict(normalize, gamma=kwargs["gamma"])
    return kwargs, n_envs, normalize


def sb3_entry(algo: str, task_name: str, task: gym_tasks.Task) -> Tuple[Dict[str, Any], str, Optional[int]]:
    """(hyperparameter entry, its source, budget or None for the task's)."""
    if (algo, task.env_id) in ZOO:
        entry = ZOO[(algo, task.env_id)]
        return entry, f"rl-baselines3-zoo hyperparams/{algo}.yml @ {ZOO_COMMIT}", int(entry["n_timesteps"])
    if algo == "dqn" and task_name in TUNED and "dqn" in TUNED[task_name]:
        name = TUNED[task_name]["dqn"]
        return DQN_SETTINGS[name], f"tuned: {name} (scripts/tune_baselines.py)", None
    raise SystemExit(f"no {algo} setting for {task_name}: neither a zoo entry nor a tuned one")


def run_sb3(algo: str, task: gym_tasks.Task, seed: int, budget: int, every: int, eval_episodes: int, final_episodes: int, entry: Dict[str, Any], source: str) -> Dict[str, Any]:
    import torch
    from stable_baselines3 import DQN, PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(1)
    kwargs, n_envs, normalize = sb3_kwargs(entry)
    policy = kwargs.pop("policy")
    env_fn = lambda: gym.make(task.env_id, **task.make_kwargs)  # noqa: E731
    env = make_vec_env(env_fn, n_envs=n_envs, seed=seed)
    if normalize is not False:
        env = VecNormalize(env, **normalize)
    model = {"dqn": DQN, "ppo": PPO}[algo](policy, env, seed=seed, verbose=0, device="cpu", **kwargs)
    discrete_obs = isinstance(env.observation_space, gym.spaces.Discrete)

    policies: List[List[List[int]]] = []

    def evaluate(episodes: int) -> float:
        if discrete_obs:
            # The greedy action of every state at once (what predict(deterministic=True) gives).
            table = model.predict(np.arange(env.observation_space.n), deterministic=True)[0]
            policies.append([[int(a)] for a in table])
            return greedy_eval(lambda obs, info, rng: int(table[obs]), eval_env, episodes, seed)

        def act(obs):
            if normalize is not False:
                obs = env.normalize_obs(obs)
            return model.predict(obs, deterministic=True)[0]

        return batched_eval(act, env_fn, episodes, seed)

    eval_env = env_fn()
    curve: List[List[float]] = []
    marks = Marks(every, budget)

    class Evaluate(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps < budget and marks.due(self.num_timesteps):
                curve.append([self.num_timesteps, evaluate(eval_episodes)])
            return True

    start = time.perf_counter()
    model.learn(total_timesteps=budget, callback=Evaluate())
    seconds = time.perf_counter() - start
    curve.append([int(model.num_timesteps), evaluate(final_episodes)])
    net = model.q_net if algo == "dqn" else model.policy
    out = dict(
        curve=curve, seconds=seconds, model_bytes=4 * sum(p.numel() for p in net.parameters()),
        hyperparams=dict(entry, n_timesteps=budget, torch_threads=torch.get_num_threads()), source=source,
    )
    if discrete_obs:
        out["policies"] = policies
    return out


# ----------------------------------------------------------------------------- driver


def steps_to(curve: List[List[float]], threshold: float) -> Optional[int]:
    for steps, value in curve:
        if value >= threshold:
            return int(steps)
    return None


def run_one(name: str, algo: str, seed: int, eval_episodes: int, final_episodes: int, setting: Optional[str] = None, scale: float = 1.0) -> Dict[str, Any]:
    """One run of ``algo`` on task ``name``; ``setting`` picks a grid setting (tuning)."""
    task = TASKS[name]
    every = max(1, int(EVAL_EVERY[name] * scale))
    falcon = falcon_algo(algo)
    if falcon is not None:
        if FALCON_VARIANTS[falcon[0]][0] and not task.rules:
            raise SystemExit(f"{name} has no rule set")
        budget = max(1, int(falcon_budget(name, falcon[0]) * scale))
        result = run_falcon(task, seed, budget, every, eval_episodes, final_episodes, *falcon)
    elif algo == "qlearning":
        budget = max(1, int(task.steps * scale))
        chosen = setting or TUNED[name]["qlearning"]
        make_env = functools.partial(gym.make, task.env_id, **task.make_kwargs)
        result = run_qlearning(make_env, seed, budget, every, eval_episodes, final_episodes, dict(QLEARNING_GRID[chosen], setting=chosen))
        result["source"] = f"grid: {chosen}" if setting else f"tuned: {chosen} (scripts/tune_baselines.py)"
    elif algo in ("dqn", "ppo"):
        if setting is not None:
            entry, source, zoo_budget = DQN_SETTINGS[setting], f"grid: {setting}", None
        else:
            entry, source, zoo_budget = sb3_entry(algo, name, task)
        budget = max(1, int((zoo_budget or task.steps) * scale))
        result = run_sb3(algo, task, seed, budget, every, eval_episodes, final_episodes, entry, source)
        result["hyperparams"]["setting"] = setting or TUNED.get(name, {}).get(algo)
    else:
        raise SystemExit(f"unknown algorithm {algo} (expected {', '.join(ALGOS)})")
    curve = result["curve"]
    return dict(
        task=name, env_id=task.env_id, make_kwargs=task.make_kwargs, algo=algo, seed=seed, budget=budget,
        eval_every=every, eval_episodes=eval_episodes, final_episodes=final_episodes,
        final=curve[-1][1], steps_to_threshold=steps_to(curve, task.threshold), threshold=task.threshold,
        **result, versions=versions(),
    )


def done_runs(path: pathlib.Path) -> set:
    """(task, algorithm, seed) of the runs in ``path``, read afresh: several processes may
    share the file, each skipping what another has done."""
    if not path.exists():
        return set()
    return {(r["task"], r["algo"], r["seed"]) for r in map(json.loads, path.read_text().splitlines())}


def append_line(path: pathlib.Path, record: Dict[str, Any]) -> None:
    """Append one JSON line in a single write, so that processes can share the file."""
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, (json.dumps(record) + "\n").encode())
    finally:
        os.close(fd)


def check_zoo(path: pathlib.Path) -> None:
    """Compare :data:`ZOO` with the zoo checkout's hyperparameter files."""
    import yaml

    bad = 0
    for (algo, env_id), entry in ZOO.items():
        theirs = yaml.safe_load((path / "hyperparams" / f"{algo}.yml").read_text())[env_id]
        if theirs != entry:
            bad += 1
            print(f"{algo} {env_id}: differs\n  zoo:  {theirs}\n  here: {entry}")
    print(f"{len(ZOO) - bad} of {len(ZOO)} entries match {path}")
    if bad:
        raise SystemExit(1)


def applicable(name: str, algo: str) -> bool:
    task = TASKS[name]
    if algo == "qlearning":
        return task.discrete
    if algo == "ppo":
        return (algo, task.env_id) in ZOO
    if algo == "dqn":
        return (algo, task.env_id) in ZOO or "dqn" in TUNED.get(name, {})
    falcon = falcon_algo(algo)
    if falcon is not None and "split" in falcon[0] and task.discrete:
        # Splitting cuts numeric attributes: the one-hot tasks have none.
        return False
    if falcon is not None and FALCON_VARIANTS[falcon[0]][0]:
        return bool(task.rules) and task.rule_file(falcon[1]).exists()
    return True


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tasks", default=",".join(TASKS))
    p.add_argument("--algos", default=",".join(ALGOS))
    p.add_argument("--seeds", type=int, default=10, help="seeds 0..N-1")
    p.add_argument("--seed-list", help="comma-separated seeds instead of 0..N-1")
    p.add_argument("--scale", type=float, default=1.0, help="fraction of each budget and evaluation interval (smoke tests)")
    p.add_argument("--eval-episodes", type=int, default=20)
    p.add_argument("--final-episodes", type=int, default=100)
    p.add_argument("--out", type=pathlib.Path, default=pathlib.Path("baselines-runs.jsonl"), help="the runs file (appended to; runs already in it are skipped); a folder: its runs.jsonl")
    p.add_argument("--check-zoo", type=pathlib.Path, help="compare the zoo entries with this rl-baselines3-zoo checkout and exit")
    p.add_argument("--tuning", action="store_true", help="run tuning seeds (--seed-list among 100-104) instead of reported ones")
    args = p.parse_args()
    if args.check_zoo:
        check_zoo(args.check_zoo)
        return
    seeds = [int(s) for s in args.seed_list.split(",")] if args.seed_list else list(range(args.seeds))
    if args.tuning:
        others = [s for s in seeds if s not in TUNING_SEEDS]
        if not args.seed_list or others:
            raise SystemExit(f"--tuning runs tuning seeds only: give --seed-list among {list(TUNING_SEEDS)}")
    else:
        reported = [s for s in seeds if s in TUNING_SEEDS]
        if reported:
            raise SystemExit(f"seeds {reported} are tuning seeds (scripts/tune_baselines.py, --tuning); report others")
    runs_path = args.out / "runs.jsonl" if args.out.is_dir() else args.out
    for name in args.tasks.split(","):
        for algo in args.algos.split(","):
            if not applicable(name, algo):
                continue
            for seed in seeds:
                if (name, algo, seed) in done_runs(runs_path):
                    continue
                record = run_one(name, algo, seed, args.eval_episodes, args.final_episodes, scale=args.scale)
                append_line(runs_path, record)
                print(f"{name:20} {algo:18} seed {seed}: final {record['final']:.3f}, to threshold {record['steps_to_threshold']}, {record['seconds']:.1f} s", flush=True)


if __name__ == "__main__":
    main()
