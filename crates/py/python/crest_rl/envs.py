"""One built-in env as a ``gymnasium.Env``."""

import gymnasium
import numpy as np

from ._kwargs import box, flatten
from ._native import NativeEnv, is_driving


class CrestEnv(gymnasium.Env):
    """A crest-rl env (Rust), registered as ``crest_rl/<id>``.

    Observations are float32 boxes, actions float32 boxes (clipped by the env as MetaDrive
    clips them). A driving env's ``info`` has MetaDrive 0.4.3's keys and types; its horizon
    is the env's own (``terminated`` or ``truncated`` as MetaDrive's config says), so no
    ``TimeLimit`` is added. ``render_mode="rgb_array"``: ``render()`` returns the top-down
    picture, ``[height, width, 3]`` uint8.

    An env that was never seeded draws its first seed from Gymnasium's ``np_random``, which is
    seeded from OS entropy, as MetaDrive draws an unseeded reset's scenario from entropy. So
    unseeded copies in several processes do not all replay one scenario sequence; later
    unseeded resets continue the env's own stream from that seed.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, env_id, render_mode=None, **kwargs):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if render_mode == "rgb_array" and not is_driving(env_id):
            raise ValueError(f"{env_id} has no top-down picture (driving envs only)")
        self.env_id = env_id
        self.render_mode = render_mode
        self._native = NativeEnv(env_id, flatten(kwargs))
        self.observation_space = box(self._native.observation_bounds())
        self.action_space = box(self._native.action_bounds())
        self.max_episode_steps = self._native.max_episode_steps()
        self._seeded = False

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is not None and seed < 0:
            raise ValueError(f"seed must be non-negative, got {seed}")
        if seed is None and not self._seeded:
            seed = int(self.np_random.integers(0, 2**63 - 1))
        self._seeded = True
        return self._native.reset(seed)

    def step(self, action):
        a = np.ascontiguousarray(action, dtype=np.float32).reshape(-1)
        return self._native.step(a)

    def render(self):
        if self.render_mode is None:
            gymnasium.logger.warn("render() without render_mode='rgb_array' returns None")
            return None
        return self._native.render()
