"""crest_rl.metadrive.SafeMetaDriveEnv: MetaDrive 0.4.3's SafeMetaDriveEnv on the clone.

As in test_metadrive_dropin.py, real MetaDrive runs only in one subprocess, which gathers
everything compared against it.
"""

import textwrap

import gymnasium as gym
import numpy as np
import pytest

from crest_rl.metadrive import MetaDriveEnv, SafeMetaDriveEnv, UnsupportedConfigError
from test_metadrive_dropin import NOT_REPORTED, SER, _err, _kind, _run_installed, run_real, ser

# User configs whose merged env.config is compared with real SafeMetaDriveEnv's.
CONFIGS = [
    dict(log_level=50),
    dict(
        num_scenarios=20,
        start_seed=1000,
        horizon=1000,
        accident_prob=0.5,
        traffic_density=0.15,
        crash_vehicle_done=True,
        cost_to_reward=True,
        map="SCX",
        agent_configs={"default_agent": {"spawn_lane_index": (">", ">>", 2)}},
        random_spawn_lane_index=False,
        log_level=50,
    ),
    dict(cost_to_reward=1.0, log_level=50),  # a float passes MetaDrive's check for a bool key
]
# (class, config) pairs MetaDrive rejects: the exception type and message are compared.
BAD = [
    ("SafeMetaDriveEnv", "dict(cost_to_reward=1)"),  # an int does not
    ("SafeMetaDriveEnv", "dict(foo=1)"),
    ("MetaDriveEnv", "dict(cost_to_reward=False)"),  # MetaDriveEnv's config has no such key
]
SEED = 8  # full throttle straight ahead hits a car (step 65, 0-based, on the clone and in MetaDrive 0.4.3)
FORWARD = [0.0, 1.0]

REAL = (
    "import json\n"
    + SER
    + textwrap.dedent(
        f"""
        from metadrive.envs.metadrive_env import MetaDriveEnv
        from metadrive.envs.safe_metadrive_env import SafeMetaDriveEnv
        out = dict(default=ser(SafeMetaDriveEnv(dict(log_level=50)).default_config()),
                   configs=[ser(SafeMetaDriveEnv(c).config) for c in {CONFIGS!r}],
                   bad=[err(lambda: eval(k)(eval(b))) for k, b in {BAD!r}])
        env = SafeMetaDriveEnv(dict(log_level=50))
        _, info = env.reset(seed={SEED})
        out["reset_info"], out["reset_cost"] = kind(info), env.episode_cost
        out["step_info"] = kind(env.step({FORWARD!r})[4])
        crash = None
        for t in range(1, 80):
            _, _, terminated, truncated, info = env.step({FORWARD!r})
            if info["crash_vehicle"] or info["crash_object"]:
                crash = dict(step=t, terminated=terminated, truncated=truncated, cost=info["cost"],
                             total_cost=info["total_cost"], episode_cost=env.episode_cost)
                break
        out["crash"] = crash
        env.close()
        print("JSON" + json.dumps(out))
        """
    )
)


@pytest.fixture(scope="module")
def real():
    """What real MetaDrive 0.4.3's SafeMetaDriveEnv says (one subprocess, a few seconds)."""
    return run_real(REAL)


# --- the config --------------------------------------------------------------------------------


def test_default_config_is_safe_metadrive_envs(real):
    ours = ser(SafeMetaDriveEnv.default_config())
    assert ours == real["default"]
    assert list(ours) == list(real["default"])  # cost_to_reward is new, so last
    assert list(ours)[-1] == "cost_to_reward" and ours["cost_to_reward"] is False
    # MetaDriveEnv's defaults are untouched.
    assert "cost_to_reward" not in MetaDriveEnv.default_config() and "cost_to_reward" not in MetaDriveEnv().config
    assert MetaDriveEnv.default_config()["num_scenarios"] == 1


@pytest.mark.parametrize("i", range(len(CONFIGS)))
def test_merged_config_is_safe_metadrive_env_config(real, i):
    assert ser(SafeMetaDriveEnv(CONFIGS[i]).config) == real["configs"][i]


@pytest.mark.parametrize("i", range(len(BAD)))
def test_a_config_metadrive_rejects_gets_metadrives_error(real, i):
    cls = {"SafeMetaDriveEnv": SafeMetaDriveEnv, "MetaDriveEnv": MetaDriveEnv}[BAD[i][0]]
    assert _err(lambda: cls(eval(BAD[i][1]))) == real["bad"][i]


def test_unsupported_keys_are_refused_as_in_metadrive_env():
    with pytest.raises(UnsupportedConfigError) as e:
        SafeMetaDriveEnv(dict(use_render=True, cost_to_reward=True))
    assert e.value.keys == ["use_render"]


# --- info, episode_cost, crashes ----------------------------------------------------------------


