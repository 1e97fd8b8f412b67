//! The CREST sampler's knobs: [`SamplerConfig`] (every choice of the paper's code, with its
//! default), its checks, and its mapping onto `crest-coreset`'s settings.

use super::super::SamplerKind;
use super::super::laber::LaberWeights;
use super::super::prioritized::PerWeightNorm;
use crate::config::ConfigError;
use crest_coreset::{DiversityStart, Kernel, Optimizer, SelectConfig, Selector, WeightMode};
use serde::{Deserialize, Serialize};

/// How each coreset element is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SelectorKind {
    /// Facility location on the gradient embeddings (the paper's code).
    FacilityLocation,
    /// The paper's §3 text: greedy maximisation of intra-set diversity.
    MaxDiversity,
    /// No selection: `coreset_size` random elements of each set, each weighted `set_size / coreset_size`
    /// under raw weights — the control that separates selection from small, refreshed batches.
    Random,
}

/// The similarity kernel on embedding distances `d`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum KernelKind {
    /// submodlib's `exp(−d/D)`, `D` = embedding width (the paper's code).
    Exp,
    /// CRAIG's `max d − d`.
    MaxMinusD,
}

/// Which kernel computes a selection's pairwise distances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DistanceKind {
    /// Intel AMX int8 tiles where the CPU has them (faster, and nearer the exact distances),
    /// else the fastest f32 kernel.
    Auto,
    /// The fastest f32 kernel (AVX-512 or AVX2, bit-identical to each other), for the same
    /// selections on every x86-64 CPU with AVX2.
    F32,
}

/// The facility-location maximiser.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OptimizerKind {
    /// Lazy greedy (the paper's code, via submodlib).
    Lazy,
    /// Stochastic greedy with `epsilon`.
    Stochastic,
}

/// How coreset weights are scaled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WeightKind {
    /// Raw cluster counts, mean ≈ set_size/coreset_size (the paper's code).
    Raw,
    /// Normalised to mean 1 (CREST's trainer).
    MeanOne,
}

/// Which coreset each update trains on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ChoiceKind {
    /// One of the coresets uniformly at random, with replacement (the paper's code).
    Random,
    /// The coresets in turn.
    Cycle,
    /// CREST's trainer: the union of all coresets, shuffled, in batches of `coreset_size`.
    ShuffledUnion,
}

