//! The report sections of a sweep that evaluates its final policies (`evals`) or names a
//! focused comparison (`comparison`): held-out success on each evaluation env, P(arm > control)
//! on every score, the power statement, and the cost of each configuration.
//!
//! Every sentence is written to hold at any number of runs: below two runs in either arm there
//! is no interval and no verdict, and the seed counts are always printed.

use super::super::{SweepPlan, SweepRun};
use super::{GroupStats, ci};
use crest_runlog::results::RunSummary;
use crest_runlog::stats::{Aggregate, Bootstrap, Estimate, iqm};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// The fewest runs per arm for which an interval or a verdict is given.
pub const MIN_RUNS_FOR_VERDICT: usize = 2;

/// Below this many runs in an arm a verdict carries a warning, and the power statement calls
/// nothing settled: percentile-bootstrap intervals of so few runs under-cover.
pub const FEW_RUNS: usize = 5;

/// Every group's held-out success on one evaluation env.
#[derive(Debug, Clone, Serialize)]
pub struct HeldOut {
    /// The evaluation env id.
    pub env: String,
    /// One entry per group, in plan order.
    pub groups: Vec<ScoreStats>,
}

/// Scores and their aggregates for one group.
#[derive(Debug, Clone, Serialize)]
pub struct ScoreStats {
    /// The group's label.
    pub label: String,
    /// The seeds scored.
    pub seeds: Vec<u64>,
    /// Their scores, in seed order.
    pub scores: Vec<f64>,
    /// IQM over seeds, with its interval (none below two runs).
    pub iqm: Option<Estimate>,
    /// Mean over seeds, with its interval.
    pub mean: Option<Estimate>,
    /// Median over seeds, with its interval.
    pub median: Option<Estimate>,
}

impl ScoreStats {
    /// The aggregates of `scores` (seeds `seeds`); intervals only from two runs on.
    pub fn new(label: &str, seeds: Vec<u64>, scores: Vec<f64>, boot: &Bootstrap) -> Self {
        let est = |m: Aggregate| (scores.len() >= MIN_RUNS_FOR_VERDICT).then(|| boot.aggregate(m, std::slice::from_ref(&scores)));
        ScoreStats {
            label: label.to_string(),
            iqm: est(Aggregate::Iqm),
            mean: est(Aggregate::Mean),
            median: est(Aggregate::Median),
            seeds,
            scores,
        }
    }
}

/// A cell: the point with its interval from two runs on, the point alone for one run, a dash for none.
fn cell(s: &ScoreStats, e: &Option<Estimate>, point: impl Fn(&[f64]) -> f64) -> String {
    match (e, s.scores.len()) {
        (Some(e), _) => ci(e, 2),
        (None, 0) => "–".into(),
        (None, _) => format!("{:.2} (1 run, no interval)", point(&s.scores)),
    }
}

/// The success rate `eval --json` wrote for `run` on `id`, if its file is there and parses.
fn eval_success(out: &Path, run: &SweepRun, id: &str) -> Option<f64> {
    let path = out.join("runs").join(&run.name).join(SweepPlan::eval_file(id));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()?;
    v.get("success_rate")?.as_f64().filter(|x| x.is_finite())
}

/// Held-out success of every group on every evaluation env of the plan: a table each.
pub fn held_out(md: &mut String, plan: &SweepPlan, out: &Path, env_runs: &[&SweepRun], boot: &Bootstrap) -> Vec<HeldOut> {
    let mut all = Vec::new();
    for id in &plan.evals {
        let groups: Vec<ScoreStats> = plan
            .groups
            .iter()
            .enumerate()
            .map(|(g, spec)| {
                let (seeds, scores): (Vec<u64>, Vec<f64>) =
                    env_runs.iter().filter(|r| r.group == g).filter_map(|r| eval_success(out, r, id).map(|s| (r.seed, s))).unzip();
                ScoreStats::new(&spec.label, seeds, scores, boot)
            })
            .collect();
        let episodes = plan.eval_episodes.map_or("one episode per scenario".to_string(), |n| format!("{n} episode(s)"));
        let _ = writeln!(md, "\n### Deterministic success of the final policy on `{id}`\n");
        let _ = writeln!(
            md,
            "`crest-rl eval --run R --env {id}` of each finished run's final policy ({episodes}, deterministic actions); \
             runs without an evaluation file are not counted.\n"
        );
        let _ = writeln!(md, "| algorithm | runs evaluated | IQM success [95% CI] | mean success [95% CI] | median success [95% CI] |");
        let _ = writeln!(md, "|---|---|---|---|---|");
        for s in &groups {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} |",
                s.label,
                s.scores.len(),
                cell(s, &s.iqm, iqm),
                cell(s, &s.mean, crest_runlog::stats::mean),
                cell(s, &s.median, crest_runlog::stats::median)
            );
        }
        all.push(HeldOut { env: id.clone(), groups });
    }
    all
}

