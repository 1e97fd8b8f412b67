//! What both training loops keep besides the agent, and what they report.
//!
//! [`RunLedger`] owns the counters (env steps, episodes, updates), each env copy's running return
//! and length, the window of recent episodes, the paper's progress-row rule, the evaluation
//! and checkpoint schedule, the resume state and the run summary. [`Hooks`] is how a loop
//! reports (episodes, progress rows, evaluations, checkpoints); the CLI implements it with the
//! run-log writers. Nothing here does IO.

use crate::sampler::{SamplerError, SamplerStats};
use crate::{OnPolicyDiagnostics, Policy, UpdateStats, resume};
use crest_env::{EnvError, Step, VecEnv};
use crest_nn::TensorMap;
use std::collections::VecDeque;
use std::time::Instant;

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
    /// Summed safe-RL cost of its steps (MetaDrive's `cost`; 0 for envs without one) [-].
    pub cost: f64,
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
    /// Mean episode cost over the last ≤ 100 episodes ([`EpisodeRecord::cost`]).
    pub episode_cost: f64,
    /// Statistics of the latest update.
    pub update: Option<UpdateStats>,
    /// Gradient updates so far.
    pub updates: u64,
    /// The batch sampler's statistics (coreset samplers only).
    pub sampler: Option<SamplerStats>,
    /// The latest iteration's diagnostics (on-policy runs only, once an iteration has finished).
    pub on_policy: Option<OnPolicyDiagnostics>,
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

/// What a [`Hooks`] method failed with (a log writer's IO error, say).
pub type HookError = Box<dyn std::error::Error + Send + Sync>;

/// What a loop reports; the CLI implements it with the run-log writers. Every method has a
/// default that ignores the report.
pub trait Hooks {
    /// An episode finished.
    fn on_episode(&mut self, _ep: &EpisodeRecord) -> Result<(), HookError> {
        Ok(())
    }
    /// A progress row is due.
    fn on_progress(&mut self, _row: &ProgressRow) -> Result<(), HookError> {
        Ok(())
    }
    /// An evaluation finished.
    fn on_eval(&mut self, _ev: &EvalRecord) -> Result<(), HookError> {
        Ok(())
    }
    /// A checkpoint is due; `last` marks the final one.
    fn on_checkpoint(&mut self, _total_steps: u64, _tensors: &TensorMap, _last: bool) -> Result<(), HookError> {
        Ok(())
    }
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
    Sampler(SamplerError),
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
    /// Mean episode cost over the last ≤ 100 episodes ([`EpisodeRecord::cost`]).
    pub episode_cost: f64,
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
struct Recent {
    returns: VecDeque<f64>,
    successes: VecDeque<f64>,
    costs: VecDeque<f64>,
}

impl Recent {
    fn push(&mut self, ret: f64, success: bool, cost: f64) {
        if self.returns.len() == 100 {
            self.returns.pop_front();
            self.successes.pop_front();
            self.costs.pop_front();
        }
        self.returns.push_back(ret);
        self.successes.push_back(success as u8 as f64);
        self.costs.push_back(cost);
    }
    fn mean(v: &VecDeque<f64>, last: usize) -> f64 {
        let n = v.len().min(last);
        if n == 0 { f64::NAN } else { v.iter().rev().take(n).sum::<f64>() / n as f64 }
    }
}

/// Rows of each log file a resume checkpoint covers (the CLI truncates the files to them).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LoggedRows {
    /// Env steps taken when the checkpoint was written.
    pub step: u64,
    /// Rows of `episodes.csv`.
    pub episodes: u64,
    /// Rows of `progress.csv`.
    pub progress: u64,
    /// Rows of `eval.csv`.
    pub eval: u64,
}

/// The log rows a resume checkpoint of either loop covers.
pub fn logged_rows(resume: &TensorMap) -> Result<LoggedRows, crest_nn::CheckpointError> {
    let c = resume::get_u64s(resume, "loop.counters", COUNTERS)?;
    Ok(LoggedRows { step: c[0], episodes: c[1], progress: c[6], eval: c[7] })
}

/// Number of `u64` counters in a resume checkpoint.
const COUNTERS: usize = 8;

/// The bookkeeping both training loops keep in a resume checkpoint, besides the agent, the
/// sampler and their own RNGs and observations.
struct LoopState {
    /// `t, episodes, updates, log_count, next_eval, next_ckpt, progress_rows, eval_rows`.
    counters: [u64; COUNTERS],
    /// The off-policy loop's fractional update credit (0 for the on-policy loop).
    update_credit: f64,
    /// Wall time of the run so far [s].
    elapsed: f64,
    /// Each env's running episode: return, length and cost.
    ep_return: Vec<f64>,
    ep_len: Vec<u64>,
    ep_cost: Vec<f64>,
    recent: Recent,
    last_stats: Option<UpdateStats>,
}

