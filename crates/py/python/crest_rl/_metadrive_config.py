"""MetaDrive 0.4.3's configuration for ``crest_rl.metadrive``: ``MetaDriveEnv.default_config()``
and ``SafeMetaDriveEnv.default_config()`` as data, the merge rules and errors of MetaDrive's
``Config``, the post-processing its constructor applies, which keys crest-rl's clone simulates,
and the translation of a merged config into the clone's keys.

Written from MetaDrive 0.4.3's behaviour (``metadrive/utils/config.py``, ``envs/base_env.py``,
``envs/metadrive_env.py``, ``envs/safe_metadrive_env.py``, ``component/map/pg_map.py``); nothing
here imports MetaDrive.

Key policy (docs/python.md, "For MetaDrive users"):

* simulated: ``SIMULATED`` (top level), ``SIMULATED_MAP`` (``map_config``) and ``SIMULATED_VEHICLE``
  (``vehicle_config`` and the ego's ``agent_configs["default_agent"]``): any value MetaDrive
  accepts there, checked again by the clone;
* inert: ``INERT`` and ``INERT_VEHICLE`` (also under ``traffic_vehicle_config``): any value; they
  only change what a window would draw or what MetaDrive logs, so they change nothing in an env
  without a window, in MetaDrive as in the clone;
* ``UNREAD``: ``SafeMetaDriveEnv``'s ``cost_to_reward``, any value: MetaDrive 0.4.3 reads it nowhere;
* every other key MetaDrive knows is accepted only at its default; another value raises
  ``UnsupportedConfigError`` naming the key;
* a key MetaDrive does not know raises MetaDrive's own ``KeyError``; a value of the wrong type
  MetaDrive's own ``AssertionError`` / ``TypeError``.
"""

import copy
import logging
import pathlib

import numpy as np


class UnsupportedConfigError(ValueError):
    """A MetaDrive config key that crest-rl's clone does not simulate, given a value other than
    its default. ``keys``: every such key, dotted (``vehicle_config.lidar.add_others_navi``);
    ``key``: the first."""

    def __init__(self, offenders):
        self.keys = [k for k, _, _ in offenders]
        self.key = self.keys[0]
        parts = [f"{k}={v!r} (MetaDrive's default: {d!r})" for k, v, d in offenders]
        super().__init__(
            "crest_rl.metadrive: MetaDrive config key"
            + ("s" if len(parts) > 1 else "")
            + " not simulated by crest-rl's clone, accepted only at MetaDrive's default: "
            + "; ".join(parts)
            + " (docs/python.md, 'For MetaDrive users', lists the keys)"
        )


class MetaDriveClass:
    """Stands for one of MetaDrive's classes in its defaults (``agent_policy=EnvInputPolicy``,
    the sensors, ...). The clone has none of them; only the default is accepted."""

    def __init__(self, module, name):
        self.__name__ = name
        self.__qualname__ = name
        self.module_path = module

    def __repr__(self):
        return f"<class '{self.module_path}.{self.__name__}'>"

    def __eq__(self, other):
        return isinstance(other, MetaDriveClass) and (other.module_path, other.__name__) == (self.module_path, self.__name__)

    def __hash__(self):
        return hash((self.module_path, self.__name__))

    def __deepcopy__(self, memo):
        return self


def _cls(module, name):
    return MetaDriveClass("metadrive." + module, name)


# ---------------------------------------------------------------------------------------------
# MetaDriveEnv.default_config() of MetaDrive 0.4.3: BaseEnv's keys in their order, then
# MetaDriveEnv's additions (crates/py/tests/test_metadrive_dropin.py compares it with the real one).