/// P(arm > control) on one score, with the IQM difference.
#[derive(Debug, Clone, Serialize)]
pub struct Versus {
    /// The score (the paper's metric or an evaluation env).
    pub score: String,
    /// The focused arm's label.
    pub x: String,
    /// The control's label.
    pub y: String,
    /// Runs of each.
    pub runs: (usize, usize),
    /// P(x > y) with its interval; none below two runs in either arm.
    pub probability: Option<Estimate>,
    /// IQM(x) − IQM(y) with its interval; none below two runs in either arm.
    pub iqm_difference: Option<Estimate>,
}

/// The verdict a P(X > Y) interval allows, in words that hold at its run counts.
pub fn verdict(x: &str, y: &str, runs: (usize, usize), p: Option<&Estimate>) -> String {
    match p {
        _ if runs.0 < MIN_RUNS_FOR_VERDICT || runs.1 < MIN_RUNS_FOR_VERDICT => {
            format!("no verdict: {} and {} runs (an interval needs at least {MIN_RUNS_FOR_VERDICT} in each)", runs.0, runs.1)
        }
        Some(p) if p.lo > 0.5 || p.hi < 0.5 => {
            let winner = if p.lo > 0.5 { format!("{x} beats {y}") } else { format!("{y} beats {x}") };
            match runs.0.min(runs.1) {
                n if n < FEW_RUNS => format!(
                    "{winner} by the interval, but over only {n} seeds in one arm, where a bootstrap interval is unreliable: not evidence"
                ),
                _ => format!("{winner} (the interval excludes 0.5)"),
            }
        }
        _ => "not settled (the interval contains 0.5)".into(),
    }
}

/// IQM(x) − IQM(y) with its stratified-bootstrap interval (x and y resampled independently).
pub fn iqm_difference(x: &[f64], y: &[f64], boot: &Bootstrap) -> Estimate {
    let (xs, ys) = (vec![x.to_vec()], vec![y.to_vec()]);
    let (lo, hi) = boot.intervals(&[&xs, &ys], |s| vec![iqm(&s[0][0]) - iqm(&s[1][0])])[0];
    Estimate { point: iqm(x) - iqm(y), lo, hi }
}

