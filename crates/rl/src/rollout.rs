//! On-policy rollout storage, GAE(λ), and running observation statistics.
//!
//! A [`RolloutBuffer`] holds `n_steps × n_envs` transitions, time-major (row `t·n_envs + i` is
//! env `i` at step `t`), as SB3's `RolloutBuffer` and CleanRL's `(num_steps, num_envs)` arrays.
//! [`compute_gae`] turns rewards and values into advantages and returns:
//!
//! `δ_t = r_t + γ·b_t + γ·(1 − done_t)·V(s_{t+1}) − V(s_t)`, `A_t = δ_t + γλ·(1 − done_t)·A_{t+1}`,
//! `R_t = A_t + V(s_t)`,
//!
//! where `done_t` marks that the episode ended at step `t` (terminated or truncated) and `b_t`
//! is the value of the final observation when the episode was truncated (0 otherwise): SB3's
//! `rewards[t] += γ·V(terminal_observation)` for time-outs. A terminated episode is never
//! bootstrapped. After the last step, `V(s_{T})` is the value of the observation the next
//! rollout starts from.

use crest_nn::{CheckpointError, Tensor, TensorMap, checkpoint};

/// `n_steps × n_envs` transitions of the current policy, plus GAE's outputs.
#[derive(Debug, Clone, Default)]
pub struct RolloutBuffer {
    /// Steps per env per rollout.
    pub n_steps: usize,
    /// Parallel envs.
    pub n_envs: usize,
    /// Observation length.
    pub obs_dim: usize,
    /// Action length.
    pub act_dim: usize,
    /// Observations the actions were taken in (normalised when normalisation is on) `[T·N × obs_dim]`.
    pub obs: Vec<f32>,
    /// Sampled actions, before clipping to the action box `[T·N × act_dim]`.
    pub actions: Vec<f32>,
    /// Log-probability of each action under the policy that sampled it `[T·N]`.
    pub log_probs: Vec<f32>,
    /// Value estimates `V(s_t)` at collection time `[T·N]`.
    pub values: Vec<f32>,
    /// Rewards `[T·N]`.
    pub rewards: Vec<f32>,
    /// 1.0 where the episode ended at this step (terminated or truncated), else 0.0 `[T·N]`.
    pub dones: Vec<f32>,
    /// `V(final_obs)` where the episode was truncated at this step, else 0.0 `[T·N]`.
    pub bootstrap: Vec<f32>,
    /// GAE(λ) advantages, written by [`RolloutBuffer::compute_gae`] `[T·N]`.
    pub advantages: Vec<f32>,
    /// Value targets `A_t + V(s_t)`, written by [`RolloutBuffer::compute_gae`] `[T·N]`.
    pub returns: Vec<f32>,
    len: usize,
}

impl RolloutBuffer {
    /// An empty buffer for `n_steps` steps of `n_envs` envs.
    pub fn new(n_steps: usize, n_envs: usize, obs_dim: usize, act_dim: usize) -> Self {
        let rows = n_steps * n_envs;
        Self {
            n_steps,
            n_envs,
            obs_dim,
            act_dim,
            obs: vec![0.0; rows * obs_dim],
            actions: vec![0.0; rows * act_dim],
            log_probs: vec![0.0; rows],
            values: vec![0.0; rows],
            rewards: vec![0.0; rows],
            dones: vec![0.0; rows],
            bootstrap: vec![0.0; rows],
            advantages: vec![0.0; rows],
            returns: vec![0.0; rows],
            len: 0,
        }
    }

    /// Steps stored so far (each step holds one row per env).
    pub fn steps(&self) -> usize {
        self.len
    }
    /// Rows stored so far (`steps · n_envs`).
    pub fn rows(&self) -> usize {
        self.len * self.n_envs
    }
    /// Whether all `n_steps` steps are stored.
    pub fn is_full(&self) -> bool {
        self.len >= self.n_steps
    }
    /// Forgets the stored steps (the arrays are kept and overwritten).
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// The slot of the next step, to be filled by the caller: returns its step index, or `None` when full.
    ///
    /// The caller writes rows `t·n_envs .. (t+1)·n_envs` of every array; `bootstrap` and `dones`
    /// are reset to 0 here.
    pub fn next_step(&mut self) -> Option<usize> {
        if self.is_full() {
            return None;
        }
        let t = self.len;
        let (lo, hi) = (t * self.n_envs, (t + 1) * self.n_envs);
        self.dones[lo..hi].fill(0.0);
        self.bootstrap[lo..hi].fill(0.0);
        self.len += 1;
        Some(t)
    }

