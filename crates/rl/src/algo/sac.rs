//! SAC — Haarnoja et al. 2018, <https://arxiv.org/abs/1801.01290> and <https://arxiv.org/abs/1812.05905>
//! (automatic entropy tuning); reference: CleanRL `sac_continuous_action.py`, Stable-Baselines3 `SAC`.
//!
//! Twin soft Q-critics with Polyak targets, a tanh-squashed Gaussian policy
//! ([`SquashedGaussianActor`]) trained through the reparameterised sample, and a learned
//! temperature α = exp(log α) driven towards the target entropy −dim(A).
//! Order and defaults are SB3's: lr 3e-4 everywhere, 256-256, γ 0.99, τ 0.005, actor, α and
//! targets updated every step, α starts at 1.0 (SB3's `"auto"`; CleanRL's `log_alpha = 0` agrees).
//!
//! Differences from the references:
//! - none in exploration: the shared loop asks [`Agent::explore`], which samples π as SB3 and
//!   CleanRL do; [`Policy::act`] is the deterministic `tanh(μ)` used for evaluation;
//! - log-std bounded as CleanRL, `−5 + 3.5(tanh(raw) + 1)` in [−5, 2] (SB3 clips to [−20, 2]);
//! - α loss SB3's `−log α·(log π + H̄)` (CleanRL's `−α·(log π + H̄)` scales the same gradient by α);
//! - log π is that of the action in [−1, 1] (SB3); CleanRL's `log(scale·(1 − a²) + 1e-6)` lowers
//!   it by about Σ log scale (log 2 on Pendulum), which amounts to a different entropy target;
//! - critic loss `Q1 + Q2` MSEs (CleanRL; SB3 halves it: the same Adam steps up to its ε);
//! - every loss, the α loss included, is weighted per sample by `Batch::weight`.
//!
//! Logged: `critic_loss` (Q1 + Q2 losses), `actor_loss`, `target_q` (soft target, entropy
//! term included), `current_q1`, `current_q2`, `reward` (batch means); α and the batch mean of
//! log π through [`Sac::alpha`] and [`Sac::mean_log_prob`].

use crate::buffer::Batch;
use crate::config::{ConfigError, check_common};
use crate::nets::{Critic, EmbeddingRows, OnlineAndTarget, critic_step, td_errors_into, td_loss, write_embedding_rows};
use crate::nets_gaussian::SquashedGaussianActor;
use crate::{Agent, CoresetCritic, Policy, UpdateStats, mean};
use crest_env::BoxSpace;
use crest_nn::checkpoint::take;
use crest_nn::{Adam, AdamConfig, CheckpointError, Tensor, TensorMap};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

crate::config_struct! {
    /// SAC hyperparameters (Stable-Baselines3 defaults).
    pub struct SacConfig {
        /// Discount factor γ.
        pub gamma: f32 = 0.99,
        /// Polyak coefficient τ of the target critics (1.0 = hard copy).
        pub tau: f32 = 0.005,
        /// Adam learning rate of the policy.
        pub actor_lr: f32 = 3e-4,
        /// Adam learning rate of both critics.
        pub critic_lr: f32 = 3e-4,
        /// Adam learning rate of log α.
        pub alpha_lr: f32 = 3e-4,
        /// Hidden layer widths of policy and critics.
        pub hidden: Vec<usize> = vec![256, 256],
        /// Learn α towards the target entropy (false = keep α fixed at `alpha`).
        pub autotune: bool = true,
        /// Initial (or, without autotune, fixed) entropy coefficient α.
        pub alpha: f32 = 1.0,
        /// Target entropy per action coordinate; the target is this times dim(A).
        pub target_entropy_per_dim: f32 = -1.0,
        /// Lower bound of the policy's log-std.
        pub log_std_min: f32 = -5.0,
        /// Upper bound of the policy's log-std.
        pub log_std_max: f32 = 2.0,
        /// Every this many critic updates, this many policy and α updates (CleanRL uses 2; 1 = SB3).
        pub policy_frequency: usize = 1,
        /// Polyak-update the target critics once every this many critic updates.
        pub target_update_interval: usize = 1,
        /// Clip each gradient's L2 norm to this before the Adam step (0 = no clipping).
        pub max_grad_norm: f32 = 0.0,
    }
}

