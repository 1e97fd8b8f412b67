"""A Stable-Baselines3 ``VecEnv`` over the native vector env (needs ``stable-baselines3``).

    from crest_rl.sb3 import CrestSB3VecEnv
    from stable_baselines3 import PPO
    venv = CrestSB3VecEnv("MetaDrive-Tut-Hard-v0", num_envs=8, seed=0)
    PPO("MlpPolicy", venv).learn(100_000)

SB3's conventions: ``step_wait`` returns ``(obs, rewards, dones, infos)`` with ``dones =
terminated or truncated``; a finished copy's last observation is ``infos[i]["terminal_observation"]``
and ``infos[i]["TimeLimit.truncated"]`` says it was truncated, not terminated (``obs[i]`` is
already its next episode's start, as SB3's own vector envs do).

``seed``: a classic env's copy i is seeded with ``seed + i``. A driving env's seeds must lie in
its scenario range, too few for ``seed + i`` over many copies, so there ``seed`` seeds the draws
of the copies' first seeds (reproducible, each copy a scenario of the range). ``None`` draws.
"""

import numpy as np

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv
except ImportError as e:  # pragma: no cover - exercised where SB3 is absent
    raise ImportError("crest_rl.sb3 needs stable-baselines3 (pip install stable-baselines3)") from e

from . import _args
from .vector import CrestVectorEnv


class CrestSB3VecEnv(VecEnv):
    """``num_envs`` copies of the crest-rl env ``env_id`` (no namespace) for SB3."""

    def __init__(self, env_id, num_envs=1, seed=0, threaded=True, **kwargs):
        self._venv = CrestVectorEnv(env_id, num_envs=num_envs, threaded=threaded, autoreset_mode="SameStep", **kwargs)
        self._seed = None if seed is None else _args.integer("seed", seed, 0, _args.U64_MAX)
        self._actions = None
        super().__init__(num_envs, self._venv.single_observation_space, self._venv.single_action_space)

    def reset(self):
        if self._seed is None or self._venv.scenario_range is None:
            obs, _ = self._venv.reset(seed=self._seed)
        else:
            self._venv.np_random = np.random.default_rng(self._seed)
            obs, _ = self._venv.reset()
        return obs

    def step_async(self, actions):
        self._actions = actions

    def step_wait(self):
        obs, rewards, terminated, truncated, info = self._venv.step(self._actions)
        dones = terminated | truncated
        infos = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(dones):
            infos[i] = self._venv._final_info(i)
            infos[i]["terminal_observation"] = info["final_obs"][i]
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs, rewards.astype(np.float32), dones, infos

    def close(self):
        self._venv.close()

    def seed(self, seed=None):
        self._seed = None if seed is None else _args.integer("seed", seed, 0, _args.U64_MAX)
        return [None if self._seed is None else self._seed + i for i in range(self.num_envs)]

    def get_attr(self, attr_name, indices=None):
        return [getattr(self._venv, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name, value, indices=None):
        setattr(self._venv, attr_name, value)

    def env_method(self, method_name, *args, indices=None, **kwargs):
        raise NotImplementedError("the native copies have no Python methods to call")

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * len(self._indices(indices))

    def _indices(self, indices):
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else indices
