"""crest-rl from Python: the MetaDrive clone and the classic envs as Gymnasium envs, and
facility-location coreset selection, all in Rust.

Importing the package registers every built-in env id under the ``crest_rl/`` namespace::

    import gymnasium as gym
    import crest_rl  # noqa: F401 (registers the envs)

    env = gym.make("crest_rl/MetaDrive-Tut-Hard-v0", traffic_density=0.2)
    envs = gym.make_vec("crest_rl/MetaDrive-Tut-Hard-v0", num_envs=64, vectorization_mode="vector_entry_point")

MetaDrive's config keys are the keyword arguments (nested dicts such as
``vehicle_config={"lidar": {"num_lasers": 120}}`` or dotted strings). ``render_mode="rgb_array"``
gives the top-down picture of a driving env.
"""

import gymnasium

from . import coreset
from ._native import env_ids, is_driving
from .envs import CrestEnv
from .vector import CrestVectorEnv

__all__ = ["CrestEnv", "CrestVectorEnv", "coreset", "env_ids", "is_driving", "NAMESPACE"]

#: The Gymnasium namespace of the registered ids.
NAMESPACE = "crest_rl"


def _register():
    for env_id in env_ids():
        full = f"{NAMESPACE}/{env_id}"
        if full in gymnasium.registry:
            continue
        gymnasium.register(
            id=full,
            entry_point="crest_rl.envs:CrestEnv",
            vector_entry_point="crest_rl.vector:CrestVectorEnv",
            kwargs={"env_id": env_id},
        )


_register()
