//! `MountainCarContinuous-v0`, with Gymnasium 1.0's exact dynamics, reward, limit and reset.
//!
//! State (position [m-like units], velocity) computed in `f64` and stored rounded to `f32`
//! after every step, as Gymnasium does. Force = clip(a, −1, 1); velocity += force·0.0015 −
//! 0.0025·cos(3·position), clipped to ±0.07; position += velocity, clipped to [−1.2, 0.6]; at
//! the left wall a negative velocity is zeroed. Terminated when position ≥ 0.45 and velocity ≥ 0.
//! Reward = 100·[terminated] − 0.1·a² with the *unclipped* action. Reset: position ~
//! U[−0.6, −0.4], velocity 0. Truncated after 999 steps (Gymnasium's `TimeLimit`, which may
//! report `terminated` and `truncated` together).

use crate::api::{BoxSpace, Env, EnvError, Event, Info, Step, validate_action};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Leftmost position.
pub const MIN_POSITION: f64 = -1.2;
/// Rightmost position.
pub const MAX_POSITION: f64 = 0.6;
/// Speed limit [per step].
pub const MAX_SPEED: f64 = 0.07;
/// Position of the flag.
pub const GOAL_POSITION: f64 = 0.45;
/// Minimum velocity at the flag.
pub const GOAL_VELOCITY: f64 = 0.0;
/// Engine power.
pub const POWER: f64 = 0.0015;
/// Time limit [steps].
pub const MAX_EPISODE_STEPS: usize = 999;

/// The continuous mountain-car task.
#[derive(Debug, Clone)]
pub struct MountainCarContinuous {
    /// Position.
    pub position: f64,
    /// Velocity.
    pub velocity: f64,
    steps: usize,
    rng: ChaCha8Rng,
    obs_space: BoxSpace,
    act_space: BoxSpace,
}

impl Default for MountainCarContinuous {
    fn default() -> Self {
        Self::new()
    }
}

impl MountainCarContinuous {
    /// A car at the valley floor, with an RNG seeded by 0 until the first `reset`.
    pub fn new() -> Self {
        Self {
            position: -0.5,
            velocity: 0.0,
            steps: 0,
            rng: ChaCha8Rng::seed_from_u64(0),
            obs_space: BoxSpace::new(vec![MIN_POSITION as f32, -MAX_SPEED as f32], vec![MAX_POSITION as f32, MAX_SPEED as f32]),
            act_space: BoxSpace::uniform(1, -1.0, 1.0),
        }
    }
}

impl Env for MountainCarContinuous {
    fn id(&self) -> &str {
        "MountainCarContinuous-v0"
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
        self.position = self.rng.random_range(-0.6..-0.4);
        self.velocity = 0.0;
        self.steps = 0;
        obs[0] = self.position as f32;
        obs[1] = self.velocity as f32;
        Ok(Info::default())
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Result<Step, EnvError> {
        validate_action(action, 1)?;
        let a = action[0] as f64;
        let force = a.clamp(-1.0, 1.0);
        let mut velocity = self.velocity + force * POWER - 0.0025 * (3.0 * self.position).cos();
        velocity = velocity.clamp(-MAX_SPEED, MAX_SPEED);
        let mut position = (self.position + velocity).clamp(MIN_POSITION, MAX_POSITION);
        if position == MIN_POSITION && velocity < 0.0 {
            velocity = 0.0;
        }
        // Gymnasium stores the state as float32 after each step.
        position = position as f32 as f64;
        velocity = velocity as f32 as f64;
        self.position = position;
        self.velocity = velocity;
        self.steps += 1;
        let terminated = position >= GOAL_POSITION && velocity >= GOAL_VELOCITY;
        let reward = if terminated { 100.0 } else { 0.0 } - 0.1 * a * a;
        obs[0] = position as f32;
        obs[1] = velocity as f32;
        let mut info = Info::default();
        if terminated {
            info.events.insert(Event::Success);
        }
        let truncated = self.steps >= MAX_EPISODE_STEPS;
        if truncated {
            info.events.insert(Event::MaxStep);
        }
        Ok(Step { reward, terminated, truncated, info })
    }

    fn snapshot(&mut self) -> Option<Vec<u8>> {
        let mut w = crate::snapshot::Writer::default();
        w.f64(self.position).f64(self.velocity).u64(self.steps as u64).rng(&self.rng);
        Some(w.0)
    }

    fn restore(&mut self, state: &[u8], obs: &mut [f32]) -> Result<(), EnvError> {
        let mut r = crate::snapshot::Reader(state);
        (self.position, self.velocity, self.steps, self.rng) = (r.f64()?, r.f64()?, r.u64()? as usize, r.rng()?);
        r.finish()?;
        obs[0] = self.position as f32;
        obs[1] = self.velocity as f32;
        Ok(())
    }
}
