"""The native vector env equals N single envs stepped by hand (issue 13 acceptance)."""

import gymnasium as gym
import numpy as np
import pytest

import crest_rl


@pytest.mark.parametrize("env_id,n", [("MetaDrive-Tut-Hard-v0", 4), ("Pendulum-v1", 3)])
def test_vector_env_equals_single_envs_for_1000_steps(env_id, n):
    venv = gym.make_vec(f"crest_rl/{env_id}", num_envs=n, vectorization_mode="vector_entry_point")
    assert isinstance(venv, crest_rl.CrestVectorEnv) and venv.metadata["autoreset_mode"] == "SameStep"
    singles = [crest_rl.CrestEnv(env_id) for _ in range(n)]
    obs, _ = venv.reset(seed=7)
    expect = np.stack([e.reset(seed=7 + i)[0] for i, e in enumerate(singles)])
    np.testing.assert_array_equal(obs, expect)
    rng = np.random.default_rng(0)
    low, high = venv.single_action_space.low, venv.single_action_space.high
    episodes = 0
    for t in range(1000):
        # Mostly forward and straight, so driving episodes last and some end.
        a = rng.uniform(low, high, size=(n, len(low))).astype(np.float32) * 0.3
        if crest_rl.is_driving(env_id):
            a[:, 1] = 0.7
        obs, rew, term, trunc, info = venv.step(a)
        for i, e in enumerate(singles):
            o, r, te, tr, inf = e.step(a[i])
            assert (r, te, tr) == (rew[i], term[i], trunc[i]), f"step {t} env {i}"
            if te or tr:
                episodes += 1
                assert info["_final_obs"][i]
                np.testing.assert_array_equal(info["final_obs"][i], o)
                if inf:
                    assert info["final_info"][i]["episode_length"] == inf["episode_length"]
                o, _ = e.reset()
            np.testing.assert_array_equal(obs[i], o, err_msg=f"step {t} env {i}")
    assert episodes > 0, "no episode ended in 1000 steps: the autoreset went untested"


def test_vector_env_errors():
    with pytest.raises(ValueError, match="num_envs must lie in 1..=1024"):
        crest_rl.CrestVectorEnv("Pendulum-v1", num_envs=0)
    venv = crest_rl.CrestVectorEnv("Pendulum-v1", num_envs=2)
    venv.reset(seed=0)
    with pytest.raises(ValueError):
        venv.step(np.zeros((3, 1), np.float32))
