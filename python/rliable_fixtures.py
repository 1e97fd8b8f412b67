#!/usr/bin/env python3
"""Reference fixtures from the `rliable` package for crest-rl's Rust port.

What it produces
    crates/runlog/tests/fixtures/rliable.json: fixed score matrices (built
    deterministically from numpy RandomState draws or written out by hand) and
    what rliable 1.2.0 computes for them: point estimates of the aggregate
    mean / median / IQM / optimality gap, their 95% stratified-bootstrap
    percentile intervals (reps=2000 and reps=50000), probability of
    improvement for ordered pairs of algorithms with its interval,
    performance profiles (score distributions and average score
    distributions) at a tau grid with intervals, and a small
    sample-efficiency case (runs x tasks x steps) with per-step IQM and
    intervals. For every 2000-rep interval it also records the Monte-Carlo
    spread of each endpoint: the interval recomputed with 20 other seeds, and
    the mean and std (ddof=1) of each endpoint across those seeds, so a Rust
    test (which cannot replay numpy's RNG stream) can use e.g. 5 std as its
    tolerance.

How to run (from the repository root; takes a few minutes, mostly
scipy.stats.mannwhitneyu inside the probability-of-improvement bootstrap):
    python3.11 -m venv /tmp/rlvenv
    /tmp/rlvenv/bin/pip install rliable==1.2.0 numpy==1.26.4 "pandas<3"
    /tmp/rlvenv/bin/python python/rliable_fixtures.py
(arch 7.2.0, which rliable imports, fails to import under pandas 3.x:
`deprecate_kwarg() missing 1 required positional argument`; hence pandas<3.
The fixture was generated with rliable 1.2.0, arch 7.2.0, scipy 1.17.1,
numpy 1.26.4, pandas 2.3.3; the versions used are recorded in the JSON.)

Seeding: rliable's StratifiedBootstrap / StratifiedIndependentBootstrap draw
their resampling indices with the *global* `np.random.choice`; the
`random_state` argument of `get_interval_estimates` only seeds arch's own
generator, which those classes never use. So every interval here is seeded
with `np.random.seed(seed)` immediately before the rliable call, and no
`random_state` is passed.

All floats are written with Python's repr (shortest round-trip f64), so they
parse back bit-exactly. Score matrices are nested lists indexed
[run][task] (and [run][task][step] for the sample-efficiency case).
"""

import importlib.metadata
import json
import os
import sys
import warnings

import numpy as np
import scipy
import arch
from rliable import library as rly
from rliable import metrics

OUT = os.path.join(
    os.path.dirname(os.path.abspath(__file__)),
    "..", "crates", "runlog", "tests", "fixtures", "rliable.json")

CONF = 0.95
MAIN_SEED = 0
SPREAD_SEEDS = list(range(1, 21))  # 20 seeds for the Monte-Carlo spread
REPS_SMALL = 2000
REPS_LARGE = 50000

AGG_NAMES = ["mean", "median", "iqm", "optimality_gap"]


def aggregate_all(scores):
    """One bootstrap for all four aggregates (the rliable README's usage)."""
    return np.array([
        metrics.aggregate_mean(scores),
        metrics.aggregate_median(scores),
        metrics.aggregate_iqm(scores),
        metrics.aggregate_optimality_gap(scores, 1.0),
    ])


def f64(x):
    return float(x)


def lst(a):
    return np.asarray(a, dtype=np.float64).tolist()


def interval(scores, func, reps, seed):
    """rliable.get_interval_estimates, seeded through the global RNG.

    Returns (point, ci) with ci of shape (2, k): row 0 lower, row 1 upper.
    """
    np.random.seed(seed)
    point, ci = rly.get_interval_estimates(
        {"k": scores}, func, method="percentile", reps=reps,
        confidence_interval_size=CONF)
    return np.atleast_1d(np.asarray(point["k"], dtype=np.float64)), \
        np.asarray(ci["k"], dtype=np.float64)


def interval_block(scores, func):
    """Point estimate, seeded intervals at both rep counts, MC spread."""
    point, ci_small = interval(scores, func, REPS_SMALL, MAIN_SEED)
    _, ci_large = interval(scores, func, REPS_LARGE, MAIN_SEED)
    spread = np.stack([interval(scores, func, REPS_SMALL, s)[1]
                       for s in SPREAD_SEEDS])  # (seeds, 2, k)
    return {
        "point": lst(point),
        "ci_reps2000_seed0": lst(ci_small),
        "ci_reps50000_seed0": lst(ci_large),
        "spread_reps2000": {
            "seeds": SPREAD_SEEDS,
            "mean": lst(spread.mean(axis=0)),
            "std": lst(spread.std(axis=0, ddof=1)),
        },
    }


