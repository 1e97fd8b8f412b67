//! The shared off-policy loop of DDPG, TD3 (and their coreset variants).
//!
//! collect (warm-up or noisy policy) → store → update → log, until the step budget is spent.
//! This file is plumbing (CleanRL's `TRY NOT TO MODIFY`); the algorithms live in `algo/`.
//! It does no IO: everything it reports goes through [`Hooks`].

use crate::buffer::{Batch, ReplayBuffer};
use crate::config::ConfigError;
use crate::sampler::{BatchSampler, SamplerStats};
use crate::{Agent, UpdateStats, resume, rng_stream};
use crest_env::{EnvError, VecEnv};
use crest_nn::TensorMap;
use rand::Rng;
use rand_distr::{Distribution, Normal};
use std::collections::VecDeque;
use std::time::Instant;

crate::config_struct! {
    /// Settings of the off-policy loop, shared by every off-policy algorithm.
    pub struct LoopConfig {
        /// Replay buffer capacity [transitions] (allocated up to the step budget only).
        pub buffer_size: usize = 1_000_000,
        /// Transitions per training batch.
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
    /// Checks that the loop can run, naming the first bad key.
    pub fn check(&self) -> Result<(), ConfigError> {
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

/// One finished training episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeRecord {
    /// 1-based episode number.
    pub episode: u64,
    /// Env steps so far, this episode's included.
    pub total_steps: u64,
    /// Undiscounted return.
    pub ret: f64,
    /// Length [steps].
    pub length: u64,
    /// Whether the task counted it a success.
    pub success: bool,
    /// Why it ended: an event name (`arrive_dest`, `out_of_road`, `max_step`, …) or `terminated`.
    pub termination: String,
}

/// One row of `progress.csv` (the paper's columns; losses are `None` before training starts).
#[derive(Debug, Clone, PartialEq)]
pub struct ProgressRow {
    /// Env steps per second since the start [1/s].
    pub frame_per_second: f64,
    /// Mean return over the last ≤ 100 episodes.
    pub episode_reward: f64,
    /// Env steps so far.
    pub total_steps: u64,
    /// Episodes so far.
    pub total_episodes: u64,
    /// Wall time since the start [s].
    pub total_time: f64,
    /// Success rate over the last ≤ 100 episodes.
    pub success_rate: f64,
    /// Statistics of the latest update.
    pub update: Option<UpdateStats>,
    /// Gradient updates so far.
    pub updates: u64,
    /// The batch sampler's statistics (coreset samplers only).
    pub sampler: Option<SamplerStats>,
    /// The latest iteration's diagnostics (on-policy runs only, once an iteration has finished).
    pub on_policy: Option<crate::OnPolicyDiagnostics>,
}

/// One evaluation of the deterministic policy.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalRecord {
    /// Env steps at evaluation time.
    pub total_steps: u64,
    /// Mean return.
    pub mean_return: f64,
    /// Success rate.
    pub success_rate: f64,
}

/// What the loop reports; the CLI implements it with the run-log writers.
pub trait Hooks {
    /// An episode finished.
    fn on_episode(&mut self, ep: &EpisodeRecord) -> Result<(), String>;
    /// A progress row is due.
    fn on_progress(&mut self, row: &ProgressRow) -> Result<(), String>;
    /// An evaluation finished.
    fn on_eval(&mut self, ev: &EvalRecord) -> Result<(), String>;
    /// A checkpoint is due; `last` marks the final one.
    fn on_checkpoint(&mut self, total_steps: u64, tensors: &TensorMap, last: bool) -> Result<(), String>;
    /// Called once per loop iteration with the env steps so far (for a progress bar).
    fn on_tick(&mut self, _total_steps: u64, _recent_return: f64) {}
    /// Whether the run should stop now (e.g. the process got SIGINT): the loop then writes a
    /// resume checkpoint where it stands and returns [`LoopError::Interrupted`].
    fn stop_requested(&mut self) -> bool {
        false
    }
}

/// Why a run stopped early.
#[derive(Debug, Clone, PartialEq)]
pub enum LoopError {
    /// The env failed.
    Env(EnvError),
    /// A hook (log writer) failed.
    Hook(String),
    /// A loss or action became NaN or infinite.
    Diverged(String),
    /// The batch sampler failed (e.g. coreset selection on non-finite embeddings).
    Sampler(String),
    /// A resume checkpoint could not be used.
    Resume(String),
    /// [`Hooks::stop_requested`] said stop.
    Interrupted {
        /// Env steps taken when it stopped.
        total_steps: u64,
        /// Whether a resume checkpoint was written there (not when an env cannot be saved, e.g. `metadrive:`).
        saved: bool,
    },
}

impl std::fmt::Display for LoopError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LoopError::Env(e) => write!(f, "{e}"),
            LoopError::Hook(e) => write!(f, "writing the run log failed: {e}"),
            LoopError::Diverged(e) => write!(f, "training diverged: {e}"),
            LoopError::Sampler(e) => write!(f, "batch sampler failed: {e}"),
            LoopError::Resume(e) => write!(f, "cannot resume: {e}"),
            LoopError::Interrupted { total_steps, saved: true } => {
                write!(f, "interrupted at step {total_steps}; a resume checkpoint was written")
            }
            LoopError::Interrupted { total_steps, saved: false } => {
                write!(f, "interrupted at step {total_steps}; no resume checkpoint could be written (an env cannot be saved)")
            }
        }
    }
}

