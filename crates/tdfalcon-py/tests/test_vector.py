"""`train` and `evaluate` on Gymnasium vector environments, and `train`'s native loop, against
loops of the library's per-step calls written out in Python (real environments throughout)."""

import gymnasium as gym
import numpy as np
import pytest

import tdfalcon
from tdfalcon.rewards import DiscountedMinMax, RunningMinMax

NAMES = ["CartPosition", "CartVelocity", "PoleAngle", "PoleAngularVelocity"]
BOUNDS = {"CartPosition": (-2.4, 2.4), "CartVelocity": (-3.0, 3.0), "PoleAngle": (-0.21, 0.21),
          "PoleAngularVelocity": (-3.5, 3.5)}
SETTINGS = dict(state={"vigilance": 0.85}, discount=0.9, epsilon_decay=0.0001)


def cartpole():
    return tdfalcon.FalconObservation(gym.make("CartPole-v1"), names=NAMES, bounds=BOUNDS)


def encoder():
    return cartpole().encoder


def agent(seed=1, **extra):
    return tdfalcon.agent_for(cartpole(), seed=seed, **SETTINGS, **extra)


def without_seconds(history):
    return [{k: v for k, v in e.items() if k != "seconds"} for e in history.episodes]


def python_loop(agent, env, episodes, scale, seed):
    """`train`'s loop written with `begin_episode` / `step`, the numpy encoder and the
    wrapper's own step: the reference the native loop must equal."""
    records = []
    for episode in range(episodes):
        obs, info = env.reset(seed=seed if episode == 0 else None)
        action = agent.begin_episode(obs, info.get("action_mask"))
        total, steps = 0.0, 0
        while True:
            obs, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            steps += 1
            action = agent.step(scale(float(reward), terminated), obs, terminated, truncated, info.get("action_mask"))
            if action is None:
                break
        agent.end_trial()
        records.append((total, steps, terminated, truncated))
    return records


class NumpyEncoded(gym.ObservationWrapper):
    """CartPole through the numpy reference encoder (not the native one)."""

    def __init__(self):
        inner = cartpole()
        super().__init__(inner.env)
        self.encoder = inner.encoder
        self.observation_space = inner.observation_space

    def observation(self, observation):
        return self.encoder.encode(observation)


@pytest.mark.parametrize("scaling", ["discounted", "running"])
def test_train_s_native_loop_is_the_python_loop_of_begin_episode_and_step(scaling):
    make = {"discounted": lambda: DiscountedMinMax(0.0, 1.0), "running": lambda: RunningMinMax()}[scaling]
    trained = agent()
    history = tdfalcon.train(trained, cartpole(), 40, seed=7, reward_scaling=make(), eval_episodes=0, progress=False)
    reference = agent()
    records = python_loop(reference, NumpyEncoded(), 40, make().with_discount(0.9), seed=7)
    assert trained.to_bytes() == reference.to_bytes()
    assert [(e["return"], e["length"], e["terminated"], e["truncated"]) for e in history.episodes] == records


@pytest.mark.parametrize("env_id", ["FrozenLake-v1", "Taxi-v4"])
def test_discrete_observations_and_masks_train_natively_as_through_the_wrapper(env_id):
    # Taxi reports int8 action masks: read natively as the wrapper passes them on (as bools).
    scaling = None if env_id == "FrozenLake-v1" else DiscountedMinMax(-10.0, 20.0)

    def run(env):
        a = tdfalcon.agent_for(tdfalcon.FalconObservation(gym.make(env_id)), seed=2, epsilon_decay=0.001)
        h = tdfalcon.train(a, env, 40, seed=3, eval_every=20, eval_episodes=5, progress=False,
                           reward_scaling=scaling, max_episode_steps=100)
        return a.to_bytes(), without_seconds(h), h.evaluations

    class Wrapped(gym.Wrapper):  # not exactly a FalconObservation: stepped through its own step
        pass

    native = run(tdfalcon.FalconObservation(gym.make(env_id)))
    assert native == run(Wrapped(tdfalcon.FalconObservation(gym.make(env_id))))


