//! One driving scenario: the map, the ego vehicle, the traffic, the static objects and the
//! ego's contacts.
//!
//! ```text
//!   World::new(seed, cfg)        map = generate(seed); static objects (accident_prob);
//!                                ego on road (">", ">>"), lane randint(lane_num) (or
//!                                cfg.ego.spawn_lane_index), 5 m in; traffic spawned per
//!                                block (parked in trigger mode), off the objects' lanes
//!   World::step([steer, thr])    1. traffic triggers + IDM decisions (pre-step state)
//!                                2. ego physics (0.1 s), traffic physics
//!                                3. traffic lane bookkeeping / removal
//!                                4. ego lane, Contacts (raw geometric facts)
//!   World::step_placed(ego, cars) state replay: ego and cars put at given states instead
//!                                of 1.–3., then 4.
//! ```
//!
//! [`Contacts`] reports facts only; the env decides termination (MetaDrive's defaults:
//! `out_of_road = !on_lane || on_solid_line || crash_sidewalk`, see [`Contacts::out_of_road`]).
//! Contacts are tested once per env step on the final poses (MetaDrive tests Bullet
//! contacts after the 5 substeps); lines and sidewalks by [`crate::road::contacts`], the
//! same exact test the env uses.

use crate::geom::{Obb, Vec2, wrap_angle};
use crate::np_random::RandomState;
use crate::objects::{Footprint, ObjectConfig, ObjectDraws, ObjectKind, Objects};
use crate::road::{LaneId, LineContacts, Map, MapConfig, MapError, RoadNetwork, generate, line_contacts};
use crate::traffic::{Collider, EgoView, Traffic, TrafficConfig, TrafficError};
use crate::vehicle::{KinematicState, Vehicle, VehicleClass, VehicleModel, VehicleParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::fmt;
use std::sync::Arc;

/// Half thickness of a painted line's collision box [m] (LANE_LINE_WIDTH 0.15 / 4).
pub const LINE_HALF_WIDTH: f64 = crate::road::contacts::LINE_HALF_WIDTH;

/// Ego vehicle configuration (`vehicle_config`, `random_spawn_lane_index`).
#[derive(Debug, Clone, PartialEq)]
pub struct EgoConfig {
    /// Vehicle class of the ego (MetaDrive: "default").
    pub class: VehicleClass,
    /// Sample engine / brake forces from the class ranges per scenario (MetaDrive: yes);
    /// false uses the range midpoints.
    pub random_params: bool,
    /// Draw the spawn lane uniformly from the spawn road's lanes (default true).
    pub random_spawn_lane: bool,
    /// Spawn lane when `random_spawn_lane` is false (0 = leftmost; default 0).
    pub spawn_lane_index: usize,
    /// Spawn longitude on the spawn lane [m] (default 5).
    pub spawn_longitude: f64,
    /// Spawn lateral offset (+ right) [m] (default 0).
    pub spawn_lateral: f64,
    /// The ego is a body: it touches traffic cars and broken-down cars through the contact
    /// model of car pairs (`vehicle::resolve_contact`) instead of passing through them, as in
    /// MetaDrive, where that shows once a crash does not end the episode (default false). It
    /// can push broken-down cars, which are driverless bodies in MetaDrive 0.4.3.
    /// Static objects (cones, tripods, barriers) stay crash flags only, as in MetaDrive 0.4.3,
    /// whose ego drives through them.
    pub contacts: bool,
    /// Test the ego's line and sidewalk contacts on its body pose (Bullet's chassis transform,
    /// one 0.02 s substep ahead of the reported pose), as MetaDrive's `contactTest` of the
    /// chassis does (default true); false: on the reported pose. Crashes with cars and objects
    /// are tested on the reported pose either way.
    pub body_line_contacts: bool,
    /// The ego's dynamics (default [`VehicleModel::Raycast`], Bullet's raycast vehicle in
    /// 3D; [`VehicleModel::Planar`]: the planar approximation with fitted constants).
    pub model: VehicleModel,
}

impl Default for EgoConfig {
    /// MetaDriveEnv defaults.
    fn default() -> Self {
        Self {
            class: VehicleClass::Default,
            random_params: true,
            random_spawn_lane: true,
            spawn_lane_index: 0,
            spawn_longitude: 5.0,
            spawn_lateral: 0.0,
            contacts: false,
            body_line_contacts: true,
            model: VehicleModel::Raycast,
        }
    }
}

/// The ego's start state for [`World::from_parts`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EgoSpawn {
    /// Spawn lane.
    pub lane: LaneId,
    /// Position [m].
    pub position: Vec2,
    /// Heading [rad].
    pub heading: f64,
    /// Vehicle parameters.
    pub params: VehicleParams,
}

