//! The environment contract, with Gymnasium semantics.
//!
//! `reset(seed) -> (obs, info)` and `step(action) -> (obs, reward, terminated, truncated, info)`
//! as in Gymnasium, except that the observation is written into a caller-owned buffer so that
//! stepping never allocates.

use std::fmt;

/// A box in ℝⁿ: every coordinate between its `low` and `high` bound (Gymnasium `Box`).
#[derive(Debug, Clone, PartialEq)]
pub struct BoxSpace {
    /// Lower bounds, one per coordinate (may be `-inf`).
    pub low: Vec<f32>,
    /// Upper bounds, one per coordinate (may be `inf`).
    pub high: Vec<f32>,
}

impl BoxSpace {
    /// A box with the given bounds.
    pub fn new(low: Vec<f32>, high: Vec<f32>) -> Self {
        assert_eq!(low.len(), high.len(), "bounds differ in length");
        Self { low, high }
    }
    /// The box `[low, high]ⁿ`.
    pub fn uniform(n: usize, low: f32, high: f32) -> Self {
        Self::new(vec![low; n], vec![high; n])
    }
    /// Number of coordinates.
    pub fn dim(&self) -> usize {
        self.low.len()
    }
    /// Whether `x` has the right length and lies inside the box.
    pub fn contains(&self, x: &[f32]) -> bool {
        x.len() == self.dim() && x.iter().zip(&self.low).zip(&self.high).all(|((v, l), h)| *v >= *l && *v <= *h)
    }
    /// Half-width of each coordinate, `(high − low)/2` (the "action scale" of CleanRL/SB3).
    pub fn scale(&self) -> Vec<f32> {
        self.low.iter().zip(&self.high).map(|(l, h)| (h - l) / 2.0).collect()
    }
    /// Centre of each coordinate, `(high + low)/2`.
    pub fn centre(&self) -> Vec<f32> {
        self.low.iter().zip(&self.high).map(|(l, h)| (h + l) / 2.0).collect()
    }
}

/// A named thing that happened during a step, as MetaDrive names them in `info`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Event {
    /// A goal of a non-driving task was reached (e.g. MountainCar's flag).
    Success,
    /// The ego reached its destination (MetaDrive `arrive_dest`).
    ArriveDest,
    /// The ego left the drivable area (MetaDrive `out_of_road`).
    OutOfRoad,
    /// The ego hit another vehicle (MetaDrive `crash_vehicle`).
    CrashVehicle,
    /// The ego hit a static object (MetaDrive `crash_object`).
    CrashObject,
    /// The ego hit a building (MetaDrive `crash_building`).
    CrashBuilding,
    /// The ego hit the sidewalk (MetaDrive `crash_sidewalk`).
    CrashSidewalk,
    /// The episode reached the env's step limit (MetaDrive `max_step`, Gymnasium `TimeLimit`).
    MaxStep,
}

impl Event {
    /// Every event, in the priority order used to name an episode's termination reason.
    pub const ALL: [Event; 8] = [
        Event::Success,
        Event::ArriveDest,
        Event::CrashVehicle,
        Event::CrashObject,
        Event::CrashBuilding,
        Event::CrashSidewalk,
        Event::OutOfRoad,
        Event::MaxStep,
    ];

    /// The event's name, as MetaDrive's `info` key.
    pub fn name(self) -> &'static str {
        match self {
            Event::Success => "success",
            Event::ArriveDest => "arrive_dest",
            Event::OutOfRoad => "out_of_road",
            Event::CrashVehicle => "crash_vehicle",
            Event::CrashObject => "crash_object",
            Event::CrashBuilding => "crash_building",
            Event::CrashSidewalk => "crash_sidewalk",
            Event::MaxStep => "max_step",
        }
    }
}

/// A set of [`Event`]s, as a bit set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct EventSet(u16);

impl EventSet {
    /// The empty set.
    pub const EMPTY: EventSet = EventSet(0);
    /// Adds an event.
    pub fn insert(&mut self, e: Event) {
        self.0 |= 1 << e as u8;
    }
    /// Whether the set holds `e`.
    pub fn contains(self, e: Event) -> bool {
        self.0 & (1 << e as u8) != 0
    }
    /// Whether the set is empty.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }
    /// The events in the set, in [`Event::ALL`] order.
    pub fn iter(self) -> impl Iterator<Item = Event> {
        Event::ALL.into_iter().filter(move |e| self.contains(*e))
    }
    /// Whether the task counts this as a success (`success` or `arrive_dest`).
    pub fn is_success(self) -> bool {
        self.contains(Event::Success) || self.contains(Event::ArriveDest)
    }
}

impl FromIterator<Event> for EventSet {
    fn from_iter<I: IntoIterator<Item = Event>>(iter: I) -> Self {
        let mut s = EventSet::EMPTY;
        iter.into_iter().for_each(|e| s.insert(e));
        s
    }
}

