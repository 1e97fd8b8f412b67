//! The shared on-policy loop (PPO and its relatives).
//!
//! collect `n_steps` from every env with the current stochastic policy → GAE(λ) →
//! `n_epochs` passes of shuffled minibatch updates → log, until the step budget is spent.
//! This file is plumbing (CleanRL's `TRY NOT TO MODIFY`); the algorithm lives in `algo/ppo.rs`.
//! It does no IO: it reports through the same [`Hooks`] as the off-policy loop, and keeps its
//! counters, schedules and resume state in the same [`RunLedger`]. A run does whole rollouts, so it
//! stops at the first rollout end at or past the budget (SB3's `learn`).

use crate::bookkeeping::{Hooks, LoopError, RunLedger, RunSummary, Schedule};
use crate::config::ConfigError;
use crate::rollout::{RolloutBuffer, explained_variance};
use crate::{OnPolicyDiagnostics, Policy, UpdateStats, mean, resume, rng_stream};
use crest_env::VecEnv;
use crest_nn::{CheckpointError, TensorMap};
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

crate::config_struct! {
    /// Settings of the on-policy loop, shared by every on-policy algorithm.
    pub struct OnPolicyConfig {
        /// Parallel env copies (env i is seeded seed + i); a rollout holds n_steps × num_envs transitions.
        pub num_envs: usize = 1,
        /// Step the env copies on worker threads.
        pub threaded_envs: bool = false,
        /// Treat time-limit truncations as terminal (no bootstrapping); false is correct (SB3).
        pub timeout_as_terminal: bool = false,
        /// Write a progress row at the first episode end after every this many env steps.
        pub log_freq: u64 = 1000,
        /// Evaluate the deterministic policy every this many env steps, at rollout ends (0 = never).
        pub eval_every: u64 = 0,
        /// Episodes per evaluation.
        pub eval_episodes: usize = 5,
        /// Save a resume checkpoint (for `train --resume`) at the first rollout end after every this many env steps
        /// at which all env copies can be saved (a driving env only at an episode's first step), besides the final one (0 = final only).
        pub checkpoint_every: u64 = 100_000,
    }
}

impl OnPolicyConfig {
    /// Checks that the loop can run, naming the first bad key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.num_envs == 0 || self.log_freq == 0 {
            return Err(ConfigError::new("on_policy.num_envs and on_policy.log_freq must be positive"));
        }
        if self.num_envs > crate::off_policy::MAX_ENVS {
            return Err(ConfigError::new(format!("on_policy.num_envs ({}) exceeds {}", self.num_envs, crate::off_policy::MAX_ENVS)));
        }
        if self.eval_every > 0 && self.eval_episodes == 0 {
            return Err(ConfigError::new("on_policy.eval_episodes must be positive when on_policy.eval_every > 0"));
        }
        Ok(())
    }
}

/// The rollout and update schedule an on-policy agent asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OnPolicySchedule {
    /// Steps per env per rollout.
    pub n_steps: usize,
    /// Discount factor γ.
    pub gamma: f32,
    /// GAE λ.
    pub gae_lambda: f32,
    /// Passes over each rollout.
    pub n_epochs: usize,
    /// Transitions per minibatch.
    pub batch_size: usize,
    /// Drop the last, smaller minibatch of each pass (torch's `BatchSampler(drop_last=True)`,
    /// the course) instead of training on it (SB3).
    pub drop_last: bool,
    /// Normalise the advantages once over the whole rollout before the epochs (the course).
    pub normalize_rollout_advantages: bool,
}

/// One minibatch of a rollout, gathered in shuffled order.
#[derive(Debug, Clone, Default)]
pub struct Minibatch {
    /// Rows.
    pub size: usize,
    /// Observations (as stored: normalised when normalisation is on) `[size × obs_dim]`.
    pub obs: Vec<f32>,
    /// Actions as sampled (unclipped) `[size × act_dim]`.
    pub actions: Vec<f32>,
    /// Log-probabilities under the policy that collected the rollout `[size]`.
    pub old_log_probs: Vec<f32>,
    /// Values at collection time `[size]`.
    pub old_values: Vec<f32>,
    /// GAE advantages (not normalised) `[size]`.
    pub advantages: Vec<f32>,
    /// Value targets `[size]`.
    pub returns: Vec<f32>,
}

