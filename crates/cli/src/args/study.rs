//! Arguments of `sweep`, `reproduce` and `plot`.

use std::path::PathBuf;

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
    /// Seconds between the local backend's progress lines when stderr is not a terminal (on a terminal the lines are redrawn every second).
    #[arg(long, default_value_t = 30.0, value_parser = progress_seconds)]
    pub progress_every: f64,
    /// Threads of each run (train --threads; a Ray task's num_cpus; default 1).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Start no runs: write results.md and the plots from the finished runs.
    #[arg(long)]
    pub report_only: bool,
    /// Directory of logs in the paper's CSV schema to plot in their own panel (copies of its repository's logs, e.g. tut-hard-ddpg-s.csv).
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// Bootstrap resamples of every confidence interval (seeded, so reports are reproducible).
    #[arg(long, default_value_t = 2000)]
    pub bootstrap_reps: usize,
}

/// `crest-rl reproduce`.
#[derive(Debug, clap::Args)]
pub struct ReproduceArgs {
    /// paper (DDPG, DDPG-S, TD3 100k steps; PPO 1M), paper-ablation (the appendix's DDPG-S variants and a no-selection control), quick (a demo in minutes), study (DDPG-S against DDPG, batches of 64, random subsets, LaBER, PER, TD3, TD3-S, PPO, scored on held-out maps on the clone and real MetaDrive) or study-smoke (the study's arms at test size).
    #[arg(long, default_value = "paper")]
    pub preset: String,
    /// Seeds per algorithm, 0 to N-1 (default: 1 for quick, 3 for paper and paper-ablation; the study: 10 for DDPG and the DDPG-S comparisons, 5 for the rest).
    #[arg(long)]
    pub seeds: Option<u64>,
    /// Run only these arms of the preset, by key (comma-separated, e.g. ddpg,ddpg-s; default: all).
    #[arg(long, value_delimiter = ',')]
    pub arms: Vec<String>,
    /// Runs at a time on the local backend (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Seconds between progress lines when stderr is not a terminal (as for sweep).
    #[arg(long, default_value_t = 30.0, value_parser = progress_seconds)]
    pub progress_every: f64,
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
    /// Directory of logs in the paper's CSV schema to overlay (copies of its repository's logs, e.g. tut-hard-ddpg-s.csv).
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

/// `--progress-every`: a finite number of seconds in [0.1, 86400].
fn progress_seconds(v: &str) -> Result<f64, String> {
    match v.parse::<f64>() {
        Ok(s) if (0.1..=86_400.0).contains(&s) => Ok(s),
        _ => Err(format!("expected seconds in [0.1, 86400], got `{v}`")),
    }
}