    /// Fills `advantages` and `returns` of the stored steps by GAE(λ); `last_values` `[n_envs]` is
    /// `V` of the observations after the last stored step.
    pub fn compute_gae(&mut self, last_values: &[f32], gamma: f32, lambda: f32) {
        let rows = self.rows();
        compute_gae(
            &self.rewards[..rows],
            &self.values[..rows],
            &self.dones[..rows],
            &self.bootstrap[..rows],
            last_values,
            gamma,
            lambda,
            &mut self.advantages[..rows],
            &mut self.returns[..rows],
        );
    }
}

/// GAE(λ) over time-major `[T × n_envs]` arrays (see the module docs), `n_envs = last_values.len()`.
///
/// Writes `advantages` and `returns` (both `[T × n_envs]`). Inputs of mismatched lengths
/// leave the outputs untouched beyond the shortest complete step.
#[allow(clippy::too_many_arguments)]
pub fn compute_gae(
    rewards: &[f32],
    values: &[f32],
    dones: &[f32],
    bootstrap: &[f32],
    last_values: &[f32],
    gamma: f32,
    lambda: f32,
    advantages: &mut [f32],
    returns: &mut [f32],
) {
    let n = last_values.len();
    if n == 0 {
        return;
    }
    let len = [rewards.len(), values.len(), dones.len(), bootstrap.len(), advantages.len(), returns.len()].into_iter().min().unwrap_or(0);
    let steps = len / n;
    for (i, &last) in last_values.iter().enumerate() {
        let mut next_value = last;
        let mut next_adv = 0.0f32;
        for t in (0..steps).rev() {
            let k = t * n + i;
            let not_done = 1.0 - dones[k];
            let delta = rewards[k] + gamma * bootstrap[k] + gamma * not_done * next_value - values[k];
            next_adv = delta + gamma * lambda * not_done * next_adv;
            advantages[k] = next_adv;
            returns[k] = next_adv + values[k];
            next_value = values[k];
        }
    }
}

/// Fraction of the variance of `returns` that `values` explain, `1 − Var(R − V)/Var(R)`
/// (SB3's `explained_variance`; NaN when the returns are constant).
pub fn explained_variance(values: &[f32], returns: &[f32]) -> f32 {
    let var = |it: &mut dyn Iterator<Item = f64>| {
        let v: Vec<f64> = it.collect();
        let n = v.len().max(1) as f64;
        let m = v.iter().sum::<f64>() / n;
        v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n
    };
    let var_r = var(&mut returns.iter().map(|&r| r as f64));
    let var_e = var(&mut returns.iter().zip(values).map(|(&r, &v)| (r - v) as f64));
    if var_r == 0.0 { f32::NAN } else { (1.0 - var_e / var_r) as f32 }
}

/// Added to the variance under the square root when normalising (SB3's `epsilon`).
pub const RMS_EPSILON: f64 = 1e-8;

/// Running mean and variance of vectors, as SB3's `RunningMeanStd` (Chan et al.'s parallel update).
#[derive(Debug, Clone, PartialEq)]
pub struct RunningMeanStd {
    /// Mean per coordinate.
    pub mean: Vec<f64>,
    /// Population variance per coordinate.
    pub var: Vec<f64>,
    /// Samples seen (starts at 1e-4, as SB3).
    pub count: f64,
}

impl RunningMeanStd {
    /// Statistics of `dim` coordinates: mean 0, variance 1, count 1e-4.
    pub fn new(dim: usize) -> Self {
        Self { mean: vec![0.0; dim], var: vec![1.0; dim], count: 1e-4 }
    }

    /// Adds `n` rows of `x` `[n × dim]`.
    pub fn update(&mut self, x: &[f32], n: usize) {
        let d = self.mean.len();
        if n == 0 || d == 0 || x.len() < n * d {
            return;
        }
        let nb = n as f64;
        for j in 0..d {
            let m = x.chunks_exact(d).take(n).map(|r| r[j] as f64).sum::<f64>() / nb;
            let v = x.chunks_exact(d).take(n).map(|r| (r[j] as f64 - m).powi(2)).sum::<f64>() / nb;
            let delta = m - self.mean[j];
            let tot = self.count + nb;
            self.mean[j] += delta * nb / tot;
            let m2 = self.var[j] * self.count + v * nb + delta * delta * self.count * nb / tot;
            self.var[j] = m2 / tot;
        }
        self.count += nb;
    }

