//! TD3 — Fujimoto et al. 2018, <https://arxiv.org/abs/1802.09477> (reference: sfujim/TD3,
//! CleanRL `td3_continuous_action.py`).
//!
//! Differences from the reference: exploration and target-smoothing noise are scaled by the
//! action half-range (as CleanRL), so asymmetric boxes work; every loss is weighted per sample
//! by `Batch::weight`. Logged: `critic_loss` (Q1 + Q2 losses), `actor_loss`, `target_q`,
//! `current_q1`, `current_q2`, `reward` (batch means).

use crate::buffer::Batch;
use crate::config::{ConfigError, check_common};
use crate::nets::{Actor, Critic, EmbedScratch, OnlineAndTarget, critic_step, last_layer_embedding, td_errors_into, td_loss};
use crate::{Agent, CoresetCritic, Policy, UpdateStats, mean};
use crest_env::BoxSpace;
use crest_nn::{CheckpointError, TensorMap, loss};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

crate::config_struct! {
    /// TD3 hyperparameters.
    pub struct Td3Config {
        /// Discount factor γ.
        pub gamma: f32 = 0.99,
        /// Polyak coefficient τ of the target networks (1.0 = hard copy).
        pub tau: f32 = 0.005,
        /// Adam learning rate of the actor.
        pub actor_lr: f32 = 1e-3,
        /// Adam learning rate of both critics.
        pub critic_lr: f32 = 1e-3,
        /// Hidden layer widths of actor and critics.
        pub hidden: Vec<usize> = vec![400, 300],
        /// Std of the target-policy smoothing noise, in units of the action half-range.
        pub policy_noise: f32 = 0.2,
        /// Clip of the smoothing noise, in units of the action half-range.
        pub noise_clip: f32 = 0.5,
        /// Update the actor and the targets once every this many critic updates.
        pub policy_delay: usize = 2,
        /// Clip each gradient's L2 norm to this before the Adam step (0 = no clipping).
        pub max_grad_norm: f32 = 0.0,
    }
}

impl Td3Config {
    /// Checks that the settings can train, naming the first bad key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_common("td3", self.gamma, self.tau, &[self.actor_lr, self.critic_lr], &self.hidden, self.max_grad_norm)?;
        if self.policy_delay == 0 {
            return Err(ConfigError::new("td3.policy_delay must be positive"));
        }
        if !(self.policy_noise.is_finite() && self.noise_clip.is_finite() && self.policy_noise >= 0.0 && self.noise_clip >= 0.0) {
            return Err(ConfigError::new(format!(
                "td3.policy_noise and td3.noise_clip must be finite and non-negative, got {} and {}",
                self.policy_noise, self.noise_clip
            )));
        }
        Ok(())
    }
}

/// TD3's networks and optimisers.
pub struct Td3 {
    cfg: Td3Config,
    actor: OnlineAndTarget<Actor>,
    q1: OnlineAndTarget<Critic>,
    q2: OnlineAndTarget<Critic>,
    space: BoxSpace,
    updates: u64,
    next_act: Vec<f32>,
    y: Vec<f32>,
    /// The last update's TD errors of the first critic and of the second.
    td: Vec<f32>,
    td2: Vec<f32>,
    d_q: Vec<f32>,
    d_q2: Vec<f32>,
    d_act: Vec<f32>,
    /// μ(s) for the delayed actor step.
    pi: Vec<f32>,
    embed: EmbedScratch,
}

impl Td3 {
    /// `y = r + γ (1 − done) min(Q1'(s', a'), Q2'(s', a'))` for the next actions `a'` in
    /// `self.next_act` (the update's smoothed ones, or `td_targets`' noise-free ones). The twin
    /// critics are independent, so the two passes run on two threads when the pool has them
    /// (`rayon::join` runs both closures in turn on one thread).
    fn clipped_double_q_target(&mut self, b: &Batch, y: &mut Vec<f32>) {
        let n = b.size;
        let (q1t, q2t, next_act) = (&mut self.q1.target, &mut self.q2.target, &self.next_act);
        rayon::join(|| q1t.forward(&b.next_obs, next_act, n).len(), || q2t.forward(&b.next_obs, next_act, n).len());
        let (q1n, q2n) = (self.q1.target.output(), self.q2.target.output());
        y.clear();
        y.extend((0..n).map(|i| b.rew[i] + self.cfg.gamma * (1.0 - b.done[i]) * q1n[i].min(q2n[i])));
    }

