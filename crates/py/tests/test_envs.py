"""crest_rl's Gymnasium envs: registration, check_env on every id, kwargs, errors, rendering,
and the info keys against real MetaDrive 0.4.3 (issue 13 §2)."""

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import crest_rl

IDS = crest_rl.env_ids()
DRIVING = [i for i in IDS if crest_rl.is_driving(i)]

# issue 13 §2: the keys `info` must carry, as MetaDrive 0.4.3 names them.
METADRIVE_KEYS = [
    "arrive_dest", "out_of_road", "crash_vehicle", "crash_object", "crash", "max_step", "route_completion",
    "velocity", "steering", "acceleration", "step_reward", "cost", "episode_reward", "episode_length",
]


def test_every_id_is_registered_under_the_namespace():
    assert len(IDS) >= 13 and "MetaDrive-Tut-Hard-v0" in IDS and "Pendulum-v1" in IDS
    for i in IDS:
        assert f"crest_rl/{i}" in gym.registry


@pytest.mark.parametrize("env_id", IDS)
def test_check_env_passes(env_id):
    # check_env resets with seeds 123 and 456; a driving env's seed must lie in its scenario
    # range (issue 27), so the driving envs get a range that holds them.
    kwargs = {"start_seed": 0, "num_scenarios": 500} if crest_rl.is_driving(env_id) else {}
    env = gym.make(f"crest_rl/{env_id}", **kwargs)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_an_unseeded_env_draws_its_first_scenario_from_np_random():
    # MetaDrive draws an unseeded reset's scenario from OS entropy, so the course's 10 unseeded
    # copies (one per process) do not share one scenario sequence. crest_rl draws the first seed
    # from Gymnasium's np_random (entropy unless set); here it is set, so the test is exact.
    # A scenario is told apart by its first 60 observations driving straight ahead: MetaDrive's
    # maps all start with the same first block, so a reset's observation alone shows little more
    # than the spawn lane.
    def first_obs(k):
        env = gym.make("crest_rl/MetaDrive-Tut-Hard-v0").unwrapped
        env.np_random = np.random.default_rng(k)
        obs, _ = env.reset()
        seen = [obs] + [env.step(np.array([0.0, 0.5], dtype=np.float32))[0] for _ in range(60)]
        return np.concatenate(seen), env.reset()[0]

    runs = [first_obs(k) for k in range(8)]
    for a, b in zip(runs[0], first_obs(0)):
        np.testing.assert_array_equal(a, b)
    distinct = {r[0].tobytes() for r in runs}
    assert len(distinct) >= 4, f"8 np_random seeds gave only {len(distinct)} distinct first scenarios"


def test_render_gives_the_top_down_picture():
    env = gym.make("crest_rl/MetaDrive-Tut-Hard-v0", render_mode="rgb_array")
    env.reset(seed=1003)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3 and max(frame.shape[:2]) in (600, 601)
    # Not a blank picture: road, ground and cars have different colours.
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 10
    with pytest.raises(ValueError, match="driving envs only"):
        gym.make("crest_rl/Pendulum-v1", render_mode="rgb_array")


def test_kwargs_are_metadrive_config_keys():
    dense = gym.make("crest_rl/MetaDrive-Tut-Hard-v0", traffic_density=0.3).unwrapped
    sparse = gym.make("crest_rl/MetaDrive-Tut-Hard-v0", traffic_density=0.0).unwrapped
    lasers = gym.make("crest_rl/MetaDrive-Tut-Hard-v0", vehicle_config={"lidar": {"num_lasers": 120}}).unwrapped
    assert lasers.observation_space.shape[0] == 259 - 240 + 120
    # More traffic, fewer free lidar beams on average (the lidar sees the cars).
    def mean_lidar(env):
        obs, _ = env.reset(seed=1000)
        vals = []
        for _ in range(50):
            obs, *_ = env.step(np.array([0.0, 0.5], np.float32))
            vals.append(obs[-240:].mean())
        return np.mean(vals)
    assert mean_lidar(dense) <= mean_lidar(sparse)


