//! A sweep's report: `results.md` (IQM, mean and median of the final scores with 95%
//! stratified-bootstrap intervals, the probability of improvement of every pair, the paper's
//! numbers beside ours), `stats.json` (the same numbers), and the figures (learning curves,
//! IQM sample-efficiency curves, performance profiles; reference logs in their own panel).

mod figures;
mod study;

use super::{SweepPlan, SweepRun};
use crate::CliError;
use crate::cmd::plot::{Group, PALETTE, figures, write_figure, write_intervals};
use crest_runlog::plot::{IntervalChart, IntervalRow};
use crest_runlog::results::{Curve, RunSummary, read_curve};
use crest_runlog::stats::{Aggregate, Bootstrap, Estimate};
use figures::{Axis, iqm_curves, metric_slug, profile};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// The file-name prefix of the paper's logs for an env id.
pub fn reference_prefix(env: &str) -> &'static str {
    match env.trim_start_matches("metadrive:") {
        "MetaDrive-Tut-Hard-v0" => "tut-hard-",
        "Pendulum-v1" => "pendulum-",
        _ => "",
    }
}

/// Whether episodes of `env` can succeed (driving envs), so success rate is a score.
pub(super) fn has_success(env: &str) -> bool {
    let id = env.trim_start_matches("metadrive:");
    env.starts_with("metadrive:") || crest_env::drive::DriveConfig::preset(id).is_some()
}

/// A final score: which summary number, and its name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
enum Metric {
    Success,
    Reward,
}

impl Metric {
    fn of(self, s: &RunSummary) -> Option<f64> {
        match self {
            Metric::Success => s.success_rate,
            Metric::Reward => s.episode_reward,
        }
    }
    fn name(self) -> &'static str {
        match self {
            Metric::Success => "success rate",
            Metric::Reward => "episode reward",
        }
    }
    fn digits(self) -> usize {
        match self {
            Metric::Success => 2,
            Metric::Reward => 1,
        }
    }
    fn curve(self, c: &Curve) -> &Vec<f64> {
        match self {
            Metric::Success => &c.success,
            Metric::Reward => &c.reward,
        }
    }
}

/// One group's numbers on one env.
#[derive(Debug, Clone, Serialize)]
struct GroupStats {
    label: String,
    runs: usize,
    metric: Metric,
    scores: Vec<f64>,
    iqm: Estimate,
    mean: Estimate,
    median: Estimate,
    /// IQM of the final episode cost over the runs that logged one (driving envs).
    #[serde(skip_serializing_if = "Option::is_none")]
    cost_iqm: Option<Estimate>,
}

/// P(row > column) on one env.
#[derive(Debug, Clone, Serialize)]
struct Improvement {
    x: String,
    y: String,
    metric: Metric,
    probability: Estimate,
}

/// Everything `stats.json` holds for one env.
#[derive(Debug, Clone, Serialize)]
struct EnvStats {
    env: String,
    bootstrap_reps: usize,
    confidence: f64,
    groups: Vec<GroupStats>,
    improvement: Vec<Improvement>,
    /// Deterministic success of the final policies on each evaluation env (`evals`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    held_out: Vec<study::HeldOut>,
    /// The focused comparison's P(arm > control) and Δ IQM on every score.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    versus: Vec<study::Versus>,
    /// Seeds needed against the first control.
    #[serde(skip_serializing_if = "Option::is_none")]
    power: Option<study::Power>,
}

/// A point with its interval; a point alone (NaN bounds: one run) says that it has none.
fn ci(e: &Estimate, d: usize) -> String {
    match (e.point.is_nan(), e.lo.is_nan() || e.hi.is_nan()) {
        (true, _) => "–".into(),
        (false, true) => format!("{:.d$} (1 run, no interval)", e.point),
        (false, false) => format!("{:.d$} [{:.d$}, {:.d$}]", e.point, e.lo, e.hi),
    }
}

/// The bootstrap estimate of `m` over `scores`: NaN for none, and for one run the point with
/// NaN bounds, since a resample of one value is no interval.
fn estimate(boot: &Bootstrap, m: Aggregate, scores: &[f64]) -> Estimate {
    match scores.len() {
        0 => Estimate { point: f64::NAN, lo: f64::NAN, hi: f64::NAN },
        1 => Estimate { point: scores[0], lo: f64::NAN, hi: f64::NAN },
        _ => boot.aggregate(m, &[scores.to_vec()]),
    }
}

