"""Rule trust labelled by each decision's TD error, and rules kept under per-action evaluation,
on a real CartPole-v1 with a rule set of one reversed rule."""

import gymnasium as gym
import pytest

import tdfalcon
from tdfalcon.rewards import DiscountedMinMax

# The CartPole rule set with FallingRight reversed (examples/rules/cartpole-wrong.rules).
WRONG = """
FallingRight: IF PoleAngle >= 0 AND PoleAngularVelocity >= 0 THEN Push Left
FallingLeft:  IF PoleAngle <= 0 AND PoleAngularVelocity <= 0 THEN Push Left
RecoverRight: IF PoleAngle <= 0 AND PoleAngularVelocity >= 0.3 THEN Push Right
RecoverLeft:  IF PoleAngle >= 0 AND PoleAngularVelocity <= -0.3 THEN Push Left
"""
BOUNDS = {"CartPosition": (-2.4, 2.4), "CartVelocity": (-3.0, 3.0), "PoleAngle": (-0.21, 0.21), "PoleAngularVelocity": (-3.5, 3.5)}
NAMES = ["CartPosition", "CartVelocity", "PoleAngle", "PoleAngularVelocity"]
KEPT = dict(
    knowledge={"rule_choice_bonus": 1.0, "rule_match": "constrained"},
    learning={"credit_deciding_node": "never"},
)


def _cartpole():
    return tdfalcon.FalconObservation(gym.make("CartPole-v1"), names=NAMES, bounds=BOUNDS, actions=["Left", "Right"], action_name="Push")


def _trained(trust, steps=6000):
    env = _cartpole()
    settings = tdfalcon.settings_for(env, steps, DiscountedMinMax(0.0, 1.0))
    for section, values in dict(KEPT, trust=trust).items():
        settings[section] = {**settings.get(section, {}), **values}
    agent = tdfalcon.agent_for(env, seed=3, **settings)
    agent.insert_rules(WRONG, schema=env.schema)
    tdfalcon.train(agent, env, 10**9, eval_episodes=0, reward_scaling=DiscountedMinMax(0.0, 1.0), seed=3, max_env_steps=steps, progress=False)
    return {r["rule"]: r["selections"] for r in agent.refinement_report()}, agent


def test_the_td_error_silences_the_reversed_rule_and_keeps_the_recovery_rules():
    kept, _ = _trained({"rule_trust": False})
    trusted, agent = _trained({"rule_trust": True, "evidence": "td-error"})
    assert agent.params["trust"]["evidence"] == "td-error"
    # Kept without trust, the reversed rule decides wherever it holds, all along.
    assert kept["FallingRight"] > 1000
    # With the TD error as evidence it loses its say within its first failures.
    assert trusted["FallingRight"] < 100
    # The rules for a pole swinging back, whose decisions never precede a fall, go on deciding.
    assert trusted["RecoverRight"] + trusted["RecoverLeft"] > 300


@pytest.mark.parametrize(
    "trust, match",
    [
        ({"evidence": "td-errors"}, "td-errors"),
        ({"refutation_margin": 2.0}, "trust.refutation_margin"),
        ({"refutation_rate": -0.5}, "trust.refutation_rate"),
    ],
)
def test_bad_evidence_options_are_refused_by_name(trust, match):
    with pytest.raises(ValueError, match=match):
        tdfalcon.agent_for(_cartpole(), seed=0, trust=trust)
