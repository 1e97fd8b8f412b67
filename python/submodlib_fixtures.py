"""Writes crates/py/tests/fixtures/submodlib.json: submodlib's facility-location selections
(indices, marginal gains) and CREST's cluster weights on seeded data, for the crest_rl.coreset
test to compare against.

submodlib-py 0.0.3 pulls numpy 2, numba and scikit-learn, which the test venv does not pin, so
run this in a throwaway venv (not committed), e.g.:

    python3.11 -m venv /tmp/smlvenv && /tmp/smlvenv/bin/pip install submodlib-py==0.0.3
    /tmp/smlvenv/bin/python python/submodlib_fixtures.py

The data: numpy's PCG64 `default_rng(seed).normal(size=(n, d)).astype(float32)`, which is the
same in every numpy version since 1.17, so the test regenerates it instead of storing it.
"""

import json
import os
import sys

import numpy as np
import submodlib
from submodlib import FacilityLocationFunction

CASES = [
    # (seed, n, d, k, mode, num_neighbors)
    (0, 60, 4, 5, "dense", None),
    (1, 300, 16, 20, "dense", None),
    (2, 300, 16, 20, "sparse", 32),
    (3, 500, 8, 64, "sparse", 128),
    (4, 200, 768, 16, "sparse", 128),
]


def crest_weights(sijs, order):
    """CREST's `faciliy_location_order` weights (docs/coreset-selection.md#weights)."""
    s = sijs.toarray() if hasattr(sijs, "toarray") else np.asarray(sijs)
    sub = s[:, order]
    w = np.zeros(len(order))
    for i in range(s.shape[0]):
        if sub[i].max() <= 0:
            continue
        w[int(np.argmax(sub[i]))] += 1
    w[w == 0] = 1
    return w


def main():
    out = {"submodlib": submodlib.__version__, "numpy": np.__version__, "cases": []}
    for seed, n, d, k, mode, nn in CASES:
        x = np.random.default_rng(seed).normal(size=(n, d)).astype(np.float32)
        kw = {"num_neighbors": nn} if mode == "sparse" else {}
        obj = FacilityLocationFunction(n=n, mode=mode, data=x, metric="euclidean", **kw)
        sel = obj.maximize(budget=k, optimizer="LazyGreedy", stopIfZeroGain=False, stopIfNegativeGain=False, verbose=False)
        order = [int(i) for i, _ in sel]
        out["cases"].append(
            {
                "seed": seed,
                "n": n,
                "d": d,
                "k": k,
                "mode": mode,
                "num_neighbors": nn,
                "x_sum": float(x.astype(np.float64).sum()),
                "indices": order,
                "gains": [float(g) for _, g in sel],
                "weights": crest_weights(obj.sijs, order).tolist(),
            }
        )
    path = os.path.join(os.path.dirname(__file__), "..", "crates", "py", "tests", "fixtures", "submodlib.json")
    with open(path, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")
    print(f"wrote {len(out['cases'])} cases to {path}", file=sys.stderr)


if __name__ == "__main__":
    main()