_BASE = dict(
    random_agent_model=False,
    agent_configs={"default_agent": dict(use_special_color=True, spawn_lane_index=(">", ">>", 0))},
    num_agents=1,
    is_multi_agent=False,
    allow_respawn=False,
    delay_done=0,
    agent_policy=_cls("policy.env_input_policy", "EnvInputPolicy"),
    manual_control=False,
    controller="keyboard",
    discrete_action=False,
    use_multi_discrete=False,
    discrete_steering_dim=5,
    discrete_throttle_dim=5,
    action_check=False,
    norm_pixel=True,
    stack_size=3,
    image_observation=False,
    agent_observation=None,
    horizon=None,
    truncate_as_terminate=False,
    use_chase_camera_follow_lane=False,
    camera_height=2.2,
    camera_dist=7.5,
    camera_pitch=None,
    camera_smooth=True,
    camera_smooth_buffer_size=20,
    camera_fov=65,
    prefer_track_agent=None,
    top_down_camera_initial_x=0,
    top_down_camera_initial_y=0,
    top_down_camera_initial_z=200,
    vehicle_config=dict(
        vehicle_model="default",
        enable_reverse=False,
        show_navi_mark=True,
        show_dest_mark=False,
        show_line_to_dest=False,
        show_line_to_navi_mark=False,
        show_navigation_arrow=True,
        use_special_color=False,
        no_wheel_friction=False,
        image_source="rgb_camera",
        navigation_module=_cls("component.navigation_module.node_network_navigation", "NodeNetworkNavigation"),
        spawn_lane_index=None,
        destination=None,
        spawn_longitude=5.0,
        spawn_lateral=0.0,
        spawn_position_heading=None,
        spawn_velocity=None,
        spawn_velocity_car_frame=False,
        overtake_stat=False,
        random_color=False,
        width=None,
        length=None,
        height=None,
        mass=None,
        scale=None,
        top_down_width=None,
        top_down_length=None,
        lidar=dict(num_lasers=240, distance=50, num_others=0, gaussian_noise=0.0, dropout_prob=0.0, add_others_navi=False),
        side_detector=dict(num_lasers=0, distance=50, gaussian_noise=0.0, dropout_prob=0.0),
        lane_line_detector=dict(num_lasers=0, distance=20, gaussian_noise=0.0, dropout_prob=0.0),
        show_lidar=False,
        show_side_detector=False,
        show_lane_line_detector=False,
        light=False,
    ),
    sensors=dict(
        lidar=(_cls("component.sensors.lidar", "Lidar"),),
        side_detector=(_cls("component.sensors.distance_detector", "SideDetector"),),
        lane_line_detector=(_cls("component.sensors.distance_detector", "LaneLineDetector"),),
    ),
    use_render=False,
    window_size=(1200, 900),
    physics_world_step_size=2e-2,
    decision_repeat=5,
    image_on_cuda=False,
    _render_mode="none",
    force_render_fps=None,
    force_destroy=False,
    num_buffering_objects=200,
    render_pipeline=False,
    daytime="19:00",
    shadow_range=50,
    multi_thread_render=True,
    multi_thread_render_mode="Cull",
    preload_models=True,
    disable_model_compression=True,
    disable_collision=False,
    map_region_size=1024,
    cull_lanes_outside_map=False,
    drivable_area_extension=7,
    height_scale=50,
    use_mesh_terrain=False,
    full_size_mesh=True,
    show_crosswalk=True,
    show_sidewalk=True,
    pstats=False,
    debug=False,
    debug_panda3d=False,
    debug_physics_world=False,
    debug_static_world=False,
    log_level=logging.INFO,
    show_coordinates=False,
    show_fps=True,
    show_logo=True,
    show_mouse=True,
    show_skybox=True,
    show_terrain=True,
    show_interface=True,
    show_policy_mark=False,
    show_interface_navi_mark=True,
    interface_panel=["dashboard"],
    record_episode=False,
    replay_episode=None,
    only_reset_when_replay=False,
    force_reuse_object_name=False,
    num_scenarios=1,
)

