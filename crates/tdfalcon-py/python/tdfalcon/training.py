"""Training and greedy evaluation of a TD-FALCON agent on any Gymnasium environment.

:func:`train` runs learning episodes (epsilon-greedy, every transition learned), evaluates the
greedy policy every ``eval_every`` episodes, and returns a :class:`History` that loads into
pandas. :func:`evaluate` runs the greedy evaluation alone.

:func:`train` also drives a ``gymnasium.vector.VectorEnv`` (one library call per vector
step for all its copies).

Evaluation draws no random number from the agent and learns nothing: actions come from
``agent.greedy`` (the arg-max over the feasible actions, ties to the first); where no node
answers (an empty network, or a state no node covers), the action is drawn uniformly among the
feasible ones from a generator seeded for that evaluation episode alone
(``numpy.random.default_rng((seed, k))``), so the agent's own random stream, and therefore
training, is the same whether or not it is evaluated.
"""

from __future__ import annotations

import copy
import dataclasses
import time
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import gymnasium as gym
import numpy as np

from . import _tdfalcon
from .rewards import DiscountedMinMax, MinMax, RewardScaling, RunningMinMax, Unit, scaling_for
from .spaces import FalconObservation, SpaceEncoder

__all__ = ["History", "train", "evaluate", "agent_for", "settings_for", "EVAL_SEED_OFFSET", "EVAL_MAX_STEPS"]

VectorEnv = gym.vector.VectorEnv

#: Evaluation episode ``k`` resets the environment with ``seed + EVAL_SEED_OFFSET + k``, so
#: that every evaluation sees the same starts and none is a training start.
EVAL_SEED_OFFSET = 1_000_003

#: The longest evaluation episode by default: a greedy policy can loop for ever in an
#: environment without a time limit, so an evaluation episode is truncated after this many
#: steps unless told otherwise (``evaluate(max_steps=...)``, ``train(max_episode_steps=...)``).
EVAL_MAX_STEPS = 100_000

Callback = Callable[[Dict[str, Any]], Optional[bool]]


def agent_for(schema_or_env: Any, preset: str = "default", *, seed: int = 0, **overrides: Any) -> "_tdfalcon.TDFalcon":
    """A :class:`tdfalcon.TDFalcon` sized for a :class:`tdfalcon.Schema` (or a wrapped
    environment's ``schema``): ``state_width`` and ``actions`` from it, the rest as
    ``TDFalcon(preset, seed=seed, **overrides)``."""
    schema = getattr(schema_or_env, "schema", schema_or_env)
    if not isinstance(schema, _tdfalcon.Schema):
        raise TypeError(f"expected a tdfalcon.Schema or an environment with one, got {type(schema_or_env).__name__}")
    return _tdfalcon.TDFalcon(preset, state_width=schema.state_width, actions=schema.action_count, seed=seed, **overrides)


def settings_for(schema_or_env: Any, budget: int, reward_scaling: Optional[RewardScaling] = None) -> Dict[str, Any]:
    """One settings rule for any task: the keyword arguments of :func:`agent_for` derived from
    the task's observations, its reward scaling and the training budget, with no per-task
    tuning (docs/results/gymnasium-settings.md measures it on every task of the Gymnasium
    table).

    - **Q-learning over the nodes.** Per-action evaluation with the action vigilance 1,
      overwrite reward learning and no reward vigilance: each node holds one state box, one
      action and one Q, which the learning presentation that resonates with ``(S, a)`` sets to
      the Q-learning target, so ``Q(s, a)`` is read from the node that learned it.
    - **State vigilance** 1 when every state attribute is categorical (one node per cell and
      action: a Q table), 0.9 otherwise.
    - **Initial Q**: the scaled value of a zero return, ``u(0)`` of the reward scaling (0 for
      :class:`~tdfalcon.rewards.Unit`), as a Q table initialised to 0.
    - **Learning rate** per node (``td.learning_rate_schedule = "sign-changes"``, Kesten's
      rule): 1 while a node's TD errors keep their sign, falling as 1/n with their sign
      changes to a floor of 0.1, so values travel at full speed where targets are consistent
      and are averaged where outcomes are noisy.
    - **Discount** 0.99; **ε** from 1 to 0.05, linearly over the first half of ``budget``
      environment steps.

    Args:
        schema_or_env: a :class:`tdfalcon.Schema` or an environment with one (a
            :class:`FalconObservation`).
        budget: the training environment steps (a positive integer).
        reward_scaling: the scaling :func:`train` will get (``None``: rewards already in
            [0, 1]); :class:`~tdfalcon.rewards.MinMax` and its discounted form must have 0
            within their bounds, and :class:`~tdfalcon.rewards.RunningMinMax`, whose bounds are
            not known before training, is refused.
    """
    schema = getattr(schema_or_env, "schema", schema_or_env)
    if not isinstance(schema, _tdfalcon.Schema):
        raise TypeError(f"expected a tdfalcon.Schema or an environment with one, got {type(schema_or_env).__name__}")
    budget = _count(budget, "budget", 1)
    categorical = all(a["kind"] == "categorical" for a in schema.state_attributes)
    return dict(
        selection={"mode": "per-action-evaluation", "per_action_action_vigilance": 1.0},
        learning={"reward_learning": "overwrite"},
        reward={"vigilance": 0.0},
        state={"vigilance": 1.0 if categorical else 0.9},
        td={
            "discount": 0.99,
            "initial_q": _zero_return(reward_scaling),
            "learning_rate_schedule": "sign-changes",
            "learning_rate": 0.1,
        },
        exploration={"epsilon_start": 1.0, "epsilon_floor": 0.05, "epsilon_decay": 0.95 / (0.5 * budget)},
    )