/// Everything that defines a scenario besides its seed.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct WorldConfig {
    /// Map generation.
    pub map: MapConfig,
    /// Traffic.
    pub traffic: TrafficConfig,
    /// Ego vehicle.
    pub ego: EgoConfig,
    /// Static objects (`accident_prob`).
    pub objects: ObjectConfig,
}

impl WorldConfig {
    /// The `MetaDrive-Tut-Hard-v0` world (3 random blocks, 3 lanes × 3.5 m, density 0.1,
    /// trigger traffic, random spawn lane) — i.e. the MetaDriveEnv defaults.
    pub fn tut_hard() -> Self {
        Self::default()
    }
}

/// Why a world could not be built.
#[derive(Debug, Clone, PartialEq)]
pub enum SimError {
    /// Map generation failed.
    Map(MapError),
    /// Traffic configuration is invalid.
    Traffic(TrafficError),
    /// Ego configuration is invalid.
    BadConfig(&'static str),
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Map(e) => write!(f, "map: {e}"),
            Self::Traffic(e) => write!(f, "traffic: {e}"),
            Self::BadConfig(m) => write!(f, "bad config: {m}"),
        }
    }
}

impl std::error::Error for SimError {}

impl From<MapError> for SimError {
    fn from(e: MapError) -> Self {
        Self::Map(e)
    }
}

impl From<TrafficError> for SimError {
    fn from(e: TrafficError) -> Self {
        Self::Traffic(e)
    }
}

/// Raw geometric facts about the ego after a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Contacts {
    /// The ego footprint overlaps at least one traffic car's footprint.
    pub crash_vehicle: bool,
    /// Number of traffic cars overlapped.
    pub crashed_vehicles: u32,
    /// The ego overlaps a static object (cone, warning tripod, barrier; a broken-down car
    /// counts as a vehicle).
    pub crash_object: bool,
    /// The ego footprint overlaps a sidewalk band (beyond a `Side` road edge).
    pub crash_sidewalk: bool,
    /// The ego centre is on some lane surface, of any direction (MetaDrive `on_lane`).
    pub on_lane: bool,
    /// The footprint touches a continuous line: solid white, solid yellow or a road edge.
    pub on_solid_line: bool,
    /// The footprint touches a solid yellow (centre) line.
    pub on_yellow_line: bool,
    /// The footprint touches a broken line.
    pub on_broken_line: bool,
    /// The line and sidewalk contacts the three fields above are read from.
    pub lines: LineContacts,
}

impl Contacts {
    /// MetaDrive's default `out_of_road` (`on_continuous_line_done`): off every lane, or on
    /// a continuous line, or on a sidewalk.
    pub fn out_of_road(&self) -> bool {
        !self.on_lane || self.on_solid_line || self.crash_sidewalk
    }
    /// Any crash flag (vehicle, object, sidewalk).
    pub fn crash(&self) -> bool {
        self.crash_vehicle || self.crash_object || self.crash_sidewalk
    }
}

