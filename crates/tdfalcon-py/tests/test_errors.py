"""Every kind of bad input raises a Python exception carrying the Rust message."""

import numpy as np
import pytest

import tdfalcon

OBS = np.full(18, 0.5)


@pytest.fixture
def agent():
    return tdfalcon.TDFalcon(seed=0)


# ---------------------------------------------------------------- observations and masks


@pytest.mark.parametrize(
    "obs, error, message",
    [
        (np.full(17, 0.5), ValueError, "input has 17 elements, the channel has 18"),
        (np.full((2, 18), 0.5), ValueError, "expected a 1-D array"),
        (np.float64(0.5), ValueError, "expected a 1-D array"),
        (np.r_[np.nan, np.zeros(17)], ValueError, r"obs\[0\]: value NaN"),
        (np.r_[np.zeros(17), np.inf], ValueError, r"obs\[17\]: value inf"),
        (np.r_[1.5, np.zeros(17)], ValueError, r"value 1.5 is not a finite number in \[0, 1\]"),
        (np.r_[-0.1, np.zeros(17)], ValueError, r"value -0.1"),
        (np.r_[1.0000001, np.zeros(17)], ValueError, "1.0000001"),
        (np.full(18, 0.5).astype(np.complex128), TypeError, "complex128 is not a real number type"),
        (np.array(["a"] * 18), TypeError, "not a real number type"),
        ([0.5] * 17 + [None], TypeError, "not a real number type"),
        ([[0.5], [0.5, 0.5]], ValueError, "cannot be read as an array"),
    ],
)
def test_bad_observations(agent, obs, error, message):
    with pytest.raises(error, match=message):
        agent.act(obs)
    with pytest.raises(error, match=message):
        agent.greedy(obs)


def test_float32_float64_ints_and_lists_are_accepted(agent):
    for obs in (OBS, OBS.astype(np.float32), list(OBS), np.zeros(18, dtype=np.int64)):
        assert agent.act(obs) in range(5)


@pytest.mark.parametrize(
    "mask, message",
    [
        ([1, 1, 1, 1], r"expected a 1-D array of 5 entries"),
        ([0, 0, 0, 0, 0], "no action is feasible"),
        ([2, 0, 0, 0, 0], r"action_mask\[0\]: value 2 is not a boolean"),
        ([[1, 1, 1, 1, 1]], "expected a 1-D array of 5 entries"),
    ],
)
def test_bad_masks(agent, mask, message):
    with pytest.raises(ValueError, match=message):
        agent.act(OBS, mask)


@pytest.mark.parametrize(
    "kwargs, error, message",
    [
        (dict(action=5), ValueError, "action 5 is out of range: the agent has 5 actions"),
        (dict(action=-1), ValueError, "out of range"),
        (dict(reward=1.5), ValueError, r"reward 1.5 is not in \[0, 1\]"),
        (dict(reward=float("nan")), ValueError, "reward NaN"),
        (dict(next_obs=np.full(18, 2.0)), ValueError, r"next_obs\[0\]"),
        (dict(next_action_mask=np.zeros(5)), ValueError, "no action is feasible"),
        (dict(next_action=9), ValueError, "out of range"),
        (dict(action="left"), TypeError, None),
    ],
)
def test_bad_transitions(agent, kwargs, error, message):
    t = dict(obs=OBS, action=0, reward=0.0, next_obs=OBS, terminated=False)
    t.update(kwargs)
    with pytest.raises(error, match=message):
        agent.learn(**t)
    assert agent.node_count == 0


