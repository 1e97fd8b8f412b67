"""Hypothesis fuzzing of the Python API (crates/py/tests/fuzz_api.py), each target in its own
process with a fixed seed: a documented exception or a correct result for every example, and an
interpreter abort is a failure here, not a dead test run. The long run:
``python crates/py/tests/fuzz_api.py all --profile long --minutes 10``."""

import os
import subprocess
import sys

import pytest

pytest.importorskip("hypothesis", reason="hypothesis is pinned in python/requirements.txt (scripts/setup-python)")

FUZZ = os.path.join(os.path.dirname(__file__), "fuzz_api.py")


@pytest.mark.parametrize("target", ["env_kwargs", "seeds", "actions", "vector", "coreset"])
def test_fuzz_target_raises_only_documented_errors(target):
    env = dict(os.environ, RAYON_NUM_THREADS="2", PYTHONDONTWRITEBYTECODE="1")
    out = subprocess.run([sys.executable, FUZZ, target, "--profile", "ci"], capture_output=True, text=True, timeout=300, env=env)
    text = (out.stdout + out.stderr)[-6000:]
    assert out.returncode >= 0, f"the interpreter died (signal {-out.returncode}):\n{text}"
    assert out.returncode == 0, text
    assert f"fuzz {target}:" in out.stdout and "no failure" in out.stdout, text
