//! DDPG — Lillicrap et al. 2016, <https://arxiv.org/abs/1509.02971>.
//!
//! Reference implementations: CleanRL `ddpg_continuous_action.py`, Stable-Baselines3 `DDPG`,
//! and the course trainer the paper built on (docs/baseline-settings.md).
//! Differences from the original paper: Gaussian (not Ornstein-Uhlenbeck) exploration noise,
//! applied by the shared loop; no weight decay on the critic; optional delayed actor
//! (`actor_every`, CleanRL uses 2). Every loss is weighted per sample by `Batch::weight`.
//! Logged: `critic_loss`, `actor_loss`, `target_q`, `current_q1`, `reward` (batch means).
//!
//! DDPG-S is this file's DDPG with the CREST batch sampler (`--algo ddpg-s`, the paper's §4).
//! Its path, hop by hop (docs/coreset-selection.md has the recipe):
//! 1. [`crate::presets::preset`]: `Algo::DdpgS` = DDPG with `SamplerKind::Crest`.
//! 2. [`crate::off_policy::train_from`]: before each update, `sampler.prepare` then
//!    `sampler.sample` fill the batch; `agent.update` trains on it.
//! 3. [`crate::sampler::crest::CrestSampler`]`::prepare`: every `refresh_every` updates,
//!    `refresh` draws the random sets and embeds their points with
//!    [`CoresetCritic::embed`] below, which calls [`crate::nets::last_layer_embedding`].
//! 4. `crest_coreset::Workspace::select` per set: distances (`gram`), the kNN kernel
//!    (`similarity`), lazy greedy on facility location (`facility`), cluster weights (`weights`).
//! 5. `CrestSampler::sample`: one coreset per update, its weights in [`Batch::weight`].
//! 6. `Ddpg::update` (`impl Agent` below): the weighted critic loss
//!    ([`crate::nets::critic_step`]) and the actor step, as for plain DDPG.

use crate::buffer::Batch;
use crate::config::{ConfigError, check_common};
use crate::nets::{Actor, Critic, EmbedScratch, OnlineAndTarget, last_layer_embedding, td_errors_into, td_loss};
use crate::{Agent, CoresetCritic, Policy, UpdateStats, mean};
use crest_env::BoxSpace;
use crest_nn::{CheckpointError, TensorMap, loss};
use rand_chacha::ChaCha8Rng;

crate::config_struct! {
    /// DDPG hyperparameters.
    pub struct DdpgConfig {
        /// Discount factor γ.
        pub gamma: f32 = 0.99,
        /// Polyak coefficient τ of the target networks (1.0 = hard copy).
        pub tau: f32 = 0.005,
        /// Adam learning rate of the actor.
        pub actor_lr: f32 = 1e-3,
        /// Adam learning rate of the critic.
        pub critic_lr: f32 = 1e-3,
        /// Hidden layer widths of actor and critic.
        pub hidden: Vec<usize> = vec![400, 300],
        /// Update the actor and the targets once every this many critic updates (1 = original DDPG).
        pub actor_every: usize = 1,
        /// Clip each gradient's L2 norm to this before the Adam step (0 = no clipping).
        pub max_grad_norm: f32 = 0.0,
    }
}

impl DdpgConfig {
    /// Checks that the settings can train, naming the first bad key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_common("ddpg", self.gamma, self.tau, &[self.actor_lr, self.critic_lr], &self.hidden, self.max_grad_norm)?;
        if self.actor_every == 0 {
            return Err(ConfigError::new("ddpg.actor_every must be positive"));
        }
        Ok(())
    }
}

/// DDPG's networks and optimisers.
pub struct Ddpg {
    cfg: DdpgConfig,
    actor: OnlineAndTarget<Actor>,
    critic: OnlineAndTarget<Critic>,
    updates: u64,
    y: Vec<f32>,
    /// The last update's TD errors `Q(s, a) − y`, before its critic step.
    td: Vec<f32>,
    d_q: Vec<f32>,
    d_act: Vec<f32>,
    embed: EmbedScratch,
}

impl Ddpg {
    /// Fresh networks for the given spaces, initialised from `rng`.
    pub fn new(cfg: DdpgConfig, obs_dim: usize, action_space: &BoxSpace, rng: &mut ChaCha8Rng) -> Self {
        let actor = Actor::new(obs_dim, &cfg.hidden, action_space, rng);
        let critic = Critic::new(obs_dim, action_space.dim(), &cfg.hidden, rng);
        Self {
            actor: OnlineAndTarget::new(actor, cfg.actor_lr),
            critic: OnlineAndTarget::new(critic, cfg.critic_lr),
            cfg,
            updates: 0,
            y: Vec::new(),
            td: Vec::new(),
            d_q: Vec::new(),
            d_act: Vec::new(),
            embed: EmbedScratch::default(),
        }
    }
}

