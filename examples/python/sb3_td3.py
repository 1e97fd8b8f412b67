"""Stable-Baselines3 TD3 on crest-rl's MetaDrive clone, as a plain Gymnasium env.

    python examples/python/sb3_td3.py --total-timesteps 100000
"""

import argparse

import gymnasium as gym
import numpy as np
from stable_baselines3 import TD3
from stable_baselines3.common.noise import NormalActionNoise

import crest_rl  # noqa: F401 (registers the crest_rl/ ids)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--env-id", default="crest_rl/MetaDrive-Tut-Hard-v0")
    p.add_argument("--total-timesteps", type=int, default=100_000)
    p.add_argument("--learning-starts", type=int, default=10_000)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    env = gym.make(a.env_id)
    n = env.action_space.shape[0]
    noise = NormalActionNoise(np.zeros(n), 0.1 * np.ones(n))
    # SB3 resets the env with its seed; a driving env's seed names a scenario (MetaDrive's rule),
    # so count from its first one.
    first = (env.unwrapped.scenario_range or (0, 0))[0]
    model = TD3("MlpPolicy", env, action_noise=noise, learning_starts=a.learning_starts, seed=first + a.seed, verbose=1)
    model.learn(total_timesteps=a.total_timesteps, log_interval=10)
    model.save(f"td3-{a.env_id.replace('/', '_')}-s{a.seed}")


if __name__ == "__main__":
    main()
