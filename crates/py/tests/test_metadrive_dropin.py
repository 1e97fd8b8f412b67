"""crest_rl.metadrive: MetaDrive 0.4.3's MetaDriveEnv on the clone, and install() (issue 25 §1).

Real MetaDrive runs only in a subprocess (one engine per process, and this process must not have
it imported when install() is tested); one subprocess gathers everything compared against it.
"""

import importlib.util
import json
import os
import subprocess
import sys
import textwrap

import gymnasium as gym
import numpy as np
import pytest

import crest_rl
import crest_rl.metadrive as cm
from crest_rl.metadrive import MetaDriveEnv, SeedOutOfRangeError, UnsupportedConfigError

TUT_HARD = dict(num_scenarios=20, start_seed=1000, horizon=1000)

# Serialises a config the same way on both sides (tuples and MetaDrive's classes tagged), and
# describes an error (`err`) and an info dict's types (`kind`) the same way: the prelude of the
# real-MetaDrive scripts, and this module's own helpers.
SER = textwrap.dedent(
    """
    def ser(v):
        if isinstance(v, type) or type(v).__name__ == "MetaDriveClass":
            return {"class": v.__name__}
        if hasattr(v, "get_dict"):
            v = v.get_dict()
        if isinstance(v, dict):
            return {str(k): ser(x) for k, x in v.items()}
        if isinstance(v, tuple):
            return {"tuple": [ser(x) for x in v]}
        if isinstance(v, list):
            return [ser(x) for x in v]
        return v

    def err(make):
        try:
            make()
        except BaseException as e:
            return [type(e).__name__, str(e)]

    kind = lambda d: {k: [type(v).__name__, isinstance(v, bool), isinstance(v, int), isinstance(v, float)] for k, v in d.items()}
    """
)
ns = {}
exec(SER, ns)
ser, _err, _kind = ns["ser"], ns["err"], ns["kind"]

# User configs whose merged env.config is compared with MetaDrive's.
CONFIGS = [
    dict(log_level=50),
    dict(TUT_HARD, map="SCX", log_level=50, vehicle_config=dict(lidar=dict(num_lasers=120))),
    dict(map_config=dict(type="block_sequence", config="CS", lane_num=2), log_level=50),
    dict(agent_configs={"default_agent": {"spawn_lane_index": (">", ">>", 1)}}, random_spawn_lane_index=False, log_level=50),
]
# Configs MetaDrive itself rejects; the exception type and message are compared.
BAD = [
    "dict(foo=1)",
    "dict(vehicle_config=dict(lidar=dict(foo=1)))",
    "dict(environment_num=20)",
    "dict(traffic_density='x')",
    "dict(horizon={'a': 1})",
    "dict(map=4, map_config=dict(lane_num=2))",
    "dict(vehicle_config=3)",
]

REAL = (
    "import json, sys\n"
    + SER
    + textwrap.dedent(
        f"""
        from metadrive.envs.metadrive_env import MetaDriveEnv
        out = dict(default=ser(MetaDriveEnv.default_config()),
                   configs=[ser(MetaDriveEnv(c).config) for c in {CONFIGS!r}],
                   bad=[err(lambda: MetaDriveEnv(eval(b))) for b in {BAD!r}])
        env = MetaDriveEnv(dict({TUT_HARD!r}, log_level=50))
        out["seed"] = [err(lambda: env.reset(seed=s)) for s in (999, 1020)]
        env.close()
        for tat in (False, True):
            env = MetaDriveEnv(dict({TUT_HARD!r}, horizon=5, truncate_as_terminate=tat, log_level=50))
            _, info = env.reset(seed=1000)
            out["reset_info"] = kind(info)
            steps = [env.step([0.0, 1.0]) for _ in range(5)]
            out["step_info"] = kind(steps[0][4])
            out["horizon", tat] = [steps[-1][2], steps[-1][3], steps[3][2], steps[3][3]]
            env.close()
        out["horizon"] = [out.pop(("horizon", False)), out.pop(("horizon", True))]
        print("JSON" + json.dumps(out))
        """
    )
)


def run_real(script):
    """The JSON that `script` (run on real MetaDrive 0.4.3 in a subprocess) prints after `JSON`."""
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300, check=True)
    line = [l for l in out.stdout.splitlines() if l.startswith("JSON")][-1]
    return json.loads(line[4:])


@pytest.fixture(scope="module")
def real():
    """What real MetaDrive 0.4.3 says (one subprocess, a few seconds)."""
    return run_real(REAL)


