"""TDFalcon: training beats a random policy, rules in and out, files, parameters."""

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest

import tdfalcon

TRIALS = 1000
WINDOW = 200



def random_success_rate(seeds, rng_seed=0):
    env = tdfalcon.MinefieldEnv()
    rng = np.random.default_rng(rng_seed)
    successes = 0
    for seed in seeds:
        _, info = env.reset(seed=seed)
        while True:
            action = int(rng.choice(np.flatnonzero(info["action_mask"])))
            _, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
        successes += info["outcome"] == "success"
    return successes / len(seeds)


def test_training_beats_a_random_policy():
    agent = tdfalcon.TDFalcon(preset="default", seed=0)
    env = tdfalcon.MinefieldEnv()
    seeds = [100_000 + t for t in range(TRIALS)]
    outcomes = [agent.run_episode(env, seed=s)["success"] for s in seeds]
    trained = float(np.mean(outcomes[-WINDOW:]))
    random = random_success_rate(seeds[-WINDOW:])
    print(f"success on the last {WINDOW} of {TRIALS} trials: agent {trained:.1%}, random {random:.1%}")
    assert 0.02 <= random <= 0.2  # about 8 %
    assert trained >= max(3 * random, random + 0.3)
    assert agent.trials == TRIALS
    p = agent.params
    e = p["exploration"]
    if e["epsilon_decay_unit"] == "trial":
        expected = max(e["epsilon_start"] - TRIALS * e["epsilon_decay"], e["epsilon_floor"])
        assert agent.epsilon == pytest.approx(expected, abs=1e-5)


def test_python_loop_and_rust_episode_agree():
    """The generic Gymnasium loop (any env) and the Rust fast path learn the same thing."""
    fast_agent = tdfalcon.TDFalcon(preset="default", seed=3)
    slow_agent = tdfalcon.TDFalcon(preset="default", seed=3)
    fast_env = gym.make("tdfalcon/Minefield-v0")
    slow_env = gym.wrappers.RecordEpisodeStatistics(tdfalcon.MinefieldEnv())
    for t in range(60):
        a = tdfalcon.run_episode(fast_agent, fast_env, seed=t)
        b = tdfalcon.run_episode(slow_agent, slow_env, seed=t)
        assert a == b
    for k in ("state", "action", "reward"):
        np.testing.assert_array_equal(fast_agent.weights_array(k), slow_agent.weights_array(k))
    for learn in (False, True):
        a = tdfalcon.run_episode(fast_agent, fast_env, seed=None, learn=learn)
        b = tdfalcon.run_episode(slow_agent, slow_env, seed=None, learn=learn)
        assert a == b


def test_manual_loop_with_learn():
    agent = tdfalcon.TDFalcon(seed=1)
    env = tdfalcon.MinefieldEnv()
    obs, info = env.reset(seed=0)
    first_mask = info["action_mask"]
    action, how = agent.act(obs, first_mask, return_info=True)
    assert how["choice"] in {"explored", "no-node"}
    next_obs, reward, terminated, truncated, info = env.step(action)
    report = agent.learn(obs, action, reward, next_obs, terminated, next_action_mask=info["action_mask"])
    assert report == {
        "q_old": 0.5, "q_new": report["q_new"], "td_error": report["td_error"], "node": 0,
        "committed": True,
    }
    assert agent.node_count == 1
    assert agent.greedy(next_obs, info["action_mask"]) in (None, 0, 1, 2, 3, 4)
    assert agent.q_values(obs).shape == (5,)
    agent.epsilon = 0.25
    assert agent.epsilon == 0.25
    agent.decay_epsilon()
    assert agent.epsilon == pytest.approx(0.2495)
    agent.end_trial()
    assert agent.trials == 1


def test_greedy_on_an_empty_network_is_none():
    agent = tdfalcon.TDFalcon()
    assert agent.greedy(np.full(18, 0.5)) is None


def test_a_learned_success_is_the_greedy_choice():
    # The paper's preset: direct code access with no performance vigilance on the reward.
    agent = tdfalcon.TDFalcon(preset="paper", terminal_update="direct")
    obs = np.full(18, 0.5)
    report = agent.learn(obs, 3, 1.0, obs, terminated=True)
    assert report["q_new"] == 1.0 and report["committed"]
    assert agent.greedy(obs) == 3
    assert agent.greedy(obs, [1, 1, 1, 0, 1]) in (0, 1, 2, 4)
    assert agent.q_values(obs)[3] == 1.0