impl std::error::Error for LoopError {}

impl From<EnvError> for LoopError {
    fn from(e: EnvError) -> Self {
        LoopError::Env(e)
    }
}

/// Totals of a finished run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// Env steps taken.
    pub total_steps: u64,
    /// Episodes finished.
    pub episodes: u64,
    /// Mean return over the last ≤ 100 episodes.
    pub episode_reward: f64,
    /// Success rate over the last ≤ 100 episodes.
    pub success_rate: f64,
    /// Mean return over the last ≤ 10 episodes.
    pub last10_reward: f64,
    /// Gradient updates.
    pub updates: u64,
    /// Wall time [s].
    pub wall_s: f64,
    /// The batch sampler's final statistics (coreset samplers only).
    pub sampler: Option<SamplerStats>,
}

/// Why an episode ended, as one word for `episodes.csv`.
pub fn termination_reason(events: crest_env::EventSet, terminated: bool) -> String {
    match events.iter().next() {
        Some(e) => e.name().to_string(),
        None if terminated => "terminated".into(),
        None => "truncated".into(),
    }
}

/// Recent-episode statistics (the paper's deques of length 100).
#[derive(Debug, Default, Clone)]
pub(crate) struct Recent {
    pub(crate) returns: VecDeque<f64>,
    pub(crate) successes: VecDeque<f64>,
}

