//! The shared off-policy loop of DDPG, TD3 (and their coreset variants).
//!
//! collect (warm-up or noisy policy) → store → update → log, until the step budget is spent.
//! This file is plumbing (CleanRL's `TRY NOT TO MODIFY`); the algorithms live in `algo/`.
//! It does no IO: everything it reports goes through [`Hooks`]; the counters, schedules and
//! resume state are a [`RunLedger`]'s.

use crate::bookkeeping::{Hooks, LoopError, RunLedger, RunSummary, Schedule};
use crate::buffer::{Batch, ReplayBuffer};
use crate::config::ConfigError;
use crate::sampler::BatchSampler;
use crate::{Agent, resume, rng_stream};
use crest_env::VecEnv;
use crest_nn::TensorMap;
use rand::Rng;
use rand_distr::{Distribution, Normal};

crate::config_struct! {
    /// Settings of the off-policy loop, shared by every off-policy algorithm.
    pub struct LoopConfig {
        /// Replay buffer capacity [transitions] (allocated up to the step budget only).
        pub buffer_size: usize = 1_000_000,
        /// Transitions per training batch of the uniform sampler (a crest sampler trains on sampler.coreset_size instead).
        pub batch_size: usize = 256,
        /// Env steps of uniform-random actions before the first update.
        pub learning_starts: u64 = 10_000,
        /// Std of the Gaussian exploration noise, in units of the action half-range.
        pub exploration_noise: f32 = 0.1,
        /// Gradient updates per env transition (1.0 = one update per step).
        pub updates_per_step: f64 = 1.0,
        /// Parallel env copies; each loop iteration collects one transition from each (env i is seeded seed + i).
        pub num_envs: usize = 1,
        /// Step the env copies on worker threads.
        pub threaded_envs: bool = false,
        /// Store time-limit truncations as terminal (no bootstrapping); false is correct, true is what the paper's code did.
        pub timeout_as_terminal: bool = false,
        /// Write a progress row at the first episode end after every this many env steps.
        pub log_freq: u64 = 1000,
        /// Evaluate the deterministic policy every this many env steps (0 = never).
        pub eval_every: u64 = 0,
        /// Episodes per evaluation.
        pub eval_episodes: usize = 5,
        /// Write a resume checkpoint (agent, replay buffer, RNGs, counters) about every this many env steps; only the newest is kept (0 = final checkpoint only, no resume).
        pub checkpoint_every: u64 = 25_000,
    }
}

/// The most env copies one loop may step (each holds a whole simulator).
pub const MAX_ENVS: usize = 1024;
/// Most gradient updates per env step.
pub const MAX_UPDATES_PER_STEP: f64 = 1000.0;

impl LoopConfig {
    /// About how many updates a run of `steps` env steps makes: `(steps − learning_starts) × updates_per_step`.
    pub fn planned_updates(&self, steps: u64) -> u64 {
        (steps.saturating_sub(self.learning_starts) as f64 * self.updates_per_step).round() as u64
    }

    /// Checks that the loop can run, naming the first bad key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (name, v) in [("buffer_size", self.buffer_size), ("batch_size", self.batch_size), ("num_envs", self.num_envs)] {
            if v == 0 {
                return Err(ConfigError::new(format!("loop.{name} must be positive")));
            }
        }
        if self.log_freq == 0 {
            return Err(ConfigError::new("loop.log_freq must be positive"));
        }
        if self.buffer_size < self.batch_size {
            return Err(ConfigError::new(format!(
                "loop.buffer_size ({}) must be at least loop.batch_size ({})",
                self.buffer_size, self.batch_size
            )));
        }
        if self.num_envs > MAX_ENVS {
            return Err(ConfigError::new(format!("loop.num_envs ({}) exceeds {MAX_ENVS}", self.num_envs)));
        }
        if self.buffer_size > crate::config::MAX_TRANSITIONS {
            return Err(ConfigError::new(format!("loop.buffer_size ({}) exceeds {}", self.buffer_size, crate::config::MAX_TRANSITIONS)));
        }
        if !(self.updates_per_step > 0.0 && self.updates_per_step <= MAX_UPDATES_PER_STEP) {
            return Err(ConfigError::new(format!(
                "loop.updates_per_step must lie in (0, {MAX_UPDATES_PER_STEP}], got {}",
                self.updates_per_step
            )));
        }
        if !(self.exploration_noise.is_finite() && self.exploration_noise >= 0.0) {
            return Err(ConfigError::new(format!("loop.exploration_noise must be non-negative, got {}", self.exploration_noise)));
        }
        if self.eval_every > 0 && self.eval_episodes == 0 {
            return Err(ConfigError::new("loop.eval_episodes must be positive when loop.eval_every > 0"));
        }
        Ok(())
    }
}

/// Everything the loop needs besides the agent.
pub struct LoopParts<'a> {
    /// Training envs (`cfg.num_envs` copies).
    pub envs: &'a mut VecEnv,
    /// A separate env for evaluation, if evaluations are on.
    pub eval_env: Option<&'a mut VecEnv>,
    /// How batches are drawn.
    pub sampler: &'a mut dyn BatchSampler,
    /// Where results go.
    pub hooks: &'a mut dyn Hooks,
}

/// Runs `steps` env steps of off-policy training of `agent`, seeded by `seed`.
pub fn train(agent: &mut dyn Agent, parts: LoopParts, cfg: &LoopConfig, steps: u64, seed: u64) -> Result<RunSummary, LoopError> {
    train_from(agent, parts, cfg, steps, seed, None)
}

