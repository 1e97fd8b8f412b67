//! The CREST coreset sampler: DDPG-S's data summarization as a pluggable [`BatchSampler`].
//!
//! The `#…` references below are sections of `docs/coreset-selection.md`.
//!
//! Every `refresh_every` updates (#schedule): draw `num_sets` random sets of `set_size`
//! buffer indices with replacement, embed them with the agent's per-sample last-layer
//! gradients ([`crate::CoresetCritic::embed`], #embeddings), select `coreset_size` elements per set by facility
//! location (`crest-coreset`), and snapshot each coreset's transitions with their cluster-count
//! weights. Each update then trains on one coreset (#schedule). Every unusual choice of the paper's
//! code is a knob whose default is the paper's value.
//!
//! With `adaptive = true`, CREST's re-selection rule (#adaptive-re-selection) is added to the schedule:
//! - at each selection, [`QuadraticModel`] models the critic's TD loss on the union of the
//!   coresets, weights rescaled to mean 1 (CREST, #weights; whatever `weights` says, so that `L₀`
//!   estimates a mean per-sample loss), towards TD targets computed once at the selection;
//! - every `check_every` updates after it, `L_true` = the *unweighted* TD loss on the distinct
//!   indices of the current random sets (as CREST; note the inconsistency of its code: `L₀` is the
//!   weighted coreset loss), towards the same targets unless `check_current_targets`, is compared
//!   with `L̂` at the critic's current parameters; if `|L_true − L̂| > adaptive_threshold · L_true`,
//!   the sampler re-selects at once;
//! - every selection restarts the `refresh_every` clock, so selections are never further apart;
//! - with `adapt_schedule = true` also CREST's schedule adaptation (#adaptive-re-selection): κ = ‖c‖₂ of each
//!   model's Hessian-diagonal estimate, κ₀ that of the first; after each later selection the
//!   check interval becomes T = ⌈κ₀/κ · interval_mul⌉ updates and the next selection draws
//!   P = min(T · batch_num_mul, max_num_sets) random sets.

use super::crest_model::{QuadraticModel, model_is_off};
use super::laber::LaberWeights;
use super::{BatchSampler, SamplerError, SamplerKind, SamplerStats};
use crate::buffer::{Batch, ReplayBuffer};
use crate::config::ConfigError;
use crate::{Agent, CoresetCritic};
use crest_coreset::{DiversityStart, Kernel, Optimizer, SelectConfig, Selector, WeightMode};
use rand::Rng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::HashSet;
use std::time::Instant;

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

/// The CREST sampler's state between refreshes.
pub struct CrestSampler {
    cfg: SamplerConfig,
    /// The coreset crate's recipe, mapped once from `cfg` (`None`: the random selector).
    select: Option<SelectConfig>,
    coresets: Vec<Batch>,
    prepared: u64,
    last_refresh: u64,
    next: usize,
    union_order: Vec<(usize, usize)>,
    refresh_len: usize,
    used: HashSet<usize>,
    stats: SamplerStats,
    // Scratch reused across refreshes.
    all: Vec<usize>,
    unique: Vec<usize>,
    row_of: Vec<u32>,
    embed_batch: Batch,
    embeddings: Vec<f32>,
    features: Vec<f32>,
    /// The selection's n × n buffers, kept across selections (same results as a fresh one).
    workspace: crest_coreset::Workspace,
    picked: Vec<usize>,
    union_w: Vec<f32>,
    extra: Vec<usize>,
    extra_batch: Batch,
    // The adaptive rule's model and check data.
    model: QuadraticModel,
    model_batch: Batch,
    model_y: Vec<f32>,
    check_batch: Batch,
    check_y: Vec<f32>,
    /// κ of the first loss model (`adapt_schedule`).
    kappa0: Option<f64>,
}