# --- (c) the config merge ----------------------------------------------------------------------


def test_default_config_is_metadrive_0_4_3s(real):
    ours = ser(MetaDriveEnv.default_config())
    assert ours == real["default"]
    assert list(ours) == list(real["default"])  # the order MetaDrive's KeyError lists them in
    assert list(ours["vehicle_config"]) == list(real["default"]["vehicle_config"])


@pytest.mark.parametrize("i", range(len(CONFIGS)))
def test_merged_config_is_metadrive_env_config(real, i):
    assert ser(MetaDriveEnv(CONFIGS[i]).config) == real["configs"][i]


@pytest.mark.parametrize("i", range(len(BAD)))
def test_a_config_metadrive_rejects_gets_metadrives_error(real, i):
    ours = _err(lambda: MetaDriveEnv(eval(BAD[i])))
    want = real["bad"][i]
    assert ours is not None and ours[0] == want[0]
    if want[0] == "TypeError":  # names the Config class, whose module differs
        assert ours[1].split(" has original type")[0] == want[1].split(" has original type")[0]
    else:
        assert ours == want


def test_unknown_key_is_a_key_error_naming_it():
    with pytest.raises(KeyError, match="'{'lidar_rays'}' does not exist in existing config"):
        MetaDriveEnv(dict(lidar_rays=3))


@pytest.mark.parametrize(
    "config, key",
    [
        (dict(use_render=True), "use_render"),
        (dict(image_observation=True), "image_observation"),
        (dict(is_multi_agent=True, num_agents=2), "is_multi_agent"),
        (dict(decision_repeat=10), "decision_repeat"),
        (dict(discrete_action=True), "discrete_action"),
        (dict(manual_control=True), "manual_control"),
        (dict(sensors=dict(rgb_camera=("RGBCamera", 84, 84))), "sensors.rgb_camera"),
        (dict(vehicle_config=dict(enable_reverse=True)), "vehicle_config.enable_reverse"),
        (dict(vehicle_config=dict(lidar=dict(add_others_navi=True))), "vehicle_config.lidar.add_others_navi"),
        (dict(vehicle_config=dict(spawn_lane_index=(">", ">>", 1))), "vehicle_config.spawn_lane_index"),
        (dict(random_agent_model=True), "random_agent_model"),
        (dict(agent_configs={"default_agent": {"spawn_lane_index": ("1X0_0_", "1X0_1_", 0)}}), "agent_configs.default_agent.spawn_lane_index"),
        (dict(agent_configs={"default_agent": {"spawn_lane_index": (">", ">>", 0)}, "agent1": {}}), "agent_configs.agent1"),
        (dict(static_traffic_object=False, accident_prob=0.5), "static_traffic_object"),
        (dict(map_config=dict(type="pg_map_file", config="x")), "map_config.type"),
    ],
)
def test_a_key_the_clone_does_not_simulate_is_one_error_naming_it(config, key):
    with pytest.raises(UnsupportedConfigError) as e:
        MetaDriveEnv(config)
    assert isinstance(e.value, ValueError)
    assert key in e.value.keys and key in str(e.value)


def test_one_error_names_every_unsupported_key():
    with pytest.raises(UnsupportedConfigError) as e:
        MetaDriveEnv(dict(use_render=True, image_observation=True, vehicle_config=dict(enable_reverse=True)))
    assert sorted(e.value.keys) == ["image_observation", "use_render", "vehicle_config.enable_reverse"]


def test_default_values_and_inert_keys_are_accepted():
    # Every key at MetaDrive's default, given explicitly: the same env as no config.
    full = MetaDriveEnv(MetaDriveEnv.default_config().get_dict())
    plain = MetaDriveEnv()
    assert ser(full.config) == ser(plain.config)
    inert = MetaDriveEnv(dict(log_level=50, show_fps=False, show_logo=False, interface_panel=[], vehicle_config=dict(show_lidar=True, show_navi_mark=False)))
    a, b = full.reset(seed=0)[0], inert.reset(seed=0)[0]
    assert np.array_equal(a, b) and np.array_equal(a, plain.reset(seed=0)[0])