/// One scenario: map, ego, traffic, step counter.
#[derive(Debug, Clone)]
pub struct World {
    map: Arc<Map>,
    ego: Vehicle,
    ego_lane: Option<LaneId>,
    spawn_lane: LaneId,
    traffic: Traffic,
    objects: Objects,
    steps: u64,
    on_route: Vec<bool>,
    contacts: Contacts,
    /// [`EgoConfig::contacts`]: the broken-down cars as bodies the ego can push, else `None`.
    loose: Option<LooseCars>,
    /// [`EgoConfig::body_line_contacts`].
    body_line_contacts: bool,
    /// The ego's lane as the traffic sees it in the next step, if the caller gave one
    /// ([`World::set_traffic_ego_lane`]); else `ego_lane`.
    traffic_ego_lane: Option<LaneId>,
}

/// The broken-down cars as bodies ([`EgoConfig::contacts`]): one [`Vehicle`] per broken-down
/// car, and the index in [`Objects::all`] of the object whose pose it moves.
#[derive(Debug, Clone)]
struct LooseCars {
    cars: Vec<Vehicle>,
    objects: Vec<usize>,
}

impl World {
    /// Generates the map of `scenario_seed` and builds the scenario (ego spawn, traffic) from
    /// the same seed (MetaDrive with `random_traffic = False`).
    pub fn new(scenario_seed: u64, cfg: &WorldConfig) -> Result<World, SimError> {
        let map = Arc::new(generate(scenario_seed, &cfg.map)?);
        Self::from_map(map, scenario_seed, cfg)
    }

    /// Builds the scenario on an already generated (e.g. cached) map. Ego spawn lane and
    /// parameters come from `map.seed`; traffic from `traffic_seed` (pass `map.seed` to
    /// reproduce [`World::new`], another value for MetaDrive's `random_traffic = True`).
    /// A seed-exact map ([`Map::seed_exact`]) gets MetaDrive 0.4.3's spawn lane, ego
    /// parameters and traffic, draw for draw. `cfg.map` is ignored.
    pub fn from_map(map: Arc<Map>, traffic_seed: u64, cfg: &WorldConfig) -> Result<World, SimError> {
        let e = &cfg.ego;
        if !(e.spawn_longitude.is_finite() && e.spawn_lateral.is_finite()) {
            return Err(SimError::BadConfig("spawn longitude / lateral must be finite"));
        }
        let net = &map.network;
        let spawn_road = map.spawn_road();
        let n = net.road(spawn_road).lane_count();
        let mut ego_rng = ChaCha8Rng::seed_from_u64(map.seed);
        ego_rng.set_stream(2);
        // MetaDrive's engine stream gives one seed per spawned thing: first the static
        // objects (the object manager resets before the agent and traffic managers), then
        // the ego, then each traffic car (`docs/metadrive-draws.md` §3, §6). The traffic
        // manager's stream gives the broken-down cars their classes before any traffic.
        let mut engine = map.seed_exact.then(|| RandomState::metadrive(map.seed));
        let mut traffic_stream = map.seed_exact.then(|| RandomState::metadrive(traffic_seed));
        let objects = match (&mut engine, &mut traffic_stream) {
            (Some(engine), Some(traffic)) => {
                let objects = Box::new(RandomState::metadrive(map.seed));
                Objects::place(&map, &cfg.objects, &mut ObjectDraws::MetaDrive { objects, engine, traffic })
            }
            _ => {
                let mut rng = ChaCha8Rng::seed_from_u64(map.seed);
                rng.set_stream(4);
                Objects::place(&map, &cfg.objects, &mut ObjectDraws::Own(&mut rng))
            }
        };
        let drawn = match engine {
            // The agent manager's first draw: `get_np_random(seed).randint(lane count)`.
            Some(_) => RandomState::metadrive(map.seed).randint(0, n as i64) as usize,
            None => ego_rng.random_range(0..n),
        };
        let k = if e.random_spawn_lane { drawn } else { e.spawn_lane_index };
        if k >= n {
            return Err(SimError::BadConfig("spawn_lane_index >= lane count"));
        }
        let spawn_lane = net.road(spawn_road).lane_id(k);
        let params = match (&mut engine, e.random_params) {
            (_, false) => e.class.nominal_params(),
            (Some(engine), true) => e.class.metadrive_params(engine),
            (None, true) => e.class.sample_params(&mut ego_rng),
        };
        let lane = net.lane(spawn_lane);
        let ego = EgoSpawn {
            lane: spawn_lane,
            position: lane.position(e.spawn_longitude, e.spawn_lateral),
            heading: lane.heading_at(e.spawn_longitude),
            params,
        };
        let traffic = match (engine, traffic_stream) {
            (Some(engine), Some(traffic)) => Traffic::metadrive(&map, &cfg.traffic, traffic, engine, &objects)?,
            _ => {
                let mut traffic_rng = ChaCha8Rng::seed_from_u64(traffic_seed);
                traffic_rng.set_stream(3);
                Traffic::with_objects(&map, &cfg.traffic, &mut traffic_rng, &objects)?
            }
        };
        let mut w = Self::assemble(map, &ego, traffic, objects);
        w.set_ego_contacts(cfg.ego.contacts);
        w.set_body_line_contacts(cfg.ego.body_line_contacts);
        w.set_ego_model(cfg.ego.model);
        Ok(w)
    }

