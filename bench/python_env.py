"""Steps per second from Python: the crest_rl clone (single env, native vector env) against real
MetaDrive 0.4.3, in one command (issue 13 §4). Not a test; run it on a quiet machine.

    .venv/bin/python bench/python_env.py [--steps 20000] [--json]

Each figure is env steps per second over `--steps` steps (the vector env's: steps of all its
copies; Gymnasium's default NextStep autoreset), with actions drawn beforehand (uniform in the action box, throttle forward-biased so
episodes last), resets included, after `--warmup` untimed steps (the steady state of a long run:
the 20 Tut-Hard maps are built once per process, on first use). The vector env runs on `--threads` Rust threads
(RAYON_NUM_THREADS, set before crest_rl is imported). Real MetaDrive runs in a subprocess (it
allows one engine per process) for `--metadrive-steps` steps.
"""

import argparse
import json
import os
import platform
import subprocess
import sys
import time


def cpu_name():
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def actions(n, rows, seed=0):
    import numpy as np

    rng = np.random.default_rng(seed)
    a = rng.uniform(-1, 1, size=(n, rows, 2)).astype(np.float32)
    a[..., 0] *= 0.3
    a[..., 1] = 0.5 + 0.5 * a[..., 1]
    return a


def single(steps, warmup):
    import gymnasium as gym

    import crest_rl  # noqa: F401

    env = gym.make("crest_rl/MetaDrive-Tut-Hard-v0").unwrapped  # no checker wrappers: the raw loop
    acts = actions(steps, 1)[:, 0]
    env.reset(seed=1000)  # a seed of Tut-Hard's scenario range [1000, 1020)
    for k in range(warmup):
        _, _, te, tr, _ = env.step(acts[k % steps])
        if te or tr:
            env.reset()
    t = time.perf_counter()
    for k in range(steps):
        _, _, te, tr, _ = env.step(acts[k])
        if te or tr:
            env.reset()
    return steps / (time.perf_counter() - t)


def vector(n, steps, warmup, copy=True):
    import numpy as np

    import crest_rl

    venv = crest_rl.CrestVectorEnv("MetaDrive-Tut-Hard-v0", num_envs=n, copy=copy)
    iters = max(1, steps // n)
    acts = actions(iters, n)
    # Seeds s + i must lie in the scenario range (20 seeds): unseeded copies draw from np_random.
    venv.np_random = np.random.default_rng(0)
    venv.reset()
    for k in range(max(1, warmup // n)):
        venv.step(acts[k % iters])
    t = time.perf_counter()
    for k in range(iters):
        venv.step(acts[k])
    return iters * n / (time.perf_counter() - t)


METADRIVE = """
import sys, time
import numpy as np
from metadrive.envs import MetaDriveEnv
steps = int(sys.argv[1])
env = MetaDriveEnv(dict(use_render=False, num_scenarios=20, start_seed=1000, horizon=1000, traffic_density=0.1, log_level=50))
rng = np.random.default_rng(0)
acts = rng.uniform(-1, 1, size=(steps, 2)).astype(np.float32)
acts[:, 0] *= 0.3
acts[:, 1] = 0.5 + 0.5 * acts[:, 1]
env.reset(seed=1000)
t = time.perf_counter()
for k in range(steps):
    _, _, te, tr, _ = env.step(acts[k])
    if te or tr:
        env.reset()
print(steps / (time.perf_counter() - t))
env.close()
"""


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=20000, help="env steps per clone measurement")
    p.add_argument("--metadrive-steps", type=int, default=1000, help="env steps of real MetaDrive (0 skips it)")
    p.add_argument("--threads", type=int, default=2, help="Rust threads of the vector env")
    p.add_argument("--warmup", type=int, default=12800, help="untimed env steps before each clone measurement")
    p.add_argument("--json", action="store_true", help="one JSON object instead of a table")
    a = p.parse_args()
    os.environ["RAYON_NUM_THREADS"] = str(a.threads)
    rows = [("single env.step loop (clone)", single(a.steps, a.warmup))]
    for n in (8, 64, 256):
        rows.append((f"vector env, {n} envs, {a.threads} threads (clone)", vector(n, a.steps * 4, a.warmup)))
        if n == 64:
            rows.append((f"vector env, {n} envs, {a.threads} threads, copy=False", vector(n, a.steps * 4, a.warmup, copy=False)))
    if a.metadrive_steps > 0:
        out = subprocess.run([sys.executable, "-c", METADRIVE, str(a.metadrive_steps)], capture_output=True, text=True, check=True)
        rows.append(("single env.step loop (MetaDrive 0.4.3)", float(out.stdout.strip().splitlines()[-1])))
    if a.json:
        print(json.dumps({"cpu": cpu_name(), "steps_per_s": dict(rows)}))
        return
    print(f"CPU: {cpu_name()}")
    print(f"| {'what':<46} | steps/s |")
    print(f"|{'-' * 48}|---------|")
    for name, v in rows:
        print(f"| {name:<46} | {v:>7.0f} |")


if __name__ == "__main__":
    main()