impl Ddpg {
    /// `y = r + γ (1 − done) Q'(s', μ'(s'))` for every transition of `b`, written to `y`.
    fn td_target(&mut self, b: &Batch, y: &mut Vec<f32>) {
        let n = b.size;
        let next_act = self.actor.target.forward(&b.next_obs, n);
        let q_next = self.critic.target.forward(&b.next_obs, next_act, n);
        y.clear();
        y.extend((0..n).map(|i| b.rew[i] + self.cfg.gamma * (1.0 - b.done[i]) * q_next[i]));
    }
}

impl Policy for Ddpg {
    fn act(&mut self, obs: &[f32], n: usize, out: &mut [f32]) {
        out.copy_from_slice(self.actor.online.forward(obs, n));
    }
}

impl Agent for Ddpg {
    fn update(&mut self, b: &Batch, _rng: &mut ChaCha8Rng) -> UpdateStats {
        // ALGO LOGIC: the TD target y = r + γ (1 − done) Q'(s', μ'(s')), without gradients.
        let mut y = std::mem::take(&mut self.y);
        self.td_target(b, &mut y);
        self.y = y;
        let (n, cfg) = (b.size, &self.cfg);

        // ALGO LOGIC: critic step on the weighted squared TD error.
        let q = self.critic.online.forward(&b.obs, &b.act, n);
        self.d_q.resize(n, 0.0);
        let critic_loss = loss::weighted_mse(q, &self.y, &b.weight, &mut self.d_q);
        let current_q1 = mean(q);
        td_errors_into(q, &self.y, &mut self.td);
        self.critic.online.backward(&self.d_q, &mut self.critic.grads);
        self.critic.step(cfg.max_grad_norm);
        self.updates += 1;

        let mut stats =
            UpdateStats { critic_loss, actor_loss: None, target_q: mean(&self.y), current_q1, current_q2: None, reward: mean(&b.rew) };
        if !self.updates.is_multiple_of(cfg.actor_every.max(1) as u64) {
            return stats;
        }

        // ALGO LOGIC: actor step on −Q(s, μ(s)), the gradient flowing through the critic.
        let pi = self.actor.online.forward(&b.obs, n);
        let act_len = pi.len();
        let q_pi = self.critic.online.forward(&b.obs, pi, n);
        stats.actor_loss = Some(loss::weighted_neg_mean(q_pi, &b.weight, &mut self.d_q));
        self.d_act.resize(act_len, 0.0);
        self.critic.online.backward_to_action(&self.d_q, &mut self.d_act);
        self.actor.online.backward(&self.d_act, &mut self.actor.grads);
        self.actor.step(cfg.max_grad_norm);

        // ALGO LOGIC: Polyak-average both targets.
        self.actor.soft_update(cfg.tau);
        self.critic.soft_update(cfg.tau);
        stats
    }

    fn actor_spec(&self) -> Option<crate::actor_spec::ActorSpec> {
        Some(self.actor.online.spec("actor"))
    }

    fn export(&self, map: &mut TensorMap) {
        crate::resume::put_u64s(map, "ddpg.updates", &[self.updates]);
        self.actor.export("actor", map);
        self.critic.export("critic", map);
    }

    fn coreset(&mut self) -> Option<&mut dyn CoresetCritic> {
        Some(self)
    }

    fn last_td_errors(&self) -> Option<&[f32]> {
        Some(&self.td)
    }

    fn import(&mut self, map: &TensorMap) -> Result<(), CheckpointError> {
        if map.contains_key("ddpg.updates") {
            self.updates = crate::resume::get_u64s(map, "ddpg.updates", 1)?[0];
        }
        self.actor.import("actor", map)?;
        self.critic.import("critic", map)
    }
}

impl CoresetCritic for Ddpg {
    fn embed(&mut self, b: &Batch, paper_variant: bool, out: &mut Vec<f32>) -> usize {
        let mut y = std::mem::take(&mut self.embed.y);
        self.td_target(b, &mut y);
        let w = last_layer_embedding(&mut self.actor.online, &mut self.critic.online, b, &y, paper_variant, &mut self.embed, out);
        self.embed.y = y;
        w
    }

    fn critic_params(&mut self) -> &mut [f32] {
        &mut self.critic.online.net.params
    }

    /// `y = r + γ (1 − done) Q'(s', μ'(s'))`, the update's target.
    fn td_targets(&mut self, b: &Batch, y: &mut Vec<f32>) {
        self.td_target(b, y);
    }

    fn critic_loss(&mut self, b: &Batch, y: &[f32], grad: Option<&mut Vec<f32>>) -> Option<f32> {
        td_loss(&mut self.critic.online, b, y, &mut self.d_q, grad)
    }

    fn td_errors(&mut self, b: &Batch, out: &mut Vec<f32>) {
        let mut y = std::mem::take(&mut self.embed.y);
        self.td_target(b, &mut y);
        td_errors_into(self.critic.online.forward(&b.obs, &b.act, b.size), &y, out);
        self.embed.y = y;
    }
}