_METADRIVE_ENV = dict(
    start_seed=0,
    num_scenarios=1,
    map=3,
    block_dist_config=_cls("component.algorithm.blocks_prob_dist", "PGBlockDistConfig"),
    random_lane_width=False,
    random_lane_num=False,
    map_config=dict(type="block_num", config=None, lane_width=3.5, lane_num=3, exit_length=50, start_position=[0, 0]),
    store_map=True,
    traffic_density=0.1,
    need_inverse_traffic=False,
    traffic_mode="trigger",
    random_traffic=False,
    traffic_vehicle_config=dict(
        show_navi_mark=False,
        show_dest_mark=False,
        enable_reverse=False,
        show_lidar=False,
        show_lane_line_detector=False,
        show_side_detector=False,
    ),
    accident_prob=0.0,
    static_traffic_object=True,
    use_AI_protector=False,
    save_level=0.5,
    random_spawn_lane_index=True,
    vehicle_config=dict(
        navigation_module=_cls("component.navigation_module.node_network_navigation", "NodeNetworkNavigation")
    ),
    agent_configs={"default_agent": dict(use_special_color=True, spawn_lane_index=(">", ">>", 0))},
    success_reward=10.0,
    out_of_road_penalty=5.0,
    crash_vehicle_penalty=5.0,
    crash_object_penalty=5.0,
    crash_sidewalk_penalty=0.0,
    driving_reward=1.0,
    speed_reward=0.1,
    use_lateral_reward=False,
    crash_vehicle_cost=1.0,
    crash_object_cost=1.0,
    out_of_road_cost=1.0,
    out_of_route_done=False,
    out_of_road_done=True,
    on_continuous_line_done=True,
    on_broken_line_done=False,
    crash_vehicle_done=True,
    crash_object_done=True,
    crash_human_done=True,
)

#: ``SafeMetaDriveEnv.default_config()`` of MetaDrive 0.4.3: MetaDriveEnv's, updated with these
#: (``allow_add_new_key=True``: ``cost_to_reward`` is new, so it comes last).
_SAFE_METADRIVE_ENV = dict(
    num_scenarios=100,
    accident_prob=0.8,
    traffic_density=0.05,
    crash_vehicle_done=False,
    crash_object_done=False,
    cost_to_reward=False,
)

# ---------------------------------------------------------------------------------------------
# Which keys the clone simulates.

#: Top-level keys the clone simulates (any value MetaDrive accepts; the clone checks ranges).
SIMULATED = frozenset(
    """start_seed num_scenarios horizon truncate_as_terminate map random_lane_width random_lane_num
    store_map traffic_density need_inverse_traffic traffic_mode random_traffic accident_prob
    static_traffic_object random_spawn_lane_index success_reward out_of_road_penalty
    crash_vehicle_penalty crash_object_penalty crash_sidewalk_penalty driving_reward speed_reward
    use_lateral_reward crash_vehicle_cost crash_object_cost out_of_road_cost out_of_route_done
    out_of_road_done on_continuous_line_done on_broken_line_done crash_vehicle_done crash_object_done
    crash_human_done""".split()
)
#: ``map_config`` keys the clone simulates (``start_position`` is default-only).
SIMULATED_MAP = frozenset("type config lane_width lane_num exit_length".split())
#: Ego vehicle keys the clone simulates, dotted below ``vehicle_config`` (or the ego's
#: ``agent_configs["default_agent"]``). ``spawn_lane_index`` counts only in the ego's entry, as
#: in MetaDrive (its ``agent_configs`` entry overrides ``vehicle_config``'s).
SIMULATED_VEHICLE = frozenset(
    """lidar.num_lasers lidar.distance lidar.num_others lidar.gaussian_noise lidar.dropout_prob
    side_detector.num_lasers side_detector.distance lane_line_detector.num_lasers
    lane_line_detector.distance spawn_longitude spawn_lateral""".split()
)
#: Top-level keys with no effect without a window (GUI, rendering threads, logging): any value.
INERT = frozenset(
    """log_level show_fps show_logo show_mouse show_skybox show_interface show_policy_mark
    show_interface_navi_mark show_coordinates interface_panel multi_thread_render
    multi_thread_render_mode preload_models disable_model_compression daytime shadow_range""".split()
)
#: Vehicle keys with no effect without a window (marks, colours, sensor drawings), and the
#: detectors' noise keys, which MetaDrive 0.4.3 never reads: any value.
INERT_VEHICLE = frozenset(
    """show_navi_mark show_dest_mark show_line_to_dest show_line_to_navi_mark show_navigation_arrow
    use_special_color random_color show_lidar show_side_detector show_lane_line_detector
    side_detector.gaussian_noise side_detector.dropout_prob lane_line_detector.gaussian_noise
    lane_line_detector.dropout_prob""".split()
)

