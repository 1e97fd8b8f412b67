"""Facility-location coreset selection (crest-coreset, in Rust, with the GIL released)."""

import numpy as np

from . import _native


def facility_location(X, k, metric="euclidean", sparse_k=None, optimizer="lazy", weights=True, *, kernel="submodlib", scale=None, epsilon=0.01, seed=0):
    """Selects ``k`` rows of ``X`` (float32, shape (n, d)) maximising facility location.

    The similarity of rows i, j is submodlib's ``euclidean_similarity``, ``exp(-|x_i - x_j| / d)``
    (``kernel="submodlib"``, as CREST and the DDPG-S code), ``exp(-|x_i - x_j| / scale)``
    (``kernel="exp"``) or CRAIG's ``max d - d`` (``kernel="craig"``). ``sparse_k=K`` keeps each
    row's K most similar rows (submodlib's sparse mode, DDPG-S's K = 128); ``None`` is dense.
    ``optimizer``: ``"lazy"`` (submodlib's ``LazyGreedy``), ``"naive"`` or ``"stochastic"``
    (with ``epsilon``; ``seed`` seeds its sampling).

    Returns ``(indices, weights, gains)``: the selected rows in selection order, each one's
    weight (the number of rows it is the most similar selected row to, as CREST; ``weights=False``
    gives ones, ``weights="mean_one"`` normalises to mean 1) and its marginal gain.
    """
    if metric != "euclidean":
        raise ValueError(f"metric must be 'euclidean', got {metric!r}")
    X = np.asarray(X)
    if X.ndim != 2:
        raise ValueError(f"X must have shape (n, d), got {X.shape}")
    if X.dtype != np.float32:
        raise ValueError(f"X must be float32, got {X.dtype} (use X.astype(np.float32))")
    X = np.ascontiguousarray(X)
    mode = "mean_one" if weights == "mean_one" else "raw"
    idx, w, gains = _native.facility_location(X, int(k), kernel, scale, sparse_k, optimizer, float(epsilon), mode, int(seed))
    w = np.asarray(w, np.float32) if weights is not False else np.ones(len(idx), np.float32)
    return np.asarray(idx, np.int64), w, np.asarray(gains, np.float64)
