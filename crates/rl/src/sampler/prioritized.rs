//! Prioritized experience replay — Schaul, Quan, Antonoglou and Silver, ICLR 2016,
//! <https://arxiv.org/abs/1511.05952>, the proportional variant (its §3.3 and Appendix B.2.1).
//!
//! - Priorities `p_i = (|δ_i| + ε)^α`, `δ_i` the TD error of transition `i` when it was last
//!   trained on; a new transition enters with the largest priority seen so far, so it is
//!   replayed at least once soon (Algorithm 1, line 6).
//! - A batch of `k` is drawn stratified: `[0, Σp)` is cut into `k` equal ranges and one value
//!   is drawn uniformly from each, then found in a sum tree (Appendix B.2.1).
//! - Importance weights `w_i = (N · P(i))^(−β) / max_j w_j`, `P(i) = p_i / Σp`, the maximum
//!   taken over the whole buffer (the smallest priority), as OpenAI Baselines does; β is
//!   annealed linearly from `per_beta0` to 1 over the run's updates (§3.4).
//! - After each update the batch's priorities are set from the TD errors the update computed,
//!   before its gradient step ([`crate::Agent::last_td_errors`]).

use super::{BatchSampler, SamplerError, SamplerStats};
use crate::Agent;
use crate::buffer::{Batch, ReplayBuffer};
use crest_nn::TensorMap;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// A complete binary tree over `n` leaves holding each subtree's sum and minimum, so that a
/// prefix-sum search, the total and the minimum each take O(log n) or O(1).
#[derive(Debug, Clone, Default)]
pub struct SumTree {
    leaves: usize,
    sum: Vec<f64>,
    min: Vec<f64>,
}

impl SumTree {
    /// A tree of `n` leaves, all zero (a zero leaf is never drawn and does not count in the minimum).
    pub fn new(n: usize) -> Self {
        let leaves = n.max(1).next_power_of_two();
        Self { leaves, sum: vec![0.0; 2 * leaves], min: vec![f64::INFINITY; 2 * leaves] }
    }

    /// Sets leaf `i` to `v > 0`.
    pub fn set(&mut self, i: usize, v: f64) {
        let mut node = i + self.leaves;
        self.sum[node] = v;
        self.min[node] = if v > 0.0 { v } else { f64::INFINITY };
        while node > 1 {
            node /= 2;
            self.sum[node] = self.sum[2 * node] + self.sum[2 * node + 1];
            self.min[node] = self.min[2 * node].min(self.min[2 * node + 1]);
        }
    }

    /// Leaf `i`'s value.
    pub fn get(&self, i: usize) -> f64 {
        self.sum[i + self.leaves]
    }

    /// The sum of all leaves.
    pub fn total(&self) -> f64 {
        self.sum[1]
    }

    /// The smallest positive leaf (infinite when none is positive).
    pub fn min(&self) -> f64 {
        self.min[1]
    }

    /// The leaf `i` with `Σ_{j<i} v_j ≤ u < Σ_{j≤i} v_j`, for `0 ≤ u < total()`; rounding can
    /// only move it onto a positive neighbour, never onto a zero leaf past the last positive one.
    pub fn find(&self, mut u: f64) -> usize {
        let mut node = 1;
        while node < self.leaves {
            let left = 2 * node;
            if u < self.sum[left] || self.sum[left + 1] <= 0.0 {
                node = left;
            } else {
                u -= self.sum[left];
                node = left + 1;
            }
        }
        node - self.leaves
    }
}

/// What prioritized replay divides its importance weights by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PerWeightNorm {
    /// The largest weight any transition of the buffer could get (its smallest priority), as
    /// OpenAI Baselines reads Schaul et al.'s `max_i w_i`.
    #[default]
    Buffer,
    /// The largest weight in the batch, so every batch has a weight of exactly 1 (the other
    /// common reading, e.g. Dopamine's `1 / max` over the sampled batch).
    Batch,
}