fn opt(v: Option<f64>, d: usize) -> String {
    v.filter(|x| x.is_finite()).map_or("–".into(), |x| format!("{x:.d$}"))
}

/// The fewest bootstrap resamples a report accepts.
pub const MIN_REPS: usize = 100;

/// Writes `results.md`, `stats.json` and the figures; returns the Markdown. `refs` are the
/// paper's logs for `plan.envs[0]`, drawn only in that env's section.
pub fn write(plan: &SweepPlan, out: &Path, refs: &[Group], elapsed: f64, reps: usize) -> Result<String, CliError> {
    let boot = Bootstrap { reps, confidence: 0.95, seed: 0 };
    let runs = plan.runs();
    let mut md = String::new();
    let _ = writeln!(md, "# {}\n", plan.title);
    let finished = runs.iter().filter(|r| super::is_finished(out, r)).count();
    let _ = writeln!(
        md,
        "{finished} of {} runs finished ({} configuration(s) × {} env(s) × seeds 0–{}); the finished runs took {:.0} s of compute in all (the sum of their wall times; this invocation {elapsed:.0} s).\n",
        runs.len(),
        plan.groups.len(),
        plan.envs.len(),
        plan.seeds - 1,
        runs.iter()
            .filter_map(|r| RunSummary::read(&out.join("runs").join(&r.name).join("summary.json")).ok())
            .map(|s| s.wall_s)
            .sum::<f64>()
    );
    let _ = writeln!(
        md,
        "\"Final\" = the mean over the last 100 finished training episodes at the end of a run (the paper's definition). \
         Each cell gives the statistic over seeds and its 95% stratified-bootstrap confidence interval ({reps} resamples, seed 0; \
         percentile method, as rliable). IQM = interquartile mean: the mean of the middle 50% of runs, robust to outlier seeds. \
         With few seeds the intervals are wide; an interval that contains another's point estimate is no evidence of a difference.\n"
    );
    let mut all_stats = Vec::new();
    for env in &plan.envs {
        let metrics: &[Metric] = if has_success(env) { &[Metric::Success, Metric::Reward] } else { &[Metric::Reward] };
        let primary = metrics[0];
        let env_runs: Vec<&SweepRun> = runs.iter().filter(|r| &r.env == env).collect();
        let summaries: Vec<Vec<RunSummary>> = (0..plan.groups.len())
            .map(|g| {
                env_runs
                    .iter()
                    .filter(|r| r.group == g)
                    .filter_map(|r| RunSummary::read(&out.join("runs").join(&r.name).join("summary.json")).ok())
                    .collect()
            })
            .collect();
        let _ = writeln!(md, "## {env}\n");
        // Final scores.
        let with_paper = plan.groups.iter().any(|g| g.paper.is_some());
        let mut head = format!("| algorithm | seeds | IQM {p} [95% CI] | mean {p} [95% CI] | median {p} |", p = primary.name());
        if metrics.len() > 1 {
            head.push_str(" IQM episode reward [95% CI] |");
        }
        // Safe-RL cost beside return, for runs that logged it (written since costs are logged).
        let with_cost = metrics.len() > 1 && summaries.iter().flatten().any(|s| s.episode_cost.is_some());
        if with_cost {
            head.push_str(" IQM episode cost [95% CI] |");
        }
        head.push_str(" wall time per run [s] | steps/s |");
        if with_paper {
            head.push_str(" paper: success | paper: reward |");
        }
        let _ = writeln!(md, "{head}\n{}", "|---".repeat(head.matches('|').count() - 1) + "|");
        let mut groups = Vec::new();
        for (g, sums) in plan.groups.iter().zip(&summaries) {
            let scores: Vec<f64> = sums.iter().filter_map(|s| primary.of(s)).filter(|v| v.is_finite()).collect();
            let est = |m: Aggregate| estimate(&boot, m, &scores);
            let costs: Vec<f64> = sums.iter().filter_map(|s| s.episode_cost).filter(|v| v.is_finite()).collect();
            let gs = GroupStats {
                label: g.label.clone(),
                runs: scores.len(),
                metric: primary,
                iqm: est(Aggregate::Iqm),
                mean: est(Aggregate::Mean),
                median: est(Aggregate::Median),
                scores: scores.clone(),
                cost_iqm: with_cost.then(|| estimate(&boot, Aggregate::Iqm, &costs)),
            };
            let d = primary.digits();
            let median = if gs.median.point.is_nan() { "–".into() } else { format!("{:.d$}", gs.median.point) };
            let mut row = format!("| {} | {} | {} | {} | {median} |", g.label, gs.runs, ci(&gs.iqm, d), ci(&gs.mean, d));
            if metrics.len() > 1 {
                let r: Vec<f64> = sums.iter().filter_map(|s| s.episode_reward).filter(|v| v.is_finite()).collect();
                let cell = ci(&estimate(&boot, Aggregate::Iqm, &r), 1);
                row.push_str(&format!(" {cell} |"));
            }
            if let Some(c) = &gs.cost_iqm {
                row.push_str(&format!(" {} |", ci(c, 2)));
            }
            let wall: Vec<f64> = sums.iter().map(|s| s.wall_s).collect();
            let sps: Vec<f64> = sums.iter().map(|s| s.steps_per_s).collect();
            let avg = |v: &[f64]| (!v.is_empty()).then(|| crest_runlog::stats::mean(v));
            row.push_str(&format!(" {} | {} |", opt(avg(&wall), 0), opt(avg(&sps), 0)));
            if with_paper {
                let p = g.paper.unwrap_or(super::PaperRow { success: None, reward: None, samples: None, wall_s: None });
                // The paper's numbers beside ours only at the same budget; otherwise say so.
                let ours = sums.first().map(|s| s.total_steps);
                let apart = matches!((p.samples, ours), (Some(a), Some(b)) if (a as f64 - b as f64).abs() > 0.05 * a as f64);
                if apart {
                    let (a, b) = (p.samples.unwrap_or(0), ours.unwrap_or(0));
                    let note = format!("(paper at {a} steps, ours at {b}: not comparable)");
                    row.push_str(&format!(" {} {note} | {} {note} |", opt(p.success, 2), opt(p.reward, 2)));
                } else {
                    row.push_str(&format!(" {} | {} |", opt(p.success, 2), opt(p.reward, 2)));
                }
            }
            let _ = writeln!(md, "{row}");
            groups.push(gs);
        }
        if with_paper {
            let _ = writeln!(md, "\nThe paper's numbers are single runs (one seed each), so they carry no interval.");
        }
        // Probability of improvement.
        let mut improvement = Vec::new();
        let ready: Vec<&GroupStats> = groups.iter().filter(|g| g.runs > 0).collect();
        if ready.len() > 1 && plan.comparison.is_none() {
            let _ = writeln!(md, "\n### Probability of improvement ({})\n", primary.name());
            let _ = writeln!(
                md,
                "P(X > Y) = the probability that a run of X ends with a higher final {} than a run of Y (ties count ½), \
                 with its 95% bootstrap interval; X beats Y when the whole interval lies above 0.5.\n",
                primary.name()
            );
            let _ = writeln!(md, "| X | Y | probability of improvement P(X > Y) [95% CI] | verdict |");
            let _ = writeln!(md, "|---|---|---|---|");
            let mut sentences = Vec::new();
            // X is the later-listed configuration (a variant against its baseline: DDPG-S > DDPG).
            for (i, y) in ready.iter().enumerate() {
                for x in &ready[i + 1..] {
                    let runs = (x.runs, y.runs);
                    let verdict = study::verdict(&x.label, &y.label, runs, None);
                    if runs.0 < study::MIN_RUNS_FOR_VERDICT || runs.1 < study::MIN_RUNS_FOR_VERDICT {
                        let _ = writeln!(md, "| {} | {} | – | {verdict} |", x.label, y.label);
                        sentences.push(format!("- {} against {}: {verdict}.", x.label, y.label));
                        continue;
                    }
                    let p = boot.probability_of_improvement(std::slice::from_ref(&x.scores), std::slice::from_ref(&y.scores));
                    let verdict = study::verdict(&x.label, &y.label, runs, Some(&p));
                    let _ = writeln!(md, "| {} | {} | {} | {verdict} |", x.label, y.label, ci(&p, 2));
                    sentences.push(format!(
                        "- P({} > {}) = {:.2} [{:.2}, {:.2}] over {} and {} seeds: {verdict}.",
                        x.label, y.label, p.point, p.lo, p.hi, x.runs, y.runs
                    ));
                    improvement.push(Improvement { x: x.label.clone(), y: y.label.clone(), metric: primary, probability: p });
                }
            }
            let _ = writeln!(md);
            for s in sentences {
                let _ = writeln!(md, "{s}");
            }
        }
        let held_out = study::held_out(&mut md, plan, out, &env_runs, &boot);
        let versus = if primary == Metric::Success { study::comparisons(&mut md, plan, &groups, &held_out, &boot) } else { vec![] };
        let power = study::power(&mut md, &versus);
        // Timings go to results.md only: they differ between two executions of the same runs,
        // and stats.json must not.
        study::cost(&mut md, plan, &summaries);
        if env == &plan.envs[0] {
            study::floors(&mut md, out);
        }
        // Figures.
        let curves: Vec<Vec<Curve>> = (0..plan.groups.len())
            .map(|g| {
                env_runs
                    .iter()
                    .filter(|r| r.group == g)
                    .filter_map(|r| read_curve(&out.join("runs").join(&r.name).join("progress.csv")).ok())
                    .collect()
            })
            .collect();
        // Each group's gradient batch, from its first finished run's config.toml.
        let batch: Vec<Option<usize>> = (0..plan.groups.len())
            .map(|g| {
                env_runs
                    .iter()
                    .filter(|r| r.group == g)
                    .find_map(|r| std::fs::read_to_string(out.join("runs").join(&r.name).join("config.toml")).ok())
                    .and_then(|t| toml::from_str::<crest_algo::presets::TrainConfig>(&t).ok())
                    .and_then(|c| c.gradient_batch())
            })
            .collect();
        let slug = super::env_slug(env);
        let stem = if plan.envs.len() > 1 { format!("{slug}_") } else { String::new() };
        // One panel per step budget, so a 1M-step PPO does not squash 100k-step runs out of sight.
        let budget = |g: usize| {
            plan.groups[g].steps.map_or_else(|| curves[g].iter().filter_map(|c| c.steps.last().copied()).fold(0.0, f64::max), |s| s as f64)
        };
        let mut budgets: Vec<f64> = (0..plan.groups.len()).map(budget).collect();
        budgets.sort_by(f64::total_cmp);
        budgets.dedup();
        let mut figs = Vec::new();
        for b in &budgets {
            let members: Vec<usize> = (0..plan.groups.len()).filter(|&g| budget(g) == *b).collect();
            let tag = if budgets.len() > 1 { format!("_{}", crest_runlog::plot::tick_labels(&[*b])[0]) } else { String::new() };
            let title = if budgets.len() > 1 { format!("{env}, {} steps", crest_runlog::plot::tick_labels(&[*b])[0]) } else { env.clone() };
            let plot_groups: Vec<Group> = members
                .iter()
                .map(|&g| Group {
                    label: format!("{} (n={})", plan.groups[g].label, curves[g].len()),
                    curves: curves[g].clone(),
                    reference: false,
                })
                .collect();
            let [reward_fig, success_fig] = figures(&plot_groups, &title);
            figs.push((format!("{stem}curves_reward{tag}"), reward_fig, "Lines: mean over seeds; shaded band: min to max over seeds."));
            if metrics.len() > 1 {
                figs.push((
                    format!("{stem}curves_success{tag}"),
                    success_fig,
                    "Lines: mean over seeds; shaded band: min to max over seeds.",
                ));
            }
            for &m in metrics {
                figs.push((
                    format!("{stem}iqm_{}{tag}", metric_slug(m)),
                    iqm_curves(plan, &curves, &batch, &members, (m, Axis::Steps), &title, &boot),
                    "IQM sample-efficiency curve: interquartile mean over seeds at each step; band: its 95% bootstrap interval.",
                ));
            }
        }
        // Against the data the gradients saw and against wall-clock time, every budget shares a
        // panel: that is the comparison these views exist for.
        let all: Vec<usize> = (0..plan.groups.len()).collect();
        for (axis, caption) in [
            (
                Axis::Samples,
                "IQM over seeds against the transitions the gradients were computed on (each group's gradient batch × its updates so far); band: 95% bootstrap interval.",
            ),
            (
                Axis::Time,
                "IQM over seeds against wall-clock seconds since the run started (selection included, on the CPU each run names in its summary); band: 95% bootstrap interval.",
            ),
        ] {
            figs.push((
                format!("{stem}iqm_{}{}", metric_slug(primary), axis.slug()),
                iqm_curves(plan, &curves, &batch, &all, (primary, axis), env, &boot),
                caption,
            ));
        }
        figs.push((
            format!("{stem}profile_{}", metric_slug(primary)),
            profile(&groups, primary, env, &boot),
            "Performance profile: fraction of runs whose final score exceeds tau; band: its 95% bootstrap interval.",
        ));
        if !refs.is_empty() && env == &plan.envs[0] {
            // Like our runs, the paper's logs get one panel per budget (each log's last step,
            // to the nearest of our budgets).
            let end = |g: &Group| g.curves.iter().filter_map(|c| c.steps.last().copied()).fold(0.0, f64::max);
            let nearest = |x: f64| budgets.iter().copied().min_by(|a, b| (a - x).abs().total_cmp(&(b - x).abs())).unwrap_or(x);
            for b in &budgets {
                let these: Vec<Group> = refs
                    .iter()
                    .filter(|g| nearest(end(g)) == *b)
                    .map(|g| Group { label: g.label.clone(), curves: g.curves.clone(), reference: true })
                    .collect();
                if these.is_empty() {
                    continue;
                }
                let tag = if budgets.len() > 1 { format!("_{}", crest_runlog::plot::tick_labels(&[*b])[0]) } else { String::new() };
                let [r, s] = figures(&these, &format!("{env}: the paper's own logs"));
                let caption = "The paper's own training logs (single runs, dashed), in their own panel.";
                figs.push((format!("{stem}reference_reward{tag}"), r, caption));
                if metrics.len() > 1 {
                    figs.push((format!("{stem}reference_success{tag}"), s, caption));
                }
            }
        }
        let _ = writeln!(md, "\n### Figures\n");
        let mut charts = vec![(
            format!("{stem}iqm_ci_{}", metric_slug(primary)),
            IntervalChart {
                title: format!("{env}: final {}", primary.name()),
                x_label: format!("IQM of the final {} over seeds", primary.name()),
                rows: groups
                    .iter()
                    .enumerate()
                    .filter(|(_, g)| g.runs > 0)
                    .map(|(i, g)| IntervalRow::new(format!("{} (n={})", g.label, g.runs), PALETTE[i % PALETTE.len()], g.iqm))
                    .collect(),
                x_range: (primary == Metric::Success).then_some([0.0, 1.0]),
                reference: None,
                caption: "Tick: IQM over seeds; bar: its 95% stratified-bootstrap interval.".into(),
            },
        )];
        if !improvement.is_empty() {
            charts.push((
                format!("{stem}poi_{}", metric_slug(primary)),
                IntervalChart {
                    title: format!("{env}: probability of improvement"),
                    x_label: format!("P(X > Y), final {}", primary.name()),
                    rows: improvement
                        .iter()
                        .enumerate()
                        .map(|(i, p)| IntervalRow::new(format!("{} > {}", p.x, p.y), PALETTE[i % PALETTE.len()], p.probability))
                        .collect(),
                    x_range: Some([0.0, 1.0]),
                    reference: Some(0.5),
                    caption: "Tick: P(X > Y); bar: its 95% bootstrap interval; X beats Y where the bar lies right of 0.5.".into(),
                },
            ));
        }
        for (name, chart) in &charts {
            write_intervals(out, name, chart)?;
            let _ = writeln!(md, "![{name}]({name}.png)\n\n*{}*\n", chart.caption);
        }
        for (name, fig, caption) in &mut figs {
            fig.caption = caption.to_string();
            write_figure(out, name, fig)?;
            let _ = writeln!(md, "![{name}]({name}.png)\n\n*{caption}*\n");
        }
        all_stats.push(EnvStats { env: env.clone(), bootstrap_reps: reps, confidence: 0.95, groups, improvement, held_out, versus, power });
    }
    let _ = writeln!(
        md,
        "Every finished run's directory is under `runs/`, its console output under `logs/`; `stats.json` holds these numbers."
    );
    crest_runlog::write_atomic(&out.join("stats.json"), &crest_runlog::to_json(&all_stats))
        .map_err(|e| CliError::runtime(format!("cannot write stats.json: {e}")))?;
    crest_runlog::write_atomic(&out.join("results.md"), md.as_bytes())
        .map_err(|e| CliError::runtime(format!("cannot write results.md: {e}")))?;
    Ok(md)
}
