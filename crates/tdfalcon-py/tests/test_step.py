"""The fused step (`begin_episode` / `step`) against `act` + `learn`, and the array readers
behind every per-step method: same numbers whatever form an array comes in, clear errors."""

import gymnasium as gym
import numpy as np
import pytest

import tdfalcon
from tdfalcon.rewards import DiscountedMinMax

# Every loop below must agree under each of these (both selection modes, SARSA, the paper).
CONFIGS = [
    dict(preset="default"),
    dict(preset="paper"),
    dict(preset="default", selection="per-action-evaluation"),
    dict(preset="default", algorithm="sarsa"),
]


def act_learn_episode(agent, env, seed, scale=lambda r, terminated: r):
    """The loop of `tdfalcon.train` / the library, by `act` and `learn(..., decided_by=...)`."""
    obs, info = env.reset(seed=seed)
    action, how = agent.act(obs, info.get("action_mask"), return_info=True)
    actions = [action]
    while True:
        next_obs, reward, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        next_mask = info.get("action_mask")
        nxt = None if done else agent.act(next_obs, next_mask, return_info=True)
        agent.learn(obs, action, scale(float(reward), terminated), next_obs, terminated,
                    next_action_mask=next_mask, next_action=None if done else nxt[0], decided_by=how["node"])
        if done:
            break
        obs, (action, how) = next_obs, nxt
        actions.append(action)
    agent.end_trial()
    return actions


def fused_episode(agent, env, seed, scale=lambda r, terminated: r):
    """The same loop by `begin_episode` and one `step` a transition."""
    obs, info = env.reset(seed=seed)
    action = agent.begin_episode(obs, info.get("action_mask"))
    actions = []
    while action is not None:
        actions.append(action)
        obs, reward, terminated, truncated, info = env.step(action)
        action = agent.step(scale(float(reward), terminated), obs, terminated, truncated, info.get("action_mask"))
    agent.end_trial()
    return actions


def assert_same_agent(a, b, observations):
    assert a.node_count == b.node_count
    assert a.epsilon == b.epsilon and a.trials == b.trials
    for channel in ("state", "action", "reward"):
        np.testing.assert_array_equal(a.weights_array(channel), b.weights_array(channel))
    for obs, mask in observations:
        np.testing.assert_array_equal(a.q_values(obs), b.q_values(obs))
        assert a.greedy(obs, mask) == b.greedy(obs, mask)
    # Everything, the random generator included.
    assert a.to_bytes() == b.to_bytes()


@pytest.mark.parametrize("config", CONFIGS, ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items()))
def test_fused_step_is_act_and_learn_and_run_episode_on_the_minefield(config, observations):
    by_act_learn = tdfalcon.TDFalcon(seed=5, **config)
    fused = tdfalcon.TDFalcon(seed=5, **config)
    native = tdfalcon.TDFalcon(seed=5, **config)
    env_a, env_b = tdfalcon.MinefieldEnv(), tdfalcon.MinefieldEnv()
    successes = []
    for trial in range(300):
        a = act_learn_episode(by_act_learn, env_a, seed=trial)
        b = fused_episode(fused, env_b, seed=trial)
        assert a == b, f"trial {trial}"
        result = native.run_episode(tdfalcon.Minefield(), seed=trial)
        assert result["steps"] == len(b), f"trial {trial}"
        assert by_act_learn.node_count == fused.node_count == native.node_count, f"trial {trial}"
        successes.append(result["success"])
    assert_same_agent(by_act_learn, fused, observations)
    assert_same_agent(native, fused, observations)
    # A real run, not a trivial one: nodes grew, and trials both succeeded and failed.
    assert fused.node_count >= 10
    assert 0 < sum(successes) < len(successes)


def cartpole(max_steps):
    names = ["CartPosition", "CartVelocity", "PoleAngle", "PoleAngularVelocity"]
    bounds = {"CartPosition": (-2.4, 2.4), "CartVelocity": (-3.0, 3.0), "PoleAngle": (-0.21, 0.21), "PoleAngularVelocity": (-3.5, 3.5)}
    return tdfalcon.FalconObservation(gym.make("CartPole-v1", max_episode_steps=max_steps), names=names, bounds=bounds,
                                      actions=["Left", "Right"], action_name="Push")


