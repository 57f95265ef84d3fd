"""FALCON / TD-FALCON: fusion ART networks that learn by reinforcement and take IF-THEN rules.

Python bindings of the Rust library of the same name (Teng, Tan & Tan, IJCNN 2008).

- :class:`FusionART` -- a fusion ART network with any number of channels.
- :class:`TDFalcon` -- the TD-FALCON agent: epsilon-greedy action selection, TD learning of
  Q values, rule insertion (:meth:`TDFalcon.insert_rules`), extraction and refinement report,
  agent files compatible with the ``tdfalcon`` command.
- :class:`MinefieldEnv` -- the minefield navigation task as a ``gymnasium.Env``, registered
  as ``tdfalcon/Minefield-v0``.
- :func:`run_episode` -- one episode of an agent on an environment.
- :func:`rules_text` -- the rule sets shipped with the project (``"p1"``, ``"n"``, ``"p2"``).

Any other task (see ``docs/results/gymnasium.md``):

- :class:`Schema` -- a task's attributes (numeric with bounds, categorical with values) and
  actions; rules are parsed and checked against it and inserted with
  ``TDFalcon.insert_rules(rules, schema=...)``.
- :class:`FalconObservation` -- a Gymnasium wrapper turning ``Box``, ``Discrete``,
  ``MultiBinary``, ``MultiDiscrete``, ``Tuple`` and ``Dict`` observations into state vectors,
  with the matching schema (:class:`SpaceEncoder` does the encoding, :class:`NativeEncoder`
  the same in Rust).
- :mod:`tdfalcon.rewards` -- reward scalings into [0, 1] (:class:`MinMax`,
  :class:`DiscountedMinMax`, :class:`RunningMinMax`).
- :func:`train`, :func:`evaluate`, :class:`History`, :func:`agent_for`, :func:`settings_for` -- the training driver.

Errors raised by the Rust library keep its messages: ``ValueError`` for bad parameters and
inputs (:class:`RulesError` and :class:`AgentFileError` are ``ValueError`` subclasses),
``TypeError`` for arguments of the wrong kind, ``OSError`` for files that cannot be read or
written, ``IndexError`` for node or channel indices out of range.

Size limits, shared with the agent file reader and the ``tdfalcon`` command, so that every
agent made here saves and loads again: :data:`MAX_NETWORK_WIDTH` (2**24) elements a network's
node may have (each channel, and their sum: ``state_width + actions + 2`` for an agent;
``TDFalcon(actions=2**31)`` is a ``ValueError`` naming ``actions``), and
:data:`MAX_AGENT_FILE_BYTES` (256 MiB), the largest agent file ``load`` reads and so ``save``
writes. Agent and rule files must be regular files (a FIFO is refused, not waited on).
"""

from __future__ import annotations

from . import _tdfalcon
from ._tdfalcon import (
    MAX_AGENT_FILE_BYTES,
    MAX_NETWORK_WIDTH,
    AgentFileError,
    FusionART,
    Minefield,
    NativeEncoder,
    RulesError,
    Schema,
    TDFalcon,
    complement_code,
    minefield_schema,
    rules_text,
)
from .env import MinefieldEnv, run_episode
from . import rewards
from .rewards import DiscountedMinMax, MinMax, RunningMinMax
from .spaces import FalconObservation, SpaceEncoder
from .training import History, agent_for, evaluate, settings_for, train

__version__ = _tdfalcon.__version__

__all__ = [
    "MAX_AGENT_FILE_BYTES",
    "MAX_NETWORK_WIDTH",
    "AgentFileError",
    "DiscountedMinMax",
    "FalconObservation",
    "History",
    "MinMax",
    "RunningMinMax",
    "SpaceEncoder",
    "agent_for",
    "evaluate",
    "settings_for",
    "rewards",
    "train",
    "FusionART",
    "Minefield",
    "MinefieldEnv",
    "NativeEncoder",
    "RulesError",
    "Schema",
    "TDFalcon",
    "complement_code",
    "minefield_schema",
    "rules_text",
    "run_episode",
    "__version__",
]


from ._registration import register_envs

register_envs()
