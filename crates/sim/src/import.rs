//! Maps and traffic imported from MetaDrive (`python/runtime/export_scenario.py`), as plain values.
//!
//! ```text
//!   ScenarioSpec (parsed elsewhere, e.g. from JSON)         import(&spec) -> Scenario
//!     roads: (from, to) node names + lanes in MetaDrive's    ├─ map: Map (network, blocks,
//!            order (0 = leftmost):                           │        route, destination)
//!            StraightLane(start, end, width, line types)      ├─ ego: EgoSpawn (pose, params)
//!            CircularLane(center, radius, start_phase,        └─ traffic: Vec<CarSpec>
//!                         angle, clockwise, width, lines)
//!     blocks: id char + params + socket roads;  route: checkpoint node names
//!     ego / traffic: lane index, (s, r), class, forces
//!   Scenario::world(&TrafficConfig, traffic_seed, with_traffic) -> World
//! ```
//!
//! MetaDrive and the clone share lane conventions (docs/metadrive-task.md#roads-and-route), so
//! lanes convert one to one. Node names follow MetaDrive: `>`, `>>`, `>>>` (first block),
//! `{block}{ID}{part}_{road}_`, `-` prefixed for the negative direction. A road belongs to the
//! larger block index of its two nodes (a block's first road starts at the previous block's socket
//! node). MetaDrive's `decoration` → `decoration_` road (the ramp tapers, all in one road) becomes
//! a road between two decoration nodes ([`Node::decoration`]) of block [`DECORATION_BLOCK`],
//! whose taper lines the contact test draws as MetaDrive does.
//! The crate stays free of serialisation: the caller parses the file into these structs.

use crate::geom::Vec2;
use crate::road::{
    BlockParams, BlockType, Lane, LaneId, LaneIndex, LineType, Map, MapBlock, Node, RoadId, RoadKey, RoadNetwork, Route, Socket,
    WidthProfile,
};
use crate::traffic::{CarSpec, Traffic, TrafficConfig, TrafficError};
use crate::vehicle::{VehicleClass, VehicleParams};
use crate::world::{EgoSpawn, World};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use std::fmt;
use std::sync::Arc;

/// Centre-line geometry of an imported lane (MetaDrive's lane constructors' arguments).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LaneGeometry {
    /// `StraightLane(start, end)` [m].
    Straight {
        /// Start point [m].
        start: Vec2,
        /// End point [m].
        end: Vec2,
    },
    /// `CircularLane(center, radius, start_phase, angle, clockwise)`.
    Circular {
        /// Centre [m].
        center: Vec2,
        /// Radius of the centre line [m].
        radius: f64,
        /// Polar angle of the start point [rad].
        start_phase: f64,
        /// Swept angle, > 0 [rad].
        angle: f64,
        /// Right turn.
        clockwise: bool,
    },
}

/// One imported lane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaneSpec {
    /// Centre line.
    pub geometry: LaneGeometry,
    /// Width [m].
    pub width: f64,
    /// Painted lines `[left, right]`.
    pub lines: [LineType; 2],
    /// Width profile (ramp tapers: MetaDrive's `ExtendingLane`).
    pub profile: WidthProfile,
    /// Speed limit [km/h].
    pub speed_limit_kmh: f64,
}

impl LaneSpec {
    /// The clone's lane.
    pub fn to_lane(&self) -> Lane {
        let lane = match self.geometry {
            LaneGeometry::Straight { start, end } => Lane::straight(start, end, self.width),
            LaneGeometry::Circular { center, radius, start_phase, angle, clockwise } => {
                Lane::circular(center, radius, start_phase, angle, clockwise, self.width)
            }
        };
        lane.with_lines(self.lines[0], self.lines[1]).with_profile(self.profile).with_speed_limit(self.speed_limit_kmh)
    }
}

/// One imported road: node names and lanes, leftmost first.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadSpec {
    /// Start node name.
    pub from: String,
    /// End node name.
    pub to: String,
    /// Lanes, index 0 = leftmost.
    pub lanes: Vec<LaneSpec>,
}

/// One imported block.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockSpec {
    /// MetaDrive's block ID (`I`, `S`, `C`, `r`, `R`, `X`, `T`, `O`).
    pub id: char,
    /// Numeric entries of MetaDrive's block config (`length`, `radius`, `angle` [deg], `dir`,
    /// `t_intersection_type`, `exit_radius`, `inner_radius`, ...); missing ones become 0.
    pub config: Vec<(String, f64)>,
    /// Positive roads `(from, to)` of its sockets.
    pub sockets: Vec<(String, String)>,
}

