//! `crest-bridge`: Gymnasium and MetaDrive envs, run by Python, behind crest-env's [`Env`].
//!
//! Each [`BridgeEnv`] starts one worker process, `python/runtime/crest_worker.py` (repo root), that
//! hosts one env and answers framed binary requests (reset, step, close; `f32` arrays, info
//! as JSON; see [`protocol`]) on its stdin/stdout. N workers make a vector env:
//! [`make_vec`] (a [`crest_env::VecEnv`] over N boxed [`BridgeEnv`]s, started in parallel).
//!
//! # Env ids
//! - `gym:<Gymnasium id>`: `gymnasium.make(id, **overrides)`, e.g. `gym:Pendulum-v1`,
//!   `gym:HalfCheetah-v5`; `key=value` overrides become `make`'s keyword arguments.
//! - `metadrive:<id>`: `MetaDriveEnv(config)`, with the ids of [`METADRIVE_IDS`]: the course's
//!   `MetaDrive-Tut-*` (docs/metadrive-task.md#env-ids) and `MetaDrive-v0` (MetaDrive's defaults,
//!   horizon 1000); `key=value` overrides set config keys (dotted keys reach nested dicts, e.g.
//!   `vehicle_config.lidar.num_lasers=120`; values parse as JSON, else are strings).
//!
//! Only Box observation and action spaces are bridged; actions are clipped to the action
//! space before they are sent. `metadrive:` ids report MetaDrive's events and [`DriveInfo`];
//! `gym:` ids report only [`Event::MaxStep`] on truncation.
//!
//! # Where Python comes from
//! Nothing of the build tree is compiled in; both are looked up at run time, first match wins.
//! - The repo root (it holds [`WORKER_SCRIPT`]): `$CREST_ROOT`; else the nearest ancestor of the
//!   current directory that holds the script; else the nearest such ancestor of the running
//!   executable (so `target/release/crest-rl` finds its checkout from anywhere).
//! - The interpreter: `$CREST_PYTHON`; else `<root>/.venv/bin/python`, the venv
//!   `scripts/setup-python` creates, if it exists; else `$VIRTUAL_ENV/bin/python` (an activated
//!   venv); else `python3` on `PATH`.
//!
//! [`BridgeOptions`] overrides both per env. `CREST_BRIDGE_STDERR=1` echoes the
//! workers' stderr (otherwise only its last lines are kept, for error messages).
//! A worker that sends no reply for `$CREST_BRIDGE_TIMEOUT_S` seconds (default
//! [`DEFAULT_TIMEOUT_S`]) is taken as hung: it is killed and the call fails with a clear error.
//!
//! # Errors
//! A missing interpreter, worker script or Python package is [`EnvError::Runtime`] saying to
//! run `scripts/setup-python`; an unknown id is [`EnvError::UnknownId`]; a bad override is
//! [`EnvError::Config`]; a worker that dies mid-run turns every later call into
//! [`EnvError::Runtime`] naming the id, the exit status and the worker's last stderr lines.
//!
//! [`DriveInfo`]: crest_env::DriveInfo
//! [`Event::MaxStep`]: crest_env::Event::MaxStep

mod env;
pub mod protocol;
mod worker;

pub use env::{BridgeEnv, drive_info, metadrive_events};

use crest_env::{Env, EnvError, VecEnv};
use std::path::{Path, PathBuf};

/// The worker script, relative to the repo root.
pub const WORKER_SCRIPT: &str = "python/runtime/crest_worker.py";

/// The `metadrive:` ids (without the prefix); their configs live in the worker.
pub const METADRIVE_IDS: [&str; 12] = [
    "MetaDrive-v0",
    "MetaDrive-Tut-Easy-v0",
    "MetaDrive-Tut-Hard-v0",
    "MetaDrive-Tut-Test-v0",
    "MetaDrive-Tut-HeldOut-v0",
    "MetaDrive-Tut-1Env-v0",
    "MetaDrive-Tut-5Env-v0",
    "MetaDrive-Tut-10Env-v0",
    "MetaDrive-Tut-20Env-v0",
    "MetaDrive-Tut-50Env-v0",
    "MetaDrive-Tut-100Env-v0",
    "MetaDrive-Safe-v0",
];

/// Which Python env family an id names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kind {
    Gym,
    MetaDrive,
}

/// Per-env overrides of where the worker and the interpreter are found (see the crate docs).
#[derive(Debug, Clone, Default)]
pub struct BridgeOptions {
    /// The Python interpreter (default: `$CREST_PYTHON`, else `<root>/.venv/bin/python`).
    pub python: Option<PathBuf>,
    /// The repo root holding [`WORKER_SCRIPT`] (default: [`find_root`]).
    pub root: Option<PathBuf>,
    /// How long one reply may take before the worker counts as hung and is killed
    /// (default: `$CREST_BRIDGE_TIMEOUT_S` seconds, else [`DEFAULT_TIMEOUT_S`]).
    pub timeout: Option<std::time::Duration>,
}

