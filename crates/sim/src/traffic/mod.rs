//! Traffic: MetaDrive's `PGTrafficManager` + `IDMPolicy` (docs/metadrive-task.md#traffic).
//!
//! `mod.rs`: the types and the step; `spawn.rs`: spawning at reset; `policy.rs`: the IDM
//! policy and lane changes; `idm.rs`: the IDM and PID formulas; `route.rs`: the lane graph,
//! routes and localisation. Which roads each block offers is `road/block/spawn.rs`.
//!
//! ```text
//!  reset:  for every block after the first (trigger / hybrid):
//!            candidate lanes  = the block's "intermediate spawn lanes" (see below)
//!            slots            = longitudes 0, 10, 20, .. on each lane (int(L/10) per lane)
//!            count            = floor(floor(sum L / 10) * density); shuffle slots, take count
//!            cars are parked until the ego's lane is on the road before the block
//!          respawn: ceil(density * slots) per respawn lane, all active
//!  step:   triggers -> IDM + PID actions (from the pre-step state) -> vehicle physics
//!          -> lane bookkeeping -> cars off every lane are removed (trigger) or respawned
//! ```
//!
//! Intermediate spawn lanes (MetaDrive `get_intermediate_spawn_lanes`): S / C / R — every
//! lane of the block's positive roads; r — the same minus the socket road; X / T — only the
//! respawn roads (approach roads of the other arms, minus the arm the next block uses);
//! O — respawn roads plus the four ring arcs `i_0 -> i_1`. With `need_inverse_traffic`,
//! S / C / r / R add their negative roads. Respawn roads: `(>>, >>>)` of the first block,
//! the first ramp piece of `r`, the negative socket roads of X / T / O not used by the
//! next block (none for S, C, R — an assumption for R), deduplicated by XOR as MetaDrive does.
//!
//! # Dynamics choice
//!
//! Traffic cars run the ego's [`Vehicle`] dynamics, as MetaDrive drives them with the same
//! Bullet physics: by default the raycast model ([`TrafficConfig::raycast`]), in which a car
//! drops from its spawn height onto its springs; a parked car is stepped under the idle brake
//! for [`PARKED_SETTLE_STEPS`] after its spawn and then left at rest until its trigger, so
//! that a long wait costs nothing (MetaDrive steps it throughout, and Bullet's brake cycle
//! moves it by millimetres per second). A kinematic lane-following model would save too little
//! to lose the shared dynamics (the measurements are in `bench/README.md`).
//! Cars are MetaDrive's Bullet bodies ([`TrafficConfig::bodies`]). They collide with each
//! other: when two can touch within a step, all cars are stepped substep by substep with a
//! chassis contact between substeps ([`crate::vehicle::resolve_contact`]); otherwise each car
//! steps on its own, the same arithmetic. With the planar model a car spawned active is held
//! for [`LANDING_STEPS`] steps, its drop onto the road, before it moves. The ego's contacts are facts reported by
//! [`crate::world::World`]; the ego does not push or get pushed.
//!
//! With MetaDrive's draws, cars leaving the road in the same step respawn in the order of
//! MetaDrive's `_traffic_vehicles` list ([`Traffic::metadrive_order`]), which decides which
//! car gets which of the traffic stream's respawn draws.
//!
//! # Routing
//!
//! Each car gets a route from its spawn road to a random socket of the last block (BFS,
//! MetaDrive's `shortest_path`; sockets touching its start node are skipped); with
//! MetaDrive's draws ([`Traffic::metadrive`]) to the one socket every car gets, and a car born
//! on a negative road back to the first block, as MetaDrive's navigation does. Routes are
//! computed at reset. Lanes connect when a lane of the next road starts at the lane's end.

mod draws;
pub mod idm;
mod policy;
mod route;
mod spawn;

pub use spawn::block_vehicle_count;

use draws::Draws;
use policy::{Snap, act};
use route::{LaneGraph, Routes, localize};
use spawn::Trigger;