/// An imported vehicle: where it stands and its parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleSpec {
    /// MetaDrive lane index `(from, to, id)`.
    pub lane: (String, String, usize),
    /// Longitudinal / lateral (+ right) position on that lane [m].
    pub longitude: f64,
    /// Lateral position, + right [m].
    pub lateral: f64,
    /// Heading [rad] (informational; the lane heading at `longitude` is used).
    pub heading: f64,
    /// Vehicle class.
    pub class: VehicleClass,
    /// `max_engine_force` [N].
    pub max_engine_force: f64,
    /// `max_brake_force`.
    pub max_brake_force: f64,
    /// `wheel_friction` (class default when `None`).
    pub wheel_friction: Option<f64>,
    /// `max_steering` [deg] (class default when `None`).
    pub max_steering_deg: Option<f64>,
    /// Block whose trigger activates it (traffic; 0 = active from the start).
    pub block: u16,
}

/// A whole imported scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioSpec {
    /// Scenario seed.
    pub seed: u64,
    /// Lane width [m].
    pub lane_width: f64,
    /// Lanes per direction.
    pub lane_num: usize,
    /// Blocks, first block first.
    pub blocks: Vec<BlockSpec>,
    /// All roads.
    pub roads: Vec<RoadSpec>,
    /// Route checkpoints (node names), spawn road start first.
    pub route: Vec<String>,
    /// The ego.
    pub ego: VehicleSpec,
    /// Traffic cars.
    pub traffic: Vec<VehicleSpec>,
}

/// Why a scenario could not be imported.
#[derive(Debug, Clone, PartialEq)]
pub enum ImportError {
    /// A node name that is not MetaDrive's pattern.
    BadNode(String),
    /// A block ID the clone does not know.
    UnknownBlock(char),
    /// Bad or missing data (message).
    Invalid(String),
    /// Traffic configuration rejected.
    Traffic(TrafficError),
}

impl fmt::Display for ImportError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadNode(n) => write!(f, "bad node name {n:?}"),
            Self::UnknownBlock(c) => write!(f, "unknown block id {c:?}"),
            Self::Invalid(m) => write!(f, "invalid scenario: {m}"),
            Self::Traffic(e) => write!(f, "traffic: {e}"),
        }
    }
}

impl std::error::Error for ImportError {}

/// MetaDrive's node names of decoration roads (ramp tapers drawn but not routed).
pub const DECORATION: (&str, &str) = ("decoration", "decoration_");
/// Block index given to the decoration nodes (they belong to no block).
pub const DECORATION_BLOCK: u16 = u16::MAX;

/// Parses a MetaDrive node name (`>`, `->>`, `1C0_0_`, `-2X1_1_`, ...).
pub fn parse_node(name: &str) -> Result<Node, ImportError> {
    let bad = || ImportError::BadNode(name.to_string());
    let (negative, body) = match name.strip_prefix('-') {
        Some(b) => (true, b),
        None => (false, name),
    };
    let node = if body == DECORATION.0 || body == DECORATION.1 {
        Node::decoration(DECORATION_BLOCK, b'D', 0, body == DECORATION.1)
    } else if !body.is_empty() && body.bytes().all(|b| b == b'>') {
        if body.len() > 3 {
            return Err(bad());
        }
        Node::first(body.len() as u8 - 1)
    } else {
        let digits = body.bytes().take_while(u8::is_ascii_digit).count();
        let block: u16 = body[..digits].parse().map_err(|_| bad())?;
        let kind = *body.as_bytes().get(digits).ok_or_else(bad)?;
        if !kind.is_ascii_alphabetic() {
            return Err(bad());
        }
        let rest = body[digits + 1..].strip_suffix('_').ok_or_else(bad)?;
        let (part, road) = rest.split_once('_').ok_or_else(bad)?;
        Node::new(block, kind, part.parse().map_err(|_| bad())?, road.parse().map_err(|_| bad())?)
    };
    Ok(if negative { node.neg() } else { node })
}

/// An imported scenario: the map, the ego's start and the traffic cars.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The map (route and destination from the spec).
    pub map: Arc<Map>,
    /// The ego start.
    pub ego: EgoSpawn,
    /// Traffic cars (lanes resolved).
    pub traffic: Vec<CarSpec>,
}