impl SacConfig {
    /// Checks that the settings can train, naming the first bad key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let lrs = [self.actor_lr, self.critic_lr, self.alpha_lr];
        check_common("sac", self.gamma, self.tau, &lrs, &self.hidden, self.max_grad_norm)?;
        if self.policy_frequency == 0 || self.target_update_interval == 0 {
            return Err(ConfigError::new("sac.policy_frequency and sac.target_update_interval must be positive"));
        }
        if !(self.alpha.is_finite() && self.alpha > 0.0 && self.alpha <= 1e3) {
            return Err(ConfigError::new(format!("sac.alpha must lie in (0, 1000], got {}", self.alpha)));
        }
        let finite =
            [("log_std_min", self.log_std_min), ("log_std_max", self.log_std_max), ("target_entropy_per_dim", self.target_entropy_per_dim)];
        if let Some((k, v)) = finite.iter().find(|(_, v)| !v.is_finite()) {
            return Err(ConfigError::new(format!("sac.{k} must be finite, got {v}")));
        }
        if self.log_std_min >= self.log_std_max {
            return Err(ConfigError::new(format!(
                "sac.log_std_min ({}) must lie below sac.log_std_max ({})",
                self.log_std_min, self.log_std_max
            )));
        }
        Ok(())
    }
}

/// Scratch vectors of one update, grown to the batch size once.
#[derive(Debug, Clone, Default)]
struct Scratch {
    eps: Vec<f32>,
    next_act: Vec<f32>,
    next_logp: Vec<f32>,
    pi: Vec<f32>,
    logp: Vec<f32>,
    y: Vec<f32>,
    /// The last update's TD errors of the first critic and of the second.
    td: Vec<f32>,
    td2: Vec<f32>,
    q_pi: Vec<f32>,
    d_q: Vec<f32>,
    d_q2: Vec<f32>,
    d_act: Vec<f32>,
    d_act2: Vec<f32>,
    d_logp: Vec<f32>,
    zeros: Vec<f32>,
    d_mu: Vec<f32>,
    q: Vec<f32>,
    h_sa: Vec<f32>,
}

/// SAC's networks, optimisers and temperature.
pub struct Sac {
    cfg: SacConfig,
    actor: SquashedGaussianActor,
    actor_opt: Adam,
    actor_grads: Vec<f32>,
    q1: OnlineAndTarget<Critic>,
    q2: OnlineAndTarget<Critic>,
    log_alpha: f32,
    alpha_opt: Adam,
    target_entropy: f32,
    updates: u64,
    mean_logp: f32,
    s: Scratch,
}

impl Sac {
    /// Fresh networks for the given spaces, initialised from `rng`.
    pub fn new(cfg: SacConfig, obs_dim: usize, action_space: &BoxSpace, rng: &mut ChaCha8Rng) -> Self {
        let a = action_space.dim();
        let actor = SquashedGaussianActor::new(obs_dim, &cfg.hidden, action_space, cfg.log_std_min, cfg.log_std_max, rng);
        let n = actor.net.num_params();
        Self {
            actor_opt: Adam::new(AdamConfig::with_lr(cfg.actor_lr), n),
            actor_grads: vec![0.0; n],
            actor,
            q1: OnlineAndTarget::new(Critic::new(obs_dim, a, &cfg.hidden, rng), cfg.critic_lr),
            q2: OnlineAndTarget::new(Critic::new(obs_dim, a, &cfg.hidden, rng), cfg.critic_lr),
            log_alpha: cfg.alpha.max(1e-8).ln(),
            alpha_opt: Adam::new(AdamConfig::with_lr(cfg.alpha_lr), 1),
            target_entropy: cfg.target_entropy_per_dim * a as f32,
            cfg,
            updates: 0,
            mean_logp: 0.0,
            s: Scratch::default(),
        }
    }

