//! Test envs shared by the on-policy tests.

use crest_env::BoxSpace;

/// Observation `[k]` (steps since reset), reward `reward(k)`, truncated after `horizon` steps;
/// observation and action boxes are `space`.
pub struct Ticker {
    /// Steps since reset.
    pub k: f32,
    /// Observation and action box (one coordinate).
    pub space: BoxSpace,
    /// Steps until the time-out.
    pub horizon: f32,
    /// Reward of the step that reaches `k`.
    pub reward: fn(f32) -> f64,
}

impl crest_env::Env for Ticker {
    fn id(&self) -> &str {
        "Ticker"
    }
    fn observation_space(&self) -> &BoxSpace {
        &self.space
    }
    fn action_space(&self) -> &BoxSpace {
        &self.space
    }
    fn max_episode_steps(&self) -> usize {
        self.horizon as usize
    }
    fn reset(&mut self, _: Option<u64>, obs: &mut [f32]) -> Result<crest_env::Info, crest_env::EnvError> {
        self.k = 0.0;
        obs[0] = 0.0;
        Ok(crest_env::Info::default())
    }
    fn step(&mut self, _: &[f32], obs: &mut [f32]) -> Result<crest_env::Step, crest_env::EnvError> {
        self.k += 1.0;
        obs[0] = self.k;
        Ok(crest_env::Step { reward: (self.reward)(self.k), truncated: self.k >= self.horizon, ..crest_env::Step::default() })
    }
}