use crate::geom::{Obb, Vec2};
use crate::np_random::RandomState;
use crate::objects::Objects;
use crate::road::{LaneId, Map, RoadId, RoadNetwork};
use crate::vehicle::{DECISION_REPEAT, KinematicState, StepControls, Vehicle, VehicleClass, VehicleModel, VehicleParams, resolve_contact};
use idm::Pid;
use rand_chacha::ChaCha8Rng;
use std::fmt;

/// Spacing of candidate spawn slots along a lane [m] (`VEHICLE_GAP`).
pub const VEHICLE_GAP: f64 = 10.0;
pub use crate::vehicle::TRAFFIC_CLASSES;
/// Two lanes connect when the first one's end is this close to the second one's start [m].
const CONNECT_TOLERANCE: f64 = 0.1;
/// Env steps a car spawned active spends dropping onto the road with the planar model, its
/// wheels off the ground: MetaDrive spawns traffic half its height up and its speed stays 0
/// for two steps (measured, `docs/fidelity.md`). The raycast model falls by itself.
pub const LANDING_STEPS: u8 = 2;
/// Steps a parked car of the raycast model is stepped after its spawn, under the idle brake,
/// before it is left at rest until its trigger ([`TrafficConfig::raycast`]) [env steps of 0.1 s].
pub const PARKED_SETTLE_STEPS: u8 = 30;
/// Two cars whose centres are closer than this at the start of a step may touch during it:
/// both circumradii (3.1 m for XL), what both can travel in 0.1 s below 90 km/h, and 1 m to
/// spare [m].
const PAIR_DISTANCE: f64 = 2.0 * 3.1 + 2.0 * 2.5 + 1.0;
/// Densities below this spawn nothing (MetaDrive: `abs(density) < 1e-2`).
const MIN_DENSITY: f64 = 1e-2;

/// How traffic is spawned and recycled: MetaDrive's `traffic_mode` (docs/metadrive-task.md#traffic).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TrafficMode {
    /// Spawned on the respawn lanes of all blocks, all active; a car leaving the lanes
    /// respawns on a random respawn lane at longitude U[0, L/2) [m].
    Respawn,
    /// Spawned per block at reset, parked until the ego reaches the road before the block;
    /// removed when leaving the lanes (MetaDrive's default).
    #[default]
    Trigger,
    /// Trigger-style spawning, respawn-style recycling.
    Hybrid,
}

/// Traffic parameters (`traffic_density`, `traffic_mode`, `need_inverse_traffic`).
#[derive(Debug, Clone, PartialEq)]
pub struct TrafficConfig {
    /// Fraction of 10 m slots that get a car, in [0, 1] (default 0.1).
    pub density: f64,
    /// Spawning / recycling mode (default trigger).
    pub mode: TrafficMode,
    /// Also spawn on the opposite-direction roads of S, C, r, R blocks (default false).
    pub need_inverse_traffic: bool,
    /// Sample each car's engine / brake forces from its class ranges (default true, as
    /// MetaDrive); false uses the range midpoints.
    pub random_params: bool,
    /// Cars behave as MetaDrive's Bullet bodies: they collide with each other, chassis
    /// against chassis ([`crate::vehicle::resolve_contact`] after every substep; a parked or
    /// landing car is immovable), and a car spawned active (respawn mode, respawns) drops
    /// onto the road before its wheels grip (with the planar model: for [`LANDING_STEPS`]
    /// steps). False: cars pass
    /// through each other and grip at once (the only behaviour before traffic bodies, see CHANGELOG.md). Default
    /// true.
    pub bodies: bool,
    /// Cars route as MetaDrive's: a car is localised as its navigation localises it, on the
    /// lanes' bodies, a lane of its road while one covers it (`navigation::body_lane`); and a car
    /// whose route moves on to the next road targets that road's first lane, as
    /// `IDMPolicy.move_to_next_road` does (every lane of a road starting at the old road's end
    /// "has a connection"), steers towards it for a step, then takes its own lane with a new
    /// lane-change timer. False: exact lane surfaces, moving on at a lane's end, and the
    /// successor lane at once (before 2026-12-25, see CHANGELOG.md). Default true.
    pub metadrive_routing: bool,
    /// Cars drive Bullet's raycast vehicle in 3D ([`VehicleModel::Raycast`]), as the ego: a car
    /// spawns half its height above the road and drops onto its springs (no
    /// [`LANDING_STEPS`]); a parked car settles under the idle brake for
    /// [`PARKED_SETTLE_STEPS`] and then waits at rest (MetaDrive keeps stepping it, and it
    /// creeps by millimetres per second in Bullet's brake cycle). False: the planar model,
    /// parked cars at rest where they spawned. Default true.
    pub raycast: bool,
}

