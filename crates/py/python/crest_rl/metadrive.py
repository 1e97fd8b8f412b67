"""MetaDrive's classes on crest-rl's clone: ``MetaDriveEnv(config)`` and ``SafeMetaDriveEnv(config)``
as MetaDrive 0.4.3 has them, and ``install()``, which makes ``import metadrive`` give these classes.

One line changes a MetaDrive script::

    from crest_rl.metadrive import MetaDriveEnv       # was: from metadrive.envs import MetaDriveEnv

    env = MetaDriveEnv(dict(num_scenarios=20, start_seed=1000, horizon=1000))
    obs, info = env.reset(seed=1000)
    obs, reward, terminated, truncated, info = env.step([0.0, 1.0])

(``SafeMetaDriveEnv`` likewise, for ``from metadrive.envs import SafeMetaDriveEnv``), or, for a
script that cannot be edited, before it runs::

    import crest_rl.metadrive
    crest_rl.metadrive.install()                       # `import metadrive` now gives the clone

The config is merged over MetaDrive 0.4.3's defaults by MetaDrive's rules: an unknown key is
MetaDrive's ``KeyError``, a value of the wrong type MetaDrive's ``AssertionError``. A key MetaDrive
has but the clone does not simulate (a window, cameras, image observations, several agents,
physics settings, ...) is accepted at its default only; another value is
``UnsupportedConfigError`` (a ``ValueError``) naming the key. Which keys are which:
``crest_rl._metadrive_config`` and docs/python.md ("For MetaDrive users").
"""

import importlib.abc
import importlib.machinery
import operator
import sys
import types

import gymnasium
import numpy as np

from . import _metadrive_config as _cfg
from ._metadrive_config import Config, UnsupportedConfigError, merge_config, merge_config_with_unknown_keys
from .envs import CrestEnv

__all__ = [
    "MetaDriveEnv",
    "SafeMetaDriveEnv",
    "Config",
    "UnsupportedConfigError",
    "SeedOutOfRangeError",
    "install",
    "uninstall",
    "installed",
    "merge_config",
    "merge_config_with_unknown_keys",
    "METADRIVE_VERSION",
]

#: The MetaDrive release whose config, rules and env the clone follows.
METADRIVE_VERSION = "0.4.3"

_TOP_DOWN = ("top_down", "topdown", "bev", "birdview")
#: Info keys MetaDrive adds that are constants here: no overtaking count (0.4.3 always reports 0
#: with its default `overtake_stat=False`), the ego driven by the given actions.
_EXTRA_INFO = {"overtake_vehicle_num": 0, "policy": "EnvInputPolicy"}


class SeedOutOfRangeError(AssertionError, ValueError):
    """``reset(seed)`` outside ``[start_seed, start_seed + num_scenarios)``. MetaDrive raises an
    ``AssertionError`` with this message; this is one, and also a ``ValueError`` as crest_rl's
    Gymnasium envs raise."""