/// The proportional prioritized sampler.
#[derive(Debug, Clone)]
pub struct Prioritized {
    alpha: f64,
    beta0: f64,
    eps: f64,
    /// Updates over which β goes from `beta0` to 1.
    beta_updates: u64,
    tree: SumTree,
    /// The largest `|δ| + ε` seen so far (before the exponent α).
    max_priority: f64,
    /// Transitions pushed into the buffer that already have a priority.
    synced: u64,
    /// Batches drawn so far (β's clock).
    drawn: u64,
    norm: PerWeightNorm,
    index: Vec<usize>,
    stats: SamplerStats,
}

impl Prioritized {
    /// A sampler with exponents `alpha` and `beta0`, priority offset `eps`, annealing β to 1 over `beta_updates` updates.
    pub fn new(alpha: f64, beta0: f64, eps: f64, beta_updates: u64) -> Self {
        Self {
            alpha,
            beta0,
            eps,
            beta_updates: beta_updates.max(1),
            tree: SumTree::default(),
            max_priority: 1.0,
            synced: 0,
            drawn: 0,
            norm: PerWeightNorm::Buffer,
            index: Vec::new(),
            stats: SamplerStats::default(),
        }
    }

    /// The same sampler with its weights normalised as `norm` says.
    pub fn with_weight_norm(self, norm: PerWeightNorm) -> Self {
        Self { norm, ..self }
    }

    /// β at the current batch: `beta0 + (1 − beta0) · min(1, drawn / beta_updates)`.
    pub fn beta(&self) -> f64 {
        self.beta0 + (1.0 - self.beta0) * (self.drawn as f64 / self.beta_updates as f64).min(1.0)
    }

    /// Gives every transition pushed since the last call the largest priority so far.
    fn sync(&mut self, buffer: &ReplayBuffer) {
        if self.tree.leaves < buffer.capacity() {
            // Grown once: on the first call, or after `import` sized the tree to what was saved.
            let old = std::mem::replace(&mut self.tree, SumTree::new(buffer.capacity()));
            for i in (0..old.leaves).filter(|&i| old.get(i) > 0.0) {
                self.tree.set(i, old.get(i));
            }
        }
        let cap = buffer.capacity() as u64;
        let fresh = buffer.pushed().saturating_sub(self.synced).min(cap);
        let p = self.max_priority.powf(self.alpha);
        for k in 0..fresh {
            // The k-th newest transition's slot, counting back from the write head.
            let slot = (buffer.head() as u64 + cap - 1 - k) % cap;
            self.tree.set(slot as usize, p);
        }
        self.synced = buffer.pushed();
    }
}

impl BatchSampler for Prioritized {
    fn prepare(&mut self, buffer: &ReplayBuffer, _agent: &mut dyn Agent, _rng: &mut ChaCha8Rng) -> Result<(), SamplerError> {
        self.sync(buffer);
        Ok(())
    }

    fn sample(&mut self, buffer: &ReplayBuffer, batch_size: usize, rng: &mut ChaCha8Rng, batch: &mut Batch) {
        self.sync(buffer);
        let (total, n) = (self.tree.total(), buffer.len());
        let segment = total / batch_size as f64;
        self.index.clear();
        for k in 0..batch_size {
            let u = (k as f64 + rng.random::<f64>()) * segment;
            self.index.push(self.tree.find(u.min(total * (1.0 - f64::EPSILON))).min(n - 1));
        }
        buffer.gather(&self.index, batch);
        let beta = self.beta();
        // w_i / max_j w_j = (P(i) / P_min)^(−β); P_min is the smallest priority in the buffer
        // (`Buffer`) or in the batch (`Batch`).
        let p_min = match self.norm {
            PerWeightNorm::Buffer => self.tree.min(),
            PerWeightNorm::Batch => self.index.iter().map(|&i| self.tree.get(i)).filter(|&v| v > 0.0).fold(f64::INFINITY, f64::min),
        };
        for (w, &i) in batch.weight.iter_mut().zip(&self.index) {
            *w = (self.tree.get(i) / p_min).powf(-beta) as f32;
        }
        self.drawn += 1;
        self.stats.mean_weight = batch.weight.iter().map(|&w| w as f64).sum::<f64>() / batch_size as f64;
    }