def profile_block(scores, taus, use_score_distribution):
    """rliable.create_performance_profile (it has no seed argument; it uses
    the global RNG through StratifiedBootstrap)."""
    def run(reps, seed):
        np.random.seed(seed)
        prof, cis = rly.create_performance_profile(
            {"k": scores}, taus, use_score_distribution=use_score_distribution,
            method="percentile", reps=reps, confidence_interval_size=CONF)
        return np.asarray(prof["k"], np.float64), np.asarray(cis["k"], np.float64)

    prof, ci_small = run(REPS_SMALL, MAIN_SEED)
    _, ci_large = run(REPS_LARGE, MAIN_SEED)
    spread = np.stack([run(REPS_SMALL, s)[1] for s in SPREAD_SEEDS])
    return {
        "point": lst(prof),
        "ci_reps2000_seed0": lst(ci_small),
        "ci_reps50000_seed0": lst(ci_large),
        "spread_reps2000": {
            "seeds": SPREAD_SEEDS,
            "mean": lst(spread.mean(axis=0)),
            "std": lst(spread.std(axis=0, ddof=1)),
        },
    }


def single_case(name, scores, taus, note):
    scores = np.asarray(scores, dtype=np.float64)
    agg = interval_block(scores, aggregate_all)
    # Cross-check: point estimates straight from rliable.metrics.
    direct = aggregate_all(scores)
    assert np.array_equal(direct, np.asarray(agg["point"])), name
    return {
        "name": name,
        "note": note,
        "num_runs": scores.shape[0],
        "num_tasks": scores.shape[1],
        "scores": lst(scores),
        "aggregates": {
            "names": AGG_NAMES,
            "optimality_gap_gamma": 1.0,
            **agg,
        },
        "performance_profile": {
            "taus": lst(taus),
            "score_distribution": profile_block(scores, taus, True),
            "average_score_distribution": profile_block(scores, taus, False),
        },
    }


def poi_case(name, x, y, note, large=True):
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    out = {"name": name, "note": note,
           "num_runs_x": x.shape[0], "num_runs_y": y.shape[0],
           "num_tasks": x.shape[1],
           "x": lst(x), "y": lst(y), "ordered": []}
    for a_name, a, b_name, b in (("x", x, "y", y), ("y", y, "x", x)):
        def run(reps, seed):
            np.random.seed(seed)
            p, ci = rly.get_interval_estimates(
                {"k": [a, b]}, metrics.probability_of_improvement,
                method="percentile", reps=reps, confidence_interval_size=CONF)
            return f64(p["k"]), np.asarray(ci["k"], np.float64).ravel()

        point, ci_small = run(REPS_SMALL, MAIN_SEED)
        spread = np.stack([run(REPS_SMALL, s)[1] for s in SPREAD_SEEDS])
        per_task = []
        for t in range(a.shape[1]):
            per_task.append(f64(metrics.probability_of_improvement(
                a[:, t:t + 1], b[:, t:t + 1])))
        entry = {
            "first": a_name, "second": b_name,
            "point": point,
            "per_task": per_task,
            "ci_reps2000_seed0": lst(ci_small),
            "spread_reps2000": {
                "seeds": SPREAD_SEEDS,
                "mean": lst(spread.mean(axis=0)),
                "std": lst(spread.std(axis=0, ddof=1)),
            },
        }
        if large:
            entry["ci_reps50000_seed0"] = lst(run(REPS_LARGE, MAIN_SEED)[1])
        out["ordered"].append(entry)
        print(f"  {name} P({a_name}>{b_name}) done", file=sys.stderr)
    return out


def iqm_per_step(scores):
    return np.array([metrics.aggregate_iqm(scores[..., j])
                     for j in range(scores.shape[-1])])


def sample_efficiency_case(name, scores, note):
    scores = np.asarray(scores, dtype=np.float64)
    blk = interval_block(scores, iqm_per_step)
    return {
        "name": name, "note": note,
        "num_runs": scores.shape[0], "num_tasks": scores.shape[1],
        "num_steps": scores.shape[2],
        "scores": lst(scores),
        "iqm_per_step": blk,
    }


