"""FusionART: construction, learning and prediction on one sample or a batch, read-outs."""

import copy
import pickle

import numpy as np
import pytest

import tdfalcon

X1 = np.array([0.1, 0.9, 1.0, 0.0])
X2 = np.array([0.8, 0.2, 0.0, 1.0])
A = np.array([1.0, 0.0])
B = np.array([0.0, 1.0])


def network(**kwargs):
    params = dict(widths=[4, 2], alpha=0.1, gamma=[0.5, 0.5], vigilance=[0.8, 0.0])
    params.update(kwargs)
    return tdfalcon.FusionART(**params)


def test_two_ways_to_give_channels_agree():
    by_keyword = network()
    by_dicts = tdfalcon.FusionART(
        [
            {"width": 4, "alpha": 0.1, "gamma": 0.5, "vigilance": 0.8},
            {"width": 2, "gamma": 0.5},
        ]
    )
    assert by_keyword.params == by_dicts.params
    assert by_keyword.params["channels"][0] == {
        "width": 4,
        "alpha": 0.1,
        "beta": 1.0,
        "gamma": 0.5,
        "vigilance": 0.8,
    }


def test_defaults_share_gamma_equally():
    net = tdfalcon.FusionART(widths=[3, 3, 2])
    gammas = [c["gamma"] for c in net.params["channels"]]
    assert gammas == pytest.approx([1 / 3] * 3)
    assert net.widths == [3, 3, 2] and net.channel_count == 3 and net.node_count == 0


def test_learn_commits_then_resonates():
    net = network()
    assert net.learn([X1, A]) == 0
    assert net.learn([X2, B]) == 1  # state match 0.3 / 2 < 0.8: a new node
    assert net.learn([X1, A]) == 0
    assert net.node_count == 2
    np.testing.assert_array_equal(net.weights(0, 0), X1.astype(np.float32))
    np.testing.assert_array_equal(net.weights(1, 1), B.astype(np.float32))
    np.testing.assert_array_equal(net.weights(-1, 1), B.astype(np.float32))


def test_choice_values_by_hand():
    net = network()
    net.learn([X1, A])
    net.learn([X2, B])
    # T_j = Σ γ_k |x ∧ w| / (α + |w|), state channel only:
    # node 0: 0.5 * 2 / 2.1; node 1: 0.5 * (0.1 + 0.2 + 0 + 0) / 2.1.
    t = net.choice_values([X1, None])
    np.testing.assert_allclose(t, [0.5 * 2 / 2.1, 0.5 * 0.3 / 2.1], rtol=1e-6)
    assert t.dtype == np.float32


def test_predict_single_and_batch():
    net = network()
    net.learn([X1, A])
    net.learn([X2, B])
    assert net.predict([X1, None]) == 0
    assert net.predict([X2, None]) == 1
    # State matches 1.1 / 2 and 1.2 / 2, both below 0.8; without vigilance node 1 wins
    # (choice 0.5 * 1.2 / 2.1 against 0.5 * 1.1 / 2.1).
    assert net.predict([np.array([0.5, 0.5, 0.5, 0.5]), None]) is None
    assert net.predict([np.array([0.5, 0.5, 0.5, 0.5]), None], vigilance=[0.0, 0.0]) == 1
    batch = np.stack([X1, X2, np.full(4, 0.5)])
    assert net.predict([batch, None]) == [0, 1, None]
    values = net.choice_values([batch, None])
    assert values.shape == (3, 2)
    np.testing.assert_array_equal(values[1], net.choice_values([X2, None]))


def test_batch_learning_equals_sample_by_sample():
    rng = np.random.default_rng(3)
    xs = rng.random((40, 4))
    ys = np.eye(2)[rng.integers(0, 2, 40)]
    one = network()
    nodes_one = [one.learn([x, y]) for x, y in zip(xs, ys)]
    batch = network()
    nodes_batch = batch.learn([xs, ys])
    assert nodes_batch.dtype == np.int64
    assert list(nodes_batch) == nodes_one
    for k in range(2):
        np.testing.assert_array_equal(one.weights_array(k), batch.weights_array(k))


def test_readout_and_match_values():
    net = network()
    net.learn([X1, A])
    np.testing.assert_array_equal(net.readout(0, 1), A.astype(np.float32))
    np.testing.assert_allclose(net.readout(0, 0, np.full(4, 0.5)), [0.1, 0.5, 0.5, 0.0], rtol=1e-6)
    m = net.match_values(0, [X2, None])
    assert m[0] == pytest.approx(0.15) and m[1] is None


def test_float32_float64_and_lists_are_the_same_input():
    a, b, c = network(), network(), network()
    a.learn([X1, A])
    b.learn([X1.astype(np.float32), A.astype(np.float32)])
    c.learn([list(X1), [1, 0]])
    np.testing.assert_array_equal(a.weights_array(0), b.weights_array(0))
    np.testing.assert_array_equal(a.weights_array(0), c.weights_array(0))


def test_slow_learning_and_commit():
    net = network(beta=[0.5, 1.0], vigilance=[0.0, 0.0])
    net.commit([np.ones(4), None])
    net.learn([X1, A])
    np.testing.assert_allclose(net.weights(0, 0), (1 + X1) / 2, rtol=1e-6)
    np.testing.assert_array_equal(net.weights(0, 1), A)


def test_copy_pickle_and_json_round_trip():
    net = network()
    net.learn([np.stack([X1, X2]), np.stack([A, B])])
    for other in [copy.copy(net), copy.deepcopy(net), pickle.loads(pickle.dumps(net)),
                  tdfalcon.FusionART.from_json(net.to_json())]:
        assert other.params == net.params
        for k in range(2):
            np.testing.assert_array_equal(other.weights_array(k), net.weights_array(k))
    clone = net.copy()
    clone.learn([np.full(4, 0.5), A], vigilance=[1.0, 1.0])
    assert clone.node_count == net.node_count + 1


def test_learning_an_input_without_channels_is_an_error():
    net = tdfalcon.FusionART(widths=[2, 2])
    with pytest.raises(ValueError, match="leaves out every channel"):
        net.learn([None, None])
    assert net.node_count == 0


def test_complement_code_and_fuzzy_art_without_match_tracking():
    x = tdfalcon.complement_code([0.25, 1.0])
    np.testing.assert_array_equal(x, np.array([0.25, 1.0, 0.75, 0.0], dtype=np.float32))
    # a = (0.5, 0.5, 0.5, 0.5), b = (0.1, 0.1, 0.9, 0.9): |b ∧ a| / |b| = 1.2 / 2 = 0.6 < 0.9,
    # so b gets a node of its own, and a comes back to node 0 (match 1), either way.
    # (scripts/fuzzy_art_vs_artlib.py compares match_tracking=False with AdaptiveResonanceLib.)
    a = tdfalcon.complement_code([0.5, 0.5])
    b = tdfalcon.complement_code([0.1, 0.1])
    for tracking in (True, False):
        net = tdfalcon.FusionART(widths=[4], vigilance=[0.9])
        assert net.learn([a], match_tracking=tracking) == 0
        assert net.learn([b], match_tracking=tracking) == 1
        assert net.learn([a], match_tracking=tracking) == 0
