//! `crest-rl train`: resolve the config, open the run directory, run the loop, write the summary.

use crate::CliError;
use crate::args::TrainArgs;
use crest_algo::algo::{Ddpg, Ppo, Sac, Td3};
use crest_algo::off_policy::{self, EpisodeRecord, EvalRecord, Hooks, LoopParts, ProgressRow};
use crest_algo::on_policy::{self, OnPolicyAgent, OnPolicyParts};
use crest_algo::presets::{Algo, TrainConfig};
use crest_algo::{Agent, rng_stream};
use crest_env::{BoxSpace, VecEnv};
use crest_nn::{TensorMap, checkpoint};
use crest_runlog::csv::Cell;
use crest_runlog::{CsvWriter, ProgressBar, RunDir};
use std::path::{Path, PathBuf};

/// The paper's progress.csv columns, in its order, then ours.
pub const PROGRESS_COLUMNS: [&str; 17] = [
    "log_dir",
    "frame_per_second",
    "episode_reward",
    "total_steps",
    "total_episodes",
    "total_time",
    "target_q",
    "actor_loss",
    "critic_loss",
    "success_rate",
    "current_q1",
    "reward",
    "current_q2",
    "updates",
    "selection_share",
    "mean_weight",
    "distinct_since_refresh",
];
/// eval.csv columns.
pub const EVAL_COLUMNS: [&str; 3] = ["total_steps", "mean_return", "success_rate"];
/// episodes.csv columns.
pub const EPISODE_COLUMNS: [&str; 6] = ["episode", "total_steps", "return", "length", "success", "termination"];

