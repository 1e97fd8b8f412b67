"""crest-rl's Python env worker: hosts one Gymnasium env or one MetaDrive env for the Rust
side (`crates/bridge`), which launches it as `python crest_worker.py` and talks to it over
stdin/stdout.

Protocol (all integers and floats little-endian). Every message is a frame
`u32 length | payload`; the payload's first byte is its kind.

Requests (Rust -> worker):
  b'I' json            init: {"kind": "gym"|"metadrive", "id": str, "overrides": [[key, value], ...]}
  b'R' u8 has_seed u64 seed      reset
  b'S' f32[act_dim]              step (the action, already validated and clipped)
  b'P'                           snapshot: the env's whole state
  b'L' bytes                     restore a snapshot (replied to like a reset)
  b'C'                           close (the worker replies b'K' and exits)
Replies (worker -> Rust):
  b'H' u32 obs_dim f32[obs_dim] low f32[obs_dim] high u32 act_dim f32[act_dim] low
       f32[act_dim] high u64 max_episode_steps (0 = none) json meta           to init
  b'O' f32[obs_dim] obs json info                                             to reset
  b'T' f64 reward u8 terminated u8 truncated u64 env_step_ns f32[obs_dim] obs json info
                                                                              to step
  b'B' bytes state       /  b'N' utf8 reason (cannot be saved)                to snapshot
  b'K'                                                                        to close
  b'E' u8 code utf8 message     any failure; codes: 1 unknown id, 2 bad config,
                                3 runtime error, 4 missing Python package

`env_step_ns` is the time the hosted env's own `step` took, so the Rust side can tell the
bridge's overhead from the env's cost. `info` holds the JSON-representable scalar entries of
the env's info dict (numpy scalars converted). Anything the env or a library prints to stdout
goes to stderr instead: fd 1 is moved to stderr at start, the protocol uses a private copy.
"""

import json
import os
import struct
import sys
import time
import traceback

UNKNOWN_ID, BAD_CONFIG, RUNTIME, MISSING_PACKAGE = 1, 2, 3, 4

# The course env ids (CS260R 2023 Fall, `assignment3/core/utils.py`; docs/metadrive-task.md#env-ids):
# MetaDriveEnv with these keys, everything else MetaDrive's defaults. `environment_num` of the
# course code is `num_scenarios` in metadrive-simulator 0.4.3. The course ran md-0.4.1.2, where
# reaching the horizon *terminates* the episode; `truncate_as_terminate` (plus the worker's
# rule below) reproduces that, as crest-env's native `MetaDrive-Tut-*` ids do. Override with
# `truncate_as_terminate=false` for 0.4.3's truncation.
_TUT = {"truncate_as_terminate": True}
METADRIVE_IDS = {
    # MetaDriveEnv defaults with md-HEAD's horizon (0.4.3 has none), truncating.
    "MetaDrive-v0": {"horizon": 1000},
    "MetaDrive-Tut-Easy-v0": dict(_TUT, map="S", num_scenarios=1, horizon=200, start_seed=1000),
    "MetaDrive-Tut-Hard-v0": dict(_TUT, start_seed=1000, num_scenarios=20, horizon=1000),
    "MetaDrive-Tut-Test-v0": dict(_TUT, start_seed=1000, num_scenarios=50, horizon=1000),
    # crest-rl's: the 30 Tut-Test scenarios Tut-Hard does not train on (Tut-Test holds Tut-Hard's 20).
    "MetaDrive-Tut-HeldOut-v0": dict(_TUT, start_seed=1020, num_scenarios=30, horizon=1000),
}
for _n in (1, 5, 10, 20, 50, 100):
    METADRIVE_IDS["MetaDrive-Tut-%dEnv-v0" % _n] = dict(_TUT, start_seed=0, num_scenarios=_n, horizon=1000)
# SafeMetaDriveEnv (its own defaults: 100 scenarios, accident_prob 0.8, traffic 0.05, crashes
# that do not end the episode) with md-HEAD's horizon, as MetaDrive-v0.
METADRIVE_IDS["MetaDrive-Safe-v0"] = {"horizon": 1000}
# The ids built from SafeMetaDriveEnv instead of MetaDriveEnv.
SAFE_IDS = {"MetaDrive-Safe-v0"}

