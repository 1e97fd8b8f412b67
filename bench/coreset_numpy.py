"""Straightforward numpy version of one DDPG-S coreset selection, to compare with
`crest-rl bench coreset` (same data with `--dump PATH`, then `--features PATH` here).

Same recipe as crates/coreset (docs/coreset-selection.md#selection, #weights): n = 2000 points
in 768-d, budget k = 64, plain Euclidean distances through a matmul (‖x‖² + ‖y‖² − 2xᵀy,
clamped at 0), submodlib's kernel exp(−d/D) with D = dim, kNN sparsification (each row keeps
itself and its K − 1 = 127 nearest others), facility location maximised by lazy greedy (heapq
of stale upper bounds; ties to the smaller index) or naive greedy, then raw cluster-count
weights.

Setup and run (OpenBLAS threading left as it is):

    python3 -m venv /tmp/npvenv && /tmp/npvenv/bin/pip install numpy
    /tmp/npvenv/bin/python bench/coreset_numpy.py [--features /tmp/feat.f32] [--runs 10]

`--features PATH` reads raw little-endian f32 written by `crest-rl bench coreset --dump PATH` (same data
as the Rust run, so the selected indices can be compared); otherwise it draws the same kind of
synthetic data (40 Gaussian clusters, docs/coreset-selection.md#cost). Prints one JSON line with the median time.
"""

import argparse
import heapq
import json
import time

import numpy as np


def select(x, k, num_neighbors=128, optimizer="lazy"):
    n, dim = x.shape
    sq_norms = np.einsum("ij,ij->i", x, x)
    sq = sq_norms[:, None] + sq_norms[None, :] - 2.0 * (x @ x.T)
    np.maximum(sq, 0.0, out=sq)
    np.fill_diagonal(sq, 0.0)
    d = np.sqrt(sq)
    s = np.exp(-d / dim)

    # kNN sparsification: row i keeps itself and its K - 1 nearest others.
    kk = min(num_neighbors, n)
    d_self_first = d.copy()
    np.fill_diagonal(d_self_first, -1.0)
    keep = np.argpartition(d_self_first, kk - 1, axis=1)[:, :kk]
    sparse = np.zeros_like(s)
    rows = np.repeat(np.arange(n), kk)
    sparse[rows, keep.ravel()] = s[rows, keep.ravel()]

    # Column j of `sparse` as a contiguous row: gain(j) = sum_i max(0, s_ij - b_i).
    cols = np.ascontiguousarray(sparse.T)
    best = np.zeros(n, dtype=sparse.dtype)
    order = []
    evaluations = 0
    if optimizer == "naive":
        chosen = np.zeros(n, dtype=bool)
        for _ in range(k):
            gains = np.maximum(cols - best[None, :], 0.0).sum(axis=1)
            gains[chosen] = -np.inf
            evaluations += n - len(order)
            j = int(np.argmax(gains))
            chosen[j] = True
            order.append(j)
            np.maximum(best, cols[j], out=best)
    else:
        gains = cols.sum(axis=1)
        evaluations = n
        # Max-heap via negated gains; ties go to the smaller index. Entries: (-gain, j, round).
        heap = [(-float(g), j, 0) for j, g in enumerate(gains)]
        heapq.heapify(heap)
        for r in range(k):
            while True:
                neg, j, fresh = heapq.heappop(heap)
                if fresh == r:
                    order.append(j)
                    np.maximum(best, cols[j], out=best)
                    break
                g = float(np.maximum(cols[j] - best, 0.0).sum())
                evaluations += 1
                heapq.heappush(heap, (-g, j, r))

    # Raw cluster-count weights: each point to its most similar selected element (first on
    # ties), skipping points with no positive similarity; zero counts become 1.
    sub = sparse[:, order]
    assign = np.argmax(sub, axis=1)
    covered = sub[np.arange(n), assign] > 0
    weights = np.bincount(assign[covered], minlength=len(order)).astype(np.float32)
    weights[weights == 0] = 1.0
    return order, weights, float(best.sum()), evaluations


def synthetic(n, dim, seed=0):
    rng = np.random.default_rng(seed)
    centres = rng.standard_normal((40, dim)).astype(np.float32)
    labels = rng.integers(0, 40, size=n)
    return (centres[labels] + 0.5 * rng.standard_normal((n, dim))).astype(np.float32)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--dim", type=int, default=768)
    ap.add_argument("--k", type=int, default=64)
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--optimizer", choices=["lazy", "naive"], default="lazy")
    ap.add_argument("--features", help="raw little-endian f32 file (n x dim), from crest-rl bench coreset --dump")
    args = ap.parse_args()

    if args.features:
        x = np.fromfile(args.features, dtype="<f4").reshape(args.n, args.dim)
    else:
        x = synthetic(args.n, args.dim)

    select(x, args.k, optimizer=args.optimizer)  # warm-up
    times = []
    for _ in range(args.runs):
        t = time.perf_counter()
        order, weights, gain, evaluations = select(x, args.k, optimizer=args.optimizer)
        times.append((time.perf_counter() - t) * 1e3)
    print(json.dumps({
        "median_ms": round(float(np.median(times)), 3),
        "min_ms": round(float(np.min(times)), 3),
        "runs": args.runs,
        "n": args.n, "dim": args.dim, "k": args.k,
        "optimizer": args.optimizer,
        "evaluations": evaluations,
        "gain": round(gain, 6),
        "weight_sum": float(weights.sum()),
        "indices": [int(i) for i in order],
        "weights": [float(w) for w in weights],
        "numpy": np.__version__,
    }))


if __name__ == "__main__":
    main()
