//! `crest-rl train`: resolve the config, open the run directory, run the loop, write the summary.

mod log;

pub use log::{EPISODE_COLUMNS, EPISODE_WIDTHS_BEFORE, EVAL_COLUMNS, PROGRESS_COLUMNS, PROGRESS_WIDTHS_BEFORE};

use crate::CliError;
use crate::args::TrainArgs;
use crate::cmd::common::{Learner, make_envs, open_env};
use crest_algo::bookkeeping::{self, LoopError};
use crest_algo::off_policy::{self, LoopParts};
use crest_algo::on_policy::{self, OnPolicyParts};
use crest_algo::presets::{LearnerPlan, RunPlan};
use crest_runlog::{CsvWriter, ProgressBar, RunDir};
use log::RunLog;
use std::path::{Path, PathBuf};

/// `crest-rl train`: trains one run (or resumes one) and writes its run directory.
pub fn run(a: TrainArgs) -> Result<(), CliError> {
    // Said only once everything is validated: a refused run prints its one error line alone.
    let mut notes = Vec::new();
    let (plan, resume) = match &a.resume {
        Some(dir) => {
            if !dir.join("config.toml").is_file() {
                let why = if dir.is_dir() { "is not a run directory (it has no config.toml)" } else { "does not exist" };
                return Err(CliError::input(format!("--resume {}: {why}", dir.display())));
            }
            // Locked first: a run that finishes or is resumed by another process meanwhile is refused.
            let locked = RunDir::open_existing(dir).map_err(|e| CliError::input(e.to_string()))?;
            let plan = crate::resolve::from_file(&dir.join("config.toml"))?;
            if dir.join("summary.json").exists() {
                return Err(CliError::input(format!("{} holds a finished run (summary.json exists)", dir.display())));
            }
            let (step, path) = latest_checkpoint(dir)?;
            let (map, meta) = crate::cmd::common::read_checkpoint("checkpoint", &path)?;
            crate::resolve::check_unchanged(&dir.join("config.toml"), &plan, &meta, &path)?;
            let rows =
                bookkeeping::logged_rows(&map).map_err(|e| CliError::input(format!("{}: not a resume checkpoint: {e}", path.display())))?;
            if rows.step != step {
                return Err(CliError::input(format!(
                    "{} holds step {}, not the step {step} its name says; restore its name to resume",
                    path.display(),
                    rows.step
                )));
            }
            // All three logs must be whole before any is cut back to the checkpoint's rows.
            for (name, n) in [("progress.csv", rows.progress), ("episodes.csv", rows.episodes), ("eval.csv", rows.eval)] {
                CsvWriter::check_rows(&dir.join(name), n).map_err(|e| CliError::input(format!("cannot resume {}: {e}", dir.display())))?;
            }
            notes.push(format!("resuming {} from step {step}", dir.display()));
            (plan, Some((locked, map, rows)))
        }
        None => (crate::resolve::resolve(&a.cfg)?, None),
    };
    let init = match &a.load {
        None => None,
        Some(p) => Some(crate::cmd::common::read_checkpoint("--load", p)?.0),
    };
    if let LearnerPlan::OffPolicy { lp, .. } = &plan.learner
        && plan.run.steps <= lp.learning_starts
    {
        notes.push(format!(
            "warning: --steps {} ≤ loop.learning_starts {}: the run will only take random actions and never update",
            plan.run.steps, lp.learning_starts
        ));
    }
    let env_keys: Vec<(&str, &str)> = plan.env.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
    let (num_envs, threaded, eval_every) = plan.envs();
    let mut envs = make_envs(&plan.run.env, &env_keys, num_envs, threaded || a.threads > 1)?;
    let mut eval_env = if eval_every > 0 { Some(make_envs(&plan.run.env, &env_keys, 1, false)?) } else { None };
    probe_first_step(&plan.run.env, &env_keys)?;
    check_memory(&plan, envs.obs_dim(), envs.act_dim())?;
    let mut learner = Learner::build(&plan, envs.obs_dim(), envs.first().action_space())?;
    if let Some(map) = &init {
        learner.import(map).map_err(|e| CliError::input(format!("--load: {e}")))?;
    }

    // Everything is validated: only now is anything written.
    let io = |e: crest_runlog::RunDirError| CliError::runtime(e.to_string());
    let (mut progress_width, mut episodes_width) = (PROGRESS_COLUMNS.len(), EPISODE_COLUMNS.len());
    let (dir, [progress, episodes, eval]) = match &resume {
        None => {
            let dir = RunDir::create(a.out.as_ref().expect("clap requires --out without --resume"))
                .map_err(|e| CliError::input(e.to_string()))?;
            let toml_text = crate::resolve::config_toml(&plan.config());
            dir.write_atomic("config.toml", toml_text.as_bytes()).map_err(io)?;
            let files = [
                dir.csv("progress.csv", &PROGRESS_COLUMNS).map_err(io)?,
                dir.csv("episodes.csv", &EPISODE_COLUMNS).map_err(io)?,
                dir.csv("eval.csv", &EVAL_COLUMNS).map_err(io)?,
            ];
            (dir, files)
        }
        Some((locked, _, rows)) => {
            let dir = locked.clone();
            let reopen = |name: &str, header: &[&str], n: u64| {
                CsvWriter::resume(&dir.file(name), header, n).map_err(|e| CliError::input(format!("cannot resume {name}: {e}")))
            };
            progress_width = header_width(&dir.file("progress.csv"), &PROGRESS_COLUMNS, &PROGRESS_WIDTHS_BEFORE);
            episodes_width = header_width(&dir.file("episodes.csv"), &EPISODE_COLUMNS, &EPISODE_WIDTHS_BEFORE);
            let files = [
                reopen("progress.csv", &PROGRESS_COLUMNS[..progress_width], rows.progress)?,
                reopen("episodes.csv", &EPISODE_COLUMNS[..episodes_width], rows.episodes)?,
                reopen("eval.csv", &EVAL_COLUMNS, rows.eval)?,
            ];
            (dir, files)
        }
    };
    for n in &notes {
        eprintln!("{n}");
    }
    let tb = crest_runlog::tfevents::EventWriter::create(dir.path())
        .map_err(|e| CliError::runtime(format!("cannot create the TensorBoard event file: {e}")))?;
    let mut hooks = RunLog {
        progress,
        progress_width,
        episodes,
        episodes_width,
        eval,
        tb,
        log_dir: plan.run.env.clone(),
        bar: ProgressBar::new(plan.run.steps),
        success: f64::NAN,
        meta: checkpoint_metadata(&plan, &learner, envs.obs_dim(), envs.act_dim()),
        dir: dir.clone(),
    };
    let (steps, seed, from) = (plan.run.steps, plan.run.seed, resume.as_ref().map(|(_, m, _)| m));
    let result = match (&mut learner, &plan.learner) {
        (Learner::Off(agent), LearnerPlan::OffPolicy { lp, sampler, .. }) => {
            let mut sampler = crest_algo::sampler::make(sampler, lp.batch_size, lp.planned_updates(steps));
            let parts = LoopParts { envs: &mut envs, eval_env: eval_env.as_mut(), sampler: sampler.as_mut(), hooks: &mut hooks };
            off_policy::train_from(agent.as_mut(), parts, lp, steps, seed, from)
        }
        (Learner::On(agent), LearnerPlan::OnPolicy { lp, .. }) => {
            let parts = OnPolicyParts { envs: &mut envs, eval_env: eval_env.as_mut(), hooks: &mut hooks, on_iteration: None };
            on_policy::train_from(agent.as_mut(), parts, lp, steps, seed, from)
        }
        _ => unreachable!("Learner::build follows the plan's loop kind"),
    };
    hooks.bar.finish();
    let s = result.map_err(|e| match (e, crate::signals::received()) {
        (LoopError::Interrupted { total_steps, saved }, Some(sig)) => {
            let how = if saved {
                format!("resume it with: crest-rl train --resume {}", dir.path().display())
            } else {
                format!("no resume checkpoint could be written (an env cannot be saved); the logs are in {}", dir.path().display())
            };
            CliError {
                code: crate::signals::exit_code(sig),
                message: format!("interrupted by {} at step {total_steps}; {how}", crate::signals::name(sig)),
            }
        }
        (e, _) => {
            // The screen gets one line; a longer message (a Python traceback) goes to error.log.
            let text = e.to_string();
            let first = text.lines().next().unwrap_or_default().to_string();
            let more = if text.lines().count() > 1 && dir.write_atomic("error.log", text.as_bytes()).is_ok() {
                format!("; the full message is in {}", dir.file("error.log").display())
            } else {
                String::new()
            };
            CliError::runtime(format!("{first} (the logs written so far are in {}{more})", dir.path().display()))
        }
    })?;
    let fin = |v: f64| v.is_finite().then_some(v);
    let summary = crest_runlog::results::RunSummary {
        algo: plan.run.algo.name().into(),
        env: plan.run.env.clone(),
        seed: plan.run.seed,
        total_steps: s.total_steps,
        episodes: s.episodes,
        episode_reward: fin(s.episode_reward),
        success_rate: fin(s.success_rate),
        last10_reward: fin(s.last10_reward),
        episode_cost: fin(s.episode_cost),
        updates: s.updates,
        wall_s: s.wall_s,
        steps_per_s: s.total_steps as f64 / s.wall_s.max(1e-9),
        selection_s: s.sampler.map(|x| x.selection_s),
        selection_share: s.sampler.map(|x| x.selection_s / s.wall_s.max(1e-9)),
        coreset_refreshes: s.sampler.map(|x| x.refreshes),
        cpu: crate::cmd::common::cpu_description(),
    };
    dir.write_atomic("summary.json", &crest_runlog::to_json(&summary)).map_err(io)?;
    eprintln!(
        "{} on {}: {} steps in {:.1} s ({:.0} steps/s), last-10 return {:.1}, run in {}",
        plan.run.algo.name(),
        plan.run.env,
        s.total_steps,
        s.wall_s,
        s.total_steps as f64 / s.wall_s.max(1e-9),
        s.last10_reward,
        dir.path().display()
    );
    Ok(())
}