def test_p1_rules_in_and_out():
    agent = tdfalcon.TDFalcon()
    report = agent.insert_rules(tdfalcon.rules_text("p1"), name="p1.rules")
    assert agent.node_count == 8
    assert report["committed"] == 8
    assert [r["label"] for r in report["rules"]] == [f"P1R{i}" for i in range(1, 9)]
    text = agent.extract_rules()
    assert text.count("\n") == 9 and "inexact" not in text
    fresh = tdfalcon.TDFalcon()
    fresh.insert_rules(text)
    assert fresh.node_count == 8
    for channel in ("state", "action", "reward"):
        np.testing.assert_array_equal(fresh.weights_array(channel), agent.weights_array(channel))
    listed = agent.extract_rules(as_list=True)
    assert [r["exact"] for r in listed] == [True] * 8


def test_p1_rule_weights_by_hand():
    agent = tdfalcon.TDFalcon(preset="paper")
    agent.insert_rules(tdfalcon.rules_text("p1"))
    # P1R1: IF FrontSonar != 1 AND TargetBearing = Front THEN Move Front (REWARD = 1)
    state = np.zeros(18, dtype=np.float32)
    state[4:6] = [0.0, 1.0]
    state[10] = 1.0
    np.testing.assert_array_equal(agent.weights(0, "state"), state)
    np.testing.assert_array_equal(agent.weights(0, "action"), [0, 0, 1, 0, 0])
    np.testing.assert_array_equal(agent.weights(0, "reward"), [1, 0])
    assert agent.node_q(0) == 1.0


@pytest.mark.parametrize("sets, nodes", [(["n"], 5), (["p2"], 8), (["p1", "p2"], 16), (["p1", "n"], 13)])
def test_every_shipped_rule_set_round_trips(sets, nodes):
    agent = tdfalcon.TDFalcon()
    for name in sets:
        agent.insert_rules(tdfalcon.rules_text(name))
    assert agent.node_count == nodes
    fresh = tdfalcon.TDFalcon()
    fresh.insert_rules(agent.extract_rules())
    for channel in ("state", "action", "reward"):
        np.testing.assert_array_equal(fresh.weights_array(channel), agent.weights_array(channel))


def test_rules_from_a_path(tmp_path):
    path = tmp_path / "p1.rules"
    path.write_text(tdfalcon.rules_text("p1"))
    for source in (path, str(path)):
        agent = tdfalcon.TDFalcon()
        report = agent.insert_rules(source)
        assert agent.node_count == 8
        assert report["rules"][0]["file"] == str(path)


def test_not_equal_margin_follows_the_preset():
    # `!= 1` is `(0, m)`: the paper's m = 1 for `paper`, 0.5 for `default` (as the CLI does).
    for preset, margin, expected in [("paper", None, 1.0), ("default", None, 0.5), ("paper", 0.25, 0.25)]:
        agent = tdfalcon.TDFalcon(preset=preset)
        agent.insert_rules(tdfalcon.rules_text("p1"), not_equal_margin=margin)
        np.testing.assert_array_equal(agent.weights(0, "state")[4:6], [0.0, expected])


def test_margin_and_later_wins():
    agent = tdfalcon.TDFalcon()
    agent.insert_rules(tdfalcon.rules_text("p1"), not_equal_margin=0.5)
    np.testing.assert_array_equal(agent.weights(0, "state")[4:6], [0.0, 0.5])
    agent.insert_rules("X: IF FrontSonar != 1 AND TargetBearing = Front THEN Move Front (REWARD = 0.5)",
                       not_equal_margin=0.5, later_wins=True)
    report = agent.refinement_report()
    assert report[0]["verdict"] == "superseded"


def test_refinement_report_after_learning():
    agent = tdfalcon.TDFalcon(seed=2)
    agent.insert_rules(tdfalcon.rules_text("p1"))
    env = tdfalcon.MinefieldEnv()
    for t in range(100):
        agent.run_episode(env, seed=t)
    rows = agent.refinement_report()
    assert [r["rule"] for r in rows] == [f"P1R{i}" for i in range(1, 9)]
    assert {r["verdict"] for r in rows} <= {"kept", "strengthened", "weakened", "overruled", "superseded"}
    assert sum(r["selections"] for r in rows) > 0
    assert agent.refinement_report(as_text=True).startswith("rule ")


