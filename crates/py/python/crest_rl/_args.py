"""Argument checks of the Python API: a bad argument is one ``ValueError`` that names it and
its allowed values, raised before the native code is called (docs/python.md#errors)."""

import numbers

import numpy as np

#: The largest seed the native envs take (a Rust ``u64``).
U64_MAX = 2**64 - 1


def _is_int(value):
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))


def integer(name, value, lo, hi=None):
    """``value`` as an ``int`` in ``[lo, hi]`` (``hi=None``: no upper bound); bools and
    non-integral numbers (``2.9``, ``2.0``) are refused."""
    allowed = f"an int in [{lo}, {hi}]" if hi is not None else f"an int ≥ {lo}"
    if not _is_int(value):
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    v = int(value)
    if v < lo or (hi is not None and v > hi):
        raise ValueError(f"{name} must be {allowed}, got {v}")
    return v


def real(name, value, *, allow_none=False):
    """``value`` as a ``float`` (any real number, bools refused; the range is the native side's)."""
    if value is None and allow_none:
        return None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a real number{' or None' if allow_none else ''}, got {value!r}")
    return float(value)


def flag(name, value):
    """``value`` as a ``bool`` (``True``/``False`` or a numpy bool only)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def choice(name, value, allowed):
    """``value``, one of the strings ``allowed``."""
    if not (isinstance(value, str) and value in allowed):
        raise ValueError(f"{name} must be one of {', '.join(map(repr, allowed))}, got {value!r}")
    return value


def seed_bounds(scenarios):
    """The allowed seeds ``[lo, hi]``: a driving env's scenario seeds (MetaDrive's rule: a seed
    must lie in ``[start_seed, start_seed + num_scenarios)``), else any ``u64``."""
    if scenarios is None:
        return 0, U64_MAX
    return scenarios[0], scenarios[1] - 1


def _seed_text(scenarios):
    if scenarios is None:
        return "[0, 2**64)"
    start, end = scenarios
    return f"[{start}, {end}) (the scenario seeds [start_seed, start_seed + num_scenarios), as MetaDrive requires)"


def seed(name, value, scenarios):
    """A reset seed: an ``int`` in the env's seed range (:func:`seed_bounds`)."""
    lo, hi = seed_bounds(scenarios)
    if not _is_int(value) or not lo <= int(value) <= hi:
        raise ValueError(f"{name} must be None or an int in {_seed_text(scenarios)}, got {value!r}")
    return int(value)


def actions(name, value, shape):
    """``value`` as a float32 C-contiguous array of exactly ``shape`` (real dtypes only: bool,
    complex, object and string arrays are refused; lists are converted)."""
    if type(value) is np.ndarray and value.dtype == np.float32 and value.flags.c_contiguous:
        a = value
    else:
        try:
            a = np.asarray(value)
        except Exception as e:  # ragged lists, objects whose __array__ fails
            raise ValueError(f"{name} must be an array of shape {shape} of real numbers: {e}") from None
        if a.dtype.kind not in "iuf":
            raise ValueError(f"{name} must hold real numbers (int or float), got dtype {a.dtype}")
        if a.shape != shape:
            raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
        # astype keeps a 0-d array 0-d (np.ascontiguousarray made it (1,): fuzz finding).
        with np.errstate(over="ignore", invalid="ignore"):
            a = a.astype(np.float32, order="C")
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
    return a