crate::config_struct! {
    /// The batch sampler and, for `kind = "crest"`, the coreset recipe (defaults: the paper's code, docs/coreset-selection.md).
    pub struct SamplerConfig {
        /// Sampler: uniform (batches of loop.batch_size), crest (weighted coresets of coreset_size; loop.batch_size is then unused), laber (LaBER, batches of loop.batch_size) or per (prioritized replay, batches of loop.batch_size). `--algo ddpg-s` is DDPG with crest; `--sampler K` sets this key for any off-policy algorithm.
        pub kind: SamplerKind = SamplerKind::Uniform,
        /// Updates between coreset refreshes.
        pub refresh_every: u64 = 2500,
        /// Random sets drawn per refresh.
        pub num_sets: usize = 15,
        /// Buffer indices per random set, drawn with replacement.
        pub set_size: usize = 2000,
        /// Elements selected per set (the minibatch size of every update).
        pub coreset_size: usize = 64,
        /// Selector: facility-location, max-diversity, or random (the no-selection control).
        pub selector: SelectorKind = SelectorKind::FacilityLocation,
        /// Similarity kernel on embedding distances: exp (submodlib exp(−d/D)) or max-minus-d (CRAIG).
        pub kernel: KernelKind = KernelKind::Exp,
        /// Keep each point's this many most similar points, itself included (0 = dense similarities).
        pub sparse_k: usize = 128,
        /// Distance kernel: auto (Intel AMX where the CPU has it, else f32) or f32 (the same selections on every CPU with AVX2).
        pub distances: DistanceKind = DistanceKind::Auto,
        /// Facility-location optimiser: lazy or stochastic.
        pub optimizer: OptimizerKind = OptimizerKind::Lazy,
        /// Stochastic greedy's ε, in (0, 1).
        pub epsilon: f64 = 0.01,
        /// Coreset weights: raw cluster counts or mean-one.
        pub weights: WeightKind = WeightKind::Raw,
        /// Add the paper code's −h_c(s, π(s)) side-effect term to the critic block of the embedding.
        pub paper_embedding: bool = true,
        /// Which coreset an update trains on: random, cycle, or shuffled-union.
        pub choice: ChoiceKind = ChoiceKind::Random,
        /// Transitions added since the last refresh mixed into every batch with weight 1 (0 = the paper: new data waits for the next refresh).
        pub new_per_batch: usize = 0,
        /// CREST's adaptive re-selection (docs/coreset-selection.md#adaptive-re-selection): also re-select when the quadratic model of the critic loss fails a check (false = the fixed schedule).
        pub adaptive: bool = false,
        /// Re-select when |L_true − L̂| > adaptive_threshold · L_true (CREST's check_thresh_factor).
        pub adaptive_threshold: f64 = 0.1,
        /// Updates between model checks after a selection (CREST's T).
        pub check_every: u64 = 100,
        /// Distinct random-set transitions the check evaluates L_true on (0 = all of them).
        pub check_size: usize = 0,
        /// Rademacher probes of the Hutchinson Hessian-diagonal estimate (0 = a first-order model).
        pub hessian_probes: usize = 8,
        /// Parameter step ε of the central gradient differences in the Hessian-diagonal estimate.
        pub hessian_step: f32 = 1e-3,
        /// Curvature c = AdaHessian's magnitude √mean(ĥ²) as CREST's code (false = the signed Hutchinson diagonal mean(ĥ)).
        pub hessian_rms: bool = false,
        /// Recompute the check's TD targets with the current target networks (false = targets held at the selection's).
        pub check_current_targets: bool = false,
        /// CREST's schedule adaptation (needs adaptive): check interval T = ⌈κ₀/κ · interval_mul⌉ and random sets P = min(T · batch_num_mul, max_num_sets) after each selection, κ = ‖Hessian diagonal‖₂.
        pub adapt_schedule: bool = false,
        /// CREST's interval_mul: T = ⌈κ₀/κ · interval_mul⌉ updates (CREST: 1.0).
        pub interval_mul: f64 = 1.0,
        /// CREST's batch_num_mul: P = T · batch_num_mul random sets (CREST: 5).
        pub batch_num_mul: usize = 5,
        /// Cap on P (CREST caps it at the steps per epoch).
        pub max_num_sets: usize = 100,
        /// LaBER's m: each update scores a uniform batch of laber_batch_mul × loop.batch_size (Lahire et al. 2022: 4).
        pub laber_batch_mul: usize = 4,
        /// LaBER's weights: mean (LaBER-mean, mean(p)/p_i, the paper's best) or max (LaBER-max, normalised by the largest).
        pub laber_weights: LaberWeights = LaberWeights::Mean,
        /// Prioritized replay's α: P(i) ∝ (|δ_i| + per_eps)^α (Schaul et al. 2016, proportional: 0.6).
        pub per_alpha: f64 = 0.6,
        /// Prioritized replay's β at the first update, annealed linearly to 1 (Schaul et al. 2016: 0.4).
        pub per_beta0: f64 = 0.4,
        /// Updates over which β reaches 1 (0 = the run's planned updates, (run.steps − loop.learning_starts) × loop.updates_per_step).
        pub per_beta_updates: u64 = 0,
        /// Prioritized replay's ε, added to |δ| so that no priority is zero.
        pub per_eps: f64 = 1e-6,
        /// What prioritized replay divides its importance weights by: buffer (the largest weight any stored transition could get, OpenAI Baselines) or batch (the batch's largest).
        pub per_weight_norm: PerWeightNorm = PerWeightNorm::Buffer,
    }
}

impl SamplerConfig {
    /// The `crest-coreset` settings this config asks for; `None` for the random selector, which selects nothing.
    pub fn select_config(&self) -> Option<SelectConfig> {
        let selector = match self.selector {
            SelectorKind::FacilityLocation => Selector::FacilityLocation,
            SelectorKind::MaxDiversity => Selector::MaxDiversity { start: DiversityStart::Random },
            SelectorKind::Random => return None,
        };
        Some(SelectConfig {
            kernel: match self.kernel {
                KernelKind::Exp => Kernel::SubmodlibExp,
                KernelKind::MaxMinusD => Kernel::CraigMaxMinus,
            },
            sparse_k: (self.sparse_k > 0).then_some(self.sparse_k),
            optimizer: match self.optimizer {
                OptimizerKind::Lazy => Optimizer::Lazy,
                OptimizerKind::Stochastic => Optimizer::Stochastic { epsilon: self.epsilon },
            },
            weights: match self.weights {
                WeightKind::Raw => WeightMode::Raw,
                WeightKind::MeanOne => WeightMode::MeanOne,
            },
            selector,
        })
    }

