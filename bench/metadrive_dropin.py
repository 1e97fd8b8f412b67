"""A CleanRL-style MetaDrive script (env factory with RecordEpisodeStatistics, SyncVectorEnv,
a loop of random actions), written for real MetaDrive 0.4.3. Not a test; it prints steps/s.

Real MetaDrive, then the same file on crest-rl's clone via ``crest_rl.metadrive.install()``:

    .venv/bin/python bench/metadrive_dropin.py 3000
    .venv/bin/python -c "import crest_rl.metadrive as m; m.install(); import runpy, sys; \
        sys.argv = ['bench/metadrive_dropin.py', '300000']; runpy.run_path(sys.argv[0], run_name='__main__')"

The first argument is the number of timed steps (after 200 untimed ones). Actions are uniform in
the box with the throttle forward-biased, so episodes last; resets are included.
"""

import json
import logging
import platform
import sys
import time

import gymnasium as gym
import numpy as np

import metadrive
from metadrive.envs import MetaDriveEnv
from metadrive.version import VERSION


class SeedOnlyReset(gym.Wrapper):
    """MetaDrive 0.4.3's ``reset`` takes no ``options``; Gymnasium's wrappers pass it."""

    def reset(self, *, seed=None, options=None):
        return self.env.reset(seed=seed)


def make_env(idx):
    def thunk():
        env = MetaDriveEnv(dict(num_scenarios=20, start_seed=1000, horizon=1000, log_level=logging.ERROR))
        env = SeedOnlyReset(env)
        env = gym.wrappers.RecordEpisodeStatistics(env)
        return env

    return thunk


def main():
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 3000
    envs = gym.vector.SyncVectorEnv([make_env(i) for i in range(1)])  # MetaDrive: one engine per process
    obs, _ = envs.reset(seed=1000)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1.0, 1.0, size=(steps + 200, 1, 2)).astype(np.float32)
    actions[..., 1] = 0.3 + 0.7 * np.abs(actions[..., 1])
    returns = []
    for t in range(200):
        envs.step(actions[t])
    start = time.perf_counter()
    for t in range(200, 200 + steps):
        obs, rewards, terminations, truncations, infos = envs.step(actions[t])
        if "episode" in infos:
            returns.extend(infos["episode"]["r"][infos["_episode"]].tolist())
    elapsed = time.perf_counter() - start
    envs.close()
    cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), platform.processor())
    print(
        json.dumps(
            {
                "env": ("crest-rl clone of MetaDrive " if getattr(metadrive, "CREST_RL_CLONE", False) else "MetaDrive ") + VERSION,
                "steps": steps,
                "steps_per_s": round(steps / elapsed, 1),
                "episodes": len(returns),
                "mean_return": round(float(np.mean(returns)), 2) if returns else None,
                "cpu": cpu,
            }
        )
    )


if __name__ == "__main__":
    main()