# ---------------------------------------------------------------- parameters


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(preset="papr"), r"unknown preset `papr` \(expected one of paper, java-lineage, default, knowledge, trust\)"),
        (dict(learning_rat=0.5), r"unknown parameter `learning_rat`"),
        (dict(state={"vigilanc": 0.2}), r"unknown parameter `state.vigilanc` \(expected one of alpha, beta, gamma, vigilance\)"),
        (dict(state={"vigilance": 2}), r"vigilance = 2 must be in \[0, 1\]"),
        (dict(state={"gamma": 0.9}), "sum to"),
        (dict(discount=1.5), r"discount = 1.5 must be in \[0, 1\]"),
        (dict(terminal_update="sideways"), "unknown variant `sideways`"),
        (dict(learning_rate="fast"), "invalid type"),
        (dict(learning_rate="0.5"), r"parameter `td.learning_rate`: invalid type: string \"0.5\", expected f32"),
        (dict(td={"learning_rate": "0.5"}), r"parameter `td.learning_rate`: invalid type"),
        (dict(learning_rate=0.5, td={"learning_rate": 0.5}), r"given twice, as `td.learning_rate` and by its flat name `learning_rate`"),
        (dict(state=0.2), r"parameter `state`: expected a table of alpha, beta, gamma, vigilance"),
        (dict(learning_rate=float("nan")), "not a finite number"),
        (dict(epsilon_floor=0.9), "exploration.epsilon_floor = 0.9 is above exploration.epsilon_start"),
        (dict(seed=-1), r"seed = -1 must be an integer in \[0, 2\*\*64\)"),
        (dict(seed=2**64), r"seed = 18446744073709551616 must be an integer in \[0, 2\*\*64\)"),
        (dict(seed=2**200), r"seed = \d+ must be an integer in \[0, 2\*\*64\)"),
        (dict(state_width=-3), r"state_width = -3 must be an integer in \[1, 16777216\]"),
        (dict(state_width=0), r"state_width = 0 must be an integer in \[1, 16777216\]"),
    ],
)
def test_bad_agent_parameters(kwargs, message):
    with pytest.raises(ValueError, match=message):
        tdfalcon.TDFalcon(**kwargs)


def test_integer_arguments_name_themselves():
    with pytest.raises(TypeError, match="seed must be an integer, got float"):
        tdfalcon.TDFalcon(seed=1.5)
    with pytest.raises(TypeError, match="actions must be an integer, got bool"):
        tdfalcon.TDFalcon(actions=True)


def test_bad_epsilon(agent):
    for value in (-0.1, 1.5, float("nan")):
        with pytest.raises(ValueError, match="epsilon"):
            agent.epsilon = value


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(), "needs channels"),
        (dict(widths=[2, 2], gamma=[0.5, 0.6]), "the contributions gamma sum to 1.1"),
        (dict(widths=[2, 2], gamma=[0.5]), "`gamma` has 1 entries, the network has 2 channels"),
        (dict(widths=[0]), "channel 0: width must be at least 1"),
        (dict(widths=[2], alpha=0.0), "alpha = 0 must be finite and > 0"),
        (dict(widths=[2], beta=1.5), "learning rate beta = 1.5"),
        (dict(widths=[2], vigilance=-1), "vigilance = -1"),
        (dict(widths=[2], tracked_channel=3), "tracked channel 3 does not exist"),
        (dict(widths=[2], match_tracking_epsilon=0.0), "match-tracking epsilon"),
        (dict(channels=[{"width": 2, "alpah": 0.1}]), "channel 0: unknown parameter `alpah`"),
        (dict(channels=[{"width": 2, "alpha": 0.1}], alpha=0.2), "`alpha` is given both"),
        (dict(channels=[{"width": 2}], widths=[2]), "not both"),
    ],
)
def test_bad_network_parameters(kwargs, message):
    with pytest.raises(ValueError, match=message):
        tdfalcon.FusionART(**kwargs)