impl Recent {
    pub(crate) fn push(&mut self, ret: f64, success: bool) {
        if self.returns.len() == 100 {
            self.returns.pop_front();
            self.successes.pop_front();
        }
        self.returns.push_back(ret);
        self.successes.push_back(success as u8 as f64);
    }
    pub(crate) fn mean(v: &VecDeque<f64>, last: usize) -> f64 {
        let n = v.len().min(last);
        if n == 0 { f64::NAN } else { v.iter().rev().take(n).sum::<f64>() / n as f64 }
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

/// Rows of each log file a resume checkpoint covers (the CLI truncates the files to them).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LoggedRows {
    /// Rows of `episodes.csv`.
    pub episodes: u64,
    /// Rows of `progress.csv`.
    pub progress: u64,
    /// Rows of `eval.csv`.
    pub eval: u64,
}

/// The log rows a resume checkpoint written by [`train_from`] covers.
pub fn logged_rows(resume: &TensorMap) -> Result<LoggedRows, crest_nn::CheckpointError> {
    let c = resume::get_u64s(resume, "loop.counters", COUNTERS)?;
    Ok(LoggedRows { episodes: c[1], progress: c[6], eval: c[7] })
}

/// Number of `u64` counters in a resume checkpoint.
const COUNTERS: usize = 8;

/// The bookkeeping both training loops keep in a resume checkpoint, besides the agent, the
/// sampler and their own RNGs and observations.
pub(crate) struct LoopState {
    /// `t, episodes, updates, log_count, next_eval, next_ckpt, progress_rows, eval_rows`.
    pub(crate) counters: [u64; COUNTERS],
    /// The off-policy loop's fractional update credit (0 for the on-policy loop).
    pub(crate) update_credit: f64,
    /// Wall time of the run so far [s].
    pub(crate) elapsed: f64,
    /// Each env's running episode: return and length.
    pub(crate) ep_return: Vec<f64>,
    pub(crate) ep_len: Vec<u64>,
    pub(crate) recent: Recent,
    pub(crate) last_stats: Option<UpdateStats>,
}

impl LoopState {
    /// Adds the state and the envs' snapshots to a resume checkpoint.
    pub(crate) fn write(&self, m: &mut TensorMap, env_states: &[Vec<u8>]) {
        for (i, st) in env_states.iter().enumerate() {
            resume::put_bytes(m, &format!("env.{i}"), st);
        }
        resume::put_u64s(m, "loop.counters", &self.counters);
        let floats: Vec<f64> = [self.update_credit, self.elapsed].into_iter().chain(self.ep_return.iter().copied()).collect();
        resume::put_f64s(m, "loop.floats", &floats);
        resume::put_u64s(m, "loop.ep_len", &self.ep_len);
        resume::put_f64s(m, "loop.recent_returns", &self.recent.returns.iter().copied().collect::<Vec<_>>());
        resume::put_f64s(m, "loop.recent_successes", &self.recent.successes.iter().copied().collect::<Vec<_>>());
        resume::put_f64s(m, "loop.last_stats", &self.last_stats.map(|s| s.to_f64s()).unwrap_or_default());
    }

    /// Reads what [`LoopState::write`] stored and restores `envs` from their snapshots.
    pub(crate) fn read(m: &TensorMap, envs: &mut VecEnv) -> Result<Self, LoopError> {
        let bad = |e: crest_nn::CheckpointError| LoopError::Resume(e.to_string());
        let n = envs.len();
        let c = resume::get_u64s(m, "loop.counters", COUNTERS).map_err(bad)?;
        let f = resume::get_f64s(m, "loop.floats").map_err(bad)?;
        if f.len() != 2 + n {
            return Err(LoopError::Resume(format!("the checkpoint was written with {} envs, this run has {n}", f.len().saturating_sub(2))));
        }
        let recent = Recent {
            returns: resume::get_f64s(m, "loop.recent_returns").map_err(bad)?.into(),
            successes: resume::get_f64s(m, "loop.recent_successes").map_err(bad)?.into(),
        };
        let state = LoopState {
            counters: c.try_into().expect("COUNTERS values"),
            update_credit: f[0],
            elapsed: f[1],
            ep_return: f[2..].to_vec(),
            ep_len: resume::get_u64s(m, "loop.ep_len", n).map_err(bad)?,
            recent,
            last_stats: UpdateStats::from_f64s(&resume::get_f64s(m, "loop.last_stats").map_err(bad)?),
        };
        let states: Vec<Vec<u8>> = (0..n).map(|i| resume::get_bytes(m, &format!("env.{i}"))).collect::<Result<_, _>>().map_err(bad)?;
        envs.restore(&states)?;
        Ok(state)
    }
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
    let start = Instant::now();
    let mut elapsed_before = 0.0f64;
    let (n, d, a) = (envs.len(), envs.obs_dim(), envs.act_dim());
    let space = envs.first().action_space().clone();
    let (scale, low, high) = (space.scale(), space.low.clone(), space.high.clone());
    let mut explore_rng = rng_stream(seed, 1);
    let mut sample_rng = rng_stream(seed, 2);
    let mut update_rng = rng_stream(seed, 3);
    let noise = Normal::new(0.0f32, 1.0).expect("unit normal");

