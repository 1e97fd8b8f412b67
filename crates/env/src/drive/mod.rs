//! The MetaDrive driving task on `crest-sim`: `MetaDrive-v0` and the course's
//! `MetaDrive-Tut-*` ids (docs/metadrive-task.md; the `#…` references below are its sections).
//!
//! * [`config`]: [`DriveConfig`], MetaDrive's keys and the id presets;
//! * [`reward`]: reward, cost, termination (#reward, #events-and-termination) as functions of
//!   named quantities;
//! * [`obs`]: the `LidarStateObservation` (#observation; 259 values by default, plus the optional
//!   side / lane-line detectors and nearest-vehicle features);
//! * [`events`]: footprint-vs-line / sidewalk contact tests behind `out_of_road`
//!   (#events-and-termination);
//! * [`DriveEnv`]: the [`Env`] tying them to the simulator.
//!
//! One step (0.1 s), in MetaDrive's order:
//!
//! ```text
//!   validate + clip action ─► world step: traffic IDM, ego (5 × 0.02 s) ─► navigation update
//!     ─► events (arrive_dest, out_of_road, crash_*, max_step) ─► reward / cost / done
//!     ─► lidar scan, detector scans (road lines built once per map), nearest vehicles
//!     ─► observation
//! ```
//!
//! State replay ([`DriveEnv::reset_world`], [`DriveEnv::replay_step`]): the world step is
//! replaced by placing the ego and the traffic at given states (e.g. MetaDrive's recorded
//! ones, `crest-rl fidelity`); everything after it is the same code as `step`.

pub mod config;
pub mod events;
pub mod obs;
pub mod reward;

pub use config::{
    BODY_LINE_CONTACTS_KEY, DRIVE_IDS, DriveConfig, EGO_CONTACTS_KEY, EgoContacts, HorizonAs, MapArg, RAYCAST_EGO_KEY, RAYCAST_TRAFFIC_KEY,
    SAFE_ID, SEED_EXACT_KEY, TRAFFIC_BODIES_KEY, TRAFFIC_ROUTING_KEY, TrafficMode,
};
pub use reward::RewardTerms;