impl Minibatch {
    /// Fills this minibatch with the rows `idx` of `buf`.
    pub fn gather(&mut self, buf: &RolloutBuffer, idx: &[usize]) {
        let (d, a) = (buf.obs_dim, buf.act_dim);
        self.size = idx.len();
        self.obs.clear();
        self.actions.clear();
        for &k in idx {
            self.obs.extend_from_slice(&buf.obs[k * d..(k + 1) * d]);
            self.actions.extend_from_slice(&buf.actions[k * a..(k + 1) * a]);
        }
        let pick = |v: &mut Vec<f32>, src: &[f32]| {
            v.clear();
            v.extend(idx.iter().map(|&k| src[k]));
        };
        pick(&mut self.old_log_probs, &buf.log_probs);
        pick(&mut self.old_values, &buf.values);
        pick(&mut self.advantages, &buf.advantages);
        pick(&mut self.returns, &buf.returns);
    }
}

/// Statistics of one minibatch update (PPO's logged quantities).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OnPolicyStats {
    /// Total loss `policy + ent_coef·entropy_loss + vf_coef·value`.
    pub loss: f32,
    /// Clipped-surrogate policy loss.
    pub policy_loss: f32,
    /// Value loss.
    pub value_loss: f32,
    /// Mean policy entropy [nats].
    pub entropy: f32,
    /// Estimate of KL(old ‖ new), mean of `(r − 1) − log r` (Schulman's k3, CleanRL).
    pub approx_kl: f32,
    /// Fraction of samples whose ratio left `[1 − clip, 1 + clip]`.
    pub clip_fraction: f32,
    /// Joint gradient norm before clipping.
    pub grad_norm: f32,
}

impl OnPolicyStats {
    /// Adds `o` field by field.
    pub fn add(&mut self, o: &OnPolicyStats) {
        self.loss += o.loss;
        self.policy_loss += o.policy_loss;
        self.value_loss += o.value_loss;
        self.entropy += o.entropy;
        self.approx_kl += o.approx_kl;
        self.clip_fraction += o.clip_fraction;
        self.grad_norm += o.grad_norm;
    }

    /// Every field divided by `c` (the mean of `c` added statistics).
    pub fn divided(&self, c: f32) -> OnPolicyStats {
        OnPolicyStats {
            loss: self.loss / c,
            policy_loss: self.policy_loss / c,
            value_loss: self.value_loss / c,
            entropy: self.entropy / c,
            approx_kl: self.approx_kl / c,
            clip_fraction: self.clip_fraction / c,
            grad_norm: self.grad_norm / c,
        }
    }

    /// Whether every statistic is finite.
    pub fn is_finite(&self) -> bool {
        [self.loss, self.policy_loss, self.value_loss, self.entropy, self.approx_kl, self.grad_norm].iter().all(|v| v.is_finite())
    }
}

/// What one rollout-and-update iteration did (means over its minibatches and rollout).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IterationStats {
    /// 1-based iteration number.
    pub iteration: u64,
    /// Env steps so far.
    pub total_steps: u64,
    /// Minibatch means of the update statistics.
    pub update: OnPolicyStats,
    /// `1 − Var(R − V)/Var(R)` of the rollout's value estimates.
    pub explained_variance: f32,
    /// Mean value estimate of the rollout.
    pub mean_value: f32,
    /// Mean value target (GAE return) of the rollout.
    pub mean_return: f32,
    /// Mean reward of the rollout.
    pub mean_reward: f32,
    /// Mean log-std of the rollout's sampled actions (NaN if the policy has none).
    pub log_std: f32,
    /// Mean of the rollout's GAE advantages, before normalisation.
    pub adv_mean: f32,
    /// Unbiased standard deviation of the rollout's GAE advantages, before normalisation.
    pub adv_std: f32,
    /// Fraction of the rollout's sampled action coordinates outside the action box.
    pub action_outside: f32,
}

impl IterationStats {
    /// The columns `progress.csv` logs after the paper's.
    pub fn diagnostics(&self) -> OnPolicyDiagnostics {
        OnPolicyDiagnostics {
            iteration: self.iteration,
            approx_kl: self.update.approx_kl,
            clip_fraction: self.update.clip_fraction,
            entropy: self.update.entropy,
            log_std: self.log_std,
            explained_variance: self.explained_variance,
            adv_mean: self.adv_mean,
            adv_std: self.adv_std,
            grad_norm: self.update.grad_norm,
            action_outside: self.action_outside,
        }
    }

