"""Hypothesis fuzzing of crest_rl's Python API (issue 27): env kwargs, seeds, actions, vector
sizes and facility_location's arrays and arguments. Property: every call either raises a
documented exception (ValueError or TypeError; KeyError for an unknown env id) or returns a
correct result (shapes, dtypes, finite values, indices in range, weights as documented), and
never crashes the interpreter.

Each target runs in its own process (crates/py/tests/test_fuzz.py starts them), so that an
interpreter abort is a failed test, not a dead test run; its address space is capped
(RLIMIT_AS), so a runaway allocation aborts instead of swapping.

    python crates/py/tests/fuzz_api.py TARGET --profile ci       # fixed seed, fast (the suite's)
    python crates/py/tests/fuzz_api.py all --profile long --minutes 10

``long``: random seeds, rounds of examples until the time is up; prints the number of examples
run per target. Exit status 1 on the first failing example (Hypothesis prints it).
"""

import argparse
import math
import os
import resource
import sys
import time

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

DOCUMENTED = (ValueError, TypeError)
COUNT = {"examples": 0, "ok": 0}
# CREST_FUZZ_TRACE=FILE: each example's arguments are written there (flushed) before the call,
# so the last line names the example that killed the interpreter.
_TRACE = open(os.environ["CREST_FUZZ_TRACE"], "w", buffering=1) if os.environ.get("CREST_FUZZ_TRACE") else None


def trace(*args):
    COUNT["examples"] += 1
    if _TRACE is not None:
        _TRACE.write(repr(args)[:4000] + "\n")

# ---------------------------------------------------------------- strategies

ODD_VALUES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.integers(min_value=-3, max_value=300),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-2.0, max_value=2.0),
    st.text(max_size=12),
    st.sampled_from(["", "none", "None", "1e3", "nan", "inf", "-1", "X", "SCrT", "CCCC", "truncated", "terminated", "0x10", "１"]),
    st.lists(st.integers(-2, 2), max_size=3),
    st.dictionaries(st.sampled_from(["a", "num_lasers", "distance"]), st.integers(-2, 5), max_size=2),
    st.binary(max_size=4),
)

# MetaDrive's config keys (docs/metadrive-task.md#configuration), top level and dotted.
DRIVE_KEYS = [
    "num_scenarios", "environment_num", "start_seed", "horizon", "horizon_as", "truncate_as_terminate", "map",
    "map_config.lane_width", "map_config.lane_num", "map_config.exit_length", "lane_width", "lane_num",
    "random_lane_width", "random_lane_num", "traffic_density", "traffic_mode", "random_traffic",
    "need_inverse_traffic", "accident_prob", "static_traffic_object", "random_spawn_lane_index",
    "vehicle_config.lidar.num_lasers", "vehicle_config.lidar.distance", "vehicle_config.lidar.num_others",
    "vehicle_config.lidar.gaussian_noise", "vehicle_config.lidar.dropout_prob", "vehicle_config.lidar.add_others_navi",
    "vehicle_config.side_detector.num_lasers", "vehicle_config.lane_line_detector.distance",
    "vehicle_config.spawn_longitude", "vehicle_config.spawn_lateral", "vehicle_config.spawn_lane_index",
    "vehicle_config.enable_reverse", "vehicle_config.vehicle_model", "vehicle_config", "driving_reward",
    "speed_reward", "use_lateral_reward", "success_reward", "out_of_road_penalty", "crash_vehicle_penalty",
    "crash_vehicle_cost", "out_of_route_done", "on_continuous_line_done", "on_broken_line_done",
    "crash_vehicle_done", "crest_seed_exact", "store_map", "no_such_key", "vehicle_config.lidar.nope",
]


def nest(flat):
    """Dotted keys half the time as nested dicts (both spellings are documented)."""
    out = {}
    for k, v in flat.items():
        if "." in k and hash(k) % 2:
            head, rest = k.split(".", 1)
            if isinstance(out.get(head, {}), dict):
                out.setdefault(head, {})[rest] = v
                continue
        out[k] = v
    return out


