//! The algorithms, one readable file each.

pub mod ddpg;
pub mod ppo;
pub mod sac;
pub mod td3;

pub use ddpg::{Ddpg, DdpgConfig};
pub use ppo::{Ppo, PpoConfig};
pub use sac::{Sac, SacConfig};
pub use td3::{Td3, Td3Config};
