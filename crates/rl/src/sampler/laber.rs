//! Large Batch Experience Replay — Lahire, Geist and Rachelson, ICML 2022,
//! <https://arxiv.org/abs/2110.01528>, Algorithm 1.
//!
//! Before every update: draw a large batch of `laber_batch_mul × loop.batch_size` transitions
//! uniformly; score each with the surrogate priority `p_i = |δ_i| + ε`, the critic's TD error
//! under the current networks (the paper's stand-in for the per-sample gradient norm); draw the
//! mini-batch of `loop.batch_size` from the large batch with replacement, with probability
//! `p_i / Σp`; weight each drawn sample
//! - `mean` (LaBER-mean, the paper's recommended variant): `w_i = p̄ / p_i`, `p̄` the large
//!   batch's mean priority, which makes the weighted mini-batch gradient an unbiased estimate of
//!   the large batch's mean gradient;
//! - `max` (LaBER-max): `w_i = (1/p_i) / max_j (1/p_j)` over the drawn samples, as PER normalises.
//!
//! ε = 1e-6 follows the paper's reference implementation (cpprb's `LaBER`).

use super::{BatchSampler, SamplerError, SamplerStats};
use crate::Agent;
use crate::buffer::{Batch, ReplayBuffer};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// How LaBER weights the down-sampled batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LaberWeights {
    /// LaBER-mean: `w_i = mean(p) / p_i` over the large batch.
    Mean,
    /// LaBER-max: `w_i = (1/p_i) / max_j (1/p_j)` over the drawn samples.
    Max,
}

/// The offset that keeps every surrogate priority positive.
pub const LABER_EPS: f64 = 1e-6;

/// The LaBER sampler: its large-batch factor, weighting, and scratch reused across updates.
#[derive(Debug, Clone)]
pub struct Laber {
    mul: usize,
    weights: LaberWeights,
    batch_size: usize,
    large: Batch,
    td: Vec<f32>,
    cumulative: Vec<f64>,
    picked: Vec<usize>,
    index: Vec<usize>,
    weight: Vec<f32>,
    stats: SamplerStats,
}

impl Laber {
    /// Mini-batches of `batch_size` drawn from large batches of `mul × batch_size`.
    pub fn new(mul: usize, weights: LaberWeights, batch_size: usize) -> Self {
        Self {
            mul,
            weights,
            batch_size,
            large: Batch::default(),
            td: Vec::new(),
            cumulative: Vec::new(),
            picked: Vec::new(),
            index: Vec::new(),
            weight: Vec::new(),
            stats: SamplerStats::default(),
        }
    }

    /// Draws `self.batch_size` positions of the large batch in proportion to `p_i = |δ_i| + ε`
    /// and their weights, from the TD errors in `self.td`.
    fn down_sample(&mut self, rng: &mut ChaCha8Rng) {
        self.cumulative.clear();
        let mut total = 0.0f64;
        for &d in &self.td {
            total += d.abs() as f64 + LABER_EPS;
            self.cumulative.push(total);
        }
        let mean = total / self.td.len() as f64;
        self.picked.clear();
        for _ in 0..self.batch_size {
            let u = rng.random::<f64>() * total;
            let j = self.cumulative.partition_point(|&c| c <= u).min(self.td.len() - 1);
            self.picked.push(j);
        }
        let p = |j: usize| self.td[j].abs() as f64 + LABER_EPS;
        self.weight.clear();
        match self.weights {
            LaberWeights::Mean => self.weight.extend(self.picked.iter().map(|&j| (mean / p(j)) as f32)),
            LaberWeights::Max => {
                let max_inv = self.picked.iter().map(|&j| 1.0 / p(j)).fold(0.0f64, f64::max);
                self.weight.extend(self.picked.iter().map(|&j| (1.0 / p(j) / max_inv) as f32));
            }
        }
    }
}

impl BatchSampler for Laber {
    fn prepare(&mut self, buffer: &ReplayBuffer, agent: &mut dyn Agent, rng: &mut ChaCha8Rng) -> Result<(), SamplerError> {
        let t = Instant::now();
        let critic = agent.coreset().ok_or(SamplerError::NoCritic)?;
        self.index.clear();
        self.index.extend((0..self.mul * self.batch_size).map(|_| rng.random_range(0..buffer.len())));
        buffer.gather(&self.index, &mut self.large);
        critic.td_errors(&self.large, &mut self.td);
        self.down_sample(rng);
        self.stats.selection_s += t.elapsed().as_secs_f64();
        Ok(())
    }

    fn sample(&mut self, buffer: &ReplayBuffer, _batch_size: usize, _rng: &mut ChaCha8Rng, batch: &mut Batch) {
        assert!(!self.picked.is_empty(), "prepare() must run before sample()");
        self.index.clear();
        self.index.extend(self.picked.iter().map(|&j| self.large.index[j]));
        buffer.gather(&self.index, batch);
        batch.weight.copy_from_slice(&self.weight);
        self.stats.mean_weight = self.weight.iter().map(|&w| w as f64).sum::<f64>() / self.weight.len() as f64;
    }

