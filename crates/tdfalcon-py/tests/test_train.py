"""The training driver on real Gymnasium tasks: rules decide, learning beats chance,
evaluation leaves the agent alone, histories load into pandas, reward scalings."""

import pickle

import gymnasium as gym
import numpy as np
import pytest

import tdfalcon
from tdfalcon.rewards import DiscountedMinMax, MinMax, RunningMinMax, Unit

NAMES = ["CartPosition", "CartVelocity", "PoleAngle", "PoleAngularVelocity"]
BOUNDS = {"CartPosition": (-2.4, 2.4), "CartVelocity": (-3.0, 3.0), "PoleAngle": (-0.21, 0.21), "PoleAngularVelocity": (-3.5, 3.5)}
RULES = """\
FallingRight: IF PoleAngle >= 0 AND PoleAngularVelocity >= 0 THEN Push Right
FallingLeft:  IF PoleAngle <= 0 AND PoleAngularVelocity <= 0 THEN Push Left
"""
# State nodes fine enough for CartPole (the minefield's 0.2 lumps all of it into a few nodes).
CARTPOLE_AGENT = dict(state={"vigilance": 0.85}, discount=0.9, epsilon_decay=0.0001)
# A rule's box leaves most attributes open, so it matches a state's vector at about 0.25:
# rules answer where their box covers the state only with no performance vigilance.
RULE_AGENT = dict(CARTPOLE_AGENT, performance_vigilance_state=0.0)


def cartpole():
    return tdfalcon.FalconObservation(gym.make("CartPole-v1"), names=NAMES, bounds=BOUNDS, actions=["Left", "Right"], action_name="Push")


def random_policy_return(env, episodes, seed):
    rng = np.random.default_rng(seed)
    total = []
    for k in range(episodes):
        env.reset(seed=seed + tdfalcon.training.EVAL_SEED_OFFSET + k)
        done, ret = False, 0.0
        while not done:
            _, r, term, trunc, _ = env.step(int(rng.integers(2)))
            ret += r
            done = term or trunc
        total.append(ret)
    return float(np.mean(total))


def test_a_rule_on_cartpole_is_inserted_and_decides():
    env = cartpole()
    agent = tdfalcon.agent_for(env, seed=0, **RULE_AGENT)
    report = agent.insert_rules(RULES, schema=env.schema)
    assert report["committed"] == 2 and agent.node_count == 2
    leaning_right = env.schema.encode([0.0, 0.0, 0.1, 0.5])
    leaning_left = env.schema.encode([0.0, 0.0, -0.1, -0.5])
    assert agent.greedy(leaning_right) == 1 and agent.greedy(leaning_left) == 0
    result = tdfalcon.evaluate(agent, env, 5, seed=0)
    # Pushing under the falling pole balances far longer than chance (about 22 steps).
    assert result["mean_return"] > 3 * random_policy_return(env, 5, seed=0)


def test_training_on_cartpole_beats_a_random_policy():
    env = cartpole()
    agent = tdfalcon.agent_for(env, seed=1, **CARTPOLE_AGENT)
    history = tdfalcon.train(agent, env, 1000, eval_episodes=20, reward_scaling=DiscountedMinMax(0, 1), max_env_steps=6000, progress=False)
    assert history.env_steps == 6000
    learned = history.evaluations[-1]["mean_return"]
    # One fixed seed; across seeds the return after 6000 steps varies widely (docs/results/gymnasium.md).
    assert learned > 1.5 * random_policy_return(env, 20, seed=0), learned


def test_evaluation_learns_nothing_and_draws_nothing_from_the_agent():
    env = cartpole()
    agent = tdfalcon.agent_for(env, seed=2, **CARTPOLE_AGENT)
    tdfalcon.train(agent, env, 5, eval_episodes=0, reward_scaling=DiscountedMinMax(0, 1), progress=False)
    before = agent.to_bytes()
    twin = agent.copy()
    first = tdfalcon.evaluate(agent, env, 3, seed=4)
    assert agent.to_bytes() == before
    assert tdfalcon.evaluate(agent, env, 3, seed=4) == first
    # The random stream is untouched: both go on to choose the same actions.
    obs = env.reset(seed=9)[0]
    assert [agent.act(obs) for _ in range(50)] == [twin.act(obs) for _ in range(50)]


