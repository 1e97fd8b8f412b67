"""A native vector env: N copies stepped in Rust by one call, with the GIL released."""

import gymnasium
import numpy as np
from gymnasium.vector.utils import batch_space

from ._kwargs import box, flatten
from ._native import NativeVecEnv

#: Gymnasium 1.1's name of the autoreset mode this env implements (1.0 has no such key).
AUTORESET_MODE = "SameStep"


class CrestVectorEnv(gymnasium.vector.VectorEnv):
    """``gymnasium.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")``.

    Backed by crest-env's ``VecEnv``: a step writes observations, rewards and flags into
    arrays allocated once, with no per-env Python objects; copies run in parallel on Rust
    threads when ``threaded`` (default). A copy whose episode ends is reset in the same step
    (``metadata["autoreset_mode"] == "SameStep"``): ``obs`` holds its next episode's first
    observation and ``info["final_obs"][i]`` (with ``info["_final_obs"][i]`` True) its last
    one (rows whose ``_final_obs`` is False are stale); a driving env's MetaDrive ``info`` of that
    last step is in ``info["final_info"]``.
    ``reset(seed=s)`` seeds copy i with s + i.
    """

    metadata = {"autoreset_mode": AUTORESET_MODE, "render_modes": []}

    def __init__(self, env_id, num_envs=1, threaded=True, **kwargs):
        self.env_id = env_id
        self.num_envs = int(num_envs)
        self._native = NativeVecEnv(env_id, flatten(kwargs), self.num_envs, threaded)
        self.single_observation_space = box(self._native.observation_bounds())
        self.single_action_space = box(self._native.action_bounds())
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        d = self.single_observation_space.shape[0]
        self._obs = np.zeros((self.num_envs, d), np.float32)
        self._final_obs = np.zeros((self.num_envs, d), np.float32)
        self._rewards = np.zeros(self.num_envs, np.float64)
        self._terminated = np.zeros(self.num_envs, np.bool_)
        self._truncated = np.zeros(self.num_envs, np.bool_)

    def reset(self, *, seed=None, options=None):
        if isinstance(seed, (list, tuple)):
            raise ValueError("CrestVectorEnv seeds copy i with seed + i: give one int")
        if seed is None:
            # As Gymnasium: an unseeded reset draws its seeds (from the vector env's own np_random).
            seed = int(self.np_random.integers(0, 2**62))
        if seed < 0:
            raise ValueError(f"seed must be non-negative, got {seed}")
        self._native.reset(int(seed), self._obs)
        return self._obs.copy(), {}

    def step(self, actions):
        a = np.ascontiguousarray(actions, dtype=np.float32).reshape(self.num_envs, -1)
        done = self._native.step(a, self._obs, self._rewards, self._terminated, self._truncated, self._final_obs)
        info = {}
        if done:
            mask = np.zeros(self.num_envs, np.bool_)
            mask[done] = True
            # Rows whose mask is False are stale: read only the finished copies' rows.
            info["final_obs"] = self._final_obs.copy()
            info["_final_obs"] = mask
            final_info = np.full(self.num_envs, None, dtype=object)
            for i in done:
                final_info[i] = self._native.info(i)
            info["final_info"] = final_info
            info["_final_info"] = mask
        return self._obs.copy(), self._rewards.copy(), self._terminated.copy(), self._truncated.copy(), info

    def close_extras(self, **kwargs):
        self._native = None