def test_fused_step_is_act_and_learn_on_cartpole_with_truncation():
    # 25 steps at most: many episodes end truncated, not terminated (no act in the last state,
    # but the transition bootstraps from it).
    env_a, env_b = cartpole(25), cartpole(25)
    by_act_learn = tdfalcon.agent_for(env_a, seed=2, state={"vigilance": 0.85}, discount=0.9)
    fused = tdfalcon.agent_for(env_b, seed=2, state={"vigilance": 0.85}, discount=0.9)
    scale_a = DiscountedMinMax(0, 1, discount=0.9)
    scale_b = DiscountedMinMax(0, 1, discount=0.9)
    lengths = []
    for episode in range(120):
        a = act_learn_episode(by_act_learn, env_a, seed=100 + episode, scale=scale_a)
        b = fused_episode(fused, env_b, seed=100 + episode, scale=scale_b)
        assert a == b, f"episode {episode}"
        lengths.append(len(b))
    assert 25 in lengths  # some truncated
    assert min(lengths) < 25  # some terminated
    states = [(env_a.schema.encode([0.0, v, angle, w]), None) for v in (-1.0, 1.0) for angle in (-0.1, 0.1) for w in (-1.0, 1.0)]
    assert_same_agent(by_act_learn, fused, states)
    assert fused.node_count >= 5


def test_a_copy_mid_episode_goes_on_identically(observations):
    agent = tdfalcon.TDFalcon(seed=9)
    env = tdfalcon.MinefieldEnv()
    for trial in range(50):
        fused_episode(agent, env, seed=trial)
    obs, info = env.reset(seed=50)
    action = agent.begin_episode(obs, info["action_mask"])
    twin = agent.copy()
    env_twin = tdfalcon.MinefieldEnv()
    env_twin.reset(seed=50)
    while action is not None:
        obs, reward, terminated, truncated, info = env.step(action)
        env_twin.step(action)
        action = agent.step(reward, obs, terminated, truncated, info["action_mask"])
        assert twin.step(reward, obs, terminated, truncated, info["action_mask"]) == action
    assert_same_agent(agent, twin, observations)


def started(seed=4):
    """A trained agent in an open episode, its environment, and the last observation."""
    agent = tdfalcon.TDFalcon(seed=seed)
    env = tdfalcon.MinefieldEnv()
    for trial in range(40):
        fused_episode(agent, env, seed=trial)
    obs, info = env.reset(seed=1234)
    action = agent.begin_episode(obs, info["action_mask"])
    return agent, env, action


def test_step_without_an_open_episode_is_an_error():
    agent = tdfalcon.TDFalcon()
    obs = np.full(18, 0.5, dtype=np.float32)
    with pytest.raises(RuntimeError, match="no episode is open: call begin_episode"):
        agent.step(0.0, obs, False)
    agent.begin_episode(obs)
    assert agent.step(1.0, obs, True) is None  # the episode has ended
    with pytest.raises(RuntimeError, match="no episode is open"):
        agent.step(0.0, obs, False)


@pytest.mark.parametrize(
    "args, error, message",
    [
        ((0.0, np.full(17, 0.5, dtype=np.float32), False), ValueError, r"next_obs: .*18"),
        ((0.0, np.array([0.5] * 3 + [np.nan] + [0.5] * 14, dtype=np.float32), False), ValueError,
         r"next_obs\[3\]: value NaN is not a finite number in \[0, 1\]"),
        ((0.0, np.array([0.5] * 17 + [1.5]), False), ValueError, r"next_obs\[17\]: value 1.5 is not a finite number"),
        ((0.0, np.full(18, 0.5, dtype=np.complex64), False), TypeError, r"next_obs: dtype complex64 is not a real number type"),
        ((0.0, ["a"] * 18, False), TypeError, r"next_obs: dtype <U1 is not a real number type"),
        ((0.0, np.full((2, 9), 0.5, dtype=np.float32), False), ValueError, r"next_obs: expected a 1-D array, got shape \[2, 9\]"),
        ((float("nan"), np.full(18, 0.5, dtype=np.float32), False), ValueError, r"reward NaN is not in \[0, 1\]"),
        ((2.0, np.full(18, 0.5, dtype=np.float32), False), ValueError, r"reward 2 is not in \[0, 1\]"),
        ((0.0, np.full(18, 0.5, dtype=np.float32), False, False, np.ones(4, dtype=np.int8)), ValueError,
         r"next_action_mask: expected a 1-D array of 5 entries \(one per action\), got shape \[4\]"),
        ((0.0, np.full(18, 0.5, dtype=np.float32), False, False, np.array([1, 0, 2, 1, 1], dtype=np.int8)), ValueError,
         r"next_action_mask\[2\]: value 2 is not a boolean \(0 or 1\)"),
        ((0.0, np.full(18, 0.5, dtype=np.float32), False, False, np.array([1, 0, 0.5, 1, 1])), ValueError,
         r"next_action_mask\[2\]: value 0.5 is not a boolean"),
        ((0.0, np.full(18, 0.5, dtype=np.float32), False, False, "fffff"), TypeError, r"next_action_mask: dtype <U5"),
    ],
    ids=["short", "nan", "above-one", "complex", "strings", "2-d", "nan-reward", "big-reward", "short-mask",
         "int8-mask-value", "float-mask-value", "string-mask"],
)
def test_bad_step_arguments_are_errors_that_change_nothing(args, error, message):
    agent, env, action = started()
    untouched = agent.copy()
    with pytest.raises(error, match=message):
        agent.step(*args)
    # The episode is still open and goes on exactly as if the bad call had not been made.
    assert agent.to_bytes() == untouched.to_bytes()
    obs, reward, terminated, truncated, info = env.step(action)
    assert agent.step(reward, obs, terminated, truncated, info["action_mask"]) == untouched.step(
        reward, obs, terminated, truncated, info["action_mask"])
    assert agent.to_bytes() == untouched.to_bytes()