/// The focused comparisons: the plan's `comparison` arm against each of its controls, on the
/// paper's metric (`training`) and on each held-out score.
pub(super) fn comparisons(md: &mut String, plan: &SweepPlan, training: &[GroupStats], held: &[HeldOut], boot: &Bootstrap) -> Vec<Versus> {
    let Some(c) = &plan.comparison else { return vec![] };
    let index = |key: &str| plan.groups.iter().position(|g| g.key == key);
    let Some(a) = index(&c.arm) else { return vec![] };
    let mut scores: Vec<(String, Vec<Vec<f64>>)> =
        vec![("final training success (the paper's metric)".into(), training.iter().map(|g| g.scores.clone()).collect())];
    for h in held {
        scores.push((format!("held-out success on `{}`", h.env), h.groups.iter().map(|g| g.scores.clone()).collect()));
    }
    let x = &plan.groups[a].label;
    let mut all = Vec::new();
    let _ = writeln!(md, "\n### {x} against each control\n");
    let _ = writeln!(
        md,
        "P({x} > Y) = the probability that a run of {x} ends with a higher score than a run of Y (ties count ½), \
         with its 95% stratified-bootstrap interval; Δ IQM = IQM({x}) − IQM(Y) with its interval. \
         Below {MIN_RUNS_FOR_VERDICT} runs in either arm neither is given.\n"
    );
    let _ = writeln!(md, "| score | Y | runs ({x}, Y) | P({x} > Y) [95% CI] | Δ IQM [95% CI] | verdict |");
    let _ = writeln!(md, "|---|---|---|---|---|---|");
    for (name, per_group) in &scores {
        for key in &c.against {
            let Some(b) = index(key) else { continue };
            let (xs, ys) = (&per_group[a], &per_group[b]);
            let runs = (xs.len(), ys.len());
            let enough = runs.0 >= MIN_RUNS_FOR_VERDICT && runs.1 >= MIN_RUNS_FOR_VERDICT;
            let p = enough.then(|| boot.probability_of_improvement(std::slice::from_ref(xs), std::slice::from_ref(ys)));
            let d = enough.then(|| iqm_difference(xs, ys, boot));
            let y = &plan.groups[b].label;
            let show = |e: &Option<Estimate>| e.as_ref().map_or("–".into(), |e| ci(e, 2));
            let _ = writeln!(
                md,
                "| {name} | {y} | {}, {} | {} | {} | {} |",
                runs.0,
                runs.1,
                show(&p),
                show(&d),
                verdict(x, y, runs, p.as_ref())
            );
            all.push(Versus { score: name.clone(), x: x.clone(), y: y.clone(), runs, probability: p, iqm_difference: d });
        }
    }
    all
}

/// Hanley and McNeil's (1982) variance of the Mann-Whitney estimate `a` of P(X > Y) from `nx`
/// and `ny` runs: `[a(1−a) + (nx−1)(Q1 − a²) + (ny−1)(Q2 − a²)] / (nx·ny)`, with
/// `Q1 = a/(2−a)` and `Q2 = 2a²/(1+a)` (Radiology 143(1), eq. 2).
pub fn hanley_mcneil_variance(a: f64, nx: f64, ny: f64) -> f64 {
    let (q1, q2) = (a / (2.0 - a), 2.0 * a * a / (1.0 + a));
    (a * (1.0 - a) + (nx - 1.0) * (q1 - a * a) + (ny - 1.0) * (q2 - a * a)) / (nx * ny)
}

/// The fewest seeds per arm whose normal-approximation 95% interval of P(X > Y) has half-width
/// at most `half_width`, at the true value `a` (Hanley and McNeil's variance); `None` above 10⁴.
pub fn seeds_for_half_width(a: f64, half_width: f64) -> Option<u64> {
    (2..=10_000u64).find(|&n| 1.96 * hanley_mcneil_variance(a, n as f64, n as f64).sqrt() <= half_width)
}

/// The power statement of the comparison's first control on the paper's metric.
#[derive(Debug, Clone, Serialize)]
pub struct Power {
    /// The focused arm and its first control.
    pub x: String,
    /// The control.
    pub y: String,
    /// Runs of each.
    pub runs: (usize, usize),
    /// The observed P(x > y).
    pub probability: Option<f64>,
    /// Seeds per arm for an interval half-width of 0.1 at the observed P.
    pub seeds_for_0_1: Option<u64>,
    /// Whether the runs settle the question, and how.
    pub settled: String,
}