    /// The entropy coefficient α now.
    pub fn alpha(&self) -> f32 {
        self.log_alpha.exp()
    }
    /// Batch mean of log π at the last policy update.
    pub fn mean_log_prob(&self) -> f32 {
        self.mean_logp
    }
    /// The policy.
    pub fn actor(&self) -> &SquashedGaussianActor {
        &self.actor
    }
    /// The policy, mutably (tests perturb its parameters).
    pub fn actor_mut(&mut self) -> &mut SquashedGaussianActor {
        &mut self.actor
    }
    /// ∂(actor loss)/∂(policy parameters) left by the last [`Sac::actor_loss`].
    pub fn actor_grads(&self) -> &[f32] {
        &self.actor_grads
    }

    /// Stochastic actions `a ~ π(·|s)` for `n` observations, written to `out` `[n × act_dim]`:
    /// how SB3 and CleanRL explore.
    pub fn explore(&mut self, obs: &[f32], n: usize, rng: &mut ChaCha8Rng, out: &mut [f32]) {
        out.copy_from_slice(self.actor.sample(obs, n, rng).0);
    }

    /// The actor loss `(1/B) Σ_b w_b (α log π(a_b|s_b) − min_i Q_i(s_b, a_b))` at the fixed noise
    /// `eps` `[B × act_dim]` (`a_b` = the squashed sample), for `B = weight.len()` observations;
    /// leaves its gradient in [`Sac::actor_grads`] and the log-probabilities for the α step.
    pub fn actor_loss(&mut self, obs: &[f32], weight: &[f32], eps: &[f32]) -> f32 {
        let (n, alpha) = (weight.len(), self.alpha());
        let s = &mut self.s;
        let (pi, logp) = self.actor.sample_with_noise(obs, n, eps);
        s.pi.clear();
        s.pi.extend_from_slice(pi);
        s.logp.clear();
        s.logp.extend_from_slice(logp);
        s.q_pi.clear();
        s.q_pi.extend_from_slice(self.q1.online.forward(obs, &s.pi, n));
        let q2 = self.q2.online.forward(obs, &s.pi, n);
        // ALGO LOGIC: ∂/∂log π = α w/B; ∂/∂Q goes to whichever critic is smaller, per sample.
        let inv = 1.0 / n.max(1) as f32;
        let mut l = 0.0f64;
        s.d_q.resize(n, 0.0);
        s.d_q2.resize(n, 0.0);
        s.d_logp.resize(n, 0.0);
        for b in 0..n {
            let first = s.q_pi[b] <= q2[b];
            l += (weight[b] * (alpha * s.logp[b] - s.q_pi[b].min(q2[b]))) as f64;
            s.d_logp[b] = alpha * weight[b] * inv;
            s.d_q[b] = if first { -weight[b] * inv } else { 0.0 };
            s.d_q2[b] = if first { 0.0 } else { -weight[b] * inv };
        }
        s.d_act.resize(s.pi.len(), 0.0);
        s.d_act2.resize(s.pi.len(), 0.0);
        self.q1.online.backward_to_action(&s.d_q, &mut s.d_act);
        self.q2.online.backward_to_action(&s.d_q2, &mut s.d_act2);
        s.d_act.iter_mut().zip(&s.d_act2).for_each(|(a, b)| *a += b);
        self.actor.backward(&s.d_act, &s.d_logp, &mut self.actor_grads);
        (l * inv as f64) as f32
    }
}