# Short keys accepted as crest-env's `DriveConfig::set` accepts them.
_ALIASES = {
    "environment_num": "num_scenarios",
    "lane_width": "map_config.lane_width",
    "lane_num": "map_config.lane_num",
    "exit_length": "map_config.exit_length",
}


class WorkerError(Exception):
    def __init__(self, code, message):
        super().__init__(message)
        self.code = code


def drop_clone_keys(cfg):
    """Removes the clone's own keys from a MetaDrive config: every `crest_` key
    (`crest_seed_exact`, its alias `crest_seed_exact_map`, `crest_traffic_bodies`, ...) says
    how the clone imitates MetaDrive, which real MetaDrive is, so none is passed on (a trained
    run's config pins them, and MetaDrive rejects keys it does not know). Call it after taking
    the worker's own `crest_exact_reset`."""
    for key in [k for k in cfg if k.startswith("crest_")]:
        del cfg[key]


def parse_value(text):
    """`key=value` text as a Python value: JSON when it parses (numbers, true/false/null,
    lists, quoted strings), Python-style `True`/`False`/`None`, else the text itself."""
    t = text.strip()
    if t in ("True", "False", "None"):
        return {"True": True, "False": False, "None": None}[t]
    try:
        return json.loads(t)
    except ValueError:
        return t


def nested_config(base, overrides):
    cfg = json.loads(json.dumps(base))
    for key, value in overrides:
        key = _ALIASES.get(key.strip(), key.strip())
        parts = key.split(".")
        d = cfg
        for p in parts[:-1]:
            d = d.setdefault(p, {})
            if not isinstance(d, dict):
                raise WorkerError(BAD_CONFIG, "config key `%s`: `%s` is not a dict" % (key, p))
        d[parts[-1]] = parse_value(value)
    return cfg


def jsonable(v):
    """A JSON-representable version of an info value, or None to drop it."""
    if isinstance(v, (bool, str)) or v is None:
        return v
    if isinstance(v, int):
        return v
    if isinstance(v, float):
        return v if v == v and v not in (float("inf"), float("-inf")) else None
    item = getattr(v, "item", None)  # numpy scalars and 0-d arrays
    if item is not None and getattr(v, "ndim", 0) == 0:
        try:
            return jsonable(item())
        except (TypeError, ValueError):
            return None
    return None


def info_json(info):
    if not info:
        return b"{}"
    out = {}
    for k, v in info.items():
        j = jsonable(v)
        if j is not None:
            out[str(k)] = j
    return json.dumps(out, separators=(",", ":")).encode()


