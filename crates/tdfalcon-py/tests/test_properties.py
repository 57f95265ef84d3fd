"""Property-based tests of the Python API (Hypothesis): whatever the parameters, observations,
masks, rewards and spaces, a call returns or raises an ordinary exception (never a
``PanicException``, which is not an ``Exception``, and never a crash), and a refused call
leaves the agent as it was, byte for byte.

The number of examples comes from the Hypothesis profile in ``conftest.py``:
``TDFALCON_HYPOTHESIS_PROFILE=thorough`` runs 10 000 per test, the default (``ci``) 200.
"""

import math

import gymnasium as gym
import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, strategies as st  # noqa: E402
from hypothesis.extra import numpy as hnp  # noqa: E402

import tdfalcon  # noqa: E402
from gymnasium import spaces  # noqa: E402

#: What a refused call may raise: bad values, bad types, indices out of range, a call out of
#: order. Anything else (a PanicException above all) fails the test.
REFUSED = (ValueError, TypeError, IndexError, RuntimeError, OverflowError)

WIDTH, ACTIONS = 6, 3

# ---------------------------------------------------------------- strategies

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
unit_floats = st.floats(0.0, 1.0)
numbers = st.one_of(floats, st.integers(-(2**70), 2**70), st.booleans())

dtypes = st.sampled_from([np.float32, np.float64, np.float16, np.int8, np.int64, np.uint8, np.bool_,
                          np.complex64])


@st.composite
def arrays(draw, length=WIDTH):
    """Arrays mostly of the right length and of values in [0, 1], often not."""
    dtype = np.dtype(draw(dtypes))
    shape = draw(st.one_of(st.just((length,)), hnp.array_shapes(min_dims=0, max_dims=3, max_side=8)))
    elements = hnp.from_dtype(dtype)
    if dtype.kind == "f":
        elements = st.one_of(st.floats(0.0, 1.0, width=8 * dtype.itemsize), elements)
    elif dtype.kind in "iu":
        elements = st.one_of(st.integers(0, 1), elements)
    return draw(hnp.arrays(dtype, shape, elements=elements))


observations = st.one_of(
    arrays(),
    st.lists(st.one_of(unit_floats, numbers), max_size=10),
    st.none(), st.text(max_size=5), numbers,
    st.builds(lambda: np.full(WIDTH, 0.5)),
)
masks = st.one_of(st.none(), arrays(ACTIONS), st.lists(st.one_of(st.integers(-2, 2), st.booleans()), max_size=6),
                  st.text(max_size=3))
rewards = st.one_of(unit_floats, numbers, st.none(), st.text(max_size=3))
actions = st.one_of(st.integers(-5, ACTIONS + 2), st.integers(-(2**70), 2**70), floats, st.none(), st.booleans())

json_values = st.recursive(
    st.one_of(st.none(), st.booleans(), floats, st.integers(-(2**70), 2**70), st.text(max_size=6)),
    lambda children: st.one_of(st.lists(children, max_size=4),
                               st.dictionaries(st.text(max_size=8), children, max_size=4)),
    max_leaves=12,
)


@st.composite
def overrides(draw):
    """Keyword overrides of the agent's parameters: real keys (and the channels' keys) with
    values near and far from the valid ones, plus unknown keys now and then."""
    params = tdfalcon.TDFalcon.preset_params("default")
    out = {}
    for key in draw(st.lists(st.sampled_from(sorted(params)), max_size=4, unique=True)):
        value = params[key]
        if isinstance(value, dict):
            sub = {}
            for k in draw(st.lists(st.sampled_from(sorted(value)), max_size=3, unique=True)):
                sub[k] = draw(st.one_of(st.just(value[k]), json_values, unit_floats))
            out[key] = sub
        else:
            out[key] = draw(st.one_of(st.just(value), json_values, unit_floats, st.integers(-3, 3)))
    if draw(st.booleans()):
        out[draw(st.text(min_size=1, max_size=8))] = draw(json_values)
    return out


# ---------------------------------------------------------------- helpers


def agent_with_a_node(seed=0):
    agent = tdfalcon.TDFalcon(state_width=WIDTH, actions=ACTIONS, seed=seed)
    obs = np.full(WIDTH, 0.5)
    agent.learn(obs, 1, 0.8, obs, True)
    agent.begin_episode(obs)
    return agent


