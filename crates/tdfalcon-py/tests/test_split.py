"""State splitting (``split``) on real Gymnasium tasks: boxes that start as the whole state
space and are cut where the TD errors differ, and the settings it needs."""

import gymnasium as gym
import numpy as np
import pytest

import tdfalcon
from tdfalcon.rewards import DiscountedMinMax

SCALING = DiscountedMinMax(0.0, 1.0)
SPLIT = {"split": {"statistic": 3.0}, "state": {"vigilance": 0.0}, "performance": {"coverage": 1.0}}


def _cartpole():
    return tdfalcon.FalconObservation(
        gym.make("CartPole-v1"),
        names=["CartPosition", "CartVelocity", "PoleAngle", "PoleAngularVelocity"],
        bounds={"CartPosition": (-2.4, 2.4), "CartVelocity": (-3.0, 3.0), "PoleAngle": (-0.21, 0.21), "PoleAngularVelocity": (-3.5, 3.5)},
    )


def _settings(env, steps, extra):
    settings = tdfalcon.settings_for(env, steps, SCALING)
    for section, values in extra.items():
        settings[section] = dict(settings.get(section, {}), **values)
    return settings


def _trained(steps, seed=4):
    env = _cartpole()
    agent = tdfalcon.agent_for(env, seed=seed, **_settings(env, steps, SPLIT))
    tdfalcon.train(agent, env, 10**9, eval_episodes=0, reward_scaling=SCALING, seed=seed, max_env_steps=steps, progress=False)
    return agent


def _boxes(agent):
    """Per node, the lower and upper bounds of its state box (complement-coded weights)."""
    w = agent.network.weights_array(0)
    return w[:, 0::2], 1.0 - w[:, 1::2]


def test_the_boxes_of_each_action_partition_the_state_space():
    agent = _trained(5000)
    low, high = _boxes(agent)
    actions = agent.network.weights_array(1).argmax(axis=1)
    assert 4 < agent.node_count < 200
    # Each action's boxes fill the unit box exactly: their volumes sum to 1, and random
    # states lie in one box of each action (boundaries aside).
    volumes = np.prod(high - low, axis=1)
    for a in (0, 1):
        assert volumes[actions == a].sum() == pytest.approx(1.0, abs=1e-5)
    rng = np.random.default_rng(0)
    for x in rng.random((200, 4)):
        inside = np.all((low <= x) & (x <= high), axis=1)
        assert [int(inside[actions == a].sum()) for a in (0, 1)] == [1, 1]


def test_the_same_seed_cuts_the_same_boxes():
    a, b = _trained(3000), _trained(3000)
    assert a.node_count > 2  # boxes were cut: one whole box per action to begin with
    assert all(np.array_equal(a.network.weights_array(k), b.network.weights_array(k)) for k in range(3))


def test_a_saved_agent_goes_on_cutting_as_the_original(tmp_path):
    env = _cartpole()
    settings = _settings(env, 6000, SPLIT)
    agents = [tdfalcon.agent_for(env, seed=2, **settings) for _ in range(2)]
    for agent in agents:
        tdfalcon.train(agent, env, 10**9, eval_episodes=0, reward_scaling=SCALING, seed=2, max_env_steps=3000, progress=False)
    agents[0].save(tmp_path / "agent.falcon")
    loaded = tdfalcon.TDFalcon.load(tmp_path / "agent.falcon")
    for agent in (agents[1], loaded):
        tdfalcon.train(agent, env, 10**9, eval_episodes=0, reward_scaling=SCALING, seed=3, max_env_steps=3000, progress=False)
    assert loaded.node_count == agents[1].node_count
    assert all(np.array_equal(loaded.network.weights_array(k), agents[1].network.weights_array(k)) for k in range(3))


def test_splitting_names_what_it_needs():
    env = _cartpole()
    settings = _settings(env, 1000, {"split": {"statistic": 3.0}})
    with pytest.raises(ValueError, match="needs state.vigilance = 0"):
        tdfalcon.agent_for(env, seed=0, **settings)
    settings = _settings(env, 1000, dict(SPLIT, split={"statistic": 3.0, "bins": 100}))
    with pytest.raises(ValueError, match="split.bins = 100"):
        tdfalcon.agent_for(env, seed=0, **settings)


def test_a_one_hot_state_is_refused_when_learning():
    env = tdfalcon.FalconObservation(gym.make("FrozenLake-v1", is_slippery=False), names=["Cell"], values={"Cell": [f"c{i}" for i in range(16)]})
    agent = tdfalcon.agent_for(env, seed=0, **_settings(env, 1000, SPLIT))
    with pytest.raises(ValueError, match="complement-coded pairs"):
        tdfalcon.train(agent, env, 10**9, eval_episodes=0, reward_scaling=DiscountedMinMax(0.0, 1.0), seed=0, max_env_steps=100, progress=False)
    assert agent.node_count == 0


def test_the_partition_reads_back_as_rules():
    agent = _trained(5000)
    env = _cartpole()
    text = agent.extract_rules(schema=env.schema, decimals=3)
    rules = [line for line in text.splitlines() if line.startswith("N")]
    # One rule per box and action; the boxes are cut, so some rule bounds an attribute.
    assert len(rules) == agent.node_count
    assert any("<=" in rule or ">=" in rule or " in [" in rule for rule in rules)
