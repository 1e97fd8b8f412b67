//! `Pendulum-v1`, with Gymnasium 1.0's exact dynamics, constants, reward, limit and reset.
//!
//! State (θ [rad], θ̇ [rad/s]) in `f64`; observation `[cos θ, sin θ, θ̇]` as `f32`.
//! Cost `angle_normalize(θ)² + 0.1 θ̇² + 0.001 u²`, reward = −cost; the torque `u` is clipped to
//! ±2 [N·m]; θ̇ is clipped to ±8 [rad/s]; θ is never wrapped. Reset draws θ ~ U[−π, π],
//! θ̇ ~ U[−1, 1]. Truncated after 200 steps; never terminates.

use crate::api::{BoxSpace, Env, EnvError, Info, Step, validate_action};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

/// Maximum angular speed [rad/s].
pub const MAX_SPEED: f64 = 8.0;
/// Maximum torque [N·m].
pub const MAX_TORQUE: f64 = 2.0;
/// Integration step [s].
pub const DT: f64 = 0.05;
/// Gravity [m/s²] (Gymnasium's default `g=10.0`).
pub const G: f64 = 10.0;
/// Mass [kg].
pub const M: f64 = 1.0;
/// Length [m].
pub const L: f64 = 1.0;
/// Time limit [steps].
pub const MAX_EPISODE_STEPS: usize = 200;

/// The inverted-pendulum swing-up task.
#[derive(Debug, Clone)]
pub struct Pendulum {
    /// Angle θ [rad], 0 = upright.
    pub theta: f64,
    /// Angular velocity θ̇ [rad/s].
    pub theta_dot: f64,
    steps: usize,
    rng: ChaCha8Rng,
    obs_space: BoxSpace,
    act_space: BoxSpace,
}

impl Default for Pendulum {
    fn default() -> Self {
        Self::new()
    }
}

impl Pendulum {
    /// A pendulum at rest, upright, with an RNG seeded by 0 until the first `reset`.
    pub fn new() -> Self {
        Self {
            theta: 0.0,
            theta_dot: 0.0,
            steps: 0,
            rng: ChaCha8Rng::seed_from_u64(0),
            obs_space: BoxSpace::new(vec![-1.0, -1.0, -MAX_SPEED as f32], vec![1.0, 1.0, MAX_SPEED as f32]),
            act_space: BoxSpace::uniform(1, -MAX_TORQUE as f32, MAX_TORQUE as f32),
        }
    }

    fn write_obs(&self, obs: &mut [f32]) {
        obs[0] = self.theta.cos() as f32;
        obs[1] = self.theta.sin() as f32;
        obs[2] = self.theta_dot as f32;
    }
}

/// Gymnasium's `angle_normalize`: `((x + π) mod 2π) − π`.
fn angle_normalize(x: f64) -> f64 {
    (x + PI).rem_euclid(2.0 * PI) - PI
}

impl Env for Pendulum {
    fn id(&self) -> &str {
        "Pendulum-v1"
    }
    fn observation_space(&self) -> &BoxSpace {
        &self.obs_space
    }
    fn action_space(&self) -> &BoxSpace {
        &self.act_space
    }
    fn max_episode_steps(&self) -> usize {
        MAX_EPISODE_STEPS
    }

    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<Info, EnvError> {
        if let Some(s) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(s);
        }
        self.theta = self.rng.random_range(-PI..PI);
        self.theta_dot = self.rng.random_range(-1.0..1.0);
        self.steps = 0;
        self.write_obs(obs);
        Ok(Info::default())
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Result<Step, EnvError> {
        validate_action(action, 1)?;
        let u = (action[0] as f64).clamp(-MAX_TORQUE, MAX_TORQUE);
        let (th, thdot) = (self.theta, self.theta_dot);
        let cost = angle_normalize(th).powi(2) + 0.1 * thdot * thdot + 0.001 * u * u;
        let new_thdot = (thdot + (3.0 * G / (2.0 * L) * th.sin() + 3.0 / (M * L * L) * u) * DT).clamp(-MAX_SPEED, MAX_SPEED);
        self.theta = th + new_thdot * DT;
        self.theta_dot = new_thdot;
        self.steps += 1;
        self.write_obs(obs);
        let mut info = Info::default();
        let truncated = self.steps >= MAX_EPISODE_STEPS;
        if truncated {
            info.events.insert(crate::api::Event::MaxStep);
        }
        Ok(Step { reward: -cost, terminated: false, truncated, info })
    }

    fn snapshot(&mut self) -> Option<Vec<u8>> {
        let mut w = crate::snapshot::Writer::default();
        w.f64(self.theta).f64(self.theta_dot).u64(self.steps as u64).rng(&self.rng);
        Some(w.0)
    }

    fn restore(&mut self, state: &[u8], obs: &mut [f32]) -> Result<(), EnvError> {
        let mut r = crate::snapshot::Reader(state);
        (self.theta, self.theta_dot, self.steps, self.rng) = (r.f64()?, r.f64()?, r.u64()? as usize, r.rng()?);
        r.finish()?;
        self.write_obs(obs);
        Ok(())
    }
}