/// Seconds a worker may take for one reply (a reset that builds a MetaDrive map included)
/// before it counts as hung, unless `$CREST_BRIDGE_TIMEOUT_S` or [`BridgeOptions::timeout`] says otherwise.
pub const DEFAULT_TIMEOUT_S: f64 = 300.0;

/// The reply timeout from `$CREST_BRIDGE_TIMEOUT_S`, else [`DEFAULT_TIMEOUT_S`].
fn default_timeout() -> Result<std::time::Duration, EnvError> {
    match std::env::var("CREST_BRIDGE_TIMEOUT_S") {
        Err(_) => Ok(std::time::Duration::from_secs_f64(DEFAULT_TIMEOUT_S)),
        Ok(v) => match v.trim().parse::<f64>() {
            Ok(s) if s.is_finite() && s > 0.0 => Ok(std::time::Duration::from_secs_f64(s)),
            _ => Err(EnvError::Runtime(format!("CREST_BRIDGE_TIMEOUT_S={v:?} is not a positive number of seconds"))),
        },
    }
}

/// Whether `id` is one this crate builds (`gym:` or `metadrive:` prefix); the CLI sends
/// those to [`make`] and the rest to `crest_env::make_with`.
pub fn is_bridge_id(id: &str) -> bool {
    id.starts_with("gym:") || id.starts_with("metadrive:")
}

pub(crate) fn parse_id(id: &str) -> Result<(Kind, &str), EnvError> {
    if let Some(g) = id.strip_prefix("gym:")
        && !g.trim().is_empty()
    {
        return Ok((Kind::Gym, g));
    }
    if let Some(m) = id.strip_prefix("metadrive:")
        && METADRIVE_IDS.contains(&m)
    {
        return Ok((Kind::MetaDrive, m));
    }
    Err(EnvError::UnknownId(id.to_string()))
}

/// Builds the Python env `id` (`gym:<Gymnasium id>` or `metadrive:<id>`) with `key=value`
/// config overrides, the way `crest_env::make_with` takes them. Starts one worker process.
pub fn make<'a>(id: &str, overrides: impl IntoIterator<Item = (&'a str, &'a str)>) -> Result<Box<dyn Env>, EnvError> {
    Ok(Box::new(BridgeEnv::new(id, overrides, &BridgeOptions::default())?))
}

/// `n` copies of `id` as one [`VecEnv`] (`threaded`: step the workers concurrently). The
/// workers start in parallel (MetaDrive takes ~2 s to import).
pub fn make_vec<'a>(
    id: &str,
    overrides: impl IntoIterator<Item = (&'a str, &'a str)>,
    n: usize,
    threaded: bool,
) -> Result<VecEnv, EnvError> {
    if n == 0 {
        return Err(EnvError::Config("a vector env needs at least one env".into()));
    }
    let overrides: Vec<(&str, &str)> = overrides.into_iter().collect();
    let opts = BridgeOptions::default();
    let pending = (0..n).map(|_| env::Pending::start(id, overrides.iter().copied(), &opts)).collect::<Result<Vec<_>, _>>()?;
    let envs = pending.into_iter().map(|p| p.finish().map(|e| Box::new(e) as Box<dyn Env>)).collect::<Result<Vec<_>, _>>()?;
    Ok(VecEnv::new(envs, threaded))
}

/// The repo root: `$CREST_ROOT`, else the first ancestor of the current directory or of the
/// executable that holds [`WORKER_SCRIPT`].
pub fn find_root() -> Result<PathBuf, EnvError> {
    if let Some(r) = std::env::var_os("CREST_ROOT").filter(|r| !r.is_empty()) {
        return Ok(PathBuf::from(r));
    }
    let mut starts: Vec<PathBuf> = Vec::new();
    if let Ok(d) = std::env::current_dir() {
        starts.push(d);
    }
    if let Some(d) = std::env::current_exe().ok().and_then(|e| e.parent().map(Path::to_path_buf)) {
        starts.push(d);
    }
    starts.iter().flat_map(|s| s.ancestors()).find(|d| d.join(WORKER_SCRIPT).is_file()).map(Path::to_path_buf).ok_or_else(|| {
        EnvError::Runtime(format!(
            "cannot find the repo root (a directory holding {WORKER_SCRIPT}) above the current directory \
                 or the executable; set CREST_ROOT"
        ))
    })
}

/// The interpreter: `$CREST_PYTHON`, else `<root>/.venv/bin/python` if it exists, else
/// `$VIRTUAL_ENV/bin/python`, else `python3` (found on `PATH`).
pub fn find_python(root: &Path) -> PathBuf {
    let var = |name: &str| std::env::var_os(name).filter(|p| !p.is_empty()).map(PathBuf::from);
    if let Some(p) = var("CREST_PYTHON") {
        return p;
    }
    let venv = root.join(".venv/bin/python");
    if venv.exists() {
        return venv;
    }
    var("VIRTUAL_ENV").map(|v| v.join("bin/python")).unwrap_or_else(|| PathBuf::from("python3"))
}