    /// The ego's lane as the traffic sees it in the next [`World::step`] (its triggers and
    /// front searches), in place of [`World::ego_lane`]: MetaDrive's traffic sees the ego's
    /// navigation lane, localised on the lanes' bodies (`Navigation::current_lane`), which stays
    /// on a road until the body ends, 1–2 m past the exact surface (docs/fidelity.md, "Traffic
    /// divergence, traced", cause 1). Holds for one step.
    pub fn set_traffic_ego_lane(&mut self, lane: LaneId) {
        self.traffic_ego_lane = Some(lane);
    }

    /// Where the ego's line and sidewalk contacts are tested ([`EgoConfig::body_line_contacts`];
    /// on in a world built by [`World::from_parts`]); recomputes the current contacts.
    pub fn set_body_line_contacts(&mut self, on: bool) {
        self.body_line_contacts = on;
        self.contacts = self.compute_contacts();
    }

    /// The ego's dynamics ([`EgoConfig::model`]; [`VehicleModel::Raycast`] in a world built
    /// by [`World::from_parts`]). Call it before the first step: the ego starts again at rest
    /// where it stands.
    pub fn set_ego_model(&mut self, model: VehicleModel) {
        if self.ego.model() != model {
            self.ego = Vehicle::with_model(*self.ego.params(), self.ego.position(), self.ego.heading(), model);
        }
    }

    /// Turns the ego's contacts with cars on or off ([`EgoConfig::contacts`]; off in a world
    /// built by [`World::from_parts`]).
    /// Broken-down cars start at rest where they were placed; once pushed, their objects (and
    /// so the crash flags, the lidar and the traffic's front search) follow them.
    pub fn set_ego_contacts(&mut self, on: bool) {
        self.loose = on.then(|| {
            let (mut cars, mut objects) = (Vec::new(), Vec::new());
            for (i, o) in self.objects.all().iter().enumerate() {
                if let ObjectKind::BrokenDown(_, params) = o.kind {
                    cars.push(Vehicle::new(params, o.position, o.heading));
                    objects.push(i);
                }
            }
            LooseCars { cars, objects }
        });
        self.traffic.reserve_loose(self.loose.as_ref().map_or(0, |l| l.cars.len()));
    }

    /// Builds a scenario from explicit parts: a map, the ego's start state and traffic built
    /// for that map (e.g. an imported MetaDrive scenario, see [`crate::import`]); no static
    /// objects.
    pub fn from_parts(map: Arc<Map>, ego: &EgoSpawn, traffic: Traffic) -> World {
        Self::assemble(map, ego, traffic, Objects::none())
    }

    fn assemble(map: Arc<Map>, ego: &EgoSpawn, traffic: Traffic, objects: Objects) -> World {
        let mut on_route = vec![false; map.network.roads().len()];
        for r in &map.route.roads {
            on_route[r.0 as usize] = true;
        }
        let vehicle = Vehicle::with_model(ego.params, ego.position, ego.heading, VehicleModel::Raycast);
        let spawn_lane = ego.lane;
        let mut w = World {
            map,
            ego: vehicle,
            ego_lane: Some(spawn_lane),
            spawn_lane,
            traffic,
            objects,
            steps: 0,
            on_route,
            contacts: Contacts::default(),
            loose: None,
            body_line_contacts: true,
            traffic_ego_lane: None,
        };
        w.ego_lane = w.locate_ego();
        w.contacts = w.compute_contacts();
        w
    }

