//! Static traffic objects: MetaDrive's `TrafficObjectManager` (`accident_prob`), which puts
//! a construction zone of cones, a barrier, or a broken-down car behind a warning tripod on
//! some blocks at reset (`docs/metadrive-draws.md` §6).
//!
//! ```text
//!  for each S, C, r, R block (exact types; I, X, T, O never):
//!    O.rand() > accident_prob            -> nothing on this block
//!    road_1 = (pre-block socket end, block node (0,0)), road_2 = ((0,0), (0,1)) (none for S)
//!    O.rand() > 0.67  construction:      road: C -> road_2, else O.choice([road_1, road_2])
//!                                        left = O.rand() > 0.5 (ramps' road_2: always left)
//!                                        cones in a trapezoid on the leftmost/rightmost lane,
//!                                        centred 15 m before the lane's end
//!    else             accident:          road = O.choice([road_1, road_2]), left as above,
//!                                        lane = O.randint(0, n-1) if left else the last one,
//!                                        s = L/2 + O.rand()*L/2; then O.rand() > 0.5:
//!                                        broken-down car at s (class from T) + tripod at s-10
//!                                        else a barrier at s
//!  every spawned object takes one draw from the engine stream E (its own seed)
//! ```
//!
//! The lanes that get an object are "accident lanes": trigger and hybrid traffic does not
//! spawn on them. Objects never move (MetaDrive's `static_traffic_object`, its default; the
//! broken-down car has no policy and stays where it spawned, up to physics noise).

use crate::geom::{Obb, Vec2};
use crate::np_random::RandomState;
use crate::road::{BlockType, LaneId, Map, Node, RoadId, RoadKey};
use crate::vehicle::{VehicleClass, VehicleParams};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Below this `accident_prob` no objects are placed and nothing is drawn (MetaDrive:
/// `abs(accident_prob) < 1e-2`) [-].
pub const MIN_ACCIDENT_PROB: f64 = 1e-2;
/// Share of accident scenes that are construction zones (`PROHIBIT_SCENE_PROB`) [-].
const CONSTRUCTION_P: f64 = 0.67;
/// Length of a construction zone (`ACCIDENT_AREA_LEN`) [m].
const AREA_LENGTH: f64 = 10.0;
/// Longitudinal spacing of cones (`CONE_LONGITUDE`) [m].
const CONE_LONGITUDE: f64 = 2.0;
/// Lateral spacing of cones (`CONE_LATERAL`) [m].
const CONE_LATERAL: f64 = 1.0;
/// Distance of the warning tripod behind a broken-down car (`ALERT_DIST`) [m].
const ALERT_DISTANCE: f64 = 10.0;
/// Cone radius (`TrafficCone.RADIUS`, a 2 m tall cylinder) [m].
pub const CONE_RADIUS: f64 = 0.2;
/// The cone's radius as the lidar sees it: Bullet's ray cast against its cylinder hits up to
/// 0.203 m from the axis at grazing angles (measured, `docs/fidelity.md`) [m].
pub const CONE_LIDAR_RADIUS: f64 = 0.203;
/// Warning tripod radius (`TrafficWarning.RADIUS`, a 1.2 m tall cylinder) [m].
pub const WARNING_RADIUS: f64 = 0.5;
/// The tripod's radius as the lidar sees it: its rays run at 1.2 m, the cylinder's top,
/// where Bullet's rounded rim is narrower (hits measured 0.463–0.477 m from the centre,
/// `docs/fidelity.md`) [m].
pub const WARNING_LIDAR_RADIUS: f64 = 0.47;
/// Barrier size along the lane heading (`TrafficBarrier.WIDTH`) [m].
pub const BARRIER_LENGTH: f64 = 0.3;
/// Barrier size across the lane (`TrafficBarrier.LENGTH`) [m].
pub const BARRIER_WIDTH: f64 = 2.0;

/// Static-object configuration.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ObjectConfig {
    /// Probability per straight, curve or ramp block of an accident scene (MetaDrive
    /// `accident_prob`; default 0) [-].
    pub accident_prob: f64,
}

/// What an object is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ObjectKind {
    /// A traffic cone (`TrafficCone`): a crash object.
    Cone,
    /// A warning tripod behind a broken-down car (`TrafficWarning`): a crash object.
    Warning,
    /// A barrier across the lane (`TrafficBarrier`): a crash object.
    Barrier,
    /// A broken-down car of a traffic class: a vehicle for contacts and sensors.
    BrokenDown(VehicleClass, VehicleParams),
}

/// The 2-D collision shape of an object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Footprint {
    /// An upright cylinder: centre [m], radius [m].
    Circle(Vec2, f64),
    /// A box.
    Box(Obb),
}

