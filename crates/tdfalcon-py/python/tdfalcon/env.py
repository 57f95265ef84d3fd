"""The minefield navigation task as a Gymnasium environment, and a generic episode runner."""

from __future__ import annotations

from typing import Any, Optional, SupportsFloat, Tuple, Union

import gymnasium as gym
from gymnasium.utils import seeding
import numpy as np
from gymnasium import spaces

from . import _tdfalcon

#: Names of the five actions, in index order (turn relative to the heading, then step).
ACTIONS = ("Left", "DiagonalLeft", "Front", "DiagonalRight", "Right")

#: Width of the observation: five complement-coded sonars and the one-hot target bearing.
OBSERVATION_WIDTH = 18


def _field_size(size: Union[int, Tuple[int, int]]) -> Tuple[int, int]:
    if isinstance(size, (tuple, list)):
        if len(size) != 2:
            raise ValueError(f"size must be an int or a (width, height) pair, got {size!r}")
        return int(size[0]), int(size[1])
    if isinstance(size, (bool, np.bool_)) or not isinstance(size, (int, np.integer)):
        raise TypeError(f"size must be an int or a (width, height) pair, got {size!r}")
    return int(size), int(size)


class MinefieldEnv(gym.Env):
    """The minefield navigation task of Teng, Tan & Tan (2008), run by the Rust ``minefield`` crate.

    An autonomous vehicle must reach a target across a field with mines, sensing the mines
    with five sonars and the target by its bearing. Registered as ``tdfalcon/Minefield-v0``.

    Args:
        size: the field's side (``16``), or ``(width, height)``.
        mines: number of mines (``10``).
        max_steps: the step limit; reaching it ends the trial with a time-out (``30``).
        reward: ``"delayed"`` (the paper's: 1 on the target, 0 otherwise) or ``"immediate"``
            (``1 / (1 + d)`` on every non-terminal step, ``d`` the Chebyshev distance to the
            target).
        render_mode: ``None`` or ``"ansi"`` (``render()`` returns the Rust text rendering).
        infeasible: what an infeasible action does (one whose cell lies outside the field,
            masked out in ``info["action_mask"]``): ``"noop"`` (the default) or ``"raise"``.

    **Spaces.** Observation ``Box(0, 1, (18,), float32)``: each sonar (left, diagonal left,
    front, diagonal right, right; ``1 / d`` for an obstacle ``d`` cells away) followed by its
    complement, then the target bearing one-hot (Front, DiagonalRight, Right,
    DiagonalBackRight, Back, DiagonalBackLeft, Left, DiagonalLeft). Action ``Discrete(5)``:
    turn Left (-90 deg), DiagonalLeft (-45), Front (0), DiagonalRight (+45), Right (+90), then
    step one cell.

    **Episodes.** ``reset(seed=s)`` starts on the field the Rust library draws for seed ``s``
    (the same field as the ``tdfalcon`` command's), and seeds ``np_random``; ``reset()`` without
    a seed draws the field's seed from ``np_random``, as Gymnasium expects.
    ``reset(options={"layout": text})`` starts from a hand-drawn field instead (the glyphs of
    the text rendering). A trial *terminates* on the target (reward 1) or on a mine (reward
    0); it is *truncated* after ``max_steps`` steps (a time-out: the state is not absorbing).

    **Infeasible actions.** With ``infeasible="noop"`` an infeasible action leaves the vehicle
    where it is, counts as a step (so the time limit still ends the trial), gives reward 0 and
    sets ``info["infeasible"]``; with ``"raise"`` it is a ``ValueError`` and changes nothing.
    A non-terminal state always has at least one feasible action.

    **Info.** ``action_mask`` (int8, 1 = feasible; all 0 after a terminal step), ``outcome``
    (``"success"``, ``"mine"``, ``"timeout"`` or ``None`` while running), ``steps``,
    ``start_distance`` (the Chebyshev distance from the start to the target, the fewest steps
    a success can take), ``turned_around`` (the vehicle turned around because no move was
    feasible, as in a corner) and ``infeasible``.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 4}

    def __init__(
        self,
        size: Union[int, Tuple[int, int]] = 16,
        mines: int = 10,
        max_steps: int = 30,
        reward: str = "delayed",
        render_mode: Optional[str] = None,
        infeasible: str = "noop",
    ) -> None:
        width, height = _field_size(size)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"unknown render_mode {render_mode!r} (expected None or 'ansi')"
            )
        if infeasible not in ("noop", "raise"):
            raise ValueError(f"infeasible must be 'noop' or 'raise', got {infeasible!r}")
        self._kwargs = dict(
            size=size, mines=mines, max_steps=max_steps, reward=reward,
            render_mode=render_mode, infeasible=infeasible,
        )
        self._native = _tdfalcon.Minefield(
            width=width, height=height, mines=mines, max_steps=max_steps, reward=reward
        )
        # How the running trial started and the actions taken since (for pickling).
        self._episode: Optional[dict] = None
        self.render_mode = render_mode
        self.infeasible = infeasible
        self.max_steps = int(max_steps)
        self.observation_space = spaces.Box(
            low=0.0, high=1.0, shape=(OBSERVATION_WIDTH,), dtype=np.float32
        )
        self.action_space = spaces.Discrete(len(ACTIONS))
        self._steps = 0
        self._running = False
        self._start_distance = 0
        self._mask = np.zeros(len(ACTIONS), dtype=np.int8)

    # ------------------------------------------------------------------ Gymnasium API

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[dict] = None
    ) -> Tuple[np.ndarray, dict]:
        """Start a trial; see the class docs for how ``seed`` and ``options`` choose the field."""
        super().reset(seed=seed)
        options = dict(options or {})
        layout = options.pop("layout", None)
        if options:
            raise ValueError(
                f"unknown reset options {sorted(options)} (the only option is 'layout')"
            )
        start = {"layout": str(layout)} if layout is not None else {"seed": self._field_seed(seed)}
        obs, mask, info = self._start(start)
        self._episode = {**start, "actions": []}
        self._steps = 0
        self._running = True
        self._start_distance = info["start_distance"]
        self._mask = mask
        return obs, self._info(info, mask.copy(), infeasible=False)

    def step(self, action: Any) -> Tuple[np.ndarray, SupportsFloat, bool, bool, dict]:
        """Take one action; returns ``(obs, reward, terminated, truncated, info)``."""
        a = self._action(action)
        if not self._running:
            raise ValueError("the episode is over (or was never started): call reset first")
        return self._step(a)

    def _step(self, a: int) -> Tuple[np.ndarray, float, bool, bool, dict]:
        if not self._mask[a]:
            if self.infeasible == "raise":
                raise ValueError(
                    f"action {a} ({ACTIONS[a]}) is not feasible in the current state "
                    f"(see info['action_mask'])"
                )
            self._steps += 1
            self._episode["actions"].append(a)
            truncated = self._steps >= self.max_steps
            info = self._native.info()
            if truncated:
                self._running = False
                info["outcome"] = "timeout"
            obs = self._native.observation()
            mask = self._native.action_mask()
            self._mask = mask
            return obs, 0.0, False, truncated, self._info(info, mask.copy(), infeasible=True)
        obs, reward, terminated, truncated, mask, info = self._native.step(a)
        self._episode["actions"].append(a)
        self._steps += 1
        if not (terminated or truncated) and self._steps >= self.max_steps:
            # Earlier no-ops used up the step limit before the Rust trial's own count.
            truncated = True
            info["outcome"] = "timeout"
        if terminated or truncated:
            self._running = False
        self._mask = mask
        return obs, float(reward), bool(terminated), bool(truncated), self._info(
            info, mask.copy(), infeasible=False
        )

    def render(self) -> Optional[str]:
        """The field as text (``render_mode="ansi"``); ``None`` without a render mode."""
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render method without specifying any render mode. "
                "You can specify the render_mode at initialization, "
                'e.g. gym.make("tdfalcon/Minefield-v0", render_mode="ansi")'
            )
            return None
        return self._native.render()

    def close(self) -> None:
        """Nothing to release."""

    # ------------------------------------------------------------------ extras

    def action_masks(self) -> np.ndarray:
        """The feasible actions now, as booleans (the convention of masked-action learners)."""
        return self._mask.astype(bool)

    @property
    def native(self) -> "_tdfalcon.Minefield":
        """The Rust environment underneath (``tdfalcon.Minefield``)."""
        return self._native

    # ------------------------------------------------------------------ pickling

    def __getstate__(self) -> dict:
        """The constructor's arguments, the random generator and the running trial (its start
        and the actions taken): the environment is deterministic, so replaying them restores
        it exactly."""
        rng = self._np_random.bit_generator.state if self._np_random is not None else None
        episode = self._episode if self._running else None
        return {"kwargs": self._kwargs, "np_random": rng, "episode": episode}

    def __setstate__(self, state: dict) -> None:
        self.__init__(**state["kwargs"])
        if state["np_random"] is not None:
            self._np_random, _ = seeding.np_random(0)
            self._np_random.bit_generator.state = state["np_random"]
        episode = state["episode"]
        if episode is not None:
            start = {k: v for k, v in episode.items() if k != "actions"}
            _, self._mask, info = self._start(start)
            self._episode = {**start, "actions": []}
            self._running = True
            self._steps = 0
            self._start_distance = info["start_distance"]
            for a in episode["actions"]:
                self._step(a)

    # ------------------------------------------------------------------ helpers

    def _start(self, start: dict) -> Tuple[np.ndarray, np.ndarray, dict]:
        if "layout" in start:
            return self._native.reset_layout(start["layout"])
        return self._native.reset(start["seed"])


    def _field_seed(self, seed: Optional[int]) -> int:
        if seed is not None:
            return int(seed)
        return int(self.np_random.integers(0, 2**63 - 1, dtype=np.int64))

    def _action(self, action: Any) -> int:
        if isinstance(action, np.ndarray) and action.shape == ():
            action = action[()]
        if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)):
            raise TypeError(
                f"an action is an integer in 0..4, got {action!r} "
                f"of type {type(action).__name__}"
            )
        a = int(action)
        if not 0 <= a < len(ACTIONS):
            raise ValueError(f"action {a} is out of range: the environment has 5 actions")
        return a

    def _info(self, info: dict, mask: np.ndarray, infeasible: bool) -> dict:
        info["steps"] = self._steps
        info["action_mask"] = mask
        info["infeasible"] = infeasible
        return info

    def _finished_by_rust(self, steps: int) -> None:
        """After :meth:`TDFalcon.run_episode` played a whole trial on the native environment."""
        self._steps = steps
        self._running = False
        self._episode = None
        self._mask = np.zeros(len(ACTIONS), dtype=np.int8)


class TimeoutOutcome(gym.Wrapper):
    """Sets ``info["outcome"] = "timeout"`` when a wrapper inside it (``gym.make``'s
    ``TimeLimit``, for ``max_episode_steps``) cut the trial: ``gym.make("tdfalcon/Minefield-v0")``
    puts it outermost, so the info of a cut trial says what happened, as it does at the
    environment's own ``max_steps``."""

    def step(self, action: Any) -> Tuple[np.ndarray, SupportsFloat, bool, bool, dict]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        if truncated and not terminated and info.get("outcome") is None:
            info["outcome"] = "timeout"
        return obs, reward, terminated, truncated, info