impl Default for TrafficConfig {
    /// MetaDriveEnv defaults: density 0.1, trigger mode, no inverse traffic, random forces.
    fn default() -> Self {
        Self {
            density: 0.1,
            mode: TrafficMode::Trigger,
            need_inverse_traffic: false,
            random_params: true,
            bodies: true,
            metadrive_routing: true,
            raycast: true,
        }
    }
}

/// Why traffic could not be created.
#[derive(Debug, Clone, PartialEq)]
pub enum TrafficError {
    /// Density outside [0, 1] or not finite.
    BadDensity(f64),
}

impl fmt::Display for TrafficError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadDensity(d) => write!(f, "traffic density must be in [0, 1], got {d}"),
        }
    }
}

impl std::error::Error for TrafficError {}

/// Life-cycle state of a traffic car.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CarState {
    /// Spawned, waiting for its block to be triggered (present, at rest, not stepped).
    Parked,
    /// Driven by IDM + PID.
    Active,
    /// Left the lanes and was removed (trigger mode); not present in the world any more.
    Removed,
}

/// What the traffic sees of the ego car.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EgoView {
    /// Position [m].
    pub position: Vec2,
    /// World-frame velocity [m/s].
    pub velocity: Vec2,
    /// Current lane, if any.
    pub lane: Option<LaneId>,
}

/// One traffic car.
#[derive(Debug, Clone)]
pub struct TrafficCar {
    vehicle: Vehicle,
    class: VehicleClass,
    state: CarState,
    /// Steps left before a freshly spawned car's wheels grip ([`LANDING_STEPS`]), or, for a
    /// parked raycast car, of its settling ([`PARKED_SETTLE_STEPS`]).
    landing: u8,
    block: u16,
    /// Current lane (localisation) and the car's `(s, r)` on it [m].
    lane: LaneId,
    lane_s: f64,
    lane_r: f64,
    /// IDM `routing_target_lane`.
    target: LaneId,
    route: u32,
    route_pos: u32,
    heading_pid: Pid,
    lateral_pid: Pid,
    target_speed_kmh: f64,
    overtake_timer: u32,
    action: [f64; 2],
}

impl TrafficCar {
    /// The underlying vehicle (pose, velocity, parameters).
    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }
    /// Vehicle class (S, M, L or XL).
    pub fn class(&self) -> VehicleClass {
        self.class
    }
    /// Life-cycle state.
    pub fn state(&self) -> CarState {
        self.state
    }
    /// Index of the block it was spawned for (0 for respawn-mode cars on the first block).
    pub fn block(&self) -> u16 {
        self.block
    }
    /// Footprint: `length × width` rectangle at the reported pose [m, rad].
    pub fn obb(&self) -> Obb {
        let p = self.vehicle.params();
        Obb::new(self.vehicle.position(), self.vehicle.heading(), p.length, p.width)
    }
    /// Footprint at the body pose (Bullet's current transform, one substep ahead of the
    /// reported pose): what MetaDrive's lidar rays hit [m, rad].
    pub fn body_obb(&self) -> Obb {
        let p = self.vehicle.params();
        Obb::new(self.vehicle.body_position(), self.vehicle.body_heading(), p.length, p.width)
    }
    /// Position [m].
    pub fn position(&self) -> Vec2 {
        self.vehicle.position()
    }
    /// Heading [rad].
    pub fn heading(&self) -> f64 {
        self.vehicle.heading()
    }
    /// Speed [m/s].
    pub fn speed(&self) -> f64 {
        self.vehicle.speed()
    }
    /// World-frame velocity [m/s].
    pub fn velocity(&self) -> Vec2 {
        self.vehicle.velocity()
    }
    /// Current lane.
    pub fn lane(&self) -> LaneId {
        self.lane
    }
    /// Longitudinal and lateral (+ right) coordinates on [`TrafficCar::lane`] [m].
    pub fn lane_coordinates(&self) -> (f64, f64) {
        (self.lane_s, self.lane_r)
    }
    /// Last command `[steering, throttle_brake]` (normalised, before clipping).
    pub fn action(&self) -> [f64; 2] {
        self.action
    }
    /// Whether the car is in the world (parked or active).
    pub fn is_present(&self) -> bool {
        self.state != CarState::Removed
    }
}