def _zero_return(scaling: Optional[RewardScaling]) -> float:
    """``u(0)``: the Q a zero return scales to."""
    if scaling is None or isinstance(scaling, Unit):
        return 0.0
    if isinstance(scaling, RunningMinMax) or not isinstance(scaling, MinMax):
        raise ValueError(f"settings_for needs a reward scaling with declared bounds (Unit, MinMax, DiscountedMinMax), got {scaling!r}")
    if not scaling.low <= 0.0 <= scaling.high:
        raise ValueError(f"settings_for: a zero return is outside the scaling's bounds [{scaling.low}, {scaling.high}]")
    return scaling.unit(0.0)


@dataclasses.dataclass
class History:
    """What :func:`train` did: one record per training episode and one per evaluation.

    ``episodes``: ``{"episode", "env_steps", "return", "length", "success", "terminated",
    "truncated", "nodes", "epsilon", "clipped", "seconds"}`` (``return`` is the raw,
    unscaled return; ``success`` is ``None`` when the environment reports none; ``env_steps``
    counts training steps up to the episode's end; ``seconds`` is wall time since the start).

    ``evaluations``: ``{"episode", "env_steps", "mean_return", "std_return", "mean_length",
    "success_rate", "nodes", "returns", "no_node_steps"}``, after ``episode`` training episodes
    (``no_node_steps``: greedy steps where no node answered and the fallback chose).
    """

    episodes: List[Dict[str, Any]] = dataclasses.field(default_factory=list)
    evaluations: List[Dict[str, Any]] = dataclasses.field(default_factory=list)

    def to_frame(self):
        """The training episodes as a ``pandas.DataFrame`` (pandas is needed for this only)."""
        import pandas as pd

        return pd.DataFrame.from_records(self.episodes)

    def eval_frame(self):
        """The evaluations as a ``pandas.DataFrame``."""
        import pandas as pd

        return pd.DataFrame.from_records([{k: v for k, v in e.items() if k != "returns"} for e in self.evaluations])

    @property
    def env_steps(self) -> int:
        """Training environment steps taken."""
        return self.episodes[-1]["env_steps"] if self.episodes else 0

    def __len__(self) -> int:
        return len(self.episodes)


def _count(value: Any, name: str, minimum: int, *, optional: bool = False) -> Optional[int]:
    """``value`` as an int of at least ``minimum`` (``None`` passes when ``optional``): a
    ``TypeError`` for anything but an integer (a bool, a float or a string included), a
    ``ValueError`` below ``minimum``, each naming ``name``."""
    if value is None and optional:
        return None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        kind = "an integer or None" if optional else "an integer"
        raise TypeError(f"{name} must be {kind}, got {value!r} of type {type(value).__name__}")
    if value < minimum:
        kind = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"
        raise ValueError(f"{name} = {value} must be {kind}")
    return int(value)


def _seed(seed: Any) -> int:
    seed = _count(seed, "seed", 0)
    if seed >= 2**63:
        raise ValueError(f"seed = {seed} must be below 2**63")
    return seed


def _flag(value: Any, name: str) -> bool:
    """A ``terminated`` / ``truncated`` from ``env.step``: a bool (or numpy bool), as
    ``TDFalcon.run_episode`` takes it; anything else (the string ``"False"``, say) is a
    ``TypeError`` rather than a truth value."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise TypeError(f"env.step returned {name} = {value!r} of type {type(value).__name__}, expected a bool")


def _info(info: Any, where: str) -> Dict[str, Any]:
    if not isinstance(info, dict):
        raise TypeError(f"env.{where} returned an info of type {type(info).__name__}, expected a dict")
    return info


def _action_start(env: Any) -> int:
    """The first action of ``env``'s ``Discrete(n, start)`` action space (0 for any other):
    the agent's action ``a`` is ``env.step(start + a)``."""
    space = getattr(env, "action_space", None)
    if isinstance(space, gym.spaces.Discrete):
        return int(space.start)
    return 0