    let mut buffer = ReplayBuffer::new(cfg.buffer_size.min(steps as usize + n).max(1), d, a);
    let mut batch = Batch::default();
    if resume.is_none() {
        envs.reset(seed)?;
    }
    let mut obs = envs.obs.clone();
    let mut actions = vec![0.0f32; n * a];
    let mut ep_return = vec![0.0f64; n];
    let mut ep_len = vec![0u64; n];
    let mut recent = Recent::default();
    let (mut t, mut episodes, mut updates, mut log_count) = (0u64, 0u64, 0u64, 0u64);
    let mut update_credit = 0.0f64;
    let mut last_stats: Option<UpdateStats> = None;
    let (mut next_eval, mut next_ckpt) = (cfg.eval_every, cfg.checkpoint_every);
    let (mut progress_rows, mut eval_rows) = (0u64, 0u64);
    if let Some(m) = resume {
        let bad = |e: crest_nn::CheckpointError| LoopError::Resume(e.to_string());
        let st = LoopState::read(m, envs)?;
        [t, episodes, updates, log_count, next_eval, next_ckpt, progress_rows, eval_rows] = st.counters;
        (update_credit, elapsed_before, ep_return, ep_len, recent, last_stats) =
            (st.update_credit, st.elapsed, st.ep_return, st.ep_len, st.recent, st.last_stats);
        explore_rng = resume::get_rng(m, "loop.rng.explore").map_err(bad)?;
        sample_rng = resume::get_rng(m, "loop.rng.sample").map_err(bad)?;
        update_rng = resume::get_rng(m, "loop.rng.update").map_err(bad)?;
        obs.copy_from_slice(&envs.obs);
        agent.import(m).map_err(bad)?;
        buffer.import(m).map_err(bad)?;
        sampler.import(m).map_err(LoopError::Resume)?;
    }

    while t < steps {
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
            t += 1;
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
            ep_return[i] += s.reward;
            ep_len[i] += 1;
            if s.done() {
                episodes += 1;
                let success = s.info.events.is_success();
                recent.push(ep_return[i], success);
                let ep = EpisodeRecord {
                    episode: episodes,
                    total_steps: t,
                    ret: ep_return[i],
                    length: ep_len[i],
                    success,
                    termination: termination_reason(s.info.events, s.terminated),
                };
                hooks.on_episode(&ep).map_err(LoopError::Hook)?;
                ep_return[i] = 0.0;
                ep_len[i] = 0;
                // The paper's rule: a row at an episode end once more than `log_freq` steps passed.
                if t.saturating_sub(log_count * cfg.log_freq) > cfg.log_freq {
                    log_count = t / cfg.log_freq.max(1);
                    let elapsed = elapsed_before + start.elapsed().as_secs_f64();
                    let row = ProgressRow {
                        frame_per_second: t as f64 / elapsed.max(1e-9),
                        episode_reward: Recent::mean(&recent.returns, 100),
                        total_steps: t,
                        total_episodes: episodes,
                        total_time: elapsed,
                        success_rate: Recent::mean(&recent.successes, 100),
                        update: last_stats,
                        updates,
                        sampler: sampler.stats(),
                        on_policy: None,
                    };
                    hooks.on_progress(&row).map_err(LoopError::Hook)?;
                    progress_rows += 1;
                }
            }
        }
        obs.copy_from_slice(&envs.obs);

        // ALGO LOGIC: gradient updates, once past the warm-up.
        if t >= cfg.learning_starts && buffer.len() >= cfg.batch_size.min(buffer.len()).max(1) {
            update_credit += cfg.updates_per_step * n as f64;
            while update_credit >= 1.0 {
                update_credit -= 1.0;
                sampler.prepare(&buffer, agent, &mut sample_rng).map_err(LoopError::Sampler)?;
                sampler.sample(&buffer, cfg.batch_size, &mut sample_rng, &mut batch);
                let stats = agent.update(&batch, &mut update_rng);
                if !stats.is_finite() {
                    return Err(LoopError::Diverged(format!("a loss became non-finite at update {updates}: {stats:?}")));
                }
                last_stats = Some(stats);
                updates += 1;
            }
        }