/// One static object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrafficObject {
    /// What it is.
    pub kind: ObjectKind,
    /// Centre [m].
    pub position: Vec2,
    /// Heading: the lane's at the object's longitude [rad].
    pub heading: f64,
    /// The lane it was placed on (the one the traffic's front search sees it on).
    pub lane: LaneId,
    /// Its longitude on that lane [m].
    pub lane_s: f64,
}

impl TrafficObject {
    /// Its collision shape.
    pub fn footprint(&self) -> Footprint {
        match self.kind {
            ObjectKind::Cone => Footprint::Circle(self.position, CONE_RADIUS),
            ObjectKind::Warning => Footprint::Circle(self.position, WARNING_RADIUS),
            ObjectKind::Barrier => Footprint::Box(Obb::new(self.position, self.heading, BARRIER_LENGTH, BARRIER_WIDTH)),
            ObjectKind::BrokenDown(_, p) => Footprint::Box(Obb::new(self.position, self.heading, p.length, p.width)),
        }
    }

    /// A broken-down car: contacts with it are vehicle crashes, not object crashes.
    pub fn is_vehicle(&self) -> bool {
        matches!(self.kind, ObjectKind::BrokenDown(..))
    }

    /// Its shape as the ego's lidar sees it (rays cast at 1.2 m): the collision shape, but
    /// for the cylinders' radii as Bullet's ray casts hit them.
    pub fn lidar_footprint(&self) -> Footprint {
        match self.kind {
            ObjectKind::Cone => Footprint::Circle(self.position, CONE_LIDAR_RADIUS),
            ObjectKind::Warning => Footprint::Circle(self.position, WARNING_LIDAR_RADIUS),
            _ => self.footprint(),
        }
    }
}

/// The static objects of one scenario and the lanes they block.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Objects {
    objects: Vec<TrafficObject>,
    accident_lanes: Vec<LaneId>,
}

/// Where the placement's random numbers come from.
pub(crate) enum ObjectDraws<'a> {
    /// The clone's own stream (also for the broken-down car's class and parameters).
    Own(&'a mut ChaCha8Rng),
    /// MetaDrive's: the object manager's stream O, the engine stream E (one seed per
    /// object) and the traffic manager's stream T (the broken-down car's class).
    MetaDrive { objects: Box<RandomState>, engine: &'a mut RandomState, traffic: &'a mut RandomState },
}

impl ObjectDraws<'_> {
    fn rand(&mut self) -> f64 {
        match self {
            Self::Own(r) => r.random(),
            Self::MetaDrive { objects, .. } => objects.random_sample(),
        }
    }

    /// `randint(0, n)`, which is also numpy's `choice` over `n` items.
    fn below(&mut self, n: usize) -> usize {
        match self {
            Self::Own(r) => r.random_range(0..n),
            Self::MetaDrive { objects, .. } => objects.randint(0, n as i64) as usize,
        }
    }

    /// A spawned object's own seed (`engine.generate_seed`), which moves E on.
    fn object_seed(&mut self) {
        if let Self::MetaDrive { engine, .. } = self {
            engine.randint(0, 65536);
        }
    }

    /// The broken-down car's class (`random_vehicle_type`) and parameters (its seed from E).
    fn broken_down(&mut self) -> (VehicleClass, VehicleParams) {
        match self {
            Self::Own(r) => {
                let class = VehicleClass::sample_own(r);
                (class, class.sample_params(&mut **r))
            }
            Self::MetaDrive { engine, traffic, .. } => {
                let class = VehicleClass::sample_metadrive(traffic);
                (class, class.metadrive_params(engine))
            }
        }
    }
}

impl Objects {
    /// No objects.
    pub fn none() -> Self {
        Self::default()
    }

