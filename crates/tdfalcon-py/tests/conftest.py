"""Shared fixtures: observations from real minefield trials."""

import numpy as np
import pytest

import tdfalcon


def collect_observations(count=200, seed=0):
    """Observations and masks met by a random walk over several fields (fixed seeds)."""
    env = tdfalcon.MinefieldEnv()
    rng = np.random.default_rng(seed)
    out = []
    trial = 0
    while len(out) < count:
        obs, info = env.reset(seed=50_000 + trial)
        trial += 1
        while len(out) < count:
            out.append((obs, info["action_mask"]))
            action = int(rng.choice(np.flatnonzero(info["action_mask"])))
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
    return out


@pytest.fixture(scope="session")
def observations():
    return collect_observations()
