//! CREST's adaptive re-selection (docs/coreset-selection.md#adaptive-re-selection): after each
//! selection a quadratic model of the critic's loss on the coresets, and every `check_every`
//! updates the check whether it still predicts the loss on the random sets.

use super::super::SamplerError;
use super::super::crest_model::{QuadraticModel, model_is_off};
use super::{CrestSampler, append};
use crate::CoresetCritic;
use crate::buffer::ReplayBuffer;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

impl CrestSampler {
    /// The adaptive rule's state after a selection: the check set (distinct indices of the random
    /// sets, weight 1), the coreset union with mean-one weights, their fixed TD targets, and the
    /// quadratic model of the coreset loss.
    pub(super) fn build_model(
        &mut self,
        buffer: &ReplayBuffer,
        agent: &mut dyn CoresetCritic,
        rng: &mut ChaCha8Rng,
    ) -> Result<(), SamplerError> {
        self.scratch.unique.clear();
        self.scratch.unique.extend_from_slice(&self.scratch.all);
        self.scratch.unique.sort_unstable();
        self.scratch.unique.dedup();
        let m = self.cfg.check_size;
        if m > 0 && m < self.scratch.unique.len() {
            self.scratch.unique.partial_shuffle(rng, m);
            self.scratch.unique.truncate(m);
        }
        buffer.gather(&self.scratch.unique, &mut self.check_batch);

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
    pub(super) fn model_is_off(&mut self, agent: &mut dyn CoresetCritic) -> Result<bool, SamplerError> {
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
