"""Rule trust labelled by each decision's TD error, and rules kept under per-action evaluation,
on a real CartPole-v1 with the example rule set of one reversed rule
(examples/rules/cartpole-wrong.rules: FallingRight pushes left)."""

import pathlib
import sys

import pytest

import tdfalcon

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "examples"))
import gym_tasks  # noqa: E402

CARTPOLE = gym_tasks.TASKS["cartpole"]


def _trained(trust, steps=6000):
    """The settings rule's agent with the wrong set kept as gym_tasks.RULES_OFFER keeps it,
    its trust replaced by ``trust``; each rule's exploiting decisions after ``steps``."""
    env = CARTPOLE.make()
    settings = tdfalcon.settings_for(env, steps, CARTPOLE.scaling())
    for section, values in dict(gym_tasks.RULES_OFFER, trust=trust).items():
        settings[section] = {**settings.get(section, {}), **values}
    agent = tdfalcon.agent_for(env, seed=3, **settings)
    agent.insert_rules(CARTPOLE.rule_file("wrong"), schema=env.schema)
    tdfalcon.train(agent, env, 10**9, eval_episodes=0, reward_scaling=CARTPOLE.scaling(), seed=3, max_env_steps=steps, progress=False)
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
        tdfalcon.agent_for(CARTPOLE.make(), seed=0, trust=trust)
