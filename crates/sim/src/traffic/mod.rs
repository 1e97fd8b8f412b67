//! Traffic: MetaDrive's `PGTrafficManager` + `IDMPolicy` (spec §7).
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
//! Traffic cars run the calibrated [`Vehicle`] model, as MetaDrive drives them with the
//! same Bullet physics as the ego. Parked cars are not stepped (at rest under the idle brake
//! the model stays exactly at rest), so only triggered cars cost anything. Measured
//! (`examples/bench_world.rs`, release, shared 2-core Xeon): `Vehicle::step` 0.38 µs, a whole
//! active car (physics + IDM/PID + bookkeeping) ≈ 0.75 µs per step; a kinematic lane-following
//! model would save at most ≈ 0.4 µs per active car, not worth losing the shared dynamics.
//! Cars do not collide with each other (no contact response); only the ego's contacts are
//! reported, by [`crate::world::World`].
//!
//! # Routing
//!
//! Each car gets a route from its spawn road to a random socket of the last block (BFS,
//! MetaDrive's `shortest_path`; sockets touching its start node are skipped); routes are
//! computed at reset. Lanes connect when a lane of the next road starts at the lane's end.

pub mod idm;

use crate::geom::{Obb, Vec2, wrap_angle};
use crate::road::{BlockType, LaneId, Map, Node, RoadId, RoadKey, RoadNetwork, Socket};
use crate::vehicle::{KinematicState, Vehicle, VehicleClass, VehicleParams};
use idm::Pid;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use std::fmt;

/// Spacing of candidate spawn slots along a lane [m] (`VEHICLE_GAP`).
pub const VEHICLE_GAP: f64 = 10.0;
/// Traffic vehicle classes and their probabilities (`random_vehicle_type`, p = [0.2, 0.3, 0.3, 0.2]).
pub const TRAFFIC_CLASSES: [(VehicleClass, f64); 4] =
    [(VehicleClass::S, 0.2), (VehicleClass::M, 0.3), (VehicleClass::L, 0.3), (VehicleClass::XL, 0.2)];
/// Two lanes connect when the first one's end is this close to the second one's start [m].
const CONNECT_TOLERANCE: f64 = 0.1;
/// Densities below this spawn nothing (MetaDrive: `abs(density) < 1e-2`).
const MIN_DENSITY: f64 = 1e-2;

/// How traffic is spawned and recycled (`traffic_mode`, spec §7.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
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
}

