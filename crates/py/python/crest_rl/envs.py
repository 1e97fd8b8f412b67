"""One built-in env as a ``gymnasium.Env``."""

import gymnasium

from . import _args
from ._kwargs import box, flatten
from ._native import NativeEnv, is_driving


class CrestEnv(gymnasium.Env):
    """A crest-rl env (Rust), registered as ``crest_rl/<id>``.

    Observations are float32 boxes, actions float32 boxes (clipped by the env as MetaDrive
    clips them). An action must have exactly the action space's shape and finite values (lists
    and int or float arrays are converted); anything else is a ``ValueError``.

    ``reset(seed=s)``: a driving env's seed must lie in its scenario range ``[start_seed,
    start_seed + num_scenarios)`` (``scenario_range``; e.g. ``[1000, 1020)`` for Tut-Hard), as
    MetaDrive requires; the classic envs take any int in ``[0, 2**64)``. Other seeds are a
    ``ValueError``. The same seed gives the same episode. A driving env's ``info`` has MetaDrive 0.4.3's keys and types; its horizon
    is the env's own (``terminated`` or ``truncated`` as MetaDrive's config says), so no
    ``TimeLimit`` is added. ``render_mode="rgb_array"``: ``render()`` returns the top-down
    picture, ``[height, width, 3]`` uint8.

    An env that was never seeded draws its first seed from Gymnasium's ``np_random``, which is
    seeded from OS entropy, as MetaDrive draws an unseeded reset's scenario from entropy. So
    unseeded copies in several processes do not all replay one scenario sequence; later
    unseeded resets continue the env's own stream from that seed. An unseeded reset of a driving
    env plays a scenario of its range (the native env maps its RNG's draw into the range).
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
        #: A driving env's ``(start_seed, start_seed + num_scenarios)``; ``None`` for the others.
        self.scenario_range = self._native.scenario_range()
        self._act_shape = self.action_space.shape
        self._seeded = False

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            seed = _args.seed("seed", seed, self.scenario_range)
        super().reset(seed=seed)
        if seed is None and not self._seeded:
            # Any u64 seeds the native RNG; a driving env maps it into its scenario range.
            seed = int(self.np_random.integers(0, 2**63 - 1))
        self._seeded = True
        return self._native.reset(seed)

    def step(self, action):
        return self._native.step(_args.actions("action", action, self._act_shape))

    def render(self):
        if self.render_mode is None:
            gymnasium.logger.warn("render() without render_mode='rgb_array' returns None")
            return None
        return self._native.render()
