"""scripts/exact_returns.py: a policy's expected return from a toy-text task's model, checked
against what the environment itself gives (the runs it is applied to are
docs/results/gymnasium-baselines.md's, "Exact returns")."""

import pathlib
import sys

import numpy as np
import pytest

pytest.importorskip("gymnasium")

SCRIPTS = pathlib.Path(__file__).resolve().parents[3] / "scripts"
sys.path.insert(0, str(SCRIPTS))

import compare_gym  # noqa: E402
import exact_returns  # noqa: E402


def model(task: str) -> exact_returns.Model:
    spec = compare_gym.TASKS[task]
    return exact_returns.Model(dict(env_id=spec.env_id, make_kwargs=spec.make_kwargs))


def test_frozenlake_without_slips_is_solved_or_failed_for_certain():
    m = model("frozenlake")
    assert m.deterministic
    assert m.optimum() == pytest.approx(1.0)
    assert m.expected_return(m.discounted_optimal_policy()) == pytest.approx(1.0)
    # Always "Left" (action 0) from the top-left corner never leaves it: no reward.
    assert m.expected_return([[0]] * 16) == 0.0


@pytest.mark.parametrize("task,episodes", [("frozenlake-slippery", 4000), ("taxi", 1500)])
def test_expected_return_agrees_with_the_environment(task, episodes):
    """The finite-horizon sum against the environment's own episodes: a uniform random policy
    and the discounted optimum, within four standard errors of the sample mean."""
    m = model(task)
    assert not m.deterministic
    n_actions = m.prob.shape[1]
    for policy in ([list(range(n_actions))] * m.prob.shape[0], m.discounted_optimal_policy()):
        returns = []
        for k in range(episodes):
            rng = np.random.default_rng(k)
            obs, _ = m.env.reset(seed=10_000 + k)
            total, done = 0.0, False
            while not done:
                actions = policy[int(obs)]
                obs, r, term, trunc, _ = m.env.step(actions[rng.integers(len(actions))])
                total += float(r)
                done = term or trunc
            returns.append(total)
        error = np.std(returns) / np.sqrt(episodes)
        assert abs(np.mean(returns) - m.expected_return(policy)) <= 4 * error + 1e-9


def test_no_stationary_policy_beats_the_optimum():
    m = model("frozenlake-slippery")
    best = m.optimum()
    best_by_state = m.state_values()
    assert m.expected_return(m.discounted_optimal_policy()) <= best + 1e-12
    rng = np.random.default_rng(0)
    for _ in range(20):
        policy = [[int(a)] for a in rng.integers(4, size=16)]
        assert m.expected_return(policy) <= best + 1e-12
        assert (m.state_values(policy) <= best_by_state + 1e-12).all()


def test_recorded_policies_replay_to_the_curve():
    """A short Q-learning run: every evaluation's recorded policy, replayed, gives the value the
    run stored, and the exact curve has a value in [0, 1] for each evaluation."""
    record = compare_gym.run_one("frozenlake-slippery", "qlearning", 0, 20, 100, scale=0.1)
    m = exact_returns.Model(record)
    curve = exact_returns.exact_curve(m, record)
    assert [s for s, _ in curve] == [s for s, _ in record["curve"]]
    assert all(0.0 <= v <= 1.0 for _, v in curve)
    # A changed value is caught.
    record["curve"][-1][1] += 0.01
    with pytest.raises(SystemExit, match="does not replay"):
        exact_returns.exact_curve(m, record)
