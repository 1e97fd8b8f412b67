"""crest_rl.coreset.facility_location against submodlib-py 0.0.3 on the same data: the same
indices and weights (fixtures from python/fixtures/submodlib_fixtures.py; issue 13 §3)."""

import json
import os

import numpy as np
import pytest

from crest_rl import coreset

FIXTURES = json.load(open(os.path.join(os.path.dirname(__file__), "fixtures", "submodlib.json")))


@pytest.mark.parametrize("case", FIXTURES["cases"], ids=lambda c: f"{c['mode']}-n{c['n']}-d{c['d']}-k{c['k']}")
def test_same_indices_and_weights_as_submodlib(case):
    x = np.random.default_rng(case["seed"]).normal(size=(case["n"], case["d"])).astype(np.float32)
    assert abs(float(x.astype(np.float64).sum()) - case["x_sum"]) < 1e-6, "the data differs from the fixture's"
    idx, w, gains = coreset.facility_location(x, case["k"], sparse_k=case["num_neighbors"])
    assert idx.tolist() == case["indices"]
    assert w.tolist() == case["weights"]
    # submodlib sums in double from float similarities; ours too, in another order.
    np.testing.assert_allclose(gains, case["gains"], rtol=1e-4)


def test_bad_input_is_a_value_error():
    x = np.zeros((10, 3), np.float32)
    with pytest.raises(ValueError, match="float32"):
        coreset.facility_location(x.astype(np.float64), 2)
    with pytest.raises(ValueError):
        coreset.facility_location(x, 11)
    with pytest.raises(ValueError):
        coreset.facility_location(np.full((10, 3), np.nan, np.float32), 2)
    with pytest.raises(ValueError, match="optimizer"):
        coreset.facility_location(x, 2, optimizer="greedy")
    # issue 27: 200,000 points needed a 160 GB matrix and aborted the interpreter.
    with pytest.raises(ValueError, match="at most 20000"):
        coreset.facility_location(np.zeros((200000, 1), np.float32), 2)


def test_stochastic_greedy_is_seeded():
    x = np.random.default_rng(9).normal(size=(400, 8)).astype(np.float32)
    a = coreset.facility_location(x, 10, optimizer="stochastic", epsilon=0.1, seed=3)
    b = coreset.facility_location(x, 10, optimizer="stochastic", epsilon=0.1, seed=3)
    assert a[0].tolist() == b[0].tolist()
    assert coreset.facility_location(x, 10, weights=False)[1].tolist() == [1.0] * 10


def test_bad_arguments_are_value_errors_naming_them():
    # issue 27: weights="bogus" selected silently, k=2.9 ran as 2, negative k / sparse_k were an
    # OverflowError from the native layer.
    x = np.random.default_rng(1).normal(size=(10, 3)).astype(np.float32)
    for kwargs, match in [
        ({"weights": "bogus"}, "weights must be one of"),
        ({"weights": None}, "weights must be one of"),
        ({"k": 2.9}, r"k must be an int in \[1, 10\]"),
        ({"k": True}, r"k must be an int in \[1, 10\]"),
        ({"k": -1}, r"k must be an int in \[1, 10\]"),
        ({"k": 0}, r"k must be an int in \[1, 10\]"),
        ({"sparse_k": -1}, "sparse_k must be an int ≥ 1"),
        ({"sparse_k": 2.5}, "sparse_k must be an int ≥ 1"),
        ({"metric": "cosine"}, "metric must be one of"),
        ({"kernel": "rbf"}, "kernel must be one of"),
        ({"kernel": "exp"}, "scale must be given with kernel='exp'"),
        ({"scale": 1.0}, "scale must be given with kernel='exp'"),
        ({"kernel": "exp", "scale": "1"}, "scale must be a real number"),
        ({"kernel": "exp", "scale": -1.0}, "kernel scale -1 is not finite and positive"),
        ({"optimizer": "stochastic", "epsilon": 1.5}, r"epsilon 1.5 is not in \(0, 1\)"),
        ({"epsilon": "x"}, "epsilon must be a real number"),
        ({"seed": -1}, r"seed must be an int in \[0, 18446744073709551615\]"),
        ({"seed": 2**64}, r"seed must be an int in \[0, 18446744073709551615\]"),
    ]:
        args = {"k": 2, **kwargs}
        k = args.pop("k")
        with pytest.raises(ValueError, match=match):
            coreset.facility_location(x, k, **args)
    for X, match in [(np.zeros((0, 3), np.float32), "between 1 and"), (np.zeros((4, 0), np.float32), "feature dimension"), ([[1.0], [2.0, 3.0]], "X must be"), (np.zeros(4, np.float32), "shape")]:
        with pytest.raises(ValueError, match=match):
            coreset.facility_location(X, 1)
    idx, w, _ = coreset.facility_location(x, np.int64(3), weights="raw", seed=np.uint64(2**64 - 1))
    assert len(idx) == 3 and w.sum() == 10


def test_a_sparse_k_beyond_n_is_the_same_selection_as_k_equal_n():
    # Fuzz finding (issue 27): sparse_k=2**64 leaked an OverflowError from the native layer.
    x = np.random.default_rng(2).normal(size=(30, 4)).astype(np.float32)
    ref = coreset.facility_location(x, 5, sparse_k=30)
    for big in [31, 10**6, 2**64, 2**100]:
        got = coreset.facility_location(x, 5, sparse_k=big)
        assert got[0].tolist() == ref[0].tolist() and got[1].tolist() == ref[1].tolist()


def greedy_reference(x, k):
    """Naive facility-location greedy in float64 with submodlib's kernel exp(-|x_i - x_j| / d)."""
    x = x.astype(np.float64)
    sq = (x * x).sum(1)
    dist = np.sqrt(np.maximum(sq[:, None] + sq[None, :] - 2 * x @ x.T, 0))
    sim = np.exp(-dist / x.shape[1])
    best, picked = np.zeros(len(x)), []
    for _ in range(k):
        gains = np.maximum(sim, best[:, None]).sum(0) - best.sum()
        gains[picked] = -1
        j = int(np.argmax(gains))
        picked.append(j)
        best = np.maximum(best, sim[:, j])
    return picked


@pytest.mark.parametrize("n", [48, 96, 432, 2976])
def test_a_multiple_of_48_rows_selects_as_other_sizes(n):
    # Fuzz finding (issue 27): every n that is a multiple of 48 raised a PanicException on
    # AVX-512 (an off-by-one assert on the Gram kernel's last full 8 × 48 tile).
    x = np.random.default_rng(n).normal(size=(n, 6)).astype(np.float32)
    for sparse_k in (None, 16):
        idx, w, gains = coreset.facility_location(x, 6, sparse_k=sparse_k)
        assert len(set(idx.tolist())) == 6 and (w >= 1).all() and np.isfinite(gains).all()
    assert coreset.facility_location(x, 6)[0].tolist() == greedy_reference(x, 6)


def test_entries_too_large_for_float32_distances_are_a_value_error():
    # Fuzz finding (issue 27): entries near 1e19 overflowed the squared distances, so the gains
    # came back infinite. Entries a little smaller still select normally.
    x = np.array([[3.4558420e18, 8.2161815e18], [3.3043708e18, -1.3031572e19]], np.float32)
    for kernel in ["submodlib", "craig"]:
        with pytest.raises(ValueError, match="entries are too large"):
            coreset.facility_location(x, 1, kernel=kernel)
    idx, w, gains = coreset.facility_location(x / np.float32(1e5), 1, kernel="craig")
    assert len(idx) == 1 and np.isfinite(gains).all() and w.sum() >= 1