/// `crest-rl config`: the resolved config.toml of train's config flags, on stdout.
pub fn print_config(a: crate::args::ConfigFlags) -> Result<(), CliError> {
    let plan = crate::resolve::resolve(&a)?;
    // The env's own keys are checked as `train` checks them (a bridged env would start a worker
    // process, so its keys are left to the run).
    if !crest_bridge::is_bridge_id(&plan.run.env) {
        let keys: Vec<(&str, &str)> = plan.env.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
        make_envs(&plan.run.env, &keys, 1, false)?;
    }
    print!("{}", crate::resolve::config_toml(&plan.config()));
    Ok(())
}

/// Refuses a run whose replay buffer or rollout alone would not fit in the memory available
/// now (`MemAvailable` of /proc/meminfo): an allocation that fails aborts the process, after
/// the run directory was written.
fn check_memory(plan: &RunPlan, obs_dim: usize, act_dim: usize) -> Result<(), CliError> {
    let (what, rows, width) = match &plan.learner {
        LearnerPlan::OffPolicy { lp, .. } => {
            ("replay buffer (loop.buffer_size)", lp.buffer_size.min(plan.run.steps as usize + lp.num_envs), 2 * obs_dim + act_dim + 2)
        }
        LearnerPlan::OnPolicy { lp, ppo } => {
            ("rollout (ppo.n_steps × on_policy.num_envs)", ppo.n_steps * lp.num_envs, obs_dim + act_dim + 6)
        }
    };
    let need = (rows as u128) * (width as u128) * 4;
    match crest_runlog::available_memory() {
        Some(bytes) if need > bytes as u128 => Err(CliError::input(format!(
            "the {what} needs {:.1} GB, more than the {:.1} GB of memory available",
            need as f64 / 1e9,
            bytes as f64 / 1e9
        ))),
        _ => Ok(()),
    }
}