def test_same_seed_same_history_and_the_history_loads_into_pandas():
    pd = pytest.importorskip("pandas")
    runs = []
    for _ in range(2):
        env = cartpole()
        agent = tdfalcon.agent_for(env, seed=3, **CARTPOLE_AGENT)
        seen = []
        h = tdfalcon.train(agent, env, 12, eval_every=4, eval_episodes=2, callbacks=[seen.append], reward_scaling=DiscountedMinMax(0, 1), seed=5, progress=False)
        runs.append(h)
    a, b = runs
    strip = lambda rows: [{k: v for k, v in r.items() if k != "seconds"} for r in rows]
    assert strip(a.episodes) == strip(b.episodes) and a.evaluations == b.evaluations
    frame = a.to_frame()
    assert isinstance(frame, pd.DataFrame) and len(frame) == 12
    assert {"return", "length", "success", "nodes", "epsilon", "env_steps"} <= set(frame.columns)
    assert frame["return"].tolist() == [r["return"] for r in a.episodes]
    assert list(a.eval_frame()["episode"]) == [4, 8, 12]
    assert [r["kind"] for r in seen].count("eval") == 3


def test_a_callback_stops_training():
    env = cartpole()
    agent = tdfalcon.agent_for(env, seed=0, **CARTPOLE_AGENT)
    h = tdfalcon.train(agent, env, 100, eval_episodes=0, callbacks=[lambda r: r["episode"] >= 3], reward_scaling=DiscountedMinMax(0, 1), progress=False)
    assert len(h) == 3


def test_rewards_outside_the_unit_interval_need_a_scaling():
    env = cartpole()
    agent = tdfalcon.agent_for(env, seed=0, **CARTPOLE_AGENT)
    # CartPole pays 1: in [0, 1], but a scaling is what makes the return learnable.
    mc = tdfalcon.FalconObservation(gym.make("MountainCar-v0"))
    car = tdfalcon.agent_for(mc, seed=0)
    with pytest.raises(ValueError, match=r"reward -1.0 is not in \[0, 1\]"):
        tdfalcon.train(car, mc, 1, eval_episodes=0, progress=False)
    h = tdfalcon.train(car, mc, 1, eval_episodes=0, reward_scaling=DiscountedMinMax(-1, 0), progress=False)
    assert h.episodes[0]["return"] == -200.0


def test_discounted_min_max_is_the_affine_image_of_the_discounted_return():
    gamma = 0.9
    s = DiscountedMinMax(-1, 0, discount=gamma)
    # MountainCar: T steps of -1, the last one terminating.
    for T in [1, 5, 40]:
        scaled = sum(gamma**t * s(-1.0, t == T - 1) for t in range(T))
        raw = sum(gamma**t * -1.0 for t in range(T))
        assert scaled == pytest.approx(((1 - gamma) * raw - (-1)) / (0 - (-1)))
    assert DiscountedMinMax(0, 1, 0.9)(1.0, False) == pytest.approx(0.1)
    assert MinMax(-10, 20)(5.0, True) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="outside the declared bounds"):
        MinMax(-10, 20)(21.0, False)
    with pytest.raises(ValueError, match="must contain 0"):
        DiscountedMinMax(1, 2)
    with pytest.raises(ValueError, match="differs from the agent"):
        DiscountedMinMax(-1, 0, 0.5).with_discount(0.9)
    with pytest.raises(ValueError, match="not in"):
        Unit()(2.0, False)
    running = RunningMinMax(0.9)
    assert running(0.0, False) == 0.0
    assert running(-100.0, False) == pytest.approx(0.0)
    assert running(-1.0, True) == pytest.approx(0.1 * 0.99 + 0.9)
    assert pickle.loads(pickle.dumps(s)).__dict__ == s.__dict__


def test_an_action_mask_from_the_environment_is_honoured():
    env = tdfalcon.FalconObservation(gym.make("Taxi-v4"))
    agent = tdfalcon.agent_for(env, seed=0, epsilon_start=1.0, epsilon_decay=0.0)
    masks_respected = []

    class Watch(gym.Wrapper):
        def step(self, action):
            masks_respected.append(bool(self._mask[action]))
            out = self.env.step(action)
            self._mask = out[4]["action_mask"]
            return out

        def reset(self, **kw):
            out = self.env.reset(**kw)
            self._mask = out[1]["action_mask"]
            return out

    tdfalcon.train(agent, Watch(env), 2, eval_episodes=0, reward_scaling=DiscountedMinMax(-10, 20), progress=False)
    assert len(masks_respected) == 400 and all(masks_respected)