/// As [`train`], continuing exactly from a resume checkpoint when `resume` is given.
///
/// With `checkpoint_every > 0`, a resume checkpoint (agent, replay buffer, sampler, RNG states,
/// counters, env states) is written at the first iteration after each `checkpoint_every` steps
/// at which every env can be saved (a driving env only at an episode's first step).
pub fn train_from(
    agent: &mut dyn Agent,
    parts: LoopParts,
    cfg: &LoopConfig,
    steps: u64,
    seed: u64,
    resume: Option<&TensorMap>,
) -> Result<RunSummary, LoopError> {
    let LoopParts { envs, mut eval_env, sampler, hooks } = parts;
    let (n, d, a) = (envs.len(), envs.obs_dim(), envs.act_dim());
    let space = envs.first().action_space().clone();
    let (scale, low, high) = (space.scale(), space.low.clone(), space.high.clone());
    let mut explore_rng = rng_stream(seed, 1);
    let mut sample_rng = rng_stream(seed, 2);
    let mut update_rng = rng_stream(seed, 3);
    let noise = Normal::new(0.0f32, 1.0).expect("unit normal");

    let mut buffer = ReplayBuffer::new(cfg.buffer_size.min(steps as usize + n).max(1), d, a);
    let mut batch = Batch::default();
    let sched = Schedule { log_freq: cfg.log_freq, eval_every: cfg.eval_every, checkpoint_every: cfg.checkpoint_every };
    let mut tally = match resume {
        None => {
            envs.reset(seed)?;
            RunLedger::new(n, sched)
        }
        Some(m) => {
            let bad = |e: crest_nn::CheckpointError| LoopError::Resume(e.to_string());
            let tally = RunLedger::resume(m, envs, sched)?;
            explore_rng = resume::get_rng(m, "loop.rng.explore").map_err(bad)?;
            sample_rng = resume::get_rng(m, "loop.rng.sample").map_err(bad)?;
            update_rng = resume::get_rng(m, "loop.rng.update").map_err(bad)?;
            agent.import(m).map_err(bad)?;
            buffer.import(m).map_err(bad)?;
            sampler.import(m).map_err(|e| LoopError::Resume(e.to_string()))?;
            tally
        }
    };
    let mut obs = envs.obs.clone();
    let mut actions = vec![0.0f32; n * a];

    while tally.t < steps {
        let t = tally.t;
        // TRY NOT TO MODIFY: uniform-random warm-up, then the policy plus clipped Gaussian noise.
        if t < cfg.learning_starts {
            for (k, v) in actions.iter_mut().enumerate() {
                *v = explore_rng.random_range(low[k % a]..=high[k % a]);
            }
        } else if !agent.explore(&obs, n, &mut explore_rng, &mut actions) {
            agent.act(&obs, n, &mut actions);
            for (k, v) in actions.iter_mut().enumerate() {
                let j = k % a;
                *v = (*v + noise.sample(&mut explore_rng) * cfg.exploration_noise * scale[j]).clamp(low[j], high[j]);
            }
        }
        if t >= cfg.learning_starts
            && let Some(k) = actions.iter().position(|v| !v.is_finite())
        {
            return Err(LoopError::Diverged(format!("the policy produced a non-finite action at step {t} (coordinate {k})")));
        }
        envs.step(&actions)?;
        for i in 0..n {
            let s = envs.steps[i];
            // TRY NOT TO MODIFY: CRUCIAL step easy to overlook — the next observation of a
            // finished episode is `final_obs`; `obs` already holds the next episode's start.
            let terminal = s.terminated || (s.truncated && cfg.timeout_as_terminal);
            buffer.push(
                &obs[i * d..(i + 1) * d],
                &actions[i * a..(i + 1) * a],
                s.reward as f32,
                &envs.final_obs[i * d..(i + 1) * d],
                terminal,
            );
            tally.step(i, &s, hooks, || (sampler.stats(), None))?;
        }
        obs.copy_from_slice(&envs.obs);

        // ALGO LOGIC: gradient updates, once past the warm-up.
        if tally.t >= cfg.learning_starts && buffer.len() >= cfg.batch_size.min(buffer.len()).max(1) {
            tally.update_credit += cfg.updates_per_step * n as f64;
            while tally.update_credit >= 1.0 {
                tally.update_credit -= 1.0;
                sampler.prepare(&buffer, agent, &mut sample_rng).map_err(LoopError::Sampler)?;
                sampler.sample(&buffer, cfg.batch_size, &mut sample_rng, &mut batch);
                let stats = agent.update(&batch, &mut update_rng);
                sampler.after_update(&batch, agent.last_td_errors());
                if !stats.is_finite() {
                    return Err(LoopError::Diverged(format!("a loss became non-finite at update {}: {stats:?}", tally.updates)));
                }
                tally.last_stats = Some(stats);
                tally.updates += 1;
            }
        }

        if tally.eval_due()
            && let Some(ev) = eval_env.as_deref_mut()
        {
            tally.evaluate(agent, ev, cfg.eval_episodes, seed, hooks)?;
        }
        tally.checkpoint(steps, envs, hooks, |m| {
            agent.export(m);
            buffer.export(m);
            sampler.export(m);
            resume::put_rng(m, "loop.rng.explore", &explore_rng);
            resume::put_rng(m, "loop.rng.sample", &sample_rng);
            resume::put_rng(m, "loop.rng.update", &update_rng);
            Ok(())
        })?;
        hooks.on_tick(tally.t, tally.recent_return());
    }

    let mut map = TensorMap::new();
    agent.export(&mut map);
    tally.finish(&map, hooks, sampler.stats())
}