/// Typed per-step information (Gymnasium's `info` dict).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Info {
    /// The events of this step.
    pub events: EventSet,
    /// MetaDrive's numeric `info` keys, for the driving envs (`None` for the others).
    pub drive: Option<DriveInfo>,
}

/// The numeric keys of MetaDrive's step `info` (docs/metadrive-task.md#info) that [`EventSet`] does
/// not hold.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DriveInfo {
    /// Scenario seed of the episode (`env_seed`).
    pub env_seed: u64,
    /// Travelled length along the reference lanes / route length (`route_completion`) [-].
    pub route_completion: f64,
    /// Ego speed (`velocity`) [m/s].
    pub velocity: f64,
    /// Last normalised steering command in [−1, 1] (`steering`) [-].
    pub steering: f64,
    /// Last normalised throttle (> 0) / brake (< 0) command in [−1, 1] (`acceleration`) [-].
    pub acceleration: f64,
    /// SafeRL cost of the step (`cost`) [-].
    pub cost: f64,
    /// The dense reward before any terminal replacement (`step_reward`) [-].
    pub step_reward: f64,
    /// Undiscounted return of the episode so far, this step included (`episode_reward`) [-].
    pub episode_reward: f64,
    /// Steps taken in the episode, this one included (`episode_length`) [steps].
    pub episode_length: u64,
    /// Any crash flag (`crash`: vehicle, object, building, human or sidewalk).
    pub crash: bool,
    /// The episode's cost so far, this step's included: `SafeMetaDriveEnv`'s `total_cost`,
    /// `None` in the envs whose MetaDrive class does not report it [-].
    pub total_cost: Option<f64>,
}

/// The outcome of one [`Env::step`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Step {
    /// Reward of the transition.
    pub reward: f64,
    /// The episode ended in a terminal state (no bootstrapping past it).
    pub terminated: bool,
    /// The episode was cut short, e.g. by a time limit (bootstrap from the final observation).
    pub truncated: bool,
    /// What happened.
    pub info: Info,
}

impl Step {
    /// Whether the episode is over.
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// Why an environment call failed.
#[derive(Debug, Clone, PartialEq)]
pub enum EnvError {
    /// No env has this id.
    UnknownId(String),
    /// The action has the wrong length or is not finite.
    InvalidAction(String),
    /// The env's configuration is invalid.
    Config(String),
    /// The env failed while running (e.g. an external simulator died).
    Runtime(String),
}

impl fmt::Display for EnvError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EnvError::UnknownId(id) => write!(f, "unknown env id `{id}` (see `crest-rl envs`)"),
            EnvError::InvalidAction(m) => write!(f, "invalid action: {m}"),
            EnvError::Config(m) => write!(f, "invalid env config: {m}"),
            EnvError::Runtime(m) => write!(f, "env failed: {m}"),
        }
    }
}

impl std::error::Error for EnvError {}

/// Checks that `action` has `dim` finite coordinates.
pub fn validate_action(action: &[f32], dim: usize) -> Result<(), EnvError> {
    if action.len() != dim {
        return Err(EnvError::InvalidAction(format!("expected {dim} values, got {}", action.len())));
    }
    if let Some(i) = action.iter().position(|v| !v.is_finite()) {
        return Err(EnvError::InvalidAction(format!("coordinate {i} is {}", action[i])));
    }
    Ok(())
}

/// A reinforcement-learning environment with continuous observations and actions.
pub trait Env: Send {
    /// The registered id (e.g. `Pendulum-v1`).
    fn id(&self) -> &str;
    /// Observation bounds; the observation length is its `dim()`.
    fn observation_space(&self) -> &BoxSpace;
    /// Action bounds; actions outside are clipped by the env, as Gymnasium's envs do.
    fn action_space(&self) -> &BoxSpace;
    /// Steps after which the episode is truncated (Gymnasium `max_episode_steps`).
    fn max_episode_steps(&self) -> usize;
    /// Starts an episode and writes its first observation into `obs`.
    ///
    /// `Some(seed)` re-seeds the env's RNG, as Gymnasium's `reset(seed=...)`; `None` continues
    /// the env's own RNG stream.
    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<Info, EnvError>;
    /// Applies `action`, writes the next observation into `obs`, and reports the transition.
    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Result<Step, EnvError>;
    /// The env's whole state as bytes, so a run can be resumed exactly; `None` when it cannot be
    /// saved at this moment (a driving episode is saved only at its first step) or at all.
    fn snapshot(&mut self) -> Option<Vec<u8>> {
        None
    }
    /// Restores a [`Env::snapshot`] and writes the current observation into `obs`.
    fn restore(&mut self, _state: &[u8], _obs: &mut [f32]) -> Result<(), EnvError> {
        Err(EnvError::Runtime(format!("{} cannot restore a snapshot", self.id())))
    }
}
