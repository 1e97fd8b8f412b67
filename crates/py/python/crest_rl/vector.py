"""A native vector env: N copies stepped in Rust by one call, with the GIL released."""

import gymnasium
import numpy as np
from gymnasium.error import ClosedEnvironmentError
from gymnasium.vector.utils import batch_space

from . import _args
from ._kwargs import box, flatten
from ._native import NativeVecEnv

try:  # Gymnasium ≥ 1.1
    from gymnasium.vector import AutoresetMode
except ImportError:  # Gymnasium 1.0 has only NextStep and no enum
    AutoresetMode = None

#: The most copies one vector env holds (as ``loop.num_envs`` in the CLI).
MAX_ENVS = 1024

#: Gymnasium's autoreset modes, by value (``AutoresetMode.NEXT_STEP.value == "NextStep"``) and name.
MODES = {"NextStep": "NEXT_STEP", "SameStep": "SAME_STEP", "Disabled": "DISABLED"}


def parse_autoreset_mode(value):
    """The mode's value (``"NextStep"``, ``"SameStep"`` or ``"Disabled"``) from an
    ``AutoresetMode``, its value or its name; ``None`` is Gymnasium's default, NextStep."""
    if value is None:
        return "NextStep"
    v = getattr(value, "value", value)  # an AutoresetMode (or an Enum of the same values)
    if isinstance(v, str):
        for mode, name in MODES.items():
            if v in (mode, name):
                return mode
    raise ValueError(f"autoreset_mode must be a gymnasium.vector.AutoresetMode or one of 'NextStep', 'SameStep', 'Disabled', got {value!r}")


def _metadata_mode(mode):
    # Gymnasium ≥ 1.1 expects the enum (make_vec warns otherwise); 1.0 has none, so the string.
    return AutoresetMode(mode) if AutoresetMode is not None else mode