impl CrestSampler {
    /// A sampler that selects at the first update and then every `refresh_every`.
    pub fn new(cfg: SamplerConfig) -> Self {
        let stats = SamplerStats { check_interval: cfg.check_every, next_num_sets: cfg.num_sets as u64, ..SamplerStats::default() };
        let select = cfg.select_config();
        let workspace = match cfg.distances {
            DistanceKind::Auto => crest_coreset::Workspace::new(),
            DistanceKind::F32 => crest_coreset::Workspace::with_path(crest_coreset::KernelPath::detect_f32()),
        };
        Self {
            cfg,
            select,
            coresets: Vec::new(),
            prepared: 0,
            next: 0,
            union_order: Vec::new(),
            refresh_len: 0,
            used: HashSet::new(),
            stats,
            all: Vec::new(),
            unique: Vec::new(),
            row_of: Vec::new(),
            embed_batch: Batch::default(),
            embeddings: Vec::new(),
            features: Vec::new(),
            workspace,
            picked: Vec::new(),
            union_w: Vec::new(),
            extra: Vec::new(),
            extra_batch: Batch::default(),
            model: QuadraticModel::default(),
            model_batch: Batch::default(),
            model_y: Vec::new(),
            check_batch: Batch::default(),
            check_y: Vec::new(),
            kappa0: None,
            last_refresh: 0,
        }
    }

    /// Draws the random sets, embeds them, selects and snapshots the coresets.
    fn refresh(&mut self, buffer: &ReplayBuffer, agent: &mut dyn CoresetCritic, rng: &mut ChaCha8Rng) -> Result<(), SamplerError> {
        let c = &self.cfg;
        let (sets, size, k) = (self.stats.next_num_sets as usize, c.set_size, c.coreset_size);
        // Random sets with replacement (np.random.randint in the paper's code).
        self.all.clear();
        self.all.extend((0..sets * size).map(|_| rng.random_range(0..buffer.len())));

        self.coresets.resize_with(sets, Batch::default);
        match self.select {
            None => {
                let w = if c.weights == WeightKind::Raw { size as f32 / k as f32 } else { 1.0 };
                for (s, coreset) in self.coresets.iter_mut().enumerate() {
                    buffer.gather(&self.all[s * size..s * size + k], coreset);
                    coreset.weight.fill(w);
                }
            }
            Some(select_cfg) => {
                // Embed each distinct index once (the sets overlap when the buffer is small).
                self.unique.clear();
                self.unique.extend_from_slice(&self.all);
                self.unique.sort_unstable();
                self.unique.dedup();
                self.row_of.clear();
                self.row_of.resize(buffer.len(), u32::MAX);
                for (r, &i) in self.unique.iter().enumerate() {
                    self.row_of[i] = r as u32;
                }
                buffer.gather(&self.unique, &mut self.embed_batch);
                let dim = agent.embed(&self.embed_batch, c.paper_embedding, &mut self.embeddings);
                for s in 0..sets {
                    let set = &self.all[s * size..(s + 1) * size];
                    self.features.clear();
                    for &i in set {
                        let r = self.row_of[i] as usize;
                        self.features.extend_from_slice(&self.embeddings[r * dim..(r + 1) * dim]);
                    }
                    let sel = self.workspace.select(&self.features, size, dim, k, &select_cfg, rng).map_err(SamplerError::Selection)?;
                    self.picked.clear();
                    self.picked.extend(sel.indices.iter().map(|&p| set[p]));
                    buffer.gather(&self.picked, &mut self.coresets[s]);
                    self.coresets[s].weight.copy_from_slice(&sel.weights);
                }
            }
        }
        if c.choice == ChoiceKind::ShuffledUnion {
            self.union_order.clear();
            self.union_order.extend((0..sets).flat_map(|s| (0..k).map(move |j| (s, j))));
            self.union_order.shuffle(rng);
        }
        self.next = 0;
        self.refresh_len = buffer.len();
        self.used.clear();
        self.stats.refreshes += 1;
        if self.cfg.adaptive {
            self.build_model(buffer, agent, rng)?;
        }
        Ok(())
    }