def _check_agent(agent: Any) -> None:
    if not isinstance(agent, _tdfalcon.TDFalcon):
        raise TypeError(f"agent must be a tdfalcon.TDFalcon, got {type(agent).__name__}")


def _check_env(env: Any, name: str = "env") -> None:
    if not (callable(getattr(env, "reset", None)) and callable(getattr(env, "step", None))):
        raise TypeError(f"{name} must be a Gymnasium environment (with reset and step), got {type(env).__name__}")


def _success(info: Dict[str, Any]) -> Optional[bool]:
    for key in ("success", "is_success"):
        if key in info and info[key] is not None:
            return bool(info[key])
    return None


def _native_scaling(scale: RewardScaling) -> Any:
    """What the native loops take for ``scale``: the description of a scaling they compute
    themselves (with Python's float arithmetic: the same rewards), else the scaling to call."""
    if type(scale) is Unit:
        return ("unit",)
    if type(scale) is MinMax:
        return ("minmax", scale.low, scale.high)
    if type(scale) is DiscountedMinMax and scale.discount is not None:
        return ("discounted", scale.low, scale.high, scale.discount)
    return scale


def _stepped(env: Any) -> Any:
    """``(environment to step, native encoder)``: a :class:`FalconObservation` (exactly that
    class) is stepped through the environment it wraps, its raw observations encoded in the
    training loop by the wrapper's encoder, to the same bytes; any other as it is."""
    if type(env) is FalconObservation:
        return env.env, env.encoder.native
    return env, None


def _native_encoder(envs: Any, encoder: Any) -> "_tdfalcon.NativeEncoder":
    """The native encoder of a vector environment's observations (``encoder``: a
    :class:`SpaceEncoder`, a :class:`tdfalcon.NativeEncoder` or ``None`` for
    ``SpaceEncoder(envs.single_observation_space)``)."""
    if encoder is None:
        encoder = SpaceEncoder(envs.single_observation_space)
    if isinstance(encoder, SpaceEncoder):
        return encoder.native
    if isinstance(encoder, _tdfalcon.NativeEncoder):
        return encoder
    raise TypeError(f"encoder must be a tdfalcon.SpaceEncoder or NativeEncoder, got {type(encoder).__name__}")


def _check_vector_env(envs: Any, name: str = "env") -> int:
    """The number of copies of a Gymnasium vector environment whose autoreset is the
    next-step mode (the default), else an error naming ``name``."""
    mode = envs.metadata.get("autoreset_mode", gym.vector.AutoresetMode.NEXT_STEP)
    if mode != gym.vector.AutoresetMode.NEXT_STEP and str(mode) != str(gym.vector.AutoresetMode.NEXT_STEP):
        raise ValueError(
            f"{name}: autoreset_mode {mode} is not supported: make the vector environment with "
            "gymnasium.vector.AutoresetMode.NEXT_STEP (the default)"
        )
    if not isinstance(envs.single_action_space, gym.spaces.Discrete):
        raise TypeError(f"{name}: FALCON chooses among discrete actions, got {envs.single_action_space}")
    return int(envs.num_envs)


def _row_info(infos: Dict[str, Any], key: str, i: int) -> Any:
    """``infos[key]`` of copy ``i`` of a vector environment's infos (``None`` when that copy
    has none: ``infos["_" + key]`` false)."""
    if key not in infos:
        return None
    present = infos.get("_" + key)
    if present is not None and not bool(present[i]):
        return None
    return infos[key][i]


def _vector_success(infos: Dict[str, Any], i: int) -> Optional[bool]:
    for key in ("success", "is_success"):
        value = _row_info(infos, key, i)
        if value is not None:
            return bool(value)
    return None


def _fallback(mask: Optional[np.ndarray], n: int, rng: np.random.Generator) -> int:
    feasible = np.arange(n) if mask is None else np.flatnonzero(np.asarray(mask, dtype=bool))
    if feasible.size == 0:
        feasible = np.arange(n)
    return int(feasible[rng.integers(feasible.size)])