class MetaDriveEnv(gymnasium.Env):
    """MetaDrive 0.4.3's ``MetaDriveEnv``, simulated by crest-rl's clone (Rust).

    ``config``: MetaDrive's config dict, merged over ``MetaDriveEnv.default_config()``.

    What matches MetaDrive: ``config`` (the merged, post-processed ``Config``, locked here),
    ``observation_space`` and ``action_space`` (``Box``, float32), ``reset(seed=None)`` (a seed must
    lie in ``[start_seed, start_seed + num_scenarios)``, else ``SeedOutOfRangeError``, an
    ``AssertionError`` as in MetaDrive; no seed: a uniform scenario from OS entropy), ``step(action)``
    (``obs, reward, terminated, truncated, info``; the action is clipped to [-1, 1]), ``close()``,
    ``current_seed``, ``start_seed`` / ``start_index``, ``num_scenarios``, ``env_num``, and ``info``'s
    keys and types, except ``step_energy``, ``episode_energy`` and ``navigation_*``, which the
    clone does not report. The clone's observations, rewards and events are crest_rl's
    ``MetaDrive-v0`` env's with the same keys (docs/fidelity.md says how close they are to
    MetaDrive's).

    Differences: ``reset`` also takes ``options=None`` (Gymnasium's wrappers pass it; MetaDrive's
    ``reset`` rejects it); several envs may live in one process; ``render(mode="topdown")``
    returns the clone's own top-down picture (``[H, W, 3]`` uint8), not MetaDrive's pygame drawing,
    and ``render()`` without a mode returns ``None`` (MetaDrive without a window does the same);
    ``current_seed`` is ``None`` before the first reset; MetaDrive's engine objects (``env.engine``,
    ``env.agent``, ``env.current_map``) do not exist.
    """

    #: The clone's env id this class runs (every simulated key is passed explicitly).
    _NATIVE_ID = "MetaDrive-v0"

    @classmethod
    def default_config(cls):
        """MetaDrive 0.4.3's ``MetaDriveEnv.default_config()``: a fresh ``Config``."""
        return _cfg.default_config()

    def __init__(self, config=None):
        user = {} if config is None else _cfg._plain(config)
        if not isinstance(user, dict):
            raise TypeError(f"config must be a dict, got {type(config).__name__}")
        final = _cfg.merge(user, self.default_config)
        _cfg.check_supported(user, final, self.default_config)
        kwargs = _cfg.clone_kwargs(final)
        self._env = CrestEnv(self._NATIVE_ID, render_mode="rgb_array", **kwargs)
        final.set_unchangeable(True)
        self.config = final
        self.observation_space = self._env.observation_space
        self.action_space = self._env.action_space
        self.start_seed = self.start_index = int(final["start_seed"])
        self.num_scenarios = self.env_num = int(final["num_scenarios"])
        self._entropy = np.random.default_rng()
        self._current_seed = None

    @property
    def current_seed(self):
        """The scenario seed of the current episode (``None`` before the first reset)."""
        return self._current_seed

    def reset(self, seed=None, *, options=None):
        """Starts the episode of scenario ``seed``; returns ``(obs, info)``."""
        if options:
            raise TypeError(f"MetaDrive's reset takes no options, got {options!r}")
        lo, n = self.start_index, self.num_scenarios
        if seed is None:
            seed = int(self._entropy.integers(lo, lo + n))
        else:
            seed = operator.index(seed)
            if not lo <= seed < lo + n:
                raise SeedOutOfRangeError("scenario_index (seed) should be in [{}:{})".format(lo, lo + n))
        obs, info = self._env.reset(seed=seed)
        info.update(_EXTRA_INFO)
        self._current_seed = seed
        return obs, info

    def step(self, actions):
        """One step of 0.1 s; returns ``(obs, reward, terminated, truncated, info)``."""
        if isinstance(actions, dict):
            raise TypeError("a dict of actions is for MetaDrive's multi-agent envs; give one action")
        a = np.asarray(actions, dtype=np.float32).reshape(-1)
        obs, reward, terminated, truncated, info = self._env.step(a)
        clipped = [-1.0 if x < -1.0 else 1.0 if x > 1.0 else x for x in a.tolist()]
        info.update(_EXTRA_INFO)
        info["action"] = clipped
        info["raw_action"] = tuple(clipped[:2])
        return obs, reward, terminated, truncated, info

    def render(self, text=None, mode=None, *args, **kwargs):
        """``mode="topdown"`` (or "top_down", "bev", "birdview"): the clone's top-down picture;
        no mode: ``None``, as MetaDrive without a window."""
        if mode in _TOP_DOWN:
            if args or kwargs:
                raise TypeError(f"the clone's top-down picture takes no drawing options, got {args or kwargs!r}")
            return self._env.render()
        gymnasium.logger.warn("MetaDriveEnv.render() without mode='topdown' returns None (no window in the clone)")
        return None

    def close(self):
        """Ends the env (the clone holds no engine; a later ``reset`` starts again, as in MetaDrive)."""
        self._env.close()