def test_bad_network_inputs():
    net = tdfalcon.FusionART(widths=[4, 2])
    net.learn([np.array([0.1, 0.9, 1.0, 0.0]), np.array([1.0, 0.0])])
    with pytest.raises(ValueError, match="input has 1 channels, the network has 2"):
        net.learn([np.zeros(4)])
    with pytest.raises(ValueError, match="channel 1: input has 3 elements, the channel has 2"):
        net.learn([np.zeros(4), np.zeros(3)])
    with pytest.raises(ValueError, match="an earlier channel is a batch of 2 rows"):
        net.learn([np.zeros((2, 4)), np.zeros(2)])
    with pytest.raises(ValueError, match=r"inputs\[0\]\[1, 2\]: value NaN"):
        net.learn([np.array([[0.0] * 4, [0.0, 0.0, np.nan, 0.0]]), None])
    with pytest.raises(ValueError, match=r"expected a 1-D array \(one sample\) or a 2-D array"):
        net.predict([np.zeros((1, 1, 4)), None])
    with pytest.raises(TypeError, match="inputs must be a list or tuple"):
        net.predict(np.zeros(4))
    with pytest.raises(ValueError, match=r"channel 0: vigilance 1.5 is not in \[0, 1\]"):
        net.predict([np.zeros(4), None], vigilance=[1.5, 0.0])
    with pytest.raises(ValueError, match="vigilance has 1 entries"):
        net.predict([np.zeros(4), None], vigilance=[0.5])
    with pytest.raises(IndexError, match="node 3 does not exist"):
        net.weights(3, 0)
    with pytest.raises(IndexError, match="channel 2 does not exist"):
        net.weights_array(2)
    with pytest.raises(ValueError, match="invalid network JSON"):
        tdfalcon.FusionART.from_json('{"params": 1}')


def test_bad_channel_names(agent):
    agent.insert_rules(tdfalcon.rules_text("p1"))
    with pytest.raises(ValueError, match="unknown channel `stat`"):
        agent.weights(0, "stat")
    with pytest.raises(IndexError, match="channel 3 does not exist"):
        agent.weights_array(3)
    with pytest.raises(IndexError, match="node 8 does not exist"):
        agent.weights(8, "state")


# ---------------------------------------------------------------- rules

BAD_RULES = """\
R1: IF FrontSonar = 2 THEN Move Front
R2: IF Fronts = 1 THEN Move Left
R3: IF TargetBearing = Up THEN Move Left
garbage here
"""


def test_bad_rule_text_reports_every_error(agent):
    with pytest.raises(tdfalcon.RulesError) as caught:
        agent.insert_rules(BAD_RULES, name="bad.rules")
    message = str(caught.value)
    assert isinstance(caught.value, ValueError)
    assert "bad.rules:1:" in message and "outside [0, 1]" in message
    assert "bad.rules:2:" in message and "unknown attribute `Fronts`" in message
    assert "bad.rules:3:" in message and "unknown value `Up`" in message
    assert "bad.rules:4:1:" in message
    assert "^" in message
    assert message.rstrip().endswith("4 errors in bad.rules")
    assert agent.node_count == 0


def test_contradictions_are_refused_and_change_nothing(agent):
    agent.insert_rules(tdfalcon.rules_text("p1"))
    with pytest.raises(tdfalcon.RulesError, match="contradicts rule `P1R1`"):
        agent.insert_rules("IF FrontSonar != 1 AND TargetBearing = Front THEN Move Front (REWARD = 0)")
    assert agent.node_count == 8


def test_missing_rule_file_and_bad_sources(agent, tmp_path):
    with pytest.raises(FileNotFoundError, match="nowhere.rules"):
        agent.insert_rules("nowhere.rules")
    with pytest.raises(FileNotFoundError):
        agent.insert_rules(tmp_path / "missing.rules")
    with pytest.raises(TypeError, match="rules must be rule text"):
        agent.insert_rules(42)
    with pytest.raises(ValueError, match="not_equal_margin"):
        agent.insert_rules(tdfalcon.rules_text("p1"), not_equal_margin=1.5)
    with pytest.raises(ValueError, match="unknown rule set `p9`"):
        tdfalcon.rules_text("p9")


# ---------------------------------------------------------------- agent files


