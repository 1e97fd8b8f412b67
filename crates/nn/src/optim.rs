//! Adam with PyTorch semantics, gradient-norm clipping and Polyak averaging over flat slices.

/// Adam hyperparameters (PyTorch defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamConfig {
    /// Learning rate.
    pub lr: f32,
    /// Decay of the first-moment average.
    pub beta1: f32,
    /// Decay of the second-moment average.
    pub beta2: f32,
    /// Term added to the denominator for stability.
    pub eps: f32,
    /// L2 penalty added to the gradient (PyTorch `weight_decay`, not AdamW).
    pub weight_decay: f32,
}

impl AdamConfig {
    /// PyTorch's defaults with the given learning rate.
    pub fn with_lr(lr: f32) -> Self {
        Self { lr, beta1: 0.9, beta2: 0.999, eps: 1e-8, weight_decay: 0.0 }
    }
}

/// Adam's state for one parameter vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Adam {
    /// Hyperparameters.
    pub cfg: AdamConfig,
    /// First-moment estimates.
    pub m: Vec<f32>,
    /// Second-moment estimates.
    pub v: Vec<f32>,
    /// Steps taken.
    pub t: u64,
}

impl Adam {
    /// Fresh state for `n` parameters.
    pub fn new(cfg: AdamConfig, n: usize) -> Self {
        Self { cfg, m: vec![0.0; n], v: vec![0.0; n], t: 0 }
    }

    /// One update of `params` with `grads`, exactly as `torch.optim.Adam.step` (non-fused, amsgrad off).
    pub fn step(&mut self, params: &mut [f32], grads: &[f32]) {
        assert_eq!(params.len(), self.m.len(), "parameter count changed");
        assert_eq!(grads.len(), self.m.len(), "gradient count differs from parameter count");
        self.t += 1;
        let c = self.cfg;
        let bc1 = 1.0 - (c.beta1 as f64).powi(self.t as i32);
        let bc2 = 1.0 - (c.beta2 as f64).powi(self.t as i32);
        let k = Kernel {
            step_size: (c.lr as f64 / bc1) as f32,
            inv_sqrt_bc2: (1.0 / bc2.sqrt()) as f32,
            b1: c.beta1,
            b2: c.beta2,
            eps: c.eps,
            wd: c.weight_decay,
        };
        let (m, v) = (&mut self.m[..], &mut self.v[..]);
        if crate::matmul::threads() > 1 && params.len() >= crate::simd::PARALLEL_MIN {
            // Element-wise, so two halves on two threads give the same bits.
            let h = params.len() / 2;
            let ((p0, p1), (g0, g1)) = (params.split_at_mut(h), grads.split_at(h));
            let ((m0, m1), (v0, v1)) = (m.split_at_mut(h), v.split_at_mut(h));
            rayon::join(|| run_adam(&k, p0, g0, m0, v0), || run_adam(&k, p1, g1, m1, v1));
        } else {
            run_adam(&k, params, grads, m, v)
        }
    }
}

struct Kernel {
    step_size: f32,
    inv_sqrt_bc2: f32,
    b1: f32,
    b2: f32,
    eps: f32,
    wd: f32,
}

#[inline(always)]
fn adam_kernel(k: &Kernel, p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32]) {
    for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
        let g = g + k.wd * *p;
        *m = k.b1 * *m + (1.0 - k.b1) * g;
        *v = k.b2 * *v + (1.0 - k.b2) * g * g;
        let denom = v.sqrt() * k.inv_sqrt_bc2 + k.eps;
        *p -= k.step_size * *m / denom;
    }
}

crate::simd::multiversion! {
    fn run_adam(k: &Kernel, p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32]) {
        adam_kernel(k, p, g, m, v)
    }
}

/// Scales `grads` so that their L2 norm is at most `max_norm`, as `torch.nn.utils.clip_grad_norm_`.
///
/// Returns the norm before clipping.
pub fn clip_grad_norm(grads: &mut [f32], max_norm: f32) -> f32 {
    let norm = grads.iter().map(|&g| (g as f64) * (g as f64)).sum::<f64>().sqrt() as f32;
    let coef = max_norm / (norm + 1e-6);
    if coef < 1.0 {
        grads.iter_mut().for_each(|g| *g *= coef);
    }
    norm
}

/// Polyak averaging: `target ← (1 − tau)·target + tau·source`.
pub fn polyak(target: &mut [f32], source: &[f32], tau: f32) {
    assert_eq!(target.len(), source.len(), "networks differ in size");
    crate::simd::lerp(target, source, tau);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Adam's first step moves each coordinate by lr·sign(g) (bias correction cancels the moments).
    #[test]
    fn first_adam_step_moves_by_lr_times_sign() {
        let mut p = vec![1.0f32, -2.0, 0.5];
        let mut adam = Adam::new(AdamConfig::with_lr(0.1), 3);
        adam.step(&mut p, &[0.3, -0.1, 2.0]);
        for (got, want) in p.iter().zip([0.9f32, -1.9, 0.4]) {
            assert!((got - want).abs() < 1e-6, "{got} vs {want}");
        }
    }

    #[test]
    fn adam_matches_a_double_precision_reference() {
        let grads = [[0.3f32, -0.1, 2.0], [0.1, 0.2, -1.0], [-0.5, 0.0, 0.7]];
        let mut p = vec![1.0f32, -2.0, 0.5];
        let mut adam = Adam::new(AdamConfig { weight_decay: 0.01, ..AdamConfig::with_lr(0.1) }, 3);
        let (mut rp, mut m, mut v) = ([1.0f64, -2.0, 0.5], [0.0f64; 3], [0.0f64; 3]);
        for (t, g) in grads.iter().enumerate() {
            adam.step(&mut p, g);
            let t = t as i32 + 1;
            for i in 0..3 {
                let g = g[i] as f64 + 0.01 * rp[i];
                m[i] = 0.9 * m[i] + 0.1 * g;
                v[i] = 0.999 * v[i] + 0.001 * g * g;
                let mhat = m[i] / (1.0 - 0.9f64.powi(t));
                let denom = v[i].sqrt() / (1.0 - 0.999f64.powi(t)).sqrt() + 1e-8;
                rp[i] -= 0.1 * mhat / denom;
            }
        }
        for (a, b) in p.iter().zip(rp) {
            assert!((*a as f64 - b).abs() < 1e-5, "{a} vs {b}");
        }
    }

    #[test]
    fn clipping_scales_to_the_max_norm_and_leaves_small_gradients() {
        let mut g = vec![3.0f32, 4.0];
        assert_eq!(clip_grad_norm(&mut g, 1.0), 5.0);
        assert!((g[0] - 0.6).abs() < 1e-5 && (g[1] - 0.8).abs() < 1e-5);
        let mut small = vec![0.3f32, 0.4];
        clip_grad_norm(&mut small, 1.0);
        assert_eq!(small, vec![0.3, 0.4]);
    }

    #[test]
    fn polyak_moves_tau_of_the_way() {
        let mut t = vec![0.0f32, 10.0];
        polyak(&mut t, &[1.0, 0.0], 0.25);
        assert_eq!(t, vec![0.25, 7.5]);
    }
}