class SafeMetaDriveEnv(MetaDriveEnv):
    """MetaDrive 0.4.3's ``SafeMetaDriveEnv`` (safe RL: crashes cost and do not end the episode),
    simulated by crest-rl's clone: ``MetaDriveEnv`` with other defaults and the episode's cost.

    ``default_config()``: ``MetaDriveEnv.default_config()`` updated with ``num_scenarios=100``,
    ``accident_prob=0.8``, ``traffic_density=0.05``, ``crash_vehicle_done=False``,
    ``crash_object_done=False`` and the new key ``cost_to_reward=False`` (last, as in MetaDrive).
    ``cost_to_reward`` is accepted at any value MetaDrive's type check lets through: MetaDrive
    0.4.3 reads it nowhere (the reward never includes the cost), and neither does the clone.
    ``horizon`` stays ``None`` as in 0.4.3 (crest_rl's ``MetaDrive-Safe-v0`` id has 1000).

    ``info`` has ``MetaDriveEnv``'s keys plus ``total_cost``, the episode's summed ``cost`` (this
    step's included; in the reset's info the reset's cost, 0); ``episode_cost`` is the same sum,
    set to 0 by ``reset()``. Everything else is ``MetaDriveEnv``'s, and the episodes are crest_rl's
    ``MetaDrive-Safe-v0`` env's with the same keys.

    Difference: ``default_config`` is also a classmethod (``SafeMetaDriveEnv.default_config()``);
    MetaDrive 0.4.3 defines it on instances only, so there the class call is a ``TypeError``.
    """

    _NATIVE_ID = "MetaDrive-Safe-v0"

    @classmethod
    def default_config(cls):
        """MetaDrive 0.4.3's ``SafeMetaDriveEnv().default_config()``: a fresh ``Config``."""
        return _cfg.safe_default_config()

    def __init__(self, config=None):
        super().__init__(config)
        self.episode_cost = 0

    def reset(self, seed=None, *, options=None):
        """Starts the episode of scenario ``seed``, ``episode_cost`` at 0; returns ``(obs, info)``."""
        self.episode_cost = 0
        obs, info = super().reset(seed, options=options)
        # MetaDrive computes the reset's cost too (0 unless the ego starts in a crash) and adds it.
        self.episode_cost += info["cost"]
        info["total_cost"] = self.episode_cost
        return obs, info

    def step(self, actions):
        """One step of 0.1 s; returns ``(obs, reward, terminated, truncated, info)``."""
        obs, reward, terminated, truncated, info = super().step(actions)
        self.episode_cost = info["total_cost"]
        return obs, reward, terminated, truncated, info


# ---------------------------------------------------------------------------------------------
# install(): `import metadrive` gives the clone.

_PROVIDED = {
    "metadrive": ("MetaDriveEnv", "SafeMetaDriveEnv"),
    "metadrive.envs": ("MetaDriveEnv", "SafeMetaDriveEnv"),
    "metadrive.envs.metadrive_env": ("MetaDriveEnv",),
    "metadrive.envs.safe_metadrive_env": ("SafeMetaDriveEnv",),
    "metadrive.utils": ("Config", "merge_config", "merge_config_with_unknown_keys"),
    "metadrive.utils.config": ("Config", "merge_config", "merge_config_with_unknown_keys"),
    "metadrive.version": ("VERSION",),
}

_state = {"saved": None, "modules": None}


def _provided_list():
    return ", ".join(f"{m}.{n}" for m, names in _PROVIDED.items() for n in names)


class _StandInFinder(importlib.abc.MetaPathFinder):
    """Refuses, with a clear message, any ``metadrive.*`` module the stand-in does not provide."""

    def find_spec(self, fullname, path=None, target=None):
        if (fullname == "metadrive" or fullname.startswith("metadrive.")) and fullname not in _PROVIDED:
            raise ModuleNotFoundError(
                f"No module named {fullname!r}: crest_rl.metadrive.install() replaced MetaDrive with "
                f"crest-rl's clone, which provides only {_provided_list()}",
                name=fullname,
            )
        return None


_FINDER = _StandInFinder()


def _module_getattr(modname):
    def __getattr__(name):
        raise AttributeError(
            f"module {modname!r} (crest-rl's MetaDrive stand-in) has no attribute {name!r}; "
            f"it provides only {_provided_list()}"
        )

    return __getattr__


