"""Keyword arguments to the ``key=value`` text the Rust envs parse (as the CLI's ``--set``),
and the native envs' bounds to Gymnasium boxes."""

import gymnasium
import numpy as np


def box(bounds):
    """A float32 ``Box`` from the native ``(low, high)`` lists."""
    low, high = bounds
    return gymnasium.spaces.Box(np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32)


def _text(value):
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "none"
    return str(value)


def flatten(kwargs, prefix=""):
    """``{"vehicle_config": {"lidar": {"num_lasers": 120}}}`` -> ``[("vehicle_config.lidar.num_lasers", "120")]``."""
    out = []
    for key, value in kwargs.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.extend(flatten(value, name + "."))
        else:
            out.append((name, _text(value)))
    return out