def test_agents_and_wrapped_envs_save_load_and_pickle(tmp_path):
    env = cartpole()
    agent = tdfalcon.agent_for(env, seed=0, **CARTPOLE_AGENT)
    agent.insert_rules(RULES, schema=env.schema)
    path = tmp_path / "cartpole.agent"
    agent.save(path)
    loaded = tdfalcon.TDFalcon.load(path)
    assert loaded.to_bytes() == agent.to_bytes()
    again_env, again_agent = pickle.loads(pickle.dumps((env, agent)))
    assert again_env.schema == env.schema
    assert again_agent.extract_rules(schema=again_env.schema) == agent.extract_rules(schema=env.schema)


def test_train_is_the_library_loop_with_the_deciding_node_credited():
    # `train` must learn what the act + learn(..., decided_by=...) loop learns: the default
    # preset credits the node that decided a step ending the episode (credit_deciding_node),
    # which a loop that leaves out `decided_by` silently skips. (Under per-action evaluation
    # the credit changes this run's agent; under direct code access on the minefield the
    # deciding node is the one that learns, and leaving it out would change nothing here.)
    config = dict(seed=3, selection="per-action-evaluation")
    trained = tdfalcon.TDFalcon(**config)
    tdfalcon.train(trained, tdfalcon.MinefieldEnv(), 200, seed=11, progress=False)

    def reference(credit):
        agent, env = tdfalcon.TDFalcon(**config), tdfalcon.MinefieldEnv()
        for episode in range(200):
            obs, info = env.reset(seed=11 if episode == 0 else None)
            action, how = agent.act(obs, info.get("action_mask"), return_info=True)
            while True:
                next_obs, reward, terminated, truncated, info = env.step(action)
                nxt = None if terminated or truncated else agent.act(next_obs, info.get("action_mask"), return_info=True)
                agent.learn(obs, action, float(reward), next_obs, terminated, next_action_mask=info.get("action_mask"),
                            next_action=None if nxt is None else nxt[0], decided_by=how["node"] if credit else None)
                if nxt is None:
                    break
                obs, (action, how) = next_obs, nxt
            agent.end_trial()
        return agent

    credited = reference(credit=True)
    assert trained.trials == credited.trials == 200
    assert trained.to_bytes() == credited.to_bytes()
    # The run exercises the credit: without `decided_by` the agent would differ.
    assert reference(credit=False).to_bytes() != trained.to_bytes()


def test_rule_fidelity_reads_rules_against_the_task_schema():
    env = cartpole()
    agent = tdfalcon.agent_for(env, seed=0, **RULE_AGENT)
    agent.insert_rules(RULES, schema=env.schema)
    states = [env.schema.encode([0.0, 0.0, 0.1, 0.5]), env.schema.encode([0.0, 0.0, -0.1, -0.5])]
    report = agent.rule_fidelity(RULES, states, schema=env.schema)
    # The same rules decide the same actions on the states they cover.
    assert (report["states"], report["agreed"], report["undecided"]) == (2, 2, 0)
    with pytest.raises(tdfalcon.RulesError) as caught:
        agent.rule_fidelity("IF PoleAngle >= 0 THEN Push Right\nIF PoleAngle >= 9 THEN Push Left", states, schema=env.schema)
    assert (caught.value.line, caught.value.errors[0]["line"]) == (2, 2)


def _taxi():
    return tdfalcon.FalconObservation(gym.make("Taxi-v4"))


