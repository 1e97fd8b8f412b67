//! Gymnasium's classic-control tasks with continuous actions, for fast algorithm tests.

pub mod mountain_car;
pub mod pendulum;

pub use mountain_car::MountainCarContinuous;
pub use pendulum::Pendulum;