    fn stats(&self) -> Option<SamplerStats> {
        Some(self.stats)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// Lahire et al. 2022, Algorithm 1 by hand: four TD errors, priorities |δ| + ε, LaBER-mean
    /// weights p̄/p_i and LaBER-max weights (1/p_i)/max(1/p_j); 10⁵ draws follow p_i/Σp.
    #[test]
    fn down_sampling_follows_the_priorities_and_weights_by_hand() {
        let mut l = Laber::new(4, LaberWeights::Mean, 100_000);
        l.td = vec![1.0, -3.0, 0.25, 0.5];
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        l.down_sample(&mut rng);
        let p = [1.0 + LABER_EPS, 3.0 + LABER_EPS, 0.25 + LABER_EPS, 0.5 + LABER_EPS];
        let total: f64 = p.iter().sum();
        let mut count = [0usize; 4];
        for &j in &l.picked {
            count[j] += 1;
        }
        for j in 0..4 {
            let (q, f) = (p[j] / total, count[j] as f64 / 1e5);
            assert!((f - q).abs() <= 4.0 * (q * (1.0 - q) / 1e5).sqrt() + 1e-9, "position {j}: {f} against {q}");
        }
        let mean = total / 4.0;
        for (&j, &w) in l.picked.iter().zip(&l.weight) {
            assert!((w as f64 - mean / p[j]).abs() < 1e-6 * (mean / p[j]), "mean weight of {j}");
        }
        // The weighted mean of any per-position value is unbiased for its plain mean.
        let g = [2.0, -1.0, 5.0, 4.0];
        let est: f64 = l.picked.iter().zip(&l.weight).map(|(&j, &w)| w as f64 * g[j]).sum::<f64>() / 1e5;
        assert!((est - 2.5).abs() < 0.08, "unbiased estimate {est} of 2.5");

        let mut l = Laber::new(4, LaberWeights::Max, 8);
        l.td = vec![1.0, -3.0, 0.25, 0.5];
        l.down_sample(&mut rng);
        let max_inv = l.picked.iter().map(|&j| 1.0 / p[j]).fold(0.0, f64::max);
        for (&j, &w) in l.picked.iter().zip(&l.weight) {
            assert!((w as f64 - (1.0 / p[j]) / max_inv).abs() < 1e-6);
        }
        assert!(l.weight.contains(&1.0));
    }

    /// The loop's path: `prepare` scores a uniform large batch of mul × batch with the agent's
    /// own TD errors, `sample` hands over the drawn transitions of the buffer with their weights.
    #[test]
    fn prepare_scores_the_large_batch_with_the_critics_td_errors() {
        use crate::algo::{Ddpg, DdpgConfig};
        let mut rng = crate::rng_stream(0, 0);
        let cfg = DdpgConfig { hidden: vec![8, 8], ..DdpgConfig::default() };
        let mut agent = Ddpg::new(cfg, 3, &crest_env::BoxSpace::uniform(1, -1.0, 1.0), &mut rng);
        let mut buffer = ReplayBuffer::new(500, 3, 1);
        for k in 0..300 {
            let x = [k as f32 / 300.0, (k % 7) as f32 - 3.0, (k % 3) as f32];
            buffer.push(&x, &[((k % 5) as f32 - 2.0) / 2.0], (k % 11) as f32 - 5.0, &x, k % 50 == 0);
        }
        let mut l = Laber::new(4, LaberWeights::Mean, 16);
        let mut srng = ChaCha8Rng::seed_from_u64(5);
        l.prepare(&buffer, &mut agent, &mut srng).unwrap();
        assert_eq!((l.large.size, l.td.len(), l.picked.len()), (64, 64, 16));
        let mut td = Vec::new();
        agent.coreset().unwrap().td_errors(&l.large, &mut td);
        assert_eq!(td, l.td, "the scores are the critic's TD errors on the large batch");
        let mean = td.iter().map(|d| d.abs() as f64 + LABER_EPS).sum::<f64>() / 64.0;
        let mut batch = Batch::default();
        l.sample(&buffer, 16, &mut srng, &mut batch);
        let mut expect = Batch::default();
        buffer.gather(&l.index, &mut expect);
        for (k, &j) in l.picked.iter().enumerate() {
            assert_eq!(batch.index[k], l.large.index[j]);
            assert_eq!(batch.obs[3 * k..3 * k + 3], expect.obs[3 * k..3 * k + 3]);
            let w = mean / (td[j].abs() as f64 + LABER_EPS);
            assert!((batch.weight[k] as f64 - w).abs() < 1e-5 * w, "weight {k}");
        }
        assert!(l.stats.selection_s > 0.0);
    }
}