def test_corrupt_agent_files(agent, tmp_path):
    agent.insert_rules(tdfalcon.rules_text("p1"))
    good = tmp_path / "agent.falcon"
    agent.save(good)
    data = good.read_bytes()

    def load(content):
        path = tmp_path / "bad.falcon"
        path.write_bytes(content)
        return tdfalcon.TDFalcon.load(path)

    flipped = bytearray(data)
    flipped[-1] ^= 0x10
    cases = [
        (b"garbage", "not a tdfalcon agent file"),
        (b"", "empty"),
        (data[: len(data) // 2], "truncated"),
        (bytes(flipped), "checksum"),
        (data[:8] + b"\x09\x00\x00\x00" + data[12:], "format version 9 is not supported"),
        (b'{"format": "something-else", "version": 1}', "not `falcon-agent`"),
    ]
    for content, message in cases:
        with pytest.raises(tdfalcon.AgentFileError, match=message):
            load(content)
    json_path = tmp_path / "agent.json"
    agent.save(json_path)
    text = json_path.read_text().replace('"epsilon": 0.5', '"epsilon": 7.5')
    json_path.write_text(text)
    with pytest.raises(tdfalcon.AgentFileError, match="epsilon 7.5 is not in"):
        tdfalcon.TDFalcon.load(json_path)
    with pytest.raises(tdfalcon.AgentFileError):
        tdfalcon.TDFalcon.from_bytes(b"\x89FALCON\n")


def test_unreadable_and_unwritable_agent_files(agent, tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.falcon"):
        tdfalcon.TDFalcon.load(tmp_path / "missing.falcon")
    with pytest.raises(OSError, match="cannot write it"):
        agent.save(tmp_path / "no-such-folder" / "agent.falcon")
    with pytest.raises(OSError):
        tdfalcon.TDFalcon.load(tmp_path)


# ---------------------------------------------------------------- episodes


def test_run_episode_raises_the_environments_own_error(agent):
    with pytest.raises(AttributeError, match="reset"):
        agent.run_episode(object(), seed=0)


class Breaks:
    """An environment that goes wrong at its second step (or at the reset): it raises, or
    returns an observation of the wrong width or a bad mask."""

    def __init__(self, how, at_step=2):
        self.how, self.at_step, self.t = how, at_step, 0

    def observed(self):
        if self.t != self.at_step:
            return np.full(18, 0.5), {}
        if self.how == "raise":
            raise RuntimeError("the simulator broke")
        if self.how == "width":
            return np.full(17, 0.5), {}
        return np.full(18, 0.5), {"action_mask": np.array([1, 0, 2, 1, 1], dtype=np.int8)}

    def reset(self, *, seed=None, options=None):
        self.t = 0
        return self.observed()

    def step(self, action):
        self.t += 1
        obs, info = self.observed()
        return obs, 0.0, False, False, info


@pytest.mark.parametrize("at_step", [0, 2])
@pytest.mark.parametrize(
    "how, error, message",
    [
        ("raise", RuntimeError, "the simulator broke"),
        ("width", ValueError, "observation: 17 elements, the agent's state has 18"),
        ("mask", ValueError, r"info\['action_mask'\]\[2\]: value 2 is not a boolean"),
    ],
)
def test_run_episode_raises_what_went_wrong_in_reset_or_step(agent, how, error, message, at_step):
    for learn in [True, False]:
        with pytest.raises(error, match=message):
            agent.run_episode(Breaks(how, at_step), seed=0, learn=learn)


def test_native_minefield_refuses_bad_steps():
    env = tdfalcon.Minefield(width=4, height=4, mines=2)
    with pytest.raises(ValueError, match="call reset first"):
        env.step(0)
    env.reset(0)
    with pytest.raises(ValueError, match="action 7 is out of range"):
        env.step(7)
    with pytest.raises(ValueError, match="out of range"):
        env.step(-1)
    with pytest.raises(ValueError, match="layout|glyph|vehicle|target"):
        env.reset_layout("x y z")