    /// Writes `clip((x − mean)/√(var + 1e-8), −clip, clip)` of `x` into `out` (same length).
    pub fn normalize(&self, x: &[f32], clip: f32, out: &mut [f32]) {
        let d = self.mean.len().max(1);
        for (orow, xrow) in out.chunks_mut(d).zip(x.chunks(d)) {
            for (j, (o, &v)) in orow.iter_mut().zip(xrow).enumerate() {
                let z = ((v as f64 - self.mean[j]) / (self.var[j] + RMS_EPSILON).sqrt()) as f32;
                *o = z.clamp(-clip, clip);
            }
        }
    }

    /// Adds `<prefix>.mean`, `<prefix>.var`, `<prefix>.count` (f32, as SB3 users expect) and
    /// their exact f64 bits under `<prefix>.f64` (so a resumed run normalises identically).
    pub fn export(&self, prefix: &str, map: &mut TensorMap) {
        let d = self.mean.len();
        map.insert(format!("{prefix}.mean"), Tensor::f32(vec![d], self.mean.iter().map(|&v| v as f32).collect()));
        map.insert(format!("{prefix}.var"), Tensor::f32(vec![d], self.var.iter().map(|&v| v as f32).collect()));
        map.insert(format!("{prefix}.count"), Tensor::f32(vec![1], vec![self.count as f32]));
        let exact: Vec<f64> = self.mean.iter().chain(&self.var).copied().chain([self.count]).collect();
        crate::resume::put_f64s(map, &format!("{prefix}.f64"), &exact);
    }