        if cfg.eval_every > 0 && t >= next_eval {
            next_eval += cfg.eval_every;
            if let Some(ev) = eval_env.as_deref_mut() {
                let (mean_return, success_rate) = evaluate(agent, ev, cfg.eval_episodes, seed.wrapping_add(1_000_003).wrapping_add(t))?;
                hooks.on_eval(&EvalRecord { total_steps: t, mean_return, success_rate }).map_err(LoopError::Hook)?;
                eval_rows += 1;
            }
        }
        // A resume checkpoint when one is due or a stop was asked for, if every env can be saved.
        let stop = hooks.stop_requested() && t < steps;
        let due = stop || (cfg.checkpoint_every > 0 && t >= next_ckpt && t < steps);
        if let Some(states) = due.then(|| envs.snapshot()).flatten() {
            while cfg.checkpoint_every > 0 && next_ckpt <= t {
                next_ckpt += cfg.checkpoint_every;
            }
            let mut m = TensorMap::new();
            agent.export(&mut m);
            buffer.export(&mut m);
            sampler.export(&mut m).map_err(LoopError::Resume)?;
            let st = LoopState {
                counters: [t, episodes, updates, log_count, next_eval, next_ckpt, progress_rows, eval_rows],
                update_credit,
                elapsed: elapsed_before + start.elapsed().as_secs_f64(),
                ep_return: ep_return.clone(),
                ep_len: ep_len.clone(),
                recent: recent.clone(),
                last_stats,
            };
            st.write(&mut m, &states);
            resume::put_rng(&mut m, "loop.rng.explore", &explore_rng);
            resume::put_rng(&mut m, "loop.rng.sample", &sample_rng);
            resume::put_rng(&mut m, "loop.rng.update", &update_rng);
            hooks.on_checkpoint(t, &m, false).map_err(LoopError::Hook)?;
            if stop {
                return Err(LoopError::Interrupted { total_steps: t, saved: true });
            }
        } else if stop {
            return Err(LoopError::Interrupted { total_steps: t, saved: false });
        }
        hooks.on_tick(t, Recent::mean(&recent.returns, 10));
    }

    let mut map = TensorMap::new();
    agent.export(&mut map);
    hooks.on_checkpoint(t, &map, true).map_err(LoopError::Hook)?;
    Ok(RunSummary {
        total_steps: t,
        episodes,
        episode_reward: Recent::mean(&recent.returns, 100),
        success_rate: Recent::mean(&recent.successes, 100),
        last10_reward: Recent::mean(&recent.returns, 10),
        updates,
        wall_s: elapsed_before + start.elapsed().as_secs_f64(),
        sampler: sampler.stats(),
    })
}

/// Runs `episodes` episodes of the deterministic policy; returns (mean return, success rate).
pub fn evaluate(agent: &mut dyn Agent, env: &mut VecEnv, episodes: usize, seed: u64) -> Result<(f64, f64), LoopError> {
    let (d, a) = (env.obs_dim(), env.act_dim());
    assert_eq!(env.len(), 1, "evaluation uses one env");
    let (mut total, mut successes) = (0.0, 0usize);
    let mut action = vec![0.0f32; a];
    env.reset(seed)?;
    for _ in 0..episodes {
        let mut ret = 0.0;
        loop {
            let obs = env.obs[..d].to_vec();
            agent.act(&obs, 1, &mut action);
            let s = env.step(&action)?[0];
            ret += s.reward;
            if s.done() {
                successes += s.info.events.is_success() as usize;
                break;
            }
        }
        total += ret;
    }
    Ok((total / episodes.max(1) as f64, successes as f64 / episodes.max(1) as f64))
}