def evaluate(
    agent: "_tdfalcon.TDFalcon",
    env: Any,
    episodes: int = 10,
    *,
    seed: int = 0,
    max_steps: Optional[int] = EVAL_MAX_STEPS,
    encoder: Any = None,
) -> Dict[str, Any]:
    """Greedy episodes of ``agent`` on ``env``, learning nothing and drawing nothing from the
    agent (see the module docs). Episode ``k`` resets with ``seed + EVAL_SEED_OFFSET + k``.

    ``env`` may be a ``gymnasium.vector.VectorEnv`` of ``N`` copies (raw observations,
    encoded by ``encoder`` as :func:`train` does): the episodes then run ``N`` at a time, the
    copies reset together with ``seed + EVAL_SEED_OFFSET + k`` for the first episode ``k`` of
    the wave (Gymnasium seeds copy ``i`` with that ``+ i``), so that one copy evaluates as
    one environment does.
    An episode is cut after ``max_steps`` steps (:data:`EVAL_MAX_STEPS` by default; ``None``:
    only the environment ends it). Ctrl-C stops the evaluation (``KeyboardInterrupt``) and
    leaves the agent as it was.

    Returns ``{"mean_return", "std_return", "mean_length", "success_rate", "returns",
    "lengths", "no_node_steps"}`` (``success_rate`` is ``None`` when the environment reports no
    success). Where no node answers, the action is uniform among the feasible ones (module
    docs); ``run_episode(..., learn=False)``, the library's evaluation, takes the lowest
    feasible action instead, so the two can differ on states no node covers
    (``no_node_steps`` counts them here).
    """
    _check_agent(agent)
    if isinstance(env, VectorEnv):
        return _evaluate_vector(agent, env, episodes, seed, max_steps, encoder)
    _check_env(env)
    episodes = _count(episodes, "episodes", 0)
    seed = _seed(seed)
    max_steps = _count(max_steps, "max_steps", 1, optional=True)
    n = agent.action_count
    start = _action_start(env)
    returns: List[float] = []
    lengths: List[int] = []
    successes: List[bool] = []
    no_node = 0
    stepped, native = _stepped(env)
    for k in range(episodes):
        rng = np.random.default_rng((seed, k))
        obs, info = stepped.reset(seed=seed + EVAL_SEED_OFFSET + k)
        info = _info(info, "reset")
        # The episode in one call (greedy, `env.step`, until it ends or `max_steps`).
        total, steps, missed, info = agent._evaluate_episode(
            stepped.step, obs, info, native, lambda mask, rng=rng: _fallback(mask, n, rng), start, max_steps
        )
        no_node += missed
        returns.append(total)
        lengths.append(steps)
        s = _success(info)
        if s is not None:
            successes.append(s)
    return _evaluation(returns, lengths, successes, no_node)


def _evaluation(returns: List[float], lengths: List[int], successes: List[bool], no_node: int) -> Dict[str, Any]:
    return {
        "mean_return": float(np.mean(returns)) if returns else float("nan"),
        "std_return": float(np.std(returns)) if returns else float("nan"),
        "mean_length": float(np.mean(lengths)) if lengths else float("nan"),
        "success_rate": float(np.mean(successes)) if successes else None,
        "returns": returns,
        "lengths": lengths,
        "no_node_steps": no_node,
    }


def _evaluate_vector(agent, envs, episodes, seed, max_steps, encoder) -> Dict[str, Any]:
    """:func:`evaluate` on a vector environment (see there); the results in episode order."""
    n = _check_vector_env(envs)
    episodes = _count(episodes, "episodes", 0)
    seed = _seed(seed)
    max_steps = _count(max_steps, "max_steps", 1, optional=True)
    native = _native_encoder(envs, encoder)
    start = int(envs.single_action_space.start)
    count = agent.action_count
    loop = _tdfalcon.VectorLoop(n, native, ("unit",), start)
    returns: List[float] = []
    lengths: List[int] = []
    successes: List[bool] = []
    no_node = 0
    for first in range(0, episodes, n):
        wave = min(n, episodes - first)
        rngs = [np.random.default_rng((seed, first + i)) for i in range(wave)]
        obs, infos = envs.reset(seed=seed + EVAL_SEED_OFFSET + first)
        totals = [0.0] * wave
        steps = [0] * wave
        success: List[Optional[bool]] = [None] * wave
        running = set(range(wave))
        while running:
            for i in loop.greedy(agent, obs, infos):
                if i in running:
                    no_node += 1
                    loop.actions[i] = start + _fallback(_row_info(infos, "action_mask", i), count, rngs[i])
            obs, rewards, terminations, truncations, infos = envs.step(loop.actions)
            for i in sorted(running):
                totals[i] += float(rewards[i])
                steps[i] += 1
                if bool(terminations[i]) or bool(truncations[i]) or (max_steps is not None and steps[i] >= max_steps):
                    success[i] = _vector_success(infos, i)
                    running.discard(i)
        returns += totals
        lengths += steps
        successes += [s for s in success if s is not None]
    return _evaluation(returns, lengths, successes, no_node)


