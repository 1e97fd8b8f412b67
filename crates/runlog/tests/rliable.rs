//! `crest_runlog::stats` against the `rliable` package (1.2.0, with arch 7.2.0, scipy 1.17.1,
//! numpy 1.26.4): fixtures generated once by `python/fixtures/rliable_fixtures.py` and kept in
//! `tests/fixtures/rliable.json`. Point estimates must agree to 1e-9; interval endpoints (both
//! sides Monte-Carlo estimates) within 6·√2 of the endpoint's standard deviation over 20 seeds
//! of rliable's own 2,000-resample interval, or one lattice step of a discrete statistic.

use crest_runlog::stats::{Aggregate, Bootstrap, Scores, performance_profile, probability_of_improvement};
use serde_json::Value;

fn fixture() -> Value {
    let text = include_str!("fixtures/rliable.json");
    serde_json::from_str(text).expect("the fixture parses")
}

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array().expect("an array").iter().map(|x| x.as_f64().expect("a number")).collect()
}

/// `scores[run][task]` → one `Vec` of run scores per task.
fn per_task(m: &Value) -> Scores {
    let rows: Vec<Vec<f64>> = m.as_array().unwrap().iter().map(f64s).collect();
    (0..rows[0].len()).map(|t| rows.iter().map(|r| r[t]).collect()).collect()
}

/// Checks our interval `(lo, hi)` for column `k` of a fixture block.
fn close_interval(block: &Value, k: usize, ours: (f64, f64), floor: f64, what: &str) {
    let theirs = &block["spread_reps2000"];
    for (side, mine) in [(0, ours.0), (1, ours.1)] {
        let mean = theirs["mean"][side][k].as_f64().unwrap();
        let sd = theirs["std"][side][k].as_f64().unwrap();
        let tol = (6.0 * std::f64::consts::SQRT_2 * sd).max(floor).max(1e-9);
        assert!((mine - mean).abs() <= tol, "{what} column {k} side {side}: ours {mine}, rliable {mean} ± {sd} (tol {tol})");
    }
}

const BOOT: Bootstrap = Bootstrap { reps: 2000, confidence: 0.95, seed: 0 };

#[test]
fn aggregates_and_their_intervals_match_rliable() {
    let f = fixture();
    for case in f["cases"].as_array().unwrap() {
        let name = case["name"].as_str().unwrap();
        let s = per_task(&case["scores"]);
        let agg = &case["aggregates"];
        for (k, metric) in [Aggregate::Mean, Aggregate::Median, Aggregate::Iqm].into_iter().enumerate() {
            let point = agg["point"][k].as_f64().unwrap();
            let e = BOOT.aggregate(metric, &s);
            assert!((e.point - point).abs() <= 1e-9 * point.abs().max(1.0), "{name} {metric:?}: {} vs {point}", e.point);
            close_interval(agg, k, (e.lo, e.hi), 0.0, &format!("{name} {metric:?}"));
        }
        // The performance profile (rliable's `run_score_deviation`: the fraction of all runs above tau).
        let prof = &case["performance_profile"];
        let taus = f64s(&prof["taus"]);
        let block = &prof["score_distribution"];
        let ours = BOOT.performance_profile(&s, &taus);
        let step = 1.0 / s.iter().map(Vec::len).sum::<usize>() as f64;
        for (k, e) in ours.iter().enumerate() {
            let point = block["point"][k].as_f64().unwrap();
            assert!((e.point - point).abs() <= 1e-12, "{name} profile at tau {}: {} vs {point}", taus[k], e.point);
            close_interval(block, k, (e.lo, e.hi), step + 1e-12, &format!("{name} profile"));
        }
        assert_eq!(performance_profile(&s, &taus), ours.iter().map(|e| e.point).collect::<Vec<_>>());
    }
}

#[test]
fn the_50000_resample_interval_of_one_task_matches_rliable_closely() {
    let f = fixture();
    let case = &f["cases"][0];
    let s = per_task(&case["scores"]);
    let agg = &case["aggregates"];
    let big = Bootstrap { reps: 50_000, ..BOOT };
    for (k, metric) in [Aggregate::Mean, Aggregate::Iqm].into_iter().enumerate().map(|(i, m)| (if i == 0 { 0 } else { 2 }, m)) {
        let e = big.aggregate(metric, &s);
        for side in 0..2 {
            let theirs = agg["ci_reps50000_seed0"][side][k].as_f64().unwrap();
            // The 2,000-resample spread shrinks by √25 at 50,000 resamples.
            let sd = agg["spread_reps2000"]["std"][side][k].as_f64().unwrap() / 5.0;
            let mine = if side == 0 { e.lo } else { e.hi };
            assert!((mine - theirs).abs() <= 6.0 * std::f64::consts::SQRT_2 * sd, "{metric:?} side {side}: {mine} vs {theirs} (sd {sd})");
        }
    }
}

#[test]
fn probability_of_improvement_matches_rliable() {
    let f = fixture();
    for case in f["probability_of_improvement"].as_array().unwrap() {
        let name = case["name"].as_str().unwrap();
        let (x, y) = (per_task(&case["x"]), per_task(&case["y"]));
        let step = 1.0 / (x[0].len() * y[0].len() * x.len()) as f64;
        for o in case["ordered"].as_array().unwrap() {
            let (a, b) = if o["first"] == "x" { (&x, &y) } else { (&y, &x) };
            let point = o["point"].as_f64().unwrap();
            assert!((probability_of_improvement(a, b) - point).abs() <= 1e-12, "{name}");
            let e = BOOT.probability_of_improvement(a, b);
            let theirs = &o["spread_reps2000"];
            for (side, mine) in [(0, e.lo), (1, e.hi)] {
                let mean = theirs["mean"][side].as_f64().unwrap();
                let sd = theirs["std"][side].as_f64().unwrap();
                let tol = (6.0 * std::f64::consts::SQRT_2 * sd).max(step + 1e-12);
                assert!((mine - mean).abs() <= tol, "{name} {} > {} side {side}: {mine} vs {mean} ± {sd}", o["first"], o["second"]);
            }
        }
    }
}

#[test]
fn iqm_sample_efficiency_curves_match_rliable() {
    let f = fixture();
    for case in f["sample_efficiency"].as_array().unwrap() {
        // scores[run][task][step]
        let runs: Vec<Vec<Vec<f64>>> =
            case["scores"].as_array().unwrap().iter().map(|r| r.as_array().unwrap().iter().map(f64s).collect()).collect();
        let block = &case["iqm_per_step"];
        let steps = runs[0][0].len();
        for j in 0..steps {
            let s: Scores = (0..runs[0].len()).map(|t| runs.iter().map(|r| r[t][j]).collect()).collect();
            let e = BOOT.aggregate(Aggregate::Iqm, &s);
            let point = block["point"][j].as_f64().unwrap();
            assert!((e.point - point).abs() <= 1e-9, "step {j}: {} vs {point}", e.point);
            close_interval(block, j, (e.lo, e.hi), 0.0, &format!("IQM at step {j}"));
        }
    }
}
