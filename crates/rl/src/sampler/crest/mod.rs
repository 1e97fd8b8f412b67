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

//!
//! Files: this one is the path of a selection, top to bottom (the schedule in `prepare`, the
//! random sets, their embeddings, the selection and weights in `refresh`, the batches in
//! `sample`); `config.rs` the knobs; `adaptive.rs` the adaptive rule; `checkpoint.rs` the
//! resume state.

mod adaptive;
mod checkpoint;
mod config;

pub use config::*;

use super::crest_model::QuadraticModel;
use super::{BatchSampler, SamplerError, SamplerStats};
use crate::buffer::{Batch, ReplayBuffer};
use crate::{Agent, CoresetCritic};
use crest_coreset::SelectConfig;
use rand::Rng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use std::collections::HashSet;
use std::time::Instant;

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
    /// Buffers reused across refreshes and batches; no state lives here.
    scratch: Scratch,
    // The adaptive rule's model and check data.
    model: QuadraticModel,
    model_batch: Batch,
    model_y: Vec<f32>,
    check_batch: Batch,
    check_y: Vec<f32>,
    /// κ of the first loss model (`adapt_schedule`).
    kappa0: Option<f64>,
}

/// The sampler's reusable buffers: what a refresh or a batch writes before it reads, so that
/// nothing is allocated per update and a checkpoint need not hold any of it.
struct Scratch {
    /// The random sets' buffer indices, set after set.
    all: Vec<usize>,
    /// Their distinct indices, sorted.
    unique: Vec<usize>,
    /// Buffer index → row of `embeddings`.
    row_of: Vec<u32>,
    /// The distinct transitions, gathered to be embedded.
    embed_batch: Batch,
    /// One embedding row per distinct index.
    embeddings: Vec<f32>,
    /// One set's rows of `embeddings`, in set order.
    features: Vec<f32>,
    /// The selection's n × n buffers, kept across selections (same results as a fresh one).
    workspace: crest_coreset::Workspace,
    /// Buffer indices of a coreset (or of a union batch).
    picked: Vec<usize>,
    /// Weights of a union batch.
    union_w: Vec<f32>,
    /// Indices of fresh transitions mixed into a batch.
    extra: Vec<usize>,
    /// Those transitions.
    extra_batch: Batch,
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
            scratch: Scratch {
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
            },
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
        self.scratch.all.clear();
        self.scratch.all.extend((0..sets * size).map(|_| rng.random_range(0..buffer.len())));

        self.coresets.resize_with(sets, Batch::default);
        match self.select {
            None => {
                let w = if c.weights == WeightKind::Raw { size as f32 / k as f32 } else { 1.0 };
                for (s, coreset) in self.coresets.iter_mut().enumerate() {
                    buffer.gather(&self.scratch.all[s * size..s * size + k], coreset);
                    coreset.weight.fill(w);
                }
            }
            Some(select_cfg) => {
                // Embed each distinct index once (the sets overlap when the buffer is small).
                self.scratch.unique.clear();
                self.scratch.unique.extend_from_slice(&self.scratch.all);
                self.scratch.unique.sort_unstable();
                self.scratch.unique.dedup();
                self.scratch.row_of.clear();
                self.scratch.row_of.resize(buffer.len(), u32::MAX);
                for (r, &i) in self.scratch.unique.iter().enumerate() {
                    self.scratch.row_of[i] = r as u32;
                }
                buffer.gather(&self.scratch.unique, &mut self.scratch.embed_batch);
                let dim = agent.embed(&self.scratch.embed_batch, c.paper_embedding, &mut self.scratch.embeddings);
                for s in 0..sets {
                    let set = &self.scratch.all[s * size..(s + 1) * size];
                    self.scratch.features.clear();
                    for &i in set {
                        let r = self.scratch.row_of[i] as usize;
                        self.scratch.features.extend_from_slice(&self.scratch.embeddings[r * dim..(r + 1) * dim]);
                    }
                    let sel = self
                        .scratch
                        .workspace
                        .select(&self.scratch.features, size, dim, k, &select_cfg, rng)
                        .map_err(SamplerError::Selection)?;
                    self.scratch.picked.clear();
                    self.scratch.picked.extend(sel.indices.iter().map(|&p| set[p]));
                    buffer.gather(&self.scratch.picked, &mut self.coresets[s]);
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
                self.scratch.picked.clear();
                self.scratch.union_w.clear();
                for &(s, j) in &self.union_order[start..(start + k).min(n)] {
                    self.scratch.picked.push(self.coresets[s].index[j]);
                    self.scratch.union_w.push(self.coresets[s].weight[j]);
                }
                buffer.gather(&self.scratch.picked, batch);
                batch.weight.copy_from_slice(&self.scratch.union_w);
            }
        }
        // Optionally mix in transitions that arrived since the refresh, weight 1.
        let fresh = buffer.len().saturating_sub(self.refresh_len);
        if self.cfg.new_per_batch > 0 && fresh > 0 {
            self.scratch.extra.clear();
            self.scratch.extra.extend((0..self.cfg.new_per_batch).map(|_| self.refresh_len + rng.random_range(0..fresh)));
            buffer.gather(&self.scratch.extra, &mut self.scratch.extra_batch);
            append(batch, &self.scratch.extra_batch);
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
pub(super) fn append(batch: &mut Batch, extra: &Batch) {
    batch.size += extra.size;
    batch.obs.extend_from_slice(&extra.obs);
    batch.act.extend_from_slice(&extra.act);
    batch.rew.extend_from_slice(&extra.rew);
    batch.next_obs.extend_from_slice(&extra.next_obs);
    batch.done.extend_from_slice(&extra.done);
    batch.weight.extend_from_slice(&extra.weight);
    batch.index.extend_from_slice(&extra.index);
}