    fn after_update(&mut self, batch: &Batch, td_errors: Option<&[f32]>) {
        let Some(td) = td_errors else { return };
        for (&i, &d) in batch.index.iter().zip(td) {
            let p = d.abs() as f64 + self.eps;
            self.max_priority = self.max_priority.max(p);
            self.tree.set(i, p.powf(self.alpha));
        }
    }

    fn stats(&self) -> Option<SamplerStats> {
        Some(self.stats)
    }

    fn export(&self, map: &mut TensorMap) {
        let n = (self.synced as usize).min(self.tree.leaves);
        let leaves: Vec<f64> = (0..n).map(|i| self.tree.get(i)).collect();
        crate::resume::put_f64s(map, "sampler.per.priorities", &leaves);
        crate::resume::put_f64s(map, "sampler.per.max_priority", &[self.max_priority]);
        crate::resume::put_u64s(map, "sampler.per.counters", &[self.synced, self.drawn]);
    }

    fn import(&mut self, map: &TensorMap) -> Result<(), SamplerError> {
        let bad = |e: crest_nn::CheckpointError| SamplerError::Checkpoint(e.to_string());
        let leaves = crate::resume::get_f64s(map, "sampler.per.priorities").map_err(bad)?;
        let max = crate::resume::get_f64s(map, "sampler.per.max_priority").map_err(bad)?;
        let c = crate::resume::get_u64s(map, "sampler.per.counters", 2).map_err(bad)?;
        if max.len() != 1 || leaves.iter().chain(&max).any(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(SamplerError::Checkpoint("prioritized replay priorities must be finite and non-negative".into()));
        }
        self.tree = SumTree::new(leaves.len());
        for (i, &v) in leaves.iter().enumerate() {
            self.tree.set(i, v);
        }
        (self.max_priority, self.synced, self.drawn) = (max[0], c[0], c[1]);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// Schaul et al. 2016, Appendix B.2.1: a leaf is found with probability `v_i / Σv`;
    /// 10⁵ stratified-free draws stay within 4 standard errors of it.
    #[test]
    fn sum_tree_draws_leaves_in_proportion_to_their_values() {
        let values = [0.5, 0.0, 2.0, 1.0, 0.25, 4.0, 0.0];
        let mut t = SumTree::new(values.len());
        for (i, &v) in values.iter().enumerate() {
            t.set(i, v);
        }
        assert_eq!(t.total(), 7.75);
        assert_eq!(t.min(), 0.25);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let draws = 100_000;
        let mut count = [0usize; 7];
        for _ in 0..draws {
            count[t.find(rng.random::<f64>() * t.total())] += 1;
        }
        for (i, &v) in values.iter().enumerate() {
            let p = v / 7.75;
            let se = (p * (1.0 - p) / draws as f64).sqrt();
            let f = count[i] as f64 / draws as f64;
            assert!((f - p).abs() <= 4.0 * se + 1e-12, "leaf {i}: frequency {f}, expected {p} ± {se}");
        }
        assert_eq!((count[1], count[6]), (0, 0), "zero leaves are never drawn");
        // Prefix boundaries by hand: [0, 0.5) → 0, [0.5, 2.5) → 2, [2.5, 3.5) → 3, …
        assert_eq!([t.find(0.0), t.find(0.49), t.find(0.5), t.find(2.49), t.find(2.5), t.find(3.6), t.find(7.7)], [0, 0, 2, 2, 3, 4, 5]);
    }

    fn push(buffer: &mut ReplayBuffer, n: usize) {
        for k in 0..n {
            let x = buffer.pushed() as f32 + k as f32;
            buffer.push(&[x], &[0.0], 0.0, &[x], false);
        }
    }

    /// Algorithm 1, line 6: a new transition enters with the largest priority so far, also
    /// after the buffer wraps onto old slots; priorities follow |δ| + ε to the power α; and a
    /// sampler saved and restored mid-run draws exactly what the uninterrupted one draws.
    #[test]
    fn new_transitions_get_the_max_priority_and_a_restored_sampler_draws_the_same() {
        let mut buffer = ReplayBuffer::new(100, 1, 1);
        let mut per = Prioritized::new(0.5, 0.4, 0.01, 1_000);
        push(&mut buffer, 60);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut batch = Batch::default();
        per.sample(&buffer, 8, &mut rng, &mut batch);
        assert!(batch.index.iter().all(|&i| i < 60) && batch.weight.iter().all(|&w| w == 1.0), "equal priorities: weight 1");
        // δ = 3 for the batch: p = (3 + 0.01)^0.5; the rest keep the initial max priority 1.
        per.after_update(&batch, Some(&[3.0; 8]));
        let p = 3.01f64.sqrt();
        assert!(batch.index.iter().all(|&i| (per.tree.get(i) - p).abs() < 1e-12));
        assert_eq!(per.max_priority, 3.01);
        // 50 more wrap the buffer: slots 60–99 and 0–9 get the new maximum, 3.01^0.5.
        push(&mut buffer, 50);
        per.sync(&buffer);
        assert!((60..100).chain(0..10).all(|i| (per.tree.get(i) - p).abs() < 1e-12));
        assert_eq!(per.synced, 110);

        // Saved while the buffer is far from full (the saved tree is smaller than the buffer).
        let mut buffer = ReplayBuffer::new(1000, 1, 1);
        let mut per = Prioritized::new(0.5, 0.4, 0.01, 1_000);
        push(&mut buffer, 110);
        per.sample(&buffer, 8, &mut rng, &mut batch);
        per.after_update(&batch, Some(&[3.0, 0.5, 0.0, 1.0, 2.0, 0.1, 0.2, 4.0]));
        let mut saved = TensorMap::new();
        per.export(&mut saved);
        let mut restored = Prioritized::new(0.5, 0.4, 0.01, 1_000);
        restored.import(&saved).unwrap();
        push(&mut buffer, 5);
        let (mut a, mut b) = (ChaCha8Rng::seed_from_u64(9), ChaCha8Rng::seed_from_u64(9));
        let (mut ba, mut bb) = (Batch::default(), Batch::default());
        for round in 0..20 {
            per.sample(&buffer, 16, &mut a, &mut ba);
            restored.sample(&buffer, 16, &mut b, &mut bb);
            assert_eq!((&ba.index, &ba.weight), (&bb.index, &bb.weight), "round {round}");
            let td: Vec<f32> = (0..16).map(|k| (k + round) as f32 * 0.1).collect();
            per.after_update(&ba, Some(&td));
            restored.after_update(&bb, Some(&td));
        }
        assert!(ba.weight.iter().any(|&w| w < 1.0), "unequal priorities give weights below 1");

        // Normalised by the batch, the batch's smallest priority has weight exactly 1 and the
        // others (p_i / p_min,batch)^(−β).
        let mut per = Prioritized::new(0.5, 0.4, 0.01, 1_000).with_weight_norm(PerWeightNorm::Batch);
        per.sample(&buffer, 16, &mut a, &mut ba);
        per.after_update(&ba, Some(&(0..16).map(|k| k as f32).collect::<Vec<_>>()));
        let beta = per.beta();
        per.sample(&buffer, 16, &mut a, &mut ba);
        let p_min = ba.index.iter().map(|&i| per.tree.get(i)).fold(f64::INFINITY, f64::min);
        assert!(ba.weight.contains(&1.0) && ba.weight.iter().all(|&w| w <= 1.0));
        for (&i, &w) in ba.index.iter().zip(&ba.weight) {
            assert!((w as f64 - (per.tree.get(i) / p_min).powf(-beta)).abs() < 1e-6, "weight of {i}");
        }
    }
}