    /// Advances the scenario by one env step (0.1 s) with the ego action
    /// `[steering, throttle_brake]` (clipped to [-1, 1]) and returns this step's contacts.
    /// Does not allocate.
    pub fn step(&mut self, action: [f64; 2]) -> Contacts {
        let lane = self.traffic_ego_lane.take().or(self.ego_lane);
        let view = EgoView { position: self.ego.position(), velocity: self.ego.velocity(), lane };
        let map = Arc::clone(&self.map);
        match &mut self.loose {
            Some(loose) => {
                let ego = Collider { vehicle: &mut self.ego, action, loose: &mut loose.cars };
                self.traffic.step_with(&map.network, &view, Some(ego));
                for (car, &i) in loose.cars.iter().zip(&loose.objects) {
                    let o = &self.objects.all()[i];
                    if (car.position(), car.heading()) != (o.position, o.heading) {
                        let s = map.network.lane(o.lane).local_coordinates(car.position()).0;
                        self.objects.move_object(i, car.position(), car.heading(), s);
                        self.traffic.move_object(i, car.position(), car.velocity(), s);
                    }
                }
            }
            None => {
                self.traffic.step(&map.network, &view);
                self.ego.step(action);
            }
        }
        self.ego_lane = self.locate_ego();
        self.steps += 1;
        self.contacts = self.compute_contacts();
        self.contacts
    }

    /// One env step without dynamics, for state replay: the ego is put in `ego`, each
    /// `(i, pose)` of `traffic` places car `i` of [`Traffic::all_cars`] (`None`: not in the
    /// world, see [`Traffic::set_car_state`]; cars not listed stay as they are); then, as
    /// after [`World::step`], the step counter advances and the ego lane and contacts are
    /// recomputed. Returns this step's contacts. Does not allocate.
    ///
    /// # Panics
    /// If a car index is out of range.
    pub fn step_placed(&mut self, ego: &KinematicState, traffic: &[(usize, Option<KinematicState>)]) -> Contacts {
        let map = Arc::clone(&self.map);
        self.traffic_ego_lane = None;
        for (i, pose) in traffic {
            self.traffic.set_car_state(&map.network, *i, pose.as_ref());
        }
        self.ego.set_state(ego);
        self.ego_lane = self.locate_ego();
        self.steps += 1;
        self.contacts = self.compute_contacts();
        self.contacts
    }

    /// The map.
    pub fn map(&self) -> &Map {
        &self.map
    }

    /// The shared map (to cache and reuse with [`World::from_map`]).
    pub fn map_arc(&self) -> &Arc<Map> {
        &self.map
    }

    /// The road network of the map.
    pub fn network(&self) -> &RoadNetwork {
        &self.map.network
    }

    /// The ego vehicle.
    pub fn ego(&self) -> &Vehicle {
        &self.ego
    }

    /// The ego footprint (`length × width` at its reported pose) [m, rad].
    pub fn ego_obb(&self) -> Obb {
        let p = self.ego.params();
        Obb::new(self.ego.position(), self.ego.heading(), p.length, p.width)
    }

    /// The ego's current lane: among lanes whose surface contains the ego centre, those of
    /// the previous lane's road first, then route roads, then any, each by smallest heading
    /// difference; if none contains it, the closest lane. An approximation of MetaDrive's
    /// navigation-based `vehicle.lane` that does not need the navigation module.
    pub fn ego_lane(&self) -> Option<LaneId> {
        self.ego_lane
    }

    /// The lane the ego spawned on.
    pub fn spawn_lane(&self) -> LaneId {
        self.spawn_lane
    }

    /// The traffic.
    pub fn traffic(&self) -> &Traffic {
        &self.traffic
    }

