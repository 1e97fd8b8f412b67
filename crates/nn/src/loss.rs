//! Losses with their gradients, written for per-sample weights.

/// Weighted mean squared error `L = (1/B) Σ_b w_b (pred_b − target_b)²`.
///
/// Writes ∂L/∂pred into `d_pred` and returns `L`. With all weights 1 this is PyTorch's
/// `F.mse_loss(pred, target)`.
pub fn weighted_mse(pred: &[f32], target: &[f32], weight: &[f32], d_pred: &mut [f32]) -> f32 {
    let n = pred.len();
    assert!(target.len() == n && weight.len() == n && d_pred.len() == n, "loss inputs differ in length");
    let inv = 1.0 / n as f32;
    let mut loss = 0.0f64;
    for i in 0..n {
        let e = pred[i] - target[i];
        loss += (weight[i] * e * e) as f64;
        d_pred[i] = 2.0 * weight[i] * e * inv;
    }
    (loss / n as f64) as f32
}

/// Weighted mean of the negated values, `L = −(1/B) Σ_b w_b q_b`: the deterministic-policy-gradient
/// actor loss. Writes ∂L/∂q into `d_q` and returns `L`.
pub fn weighted_neg_mean(q: &[f32], weight: &[f32], d_q: &mut [f32]) -> f32 {
    let n = q.len();
    assert!(weight.len() == n && d_q.len() == n, "loss inputs differ in length");
    let inv = 1.0 / n as f32;
    let mut loss = 0.0f64;
    for i in 0..n {
        loss -= (weight[i] * q[i]) as f64;
        d_q[i] = -weight[i] * inv;
    }
    (loss / n as f64) as f32
}
