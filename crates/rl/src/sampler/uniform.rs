//! Uniform sampling with replacement.

use super::BatchSampler;
use crate::buffer::{Batch, ReplayBuffer};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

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