def test_simulated_keys_reach_the_clone():
    env = MetaDriveEnv(dict(vehicle_config=dict(lidar=dict(num_lasers=120, num_others=2))))
    assert env.observation_space.shape == (19 + 8 + 120,)
    # map_config.config with its type is the same map as `map`.
    a = MetaDriveEnv(dict(map="CS", start_seed=7)).reset(seed=7)[0]
    b = MetaDriveEnv(dict(map_config=dict(type="block_sequence", config="CS"), start_seed=7)).reset(seed=7)[0]
    assert np.array_equal(a, b)
    # The ego's spawn lane is its agent_configs entry, as in MetaDrive.
    ours = MetaDriveEnv(dict(agent_configs={"default_agent": {"spawn_lane_index": (">", ">>", 2)}}, random_spawn_lane_index=False))
    ref = gym.make("crest_rl/MetaDrive-v0", horizon=None, random_spawn_lane_index=False, vehicle_config={"spawn_lane_index": 2}).unwrapped
    assert np.array_equal(ours.reset(seed=0)[0], ref.reset(seed=0)[0])
    assert ours.config["agent_configs"]["default_agent"]["spawn_lane_index"] == (">", ">>", 2)


def test_config_is_locked():
    env = MetaDriveEnv(TUT_HARD)
    assert env.config["horizon"] == 1000 and env.config.horizon == 1000
    with pytest.raises(ValueError, match="not changeable"):
        env.config["horizon"] = 10
    with pytest.raises(KeyError, match="'nope' does not exist in existing config"):
        env.config["nope"]


# --- reset, seeds, info ----------------------------------------------------------------------


def test_a_seed_outside_the_range_is_metadrives_assertion_error(real):
    env = MetaDriveEnv(TUT_HARD)
    ours = [_err(lambda: env.reset(seed=s)) for s in (999, 1020)]
    assert [o[1] for o in ours] == [r[1] for r in real["seed"]]
    assert [r[0] for r in real["seed"]] == ["AssertionError"] * 2
    with pytest.raises(AssertionError, match=r"scenario_index \(seed\) should be in \[1000:1020\)"):
        env.reset(seed=5)
    assert issubclass(SeedOutOfRangeError, AssertionError) and issubclass(SeedOutOfRangeError, ValueError)
    for s in (1000, 1019):
        env.reset(seed=s)
        assert env.current_seed == s


def test_unseeded_resets_draw_scenarios_in_the_range():
    env = MetaDriveEnv(dict(num_scenarios=3, start_seed=40))
    assert env.current_seed is None
    seeds = set()
    for _ in range(30):
        _, info = env.reset()
        assert 40 <= env.current_seed < 43 and info["env_seed"] == env.current_seed
        seeds.add(env.current_seed)
    assert len(seeds) > 1


def test_spaces_info_and_horizon_as_metadrive_0_4_3():
    env = MetaDriveEnv(dict(TUT_HARD, horizon=5))
    assert env.observation_space == gym.spaces.Box(0.0, 1.0, (259,), np.float32)
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    assert isinstance(env, gym.Env) and env.start_seed == env.start_index == 1000 and env.num_scenarios == env.env_num == 20
    obs, info = env.reset(seed=1000)
    assert obs.dtype == np.float32 and info["policy"] == "EnvInputPolicy" and info["overtake_vehicle_num"] == 0
    for t in range(5):
        obs, reward, terminated, truncated, info = env.step([0.0, 2.0])
    assert type(reward) is float and info["action"] == [0.0, 1.0] and info["raw_action"] == (0.0, 1.0)
    assert truncated and not terminated and info["max_step"] and info["episode_length"] == 5
    with pytest.warns(UserWarning, match="returns None"):
        assert env.render() is None
    assert env.render(mode="topdown").dtype == np.uint8
    env.close()
    env.reset(seed=1001)  # as MetaDrive, an env can be reset after close()


# Info keys of MetaDrive's that the clone does not report (it does not model fuel or the
# navigation arrow); every other key is there with MetaDrive's type.
NOT_REPORTED = {"step_energy", "episode_energy", "navigation_command", "navigation_forward", "navigation_left", "navigation_right"}


def test_info_keys_and_types_are_metadrives(real):
    env = MetaDriveEnv(dict(TUT_HARD, horizon=5))
    _, reset_info = env.reset(seed=1000)
    step_info = env.step([0.0, 1.0])[4]
    for ours, theirs in ((_kind(reset_info), real["reset_info"]), (_kind(step_info), real["step_info"])):
        assert set(theirs) - set(ours) == NOT_REPORTED
        for k in set(theirs) & set(ours):
            same_name = ours[k][0] == theirs[k][0] or {ours[k][0], theirs[k][0]} == {"float", "float64"}
            assert same_name and ours[k][1:] == theirs[k][1:], (k, ours[k], theirs[k])