/// For a `gym:` id, one reset and one step of a throwaway copy, before anything is written:
/// Gymnasium accepts any keyword its env's constructor takes, typed or not (`g="abc"`), and a
/// wrong one only fails in `step`.
fn probe_first_step(id: &str, keys: &[(&str, &str)]) -> Result<(), CliError> {
    if !id.starts_with("gym:") || keys.is_empty() {
        return Ok(());
    }
    let mut env = open_env(id, keys)?;
    let mut obs = vec![0.0f32; env.observation_space().dim()];
    let space = env.action_space().clone();
    let action: Vec<f32> = space.low.iter().zip(&space.high).map(|(l, h)| 0.5 * (l + h)).collect();
    let r = env.reset(Some(0), &mut obs).and_then(|_| env.step(&action, &mut obs).map(|_| ()));
    r.map_err(|e| {
        let text = e.to_string();
        CliError::input(format!(
            "{id} with env keys {keys:?} fails its first step: {} (CREST_BRIDGE_STDERR=1 shows the worker's traceback)",
            text.lines().next().unwrap_or_default()
        ))
    })
}

/// A checkpoint's `__metadata__` (text, as safetensors requires): the run's config.toml (so a
/// resume or eval can tell an edit), and what code outside crest-rl needs to run the actor:
/// `crest.algo`, `crest.env`, `crest.obs_dim`, `crest.act_dim`, and `crest.actor`, the JSON of
/// [`crest_algo::actor_spec::ActorSpec`] (see docs/checkpoints.md).
fn checkpoint_metadata(plan: &RunPlan, learner: &Learner, obs_dim: usize, act_dim: usize) -> std::collections::BTreeMap<String, String> {
    let mut m = std::collections::BTreeMap::from([
        (crate::resolve::CONFIG_KEY.to_string(), crate::resolve::config_toml(&plan.config())),
        ("crest.algo".to_string(), plan.run.algo.name().to_string()),
        ("crest.env".to_string(), plan.run.env.clone()),
        ("crest.obs_dim".to_string(), obs_dim.to_string()),
        ("crest.act_dim".to_string(), act_dim.to_string()),
    ]);
    let spec = match learner {
        Learner::Off(agent) => agent.actor_spec(),
        Learner::On(agent) => agent.actor_spec(),
    };
    if let Some(spec) = spec {
        m.insert("crest.actor".to_string(), serde_json::to_string(&spec).expect("actor specs serialise"));
    }
    m
}

