//! Reward, cost and termination of MetaDriveEnv (docs/metadrive-task.md#reward and
//! #events-and-termination), as plain functions of the step's geometric quantities and events.
//! The `#…` references in this file are sections of docs/metadrive-task.md.
//!
//! * dense (#reward): `driving_reward · Δs · f_lat · positive_road
//!   + speed_reward · (speed_km_h / max_speed_km_h) · positive_road`;
//! * terminal replacement (#reward): the first of arrive_dest, out_of_road, crash_vehicle,
//!   crash_object, crash_sidewalk *replaces* the dense value;
//! * cost (#events-and-termination): out_of_road, else crash_vehicle, else crash_object;
//! * terminated (#events-and-termination): arrive_dest ∨ (out_of_road ∧ out_of_road_done) ∨
//!   (crash_vehicle ∧ crash_vehicle_done) ∨ (crash_object ∧ crash_object_done) ∨ crash_building.

use super::config::{DriveConfig, HorizonAs};
use crate::api::{Event, EventSet};

/// The reward of one step, by component.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RewardTerms {
    /// Progress term `driving_reward · Δs · f_lat · positive_road` [-] (Δs in m).
    pub driving: f64,
    /// Speed term `speed_reward · speed_km_h / max_speed_km_h · positive_road` [-].
    pub speed: f64,
    /// `driving + speed`, MetaDrive's `info["step_reward"]` [-].
    pub dense: f64,
    /// The terminal value that replaced `dense`, if an event fired (#reward) [-].
    pub terminal: Option<f64>,
    /// The reward returned: `terminal` if set, else `dense` [-].
    pub total: f64,
    /// SafeRL cost of the step, MetaDrive's `info["cost"]` [-].
    pub cost: f64,
}

/// The lateral factor (#reward) `clip(1 − 2|d|/w, 0, 1)` (`d` lateral offset [m] on the reference
/// lane, `w` its width [m]) if `use_lateral_reward`, else 1. A non-positive width gives 0.
pub fn lateral_factor(lateral: f64, lane_width: f64, use_lateral_reward: bool) -> f64 {
    if !use_lateral_reward {
        return 1.0;
    }
    if lane_width.is_nan() || lane_width <= 0.0 {
        return 0.0;
    }
    (1.0 - 2.0 * lateral.abs() / lane_width).clamp(0.0, 1.0)
}

/// The step's reward (#reward) and cost (#events-and-termination).
///
/// * `progress` — `s_t − s_{t−1}` [m]: longitudinal coordinates of the current and the previous
///   ego position, both on the current reference lane ℓ;
/// * `speed_km_h`, `max_speed_km_h` — ego speed and its class' top speed (80) [km/h];
/// * `lateral_factor` — from [`lateral_factor`];
/// * `positive_road` — +1, or −1 when ℓ's road is a negative road (never in single-agent PG);
/// * `events` — this step's events.
pub fn reward(
    progress: f64,
    speed_km_h: f64,
    max_speed_km_h: f64,
    lateral_factor: f64,
    positive_road: f64,
    events: EventSet,
    cfg: &DriveConfig,
) -> RewardTerms {
    let driving = cfg.driving_reward * progress * lateral_factor * positive_road;
    let speed = if max_speed_km_h > 0.0 { cfg.speed_reward * (speed_km_h / max_speed_km_h) * positive_road } else { 0.0 };
    let dense = driving + speed;
    let terminal = if events.contains(Event::ArriveDest) {
        Some(cfg.success_reward)
    } else if events.contains(Event::OutOfRoad) {
        Some(-cfg.out_of_road_penalty)
    } else if events.contains(Event::CrashVehicle) {
        Some(-cfg.crash_vehicle_penalty)
    } else if events.contains(Event::CrashObject) {
        Some(-cfg.crash_object_penalty)
    } else if events.contains(Event::CrashSidewalk) {
        Some(-cfg.crash_sidewalk_penalty)
    } else {
        None
    };
    RewardTerms { driving, speed, dense, terminal, total: terminal.unwrap_or(dense), cost: cost(events, cfg) }
}

