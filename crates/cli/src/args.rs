//! "Low" arguments: clap definitions, one struct per subcommand, a doc line per flag.

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use std::path::PathBuf;

/// crest-rl: reinforcement learning with data summarization (DDPG, DDPG-S, TD3) on a fast
/// built-in environment suite.
#[derive(Debug, Parser)]
#[command(name = "crest-rl", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Train an agent and write its run directory.
    Train(TrainArgs),
    /// List the env ids with their observation and action sizes.
    Envs(EnvsArgs),
    /// Benchmarks.
    #[command(subcommand)]
    Bench(BenchCommand),
}

/// `crest-rl train`.
#[derive(Debug, clap::Args)]
pub struct TrainArgs {
    /// Algorithm: ddpg, ddpg-s or td3 (default: the --config file's, else td3).
    #[arg(long)]
    pub algo: Option<String>,
    /// Env id, see `crest-rl envs` (default: the --config file's, else Pendulum-v1).
    #[arg(long)]
    pub env: Option<String>,
    /// Env steps to train for.
    #[arg(long)]
    pub steps: Option<i64>,
    /// Run seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Output directory; must be absent or empty.
    #[arg(long)]
    pub out: PathBuf,
    /// A TOML config (e.g. a run's config.toml); its keys override the preset.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Preset the defaults come from: paper, zoo or cleanrl (default: zoo for classic control, paper for MetaDrive).
    #[arg(long)]
    pub preset: Option<String>,
    /// Override one config key, e.g. `--set loop.batch_size=64` or `--set gamma=0.95` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Batch sampler: uniform or crest (CREST coresets; `--algo ddpg --sampler crest` = ddpg-s).
    #[arg(long)]
    pub sampler: Option<String>,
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

/// `crest-rl bench …`.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Time one DDPG update (obs 259, action 2, as spec/nn.md) and print the median µs.
    Update(BenchUpdateArgs),
}

/// `crest-rl bench update`.
#[derive(Debug, clap::Args)]
pub struct BenchUpdateArgs {
    /// Hidden width of both hidden layers of actor and critic.
    #[arg(long, default_value_t = 256)]
    pub hidden: usize,
    /// Batch size.
    #[arg(long, default_value_t = 256)]
    pub batch: usize,
    /// Threads for matrix products.
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Timed updates (after 20 warm-up updates).
    #[arg(long, default_value_t = 300)]
    pub iters: usize,
    /// Print one JSON object (key `median_us`).
    #[arg(long)]
    pub json: bool,
}

/// Parses the process arguments; `train --help` lists every config key with its doc line.
pub fn parse() -> Cli {
    let cmd = Cli::command().mut_subcommand("train", |c| c.after_long_help(crate::spec::config_help()));
    let matches = cmd.get_matches();
    Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit())
}
