"""The SB3 adapter: `terminal_observation` in `infos` (needs stable-baselines3, so torch)."""

import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3", reason="stable-baselines3 is not installed (it needs torch, 2 GB); crest_rl.sb3 is untested here")


def test_terminal_observation_and_truncation_flags():
    from crest_rl.sb3 import CrestSB3VecEnv

    venv = CrestSB3VecEnv("Pendulum-v1", num_envs=2, seed=0)
    venv.reset()
    for t in range(200):
        obs, rew, dones, infos = venv.step(np.zeros((2, 1), np.float32))
    assert dones.all() and all("terminal_observation" in i and i["TimeLimit.truncated"] for i in infos)