def test_bad_begin_episode_arguments_are_errors():
    agent = tdfalcon.TDFalcon()
    with pytest.raises(ValueError, match=r"obs\[0\]: value -0.5 is not a finite number in \[0, 1\]"):
        agent.begin_episode(np.full(18, -0.5))
    with pytest.raises(ValueError, match=r"action_mask: expected a 1-D array of 5 entries"):
        agent.begin_episode(np.full(18, 0.5), np.ones(6, dtype=bool))
    with pytest.raises(ValueError, match=r"18"):
        agent.begin_episode(np.full(20, 0.5))
    with pytest.raises(RuntimeError, match="no episode is open"):
        agent.step(0.0, np.full(18, 0.5), False)  # a failed begin opens nothing


def equivalent_forms(obs):
    """`obs` (float32, in [0, 1]) as every kind of input the readers take, same values."""
    wide = np.zeros(2 * len(obs), dtype=np.float32)
    wide[::2] = obs
    return {
        "float32": obs,
        "float64": obs.astype(np.float64),
        "strided": wide[::2],
        "big-endian": obs.astype(">f4"),
        "read-only": np.frombuffer(obs.tobytes(), dtype=np.float32),
        "list": [float(v) for v in obs],
    }


def mask_forms(mask):
    wide = np.zeros(2 * len(mask), dtype=np.int8)
    wide[::2] = mask
    return {
        "int8": mask.astype(np.int8),
        "bool": mask.astype(bool),
        "strided": wide[::2],
        "float": mask.astype(np.float64),
        "int64": mask.astype(np.int64),
        "list": [bool(v) for v in mask],
    }


def test_every_array_form_gives_the_same_step(observations):
    base, env, _ = started(seed=6)
    obs, info = env.reset(seed=77)
    mask = info["action_mask"]
    reference = base.copy()
    expected_action = reference.begin_episode(obs, mask)
    nxt, reward, terminated, truncated, info = env.step(expected_action)
    expected_next = reference.step(reward, nxt, terminated, truncated, info["action_mask"])
    for obs_name, obs_form in equivalent_forms(obs).items():
        for mask_name, mask_form in mask_forms(mask).items():
            agent = base.copy()
            assert agent.begin_episode(obs_form, mask_form) == expected_action, (obs_name, mask_name)
            got = agent.step(reward, equivalent_forms(nxt)[obs_name], terminated, truncated,
                             mask_forms(info["action_mask"])[mask_name])
            assert got == expected_next, (obs_name, mask_name)
            assert agent.to_bytes() == reference.to_bytes(), (obs_name, mask_name)
    # The same readers serve act and learn.
    for obs_name, obs_form in equivalent_forms(obs).items():
        a, b = base.copy(), base.copy()
        assert a.act(obs_form, mask_forms(mask)["bool"]) == b.act(obs, mask)
        assert a.learn(obs_form, 1, 0.5, equivalent_forms(nxt)[obs_name], False) == b.learn(obs, 1, 0.5, nxt, False)
        assert a.to_bytes() == b.to_bytes(), obs_name
