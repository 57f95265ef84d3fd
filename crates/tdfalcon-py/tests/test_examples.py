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


IMPERFECT = [(name, rule_set) for name in ("cartpole", "mountaincar") for rule_set in ("partial", "wrong")]


@pytest.mark.parametrize("name, rule_set", IMPERFECT)
def test_imperfect_rule_sets_are_variants_of_the_full_set_that_fall_short_alone(name, rule_set):
    """A partial set is some of the full set's rules; a wrong set is the full set with one
    rule's action reversed. Alone, each ends below both the threshold and the full set
    (CartPole: about 55 and 19 against 500; MountainCar: about -190 and -200 against -119.6;
    docs/results/gymnasium.md, "Imperfect rules")."""
    task = gym_tasks.TASKS[name]
    env = task.make()
    full = [line for line in task.rule_file().read_text().splitlines() if line and not line.startswith("#")]
    variant = [line for line in task.rule_file(rule_set).read_text().splitlines() if line and not line.startswith("#")]
    if rule_set == "partial":
        assert 0 < len(variant) < len(full) and set(variant) <= set(full)
    else:
        assert len(variant) == len(full) and sum(a != b for a, b in zip(full, variant)) == 1
    agent = task.make_agent(env, seed=0, rules=True, rule_set=rule_set)
    assert agent.node_count == env.schema.check_rules(task.rule_file(rule_set))
    alone = tdfalcon.evaluate(agent, env, 3, seed=0)["mean_return"]
    full_alone = tdfalcon.evaluate(task.make_agent(env, seed=0, rules=True), env, 3, seed=0)["mean_return"]
    assert alone < min(task.threshold, full_alone)


def test_an_unknown_rule_set_is_refused():
    with pytest.raises(ValueError, match="unknown rule set 'half'"):
        gym_tasks.TASKS["cartpole"].rule_file("half")


@pytest.mark.parametrize("name, episodes", [("cartpole", 3), ("cliffwalking", 3), ("frozenlake", 3)])
def test_deterministic_rule_sets_alone_reach_the_threshold(name, episodes):
    task = gym_tasks.TASKS[name]
    env = task.make()
    agent = task.make_agent(env, seed=0, rules=True)
    result = tdfalcon.evaluate(agent, env, episodes, seed=0)
    assert result["no_node_steps"] == 0
    assert result["mean_return"] >= task.threshold


def _cartpole_after_learning(extra, steps=3000):
    task = gym_tasks.TASKS["cartpole"]
    env = task.make()
    agent = task.make_agent(env, seed=0, rules=True, extra=extra)
    tdfalcon.train(agent, env, 10**9, eval_episodes=0, reward_scaling=task.scaling(), seed=0, max_env_steps=steps, progress=False)
    rule_nodes = [n for n in range(agent.node_count) if agent.provenance(n)[0] == "rule"]
    return agent, env, rule_nodes


def test_learning_keeps_the_cartpole_rules_only_with_rule_keep():
    """Without the rule options the small nodes that learning commits out-compete the rule
    boxes and the greedy return falls from 500 within a few thousand steps; with the rule
    choice bonus (RULES_KEEP) the rules keep deciding and the return stays at 500."""
    plain, env, _ = _cartpole_after_learning(None)
    assert tdfalcon.evaluate(plain, env, 5, seed=0)["mean_return"] < 200
    kept, env, rules = _cartpole_after_learning(gym_tasks.RULES_KEEP)
    result = tdfalcon.evaluate(kept, env, 5, seed=0)
    assert result["mean_return"] >= 475
    assert len(rules) == 4 and kept.node_count > 4  # learning still committed nodes


def _rule_learning_steps(extra, steps=1000):
    """Transitions of a CartPole run with rules whose learning presentation a rule node took."""
    task = gym_tasks.TASKS["cartpole"]
    env = task.make()
    agent = task.make_agent(env, seed=0, rules=True, extra=extra)
    scale = tdfalcon.rewards.scaling_for(task.scaling(), agent.params["td"]["discount"])
    obs, _ = env.reset(seed=0)
    taken = 0
    for _ in range(steps):
        action = agent.act(obs)
        nxt, reward, terminated, truncated, _ = env.step(action)
        report = agent.learn(obs, action, scale(reward, terminated), nxt, terminated)
        taken += agent.provenance(report["node"])[0] == "rule"
        obs = env.reset()[0] if terminated or truncated else nxt
    return agent, taken


def test_refined_rules_learn_and_keep_their_boxes():
    """At CartPole's state vigilance (0.85) a rule on two of four attributes never wins a
    learning presentation; with RULES_REFINE (rule_learning_match = "constrained") rule nodes
    learn the transitions of their action inside their box, their state templates unchanged."""
    _, plain = _rule_learning_steps(gym_tasks.RULES_KEEP)
    assert plain == 0
    refined, taken = _rule_learning_steps(gym_tasks.RULES_REFINE)
    assert taken > 100
    fresh = gym_tasks.TASKS["cartpole"].make_agent(gym_tasks.TASKS["cartpole"].make(), seed=0, rules=True)
    for n in range(4):
        assert refined.provenance(n)[0] == "rule"
        assert list(refined.weights(n, 0)) == list(fresh.weights(n, 0))