    /// Fresh networks for the given spaces, initialised from `rng`.
    pub fn new(cfg: Td3Config, obs_dim: usize, action_space: &BoxSpace, rng: &mut ChaCha8Rng) -> Self {
        let a = action_space.dim();
        Self {
            actor: OnlineAndTarget::new(Actor::new(obs_dim, &cfg.hidden, action_space, rng), cfg.actor_lr),
            q1: OnlineAndTarget::new(Critic::new(obs_dim, a, &cfg.hidden, rng), cfg.critic_lr),
            q2: OnlineAndTarget::new(Critic::new(obs_dim, a, &cfg.hidden, rng), cfg.critic_lr),
            space: action_space.clone(),
            cfg,
            updates: 0,
            next_act: Vec::new(),
            y: Vec::new(),
            td: Vec::new(),
            td2: Vec::new(),
            d_q: Vec::new(),
            d_q2: Vec::new(),
            d_act: Vec::new(),
            pi: Vec::new(),
            embed: EmbedScratch::default(),
        }
    }
}

impl Policy for Td3 {
    fn act(&mut self, obs: &[f32], n: usize, out: &mut [f32]) {
        out.copy_from_slice(self.actor.online.forward(obs, n));
    }
}

impl Agent for Td3 {
    fn update(&mut self, b: &Batch, rng: &mut ChaCha8Rng) -> UpdateStats {
        let (n, cfg) = (b.size, &self.cfg);
        let a = self.space.dim();
        // ALGO LOGIC: target policy smoothing, a' = clip(μ'(s') + clip(ε, −c, c), low, high).
        let scale = self.space.scale();
        let noise = Normal::new(0.0f32, 1.0).expect("unit normal");
        self.next_act.clear();
        self.next_act.extend_from_slice(self.actor.target.forward(&b.next_obs, n));
        for (k, v) in self.next_act.iter_mut().enumerate() {
            let j = k % a;
            let eps = (noise.sample(rng) * cfg.policy_noise * scale[j]).clamp(-cfg.noise_clip * scale[j], cfg.noise_clip * scale[j]);
            *v = (*v + eps).clamp(self.space.low[j], self.space.high[j]);
        }
        // ALGO LOGIC: clipped double-Q target y = r + γ (1 − done) min(Q1'(s', a'), Q2'(s', a')).
        let mut y = std::mem::take(&mut self.y);
        self.clipped_double_q_target(b, &mut y);
        self.y = y;
        let cfg = &self.cfg;

        // ALGO LOGIC: both critics regress on the same target.
        self.d_q.resize(n, 0.0);
        self.d_q2.resize(n, 0.0);
        let actor_step = (self.updates + 1).is_multiple_of(cfg.policy_delay.max(1) as u64);
        let (q1, q2, y, d1, d2, clip) = (&mut self.q1, &mut self.q2, &self.y, &mut self.d_q, &mut self.d_q2, cfg.max_grad_norm);
        let (td1, td2) = (&mut self.td, &mut self.td2);
        // μ(s) of the delayed actor step does not depend on the critics, so it is computed beside them.
        let (actor, pi) = (&mut self.actor.online, &mut self.pi);
        let ((l1, mq1), (l2, mq2)) = rayon::join(
            || rayon::join(|| critic_step(q1, b, y, d1, td1, clip), || critic_step(q2, b, y, d2, td2, clip)),
            || {
                if actor_step {
                    pi.clear();
                    pi.extend_from_slice(actor.forward(&b.obs, n));
                }
            },
        )
        .0;
        self.updates += 1;
        let mut stats = UpdateStats {
            critic_loss: l1 + l2,
            actor_loss: None,
            target_q: mean(&self.y),
            current_q1: mq1,
            current_q2: Some(mq2),
            reward: mean(&b.rew),
        };
        if !actor_step {
            return stats;
        }

        // ALGO LOGIC: delayed actor step on −Q1(s, μ(s)) (μ(s) computed above), then Polyak on
        // all three targets.
        let act_len = self.pi.len();
        let q_pi = self.q1.online.forward(&b.obs, &self.pi, n);
        stats.actor_loss = Some(loss::weighted_neg_mean(q_pi, &b.weight, &mut self.d_q));
        self.d_act.resize(act_len, 0.0);
        self.q1.online.backward_to_action(&self.d_q, &mut self.d_act);
        self.actor.online.backward(&self.d_act, &mut self.actor.grads);
        self.actor.step(cfg.max_grad_norm);
        self.actor.soft_update(cfg.tau);
        self.q1.soft_update(cfg.tau);
        self.q2.soft_update(cfg.tau);
        stats
    }