/// Writes the power statement for the comparison's first control on the paper's metric.
pub fn power(md: &mut String, versus: &[Versus]) -> Option<Power> {
    let v = versus.first()?;
    let _ = writeln!(md, "\n### How many seeds settle {} against {}\n", v.x, v.y);
    let mut settled = "not settled".to_string();
    let (probability, seeds) = match (&v.probability, &v.iqm_difference) {
        (Some(p), Some(d)) => {
            let n = seeds_for_half_width(p.point, 0.1);
            let half = (p.hi - p.lo) / 2.0;
            settled = if v.runs.0.min(v.runs.1) < FEW_RUNS {
                format!("not settled: fewer than {FEW_RUNS} seeds in an arm are too few for a bootstrap interval to be trusted")
            } else if p.lo > 0.5 || p.hi < 0.5 {
                "settled: the interval of P excludes 0.5".into()
            } else if d.lo >= -0.05 && d.hi <= 0.05 {
                "settled as equivalence: the interval of Δ IQM lies within ±0.05".into()
            } else {
                format!("not settled: the interval of P contains 0.5 and that of Δ IQM, [{:.2}, {:.2}], is not within ±0.05", d.lo, d.hi)
            };
            let need = n.map_or("more than 10,000".into(), |n| n.to_string());
            let _ = writeln!(
                md,
                "On the paper's metric, over {} and {} seeds, P({} > {}) = {:.2} with a bootstrap interval of half-width {half:.2}. \
                 At that value of P, Hanley and McNeil's (1982) variance of the Mann-Whitney statistic puts the seeds per arm for a \
                 95% interval of half-width 0.1 at {need}. With these runs the question is {settled}.",
                v.runs.0, v.runs.1, v.x, v.y, p.point
            );
            (Some(p.point), n)
        }
        _ => {
            let _ = writeln!(
                md,
                "With {} and {} seeds no interval can be computed (at least {MIN_RUNS_FOR_VERDICT} per arm are needed), so there is no power statement yet.",
                v.runs.0, v.runs.1
            );
            (None, None)
        }
    };
    Some(Power { x: v.x.clone(), y: v.y.clone(), runs: v.runs, probability, seeds_for_0_1: seeds, settled })
}

/// The cost table: wall time per run, the share spent selecting, and the CPUs.
pub fn cost(md: &mut String, plan: &SweepPlan, summaries: &[Vec<RunSummary>]) {
    let _ = writeln!(md, "\n### Cost per configuration\n");
    let _ = writeln!(
        md,
        "Wall time per run (mean, with the range; a resumed run counts only its last process), and the share of it spent \
         choosing batches (CREST's selections; LaBER's scoring of its large batch), on the CPU each run trained on.\n"
    );
    let _ = writeln!(md, "| algorithm | runs | wall time per run [s] | selection share | CPU |");
    let _ = writeln!(md, "|---|---|---|---|---|");
    for (g, sums) in plan.groups.iter().zip(summaries) {
        let range = |v: &[f64], f: &dyn Fn(f64) -> String| match v.len() {
            0 => "–".to_string(),
            1 => f(v[0]),
            _ => {
                let (lo, hi) = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
                format!("{} ({}–{})", f(crest_runlog::stats::mean(v)), f(lo), f(hi))
            }
        };
        let wall: Vec<f64> = sums.iter().map(|s| s.wall_s).collect();
        let share: Vec<f64> = sums.iter().filter_map(|s| s.selection_share).filter(|v| v.is_finite()).collect();
        let mut cpus: Vec<String> = sums.iter().map(|s| s.cpu.clone().unwrap_or_else(|| "not recorded".into())).collect();
        cpus.sort();
        cpus.dedup();
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} |",
            g.label,
            sums.len(),
            range(&wall, &|x| format!("{x:.0}")),
            range(&share, &|x| format!("{:.1}%", 100.0 * x)),
            if cpus.is_empty() { "–".into() } else { cpus.join("; ") }
        );
    }
}

/// One `crest-rl bench update --json` or `bench coreset --json` measurement kept beside a
/// study (`bench/*.json`): a timing against its FLOP floor on the CPU that made it.
#[derive(Debug, Clone, serde::Deserialize)]
struct FloorMeasurement {
    cpu: String,
    sgemm_gflops: f64,
    floor_ratio: f64,
    flops: u64,
    #[serde(default)]
    median_us: Option<f64>,
    #[serde(default)]
    median_ms: Option<f64>,
    #[serde(default)]
    hidden: Option<usize>,
    #[serde(default)]
    batch: Option<usize>,
    #[serde(default)]
    path: Option<String>,
}