def _eval_env(env: Any, eval_env: Any, vector: bool = False) -> Any:
    if eval_env is not None:
        return eval_env
    if vector and isinstance(getattr(env, "unwrapped", env), gym.vector.AsyncVectorEnv):
        # Not even tried: a failed copy of its pipes closes the original's.
        raise ValueError(
            "an AsyncVectorEnv cannot be copied to evaluate on: give eval_env (a vector environment "
            "of the same task, or a single wrapped one), or eval_episodes=0"
        )
    try:
        return copy.deepcopy(env)
    except Exception:  # an environment that cannot be copied is evaluated in place
        if vector:
            # Evaluating in place would reset the copies in the middle of their episodes.
            raise ValueError(
                f"cannot copy the vector environment ({type(env).__name__}) to evaluate on: "
                "give eval_env (a vector environment of the same task, or a single wrapped one)"
            ) from None
        return env


class _Replay:
    """Experience replay for :func:`train` (``replay=k``): the last ``capacity`` transitions
    of the call in a ring (once it is full the newest takes the oldest's slot), ``k`` slots
    drawn uniformly (with replacement, the newest included) and learned again with
    ``relearn`` after every environment step. Its own random stream,
    seeded from ``train``'s seed, so that the agent's draws are those of a run without it."""

    def __init__(self, per_step: int, capacity: int, seed: int) -> None:
        self.per_step = per_step
        self.capacity = capacity
        self.stored: List[tuple] = []
        self.next = 0
        self.rng = np.random.default_rng([seed, 0x7265706C6179])

    @staticmethod
    def keep(x: Any) -> Any:
        """A copy of an observation or mask to store (``None`` stays ``None``)."""
        return None if x is None else np.array(x, copy=True)

    def add_and_replay(self, agent, transition: tuple) -> None:
        if len(self.stored) < self.capacity:
            self.stored.append(transition)
        else:
            self.stored[self.next] = transition
            self.next = (self.next + 1) % self.capacity
        for i in self.rng.integers(len(self.stored), size=self.per_step):
            agent.relearn(*self.stored[i])


class _Training:
    """The state of one :func:`train` call: its history, the environment steps taken, the
    progress bar, and what happens when an episode ends (records, callbacks, evaluations)."""

    def __init__(self, agent, callbacks, progress, episodes, max_env_steps, max_episode_steps,
                 evaluation_env, eval_every, eval_episodes, seed, eval_max_steps, eval_encoder,
                 eval_every_steps=None, replay=None):
        self.agent = agent
        #: Experience replay (a :class:`_Replay`), or None.
        self.replay = replay
        self.callbacks = callbacks
        self.max_env_steps = max_env_steps
        self.max_episode_steps = max_episode_steps
        self.evaluation_env = evaluation_env
        self.eval_every = eval_every
        self.eval_every_steps = eval_every_steps
        #: The environment step count of the next step-grid evaluation.
        self.next_mark = eval_every_steps
        self.eval_episodes = eval_episodes
        self.seed = seed
        self.eval_max_steps = eval_max_steps
        self.eval_encoder = eval_encoder
        self.history = History()
        self.env_steps = 0
        self.start = time.perf_counter()
        self.bar = None
        if progress:
            from tqdm.auto import tqdm

            if max_env_steps is None:
                self.bar = tqdm(total=episodes, unit="ep", dynamic_ncols=True)
            else:
                self.bar = tqdm(total=max_env_steps, unit="step", dynamic_ncols=True)

    def emit(self, record: Dict[str, Any]) -> bool:
        stop = False
        for cb in self.callbacks:
            if cb(record):
                stop = True
        return stop

    def run_evaluation(self, after: int) -> bool:
        result = evaluate(
            self.agent, self.evaluation_env, self.eval_episodes, seed=self.seed,
            max_steps=self.eval_max_steps, encoder=self.eval_encoder,
        )
        record = {
            "kind": "eval",
            "episode": after,
            "env_steps": self.env_steps,
            "nodes": self.agent.node_count,
            **result,
        }
        record.pop("lengths")
        self.history.evaluations.append({k: v for k, v in record.items() if k != "kind"})
        return self.emit(record)

    def evaluate_at_marks(self) -> bool:
        """With ``eval_every_steps``: evaluate once when the step count has reached the next
        multiple of it (below ``max_env_steps``, whose end has its own evaluation); whether a
        callback asked to stop."""
        if self.evaluation_env is None or self.next_mark is None or self.env_steps < self.next_mark:
            return False
        while self.next_mark <= self.env_steps:
            self.next_mark += self.eval_every_steps
        if self.max_env_steps is not None and self.env_steps >= self.max_env_steps:
            return False
        return self.run_evaluation(len(self.history.episodes))

    def record_episode(self, totals, success: Optional[bool]) -> bool:
        """Record a finished training episode; whether training stops after it."""
        agent, history = self.agent, self.history
        total, steps, terminated, truncated, clipped = totals
        entry = {
            "episode": len(history.episodes) + 1,
            "env_steps": self.env_steps,
            "return": total,
            "length": steps,
            "success": success,
            "terminated": bool(terminated),
            "truncated": bool(truncated),
            "nodes": agent.node_count,
            "epsilon": agent.epsilon,
            "clipped": clipped,
            "seconds": time.perf_counter() - self.start,
        }
        history.episodes.append(entry)
        stop = self.emit({"kind": "episode", **entry}) if self.callbacks else False
        if self.bar is not None:
            self.bar.update(1 if self.max_env_steps is None else steps)
            self.bar.set_postfix(ret=f"{total:.3g}", nodes=agent.node_count, eps=f"{agent.epsilon:.3f}",
                                 refresh=False)
        done = len(history.episodes)
        if self.evaluation_env is not None and self.eval_every and done % self.eval_every == 0:
            stop = self.run_evaluation(done) or stop
        return stop

    def left(self) -> Optional[int]:
        """Steps the episode under way may take before it is cut (``None``: no limit)."""
        if self.max_env_steps is None:
            return self.max_episode_steps
        budget = self.max_env_steps - self.env_steps
        return budget if self.max_episode_steps is None else min(budget, self.max_episode_steps)