pub fn run(a: TrainArgs) -> Result<(), CliError> {
    let (cfg, resume) = match &a.resume {
        Some(dir) => {
            let cfg = crate::spec::from_file(&dir.join("config.toml"))?;
            if dir.join("summary.json").exists() {
                return Err(CliError::input(format!("{} holds a finished run (summary.json exists)", dir.display())));
            }
            let (step, path) = latest_checkpoint(dir)?;
            let bytes = std::fs::read(&path).map_err(|e| CliError::input(format!("cannot read {}: {e}", path.display())))?;
            let map = checkpoint::decode(&bytes).map_err(|e| CliError::input(format!("{}: {e}", path.display())))?;
            eprintln!("resuming {} from step {step}", dir.display());
            (cfg, Some((dir.clone(), map)))
        }
        None => (crate::spec::resolve(&a)?, None),
    };
    let init = match &a.load {
        None => None,
        Some(p) => {
            let bytes = std::fs::read(p).map_err(|e| CliError::input(format!("cannot read --load {}: {e}", p.display())))?;
            Some(checkpoint::decode(&bytes).map_err(|e| CliError::input(format!("--load {}: {e}", p.display())))?)
        }
    };
    let env_keys: Vec<(&str, &str)> = cfg.env.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
    let (num_envs, threaded, eval_every) = match (&cfg.off_policy, &cfg.on_policy) {
        (Some(l), _) => (l.num_envs, l.threaded_envs, l.eval_every),
        (None, Some(o)) => (o.num_envs, o.threaded_envs, o.eval_every),
        (None, None) => unreachable!("every preset has a loop section"),
    };
    let mut envs = make_envs(&cfg.run.env, &env_keys, num_envs, threaded || a.threads > 1)?;
    let mut eval_env = if eval_every > 0 { Some(make_envs(&cfg.run.env, &env_keys, 1, false)?) } else { None };
    let mut learner = Learner::build(&cfg, envs.obs_dim(), envs.first().action_space())?;
    if let Some(map) = &init {
        learner.import(map).map_err(|e| CliError::input(format!("--load: {e}")))?;
    }

    // Everything is validated: only now is anything written.
    let io = |e: crest_runlog::RunDirError| CliError::runtime(e.to_string());
    let (dir, [progress, episodes, eval]) = match &resume {
        None => {
            let dir = RunDir::create(a.out.as_ref().expect("clap requires --out without --resume"))
                .map_err(|e| CliError::input(e.to_string()))?;
            let toml_text = toml::to_string(&cfg).expect("configs serialise to TOML");
            dir.write_atomic("config.toml", toml_text.as_bytes()).map_err(io)?;
            let files = [
                dir.csv("progress.csv", &PROGRESS_COLUMNS).map_err(io)?,
                dir.csv("episodes.csv", &EPISODE_COLUMNS).map_err(io)?,
                dir.csv("eval.csv", &EVAL_COLUMNS).map_err(io)?,
            ];
            (dir, files)
        }
        Some((path, map)) => {
            let dir = RunDir::open_existing(path).map_err(|e| CliError::input(e.to_string()))?;
            let rows = off_policy::logged_rows(map).map_err(|e| CliError::input(format!("not a resume checkpoint: {e}")))?;
            let reopen = |name: &str, header: &[&str], n: u64| {
                CsvWriter::resume(&dir.file(name), header, n).map_err(|e| CliError::input(format!("cannot resume {name}: {e}")))
            };
            let files = [
                reopen("progress.csv", &PROGRESS_COLUMNS, rows.progress)?,
                reopen("episodes.csv", &EPISODE_COLUMNS, rows.episodes)?,
                reopen("eval.csv", &EVAL_COLUMNS, rows.eval)?,
            ];
            (dir, files)
        }
    };
    let mut hooks =
        RunLog { progress, episodes, eval, log_dir: cfg.run.env.clone(), bar: ProgressBar::new(cfg.run.steps), dir: dir.clone() };
    let result = match &mut learner {
        Learner::Off(agent) => {
            let mut sampler = crest_algo::sampler::make(cfg.sampler.as_ref().expect("off-policy configs have a sampler"));
            let parts = LoopParts { envs: &mut envs, eval_env: eval_env.as_mut(), sampler: sampler.as_mut(), hooks: &mut hooks };
            let lp = cfg.off_policy.as_ref().expect("validated");
            off_policy::train_from(agent.as_mut(), parts, lp, cfg.run.steps, cfg.run.seed, resume.as_ref().map(|(_, m)| m))
        }
        Learner::On(agent) => {
            let parts = OnPolicyParts { envs: &mut envs, eval_env: eval_env.as_mut(), hooks: &mut hooks, on_iteration: None };
            let lp = cfg.on_policy.as_ref().expect("validated");
            on_policy::train_from(agent.as_mut(), parts, lp, cfg.run.steps, cfg.run.seed, resume.as_ref().map(|(_, m)| m))
        }
    };
    hooks.bar.finish();
    let s = result.map_err(|e| CliError::runtime(format!("{e} (the logs written so far are in {})", dir.path().display())))?;
    let summary = serde_json::json!({
        "algo": cfg.run.algo.name(),
        "env": cfg.run.env,
        "seed": cfg.run.seed,
        "total_steps": s.total_steps,
        "episodes": s.episodes,
        "episode_reward": finite(s.episode_reward),
        "success_rate": finite(s.success_rate),
        "last10_reward": finite(s.last10_reward),
        "updates": s.updates,
        "wall_s": s.wall_s,
        "steps_per_s": s.total_steps as f64 / s.wall_s.max(1e-9),
        "selection_s": s.sampler.map(|x| x.selection_s),
        "selection_share": s.sampler.map(|x| x.selection_s / s.wall_s.max(1e-9)),
        "coreset_refreshes": s.sampler.map(|x| x.refreshes),
    });
    dir.write_atomic("summary.json", &crest_runlog::to_json(&summary)).map_err(io)?;
    eprintln!(
        "{} on {}: {} steps in {:.1} s ({:.0} steps/s), last-10 return {:.1}, run in {}",
        cfg.run.algo.name(),
        cfg.run.env,
        s.total_steps,
        s.wall_s,
        s.total_steps as f64 / s.wall_s.max(1e-9),
        s.last10_reward,
        dir.path().display()
    );
    Ok(())
}

fn finite(v: f64) -> serde_json::Value {
    if v.is_finite() { v.into() } else { serde_json::Value::Null }
}

/// Env `id` with the env config keys `keys`: built in, or through the Python bridge for
/// `gym:<id>` and `metadrive:<id>`.
pub fn open_env(id: &str, keys: &[(&str, &str)]) -> Result<Box<dyn crest_env::Env>, CliError> {
    let r = if crest_bridge::is_bridge_id(id) {
        crest_bridge::make(id, keys.iter().copied())
    } else {
        crest_env::make_with(id, keys.iter().copied())
    };
    r.map_err(|e| CliError::input(e.to_string()))
}

/// `n` copies of env `id` with the env config keys `keys`.
pub fn make_envs(id: &str, keys: &[(&str, &str)], n: usize, threaded: bool) -> Result<VecEnv, CliError> {
    if crest_bridge::is_bridge_id(id) {
        return crest_bridge::make_vec(id, keys.iter().copied(), n, threaded).map_err(|e| CliError::input(e.to_string()));
    }
    let envs = (0..n).map(|_| open_env(id, keys)).collect::<Result<Vec<_>, _>>()?;
    Ok(VecEnv::new(envs, threaded))
}

