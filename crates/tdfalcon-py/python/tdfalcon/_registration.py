"""Registration of the Gymnasium environments, run when ``tdfalcon`` is imported.

Gymnasium 1.x (which the package requires) no longer reads the ``gymnasium.envs`` entry points
of older versions; its way to make an environment of a package not yet imported is the
module prefix: ``gymnasium.make("tdfalcon:tdfalcon/Minefield-v0")`` imports ``tdfalcon``, which
registers ``tdfalcon/Minefield-v0`` here."""

from __future__ import annotations


def register_envs() -> None:
    """Register ``tdfalcon/Minefield-v0`` (once)."""
    import gymnasium

    from gymnasium.envs.registration import WrapperSpec

    if "tdfalcon/Minefield-v0" not in gymnasium.registry:
        gymnasium.register(
            id="tdfalcon/Minefield-v0",
            entry_point="tdfalcon.env:MinefieldEnv",
            nondeterministic=False,
            # Outside gym.make's TimeLimit: a cut by max_episode_steps is a time-out.
            additional_wrappers=(
                WrapperSpec("TimeoutOutcome", "tdfalcon.env:TimeoutOutcome", kwargs={}),
            ),
        )