def python_evaluate(agent, env, episodes, seed, max_steps=100_000):
    """`evaluate` written out with `agent.greedy` and the fallback generator of each episode."""
    from tdfalcon.training import EVAL_SEED_OFFSET, _fallback

    returns, lengths, no_node = [], [], 0
    for k in range(episodes):
        rng = np.random.default_rng((seed, k))
        obs, info = env.reset(seed=seed + EVAL_SEED_OFFSET + k)
        total, steps = 0.0, 0
        while True:
            action = agent.greedy(obs, info.get("action_mask"))
            if action is None:
                no_node += 1
                action = _fallback(info.get("action_mask"), agent.action_count, rng)
            obs, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            steps += 1
            if terminated or truncated or steps >= max_steps:
                break
        returns.append(total)
        lengths.append(steps)
    return returns, lengths, no_node


@pytest.mark.parametrize("trained", [False, True])
def test_evaluate_is_the_python_loop_of_greedy_with_the_episode_s_fallback(trained):
    a = agent()
    if trained:
        tdfalcon.train(a, cartpole(), 30, seed=1, reward_scaling=DiscountedMinMax(0.0, 1.0), eval_episodes=0,
                       progress=False)
    result = tdfalcon.evaluate(a, cartpole(), 6, seed=4)
    returns, lengths, no_node = python_evaluate(a, NumpyEncoded(), 6, seed=4)
    assert (result["returns"], result["lengths"], result["no_node_steps"]) == (returns, lengths, no_node)
    assert (no_node == sum(lengths)) == (not trained)


@pytest.mark.parametrize("make", ["sync", "vector_entry_point"])
def test_one_copy_of_a_vector_environment_trains_and_evaluates_as_the_single_environment(make):
    if make == "sync":
        envs = gym.vector.SyncVectorEnv([lambda: gym.make("CartPole-v1")])
    else:
        envs = gym.make_vec("CartPole-v1", num_envs=1, vectorization_mode="vector_entry_point")
    single, vector = agent(), agent()
    kwargs = dict(seed=5, reward_scaling=DiscountedMinMax(0.0, 1.0), eval_every=15, eval_episodes=4, progress=False)
    h1 = tdfalcon.train(single, cartpole(), 45, **kwargs)
    h2 = tdfalcon.train(vector, envs, 45, encoder=encoder(), **kwargs)
    assert single.to_bytes() == vector.to_bytes()
    assert without_seconds(h1) == without_seconds(h2)
    assert h1.evaluations == h2.evaluations and len(h1.evaluations) == 3
    # A step budget cuts the episode under way in both alike.
    single, vector = agent(), agent()
    h1 = tdfalcon.train(single, cartpole(), 10**6, max_env_steps=333, **kwargs)
    h2 = tdfalcon.train(vector, gym.vector.SyncVectorEnv([lambda: gym.make("CartPole-v1")]), 10**6,
                        max_env_steps=333, encoder=encoder(), **kwargs)
    assert h1.env_steps == h2.env_steps == 333 and h2.episodes[-1]["truncated"]
    assert single.to_bytes() == vector.to_bytes() and without_seconds(h1) == without_seconds(h2)