/// One traffic car given explicitly, for [`Traffic::from_cars`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CarSpec {
    /// Block whose trigger activates it (0: active from the start).
    pub block: u16,
    /// Spawn lane.
    pub lane: LaneId,
    /// Longitudinal position on the lane [m].
    pub longitude: f64,
    /// Lateral position on the lane, + right [m].
    pub lateral: f64,
    /// Vehicle class.
    pub class: VehicleClass,
    /// Vehicle parameters.
    pub params: VehicleParams,
}

/// The ego as a body of the traffic's physics step ([`Traffic::step_with`]).
pub struct Collider<'a> {
    /// The ego.
    pub vehicle: &'a mut Vehicle,
    /// Its action this step, `[steering, throttle_brake]`.
    pub action: [f64; 2],
    /// Broken-down cars: bodies without a driver (action `[0, 0]`, so only the idle brake)
    /// that the ego can push. One takes part in a step while it is near the ego or moving;
    /// at rest and far away it sleeps, and its pose stays exactly as it is.
    pub loose: &'a mut [Vehicle],
}

/// All traffic cars of one scenario.
#[derive(Debug, Clone)]
pub struct Traffic {
    mode: TrafficMode,
    cars: Vec<TrafficCar>,
    triggers: Vec<Trigger>,
    next_trigger: usize,
    respawn_lanes: Vec<LaneId>,
    /// Per respawn lane, the route indices to each reachable destination.
    respawn_routes: Vec<(u32, u32)>,
    respawn_route_ids: Vec<u32>,
    routes: Routes,
    graph: LaneGraph,
    draws: Draws,
    /// [`TrafficConfig::random_params`], for respawned cars.
    random_params: bool,
    snaps: Vec<Snap>,
    /// The static objects as the front search sees them (after the cars and the ego).
    object_snaps: Vec<Snap>,
    /// [`TrafficConfig::bodies`].
    bodies: bool,
    /// [`TrafficConfig::metadrive_routing`].
    metadrive_routing: bool,
    /// [`TrafficConfig::raycast`].
    raycast: bool,
    /// This step's car pairs close enough to touch (`(i, j, j cannot move this step)`), and every car's
    /// controls for the step (reused buffers).
    pairs: Vec<(usize, usize, bool)>,
    controls: Vec<Option<StepControls>>,
    /// This step's cars close enough to touch the ego (`(j, j cannot move this step)`; with a
    /// [`Collider`] only; reused buffer).
    ego_pairs: Vec<(usize, bool)>,
    /// This step's [`Collider::loose`] cars that take part, with their controls (reused buffer).
    loose_controls: Vec<(usize, StepControls)>,
    /// With MetaDrive's draws, the active cars in the order of MetaDrive's
    /// `_traffic_vehicles` (spawn order as they join, a respawned car moved to the end), the
    /// order in which cars leaving in the same step respawn and draw; and this step's leavers.
    /// Empty with the clone's own draws, which go by car index.
    metadrive_order: Vec<usize>,
    leavers: Vec<usize>,
}

impl Traffic {
    /// Spawns the traffic of `map` for `cfg`, drawing everything from `rng`.
    pub fn new(map: &Map, cfg: &TrafficConfig, rng: &mut ChaCha8Rng) -> Result<Self, TrafficError> {
        Self::build(map, cfg, Draws::from(rng), None, &Objects::none())
    }

