//! Batch samplers: how the off-policy loop draws a training batch from the replay buffer.
//!
//! A sampler fills a [`Batch`], weights included, so the coreset variant of any off-policy
//! algorithm differs from the original by the sampler alone (`--sampler crest`).
//!
//! - `uniform.rs`: uniform batches (SB3's and CleanRL's default);
//! - `crest/`: CREST coresets (the paper's DDPG-S): `mod.rs` the selection path top to bottom,
//!   `config.rs` its `SamplerConfig`, `adaptive.rs` the adaptive rule, `checkpoint.rs` its state;
//! - `crest_model.rs`: CREST's quadratic model of the critic loss (its adaptive re-selection);
//! - `laber.rs`: LaBER, a large uniform batch down-sampled by TD error (Lahire et al. 2022);
//! - `prioritized.rs`: proportional prioritized replay with a sum tree (Schaul et al. 2016).
//!
//! `SamplerConfig` holds the kind and every sampler's knobs in one flat `[sampler]` section, so
//! that every existing config.toml, sweep grid and `--set sampler.…` key stays valid: the
//! `laber_*` keys apply to `kind = "laber"`, the `per_*` keys to `kind = "per"`, the others to
//! `kind = "crest"`.

pub mod crest;
pub mod crest_model;
pub mod laber;
pub mod prioritized;
mod uniform;

pub use laber::Laber;
pub use prioritized::Prioritized;
pub use uniform::Uniform;

use crate::Agent;
use crate::buffer::{Batch, ReplayBuffer};
use crest::{CrestSampler, SamplerConfig};
use crest_nn::TensorMap;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// What a sampler reports for `progress.csv` and `summary.json`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SamplerStats {
    /// Wall time spent selecting coresets (and, when adaptive, building and checking their loss model) so far [s].
    pub selection_s: f64,
    /// Mean loss weight of the last batch.
    pub mean_weight: f64,
    /// Distinct transitions trained on since the last refresh.
    pub distinct_since_refresh: u64,
    /// Coreset refreshes so far (scheduled and adaptive).
    pub refreshes: u64,
    /// Refreshes triggered by CREST's loss-model check (`adaptive = true`), included in `refreshes`.
    pub adaptive_refreshes: u64,
    /// Relative error `|L_true − L̂| / L_true` of the last loss-model check (0 before any).
    pub last_model_error: f64,
    /// Updates between loss-model checks now (CREST's T; `check_every` unless `adapt_schedule`).
    pub check_interval: u64,
    /// Random sets the next selection draws (CREST's P; `num_sets` unless `adapt_schedule`).
    pub next_num_sets: u64,
    /// Curvature norm κ = ‖c‖₂ of the last loss model (0 before any).
    pub kappa: f64,
}

/// Why a sampler failed.
#[derive(Debug, Clone, PartialEq)]
pub enum SamplerError {
    /// The algorithm exposes no critic for CREST ([`Agent::coreset`] is `None`).
    NoCritic,
    /// Coreset selection failed (e.g. on non-finite embeddings).
    Selection(crest_coreset::SelectError),
    /// The adaptive rule's quadratic loss model could not be built or evaluated.
    LossModel(&'static str),
    /// A resume checkpoint's sampler state is missing or inconsistent.
    Checkpoint(String),
}

impl std::fmt::Display for SamplerError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SamplerError::NoCritic => write!(f, "this algorithm exposes no critic for the crest sampler"),
            SamplerError::Selection(e) => write!(f, "coreset selection: {e}"),
            SamplerError::LossModel(why) => write!(f, "the crest sampler's loss model: {why}"),
            SamplerError::Checkpoint(why) => write!(f, "the checkpoint's sampler state: {why}"),
        }
    }
}

impl std::error::Error for SamplerError {}

/// Draws training batches.
pub trait BatchSampler {
    /// Called before every update with the agent, so a sampler can refresh its state (e.g.
    /// select coresets on the agent's gradient embeddings). The default does nothing.
    fn prepare(&mut self, _buffer: &ReplayBuffer, _agent: &mut dyn Agent, _rng: &mut ChaCha8Rng) -> Result<(), SamplerError> {
        Ok(())
    }
    /// Fills `batch` with a batch of transitions from `buffer` (`batch_size` of them for
    /// uniform sampling; a coreset sampler uses its coreset size).
    fn sample(&mut self, buffer: &ReplayBuffer, batch_size: usize, rng: &mut ChaCha8Rng, batch: &mut Batch);
    /// Called after every update with the batch it trained on and, where the agent reports
    /// them, that batch's per-sample TD errors before the gradient step
    /// ([`Agent::last_td_errors`]); prioritized replay sets its priorities here. The default
    /// does nothing.
    fn after_update(&mut self, _batch: &Batch, _td_errors: Option<&[f32]>) {}
    /// Statistics so far; `None` for samplers with nothing to report.
    fn stats(&self) -> Option<SamplerStats> {
        None
    }
    /// Adds the sampler's state to a resume checkpoint (nothing for stateless samplers).
    fn export(&self, _map: &mut TensorMap) {}
    /// Restores what [`BatchSampler::export`] wrote.
    fn import(&mut self, _map: &TensorMap) -> Result<(), SamplerError> {
        Ok(())
    }
}

/// Which sampler a run uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SamplerKind {
    /// Uniform batches of `loop.batch_size`, weight 1.
    Uniform,
    /// CREST coresets refreshed every `refresh_every` updates (DDPG-S); with `selector = "random"`
    /// the same schedule with random subsets, the control for the effect of selection.
    Crest,
    /// LaBER (Lahire et al. 2022): a uniform batch of `laber_batch_mul × loop.batch_size`
    /// down-sampled to `loop.batch_size` in proportion to |TD error|, importance-weighted.
    Laber,
    /// Proportional prioritized replay (Schaul et al. 2016) of `loop.batch_size`, priorities
    /// (|TD error| + `per_eps`)^`per_alpha`, weights annealed from `per_beta0` to 1.
    Per,
}

/// Builds the sampler `cfg` describes for batches of `batch_size` (`loop.batch_size`) over a
/// run of about `planned_updates` updates (prioritized replay anneals β over them).
pub fn make(cfg: &SamplerConfig, batch_size: usize, planned_updates: u64) -> Box<dyn BatchSampler> {
    match cfg.kind {
        SamplerKind::Uniform => Box::new(Uniform::default()),
        SamplerKind::Crest => Box::new(CrestSampler::new(cfg.clone())),
        SamplerKind::Laber => Box::new(Laber::new(cfg.laber_batch_mul, cfg.laber_weights, batch_size)),
        SamplerKind::Per => {
            let horizon = if cfg.per_beta_updates > 0 { cfg.per_beta_updates } else { planned_updates };
            Box::new(Prioritized::new(cfg.per_alpha, cfg.per_beta0, cfg.per_eps, horizon).with_weight_norm(cfg.per_weight_norm))
        }
    }
}
