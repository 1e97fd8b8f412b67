//! Helpers several commands share: argument checks, opening envs, building a run's agent.

use crate::CliError;
use crest_algo::algo::{Ddpg, Ppo, Sac, Td3};
use crest_algo::on_policy::OnPolicyAgent;
use crest_algo::presets::{LearnerPlan, OffPolicyAlgo, RunPlan};
use crest_algo::{Agent, rng_stream};
use crest_env::drive::DriveEnv;
use crest_env::{BoxSpace, VecEnv};
use crest_nn::TensorMap;

/// Checks a file a command is about to create: bad input (exit 2) if it exists or its folder
/// does not, before any work starts.
pub fn check_new_file(flag: &str, path: &std::path::Path) -> Result<(), CliError> {
    if path.exists() {
        return Err(CliError::input(format!("{flag} {} exists; choose a new file", path.display())));
    }
    let parent = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(std::path::Path::new("."));
    if !parent.is_dir() {
        return Err(CliError::input(format!("{flag} {}: {} is not a directory", path.display(), parent.display())));
    }
    Ok(())
}

/// Reads and decodes the checkpoint `path` (a regular file of at most
/// [`crest_runlog::max_checkpoint_bytes`], its checksum checked); `what` names it in errors
/// (`"checkpoint"`, `"--load"`).
pub fn read_checkpoint(
    what: &str,
    path: &std::path::Path,
) -> Result<(crest_nn::TensorMap, std::collections::BTreeMap<String, String>), CliError> {
    let bytes = crest_runlog::read_bounded(path, crest_runlog::max_checkpoint_bytes())
        .map_err(|e| CliError::input(format!("cannot read {what} {}: {e}", path.display())))?;
    crest_nn::checkpoint::decode_with(&bytes).map_err(|e| CliError::input(format!("{what} {}: {e}", path.display())))
}

/// Writes the new file `path` ([`check_new_file`] first) through `write` into
/// `<path>.<pid>.tmp`, renamed to `path` once `write` succeeds; on any failure (a full disk, a
/// bad input row) the temporary file is removed, so nothing half-written blocks a rerun.
pub fn write_new_file<T>(
    flag: &str,
    path: &std::path::Path,
    write: impl FnOnce(&std::path::Path) -> Result<T, CliError>,
) -> Result<T, CliError> {
    check_new_file(flag, path)?;
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(format!(".{}.tmp", std::process::id()));
    let tmp = std::path::PathBuf::from(tmp);
    let result = write(&tmp).and_then(|v| {
        std::fs::rename(&tmp, path).map_err(|e| CliError::runtime(format!("cannot write {}: {e}", path.display())))?;
        Ok(v)
    });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Parses `A..B` (inclusive, as in "seeds 1000..1019"), `A..=B`, or a single seed.
pub fn parse_seeds(text: &str) -> Result<std::ops::RangeInclusive<u64>, CliError> {
    let bad = || CliError::input(format!("--seeds expects A..B (inclusive) or a single seed, got `{text}`"));
    let (a, b) = match text.split_once("..") {
        Some((a, b)) => (a, b.trim_start_matches('=')),
        None => (text, text),
    };
    let (a, b): (u64, u64) = (a.trim().parse().map_err(|_| bad())?, b.trim().parse().map_err(|_| bad())?);
    if a > b {
        return Err(bad());
    }
    const MAX_SEEDS: u64 = 100_000;
    if b - a >= MAX_SEEDS {
        return Err(CliError::input(format!("--seeds {text} spans {} seeds; at most {MAX_SEEDS} at a time", (b - a).saturating_add(1))));
    }
    Ok(a..=b)
}

/// Bad input unless the scenario seeds `lo..=hi` lie in the env's scenarios (a seed outside
/// them would silently stand for another scenario); `what` names the flag in the message.
pub fn check_scenarios(env: &DriveEnv, id: &str, what: &str, lo: u64, hi: u64) -> Result<(), CliError> {
    let (first, n) = (env.config().start_seed, env.config().num_scenarios);
    let last = first + (n - 1);
    if lo < first || hi > last {
        return Err(CliError::input(format!(
            "{what} lies outside {id}'s scenarios {first}..{last} (set env num_scenarios / start_seed to widen them)"
        )));
    }
    Ok(())
}

/// `--set KEY=VALUE` arguments as `(key, value)` pairs.
pub fn parse_sets(set: &[String]) -> Result<Vec<(&str, &str)>, CliError> {
    set.iter().map(|kv| kv.split_once('=').ok_or_else(|| CliError::input(format!("--set expects KEY=VALUE, got `{kv}`")))).collect()
}

/// The driving env `id` with `key=value` overrides, or a clear error for other ids.
pub fn drive_env(id: &str, set: &[String]) -> Result<DriveEnv, CliError> {
    let pairs = parse_sets(set)?;
    if crest_env::drive::DriveConfig::preset(id).is_none() {
        return Err(CliError::input(format!("`{id}` is not a driving env (see `crest-rl envs`)")));
    }
    DriveEnv::from_id(id, pairs).map_err(|e| CliError::input(e.to_string()))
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
    /// Fresh networks for the plan's algorithm, initialised from RNG stream 0 of the run seed.
    pub fn build(plan: &RunPlan, obs_dim: usize, space: &BoxSpace) -> Result<Learner, CliError> {
        let mut rng = rng_stream(plan.run.seed, 0);
        Ok(match &plan.learner {
            LearnerPlan::OffPolicy { algo: OffPolicyAlgo::Ddpg(c), .. } => {
                Learner::Off(Box::new(Ddpg::new(c.clone(), obs_dim, space, &mut rng)))
            }
            LearnerPlan::OffPolicy { algo: OffPolicyAlgo::Td3(c), .. } => {
                Learner::Off(Box::new(Td3::new(c.clone(), obs_dim, space, &mut rng)))
            }
            LearnerPlan::OffPolicy { algo: OffPolicyAlgo::Sac(c), .. } => {
                Learner::Off(Box::new(Sac::new(c.clone(), obs_dim, space, &mut rng)))
            }
            LearnerPlan::OnPolicy { ppo, .. } => Learner::On(Box::new(
                Ppo::new(ppo.clone(), obs_dim, space, &mut rng).map_err(|e| CliError::input(format!("invalid [ppo] config: {e}")))?,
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

/// This machine's CPU as `model name (extensions)`, from /proc/cpuinfo: the extensions are those
/// that select different kernels (avx2, avx512f, amx_tile); `None` where /proc/cpuinfo is absent.
pub fn cpu_description() -> Option<String> {
    let text = std::fs::read_to_string("/proc/cpuinfo").ok()?;
    let field = |name: &str| {
        text.lines().find(|l| l.split(':').next().is_some_and(|k| k.trim() == name)).and_then(|l| l.split_once(':')).map(|(_, v)| v.trim())
    };
    let model = field("model name")?;
    let flags: Vec<&str> = field("flags").unwrap_or_default().split_whitespace().collect();
    let ext: Vec<&str> = ["avx2", "avx512f", "amx_tile"].into_iter().filter(|f| flags.contains(f)).collect();
    // One model name covers several cores ("AMD EPYC" has been Zen 3, 4 and 5): the family and
    // model numbers tell them apart.
    let id = match (field("cpu family"), field("model")) {
        (Some(f), Some(m)) => format!("family {f} model {m}; "),
        _ => String::new(),
    };
    Some(format!("{model} ({id}{})", if ext.is_empty() { "no avx2".to_string() } else { ext.join(", ") }))
}
