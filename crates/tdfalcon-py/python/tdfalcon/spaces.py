"""Encoders from Gymnasium spaces to FALCON's complement-coded state vector, and the wrapper.

Every observation space made of ``Box``, ``Discrete``, ``MultiBinary`` and ``MultiDiscrete``,
nested in ``Tuple`` and ``Dict``, becomes a list of *attributes*, each with a name usable in
rules, and a :class:`tdfalcon.Schema` declaring them:

============== ============================================ ==================================
space          attributes                                   coded as
============== ============================================ ==================================
Box            one numeric attribute per element, with its  ``(u, 1 - u)``, ``u = (x - low) /
               bounds (the space's, or the user's)          (high - low)``, clipped to [0, 1]
Discrete(n)    one categorical attribute, values ``v0`` ...  one-hot (``n`` elements)
MultiBinary(n) ``n`` numeric attributes in [0, 1]            ``(b, 1 - b)``
MultiDiscrete  one categorical attribute per element         one-hot each
Tuple, Dict    the attributes of the parts, in order          concatenated
============== ============================================ ==================================

Rules are written in the attributes' own units: ``IF PoleAngle >= 0.05 THEN Push Right``
for a ``Box`` element declared with bounds ``(-0.21, 0.21)``. A ``Box`` value outside its
bounds is clipped to them and counted (:attr:`FalconObservation.clipped`, and
``info["clipped"]`` per step), so that too narrow bounds show.

Generated names: ``x0``, ``x1``, ... for the elements of a lone ``Box`` or ``MultiBinary``,
``s`` for a lone ``Discrete``, and for the parts of a ``Tuple`` / ``Dict`` the part's index
(``t0_``) or key as a prefix (a ``Discrete`` or one-element ``Box`` part is named by it
alone, e.g. ``gear``, ``t0``; Gymnasium's ``Dict`` orders its keys). Values of a ``Discrete(n, start)`` are ``v<k>`` for ``k`` from
``start`` (``vm1`` for -1).
"""

from __future__ import annotations

import re
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ._tdfalcon import NativeEncoder, Schema

Bounds = Tuple[float, float]

__all__ = ["SpaceEncoder", "encoder_for", "FalconObservation"]


#: The rule language's keywords (read in any case), which cannot name an attribute.
_KEYWORDS = {"IF", "THEN", "AND", "REWARD", "TRUE", "IN"}


def _valid_name(name: str) -> str:
    """A generated name made valid for the rule language (letters, digits, ``_``; a keyword
    such as a ``Dict`` key ``"in"`` gets ``_k`` appended)."""
    cleaned = re.sub(r"[^A-Za-z0-9_]", "_", str(name))
    if not cleaned or not cleaned[0].isascii() or not cleaned[0].isalpha():
        cleaned = "a" + cleaned
    if cleaned.upper() in _KEYWORDS:
        cleaned += "_k"
    return cleaned


def _check_strings(value: Any, name: str) -> None:
    """``value`` is None or a list (tuple, ...) of strings, else a ``TypeError`` naming it."""
    if value is None:
        return
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
        raise TypeError(f"{name} must be a list of strings, got {type(value).__name__}")
    for i, item in enumerate(value):
        if not isinstance(item, str):
            raise TypeError(f"{name}[{i}] must be a string, got {item!r}")


def _value_name(k: int) -> str:
    return f"v{k}" if k >= 0 else f"vm{-k}"


class _Leaf:
    """One space that is not a container: its attributes and how to write them."""

    def __init__(self, path: Tuple[Any, ...], offset: int) -> None:
        self.path = path
        self.offset = offset

    def take(self, obs: Any) -> Any:
        for key in self.path:
            obs = obs[key]
        return obs


