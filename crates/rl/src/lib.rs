//! `crest-algo`: the reinforcement-learning algorithms of crest-rl.
//!
//! - [`algo`]: DDPG, TD3 and SAC, one readable file each, implementing [`Agent`];
//! - [`off_policy`]: the off-policy loop (warm-up, exploration, replay, updates);
//! - [`on_policy`]: the PPO loop (rollouts, GAE, epochs of minibatches, diagnostics);
//! - [`bookkeeping`]: what both loops share: counters, schedules, resume state, [`bookkeeping::Hooks`];
//! - [`rollout`]: the rollout buffer, GAE(λ) and running observation statistics;
//! - [`buffer`]: the struct-of-arrays replay ring and weighted [`buffer::Batch`]es;
//! - [`sampler`]: how batches are drawn ([`sampler::Uniform`]; coreset samplers plug in here);
//! - [`presets`]: the `paper`, `zoo` and `cleanrl` settings.
//!
//! This crate does no IO: the loops report through [`bookkeeping::Hooks`].

pub mod actor_spec;
pub mod algo;
pub mod bookkeeping;
pub mod buffer;
pub mod config;
pub mod nets;
pub mod nets_gaussian;
pub mod off_policy;
pub mod on_policy;
pub mod presets;
pub mod resume;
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
    /// The statistics as numbers, `NaN` for an absent value (for resume checkpoints).
    pub fn to_f64s(&self) -> Vec<f64> {
        let o = |v: Option<f32>| v.map_or(f64::NAN, f64::from);
        vec![
            self.critic_loss as f64,
            o(self.actor_loss),
            self.target_q as f64,
            self.current_q1 as f64,
            o(self.current_q2),
            self.reward as f64,
        ]
    }

    /// Inverse of [`UpdateStats::to_f64s`]; `None` unless there are exactly six values.
    pub fn from_f64s(v: &[f64]) -> Option<Self> {
        let o = |x: f64| (!x.is_nan()).then_some(x as f32);
        (v.len() == 6).then(|| UpdateStats {
            critic_loss: v[0] as f32,
            actor_loss: o(v[1]),
            target_q: v[2] as f32,
            current_q1: v[3] as f32,
            current_q2: o(v[4]),
            reward: v[5] as f32,
        })
    }

    /// Whether every statistic is finite.
    pub fn is_finite(&self) -> bool {
        [self.critic_loss, self.actor_loss.unwrap_or(0.0), self.target_q, self.current_q1, self.current_q2.unwrap_or(0.0)]
            .iter()
            .all(|v| v.is_finite())
    }
}

/// One on-policy iteration's diagnostics, which `progress.csv` logs after the paper's columns
/// (rows of off-policy runs leave them empty). Means over the iteration's minibatch updates,
/// except where a line says the rollout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OnPolicyDiagnostics {
    /// 1-based iteration number.
    pub iteration: u64,
    /// Estimate of KL(old ‖ new), mean of `(r − 1) − log r`.
    pub approx_kl: f32,
    /// Fraction of samples whose ratio left `[1 − clip, 1 + clip]`.
    pub clip_fraction: f32,
    /// Mean policy entropy [nats].
    pub entropy: f32,
    /// Mean log-std of the policy over the rollout's observations, at collection (NaN if it has none).
    pub log_std: f32,
    /// `1 − Var(R − V)/Var(R)` of the rollout's value estimates.
    pub explained_variance: f32,
    /// Mean of the rollout's GAE advantages, before any normalisation.
    pub adv_mean: f32,
    /// Standard deviation (unbiased) of the rollout's GAE advantages, before any normalisation.
    pub adv_std: f32,
    /// Joint gradient norm before clipping.
    pub grad_norm: f32,
    /// Fraction of the rollout's sampled action coordinates outside the action box (clipped before the env step).
    pub action_outside: f32,
}

impl OnPolicyDiagnostics {
    /// The values as numbers (for resume checkpoints).
    pub fn to_f64s(&self) -> Vec<f64> {
        vec![
            self.iteration as f64,
            self.approx_kl as f64,
            self.clip_fraction as f64,
            self.entropy as f64,
            self.log_std as f64,
            self.explained_variance as f64,
            self.adv_mean as f64,
            self.adv_std as f64,
            self.grad_norm as f64,
            self.action_outside as f64,
        ]
    }