impl Sac {
    /// The soft targets `y = r + γ(1 − done)(min_i Q_i'(s', a') − α log π(a'|s'))` of `b`, written to
    /// `y`, with `a' ~ π(·|s')` drawn from `rng`, or at zero noise (`a' = tanh μ(s')`) without one.
    fn soft_targets(&mut self, b: &Batch, rng: Option<&mut ChaCha8Rng>, y: &mut Vec<f32>) {
        let (n, alpha, gamma) = (b.size, self.alpha(), self.cfg.gamma);
        let s = &mut self.s;
        let (na, nl) = match rng {
            Some(rng) => self.actor.sample(&b.next_obs, n, rng),
            None => {
                s.zeros.clear();
                s.zeros.resize(n * self.actor.act_dim(), 0.0);
                self.actor.sample_with_noise(&b.next_obs, n, &s.zeros)
            }
        };
        s.next_act.clear();
        s.next_act.extend_from_slice(na);
        s.next_logp.clear();
        s.next_logp.extend_from_slice(nl);
        let q1n = self.q1.target.forward(&b.next_obs, &s.next_act, n);
        let q2n = self.q2.target.forward(&b.next_obs, &s.next_act, n);
        y.clear();
        y.extend((0..n).map(|i| b.rew[i] + gamma * (1.0 - b.done[i]) * (q1n[i].min(q2n[i]) - alpha * s.next_logp[i])));
    }
}

impl Policy for Sac {
    fn act(&mut self, obs: &[f32], n: usize, out: &mut [f32]) {
        out.copy_from_slice(self.actor.deterministic(obs, n));
    }
}

impl Agent for Sac {
    fn explore(&mut self, obs: &[f32], n: usize, rng: &mut ChaCha8Rng, out: &mut [f32]) -> bool {
        Sac::explore(self, obs, n, rng, out);
        true
    }

    fn update(&mut self, b: &Batch, rng: &mut ChaCha8Rng) -> UpdateStats {
        let n = b.size;
        let SacConfig { tau, max_grad_norm, autotune, policy_frequency, target_update_interval, .. } = self.cfg;
        // ALGO LOGIC: soft target y = r + γ(1 − done)(min_i Q_i'(s', a') − α log π(a'|s')), a' ~ π(·|s').
        let mut y = std::mem::take(&mut self.s.y);
        self.soft_targets(b, Some(rng), &mut y);
        self.s.y = y;

        // ALGO LOGIC: both critics regress on the same target.
        let s = &mut self.s;
        s.d_q.resize(n, 0.0);
        let (l1, mq1) = critic_step(&mut self.q1, b, &s.y, &mut s.d_q, &mut s.td, max_grad_norm);
        let (l2, mq2) = critic_step(&mut self.q2, b, &s.y, &mut s.d_q, &mut s.td2, max_grad_norm);
        self.updates += 1;
        let mut stats = UpdateStats {
            critic_loss: l1 + l2,
            actor_loss: None,
            target_q: mean(&s.y),
            current_q1: mq1,
            current_q2: Some(mq2),
            reward: mean(&b.rew),
        };

        // ALGO LOGIC: policy step through the updated critics, then the α step on the same log π
        // (SB3's order: the whole update uses α from before its step).
        let freq = policy_frequency.max(1);
        if self.updates.is_multiple_of(freq as u64) {
            for _ in 0..freq {
                let mut eps = std::mem::take(&mut self.s.eps);
                eps.clear();
                eps.extend((0..b.act.len()).map(|_| Distribution::<f32>::sample(&StandardNormal, rng)));
                stats.actor_loss = Some(self.actor_loss(&b.obs, &b.weight, &eps));
                self.s.eps = eps;
                if max_grad_norm > 0.0 {
                    crest_nn::clip_grad_norm(&mut self.actor_grads, max_grad_norm);
                }
                self.actor_opt.step(&mut self.actor.net.params, &self.actor_grads);
                self.mean_logp = mean(&self.s.logp);
                if autotune {
                    // ∂/∂log α of −(1/B) Σ_b w_b log α (log π_b + H̄).
                    let inv = 1.0 / n.max(1) as f32;
                    let g: f32 = self.s.logp.iter().zip(&b.weight).map(|(lp, w)| -w * (lp + self.target_entropy) * inv).sum();
                    let mut la = [self.log_alpha];
                    self.alpha_opt.step(&mut la, &[g]);
                    self.log_alpha = la[0];
                }
            }
        }

        // ALGO LOGIC: Polyak on the target critics (SAC has no target policy).
        if self.updates.is_multiple_of(target_update_interval.max(1) as u64) {
            self.q1.soft_update(tau);
            self.q2.soft_update(tau);
        }
        stats
    }