def test_info_keys_and_types_are_safe_metadrive_envs(real):
    env = SafeMetaDriveEnv(dict(log_level=50))
    _, reset_info = env.reset(seed=SEED)
    assert env.episode_cost == real["reset_cost"] == 0
    step_info = env.step(FORWARD)[4]
    for ours, theirs in ((_kind(reset_info), real["reset_info"]), (_kind(step_info), real["step_info"])):
        assert {"cost", "total_cost"} <= set(theirs)
        assert set(theirs) - set(ours) == NOT_REPORTED
        # The clone's reset info also has episode_reward and episode_length (0), as MetaDriveEnv's
        # drop-in does; MetaDrive adds them from the first step on.
        assert set(ours) - set(theirs) <= {"episode_reward", "episode_length"}
        for k in set(theirs) & set(ours):
            same_name = ours[k][0] == theirs[k][0] or {ours[k][0], theirs[k][0]} == {"float", "float64"}
            assert same_name and ours[k][1:] == theirs[k][1:], (k, ours[k], theirs[k])
        assert ours["total_cost"] == theirs["total_cost"] == ["int", False, True, False]
    # MetaDriveEnv's info has no total_cost.
    plain = MetaDriveEnv()
    assert "total_cost" not in plain.reset(seed=0)[1] and "total_cost" not in plain.step(FORWARD)[4]


def test_a_crash_does_not_end_the_episode(real):
    env = SafeMetaDriveEnv()
    env.reset(seed=SEED)
    crash = None
    for t in range(200):
        _, _, terminated, truncated, info = env.step(FORWARD)
        assert not (terminated or truncated), t
        if info["crash_vehicle"] or info["crash_object"]:
            crash = t
            assert info["cost"] == 1 and env.episode_cost >= 1
            # MetaDrive's is the config's float 1.0; the clone's integral costs are ints (docs/python.md).
            assert type(info["cost"]) is int and type(info["total_cost"]) is int
            break
    assert crash is not None
    _, _, terminated, truncated, info = env.step(FORWARD)  # the episode goes on
    assert info["episode_length"] == crash + 2 and not (terminated or truncated)
    # MetaDrive crashes here too, and goes on.
    assert real["crash"]["terminated"] is False and real["crash"]["truncated"] is False
    assert real["crash"]["cost"] == 1 and real["crash"]["total_cost"] == real["crash"]["episode_cost"] >= 1
    # With MetaDriveEnv's crash_vehicle_done the same crash ends it.
    env = SafeMetaDriveEnv(dict(crash_vehicle_done=True, crash_object_done=True))
    env.reset(seed=SEED)
    for t in range(200):
        _, _, terminated, _, info = env.step(FORWARD)
        if info["crash_vehicle"] or info["crash_object"]:
            break
    assert terminated and t == crash


def test_total_cost_is_the_running_sum_of_cost_and_reset_clears_it():
    env = SafeMetaDriveEnv(dict(horizon=300))
    for seed in (SEED, 11, SEED):
        _, info = env.reset(seed=seed)
        assert info["total_cost"] == env.episode_cost == info["cost"] == 0
        total, steps = 0, 0
        while True:
            _, _, terminated, truncated, info = env.step(FORWARD)
            total += info["cost"]
            steps += 1
            assert info["total_cost"] == total == env.episode_cost, (seed, steps)
            if terminated or truncated:
                break
        assert total >= 2  # the crash costs on each step of contact


def test_episodes_are_the_gymnasium_safe_envs():
    ours = SafeMetaDriveEnv(dict(horizon=1000))
    ref = gym.make("crest_rl/MetaDrive-Safe-v0").unwrapped
    actions = np.array([FORWARD] * 70 + [[0.3, 0.5]] * 30, np.float32)
    for seed in (0, SEED, 11, 99):
        o1, i1 = ours.reset(seed=seed)
        o2, i2 = ref.reset(seed=seed)
        assert np.array_equal(o1, o2) and {k: i1[k] for k in i2} == i2
        for a in actions:
            s1, s2 = ours.step(a), ref.step(a)
            assert np.array_equal(s1[0], s2[0]) and s1[1:4] == s2[1:4], seed
            assert {k: s1[4][k] for k in s2[4]} == s2[4], seed
            if s2[2] or s2[3]:
                break


# --- install() ---------------------------------------------------------------------------------

SAFE_SCRIPT = textwrap.dedent(
    """
    import json
    from metadrive.envs import SafeMetaDriveEnv
    from metadrive.envs.safe_metadrive_env import SafeMetaDriveEnv as FromModule
    from metadrive import SafeMetaDriveEnv as FromTop
    from metadrive.envs import MetaDriveEnv

    env = SafeMetaDriveEnv(dict(cost_to_reward=True, log_level=50))
    obs, info = env.reset(seed=8)
    for _ in range(100):  # to the first crash, and one step on
        obs, reward, terminated, truncated, info = env.step([0.0, 1.0])
        if info["crash_vehicle"] or info["crash_object"] or terminated or truncated:
            break
    obs, reward, terminated, truncated, info = env.step([0.0, 1.0])
    env.close()
    print("RESULT", json.dumps(dict(
        module=SafeMetaDriveEnv.__module__, same=SafeMetaDriveEnv is FromModule is FromTop,
        subclass=issubclass(SafeMetaDriveEnv, MetaDriveEnv), total_cost=info["total_cost"],
        episode_cost=env.episode_cost, terminated=terminated)))
    """
)


def test_install_provides_safe_metadrive_env(tmp_path):
    result, real_modules = _run_installed(tmp_path, SAFE_SCRIPT)
    assert real_modules == "REAL_MODULES []"
    assert result["module"] == "crest_rl.metadrive" and result["same"] and result["subclass"]
    assert result["total_cost"] == result["episode_cost"] >= 1 and result["terminated"] is False