/// `step_<N>.safetensors` files of a run, by step.
fn step_checkpoints(dir: &Path) -> Vec<(u64, PathBuf)> {
    let Ok(rd) = std::fs::read_dir(dir.join("checkpoints")) else { return vec![] };
    let mut v: Vec<(u64, PathBuf)> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter_map(|p| {
            let n = p.file_name()?.to_str()?.strip_prefix("step_")?.strip_suffix(".safetensors")?.parse().ok()?;
            Some((n, p))
        })
        .collect();
    v.sort();
    v
}

/// The newest resume checkpoint of a run.
fn latest_checkpoint(dir: &Path) -> Result<(u64, PathBuf), CliError> {
    step_checkpoints(dir).pop().ok_or_else(|| {
        CliError::input(format!(
            "{} has no resume checkpoint (checkpoints/step_*.safetensors; written every loop.checkpoint_every steps)",
            dir.display()
        ))
    })
}

/// The newest resume checkpoint older than `step`.
fn latest_checkpoint_before(dir: &Path, step: u64) -> Result<(u64, PathBuf), ()> {
    step_checkpoints(dir).into_iter().rev().find(|(n, _)| *n < step).ok_or(())
}

/// The step of a run directory's newest resume checkpoint, if it has one.
pub fn latest_step(dir: &Path) -> Option<u64> {
    step_checkpoints(dir).pop().map(|(n, _)| n)
}

/// The width of the log `path`'s header: one of the `older` widths when its header is that
/// prefix of `columns` (a run started by an earlier version), else all of `columns` (a header
/// that is neither is refused when the file is reopened).
fn header_width(path: &std::path::Path, columns: &[&str], older: &[usize]) -> usize {
    let first = crest_runlog::read_text(path).ok().and_then(|t| t.lines().next().map(str::to_string));
    older.iter().copied().find(|&w| first.as_deref() == Some(columns[..w].join(",").as_str())).unwrap_or(columns.len())
}
