//! Robust aggregate statistics over runs, after rliable (Agarwal et al., "Deep RL at the Edge
//! of the Statistical Precipice", NeurIPS 2021; the `rliable` package's `metrics.py` and
//! `library.py`).
//!
//! Scores come as a matrix of runs × tasks, stored per task ([`Scores`]: one `Vec` of run
//! scores for each task; tasks may hold different run counts for [`probability_of_improvement`]).
//!
//! - [`Aggregate::Mean`]: the mean over tasks of the per-task mean;
//! - [`Aggregate::Median`]: the median over tasks of the per-task mean;
//! - [`Aggregate::Iqm`]: the interquartile mean of all scores pooled (scipy's
//!   `trim_mean(·, 0.25)`: the sorted scores without the lowest and highest ⌊n/4⌋);
//! - [`probability_of_improvement`]: P(X > Y) per task as the Mann-Whitney U statistic over
//!   m·n (ties count ½), averaged over tasks;
//! - [`performance_profile`]: the fraction of all runs whose score exceeds τ;
//! - intervals: percentile intervals of a stratified bootstrap (runs resampled with
//!   replacement within each task; both algorithms independently for P(X > Y)), seeded, so a
//!   report is reproducible.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// Scores of one algorithm: for each task, one score per run.
pub type Scores = Vec<Vec<f64>>;

/// A point estimate with its confidence interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    /// The statistic on the scores.
    pub point: f64,
    /// Lower end of the interval.
    pub lo: f64,
    /// Upper end of the interval.
    pub hi: f64,
}

/// An aggregate metric over a score matrix.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Aggregate {
    /// Mean over tasks of the per-task mean.
    Mean,
    /// Median over tasks of the per-task mean.
    Median,
    /// Interquartile mean of all scores pooled.
    Iqm,
}

impl Aggregate {
    /// The metric of `scores`.
    pub fn of(self, scores: &[Vec<f64>]) -> f64 {
        match self {
            Aggregate::Mean => mean(&task_means(scores)),
            Aggregate::Median => median(&task_means(scores)),
            Aggregate::Iqm => iqm(&scores.iter().flatten().copied().collect::<Vec<_>>()),
        }
    }
}

fn task_means(scores: &[Vec<f64>]) -> Vec<f64> {
    scores.iter().map(|t| mean(t)).collect()
}

/// Arithmetic mean (NaN for no values).
pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// Median, the mean of the two middle values for an even count (numpy's `median`).
pub fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 { s[n / 2] } else { 0.5 * (s[n / 2 - 1] + s[n / 2]) }
}

/// Interquartile mean: scipy's `trim_mean(v, 0.25)`, the mean of the sorted values without the
/// lowest and the highest ⌊n/4⌋.
pub fn iqm(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let cut = s.len() / 4;
    mean(&s[cut..s.len() - cut])
}

/// P(X > Y): per task, the Mann-Whitney U statistic of X against Y over m·n (a tie counts ½),
/// then the mean over tasks.
pub fn probability_of_improvement(x: &[Vec<f64>], y: &[Vec<f64>]) -> f64 {
    let per_task = x.iter().zip(y).map(|(xt, yt)| {
        let mut u = 0.0;
        for &a in xt {
            for &b in yt {
                u += if a > b {
                    1.0
                } else if a == b {
                    0.5
                } else {
                    0.0
                };
            }
        }
        u / (xt.len() * yt.len()) as f64
    });
    per_task.sum::<f64>() / x.len() as f64
}

/// The fraction of all runs (pooled over tasks) whose score exceeds each `tau`.
pub fn performance_profile(scores: &[Vec<f64>], taus: &[f64]) -> Vec<f64> {
    let all: Vec<f64> = scores.iter().flatten().copied().collect();
    taus.iter().map(|&t| all.iter().filter(|&&s| s > t).count() as f64 / all.len() as f64).collect()
}

/// Settings of the bootstrap intervals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bootstrap {
    /// Resamples.
    pub reps: usize,
    /// Interval coverage, e.g. 0.95.
    pub confidence: f64,
    /// Seed of the resampling RNG.
    pub seed: u64,
}

impl Default for Bootstrap {
    fn default() -> Self {
        Self { reps: 2000, confidence: 0.95, seed: 0 }
    }
}