class _BoxLeaf(_Leaf):
    def __init__(self, path, offset, names: List[str], low: np.ndarray, high: np.ndarray, shape) -> None:
        super().__init__(path, offset)
        self.names = names
        self.low = low
        self.high = high
        self.span = high - low
        self.shape = shape
        self.width = 2 * len(names)

    def attributes(self) -> List[Tuple[str, Any]]:
        return [(n, (float(lo), float(hi))) for n, lo, hi in zip(self.names, self.low, self.high)]

    def write(self, obs: Any, out: np.ndarray) -> int:
        x = np.asarray(self.take(obs), dtype=np.float64).reshape(-1)
        if x.shape[0] != len(self.names):
            raise ValueError(
                f"observation part {self._where()} has {x.shape[0]} elements, expected {len(self.names)}"
            )
        if np.isnan(x).any():
            bad = self.names[int(np.flatnonzero(np.isnan(x))[0])]
            raise ValueError(f"observation value of `{bad}` is NaN")
        u = (x - self.low) / self.span
        clipped = int(np.count_nonzero((u < 0.0) | (u > 1.0)))
        np.clip(u, 0.0, 1.0, out=u)
        end = self.offset + self.width
        out[self.offset : end : 2] = u
        out[self.offset + 1 : end : 2] = 1.0 - u
        return clipped

    def _where(self) -> str:
        return "/".join(map(str, self.path)) or "(the observation)"

    def native_spec(self) -> Tuple[Any, ...]:
        return ("box", self.path, self.offset, self.names, ([float(v) for v in self.low], [float(v) for v in self.high]))


class _DiscreteLeaf(_Leaf):
    """One or more categorical attributes (a ``Discrete``, or each element of a ``MultiDiscrete``)."""

    def __init__(self, path, offset, names: List[str], sizes: List[int], starts: List[int], values: List[List[str]]) -> None:
        super().__init__(path, offset)
        self.names = names
        self.sizes = sizes
        self.starts = np.asarray(starts, dtype=np.int64)
        self.values = values
        self.offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64) + offset
        self.width = int(sum(sizes))

    def attributes(self) -> List[Tuple[str, Any]]:
        return list(zip(self.names, self.values))

    def write(self, obs: Any, out: np.ndarray) -> int:
        k = np.asarray(self.take(obs), dtype=np.int64).reshape(-1) - self.starts
        if k.shape[0] != len(self.names) or (k < 0).any() or (k >= np.asarray(self.sizes)).any():
            raise ValueError(f"observation {self.take(obs)!r} is not in the space of {', '.join(self.names)}")
        out[self.offsets + k] = 1.0
        return 0

    def native_spec(self) -> Tuple[Any, ...]:
        return ("categorical", self.path, self.offset, self.names, (list(self.sizes), [int(s) for s in self.starts]))


class _BinaryLeaf(_Leaf):
    def __init__(self, path, offset, names: List[str]) -> None:
        super().__init__(path, offset)
        self.names = names
        self.width = 2 * len(names)

    def attributes(self) -> List[Tuple[str, Any]]:
        return [(n, None) for n in self.names]

    def write(self, obs: Any, out: np.ndarray) -> int:
        b = np.asarray(self.take(obs), dtype=np.float64).reshape(-1)
        if b.shape[0] != len(self.names) or not np.isin(b, (0.0, 1.0)).all():
            raise ValueError(f"observation {self.take(obs)!r} is not binary for {', '.join(self.names)}")
        end = self.offset + self.width
        out[self.offset : end : 2] = b
        out[self.offset + 1 : end : 2] = 1.0 - b
        return 0

    def native_spec(self) -> Tuple[Any, ...]:
        return ("binary", self.path, self.offset, self.names, None)


