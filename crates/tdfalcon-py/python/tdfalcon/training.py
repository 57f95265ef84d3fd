"""Training and greedy evaluation of a TD-FALCON agent on any Gymnasium environment.

:func:`train` runs learning episodes (epsilon-greedy, every transition learned), evaluates the
greedy policy every ``eval_every`` episodes, and returns a :class:`History` that loads into
pandas. :func:`evaluate` runs the greedy evaluation alone.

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
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence

import gymnasium as gym
import numpy as np

from . import _tdfalcon
from .rewards import RewardScaling, scaling_for

__all__ = ["History", "train", "evaluate", "agent_for", "EVAL_SEED_OFFSET", "EVAL_MAX_STEPS"]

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
) -> Dict[str, Any]:
    """Greedy episodes of ``agent`` on ``env``, learning nothing and drawing nothing from the
    agent (see the module docs). Episode ``k`` resets with ``seed + EVAL_SEED_OFFSET + k``.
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
    for k in range(episodes):
        rng = np.random.default_rng((seed, k))
        obs, info = env.reset(seed=seed + EVAL_SEED_OFFSET + k)
        info = _info(info, "reset")
        total, steps = 0.0, 0
        while True:
            mask = info.get("action_mask")
            action = agent.greedy(obs, mask)
            if action is None:
                no_node += 1
                action = _fallback(mask, n, rng)
            obs, reward, terminated, truncated, info = env.step(start + action)
            info = _info(info, "step")
            total += float(reward)
            steps += 1
            if _flag(terminated, "terminated") | _flag(truncated, "truncated") or (
                max_steps is not None and steps >= max_steps
            ):
                break
        returns.append(total)
        lengths.append(steps)
        s = _success(info)
        if s is not None:
            successes.append(s)
    return {
        "mean_return": float(np.mean(returns)) if returns else float("nan"),
        "std_return": float(np.std(returns)) if returns else float("nan"),
        "mean_length": float(np.mean(lengths)) if lengths else float("nan"),
        "success_rate": float(np.mean(successes)) if successes else None,
        "returns": returns,
        "lengths": lengths,
        "no_node_steps": no_node,
    }


def _eval_env(env: Any, eval_env: Any) -> Any:
    if eval_env is not None:
        return eval_env
    try:
        return copy.deepcopy(env)
    except Exception:  # an environment that cannot be copied is evaluated in place
        return env