def trained_agent(trials=150):
    agent = tdfalcon.TDFalcon(seed=4)
    agent.insert_rules(tdfalcon.rules_text("p1"))
    env = tdfalcon.MinefieldEnv()
    for t in range(trials):
        agent.run_episode(env, seed=t)
    return agent


@pytest.mark.parametrize("name", ["agent.falcon", "agent.json"])
def test_save_and_load_give_the_same_actions(tmp_path, observations, name):
    agent = trained_agent()
    path = tmp_path / name
    agent.save(path, metadata={"note": "test"})
    loaded = tdfalcon.TDFalcon.load(path)
    assert loaded.node_count == agent.node_count
    assert loaded.params == agent.params
    assert loaded.metadata == {"preset": "default", "note": "test"}
    assert loaded.epsilon == agent.epsilon and loaded.trials == agent.trials
    for channel in ("state", "action", "reward"):
        np.testing.assert_array_equal(loaded.weights_array(channel), agent.weights_array(channel))
    greedy = [agent.greedy(o, m) for o, m in observations]
    assert greedy == [loaded.greedy(o, m) for o, m in observations]
    assert any(g is not None for g in greedy)
    # The random generator is saved too: epsilon-greedy draws go on identically.
    assert [agent.act(o, m) for o, m in observations] == [loaded.act(o, m) for o, m in observations]


def test_copies_and_pickles_behave_the_same(observations):
    agent = trained_agent(60)
    for other in (agent.copy(), copy.deepcopy(agent), pickle.loads(pickle.dumps(agent)),
                  tdfalcon.TDFalcon.from_bytes(agent.to_bytes(json=True))):
        reference = agent.copy()
        assert [other.act(o, m) for o, m in observations] == [
            reference.act(o, m) for o, m in observations
        ]
    # The copies are independent: acting on them left the original's generator alone.
    first = [agent.copy().act(o, m) for o, m in observations[:20]]
    assert first == [agent.copy().act(o, m) for o, m in observations[:20]]


def test_presets_and_overrides():
    paper = tdfalcon.TDFalcon.preset_params("paper")
    assert paper["state"]["vigilance"] == 0.25 and paper["td"]["learning_rate"] == 0.5
    java = tdfalcon.TDFalcon(preset="java-lineage")
    assert java.params["selection"]["mode"] == "per-action-evaluation"
    agent = tdfalcon.TDFalcon(preset="paper", state={"vigilance": 0.2}, td={"q_update": "bounded-both-ways"},
                            performance={"state_vigilance": 0.3})
    assert agent.params["state"] == {**paper["state"], "vigilance": 0.2}
    assert agent.params["td"] == {**paper["td"], "q_update": "bounded-both-ways"}
    assert agent.params["performance"]["state_vigilance"] == pytest.approx(0.3)
    # The flat names of the layout before the sections are aliases.
    flat = tdfalcon.TDFalcon(preset="paper", state={"vigilance": 0.2}, q_update="bounded-both-ways",
                           performance_vigilance_state=0.3)
    assert flat.params == agent.params
    # Every field can be given back: the params dict is a valid set of overrides.
    again = tdfalcon.TDFalcon(preset="paper", **agent.params)
    assert again.params == agent.params


def test_network_snapshot_is_a_fusion_art():
    agent = tdfalcon.TDFalcon()
    agent.insert_rules(tdfalcon.rules_text("n"))
    net = agent.network
    assert isinstance(net, tdfalcon.FusionART)
    assert net.widths == [18, 5, 2] and net.node_count == 5
    np.testing.assert_array_equal(net.weights_array(1), agent.weights_array("action"))


def test_other_widths():
    agent = tdfalcon.TDFalcon(state_width=4, actions=3, seed=9)
    assert agent.act(np.array([0.2, 0.8, 1.0, 0.0])) in range(3)
    with pytest.raises(ValueError, match="schema"):
        agent.insert_rules(tdfalcon.rules_text("p1"))