impl Scenario {
    /// A world on the imported map with the imported ego; with the imported traffic cars
    /// (parked per block in trigger mode, per `cfg.mode`) when `with_traffic`, else none.
    /// Destinations and timers of the cars are drawn from `traffic_seed`.
    pub fn world(&self, cfg: &TrafficConfig, traffic_seed: u64, with_traffic: bool) -> Result<World, ImportError> {
        let mut rng = ChaCha8Rng::seed_from_u64(traffic_seed);
        rng.set_stream(3);
        let cars: &[CarSpec] = if with_traffic { &self.traffic } else { &[] };
        let traffic = Traffic::from_cars(&self.map, cfg, &mut rng, cars).map_err(ImportError::Traffic)?;
        Ok(World::from_parts(Arc::clone(&self.map), &self.ego, traffic))
    }
}

fn block_type(id: char) -> Result<BlockType, ImportError> {
    if id == 'I' { Ok(BlockType::First) } else { BlockType::from_id(id).ok_or(ImportError::UnknownBlock(id)) }
}

fn block_params(kind: BlockType, cfg: &[(String, f64)], roads: &RoadNetwork) -> BlockParams {
    let get = |k: &str| cfg.iter().find(|(n, _)| n == k).map_or(0.0, |(_, v)| *v);
    match kind {
        BlockType::First => {
            let length = (0..roads.roads().len() as u32)
                .map(RoadId)
                .filter(|&id| roads.road(id).block == 0 && !roads.road(id).key.is_negative())
                .map(|id| roads.road_lanes(id)[0].length)
                .sum();
            BlockParams::First { length }
        }
        BlockType::Straight => BlockParams::Straight { length: get("length") },
        BlockType::Curve => {
            BlockParams::Curve { length: get("length"), radius: get("radius"), angle_deg: get("angle"), clockwise: get("dir") != 0.0 }
        }
        BlockType::InRamp | BlockType::OutRamp => BlockParams::Ramp { length: get("length"), extension_length: get("extension_length") },
        BlockType::Intersection => BlockParams::Intersection,
        BlockType::TIntersection => BlockParams::TIntersection { t_type: get("t_intersection_type") as u8 },
        BlockType::Roundabout => BlockParams::Roundabout { exit_radius: get("exit_radius"), inner_radius: get("inner_radius") },
    }
}

fn vehicle_params(v: &VehicleSpec) -> VehicleParams {
    let mut p = v.class.params_with(v.max_engine_force, v.max_brake_force);
    if let Some(mu) = v.wheel_friction {
        p.wheel_friction = mu;
    }
    if let Some(s) = v.max_steering_deg {
        p.max_steering_deg = s;
    }
    p
}

/// Largest coordinate or length an imported lane may have [m]; MetaDrive's maps span a few km.
pub const MAX_EXTENT_M: f64 = 1e6;

/// Rejects lanes no MetaDrive map has and the clone could not sample: non-finite numbers, a zero
/// length, coordinates beyond [`MAX_EXTENT_M`], an arc of more than one turn.
fn check_lane(l: &LaneSpec) -> Result<(), String> {
    let inside = |v: f64| v.is_finite() && v.abs() <= MAX_EXTENT_M;
    if !(l.width > 0.0 && l.width <= 100.0) {
        return Err(format!("width {} m outside (0, 100]", l.width));
    }
    if !(l.speed_limit_kmh.is_finite() && l.speed_limit_kmh >= 0.0) {
        return Err(format!("speed limit {} km/h is not a finite non-negative number", l.speed_limit_kmh));
    }
    match l.geometry {
        LaneGeometry::Straight { start, end } => {
            if ![start.x, start.y, end.x, end.y].into_iter().all(inside) {
                return Err(format!("straight lane end points beyond ±{MAX_EXTENT_M} m or not finite"));
            }
            if (end - start).norm() <= 0.0 {
                return Err("straight lane of zero length".into());
            }
        }
        LaneGeometry::Circular { center, radius, start_phase, angle, .. } => {
            if !([center.x, center.y].into_iter().all(inside) && radius > 0.0 && radius <= MAX_EXTENT_M) {
                return Err(format!("arc centre or radius {radius} m beyond ±{MAX_EXTENT_M} m or not positive"));
            }
            if !(start_phase.abs() <= 1e3 && angle > 0.0 && angle <= std::f64::consts::TAU) {
                return Err(format!("arc angle {angle} rad outside (0, 2π], or start phase {start_phase} rad beyond ±1000"));
            }
        }
    }
    Ok(())
}