drive_kwargs = st.dictionaries(st.sampled_from(DRIVE_KEYS), ODD_VALUES, max_size=4).map(nest)

SEEDS = st.one_of(
    st.none(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.integers(min_value=-3, max_value=30),
    st.integers(min_value=995, max_value=1025),
    st.sampled_from([2**63 - 1, 2**63, 2**64 - 1, 2**64]),
    st.floats(allow_nan=True),
    st.booleans(),
    st.text(max_size=3),
    st.integers(0, 2**64 - 1).map(np.uint64),
    st.integers(-(2**63), 2**63 - 1).map(np.int64),
)

SCALARS = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64), st.floats(-3, 3), st.integers(-(2**70), 2**70), st.just(np.nan))


@st.composite
def action_like(draw, shape):
    """Arrays near `shape` (exact, transposed, flat, extra axes), odd dtypes, NaN/inf, lists."""
    shapes = st.one_of(st.just(shape), st.just(tuple(reversed(shape))), st.just((int(np.prod(shape)),)), hnp.array_shapes(min_dims=0, max_dims=3, max_side=5))
    s = draw(shapes)
    kind = draw(st.sampled_from(["f32", "f64", "f16", "int", "uint8", "bool", "complex", "object", "str", "list"]))
    size = int(np.prod(s)) if s else 1
    vals = draw(st.lists(SCALARS, min_size=size, max_size=size))
    with np.errstate(all="ignore"):
        base = np.array([float(v) if not isinstance(v, int) else float(max(min(v, 1e300), -1e300)) for v in vals], np.float64).reshape(s)
        if kind == "f32":
            return base.astype(np.float32)
        if kind == "f64":
            return base
        if kind == "f16":
            return base.astype(np.float16)
        if kind == "int":
            return np.nan_to_num(base, posinf=9, neginf=-9).clip(-1e9, 1e9).astype(np.int64)
        if kind == "uint8":
            return np.nan_to_num(base).clip(0, 255).astype(np.uint8)
        if kind == "bool":
            return base > 0
        if kind == "complex":
            return base.astype(np.complex64)
        if kind == "object":
            return base.astype(object)
        if kind == "str":
            return base.astype(str)
    return base.tolist()


# ---------------------------------------------------------------- checks


def finite_obs(obs, space):
    assert isinstance(obs, np.ndarray) and obs.dtype == np.float32, (type(obs), getattr(obs, "dtype", None))
    assert obs.shape == space.shape, (obs.shape, space.shape)
    assert np.isfinite(obs).all(), obs


def check_info(info, scenarios):
    assert isinstance(info, dict)
    if scenarios is not None and "env_seed" in info:
        assert scenarios[0] <= info["env_seed"] < scenarios[1], (info["env_seed"], scenarios)


def check_step(out, env, huge_config=False):
    obs, reward, term, trunc, info = out
    finite_obs(obs, env.observation_space)
    # A reward key near 1.8e308 can overflow the reward to inf: the arithmetic, not a defect.
    assert isinstance(reward, float) and (math.isfinite(reward) or huge_config), reward
    assert isinstance(term, bool) and isinstance(trunc, bool)
    check_info(info, env.scenario_range)


# ---------------------------------------------------------------- targets


def fuzz_env_kwargs(env_id, kwargs, seed):
    import crest_rl

    trace("env_kwargs", env_id, kwargs, seed)
    try:
        env = crest_rl.CrestEnv(env_id, **kwargs)
    except DOCUMENTED:
        return
    if env.scenario_range is not None:
        lo, hi = env.scenario_range
        assert lo < hi
        seed = lo + seed % (hi - lo)
    else:
        seed = seed % 2**64
    obs, info = env.reset(seed=seed)
    COUNT["ok"] += 1
    finite_obs(obs, env.observation_space)
    check_info(info, env.scenario_range)
    huge = any(isinstance(v, float) and not abs(v) < 1e100 for v in _leaves(kwargs))
    for _ in range(3):
        check_step(env.step(np.clip(np.ones(env.action_space.shape, np.float32), env.action_space.low, env.action_space.high)), env, huge)


