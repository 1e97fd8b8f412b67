//! The same action sequences in both simulators: trajectories and their comparison.

use crate::export::RecordedStep;
use crest_env::Event;
use crest_env::drive::{DriveConfig, reward, step_events};
use crest_sim::expert::{Expert, ExpertConfig};
use crest_sim::geom::{Vec2, wrap_angle};
use crest_sim::navigation::Navigation;
use crest_sim::world::World;
use serde::Serialize;

/// Steps at which drift is reported.
pub const DRIFT_AT: [usize; 3] = [10, 50, 100];

/// The open-loop sequences, in the order of the report's columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Sequence {
    /// i.i.d. uniform steering and throttle in [−1, 1].
    Random,
    /// Steering in [−1, 1], throttle in [0, 1].
    RandomFwd,
    /// The clone's expert on the imported map without traffic.
    Expert,
    /// The clone's expert in the clone's own scenario of the seed, traffic included (with
    /// seed-exact draws MetaDrive's map and traffic), its actions replayed in MetaDrive with
    /// its traffic.
    #[serde(rename = "expert+traffic")]
    ExpertTraffic,
}

impl Sequence {
    /// Every sequence, in order.
    pub const ALL: [Sequence; 4] = [Sequence::Random, Sequence::RandomFwd, Sequence::Expert, Sequence::ExpertTraffic];

    /// The report's name.
    pub fn name(self) -> &'static str {
        match self {
            Sequence::Random => "random",
            Sequence::RandomFwd => "random_fwd",
            Sequence::Expert => "expert",
            Sequence::ExpertTraffic => "expert+traffic",
        }
    }
}

/// One state of an open-loop trajectory.
#[derive(Debug, Clone, Copy)]
pub struct State {
    /// Position [m].
    pub pos: Vec2,
    /// Heading [rad].
    pub heading: f64,
    /// Speed [km/h].
    pub speed_kmh: f64,
}

/// An open-loop run: states (0 = start), the actions used, and how it ended.
#[derive(Debug, Clone)]
pub struct Traj {
    /// States, 0 = start.
    pub states: Vec<State>,
    /// Actions `[steer, throttle]`.
    pub actions: Vec<[f64; 2]>,
    /// Termination reason (`none` if it ran out of steps).
    pub reason: &'static str,
    /// Per state, every traffic car's position [m] in spawn (MetaDrive's export) order, `None`
    /// while it is not in the world.
    pub cars: Vec<Vec<Option<Vec2>>>,
}

/// Termination reasons, MetaDrive's priority (crash before out of road).
const REASONS: [&str; 7] = ["arrive_dest", "crash_vehicle", "crash_object", "crash_building", "out_of_road", "crash_sidewalk", "max_step"];

/// Termination reason of a done step's event names.
pub fn reason_of(names: &[&str]) -> &'static str {
    REASONS.iter().find(|n| names.contains(n)).copied().unwrap_or("other")
}

/// Runs the clone open loop: `actions`, or the expert when `None`, for at most `steps` steps.
pub fn run_clone(mut world: World, actions: Option<&[[f64; 2]]>, steps: usize, cfg: &DriveConfig) -> Traj {
    let state = |w: &World| State { pos: w.ego().position(), heading: w.ego().heading(), speed_kmh: w.ego().speed_km_h() };
    let mut nav = Navigation::new(world.map(), world.ego().position(), world.ego().heading());
    let mut expert = Expert::new(&ExpertConfig::default());
    let cars = |w: &World| -> Vec<Option<Vec2>> { w.traffic().all_cars().iter().map(|c| c.is_present().then(|| c.position())).collect() };
    let mut t = Traj { states: vec![state(&world)], actions: Vec::new(), reason: "none", cars: vec![cars(&world)] };
    for k in 0..steps {
        let a = match actions {
            Some(a) => match a.get(k) {
                Some(a) => *a,
                None => break,
            },
            None => expert.act(&world, &nav),
        };
        if cfg.crest_traffic_routing {
            world.set_traffic_ego_lane(nav.current_lane());
        }
        let crash = world.step(a);
        nav.update(world.map(), world.ego().position(), world.ego().heading());
        t.actions.push(a);
        t.states.push(state(&world));
        t.cars.push(cars(&world));
        let ev = step_events(&world, &nav, &crash, cfg);
        let (term, trunc) = reward::done(ev, cfg);
        if term || trunc {
            let names: Vec<&str> = ev.iter().map(Event::name).collect();
            t.reason = reason_of(&names);
            break;
        }
    }
    t
}