def refused_or_done(agent, call):
    """Run `call(agent)`: either it returns, or it raises one of REFUSED and the agent's bytes
    (and its open episode) are as before."""
    before = agent.to_bytes()
    probe = agent.copy()
    try:
        call(agent)
    except REFUSED:
        assert agent.to_bytes() == before
        # The open episode (not in the bytes) goes on as the untouched copy's does.
        obs = np.full(WIDTH, 0.25)
        assert agent.step(0.5, obs, False) == probe.step(0.5, obs, False)
        assert agent.to_bytes() == probe.to_bytes()
        return False
    return True


# ---------------------------------------------------------------- properties


@given(obs=observations, mask=masks)
def test_act_greedy_and_q_values_return_or_refuse_without_change(obs, mask):
    agent = agent_with_a_node()
    refused_or_done(agent, lambda a: a.act(obs, mask))
    refused_or_done(agent, lambda a: a.greedy(obs, mask))
    refused_or_done(agent, lambda a: a.q_values(obs))
    refused_or_done(agent, lambda a: a.begin_episode(obs, mask))


@given(obs=observations, action=actions, reward=rewards, next_obs=observations, terminated=st.one_of(st.booleans(), numbers),
       mask=masks, next_action=st.one_of(st.none(), actions), decided_by=st.one_of(st.none(), st.integers(-3, 3)))
def test_learn_returns_or_refuses_without_change(obs, action, reward, next_obs, terminated, mask, next_action, decided_by):
    agent = agent_with_a_node()
    refused_or_done(agent, lambda a: a.learn(obs, action, reward, next_obs, terminated, mask, next_action, decided_by))


@given(reward=rewards, next_obs=observations, terminated=st.one_of(st.booleans(), numbers),
       truncated=st.one_of(st.booleans(), numbers), mask=masks)
def test_step_returns_or_refuses_without_change(reward, next_obs, terminated, truncated, mask):
    agent = agent_with_a_node()
    before = agent.to_bytes()
    probe = agent.copy()
    try:
        agent.step(reward, next_obs, terminated, truncated, mask)
    except REFUSED:
        assert agent.to_bytes() == before
        obs = np.full(WIDTH, 0.25)
        assert agent.step(0.5, obs, False) == probe.step(0.5, obs, False)


@given(preset=st.sampled_from(["default", "paper", "java-lineage", "knowledge", "nope"]), params=overrides(),
       width=st.one_of(st.none(), st.integers(-2, 40), st.integers(2**23, 2**80), floats),
       count=st.one_of(st.none(), st.integers(-2, 12), st.integers(2**23, 2**80)),
       seed=st.one_of(st.none(), st.integers(-(2**65), 2**65)))
def test_any_parameters_make_an_agent_or_a_clean_error_and_every_agent_saves_and_loads(preset, params, width, count, seed):
    kwargs = {k: v for k, v in (("state_width", width), ("actions", count), ("seed", seed)) if v is not None}
    try:
        agent = tdfalcon.TDFalcon(preset, **kwargs, **params)
    except REFUSED:
        return
    for json in (False, True):
        data = agent.to_bytes(json=json)
        assert tdfalcon.TDFalcon.from_bytes(data).to_bytes(json=json) == data


@given(channels=st.lists(st.one_of(st.integers(-2, 10), st.integers(2**23, 2**70), json_values,
                                   st.dictionaries(st.sampled_from(["width", "alpha", "beta", "gamma", "vigilance", "x"]),
                                                   json_values, max_size=5)),
                         max_size=5),
       inputs=st.lists(st.one_of(st.none(), arrays(3)), max_size=5))
def test_any_fusion_art_channels_and_inputs_work_or_refuse(channels, inputs):
    try:
        net = tdfalcon.FusionART(channels)
    except REFUSED:
        return
    before = net.to_json()
    try:
        net.predict(inputs)
    except REFUSED:
        pass
    assert net.to_json() == before
    assert tdfalcon.FusionART.from_json(before).to_json() == before


finite = st.floats(-1e6, 1e6)