def _leaves(d):
    for v in d.values():
        if isinstance(v, dict):
            yield from _leaves(v)
        else:
            yield v


def fuzz_seeds(env_id, seed):
    import crest_rl

    trace("seeds", env_id, seed)
    env = _env(env_id)
    try:
        obs, info = env.reset(seed=seed)
    except DOCUMENTED:
        lo, hi = (env.scenario_range or (0, 2**64))
        ok = seed is not None and not isinstance(seed, (bool, float, str, np.bool_)) and lo <= int(seed) < hi
        assert not ok, f"a valid seed {seed!r} was refused"
        return
    COUNT["ok"] += 1
    finite_obs(obs, env.observation_space)
    check_info(info, env.scenario_range)
    if seed is not None and env.scenario_range is not None:
        assert info["env_seed"] == int(seed)


_ENVS = {}


def _env(env_id):
    import crest_rl

    if env_id not in _ENVS:
        _ENVS[env_id] = crest_rl.CrestEnv(env_id)
    return _ENVS[env_id]


def fuzz_actions(env_id, action):
    trace("actions", env_id, action)
    env = _env(env_id)
    lo = env.scenario_range[0] if env.scenario_range else 0
    env.reset(seed=lo)
    try:
        out = env.step(action)
    except DOCUMENTED:
        return
    COUNT["ok"] += 1
    a = np.asarray(action)
    assert a.shape == env.action_space.shape and a.dtype.kind in "iuf", f"accepted {a.dtype} {a.shape}"
    check_step(out, env)


def fuzz_vector(env_id, num_envs, seed, action_rows, mode):
    import crest_rl

    trace("vector", env_id, num_envs, seed, action_rows, mode)
    try:
        venv = crest_rl.CrestVectorEnv(env_id, num_envs=num_envs, autoreset_mode=mode)
    except DOCUMENTED:
        return
    n = venv.num_envs
    assert 1 <= n <= 1024
    if n > 8:
        venv.close()
        return
    try:
        obs, info = venv.reset(seed=seed)
    except DOCUMENTED:
        obs, info = venv.reset()
    assert obs.shape == (n,) + venv.single_observation_space.shape and np.isfinite(obs).all()
    for a in action_rows:
        try:
            obs, rew, term, trunc, info = venv.step(a)
        except DOCUMENTED:
            if "Disabled" in str(mode) and venv._native is not None:
                venv.reset()
            continue
        COUNT["ok"] += 1
        assert np.asarray(a).shape == (n, venv.single_action_space.shape[0])
        assert obs.shape == (n,) + venv.single_observation_space.shape and np.isfinite(obs).all()
        assert rew.shape == (n,) and np.isfinite(rew).all() and term.dtype == np.bool_ and trunc.dtype == np.bool_
        assert isinstance(info, dict)
    venv.close()
    try:
        venv.step(np.zeros((n, venv.single_action_space.shape[0]), np.float32))
        raise AssertionError("a closed vector env stepped")
    except Exception as e:  # noqa: BLE001 (the type is the check)
        from gymnasium.error import ClosedEnvironmentError

        assert isinstance(e, ClosedEnvironmentError), repr(e)


ODD_ARGS = {
    "k": st.sampled_from([-3, -1, 0, 2.9, 2.0, True, "3", None, 2**64, 10**6]),
    "sparse_k": st.sampled_from([2.5, 0, -1, 2**64, True, "4"]),
    "metric": st.sampled_from(["cosine", 3, None, "EUCLIDEAN"]),
    "weights": st.sampled_from(["bogus", None, 1, 0, "", "MEAN_ONE"]),
    "kernel": st.sampled_from(["rbf", None, "", 0]),
    "scale": st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(["1", True, 0, -1e-30])),
    "optimizer": st.sampled_from(["greedy", None, "", "LAZY"]),
    "epsilon": st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(["x", None, 0, 1, 1e-320])),
    "seed": st.sampled_from([-5, -1, 2**64, 2**70, 1.5, None, "0", True]),
}


