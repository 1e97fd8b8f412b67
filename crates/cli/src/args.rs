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
    Fidelity(crate::cmd::fidelity::FidelityArgs),
}

/// Where a sweep's runs execute.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SweepBackend {
    /// Child processes on this machine, --jobs at a time.
    Local,
    /// One Ray task per run on an existing Ray cluster (--ray-address), with num_cpus = --threads.
    Ray,
    /// Write OUT/sweep.sbatch, a Slurm job array (one index per run); submit it with sbatch.
    Slurm,
}

/// How a Ray sweep's run directories come back to OUT.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RayStorage {
    /// OUT is on storage every node mounts at the same path: tasks train in OUT/work and a retried task resumes from the last resume checkpoint.
    Shared,
    /// No shared disk: a task trains in a temporary directory on its node and returns the finished run as a tar.gz through the object store; a retried task starts over.
    Archive,
}

/// `crest-rl sweep`.
#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// Algorithms, comma-separated (ddpg, ddpg-s, td3, sac, ppo).
    #[arg(long, value_delimiter = ',')]
    pub algo: Vec<String>,
    /// Env ids, comma-separated (see `crest-rl envs`).
    #[arg(long, value_delimiter = ',')]
    pub env: Vec<String>,
    /// Seeds per configuration: 0 to N-1 (default 3).
    #[arg(long)]
    pub seeds: Option<u64>,
    /// Env steps per run (default: the preset's run.steps).
    #[arg(long)]
    pub steps: Option<i64>,
    /// Preset of every run (default: the env's, as for train).
    #[arg(long)]
    pub preset: Option<String>,
    /// A config value for every run, as train's --set (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// A grid axis, `KEY=V1,V2,…` (repeatable); the configurations are the product of the axes.
    #[arg(long = "grid", value_name = "KEY=V1,V2")]
    pub grid: Vec<String>,
    /// A sweep file (TOML with title, algos, envs, seeds, steps, preset, set, threads and a [grid] table) instead of the flags.
    #[arg(long)]
    pub file: Option<PathBuf>,
    /// Output directory of a new sweep (sweep.toml, runs/, work/, logs/, results.md, plots); an identical sweep in it is continued.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the sweep in this directory; its sweep.toml says everything.
    #[arg(long, conflicts_with_all = ["algo", "env", "seeds", "steps", "preset", "set", "grid", "file", "out", "threads"])]
    pub resume: Option<PathBuf>,
    /// Run only task K of the sweep in DIR and exit (what each Slurm array index or Ray task runs).
    #[arg(long, requires = "dir")]
    pub task: Option<usize>,
    /// The sweep directory of --task.
    #[arg(requires = "task")]
    pub dir: Option<PathBuf>,
    /// Where runs execute.
    #[arg(long, value_enum, default_value_t = SweepBackend::Local)]
    pub backend: SweepBackend,
    /// The Ray cluster's address (host:port, or auto for the one this machine belongs to).
    #[arg(long, default_value = "auto")]
    pub ray_address: String,
    /// How runs come back from Ray nodes: shared (OUT on shared storage, resumable retries) or archive (tar.gz through the object store, retries start over).
    #[arg(long, value_enum, default_value_t = RayStorage::Shared)]
    pub ray_storage: RayStorage,
    /// Retries of a Ray task whose node died.
    #[arg(long, default_value_t = 3)]
    pub ray_max_retries: u32,
    /// Runs at a time on the local backend (default: cores / --threads).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Threads of each run (train --threads; a Ray task's num_cpus; default 1).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Start no runs: write results.md and the plots from the finished runs.
    #[arg(long)]
    pub report_only: bool,
    /// Directory of logs in the paper's CSV schema to plot in their own panel, e.g. ../shared/reference/paper-logs.
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// Bootstrap resamples of every confidence interval (seeded, so reports are reproducible).
    #[arg(long, default_value_t = 2000)]
    pub bootstrap_reps: usize,
}