def main():
    warnings.simplefilter("ignore", FutureWarning)
    cases = []

    # 1 task x 10 runs: IQM keeps sorted ranks 2..7 (int(0.25*10) = 2 cut
    # from each end); median over one task = mean.
    s1 = np.random.RandomState(1).normal(loc=0.5, scale=0.3, size=(10, 1))
    cases.append(single_case(
        "one_task_10_runs", s1, [0.0, 0.25, 0.5, 0.75, 1.0],
        "RandomState(1).normal(0.5, 0.3, size=(10, 1))"))
    print("case 1 done", file=sys.stderr)

    # 5 runs x 3 tasks: 15 values, IQM cuts 3 from each end, keeps 9.
    s2 = np.random.RandomState(2).uniform(0.0, 2.0, size=(5, 3))
    cases.append(single_case(
        "three_tasks_5_runs", s2, [0.0, 0.5, 1.0, 1.5, 2.0],
        "RandomState(2).uniform(0, 2, size=(5, 3))"))
    print("case 2 done", file=sys.stderr)

    # 8 runs x 4 tasks: even task count, so aggregate_median averages the
    # two middle task means.
    s3 = np.random.RandomState(3).gamma(2.0, 0.4, size=(8, 4))
    cases.append(single_case(
        "four_tasks_8_runs", s3, [0.25, 0.5, 1.0, 1.5],
        "RandomState(3).gamma(2.0, 0.4, size=(8, 4))"))
    print("case 3 done", file=sys.stderr)

    # Ties and duplicates, with taus equal to data values (profiles use a
    # strict `score > tau`).
    s4 = np.array([[1.0, 0.0],
                   [1.0, 0.5],
                   [0.5, 0.5],
                   [1.0, 0.5],
                   [2.0, 0.0],
                   [0.5, 1.5]])
    cases.append(single_case(
        "ties_duplicates", s4, [0.0, 0.5, 1.0, 1.5, 2.0],
        "hand-written 6 runs x 2 tasks with repeated values"))
    print("case 4 done", file=sys.stderr)

    # Probability of improvement: different run counts (7 vs 5), 2 tasks.
    rs = np.random.RandomState(5)
    px = rs.normal(1.0, 0.5, size=(7, 2))
    py = rs.normal(0.8, 0.5, size=(5, 2))
    poi = [poi_case("poi_7_vs_5_runs", px, py,
                    "RandomState(5): x = normal(1.0, 0.5, (7, 2)), then "
                    "y = normal(0.8, 0.5, (5, 2)) from the same stream")]
    # Ties between x and y, and one task with identical columns (rliable
    # short-cuts that task to exactly 0.5).
    tx = np.array([[1., 2.], [2., 2.], [3., 1.], [4., 3.], [2., 0.], [1., 2.]])
    ty = np.array([[1., 1.], [2., 2.], [3., 2.], [4., 0.], [2., 2.], [1., 3.]])
    poi.append(poi_case(
        "poi_ties_6_vs_6_runs", tx, ty,
        "hand-written; task 0 columns identical, task 1 with cross ties",
        large=False))

    # Sample efficiency: runs x tasks x steps, mean rising with the step.
    rs = np.random.RandomState(7)
    steps = np.array([0.1, 0.4, 0.7, 1.0])
    se = rs.normal(0.0, 0.2, size=(6, 3, 4)) + steps[None, None, :]
    sample_eff = [sample_efficiency_case(
        "iqm_curve_6_runs_3_tasks_4_steps", se,
        "RandomState(7).normal(0, 0.2, (6, 3, 4)) + [0.1, 0.4, 0.7, 1.0] "
        "per step")]
    print("sample efficiency done", file=sys.stderr)

    doc = {
        "generator": "python/rliable_fixtures.py",
        "versions": {
            "rliable": importlib.metadata.version("rliable"),
            "arch": arch.__version__,
            "scipy": scipy.__version__,
            "pandas": importlib.metadata.version("pandas"),
            "numpy": np.__version__,
            "python": sys.version.split()[0],
        },
        "conventions": {
            "matrix_layout": "scores[run][task] (sample efficiency: "
                             "scores[run][task][step])",
            "interval_layout": "ci[0] = lower bounds, ci[1] = upper bounds "
                               "(one column per statistic / tau / step)",
            "method": "percentile",
            "confidence_interval_size": CONF,
            "percentiles": [2.5, 97.5],
            "np_percentile_method": "linear (numpy default)",
            "bootstrap": "StratifiedBootstrap, task_bootstrap=False: per "
                         "task (and per step) runs resampled with "
                         "replacement, num_runs draws each",
            "seeding": "np.random.seed(seed) right before each rliable call",
            "spread": "std (ddof=1) and mean over 20 seeds of each "
                      "reps=2000 interval endpoint",
        },
        "cases": cases,
        "probability_of_improvement": poi,
        "sample_efficiency": sample_eff,
    }
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with open(OUT, "w") as f:
        json.dump(doc, f, indent=1, allow_nan=False)
        f.write("\n")
    print(f"wrote {os.path.normpath(OUT)} ({os.path.getsize(OUT)} bytes)",
          file=sys.stderr)


if __name__ == "__main__":
    main()