impl LoopState {
    /// Adds the state and the envs' snapshots to a resume checkpoint.
    fn write(&self, m: &mut TensorMap, env_states: &[Vec<u8>]) {
        for (i, st) in env_states.iter().enumerate() {
            resume::put_bytes(m, &format!("env.{i}"), st);
        }
        resume::put_u64s(m, "loop.counters", &self.counters);
        let floats: Vec<f64> = [self.update_credit, self.elapsed].into_iter().chain(self.ep_return.iter().copied()).collect();
        resume::put_f64s(m, "loop.floats", &floats);
        resume::put_u64s(m, "loop.ep_len", &self.ep_len);
        resume::put_f64s(m, "loop.recent_returns", &self.recent.returns.iter().copied().collect::<Vec<_>>());
        resume::put_f64s(m, "loop.recent_successes", &self.recent.successes.iter().copied().collect::<Vec<_>>());
        resume::put_f64s(m, "loop.ep_cost", &self.ep_cost);
        resume::put_f64s(m, "loop.recent_costs", &self.recent.costs.iter().copied().collect::<Vec<_>>());
        resume::put_f64s(m, "loop.last_stats", &self.last_stats.map(|s| s.to_f64s()).unwrap_or_default());
    }

    /// Reads what [`LoopState::write`] stored and restores `envs` from their snapshots.
    fn read(m: &TensorMap, envs: &mut VecEnv) -> Result<Self, LoopError> {
        let bad = |e: crest_nn::CheckpointError| LoopError::Resume(e.to_string());
        let n = envs.len();
        let c = resume::get_u64s(m, "loop.counters", COUNTERS).map_err(bad)?;
        let f = resume::get_f64s(m, "loop.floats").map_err(bad)?;
        if f.len() != 2 + n {
            return Err(LoopError::Resume(format!("the checkpoint was written with {} envs, this run has {n}", f.len().saturating_sub(2))));
        }
        let returns: VecDeque<f64> = resume::get_f64s(m, "loop.recent_returns").map_err(bad)?.into();
        // Checkpoints written before episode costs were logged hold none: their costs read 0.
        let optional = |name: &str, len: usize| -> Result<Vec<f64>, LoopError> {
            match m.contains_key(name) {
                true => resume::get_f64s(m, name).map_err(bad),
                false => Ok(vec![0.0; len]),
            }
        };
        let recent = Recent {
            successes: resume::get_f64s(m, "loop.recent_successes").map_err(bad)?.into(),
            costs: optional("loop.recent_costs", returns.len())?.into(),
            returns,
        };
        let ep_cost = optional("loop.ep_cost", n)?;
        if ep_cost.len() != n || recent.costs.len() != recent.returns.len() {
            return Err(LoopError::Resume("the checkpoint's episode costs do not match its episodes".into()));
        }
        let state = LoopState {
            counters: c.try_into().expect("COUNTERS values"),
            update_credit: f[0],
            elapsed: f[1],
            ep_return: f[2..].to_vec(),
            ep_len: resume::get_u64s(m, "loop.ep_len", n).map_err(bad)?,
            ep_cost,
            recent,
            last_stats: UpdateStats::from_f64s(&resume::get_f64s(m, "loop.last_stats").map_err(bad)?),
        };
        let states: Vec<Vec<u8>> = (0..n).map(|i| resume::get_bytes(m, &format!("env.{i}"))).collect::<Result<_, _>>().map_err(bad)?;
        envs.restore(&states)?;
        Ok(state)
    }
}

/// The schedule a [`RunLedger`] keeps: the loops' `log_freq`, `eval_every`, `checkpoint_every`.
#[derive(Debug, Clone, Copy)]
pub struct Schedule {
    /// A progress row at the first episode end after every this many env steps.
    pub log_freq: u64,
    /// Evaluate every this many env steps (0 = never).
    pub eval_every: u64,
    /// A resume checkpoint about every this many env steps (0 = final only).
    pub checkpoint_every: u64,
}