    /// [`Traffic::new`] around static objects: no car spawns on their lanes (trigger and
    /// hybrid mode), and cars brake for them as for a stopped car.
    pub fn with_objects(map: &Map, cfg: &TrafficConfig, rng: &mut ChaCha8Rng, objects: &Objects) -> Result<Self, TrafficError> {
        Self::build(map, cfg, Draws::from(rng), None, objects)
    }

    /// Spawns the traffic of `map` for `cfg` as MetaDrive 0.4.3 does for scenario
    /// `map.seed`, draw for draw: `traffic` is the traffic manager's stream (seeded with
    /// `map.seed`, or another value for `random_traffic`, and past the broken-down cars'
    /// classes) and `engine` the engine's, which must already have given the static objects
    /// and the ego their seeds (see [`crate::world::World::from_map`]).
    pub fn metadrive(
        map: &Map,
        cfg: &TrafficConfig,
        traffic: RandomState,
        engine: RandomState,
        objects: &Objects,
    ) -> Result<Self, TrafficError> {
        let sockets = map.blocks.last().map_or(0, |b| b.sockets.len());
        Self::build(map, cfg, Draws::metadrive(traffic, engine, map.seed, sockets), None, objects)
    }

    /// Traffic with the given cars instead of sampled ones (e.g. MetaDrive's initial states,
    /// see [`crate::import`]): each car is placed at rest on its lane at `(longitude,
    /// lateral)` with its class and parameters; destinations, lane-change timers and the
    /// trigger grouping (per `block`, trigger / hybrid mode) follow [`Traffic::new`], drawn
    /// from `rng`. In respawn mode every car is active from the start. `cfg.density` only
    /// matters for respawn recycling.
    pub fn from_cars(map: &Map, cfg: &TrafficConfig, rng: &mut ChaCha8Rng, cars: &[CarSpec]) -> Result<Self, TrafficError> {
        Self::build(map, cfg, Draws::from(rng), Some(cars), &Objects::none())
    }

    /// With MetaDrive's draws, the active cars in the order of MetaDrive's
    /// `_traffic_vehicles` list (a respawned car moves to its end), in which cars leaving in
    /// the same step respawn; empty with the clone's own draws.
    pub fn metadrive_order(&self) -> &[usize] {
        &self.metadrive_order
    }

    /// Traffic mode.
    pub fn mode(&self) -> TrafficMode {
        self.mode
    }

    /// All cars ever spawned this scenario, including removed ones (see [`TrafficCar::is_present`]).
    pub fn all_cars(&self) -> &[TrafficCar] {
        &self.cars
    }