    /// Loads what [`RunningMeanStd::export`] wrote (the exact f64 values when present).
    pub fn import(&mut self, prefix: &str, map: &TensorMap) -> Result<(), CheckpointError> {
        let d = self.mean.len();
        self.mean = checkpoint::take(map, &format!("{prefix}.mean"), &[d])?.into_iter().map(f64::from).collect();
        self.var = checkpoint::take(map, &format!("{prefix}.var"), &[d])?.into_iter().map(f64::from).collect();
        self.count = checkpoint::take(map, &format!("{prefix}.count"), &[1])?[0] as f64;
        let key = format!("{prefix}.f64");
        if map.contains_key(&key) {
            let exact = crate::resume::get_f64s(map, &key)?;
            if exact.len() != 2 * d + 1 {
                return Err(CheckpointError::Corrupt(format!("`{key}` holds {} values, expected {}", exact.len(), 2 * d + 1)));
            }
            self.mean.copy_from_slice(&exact[..d]);
            self.var.copy_from_slice(&exact[d..2 * d]);
            self.count = exact[2 * d];
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &[f32], b: &[f64]) {
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(b) {
            assert!((*x as f64 - y).abs() < 1e-5, "{a:?} vs {b:?}");
        }
    }

    /// Two envs, three steps. Env 0: the episode is truncated at t=1 (final-obs value 2.0), then
    /// continues; env 1: terminated at t=0, then runs to the end. Golden numbers from this
    /// pure-Python reference (SB3's loop, with the time-out bootstrap folded into the reward):
    ///
    /// ```python
    /// g, lam = 0.9, 0.8
    /// r = [[1.0, -1.0], [0.5, 2.0], [0.0, 1.0]]; v = [[0.5, 1.0], [1.5, -0.5], [0.2, 0.3]]
    /// done = [[0, 1], [1, 0], [0, 0]]; boot = [[0, 0], [2.0, 0], [0, 0]]; last = [1.0, -2.0]
    /// adv = [[0.0] * 2 for _ in range(3)]
    /// for i in range(2):
    ///     nv, na = last[i], 0.0
    ///     for t in reversed(range(3)):
    ///         nd = 1 - done[t][i]
    ///         d = r[t][i] + g * boot[t][i] + g * nd * nv - v[t][i]
    ///         na = d + g * lam * nd * na; adv[t][i] = na; nv = v[t][i]
    /// print(adv, [[adv[t][i] + v[t][i] for i in range(2)] for t in range(3)])
    /// ```
    #[test]
    fn gae_matches_the_reference_with_truncation_and_termination() {
        let rewards = [1.0, -1.0, 0.5, 2.0, 0.0, 1.0];
        let values = [0.5, 1.0, 1.5, -0.5, 0.2, 0.3];
        let dones = [0.0, 1.0, 1.0, 0.0, 0.0, 0.0];
        let boot = [0.0, 0.0, 2.0, 0.0, 0.0, 0.0];
        let (mut adv, mut ret) = ([0.0f32; 6], [0.0f32; 6]);
        compute_gae(&rewards, &values, &dones, &boot, &[1.0, -2.0], 0.9, 0.8, &mut adv, &mut ret);
        // By hand: env 0, t=1: δ = 0.5 + 0.9·2.0 − 1.5 = 0.8 (truncated: bootstrap, no look-ahead);
        // t=0: δ = 1 + 0.9·1.5 − 0.5 = 1.85, A = 1.85 + 0.72·0.8 = 2.426;
        // env 1, t=0: δ = −1 − 1 = −2 (terminated: neither bootstrap nor look-ahead).
        let want_adv = [2.426, -2.0, 0.8, 1.978, 0.7, -1.1];
        close(&adv, &want_adv);
        let want_ret: Vec<f64> = want_adv.iter().zip(values).map(|(a, v)| a + v as f64).collect();
        close(&ret, &want_ret);
    }

    #[test]
    fn gae_with_lambda_one_and_no_dones_is_the_discounted_return_minus_value() {
        let (g, n) = (0.5f32, 4);
        let rewards = [1.0, 2.0, 3.0, 4.0];
        let values = [0.1, -0.2, 0.3, 0.0];
        let (mut adv, mut ret) = ([0.0f32; 4], [0.0f32; 4]);
        compute_gae(&rewards, &values, &[0.0; 4], &[0.0; 4], &[8.0], g, 1.0, &mut adv, &mut ret);
        for (t, &got) in ret.iter().enumerate() {
            let mut want = 8.0 * g.powi((n - t) as i32);
            for (k, r) in rewards.iter().enumerate().skip(t) {
                want += r * g.powi((k - t) as i32);
            }
            assert!((got - want).abs() < 1e-5, "t={t}: {got} vs {want}");
        }
    }

    #[test]
    fn buffer_steps_and_gae_cover_only_stored_rows() {
        let mut b = RolloutBuffer::new(2, 3, 1, 1);
        assert_eq!(b.next_step(), Some(0));
        b.rewards[..3].copy_from_slice(&[1.0, 1.0, 1.0]);
        b.compute_gae(&[0.0; 3], 0.9, 0.95);
        assert_eq!(b.rows(), 3);
        assert_eq!(&b.returns[..3], &[1.0, 1.0, 1.0]);
        assert_eq!(&b.returns[3..], &[0.0, 0.0, 0.0]);
        assert_eq!(b.next_step(), Some(1));
        assert_eq!(b.next_step(), None);
        b.clear();
        assert_eq!(b.steps(), 0);
    }

    #[test]
    fn running_stats_match_the_batch_statistics() {
        let mut rms = RunningMeanStd::new(2);
        let x: Vec<f32> = (0..20).map(|k| if k % 2 == 0 { k as f32 } else { -3.0 }).collect();
        rms.update(&x[..8], 4);
        rms.update(&x[8..], 6);
        let col0: Vec<f64> = (0..10).map(|k| (2 * k) as f64).collect();
        let m = col0.iter().sum::<f64>() / 10.0;
        let v = col0.iter().map(|c| (c - m).powi(2)).sum::<f64>() / 10.0;
        assert!((rms.mean[0] - m).abs() < 1e-3 && (rms.var[0] - v).abs() < 1e-2, "{rms:?}");
        assert!((rms.mean[1] + 3.0).abs() < 1e-3 && rms.var[1] < 1e-3);
        let mut out = [0.0f32; 2];
        rms.normalize(&[m as f32, 100.0], 5.0, &mut out);
        assert!(out[0].abs() < 1e-4 && out[1] == 5.0);
        let mut map = TensorMap::new();
        rms.export("obs_rms", &mut map);
        let mut back = RunningMeanStd::new(2);
        back.import("obs_rms", &map).unwrap();
        assert!((back.mean[0] - rms.mean[0]).abs() < 1e-4);
    }

    #[test]
    fn explained_variance_is_one_for_perfect_values() {
        assert!((explained_variance(&[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0]) - 1.0).abs() < 1e-6);
        assert!(explained_variance(&[0.0, 0.0], &[1.0, 1.0]).is_nan());
    }
}