impl Default for TrafficConfig {
    /// MetaDriveEnv defaults: density 0.1, trigger mode, no inverse traffic, random forces.
    fn default() -> Self {
        Self { density: 0.1, mode: TrafficMode::Trigger, need_inverse_traffic: false, random_params: true }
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

/// Lane successor graph in CSR form: lanes of successor roads starting at a lane's end.
#[derive(Debug, Clone, Default)]
struct LaneGraph {
    start: Vec<u32>,
    next: Vec<LaneId>,
}

impl LaneGraph {
    fn build(net: &RoadNetwork) -> Self {
        let mut g = Self { start: Vec::with_capacity(net.lanes().len() + 1), next: Vec::new() };
        g.start.push(0);
        for (i, lane) in net.lanes().iter().enumerate() {
            let road = net.lane_road(LaneId(i as u32));
            let end = lane.end();
            for &r in net.successors(road) {
                let rd = net.road(r);
                for k in 0..rd.lane_count() {
                    let id = rd.lane_id(k);
                    if (net.lane(id).start() - end).norm() < CONNECT_TOLERANCE {
                        g.next.push(id);
                    }
                }
            }
            g.start.push(g.next.len() as u32);
        }
        g
    }
    fn succ(&self, l: LaneId) -> &[LaneId] {
        &self.next[self.start[l.0 as usize] as usize..self.start[l.0 as usize + 1] as usize]
    }
    /// MetaDrive `a.is_previous_lane_of(b)`.
    fn is_previous(&self, a: LaneId, b: LaneId) -> bool {
        self.succ(a).contains(&b)
    }
}

/// Precomputed routes, flat.
#[derive(Debug, Clone, Default)]
struct Routes {
    roads: Vec<RoadId>,
    /// Per route road: a parallel road ending at the same node that leads into the next
    /// route road when this one does not (ramp deceleration lanes), to merge into early.
    merge: Vec<Option<RoadId>>,
    spans: Vec<(u32, u32)>,
}

impl Routes {
    fn get(&self, i: u32) -> &[RoadId] {
        let (a, b) = self.spans[i as usize];
        &self.roads[a as usize..b as usize]
    }
    fn merge_road(&self, i: u32, pos: usize) -> Option<RoadId> {
        let (a, _) = self.spans[i as usize];
        self.merge[a as usize + pos]
    }
    fn push(&mut self, net: &RoadNetwork, g: &LaneGraph, roads: &[RoadId]) -> u32 {
        let a = self.roads.len() as u32;
        let leads = |from: RoadId, to: RoadId| {
            let r = net.road(from);
            (0..r.lane_count()).any(|k| g.succ(r.lane_id(k)).iter().any(|&l| net.lane_road(l) == to))
        };
        for w in roads.windows(2) {
            let m = if leads(w[0], w[1]) {
                None
            } else {
                let end = net.road(w[0]).key.to;
                (0..net.roads().len() as u32).map(RoadId).find(|&m| m != w[0] && net.road(m).key.to == end && leads(m, w[1]))
            };
            self.merge.push(m);
        }
        if !roads.is_empty() {
            self.merge.push(None);
        }
        self.roads.extend_from_slice(roads);
        self.spans.push((a, self.roads.len() as u32));
        (self.spans.len() - 1) as u32
    }
}

/// Snapshot of one object for the IDM's front/back search.
#[derive(Debug, Clone, Copy)]
struct Snap {
    pos: Vec2,
    vel: Vec2,
    speed_kmh: f64,
    lane: Option<LaneId>,
    s: f64,
}

/// Blocks' cars waiting for their trigger road.
#[derive(Debug, Clone, Copy)]
struct Trigger {
    road: Option<RoadId>,
    cars: (u32, u32),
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
    rng: ChaCha8Rng,
    snaps: Vec<Snap>,
}

/// The socket of the previous block that block `bi` was plugged into.
fn pre_block_socket(map: &Map, bi: usize) -> Option<Socket> {
    let net = &map.network;
    map.blocks[bi - 1].sockets.iter().copied().find(|s| net.roads_from(s.positive.to).iter().any(|&r| net.road(r).block as usize == bi))
}

/// Respawn roads of block `bi` (MetaDrive `get_respawn_roads`, after the next block took its socket).
fn respawn_roads(map: &Map, bi: usize) -> Vec<RoadKey> {
    let b = &map.blocks[bi];
    let id = |part: u8, road: u8| Node::new(bi as u16, b.kind.id() as u8, part, road);
    match b.kind {
        BlockType::First => vec![RoadKey::new(Node::first(1), Node::first(2))],
        BlockType::InRamp => vec![RoadKey::new(id(1, 0), id(1, 1))],
        BlockType::Straight | BlockType::Curve | BlockType::OutRamp => Vec::new(),
        BlockType::Intersection | BlockType::TIntersection | BlockType::Roundabout => {
            let used = (bi + 1 < map.blocks.len()).then(|| pre_block_socket(map, bi + 1)).flatten();
            b.sockets.iter().filter(|s| Some(**s) != used).map(|s| s.negative).collect()
        }
    }
}

/// Candidate spawn roads of block `bi` in trigger / hybrid mode (see the module docs).
fn intermediate_spawn_roads(map: &Map, bi: usize, inverse: bool) -> Vec<RoadId> {
    let net = &map.network;
    let b = &map.blocks[bi];
    let respawn: Vec<RoadId> = respawn_roads(map, bi).into_iter().filter_map(|k| net.road_id(k)).collect();
    let own = |negative: bool| -> Vec<RoadId> {
        (0..net.roads().len() as u32)
            .map(RoadId)
            .filter(|&r| net.road(r).block as usize == bi && net.road(r).key.is_negative() == negative)
            .collect()
    };
    let mut roads = match b.kind {
        BlockType::First => Vec::new(),
        BlockType::Straight | BlockType::Curve | BlockType::OutRamp | BlockType::InRamp => {
            let mut r = own(false);
            for x in &respawn {
                if !r.contains(x) {
                    r.push(*x);
                }
            }
            if b.kind == BlockType::InRamp
                && let Some(s) = b.sockets.first().and_then(|s| net.road_id(s.positive))
            {
                r.retain(|&x| x != s);
            }
            r
        }
        BlockType::Intersection | BlockType::TIntersection => respawn,
        BlockType::Roundabout => {
            let mut r = respawn;
            for part in 0..4u8 {
                let k = RoadKey::new(Node::new(bi as u16, b'O', part, 0), Node::new(bi as u16, b'O', part, 1));
                if let Some(id) = net.road_id(k) {
                    r.push(id);
                }
            }
            r
        }
    };
    if inverse && matches!(b.kind, BlockType::Straight | BlockType::Curve | BlockType::InRamp | BlockType::OutRamp) {
        roads.extend(own(true));
    }
    roads
}

/// Spawn slots `(lane, longitude)` of `roads` and the total lane length [m].
fn slots(net: &RoadNetwork, roads: &[RoadId]) -> (Vec<(LaneId, f64)>, f64) {
    let mut out = Vec::new();
    let mut total = 0.0;
    for &r in roads {
        let rd = net.road(r);
        for k in 0..rd.lane_count() {
            let id = rd.lane_id(k);
            let len = net.lane(id).length;
            total += len;
            for i in 0..(len / VEHICLE_GAP) as usize {
                out.push((id, i as f64 * VEHICLE_GAP));
            }
        }
    }
    (out, total)
}

/// MetaDrive's trigger-mode car count for candidate lanes of total length `total_length` [m]:
/// `floor(floor(total_length / 10) * density)` (spec §7.2).
pub fn block_vehicle_count(total_length: f64, density: f64) -> usize {
    ((total_length / VEHICLE_GAP).floor() * density).floor().max(0.0) as usize
}

fn sample_class(rng: &mut ChaCha8Rng) -> VehicleClass {
    let u: f64 = rng.random();
    let mut acc = 0.0;
    for (c, p) in TRAFFIC_CLASSES {
        acc += p;
        if u < acc {
            return c;
        }
    }
    VehicleClass::XL
}

/// Three lanes `[left, lane, right]` of `lane`'s road (None where absent).
fn lane_triple(net: &RoadNetwork, lane: LaneId) -> ([Option<LaneId>; 3], usize, usize) {
    let road = net.road(net.lane_road(lane));
    let first = road.lane_id(0).0;
    let idx = (lane.0 - first) as usize;
    let n = road.lane_count();
    let left = (idx > 0).then(|| road.lane_id(idx - 1));
    let right = (idx + 1 < n).then(|| road.lane_id(idx + 1));
    ([left, Some(lane), right], idx, n)
}

/// Result of MetaDrive's `FrontBackObjects.get_find_front_back_objs` for `[left, lane, right]`.
#[derive(Debug, Clone, Copy)]
struct FrontBack {
    front: [Option<usize>; 3],
    back: [Option<usize>; 3],
    /// `None` where the lane does not exist; the search distance when nothing was found.
    front_d: [Option<f64>; 3],
    back_d: [Option<f64>; 3],
}

fn find_front_back(
    net: &RoadNetwork,
    g: &LaneGraph,
    snaps: &[Snap],
    me: usize,
    lanes: [Option<LaneId>; 3],
    pos: Vec2,
    max_distance: f64,
) -> FrontBack {
    let mut fb = FrontBack {
        front: [None; 3],
        back: [None; 3],
        front_d: lanes.map(|l| l.map(|_| max_distance)),
        back_d: lanes.map(|l| l.map(|_| max_distance)),
    };
    let mut cur_long = [0.0; 3];
    let mut left_long = [0.0; 3];
    for i in 0..3 {
        if let Some(l) = lanes[i] {
            let lane = net.lane(l);
            cur_long[i] = lane.local_coordinates(pos).0;
            left_long[i] = lane.length - cur_long[i];
        }
    }
    let mut found_front = [false; 3];
    let mut found_back = [false; 3];
    let r2 = idm::SURROUNDING_RADIUS * idm::SURROUNDING_RADIUS;
    for (j, o) in snaps.iter().enumerate() {
        let d = o.pos - pos;
        if j == me || d.dot(d) > r2 {
            continue;
        }
        let Some(ol) = o.lane else { continue };
        for i in 0..3 {
            let Some(l) = lanes[i] else { continue };
            let (Some(fd), Some(bd)) = (fb.front_d[i], fb.back_d[i]) else { continue };
            if ol == l {
                let long = o.s - cur_long[i];
                if fd > long && long > 0.0 {
                    fb.front_d[i] = Some(long);
                    fb.front[i] = Some(j);
                    found_front[i] = true;
                }
                if long < 0.0 && -long < bd {
                    fb.back_d[i] = Some(-long);
                    fb.back[i] = Some(j);
                    found_back[i] = true;
                }
            } else if !found_front[i] && g.is_previous(l, ol) {
                let long = o.s + left_long[i];
                if fd > long && long > 0.0 {
                    fb.front_d[i] = Some(long);
                    fb.front[i] = Some(j);
                }
            } else if !found_back[i] && g.is_previous(ol, l) {
                let long = net.lane(ol).length - o.s + cur_long[i];
                if bd > long {
                    fb.back_d[i] = Some(long);
                    fb.back[i] = Some(j);
                }
            }
        }
    }
    fb
}

impl Traffic {
    /// Spawns the traffic of `map` for `cfg`, drawing everything from `rng`.
    pub fn new(map: &Map, cfg: &TrafficConfig, rng: &mut ChaCha8Rng) -> Result<Self, TrafficError> {
        Self::build(map, cfg, rng, None)
    }

    /// Traffic with the given cars instead of sampled ones (e.g. MetaDrive's initial states,
    /// see [`crate::import`]): each car is placed at rest on its lane at `(longitude,
    /// lateral)` with its class and parameters; destinations, lane-change timers and the
    /// trigger grouping (per `block`, trigger / hybrid mode) follow [`Traffic::new`], drawn
    /// from `rng`. In respawn mode every car is active from the start. `cfg.density` only
    /// matters for respawn recycling.
    pub fn from_cars(map: &Map, cfg: &TrafficConfig, rng: &mut ChaCha8Rng, cars: &[CarSpec]) -> Result<Self, TrafficError> {
        Self::build(map, cfg, rng, Some(cars))
    }

    fn build(map: &Map, cfg: &TrafficConfig, rng: &mut ChaCha8Rng, given: Option<&[CarSpec]>) -> Result<Self, TrafficError> {
        if !(cfg.density.is_finite() && (0.0..=1.0).contains(&cfg.density)) {
            return Err(TrafficError::BadDensity(cfg.density));
        }
        let net = &map.network;
        let mut t = Traffic {
            mode: cfg.mode,
            cars: Vec::new(),
            triggers: Vec::new(),
            next_trigger: 0,
            respawn_lanes: Vec::new(),
            respawn_routes: Vec::new(),
            respawn_route_ids: Vec::new(),
            routes: Routes::default(),
            graph: LaneGraph::build(net),
            rng: ChaCha8Rng::seed_from_u64(rng.random()),
            snaps: Vec::new(),
        };
        let reserve = |t: &mut Traffic| t.snaps = Vec::with_capacity(t.cars.len() + 1);
        // Destinations: sockets of the last block.
        let dests: Vec<Socket> = map.blocks.last().map(|b| b.sockets.clone()).unwrap_or_default();
        let mut route_cache: HashMap<(RoadId, usize), u32> = HashMap::new();
        let mut route_for = |t: &mut Traffic, road: RoadId, d: usize| -> u32 {
            *route_cache.entry((road, d)).or_insert_with(|| {
                let mut r = vec![road];
                if let Some(nodes) = net.shortest_path(net.road(road).key.to, dests[d].positive.to) {
                    r.extend(net.path_roads(&nodes));
                }
                t.routes.push(net, &t.graph, &r)
            })
        };
        // Destination candidates for a start node (sockets touching it are skipped).
        let dest_candidates = |start: Node| -> Vec<usize> {
            let c: Vec<usize> = (0..dests.len()).filter(|&i| !dests[i].has_node(start)).collect();
            if c.is_empty() { (0..dests.len()).collect() } else { c }
        };

        // Respawn lanes (XOR over blocks, as MetaDrive's `_get_available_respawn_lanes`).
        let mut rroads: Vec<RoadKey> = Vec::new();
        for bi in 0..map.blocks.len() {
            for k in respawn_roads(map, bi) {
                if let Some(p) = rroads.iter().position(|&x| x == k) {
                    rroads.remove(p);
                } else {
                    rroads.push(k);
                }
            }
        }
        for k in rroads {
            if let Some(r) = net.road_id(k) {
                let rd = net.road(r);
                for i in 0..rd.lane_count() {
                    t.respawn_lanes.push(rd.lane_id(i));
                }
            }
        }
        if cfg.mode != TrafficMode::Trigger && !dests.is_empty() {
            for i in 0..t.respawn_lanes.len() {
                let road = net.lane_road(t.respawn_lanes[i]);
                let a = t.respawn_route_ids.len() as u32;
                for d in dest_candidates(net.road(road).key.from) {
                    let id = route_for(&mut t, road, d);
                    t.respawn_route_ids.push(id);
                }
                t.respawn_routes.push((a, t.respawn_route_ids.len() as u32));
            }
        }
        if (given.is_none() && cfg.density.abs() < MIN_DENSITY) || dests.is_empty() {
            reserve(&mut t);
            return Ok(t);
        }

        let mut spawn_with =
            |t: &mut Traffic, lane: LaneId, long: f64, lat: f64, block: u16, state: CarState, cp: Option<(VehicleClass, VehicleParams)>| {
                let (class, params) = match cp {
                    Some(cp) => cp,
                    None => {
                        let class = sample_class(&mut t.rng);
                        (class, if cfg.random_params { class.sample_params(&mut t.rng) } else { class.nominal_params() })
                    }
                };
                let l = net.lane(lane);
                let road = net.lane_road(lane);
                let cands = dest_candidates(net.road(road).key.from);
                let d = cands[t.rng.random_range(0..cands.len())];
                let route = route_for(t, road, d);
                let timer = t.rng.random_range(0..idm::LANE_CHANGE_FREQ);
                t.cars.push(TrafficCar {
                    vehicle: Vehicle::new(params, l.position(long, lat), l.heading_at(long)),
                    class,
                    state,
                    block,
                    lane,
                    lane_s: long,
                    lane_r: lat,
                    target: lane,
                    route,
                    route_pos: 0,
                    heading_pid: Pid::HEADING,
                    lateral_pid: Pid::LATERAL,
                    target_speed_kmh: idm::NORMAL_SPEED_KMH,
                    overtake_timer: timer,
                    action: [0.0; 2],
                });
            };

        if let Some(cars) = given {
            let trigger = cfg.mode != TrafficMode::Respawn;
            if trigger {
                for bi in 1..map.blocks.len() {
                    let a = t.cars.len() as u32;
                    for c in cars.iter().filter(|c| c.block as usize == bi) {
                        spawn_with(&mut t, c.lane, c.longitude, c.lateral, c.block, CarState::Parked, Some((c.class, c.params)));
                    }
                    let road = pre_block_socket(map, bi).and_then(|s| net.road_id(s.positive));
                    t.triggers.push(Trigger { road, cars: (a, t.cars.len() as u32) });
                }
            }
            for c in cars.iter().filter(|c| !trigger || c.block == 0 || c.block as usize >= map.blocks.len()) {
                spawn_with(&mut t, c.lane, c.longitude, c.lateral, c.block, CarState::Active, Some((c.class, c.params)));
            }
            reserve(&mut t);
            return Ok(t);
        }
        let mut spawn =
            |t: &mut Traffic, lane: LaneId, long: f64, block: u16, state: CarState| spawn_with(t, lane, long, 0.0, block, state, None);
        match cfg.mode {
            TrafficMode::Trigger | TrafficMode::Hybrid => {
                for bi in 1..map.blocks.len() {
                    let roads = intermediate_spawn_roads(map, bi, cfg.need_inverse_traffic);
                    let (mut cand, total) = slots(net, &roads);
                    let count = block_vehicle_count(total, cfg.density).min(cand.len());
                    cand.shuffle(&mut t.rng);
                    let a = t.cars.len() as u32;
                    for &(lane, long) in &cand[..count] {
                        spawn(&mut t, lane, long, bi as u16, CarState::Parked);
                    }
                    let road = pre_block_socket(map, bi).and_then(|s| net.road_id(s.positive));
                    t.triggers.push(Trigger { road, cars: (a, t.cars.len() as u32) });
                }
            }
            TrafficMode::Respawn => {
                for i in 0..t.respawn_lanes.len() {
                    let lane = t.respawn_lanes[i];
                    let (mut cand, _) = slots(net, &[net.lane_road(lane)]);
                    cand.retain(|c| c.0 == lane);
                    let count = ((cand.len() as f64) * cfg.density).ceil() as usize;
                    cand.shuffle(&mut t.rng);
                    let block = net.road(net.lane_road(lane)).block;
                    for &(l, long) in &cand[..count.min(cand.len())] {
                        spawn(&mut t, l, long, block, CarState::Active);
                    }
                }
            }
        }
        reserve(&mut t);
        Ok(t)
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
                if c.state == CarState::Removed {
                    c.state = CarState::Active;
                }
                (c.lane_s, c.lane_r) = net.lane(c.lane).local_coordinates(p.position);
            }
        }
    }