    /// The adaptive rule's state after a selection: the check set (distinct indices of the random
    /// sets, weight 1), the coreset union with mean-one weights, their fixed TD targets, and the
    /// quadratic model of the coreset loss.
    fn build_model(&mut self, buffer: &ReplayBuffer, agent: &mut dyn CoresetCritic, rng: &mut ChaCha8Rng) -> Result<(), SamplerError> {
        self.unique.clear();
        self.unique.extend_from_slice(&self.all);
        self.unique.sort_unstable();
        self.unique.dedup();
        let m = self.cfg.check_size;
        if m > 0 && m < self.unique.len() {
            self.unique.partial_shuffle(rng, m);
            self.unique.truncate(m);
        }
        buffer.gather(&self.unique, &mut self.check_batch);

        self.model_batch.clone_from(&self.coresets[0]);
        for c in &self.coresets[1..] {
            append(&mut self.model_batch, c);
        }
        let sum: f64 = self.model_batch.weight.iter().map(|&w| w as f64).sum();
        let scale = if sum > 0.0 { (self.model_batch.size as f64 / sum) as f32 } else { 1.0 };
        self.model_batch.weight.iter_mut().for_each(|w| *w *= scale);

        agent.td_targets(&self.check_batch, &mut self.check_y);
        agent.td_targets(&self.model_batch, &mut self.model_y);
        let c = &self.cfg;
        self.model = QuadraticModel::build(agent, &self.model_batch, &self.model_y, c.hessian_probes, c.hessian_step, c.hessian_rms, rng)
            .ok_or(SamplerError::LossModel("no critic loss, or a non-finite one"))?;
        // CREST (docs/coreset-selection.md#adaptive-re-selection): the curvature norm sets the next
        // check interval and number of random sets.
        let kappa = self.model.c.iter().map(|&v| (v as f64) * (v as f64)).sum::<f64>().sqrt();
        self.stats.kappa = kappa;
        if c.adapt_schedule {
            match self.kappa0 {
                None => self.kappa0 = Some(kappa),
                Some(k0) => {
                    let t = (k0 / kappa.max(f64::MIN_POSITIVE) * c.interval_mul).ceil().clamp(1.0, u64::MAX as f64 / 2.0) as u64;
                    self.stats.check_interval = t;
                    self.stats.next_num_sets = t.saturating_mul(c.batch_num_mul as u64).min(c.max_num_sets as u64);
                }
            }
        }
        Ok(())
    }

    /// CREST's check: whether the quadratic model mispredicts the random sets' loss at the
    /// critic's current parameters by more than the threshold (recorded in the stats).
    fn model_is_off(&mut self, agent: &mut dyn CoresetCritic) -> Result<bool, SamplerError> {
        const NO_LOSS: SamplerError = SamplerError::LossModel("it cannot predict at the critic's parameters, or the check loss failed");
        if self.cfg.check_current_targets {
            agent.td_targets(&self.check_batch, &mut self.check_y);
        }
        let l_hat = self.model.predict(agent.critic_params()).ok_or(NO_LOSS)?;
        let l_true = agent.critic_loss(&self.check_batch, &self.check_y, None).ok_or(NO_LOSS)? as f64;
        self.stats.last_model_error = (l_true - l_hat).abs() / l_true;
        Ok(model_is_off(l_true, l_hat, self.cfg.adaptive_threshold))
    }
}