@pytest.mark.parametrize("make, scaling", [(cartpole, DiscountedMinMax(0, 1)), (_taxi, DiscountedMinMax(-10, 20))])
def test_evaluations_at_a_step_grid_fall_mid_episode_and_move_no_learning(make, scaling):
    """``eval_every_steps``: an evaluation at every multiple of it, at that very step (inside
    an episode), of the agent as it stands then; the agent and the episodes are those of a
    run without them."""
    budget, every = 3000, 700
    plain_env, env = make(), make()
    plain = tdfalcon.agent_for(plain_env, seed=3, **CARTPOLE_AGENT) if make is cartpole else tdfalcon.agent_for(plain_env, seed=3)
    agent = tdfalcon.agent_for(env, seed=3, **CARTPOLE_AGENT) if make is cartpole else tdfalcon.agent_for(env, seed=3)
    h0 = tdfalcon.train(plain, plain_env, 10**6, eval_episodes=0, reward_scaling=scaling, seed=5, max_env_steps=budget, progress=False)
    eval_env = make()
    seen = []

    def at_eval(record):
        if record["kind"] == "eval":
            # The callback runs between steps, with the agent free to use: its evaluation now
            # is the record's.
            again = tdfalcon.evaluate(agent, eval_env, 3, seed=5)["mean_return"]
            seen.append((record["env_steps"], record["mean_return"], again))

    h = tdfalcon.train(agent, env, 10**6, eval_episodes=3, eval_every_steps=every, callbacks=[at_eval], eval_env=eval_env,
                       reward_scaling=scaling, seed=5, max_env_steps=budget, progress=False)
    assert agent.to_bytes() == plain.to_bytes()
    assert [(e["return"], e["length"], e["env_steps"]) for e in h.episodes] == [(e["return"], e["length"], e["env_steps"]) for e in h0.episodes]
    assert [s for s, _, _ in seen] == [700, 1400, 2100, 2800, budget]
    assert all(recorded == again for _, recorded, again in seen)
    ends = {e["env_steps"] for e in h.episodes}
    assert any(s not in ends for s, _, _ in seen[:-1]), "no evaluation fell inside an episode"


def test_a_stop_at_a_mid_episode_evaluation_ends_training_with_that_episode():
    env = cartpole()
    agent = tdfalcon.agent_for(env, seed=3, **CARTPOLE_AGENT)
    h = tdfalcon.train(agent, env, 10**6, eval_episodes=1, eval_every_steps=700, callbacks=[lambda r: r["kind"] == "eval"],
                       reward_scaling=DiscountedMinMax(0, 1), seed=5, max_env_steps=20_000, progress=False)
    steps = [e["env_steps"] for e in h.episodes]
    # The episode under way at step 700 runs to its end (the pole falls; it is not cut at
    # 700), and no other starts.
    assert steps[-2] < 700 < steps[-1] and h.episodes[-1]["terminated"]
    assert [e["env_steps"] for e in h.evaluations] == [700, steps[-1]]


def test_a_step_grid_on_a_vector_environment_evaluates_after_the_vector_step_that_reaches_each_mark():
    envs = gym.make_vec("CartPole-v1", num_envs=2, vectorization_mode="sync")
    agent = tdfalcon.agent_for(cartpole(), seed=0, **CARTPOLE_AGENT)
    h = tdfalcon.train(agent, envs, 10**6, eval_episodes=2, eval_every_steps=300, reward_scaling=DiscountedMinMax(0, 1),
                       max_env_steps=1000, encoder=tdfalcon.SpaceEncoder(envs.single_observation_space, names=NAMES, bounds=BOUNDS),
                       progress=False)
    assert [e["env_steps"] for e in h.evaluations] == [300, 600, 900, 1000]


def test_a_step_grid_is_checked_and_is_not_given_with_an_episode_one():
    env = cartpole()
    agent = tdfalcon.agent_for(env, seed=0, **CARTPOLE_AGENT)
    with pytest.raises(ValueError, match="eval_every_steps"):
        tdfalcon.train(agent, env, 5, eval_every_steps=0, reward_scaling=DiscountedMinMax(0, 1), progress=False)
    with pytest.raises(ValueError, match="not both"):
        tdfalcon.train(agent, env, 5, eval_every=1, eval_every_steps=10, reward_scaling=DiscountedMinMax(0, 1), progress=False)
    with pytest.raises(TypeError, match="eval_every_steps"):
        tdfalcon.train(agent, env, 5, eval_every_steps=10.0, reward_scaling=DiscountedMinMax(0, 1), progress=False)


def _taxi_rule_agent(env, budget):
    """The settings rule on Taxi, terminal targets learned at the node's rate (the replay rows)."""
    settings = tdfalcon.settings_for(env, budget, DiscountedMinMax(-10, 20))
    settings["td"] = dict(settings["td"], terminal_update="td")
    return tdfalcon.agent_for(env, seed=3, **settings)


