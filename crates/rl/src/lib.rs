//! `crest-algo`: the reinforcement-learning algorithms of crest-rl.
//!
//! - [`algo`]: DDPG, TD3 and SAC, one readable file each, implementing [`Agent`];
//! - [`off_policy`]: the shared loop (warm-up, exploration, replay, updates, logging hooks);
//! - [`on_policy`]: the PPO loop (rollouts, GAE, epochs of minibatches), same hooks;
//! - [`rollout`]: the rollout buffer, GAE(λ) and running observation statistics;
//! - [`buffer`]: the struct-of-arrays replay ring and weighted [`buffer::Batch`]es;
//! - [`sampler`]: how batches are drawn ([`sampler::Uniform`]; coreset samplers plug in here);
//! - [`presets`]: the `paper`, `zoo` and `cleanrl` settings.
//!
//! This crate does no IO: the loop reports through [`off_policy::Hooks`].

pub mod algo;
pub mod buffer;
pub mod config;
pub mod crest;
pub mod nets;
pub mod nets_gaussian;
pub mod off_policy;
pub mod on_policy;
pub mod presets;
pub mod rollout;
pub mod sampler;

use buffer::Batch;
use crest_nn::{CheckpointError, TensorMap};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Statistics of one gradient update (batch means), the paper's loss columns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateStats {
    /// Critic loss (the sum over critics for TD3).
    pub critic_loss: f32,
    /// Actor loss, when the actor was updated.
    pub actor_loss: Option<f32>,
    /// Mean TD target.
    pub target_q: f32,
    /// Mean Q of the (first) critic on the batch.
    pub current_q1: f32,
    /// Mean Q of the second critic (TD3).
    pub current_q2: Option<f32>,
    /// Mean reward of the batch.
    pub reward: f32,
}

impl UpdateStats {
    /// Whether every statistic is finite.
    pub fn is_finite(&self) -> bool {
        [self.critic_loss, self.actor_loss.unwrap_or(0.0), self.target_q, self.current_q1, self.current_q2.unwrap_or(0.0)]
            .iter()
            .all(|v| v.is_finite())
    }
}

/// An off-policy learner: a deterministic policy plus an update rule.
pub trait Agent {
    /// Deterministic actions for `n` observations `[n × obs_dim]`, written to `out` `[n × act_dim]`.
    fn act(&mut self, obs: &[f32], n: usize, out: &mut [f32]);
    /// Exploration actions of a stochastic policy (SAC samples π); returns `false` when the agent
    /// has none, and the loop then adds Gaussian noise to [`Agent::act`] instead.
    fn explore(&mut self, _obs: &[f32], _n: usize, _rng: &mut ChaCha8Rng, _out: &mut [f32]) -> bool {
        false
    }
    /// One gradient update on `batch` (losses weighted by `batch.weight`).
    fn update(&mut self, batch: &Batch, rng: &mut ChaCha8Rng) -> UpdateStats;
    /// Adds every parameter and optimiser tensor to `map`.
    fn export(&self, map: &mut TensorMap);
    /// Restores what [`Agent::export`] wrote.
    fn import(&mut self, map: &TensorMap) -> Result<(), CheckpointError>;
    /// Per-sample last-layer gradient embeddings of `batch` for coreset selection, written to
    /// `out` `[batch.size × dim]`; returns `dim`, or `None` if the agent has none.
    ///
    /// `paper_variant` adds the DDPG-S code's side effect, `−h_c(s, π(s))`, to the critic block
    /// (crest.md §1.3).
    fn embed(&mut self, _batch: &Batch, _paper_variant: bool, _out: &mut Vec<f32>) -> Option<usize> {
        None
    }
}

/// Stream `k` of the run seeded by `seed`: independent, reproducible RNGs per component
/// (0 = network init, 1 = exploration, 2 = replay sampling, 3 = update noise).
pub fn rng_stream(seed: u64, k: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(k);
    r
}

/// Mean of a slice, as `f32`.
pub(crate) fn mean(v: &[f32]) -> f32 {
    if v.is_empty() { 0.0 } else { (v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64) as f32 }
}