#: Top-level keys MetaDrive 0.4.3 has in a config but reads nowhere: any value. Only
#: ``SafeMetaDriveEnv``'s config has ``cost_to_reward`` (``MetaDriveEnv``'s merge refuses it as
#: unknown); the clone passes it on so that ``info`` carries ``total_cost``, as that class's does.
UNREAD = frozenset({"cost_to_reward"})

#: The clone's minimum accident probability (objects appear at all), MetaDrive's 1e-2.
_MIN_ACCIDENT_PROB = 1e-2


# ---------------------------------------------------------------------------------------------
# MetaDrive's Config: a nested mapping with attribute access, strict key and type checks.


def _keys_error(keys, existing):
    return KeyError(
        "'{}' does not exist in existing config. Please use config.update(...) to update the config. "
        "Existing keys: {}.".format(keys, existing)
    )


def _plain(value):
    if isinstance(value, Config):
        return value.get_dict()
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


class Config:
    """MetaDrive 0.4.3's ``metadrive.utils.Config``, as far as its users see it: ``c[key]`` and
    ``c.key``, a ``KeyError`` naming the key for one it lacks, ``update(new, allow_add_new_key,
    stop_recursive_update)`` with MetaDrive's rules (unknown keys ``KeyError``, a value of another
    type ``AssertionError("TypeError: key:value")``, a non-dict for a section ``TypeError``),
    ``get_dict()``, ``copy()``, ``is_identical()``, and ``unchangeable`` (``ValueError`` on a write).
    """

    def __init__(self, config=None, unchangeable=False):
        object.__setattr__(self, "_unchangeable", False)
        object.__setattr__(self, "_types", {})
        data = copy.deepcopy(_plain(config) if config is not None else {})
        object.__setattr__(self, "_config", {k: Config(v) if isinstance(v, dict) else v for k, v in data.items()})
        object.__setattr__(self, "_unchangeable", unchangeable)

    # -- mapping ------------------------------------------------------------------------------
    def _need(self, key):
        if key not in self._config:
            raise _keys_error(key, self._config.keys())

    def __getitem__(self, key):
        self._need(key)
        return self._config[key]

    def __getattr__(self, key):
        data = self.__dict__.get("_config")
        if data is not None and key in data:
            return data[key]
        raise AttributeError(key)

    def __setitem__(self, key, value):
        if self._unchangeable:
            raise ValueError("This config is not changeable!")
        self._config[key] = value

    def __setattr__(self, key, value):
        self.__setitem__(key, value)

    def __contains__(self, key):
        return key in self._config

    def __iter__(self):
        return iter(self._config)

    def __len__(self):
        return len(self._config)

    def __repr__(self):
        return repr(self._config)

    def __eq__(self, other):
        return isinstance(other, (Config, dict)) and self.get_dict() == _plain(other)

    __hash__ = None

    def keys(self):
        return self._config.keys()

    def values(self):
        return self._config.values()

    def items(self):
        return self._config.items()

    def get(self, key, *default):
        return self._config.get(key, *default)

    def pop(self, key):
        self._need(key)
        return self._config.pop(key)

    def get_dict(self):
        return {k: _plain(v) for k, v in self._config.items()}

    def copy(self, unchangeable=None):
        return Config(self, self._unchangeable if unchangeable is None else unchangeable)

    def is_identical(self, other):
        return _identical(self, other)

    def register_type(self, key, *types):
        """Also accept these types for ``key`` (``None`` among them: any type)."""
        self._need(key)
        self._types[key] = set(types)

    def set_unchangeable(self, unchangeable):
        object.__setattr__(self, "_unchangeable", unchangeable)

    # -- merging ------------------------------------------------------------------------------
    def _set(self, key, value, checked):
        self._need(key)
        if isinstance(value, np.ndarray) and len(value) == 1:
            value = value[0]
            if isinstance(value, np.floating):
                value = float(value)
            elif isinstance(value, np.integer):
                value = int(value)
        if isinstance(value, pathlib.Path):
            value = str(value)
        if self._unchangeable:
            raise ValueError("This config is not changeable!")
        old = self._config[key]
        if checked and old is not None and value is not None:
            ok = isinstance(value, type(old))
            if isinstance(old, Config):
                ok = ok or isinstance(value, dict)
            if isinstance(old, float):
                ok = ok or isinstance(value, int)
            if isinstance(old, int):
                ok = ok or isinstance(value, float)
            extra = self._types.get(key)
            if extra is not None:
                ok = ok or None in extra or type(value) in extra
            if not ok:
                raise AssertionError("TypeError: {}:{}".format(key, value))
        self._config[key] = value

    def update(self, new_dict, allow_add_new_key=True, stop_recursive_update=None):
        """Merges ``new_dict`` in as MetaDrive does. With ``allow_add_new_key=False`` (what
        ``MetaDriveEnv(config)`` uses) an unknown key is a ``KeyError`` and values are type-checked."""
        new = copy.deepcopy(_plain(new_dict) if new_dict else {})
        if not new:
            return self
        stop = stop_recursive_update or ()
        if not allow_add_new_key:
            unknown = set(new) - set(self._config)
            if unknown:
                raise _keys_error(unknown, self._config.keys())
        for key, value in new.items():
            if key not in self._config:
                self._config[key] = Config(value) if isinstance(value, dict) else value
                continue
            old = self._config[key]
            if isinstance(old, (dict, Config)):
                if key in stop:
                    self._set(key, value, not allow_add_new_key)
                    continue
                if isinstance(value, (dict, Config)):
                    if not isinstance(old, Config):
                        self._config[key] = old = Config(old)
                    old.update(value, allow_add_new_key=allow_add_new_key)
                    continue
                if not allow_add_new_key:
                    raise TypeError(
                        "Type error! The item {} has original type {} and updating type {}.".format(key, type(old), type(value))
                    )
            elif isinstance(value, (dict, Config)):
                raise AssertionError((key, type(value), allow_add_new_key))
            self._set(key, value, not allow_add_new_key)
        return self