    fn actor_spec(&self) -> Option<crate::actor_spec::ActorSpec> {
        Some(self.actor.spec("actor"))
    }

    fn export(&self, map: &mut TensorMap) {
        crate::resume::put_u64s(map, "sac.updates", &[self.updates]);
        self.actor.net.export("actor", map);
        self.actor_opt.export(&self.actor.net, "actor_adam", map);
        self.q1.export("qf1", map);
        self.q2.export("qf2", map);
        let scalar = |v: f32| Tensor::f32(vec![1], vec![v]);
        map.insert("log_alpha".into(), scalar(self.log_alpha));
        map.insert("log_alpha_adam.exp_avg".into(), scalar(self.alpha_opt.m[0]));
        map.insert("log_alpha_adam.exp_avg_sq".into(), scalar(self.alpha_opt.v[0]));
        map.insert("log_alpha_adam.step".into(), Tensor::vector(crest_nn::checkpoint::Data::I64(vec![self.alpha_opt.t as i64])));
    }

    fn coreset(&mut self) -> Option<&mut dyn CoresetCritic> {
        Some(self)
    }

    /// The first critic's TD errors.
    fn last_td_errors(&self) -> Option<&[f32]> {
        Some(&self.s.td)
    }

    fn import(&mut self, map: &TensorMap) -> Result<(), CheckpointError> {
        if map.contains_key("sac.updates") {
            self.updates = crate::resume::get_u64s(map, "sac.updates", 1)?[0];
        }
        self.actor.net.import("actor", map)?;
        self.actor_opt.import(&self.actor.net, "actor_adam", map)?;
        self.q1.import("qf1", map)?;
        self.q2.import("qf2", map)?;
        self.log_alpha = take(map, "log_alpha", &[1])?[0];
        self.alpha_opt.m[0] = take(map, "log_alpha_adam.exp_avg", &[1])?[0];
        self.alpha_opt.v[0] = take(map, "log_alpha_adam.exp_avg_sq", &[1])?[0];
        self.alpha_opt.t = crest_nn::checkpoint::take_i64(map, "log_alpha_adam.step")? as u64;
        Ok(())
    }
}