impl BatchSampler for CrestSampler {
    fn prepare(&mut self, buffer: &ReplayBuffer, agent: &mut dyn Agent, rng: &mut ChaCha8Rng) -> Result<(), SamplerError> {
        // The paper's trigger: train calls 1, 1 + refresh_every, 1 + 2·refresh_every, … (without
        // adaptive re-selections; each one restarts this clock).
        let t = Instant::now();
        let since = self.prepared - self.last_refresh;
        let scheduled = self.stats.refreshes == 0 || since >= self.cfg.refresh_every;
        let checked = !scheduled && self.cfg.adaptive && since.is_multiple_of(self.stats.check_interval.max(1));
        let agent = agent.coreset().ok_or(SamplerError::NoCritic)?;
        let adaptive = checked && self.model_is_off(agent)?;
        if scheduled || adaptive {
            self.refresh(buffer, agent, rng)?;
            self.last_refresh = self.prepared;
            self.stats.adaptive_refreshes += adaptive as u64;
        }
        if scheduled || checked {
            self.stats.selection_s += t.elapsed().as_secs_f64();
        }
        self.prepared += 1;
        Ok(())
    }

    fn sample(&mut self, buffer: &ReplayBuffer, _batch_size: usize, rng: &mut ChaCha8Rng, batch: &mut Batch) {
        let sets = self.coresets.len();
        assert!(sets > 0, "prepare() must run before sample()");
        match self.cfg.choice {
            ChoiceKind::Random => batch.clone_from(&self.coresets[rng.random_range(0..sets)]),
            ChoiceKind::Cycle => {
                batch.clone_from(&self.coresets[self.next % sets]);
                self.next += 1;
            }
            ChoiceKind::ShuffledUnion => {
                // CREST's loader: batches of the shuffled union, reshuffled after each pass.
                let (k, n) = (self.cfg.coreset_size, self.union_order.len());
                let start = (self.next * k) % n;
                if start == 0 && self.next > 0 {
                    self.union_order.shuffle(rng);
                }
                self.next += 1;
                self.picked.clear();
                self.union_w.clear();
                for &(s, j) in &self.union_order[start..(start + k).min(n)] {
                    self.picked.push(self.coresets[s].index[j]);
                    self.union_w.push(self.coresets[s].weight[j]);
                }
                buffer.gather(&self.picked, batch);
                batch.weight.copy_from_slice(&self.union_w);
            }
        }
        // Optionally mix in transitions that arrived since the refresh, weight 1.
        let fresh = buffer.len().saturating_sub(self.refresh_len);
        if self.cfg.new_per_batch > 0 && fresh > 0 {
            self.extra.clear();
            self.extra.extend((0..self.cfg.new_per_batch).map(|_| self.refresh_len + rng.random_range(0..fresh)));
            buffer.gather(&self.extra, &mut self.extra_batch);
            append(batch, &self.extra_batch);
        }
        self.used.extend(batch.index.iter().copied());
        self.stats.distinct_since_refresh = self.used.len() as u64;
        self.stats.mean_weight = batch.weight.iter().map(|&w| w as f64).sum::<f64>() / batch.size.max(1) as f64;
    }

    fn stats(&self) -> Option<SamplerStats> {
        Some(self.stats)
    }

    fn export(&self, map: &mut crest_nn::TensorMap) {
        self.export_state(map);
    }

    fn import(&mut self, map: &crest_nn::TensorMap) -> Result<(), SamplerError> {
        self.import_state(map)
    }
}

/// Appends the transitions of `extra` to `batch`.
fn append(batch: &mut Batch, extra: &Batch) {
    batch.size += extra.size;
    batch.obs.extend_from_slice(&extra.obs);
    batch.act.extend_from_slice(&extra.act);
    batch.rew.extend_from_slice(&extra.rew);
    batch.next_obs.extend_from_slice(&extra.next_obs);
    batch.done.extend_from_slice(&extra.done);
    batch.weight.extend_from_slice(&extra.weight);
    batch.index.extend_from_slice(&extra.index);
}