    fn actor_spec(&self) -> Option<crate::actor_spec::ActorSpec> {
        Some(self.actor.online.spec("actor"))
    }

    fn export(&self, map: &mut TensorMap) {
        crate::resume::put_u64s(map, "td3.updates", &[self.updates]);
        self.actor.export("actor", map);
        self.q1.export("qf1", map);
        self.q2.export("qf2", map);
    }

    fn coreset(&mut self) -> Option<&mut dyn CoresetCritic> {
        Some(self)
    }

    /// The first critic's TD errors.
    fn last_td_errors(&self) -> Option<&[f32]> {
        Some(&self.td)
    }

    fn import(&mut self, map: &TensorMap) -> Result<(), CheckpointError> {
        if map.contains_key("td3.updates") {
            self.updates = crate::resume::get_u64s(map, "td3.updates", 1)?[0];
        }
        self.actor.import("actor", map)?;
        self.q1.import("qf1", map)?;
        self.q2.import("qf2", map)
    }
}

impl CoresetCritic for Td3 {
    /// The embedding of the first critic, whose critic block uses the target Q1 is trained on:
    /// the clipped double-Q target of [`CoresetCritic::td_targets`] (not DDPG's `Q1'` alone).
    fn embed(&mut self, b: &Batch, paper_variant: bool, out: &mut Vec<f32>) -> usize {
        let mut y = std::mem::take(&mut self.embed.y);
        self.td_targets(b, &mut y);
        let w = last_layer_embedding(&mut self.actor.online, &mut self.q1.online, b, &y, paper_variant, &mut self.embed, out);
        self.embed.y = y;
        w
    }

    fn critic_params(&mut self) -> &mut [f32] {
        &mut self.q1.online.net.params
    }

    /// The clipped double-Q target without the smoothing noise:
    /// `y = r + γ (1 − done) min(Q1'(s', μ'(s')), Q2'(s', μ'(s')))`.
    fn td_targets(&mut self, b: &Batch, y: &mut Vec<f32>) {
        self.next_act.clear();
        self.next_act.extend_from_slice(self.actor.target.forward(&b.next_obs, b.size));
        self.clipped_double_q_target(b, y);
    }

    /// The first critic's TD loss.
    fn critic_loss(&mut self, b: &Batch, y: &[f32], grad: Option<&mut Vec<f32>>) -> Option<f32> {
        td_loss(&mut self.q1.online, b, y, &mut self.d_q, grad)
    }

    /// The first critic's TD errors towards the noise-free clipped double-Q target.
    fn td_errors(&mut self, b: &Batch, out: &mut Vec<f32>) {
        let mut y = std::mem::take(&mut self.embed.y);
        self.td_targets(b, &mut y);
        td_errors_into(self.q1.online.forward(&b.obs, &b.act, b.size), &y, out);
        self.embed.y = y;
    }
}
