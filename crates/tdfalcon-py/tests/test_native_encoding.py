"""The native encoder gives the bytes of the Python reference (`SpaceEncoder.encode_counting`),
and the same errors, on every space kind; one row of a batch is the observation alone."""

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.vector.utils import batch_space

import tdfalcon
from tdfalcon.spaces import SpaceEncoder

from test_spaces import SPACES


def outcome(f, *args):
    """`("ok", bytes, clipped)` or `("error", type, message)` of `f(*args)`."""
    try:
        x, clipped = f(*args)
    except (ValueError, TypeError, IndexError, KeyError, OverflowError) as e:
        return ("error", type(e), str(e))
    return ("ok", np.asarray(x).astype(np.float32).tobytes(), int(clipped))


def assert_same(enc, obs):
    reference = outcome(enc.encode_counting, obs)
    native = outcome(enc.native.encode, obs)
    if reference[0] == "error" and reference[2].startswith("operands could not be broadcast"):
        # The reference lets numpy's broadcasting fail; the native encoder names the space.
        assert native[:2] == reference[:2] and "is not in the space of" in native[2]
    else:
        assert native == reference, (obs, native, reference)
    return reference


def odd_forms(value):
    """The same observation as other Python / numpy forms an environment may return."""
    forms = [value]
    if isinstance(value, np.ndarray):
        forms += [value.astype(np.float64), value.astype(np.float32), value.tolist(), np.asfortranarray(value)]
        if value.size > 1:
            forms.append(np.repeat(value.reshape(-1), 2)[::2].reshape(value.shape))  # strided view
            forms.append(value.reshape(-1)[::-1].copy()[::-1].reshape(value.shape))  # negative strides
        forms.append(value.astype(np.float64).byteswap().view(value.astype(np.float64).dtype.newbyteorder()))
    elif isinstance(value, (int, np.integer)):
        forms += [int(value), np.int64(value), np.int32(value), np.array(value), np.array([value])]
    return forms


@pytest.mark.parametrize("key", sorted(SPACES))
def test_samples_in_any_form_encode_to_the_reference_bytes(key):
    space = SPACES[key]
    space.seed(3)
    enc = SpaceEncoder(space)
    for _ in range(200):
        sample = space.sample()
        assert assert_same(enc, sample)[0] == "ok"
        if not isinstance(sample, (tuple, dict)):
            for form in odd_forms(sample):
                assert_same(enc, form)


def test_box_values_out_of_bounds_infinite_and_nan_are_clipped_or_refused_as_the_reference():
    enc = SpaceEncoder(SPACES["box"])
    cases = [
        np.array([-1.0, 0.0, -5.0]), np.array([1.0, 10.0, 5.0]),  # the bounds themselves
        np.array([-3.0, 11.0, 0.1]), np.array([np.inf, -np.inf, 0.0]),  # clipped (counted)
        np.array([0.3, np.nan, 0.2]), np.array([np.nan, np.nan, 0.0]),  # NaN names the first
        np.array([0.1, 0.2]), np.zeros(4), np.zeros((1, 3)), 0.5, "abc", [0.1, "x", 0.2],
        np.array([1 + 2j, 0, 0]), None, np.array([1e308, -1e308, 1e-320]),
    ]
    results = [assert_same(enc, c) for c in cases]
    assert results[2][2] == 2 and results[3][2] == 2
    assert "`x1` is NaN" in results[4][2] and "`x0` is NaN" in results[5][2]
    assert "has 2 elements, expected 3" in results[6][2]


def test_discrete_values_outside_the_space_and_of_other_types_are_refused_as_the_reference():
    for key in ("discrete", "discrete_start", "multidiscrete"):
        enc = SpaceEncoder(SPACES[key])
        for case in [-2, -1, 0, 2, 3, 5, 2**40, 2**70, 2.0, 2.7, "1", True, np.array([1, 1]), [0, 1, 3], [2, 1, 3],
                     np.array([0, 1, 0], dtype=np.uint8), None]:
            assert_same(enc, case)


def test_binary_values_that_are_not_zero_or_one_are_refused_as_the_reference():
    enc = SpaceEncoder(SPACES["multibinary"])
    for case in [np.array([0, 1, 1, 0], dtype=np.int8), np.array([0.0, 1.0, -0.0, 1.0]), [0, 1, 2, 0],
                 [0, 1, np.nan, 0], [0, 1], np.ones(5), "0101", np.array([True, False, True, True])]:
        assert_same(enc, case)


def test_containers_with_missing_or_wrong_parts_are_refused_as_the_reference():
    tup = SpaceEncoder(SPACES["tuple"])
    good = SPACES["tuple"].sample()
    for case in [good, good[:2], (good[0], np.array([0.5, np.nan]), good[2]), (5, good[1], good[2]), list(good)]:
        assert_same(tup, case)
    dic = SpaceEncoder(SPACES["dict"])
    good = SPACES["dict"].sample()
    broken = dict(good)
    del broken["gear"]
    for case in [good, broken, {**good, "position": np.array([2.0])}, {**good, "gear": 7}]:
        assert_same(dic, case)


def test_user_bounds_and_names_reach_the_native_encoder():
    env = gym.make("CartPole-v1")
    enc = SpaceEncoder(env.observation_space, names=["Cart", "Vel", "Angle", "Spin"],
                       bounds={"Cart": (-2.4, 2.4), "Vel": (-3.0, 3.0), "Angle": (-0.21, 0.21), "Spin": (-3.5, 3.5)})
    obs, _ = env.reset(seed=0)
    for _ in range(500):
        assert_same(enc, obs)
        obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            obs, _ = env.reset()


@pytest.mark.parametrize("key", sorted(SPACES))
def test_each_row_of_a_batch_encodes_as_the_observation_alone(key):
    space = SPACES[key]
    n = 5
    batched = batch_space(space, n)
    batched.seed(11)
    enc = SpaceEncoder(space)
    for _ in range(30):
        batch = batched.sample()
        states, clipped = enc.native.encode_batch(batch, n)
        assert states.shape == (n, enc.width) and states.dtype == np.float32
        if isinstance(batch, np.ndarray):  # the batch reversed along its copies, as a view
            flipped = batch[::-1].copy()[::-1]
            assert enc.native.encode_batch(flipped, n)[0].tobytes() == states.tobytes()
        for i in range(n):
            row = gym.vector.utils.iterate(batched, batch)
            one = list(row)[i]
            x, c = enc.encode_counting(one)
            assert states[i].tobytes() == x.tobytes() and clipped[i] == c


def test_a_batch_without_a_row_per_copy_is_refused_naming_the_copy():
    enc = SpaceEncoder(SPACES["box"])
    with pytest.raises(ValueError, match=r"copy 0: observation part \(the observation\) has no row per copy"):
        enc.native.encode_batch(np.zeros((3, 3)), 4)
    with pytest.raises(ValueError, match=r"copy 2: observation value of `x0` is NaN"):
        enc.native.encode_batch(np.array([[0, 0, 0], [0, 0, 0], [np.nan, 0, 0]]), 3)


def test_the_wrapper_encodes_natively_and_the_encoder_pickles():
    env = tdfalcon.FalconObservation(gym.make("FrozenLake-v1"))
    obs, _ = env.reset(seed=0)
    assert obs.tobytes() == env.encoder.encode(0).tobytes()
    for enc in (pickle.loads(pickle.dumps(env.encoder.native)), copy.deepcopy(env.encoder.native)):
        assert enc.encode(3)[0].tobytes() == env.encoder.encode(3).tobytes()