/// The bookkeeping of one run: counters, running episodes, recent episodes, schedules.
#[derive(Debug)]
pub struct RunLedger {
    sched: Schedule,
    /// Env steps so far.
    pub t: u64,
    /// Episodes finished.
    pub episodes: u64,
    /// Gradient updates so far.
    pub updates: u64,
    /// The off-policy loop's fractional update credit (0 for the on-policy loop).
    pub update_credit: f64,
    /// Statistics of the latest update.
    pub last_stats: Option<UpdateStats>,
    log_count: u64,
    next_eval: u64,
    next_ckpt: u64,
    progress_rows: u64,
    eval_rows: u64,
    ep_return: Vec<f64>,
    ep_len: Vec<u64>,
    ep_cost: Vec<f64>,
    recent: Recent,
    elapsed_before: f64,
    start: Instant,
}

impl RunLedger {
    /// A fresh run over `n` env copies.
    pub fn new(n: usize, sched: Schedule) -> Self {
        RunLedger {
            sched,
            t: 0,
            episodes: 0,
            updates: 0,
            update_credit: 0.0,
            last_stats: None,
            log_count: 0,
            next_eval: sched.eval_every,
            next_ckpt: sched.checkpoint_every,
            progress_rows: 0,
            eval_rows: 0,
            ep_return: vec![0.0; n],
            ep_len: vec![0; n],
            ep_cost: vec![0.0; n],
            recent: Recent::default(),
            elapsed_before: 0.0,
            start: Instant::now(),
        }
    }

    /// The run continued from a resume checkpoint; restores `envs` from their snapshots.
    pub fn resume(m: &TensorMap, envs: &mut VecEnv, sched: Schedule) -> Result<Self, LoopError> {
        let st = LoopState::read(m, envs)?;
        let [t, episodes, updates, log_count, next_eval, next_ckpt, progress_rows, eval_rows] = st.counters;
        Ok(RunLedger {
            sched,
            t,
            episodes,
            updates,
            update_credit: st.update_credit,
            last_stats: st.last_stats,
            log_count,
            next_eval,
            next_ckpt,
            progress_rows,
            eval_rows,
            ep_return: st.ep_return,
            ep_len: st.ep_len,
            ep_cost: st.ep_cost,
            recent: st.recent,
            elapsed_before: st.elapsed,
            start: Instant::now(),
        })
    }

    /// Wall time of the run so far, across resumes [s].
    pub fn elapsed(&self) -> f64 {
        self.elapsed_before + self.start.elapsed().as_secs_f64()
    }

    /// Counts env copy `i`'s step `s`; at an episode's end reports it and, by the paper's rule
    /// (a row at an episode end once more than `log_freq` steps passed), a progress row, whose
    /// loop-specific columns `extra` gives.
    pub fn step(
        &mut self,
        i: usize,
        s: &Step,
        hooks: &mut dyn Hooks,
        extra: impl FnOnce() -> (Option<SamplerStats>, Option<OnPolicyDiagnostics>),
    ) -> Result<(), LoopError> {
        self.t += 1;
        self.ep_return[i] += s.reward;
        self.ep_len[i] += 1;
        self.ep_cost[i] += s.info.drive.map_or(0.0, |d| d.cost);
        if !s.done() {
            return Ok(());
        }
        self.episodes += 1;
        let success = s.info.events.is_success();
        self.recent.push(self.ep_return[i], success, self.ep_cost[i]);
        let ep = EpisodeRecord {
            episode: self.episodes,
            total_steps: self.t,
            ret: self.ep_return[i],
            length: self.ep_len[i],
            success,
            termination: termination_reason(s.info.events, s.terminated),
            cost: self.ep_cost[i],
        };
        hooks.on_episode(&ep).map_err(|e| LoopError::Hook(e.to_string()))?;
        self.ep_return[i] = 0.0;
        self.ep_len[i] = 0;
        self.ep_cost[i] = 0.0;
        let log_freq = self.sched.log_freq;
        if self.t.saturating_sub(self.log_count * log_freq) > log_freq {
            self.log_count = self.t / log_freq.max(1);
            let elapsed = self.elapsed();
            let (sampler, on_policy) = extra();
            let row = ProgressRow {
                frame_per_second: self.t as f64 / elapsed.max(1e-9),
                episode_reward: Recent::mean(&self.recent.returns, 100),
                total_steps: self.t,
                total_episodes: self.episodes,
                total_time: elapsed,
                success_rate: Recent::mean(&self.recent.successes, 100),
                episode_cost: Recent::mean(&self.recent.costs, 100),
                update: self.last_stats,
                updates: self.updates,
                sampler,
                on_policy,
            };
            hooks.on_progress(&row).map_err(|e| LoopError::Hook(e.to_string()))?;
            self.progress_rows += 1;
        }
        Ok(())
    }