class CrestVectorEnv(gymnasium.vector.VectorEnv):
    """``gymnasium.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point", autoreset_mode=…)``.

    Backed by crest-env's ``VecEnv``: a step writes observations, rewards and flags into
    arrays allocated once, with no per-env Python objects; copies run in parallel on Rust
    threads when ``threaded`` (default).

    ``autoreset_mode`` (a ``gymnasium.vector.AutoresetMode``, its value or its name), as
    Gymnasium's ``SyncVectorEnv``:

    - ``"NextStep"`` (default, Gymnasium's): the step that ends copy i's episode returns its
      last observation in ``obs[i]``; copy i's next step resets it (its action is unused) and
      returns the new episode's first observation with reward 0 and ``terminated`` /
      ``truncated`` False.
    - ``"SameStep"``: copy i is reset in the step that ends its episode: ``obs[i]`` is the new
      episode's first observation, ``info["final_obs"][i]`` the last one and
      ``info["final_info"]`` the last step's info (batched; ``info["_final_obs"][i]`` True).
      ``final_obs`` is laid out as the installed Gymnasium's ``VectorEnv._add_info`` lays it out
      (1.0: an ``(n, obs_dim)`` array with zero rows for the other copies; 1.4: an object array
      of rows and ``None``).
    - ``"Disabled"``: nothing is reset; ``reset(options={"reset_mask": mask})`` resets the copies
      whose mask is True. Stepping a copy whose episode ended before that is a ``ValueError``.

    ``info`` is batched as Gymnasium batches it (``info[key][i]`` with mask ``info["_" + key]``),
    but holds only the copies whose episode ended or began in this step (their step or reset
    info); the other copies' masks are False (SyncVectorEnv has every copy's info).

    ``reset(seed=…)``: a list gives one seed per copy (``None`` entries draw); an int ``s`` seeds
    copy i with ``s + i``; ``None`` draws: a copy never seeded gets a seed from this env's
    ``np_random``, the others continue their own RNG streams. A driving env's seeds must lie in
    its scenario range (``scenario_range``), so ``s + i`` must too.

    ``copy=True`` (default, as ``SyncVectorEnv``): ``step`` and ``reset`` return fresh arrays.
    ``copy=False``: they return the env's own buffers, which the next ``step`` or ``reset``
    overwrites (faster; copy what you keep).

    After ``close()``, ``step`` and ``reset`` raise ``gymnasium.error.ClosedEnvironmentError``.
    """

    metadata = {"autoreset_mode": _metadata_mode("NextStep"), "render_modes": []}

    def __init__(self, env_id, num_envs=1, threaded=True, autoreset_mode=None, copy=True, **kwargs):
        self._native = None
        self.env_id = env_id
        self.num_envs = _args.integer("num_envs", num_envs, 1, MAX_ENVS)
        threaded = _args.flag("threaded", threaded)
        self._copy = _args.flag("copy", copy)
        self._mode = parse_autoreset_mode(autoreset_mode)
        self.autoreset_mode = _metadata_mode(self._mode)
        self.metadata = {**type(self).metadata, "autoreset_mode": self.autoreset_mode}
        self._native = NativeVecEnv(env_id, flatten(kwargs), self.num_envs, threaded, self._mode)
        #: A driving env's ``(start_seed, start_seed + num_scenarios)``; ``None`` for the others.
        self.scenario_range = self._native.scenario_range()
        self.single_observation_space = box(self._native.observation_bounds())
        self.single_action_space = box(self._native.action_bounds())
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        n, d = self.num_envs, self.single_observation_space.shape[0]
        self._act_shape = (n, self.single_action_space.shape[0])
        self._obs = np.zeros((n, d), np.float32)
        self._final_obs = np.zeros((n, d), np.float32)
        self._rewards = np.zeros(n, np.float64)
        self._terminated = np.zeros(n, np.bool_)
        self._truncated = np.zeros(n, np.bool_)
        self._seeded = [False] * n
        # NextStep: the copies whose episode ended in the last step (their next step resets them).
        self._began = []

    def _open(self, what):
        if self._native is None:
            raise ClosedEnvironmentError(f"{what} on a closed CrestVectorEnv")
        return self._native

    def _seeds(self, seed):
        n, rng = self.num_envs, self.scenario_range
        if seed is None:
            return [None] * n
        if isinstance(seed, (list, tuple, np.ndarray)):
            if len(seed) != n:
                raise ValueError(f"seed: a list of seeds must have one per copy (num_envs={n}), got {len(seed)}")
            return [None if s is None else _args.seed(f"seed[{i}]", s, rng) for i, s in enumerate(seed)]
        s = _args.seed("seed", seed, rng)
        lo, hi = _args.seed_bounds(rng)
        if s + n - 1 > hi:
            raise ValueError(
                f"seed {s} gives copy i the seed {s} + i, up to {s + n - 1}, but every seed must lie in [{lo}, {hi}]"
                + (" (the scenario range); give one seed per copy (a list) or None" if rng is not None else "")
            )
        return [s + i for i in range(n)]

    def reset(self, *, seed=None, options=None):
        native = self._open("reset()")
        n = self.num_envs
        mask = None
        if options is not None:
            if not isinstance(options, dict):
                raise ValueError(f"options must be a dict or None, got {options!r}")
            if "reset_mask" in options:
                mask = options["reset_mask"]
                # Gymnasium ≥ 1.1's checks (SyncVectorEnv.reset), with its exception types.
                if not isinstance(mask, np.ndarray):
                    raise TypeError(f"`options['reset_mask']` must be a numpy array, got {type(mask)}")
                if mask.shape != (n,):
                    raise ValueError(f"`options['reset_mask']` must have shape `({n},)`, got {mask.shape}")
                if mask.dtype != np.bool_:
                    raise TypeError(f"`options['reset_mask']` must have `dtype=np.bool_`, got {mask.dtype}")
                if not mask.any():
                    raise ValueError(f"`options['reset_mask']` must contain a boolean array with at least one True value, got reset_mask={mask}")
                mask = mask.tolist()
        seeds = self._seeds(seed)
        if _args._is_int(seed):
            super().reset(seed=int(seed))  # seeds np_random, as VectorEnv.reset
        chosen = [i for i in range(n) if mask is None or mask[i]]
        for i in chosen:
            if seeds[i] is None and not self._seeded[i]:
                seeds[i] = int(self.np_random.integers(0, 2**63 - 1))
        native.reset(seeds, self._obs, mask)
        for i in chosen:
            self._seeded[i] = True
        self._terminated[chosen] = False
        self._truncated[chosen] = False
        if mask is None:
            self._began = []
        else:
            self._began = [i for i in self._began if not mask[i]]
        info = native.infos(chosen, True)
        return (self._obs.copy() if self._copy else self._obs), info

    def step(self, actions):
        native = self._native
        if native is None:
            raise ClosedEnvironmentError("step() on a closed CrestVectorEnv")
        a = _args.actions("actions", actions, self._act_shape)
        done = native.step(a, self._obs, self._rewards, self._terminated, self._truncated, self._final_obs)
        mode = self._mode
        if mode == "NextStep":
            began, self._began = self._began, done
            if began:
                info = native.infos(sorted(began + done) if done else began)
            elif done:
                info = native.infos(done)
            else:
                info = {}
        elif done and mode == "SameStep":
            # final_obs as the installed Gymnasium batches it (1.0: an (n, d) array with zero
            # rows; 1.4: an object array of rows and None), so through its own _add_info.
            info = {}
            for i in done:
                self._add_info(info, {"final_obs": self._final_obs[i].copy()}, i)
            info["final_info"] = native.infos(done)
            info["_final_info"] = info["_final_obs"].copy()
            info.update(native.infos(done, True))
        elif done:
            info = native.infos(done)
        else:
            info = {}
        if self._copy:
            return self._obs.copy(), self._rewards.copy(), self._terminated.copy(), self._truncated.copy(), info
        return self._obs, self._rewards, self._terminated, self._truncated, info

    def _final_info(self, i):
        """Copy i's last step info as a plain dict (MetaDrive's keys and Python types)."""
        return self._open("_final_info()").info(i)

    def close_extras(self, **kwargs):
        self._native = None