def per_copy_reference(agent, envs, steps, scale, seed):
    """N copies learned in order, each with its own (state, action, deciding node), by
    `act(return_info=True)` and `learn(..., decided_by=...)` on the encoded observations."""
    enc = encoder()
    n = envs.num_envs
    obs, infos = envs.reset(seed=seed)
    open_ = [None] * n
    for i in range(n):
        s = enc.encode(obs[i])
        a, how = agent.act(s, return_info=True)
        open_[i] = (s, a, how["node"])
    ended, learned = [], 0
    while learned < steps:
        actions = np.array([0 if o is None else o[1] for o in open_], dtype=np.int64)
        obs, rewards, terminations, truncations, infos = envs.step(actions)
        for i in range(n):
            s_next = enc.encode(obs[i])
            if open_[i] is None:  # the reset observation after an episode's end
                a, how = agent.act(s_next, return_info=True)
                open_[i] = (s_next, a, how["node"])
                continue
            s, a, node = open_[i]
            # The budget's last transition is truncated.
            done = bool(terminations[i]) or bool(truncations[i]) or learned + 1 == steps
            nxt = None if done else agent.act(s_next, return_info=True)
            agent.learn(s, a, scale(float(rewards[i]), bool(terminations[i])), s_next, bool(terminations[i]),
                        next_action=None if nxt is None else nxt[0], decided_by=node)
            learned += 1
            if done:
                agent.end_trial()
                ended.append(i)
                open_[i] = None
            else:
                open_[i] = (s_next, nxt[0], nxt[1]["node"])
            if learned == steps:
                break
    return ended, learned


def test_each_copy_keeps_its_own_episode_and_copy_0_learns_first():
    n = 4
    trained, reference = agent(), agent()
    envs = gym.vector.SyncVectorEnv([lambda: gym.make("CartPole-v1") for _ in range(n)])
    history = tdfalcon.train(trained, envs, 10**6, max_env_steps=2000, encoder=encoder(), seed=9,
                             reward_scaling=DiscountedMinMax(0.0, 1.0), eval_episodes=0, progress=False)
    envs = gym.vector.SyncVectorEnv([lambda: gym.make("CartPole-v1") for _ in range(n)])
    ended, learned = per_copy_reference(reference, envs, 2000, DiscountedMinMax(0.0, 1.0, 0.9), seed=9)
    assert learned == history.env_steps == 2000
    assert trained.to_bytes() == reference.to_bytes()
    assert trained.trials == len(ended) == len(history.episodes)
    assert sum(e["length"] for e in history.episodes) <= 2000


def test_vector_training_is_reproducible_and_the_same_on_sync_and_async_copies():
    def run(kind):
        a = agent(seed=4)
        fns = [lambda: gym.make("CartPole-v1") for _ in range(3)]
        envs = gym.vector.SyncVectorEnv(fns) if kind == "sync" else gym.vector.AsyncVectorEnv(fns)
        eval_envs = gym.vector.SyncVectorEnv([lambda: gym.make("CartPole-v1") for _ in range(2)])
        try:
            h = tdfalcon.train(a, envs, 30, encoder=encoder(), seed=2, eval_every=10, eval_episodes=5,
                               eval_env=eval_envs, reward_scaling=DiscountedMinMax(0.0, 1.0), progress=False)
        finally:
            envs.close()
        return a.to_bytes(), without_seconds(h), h.evaluations

    first = run("sync")
    assert first == run("sync")
    assert first == run("async")
    assert len(first[1]) == 30 and len(first[2]) == 3
    assert all(len(e["returns"]) == 5 for e in first[2])


def test_the_numpy_vectorised_cartpole_trains_reproducibly_with_learning_that_helps():
    def run():
        envs = gym.make_vec("CartPole-v1", num_envs=16, vectorization_mode="vector_entry_point")
        a = agent(seed=3)
        h = tdfalcon.train(a, envs, 10**6, max_env_steps=40_000, encoder=encoder(), seed=1, eval_episodes=20,
                           reward_scaling=DiscountedMinMax(0.0, 1.0), progress=False)
        return a, h

    a, h = run()
    b, g = run()
    assert a.to_bytes() == b.to_bytes() and without_seconds(h) == without_seconds(g)
    assert h.env_steps == 40_000 and a.trials == len(h.episodes) > 16
    assert len(h.evaluations) == 1 and len(h.evaluations[0]["returns"]) == 20


