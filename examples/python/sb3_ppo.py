"""Stable-Baselines3 PPO on crest-rl's MetaDrive clone, through the native vector env.

    pip install stable-baselines3 /path/to/crest-rl/crates/py   # or scripts/setup-python's venv
    python examples/python/sb3_ppo.py --total-timesteps 1000000 --num-envs 10

The course's PPO settings (10 envs x 2,000 steps per rollout, 10 epochs, minibatch 256).
"""

import argparse

from stable_baselines3 import PPO

from crest_rl.sb3 import CrestSB3VecEnv


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--env-id", default="MetaDrive-Tut-Hard-v0")
    p.add_argument("--total-timesteps", type=int, default=1_000_000)
    p.add_argument("--num-envs", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    venv = CrestSB3VecEnv(a.env_id, num_envs=a.num_envs, seed=a.seed)
    model = PPO("MlpPolicy", venv, n_steps=2000, batch_size=256, n_epochs=10, seed=a.seed, verbose=1)
    model.learn(total_timesteps=a.total_timesteps)
    model.save(f"ppo-{a.env_id}-s{a.seed}")


if __name__ == "__main__":
    main()