@st.composite
def coreset_case(draw, max_n):
    """Mostly valid arrays and arguments, with at most one odd argument or array property, so
    that both the results and the errors are exercised."""
    n = draw(st.one_of(st.integers(1, 40), st.integers(0, max_n)))
    d = draw(st.one_of(st.integers(1, 8), st.integers(0, 64)))
    dtype = draw(st.sampled_from([np.float32] * 12 + [np.float64, np.int32, np.bool_, object]))
    kind = draw(st.sampled_from(["normal"] * 6 + ["const", "tiny", "huge", "nan", "inf", "dup", "ints"]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    X = rng.normal(size=(n, d)).astype(np.float64)
    if kind == "const":
        X[:] = 1.0
    elif kind == "tiny":
        X *= 1e-30
    elif kind == "huge":
        X *= draw(st.sampled_from([1e18, 1e19, 1e30, 3e38]))
    elif kind == "dup" and n > 1:
        X[n // 2 :] = X[0]
    elif kind == "ints":
        X = np.round(X * 3)
    elif kind in ("nan", "inf") and X.size:
        X.flat[draw(st.integers(0, X.size - 1))] = np.nan if kind == "nan" else np.inf
    with np.errstate(all="ignore"):
        X = X.astype(dtype)
    layout = draw(st.sampled_from(["c"] * 18 + ["transposed", "flat"]))
    if layout == "transposed":
        X = np.asfortranarray(X)  # the same shape, not C-contiguous
    elif layout == "flat":
        X = X.reshape(-1)
    kernel = draw(st.sampled_from(["submodlib", "submodlib", "exp", "craig"]))
    args = dict(
        k=draw(st.integers(1, max(1, min(n, 64)))),
        sparse_k=draw(st.one_of(st.none(), st.integers(1, 200))),
        metric="euclidean",
        weights=draw(st.sampled_from([True, False, "raw", "mean_one", np.True_])),
        kernel=kernel,
        scale=draw(st.floats(1e-3, 1e3)) if kernel == "exp" else None,
        optimizer=draw(st.sampled_from(["lazy", "naive", "stochastic"])),
        epsilon=draw(st.floats(0.001, 0.999)),
        seed=draw(st.integers(0, 2**64 - 1)),
    )
    if draw(st.integers(0, 2)) == 0:
        key = draw(st.sampled_from(sorted(ODD_ARGS)))
        args[key] = draw(ODD_ARGS[key])
    return X, args


def fuzz_coreset(case):
    from crest_rl import coreset

    X, args = case
    trace("coreset", X.shape, X.dtype, args)
    try:
        idx, w, gains = coreset.facility_location(X, **args)
    except DOCUMENTED:
        return
    COUNT["ok"] += 1
    n, k = X.shape[0], args["k"]
    assert isinstance(k, (int, np.integer)) and not isinstance(k, bool) and 1 <= k <= n
    assert X.dtype == np.float32 and X.ndim == 2
    assert idx.dtype == np.int64 and idx.shape == (k,) and len(set(idx.tolist())) == k
    assert ((idx >= 0) & (idx < n)).all()
    assert w.dtype == np.float32 and w.shape == (k,) and np.isfinite(w).all() and (w >= 0).all()
    assert gains.dtype == np.float64 and gains.shape == (k,) and np.isfinite(gains).all()
    assert (gains >= -1e-6 * max(1.0, abs(gains).max())).all(), gains
    weights = args["weights"]
    if weights is False or weights is np.False_:
        assert (w == 1).all()
    elif weights == "mean_one":
        assert w.sum() == 0 or abs(w.mean() - 1) < 1e-4, w
    else:
        # Cluster counts, an empty one counted as 1 (crest_rl.coreset's docstring).
        assert (w == np.round(w)).all() and (w >= 1).all() and w.sum() <= n + k, (w, n, k)


def vector_case(env_id):
    """Mostly valid sizes, seeds and actions (shape (n, act_dim)), some odd ones."""
    k = 2 if "Drive" in env_id else 1
    sizes = st.one_of(st.integers(1, 6), st.integers(1, 6), st.sampled_from([0, -1, -3, 1024, 1025, 2**64, 2.7, 2.0, True, "2", None]))

    def rest(n):
        m = n if isinstance(n, int) and not isinstance(n, bool) and 1 <= n <= 6 else 2
        in_range = st.integers(1000, 1019) if "Drive" in env_id else st.integers(0, 2**64 - 1)
        seeds = st.one_of(st.none(), st.lists(st.one_of(st.none(), in_range), min_size=m, max_size=m), in_range, SEEDS, st.lists(SEEDS, min_size=1, max_size=m + 1))
        good = hnp.arrays(np.float32, (m, k), elements=st.floats(-1, 1, width=32))
        rows = st.lists(st.one_of(good, good, good, action_like((m, k))), max_size=6)
        modes = st.sampled_from(["NextStep", "SameStep", "Disabled", None, "NEXT_STEP", "bogus", 3])
        return st.tuples(st.just(env_id), st.just(n), seeds, rows, modes)

    return sizes.flatmap(rest)


# ---------------------------------------------------------------- runner

ENV_IDS = ["MetaDrive-Tut-Hard-v0", "Pendulum-v1", "MountainCarContinuous-v0", "MetaDrive-Tut-Easy-v0"]


def targets(long):
    max_n = 3000 if long else 200
    return {
        "env_kwargs": given(st.sampled_from(ENV_IDS), drive_kwargs, st.integers(0, 2**64 - 1))(fuzz_env_kwargs),
        "seeds": given(st.sampled_from(ENV_IDS), SEEDS)(fuzz_seeds),
        "actions": given(st.sampled_from(ENV_IDS[:2]).flatmap(lambda i: st.tuples(st.just(i), action_like((2,) if "Drive" in i else (1,)))))(lambda t: fuzz_actions(*t)),
        "vector": given(st.sampled_from(ENV_IDS[:2]).flatmap(vector_case))(lambda t: fuzz_vector(*t)),
        "coreset": given(coreset_case(max_n))(fuzz_coreset),
    }


CI_EXAMPLES = {"env_kwargs": 150, "seeds": 150, "actions": 200, "vector": 60, "coreset": 150}


def run(name, profile, minutes):
    """Runs target `name`: once with a fixed seed (ci), or in rounds of 200 random examples
    until `minutes` are up (long). The settings are loaded as the default profile (a test
    decorated with settings once cannot be decorated again for the next round)."""
    long = profile == "long"
    common = dict(deadline=None, database=None, suppress_health_check=list(HealthCheck), print_blob=True)
    if not long:
        # Applied to the test itself, so neither the seed nor the health checks depend on how
        # a profile is looked up (a cold first draw once tripped the too-slow check).
        settings(derandomize=True, max_examples=CI_EXAMPLES[name], **common)(targets(long)[name])()
        return
    settings.register_profile("long", derandomize=False, max_examples=200, **common)
    settings.load_profile("long")
    test = targets(long)[name]
    end = time.monotonic() + 60 * minutes
    while time.monotonic() < end:
        test()


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("target", help="one of %s, or all" % ", ".join(CI_EXAMPLES))
    p.add_argument("--profile", choices=["ci", "long"], default=os.environ.get("CREST_FUZZ_PROFILE", "ci"))
    p.add_argument("--minutes", type=float, default=10.0, help="long profile: minutes for all targets together")
    p.add_argument("--max-memory-gb", type=float, default=6.0)
    a = p.parse_args(argv)
    limit = int(a.max_memory_gb * 2**30)
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    names = list(CI_EXAMPLES) if a.target == "all" else [a.target]
    for name in names:
        before, ok = COUNT["examples"], COUNT["ok"]
        t = time.monotonic()
        run(name, a.profile, a.minutes / len(names))
        print(f"fuzz {name}: {COUNT['examples'] - before} examples ({COUNT['ok'] - ok} accepted calls, the rest documented errors) in {time.monotonic() - t:.1f} s, no failure", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