def _train_episode_marked(run: _Training, env: Any, obs: Any, info: Dict[str, Any], scale: RewardScaling,
                          start_action: int) -> Tuple[tuple, Dict[str, Any], bool]:
    """One training episode of :func:`train` a step at a time in Python (``begin_episode``,
    then the agent's fused ``step`` after each environment step: the transitions, actions
    and nodes of the one-call episode), evaluating at the step grid of ``eval_every_steps``
    and replaying stored transitions (``replay``) between steps. Returns the totals of ``_train_episode``, the last info, and whether a
    callback asked to stop."""
    agent, left = run.agent, run.left()
    total, steps, clipped, stop = 0.0, 0, int(info.get("clipped", 0)), False
    terminated = truncated = False
    replay = run.replay
    # Replay keeps copies: an environment may hand out one buffer, rewritten at every step.
    kept = None if replay is None else replay.keep(obs)
    action = agent.begin_episode(obs, info.get("action_mask"))
    while action is not None:
        last_action = action
        obs, reward, terminated, truncated, info = env.step(start_action + action)
        info = _info(info, "step")
        for name, flag in (("terminated", terminated), ("truncated", truncated)):
            if not isinstance(flag, (bool, np.bool_)):
                raise TypeError(f"env.step returned {name} = {flag!r} of type {type(flag).__name__}, expected a bool")
        steps += 1
        run.env_steps += 1
        total += float(reward)
        clipped += int(info.get("clipped", 0))
        truncated = bool(truncated) or (left is not None and steps >= left)
        scaled = scale(float(reward), bool(terminated))
        action = agent.step(scaled, obs, bool(terminated), truncated, info.get("action_mask"))
        if replay is not None:
            now = replay.keep(obs)
            replay.add_and_replay(agent, (kept, last_action, scaled, now, bool(terminated),
                                          replay.keep(info.get("action_mask"))))
            kept = now
        stop = run.evaluate_at_marks() or stop
    return (total, steps, bool(terminated), truncated, clipped), info, stop


