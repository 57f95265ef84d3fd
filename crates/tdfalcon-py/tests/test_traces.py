"""Eligibility traces on a real Gymnasium task: ``td.trace_cut`` decides whether a random
step's outcome reaches back along the path that led to it."""

import gymnasium as gym
import numpy as np
import pytest

import tdfalcon
from tdfalcon.rewards import DiscountedMinMax

SCALING = DiscountedMinMax(-100.0, 0.0)


def _env():
    return tdfalcon.FalconObservation(
        gym.make("CliffWalking-v1", max_episode_steps=200), names=["Cell"], values={"Cell": [f"c{i}" for i in range(48)]}
    )


def _trained(td, epsilon):
    """An agent of the settings rule with ``td`` on top, trained 3 000 steps at a constant ε."""
    env = _env()
    settings = tdfalcon.settings_for(env, 3000, SCALING)
    settings["td"] = dict(settings["td"], **td)
    settings["exploration"] = dict(settings["exploration"], epsilon_start=epsilon, epsilon_floor=epsilon)
    agent = tdfalcon.agent_for(env, seed=3, **settings)
    tdfalcon.train(agent, env, 10**9, eval_episodes=0, reward_scaling=SCALING, seed=3, max_env_steps=3000, progress=False)
    return agent


def _weights(agent):
    return [agent.network.weights_array(channel) for channel in range(3)]


def _same(a, b):
    return all(np.array_equal(x, y) for x, y in zip(_weights(a), _weights(b)))


def test_watkins_traces_under_pure_exploration_are_one_step_q_learning():
    # Every action is explored, so every step drops the earlier traces before they move.
    none = _trained({"trace_decay": 0.0}, 1.0)
    watkins = _trained({"trace_decay": 0.5, "trace_cut": "watkins"}, 1.0)
    naive = _trained({"trace_decay": 0.5}, 1.0)
    assert _same(none, watkins)
    assert not _same(none, naive)


def test_watkins_traces_reach_back_along_greedy_steps():
    # With mostly greedy steps the traces carry errors back, so the networks differ.
    none = _trained({"trace_decay": 0.0}, 0.1)
    watkins = _trained({"trace_decay": 0.5, "trace_cut": "watkins"}, 0.1)
    assert not _same(none, watkins)


def test_an_unknown_cut_is_refused_by_name():
    env = _env()
    settings = tdfalcon.settings_for(env, 3000, SCALING)
    settings["td"] = dict(settings["td"], trace_cut="sometimes")
    with pytest.raises(ValueError, match="trace_cut"):
        tdfalcon.agent_for(env, seed=0, **settings)