    /// The off-policy columns of `progress.csv`: `critic_loss` = value loss, `actor_loss` = policy
    /// loss, `target_q` = mean GAE return, `current_q1` = mean value, `reward` = mean reward.
    pub fn as_update_stats(&self) -> UpdateStats {
        UpdateStats {
            critic_loss: self.update.value_loss,
            actor_loss: Some(self.update.policy_loss),
            target_q: self.mean_return,
            current_q1: self.mean_value,
            current_q2: None,
            reward: self.mean_reward,
        }
    }
}

/// An on-policy learner: a stochastic policy with a value function, and a minibatch update rule.
pub trait OnPolicyAgent: Policy {
    /// The rollout and update schedule.
    fn schedule(&self) -> OnPolicySchedule;
    /// Writes the policy's view of `n` raw observations into `out` (same length); `update`
    /// also adds them to the running statistics. The identity when normalisation is off.
    fn normalize_obs(&mut self, raw: &[f32], n: usize, update: bool, out: &mut [f32]);
    /// Samples actions for `n` (normalised) observations: writes the unclipped actions
    /// `[n × act_dim]`, their log-probabilities `[n]` and the values `[n]`.
    fn sample(&mut self, obs: &[f32], n: usize, rng: &mut ChaCha8Rng, actions: &mut [f32], log_probs: &mut [f32], values: &mut [f32]);
    /// Mean log-std of the actions sampled since the last call, if the policy has a log-std.
    fn take_sampled_log_std(&mut self) -> Option<f64> {
        None
    }
    /// Values of `n` (normalised) observations into `out` `[n]`.
    fn values(&mut self, obs: &[f32], n: usize, out: &mut [f32]);
    /// One gradient step on a minibatch.
    fn update(&mut self, mb: &Minibatch) -> OnPolicyStats;
    /// Adds every parameter, optimiser and normalisation tensor to `map`.
    fn export(&self, map: &mut TensorMap);
    /// Restores what [`OnPolicyAgent::export`] wrote.
    fn import(&mut self, map: &TensorMap) -> Result<(), CheckpointError>;
    /// How [`Policy::act`] computes from the exported tensors (for the checkpoint's metadata).
    fn actor_spec(&self) -> Option<crate::actor_spec::ActorSpec> {
        None
    }
}

/// Everything the loop needs besides the agent.
pub struct OnPolicyParts<'a> {
    /// Training envs (`cfg.num_envs` copies).
    pub envs: &'a mut VecEnv,
    /// A separate single env for evaluation, if evaluations are on.
    pub eval_env: Option<&'a mut VecEnv>,
    /// Where results go.
    pub hooks: &'a mut dyn Hooks,
    /// Called after every iteration's updates with its statistics (PPO's own columns), if given.
    pub on_iteration: Option<&'a mut dyn FnMut(&IterationStats)>,
}

/// Runs on-policy training of `agent` for at least `steps` env steps (whole rollouts), seeded by `seed`.
///
/// RNG streams: 1 samples actions, 2 shuffles minibatches (0 is the caller's network init).
pub fn train(
    agent: &mut dyn OnPolicyAgent,
    parts: OnPolicyParts,
    cfg: &OnPolicyConfig,
    steps: u64,
    seed: u64,
) -> Result<RunSummary, LoopError> {
    train_from(agent, parts, cfg, steps, seed, None)
}

