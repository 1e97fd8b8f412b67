"""Keyword arguments to the ``key=value`` text the Rust envs parse (as the CLI's ``--set``)."""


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