    /// Inverse of [`OnPolicyDiagnostics::to_f64s`]; `None` unless there are exactly ten values.
    pub fn from_f64s(v: &[f64]) -> Option<Self> {
        (v.len() == 10).then(|| OnPolicyDiagnostics {
            iteration: v[0] as u64,
            approx_kl: v[1] as f32,
            clip_fraction: v[2] as f32,
            entropy: v[3] as f32,
            log_std: v[4] as f32,
            explained_variance: v[5] as f32,
            adv_mean: v[6] as f32,
            adv_std: v[7] as f32,
            grad_norm: v[8] as f32,
            action_outside: v[9] as f32,
        })
    }
}

/// A deterministic policy: what evaluation, rendering and `eval` run.
pub trait Policy {
    /// Deterministic actions for `n` raw observations `[n × obs_dim]`, written to `out`
    /// `[n × act_dim]` (within the action box).
    fn act(&mut self, obs: &[f32], n: usize, out: &mut [f32]);
}

/// An off-policy learner: a deterministic policy plus an update rule.
pub trait Agent: Policy {
    /// Exploration actions of a stochastic policy (SAC samples π); returns `false` when the agent
    /// has none, and the loop then adds Gaussian noise to [`Policy::act`] instead.
    fn explore(&mut self, _obs: &[f32], _n: usize, _rng: &mut ChaCha8Rng, _out: &mut [f32]) -> bool {
        false
    }
    /// One gradient update on `batch` (losses weighted by `batch.weight`).
    fn update(&mut self, batch: &Batch, rng: &mut ChaCha8Rng) -> UpdateStats;
    /// Adds every parameter and optimiser tensor to `map`.
    fn export(&self, map: &mut TensorMap);
    /// Restores what [`Agent::export`] wrote.
    fn import(&mut self, map: &TensorMap) -> Result<(), CheckpointError>;
    /// How [`Policy::act`] computes from the exported tensors (for the checkpoint's metadata).
    fn actor_spec(&self) -> Option<actor_spec::ActorSpec> {
        None
    }
    /// The critic CREST's and LaBER's samplers read, if the agent exposes one (DDPG, TD3, SAC).
    fn coreset(&mut self) -> Option<&mut dyn CoresetCritic> {
        None
    }
    /// The per-sample TD errors `Q(s, a) − y` of the last [`Agent::update`]'s batch, before its
    /// gradient step ("the critic" as in [`CoresetCritic`]); prioritized replay's priorities.
    fn last_td_errors(&self) -> Option<&[f32]> {
        None
    }
}

/// What the CREST sampler needs from an off-policy agent: per-sample gradient embeddings
/// (docs/coreset-selection.md#embeddings) and, for its quadratic loss model
/// (docs/coreset-selection.md#adaptive-re-selection), the critic's parameters, TD targets and
/// loss. "The critic" is DDPG's critic, or the first critic of TD3 and SAC; the
/// TD target is the one that critic is trained on, without exploration or smoothing noise, and
/// the embedding's critic block uses that same target.
pub trait CoresetCritic {
    /// Per-sample last-layer gradient embeddings of `batch`, written to `out`
    /// `[batch.size × dim]`; returns `dim`.
    ///
    /// `paper_variant` adds the DDPG-S code's side effect, `−h_c(s, π(s))`, to the critic block
    /// (docs/coreset-selection.md#embeddings).
    fn embed(&mut self, batch: &Batch, paper_variant: bool, out: &mut Vec<f32>) -> usize;
    /// The critic's flat parameters, to read and perturb.
    fn critic_params(&mut self) -> &mut [f32];
    /// The TD targets of `batch` under the current target networks, written to `y` `[batch.size]`.
    fn td_targets(&mut self, batch: &Batch, y: &mut Vec<f32>);
    /// The critic's weighted TD loss `(1/B) Σ_b w_b (Q(s_b, a_b) − y_b)²` at its current
    /// parameters, with the targets `y` held fixed; when `grad` is given, ∂L/∂(critic params) is
    /// written into it (resized). `None` if `y` has the wrong length.
    fn critic_loss(&mut self, batch: &Batch, y: &[f32], grad: Option<&mut Vec<f32>>) -> Option<f32>;
    /// The TD errors `Q(s_b, a_b) − y_b` of `batch` under the current networks, the targets as
    /// [`CoresetCritic::td_targets`], written to `out` `[batch.size]` (LaBER's surrogate priorities).
    fn td_errors(&mut self, batch: &Batch, out: &mut Vec<f32>);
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
