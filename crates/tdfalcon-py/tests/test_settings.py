"""tdfalcon.settings_for: one settings rule derived from a task's spaces, scaling and budget."""

import gymnasium as gym
import pytest

import tdfalcon
from tdfalcon.rewards import DiscountedMinMax, MinMax, RunningMinMax, Unit


def _cliffwalking():
    cells = {"Cell": [f"c{i}" for i in range(48)]}
    return tdfalcon.FalconObservation(
        gym.make("CliffWalking-v1", max_episode_steps=200), names=["Cell"], values=cells, actions=["Up", "Right", "Down", "Left"]
    )


def _cartpole():
    bounds = {"x1": (-3.0, 3.0), "x3": (-3.5, 3.5)}
    return tdfalcon.FalconObservation(gym.make("CartPole-v1"), bounds=bounds)


def test_categorical_states_get_a_node_per_cell_and_numeric_ones_boxes():
    assert tdfalcon.settings_for(_cliffwalking(), 1000)["state"] == {"vigilance": 1.0}
    assert tdfalcon.settings_for(_cartpole(), 1000)["state"] == {"vigilance": 0.9}


@pytest.mark.parametrize(
    "scaling, q",
    [(None, 0.0), (Unit(), 0.0), (DiscountedMinMax(-100.0, 0.0), 1.0), (DiscountedMinMax(-10.0, 20.0), 1 / 3), (MinMax(-1.0, 3.0), 0.25)],
)
def test_the_initial_q_is_the_scaled_value_of_a_zero_return(scaling, q):
    td = tdfalcon.settings_for(_cartpole(), 1000, scaling)["td"]
    assert td["initial_q"] == pytest.approx(q)
    assert td["discount"] == 0.99


def test_the_learning_rate_is_kestens_per_node_rate_with_a_floor_of_a_tenth():
    td = tdfalcon.settings_for(_cartpole(), 1000)["td"]
    assert (td["learning_rate_schedule"], td["learning_rate"]) == ("sign-changes", 0.1)
    agent = tdfalcon.agent_for(_cartpole(), seed=0, **tdfalcon.settings_for(_cartpole(), 1000))
    assert agent.params["td"]["learning_rate_schedule"] == "sign-changes"


def test_epsilon_reaches_its_floor_at_half_the_budget():
    e = tdfalcon.settings_for(_cartpole(), 20_000)["exploration"]
    assert e["epsilon_start"] - e["epsilon_decay"] * 10_000 == pytest.approx(e["epsilon_floor"])


@pytest.mark.parametrize(
    "args, error, match",
    [
        ((0,), ValueError, "budget"),
        ((1000, RunningMinMax()), ValueError, "declared bounds"),
        ((1000, MinMax(1.0, 2.0)), ValueError, "zero return is outside"),
    ],
)
def test_what_the_rule_cannot_use_is_refused(args, error, match):
    with pytest.raises(error, match=match):
        tdfalcon.settings_for(_cartpole(), *args)
    with pytest.raises(TypeError, match="Schema"):
        tdfalcon.settings_for(gym.make("CartPole-v1"), 1000)


def test_the_rule_learns_the_cliff_walk_where_the_tabular_settings_loop():
    """With the scaling of the Gymnasium table, the rule's agent walks the optimal path (-13)
    after 50 000 steps; the one-hot settings of examples/gym_tasks.py loop until the time limit
    on every seed of docs/results/gymnasium.md (-200)."""
    env = _cliffwalking()
    scaling = DiscountedMinMax(-100.0, 0.0)
    agent = tdfalcon.agent_for(env, seed=100, **tdfalcon.settings_for(env, 50_000, scaling))
    tdfalcon.train(agent, env, 10**9, eval_episodes=0, reward_scaling=scaling, seed=100, max_env_steps=50_000, progress=False)
    assert tdfalcon.evaluate(agent, env, 5, seed=100)["mean_return"] == -13.0