    /// Cars present in the world (parked or active).
    pub fn cars(&self) -> impl Iterator<Item = &TrafficCar> + '_ {
        self.cars.iter().filter(|c| c.is_present())
    }

    /// Footprints of the cars present in the world [m, rad].
    pub fn obbs(&self) -> impl Iterator<Item = Obb> + '_ {
        self.cars().map(|c| c.obb())
    }

    /// Footprints of the cars present at their body poses (see [`TrafficCar::body_obb`]) [m, rad].
    pub fn body_obbs(&self) -> impl Iterator<Item = Obb> + '_ {
        self.cars().map(|c| c.body_obb())
    }

    /// Number of cars present (parked or active).
    pub fn present_count(&self) -> usize {
        self.cars().count()
    }

    /// Number of active (driving) cars.
    pub fn active_count(&self) -> usize {
        self.cars.iter().filter(|c| c.state == CarState::Active).count()
    }

    /// Number of blocks whose cars have been triggered so far.
    pub fn triggered_blocks(&self) -> usize {
        self.next_trigger
    }

    /// Respawn lanes (used by respawn / hybrid recycling).
    pub fn respawn_lanes(&self) -> &[LaneId] {
        &self.respawn_lanes
    }

    /// Roads of car `i`'s route (from its spawn road to its destination).
    pub fn route_of(&self, i: usize) -> &[RoadId] {
        self.routes.get(self.cars[i].route)
    }

    /// Places car `i` (an index into [`Traffic::all_cars`]) at `pose`, or takes it out of the
    /// world with `None` (state [`CarState::Removed`]); a removed car placed again becomes
    /// active. Its lane coordinates follow the new position on its current lane. For state
    /// replay; the IDM state (targets, timers) is left as it was. Does not allocate.
    ///
    /// # Panics
    /// If `i` is out of range.
    pub fn set_car_state(&mut self, net: &RoadNetwork, i: usize, pose: Option<&KinematicState>) {
        let c = &mut self.cars[i];
        match pose {
            None => c.state = CarState::Removed,
            Some(p) => {
                c.vehicle.set_state(p);
                let back = c.state == CarState::Removed;
                if back {
                    c.state = CarState::Active;
                }
                (c.lane_s, c.lane_r) = net.lane(c.lane).local_coordinates(p.position);
                if back && self.draws.is_metadrive() && !self.metadrive_order.contains(&i) {
                    self.metadrive_order.push(i);
                }
            }
        }
    }

    /// One env step of the traffic, before and around the ego's physics:
    /// triggers, IDM/PID decisions from the current state, physics, lane bookkeeping and
    /// removal / respawn. `ego` is the ego's state *before* its step (MetaDrive decides all
    /// actions in `before_step`). Does not allocate.
    pub fn step(&mut self, net: &RoadNetwork, ego: &EgoView) {
        self.step_with(net, ego, None);
    }

    /// Grows the buffers of [`Traffic::step_with`] for `n` broken-down cars, so that stepping
    /// with them does not allocate.
    pub(crate) fn reserve_loose(&mut self, n: usize) {
        self.loose_controls.reserve(n);
    }

    /// Moves the front search's view of static object `i` (a pushed broken-down car) to
    /// `pos` [m], moving at `vel` [m/s], at longitude `s` [m] on its lane.
    ///
    /// # Panics
    /// If `i` is out of range.
    pub(crate) fn move_object(&mut self, i: usize, pos: Vec2, vel: Vec2, s: f64) {
        let o = &mut self.object_snaps[i];
        (o.pos, o.vel, o.speed_kmh, o.s) = (pos, vel, vel.norm() * 3.6, s);
    }

    /// [`Traffic::step`] with the ego's physics inside it when `collider` is given: the ego
    /// takes its action and is stepped substep by substep with the cars, and touches every
    /// present car near it and the broken-down cars `collider.loose` through the contact model
    /// of car pairs ([`resolve_contact`]) between substeps, as Bullet steps every body of the
    /// world together. Parked and landing cars do not move for the ego; broken-down cars do
    /// (MetaDrive 0.4.3's `set_break_down` leaves them dynamic), but traffic cars do not touch
    /// them (their IDM stops first). Without a car near the ego and no broken-down car moving,
    /// this is `step` followed by the ego's own step, bit for bit. Does not allocate once the
    /// buffers have grown to the number of broken-down cars.
    pub fn step_with(&mut self, net: &RoadNetwork, ego: &EgoView, mut collider: Option<Collider>) {
        self.before_step(net, ego);
        self.find_pairs();
        self.ego_pairs.clear();
        self.loose_controls.clear();
        if let Some(c) = &mut collider {
            let pe = c.vehicle.body_position();
            let near = |v: &Vehicle| {
                let d = v.body_position() - pe;
                d.dot(d) < PAIR_DISTANCE * PAIR_DISTANCE
            };
            for (j, b) in self.cars.iter().enumerate() {
                if b.is_present() && near(&b.vehicle) {
                    let fixed = b.state == CarState::Parked || b.landing > 0;
                    self.ego_pairs.push((j, fixed));
                }
            }
            for (k, v) in c.loose.iter_mut().enumerate() {
                if near(v) || v.velocity() != Vec2::default() || v.yaw_rate() != 0.0 {
                    self.loose_controls.push((k, v.begin_step([0.0, 0.0])));
                }
            }
        }
        // Moving this step: active cars on their wheels (a landing car counts down instead),
        // and, with the raycast model, parked cars still settling under the idle brake.
        let raycast = self.raycast;
        let moving = |c: &mut TrafficCar| {
            let landed = c.landing == 0;
            c.landing = c.landing.saturating_sub(1);
            (c.state == CarState::Active && landed) || (raycast && c.state == CarState::Parked && !landed)
        };
        let ego_touches = collider.is_some() && !(self.ego_pairs.is_empty() && self.loose_controls.is_empty());
        if self.pairs.is_empty() && !ego_touches {
            for c in self.cars.iter_mut().filter(|c| c.state == CarState::Active || c.state == CarState::Parked) {
                if moving(c) {
                    c.vehicle.step(if c.state == CarState::Parked { [0.0; 2] } else { c.action });
                }
            }
            if let Some(c) = collider {
                c.vehicle.step(c.action);
            }
        } else {
            // Substep by substep, contacts resolved between substeps (as Bullet's world step).
            for (c, ctl) in self.cars.iter_mut().zip(self.controls.iter_mut()) {
                let action = if c.state == CarState::Parked { [0.0; 2] } else { c.action };
                *ctl = moving(c).then(|| c.vehicle.begin_step(action));
            }
            let ego_ctl = collider.as_mut().map(|c| c.vehicle.begin_step(c.action));
            for _ in 0..DECISION_REPEAT {
                for (c, ctl) in self.cars.iter_mut().zip(&self.controls) {
                    if let Some(ctl) = ctl {
                        c.vehicle.substep(ctl);
                    }
                }
                if let (Some(c), Some(ctl)) = (collider.as_mut(), &ego_ctl) {
                    c.vehicle.substep(ctl);
                }
                for &(i, j, parked) in &self.pairs {
                    let [a, b] = self.cars.get_disjoint_mut([i, j]).expect("pairs are of two distinct cars");
                    resolve_contact(&mut a.vehicle, &mut b.vehicle, parked);
                }
                if let Some(c) = collider.as_mut() {
                    for (k, ctl) in &self.loose_controls {
                        c.loose[*k].substep(ctl);
                    }
                    for &(j, fixed) in &self.ego_pairs {
                        resolve_contact(c.vehicle, &mut self.cars[j].vehicle, fixed);
                    }
                    for &(k, _) in &self.loose_controls {
                        resolve_contact(c.vehicle, &mut c.loose[k], false);
                    }
                }
            }
            for (c, ctl) in self.cars.iter_mut().zip(&self.controls) {
                if ctl.is_some() {
                    c.vehicle.end_step();
                }
            }
            if let Some(c) = collider {
                c.vehicle.end_step();
                for &(k, _) in &self.loose_controls {
                    c.loose[k].end_step();
                }
            }
        }
        self.after_step(net);
    }

    /// The pairs of an active car and another present one that can touch during this step:
    /// centres closer than [`PAIR_DISTANCE`].
    fn find_pairs(&mut self) {
        self.pairs.clear();
        if !self.bodies {
            return;
        }
        for (i, a) in self.cars.iter().enumerate() {
            if a.state != CarState::Active || a.landing > 0 {
                continue;
            }
            let pa = a.vehicle.body_position();
            for (j, b) in self.cars.iter().enumerate() {
                // Parked and landing cars do not move this step: immovable, whatever their index.
                let fixed = b.state == CarState::Parked || (b.state == CarState::Active && b.landing > 0);
                if !(fixed || (b.state == CarState::Active && j > i)) {
                    continue;
                }
                let d = b.vehicle.body_position() - pa;
                if d.dot(d) < PAIR_DISTANCE * PAIR_DISTANCE {
                    self.pairs.push((i, j, fixed));
                }
            }
        }
    }

    fn before_step(&mut self, net: &RoadNetwork, ego: &EgoView) {
        if self.mode != TrafficMode::Respawn
            && let Some(tr) = self.triggers.get(self.next_trigger)
            && let Some(l) = ego.lane
            && tr.road == Some(net.lane_road(l))
        {
            for i in tr.cars.0 as usize..tr.cars.1 as usize {
                if self.cars[i].state == CarState::Parked {
                    self.cars[i].state = CarState::Active;
                    self.cars[i].landing = 0;
                    if self.draws.is_metadrive() {
                        self.metadrive_order.push(i);
                    }
                }
            }
            self.next_trigger += 1;
        }
        self.snaps.clear();
        for c in &self.cars {
            let lane = c.is_present().then_some(c.lane);
            self.snaps.push(Snap {
                pos: c.vehicle.position(),
                vel: c.vehicle.velocity(),
                speed_kmh: c.vehicle.speed_km_h(),
                lane,
                s: c.lane_s,
            });
        }
        let ego_s = ego.lane.map_or(0.0, |l| net.lane(l).local_coordinates(ego.position).0);
        self.snaps.push(Snap { pos: ego.position, vel: ego.velocity, speed_kmh: ego.velocity.norm() * 3.6, lane: ego.lane, s: ego_s });
        self.snaps.extend_from_slice(&self.object_snaps);
        for i in 0..self.cars.len() {
            if self.cars[i].state != CarState::Active {
                continue;
            }
            let route = self.routes.get(self.cars[i].route);
            let merge = self.routes.merge_road(self.cars[i].route, self.cars[i].route_pos as usize);
            let a = act(&mut self.cars[i], i, net, &self.graph, (route, merge, self.metadrive_routing), &self.snaps, &mut self.draws);
            self.cars[i].action = a;
        }
    }

    fn after_step(&mut self, net: &RoadNetwork) {
        // Localise every active car, then remove or respawn the ones off their lanes, in
        // MetaDrive's list order with its draws, else by index.
        self.leavers.clear();
        let metadrive = self.draws.is_metadrive();
        let n = if metadrive { self.metadrive_order.len() } else { self.cars.len() };
        for k in 0..n {
            let i = if metadrive { self.metadrive_order[k] } else { k };
            if self.cars[i].state != CarState::Active {
                continue;
            }
            let route = self.routes.get(self.cars[i].route);
            if !localize(&mut self.cars[i], net, &self.graph, route, self.metadrive_routing) {
                self.leavers.push(i);
            }
        }
        for k in 0..self.leavers.len() {
            let i = self.leavers[k];
            if self.mode == TrafficMode::Trigger || self.respawn_routes.is_empty() {
                self.cars[i].state = CarState::Removed;
                self.metadrive_order.retain(|&j| j != i);
            } else {
                self.respawn(i, net);
                if let Some(p) = self.metadrive_order.iter().position(|&j| j == i) {
                    self.metadrive_order.remove(p);
                    self.metadrive_order.push(i);
                }
            }
        }
    }

    fn respawn(&mut self, i: usize, net: &RoadNetwork) {
        let (k, fraction) = self.draws.respawn_slot(self.respawn_lanes.len());
        let lane = self.respawn_lanes[k];
        let l = net.lane(lane);
        let long = fraction * l.length / 2.0;
        let (a, b) = self.respawn_routes[k];
        let route = self.respawn_route_ids[self.draws.respawn_route(a, b) as usize];
        let params = self.draws.respawn_params(self.cars[i].class, self.random_params);
        let timer = self.draws.spawn_timer(i);
        let model = self.model();
        let c = &mut self.cars[i];
        match params {
            Some(p) => c.vehicle = Vehicle::with_model(p, l.position(long, 0.0), l.heading_at(long), model),
            None => c.vehicle.reset(l.position(long, 0.0), l.heading_at(long)),
        }
        c.lane = lane;
        c.lane_s = long;
        c.lane_r = 0.0;
        c.target = lane;
        c.route = route;
        c.route_pos = 0;
        c.heading_pid.reset();
        c.lateral_pid.reset();
        c.target_speed_kmh = idm::NORMAL_SPEED_KMH;
        c.overtake_timer = timer;
        c.action = [0.0; 2];
        c.state = CarState::Active;
        c.landing = if self.bodies && !self.raycast { LANDING_STEPS } else { 0 };
    }

    /// The cars' dynamics ([`TrafficConfig::raycast`]).
    fn model(&self) -> VehicleModel {
        if self.raycast { VehicleModel::Raycast } else { VehicleModel::Planar }
    }
}

#[cfg(test)]
mod tests;