    /// Footprints of the traffic cars present in the world [m, rad].
    pub fn traffic_obbs(&self) -> impl Iterator<Item = Obb> + '_ {
        self.traffic.obbs()
    }

    /// Footprints of the traffic cars at their body poses, one substep ahead of the reported
    /// ones: the targets of MetaDrive's lidar (Bullet ray casts see body transforms) [m, rad].
    pub fn traffic_body_obbs(&self) -> impl Iterator<Item = Obb> + '_ {
        self.traffic.body_obbs()
    }

    /// The static objects.
    pub fn objects(&self) -> &Objects {
        &self.objects
    }

    /// The static boxes as the lidar sees them (barriers, broken-down cars) [m, rad].
    pub fn object_lidar_boxes(&self) -> impl Iterator<Item = Obb> + '_ {
        self.objects.all().iter().filter_map(|o| match o.lidar_footprint() {
            Footprint::Box(b) => Some(b),
            Footprint::Circle(..) => None,
        })
    }

    /// The static cylinders as the lidar sees them (cones, warning tripods), as `(centre
    /// [m], radius [m])`.
    pub fn object_lidar_circles(&self) -> impl Iterator<Item = (Vec2, f64)> + '_ {
        self.objects.all().iter().filter_map(|o| match o.lidar_footprint() {
            Footprint::Circle(c, r) => Some((c, r)),
            Footprint::Box(_) => None,
        })
    }

    /// Env steps taken since construction.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Contacts of the last step (of the spawn pose before the first step).
    pub fn contacts(&self) -> Contacts {
        self.contacts
    }

    fn locate_ego(&self) -> Option<LaneId> {
        let net = &self.map.network;
        let p = self.ego.position();
        let h = self.ego.heading();
        let prev_road = self.ego_lane.map(|l| net.lane_road(l));
        let mut best: Option<(u8, f64, LaneId)> = None;
        net.for_each_lane_at(p, |id, s, _| {
            let road = net.lane_road(id);
            let rank = if Some(road) == prev_road {
                0
            } else if self.on_route[road.0 as usize] {
                1
            } else {
                2
            };
            let dh = wrap_angle(net.lane(id).heading_at(s) - h).abs();
            if best.is_none_or(|(br, bd, _)| (rank, dh) < (br, bd)) {
                best = Some((rank, dh, id));
            }
        });
        best.map(|b| b.2).or_else(|| net.closest_lane(p).map(|(l, _)| l))
    }

    fn compute_contacts(&self) -> Contacts {
        let net = &self.map.network;
        let obb = self.ego_obb();
        let mut c = Contacts::default();
        for o in self.traffic.obbs() {
            if obb.overlaps(&o) {
                c.crashed_vehicles += 1;
            }
        }
        for o in self.objects.all() {
            let hit = match o.footprint() {
                Footprint::Circle(center, radius) => obb.overlaps_circle(center, radius),
                Footprint::Box(b) => obb.overlaps(&b),
            };
            if hit && o.is_vehicle() {
                c.crashed_vehicles += 1;
            } else if hit {
                c.crash_object = true;
            }
        }
        c.crash_vehicle = c.crashed_vehicles > 0;
        c.on_lane = net.on_road(obb.center);
        // Lines and sidewalks: the exact test shared with the env, each band clipped to its
        // lane's [0, length] (a lane's lines do not extend beyond its ends).
        let l = if self.body_line_contacts {
            let p = self.ego.params();
            line_contacts(net, &Obb::new(self.ego.body_position(), self.ego.body_heading(), p.length, p.width))
        } else {
            line_contacts(net, &obb)
        };
        c.on_solid_line = l.solid_yellow || l.solid_white;
        c.on_yellow_line = l.solid_yellow;
        c.on_broken_line = l.broken;
        c.crash_sidewalk = l.sidewalk;
        c.lines = l;
        c
    }

    /// Position of the ego [m] (shortcut for `ego().position()`).
    pub fn ego_position(&self) -> Vec2 {
        self.ego.position()
    }
}

#[cfg(test)]
mod tests;
