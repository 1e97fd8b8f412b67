//! The clone (crest-sim) against real MetaDrive on the same scenarios.
//!
//! ```text
//!   export    MetaDrive's scenarios as types (export.rs): blocks, lanes, route, spawn,
//!             traffic initial states, recorded rollouts → crest_sim::import::ScenarioSpec
//!   open loop the same action sequences in both simulators (open_loop.rs): position and
//!             heading drift, speed error, termination reason
//!   replay    MetaDrive's recorded states put into the clone step by step (replay.rs):
//!             observation per dimension, reward, events, navigation
//!   study     the whole comparison over a seed range (study.rs), calling MetaDrive through
//!             the caller's exporter (the CLI runs python/runtime/export_scenario.py)
//!   report    the typed results (Serialize, for --json) and their Markdown (report.rs)
//! ```
//!
//! This crate touches no file and starts no process: MetaDrive is reached only through
//! the exporter function the caller passes to [`study::run`]. What the comparisons found and
//! fixed is written up by hand in `docs/fidelity.md`.

pub mod export;
pub mod open_loop;
pub mod replay;
pub mod report;
pub mod study;

/// The env compared (the course's Hard env; its scenarios are seeds 1000–1019).
pub const ENV_ID: &str = "MetaDrive-Tut-Hard-v0";

/// What can go wrong in a comparison.
#[derive(Debug)]
pub enum FidelityError {
    /// The exporter's output does not have the expected shape.
    Export(String),
    /// A scenario could not be imported or built into a world.
    Import {
        /// Scenario seed.
        seed: u64,
        /// Why.
        why: String,
    },
    /// The clone failed on a scenario.
    Clone(String),
    /// The caller's exporter failed (its message).
    Exporter(String),
}

impl std::fmt::Display for FidelityError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FidelityError::Export(e) => write!(f, "the exporter's output: {e}"),
            FidelityError::Import { seed, why } => write!(f, "seed {seed}: {why}"),
            FidelityError::Clone(e) => write!(f, "the clone: {e}"),
            FidelityError::Exporter(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for FidelityError {}
