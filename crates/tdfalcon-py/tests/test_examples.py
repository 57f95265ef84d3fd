"""The example tasks' rule sets parse against their schemas and, alone, do what they say."""

import pathlib
import sys

import pytest

import tdfalcon

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "examples"))
import gym_tasks  # noqa: E402


@pytest.mark.parametrize("name", sorted(gym_tasks.TASKS))
def test_rule_set_parses_and_is_inserted(name):
    task = gym_tasks.TASKS[name]
    env = task.make()
    count = env.schema.check_rules(gym_tasks.RULES / task.rules)
    agent = task.make_agent(env, seed=0, rules=True)
    assert agent.node_count == count


@pytest.mark.parametrize("name, episodes", [("cartpole", 3), ("cliffwalking", 3), ("frozenlake", 3)])
def test_deterministic_rule_sets_alone_reach_the_threshold(name, episodes):
    task = gym_tasks.TASKS[name]
    env = task.make()
    agent = task.make_agent(env, seed=0, rules=True)
    result = tdfalcon.evaluate(agent, env, episodes, seed=0)
    assert result["no_node_steps"] == 0
    assert result["mean_return"] >= task.threshold
