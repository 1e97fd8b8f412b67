"""The SB3 adapter: `terminal_observation` in `infos` (needs stable-baselines3, so torch)."""

import numpy as np
import pytest

import os

if os.environ.get("CREST_REQUIRE_SB3"):
    import stable_baselines3 as sb3  # scripts/test-sb3: its venv has it; a missing one fails
else:
    sb3 = pytest.importorskip(
        "stable_baselines3", reason="stable-baselines3 is not installed (torch: a 3 GB download); run scripts/test-sb3"
    )


def test_terminal_observation_and_truncation_flags():
    from crest_rl.sb3 import CrestSB3VecEnv

    venv = CrestSB3VecEnv("Pendulum-v1", num_envs=2, seed=0)
    venv.reset()
    for t in range(200):
        obs, rew, dones, infos = venv.step(np.zeros((2, 1), np.float32))
    assert dones.all() and all("terminal_observation" in i and i["TimeLimit.truncated"] for i in infos)


def test_ppo_learns_on_the_driving_env_and_its_saved_model_loads(tmp_path):
    """SB3's PPO for 2,048 steps on the clone's Tut-Hard: finite losses, and the saved model
    loads and acts as the trained one."""
    import math

    from stable_baselines3 import PPO
    from crest_rl.sb3 import CrestSB3VecEnv

    venv = CrestSB3VecEnv("MetaDrive-Tut-Hard-v0", num_envs=2, seed=1000)
    model = PPO("MlpPolicy", venv, n_steps=512, batch_size=256, n_epochs=2, seed=0, device="cpu", verbose=0)
    model.learn(total_timesteps=2048)
    logged = model.logger.name_to_value
    assert logged and all(math.isfinite(v) for k, v in logged.items() if k.startswith("train/")), logged
    assert "train/value_loss" in logged
    path = tmp_path / "ppo_tut_hard"
    model.save(path)
    loaded = PPO.load(path, device="cpu")
    obs = venv.reset()
    a, _ = model.predict(obs, deterministic=True)
    b, _ = loaded.predict(obs, deterministic=True)
    np.testing.assert_array_equal(a, b)
    venv.close()