class SpaceEncoder:
    """Encodes observations of one Gymnasium space into FALCON's state vector.

    Args:
        space: the observation space (``Box``, ``Discrete``, ``MultiBinary``,
            ``MultiDiscrete``, or ``Tuple`` / ``Dict`` of those).
        names: the attribute names, in order (one per ``Box`` / ``MultiBinary`` element, one
            per ``Discrete`` and per ``MultiDiscrete`` element); ``None`` generates them
            (see the module docs).
        bounds: ``{name: (low, high)}`` for ``Box`` attributes, overriding the space's bounds
            (needed where the space's are infinite); a list of pairs is taken as one per
            ``Box`` attribute in order.
        values: ``{name: [value, ...]}`` names for the values of categorical attributes.

    A ``Box`` attribute without finite bounds, bounds with ``low >= high``, a name that is not
    valid in the rule language or an unsupported space is a ``ValueError`` (``TypeError`` for
    the space) naming it.
    """

    def __init__(
        self,
        space: gym.Space,
        names: Optional[Sequence[str]] = None,
        bounds: Union[None, Mapping[str, Bounds], Sequence[Bounds]] = None,
        values: Optional[Mapping[str, Sequence[str]]] = None,
    ) -> None:
        _check_strings(names, "names")
        if bounds is not None and (isinstance(bounds, (str, bytes)) or not isinstance(bounds, (Mapping, Sequence))):
            raise TypeError(f"bounds must be a dict {{name: (low, high)}} or a list of pairs, got {type(bounds).__name__}")
        if values is not None:
            if not isinstance(values, Mapping):
                raise TypeError(f"values must be a dict {{name: [value, ...]}}, got {type(values).__name__}")
            for key, names_of in values.items():
                _check_strings(names_of, f"values[{key!r}]")
        self.space = space
        self._leaves: List[Any] = []
        self._width = 0
        self._build(space, (), "", top=True)
        generated = [n for leaf in self._leaves for n in leaf.names]
        if names is not None:
            names = list(names)
            if len(names) != len(generated):
                raise ValueError(
                    f"names: the space has {len(generated)} attributes ({', '.join(generated)}), got {len(names)} names"
                )
            it = iter(names)
            for leaf in self._leaves:
                leaf.names = [next(it) for _ in leaf.names]
        self._apply_bounds(bounds)
        self._apply_values(values or {})
        attributes = [a for leaf in self._leaves for a in leaf.attributes()]
        # The Rust schema checks names, values and bounds again; actions are set by the wrapper.
        self.attributes: List[Tuple[str, Any]] = attributes
        Schema(attributes, ["A"])  # raises a ValueError naming a bad attribute
        #: The same encoding in Rust (:class:`tdfalcon.NativeEncoder`): the bytes of
        #: :meth:`encode` with no numpy call; what the wrapper and the training loops use.
        self.native = NativeEncoder([leaf.native_spec() for leaf in self._leaves])

    # -- layout -------------------------------------------------------------------------

    def _build(self, space: gym.Space, path: Tuple[Any, ...], prefix: str, top: bool) -> None:
        if isinstance(space, spaces.Box):
            n = int(np.prod(space.shape))
            names = [f"{prefix}x{i}" for i in range(n)] if (top or n > 1) else [prefix.rstrip("_") or "x0"]
            low = np.asarray(space.low, dtype=np.float64).reshape(-1)
            high = np.asarray(space.high, dtype=np.float64).reshape(-1)
            leaf = _BoxLeaf(path, self._width, names, low.copy(), high.copy(), space.shape)
        elif isinstance(space, spaces.Discrete):
            n, start = int(space.n), int(space.start)
            name = prefix.rstrip("_") or "s"
            values = [_value_name(start + k) for k in range(n)]
            leaf = _DiscreteLeaf(path, self._width, [name], [n], [start], [values])
        elif isinstance(space, spaces.MultiDiscrete):
            nvec = np.asarray(space.nvec).reshape(-1)
            start = np.asarray(getattr(space, "start", np.zeros_like(space.nvec))).reshape(-1)
            names = [f"{prefix}d{i}" for i in range(len(nvec))]
            values = [[_value_name(int(s) + k) for k in range(int(n))] for n, s in zip(nvec, start)]
            leaf = _DiscreteLeaf(path, self._width, names, [int(n) for n in nvec], [int(s) for s in start], values)
        elif isinstance(space, spaces.MultiBinary):
            n = int(np.prod(space.shape))
            leaf = _BinaryLeaf(path, self._width, [f"{prefix}b{i}" for i in range(n)])
        elif isinstance(space, spaces.Tuple):
            for i, part in enumerate(space.spaces):
                self._build(part, path + (i,), f"{prefix}t{i}_", top=False)
            return
        elif isinstance(space, spaces.Dict):
            for key, part in space.spaces.items():
                self._build(part, path + (key,), f"{prefix}{_valid_name(key)}_", top=False)
            return
        else:
            raise TypeError(
                f"cannot encode a {type(space).__name__} space (supported: Box, Discrete, "
                "MultiBinary, MultiDiscrete, and Tuple / Dict of those)"
            )
        self._leaves.append(leaf)
        self._width += leaf.width

    def _apply_bounds(self, bounds: Union[None, Mapping[str, Bounds], Sequence[Bounds]]) -> None:
        boxes = [(leaf, i) for leaf in self._leaves if isinstance(leaf, _BoxLeaf) for i in range(len(leaf.names))]
        if bounds is None:
            given: Dict[str, Bounds] = {}
        elif isinstance(bounds, Mapping):
            given = dict(bounds)
            known = {leaf.names[i] for leaf, i in boxes}
            unknown = sorted(set(given) - known)
            if unknown:
                raise ValueError(
                    f"bounds given for {', '.join(unknown)}, which are not Box attributes "
                    f"(Box attributes: {', '.join(sorted(known)) or 'none'})"
                )
        else:
            pairs = list(bounds)
            if len(pairs) != len(boxes):
                raise ValueError(f"bounds: {len(boxes)} Box attributes, got {len(pairs)} pairs")
            given = {leaf.names[i]: pair for (leaf, i), pair in zip(boxes, pairs)}
        for leaf, i in boxes:
            name = leaf.names[i]
            if name in given:
                try:
                    low, high = (float(v) for v in given[name])
                except (TypeError, ValueError):
                    raise ValueError(f"bounds of `{name}`: expected (low, high), got {given[name]!r}") from None
                leaf.low[i], leaf.high[i] = low, high
            low, high = leaf.low[i], leaf.high[i]
            if not (np.isfinite(low) and np.isfinite(high)):
                raise ValueError(
                    f"`{name}` has bounds [{low}, {high}] in the space: give finite ones with "
                    f"bounds={{'{name}': (low, high)}}"
                )
            if not low < high:
                raise ValueError(f"bounds of `{name}`: [{low}, {high}] needs low < high")
        for leaf in self._leaves:
            if isinstance(leaf, _BoxLeaf):
                # The Rust schema keeps the bounds as float32: encode with the same numbers.
                leaf.low = leaf.low.astype(np.float32).astype(np.float64)
                leaf.high = leaf.high.astype(np.float32).astype(np.float64)
                leaf.span = leaf.high - leaf.low

    def _apply_values(self, values: Mapping[str, Sequence[str]]) -> None:
        categorical = {n: (leaf, i) for leaf in self._leaves if isinstance(leaf, _DiscreteLeaf) for i, n in enumerate(leaf.names)}
        for name, names in values.items():
            if name not in categorical:
                raise ValueError(
                    f"values given for `{name}`, which is not a categorical attribute "
                    f"(categorical: {', '.join(categorical) or 'none'})"
                )
            leaf, i = categorical[name]
            names = [str(v) for v in names]
            if len(names) != leaf.sizes[i]:
                raise ValueError(f"values of `{name}`: the space has {leaf.sizes[i]} values, got {len(names)} names")
            leaf.values[i] = names

    # -- use ------------------------------------------------------------------------------

    @property
    def width(self) -> int:
        """Width of the state vector."""
        return self._width

    @property
    def names(self) -> List[str]:
        """The attribute names, in order."""
        return [name for name, _ in self.attributes]

    def schema(self, actions: Sequence[str], action_name: str = "Action") -> Schema:
        """The :class:`tdfalcon.Schema` of these attributes with the given actions."""
        return Schema(self.attributes, list(actions), action_name=action_name)

    def encode(self, obs: Any) -> np.ndarray:
        """The state vector (float32) of one observation (numpy; :attr:`native` gives the
        same bytes faster)."""
        return self.encode_counting(obs)[0]

    def encode_counting(self, obs: Any) -> Tuple[np.ndarray, int]:
        """The state vector and how many ``Box`` values were clipped to their bounds (the
        reference implementation of :attr:`native`'s ``encode``)."""
        out = np.zeros(self._width, dtype=np.float32)
        clipped = 0
        for leaf in self._leaves:
            clipped += leaf.write(obs, out)
        return out, clipped