def _identical(a, b):
    a_map, b_map = isinstance(a, (dict, Config)), isinstance(b, (dict, Config))
    if a_map or b_map:
        if not (a_map and b_map) or set(a.keys()) != set(b.keys()):
            return False
        return all(_identical(a[k], b[k]) for k in a.keys())
    return _same(a, b)


def _same(a, b):
    try:
        return bool(a == b)
    except (TypeError, ValueError):
        return False


def merge_config(old_dict, new_dict, new_keys_allowed=False):
    """``metadrive.utils.config.merge_config``: a deep merge into a new ``Config``; an unknown key
    is an ``Exception`` unless ``new_keys_allowed``."""
    merged = copy.deepcopy(_plain(old_dict) or {})
    _deep_update(merged, _plain(new_dict) or {}, new_keys_allowed)
    return Config(merged)


def merge_config_with_unknown_keys(old_dict, new_dict):
    """``merge_config(old, new, new_keys_allowed=True)``."""
    return merge_config(old_dict, new_dict, new_keys_allowed=True)


def _deep_update(into, new, new_keys_allowed):
    for key, value in new.items():
        if key not in into and not new_keys_allowed:
            raise Exception("Unknown config parameter `{}` ".format(key))
        if isinstance(into.get(key), dict) and isinstance(value, dict):
            _deep_update(into[key], value, new_keys_allowed)
        else:
            into[key] = value


def default_config():
    """``MetaDriveEnv.default_config()`` of MetaDrive 0.4.3, as a ``Config``."""
    c = Config(_BASE)
    c.update(_METADRIVE_ENV)
    c.register_type("map", str, int)
    c["map_config"].register_type("config", None)
    return c


