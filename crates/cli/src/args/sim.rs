//! Arguments of the simulator tools (`render`, `maps`, `trace`, `fidelity`) and of `bench`.

use clap::Subcommand;
use std::path::PathBuf;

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

/// `crest-rl fidelity`.
#[derive(Debug, clap::Args)]
pub struct FidelityArgs {
    /// Scenario seeds of MetaDrive-Tut-Hard-v0, `A..B` inclusive (e.g. 1000..1019) or one seed.
    #[arg(long, default_value = "1000..1019")]
    pub seeds: String,
    /// Steps per open-loop action sequence.
    #[arg(long, default_value_t = 200)]
    pub steps: u64,
    /// Markdown report to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Also print all numbers as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// `crest-rl bench …`.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Time one DDPG update (obs 259, action 2, as docs/nn-engine.md) and print the median µs.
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
    /// Seed of the first reset and of the random actions (default 0; a driving env's first reset then plays its first scenario, and a given seed must be one of its scenarios).
    #[arg(long, value_parser = clap::value_parser!(u64).range(..=i64::MAX as u64))]
    pub seed: Option<u64>,
    /// Override an env config key, e.g. `--set crest_traffic_bodies=false` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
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
