//! Diagonal Gaussian and tanh-squashed Gaussian distributions for stochastic policies.
//!
//! Every function works on a batch of `n` rows of `d` coordinates: means, log-stds, noises
//! and samples are row-major `[n × d]` slices, log-probabilities and entropies are `[n]`
//! (summed over the row's coordinates). The row count `n` is the length of the `[n]` slice.
//! Nothing allocates: results go into caller slices, which are overwritten (not accumulated).
//! A state-independent log-std (CleanRL's PPO) is broadcast to `[n × d]` by the caller, which
//! then sums its gradient over the rows.
//!
//! The squashed Gaussian is SAC's policy (Haarnoja et al. 2018, appendix C):
//! `u = μ + σ·ε`, `a = tanh(u)`, `log π(a) = log N(u; μ, σ) − Σ_j log(1 − a_j² + 1e-6)`,
//! as Stable-Baselines3 and CleanRL compute it. Its gradients are those of the
//! reparameterised sample: ε is held fixed, and `u` moves with μ and log σ.

/// `log √(2π)`, the per-coordinate constant of a Gaussian log-density.
pub const LOG_SQRT_2PI: f32 = 0.918_938_5;

/// The constant inside the tanh log-determinant `log(1 − tanh² + SQUASH_EPS)` (SB3, CleanRL).
pub const SQUASH_EPS: f32 = 1e-6;

/// The coordinates per row, checking that every `[n × d]` slice has `n·d` entries.
fn row_width(n: usize, lens: &[usize]) -> usize {
    let total = lens[0];
    let d = total.checked_div(n).unwrap_or(0);
    assert!(lens.iter().all(|&l| l == n * d) && (n > 0 || total == 0), "distribution inputs disagree in shape");
    d
}

/// Log-density of `x` under `N(mean, exp(log_std)²)`, summed over each row, into `logp` `[n]`.
pub fn gaussian_log_prob(x: &[f32], mean: &[f32], log_std: &[f32], logp: &mut [f32]) {
    let d = row_width(logp.len(), &[x.len(), mean.len(), log_std.len()]);
    for (b, out) in logp.iter_mut().enumerate() {
        let mut s = 0.0f32;
        for k in b * d..(b + 1) * d {
            let z = (x[k] - mean[k]) * (-log_std[k]).exp();
            s += -0.5 * z * z - log_std[k] - LOG_SQRT_2PI;
        }
        *out = s;
    }
}

/// Gradients of `L` through [`gaussian_log_prob`] (with `x` held fixed), given `d_logp = ∂L/∂logp` `[n]`:
/// writes `∂L/∂mean` and `∂L/∂log_std` `[n × d]`.
///
/// `∂logp/∂μ = (x − μ)/σ²` and `∂logp/∂log σ = ((x − μ)/σ)² − 1`.
pub fn gaussian_log_prob_backward(x: &[f32], mean: &[f32], log_std: &[f32], d_logp: &[f32], d_mean: &mut [f32], d_log_std: &mut [f32]) {
    let d = row_width(d_logp.len(), &[x.len(), mean.len(), log_std.len(), d_mean.len(), d_log_std.len()]);
    for (b, &g) in d_logp.iter().enumerate() {
        for k in b * d..(b + 1) * d {
            let inv_std = (-log_std[k]).exp();
            let z = (x[k] - mean[k]) * inv_std;
            d_mean[k] = g * z * inv_std;
            d_log_std[k] = g * (z * z - 1.0);
        }
    }
}

/// Entropy of `N(mean, exp(log_std)²)` per row, `Σ_j (½ + log √(2π) + log σ_j)`, into `ent` `[n]`.
pub fn gaussian_entropy(log_std: &[f32], ent: &mut [f32]) {
    let d = row_width(ent.len(), &[log_std.len()]);
    for (b, out) in ent.iter_mut().enumerate() {
        *out = log_std[b * d..(b + 1) * d].iter().map(|&l| 0.5 + LOG_SQRT_2PI + l).sum();
    }
}

