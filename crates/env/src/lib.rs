//! `crest-env`: the environment side of crest-rl.
//!
//! - [`api`]: the [`Env`] trait with Gymnasium semantics, [`BoxSpace`], typed [`Info`] with
//!   named [`Event`]s;
//! - [`vec_env`]: [`VecEnv`], N copies with auto-reset that keeps the final observation;
//! - [`check`]: the env checker run on every shipped env;
//! - [`classic`]: Pendulum-v1 and MountainCarContinuous-v0 with Gymnasium's exact dynamics;
//! - [`make`] and [`registry`]: envs by id.

pub mod api;
pub mod check;
pub mod classic;
pub mod vec_env;

pub use api::{BoxSpace, Env, EnvError, Event, EventSet, Info, Step};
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
    for (id, summary) in [
        ("Pendulum-v1", "Gymnasium's inverted-pendulum swing-up (exact port)"),
        ("MountainCarContinuous-v0", "Gymnasium's continuous mountain car (exact port)"),
    ] {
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
    match id {
        "Pendulum-v1" => Ok(Box::new(classic::Pendulum::new())),
        "MountainCarContinuous-v0" => Ok(Box::new(classic::MountainCarContinuous::new())),
        _ => Err(EnvError::UnknownId(id.to_string())),
    }
}