def test_greedy_evaluation_leaves_the_agent_unchanged():
    agent = tdfalcon.TDFalcon(preset="default", seed=2)
    env = tdfalcon.MinefieldEnv()
    for t in range(30):
        agent.run_episode(env, seed=t)
    before = agent.to_bytes()
    for t in range(30, 40):
        tdfalcon.run_episode(agent, env, seed=t, learn=False)
        tdfalcon.run_episode(agent, gym.wrappers.RecordEpisodeStatistics(tdfalcon.MinefieldEnv()), seed=t, learn=False)
    assert agent.to_bytes() == before


def test_any_gymnasium_environment_runs_in_the_rust_loop():
    class Corridor(gym.Env):
        """Three cells, one-hot; action 1 moves right, the right end pays 1."""

        observation_space = gym.spaces.Box(0, 1, (3,))
        action_space = gym.spaces.Discrete(2)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            self.pos = 0
            return np.eye(3)[self.pos], {}

        def step(self, action):
            self.pos = min(self.pos + 1, 2) if action == 1 else max(self.pos - 1, 0)
            done = self.pos == 2
            return np.eye(3)[self.pos], float(done), done, False, {"outcome": "success" if done else None}

    agent = tdfalcon.TDFalcon(preset="paper", state_width=3, actions=2, seed=0)
    results = [tdfalcon.run_episode(agent, Corridor(), seed=s) for s in range(5)]
    assert all(r["terminated"] for r in results)
    assert results[0]["outcome"] == "success" and results[0]["start_distance"] is None


def greedy_states(agent, seeds):
    """States (and masks) of greedy episodes of `agent` on the minefield."""
    env = tdfalcon.MinefieldEnv()
    states, masks = [], []
    for seed in seeds:
        obs, info = env.reset(seed=seed)
        while True:
            states.append(obs)
            masks.append(info["action_mask"])
            action = agent.greedy(obs, info["action_mask"])
            if action is None:
                action = int(np.flatnonzero(info["action_mask"])[0])
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
    return states, masks


def test_readable_extraction_fidelity_and_a_round_trip_into_a_new_agent():
    agent = tdfalcon.TDFalcon(preset="default", seed=3)
    env = tdfalcon.MinefieldEnv()
    for t in range(300):
        agent.run_episode(env, seed=7_000 + t)
    states, masks = greedy_states(agent, range(50_000, 50_040))
    readable = agent.extract_rules(as_list=True)
    assert len(readable) == agent.node_count
    for r in readable:
        # No number with more than 2 decimals.
        numbers = [w for w in r["rule"].replace("[", " ").replace("]", " ").replace(",", " ").replace(")", " ").split() if w[0].isdigit()]
        assert all(len(n.partition(".")[2]) <= 2 for n in numbers), r["rule"]
    exact = agent.extract_rules(exact=True)
    assert "inexact" in exact and "inexact" not in agent.extract_rules()
    ranked = agent.extract_rules(as_list=True, states=states, action_masks=masks, prune=True)
    assert all(r["decided"] > 0 for r in ranked)
    assert [r["decided"] for r in ranked] == sorted((r["decided"] for r in ranked), reverse=True)
    assert sum(r["decided"] for r in ranked) <= len(states)
    top = agent.extract_rules(states=states, action_masks=masks, top=3)
    assert top.startswith("# 3 rules")
    # Fidelity, against the same comparison done here: the rules inserted into a fresh agent.
    text = agent.extract_rules(states=states, action_masks=masks, prune=True)
    report = agent.rule_fidelity(text, states, masks)
    fresh = tdfalcon.TDFalcon(preset="default")
    fresh.insert_rules(text, later_wins=True)

    def act(a, s, m):
        g = a.greedy(s, m)
        return int(np.flatnonzero(m)[0]) if g is None else g

    agreed = sum(act(fresh, s, m) == act(agent, s, m) for s, m in zip(states, masks))
    assert report["states"] == len(states)
    assert report["agreed"] == agreed
    assert report["agreement"] == pytest.approx(agreed / len(states))
    assert sum(r["decided"] for r in report["rules"]) + report["undecided"] == len(states)
    print(f"{len(ranked)} rules, fidelity {report['agreement']:.1%} on {len(states)} states")
    assert report["agreement"] >= 0.9
    with pytest.raises(ValueError, match="give states"):
        agent.extract_rules(prune=True)
    with pytest.raises(ValueError, match="dont_care_tolerance"):
        agent.extract_rules(dont_care_tolerance=0.7)
    with pytest.raises(ValueError, match="action_masks"):
        agent.rule_fidelity(text, states, masks[:-1])