/// As [`train`], continuing exactly from a resume checkpoint when `resume` is given.
///
/// With `checkpoint_every > 0`, a resume checkpoint (agent with its optimiser and observation
/// statistics, RNG states, counters, env states, the normalised current observations) is
/// written at the end of the first rollout after each `checkpoint_every` steps at which every
/// env can be saved (a driving env only at an episode's first step). Its keys and counters are
/// laid out as the off-policy loop's, so [`crate::bookkeeping::logged_rows`] reads both.
pub fn train_from(
    agent: &mut dyn OnPolicyAgent,
    parts: OnPolicyParts,
    cfg: &OnPolicyConfig,
    steps: u64,
    seed: u64,
    resume: Option<&TensorMap>,
) -> Result<RunSummary, LoopError> {
    let OnPolicyParts { envs, mut eval_env, hooks, mut on_iteration } = parts;
    let (n, d, a) = (envs.len(), envs.obs_dim(), envs.act_dim());
    let space = envs.first().action_space().clone();
    let sched = agent.schedule();
    let (n_steps, batch_size) = (sched.n_steps.max(1), sched.batch_size.max(1));
    let mut explore_rng = rng_stream(seed, 1);
    let mut shuffle_rng = rng_stream(seed, 2);

    let mut buf = RolloutBuffer::new(n_steps, n, d, a);
    let mut mb = Minibatch::default();
    let mut order: Vec<usize> = Vec::with_capacity(n_steps * n);
    let mut obs = vec![0.0f32; n * d];
    let mut iteration = 0u64;
    let mut last_diag: Option<OnPolicyDiagnostics> = None;
    let schedule = Schedule { log_freq: cfg.log_freq, eval_every: cfg.eval_every, checkpoint_every: cfg.checkpoint_every };
    let mut tally = match resume {
        None => {
            envs.reset(seed)?;
            agent.normalize_obs(&envs.obs, n, true, &mut obs);
            RunLedger::new(n, schedule)
        }
        Some(m) => {
            let bad = |e: CheckpointError| LoopError::Resume(e.to_string());
            let tally = RunLedger::resume(m, envs, schedule)?;
            iteration = resume::get_u64s(m, "loop.iteration", 1).map_err(bad)?[0];
            // Checkpoints written before the diagnostics columns lack the key.
            if m.contains_key("loop.last_diagnostics") {
                last_diag = OnPolicyDiagnostics::from_f64s(&resume::get_f64s(m, "loop.last_diagnostics").map_err(bad)?);
            }
            explore_rng = resume::get_rng(m, "loop.rng.explore").map_err(bad)?;
            shuffle_rng = resume::get_rng(m, "loop.rng.shuffle").map_err(bad)?;
            // The policy's view of the current observations, as normalised when they arrived.
            let saved = resume::get_f64s(m, "loop.obs").map_err(bad)?;
            if saved.len() != n * d {
                return Err(LoopError::Resume(format!(
                    "the checkpoint holds {} observation values, this run needs {}",
                    saved.len(),
                    n * d
                )));
            }
            obs.iter_mut().zip(&saved).for_each(|(o, &v)| *o = v as f32);
            agent.import(m).map_err(bad)?;
            tally
        }
    };
    let mut clipped = vec![0.0f32; n * a];
    let mut outside = 0usize;
    let (mut fin_rows, mut fin_obs, mut fin_values) = (Vec::new(), Vec::new(), Vec::new());
    let mut last_values = vec![0.0f32; n];

    while tally.t < steps {
        // TRY NOT TO MODIFY: collect n_steps × n_envs transitions with the current policy.
        buf.clear();
        while let Some(step) = buf.next_step() {
            let (lo, hi) = (step * n, (step + 1) * n);
            buf.obs[lo * d..hi * d].copy_from_slice(&obs);
            agent.sample(&obs, n, &mut explore_rng, &mut buf.actions[lo * a..hi * a], &mut buf.log_probs[lo..hi], &mut buf.values[lo..hi]);
            let acts = &buf.actions[lo * a..hi * a];
            if let Some(k) = acts.iter().position(|v| !v.is_finite()) {
                return Err(LoopError::Diverged(format!("the policy produced a non-finite action at step {} (coordinate {k})", tally.t)));
            }
            for (k, (c, &v)) in clipped.iter_mut().zip(acts).enumerate() {
                *c = v.clamp(space.low[k % a], space.high[k % a]);
                outside += (*c != v) as usize;
            }
            envs.step(&clipped)?;
            fin_rows.clear();
            fin_obs.clear();
            for i in 0..n {
                let s = envs.steps[i];
                buf.rewards[lo + i] = s.reward as f32;
                buf.dones[lo + i] = s.done() as u8 as f32;
                // TRY NOT TO MODIFY: CRUCIAL step easy to overlook — a time-out is bootstrapped
                // from V(final_obs); `obs` already holds the next episode's start.
                if s.truncated && !s.terminated && !cfg.timeout_as_terminal {
                    fin_rows.push(i);
                    fin_obs.extend_from_slice(&envs.final_obs[i * d..(i + 1) * d]);
                }
                tally.step(i, &s, hooks, || (None, last_diag))?;
            }
            if !fin_rows.is_empty() {
                let m = fin_rows.len();
                let mut normed = vec![0.0f32; m * d];
                agent.normalize_obs(&fin_obs, m, false, &mut normed);
                fin_values.resize(m, 0.0);
                agent.values(&normed, m, &mut fin_values);
                for (&i, &v) in fin_rows.iter().zip(&fin_values) {
                    buf.bootstrap[lo + i] = v;
                }
            }
            agent.normalize_obs(&envs.obs, n, true, &mut obs);
            hooks.on_tick(tally.t, tally.recent_return());
        }

        // ALGO LOGIC: advantages and returns, then n_epochs passes of shuffled minibatches.
        agent.values(&obs, n, &mut last_values);
        buf.compute_gae(&last_values, sched.gamma, sched.gae_lambda);
        let rows = buf.rows();
        let (adv_mean, adv_std) = mean_std(&buf.advantages[..rows]);
        if sched.normalize_rollout_advantages {
            // As the course: (A − mean) / max(std, 1e-4), the std unbiased as torch's.
            let sd = adv_std.max(1e-4);
            buf.advantages[..rows].iter_mut().for_each(|x| *x = (*x - adv_mean) / sd);
        }
        let (mut sum, mut count) = (OnPolicyStats::default(), 0usize);
        for _ in 0..sched.n_epochs {
            order.clear();
            order.extend(0..rows);
            order.shuffle(&mut shuffle_rng);
            for idx in order.chunks(batch_size) {
                if sched.drop_last && idx.len() < batch_size {
                    continue;
                }
                mb.gather(&buf, idx);
                let s = agent.update(&mb);
                if !s.is_finite() {
                    return Err(LoopError::Diverged(format!("a loss became non-finite at update {}: {s:?}", tally.updates)));
                }
                tally.updates += 1;
                count += 1;
                sum.add(&s);
            }
        }
        iteration += 1;
        let it = IterationStats {
            iteration,
            total_steps: tally.t,
            update: sum.divided(count.max(1) as f32),
            explained_variance: explained_variance(&buf.values[..rows], &buf.returns[..rows]),
            mean_value: mean(&buf.values[..rows]),
            mean_return: mean(&buf.returns[..rows]),
            mean_reward: mean(&buf.rewards[..rows]),
            log_std: agent.take_sampled_log_std().map_or(f32::NAN, |v| v as f32),
            adv_mean,
            adv_std,
            action_outside: outside as f32 / (rows * a).max(1) as f32,
        };
        outside = 0;
        if count > 0 {
            tally.last_stats = Some(it.as_update_stats());
            last_diag = Some(it.diagnostics());
        }
        if let Some(f) = on_iteration.as_deref_mut() {
            f(&it);
        }

        if tally.eval_due()
            && let Some(ev) = eval_env.as_deref_mut()
        {
            tally.evaluate(agent, ev, cfg.eval_episodes, seed, hooks)?;
        }
        tally.checkpoint(steps, envs, hooks, |m| {
            agent.export(m);
            resume::put_u64s(m, "loop.iteration", &[iteration]);
            resume::put_f64s(m, "loop.last_diagnostics", &last_diag.map(|d| d.to_f64s()).unwrap_or_default());
            resume::put_rng(m, "loop.rng.explore", &explore_rng);
            resume::put_rng(m, "loop.rng.shuffle", &shuffle_rng);
            resume::put_f64s(m, "loop.obs", &obs.iter().map(|&v| v as f64).collect::<Vec<_>>());
            Ok(())
        })?;
    }

    let mut map = TensorMap::new();
    agent.export(&mut map);
    tally.finish(&map, hooks, None)
}

/// Mean and unbiased standard deviation (as torch's `.std()`), accumulated in f64.
fn mean_std(x: &[f32]) -> (f32, f32) {
    let n = x.len();
    let m = x.iter().map(|&v| v as f64).sum::<f64>() / n.max(1) as f64;
    let var = x.iter().map(|&v| (v as f64 - m).powi(2)).sum::<f64>() / n.saturating_sub(1).max(1) as f64;
    (m as f32, var.sqrt() as f32)
}