/// The step's cost (#events-and-termination): `out_of_road_cost` if out of road, else
/// `crash_vehicle_cost` on a vehicle crash, else `crash_object_cost` on an object crash, else 0.
pub fn cost(events: EventSet, cfg: &DriveConfig) -> f64 {
    if events.contains(Event::OutOfRoad) {
        cfg.out_of_road_cost
    } else if events.contains(Event::CrashVehicle) {
        cfg.crash_vehicle_cost
    } else if events.contains(Event::CrashObject) {
        cfg.crash_object_cost
    } else {
        0.0
    }
}

/// `(terminated, truncated)` of a step with these events (#events-and-termination). `MaxStep`
/// terminates under [`HorizonAs::Terminated`] (md-0.4.1.2) and truncates under
/// [`HorizonAs::Truncated`] (md-0.4.3), and sets both under [`HorizonAs::Both`] (md-0.4.3 with
/// `truncate_as_terminate`); both flags can also be set when an episode fails on its last step.
pub fn done(events: EventSet, cfg: &DriveConfig) -> (bool, bool) {
    let mut terminated = events.contains(Event::ArriveDest)
        || (events.contains(Event::OutOfRoad) && cfg.out_of_road_done)
        || (events.contains(Event::CrashVehicle) && cfg.crash_vehicle_done)
        || (events.contains(Event::CrashObject) && cfg.crash_object_done)
        || events.contains(Event::CrashBuilding);
    let mut truncated = false;
    if events.contains(Event::MaxStep) {
        match cfg.horizon_as {
            HorizonAs::Terminated => terminated = true,
            HorizonAs::Truncated => truncated = true,
            HorizonAs::Both => (terminated, truncated) = (true, true),
        }
    }
    (terminated, truncated)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(list: &[Event]) -> EventSet {
        list.iter().copied().collect()
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn dense_reward_is_progress_plus_speed_term() {
        // #reward: r = 1.0·Δs + 0.1·v/80 with the defaults.
        let c = DriveConfig::default();
        let r = reward(0.8, 40.0, 80.0, 1.0, 1.0, EventSet::EMPTY, &c);
        assert!(close(r.driving, 0.8) && close(r.speed, 0.05) && close(r.dense, 0.85) && close(r.total, 0.85));
        assert_eq!((r.terminal, r.cost), (None, 0.0));
        // Going backwards along ℓ is negative progress.
        assert!(close(reward(-0.3, 0.0, 80.0, 1.0, 1.0, EventSet::EMPTY, &c).total, -0.3));
        // positive_road = −1 flips both terms.
        assert!(close(reward(0.8, 40.0, 80.0, 1.0, -1.0, EventSet::EMPTY, &c).total, -0.85));
        // Custom coefficients.
        let c2 = DriveConfig { driving_reward: 2.0, speed_reward: 0.5, ..c };
        assert!(close(reward(1.0, 80.0, 80.0, 0.5, 1.0, EventSet::EMPTY, &c2).total, 2.0 * 0.5 + 0.5));
    }

    #[test]
    fn lateral_factor_clips_and_is_off_by_default() {
        // #reward: f_lat = clip(1 − 2|d|/w, 0, 1) if use_lateral_reward else 1.
        assert_eq!(lateral_factor(1.0, 3.5, false), 1.0);
        assert!(close(lateral_factor(0.0, 3.5, true), 1.0));
        assert!(close(lateral_factor(0.875, 3.5, true), 0.5));
        assert!(close(lateral_factor(-0.875, 3.5, true), 0.5));
        assert_eq!(lateral_factor(2.0, 3.5, true), 0.0);
        assert_eq!(lateral_factor(0.0, 0.0, true), 0.0);
    }

    #[test]
    fn terminal_values_replace_the_dense_reward_in_order() {
        let c = DriveConfig::default();
        let r = |e: &[Event]| reward(0.8, 40.0, 80.0, 1.0, 1.0, ev(e), &c);
        // 1. arrive_dest → +10, replacing (not adding to) the dense value.
        assert_eq!(r(&[Event::ArriveDest, Event::OutOfRoad]).total, 10.0);
        assert!(close(r(&[Event::ArriveDest]).dense, 0.85));
        // 2. out_of_road → −5 (before crashes).
        assert_eq!(r(&[Event::OutOfRoad, Event::CrashVehicle]).total, -5.0);
        // 3. crash_vehicle → −5; 4. crash_object → −5.
        let c3 = DriveConfig { crash_vehicle_penalty: 3.0, crash_object_penalty: 4.0, crash_sidewalk_penalty: 0.5, ..c.clone() };
        let r3 = |e: &[Event]| reward(0.8, 40.0, 80.0, 1.0, 1.0, ev(e), &c3).total;
        assert_eq!(r3(&[Event::CrashVehicle, Event::CrashObject]), -3.0);
        assert_eq!(r3(&[Event::CrashObject, Event::CrashSidewalk]), -4.0);
        // 5. crash_sidewalk → −crash_sidewalk_penalty (0 by default: the reward becomes 0).
        assert_eq!(r3(&[Event::CrashSidewalk]), -0.5);
        assert_eq!(r(&[Event::CrashSidewalk]).total, 0.0);
        // max_step alone does not replace.
        assert!(close(r(&[Event::MaxStep]).total, 0.85));
    }

    #[test]
    fn cost_is_out_of_road_then_vehicle_then_object() {
        // #events-and-termination: out_of_road → 1, elif crash_vehicle → 1, elif crash_object
        // → 1, else 0.
        let c = DriveConfig { out_of_road_cost: 3.0, crash_vehicle_cost: 2.0, crash_object_cost: 1.5, ..DriveConfig::default() };
        assert_eq!(cost(ev(&[Event::OutOfRoad, Event::CrashVehicle]), &c), 3.0);
        assert_eq!(cost(ev(&[Event::CrashVehicle, Event::CrashObject]), &c), 2.0);
        assert_eq!(cost(ev(&[Event::CrashObject]), &c), 1.5);
        assert_eq!(cost(ev(&[Event::ArriveDest, Event::MaxStep]), &c), 0.0);
    }

    #[test]
    fn termination_flags_and_horizon_semantics() {
        let c = DriveConfig::default();
        assert_eq!(done(ev(&[Event::ArriveDest]), &c), (true, false));
        assert_eq!(done(ev(&[Event::OutOfRoad]), &c), (true, false));
        assert_eq!(done(ev(&[Event::CrashVehicle]), &c), (true, false));
        assert_eq!(done(ev(&[Event::CrashObject]), &c), (true, false));
        assert_eq!(done(ev(&[Event::CrashBuilding]), &c), (true, false));
        assert_eq!(done(EventSet::EMPTY, &c), (false, false));
        // The *_done switches.
        let soft = DriveConfig { out_of_road_done: false, crash_vehicle_done: false, crash_object_done: false, ..c.clone() };
        assert_eq!(done(ev(&[Event::OutOfRoad, Event::CrashVehicle, Event::CrashObject]), &soft), (false, false));
        assert_eq!(done(ev(&[Event::CrashBuilding]), &soft), (true, false));
        // max_step: 0.4.3 truncates, 0.4.1.2 terminates.
        assert_eq!(done(ev(&[Event::MaxStep]), &c), (false, true));
        let old = DriveConfig { horizon_as: HorizonAs::Terminated, ..c.clone() };
        assert_eq!(done(ev(&[Event::MaxStep]), &old), (true, false));
        // 0.4.3 with truncate_as_terminate: both (metadrive_env.py done_function, base_env.py _get_step_return).
        let both = DriveConfig { horizon_as: HorizonAs::Both, ..c.clone() };
        assert_eq!(done(ev(&[Event::MaxStep]), &both), (true, true));
        assert_eq!(done(ev(&[Event::MaxStep, Event::OutOfRoad]), &c), (true, true));
    }
}