/// The update's and the selection's time against their FLOP floors, from the `bench/*.json`
/// files in `out` (timings stay out of `stats.json`, which `--report-only` rebuilds byte for
/// byte from the runs). Writes nothing when there are none.
pub fn floors(md: &mut String, out: &Path) {
    let mut files: Vec<_> = std::fs::read_dir(out.join("bench"))
        .map(|d| d.filter_map(|e| e.ok()).map(|e| e.path()).filter(|p| p.extension().is_some_and(|x| x == "json")).collect())
        .unwrap_or_default();
    files.sort();
    let rows: Vec<(String, FloorMeasurement)> = files
        .iter()
        .filter_map(|p| {
            let m = serde_json::from_str(&std::fs::read_to_string(p).ok()?).ok()?;
            Some((p.file_name()?.to_string_lossy().to_string(), m))
        })
        .collect();
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(
        md,
        "
### Time against the FLOP floor
"
    );
    let _ = writeln!(
        md,
        "The floor is the work's matrix-product FLOPs (counted for the update; the upper-triangle Gram for a selection) \
         divided by the machine's sgemm peak (the best of twenty 1024³ products on one thread), both measured by the same \
         `crest-rl bench` command on the CPU named. A ratio of 1 would mean every cycle went to products at the peak rate.\n"
    );
    let _ = writeln!(md, "| file | what | time | GFLOP | sgemm peak [GFLOP/s] | × floor | CPU |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    for (name, m) in rows {
        let (what, time) = match (m.median_us, m.median_ms) {
            (Some(us), _) => {
                (format!("DDPG update, hidden {}, batch {}", m.hidden.unwrap_or(0), m.batch.unwrap_or(0)), format!("{us:.0} µs"))
            }
            (_, Some(ms)) => (format!("one selection ({} Gram)", m.path.as_deref().unwrap_or("?")), format!("{ms:.1} ms")),
            _ => continue,
        };
        let _ = writeln!(
            md,
            "| `{name}` | {what} | {time} | {:.3} | {:.1} | {:.2} | {} |",
            m.flops as f64 / 1e9,
            m.sgemm_gflops,
            m.floor_ratio,
            m.cpu
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hanley and McNeil 1982, eq. 2 by hand: at a = 0.5 with 10 and 10 runs,
    /// Q1 = Q2 = 1/3, so Var = [0.25 + 9·(1/12) + 9·(1/12)] / 100 = 0.0175.
    #[test]
    fn hanley_mcneil_variance_matches_a_hand_computation() {
        assert!((hanley_mcneil_variance(0.5, 10.0, 10.0) - 0.0175).abs() < 1e-12);
        // a = 0.8, 5 and 4 runs: Q1 = 0.8/1.2, Q2 = 1.28/1.8.
        let (q1, q2) = (0.8 / 1.2, 1.28 / 1.8);
        let v = (0.16 + 4.0 * (q1 - 0.64) + 3.0 * (q2 - 0.64)) / 20.0;
        assert!((hanley_mcneil_variance(0.8, 5.0, 4.0) - v).abs() < 1e-12);
        // At a = 0.5 the half-width 1.96·√Var first drops to 0.1 at n = 65 seeds per arm:
        // Var(64) = (0.25 + 126/12) / 4096 = 0.0026245, 1.96·√ = 0.1004 > 0.1; Var(65) = 0.0025838 → 0.0996.
        assert_eq!(seeds_for_half_width(0.5, 0.1), Some(65));
    }

    #[test]
    fn no_verdict_below_two_runs_and_none_claimed_when_the_interval_holds_one_half() {
        let p = Estimate { point: 1.0, lo: 1.0, hi: 1.0 };
        assert!(verdict("A", "B", (1, 1), Some(&p)).starts_with("no verdict"));
        assert!(verdict("A", "B", (5, 1), Some(&p)).starts_with("no verdict"));
        assert!(verdict("A", "B", (2, 2), Some(&p)).ends_with("not evidence"));
        assert_eq!(verdict("A", "B", (5, 6), Some(&p)), "A beats B (the interval excludes 0.5)");
        let q = Estimate { point: 0.6, lo: 0.3, hi: 0.9 };
        assert!(verdict("A", "B", (10, 10), Some(&q)).starts_with("not settled"));
    }
}