    /// Checks the values, naming the first bad key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        match self.kind {
            SamplerKind::Uniform => return Ok(()),
            SamplerKind::Laber => {
                if !(1..=MAX_LABER_MUL).contains(&self.laber_batch_mul) {
                    return Err(ConfigError(format!(
                        "sampler.laber_batch_mul must lie in 1..={MAX_LABER_MUL}, got {}",
                        self.laber_batch_mul
                    )));
                }
                return Ok(());
            }
            SamplerKind::Per => {
                if !(self.per_alpha.is_finite() && (0.0..=1.0).contains(&self.per_alpha)) {
                    return Err(ConfigError(format!("sampler.per_alpha must lie in [0, 1], got {}", self.per_alpha)));
                }
                if !(self.per_beta0.is_finite() && (0.0..=1.0).contains(&self.per_beta0)) {
                    return Err(ConfigError(format!("sampler.per_beta0 must lie in [0, 1], got {}", self.per_beta0)));
                }
                if !(self.per_eps.is_finite() && self.per_eps > 0.0) {
                    return Err(ConfigError(format!("sampler.per_eps must be positive, got {}", self.per_eps)));
                }
                return Ok(());
            }
            SamplerKind::Crest => {}
        }
        for (k, v) in [
            ("refresh_every", self.refresh_every as usize),
            ("num_sets", self.num_sets),
            ("set_size", self.set_size),
            ("coreset_size", self.coreset_size),
        ] {
            if v == 0 {
                return Err(ConfigError(format!("sampler.{k} must be positive")));
            }
        }
        // Sizes the sampler allocates from, bounded before anything runs: each set's n × n
        // distance matrix, and one embedding row per point of all sets together.
        if self.set_size > MAX_SET_SIZE {
            return Err(ConfigError(format!(
                "sampler.set_size must be at most {MAX_SET_SIZE} (each set's {n} × {n} distance matrix), got {}",
                self.set_size,
                n = self.set_size
            )));
        }
        let most_sets = if self.adapt_schedule { self.num_sets.max(self.max_num_sets) } else { self.num_sets };
        if most_sets.saturating_mul(self.set_size) > MAX_SELECTION_POINTS {
            return Err(ConfigError(format!(
                "sampler.num_sets (or max_num_sets) × sampler.set_size must be at most {MAX_SELECTION_POINTS} points to embed, got {} × {}",
                most_sets, self.set_size
            )));
        }
        if self.sparse_k > self.set_size {
            return Err(ConfigError(format!("sampler.sparse_k ({}) exceeds sampler.set_size ({})", self.sparse_k, self.set_size)));
        }
        if self.coreset_size > self.set_size {
            return Err(ConfigError(format!("sampler.coreset_size ({}) exceeds sampler.set_size ({})", self.coreset_size, self.set_size)));
        }
        if !(self.epsilon > 0.0 && self.epsilon < 1.0) {
            return Err(ConfigError(format!("sampler.epsilon must lie in (0, 1), got {}", self.epsilon)));
        }
        if self.adaptive {
            if self.check_every == 0 {
                return Err(ConfigError::new("sampler.check_every must be positive"));
            }
            if !(self.adaptive_threshold.is_finite() && self.adaptive_threshold > 0.0) {
                return Err(ConfigError(format!("sampler.adaptive_threshold must be positive, got {}", self.adaptive_threshold)));
            }
            if !(self.hessian_step.is_finite() && self.hessian_step > 0.0) {
                return Err(ConfigError(format!("sampler.hessian_step must be positive, got {}", self.hessian_step)));
            }
        }
        if self.adapt_schedule {
            if !self.adaptive {
                return Err(ConfigError::new("sampler.adapt_schedule needs sampler.adaptive = true"));
            }
            if !(self.interval_mul.is_finite() && self.interval_mul > 0.0) {
                return Err(ConfigError(format!("sampler.interval_mul must be positive, got {}", self.interval_mul)));
            }
            if self.batch_num_mul == 0 || self.max_num_sets == 0 {
                return Err(ConfigError::new("sampler.batch_num_mul and sampler.max_num_sets must be positive"));
            }
        }
        Ok(())
    }
}

/// The largest `sampler.laber_batch_mul`: a large batch is scored on every update.
pub const MAX_LABER_MUL: usize = 64;
/// Largest `sampler.set_size`: a set's distance matrix holds set_size² floats (1.6 GB here).
pub const MAX_SET_SIZE: usize = crest_coreset::MAX_POINTS;
/// Largest number of points one selection embeds (`num_sets × set_size`; with the paper's
/// 768-wide embeddings, 0.6 GB).
pub const MAX_SELECTION_POINTS: usize = 200_000;
