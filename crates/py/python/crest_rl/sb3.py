"""A Stable-Baselines3 ``VecEnv`` over the native vector env (needs ``stable-baselines3``).

    from crest_rl.sb3 import CrestSB3VecEnv
    from stable_baselines3 import PPO
    venv = CrestSB3VecEnv("MetaDrive-Tut-Hard-v0", num_envs=8, seed=0)
    PPO("MlpPolicy", venv).learn(100_000)

SB3's conventions: ``step_wait`` returns ``(obs, rewards, dones, infos)`` with ``dones =
terminated or truncated``; a finished copy's last observation is ``infos[i]["terminal_observation"]``
and ``infos[i]["TimeLimit.truncated"]`` says it was truncated, not terminated (``obs[i]`` is
already its next episode's start, as SB3's own vector envs do).
"""

import numpy as np

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv
except ImportError as e:  # pragma: no cover - exercised where SB3 is absent
    raise ImportError("crest_rl.sb3 needs stable-baselines3 (pip install stable-baselines3)") from e

from .vector import CrestVectorEnv


class CrestSB3VecEnv(VecEnv):
    """``num_envs`` copies of the crest-rl env ``env_id`` (no namespace) for SB3."""

    def __init__(self, env_id, num_envs=1, seed=0, threaded=True, **kwargs):
        self._venv = CrestVectorEnv(env_id, num_envs=num_envs, threaded=threaded, **kwargs)
        self._seed = int(seed)
        self._actions = None
        super().__init__(num_envs, self._venv.single_observation_space, self._venv.single_action_space)

    def reset(self):
        obs, _ = self._venv.reset(seed=self._seed)
        return obs

    def step_async(self, actions):
        self._actions = np.asarray(actions, np.float32).reshape(self.num_envs, -1)

    def step_wait(self):
        obs, rewards, terminated, truncated, info = self._venv.step(self._actions)
        dones = terminated | truncated
        infos = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(dones):
            infos[i] = dict(info["final_info"][i] or {})
            infos[i]["terminal_observation"] = info["final_obs"][i]
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs, rewards.astype(np.float32), dones, infos

    def close(self):
        self._venv.close()

    def seed(self, seed=None):
        self._seed = int(seed or 0)
        return [self._seed + i for i in range(self.num_envs)]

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
