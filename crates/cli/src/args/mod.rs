//! "Low" arguments: clap definitions, one struct per subcommand, a doc line per flag.
//! `run`: training, config, evaluation; `study`: sweeps, reproduction, plots; `sim`: the
//! driving simulator's tools and the benchmarks.

mod run;
mod sim;
mod study;

pub use run::{ConfigFlags, EnvsArgs, EvalArgs, TrainArgs};
pub use sim::{
    BenchCommand, BenchCoresetArgs, BenchSimArgs, BenchUpdateArgs, FidelityArgs, GramPath, MapsArgs, PolicyKind, RenderArgs, TraceArgs,
    ViewKind,
};
pub use study::{PlotArgs, RayStorage, ReproduceArgs, SweepArgs, SweepBackend};

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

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
    /// Print the resolved config.toml of a train command line (train's config flags), without running anything.
    Config(ConfigFlags),
    /// List the env ids with their observation and action sizes.
    Envs(EnvsArgs),
    /// Benchmarks.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Print, per scenario seed of a driving env, its blocks, lanes, route length, traffic and spawn lane.
    Maps(MapsArgs),
    /// Replay an action CSV (columns steering,throttle) open-loop in a driving env and write the ego's states.
    Trace(TraceArgs),
    /// Draw a driving scenario top-down (.png), or animate one episode of a policy (.gif with --episode).
    Render(RenderArgs),
    /// Run deterministic episodes of a trained run (held-out scenarios by default) or of the expert.
    Eval(EvalArgs),
    /// Reproduce the paper's comparison over several seeds: a named sweep preset (runs, results.md, plots).
    Reproduce(ReproduceArgs),
    /// Run algorithms × envs × a grid of config values × seeds, locally, on Ray or as a Slurm array; then the statistics.
    Sweep(SweepArgs),
    /// Plot learning curves of run directories (grouped by name without -s<seed>) and paper-schema CSVs.
    Plot(PlotArgs),
    /// Compare the clone with real MetaDrive on the same scenarios and write a Markdown report.
    Fidelity(FidelityArgs),
}

/// Parses the process arguments; `train --help` lists every config key with its doc line.
pub fn parse() -> Cli {
    let cmd = Cli::command().mut_subcommand("train", |c| c.after_long_help(crate::keys::config_help()));
    let matches = cmd.get_matches();
    Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit())
}
