//! CREST's quadratic model of the coreset loss and its re-selection check
//! (docs/coreset-selection.md#adaptive-re-selection).
//!
//! At a selection, around the critic's parameters θ₀:
//! `L̂(θ) = L₀ + δᵀg + ½ δᵀ(c ⊙ δ)`, `δ = θ − θ₀`, where `L₀` and `g` are the weighted coreset
//! critic loss and its gradient, and `c` estimates the Hessian diagonal.
//!
//! Choices (documented deviations from CREST's code):
//! - `c` is Hutchinson's estimator `E_v[v ⊙ H v]` with Rademacher `v`, each `H v` by a central
//!   difference of gradients, `(∇L(θ₀ + εv) − ∇L(θ₀ − εv)) / 2ε`, averaged over `probes`
//!   directions (exact for a diagonal quadratic; `O(ε²)` bias otherwise). CREST instead uses
//!   double back-prop and AdaHessian's `√EMA(ĥ²) + 1e-4`, a positive curvature *magnitude* kept
//!   across selections; ours is by default the signed, unbiased diagonal of this selection only
//!   (`rms` gives the magnitude, without the EMA).
//! - `g` is the plain gradient (CREST's default returns a bias-corrected EMA of gradients).
//! - δ is read as `θ_now − θ₀` from the parameters, not accumulated from `−η g_t` (so Adam's
//!   steps and CREST's 2× gradient quirk do not matter).

use crate::CoresetCritic;
use crate::buffer::Batch;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Hutchinson's estimate of the Hessian diagonal at `theta` from central differences of
/// gradients along `probes` Rademacher directions, step `step`, written to `out` `[theta.len()]`.
///
/// `grad_at(point, grad)` writes ∇L(point) into `grad` (resized) and returns `None` on failure,
/// which this passes on. `probes = 0` gives `c = 0` (a first-order model). With `rms`, `out` is
/// instead AdaHessian's magnitude `√mean(ĥ²)` of the per-probe estimates `ĥ = v ⊙ Hv` (CREST's
/// curvature without its EMA and `+1e-4`): `≈ √(Σ_j H_kj²)`, which also counts off-diagonal curvature.
pub fn hutchinson_diagonal<F>(
    theta: &[f32],
    probes: usize,
    step: f32,
    rms: bool,
    rng: &mut ChaCha8Rng,
    mut grad_at: F,
    out: &mut Vec<f32>,
) -> Option<()>
where
    F: FnMut(&[f32], &mut Vec<f32>) -> Option<()>,
{
    let p = theta.len();
    out.clear();
    out.resize(p, 0.0);
    if probes == 0 {
        return Some(());
    }
    let (mut v, mut point, mut g_up, mut g_down) = (vec![0.0f32; p], vec![0.0f32; p], Vec::new(), Vec::new());
    let scale = 1.0 / (2.0 * step);
    for _ in 0..probes {
        v.iter_mut().for_each(|x| *x = if rng.random::<bool>() { 1.0 } else { -1.0 });
        point.iter_mut().zip(theta).zip(&v).for_each(|((q, &t), &d)| *q = t + step * d);
        grad_at(&point, &mut g_up)?;
        point.iter_mut().zip(theta).zip(&v).for_each(|((q, &t), &d)| *q = t - step * d);
        grad_at(&point, &mut g_down)?;
        if g_up.len() != p || g_down.len() != p {
            return None;
        }
        for (o, ((&vk, &up), &down)) in out.iter_mut().zip(v.iter().zip(&g_up).zip(&g_down)) {
            let h = vk * (up - down) * scale;
            *o += if rms { h * h } else { h };
        }
    }
    let inv = 1.0 / probes as f32;
    out.iter_mut().for_each(|o| *o = if rms { (*o * inv).sqrt() } else { *o * inv });
    Some(())
}

/// The quadratic model `L̂(θ) = L₀ + δᵀg + ½ δᵀ(c ⊙ δ)` around `theta0` (see the module docs).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct QuadraticModel {
    /// Parameters at the selection, θ₀.
    pub theta0: Vec<f32>,
    /// Loss at θ₀.
    pub l0: f64,
    /// Gradient at θ₀.
    pub g: Vec<f32>,
    /// Hessian-diagonal estimate at θ₀.
    pub c: Vec<f32>,
}

impl QuadraticModel {
    /// Builds the model of the agent's critic loss on `batch` towards the fixed targets `y`, at the
    /// critic's current parameters (which it leaves unchanged). `None` if the agent exposes no
    /// critic loss or the loss is not finite.
    /// `probes`, `step` and `rms` are those of [`hutchinson_diagonal`].
    pub fn build(
        agent: &mut dyn CoresetCritic,
        batch: &Batch,
        y: &[f32],
        probes: usize,
        step: f32,
        rms: bool,
        rng: &mut ChaCha8Rng,
    ) -> Option<Self> {
        let theta0 = agent.critic_params().to_vec();
        let mut g = Vec::new();
        let l0 = agent.critic_loss(batch, y, Some(&mut g))?;
        if !l0.is_finite() || g.len() != theta0.len() {
            return None;
        }
        let mut c = Vec::new();
        let grad_at = |point: &[f32], grad: &mut Vec<f32>| {
            let params = agent.critic_params();
            if params.len() != point.len() {
                return None;
            }
            params.copy_from_slice(point);
            agent.critic_loss(batch, y, Some(grad)).map(|_| ())
        };
        let ok = hutchinson_diagonal(&theta0, probes, step, rms, rng, grad_at, &mut c);
        agent.critic_params().copy_from_slice(&theta0);
        ok?;
        Some(Self { theta0, l0: l0 as f64, g, c })
    }

    /// The predicted loss at `theta` (`None` if the lengths of `theta`, θ₀, `g` and `c` differ).
    pub fn predict(&self, theta: &[f32]) -> Option<f64> {
        let p = self.theta0.len();
        if theta.len() != p || self.g.len() != p || self.c.len() != p {
            return None;
        }
        let (mut lin, mut quad) = (0.0f64, 0.0f64);
        for (((&t, &t0), &g), &c) in theta.iter().zip(&self.theta0).zip(&self.g).zip(&self.c) {
            let d = (t - t0) as f64;
            lin += d * g as f64;
            quad += d * d * c as f64;
        }
        Some(self.l0 + lin + 0.5 * quad)
    }
}

/// CREST's rule: the model is off when `|L_true − L̂| > threshold · L_true`.
pub fn model_is_off(l_true: f64, l_hat: f64, threshold: f64) -> bool {
    (l_true - l_hat).abs() > threshold * l_true
}
