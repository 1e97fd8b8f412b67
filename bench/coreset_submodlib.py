"""crest_rl.coreset.facility_location against submodlib-py 0.0.3 on the same data (issue 13 §3):
the DDPG-S selection (2000 points, 768-d, sparse K = 128, lazy greedy, 64 picks) and a dense
one. Not a test. submodlib pulls numpy 2 and numba, so run it in a throwaway venv with the
crest_rl wheel installed beside it:

    python3.11 -m venv /tmp/smlvenv && /tmp/smlvenv/bin/pip install submodlib-py==0.0.3 target/wheels/crest_rl-*.whl
    /tmp/smlvenv/bin/python bench/coreset_submodlib.py [--reps 5] [--json]

Each figure is the median wall time [ms] over `--reps` selections on one thread, including
building the similarity matrix (submodlib builds it in the FacilityLocationFunction
constructor, with scikit-learn's NearestNeighbors in sparse mode). Both must pick the same
indices, or the script stops.
"""

import argparse
import contextlib
import json
import os
import time

os.environ.setdefault("RAYON_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from submodlib import FacilityLocationFunction  # noqa: E402

from crest_rl import coreset  # noqa: E402

CASES = [("DDPG-S: n 2000, d 768, sparse K 128, k 64", 2000, 768, 64, 128), ("dense: n 2000, d 64, k 64", 2000, 64, 64, None)]


@contextlib.contextmanager
def quiet():
    """submodlib's C++ prints a progress bar on both streams: silence the file descriptors."""
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved + [null]:
            os.close(fd)


def submodlib_select(x, k, nn):
    kw = {"mode": "sparse", "num_neighbors": nn} if nn else {"mode": "dense"}
    with quiet():
        obj = FacilityLocationFunction(n=len(x), data=x, metric="euclidean", **kw)
        sel = obj.maximize(budget=k, optimizer="LazyGreedy", stopIfZeroGain=False, stopIfNegativeGain=False, verbose=False)
    return [i for i, _ in sel]


def median_ms(f, reps):
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t)
    return 1e3 * float(np.median(times)), out


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    rows = []
    for name, n, d, k, nn in CASES:
        x = np.random.default_rng(0).normal(size=(n, d)).astype(np.float32)
        ours, (idx, _, _) = median_ms(lambda: coreset.facility_location(x, k, sparse_k=nn), a.reps)
        theirs, sidx = median_ms(lambda: submodlib_select(x, k, nn), a.reps)
        if idx.tolist() != sidx:
            raise SystemExit(f"{name}: the selections differ")
        rows.append({"case": name, "crest_rl_ms": ours, "submodlib_ms": theirs, "speedup": theirs / ours})
    if a.json:
        print(json.dumps(rows))
        return
    print("| case | crest_rl [ms] | submodlib 0.0.3 [ms] | ratio |")
    print("|---|---|---|---|")
    for r in rows:
        print(f"| {r['case']} | {r['crest_rl_ms']:.1f} | {r['submodlib_ms']:.1f} | {r['speedup']:.1f}× |")


if __name__ == "__main__":
    main()