/// A MetaDrive rollout as a trajectory.
pub fn md_traj(steps: &[RecordedStep]) -> Traj {
    let mut t = Traj { states: Vec::new(), actions: Vec::new(), reason: "none", cars: Vec::new() };
    for s in steps {
        t.states.push(State { pos: Vec2::new(s.x, s.y), heading: s.heading, speed_kmh: s.speed_kmh });
        let cars = s.traffic.iter().flatten().map(|c| c.as_ref().filter(|c| c.len() >= 2).map(|c| Vec2::new(c[0], c[1])));
        t.cars.push(cars.collect());
        if s.done() {
            let names: Vec<&str> = s.events.iter().filter(|(_, v)| **v).map(|(k, _)| k.as_str()).collect();
            t.reason = reason_of(&names);
        }
    }
    t
}

/// Drift at one step, when both runs got there.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Drift {
    /// The step.
    pub step: usize,
    /// |position difference| [m].
    pub pos_m: Option<f64>,
    /// |heading difference| [deg].
    pub heading_deg: Option<f64>,
    /// Mean and max |position difference| [m] of the traffic cars in the world in both runs
    /// (none when no car is, or a run records no traffic).
    pub cars_m: Option<(f64, f64)>,
}

/// Mean and max |position difference| [m] at state `k` over the cars present in both runs.
fn car_drift(a: &[Vec<Option<Vec2>>], b: &[Vec<Option<Vec2>>], k: usize) -> Option<(f64, f64)> {
    let (a, b) = (a.get(k)?, b.get(k)?);
    let d: Vec<f64> = a.iter().zip(b).filter_map(|(x, y)| Some(((*x)? - (*y)?).norm())).collect();
    (!d.is_empty()).then(|| (d.iter().sum::<f64>() / d.len() as f64, d.iter().copied().fold(0.0, f64::max)))
}

/// Comparison of two trajectories of the same actions.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// Which sequence.
    pub seq: Sequence,
    /// Drift at each of [`DRIFT_AT`].
    pub drift: [Drift; 3],
    /// Mean |speed difference| over the common steps [km/h].
    pub speed_err_kmh: f64,
    /// Steps MetaDrive ran.
    pub steps_real: usize,
    /// Steps the clone ran.
    pub steps_clone: usize,
    /// MetaDrive's termination reason.
    pub reason_real: &'static str,
    /// The clone's termination reason.
    pub reason_clone: &'static str,
}

impl Comparison {
    /// Compares MetaDrive's run `md` with the clone's `cl` of sequence `seq`.
    pub fn new(seq: Sequence, md: &Traj, cl: &Traj) -> Self {
        let n = md.states.len().min(cl.states.len());
        let drift = DRIFT_AT.map(|k| {
            let d = (k < n).then(|| {
                let (a, b) = (md.states[k], cl.states[k]);
                ((a.pos - b.pos).norm(), wrap_angle(a.heading - b.heading).abs().to_degrees())
            });
            let cars_m = (k < n).then(|| car_drift(&md.cars, &cl.cars, k)).flatten();
            Drift { step: k, pos_m: d.map(|d| d.0), heading_deg: d.map(|d| d.1), cars_m }
        });
        let speed_err_kmh =
            if n > 1 { (1..n).map(|k| (md.states[k].speed_kmh - cl.states[k].speed_kmh).abs()).sum::<f64>() / (n - 1) as f64 } else { 0.0 };
        Comparison {
            seq,
            drift,
            speed_err_kmh,
            steps_real: md.states.len().saturating_sub(1),
            steps_clone: cl.states.len().saturating_sub(1),
            reason_real: md.reason,
            reason_clone: cl.reason,
        }
    }

    /// Whether both ended for the same reason.
    pub fn same_reason(&self) -> bool {
        self.reason_real == self.reason_clone
    }
}
