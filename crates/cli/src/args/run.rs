//! Arguments of `train`, `config`, `eval` and `envs`.

use std::path::PathBuf;

/// `crest-rl eval`.
#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// A run directory written by `crest-rl train` (its config.toml and checkpoints/final.safetensors).
    #[arg(long)]
    pub run: Option<PathBuf>,
    /// A checkpoint other than the run's final one.
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Drive with the scripted expert instead of a trained run (needs --env). On real MetaDrive
    /// (`metadrive:ID`) the expert drives the clone's ID and its actions are replayed on the real
    /// env, open loop; both are reported.
    #[arg(long)]
    pub expert: bool,
    /// Env id (default for a run: a held-out set disjoint from its training scenarios, MetaDrive-Tut-HeldOut-v0 for Tut-Hard and Tut-Test for the Tut-NEnv ids, reported beside the training set; else the run's env).
    #[arg(long)]
    pub env: Option<String>,
    /// Episodes to run; episode k resets with seed + k (default: one per scenario of a driving env, else 20).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Seed of the first episode.
    #[arg(long, value_parser = clap::value_parser!(u64).range(..=i64::MAX as u64), default_value_t = 0)]
    pub seed: u64,
    /// Print one JSON object (success_rate, mean_return, std_return, terminations).
    #[arg(long)]
    pub json: bool,
    /// Standard deviation of Gaussian noise added to each action component before it is
    /// stepped (then clipped to the action space) [action units]; 0 = deterministic. Measures how
    /// far closed-loop outcomes move under perturbations far below any simulator difference.
    #[arg(long, default_value_t = 0.0)]
    pub action_noise: f64,
    /// Seed of the action noise's generator (with --action-noise).
    #[arg(long, default_value_t = 0)]
    pub noise_seed: u64,
    /// Override an env config key of the evaluation env, over the run's own keys (repeatable),
    /// e.g. `--set crest_ego_contacts=auto` to score a run trained before a key existed on
    /// today's default.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// The flags that resolve a run's config (shared by `train` and `config`).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ConfigFlags {
    /// Algorithm: ddpg, ddpg-s (DDPG on CREST coresets, the paper's), td3, sac or ppo (default: the --config file's, else td3).
    #[arg(long)]
    pub algo: Option<String>,
    /// Env id, see `crest-rl envs` (default: the --config file's, else Pendulum-v1).
    #[arg(long)]
    pub env: Option<String>,
    /// Env steps to train for (default: the --config file's, else the preset's run.steps, 20000).
    #[arg(long)]
    pub steps: Option<i64>,
    /// Run seed (default 0).
    #[arg(long)]
    pub seed: Option<u64>,
    /// A TOML config (e.g. a run's config.toml); its keys override the preset.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Preset the defaults come from: paper, zoo, cleanrl or crest (paper with the CREST sampler, for any algorithm; its old name ddpg-s is still accepted) (default: zoo for classic control, paper otherwise).
    #[arg(long)]
    pub preset: Option<String>,
    /// Override one config key, e.g. `--set loop.batch_size=64` or `--set gamma=0.95` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Batch sampler: uniform, crest (CREST coresets; `--algo ddpg --sampler crest` = ddpg-s), laber (LaBER) or per (prioritized replay); sets sampler.kind.
    #[arg(long)]
    pub sampler: Option<String>,
}

/// `crest-rl train`.
#[derive(Debug, clap::Args)]
pub struct TrainArgs {
    /// What to run.
    #[command(flatten)]
    pub cfg: ConfigFlags,
    /// Output directory; must be absent or empty.
    #[arg(long, required_unless_present = "resume")]
    pub out: Option<PathBuf>,
    /// Continue the killed run in this directory exactly, from its latest checkpoint (needs `loop.checkpoint_every > 0`, the default).
    #[arg(long, conflicts_with_all = ["out", "config", "preset", "set", "load", "algo", "env", "steps", "seed", "sampler"])]
    pub resume: Option<PathBuf>,
    /// Start from the networks and optimiser state of this checkpoint (.safetensors).
    #[arg(long)]
    pub load: Option<PathBuf>,
    /// Threads for matrix products and env stepping (1 = single-threaded).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
}

/// `crest-rl envs`.
#[derive(Debug, clap::Args)]
pub struct EnvsArgs {
    /// Print JSON: an array of objects with id, obs_dim, action_dim.
    #[arg(long)]
    pub json: bool,
}