/// Resume checkpoints: everything that decides the sampler's future batches.
impl CrestSampler {
    fn batch_export(map: &mut crest_nn::TensorMap, name: &str, b: &Batch) {
        let put = |map: &mut crest_nn::TensorMap, k: &str, v: &[f32]| {
            map.insert(format!("{name}.{k}"), crest_nn::Tensor::f32(vec![v.len()], v.to_vec()));
        };
        put(map, "obs", &b.obs);
        put(map, "act", &b.act);
        put(map, "rew", &b.rew);
        put(map, "next_obs", &b.next_obs);
        put(map, "done", &b.done);
        put(map, "weight", &b.weight);
        resume::put_u64s(map, &format!("{name}.index"), &b.index.iter().map(|&i| i as u64).collect::<Vec<_>>());
    }

    fn batch_import(map: &crest_nn::TensorMap, name: &str) -> Result<Batch, SamplerError> {
        let get = |k: &str| {
            let missing = || SamplerError::Checkpoint(format!("no `{name}.{k}`"));
            map.get(&format!("{name}.{k}")).and_then(|t| t.f32s()).map(<[f32]>::to_vec).ok_or_else(missing)
        };
        let index: Vec<usize> = resume::get_u64_vec(map, &format!("{name}.index"))
            .map_err(|e| SamplerError::Checkpoint(e.to_string()))?
            .into_iter()
            .map(|i| i as usize)
            .collect();
        let b = Batch {
            size: index.len(),
            obs: get("obs")?,
            act: get("act")?,
            rew: get("rew")?,
            next_obs: get("next_obs")?,
            done: get("done")?,
            weight: get("weight")?,
            index,
        };
        if b.rew.len() != b.size || b.weight.len() != b.size || b.done.len() != b.size {
            return Err(SamplerError::Checkpoint(format!("batch `{name}` is inconsistent")));
        }
        Ok(b)
    }
}

use crate::resume;

/// The sampler's counters in a checkpoint (`sampler.state.<name>`), in the order earlier
/// versions wrote them by position into `sampler.counters`.
const COUNTERS: [&str; 8] =
    ["coresets", "prepared", "last_refresh", "next", "refresh_len", "refreshes", "adaptive_refreshes", "distinct_since_refresh"];
/// Its floating-point state, likewise (formerly `sampler.floats`).
const FLOATS: [&str; 4] = ["selection_s", "mean_weight", "last_model_error", "model_l0"];

impl CrestSampler {
    /// Adds the sampler's state to a resume checkpoint under `sampler.*`, one named key per
    /// counter (`sampler.state.<name>`).
    pub fn export_state(&self, map: &mut crest_nn::TensorMap) {
        let s = &self.stats;
        let mut used: Vec<u64> = self.used.iter().map(|&i| i as u64).collect();
        used.sort_unstable();
        let counters = [
            self.coresets.len() as u64,
            self.prepared,
            self.last_refresh,
            self.next as u64,
            self.refresh_len as u64,
            s.refreshes,
            s.adaptive_refreshes,
            s.distinct_since_refresh,
        ];
        for (name, v) in COUNTERS.iter().zip(counters) {
            resume::put_u64s(map, &format!("sampler.state.{name}"), &[v]);
        }
        for (name, v) in FLOATS.iter().zip([s.selection_s, s.mean_weight, s.last_model_error, self.model.l0]) {
            resume::put_f64s(map, &format!("sampler.state.{name}"), &[v]);
        }
        resume::put_u64s(map, "sampler.schedule", &[s.check_interval, s.next_num_sets]);
        resume::put_f64s(map, "sampler.kappa", &[s.kappa, self.kappa0.unwrap_or(f64::NAN)]);
        resume::put_u64s(map, "sampler.used", &used);
        resume::put_u64s(map, "sampler.union_order", &self.union_order.iter().flat_map(|&(a, b)| [a as u64, b as u64]).collect::<Vec<_>>());
        for (k, c) in self.coresets.iter().enumerate() {
            Self::batch_export(map, &format!("sampler.coreset.{k}"), c);
        }
        Self::batch_export(map, "sampler.model_batch", &self.model_batch);
        Self::batch_export(map, "sampler.check_batch", &self.check_batch);
        for (k, v) in [
            ("model_y", &self.model_y),
            ("check_y", &self.check_y),
            ("theta0", &self.model.theta0),
            ("g", &self.model.g),
            ("c", &self.model.c),
        ] {
            map.insert(format!("sampler.{k}"), crest_nn::Tensor::f32(vec![v.len()], v.clone()));
        }
    }

