//! The report's curve figures: IQM sample-efficiency curves and performance profiles.

use super::super::SweepPlan;
use super::{GroupStats, Metric};
use crate::cmd::plot::PALETTE;
use crest_runlog::plot::{Figure, Series};
use crest_runlog::results::{Curve, interpolate};
use crest_runlog::stats::{Aggregate, Bootstrap, Scores, iqm};

pub(super) fn metric_slug(m: Metric) -> &'static str {
    match m {
        Metric::Success => "success",
        Metric::Reward => "reward",
    }
}

/// IQM over seeds on a grid of 60 steps per group (of `members`), with a bootstrap band.
pub(super) fn iqm_curves(plan: &SweepPlan, curves: &[Vec<Curve>], members: &[usize], m: Metric, env: &str, boot: &Bootstrap) -> Figure {
    let series = members
        .iter()
        .enumerate()
        .map(|(i, &k)| {
            let (g, cs) = (&plan.groups[k], &curves[k]);
            let end = cs.iter().filter_map(|c| c.steps.last().copied()).fold(f64::INFINITY, f64::min);
            let start = cs.iter().filter_map(|c| c.steps.first().copied()).fold(0.0f64, f64::max);
            let (mut x, mut y, mut lo, mut hi) = (vec![], vec![], vec![], vec![]);
            if end.is_finite() && end > start {
                let grid: Vec<f64> = (0..=60).map(|k| start + (end - start) * k as f64 / 60.0).collect();
                let at: Vec<Vec<f64>> = grid
                    .iter()
                    .map(|&s| cs.iter().filter_map(|c| interpolate(&c.steps, m.curve(c), s)).filter(|v| v.is_finite()).collect())
                    .collect();
                let small = Bootstrap { reps: boot.reps.min(500), ..*boot };
                for (s, vals) in grid.iter().zip(&at) {
                    if vals.is_empty() {
                        continue;
                    }
                    let e = small.aggregate(Aggregate::Iqm, std::slice::from_ref(vals));
                    x.push(*s);
                    y.push(iqm(vals));
                    lo.push(e.lo);
                    hi.push(e.hi);
                }
            }
            Series { label: format!("{} (n={})", g.label, cs.len()), color: PALETTE[i % PALETTE.len()], x, y, lo, hi, dashed: false }
        })
        .collect();
    Figure {
        title: format!("{env}: IQM of {}", m.name()),
        x_label: "env steps".into(),
        y_label: format!("IQM {}", m.name()),
        series,
        caption: String::new(),
    }
}

/// Performance profiles of the groups' final scores, with bootstrap bands.
pub(super) fn profile(groups: &[GroupStats], m: Metric, env: &str, boot: &Bootstrap) -> Figure {
    let all: Vec<f64> = groups.iter().flat_map(|g| g.scores.iter().copied()).collect();
    let (lo, hi) = all.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    let (lo, hi) = if m == Metric::Success {
        (0.0, 1.0)
    } else if lo < hi {
        (lo, hi)
    } else {
        (lo - 1.0, lo + 1.0)
    };
    let taus: Vec<f64> = (0..=50).map(|k| lo + (hi - lo) * k as f64 / 50.0).collect();
    let series = groups
        .iter()
        .enumerate()
        .filter(|(_, g)| g.runs > 0)
        .map(|(i, g)| {
            let scores: Scores = vec![g.scores.clone()];
            let est = boot.performance_profile(&scores, &taus);
            Series {
                label: format!("{} (n={})", g.label, g.runs),
                color: PALETTE[i % PALETTE.len()],
                x: taus.clone(),
                y: est.iter().map(|e| e.point).collect(),
                lo: est.iter().map(|e| e.lo).collect(),
                hi: est.iter().map(|e| e.hi).collect(),
                dashed: false,
            }
        })
        .collect();
    Figure {
        title: format!("{env}: performance profile"),
        x_label: format!("final {} threshold tau", m.name()),
        y_label: "fraction of runs with score > tau".into(),
        series,
        caption: String::new(),
    }
}