impl Bootstrap {
    /// The percentile interval of `stat` (any number of values at once) under the stratified
    /// bootstrap of `groups`: each resample redraws, for each algorithm and task separately,
    /// as many runs as it has, with replacement.
    pub fn intervals(&self, groups: &[&[Vec<f64>]], stat: impl Fn(&[Scores]) -> Vec<f64>) -> Vec<(f64, f64)> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let mut draws: Vec<Vec<f64>> = Vec::new();
        let mut sample: Vec<Scores> = groups.iter().map(|g| g.to_vec()).collect();
        for _ in 0..self.reps {
            for (g, s) in groups.iter().zip(sample.iter_mut()) {
                for (task, out) in g.iter().zip(s.iter_mut()) {
                    for o in out.iter_mut() {
                        *o = task[rng.random_range(0..task.len())];
                    }
                }
            }
            let v = stat(&sample);
            if draws.is_empty() {
                draws = vec![Vec::with_capacity(self.reps); v.len()];
            }
            for (d, x) in draws.iter_mut().zip(v) {
                d.push(x);
            }
        }
        let a = (1.0 - self.confidence) / 2.0;
        draws.into_iter().map(|mut d| (percentile(&mut d, a), percentile(&mut d, 1.0 - a))).collect()
    }

    /// An aggregate metric of one algorithm with its interval.
    pub fn aggregate(&self, metric: Aggregate, scores: &[Vec<f64>]) -> Estimate {
        let (lo, hi) = self.intervals(&[scores], |s| vec![metric.of(&s[0])])[0];
        Estimate { point: metric.of(scores), lo, hi }
    }

    /// P(X > Y) with its interval (X and Y resampled independently within each task).
    pub fn probability_of_improvement(&self, x: &[Vec<f64>], y: &[Vec<f64>]) -> Estimate {
        let (lo, hi) = self.intervals(&[x, y], |s| vec![probability_of_improvement(&s[0], &s[1])])[0];
        Estimate { point: probability_of_improvement(x, y), lo, hi }
    }

    /// The performance profile at each `tau`, with intervals.
    pub fn performance_profile(&self, scores: &[Vec<f64>], taus: &[f64]) -> Vec<Estimate> {
        let iv = self.intervals(&[scores], |s| performance_profile(&s[0], taus));
        performance_profile(scores, taus).into_iter().zip(iv).map(|(point, (lo, hi))| Estimate { point, lo, hi }).collect()
    }
}

/// numpy's default (`linear`) percentile at fraction `q` of `v` (sorted in place).
pub fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    let pos = q * (v.len() - 1) as f64;
    let (i, frac) = (pos.floor() as usize, pos - pos.floor());
    if i + 1 < v.len() { v[i] + (v[i + 1] - v[i]) * frac } else { v[i] }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// rliable's metrics.py: IQM = scipy trim_mean(·, 0.25) pooled; median of task means.
    #[test]
    fn point_estimates_follow_rliable_definitions() {
        let s = vec![vec![1.0, 2.0, 3.0, 4.0, 100.0, 5.0, 6.0, 7.0]];
        // Sorted 1..7, 100; cut 2 each side: 3, 4, 5, 6.
        assert_eq!(Aggregate::Iqm.of(&s), 4.5);
        let t = vec![vec![1.0, 3.0], vec![10.0, 10.0], vec![0.0, 2.0]];
        assert_eq!(Aggregate::Mean.of(&t), (2.0 + 10.0 + 1.0) / 3.0);
        assert_eq!(Aggregate::Median.of(&t), 2.0);
        assert_eq!(probability_of_improvement(&[vec![1.0, 2.0]], &[vec![2.0, 0.0]]), (0.5 + 1.0 + 1.0) / 4.0);
        assert_eq!(performance_profile(&t, &[2.0]), vec![3.0 / 6.0]);
    }

    #[test]
    fn intervals_cover_the_point_and_shrink_with_more_runs() {
        let b = Bootstrap::default();
        let few: Scores = vec![(0..5).map(|i| i as f64).collect()];
        let many: Scores = vec![(0..50).map(|i| (i % 5) as f64).collect()];
        let (e1, e2) = (b.aggregate(Aggregate::Mean, &few), b.aggregate(Aggregate::Mean, &many));
        assert!(e1.lo <= e1.point && e1.point <= e1.hi && e1.lo < e1.hi);
        assert!(e2.hi - e2.lo < 0.5 * (e1.hi - e1.lo));
        // Same seed, same interval.
        assert_eq!(b.aggregate(Aggregate::Mean, &few), e1);
    }
}