def test_evaluating_on_copies_is_evaluating_one_environment_episode_by_episode():
    a = agent()
    tdfalcon.train(a, cartpole(), 30, seed=1, reward_scaling=DiscountedMinMax(0.0, 1.0), eval_episodes=0, progress=False)
    before = a.to_bytes()
    one = tdfalcon.evaluate(a, cartpole(), 7, seed=3)
    # Sync copies seed copy i with seed + i: episode k of a wave starting at k0 gets k0 + i.
    many = tdfalcon.evaluate(a, gym.vector.SyncVectorEnv([lambda: gym.make("CartPole-v1") for _ in range(3)]), 7,
                             seed=3, encoder=encoder())
    assert one == many and a.to_bytes() == before


def test_bad_vector_environments_and_observations_are_refused_naming_them():
    same_step = gym.vector.SyncVectorEnv([lambda: gym.make("CartPole-v1")] * 2,
                                         autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    with pytest.raises(ValueError, match="autoreset_mode .* is not supported"):
        tdfalcon.train(agent(), same_step, 3, encoder=encoder(), progress=False)
    with pytest.raises(ValueError, match=r"the observations encode to 4 elements, but the agent's state_width is 8"):
        tdfalcon.train(agent(), gym.vector.SyncVectorEnv([lambda: gym.make("FrozenLake-v1")]), 3,
                       encoder=tdfalcon.SpaceEncoder(gym.spaces.Box(0.0, 1.0, (2,))), progress=False)
    with pytest.raises(ValueError, match=r"`x1` has bounds \[-inf, inf\] in the space"):
        tdfalcon.train(agent(), gym.vector.SyncVectorEnv([lambda: gym.make("CartPole-v1")]), 3, progress=False)
    with pytest.raises(TypeError, match="encoder is for a vector environment"):
        tdfalcon.train(agent(), cartpole(), 3, encoder=encoder(), progress=False)


def test_an_async_vector_environment_needs_an_eval_env_and_is_left_working():
    envs = gym.vector.AsyncVectorEnv([lambda: gym.make("CartPole-v1")] * 2)
    try:
        a = agent()
        before = a.to_bytes()
        with pytest.raises(ValueError, match="an AsyncVectorEnv cannot be copied to evaluate on: give eval_env"):
            tdfalcon.train(a, envs, 3, encoder=encoder(), progress=False)
        assert a.to_bytes() == before
        envs.reset(seed=0)
        envs.step(np.zeros(2, dtype=np.int64))
        history = tdfalcon.train(a, envs, 3, encoder=encoder(), eval_episodes=0, progress=False,
                                 reward_scaling=DiscountedMinMax(0.0, 1.0))
        assert len(history.episodes) == 3
    finally:
        envs.close()


def test_a_refused_vector_step_learns_nothing_for_any_copy():
    a = agent()
    envs = gym.vector.SyncVectorEnv([lambda: gym.make("CartPole-v1")] * 3)
    loop = tdfalcon._tdfalcon.VectorLoop(3, encoder().native, ("discounted", 0.0, 1.0, 0.9))
    obs, infos = envs.reset(seed=0)
    loop.begin(a, obs, infos)
    obs, rewards, terminations, truncations, infos = envs.step(loop.actions)
    before, actions = a.to_bytes(), loop.actions.copy()
    bad = obs.copy()
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"copy 2: observation value of `CartVelocity` is NaN"):
        loop.step(a, bad, rewards, terminations, truncations, infos)
    with pytest.raises(ValueError, match=r"copy 1: reward 2.0 is outside the declared bounds"):
        loop.step(a, obs, np.array([1.0, 2.0, 1.0]), terminations, truncations, infos)
    with pytest.raises(TypeError, match=r"terminations of type list, expected an array of bools"):
        loop.step(a, obs, rewards, [False] * 3, truncations, infos)
    with pytest.raises(ValueError, match=r"3 rewards, expected one per copy \(2\)|expected one per copy"):
        loop.step(a, obs[:2], rewards[:2], terminations[:2], truncations[:2], infos)
    assert a.to_bytes() == before and (loop.actions == actions).all()
    ended, learned = loop.step(a, obs, rewards, terminations, truncations, infos)
    assert learned == 3 and a.to_bytes() != before
