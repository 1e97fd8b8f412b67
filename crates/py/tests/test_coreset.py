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