def train(
    agent: "_tdfalcon.TDFalcon",
    env: Any,
    episodes: int,
    *,
    eval_every: Optional[int] = None,
    eval_episodes: int = 10,
    callbacks: Sequence[Callback] = (),
    progress: bool = True,
    reward_scaling: Optional[RewardScaling] = None,
    seed: int = 0,
    max_env_steps: Optional[int] = None,
    eval_env: Any = None,
    max_episode_steps: Optional[int] = None,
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

    Counts must be integers (a bool, float or string is a ``TypeError``), of the sign given;
    ``env.step`` must return bools for ``terminated`` and ``truncated``. A ``Discrete(n,
    start)`` action space gets ``env.step(start + a)`` for the agent's action ``a``. Ctrl-C
    stops training (``KeyboardInterrupt``); the agent keeps what it learned and stays usable.
    The same seeds give the same history (wall times aside).
    """
    _check_agent(agent)
    _check_env(env)
    if eval_env is not None:
        _check_env(eval_env, "eval_env")
    episodes = _count(episodes, "episodes", 0)
    eval_every = _count(eval_every, "eval_every", 1, optional=True)
    eval_episodes = _count(eval_episodes, "eval_episodes", 0)
    seed = _seed(seed)
    max_env_steps = _count(max_env_steps, "max_env_steps", 1, optional=True)
    max_episode_steps = _count(max_episode_steps, "max_episode_steps", 1, optional=True)
    eval_max_steps = EVAL_MAX_STEPS if max_episode_steps is None else max_episode_steps
    if isinstance(callbacks, (str, bytes)) or not all(callable(cb) for cb in callbacks):
        raise TypeError("callbacks must be a sequence of callables (each called with every record)")
    callbacks = list(callbacks)
    if not isinstance(progress, (bool, np.bool_)):
        raise TypeError(f"progress must be a bool, got {type(progress).__name__}")
    start_action = _action_start(env)
    scale = scaling_for(reward_scaling, float(agent.params["td"]["discount"]))
    evaluation_env = _eval_env(env, eval_env) if eval_episodes > 0 else None
    history = History()
    env_steps = 0
    start = time.perf_counter()
    bar = None
    if progress:
        from tqdm.auto import tqdm

        if max_env_steps is None:
            bar = tqdm(total=episodes, unit="ep", dynamic_ncols=True)
        else:
            bar = tqdm(total=max_env_steps, unit="step", dynamic_ncols=True)

    def emit(record: Dict[str, Any]) -> bool:
        stop = False
        for cb in callbacks:
            if cb(record):
                stop = True
        return stop

    def run_evaluation(after: int) -> bool:
        result = evaluate(agent, evaluation_env, eval_episodes, seed=seed, max_steps=eval_max_steps)
        record = {
            "kind": "eval",
            "episode": after,
            "env_steps": env_steps,
            "nodes": agent.node_count,
            **result,
        }
        record.pop("lengths")
        history.evaluations.append({k: v for k, v in record.items() if k != "kind"})
        return emit(record)

    stop = False
    try:
        for episode in range(episodes):
            obs, info = env.reset(seed=seed if episode == 0 else None)
            info = _info(info, "reset")
            # The library's loop, one call a step (`begin_episode`/`step`): act in s', then
            # learn the transition into s' with the next action and the node that decided
            # the last one (credited under `credit_deciding_node`), as `run_episode` does.
            action = agent.begin_episode(obs, info.get("action_mask"))
            total, steps, clipped = 0.0, 0, int(info.get("clipped", 0))
            terminated = truncated = False
            while True:
                next_obs, reward, terminated, truncated, info = env.step(start_action + action)
                info = _info(info, "step")
                terminated = _flag(terminated, "terminated")
                truncated = _flag(truncated, "truncated")
                steps += 1
                env_steps += 1
                total += float(reward)
                clipped += int(info.get("clipped", 0))
                if max_env_steps is not None and env_steps >= max_env_steps:
                    truncated = True
                if max_episode_steps is not None and steps >= max_episode_steps:
                    truncated = True
                next_action = agent.step(
                    scale(float(reward), terminated),
                    next_obs,
                    terminated,
                    truncated,
                    info.get("action_mask"),
                )
                if next_action is None:
                    break
                action = next_action
            agent.end_trial()
            record = {
                "kind": "episode",
                "episode": episode + 1,
                "env_steps": env_steps,
                "return": total,
                "length": steps,
                "success": _success(info),
                "terminated": bool(terminated),
                "truncated": bool(truncated),
                "nodes": agent.node_count,
                "epsilon": agent.epsilon,
                "clipped": clipped,
                "seconds": time.perf_counter() - start,
            }
            history.episodes.append({k: v for k, v in record.items() if k != "kind"})
            stop = emit(record)
            if bar is not None:
                bar.update(1 if max_env_steps is None else steps)
                bar.set_postfix(ret=f"{total:.3g}", nodes=agent.node_count, eps=f"{agent.epsilon:.3f}", refresh=False)
            out_of_steps = max_env_steps is not None and env_steps >= max_env_steps
            if evaluation_env is not None and eval_every and (episode + 1) % eval_every == 0:
                stop = run_evaluation(episode + 1) or stop
            if stop or out_of_steps:
                break
        last = len(history.episodes)
        if evaluation_env is not None and (not history.evaluations or history.evaluations[-1]["episode"] != last):
            run_evaluation(last)
    finally:
        if bar is not None:
            bar.close()
    return history