use crate::api::{BoxSpace, DriveInfo, Env, EnvError, Event, EventSet, Info, Step, validate_action};
use crest_sim::geom::{Obb, Vec2};
use crest_sim::navigation::Navigation;
use crest_sim::objects::{Footprint, ObjectConfig};
use crest_sim::road::{Map, MapConfig, MapSpec, generate};
use crest_sim::sensors::lidar::{Lidar, LidarConfig, add_noise};
use crest_sim::sensors::{LaneLineDetector, RoadLines, SideDetector};
use crest_sim::traffic::TrafficConfig;
use crest_sim::vehicle::{KinematicState, Vehicle, VehicleClass, VehicleModel};
use crest_sim::world::{Contacts as SimContacts, EgoConfig, World, WorldConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use std::sync::Arc;

/// Most maps kept by `store_map` [count], per env and in the process-wide cache; beyond it the
/// cache is cleared.
const MAP_CACHE_LIMIT: usize = 4096;

/// Maps built by any driving env of this process, by (map config, detectors on, scenario). A
/// map is a pure function of those, so the copies of a vector env build each map once instead
/// of once per copy; results are the same either way.
type MapKey = (Arc<str>, bool, u64);
static SHARED_MAPS: std::sync::Mutex<Option<HashMap<MapKey, MapEntry>>> = std::sync::Mutex::new(None);
/// Tags a driving env's snapshot; bumped whenever its layout changes.
const SNAPSHOT_FORMAT: u64 = 0x4352_4553_5444_0002;
/// Bytes of a snapshot in the format before [`SNAPSHOT_FORMAT`]: two `u64`s and two RNG states.
const LEGACY_SNAPSHOT_LEN: usize = 8 + 8 + 2 * 56;

/// A generated map and the detectors' view of it (built once per map; empty while both
/// detectors are off).
#[derive(Debug, Clone)]
struct MapEntry {
    map: Arc<Map>,
    lines: Arc<RoadLines>,
}

/// One episode's state: the simulator world plus the ego's navigation.
#[derive(Debug, Clone)]
struct Episode {
    scenario: u64,
    /// `None` for a world given by `reset_world` (not reproducible from seeds).
    traffic_seed: Option<u64>,
    world: World,
    /// Lane lines and sidewalks of the map, for the side / lane-line detectors.
    lines: Arc<RoadLines>,
    nav: Navigation,
    /// Traffic footprints at their body poses (one substep ahead of the reported ones) and
    /// the static boxes (barriers, broken-down cars), the lidar's targets (reused buffer).
    boxes: Vec<Obb>,
    /// The cones and warning tripods at their lidar radii, the lidar's round targets.
    circles: Vec<(Vec2, f64)>,
    episode_reward: f64,
    /// Sum of the steps' costs.
    episode_cost: f64,
    last_action: [f64; 2],
    last_heading: f64,
    /// The two RNGs as they were before the episode's first observation, and every action
    /// applied since: with the scenario and traffic seed, all a snapshot needs, since a world
    /// replayed from them is the same world, bit for bit.
    start_rngs: (ChaCha8Rng, ChaCha8Rng),
    actions: Vec<[f32; 2]>,
}

/// The MetaDrive task (single agent, lidar-state observation, continuous 2-d action).
pub struct DriveEnv {
    id: String,
    cfg: DriveConfig,
    world_cfg: WorldConfig,
    obs_space: BoxSpace,
    act_space: BoxSpace,
    /// Draws the scenario of an unseeded reset; re-seeded by `reset(Some(seed))`.
    rng: ChaCha8Rng,
    /// Lidar noise (only with `gaussian_noise` / `dropout_prob` > 0).
    noise_rng: ChaCha8Rng,
    lidar: Lidar,
    lidar_buf: Vec<f32>,
    side: SideDetector,
    /// Side-detector points (empty when off).
    side_buf: Vec<f32>,
    lane_line: LaneLineDetector,
    /// Lane-line-detector points (empty when off).
    lane_buf: Vec<f32>,
    /// Nearest-vehicle features, 4 per vehicle (empty when off).
    others_buf: Vec<f32>,
    others_scratch: Vec<obs::Other>,
    maps: HashMap<u64, MapEntry>,
    /// `world_cfg.map` as text: this env's part of the [`SHARED_MAPS`] key.
    map_key: Arc<str>,
    ep: Option<Episode>,
}

impl std::fmt::Debug for DriveEnv {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DriveEnv").field("id", &self.id).field("cfg", &self.cfg).finish_non_exhaustive()
    }
}