    /// One env step of the traffic, before and around the ego's physics:
    /// triggers, IDM/PID decisions from the current state, physics, lane bookkeeping and
    /// removal / respawn. `ego` is the ego's state *before* its step (MetaDrive decides all
    /// actions in `before_step`). Does not allocate.
    pub fn step(&mut self, net: &RoadNetwork, ego: &EgoView) {
        self.before_step(net, ego);
        for c in self.cars.iter_mut().filter(|c| c.state == CarState::Active) {
            c.vehicle.step(c.action);
        }
        self.after_step(net);
    }

    fn before_step(&mut self, net: &RoadNetwork, ego: &EgoView) {
        if self.mode != TrafficMode::Respawn
            && let Some(tr) = self.triggers.get(self.next_trigger)
            && let Some(l) = ego.lane
            && tr.road == Some(net.lane_road(l))
        {
            for c in &mut self.cars[tr.cars.0 as usize..tr.cars.1 as usize] {
                if c.state == CarState::Parked {
                    c.state = CarState::Active;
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
        for i in 0..self.cars.len() {
            if self.cars[i].state != CarState::Active {
                continue;
            }
            let route = self.routes.get(self.cars[i].route);
            let merge = self.routes.merge_road(self.cars[i].route, self.cars[i].route_pos as usize);
            let a = act(&mut self.cars[i], i, net, &self.graph, (route, merge), &self.snaps, &mut self.rng);
            self.cars[i].action = a;
        }
    }

    fn after_step(&mut self, net: &RoadNetwork) {
        for i in 0..self.cars.len() {
            if self.cars[i].state != CarState::Active {
                continue;
            }
            let on_lane = {
                let route = self.routes.get(self.cars[i].route);
                localize(&mut self.cars[i], net, &self.graph, route)
            };
            if on_lane {
                continue;
            }
            if self.mode == TrafficMode::Trigger || self.respawn_routes.is_empty() {
                self.cars[i].state = CarState::Removed;
            } else {
                self.respawn(i, net);
            }
        }
    }

    fn respawn(&mut self, i: usize, net: &RoadNetwork) {
        let k = self.rng.random_range(0..self.respawn_lanes.len());
        let lane = self.respawn_lanes[k];
        let l = net.lane(lane);
        let long = self.rng.random::<f64>() * l.length / 2.0;
        let (a, b) = self.respawn_routes[k];
        let route = self.respawn_route_ids[self.rng.random_range(a..b) as usize];
        let timer = self.rng.random_range(0..idm::LANE_CHANGE_FREQ);
        let c = &mut self.cars[i];
        c.vehicle.reset(l.position(long, 0.0), l.heading_at(long));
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
    }
}

/// IDM policy `act`: `[steering, throttle_brake]` for car `me` from the snapshot.
fn act(
    car: &mut TrafficCar,
    me: usize,
    net: &RoadNetwork,
    g: &LaneGraph,
    (route, merge): (&[RoadId], Option<RoadId>),
    snaps: &[Snap],
    rng: &mut ChaCha8Rng,
) -> [f64; 2] {
    let pos = car.vehicle.position();
    let cur_road = route[car.route_pos as usize];
    // Early merge into a parallel road that leads on (see `Routes::merge`), once adjacent.
    let merge = merge.filter(|&m| {
        let road = net.road(m);
        let w = net.lane(road.lane_id(0)).width;
        (0..road.lane_count()).any(|k| net.lane(road.lane_id(k)).distance(pos) < 1.5 * w)
    });
    if let Some(m) = merge
        && net.lane_road(car.target) != m
    {
        let road = net.road(m);
        if let Some(l) =
            (0..road.lane_count()).map(|k| road.lane_id(k)).min_by(|&a, &b| net.lane(a).distance(pos).total_cmp(&net.lane(b).distance(pos)))
        {
            // MetaDrive's forced lane change: go when the target lane is free 15 m behind
            // and 5 m ahead, else creep and wait.
            let fb = find_front_back(net, g, snaps, me, [None, Some(l), None], pos, idm::MAX_LONG_DIST);
            let unsafe_change = fb.back_d[1].unwrap_or(0.0) < idm::SAFE_LANE_CHANGE_DISTANCE || fb.front_d[1].unwrap_or(0.0) < 5.0;
            if unsafe_change {
                car.target_speed_kmh = idm::CREEP_SPEED_KMH;
                let fb = find_front_back(net, g, snaps, me, [None, Some(car.target), None], pos, idm::MAX_LONG_DIST);
                return finish(car, net, snaps, (fb.front[1], fb.front_d[1], car.target));
            }
            car.target_speed_kmh = idm::NORMAL_SPEED_KMH;
            car.target = l;
        }
    }
    // move_to_next_road
    let success = if merge.is_some() {
        true
    } else if net.lane_road(car.target) != cur_road {
        match g.succ(car.target).iter().find(|&&l| net.lane_road(l) == cur_road) {
            Some(&l) => {
                car.target = l;
                true
            }
            None => {
                // The route continues on a road the lane does not lead into (ramp merges and
                // diverges, where MetaDrive's acceleration lane is an extra lane of the main
                // road): merge into the closest lane of that road instead of leaving the road.
                let road = net.road(cur_road);
                let closest = (0..road.lane_count())
                    .map(|k| road.lane_id(k))
                    .min_by(|&a, &b| net.lane(a).distance(pos).total_cmp(&net.lane(b).distance(pos)));
                match closest {
                    Some(l) => {
                        car.target = l;
                        true
                    }
                    None => false,
                }
            }
        }
    } else {
        if net.lane_road(car.lane) == cur_road && car.lane != car.target {
            car.target = car.lane;
            car.overtake_timer = rng.random_range(0..idm::LANE_CHANGE_FREQ / 2);
        }
        true
    };
    let (front, front_d, steer_lane) = if success {
        lane_change_policy(car, me, net, g, route, snaps)
    } else {
        let fb = find_front_back(net, g, snaps, me, [None, Some(car.target), None], pos, idm::MAX_LONG_DIST);
        (fb.front[1], fb.front_d[1], car.target)
    };
    finish(car, net, snaps, (front, front_d, steer_lane))
}

/// PID steering towards `steer_lane` and IDM acceleration behind `front`.
fn finish(
    car: &mut TrafficCar,
    net: &RoadNetwork,
    snaps: &[Snap],
    (front, front_d, steer_lane): (Option<usize>, Option<f64>, LaneId),
) -> [f64; 2] {
    let pos = car.vehicle.position();
    // steering_control
    let lane = net.lane(steer_lane);
    let (s, r) = lane.local_coordinates(pos);
    let he = wrap_angle(lane.heading_at(s + 1.0) - car.vehicle.heading());
    let steering = idm::steering(&mut car.heading_pid, &mut car.lateral_pid, he, r);
    // acceleration
    let v = car.vehicle.speed_km_h();
    let front = front.map(|j| {
        let o = &snaps[j];
        let dv = (car.vehicle.velocity() - o.vel).dot(car.vehicle.heading_dir()) * 3.6;
        (front_d.unwrap_or(idm::MAX_LONG_DIST), dv)
    });
    [steering, idm::acceleration(v, car.target_speed_kmh, front)]
}

/// IDM policy `lane_change_policy`: (front object, its distance [m], steering target lane).
fn lane_change_policy(
    car: &mut TrafficCar,
    me: usize,
    net: &RoadNetwork,
    g: &LaneGraph,
    route: &[RoadId],
    snaps: &[Snap],
) -> (Option<usize>, Option<f64>, LaneId) {
    let pos = car.vehicle.position();
    let (lanes, idx, n) = lane_triple(net, car.target);
    let fb = find_front_back(net, g, snaps, me, lanes, pos, idm::MAX_LONG_DIST);
    let cur_road = net.road(route[car.route_pos as usize]);
    let mut available = 0..n;
    if let Some(&next) = route.get(car.route_pos as usize + 1) {
        let next_road = net.road(next);
        let nn = next_road.lane_count();
        if n > nn {
            let diff = n - nn;
            let range = if g.is_previous(cur_road.lane_id(0), next_road.lane_id(0)) { 0..nn } else { diff..n };
            available = range.clone();
            if !range.contains(&idx) {
                let (side, lane) = if idx + 1 > range.end { (0, lanes[0]) } else { (2, lanes[2]) };
                let unsafe_change =
                    fb.back_d[side].unwrap_or(0.0) < idm::SAFE_LANE_CHANGE_DISTANCE || fb.front_d[side].unwrap_or(0.0) < 5.0;
                if unsafe_change || lane.is_none() {
                    car.target_speed_kmh = idm::CREEP_SPEED_KMH;
                    return (fb.front[1], fb.front_d[1], car.target);
                }
                car.target_speed_kmh = idm::NORMAL_SPEED_KMH;
                return (fb.front[side], fb.front_d[side], lane.unwrap_or(car.target));
            }
        }
    }
    let speed = |j: usize| snaps[j].speed_kmh;
    let v = car.vehicle.speed_km_h();
    if (v - idm::NORMAL_SPEED_KMH).abs() > 3.0
        && let Some(f) = fb.front[1]
        && (speed(f) - idm::NORMAL_SPEED_KMH).abs() > 3.0
        && car.overtake_timer > idm::LANE_CHANGE_FREQ
    {
        // As coded: an adjacent front car's speed counts even when it is close.
        let side_speed = |k: usize| -> Option<f64> {
            if let Some(j) = fb.front[k] {
                Some(speed(j))
            } else {
                let safe = fb.front_d[k].is_some_and(|d| d > idm::SAFE_LANE_CHANGE_DISTANCE)
                    && fb.back_d[k].is_some_and(|d| d > idm::SAFE_LANE_CHANGE_DISTANCE);
                safe.then_some(idm::MAX_SPEED_KMH)
            }
        };
        let front_speed = speed(f);
        if let Some(ls) = side_speed(0)
            && ls - front_speed > idm::LANE_CHANGE_SPEED_INCREASE
            && idx >= 1
            && available.contains(&(idx - 1))
            && let Some(l) = lanes[0]
        {
            return (fb.front[0], fb.front_d[0], l);
        }
        if let Some(rs) = side_speed(2)
            && rs - front_speed > idm::LANE_CHANGE_SPEED_INCREASE
            && available.contains(&(idx + 1))
            && let Some(l) = lanes[2]
        {
            return (fb.front[2], fb.front_d[2], l);
        }
    }
    car.target_speed_kmh = idm::NORMAL_SPEED_KMH;
    car.overtake_timer += 1;
    (fb.front[1], fb.front_d[1], car.target)
}

/// Updates the car's lane, `(s, r)` and route position after its physics step; returns
/// whether its centre is on some lane surface (MetaDrive `on_lane`).
fn localize(car: &mut TrafficCar, net: &RoadNetwork, g: &LaneGraph, route: &[RoadId]) -> bool {
    let p = car.vehicle.position();
    let mut lane = car.lane;
    let (mut s, mut r) = net.lane(lane).local_coordinates(p);
    let next_road = route.get(car.route_pos as usize + 1).copied();
    let mut advance = false;
    for _ in 0..3 {
        if s <= net.lane(lane).length {
            break;
        }
        let succ = g.succ(lane);
        let on_route = succ.iter().find(|&&x| Some(net.lane_road(x)) == next_road);
        let Some(&n) = on_route.or(succ.first()) else { break };
        // Leaving the road where the route continues on a road that this lane does not
        // lead into: the route still advances (the IDM then merges, see `act`).
        let end = net.road(net.lane_road(lane)).key.to;
        if on_route.is_none() && next_road.is_some_and(|nr| net.road(nr).key.from == end) {
            advance = true;
        }
        lane = n;
        (s, r) = net.lane(lane).local_coordinates(p);
    }
    let road = net.road(net.lane_road(lane));
    let n = road.lane_count();
    if n > 1 {
        let k = (lane.0 - road.lane_id(0).0) as i64;
        let w = net.lane(lane).width;
        let nk = (k + (r / w).round() as i64).clamp(0, n as i64 - 1);
        if nk != k {
            lane = road.lane_id(nk as usize);
            (s, r) = net.lane(lane).local_coordinates(p);
        }
    }
    if !net.lane(lane).contains_local(s, r) && lane != car.target {
        let (ts, tr) = net.lane(car.target).local_coordinates(p);
        if net.lane(car.target).contains_local(ts, tr) {
            (lane, s, r) = (car.target, ts, tr);
        }
    }
    car.lane = lane;
    car.lane_s = s;
    car.lane_r = r;
    if advance || next_road == Some(net.lane_road(lane)) {
        car.route_pos += 1;
    }
    net.lane(lane).contains_local(s, r) || net.on_road(p)
}

#[cfg(test)]
mod tests;