    /// Restores what [`CrestSampler::export_state`] wrote, or what earlier versions wrote (the
    /// counters by position in `sampler.counters` and `sampler.floats`).
    pub fn import_state(&mut self, map: &crest_nn::TensorMap) -> Result<(), SamplerError> {
        let e = |e: crest_nn::CheckpointError| SamplerError::Checkpoint(e.to_string());
        let (c, f) = if map.contains_key("sampler.counters") {
            let f = resume::get_f64s(map, "sampler.floats").map_err(e)?;
            (resume::get_u64s(map, "sampler.counters", COUNTERS.len()).map_err(e)?, f)
        } else {
            let mut c = Vec::with_capacity(COUNTERS.len());
            for name in COUNTERS {
                c.push(resume::get_u64s(map, &format!("sampler.state.{name}"), 1).map_err(e)?[0]);
            }
            let mut f = Vec::with_capacity(FLOATS.len());
            for name in FLOATS {
                f.extend(resume::get_f64s(map, &format!("sampler.state.{name}")).map_err(e)?);
            }
            (c, f)
        };
        if f.len() != FLOATS.len() {
            return Err(SamplerError::Checkpoint("inconsistent".into()));
        }
        self.coresets = (0..c[0]).map(|k| Self::batch_import(map, &format!("sampler.coreset.{k}"))).collect::<Result<_, _>>()?;
        (self.prepared, self.last_refresh, self.next, self.refresh_len) = (c[1], c[2], c[3] as usize, c[4] as usize);
        (self.stats.refreshes, self.stats.adaptive_refreshes, self.stats.distinct_since_refresh) = (c[5], c[6], c[7]);
        (self.stats.selection_s, self.stats.mean_weight, self.stats.last_model_error, self.model.l0) = (f[0], f[1], f[2], f[3]);
        let sched = resume::get_u64s(map, "sampler.schedule", 2).map_err(e)?;
        (self.stats.check_interval, self.stats.next_num_sets) = (sched[0], sched[1]);
        let kappa = resume::get_f64s(map, "sampler.kappa").map_err(e)?;
        if kappa.len() != 2 {
            return Err(SamplerError::Checkpoint("inconsistent".into()));
        }
        self.stats.kappa = kappa[0];
        self.kappa0 = (!kappa[1].is_nan()).then_some(kappa[1]);
        self.used = resume::get_u64_vec(map, "sampler.used").map_err(e)?.into_iter().map(|i| i as usize).collect();
        let pairs: Vec<usize> = resume::get_u64_vec(map, "sampler.union_order").map_err(e)?.into_iter().map(|i| i as usize).collect();
        self.union_order = pairs.chunks_exact(2).map(|p| (p[0], p[1])).collect();
        self.model_batch = Self::batch_import(map, "sampler.model_batch")?;
        self.check_batch = Self::batch_import(map, "sampler.check_batch")?;
        let vec = |k: &str| {
            map.get(&format!("sampler.{k}"))
                .and_then(|t| t.f32s())
                .map(<[f32]>::to_vec)
                .ok_or_else(|| SamplerError::Checkpoint(format!("no `sampler.{k}`")))
        };
        (self.model_y, self.check_y) = (vec("model_y")?, vec("check_y")?);
        (self.model.theta0, self.model.g, self.model.c) = (vec("theta0")?, vec("g")?, vec("c")?);
        Ok(())
    }
}