impl CoresetCritic for Sac {
    /// Per-sample last-layer gradients of SAC's two losses at zero policy noise (`ε = 0`, the
    /// sample `ã = tanh μ(s)` in env units; the trait gives no RNG, and ε = 0 makes the embedding
    /// a function of the transition), `[n × (H_c + A·H_a)]`:
    /// - critic block: `∂(Q1(s,a) − y)²/∂w_c1 = 2 (Q1(s,a) − y) h_c1(s,a)`, with the soft target
    ///   `y` of the update at ε = 0 for `a'`; `paper_variant` adds what the actor backward would
    ///   accumulate on Q1's head, `−h_c1(s, ã)` where `Q1(s, ã) ≤ Q2(s, ã)` (else 0), the
    ///   analogue of DDPG-S's side effect (docs/coreset-selection.md#embeddings);
    /// - policy block: `∂(α log π(ã|s) − min_i Q_i(s, ã))/∂W_μ`, the mean head's rows of the last
    ///   layer weight (row-major, biases and the log-std head left out):
    ///   `[∂L/∂μ_j] h_a(s)ᵀ` with `∂L/∂μ_j = −∂min Q/∂a_j · m_j (1 − ã_j²) + α · 2ã_j(1 − ã_j²)/(1 − ã_j² + 1e-6)`
    ///   in terms of the squashed `ã_j ∈ [−1, 1]` and the half-range `m_j`.
    fn embed(&mut self, b: &Batch, paper_variant: bool, out: &mut Vec<f32>) -> usize {
        let (n, a, alpha) = (b.size, self.actor.act_dim(), self.alpha());
        let mut y = std::mem::take(&mut self.s.y);
        self.soft_targets(b, None, &mut y);
        let s = &mut self.s;
        s.q.clear();
        s.q.extend_from_slice(self.q1.online.forward(&b.obs, &b.act, n));
        s.h_sa.clear();
        s.h_sa.extend_from_slice(self.q1.online.last_hidden());

        // ALGO LOGIC: the actor loss per sample at ε = 0, back to the actions and log π.
        s.zeros.clear();
        s.zeros.resize(n * a, 0.0);
        let (pi, _) = self.actor.sample_with_noise(&b.obs, n, &s.zeros);
        s.pi.clear();
        s.pi.extend_from_slice(pi);
        s.q_pi.clear();
        s.q_pi.extend_from_slice(self.q1.online.forward(&b.obs, &s.pi, n));
        let q2 = self.q2.online.forward(&b.obs, &s.pi, n);
        s.d_q.clear();
        s.d_q.extend((0..n).map(|i| if s.q_pi[i] <= q2[i] { -1.0 } else { 0.0 }));
        s.d_q2.clear();
        s.d_q2.extend(s.d_q.iter().map(|&d| -1.0 - d));
        s.d_act.resize(n * a, 0.0);
        s.d_act2.resize(n * a, 0.0);
        self.q1.online.backward_to_action(&s.d_q, &mut s.d_act);
        self.q2.online.backward_to_action(&s.d_q2, &mut s.d_act2);
        s.d_act.iter_mut().zip(&s.d_act2).for_each(|(x, y)| *x += y);
        s.d_logp.clear();
        s.d_logp.resize(n, alpha);
        let d_out = self.actor.output_grad(&s.d_act, &s.d_logp);
        s.d_mu.clear();
        s.d_mu.extend(d_out.chunks_exact(2 * a).flat_map(|row| &row[..a]));
        let (h_a, h_spi) = (self.actor.last_hidden(), self.q1.online.last_hidden());
        let d_q = |i: usize| s.d_q[i];
        let paper = paper_variant.then_some((h_spi, &d_q as &dyn Fn(usize) -> f32));
        let rows = EmbeddingRows { q: &s.q, y: &y, h_sa: &s.h_sa, paper, h_a, act_dim: a };
        let width = write_embedding_rows(rows, |i, j| s.d_mu[i * a + j], out);
        self.s.y = y;
        width
    }

    fn critic_params(&mut self) -> &mut [f32] {
        &mut self.q1.online.net.params
    }

    /// The soft target at zero policy noise, `a' = tanh μ(s')` (see [`CoresetCritic::embed`] for `Sac`).
    fn td_targets(&mut self, b: &Batch, y: &mut Vec<f32>) {
        self.soft_targets(b, None, y);
    }

    /// The first critic's TD loss.
    fn critic_loss(&mut self, b: &Batch, y: &[f32], grad: Option<&mut Vec<f32>>) -> Option<f32> {
        td_loss(&mut self.q1.online, b, y, &mut self.s.d_q, grad)
    }

    /// The first critic's TD errors towards the noise-free soft target.
    fn td_errors(&mut self, b: &Batch, out: &mut Vec<f32>) {
        let mut y = std::mem::take(&mut self.s.y);
        self.soft_targets(b, None, &mut y);
        td_errors_into(self.q1.online.forward(&b.obs, &b.act, b.size), &y, out);
        self.s.y = y;
    }
}