_FAST_WRAPPERS = ("OrderEnforcing", "PassiveEnvChecker", "EnvChecker", "TimeoutOutcome")


def _fast_minefield(env: Any) -> Optional[MinefieldEnv]:
    """The MinefieldEnv under ``env`` when only checking wrappers (as ``gym.make`` adds) are on it."""
    while isinstance(env, gym.Wrapper):
        if type(env).__name__ not in _FAST_WRAPPERS:
            return None
        env = env.env
    return env if isinstance(env, MinefieldEnv) else None


def run_episode(
    agent: "_tdfalcon.TDFalcon", env: Any, seed: Optional[int] = None, learn: bool = True,
    max_steps: Optional[int] = None,
) -> dict:
    """Run one episode of ``agent`` on ``env`` and return what happened.

    The episode runs in the Rust library's one agent loop (``TDFalcon.run_episode``). With
    ``learn=True`` the agent acts epsilon-greedily, learns every transition and ends the trial
    (epsilon decays); with ``learn=False`` it acts greedily and learns nothing: no random
    number is drawn and nothing is recorded, so evaluating never changes what the agent does
    next (where no node answers, the lowest feasible action is taken). ``seed`` is passed to
    ``env.reset`` (``None``: the environment's own random stream). ``max_steps`` (a positive
    integer, or ``None`` for no bound) truncates the episode after that many steps, for
    environments whose episodes may never end. Ctrl-C stops the episode
    (``KeyboardInterrupt``); the agent keeps what it learned up to there and stays usable.
    A ``Discrete(n, start)`` action space gets ``env.step(start + a)`` for the agent's action
    ``a``.

    A :class:`MinefieldEnv` (bare or as made by ``gym.make``) runs the whole episode in Rust;
    any other Gymnasium environment with observations in [0, 1], rewards in [0, 1] and an
    optional ``info["action_mask"]`` is driven through its ``reset``/``step``.

    Returns ``{"outcome", "success", "steps", "total_reward", "terminated", "truncated",
    "start_distance", "normalized_step"}`` (``outcome`` and ``start_distance`` are ``None``
    for environments whose info does not carry them).
    """
    if not isinstance(agent, _tdfalcon.TDFalcon):
        raise TypeError(f"agent must be a tdfalcon.TDFalcon, got {type(agent).__name__}")
    fast = _fast_minefield(env)
    if fast is not None:
        if seed is not None and (isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer))):
            raise TypeError(f"seed must be an integer or None, got {type(seed).__name__}")
        if seed is not None and not 0 <= int(seed) < 2**64:
            raise ValueError(f"seed = {seed} must be an integer in [0, 2**64)")
        gym.Env.reset(fast, seed=seed)
        result = agent.run_episode(fast, fast._field_seed(seed), learn, max_steps)
        fast._finished_by_rust(result["steps"])
        return result
    return agent.run_episode(env, seed, learn, max_steps)