/// The agent of a run, by loop kind.
pub enum Learner {
    /// DDPG, DDPG-S, TD3, SAC.
    Off(Box<dyn Agent>),
    /// PPO.
    On(Box<dyn OnPolicyAgent>),
}

impl Learner {
    /// Fresh networks for `cfg`'s algorithm, initialised from RNG stream 0 of the run seed.
    pub fn build(cfg: &TrainConfig, obs_dim: usize, space: &BoxSpace) -> Result<Learner, CliError> {
        let mut rng = rng_stream(cfg.run.seed, 0);
        Ok(match cfg.run.algo {
            Algo::Ddpg | Algo::DdpgS => Learner::Off(Box::new(Ddpg::new(cfg.ddpg.clone().expect("validated"), obs_dim, space, &mut rng))),
            Algo::Td3 => Learner::Off(Box::new(Td3::new(cfg.td3.clone().expect("validated"), obs_dim, space, &mut rng))),
            Algo::Sac => Learner::Off(Box::new(Sac::new(cfg.sac.clone().expect("validated"), obs_dim, space, &mut rng))),
            Algo::Ppo => Learner::On(Box::new(
                Ppo::new(cfg.ppo.clone().expect("validated"), obs_dim, space, &mut rng)
                    .map_err(|e| CliError::input(format!("invalid [ppo] config: {e}")))?,
            )),
        })
    }

    /// Loads parameters and optimiser state saved by a run.
    pub fn import(&mut self, map: &TensorMap) -> Result<(), crest_nn::CheckpointError> {
        match self {
            Learner::Off(agent) => agent.import(map),
            Learner::On(agent) => agent.import(map),
        }
    }

    /// Deterministic actions for `n` observations.
    pub fn act(&mut self, obs: &[f32], n: usize, out: &mut [f32]) {
        match self {
            Learner::Off(agent) => agent.act(obs, n, out),
            Learner::On(agent) => agent.act(obs, n, out),
        }
    }
}

/// The loop's hooks, writing the run directory.
struct RunLog {
    dir: RunDir,
    progress: CsvWriter,
    episodes: CsvWriter,
    eval: CsvWriter,
    log_dir: String,
    bar: ProgressBar,
}

impl Hooks for RunLog {
    fn on_episode(&mut self, ep: &EpisodeRecord) -> Result<(), String> {
        self.episodes
            .row(&[
                ep.episode.into(),
                ep.total_steps.into(),
                ep.ret.into(),
                ep.length.into(),
                ep.success.into(),
                ep.termination.as_str().into(),
            ])
            .map_err(|e| format!("episodes.csv: {e}"))
    }

    fn on_progress(&mut self, r: &ProgressRow) -> Result<(), String> {
        let u = r.update;
        self.progress
            .row(&[
                self.log_dir.as_str().into(),
                Cell::Int(r.frame_per_second as i64),
                r.episode_reward.into(),
                r.total_steps.into(),
                r.total_episodes.into(),
                r.total_time.into(),
                u.map(|u| u.target_q).into(),
                u.and_then(|u| u.actor_loss).into(),
                u.map(|u| u.critic_loss).into(),
                r.success_rate.into(),
                u.map(|u| u.current_q1).into(),
                u.map(|u| u.reward).into(),
                u.and_then(|u| u.current_q2).into(),
                r.updates.into(),
                r.sampler.map(|s| s.selection_s / r.total_time.max(1e-9)).into(),
                r.sampler.map(|s| s.mean_weight).into(),
                r.sampler.map(|s| s.distinct_since_refresh).into(),
            ])
            .map_err(|e| format!("progress.csv: {e}"))
    }

    fn on_eval(&mut self, ev: &EvalRecord) -> Result<(), String> {
        self.eval.row(&[ev.total_steps.into(), ev.mean_return.into(), ev.success_rate.into()]).map_err(|e| format!("eval.csv: {e}"))
    }

    fn on_checkpoint(&mut self, total_steps: u64, tensors: &TensorMap, last: bool) -> Result<(), String> {
        let name = if last { "checkpoints/final.safetensors".to_string() } else { format!("checkpoints/step_{total_steps}.safetensors") };
        self.dir.write_atomic(&name, &checkpoint::encode(tensors)).map_err(|e| e.to_string())?;
        if !last {
            // Keep only the newest resume checkpoint: with the replay buffer inside, they are large.
            if let Ok((_, older)) = latest_checkpoint_before(self.dir.path(), total_steps) {
                let _ = std::fs::remove_file(older);
            }
        }
        Ok(())
    }

    fn on_tick(&mut self, total_steps: u64, recent_return: f64) {
        self.bar.update(total_steps, recent_return);
    }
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
