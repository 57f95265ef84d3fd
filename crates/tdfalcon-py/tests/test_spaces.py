"""Encoders from Gymnasium spaces and the observation wrapper, on real environments."""

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env

import tdfalcon
from tdfalcon.spaces import SpaceEncoder

SPACES = {
    "box": spaces.Box(low=np.array([-1.0, 0.0, -5.0]), high=np.array([1.0, 10.0, 5.0]), dtype=np.float32),
    "box2d": spaces.Box(-2.0, 3.0, (2, 2), np.float64),
    "discrete": spaces.Discrete(5),
    "discrete_start": spaces.Discrete(3, start=-1),
    "multibinary": spaces.MultiBinary(4),
    "multidiscrete": spaces.MultiDiscrete([3, 2, 4]),
    "tuple": spaces.Tuple((spaces.Discrete(2), spaces.Box(0.0, 1.0, (2,)), spaces.MultiBinary(2))),
    "dict": spaces.Dict(
        {
            "position": spaces.Box(-1.0, 1.0, (1,)),
            "gear": spaces.Discrete(3),
            "lights": spaces.MultiDiscrete([2, 3]),
            "inner": spaces.Tuple((spaces.Discrete(2), spaces.MultiBinary(1))),
        }
    ),
}


def pair_slots(enc):
    """(start, width, kind) of every attribute's slot in the state vector."""
    slots, offset = [], 0
    for name, spec in enc.attributes:
        width = len(spec) if isinstance(spec, list) else 2
        slots.append((offset, width, "categorical" if isinstance(spec, list) else "numeric"))
        offset += width
    return slots


@pytest.mark.parametrize("key", sorted(SPACES))
def test_every_sampled_value_encodes_into_the_unit_interval_complement_coded(key):
    space = SPACES[key]
    space.seed(7)
    enc = SpaceEncoder(space)
    slots = pair_slots(enc)
    assert sum(w for _, w, _ in slots) == enc.width
    schema = enc.schema(["A", "B"])
    assert schema.state_width == enc.width
    for _ in range(300):
        x = enc.encode(space.sample())
        assert x.dtype == np.float32 and x.shape == (enc.width,)
        assert ((0.0 <= x) & (x <= 1.0)).all()
        for start, width, kind in slots:
            part = x[start : start + width]
            if kind == "numeric":
                assert part[0] + part[1] == pytest.approx(1.0, abs=1e-6)
            else:
                assert sorted(part.tolist()) == [0.0] * (width - 1) + [1.0]


def test_box_values_outside_the_bounds_are_clipped_and_counted():
    enc = SpaceEncoder(spaces.Box(-np.inf, np.inf, (2,)), names=["Speed", "Angle"], bounds={"Speed": (0, 10), "Angle": (-1, 1)})
    x, clipped = enc.encode_counting(np.array([12.0, -0.5]))
    np.testing.assert_allclose(x, [1.0, 0.0, 0.25, 0.75])
    assert clipped == 1
    x, clipped = enc.encode_counting(np.array([-3.0, 5.0]))
    np.testing.assert_allclose(x, [0.0, 1.0, 1.0, 0.0])
    assert clipped == 2
    with pytest.raises(ValueError, match="Speed` is NaN"):
        enc.encode(np.array([np.nan, 0.0]))


def test_python_encoding_matches_the_rust_schema():
    enc = SpaceEncoder(SPACES["box"], names=["A", "B", "C"])
    schema = enc.schema(["Go"])
    rng = np.random.default_rng(0)
    for _ in range(200):
        v = SPACES["box"].low + rng.random(3) * (SPACES["box"].high - SPACES["box"].low)
        v = v.astype(np.float32)
        np.testing.assert_allclose(enc.encode(v), schema.encode(v.tolist()), atol=1e-6)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(space=spaces.Box(-np.inf, 1.0, (1,))), r"`x0` has bounds \[-inf, 1.0\] in the space"),
        (dict(space=spaces.Box(-1.0, 1.0, (1,)), bounds={"x0": (2.0, 1.0)}), "needs low < high"),
        (dict(space=spaces.Box(-1.0, 1.0, (1,)), bounds={"x0": (0.0, float("nan"))}), "x0"),
        (dict(space=spaces.Box(-1.0, 1.0, (1,)), bounds={"nope": (0.0, 1.0)}), "not Box attributes"),
        (dict(space=spaces.Box(-1.0, 1.0, (2,)), names=["A"]), "has 2 attributes"),
        (dict(space=spaces.Box(-1.0, 1.0, (1,)), names=["1A"]), "not a valid name"),
        (dict(space=spaces.Discrete(2), values={"s": ["One"]}), "has 2 values"),
    ],
)
def test_bad_bounds_and_names_are_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SpaceEncoder(**kwargs)


def test_unsupported_space_is_a_type_error():
    with pytest.raises(TypeError, match="cannot encode a Text space"):
        SpaceEncoder(spaces.Text(5))


def cartpole():
    return tdfalcon.FalconObservation(
        gym.make("CartPole-v1"),
        names=["CartPosition", "CartVelocity", "PoleAngle", "PoleAngularVelocity"],
        bounds={"CartVelocity": (-3.0, 3.0), "PoleAngularVelocity": (-3.5, 3.5)},
        actions=["Left", "Right"],
        action_name="Push",
    )


@pytest.mark.parametrize("make", [cartpole, lambda: tdfalcon.FalconObservation(gym.make("FrozenLake-v1"))])
def test_wrapped_env_passes_check_env(make):
    env = make()
    check_env(env.unwrapped, skip_render_check=True)
    check_env(env, skip_render_check=True)


def test_wrapper_schema_names_and_generated_names():
    env = cartpole()
    assert env.schema.names == ["CartPosition", "CartVelocity", "PoleAngle", "PoleAngularVelocity"]
    assert env.schema.actions == ["Left", "Right"]
    lake = tdfalcon.FalconObservation(gym.make("FrozenLake-v1"))
    assert lake.schema.names == ["s"] and lake.schema.state_attributes[0]["values"][:2] == ["v0", "v1"]
    assert lake.schema.actions == ["v0", "v1", "v2", "v3"]


def test_action_mask_is_passed_on_as_bools():
    env = tdfalcon.FalconObservation(gym.make("Taxi-v4"))
    obs, info = env.reset(seed=0)
    assert info["action_mask"].dtype == bool and info["action_mask"].shape == (6,)
    assert obs.shape == (500,)
    _, _, _, _, info = env.step(int(np.flatnonzero(info["action_mask"])[0]))
    assert info["action_mask"].dtype == bool


def test_wrapped_env_pickles_and_goes_on_identically():
    env = cartpole()
    env.reset(seed=5)
    twin = pickle.loads(pickle.dumps(env))
    assert twin.schema == env.schema
    for action in [0, 1, 1, 0, 1]:
        a = env.step(action)
        b = twin.step(action)
        np.testing.assert_array_equal(a[0], b[0])


def test_generated_names_inside_tuple_and_dict():
    # Gymnasium's Dict orders its keys.
    assert SpaceEncoder(SPACES["dict"]).names == [
        "gear", "inner_t0", "inner_t1_b0", "lights_d0", "lights_d1", "position",
    ]
    assert SpaceEncoder(SPACES["tuple"]).names == ["t0", "t1_x0", "t1_x1", "t2_b0", "t2_b1"]
    assert SpaceEncoder(SPACES["discrete_start"]).attributes == [("s", ["vm1", "v0", "v1"])]
