//! `crest-sim`: a fast clone of the MetaDrive driving simulator, as a plain library.
//!
//! It is a deterministic function of (map config, scenario seed, controls).
//! It knows nothing of reinforcement learning, tensors, files or pixels:
//! the `crest-env` crate wraps it as an RL task.

pub mod expert;
pub mod geom;
pub mod import;
pub mod navigation;
pub mod np_random;
pub mod objects;
pub mod road;
pub mod sensors;
pub mod traffic;
pub mod vehicle;
pub mod world;