/// `crest-rl reproduce`.
#[derive(Debug, clap::Args)]
pub struct ReproduceArgs {
    /// paper (DDPG, DDPG-S, TD3 100k steps; PPO 1M), paper-ablation (the appendix's DDPG-S variants and a no-selection control), or quick (a demo in minutes).
    #[arg(long, default_value = "paper")]
    pub preset: String,
    /// Seeds per algorithm, 0 to N-1 (default: 1 for quick, 3 otherwise).
    #[arg(long)]
    pub seeds: Option<u64>,
    /// Runs at a time on the local backend (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Where runs execute (as for sweep).
    #[arg(long, value_enum, default_value_t = SweepBackend::Local)]
    pub backend: SweepBackend,
    /// The Ray cluster's address (with --backend ray).
    #[arg(long, default_value = "auto")]
    pub ray_address: String,
    /// How runs come back from Ray nodes (with --backend ray).
    #[arg(long, value_enum, default_value_t = RayStorage::Shared)]
    pub ray_storage: RayStorage,
    /// Output directory (sweep.toml, runs/, logs/, results.md, plots); finished runs in it are reused, unfinished ones resumed.
    #[arg(long, default_value = "runs/reproduce")]
    pub out: PathBuf,
    /// Directory of logs in the paper's CSV schema to overlay, e.g. ../shared/reference/paper-logs.
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// Env id.
    #[arg(long, default_value = "MetaDrive-Tut-Hard-v0")]
    pub env: String,
    /// Start no runs: write results.md and the plots from the runs already finished in --out.
    #[arg(long)]
    pub report_only: bool,
    /// Bootstrap resamples of every confidence interval.
    #[arg(long, default_value_t = 2000)]
    pub bootstrap_reps: usize,
}

/// `crest-rl plot`.
#[derive(Debug, clap::Args)]
pub struct PlotArgs {
    /// Run directories (with progress.csv) and/or CSV files in the paper's schema.
    pub runs: Vec<PathBuf>,
    /// Output directory for curves_{reward,success}.{svg,png}.
    #[arg(long)]
    pub out: PathBuf,
    /// Title of the figures.
    #[arg(long, default_value = "learning curves")]
    pub title: String,
}

/// `crest-rl eval`.
#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// A run directory written by `crest-rl train` (its config.toml and checkpoints/final.safetensors).
    #[arg(long)]
    pub run: Option<PathBuf>,
    /// A checkpoint other than the run's final one.
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Drive with the scripted expert instead of a trained run (needs --env).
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
}

/// How `render --episode` frames the scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ViewKind {
    /// `follow` when the whole map would be drawn below 4 px/m, else `full`.
    Auto,
    /// The whole map.
    Full,
    /// A camera centred on the ego.
    Follow,
}

/// A scripted policy for the ego (`render --episode` without `--run`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PolicyKind {
    /// The scripted expert: IDM speed control and lane keeping along the route.
    Expert,
    /// Uniform random actions.
    Random,
    /// No steering, no throttle.
    Idle,
}

