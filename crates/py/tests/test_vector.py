"""The native vector env against Gymnasium's SyncVectorEnv over single crest_rl envs, in each of
Gymnasium's autoreset modes (issue 13 acceptance, issue 25 §2), and its errors (issue 27)."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ClosedEnvironmentError
from gymnasium.vector import SyncVectorEnv, VectorEnv

import crest_rl

try:
    from gymnasium.vector import AutoresetMode
except ImportError:  # Gymnasium 1.0: SyncVectorEnv has NextStep only
    AutoresetMode = None

MODES = ["NextStep", "SameStep", "Disabled"]
# Short driving episodes (horizon 40, Tut-Hard's `truncate_as_terminate`), so that many
# autoresets happen; Pendulum truncates at 200.
CASES = [("MetaDrive-Tut-Hard-v0", 4, {"horizon": 40}, [1000, 1007, 1019, 1003]), ("Pendulum-v1", 3, {}, 7)]


class ReferenceSync(VectorEnv):
    """Gymnasium 1.4's SyncVectorEnv step and reset logic (its three autoreset modes) over
    single envs, for Gymnasium 1.0, whose SyncVectorEnv has only NextStep."""

    def __init__(self, envs, mode):
        self.envs, self.mode, self.num_envs = envs, mode, len(envs)
        self._autoreset = np.zeros(self.num_envs, np.bool_)

    def reset(self, *, seed=None, options=None):
        seeds = seed if isinstance(seed, list) else [None if seed is None else seed + i for i in range(self.num_envs)]
        mask = (options or {}).get("reset_mask", np.ones(self.num_envs, np.bool_))
        infos = {}
        for i, env in enumerate(self.envs):
            if mask[i]:
                self._obs[i], inf = env.reset(seed=seeds[i])
                self._autoreset[i] = False
                infos = self._add_info(infos, inf, i)
        return self._obs.copy(), infos

    def step(self, actions):
        n = self.num_envs
        rew, term, trunc, infos = np.zeros(n), np.zeros(n, np.bool_), np.zeros(n, np.bool_), {}
        for i, env in enumerate(self.envs):
            if self.mode == "NextStep" and self._autoreset[i]:
                self._obs[i], inf = env.reset()
            else:
                assert not (self.mode == "Disabled" and self._autoreset[i])
                self._obs[i], rew[i], term[i], trunc[i], inf = env.step(actions[i])
                if self.mode == "SameStep" and (term[i] or trunc[i]):
                    infos = self._add_info(infos, {"final_obs": self._obs[i].copy(), "final_info": inf}, i)
                    self._obs[i], inf = env.reset()
            infos = self._add_info(infos, inf, i)
        self._autoreset = term | trunc
        return self._obs.copy(), rew, term, trunc, infos


def reference(env_id, n, kwargs, mode):
    if AutoresetMode is not None or mode == "NextStep":
        extra = {"autoreset_mode": AutoresetMode(mode)} if AutoresetMode is not None else {}
        return SyncVectorEnv([lambda: gym.make(f"crest_rl/{env_id}", **kwargs) for _ in range(n)], **extra)
    ref = ReferenceSync([crest_rl.CrestEnv(env_id, **kwargs) for _ in range(n)], mode)
    ref._obs = np.zeros((n, ref.envs[0].observation_space.shape[0]), np.float32)
    return ref


def assert_info_matches(ours, ref, must, where):
    """Every (key, copy) that ours has equals the reference's; the copies `must` (whose episode
    ended or began) have every key the reference has; final_obs and its mask equal exactly."""
    for key, value in ours.items():
        if key.startswith("_"):
            continue
        assert key in ref, f"{where}: {key} not in the reference's info"
        mask = ours["_" + key]
        if key in ("final_obs", "final_info"):
            np.testing.assert_array_equal(mask, ref["_" + key], err_msg=f"{where}: _{key}")
        assert ref["_" + key][mask].all(), f"{where}: _{key}"
        if isinstance(value, dict):
            assert_info_matches(value, ref[key], np.flatnonzero(mask), f"{where}/{key}")
        elif key == "final_obs":
            # Gymnasium 1.0: an (n, d) array, zero rows elsewhere; 1.4: an object array, None elsewhere.
            assert value.dtype == ref[key].dtype and value.shape == ref[key].shape, f"{where}: final_obs layout"
            for i in range(len(mask)):
                if mask[i] or value.dtype != object:
                    np.testing.assert_array_equal(value[i], ref[key][i], err_msg=f"{where}: final_obs[{i}]")
                else:
                    assert value[i] is None and ref[key][i] is None, f"{where}: final_obs[{i}]"
        else:
            assert value.dtype == ref[key].dtype, f"{where}: {key} dtype {value.dtype}, reference {ref[key].dtype}"
            np.testing.assert_array_equal(value[mask], ref[key][mask], err_msg=f"{where}: {key}")
    for key in ref:
        if not key.startswith("_") and len(must):
            assert key in ours and ours["_" + key][must].all(), f"{where}: copies {list(must)} lack {key}"


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("env_id,n,kwargs,seed", CASES, ids=[c[0] for c in CASES])
def test_each_autoreset_mode_equals_sync_vector_env_for_1000_steps(env_id, n, kwargs, seed, mode):
    venv = gym.make_vec(f"crest_rl/{env_id}", num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode=mode, **kwargs)
    ref = reference(env_id, n, kwargs, mode)
    assert isinstance(venv, crest_rl.CrestVectorEnv)
    assert getattr(venv.metadata["autoreset_mode"], "value", venv.metadata["autoreset_mode"]) == mode
    obs, info = venv.reset(seed=seed)
    r_obs, r_info = ref.reset(seed=seed)
    np.testing.assert_array_equal(obs, r_obs)
    assert_info_matches(info, r_info, np.arange(n), "reset")
    rng = np.random.default_rng(0)
    low, high = venv.single_action_space.low, venv.single_action_space.high
    ended, began = 0, np.array([], int)
    for t in range(1000):
        a = rng.uniform(low, high, size=(n, len(low))).astype(np.float32) * 0.3
        if crest_rl.is_driving(env_id):
            a[:, 1] = 0.7  # mostly forward and straight, so that episodes last
        obs, rew, term, trunc, info = venv.step(a)
        r_obs, r_rew, r_term, r_trunc, r_info = ref.step(a)
        where = f"step {t}"
        np.testing.assert_array_equal(obs, r_obs, err_msg=where)
        np.testing.assert_array_equal(rew, r_rew, err_msg=where)
        np.testing.assert_array_equal(term, r_term, err_msg=where)
        np.testing.assert_array_equal(trunc, r_trunc, err_msg=where)
        done = np.flatnonzero(term | trunc)
        assert_info_matches(info, r_info, np.union1d(done, began), where)
        began = done if mode == "NextStep" else np.array([], int)
        ended += len(done)
        if mode == "Disabled" and len(done):
            mask = term | trunc
            obs, info = venv.reset(options={"reset_mask": mask})
            r_obs, r_info = ref.reset(options={"reset_mask": mask.copy()})
            np.testing.assert_array_equal(obs, r_obs, err_msg=where + " reset")
            assert_info_matches(info, r_info, done, where + " reset")
    assert ended >= 2 * n, f"only {ended} episodes ended in 1000 steps: the autoreset went untested"


def test_autoreset_mode_is_gymnasiums_enum_or_string_and_defaults_to_next_step():
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        venv = gym.make_vec("crest_rl/Pendulum-v1", num_envs=2, vectorization_mode="vector_entry_point")
    assert not [w for w in seen if "autoreset_mode" in str(w.message)], [str(w.message) for w in seen]
    mode = venv.metadata["autoreset_mode"]
    if AutoresetMode is not None:
        assert mode is AutoresetMode.NEXT_STEP
        assert crest_rl.CrestVectorEnv("Pendulum-v1", autoreset_mode=AutoresetMode.DISABLED).metadata["autoreset_mode"] is AutoresetMode.DISABLED
    else:
        assert mode == "NextStep"
    for given, want in [("SameStep", "SameStep"), ("SAME_STEP", "SameStep"), ("Disabled", "Disabled"), (None, "NextStep")]:
        got = crest_rl.CrestVectorEnv("Pendulum-v1", autoreset_mode=given).metadata["autoreset_mode"]
        assert getattr(got, "value", got) == want
    with pytest.raises(ValueError, match="autoreset_mode must be"):
        crest_rl.CrestVectorEnv("Pendulum-v1", autoreset_mode="same_step")


def test_reset_takes_one_seed_per_copy_within_the_scenario_range():
    venv = crest_rl.CrestVectorEnv("MetaDrive-Tut-Hard-v0", num_envs=3)
    singles = [crest_rl.CrestEnv("MetaDrive-Tut-Hard-v0") for _ in range(3)]
    seeds = [1019, None, 1000]
    obs, info = venv.reset(seed=[1019, 1004, 1000])
    np.testing.assert_array_equal(obs, np.stack([e.reset(seed=s)[0] for e, s in zip(singles, [1019, 1004, 1000])]))
    assert info["env_seed"].tolist() == [1019, 1004, 1000] and info["_env_seed"].all()
    # A None entry continues that copy's stream (it was seeded), as SyncVectorEnv's env.reset().
    obs, info = venv.reset(seed=seeds)
    np.testing.assert_array_equal(obs[1], singles[1].reset()[0])
    assert venv.reset(seed=1010)[1]["env_seed"].tolist() == [1010, 1011, 1012]
    for bad, match in [(1018, r"up to 1020"), (5, r"\[1000, 1020\)"), ([1000, 1020, 1001], r"seed\[1\]"), ([1000, 1001], "one per copy"), (-1, "seed"), (2.5, "seed")]:
        with pytest.raises(ValueError, match=match):
            venv.reset(seed=bad)
    # Unseeded copies draw seeds from np_random: scenarios in range, the same for the same np_random.
    draws = []
    for _ in range(2):
        v = crest_rl.CrestVectorEnv("MetaDrive-Tut-Hard-v0", num_envs=8)
        v.np_random = np.random.default_rng(3)
        draws.append(v.reset()[1]["env_seed"])
    np.testing.assert_array_equal(draws[0], draws[1])
    assert ((draws[0] >= 1000) & (draws[0] < 1020)).all() and len(set(draws[0].tolist())) > 1
    # Classic envs: any seed in [0, 2**64), s + i included.
    classic = crest_rl.CrestVectorEnv("Pendulum-v1", num_envs=2)
    classic.reset(seed=2**64 - 2)
    with pytest.raises(ValueError, match=r"2\*\*64|18446744073709551615"):
        classic.reset(seed=2**64 - 1)


def test_actions_must_have_exactly_the_batched_shape_and_be_finite():
    venv = crest_rl.CrestVectorEnv("Pendulum-v1", num_envs=2)
    venv.reset(seed=0)
    for bad in [np.zeros((4,), np.float32), np.zeros((2,), np.float32), np.zeros((3, 1), np.float32), np.zeros((2, 1, 1)), np.zeros((1, 2))]:
        with pytest.raises(ValueError, match=r"actions must have shape \(2, 1\)"):
            venv.step(bad)
    with pytest.raises(ValueError, match="real numbers"):
        venv.step(np.array([["a"], ["b"]]))
    twin = crest_rl.CrestVectorEnv("Pendulum-v1", num_envs=2)
    twin.reset(seed=0)
    for bad in [np.nan, np.inf, -np.inf, 1e300]:
        with pytest.raises(ValueError, match=r"actions\[1, 0\] is"):
            venv.step(np.array([[0.5], [bad]]))
    # The refused steps moved no copy: the next step equals a twin's first step.
    a = [[0.5], [-0.5]]  # a list is converted
    np.testing.assert_array_equal(venv.step(a)[0], twin.step(np.array(a, np.float32))[0])


def test_num_envs_and_flags_are_checked():
    for bad in [0, -1, 1025, 2.7, 2.0, True, "2", None]:
        with pytest.raises(ValueError, match="num_envs must be an int in"):
            crest_rl.CrestVectorEnv("Pendulum-v1", num_envs=bad)
    with pytest.raises(ValueError, match="threaded"):
        crest_rl.CrestVectorEnv("Pendulum-v1", threaded=1)
    with pytest.raises(ValueError, match="copy"):
        crest_rl.CrestVectorEnv("Pendulum-v1", copy="no")


def test_a_closed_vector_env_raises_closed_environment_error():
    venv = crest_rl.CrestVectorEnv("Pendulum-v1", num_envs=2)
    venv.reset(seed=0)
    venv.close()
    with pytest.raises(ClosedEnvironmentError, match="closed"):
        venv.step(np.zeros((2, 1), np.float32))
    with pytest.raises(ClosedEnvironmentError, match="closed"):
        venv.reset()
    venv.close()  # closing twice is fine


def test_disabled_mode_refuses_to_step_a_finished_copy_until_it_is_reset():
    venv = crest_rl.CrestVectorEnv("Pendulum-v1", num_envs=2, autoreset_mode="Disabled")
    venv.reset(seed=0)
    for _ in range(200):
        _, _, term, trunc, _ = venv.step(np.zeros((2, 1), np.float32))
    assert trunc.all()
    with pytest.raises(ValueError, match="copy 0's episode ended"):
        venv.step(np.zeros((2, 1), np.float32))
    for bad, err in [([True, True], TypeError), (np.ones(3, bool), ValueError), (np.ones(2, int), TypeError), (np.zeros(2, bool), ValueError)]:
        with pytest.raises(err, match="reset_mask"):
            venv.reset(options={"reset_mask": bad})
    venv.reset(options={"reset_mask": np.array([True, False])})
    with pytest.raises(ValueError, match="copy 1's episode ended"):
        venv.step(np.zeros((2, 1), np.float32))
    venv.reset(options={"reset_mask": np.array([False, True])})
    _, _, term, trunc, _ = venv.step(np.zeros((2, 1), np.float32))
    assert not (term | trunc).any()


def test_copy_false_returns_the_reused_buffers():
    fresh = crest_rl.CrestVectorEnv("Pendulum-v1", num_envs=2)
    reused = crest_rl.CrestVectorEnv("Pendulum-v1", num_envs=2, copy=False)
    a, b = fresh.reset(seed=1)[0], reused.reset(seed=1)[0]
    np.testing.assert_array_equal(a, b)
    o1 = reused.step(np.zeros((2, 1), np.float32))[0]
    o2 = reused.step(np.ones((2, 1), np.float32))[0]
    assert o1 is o2  # one buffer, overwritten by each step
    f1 = fresh.step(np.zeros((2, 1), np.float32))[0]
    f2 = fresh.step(np.ones((2, 1), np.float32))[0]
    assert f1 is not f2
    np.testing.assert_array_equal(f2, o2)