def safe_default_config():
    """``SafeMetaDriveEnv.default_config()`` of MetaDrive 0.4.3, as a ``Config``."""
    c = default_config()
    c.update(_SAFE_METADRIVE_ENV, allow_add_new_key=True)
    return c


# ---------------------------------------------------------------------------------------------
# MetaDriveEnv's constructor: merge, post-process, check the keys, translate.


def merge(user_config, defaults=default_config):
    """``MetaDriveEnv.default_config().update(config, False, ["agent_configs", "sensors"])``,
    then the constructor's post-processing: MetaDrive's ``env.config``. ``defaults``: the env
    class's ``default_config`` (``safe_default_config`` for ``SafeMetaDriveEnv``)."""
    merged = defaults().update(user_config or {}, False, ["agent_configs", "sensors"])
    return _post_process(merged, defaults)


def _post_process(c, defaults=default_config):
    # BaseEnv: without a window or cameras there is no interface panel and no main camera.
    if not c["use_render"] and not c["image_observation"]:
        c["interface_panel"] = []
    sensors = defaults()["sensors"]
    sensors.update(c["sensors"])
    c["sensors"] = sensors
    c["_render_mode"] = "onscreen" if c["use_render"] else "none"
    # MetaDriveEnv: `map` fills map_config unless map_config was given (then `map` must be left alone).
    default = defaults()
    mc = c["map_config"]
    if c["map"] is None or not default["map_config"].is_identical(mc):
        mc = default["map_config"].copy(unchangeable=False).update(mc)
        assert default["map"] == c["map"]
    elif isinstance(c["map"], int):
        mc["type"], mc["config"] = "block_num", c["map"]
    elif isinstance(c["map"], str):
        mc["type"], mc["config"] = "block_sequence", c["map"]
    else:
        raise ValueError("Unkown easy map config: {} and original map config: {}".format(c["map"], mc))
    c["map_config"] = mc
    c["vehicle_config"]["norm_pixel"] = c["norm_pixel"]
    c["vehicle_config"]["random_agent_model"] = c["random_agent_model"]
    if not c["is_multi_agent"]:
        ego = Config(c["vehicle_config"])
        agents = c["agent_configs"]
        if "default_agent" not in agents:
            raise KeyError("default_agent")
        ego.update(agents["default_agent"])
        if not isinstance(agents, Config):
            agents = Config(agents)
        agents["default_agent"] = ego
        c["agent_configs"] = agents
    return c


_DEFAULT_FINAL = {}


def _default_final(defaults=default_config):
    final = _DEFAULT_FINAL.get(defaults)
    if final is None:
        final = _DEFAULT_FINAL[defaults] = merge({}, defaults)
    return final


def _leaves(c, prefix=()):
    for k, v in c.items():
        if isinstance(v, (Config, dict)) and len(v):
            yield from _leaves(v, prefix + (k,))
        else:
            yield prefix + (k,), v


def _lookup(c, path):
    for k in path:
        if not isinstance(c, (Config, dict)) or k not in c:
            return _MISSING
        c = c[k]
    return c


_MISSING = object()


class _NoSuchKey:
    def __repr__(self):
        return "none, not a key of MetaDrive's defaults"


_NO_SUCH_KEY = _NoSuchKey()
#: Keys the post-processing copies from the top level into vehicle_config (reported there).
_MIRRORED = ("norm_pixel", "random_agent_model")


def _equal(a, b):
    """Equal values, a bool only equal to a bool."""
    if isinstance(a, bool) != isinstance(b, bool):
        return False
    return _same(a, b)


def _allowed(path):
    head, rest = path[0], ".".join(path[1:])
    if len(path) == 1:
        return head in SIMULATED or head in INERT or head in UNREAD
    if head == "map_config":
        return rest in SIMULATED_MAP
    if head == "vehicle_config":
        return rest in SIMULATED_VEHICLE or rest in INERT_VEHICLE
    if head == "traffic_vehicle_config":
        return rest in INERT_VEHICLE
    if head == "agent_configs" and len(path) > 2 and path[1] == "default_agent":
        sub = ".".join(path[2:])
        return sub in SIMULATED_VEHICLE or sub in INERT_VEHICLE or sub == "spawn_lane_index"
    return False


