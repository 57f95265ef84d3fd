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

Errors raised by the Rust library keep its messages: ``ValueError`` for bad parameters and
inputs (:class:`RulesError` and :class:`AgentFileError` are ``ValueError`` subclasses),
``TypeError`` for arguments of the wrong kind, ``OSError`` for files that cannot be read or
written, ``IndexError`` for node or channel indices out of range.
"""

from __future__ import annotations

from . import _tdfalcon
from ._tdfalcon import (
    AgentFileError,
    FusionART,
    Minefield,
    RulesError,
    TDFalcon,
    complement_code,
    minefield_schema,
    rules_text,
)
from .env import MinefieldEnv, run_episode

__version__ = _tdfalcon.__version__

__all__ = [
    "AgentFileError",
    "FusionART",
    "Minefield",
    "MinefieldEnv",
    "RulesError",
    "TDFalcon",
    "complement_code",
    "minefield_schema",
    "rules_text",
    "run_episode",
    "__version__",
]


from ._registration import register_envs

register_envs()