/// `crest-rl render`.
#[derive(Debug, clap::Args)]
pub struct RenderArgs {
    /// Driving env id (default with --run: the run's env, with its env keys).
    #[arg(long)]
    pub env: Option<String>,
    /// A run directory whose trained policy drives the --episode (its final checkpoint; overrides --policy).
    #[arg(long, value_name = "DIR")]
    pub run: Option<PathBuf>,
    /// With --run: this checkpoint instead of checkpoints/final.safetensors.
    #[arg(long, requires = "run")]
    pub checkpoint: Option<PathBuf>,
    /// How an --episode is framed: the whole map (`full`), a camera following the ego
    /// (`follow`, 960×540 px at 6 px/m), or `auto`: `follow` when the whole map would be drawn
    /// below 4 px/m.
    #[arg(long, value_enum, default_value = "auto")]
    pub view: ViewKind,
    /// Scenario seed passed to reset.
    #[arg(long, value_parser = clap::value_parser!(u64).range(..=i64::MAX as u64))]
    pub seed: u64,
    /// Output file (must not exist): .png for a picture, .gif with --episode.
    #[arg(long)]
    pub out: PathBuf,
    /// Animate a whole episode instead of drawing the first frame.
    #[arg(long)]
    pub episode: bool,
    /// Who drives the ego in an --episode.
    #[arg(long, value_enum, default_value = "expert")]
    pub policy: PolicyKind,
    /// Long side of the picture [px].
    #[arg(long, default_value_t = 1000)]
    pub long_side: u32,
    /// Keep one frame in this many env steps (each step is 0.1 s).
    #[arg(long, default_value_t = 2)]
    pub frame_every: u64,
    /// Override an env config key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// `crest-rl maps`.
#[derive(Debug, clap::Args)]
pub struct MapsArgs {
    /// Driving env id (e.g. MetaDrive-Tut-Hard-v0).
    #[arg(long)]
    pub env: String,
    /// Scenario seeds, `A..B` inclusive (e.g. 1000..1019) or one seed.
    #[arg(long)]
    pub seeds: String,
    /// Override an env config key, e.g. `--set traffic_density=0.2` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Print JSON: an array of objects with seed, blocks, lane_num, lane_width, route_length, traffic, spawn_lane.
    #[arg(long)]
    pub json: bool,
}

/// `crest-rl trace`.
#[derive(Debug, clap::Args)]
pub struct TraceArgs {
    /// Driving env id.
    #[arg(long)]
    pub env: String,
    /// Scenario seed passed to reset.
    #[arg(long, value_parser = clap::value_parser!(u64).range(..=i64::MAX as u64))]
    pub seed: u64,
    /// CSV of actions with columns `steering,throttle`, one row per step.
    #[arg(long)]
    pub actions: PathBuf,
    /// Output CSV (must not exist): step, x [m], y [m], heading [rad], speed_km_h, reward, terminated, truncated, one column per event.
    #[arg(long)]
    pub out: PathBuf,
    /// Override an env config key, e.g. `--set out_of_road_done=false` to continue off the road (repeatable).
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
    /// Preset the defaults come from: paper, zoo, cleanrl or ddpg-s (paper with the CREST sampler) (default: zoo for classic control, paper otherwise).
    #[arg(long)]
    pub preset: Option<String>,
    /// Override one config key, e.g. `--set loop.batch_size=64` or `--set gamma=0.95` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Batch sampler: uniform or crest (CREST coresets; `--algo ddpg --sampler crest` = ddpg-s).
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

/// `crest-rl bench …`.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Time one DDPG update (obs 259, action 2, as spec/nn.md) and print the median µs.
    Update(BenchUpdateArgs),
    /// Env steps per second with random actions, resets included, on one thread.
    Sim(BenchSimArgs),
    /// Time one DDPG-S coreset selection (distances, kNN kernel, lazy greedy, weights) on one thread.
    Coreset(BenchCoresetArgs),
}

/// `crest-rl bench coreset`.
#[derive(Debug, clap::Args)]
pub struct BenchCoresetArgs {
    /// Points to select from (the paper's code: 2000 transitions).
    #[arg(long, default_value_t = 2000)]
    pub n: usize,
    /// Feature dimension (the paper's code: 768).
    #[arg(long, default_value_t = 768)]
    pub dim: usize,
    /// Coreset size (the paper's code: 64).
    #[arg(long, default_value_t = 64)]
    pub k: usize,
    /// Timed selections (after one untimed warm-up).
    #[arg(long, default_value_t = 10)]
    pub runs: usize,
    /// Write the features as raw little-endian f32 (n × dim) to this file, for bench/coreset_numpy.py --features.
    #[arg(long)]
    pub dump: Option<std::path::PathBuf>,
    /// Gram kernel: auto (the fastest this CPU has), amx (int8 tiles, exact integer sums), avx512, avx2 or portable (f32).
    #[arg(long, value_enum, default_value_t = GramPath::Auto)]
    pub path: GramPath,
    /// Print one JSON object (key `median_ms`; `indices` holds the selection, for comparison with numpy).
    #[arg(long)]
    pub json: bool,
}

/// Which Gram micro-kernel a coreset selection uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum GramPath {
    /// The fastest path this CPU has.
    Auto,
    /// Intel AMX int8 tiles on 24-bit fixed-point rows.
    Amx,
    /// AVX-512F f32.
    Avx512,
    /// AVX2 + FMA f32.
    Avx2,
    /// Portable f32 loops.
    Portable,
}

/// `crest-rl bench sim`.
#[derive(Debug, clap::Args)]
pub struct BenchSimArgs {
    /// Env id.
    #[arg(long, default_value = "MetaDrive-Tut-Hard-v0")]
    pub env: String,
    /// Env steps to time.
    #[arg(long, default_value_t = 20_000)]
    pub steps: u64,
    /// Seed of the first reset and of the random actions.
    #[arg(long, value_parser = clap::value_parser!(u64).range(..=i64::MAX as u64), default_value_t = 0)]
    pub seed: u64,
    /// Print one JSON object (key `steps_per_s`).
    #[arg(long)]
    pub json: bool,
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
