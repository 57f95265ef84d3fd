"""Registration of the Gymnasium environments, also called by Gymnasium itself through the
``gymnasium.envs`` entry point (pyproject.toml), so that ``gymnasium.make("tdfalcon/Minefield-v0")``
works without importing ``tdfalcon`` first."""

from __future__ import annotations


def register_envs() -> None:
    """Register ``tdfalcon/Minefield-v0`` (once)."""
    import gymnasium

    if "tdfalcon/Minefield-v0" not in gymnasium.registry:
        gymnasium.register(
            id="tdfalcon/Minefield-v0",
            entry_point="tdfalcon.env:MinefieldEnv",
            nondeterministic=False,
        )
