//! The CREST coreset sampler: DDPG-S's data summarization as a pluggable [`BatchSampler`].
//!
//! Every `refresh_every` updates (crest.md §1.4): draw `num_sets` random sets of `set_size`
//! buffer indices with replacement, embed them with the agent's per-sample last-layer
//! gradients ([`Agent::embed`], §1.3), select `coreset_size` elements per set by facility
//! location (`crest-coreset`), and snapshot each coreset's transitions with their cluster-count
//! weights. Each update then trains on one coreset (§1.5). Every unusual choice of the paper's
//! code is a knob whose default is the paper's value.

use crate::Agent;
use crate::buffer::{Batch, ReplayBuffer};
use crate::sampler::{BatchSampler, SamplerKind, SamplerStats};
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
    /// The batch sampler and, for `kind = "crest"`, the coreset recipe (defaults: the paper's code, crest.md §1.4–1.6).
    pub struct SamplerConfig {
        /// Sampler: uniform (batches of loop.batch_size) or crest (weighted coresets).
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
    }
}

impl SamplerConfig {
    /// The `crest-coreset` settings this config asks for.
    pub fn select_config(&self) -> SelectConfig {
        SelectConfig {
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
            selector: match self.selector {
                SelectorKind::MaxDiversity => Selector::MaxDiversity { start: DiversityStart::Random },
                _ => Selector::FacilityLocation,
            },
        }
    }

    /// Checks the values, naming the first bad key.
    pub fn validate(&self) -> Result<(), String> {
        if self.kind == SamplerKind::Uniform {
            return Ok(());
        }
        for (k, v) in [
            ("refresh_every", self.refresh_every as usize),
            ("num_sets", self.num_sets),
            ("set_size", self.set_size),
            ("coreset_size", self.coreset_size),
        ] {
            if v == 0 {
                return Err(format!("sampler.{k} must be positive"));
            }
        }
        if self.coreset_size > self.set_size {
            return Err(format!("sampler.coreset_size ({}) exceeds sampler.set_size ({})", self.coreset_size, self.set_size));
        }
        if !(self.epsilon > 0.0 && self.epsilon < 1.0) {
            return Err(format!("sampler.epsilon must lie in (0, 1), got {}", self.epsilon));
        }
        Ok(())
    }
}

/// The CREST sampler's state between refreshes.
pub struct CrestSampler {
    cfg: SamplerConfig,
    coresets: Vec<Batch>,
    prepared: u64,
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
    picked: Vec<usize>,
    union_w: Vec<f32>,
    extra: Vec<usize>,
    extra_batch: Batch,
}

impl CrestSampler {
    /// A sampler that selects at the first update and then every `refresh_every`.
    pub fn new(cfg: SamplerConfig) -> Self {
        Self {
            cfg,
            coresets: Vec::new(),
            prepared: 0,
            next: 0,
            union_order: Vec::new(),
            refresh_len: 0,
            used: HashSet::new(),
            stats: SamplerStats::default(),
            all: Vec::new(),
            unique: Vec::new(),
            row_of: Vec::new(),
            embed_batch: Batch::default(),
            embeddings: Vec::new(),
            features: Vec::new(),
            picked: Vec::new(),
            union_w: Vec::new(),
            extra: Vec::new(),
            extra_batch: Batch::default(),
        }
    }

    /// Draws the random sets, embeds them, selects and snapshots the coresets.
    fn refresh(&mut self, buffer: &ReplayBuffer, agent: &mut dyn Agent, rng: &mut ChaCha8Rng) -> Result<(), String> {
        let c = &self.cfg;
        let (sets, size, k) = (c.num_sets, c.set_size, c.coreset_size);
        // Random sets with replacement (np.random.randint in the paper's code).
        self.all.clear();
        self.all.extend((0..sets * size).map(|_| rng.random_range(0..buffer.len())));

        self.coresets.resize_with(sets, Batch::default);
        if c.selector == SelectorKind::Random {
            let w = if c.weights == WeightKind::Raw { size as f32 / k as f32 } else { 1.0 };
            for (s, coreset) in self.coresets.iter_mut().enumerate() {
                buffer.gather(&self.all[s * size..s * size + k], coreset);
                coreset.weight.fill(w);
            }
        } else {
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
            let dim = agent
                .embed(&self.embed_batch, c.paper_embedding, &mut self.embeddings)
                .ok_or("this algorithm has no gradient embeddings for the crest sampler")?;
            let select_cfg = c.select_config();
            for s in 0..sets {
                let set = &self.all[s * size..(s + 1) * size];
                self.features.clear();
                for &i in set {
                    let r = self.row_of[i] as usize;
                    self.features.extend_from_slice(&self.embeddings[r * dim..(r + 1) * dim]);
                }
                let sel =
                    crest_coreset::select(&self.features, size, dim, k, &select_cfg, rng).map_err(|e| format!("coreset selection: {e}"))?;
                self.picked.clear();
                self.picked.extend(sel.indices.iter().map(|&p| set[p]));
                buffer.gather(&self.picked, &mut self.coresets[s]);
                self.coresets[s].weight.copy_from_slice(&sel.weights);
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
        Ok(())
    }
}

impl BatchSampler for CrestSampler {
    fn prepare(&mut self, buffer: &ReplayBuffer, agent: &mut dyn Agent, rng: &mut ChaCha8Rng) -> Result<(), String> {
        // The paper's trigger: train calls 1, 1 + refresh_every, 1 + 2·refresh_every, …
        if self.prepared.is_multiple_of(self.cfg.refresh_every) {
            let t = Instant::now();
            self.refresh(buffer, agent, rng)?;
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