/// Gradient of `L` through [`gaussian_entropy`], given `d_ent = ∂L/∂ent` `[n]`: writes `∂L/∂log_std`
/// `[n × d]` (the entropy does not depend on the mean).
pub fn gaussian_entropy_backward(d_ent: &[f32], d_log_std: &mut [f32]) {
    let d = row_width(d_ent.len(), &[d_log_std.len()]);
    for (b, &g) in d_ent.iter().enumerate() {
        d_log_std[b * d..(b + 1) * d].fill(g);
    }
}

/// The reparameterised tanh-squashed sample `action = tanh(mean + exp(log_std)·eps)` `[n × d]`
/// and its log-probability `logp` `[n]`, log-determinant of the tanh included.
///
/// `log π = Σ_j [−½ε_j² − log σ_j − log √(2π) − log(1 − action_j² + 1e-6)]`
/// (the Gaussian density at `u = μ + σε` is `−½ε² − log σ − log √(2π)`).
pub fn squashed_sample(mean: &[f32], log_std: &[f32], eps: &[f32], action: &mut [f32], logp: &mut [f32]) {
    let d = row_width(logp.len(), &[mean.len(), log_std.len(), eps.len(), action.len()]);
    for (b, out) in logp.iter_mut().enumerate() {
        let mut s = 0.0f32;
        for k in b * d..(b + 1) * d {
            let a = (mean[k] + log_std[k].exp() * eps[k]).tanh();
            action[k] = a;
            s += -0.5 * eps[k] * eps[k] - log_std[k] - LOG_SQRT_2PI - (1.0 - a * a + SQUASH_EPS).ln();
        }
        *out = s;
    }
}

/// Gradients of `L(action, logp)` through [`squashed_sample`] with `eps` held fixed.
///
/// Given `action` as [`squashed_sample`] wrote it, `d_action = ∂L/∂action` `[n × d]` and
/// `d_logp = ∂L/∂logp` `[n]`, writes `∂L/∂mean` and `∂L/∂log_std` `[n × d]`:
/// with `∂L/∂u = d_action·(1 − a²) + d_logp·2a(1 − a²)/(1 − a² + 1e-6)`,
/// `∂L/∂μ = ∂L/∂u` and `∂L/∂log σ = ∂L/∂u · σε − d_logp`.
pub fn squashed_backward(
    log_std: &[f32],
    eps: &[f32],
    action: &[f32],
    d_action: &[f32],
    d_logp: &[f32],
    d_mean: &mut [f32],
    d_log_std: &mut [f32],
) {
    let d = row_width(d_logp.len(), &[log_std.len(), eps.len(), action.len(), d_action.len(), d_mean.len(), d_log_std.len()]);
    for (b, &g) in d_logp.iter().enumerate() {
        for k in b * d..(b + 1) * d {
            let a = action[k];
            let one_minus = 1.0 - a * a;
            let d_u = d_action[k] * one_minus + g * 2.0 * a * one_minus / (one_minus + SQUASH_EPS);
            d_mean[k] = d_u;
            d_log_std[k] = d_u * log_std[k].exp() * eps[k] - g;
        }
    }
}

/// CleanRL's bounded log-std: `log σ = lo + ½(hi − lo)(tanh(raw) + 1)`, written to `log_std`.
pub fn bounded_log_std(raw: &[f32], lo: f32, hi: f32, log_std: &mut [f32]) {
    assert_eq!(raw.len(), log_std.len(), "distribution inputs disagree in shape");
    for (l, &r) in log_std.iter_mut().zip(raw) {
        *l = lo + 0.5 * (hi - lo) * (r.tanh() + 1.0);
    }
}

/// Turns `∂L/∂log σ` into `∂L/∂raw` in place, for [`bounded_log_std`] with the same `lo`, `hi`,
/// given the `log_std` it wrote.
pub fn bounded_log_std_backward(log_std: &[f32], lo: f32, hi: f32, d: &mut [f32]) {
    assert_eq!(log_std.len(), d.len(), "distribution inputs disagree in shape");
    let half = 0.5 * (hi - lo);
    for (g, &l) in d.iter_mut().zip(log_std) {
        let t = if half > 0.0 { (l - lo) / half - 1.0 } else { 0.0 };
        *g *= half * (1.0 - t * t);
    }
}