    /// Mean return of the last ≤ 10 episodes (for the progress bar).
    pub fn recent_return(&self) -> f64 {
        Recent::mean(&self.recent.returns, 10)
    }

    /// Whether an evaluation is due now; moves the schedule past the current step.
    pub fn eval_due(&mut self) -> bool {
        if self.sched.eval_every == 0 || self.t < self.next_eval {
            return false;
        }
        while self.next_eval <= self.t {
            self.next_eval += self.sched.eval_every;
        }
        true
    }

    /// Runs and reports an evaluation of `policy` on `env` (seeded by the run seed and the step).
    pub fn evaluate(
        &mut self,
        policy: &mut dyn Policy,
        env: &mut VecEnv,
        episodes: usize,
        seed: u64,
        hooks: &mut dyn Hooks,
    ) -> Result<(), LoopError> {
        let (mean_return, success_rate) = evaluate(policy, env, episodes, seed.wrapping_add(1_000_003).wrapping_add(self.t))?;
        hooks.on_eval(&EvalRecord { total_steps: self.t, mean_return, success_rate }).map_err(|e| LoopError::Hook(e.to_string()))?;
        self.eval_rows += 1;
        Ok(())
    }

    /// At the end of a loop iteration: a resume checkpoint when one is due or a stop was asked
    /// for, if every env can be saved (`fill` adds the loop's own tensors: agent, buffer,
    /// sampler, RNGs); then [`LoopError::Interrupted`] if a stop was asked for.
    pub fn checkpoint(
        &mut self,
        steps: u64,
        envs: &mut VecEnv,
        hooks: &mut dyn Hooks,
        fill: impl FnOnce(&mut TensorMap) -> Result<(), LoopError>,
    ) -> Result<(), LoopError> {
        let stop = hooks.stop_requested() && self.t < steps;
        let every = self.sched.checkpoint_every;
        let due = stop || (every > 0 && self.t >= self.next_ckpt && self.t < steps);
        let Some(states) = due.then(|| envs.snapshot()).flatten() else {
            return if stop { Err(LoopError::Interrupted { total_steps: self.t, saved: false }) } else { Ok(()) };
        };
        while every > 0 && self.next_ckpt <= self.t {
            self.next_ckpt += every;
        }
        let mut m = TensorMap::new();
        fill(&mut m)?;
        let st = LoopState {
            counters: [
                self.t,
                self.episodes,
                self.updates,
                self.log_count,
                self.next_eval,
                self.next_ckpt,
                self.progress_rows,
                self.eval_rows,
            ],
            update_credit: self.update_credit,
            elapsed: self.elapsed(),
            ep_return: self.ep_return.clone(),
            ep_len: self.ep_len.clone(),
            ep_cost: self.ep_cost.clone(),
            recent: self.recent.clone(),
            last_stats: self.last_stats,
        };
        st.write(&mut m, &states);
        hooks.on_checkpoint(self.t, &m, false).map_err(|e| LoopError::Hook(e.to_string()))?;
        if stop { Err(LoopError::Interrupted { total_steps: self.t, saved: true }) } else { Ok(()) }
    }

    /// The final checkpoint (`tensors`, the agent's) and the run's totals.
    pub fn finish(&self, tensors: &TensorMap, hooks: &mut dyn Hooks, sampler: Option<SamplerStats>) -> Result<RunSummary, LoopError> {
        hooks.on_checkpoint(self.t, tensors, true).map_err(|e| LoopError::Hook(e.to_string()))?;
        Ok(RunSummary {
            total_steps: self.t,
            episodes: self.episodes,
            episode_reward: Recent::mean(&self.recent.returns, 100),
            success_rate: Recent::mean(&self.recent.successes, 100),
            last10_reward: Recent::mean(&self.recent.returns, 10),
            episode_cost: Recent::mean(&self.recent.costs, 100),
            updates: self.updates,
            wall_s: self.elapsed(),
            sampler,
        })
    }
}

/// Runs `episodes` episodes of the deterministic policy; returns (mean return, success rate).
pub fn evaluate(policy: &mut dyn Policy, env: &mut VecEnv, episodes: usize, seed: u64) -> Result<(f64, f64), LoopError> {
    let (d, a) = (env.obs_dim(), env.act_dim());
    assert_eq!(env.len(), 1, "evaluation uses one env");
    let (mut total, mut successes) = (0.0, 0usize);
    let mut action = vec![0.0f32; a];
    env.reset(seed)?;
    for _ in 0..episodes {
        let mut ret = 0.0;
        loop {
            let obs = env.obs[..d].to_vec();
            policy.act(&obs, 1, &mut action);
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
