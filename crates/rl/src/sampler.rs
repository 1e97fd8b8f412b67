//! Batch samplers: how the off-policy loop draws a training batch from the replay buffer.
//!
//! A sampler fills a [`Batch`], weights included, so that the coreset variant of any
//! off-policy algorithm differs from the original by the sampler alone.

use crate::buffer::{Batch, ReplayBuffer};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Draws training batches.
pub trait BatchSampler {
    /// Fills `batch` with `batch_size` transitions from `buffer`.
    fn sample(&mut self, buffer: &ReplayBuffer, batch_size: usize, rng: &mut ChaCha8Rng, batch: &mut Batch);
}

/// Uniform sampling with replacement, every weight 1 (SB3's and CleanRL's default).
#[derive(Debug, Clone, Default)]
pub struct Uniform {
    index: Vec<usize>,
}

impl BatchSampler for Uniform {
    fn sample(&mut self, buffer: &ReplayBuffer, batch_size: usize, rng: &mut ChaCha8Rng, batch: &mut Batch) {
        self.index.clear();
        self.index.extend((0..batch_size).map(|_| rng.random_range(0..buffer.len())));
        buffer.gather(&self.index, batch);
    }
}
