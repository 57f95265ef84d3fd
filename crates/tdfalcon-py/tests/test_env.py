"""The Gymnasium environment: the checker, spaces, seeding, info, endings, infeasible actions."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import tdfalcon


def test_passes_the_environment_checker_without_warnings():
    env = gym.make("tdfalcon/Minefield-v0")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []


def test_checker_passes_for_other_configurations():
    for kwargs in [dict(size=(5, 4), mines=3, max_steps=7, reward="immediate"), dict(size=24, mines=40)]:
        env = gym.make("tdfalcon/Minefield-v0", **kwargs)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env.unwrapped)
        assert [str(w.message) for w in caught] == []


def test_spaces():
    env = tdfalcon.MinefieldEnv()
    assert env.observation_space == gym.spaces.Box(0.0, 1.0, (18,), np.float32)
    assert env.action_space == gym.spaces.Discrete(5)


def test_registered_id_makes_the_environment():
    env = gym.make("tdfalcon/Minefield-v0", size=8, mines=3)
    assert isinstance(env.unwrapped, tdfalcon.MinefieldEnv)
    assert env.unwrapped.native.config["width"] == 8
    assert env.unwrapped.native.config["mines"] == 3


def test_seeded_reset_is_the_rust_field_of_that_seed():
    env = tdfalcon.MinefieldEnv()
    native = tdfalcon.Minefield()
    obs, info = env.reset(seed=42)
    obs_native, mask_native, info_native = native.reset(42)
    np.testing.assert_array_equal(obs, obs_native)
    np.testing.assert_array_equal(info["action_mask"], mask_native)
    assert env.native.mines == native.mines
    assert info["start_distance"] == info_native["start_distance"]


def test_unseeded_resets_follow_np_random():
    a, b = tdfalcon.MinefieldEnv(), tdfalcon.MinefieldEnv()
    a.reset(seed=5)
    b.reset(seed=5)
    for _ in range(5):
        oa, _ = a.reset()
        ob, _ = b.reset()
        np.testing.assert_array_equal(oa, ob)
        assert a.native.mines == b.native.mines
    # And they differ from one trial to the next.
    fields = set()
    for _ in range(10):
        a.reset()
        fields.add(tuple(a.native.mines))
    assert len(fields) == 10


def test_observation_layout_and_info():
    env = tdfalcon.MinefieldEnv()
    obs, info = env.reset(seed=7)
    assert obs.dtype == np.float32 and obs.shape == (18,)
    # Sonar values and their complements.
    np.testing.assert_allclose(obs[0:10:2] + obs[1:10:2], 1.0, atol=1e-6)
    assert obs[10:].sum() == 1.0
    assert info["outcome"] is None
    assert info["steps"] == 0
    assert info["start_distance"] >= 1
    assert info["action_mask"].dtype == np.int8
    assert set(info) >= {"action_mask", "outcome", "steps", "start_distance", "turned_around", "infeasible"}


def run_random(env, seed, rng):
    obs, info = env.reset(seed=seed)
    while True:
        action = int(rng.choice(np.flatnonzero(info["action_mask"])))
        obs, reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            return reward, terminated, truncated, info


def test_terminated_and_truncated_are_kept_apart():
    env = tdfalcon.MinefieldEnv()
    rng = np.random.default_rng(0)
    seen = set()
    for seed in range(300):
        reward, terminated, truncated, info = run_random(env, seed, rng)
        assert not (terminated and truncated)
        outcome = info["outcome"]
        seen.add(outcome)
        if outcome == "success":
            assert terminated and reward == 1.0
        elif outcome == "mine":
            assert terminated and reward == 0.0
        else:
            assert outcome == "timeout" and truncated and info["steps"] == 30
        if terminated:
            assert not info["action_mask"].any()
        else:
            assert info["action_mask"].any()
    assert seen == {"success", "mine", "timeout"}


def test_immediate_reward_shapes_every_step():
    env = tdfalcon.MinefieldEnv(reward="immediate")
    env.reset(seed=3)
    _, reward, terminated, _, info = env.step(int(np.flatnonzero(env.action_masks())[0]))
    if not terminated:
        assert 0.0 < reward < 1.0


def test_step_after_the_end_or_before_reset_is_refused():
    env = tdfalcon.MinefieldEnv()
    with pytest.raises(ValueError, match="call reset"):
        env.step(0)
    rng = np.random.default_rng(1)
    run_random(env, 0, rng)
    with pytest.raises(ValueError, match="call reset"):
        env.step(0)


CORNER = """
↓ . . .
. . . .
. . * .
. . . T
"""


def test_infeasible_action_is_a_counted_no_op():
    env = tdfalcon.MinefieldEnv(max_steps=3)
    obs, info = env.reset(options={"layout": CORNER})
    blocked = np.flatnonzero(info["action_mask"] == 0)
    assert blocked.size > 0, "the corner start has moves off the field"
    a = int(blocked[0])
    before = env.native.vehicle
    obs2, reward, terminated, truncated, info2 = env.step(a)
    assert env.native.vehicle == before
    np.testing.assert_array_equal(obs, obs2)
    assert (reward, terminated, truncated) == (0.0, False, False)
    assert info2["infeasible"] and info2["steps"] == 1
    env.step(a)
    _, _, terminated, truncated, info3 = env.step(a)
    assert truncated and not terminated and info3["outcome"] == "timeout"


def test_infeasible_action_can_raise():
    env = tdfalcon.MinefieldEnv(infeasible="raise")
    _, info = env.reset(options={"layout": CORNER})
    a = int(np.flatnonzero(info["action_mask"] == 0)[0])
    with pytest.raises(ValueError, match="not feasible"):
        env.step(a)
    # Nothing changed: a feasible move still works.
    env.step(int(np.flatnonzero(info["action_mask"])[0]))


@pytest.mark.parametrize("action", [-1, 5, np.int64(7)])
def test_out_of_range_actions(action):
    env = tdfalcon.MinefieldEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="out of range"):
        env.step(action)


@pytest.mark.parametrize("action", [True, 2.0, 2.5, "2", None, [2]])
def test_actions_that_are_not_integers_are_a_type_error(action):
    env = tdfalcon.MinefieldEnv()
    env.reset(seed=0)
    with pytest.raises(TypeError, match=f"an action is an integer in 0..4, got .* of type {type(action).__name__}"):
        env.step(action)
    # Integers of numpy and 0-d integer arrays (as spaces sample them) are actions.
    env.step(np.int64(2))
    env.reset(seed=0)
    env.step(np.array(2))


def test_the_environment_pickles_mid_trial():
    import pickle

    env = tdfalcon.MinefieldEnv(mines=6)
    obs, info = env.reset(seed=4)
    for a in np.flatnonzero(info["action_mask"])[:1].tolist() * 2:
        obs, _, terminated, truncated, info = env.step(a)
        if terminated or truncated:
            break
    copy = pickle.loads(pickle.dumps(env))
    assert copy.render_mode == env.render_mode and copy._kwargs == env._kwargs
    assert copy.native.render() == env.native.render()
    np.testing.assert_array_equal(copy.action_masks(), env.action_masks())
    if env._running:
        a = int(np.flatnonzero(info["action_mask"])[0])
        assert str(copy.step(a)) == str(env.step(a))
    # The random generator goes on identically.
    assert copy.reset()[1]["start_distance"] == env.reset()[1]["start_distance"]


def test_a_time_limit_cut_is_a_timeout_in_the_info():
    env = gym.make("tdfalcon/Minefield-v0", max_episode_steps=2, infeasible="noop")
    _, info = env.reset(seed=3)
    for _ in range(2):
        a = int(np.flatnonzero(info["action_mask"])[0])
        _, _, terminated, truncated, info = env.step(a)
        if terminated:
            return
    assert truncated and info["outcome"] == "timeout"


def test_gymnasium_makes_the_environment_without_importing_tdfalcon_first():
    import subprocess
    import sys

    # Gymnasium 1.x imports the module named before the colon, which registers the id.
    code = (
        "import gymnasium, sys; assert 'tdfalcon' not in sys.modules; "
        "env = gymnasium.make('tdfalcon:tdfalcon/Minefield-v0'); env.reset(seed=1); "
        "assert 'tdfalcon' in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_ansi_render_is_the_rust_rendering():
    env = tdfalcon.MinefieldEnv(render_mode="ansi")
    env.reset(seed=9)
    text = env.render()
    assert text == env.native.render()
    rows = text.strip("\n").split("\n")
    assert len(rows) == 16
    assert "T" in text and text.count("*") == 10


def test_render_without_mode_returns_none():
    env = tdfalcon.MinefieldEnv()
    env.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert env.render() is None


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(size=1), "at least 2"),
        (dict(size=(4, 4), mines=15), "do not fit"),
        (dict(max_steps=0), "max_steps"),
        (dict(reward="sometimes"), "reward mode"),
        (dict(render_mode="human"), "render_mode"),
        (dict(infeasible="ignore"), "infeasible"),
        (dict(size=(3, 4, 5)), "size"),
    ],
)
def test_bad_configurations(kwargs, message):
    with pytest.raises(ValueError, match=message):
        tdfalcon.MinefieldEnv(**kwargs)


def test_unknown_reset_option():
    with pytest.raises(ValueError, match="unknown reset options"):
        tdfalcon.MinefieldEnv().reset(options={"level": 3})