def test_the_horizon_ends_episodes_as_in_metadrive(real):
    got = []
    for tat in (False, True):
        env = MetaDriveEnv(dict(TUT_HARD, horizon=5, truncate_as_terminate=tat))
        env.reset(seed=1000)
        steps = [env.step([0.0, 1.0]) for _ in range(5)]
        got.append([steps[-1][2], steps[-1][3], steps[3][2], steps[3][3]])
    assert got == real["horizon"] == [[False, True, False, False], [True, True, False, False]]


# --- (b) the same episodes as crest_rl's Gymnasium env ------------------------------------------

ACTIONS = np.array([[0.0, 1.0]] * 20 + [[0.35, 0.6]] * 15 + [[-0.5, -0.3]] * 15, np.float32)


def test_first_50_steps_of_seeds_1000_to_1019_equal_the_gymnasium_envs():
    ours = MetaDriveEnv(dict(TUT_HARD))
    ref = gym.make("crest_rl/MetaDrive-v0", **TUT_HARD).unwrapped
    for seed in range(1000, 1020):
        o1, i1 = ours.reset(seed=seed)
        o2, i2 = ref.reset(seed=seed)
        assert np.array_equal(o1, o2), seed
        assert {k: i1[k] for k in i2} == i2
        for t, a in enumerate(ACTIONS):
            s1, s2 = ours.step(a), ref.step(a)
            assert np.array_equal(s1[0], s2[0]), (seed, t)
            assert s1[1:4] == s2[1:4], (seed, t)
            assert {k: s1[4][k] for k in s2[4]} == s2[4], (seed, t)
            if s2[2] or s2[3]:
                break


# --- install() ---------------------------------------------------------------------------------


def _metadrive_modules():
    return {n: m for n, m in sys.modules.items() if n == "metadrive" or n.startswith("metadrive.")}


def test_install_is_idempotent_and_uninstall_restores():
    before = _metadrive_modules()
    cm.install()
    try:
        cm.install()
        assert cm.installed() and sys.meta_path.count(cm._FINDER) == 1
        import metadrive
        import metadrive.envs.metadrive_env
        from metadrive import MetaDriveEnv as A
        from metadrive.envs import MetaDriveEnv as B
        from metadrive.utils.config import merge_config_with_unknown_keys
        from metadrive.version import VERSION

        assert A is B is metadrive.envs.metadrive_env.MetaDriveEnv is MetaDriveEnv
        from metadrive.envs import SafeMetaDriveEnv
        from metadrive.envs.safe_metadrive_env import SafeMetaDriveEnv as S

        assert SafeMetaDriveEnv is S is metadrive.SafeMetaDriveEnv is cm.SafeMetaDriveEnv
        assert VERSION == "0.4.3" and metadrive.CREST_RL_CLONE
        assert merge_config_with_unknown_keys({"a": {"b": 1}}, {"a": {"c": 2}}).get_dict() == {"a": {"b": 1, "c": 2}}
        assert importlib.util.find_spec("metadrive") is not None
        with pytest.raises(ModuleNotFoundError, match="provides only"):
            import metadrive.component.vehicle  # noqa: F401
        with pytest.raises(ImportError):
            from metadrive import ScenarioEnv  # noqa: F401
    finally:
        cm.uninstall()
    cm.uninstall()
    assert not cm.installed() and cm._FINDER not in sys.meta_path
    assert _metadrive_modules() == before


# --- (a) scripts run unchanged after install() -------------------------------------------------

# Runs a script after install() and reports whether real MetaDrive (or panda3d) got imported.
BOOT = textwrap.dedent(
    """
    import runpy, sys
    import crest_rl.metadrive
    crest_rl.metadrive.install()
    runpy.run_path(sys.argv[1], run_name="__main__")
    real = [n for n, m in sys.modules.items() if n.split(".")[0] in ("metadrive", "panda3d", "pygame")
            and not getattr(m, "CREST_RL_CLONE", False)]
    print("REAL_MODULES", real)
    """
)

