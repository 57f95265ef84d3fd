"""TDFalcon.learn_value: a learning presentation of a value the caller worked out."""

import math

import gymnasium as gym
import numpy as np
import pytest

import tdfalcon
from tdfalcon.rewards import DiscountedMinMax


@pytest.fixture
def agent_and_state():
    env = tdfalcon.FalconObservation(
        gym.make("CliffWalking-v1", max_episode_steps=200), names=["Cell"], values={"Cell": [f"c{i}" for i in range(48)]}
    )
    agent = tdfalcon.agent_for(env, seed=0, **tdfalcon.settings_for(env, 1000, DiscountedMinMax(-100.0, 0.0)))
    state, _ = env.reset(seed=0)
    return agent, state


def test_the_value_is_what_the_state_and_action_then_read(agent_and_state):
    # The settings rule overwrites a node's Q with what it learns, one node per cell and action.
    agent, state = agent_and_state
    initial = agent.q_values(state)
    first = agent.learn_value(state, 2, 0.7)
    assert first["committed"]
    q = agent.q_values(state)
    assert q[2] == pytest.approx(0.7)
    assert np.array_equal(np.delete(q, 2), np.delete(initial, 2))
    again = agent.learn_value(state, 2, 0.25)
    assert (again["node"], again["committed"]) == (first["node"], False)
    assert agent.q_values(state)[2] == pytest.approx(0.25)
    assert agent.node_count == 1


@pytest.mark.parametrize("q", [1.5, -0.1, math.nan, math.inf])
def test_a_value_outside_the_unit_interval_is_refused(agent_and_state, q):
    agent, state = agent_and_state
    with pytest.raises(ValueError, match="q .* is not in"):
        agent.learn_value(state, 0, q)
    assert agent.node_count == 0


def test_a_bad_action_or_state_is_refused(agent_and_state):
    agent, state = agent_and_state
    with pytest.raises(ValueError):
        agent.learn_value(state, 9, 0.5)
    with pytest.raises(ValueError):
        agent.learn_value(np.full_like(state, 2.0), 0, 0.5)
    assert agent.node_count == 0