class Hosted:
    """One env and the numpy glue around it."""

    def __init__(self, spec):
        try:
            import numpy as np
        except ImportError as e:
            raise WorkerError(MISSING_PACKAGE, "Python package `numpy` is not installed (%s)" % e)
        self.np = np
        kind, env_id, overrides = spec["kind"], spec["id"], spec.get("overrides", [])
        self.kind = kind
        self.truncate_as_terminate = False
        self.rng = None
        self.last_obs = b""
        if kind == "gym":
            self.env = self._make_gym(env_id, overrides)
        elif kind == "metadrive":
            self.env = self._make_metadrive(env_id, overrides)
        else:
            raise WorkerError(UNKNOWN_ID, "unknown env kind `%s`" % kind)
        from gymnasium import spaces

        os_, as_ = self.env.observation_space, self.env.action_space
        if not isinstance(os_, spaces.Box):
            raise WorkerError(BAD_CONFIG, "observation space %s is not a Box" % (os_,))
        if not isinstance(as_, spaces.Box):
            raise WorkerError(BAD_CONFIG, "action space %s is not a Box (only continuous actions are bridged)" % (as_,))
        self.act_shape, self.act_dtype = as_.shape, as_.dtype
        self.obs_dim = int(np.prod(os_.shape))
        self.act_dim = int(np.prod(as_.shape))
        f4 = lambda a: np.asarray(a, dtype="<f4").reshape(-1)  # noqa: E731
        self.spaces = (f4(os_.low), f4(os_.high), f4(as_.low), f4(as_.high))

    def _make_gym(self, env_id, overrides):
        try:
            import gymnasium as gym
        except ImportError as e:
            raise WorkerError(MISSING_PACKAGE, "Python package `gymnasium` is not installed (%s)" % e)
        kwargs = {k.strip(): parse_value(v) for k, v in overrides}
        try:
            env = gym.make(env_id, **kwargs)
        except (gym.error.UnregisteredEnv, gym.error.DeprecatedEnv) as e:
            raise WorkerError(UNKNOWN_ID, str(e))
        except gym.error.DependencyNotInstalled as e:
            raise WorkerError(MISSING_PACKAGE, str(e))
        except ModuleNotFoundError as e:
            raise WorkerError(MISSING_PACKAGE, "Python package `%s` is not installed (%s)" % (e.name, e))
        except TypeError as e:
            raise WorkerError(BAD_CONFIG, "gym.make(%r, **%r): %s" % (env_id, kwargs, e))
        spec = env.spec
        self.max_steps = (spec.max_episode_steps if spec is not None else None) or 0
        return env

    def _make_metadrive(self, env_id, overrides):
        if env_id not in METADRIVE_IDS:
            raise WorkerError(UNKNOWN_ID, "no MetaDrive id `%s` (known: %s)" % (env_id, ", ".join(METADRIVE_IDS)))
        cfg = nested_config(METADRIVE_IDS[env_id], overrides)
        cfg.setdefault("log_level", 40)  # logging.ERROR: MetaDrive logs every episode end
        # Bullet keeps ~1e-9 traces of earlier episodes, so the same scenario and actions give
        # bit-identical trajectories only from a fresh engine: a seeded reset of a used env
        # rebuilds it (~0.7 s) unless `crest_exact_reset=false`.
        self.exact_reset = bool(cfg.pop("crest_exact_reset", True))
        drop_clone_keys(cfg)
        self.used = False
        try:
            if env_id in SAFE_IDS:
                from metadrive.envs.safe_metadrive_env import SafeMetaDriveEnv as cls
            else:
                from metadrive.envs.metadrive_env import MetaDriveEnv as cls
        except ModuleNotFoundError as e:
            raise WorkerError(MISSING_PACKAGE, "Python package `%s` is not installed (%s)" % (e.name, e))
        self.build = lambda: cls(json.loads(json.dumps(cfg)))
        try:
            env = self.build()
        except (KeyError, ValueError, TypeError, AssertionError) as e:
            raise WorkerError(BAD_CONFIG, "%s(%r): %s" % (cls.__name__, cfg, e))
        c = env.config
        self.truncate_as_terminate = bool(c["truncate_as_terminate"])
        self.start_seed, self.num_scenarios = int(c["start_seed"]), int(c["num_scenarios"])
        self.max_steps = int(c["horizon"] or 0)
        return env

    def reset(self, seed):
        np = self.np
        if self.kind == "metadrive":
            # MetaDrive draws an unseeded scenario on reset(None); keep runs reproducible
            # instead, as crest-env's native drive env: a seed in range is the scenario,
            # another maps to start_seed + seed mod num_scenarios, and reset(None) draws the
            # next scenario from an RNG seeded by the last seed.
            if seed is not None:
                self.rng = np.random.RandomState(seed % (2**32))
                lo, n = self.start_seed, self.num_scenarios
                scenario = seed if lo <= seed < lo + n else lo + seed % n
            else:
                if self.rng is None:
                    self.rng = np.random.RandomState()
                scenario = self.start_seed + int(self.rng.randint(self.num_scenarios))
            if seed is not None and self.used and self.exact_reset:
                self.env.close()
                self.env = self.build()
            self.used = True
            obs, info = self.env.reset(seed=scenario)
        else:
            obs, info = self.env.reset(seed=seed)
        self.last_obs = np.asarray(obs, dtype="<f4").tobytes()
        return self.last_obs, info_json(info)

    def step(self, action_bytes):
        a = self.np.frombuffer(action_bytes, dtype="<f4").reshape(self.act_shape).astype(self.act_dtype, copy=False)
        t0 = time.perf_counter_ns()
        obs, reward, terminated, truncated, info = self.env.step(a)
        dt = time.perf_counter_ns() - t0
        if self.truncate_as_terminate and terminated and truncated:
            truncated = False  # md-0.4.1.2: the horizon ends the episode as `done` only
        obs = self.np.asarray(obs, dtype="<f4").tobytes()
        self.last_obs = obs
        return float(reward), bool(terminated), bool(truncated), dt, obs, info_json(info)

    def snapshot(self):
        """The env (wrappers, RNG and step counters included) pickled with the last observation,
        or None with the reason when it cannot be saved."""
        if self.kind == "metadrive":
            return None, "MetaDrive envs hold Bullet and Panda3D state that cannot be saved"
        import pickle

        try:
            return pickle.dumps((self.env, self.last_obs), protocol=4), None
        except Exception as e:  # noqa: BLE001 - any env that does not pickle cannot be saved
            return None, "the env does not pickle (%s: %s)" % (type(e).__name__, e)

    def restore(self, state):
        import pickle

        env, obs = pickle.loads(state)
        self.env.close()
        self.env, self.last_obs = env, obs
        return obs

    def close(self):
        self.env.close()