def _build_modules():
    objects = {
        "MetaDriveEnv": MetaDriveEnv,
        "SafeMetaDriveEnv": SafeMetaDriveEnv,
        "Config": Config,
        "merge_config": merge_config,
        "merge_config_with_unknown_keys": merge_config_with_unknown_keys,
        "VERSION": METADRIVE_VERSION,
    }
    mods = {}
    for name, names in _PROVIDED.items():
        is_pkg = name in ("metadrive", "metadrive.envs", "metadrive.utils")
        m = types.ModuleType(name, f"crest-rl's stand-in for MetaDrive {METADRIVE_VERSION}'s {name} (crest_rl.metadrive.install()).")
        m.__spec__ = importlib.machinery.ModuleSpec(name, None, is_package=is_pkg)
        if is_pkg:
            m.__path__ = []
        for n in names:
            setattr(m, n, objects[n])
        m.__getattr__ = _module_getattr(name)
        m.CREST_RL_CLONE = True
        mods[name] = m
    for name, m in mods.items():
        parent, _, child = name.rpartition(".")
        if parent:
            setattr(mods[parent], child, m)
    return mods


def installed():
    """Whether ``install()`` is in effect in this process."""
    mods = _state["modules"]
    return _state["saved"] is not None and mods is not None and sys.modules.get("metadrive") is mods["metadrive"]


def install():
    """Makes ``import metadrive`` give crest-rl's clone in this process, for scripts that cannot
    be edited. Idempotent; ``uninstall()`` undoes it.

    Replaces (as ``sys.modules`` entries of a small stand-in package): ``metadrive`` and
    ``metadrive.envs`` (each with ``MetaDriveEnv`` and ``SafeMetaDriveEnv``, this module's),
    ``metadrive.envs.metadrive_env`` (``MetaDriveEnv``), ``metadrive.envs.safe_metadrive_env``
    (``SafeMetaDriveEnv``), ``metadrive.utils`` and ``metadrive.utils.config`` (``Config``,
    ``merge_config``, ``merge_config_with_unknown_keys``), and ``metadrive.version``
    (``VERSION = "0.4.3"``). So ``from metadrive.envs import MetaDriveEnv``, ``from metadrive
    import MetaDriveEnv`` and ``metadrive.envs.metadrive_env.MetaDriveEnv`` are
    ``crest_rl.metadrive.MetaDriveEnv``, and ``from metadrive.envs import SafeMetaDriveEnv`` (or
    ``from metadrive.envs.safe_metadrive_env import SafeMetaDriveEnv``) is
    ``crest_rl.metadrive.SafeMetaDriveEnv``.

    Does not replace anything else: every other ``metadrive.*`` module (other envs such as
    ``ScenarioEnv`` or the multi-agent ones, policies, ``metadrive.constants``, the engine, the
    sensors) is a ``ModuleNotFoundError`` saying so, and a name the stand-in lacks an
    ``AttributeError``; real MetaDrive is never imported. Modules that had already imported real
    MetaDrive keep their references to it; its ``sys.modules`` entries are set aside and
    ``uninstall()`` puts them back. Other processes (``AsyncVectorEnv`` workers started with
    "spawn" or "forkserver") need their own ``install()``; forked ones inherit it.
    """
    if installed():
        return
    if _state["modules"] is None:
        _state["modules"] = _build_modules()
    saved = {n: m for n, m in sys.modules.items() if n == "metadrive" or n.startswith("metadrive.")}
    for n in saved:
        del sys.modules[n]
    sys.modules.update(_state["modules"])
    if _FINDER not in sys.meta_path:
        sys.meta_path.insert(0, _FINDER)
    _state["saved"] = saved


def uninstall():
    """Undoes ``install()``: removes the stand-in's modules (all of ``install()``'s, from
    ``metadrive`` to ``metadrive.envs.safe_metadrive_env``) and puts back whatever ``metadrive``
    modules were there before. Idempotent."""
    saved = _state["saved"]
    if saved is None:
        return
    mods = _state["modules"] or {}
    for n, m in mods.items():
        if sys.modules.get(n) is m:
            del sys.modules[n]
    while _FINDER in sys.meta_path:
        sys.meta_path.remove(_FINDER)
    sys.modules.update(saved)
    _state["saved"] = None