def train(
    agent: "_tdfalcon.TDFalcon",
    env: Any,
    episodes: int,
    *,
    eval_every: Optional[int] = None,
    eval_episodes: int = 10,
    eval_every_steps: Optional[int] = None,
    callbacks: Sequence[Callback] = (),
    progress: bool = True,
    reward_scaling: Optional[RewardScaling] = None,
    seed: int = 0,
    max_env_steps: Optional[int] = None,
    eval_env: Any = None,
    max_episode_steps: Optional[int] = None,
    encoder: Any = None,
    replay: int = 0,
    replay_capacity: int = 100_000,
) -> History:
    """Train ``agent`` on ``env`` for ``episodes`` episodes and return the :class:`History`.

    Args:
        agent: a :class:`tdfalcon.TDFalcon` whose widths fit the observations (for a
            :class:`tdfalcon.FalconObservation`, :func:`agent_for` makes one).
        env: a Gymnasium environment whose observations are state vectors in [0, 1] (wrap
            others in :class:`tdfalcon.FalconObservation`); ``info["action_mask"]``, when
            present, is the feasibility mask.
        episodes: the most training episodes to run (an integer >= 0; 0 only evaluates).
        eval_every: evaluate the greedy policy after every ``eval_every`` training episodes
            (a positive integer; ``None``: only once, at the end).
        eval_episodes: episodes per evaluation (0: no evaluation).
        eval_every_steps: instead of ``eval_every``, evaluate when training has taken
            every ``eval_every_steps`` environment steps (a positive integer), at that step,
            in the middle of an episode if one is under way, as Stable-Baselines3's
            ``EvalCallback`` does; the episode then goes on as if nothing had happened. A
            callback that stops training at such an evaluation stops it when the episode
            ends. Each step is then a Python call into the library, slower than the
            one-call episode; the transitions learned are the same.
        callbacks: called with every record, training episode (``record["kind"] ==
            "episode"``) and evaluation (``"eval"``); one returning ``True`` stops training.
        progress: show a tqdm progress bar.
        reward_scaling: how rewards reach [0, 1] (:mod:`tdfalcon.rewards`); ``None`` needs
            rewards already in [0, 1]. A scaling that needs the discount gets the agent's.
        seed: the first training reset is ``env.reset(seed=seed)`` (later ones continue the
            environment's stream); evaluations use seeds from ``seed + EVAL_SEED_OFFSET``.
        max_env_steps: stop when training has taken this many environment steps (a positive
            integer; the episode under way is cut short and counts as truncated).
        eval_env: the environment evaluations run on (default: a copy of ``env``, so that
            evaluating does not move the training environment's random stream).
        max_episode_steps: cut every episode, training and evaluation, after this many steps
            (a positive integer; counts as truncated). ``None``: training episodes end when
            the environment ends them, evaluation episodes after :data:`EVAL_MAX_STEPS`.
        encoder: for a vector environment, how its raw observations become state vectors:
            a :class:`SpaceEncoder` of ``env.single_observation_space`` (names, bounds), or
            ``None`` for ``SpaceEncoder(env.single_observation_space)``.
        replay: experience replay (our design; docs/results/gymnasium-settings.md): after
            every environment step, learn this many transitions again (an integer >= 0),
            drawn uniformly from the last ``replay_capacity`` of this call with
            ``TDFalcon.relearn`` (the TD target from the network as it is then; no trace,
            credit or trust label; ε and the step counts are the environment's). The draws
            have their own random stream from ``seed``. A single environment only; each
            step is then a Python call, as with ``eval_every_steps``. With
            ``td.terminal_update = "direct"`` a replayed ending sets its pair's Q to the
            sampled outcome again, which on a stochastic task undoes the averaging: use
            ``"td"`` there.
        replay_capacity: how many of the call's latest transitions replay draws from (a
            positive integer).

    **Vector environments.** ``env`` may be a ``gymnasium.vector.VectorEnv`` of ``N`` copies
    (``SyncVectorEnv``, ``AsyncVectorEnv``, ``gymnasium.make_vec(...)``, autoreset in the
    default next-step mode) giving raw observations. One call into the library per vector
    step acts for all ``N`` copies and learns all ``N`` transitions, copy 0 first; each copy
    has its own episode (the state and decision its next transition starts from), the agent
    is one. The step after a copy's episode ends returns its reset observation, which begins
    its next episode (that step's reward is not a transition). ``episodes`` counts finished
    episodes of any copy, in the order they finish (``end_trial`` for each); training stops
    when that many have finished (the episodes under way are dropped) or after
    ``max_env_steps`` transitions (the last one truncated, its episode recorded). The first
    reset is ``env.reset(seed=seed)`` (Gymnasium seeds copy ``i`` with ``seed + i``). An
    episode's ``env_steps`` counts the transitions learned by the end of the vector step it
    ended in.
    Evaluations run on ``eval_env`` (default: a copy of ``env``; an ``AsyncVectorEnv``, or
    another vector environment that cannot be copied, needs one), ``N`` episodes at a time
    (see :func:`evaluate`). With one
    copy, the agent and the history are those of ``train`` on the single environment wrapped
    in a :class:`FalconObservation` with the same encoder.

    A :class:`FalconObservation` given as ``env`` is stepped through the environment it wraps,
    its encoder (:attr:`SpaceEncoder.native`) encoding the raw observations inside the
    library's step call: the same state vectors, without the wrapper's per-step Python work.

    Counts must be integers (a bool, float or string is a ``TypeError``), of the sign given;
    ``env.step`` must return bools for ``terminated`` and ``truncated``. A ``Discrete(n,
    start)`` action space gets ``env.step(start + a)`` for the agent's action ``a``. Ctrl-C
    stops training (``KeyboardInterrupt``); the agent keeps what it learned and stays usable.
    The same seeds give the same history (wall times aside).
    """
    _check_agent(agent)
    vector = isinstance(env, VectorEnv)
    if vector:
        copies = _check_vector_env(env)
        native = _native_encoder(env, encoder)
    else:
        _check_env(env)
        if encoder is not None:
            raise TypeError("encoder is for a vector environment: wrap a single one in tdfalcon.FalconObservation")
    if eval_env is not None and not isinstance(eval_env, VectorEnv):
        _check_env(eval_env, "eval_env")
    episodes = _count(episodes, "episodes", 0)
    eval_every = _count(eval_every, "eval_every", 1, optional=True)
    eval_every_steps = _count(eval_every_steps, "eval_every_steps", 1, optional=True)
    if eval_every is not None and eval_every_steps is not None:
        raise ValueError("give eval_every (episodes) or eval_every_steps (environment steps), not both")
    eval_episodes = _count(eval_episodes, "eval_episodes", 0)
    replay = _count(replay, "replay", 0)
    replay_capacity = _count(replay_capacity, "replay_capacity", 1)
    if replay and vector:
        raise ValueError("replay is for a single environment, not a vector one")
    seed = _seed(seed)
    max_env_steps = _count(max_env_steps, "max_env_steps", 1, optional=True)
    max_episode_steps = _count(max_episode_steps, "max_episode_steps", 1, optional=True)
    eval_max_steps = EVAL_MAX_STEPS if max_episode_steps is None else max_episode_steps
    if isinstance(callbacks, (str, bytes)) or not all(callable(cb) for cb in callbacks):
        raise TypeError("callbacks must be a sequence of callables (each called with every record)")
    callbacks = list(callbacks)
    if not isinstance(progress, (bool, np.bool_)):
        raise TypeError(f"progress must be a bool, got {type(progress).__name__}")
    start_action = int(env.single_action_space.start) if vector else _action_start(env)
    scale = scaling_for(reward_scaling, float(agent.params["td"]["discount"]))
    evaluation_env = _eval_env(env, eval_env, vector) if eval_episodes > 0 else None
    run = _Training(
        agent, callbacks, progress, episodes, max_env_steps, max_episode_steps, evaluation_env,
        eval_every, eval_episodes, seed, eval_max_steps,
        native if vector and isinstance(evaluation_env, VectorEnv) else None,
        eval_every_steps,
        _Replay(replay, replay_capacity, seed) if replay else None,
    )
    history = run.history
    native_scale = _native_scaling(scale)
    try:
        if vector:
            loop = _tdfalcon.VectorLoop(copies, native, native_scale, start_action, max_episode_steps)
            if episodes > 0:
                obs, infos = env.reset(seed=seed)
                loop.begin(agent, obs, infos)
            stop = False
            while len(history.episodes) < episodes and not stop:
                obs, rewards, terminations, truncations, infos = env.step(loop.actions)
                steps_left = None if max_env_steps is None else max_env_steps - run.env_steps
                ended, transitions = loop.step(
                    agent, obs, rewards, terminations, truncations, infos, steps_left, episodes - len(history.episodes)
                )
                run.env_steps += transitions
                for i in ended:
                    stop = run.record_episode(loop.episode(i), _vector_success(infos, i)) or stop
                stop = run.evaluate_at_marks() or stop
                if max_env_steps is not None and run.env_steps >= max_env_steps:
                    break
        else:
            stepped, native = _stepped(env)
            for episode in range(episodes):
                if eval_every_steps is not None or replay:
                    obs, info = env.reset(seed=seed if episode == 0 else None)
                    totals, info, stop = _train_episode_marked(run, env, obs, _info(info, "reset"), scale, start_action)
                else:
                    obs, info = stepped.reset(seed=seed if episode == 0 else None)
                    info = _info(info, "reset")
                    # The library's loop (`begin_episode`, then `step` until the episode ends)
                    # in one call: act in s', then learn the transition into s' with the next
                    # action and the node that decided the last one, as `run_episode` does.
                    *totals, info = agent._train_episode(
                        stepped.step, obs, info, native, native_scale, start_action, run.left()
                    )
                    run.env_steps += totals[1]
                    if native is not None:
                        env.clipped += totals[4]
                    stop = False
                agent.end_trial()
                stop = run.record_episode(totals, _success(info)) or stop
                if stop or (max_env_steps is not None and run.env_steps >= max_env_steps):
                    break
        last = len(history.episodes)
        if evaluation_env is not None and (
            not history.evaluations
            or (history.evaluations[-1]["episode"], history.evaluations[-1]["env_steps"]) != (last, run.env_steps)
        ):
            run.run_evaluation(last)
    finally:
        if run.bar is not None:
            run.bar.close()
    return history
