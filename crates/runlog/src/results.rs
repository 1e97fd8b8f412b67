//! Reading runs back: learning curves from `progress.csv` (ours or the paper's schema), final
//! numbers from `summary.json`, and mean ± 95% confidence intervals over seeds.

use serde::{Deserialize, Serialize};
use std::path::Path;

/// A finished run's `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Algorithm (`train --algo`).
    pub algo: String,
    /// Env id.
    pub env: String,
    /// Run seed.
    pub seed: u64,
    /// Env steps taken.
    pub total_steps: u64,
    /// Episodes finished.
    pub episodes: u64,
    /// Mean return of the last 100 training episodes at the end (the paper's "final" reward).
    pub episode_reward: Option<f64>,
    /// Success rate of the last 100 training episodes at the end.
    pub success_rate: Option<f64>,
    /// Mean return of the last 10 training episodes.
    pub last10_reward: Option<f64>,
    /// Mean safe-RL cost of the last 100 training episodes at the end (absent in runs written
    /// before episode costs were logged).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub episode_cost: Option<f64>,
    /// Gradient updates.
    pub updates: u64,
    /// Wall time of the run [s] (this process's part, for a resumed run).
    pub wall_s: f64,
    /// Env steps per second of wall time.
    pub steps_per_s: f64,
    /// Time spent choosing batches beyond uniform draws [s]: CREST's selections, LaBER's scoring (those samplers only).
    #[serde(default)]
    pub selection_s: Option<f64>,
    /// Share of the wall time spent selecting coresets.
    #[serde(default)]
    pub selection_share: Option<f64>,
    /// Coreset refreshes.
    #[serde(default)]
    pub coreset_refreshes: Option<u64>,
    /// The CPU the run (its last process, for a resumed run) trained on: model name and the
    /// vector extensions that change its kernels, e.g. `Intel(R) Xeon(R) … (avx2, avx512f)`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpu: Option<String>,
}

impl RunSummary {
    /// Reads a `summary.json`.
    pub fn read(path: &Path) -> Result<RunSummary, String> {
        let text = crate::read_text(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
    }
}

/// A learning curve: `(total_steps, episode_reward, success_rate)` per progress row, and where
/// the log has them, the gradient updates and the wall time so far.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Curve {
    /// Env steps of each row.
    pub steps: Vec<f64>,
    /// Mean return over the last 100 episodes at each row.
    pub reward: Vec<f64>,
    /// Success rate over the last 100 episodes at each row.
    pub success: Vec<f64>,
    /// Gradient updates so far at each row (NaN where the log has no `updates` column).
    pub updates: Vec<f64>,
    /// Wall time since the run started at each row [s] (the `total_time` column; NaN where absent).
    pub time: Vec<f64>,
}

/// Reads a `progress.csv` in our schema or the paper's (see [`parse_curve`]).
pub fn read_curve(path: &Path) -> Result<Curve, String> {
    let text = crate::read_text(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    parse_curve(&text, &path.display().to_string())
}

/// Parses a `progress.csv` in our schema or the paper's (pandas index column first, PPO's own
/// columns); only `total_steps`, `episode_reward` and `success_rate` are used. `name` (the
/// file) goes into the messages.
pub fn parse_curve(text: &str, name: &str) -> Result<Curve, String> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().ok_or_else(|| format!("{name} is empty"))?.split(',').collect();
    let col = |col: &str| header.iter().position(|h| *h == col).ok_or_else(|| format!("{name} has no `{col}` column"));
    let (si, ri, ci) = (col("total_steps")?, col("episode_reward")?, col("success_rate")?);
    let (ui, ti) = (col("updates").ok(), col("total_time").ok());
    let mut c = Curve::default();
    for (k, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let f: Vec<&str> = line.split(',').collect();
        let num = |i: usize| -> Result<f64, String> {
            let cell = f.get(i).ok_or_else(|| format!("{name} row {} is short", k + 1))?;
            if cell.is_empty() { Ok(f64::NAN) } else { cell.parse().map_err(|_| format!("{name} row {}: `{cell}` is not a number", k + 1)) }
        };
        let steps = num(si)?;
        if !(steps.is_finite() && steps >= 0.0) {
            return Err(format!("{name} row {}: total_steps `{}` must be a finite number ≥ 0", k + 1, f[si]));
        }
        c.steps.push(steps);
        c.reward.push(num(ri)?);
        c.success.push(num(ci)?);
        c.updates.push(ui.map_or(Ok(f64::NAN), num)?);
        c.time.push(ti.map_or(Ok(f64::NAN), num)?);
    }
    Ok(c)
}

/// Linear interpolation of `(xs, ys)` at `x`; `None` outside the curve's range.
pub fn interpolate(xs: &[f64], ys: &[f64], x: f64) -> Option<f64> {
    let i = xs.iter().position(|&v| v >= x)?;
    if i == 0 {
        return (xs[0] == x).then_some(ys[0]);
    }
    let (x0, x1, y0, y1) = (xs[i - 1], xs[i], ys[i - 1], ys[i]);
    Some(if x1 == x0 { y1 } else { y0 + (y1 - y0) * (x - x0) / (x1 - x0) })
}

/// Two-sided 95% Student-t critical values for 1–30 degrees of freedom.
const T95: [f64; 30] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093,
    2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
];

/// Mean and the half-width of its 95% confidence interval (Student t; 0 for one value, NaN for none).
pub fn mean_ci95(values: &[f64]) -> (f64, f64) {
    let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    let n = v.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let mean = v.iter().sum::<f64>() / n as f64;
    if n == 1 {
        return (mean, 0.0);
    }
    let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
    let t = if n - 1 <= 30 { T95[n - 2] } else { 1.96 };
    (mean, t * sd / (n as f64).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn confidence_intervals_use_student_t() {
        // Three values 1, 2, 3: mean 2, sd 1, t(2) = 4.303, half-width 4.303/√3.
        let (m, h) = mean_ci95(&[1.0, 2.0, 3.0]);
        assert_eq!(m, 2.0);
        assert!((h - 4.303 / 3f64.sqrt()).abs() < 1e-12);
        assert_eq!(mean_ci95(&[5.0]), (5.0, 0.0));
        assert!(mean_ci95(&[]).0.is_nan());
    }

    #[test]
    fn interpolation_is_linear_inside_and_none_outside() {
        let (xs, ys) = ([0.0, 10.0, 20.0], [0.0, 1.0, 3.0]);
        assert_eq!(interpolate(&xs, &ys, 15.0), Some(2.0));
        assert_eq!(interpolate(&xs, &ys, 0.0), Some(0.0));
        assert_eq!(interpolate(&xs, &ys, 25.0), None);
    }

    #[test]
    fn paper_logs_parse() {
        // A copy of the paper's DDPG-S log (CAWorks-ChrisA/ActorCriticSummarization,
        // `MetaDrive-Tut-Hard-v0/ACS/progress BEST SO FAR.csv`), so a bare clone tests it too.
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/paper-tut-hard-ddpg-s.csv");
        let c = read_curve(&p).unwrap();
        assert_eq!(c.steps.len(), 99);
        assert!((c.reward.last().unwrap() - 282.02).abs() < 0.01, "the paper's final DDPG-S reward (docs/baseline-settings.md)");
        assert!((c.success.last().unwrap() - 0.51).abs() < 0.005, "the paper's final DDPG-S success rate");
    }
}