def test_replay_is_the_step_loop_with_stored_transitions_learned_again():
    """``replay=k``: after every step, k transitions drawn from the last ``replay_capacity``
    (the newest included) are learned again with ``relearn``; ε and the episodes are the
    environment's. A loop written from that description gives the same agent byte for byte."""
    budget, k, capacity, seed = 1500, 2, 50, 5
    env = _taxi()
    agent = _taxi_rule_agent(env, budget)
    h = tdfalcon.train(agent, env, 10**6, eval_episodes=0, reward_scaling=DiscountedMinMax(-10, 20), seed=seed,
                       max_env_steps=budget, progress=False, replay=k, replay_capacity=capacity)

    ref_env = _taxi()
    ref = _taxi_rule_agent(ref_env, budget)
    scale = DiscountedMinMax(-10, 20).with_discount(ref.params["td"]["discount"])
    rng = np.random.default_rng([seed, 0x7265706C6179])
    stored, slot, steps, episode = [], 0, 0, 0
    while steps < budget:
        obs, info = ref_env.reset(seed=seed if episode == 0 else None)
        action = ref.begin_episode(obs, info.get("action_mask"))
        while action is not None:
            next_obs, reward, terminated, truncated, info = ref_env.step(action)
            steps += 1
            r = scale(float(reward), terminated)
            last = (obs, action, r, next_obs, terminated, info.get("action_mask"))
            action = ref.step(r, next_obs, terminated, truncated or steps >= budget, info.get("action_mask"))
            if len(stored) < capacity:
                stored.append(last)
            else:   # a ring: the newest takes the oldest's slot
                stored[slot] = last
                slot = (slot + 1) % capacity
            for i in rng.integers(len(stored), size=k):
                ref.relearn(*stored[i])
            obs = next_obs
        ref.end_trial()
        episode += 1
    assert h.episodes[-1]["env_steps"] == budget and len(h.episodes) == episode
    assert agent.to_bytes() == ref.to_bytes()

    plain_env = _taxi()
    plain = _taxi_rule_agent(plain_env, budget)
    tdfalcon.train(plain, plain_env, 10**6, eval_episodes=0, reward_scaling=DiscountedMinMax(-10, 20), seed=seed,
                   max_env_steps=budget, progress=False)
    assert plain.epsilon == agent.epsilon   # replay decays no ε
    assert plain.to_bytes() != agent.to_bytes()


class _OneBuffer(gym.ObservationWrapper):
    """An environment that hands out one observation array, rewritten at every step."""

    def __init__(self, env):
        super().__init__(env)
        self.buffer = np.zeros(env.observation_space.shape, dtype=np.float32)

    def observation(self, observation):
        self.buffer[:] = observation
        return self.buffer


def test_replay_stores_copies_of_observations_an_environment_rewrites():
    budget = 1500
    runs = []
    for wrap in (False, True):
        inner = _taxi()
        env = _OneBuffer(inner) if wrap else inner
        agent = _taxi_rule_agent(inner, budget)
        tdfalcon.train(agent, env, 10**6, eval_episodes=0, reward_scaling=DiscountedMinMax(-10, 20), seed=5,
                       max_env_steps=budget, progress=False, replay=2)
        runs.append(agent.to_bytes())
    assert runs[0] == runs[1]


def test_replay_carries_taxis_rewards_back_sooner():
    """On Taxi the values of a route travel back one visit at a time; with a replay a step
    the greedy policy of the settings rule is better at 20 000 steps."""
    returns = {}
    for k in (0, 1):
        env = _taxi()
        agent = _taxi_rule_agent(env, 100_000)
        tdfalcon.train(agent, env, 10**6, eval_episodes=0, reward_scaling=DiscountedMinMax(-10, 20), seed=100,
                       max_env_steps=20_000, progress=False, replay=k)
        returns[k] = tdfalcon.evaluate(agent, _taxi(), 20, seed=100)["mean_return"]
    assert returns[1] > returns[0] + 5, returns


def test_replay_settings_are_checked():
    env = _taxi()
    agent = tdfalcon.agent_for(env, seed=0)
    for kwargs, error in [(dict(replay=-1), ValueError), (dict(replay=1.0), TypeError),
                          (dict(replay=1, replay_capacity=0), ValueError)]:
        with pytest.raises(error, match="replay"):
            tdfalcon.train(agent, env, 1, progress=False, reward_scaling=DiscountedMinMax(-10, 20), **kwargs)
    envs = gym.make_vec("CartPole-v1", num_envs=2, vectorization_mode="sync")
    with pytest.raises(ValueError, match="replay is for a single environment"):
        tdfalcon.train(tdfalcon.agent_for(cartpole(), seed=0), envs, 1, replay=1, reward_scaling=DiscountedMinMax(0, 1),
                       encoder=tdfalcon.SpaceEncoder(envs.single_observation_space, names=NAMES, bounds=BOUNDS), progress=False)