    /// Places the objects of `map` for `cfg` (see the module docs). Nothing is drawn when
    /// `accident_prob < 0.01`.
    pub(crate) fn place(map: &Map, cfg: &ObjectConfig, draws: &mut ObjectDraws<'_>) -> Self {
        let mut out = Self::none();
        if cfg.accident_prob.abs() < MIN_ACCIDENT_PROB {
            return out;
        }
        let net = &map.network;
        for bi in 1..map.blocks.len() {
            let kind = map.blocks[bi].kind;
            if !matches!(kind, BlockType::Straight | BlockType::Curve | BlockType::InRamp | BlockType::OutRamp) {
                continue;
            }
            if draws.rand() > cfg.accident_prob {
                continue;
            }
            let id = kind.id() as u8;
            let (n0, n1) = (Node::new(bi as u16, id, 0, 0), Node::new(bi as u16, id, 0, 1));
            let road_1 = map.pre_block_socket(bi).and_then(|s| net.road_id(RoadKey::new(s.positive.to, n0)));
            let road_2 = if kind == BlockType::Straight { None } else { net.road_id(RoadKey::new(n0, n1)) };
            let is_ramp = matches!(kind, BlockType::InRamp | BlockType::OutRamp);
            // `choice([road_1, road_2])`, a missing road_2 falling back to road_1.
            let pick = |draws: &mut ObjectDraws<'_>| if draws.below(2) == 1 { road_2.or(road_1) } else { road_1 };
            let left =
                |draws: &mut ObjectDraws<'_>, road: Option<RoadId>| draws.rand() > 0.5 || (is_ramp && road.is_some() && road == road_2);
            if draws.rand() > CONSTRUCTION_P {
                let road = if kind == BlockType::Curve { road_2.or(road_1) } else { pick(draws) };
                let on_left = left(draws, road);
                let Some(road) = road else { continue };
                let rd = net.road(road);
                let lane = rd.lane_id(if on_left { 0 } else { rd.lane_count() - 1 });
                let s = net.lane(lane).length - AREA_LENGTH - 5.0;
                out.accident_lanes.push(lane);
                out.construction(map, lane, s, on_left, draws);
            } else {
                let road = pick(draws);
                let on_left = left(draws, road);
                let Some(road) = road else { continue };
                let rd = net.road(road);
                let n = rd.lane_count();
                let k = if n == 1 || !on_left { n - 1 } else { draws.below(n - 1) };
                let lane = rd.lane_id(k);
                let length = net.lane(lane).length;
                out.accident_lanes.push(lane);
                let s = draws.rand() * length / 2.0 + length / 2.0;
                if draws.rand() > 0.5 {
                    let (class, params) = draws.broken_down();
                    out.push(map, lane, s, 0.0, ObjectKind::BrokenDown(class, params));
                    draws.object_seed();
                    out.push(map, lane, s - ALERT_DISTANCE, 0.0, ObjectKind::Warning);
                } else {
                    draws.object_seed();
                    out.push(map, lane, s, 0.0, ObjectKind::Barrier);
                }
            }
        }
        out
    }

    /// `prohibit_scene`: cones from the lane's edge `on_left` (lateral `-w/2`, else `+w/2`)
    /// out to `floor(lane width)` m into the road and back, `AREA_LENGTH` long, around `s`.
    fn construction(&mut self, map: &Map, lane: LaneId, s: f64, on_left: bool, draws: &mut ObjectDraws<'_>) {
        let lat_num = (map.lane_width / CONE_LATERAL) as usize;
        let long_num = (AREA_LENGTH / CONE_LONGITUDE) as usize;
        let lats = (0..lat_num)
            .map(|k| k as f64 * CONE_LATERAL)
            .chain((0..=long_num).map(|_| lat_num as f64 * CONE_LATERAL))
            .chain((0..lat_num).map(|k| (lat_num - k - 1) as f64 * CONE_LATERAL));
        let total = lat_num * 2 + long_num + 1;
        let half = (total / 2) as i64;
        let width = map.network.lane(lane).width;
        let side = if on_left { 1.0 } else { -1.0 };
        for (k, lat) in (-half..half).zip(lats) {
            draws.object_seed();
            self.push(map, lane, k as f64 * CONE_LONGITUDE + s, side * (lat - width / 2.0), ObjectKind::Cone);
        }
    }

    fn push(&mut self, map: &Map, lane: LaneId, s: f64, r: f64, kind: ObjectKind) {
        let l = map.network.lane(lane);
        let position = l.position(s, r);
        let lane_s = l.local_coordinates(position).0;
        self.objects.push(TrafficObject { kind, position, heading: l.heading_at(s), lane, lane_s });
    }

    /// The objects, in spawn order.
    pub fn all(&self) -> &[TrafficObject] {
        &self.objects
    }

    /// Moves object `i` to `position` [m] and `heading` [rad], at longitude `lane_s` [m] on its
    /// lane (a broken-down car the ego pushed).
    ///
    /// # Panics
    /// If `i` is out of range.
    pub(crate) fn move_object(&mut self, i: usize, position: Vec2, heading: f64, lane_s: f64) {
        let o = &mut self.objects[i];
        (o.position, o.heading, o.lane_s) = (position, heading, lane_s);
    }

    /// Lanes that got an object; trigger and hybrid traffic does not spawn on them.
    pub fn accident_lanes(&self) -> &[LaneId] {
        &self.accident_lanes
    }

    /// No objects.
    pub fn is_empty(&self) -> bool {
        self.objects.is_empty()
    }
}

#[cfg(test)]
mod tests;