def test_bad_ids_and_kwargs_raise_one_line_errors():
    with pytest.raises(gym.error.NameNotFound):
        gym.make("crest_rl/NoSuch-v0")
    with pytest.raises(KeyError, match="unknown env id `NoSuch-v0`"):
        crest_rl.CrestEnv("NoSuch-v0")
    with pytest.raises(ValueError, match=r"traffic_density must be in \[0, 1\], got -3"):
        gym.make("crest_rl/MetaDrive-Tut-Hard-v0", traffic_density=-3)
    with pytest.raises(ValueError, match="unknown key `trafic_density`"):
        gym.make("crest_rl/MetaDrive-Tut-Hard-v0", trafic_density=0.1)
    env = gym.make("crest_rl/MetaDrive-Tut-Hard-v0").unwrapped
    env.reset(seed=1000)
    with pytest.raises(ValueError, match="invalid action"):
        env.step(np.array([np.nan, 0.0], np.float32))


def real_metadrive_info():
    """MetaDrive 0.4.3's info keys and Python types after one step (in a subprocess: it
    allows one engine per process)."""
    code = (
        "import json\n"
        "from metadrive.envs import MetaDriveEnv\n"
        "env = MetaDriveEnv(dict(use_render=False, num_scenarios=20, start_seed=1000, horizon=1000, log_level=50))\n"
        "env.reset(seed=1000)\n"
        "info = env.step([0.0, 1.0])[4]\n"
        "print(json.dumps({k: [type(v).__name__, isinstance(v, bool), isinstance(v, int), isinstance(v, float)] for k, v in info.items()}))\n"
        "env.close()\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    import json

    return json.loads(out.stdout.strip().splitlines()[-1])


def test_info_has_metadrive_keys_with_metadrive_types():
    real = real_metadrive_info()
    env = gym.make("crest_rl/MetaDrive-Tut-Hard-v0").unwrapped
    env.reset(seed=1000)
    *_, info = env.step(np.array([0.0, 1.0], np.float32))
    for key in METADRIVE_KEYS:
        assert key in real, f"real MetaDrive lacks {key}"
        assert key in info, f"crest_rl's info lacks {key}"
        v = info[key]
        got = [isinstance(v, bool), isinstance(v, int), isinstance(v, float)]
        assert got == real[key][1:], f"{key}: crest_rl {type(v).__name__}, MetaDrive {real[key][0]}"
    assert info["episode_length"] == 1 and info["env_seed"] == 1000


def test_a_driving_seed_outside_the_scenario_range_is_a_value_error():
    # issue 27: seed=5 played scenario 1005, 1020 played 1000 and 2**64-1 played 1015; MetaDrive
    # raises (its seed must lie in [start_seed, start_seed + num_scenarios)), so does the CLI.
    env = gym.make("crest_rl/MetaDrive-Tut-Hard-v0").unwrapped
    assert env.scenario_range == (1000, 1020)
    for bad in [5, 999, 1020, 2**64 - 1, 2**64, -1, 1000.0, True, "1000"]:
        with pytest.raises(ValueError, match=r"seed must be None or an int in \[1000, 1020\)"):
            env.reset(seed=bad)
    for good in [1000, 1019, np.int64(1007)]:
        assert env.reset(seed=good)[1]["env_seed"] == good
    # The range follows the config.
    small = gym.make("crest_rl/MetaDrive-Tut-Hard-v0", start_seed=5, num_scenarios=3).unwrapped
    assert small.reset(seed=7)[1]["env_seed"] == 7
    with pytest.raises(ValueError, match=r"\[5, 8\)"):
        small.reset(seed=8)


def test_unseeded_driving_resets_play_scenarios_of_the_range_reproducibly():
    def seeds(k):
        env = gym.make("crest_rl/MetaDrive-Tut-Hard-v0", start_seed=5, num_scenarios=3).unwrapped
        env.np_random = np.random.default_rng(k)
        return [env.reset()[1]["env_seed"] for _ in range(12)]

    a = seeds(1)
    assert a == seeds(1) and set(a) <= {5, 6, 7} and len(set(a)) > 1
    # The same seed gives the same episode.
    env = gym.make("crest_rl/MetaDrive-Tut-Hard-v0").unwrapped
    first = [env.reset(seed=1011)[0]] + [env.step(np.array([0.1, 0.6], np.float32))[0] for _ in range(20)]
    again = [env.reset(seed=1011)[0]] + [env.step(np.array([0.1, 0.6], np.float32))[0] for _ in range(20)]
    np.testing.assert_array_equal(np.stack(first), np.stack(again))


def test_classic_envs_take_any_seed_in_0_to_2_pow_64_as_gymnasium():
    env = gym.make("crest_rl/Pendulum-v1").unwrapped
    assert env.scenario_range is None
    for good in [0, 7, 2**40, 2**64 - 1, np.uint64(2**64 - 1)]:
        np.testing.assert_array_equal(env.reset(seed=good)[0], env.reset(seed=good)[0])
    for bad in [-1, 2**64, 1.5, True, "3"]:
        with pytest.raises(ValueError, match=r"seed must be None or an int in \[0, 2\*\*64\)"):
            env.reset(seed=bad)


def test_an_action_must_have_exactly_the_action_space_shape_and_be_finite():
    env = gym.make("crest_rl/MetaDrive-Tut-Hard-v0").unwrapped
    env.reset(seed=1000)
    for bad in [np.zeros((2, 1), np.float32), np.zeros((1, 2)), np.zeros(3), np.zeros(1), 0.5, [[0.0, 1.0]]]:
        with pytest.raises(ValueError, match=r"action must have shape \(2,\)"):
            env.step(bad)
    for bad in [np.array(["a", "b"]), np.array([1 + 1j, 0]), np.array([True, False]), [None, 1.0], [[1.0], 2.0]]:
        with pytest.raises(ValueError, match="action must"):
            env.step(bad)
    for bad in [[np.nan, 0.0], [0.0, np.inf], [-np.inf, 0.0], [1e300, 0.0]]:
        with pytest.raises(ValueError, match="invalid action: coordinate"):
            env.step(bad)
    # Lists, int arrays, float64 and strided arrays are converted; out-of-box values are clipped.
    for good in [[0.0, 1.0], np.array([0, 1]), np.array([0.0, 1.0]), np.array([[0.0, 9.0, 1.0]])[0, ::2], np.array([-5.0, 5.0])]:
        assert env.step(good)[0].shape == env.observation_space.shape


def test_a_0_d_action_is_refused_for_a_1_d_action_space():
    # Fuzz finding (issue 27): np.ascontiguousarray made a 0-d float64 action shape (1,), so
    # Pendulum took `np.array(0.5)` and `0.5` for its (1,) box.
    env = gym.make("crest_rl/Pendulum-v1").unwrapped
    env.reset(seed=0)
    for bad in [np.array(0.5), 0.5, np.float64(0.5), np.array(0.5, np.float32)]:
        with pytest.raises(ValueError, match=r"action must have shape \(1,\), got \(\)"):
            env.step(bad)
    assert env.step(np.array([0.5]))[0].shape == (3,)


def test_a_map_too_long_to_build_is_a_value_error_not_an_abort():
    # Fuzz finding (issue 27): map_config.exit_length=1e12 made reset() allocate 12 TB and abort
    # the interpreter (1e20: a Rust panic). In a subprocess, so that a regression fails this
    # test instead of killing the run.
    code = (
        "import crest_rl\n"
        "for v in (1e12, 1e20, 1e300):\n"
        "    try:\n"
        "        crest_rl.CrestEnv('MetaDrive-Tut-Hard-v0', map_config={'exit_length': v}).reset(seed=1000)\n"
        "    except ValueError as e:\n"
        "        assert 'map_config.exit_length must exceed 10 m and be at most 100000 m' in str(e), e\n"
        "    else:\n"
        "        raise SystemExit('accepted %r' % v)\n"
        "crest_rl.CrestVectorEnv('MetaDrive-Tut-Hard-v0', num_envs=2, map_config={'exit_length': 1e5}).reset(seed=1000)\n"
        "try:\n"
        "    crest_rl.CrestVectorEnv('MetaDrive-Tut-Hard-v0', num_envs=2, map_config={'exit_length': 1e12})\n"
        "except ValueError:\n"
        "    print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", (out.returncode, out.stdout, out.stderr[-2000:])