def check_supported(user_config, final, defaults=default_config):
    """Raises ``UnsupportedConfigError`` naming every key the clone does not simulate that
    ``final`` (``merge(user_config, defaults)``) holds at a value other than MetaDrive's default."""
    default = _default_final(defaults)
    offenders = []
    # `_render_mode` is recomputed by the post-processing; MetaDrive says never to set it.
    if "_render_mode" in (user_config or {}) and not _same(user_config["_render_mode"], "none"):
        offenders.append(("_render_mode", user_config["_render_mode"], "none"))
    for path, value in _leaves(final):
        if _allowed(path) or path[-1] in _MIRRORED and path[0] in ("vehicle_config", "agent_configs"):
            continue
        if path == ("_render_mode",):  # recomputed from use_render, checked above
            continue
        if path[:2] == ("agent_configs", "default_agent"):
            # The ego's entry is vehicle_config updated with it: report what vehicle_config reports once.
            if _equal(_lookup(final, ("vehicle_config",) + path[2:]), value):
                continue
        want = _lookup(default, path)
        if want is _MISSING:
            offenders.append((".".join(path), value, _NO_SUCH_KEY))
        elif not _equal(value, want):
            offenders.append((".".join(path), value, want))
    if not final["is_multi_agent"]:
        ego = final["agent_configs"]["default_agent"]
        if not _spawn_lane(ego["spawn_lane_index"]):
            offenders.append(("agent_configs.default_agent.spawn_lane_index", ego["spawn_lane_index"], (">", ">>", 0)))
        if not final["static_traffic_object"] and abs(final["accident_prob"]) >= _MIN_ACCIDENT_PROB:
            offenders.append(("static_traffic_object", False, True))
    if offenders:
        raise UnsupportedConfigError(offenders)


def _spawn_lane(index):
    """The lane number of an ego spawn lane the clone can place the ego on (``(">", ">>", k)``,
    the first block's road), else ``None``."""
    if isinstance(index, (tuple, list)) and len(index) == 3 and tuple(index[:2]) == (">", ">>"):
        k = index[2]
        if isinstance(k, (int, np.integer)) and not isinstance(k, bool) and k >= 0:
            return int(k) + 1  # truthy for lane 0 too
    return None


def clone_kwargs(final):
    """The clone's keys (``crest_rl.CrestEnv("MetaDrive-v0", **kwargs)``) for a merged, checked
    config: every simulated key, with its merged value."""
    c = final
    ego = c["agent_configs"]["default_agent"]
    mc = c["map_config"]
    if mc["type"] == "block_num":
        if not isinstance(mc["config"], int) or isinstance(mc["config"], bool):
            raise AssertionError("When generating map by assigning block num, the parameter should be int")
        block_map = mc["config"]
    elif mc["type"] == "block_sequence":
        if not isinstance(mc["config"], str) or not mc["config"] or mc["config"].isdigit():
            raise ValueError(f"map_config['config'] must be a block-ID string for type 'block_sequence', got {mc['config']!r}")
        block_map = mc["config"]
    else:
        raise UnsupportedConfigError([("map_config.type", mc["type"], "block_num")])
    kw = {k: c[k] for k in sorted(SIMULATED - {"map"})}
    kw["map"] = block_map
    for k in ("lane_width", "lane_num", "exit_length"):
        kw[f"map_config.{k}"] = mc[k]
    for dotted in sorted(SIMULATED_VEHICLE):
        kw[f"vehicle_config.{dotted}"] = _lookup(ego, tuple(dotted.split(".")))
    kw["vehicle_config.spawn_lane_index"] = _spawn_lane(ego["spawn_lane_index"]) - 1
    if "cost_to_reward" in c:  # SafeMetaDriveEnv's config: info carries total_cost
        kw["cost_to_reward"] = bool(c["cost_to_reward"])
    kw["crest_seed_exact"] = True
    kw["crest_traffic_bodies"] = True
    return kw
