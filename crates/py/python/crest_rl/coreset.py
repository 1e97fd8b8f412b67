"""Facility-location coreset selection (crest-coreset, in Rust, with the GIL released)."""

import math

import numpy as np

from . import _args, _native

#: The most rows one selection takes (the dense similarity matrix is n² floats).
MAX_ROWS = 20000

#: The largest d · max|x|² a selection takes, far inside float32's range (3.4e38), so that
#: squared distances (at most 4 d · max|x|²) and the sums of similarities stay finite.
MAX_SQUARED_SCALE = 1e30


def facility_location(X, k, metric="euclidean", sparse_k=None, optimizer="lazy", weights=True, *, kernel="submodlib", scale=None, epsilon=0.01, seed=0):
    """Selects ``k`` rows of ``X`` (float32, shape (n, d)) maximising facility location.

    The similarity of rows i, j is submodlib's ``euclidean_similarity``, ``exp(-|x_i - x_j| / d)``
    (``kernel="submodlib"``, as CREST and the DDPG-S code), ``exp(-|x_i - x_j| / scale)``
    (``kernel="exp"``) or CRAIG's ``max d - d`` (``kernel="craig"``). ``sparse_k=K`` keeps each
    row's K most similar rows (submodlib's sparse mode, DDPG-S's K = 128); ``None`` is dense.
    ``optimizer``: ``"lazy"`` (submodlib's ``LazyGreedy``), ``"naive"`` or ``"stochastic"``
    (with ``epsilon``; ``seed`` seeds its sampling).

    Returns ``(indices, weights, gains)``: the ``k`` distinct selected rows in selection order,
    each one's weight (the number of rows it is the most similar selected row to, ties to the
    earliest selected, as CREST; a row with no positive similarity to the selected, e.g. in
    sparse mode none of them among its K neighbours, counts for none; an empty count becomes 1,
    so the raw weights are integers ≥ 1 summing to at most n + k, and to n when every row counts
    and no cluster is empty; ``weights=False`` gives ones, ``weights="mean_one"`` normalises to
    mean 1) and its marginal gain (≥ 0).

    Arguments are checked first; a bad one is a ``ValueError`` naming it: ``X`` not a 2-D float32
    array with 1 ≤ n ≤ 20000 rows, d ≥ 1 columns and finite values with d · max|x|² ≤ 1e30;
    ``k`` not an int in [1, n];
    ``sparse_k`` not None or an int ≥ 1; ``weights`` not True, False, ``"raw"`` or
    ``"mean_one"``; ``scale`` with a kernel other than ``"exp"`` or not finite and positive;
    ``epsilon`` (stochastic) not in (0, 1); ``seed`` not an int in [0, 2**64).
    """
    _args.choice("metric", metric, ("euclidean",))
    _args.choice("kernel", kernel, ("submodlib", "exp", "craig"))
    _args.choice("optimizer", optimizer, ("lazy", "naive", "stochastic"))
    if isinstance(weights, (bool, np.bool_)):
        mode = "raw" if weights else "ones"
    else:
        mode = _args.choice("weights", weights, ("raw", "mean_one"))
    try:
        X = np.asarray(X)
    except Exception as e:  # ragged lists, objects whose __array__ fails
        raise ValueError(f"X must be a float32 array of shape (n, d): {e}") from None
    if X.ndim != 2:
        raise ValueError(f"X must have shape (n, d), got {X.shape}")
    if X.dtype != np.float32:
        raise ValueError(f"X must be float32, got {X.dtype} (use X.astype(np.float32))")
    n = X.shape[0]
    if not 1 <= n <= MAX_ROWS:
        # The native side says the same for n > 20000; n = 0 has no k to choose.
        raise ValueError(f"X must have between 1 and at most {MAX_ROWS} rows, got {n}")
    # Squared distances and the gains summed from them must fit in float32: entries near 1e19
    # gave infinite gains (fuzz finding). Non-finite entries are the native side's error.
    amax = float(np.abs(X).max()) if X.size else 0.0
    if math.isfinite(amax) and X.shape[1] * amax * amax > MAX_SQUARED_SCALE:
        raise ValueError(
            f"X's entries are too large: d · max|x|² = {X.shape[1] * amax * amax:.3g} passes {MAX_SQUARED_SCALE:g}, "
            "so squared distances would overflow float32 (rescale X)"
        )
    k = _args.integer("k", k, 1, n)
    # K ≥ n keeps every entry (crest-coreset takes min(K, n)); passing min(K, n) keeps a huge K
    # (2**64: an OverflowError from the native layer, fuzz finding) the same selection.
    sparse_k = None if sparse_k is None else min(_args.integer("sparse_k", sparse_k, 1), n)
    scale = _args.real("scale", scale, allow_none=True)
    if (scale is None) != (kernel != "exp"):
        raise ValueError(f"scale must be given with kernel='exp' and only then, got kernel={kernel!r}, scale={scale!r}")
    epsilon = _args.real("epsilon", epsilon)
    seed = _args.integer("seed", seed, 0, _args.U64_MAX)
    X = np.ascontiguousarray(X)
    native_mode = "mean_one" if mode == "mean_one" else "raw"
    idx, w, gains = _native.facility_location(X, k, kernel, scale, sparse_k, optimizer, epsilon, native_mode, seed)
    w = np.asarray(w, np.float32) if mode != "ones" else np.ones(len(idx), np.float32)
    return np.asarray(idx, np.int64), w, np.asarray(gains, np.float64)