def main():
    # The protocol's own stdout; fd 1 then points at stderr, so stray prints (Python or C)
    # cannot corrupt the frames.
    proto_out = os.dup(1)
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    inp = sys.stdin.buffer
    hdr = struct.Struct("<I")

    def send(payload):
        view = memoryview(hdr.pack(len(payload)) + payload)
        while view:
            n = os.write(proto_out, view)
            view = view[n:]

    def error(code, message):
        send(b"E" + bytes([code]) + message.encode("utf-8", "replace"))

    hosted = None
    step_hdr = struct.Struct("<cdBBQ")
    while True:
        h = inp.read(4)
        if len(h) < 4:
            break  # the Rust side went away
        (n,) = hdr.unpack(h)
        msg = inp.read(n)
        if len(msg) < n:
            break
        kind = msg[:1]
        try:
            if kind == b"S":
                if hosted is None:
                    raise WorkerError(RUNTIME, "step before init")
                r, te, tr, dt, obs, info = hosted.step(msg[1:])
                send(step_hdr.pack(b"T", r, te, tr, dt) + obs + info)
            elif kind == b"R":
                if hosted is None:
                    raise WorkerError(RUNTIME, "reset before init")
                seed = struct.unpack_from("<Q", msg, 2)[0] if msg[1] else None
                obs, info = hosted.reset(seed)
                send(b"O" + obs + info)
            elif kind == b"I":
                hosted = Hosted(json.loads(msg[1:].decode()))
                ol, oh, al, ah = hosted.spaces
                meta = json.dumps({"python": sys.version.split()[0]}).encode()
                send(
                    b"H"
                    + hdr.pack(hosted.obs_dim)
                    + ol.tobytes()
                    + oh.tobytes()
                    + hdr.pack(hosted.act_dim)
                    + al.tobytes()
                    + ah.tobytes()
                    + struct.pack("<Q", hosted.max_steps)
                    + meta
                )
            elif kind == b"P":
                if hosted is None:
                    raise WorkerError(RUNTIME, "snapshot before init")
                state, reason = hosted.snapshot()
                send(b"B" + state if state is not None else b"N" + reason.encode("utf-8", "replace"))
            elif kind == b"L":
                if hosted is None:
                    raise WorkerError(RUNTIME, "restore before init")
                send(b"O" + hosted.restore(msg[1:]) + b"{}")
            elif kind == b"C":
                if hosted is not None:
                    hosted.close()
                send(b"K")
                return
            else:
                raise WorkerError(RUNTIME, "unknown request %r" % kind)
        except WorkerError as e:
            error(e.code, str(e))
        except Exception as e:  # noqa: BLE001 - every env failure goes back to Rust
            # The traceback travels in the reply itself: read from stderr, it could arrive after
            # the reply (a race the Rust side cannot close).
            tb = traceback.format_exc()
            sys.stderr.write(tb)
            error(RUNTIME, "%s: %s\n%s" % (type(e).__name__, e, tb.rstrip()))


if __name__ == "__main__":
    main()