impl DriveEnv {
    /// The env registered as `id` (one of [`DRIVE_IDS`]) with `key=value` overrides applied
    /// (see [`DriveConfig::set`]).
    pub fn from_id<'a>(id: &str, overrides: impl IntoIterator<Item = (&'a str, &'a str)>) -> Result<Self, EnvError> {
        let cfg = DriveConfig::preset(id).ok_or_else(|| EnvError::UnknownId(id.to_string()))?.with_overrides(overrides)?;
        Self::new(id, cfg)
    }

    /// An env named `id` with configuration `cfg` (validated). Nothing is generated until the
    /// first `reset`.
    pub fn new(id: &str, cfg: DriveConfig) -> Result<Self, EnvError> {
        cfg.validate()?;
        let map = match &cfg.map {
            MapArg::Blocks(n) => MapSpec::Blocks(*n),
            MapArg::Sequence(s) => MapSpec::Sequence(s.clone()),
        };
        let map_cfg = MapConfig {
            map,
            lane_width: cfg.map_config.lane_width,
            lane_num: cfg.map_config.lane_num,
            exit_length: cfg.map_config.exit_length,
            random_lane_width: cfg.random_lane_width,
            random_lane_num: cfg.random_lane_num,
            seed_exact: cfg.crest_seed_exact,
        };
        let traffic = TrafficConfig {
            density: cfg.traffic_density,
            mode: cfg.traffic_mode,
            need_inverse_traffic: cfg.need_inverse_traffic,
            random_params: true,
            bodies: cfg.crest_traffic_bodies,
            metadrive_routing: cfg.crest_traffic_routing,
            raycast: cfg.crest_raycast_traffic,
        };
        let v = &cfg.vehicle_config;
        let ego = EgoConfig {
            class: VehicleClass::Default,
            random_params: true,
            random_spawn_lane: cfg.random_spawn_lane_index,
            spawn_lane_index: v.spawn_lane_index,
            spawn_longitude: v.spawn_longitude,
            spawn_lateral: v.spawn_lateral,
            contacts: match cfg.crest_ego_contacts {
                EgoContacts::Auto => !(cfg.crash_vehicle_done && cfg.crash_object_done),
                EgoContacts::On => true,
                EgoContacts::Off => false,
            },
            body_line_contacts: cfg.crest_body_line_contacts,
            model: if cfg.crest_raycast_ego { VehicleModel::Raycast } else { VehicleModel::Planar },
        };
        let world_cfg = WorldConfig { map: map_cfg, traffic, ego, objects: ObjectConfig { accident_prob: cfg.accident_prob } };
        let l = &cfg.vehicle_config.lidar;
        let lidar = Lidar::new(LidarConfig { num_lasers: l.num_lasers, distance: l.distance, start_phase_offset: 0.0 });
        let (sd, ld) = (&v.side_detector, &v.lane_line_detector);
        let side = SideDetector::new(sd.num_lasers, sd.distance);
        let lane_line = LaneLineDetector::new(ld.num_lasers, ld.distance);
        let num_others = if l.num_lasers > 0 { l.num_others } else { 0 };
        Ok(Self {
            id: id.to_string(),
            obs_space: BoxSpace::uniform(cfg.obs_dim(), 0.0, 1.0),
            act_space: BoxSpace::uniform(2, -1.0, 1.0),
            rng: ChaCha8Rng::seed_from_u64(0),
            noise_rng: ChaCha8Rng::seed_from_u64(0),
            lidar_buf: vec![1.0; l.num_lasers],
            lidar,
            side_buf: vec![1.0; if side.available() { side.num_lasers() } else { 0 }],
            side,
            lane_buf: vec![1.0; if lane_line.available() { lane_line.num_lasers() } else { 0 }],
            lane_line,
            others_buf: vec![0.0; obs::OTHER_DIM * num_others],
            others_scratch: Vec::with_capacity(num_others),
            maps: HashMap::new(),
            map_key: format!("{:?}", world_cfg.map).into(),
            ep: None,
            world_cfg,
            cfg,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &DriveConfig {
        &self.cfg
    }

    /// The current episode's map (`None` before the first reset).
    pub fn map(&self) -> Option<&Map> {
        self.ep.as_ref().map(|e| e.world.map())
    }

    /// The ego vehicle (`None` before the first reset).
    pub fn ego(&self) -> Option<&Vehicle> {
        self.ep.as_ref().map(|e| e.world.ego())
    }

    /// The simulator world: map, ego, traffic (`None` before the first reset).
    pub fn world(&self) -> Option<&World> {
        self.ep.as_ref().map(|e| &e.world)
    }

    /// The ego's navigation (`None` before the first reset).
    pub fn navigation(&self) -> Option<&Navigation> {
        self.ep.as_ref().map(|e| &e.nav)
    }

    /// Scenario seed of the current episode (`None` before the first reset).
    pub fn scenario(&self) -> Option<u64> {
        self.ep.as_ref().map(|e| e.scenario)
    }

    fn map_for(&mut self, scenario: u64) -> Result<MapEntry, EnvError> {
        if let Some(m) = self.maps.get(&scenario) {
            return Ok(m.clone());
        }
        let detectors = self.side.available() || self.lane_line.available();
        let key = (Arc::clone(&self.map_key), detectors, scenario);
        let shared = |f: &mut dyn FnMut(&mut HashMap<MapKey, MapEntry>)| {
            let mut g = SHARED_MAPS.lock().unwrap_or_else(|p| p.into_inner());
            f(g.get_or_insert_with(HashMap::new));
        };
        let mut found = None;
        if self.cfg.store_map {
            shared(&mut |m| found = m.get(&key).cloned());
        }
        let m = match found {
            Some(m) => m,
            None => {
                let map = Arc::new(
                    generate(scenario, &self.world_cfg.map).map_err(|e| EnvError::Runtime(format!("map of scenario {scenario}: {e}")))?,
                );
                let lines = Arc::new(if detectors { RoadLines::new(&map.network) } else { RoadLines::default() });
                let m = MapEntry { map, lines };
                if self.cfg.store_map {
                    shared(&mut |c| {
                        if c.len() >= MAP_CACHE_LIMIT {
                            c.clear();
                        }
                        c.insert(key.clone(), m.clone());
                    });
                }
                m
            }
        };
        if self.cfg.store_map {
            if self.maps.len() >= MAP_CACHE_LIMIT {
                self.maps.clear();
            }
            self.maps.insert(scenario, m.clone());
        }
        Ok(m)
    }

    /// Writes the observation of the current state.
    fn observe(&mut self, obs: &mut [f32]) {
        let Some(ep) = &self.ep else { return };
        let ego = ep.world.ego();
        let (pos, heading) = (ego.position(), ego.heading());
        self.lidar.scan(pos, heading, &ep.boxes, &mut self.lidar_buf);
        self.lidar.add_circles(pos, heading, &ep.circles, &mut self.lidar_buf);
        let l = &self.cfg.vehicle_config.lidar;
        if l.gaussian_noise > 0.0 || l.dropout_prob > 0.0 {
            add_noise(&mut self.lidar_buf, l.gaussian_noise, l.dropout_prob, &mut self.noise_rng);
        }
        if !self.side_buf.is_empty() {
            self.side.scan(&ep.lines, pos, heading, &mut self.side_buf);
        }
        if !self.lane_buf.is_empty() {
            self.lane_line.scan(&ep.lines, pos, heading, &mut self.lane_buf);
        }
        if !self.others_buf.is_empty() {
            let me = obs::OthersEgo {
                position: pos,
                heading,
                velocity_km_h: ego.velocity() * 3.6,
                max_speed_km_h: ego.params().max_speed_km_h,
                distance: l.distance,
            };
            // Broken-down cars are vehicles to MetaDrive's `get_surrounding_vehicles`.
            let broken = ep.world.objects().all().iter().filter(|o| o.is_vehicle());
            let cars = ep.world.traffic().cars().map(|c| (c.obb(), c.velocity() * 3.6));
            let cars = cars.chain(broken.filter_map(|o| match o.footprint() {
                Footprint::Box(b) => Some((b, Vec2::default())),
                Footprint::Circle(..) => None,
            }));
            obs::write_others(&me, cars, &mut self.others_scratch, &mut self.others_buf);
        }
        let parts = obs::ObsParts {
            road: ep.nav.ego_road_obs(ep.world.map(), pos, heading),
            navi: ep.nav.navi_obs(),
            speed_km_h: ego.speed_km_h(),
            max_speed_km_h: ego.params().max_speed_km_h,
            steering: ego.steering(),
            last_action: ep.last_action,
            heading,
            last_heading: ep.last_heading,
            side: &self.side_buf,
            lane_line: &self.lane_buf,
            others: &self.others_buf,
            lidar: &self.lidar_buf,
        };
        obs::write_obs(&parts, obs);
    }

    fn check_obs_len(&self, obs: &[f32]) -> Result<(), EnvError> {
        if obs.len() != self.obs_space.dim() {
            return Err(EnvError::Runtime(format!("observation buffer has {} values, expected {}", obs.len(), self.obs_space.dim())));
        }
        Ok(())
    }
}

/// This step's events (docs/metadrive-task.md#events-and-termination) from the state after the
/// step: vehicle / object crashes and lines and sidewalks ([`events::contacts`]) from the
/// world's contacts `crash` of that state, the rest from the navigation. The events of a step:
/// what `DriveEnv::step` reports, for callers that drive a `World` and `Navigation` themselves
/// (e.g. `crest-rl fidelity`).
pub fn step_events(world: &World, nav: &Navigation, crash: &SimContacts, cfg: &DriveConfig) -> EventSet {
    let map = world.map();
    let pos = world.ego_obb().center;
    let mut ev = EventSet::EMPTY;
    if nav.arrived(map, pos) {
        ev.insert(Event::ArriveDest);
    }
    let contacts = crash.lines;
    let mut out = !nav.on_lane();
    if cfg.out_of_route_done {
        let (l, r) = nav.dist_to_left_right(map, pos);
        out |= l < 0.0 || r < 0.0;
    } else if cfg.on_continuous_line_done {
        out |= contacts.continuous();
    }
    if cfg.on_broken_line_done {
        out |= contacts.broken;
    }
    if out {
        ev.insert(Event::OutOfRoad);
    }
    if contacts.sidewalk {
        ev.insert(Event::CrashSidewalk);
    }
    if crash.crash_vehicle {
        ev.insert(Event::CrashVehicle);
    }
    if crash.crash_object {
        ev.insert(Event::CrashObject);
    }
    if cfg.horizon.is_some_and(|h| world.steps() >= h as u64) {
        ev.insert(Event::MaxStep);
    }
    ev
}

impl Env for DriveEnv {
    fn id(&self) -> &str {
        &self.id
    }
    fn observation_space(&self) -> &BoxSpace {
        &self.obs_space
    }
    fn action_space(&self) -> &BoxSpace {
        &self.act_space
    }
    /// The horizon; `usize::MAX` without one.
    fn max_episode_steps(&self) -> usize {
        self.cfg.horizon.unwrap_or(usize::MAX)
    }

    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<Info, EnvError> {
        self.check_obs_len(obs)?;
        let scenario = match seed {
            Some(s) => {
                self.rng = ChaCha8Rng::seed_from_u64(s);
                self.noise_rng = ChaCha8Rng::seed_from_u64(s);
                self.noise_rng.set_stream(1);
                self.cfg.scenario_for_seed(s)
            }
            None => self.cfg.start_seed + self.rng.random_range(0..self.cfg.num_scenarios),
        };
        let traffic_seed = if self.cfg.random_traffic { self.rng.random() } else { scenario };
        self.start_episode(scenario, traffic_seed, obs)
    }

    fn snapshot(&mut self) -> Option<Vec<u8>> {
        // A world is not serialisable, but it is a function of (scenario, traffic seed, the
        // RNGs at the episode's start, the actions since), so that is what a snapshot holds.
        let ep = self.ep.as_ref()?;
        let traffic_seed = ep.traffic_seed?;
        let mut w = crate::snapshot::Writer::default();
        w.u64(SNAPSHOT_FORMAT).u64(ep.scenario).u64(traffic_seed).rng(&ep.start_rngs.0).rng(&ep.start_rngs.1);
        w.u64(ep.actions.len() as u64);
        for a in &ep.actions {
            w.f32(a[0]).f32(a[1]);
        }
        Some(w.0)
    }

    fn restore(&mut self, state: &[u8], obs: &mut [f32]) -> Result<(), EnvError> {
        let mut r = crate::snapshot::Reader(state);
        let format = r.u64()?;
        if format != SNAPSHOT_FORMAT && state.len() == LEGACY_SNAPSHOT_LEN {
            // Written before mid-episode snapshots (CHANGELOG.md): an episode's first step,
            // (scenario, traffic seed, the RNGs after its first observation).
            let mut r = crate::snapshot::Reader(state);
            let (scenario, traffic_seed, rng, noise_rng) = (r.u64()?, r.u64()?, r.rng()?, r.rng()?);
            r.finish()?;
            self.check_obs_len(obs)?;
            self.start_episode(scenario, traffic_seed, obs)?;
            (self.rng, self.noise_rng) = (rng, noise_rng);
            return Ok(());
        }
        if format != SNAPSHOT_FORMAT {
            return Err(EnvError::Runtime(format!("driving env snapshot of format {format}, expected {SNAPSHOT_FORMAT}")));
        }
        let (scenario, traffic_seed, rng, noise_rng, n) = (r.u64()?, r.u64()?, r.rng()?, r.rng()?, r.u64()?);
        if n > self.max_episode_steps() as u64 {
            return Err(EnvError::Runtime(format!("driving env snapshot of {n} steps, past the horizon")));
        }
        let mut actions = Vec::with_capacity(n as usize);
        for _ in 0..n {
            actions.push([r.f32()?, r.f32()?]);
        }
        r.finish()?;
        self.check_obs_len(obs)?;
        (self.rng, self.noise_rng) = (rng, noise_rng);
        self.start_episode(scenario, traffic_seed, obs)?;
        for a in &actions {
            let s = self.step(a, obs)?;
            if s.done() {
                return Err(EnvError::Runtime("driving env snapshot ends an episode before its last action".into()));
            }
        }
        Ok(())
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Result<Step, EnvError> {
        validate_action(action, 2)?;
        self.check_obs_len(obs)?;
        let Some(ep) = self.ep.as_mut() else {
            return Err(EnvError::Runtime("step() before reset()".into()));
        };
        ep.actions.push([action[0], action[1]]);
        let a = [(action[0] as f64).clamp(-1.0, 1.0), (action[1] as f64).clamp(-1.0, 1.0)];
        let (last_pos, last_heading) = (ep.world.ego().position(), ep.world.ego().heading());
        if self.cfg.crest_traffic_routing {
            ep.world.set_traffic_ego_lane(ep.nav.current_lane());
        }
        let crash = ep.world.step(a);
        Ok(self.finish_step(a, last_pos, last_heading, &crash, obs))
    }
}

/// One step of a state replay (see [`DriveEnv::replay_step`]).
#[derive(Debug, Clone, Copy)]
pub struct ReplayStep<'a> {
    /// The action this step applied, `[steering, throttle]` (clipped to [-1, 1] as by `step`).
    pub action: [f32; 2],
    /// The ego's state after the step.
    pub ego: KinematicState,
    /// Traffic cars after the step, `(index into world().traffic().all_cars(), state)`; `None`
    /// takes a car out of the world. Cars not listed keep their state.
    pub traffic: &'a [(usize, Option<KinematicState>)],
}

impl DriveEnv {
    /// Starts an episode on a given world (e.g. an imported MetaDrive scenario) instead of a
    /// generated one, and writes its first observation. The episode cannot be snapshotted.
    pub fn reset_world(&mut self, world: World, obs: &mut [f32]) -> Result<Info, EnvError> {
        self.check_obs_len(obs)?;
        let detectors = self.side.available() || self.lane_line.available();
        let lines = Arc::new(if detectors { RoadLines::new(&world.map().network) } else { RoadLines::default() });
        let scenario = world.map().seed;
        self.begin(scenario, None, world, lines, obs)
    }

    /// One step of a state replay: instead of integrating the dynamics, the ego and the
    /// traffic are put at the given states (`World::step_placed`); then exactly what `step`
    /// does after the world step: navigation update, events, reward, done flags, info and
    /// observation, with `state.action` as the last action and the ego's state before this
    /// call as the previous pose (progress, yaw rate). Replaying a run's states in order from
    /// its reset reproduces that run's observations, rewards and events. Does not allocate.
    pub fn replay_step(&mut self, state: &ReplayStep, obs: &mut [f32]) -> Result<Step, EnvError> {
        validate_action(&state.action, 2)?;
        self.check_obs_len(obs)?;
        let Some(ep) = self.ep.as_mut() else {
            return Err(EnvError::Runtime("replay_step() before reset()".into()));
        };
        let n = ep.world.traffic().all_cars().len();
        if let Some((i, _)) = state.traffic.iter().find(|(i, _)| *i >= n) {
            return Err(EnvError::Runtime(format!("replay_step: traffic car {i} of {n}")));
        }
        // Placed states are not a function of the actions: no snapshot from here on.
        ep.traffic_seed = None;
        let a = [(state.action[0] as f64).clamp(-1.0, 1.0), (state.action[1] as f64).clamp(-1.0, 1.0)];
        let (last_pos, last_heading) = (ep.world.ego().position(), ep.world.ego().heading());
        let crash = ep.world.step_placed(&state.ego, state.traffic);
        Ok(self.finish_step(a, last_pos, last_heading, &crash, obs))
    }

    /// Everything of a step after the world moved: navigation, events, reward, info, observation.
    fn finish_step(&mut self, a: [f64; 2], last_pos: Vec2, last_heading: f64, crash: &SimContacts, obs: &mut [f32]) -> Step {
        let cfg = &self.cfg;
        let ep = self.ep.as_mut().expect("finish_step after a world step");
        let ego = ep.world.ego();
        let (pos, heading) = (ego.position(), ego.heading());
        ep.boxes.clear();
        ep.boxes.extend(ep.world.traffic_body_obbs());
        ep.boxes.extend(ep.world.object_lidar_boxes());
        let map = ep.world.map();
        ep.nav.update(map, pos, heading);
        ep.last_action = a;
        ep.last_heading = last_heading;

        let events = step_events(&ep.world, &ep.nav, crash, cfg);
        let (map, ego) = (ep.world.map(), ep.world.ego());
        let lane = map.network.lane(ep.nav.reward_lane(map));
        let (s_now, d_now) = lane.local_coordinates(pos);
        let (s_last, _) = lane.local_coordinates(last_pos);
        let f_lat = reward::lateral_factor(d_now, ep.nav.current_lane_width(map), cfg.use_lateral_reward);
        let r = reward::reward(s_now - s_last, ego.speed_km_h(), ego.params().max_speed_km_h, f_lat, ep.nav.reward_sign(map), events, cfg);
        let (terminated, truncated) = reward::done(events, cfg);
        ep.episode_reward += r.total;
        ep.episode_cost += r.cost;
        let crash =
            [Event::CrashVehicle, Event::CrashObject, Event::CrashBuilding, Event::CrashSidewalk].iter().any(|&e| events.contains(e));
        let drive = DriveInfo {
            env_seed: ep.scenario,
            route_completion: ep.nav.route_completion(),
            velocity: ego.speed(),
            steering: ego.steering(),
            acceleration: ego.throttle_brake(),
            cost: r.cost,
            step_reward: r.dense,
            episode_reward: ep.episode_reward,
            episode_length: ep.world.steps(),
            crash,
            total_cost: cfg.reports_total_cost().then_some(ep.episode_cost),
        };
        self.observe(obs);
        Step { reward: r.total, terminated, truncated, info: Info { events, drive: Some(drive) } }
    }

    /// Builds scenario `scenario`'s world with traffic seeded by `traffic_seed` and writes the first observation.
    fn start_episode(&mut self, scenario: u64, traffic_seed: u64, obs: &mut [f32]) -> Result<Info, EnvError> {
        let MapEntry { map, lines } = self.map_for(scenario)?;
        let world =
            World::from_map(map, traffic_seed, &self.world_cfg).map_err(|e| EnvError::Runtime(format!("scenario {scenario}: {e}")))?;
        self.begin(scenario, Some(traffic_seed), world, lines, obs)
    }

    /// Starts the episode on `world` (`traffic_seed` `None`: not generated, no snapshot).
    fn begin(
        &mut self,
        scenario: u64,
        traffic_seed: Option<u64>,
        world: World,
        lines: Arc<RoadLines>,
        obs: &mut [f32],
    ) -> Result<Info, EnvError> {
        let ego = world.ego();
        let nav = Navigation::new(world.map(), ego.position(), ego.heading());
        let last_heading = ego.heading();
        let start_rngs = (self.rng.clone(), self.noise_rng.clone());
        let (mut boxes, mut circles, mut actions) = self.ep.take().map(|e| (e.boxes, e.circles, e.actions)).unwrap_or_default();
        boxes.clear();
        circles.clear();
        actions.clear();
        // Room for a whole episode's actions, so that stepping does not allocate.
        actions.reserve(self.cfg.horizon.unwrap_or(1000).min(100_000));
        boxes.reserve(world.traffic().all_cars().len() + world.objects().all().len());
        boxes.extend(world.traffic_body_obbs());
        boxes.extend(world.object_lidar_boxes());
        circles.extend(world.object_lidar_circles());
        self.ep = Some(Episode {
            scenario,
            traffic_seed,
            world,
            lines,
            nav,
            boxes,
            circles,
            episode_reward: 0.0,
            episode_cost: 0.0,
            last_action: [0.0, 0.0],
            last_heading,
            start_rngs,
            actions,
        });
        self.observe(obs);
        let ep = self.ep.as_ref().expect("episode just set");
        let drive = DriveInfo {
            env_seed: scenario,
            route_completion: ep.nav.route_completion(),
            velocity: ep.world.ego().speed(),
            ..DriveInfo::default()
        };
        Ok(Info { events: EventSet::EMPTY, drive: Some(drive) })
    }
}
