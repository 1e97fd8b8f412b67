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

/// What an IQM curve's x axis counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Axis {
    /// Env steps (`total_steps`).
    Steps,
    /// Transitions the gradients were computed on: the group's gradient batch × updates so far.
    Samples,
    /// Wall-clock seconds since the run started, selection included (`total_time`).
    Time,
}

impl Axis {
    pub(super) fn slug(self) -> &'static str {
        match self {
            Axis::Steps => "",
            Axis::Samples => "_samples",
            Axis::Time => "_time",
        }
    }
    fn label(self) -> &'static str {
        match self {
            Axis::Steps => "env steps",
            Axis::Samples => "samples used in gradients (batch × updates)",
            Axis::Time => "wall-clock time [s]",
        }
    }
    /// The x value of each row of `c`; `None` when the log lacks the column (or `batch`).
    fn xs(self, c: &Curve, batch: Option<usize>) -> Option<Vec<f64>> {
        let v: Vec<f64> = match self {
            Axis::Steps => c.steps.clone(),
            Axis::Samples => {
                let b = batch? as f64;
                c.updates.iter().map(|u| u * b).collect()
            }
            Axis::Time => c.time.clone(),
        };
        v.iter().all(|x| x.is_finite()).then_some(v)
    }
}

/// IQM over seeds on a grid of 60 points of `axis` per group (of `members`), with a bootstrap
/// band; `batch[g]` is group g's gradient batch (for [`Axis::Samples`]).
pub(super) fn iqm_curves(
    plan: &SweepPlan,
    curves: &[Vec<Curve>],
    batch: &[Option<usize>],
    members: &[usize],
    (m, axis): (Metric, Axis),
    env: &str,
    boot: &Bootstrap,
) -> Figure {
    let series = members
        .iter()
        .enumerate()
        .map(|(i, &k)| {
            let g = &plan.groups[k];
            let cs: Vec<(Vec<f64>, &Curve)> = curves[k].iter().filter_map(|c| Some((axis.xs(c, batch[k])?, c))).collect();
            let end = cs.iter().filter_map(|(x, _)| x.last().copied()).fold(f64::INFINITY, f64::min);
            let start = cs.iter().filter_map(|(x, _)| x.first().copied()).fold(0.0f64, f64::max);
            let (mut x, mut y, mut lo, mut hi) = (vec![], vec![], vec![], vec![]);
            if end.is_finite() && end > start {
                let grid: Vec<f64> = (0..=60).map(|k| start + (end - start) * k as f64 / 60.0).collect();
                let at: Vec<Vec<f64>> = grid
                    .iter()
                    .map(|&s| cs.iter().filter_map(|(xs, c)| interpolate(xs, m.curve(c), s)).filter(|v| v.is_finite()).collect())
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
            Series {
                label: format!("{} (n={})", g.label, cs.len()),
                color: PALETTE[i % PALETTE.len()],
                x,
                y,
                lo,
                hi,
                dashed: i >= PALETTE.len(),
            }
        })
        .collect();
    Figure {
        title: format!("{env}: IQM of {}", m.name()),
        x_label: axis.label().into(),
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
                dashed: i >= PALETTE.len(),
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
