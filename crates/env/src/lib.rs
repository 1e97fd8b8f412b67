//! `crest-env`: the environment side of crest-rl.
//!
//! - [`api`]: the [`Env`] trait with Gymnasium semantics, [`BoxSpace`], typed [`Info`] with
//!   named [`Event`]s;
//! - [`vec_env`]: [`VecEnv`], N copies with auto-reset that keeps the final observation;
//! - [`check`]: the env checker run on every shipped env;
//! - [`classic`]: Pendulum-v1 and MountainCarContinuous-v0 with Gymnasium's exact dynamics;
//! - [`drive`]: the MetaDrive task on `crest-sim` (`MetaDrive-v0`, `MetaDrive-Tut-*`);
//! - [`make`], [`make_with`] and [`registry`]: envs by id.

pub mod api;
pub mod check;
pub mod classic;
pub mod drive;
pub mod snapshot;
pub mod vec_env;

pub use api::{BoxSpace, DriveInfo, Env, EnvError, Event, EventSet, Info, Step};
pub use vec_env::VecEnv;

/// What `crest-rl envs` lists about an env id.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EnvSpec {
    /// The id passed to [`make`].
    pub id: &'static str,
    /// Observation length.
    pub obs_dim: usize,
    /// Action length.
    pub action_dim: usize,
    /// Time limit [steps].
    pub max_episode_steps: usize,
    /// One line on what the task is.
    pub summary: &'static str,
}

/// The built-in env ids, in the order `crest-rl envs` lists them.
pub fn registry() -> Vec<EnvSpec> {
    let mut out = Vec::new();
    let classic = [
        ("Pendulum-v1", "Gymnasium's inverted-pendulum swing-up (exact port)"),
        ("MountainCarContinuous-v0", "Gymnasium's continuous mountain car (exact port)"),
    ];
    for (id, summary) in classic.into_iter().chain(drive::DRIVE_IDS) {
        let env = make(id).expect("registered ids construct");
        out.push(EnvSpec {
            id,
            obs_dim: env.observation_space().dim(),
            action_dim: env.action_space().dim(),
            max_episode_steps: env.max_episode_steps(),
            summary,
        });
    }
    out
}

/// Builds the env registered as `id`.
pub fn make(id: &str) -> Result<Box<dyn Env>, EnvError> {
    make_with(id, std::iter::empty())
}

/// Builds the env registered as `id` with `key=value` config overrides (the CLI's
/// `--set key=value`; see [`drive::DriveConfig::set`]). Envs without a config reject any
/// override with [`EnvError::Config`].
pub fn make_with<'a>(id: &str, overrides: impl IntoIterator<Item = (&'a str, &'a str)>) -> Result<Box<dyn Env>, EnvError> {
    if drive::DriveConfig::preset(id).is_some() {
        return Ok(Box::new(drive::DriveEnv::from_id(id, overrides)?));
    }
    let env: Box<dyn Env> = match id {
        "Pendulum-v1" => Box::new(classic::Pendulum::new()),
        "MountainCarContinuous-v0" => Box::new(classic::MountainCarContinuous::new()),
        _ => return Err(EnvError::UnknownId(id.to_string())),
    };
    if let Some((k, _)) = overrides.into_iter().next() {
        return Err(EnvError::Config(format!("{id} has no config keys (got `{k}`)")));
    }
    Ok(env)
}