/// Builds the clone's scenario from an imported one (see the module docs).
pub fn import(spec: &ScenarioSpec) -> Result<Scenario, ImportError> {
    if spec.roads.is_empty() || spec.blocks.is_empty() {
        return Err(ImportError::Invalid("no roads or no blocks".into()));
    }
    let mut keyed: Vec<(RoadKey, u16, Vec<Lane>)> = Vec::with_capacity(spec.roads.len());
    let mut seen: HashMap<RoadKey, ()> = HashMap::new();
    for r in &spec.roads {
        let (from, to) = (parse_node(&r.from)?, parse_node(&r.to)?);
        let key = RoadKey::new(from, to);
        if r.lanes.is_empty() {
            return Err(ImportError::Invalid(format!("road {key} has no lane")));
        }
        if seen.insert(key, ()).is_some() {
            return Err(ImportError::Invalid(format!("duplicate road {key}")));
        }
        for l in &r.lanes {
            check_lane(l).map_err(|m| ImportError::Invalid(format!("lane on road {key}: {m}")))?;
        }
        keyed.push((key, from.block.max(to.block), r.lanes.iter().map(LaneSpec::to_lane).collect()));
    }
    let network = RoadNetwork::from_roads(keyed.iter().map(|(k, b, l)| (*k, *b, l.as_slice())));
    let road_key = |a: &str, b: &str| -> Result<RoadKey, ImportError> {
        let k = RoadKey::new(parse_node(a)?, parse_node(b)?);
        network.road_id(k).map(|_| k).ok_or_else(|| ImportError::Invalid(format!("unknown road {k}")))
    };
    let mut blocks = Vec::with_capacity(spec.blocks.len());
    for (i, b) in spec.blocks.iter().enumerate() {
        let kind = block_type(b.id)?;
        if (i == 0) != (kind == BlockType::First) {
            return Err(ImportError::Invalid("the first block (and only it) must be `I`".into()));
        }
        let sockets = b.sockets.iter().map(|(f, t)| road_key(f, t).map(Socket::from_positive)).collect::<Result<Vec<_>, _>>()?;
        blocks.push(MapBlock { kind, params: block_params(kind, &b.config, &network), sockets, trials: 1 });
    }
    let nodes = spec.route.iter().map(|n| parse_node(n)).collect::<Result<Vec<Node>, _>>()?;
    if nodes.len() < 2 {
        return Err(ImportError::Invalid("route has fewer than 2 checkpoints".into()));
    }
    for w in nodes.windows(2) {
        if network.road_id(RoadKey::new(w[0], w[1])).is_none() {
            return Err(ImportError::Invalid(format!("route pair ({}, {}) is not a road", w[0], w[1])));
        }
    }
    let roads = network.path_roads(&nodes);
    let length = roads.iter().map(|&r| network.road_lanes(r)[0].length).sum();
    let destination = RoadKey::new(nodes[nodes.len() - 2], nodes[nodes.len() - 1]);
    let lane_id = |v: &VehicleSpec| -> Result<LaneId, ImportError> {
        let idx = LaneIndex { from: parse_node(&v.lane.0)?, to: parse_node(&v.lane.1)?, id: v.lane.2 };
        network.lane_id(idx).ok_or_else(|| ImportError::Invalid(format!("unknown lane ({}, {}, {})", idx.from, idx.to, idx.id)))
    };
    let ego_lane = lane_id(&spec.ego)?;
    let traffic = spec
        .traffic
        .iter()
        .map(|v| {
            Ok(CarSpec {
                block: v.block,
                lane: lane_id(v)?,
                longitude: v.longitude,
                lateral: v.lateral,
                class: v.class,
                params: vehicle_params(v),
            })
        })
        .collect::<Result<Vec<_>, ImportError>>()?;
    let lane = network.lane(ego_lane);
    let ego = EgoSpawn {
        lane: ego_lane,
        position: lane.position(spec.ego.longitude, spec.ego.lateral),
        heading: lane.heading_at(spec.ego.longitude),
        params: vehicle_params(&spec.ego),
    };
    let map = Map {
        seed: spec.seed,
        lane_width: spec.lane_width,
        lane_num: spec.lane_num,
        network,
        blocks,
        destination,
        route: Route { nodes, roads, length },
        seed_exact: false,
    };
    Ok(Scenario { map: Arc::new(map), ego, traffic })
}

#[cfg(test)]
mod tests;