@st.composite
def leaf_spaces(draw):
    kind = draw(st.sampled_from(["box", "discrete", "multibinary", "multidiscrete"]))
    if kind == "box":
        shape = draw(hnp.array_shapes(min_dims=1, max_dims=2, max_side=4))
        low = draw(st.one_of(finite, st.just(-math.inf)))
        above = draw(st.one_of(st.floats(1e-3, 1e6), st.just(math.inf)))
        high = above if math.isinf(low) else low + above
        return spaces.Box(low, high, shape, np.float64)
    if kind == "discrete":
        return spaces.Discrete(draw(st.integers(1, 6)), start=draw(st.integers(-5, 5)))
    if kind == "multibinary":
        return spaces.MultiBinary(draw(st.integers(1, 5)))
    return spaces.MultiDiscrete(draw(st.lists(st.integers(1, 4), min_size=1, max_size=4)))


any_space = st.recursive(
    leaf_spaces(),
    lambda children: st.one_of(
        st.lists(children, min_size=1, max_size=3).map(lambda parts: spaces.Tuple(parts)),
        st.dictionaries(st.text(max_size=6), children, min_size=1, max_size=3).map(spaces.Dict),
    ),
    max_leaves=6,
)


@given(space=any_space, seed=st.integers(0, 2**32 - 1))
def test_any_space_encodes_its_samples_into_the_unit_interval_or_is_refused(space, seed):
    try:
        encoder = tdfalcon.SpaceEncoder(space)
    except REFUSED:
        return
    space.seed(seed)
    x = encoder.encode(space.sample())
    assert x.shape == (encoder.width,) and x.dtype == np.float32
    assert np.all((x >= 0) & (x <= 1))
    schema = encoder.schema(["a", "b"])
    assert schema.state_width == encoder.width


@given(space=any_space, seed=st.integers(0, 2**32 - 1))
def test_the_native_encoder_gives_the_reference_s_bytes_on_any_space(space, seed):
    try:
        encoder = tdfalcon.SpaceEncoder(space)
    except REFUSED:
        return
    space.seed(seed)
    sample = space.sample()
    x, clipped = encoder.encode_counting(sample)
    y, native_clipped = encoder.native.encode(sample)
    assert y.tobytes() == x.tobytes() and native_clipped == clipped


@given(names=st.lists(st.text(max_size=6), min_size=1, max_size=4),
       values=st.lists(st.text(max_size=6), min_size=1, max_size=4),
       actions=st.lists(st.text(max_size=6), min_size=1, max_size=3),
       bounds=st.tuples(floats, floats))
def test_any_schema_declaration_is_a_schema_or_a_clean_error(names, values, actions, bounds):
    state = [(names[0], bounds), (f"c{len(names)}", values)] + [(n, None) for n in names[1:]]
    try:
        schema = tdfalcon.Schema(state, actions)
    except REFUSED:
        return
    assert tdfalcon.Schema.from_json(schema.to_json()) == schema


@given(params=overrides())
def test_sweep_cells_with_any_agent_settings_are_checked_without_a_crash(params):
    try:
        tdfalcon._tdfalcon.minefield_experiment({"agent": params})
    except REFUSED:
        pass


class Quiet(gym.Env):
    """Observations and rewards drawn by the test."""

    def __init__(self, steps):
        self.observation_space = spaces.Box(0.0, 1.0, (WIDTH,), np.float32)
        self.action_space = spaces.Discrete(ACTIONS)
        self._steps = list(steps)

    def reset(self, *, seed=None, options=None):
        return np.full(WIDTH, 0.5, np.float32), {}

    def step(self, action):
        obs, reward, terminated, mask = self._steps.pop(0) if self._steps else (np.full(WIDTH, 0.5), 0.0, True, None)
        info = {} if mask is None else {"action_mask": mask}
        return obs, reward, terminated, False, info


@given(steps=st.lists(st.tuples(observations, rewards, st.one_of(st.booleans(), numbers), masks), max_size=4),
       learn=st.booleans())
def test_run_episode_on_any_environment_output_finishes_or_refuses(steps, learn):
    agent = agent_with_a_node()
    try:
        agent.run_episode(Quiet(steps), 0, learn, 10)
    except REFUSED:
        pass
    assert agent.act(np.full(WIDTH, 0.5)) in range(ACTIONS)