def encoder_for(space: gym.Space, **kwargs: Any) -> SpaceEncoder:
    """A :class:`SpaceEncoder` for ``space`` (keywords as the class takes)."""
    return SpaceEncoder(space, **kwargs)


def _action_names(space: gym.Space, actions: Optional[Sequence[str]]) -> List[str]:
    if not isinstance(space, spaces.Discrete):
        raise TypeError(f"FALCON chooses among discrete actions: the action space must be Discrete, got {space}")
    n = int(space.n)
    if actions is None:
        return [_value_name(int(space.start) + k) for k in range(n)]
    _check_strings(actions, "actions")
    actions = list(actions)
    if len(actions) != n:
        raise ValueError(f"actions: the action space has {n} actions, got {len(actions)} names")
    return actions


class FalconObservation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """An environment whose observations are FALCON state vectors, with the task's schema.

    Args:
        env: any Gymnasium environment with a ``Discrete`` action space and an observation
            space :class:`SpaceEncoder` takes.
        names, bounds, values: as for :class:`SpaceEncoder`.
        actions: names of the actions, in index order (``v0``, ``v1``, ... by default).
        action_name: the action attribute's name in rules (``"Action"``).

    The observation space becomes ``Box(0, 1, (width,), float32)``; :attr:`schema` declares
    the attributes for rules (``agent.insert_rules(text, schema=env.schema)``). ``info`` gains
    ``"clipped"`` (``Box`` values clipped at this step) and, when the environment reports
    ``"action_mask"``, it is passed on as a bool array, the feasibility mask the agent and
    :func:`tdfalcon.train` use. Rewards are not changed: see :mod:`tdfalcon.rewards`.

    The wrapper pickles when the wrapped environment does.
    """

    def __init__(
        self,
        env: gym.Env,
        names: Optional[Sequence[str]] = None,
        bounds: Union[None, Mapping[str, Bounds], Sequence[Bounds]] = None,
        values: Optional[Mapping[str, Sequence[str]]] = None,
        actions: Optional[Sequence[str]] = None,
        action_name: str = "Action",
    ) -> None:
        if not isinstance(env, gym.Env):
            raise TypeError(f"env must be a gymnasium.Env, got {type(env).__name__}")
        if not isinstance(action_name, str):
            raise TypeError(f"action_name must be a string, got {action_name!r}")
        gym.utils.RecordConstructorArgs.__init__(
            self, names=names, bounds=bounds, values=values, actions=actions, action_name=action_name
        )
        gym.ObservationWrapper.__init__(self, env)
        self.encoder = SpaceEncoder(env.observation_space, names=names, bounds=bounds, values=values)
        self.schema: Schema = self.encoder.schema(_action_names(env.action_space, actions), action_name)
        self.observation_space = spaces.Box(0.0, 1.0, (self.encoder.width,), np.float32)
        #: Box values clipped to their bounds since the wrapper was made.
        self.clipped = 0
        self._last_clipped = 0

    def observation(self, observation: Any) -> np.ndarray:
        x, clipped = self.encoder.native.encode(observation)
        self.clipped += clipped
        self._last_clipped = clipped
        return x

    def _info(self, info: Dict[str, Any]) -> Dict[str, Any]:
        info = dict(info)
        info["clipped"] = self._last_clipped
        if "action_mask" in info:
            info["action_mask"] = np.asarray(info["action_mask"]).astype(bool)
        return info

    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None):
        obs, info = self.env.reset(seed=seed, options=options)
        return self.observation(obs), self._info(info)

    def step(self, action: Any):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self.observation(obs), reward, terminated, truncated, self._info(info)