COURSE_SCRIPT = textwrap.dedent(
    """
    # The course's register_metadrive pattern: a gym.Wrapper around MetaDriveEnv(config),
    # registered with gym.register and made with gym.make.
    import json
    import gymnasium as gym
    import numpy as np
    from metadrive.envs import MetaDriveEnv
    from metadrive.utils.config import merge_config_with_unknown_keys


    class MetaDriveEnvTut(gym.Wrapper):
        def __init__(self, config, *args, render_mode=None, **kwargs):
            self._render_mode = render_mode
            super().__init__(MetaDriveEnv(config))
            self.action_space = self.env.action_space

        def reset(self, *args, seed=None, render_mode=None, options=None, **kwargs):
            return self.env.reset(*args, **kwargs)  # the course ignores the seed

        def render(self):
            return self.env.render(mode=self._render_mode)


    def _make_env(*args, **kwargs):
        return MetaDriveEnvTut(*args, **kwargs)


    gym.register(id="MetaDrive-Tut-Hard-v0", entry_point=_make_env,
                 kwargs={"config": dict(start_seed=1000, num_scenarios=20, horizon=1000)})
    env = gym.make("MetaDrive-Tut-Hard-v0")
    obs, info = env.reset()
    assert env.observation_space.contains(obs)
    episodes, steps, seeds = 0, 0, set()
    while episodes < 3:
        obs, reward, terminated, truncated, info = env.step(np.array([0.0, 0.6]))
        steps += 1
        if terminated or truncated:
            episodes += 1
            seeds.add(info["env_seed"])
            obs, info = env.reset()
    env.close()
    print("RESULT", json.dumps(dict(episodes=episodes, steps=steps, seeds=sorted(seeds),
                                    cls=type(env.unwrapped).__module__)))
    """
)

CLEANRL_SCRIPT = textwrap.dedent(
    """
    # CleanRL-style: an env factory with RecordEpisodeStatistics, SyncVectorEnv, a loop of
    # random actions.
    import json
    import gymnasium as gym
    import numpy as np
    import metadrive
    from metadrive import MetaDriveEnv


    class SeedOnlyReset(gym.Wrapper):  # MetaDrive 0.4.3's reset takes no `options`
        def reset(self, *, seed=None, options=None):
            return self.env.reset(seed=seed)


    def make_env(idx):
        def thunk():
            env = MetaDriveEnv(dict(num_scenarios=20, start_seed=1000, horizon=1000, log_level=50))
            env = SeedOnlyReset(env)
            env = gym.wrappers.RecordEpisodeStatistics(env)
            return env
        return thunk


    envs = gym.vector.SyncVectorEnv([make_env(i) for i in range(1)])
    obs, _ = envs.reset(seed=1000)
    rng = np.random.default_rng(0)
    returns = []
    for step in range(3000):
        actions = np.stack([envs.single_action_space.sample() for _ in range(envs.num_envs)])
        actions[:, 1] = 0.5
        obs, rewards, terminations, truncations, infos = envs.step(actions)
        if "episode" in infos:
            returns.extend(infos["episode"]["r"][infos["_episode"]].tolist())
    envs.close()
    print("RESULT", json.dumps(dict(episodes=len(returns), obs_shape=list(obs.shape), clone=metadrive.CREST_RL_CLONE)))
    """
)


def _run_installed(tmp_path, script):
    path = tmp_path / "script.py"
    path.write_text(script)
    out = subprocess.run([sys.executable, "-c", BOOT, str(path)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    lines = out.stdout.splitlines()
    result = json.loads([l for l in lines if l.startswith("RESULT ")][-1][len("RESULT "):])
    real_modules = [l for l in lines if l.startswith("REAL_MODULES")][-1]
    return result, real_modules


def test_the_courses_register_metadrive_pattern_runs_unchanged_after_install(tmp_path):
    result, real_modules = _run_installed(tmp_path, COURSE_SCRIPT)
    assert real_modules == "REAL_MODULES []"
    assert result["episodes"] == 3 and result["cls"] == "crest_rl.metadrive"
    assert all(1000 <= s < 1020 for s in result["seeds"])


def test_a_cleanrl_style_script_runs_unchanged_after_install(tmp_path):
    result, real_modules = _run_installed(tmp_path, CLEANRL_SCRIPT)
    assert real_modules == "REAL_MODULES []"
    assert result["clone"] is True and result["obs_shape"] == [1, 259] and result["episodes"] >= 1


def test_without_install_the_scripts_would_import_real_metadrive():
    # The scripts' imports resolve to real MetaDrive in a fresh interpreter; install() is what
    # changes that (checked without importing it: find_spec only locates the package).
    code = "import importlib.util; print(importlib.util.find_spec('metadrive').origin)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert "site-packages" in out.stdout and os.path.basename(os.path.dirname(out.stdout.strip())) == "metadrive"
