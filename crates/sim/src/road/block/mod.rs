//! Procedural road blocks (MetaDrive PG blocks) and the shared road-construction rules.
//!
//! A block is plugged into a *socket* of the previous block: the socket's positive road ends
//! where the block starts. Construction follows MetaDrive (docs/metadrive-task.md#roads-and-route):
//! * a block starts from the socket's rightmost ("basic") lane; a road's n lanes are that lane
//!   offset leftwards by w each (straight: parallel, arc: radius ± w);
//! * every positive road gets a mirrored negative road on its left ([`BlockCtx::adverse`]);
//! * a new road "crosses" the existing network when points sampled every 1 m at
//!   `2 + 0.6 + w/2` m outside its outer lane fall on an existing lane ([`BlockCtx::crosses`]).

mod curve;
mod first;
mod intersection;
mod ramp;
mod roundabout;
mod spawn;
mod straight;

use super::lane::{Lane, LineType};
use super::network::{Node, RoadKey};
use crate::geom::Aabb;
use rand::Rng;

/// Sidewalk width used by the crossing test [m] (`PGDrivableAreaProperty.SIDEWALK_WIDTH`).
const CHECK_SIDEWALK_WIDTH: f64 = 2.0;
/// Sidewalk-to-line distance used by the crossing test [m] (`SIDEWALK_LINE_DIST`).
const CHECK_SIDEWALK_LINE_DIST: f64 = 0.6;

/// Block types, identified by MetaDrive's one-character IDs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BlockType {
    /// `I`: the first block, two straight roads (10 m + exit_length - 10 m).
    First,
    /// `S`: a straight road, length U[40, 80] m.
    Straight,
    /// `C`: an arc (radius U[25, 60] m, angle U[45, 135] deg, left or right) + straight U[40, 80] m.
    Curve,
    /// `r`: an on-ramp joining from the right (InRampOnStraight).
    InRamp,
    /// `R`: an off-ramp leaving to the right (OutRampOnStraight).
    OutRamp,
    /// `X`: a standard 4-way intersection (turn radius 10 m, exits 35 m), 3 sockets.
    Intersection,
    /// `T`: a standard T intersection (X with one arm removed), 2 sockets.
    TIntersection,
    /// `O`: a roundabout (exit radius U[5, 15] m, inner radius U[15, 45] m), 3 sockets.
    Roundabout,
}

impl BlockType {
    /// The block types of the default sampler with MetaDrive's V2 probabilities.
    pub const V2_DISTRIBUTION: [(BlockType, f64); 7] = [
        (BlockType::Curve, 0.3),
        (BlockType::Straight, 0.1),
        (BlockType::InRamp, 0.1),
        (BlockType::OutRamp, 0.1),
        (BlockType::Intersection, 0.15),
        (BlockType::TIntersection, 0.15),
        (BlockType::Roundabout, 0.1),
    ];

    /// MetaDrive's one-character ID.
    pub fn id(self) -> char {
        match self {
            Self::First => 'I',
            Self::Straight => 'S',
            Self::Curve => 'C',
            Self::InRamp => 'r',
            Self::OutRamp => 'R',
            Self::Intersection => 'X',
            Self::TIntersection => 'T',
            Self::Roundabout => 'O',
        }
    }

    /// The block type of a one-character ID (the first block `I` is not a choosable block).
    pub fn from_id(c: char) -> Option<Self> {
        Some(match c {
            'S' => Self::Straight,
            'C' => Self::Curve,
            'r' => Self::InRamp,
            'R' => Self::OutRamp,
            'X' => Self::Intersection,
            'T' => Self::TIntersection,
            'O' => Self::Roundabout,
            _ => return None,
        })
    }

    /// MetaDrive 0.4.3's block classes that its distribution gives probability 0, by ID
    /// (`blocks_prob_dist.py`, checked in `tests/maps.rs`); the clone does not build them.
    pub const METADRIVE_UNBUILT: [(char, &'static str); 8] = [
        ('f', "InFork"),
        ('F', "OutFork"),
        ('y', "Merge"),
        ('Y', "Split"),
        ('P', "ParkingLot"),
        ('$', "TollGate"),
        ('B', "Bidirection"),
        ('U', "StdInterSectionWithUTurn"),
    ];

    /// A block string's character as a block type, or why it is none.
    pub fn parse_id(c: char) -> Result<Self, super::MapError> {
        Self::from_id(c).ok_or_else(|| match Self::METADRIVE_UNBUILT.iter().find(|(id, _)| *id == c) {
            Some(&(id, name)) => super::MapError::UnsupportedBlock(id, name),
            None => super::MapError::UnknownBlock(c),
        })
    }

    /// Samples a block type from [`BlockType::V2_DISTRIBUTION`].
    pub fn sample_v2(rng: &mut impl Rng) -> Self {
        let u: f64 = rng.random();
        let mut acc = 0.0;
        for (t, p) in Self::V2_DISTRIBUTION {
            acc += p;
            if u < acc {
                return t;
            }
        }
        Self::Roundabout
    }
}

/// Sampled parameters of one block (MetaDrive's `BlockParameterSpace`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BlockParams {
    /// First block.
    First {
        /// Total length [m] (`exit_length`).
        length: f64,
    },
    /// Straight block.
    Straight {
        /// Length [m], U[40, 80].
        length: f64,
    },
    /// Curve block.
    Curve {
        /// Length of the straight after the arc [m], U[40, 80].
        length: f64,
        /// Radius of the rightmost lane's arc [m], U[25, 60].
        radius: f64,
        /// Swept angle [deg], U[45, 135].
        angle_deg: f64,
        /// Right turn (MetaDrive `dir` = 1) or left turn (`dir` = 0).
        clockwise: bool,
    },
    /// On- or off-ramp.
    Ramp {
        /// Acceleration / deceleration lane length [m], U[20, 40].
        length: f64,
        /// Extension (merge / diverge taper) length [m], U[20, 40].
        extension_length: f64,
    },
    /// 4-way intersection (standard: no parameters beyond the constant 10 m radius).
    Intersection,
    /// T intersection.
    TIntersection {
        /// Which arm is removed: 0 right, 1 straight, 2 left.
        t_type: u8,
    },
    /// Roundabout.
    Roundabout {
        /// Entry/exit arc radius [m], U[5, 15].
        exit_radius: f64,
        /// Inner radius [m], U[15, 45].
        inner_radius: f64,
    },
}

impl BlockParams {
    /// Samples the parameters of a block of type `kind` (uniform, bounds as in MetaDrive).
    pub fn sample(kind: BlockType, exit_length: f64, rng: &mut impl Rng) -> Self {
        match kind {
            BlockType::First => Self::First { length: exit_length },
            BlockType::Straight => Self::Straight { length: rng.random_range(40.0..80.0) },
            BlockType::Curve => Self::Curve {
                length: rng.random_range(40.0..80.0),
                radius: rng.random_range(25.0..60.0),
                angle_deg: rng.random_range(45.0..135.0),
                clockwise: rng.random_bool(0.5),
            },
            BlockType::InRamp | BlockType::OutRamp => {
                Self::Ramp { length: rng.random_range(20.0..40.0), extension_length: rng.random_range(20.0..40.0) }
            }
            BlockType::Intersection => Self::Intersection,
            BlockType::TIntersection => Self::TIntersection { t_type: rng.random_range(0..3) },
            BlockType::Roundabout => {
                Self::Roundabout { exit_radius: rng.random_range(5.0..15.0), inner_radius: rng.random_range(15.0..45.0) }
            }
        }
    }
}

impl BlockParams {
    /// The parameters MetaDrive 0.4.3 draws for a block of type `kind` from one uniform `u`:
    /// every sub-space of a block's `ParameterSpace` is seeded alike, so all of them see the
    /// same `u` (`docs/metadrive-draws.md` §2). Each continuous value is `low + (high − low)·u`
    /// rounded to float32 (MetaDrive's `Box` spaces are float32); integer spaces take the
    /// `floor` of it over `[low, high + 1)`.
    pub fn from_metadrive_draw(kind: BlockType, exit_length: f64, u: f64) -> Self {
        let int = |low: f64, high: f64| low + (high - low) * u;
        let lin = |low: f64, high: f64| int(low, high) as f32 as f64;
        match kind {
            BlockType::First => Self::First { length: exit_length },
            BlockType::Straight => Self::Straight { length: lin(40.0, 80.0) },
            BlockType::Curve => Self::Curve {
                length: lin(40.0, 80.0),
                radius: lin(25.0, 60.0),
                angle_deg: lin(45.0, 135.0),
                clockwise: int(0.0, 2.0).floor() == 1.0,
            },
            BlockType::InRamp | BlockType::OutRamp => Self::Ramp { length: lin(20.0, 40.0), extension_length: lin(20.0, 40.0) },
            BlockType::Intersection => Self::Intersection,
            BlockType::TIntersection => Self::TIntersection { t_type: int(0.0, 3.0).floor() as u8 },
            BlockType::Roundabout => Self::Roundabout { exit_radius: lin(5.0, 15.0), inner_radius: lin(15.0, 45.0) },
        }
    }
}

/// A pair of opposite roads where the next block can attach: it continues `positive`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Socket {
    /// The road the next block continues (leaving this block).
    pub positive: RoadKey,
    /// Its mirrored road (entering this block).
    pub negative: RoadKey,
}

impl Socket {
    /// The socket of a positive road and its mirror.
    pub fn from_positive(positive: RoadKey) -> Self {
        Self { positive, negative: positive.neg() }
    }
    /// Whether `node` is an end of either road (MetaDrive's `is_socket_node`).
    pub fn has_node(&self, node: Node) -> bool {
        [self.positive.from, self.positive.to, self.negative.from, self.negative.to].contains(&node)
    }
}

/// A road being built or already built by a block.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockRoad {
    /// `(from, to)` nodes.
    pub key: RoadKey,
    /// Lanes, leftmost first.
    pub lanes: Vec<Lane>,
    /// Box of all lane surfaces [m].
    pub aabb: Aabb,
}

/// A constructed block.
#[derive(Debug, Clone, PartialEq)]
pub struct BuiltBlock {
    /// Block type.
    pub kind: BlockType,
    /// Position in the map (0 = first block).
    pub index: u16,
    /// Parameters it was built with.
    pub params: BlockParams,
    /// Its roads.
    pub roads: Vec<BlockRoad>,
    /// Its sockets, in MetaDrive order.
    pub sockets: Vec<Socket>,
}

/// Line types used when a road is created from one lane (MetaDrive `CreateRoadFrom` args).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Lines {
    /// Left line of lane 0.
    pub center: LineType,
    /// Lines between lanes.
    pub inner: LineType,
    /// Right line of the rightmost lane.
    pub side: LineType,
}

impl Lines {
    /// Ordinary two-way road: yellow centre, broken white, road edge with sidewalk.
    pub const ROAD: Self = Self { center: LineType::SolidYellow, inner: LineType::BrokenWhite, side: LineType::Side };
    /// Junction interior: no lines.
    pub const NONE: Self = Self { center: LineType::None, inner: LineType::None, side: LineType::None };
}

/// Construction context of one block: previous blocks (for the crossing test) and this
/// block's roads and sockets so far.
pub(crate) struct BlockCtx<'a> {
    /// Index of the block being built.
    pub index: u16,
    /// Its one-character ID.
    pub kind: u8,
    /// Blocks built before (MetaDrive's global network).
    pub prev: &'a [BuiltBlock],
    /// Roads of this block.
    pub roads: Vec<BlockRoad>,
    /// Sockets of this block.
    pub sockets: Vec<Socket>,
    /// Build as MetaDrive does, to the last floating-point bit where it is followed
    /// (seed-exact maps): [`BlockCtx::extend`], [`BlockCtx::bend`], [`BlockCtx::road_from`] and
    /// the ramps' topology (`ramp.rs`).
    pub metadrive: bool,
}

impl<'a> BlockCtx<'a> {
    pub fn new(index: u16, kind: BlockType, prev: &'a [BuiltBlock]) -> Self {
        Self { index, kind: kind.id() as u8, prev, roads: Vec::new(), sockets: Vec::new(), metadrive: false }
    }

    /// `ExtendStraightLane`: [`Lane::extend_straight_metadrive`] when building as MetaDrive,
    /// else [`Lane::extend_straight`].
    pub fn extend(&self, lane: &Lane, length: f64) -> Lane {
        if self.metadrive { lane.extend_straight_metadrive(length) } else { lane.extend_straight(length) }
    }

    /// `create_bend_straight`: [`bend_straight_metadrive`] when building as MetaDrive, else
    /// [`bend_straight`].
    pub fn bend(&self, prev: &Lane, following: f64, radius: f64, angle: f64, clockwise: bool) -> (Lane, Lane) {
        let f = if self.metadrive { bend_straight_metadrive } else { bend_straight };
        f(prev, following, radius, angle, clockwise)
    }

    /// Node `(part, road)` of this block.
    pub fn node(&self, part: u8, road: u8) -> Node {
        Node::new(self.index, self.kind, part, road)
    }

    /// Lanes of road `key`, looked up in this block first, then in previous blocks.
    pub fn lanes(&self, key: RoadKey) -> Vec<Lane> {
        self.roads
            .iter()
            .chain(self.prev.iter().rev().flat_map(|b| b.roads.iter()))
            .find(|r| r.key == key)
            .unwrap_or_else(|| panic!("road {key} not found"))
            .lanes
            .clone()
    }

    /// Adds a road made of explicit lanes (leftmost first).
    pub fn add_road(&mut self, key: RoadKey, lanes: Vec<Lane>) {
        let aabb = lanes.iter().fold(Aabb::EMPTY, |b, l| b.union(l.aabb(0.5 * l.width)));
        self.roads.push(BlockRoad { key, lanes, aabb });
    }

    /// Removes road `key` of this block (if present).
    pub fn remove_road(&mut self, key: RoadKey) {
        self.roads.retain(|r| r.key != key);
    }

    /// Adds `lane` as the new rightmost lane of road `key` of this block.
    pub fn push_lane(&mut self, key: RoadKey, lane: Lane) {
        let road = self.roads.iter_mut().find(|r| r.key == key).expect("road of this block");
        road.aabb = road.aabb.union(lane.aabb(0.5 * lane.width));
        road.lanes.push(lane);
    }

    /// The key of this block's next decoration road ([`Node::decoration`]).
    pub fn decoration(&self) -> RoadKey {
        let k = self.roads.iter().filter(|r| r.key.is_decoration()).count() as u8;
        RoadKey::new(Node::decoration(self.index, self.kind, k, false), Node::decoration(self.index, self.kind, k, true))
    }

    /// Mutable lanes of road `key` of this block.
    pub fn lanes_mut(&mut self, key: RoadKey) -> &mut [Lane] {
        &mut self.roads.iter_mut().find(|r| r.key == key).expect("road of this block").lanes
    }

    /// MetaDrive `check_lane_on_road`: whether any point `lane.position(i, factor*w(i)/2)`,
    /// i = 1, 2, .. < length [m], lies on a lane of a previous block.
    pub fn crosses(&self, lane: &Lane, factor: f64) -> bool {
        let n = lane.length as usize;
        if n < 2 {
            return false;
        }
        let lane_box = lane.aabb(0.5 * lane.width * factor.abs().max(1.0));
        for b in self.prev {
            for road in &b.roads {
                if !road.aabb.overlaps(&lane_box) {
                    continue;
                }
                for i in 1..n {
                    let s = i as f64;
                    let p = lane.position(s, factor * lane.width_at(s) * 0.5);
                    if !road.aabb.contains(p) {
                        continue;
                    }
                    if road.lanes.iter().any(|l| l.contains(p)) {
                        return true;
                    }
                }
            }
        }
        false
    }

    /// MetaDrive `CreateRoadFrom`: builds `n` lanes from `origin` (the rightmost lane when
    /// `toward_left`, else the leftmost), adds the road and returns `true` if its outer side
    /// does not cross the previous blocks (`check` = false skips the test).
    pub fn road_from(&mut self, origin: Lane, n: usize, key: RoadKey, toward_left: bool, lines: Lines, check: bool) -> bool {
        let w = origin.width_at(0.0);
        let mut lanes: Vec<Lane> = if self.metadrive {
            // MetaDrive steps from lane to lane (`Lane::side_metadrive`), away from `origin`.
            let step = if toward_left { -w } else { w };
            let mut side = vec![origin];
            for _ in 1..n {
                let next = side[side.len() - 1].side_metadrive(step);
                side.push(next);
            }
            if toward_left {
                side.reverse();
            }
            side
        } else if toward_left {
            (0..n).map(|k| origin.offset(-((n - 1 - k) as f64) * w)).collect()
        } else {
            (0..n).map(|k| origin.offset(k as f64 * w)).collect()
        };
        for (k, l) in lanes.iter_mut().enumerate() {
            let left = if k == 0 { if toward_left { lines.center } else { origin.lines[0] } } else { lines.inner };
            let right = if k + 1 == n { lines.side } else { lines.inner };
            l.lines = [left, right];
        }
        if n == 1 {
            lanes[0].lines = [lines.center, lines.side];
        }
        let factor = (CHECK_SIDEWALK_WIDTH + CHECK_SIDEWALK_LINE_DIST + 0.5 * w) * 2.0 / w;
        let ok = !check || !self.crosses(&origin, factor);
        self.add_road(key, lanes);
        ok
    }

    /// MetaDrive `CreateAdverseRoad`: adds the negative road of this block's road `key`
    /// (same lane count, directly on its left) and returns `true` if it does not cross.
    pub fn adverse(&mut self, key: RoadKey) -> bool {
        let lanes = self.lanes(key);
        let n = lanes.len();
        let reference = lanes[n - 1];
        let w = reference.width_at(0.0);
        let lateral = -((2 * n - 1) as f64) * w;
        let mirrored = if self.metadrive { reference.reversed_metadrive(lateral) } else { reference.reversed_at(lateral) };
        self.road_from(mirrored, n, key.neg(), true, Lines::ROAD, true)
    }

    /// Finishes the block.
    pub fn finish(self, kind: BlockType, params: BlockParams) -> BuiltBlock {
        BuiltBlock { kind, index: self.index, params, roads: self.roads, sockets: self.sockets }
    }
}

/// MetaDrive `create_bend_straight`: an arc tangent to the end of `prev`, then a straight of
/// `following` [m] tangent to the arc end. `radius` [m], `angle` [rad].
pub(crate) fn bend_straight(prev: &Lane, following: f64, radius: f64, angle: f64, clockwise: bool) -> (Lane, Lane) {
    bend_straight_at(prev.end(), prev.end_heading(), prev.width, following, radius, angle, clockwise)
}

/// Like [`bend_straight`] but starting at point `start` [m] with heading `heading` [rad].
pub(crate) fn bend_straight_at(
    start: crate::geom::Vec2,
    heading: f64,
    width: f64,
    following: f64,
    radius: f64,
    angle: f64,
    clockwise: bool,
) -> (Lane, Lane) {
    let bend = Lane::arc_from(start, heading, radius, angle, clockwise, width);
    let straight = Lane::straight_from(bend.end(), bend.end_heading(), following, width);
    (bend, straight)
}

/// MetaDrive's `create_bend_straight`, operation for operation, after the straight lane `prev`
/// (built as MetaDrive builds it, e.g. by [`Lane::straight_metadrive`]): an arc of `radius`
/// [m] and `angle` [rad] from `prev`'s end, then a straight lane of `following` [m]. Seed-exact
/// maps use it, because lengths must round as MetaDrive's do (see [`Lane::straight_metadrive`]).
/// After a circular `prev` it falls back to [`bend_straight`].
pub(crate) fn bend_straight_metadrive(prev: &Lane, following: f64, radius: f64, angle: f64, clockwise: bool) -> (Lane, Lane) {
    use crate::geom::Vec2;
    use std::f64::consts::PI;
    let Some(dir) = prev.straight_direction() else { return bend_straight(prev, following, radius, angle, clockwise) };
    let lateral = Vec2::new(dir.y, -dir.x);
    let center = prev.position(prev.length, if clockwise { radius } else { -radius });
    let bend = Lane::circular_metadrive(
        center,
        radius,
        lateral.y.atan2(lateral.x) + if clockwise { PI } else { 0.0 },
        angle,
        clockwise,
        prev.width,
    );
    let phase = bend.arc_start_phase().expect("a circular lane");
    let direction = if clockwise { -1.0 } else { 1.0 };
    let phi = direction * (2.0 * radius * angle / 2.0) / radius + phase;
    let bend_end = Vec2::new(center.x + radius * phi.cos(), center.y + radius * phi.sin());
    let v = bend_end - center;
    let vl = (v.x * v.x + v.y * v.y).sqrt();
    let next = if clockwise { Vec2::new(v.y / vl, -v.x / vl) } else { Vec2::new(-v.y / vl, v.x / vl) };
    let following_end = Vec2::new(next.x * following + bend_end.x, next.y * following + bend_end.y);
    (bend, Lane::straight_metadrive(bend_end, following_end, prev.width))
}

/// Builds a block of type `kind` with `params` on `socket` of the last of `prev`;
/// returns the block and whether it avoids crossing the previous blocks. `metadrive`: build as
/// MetaDrive does ([`BlockCtx::metadrive`]).
pub(crate) fn build(
    index: u16,
    kind: BlockType,
    params: BlockParams,
    socket: Socket,
    prev: &[BuiltBlock],
    metadrive: bool,
) -> (BuiltBlock, bool) {
    let mut ctx = BlockCtx::new(index, kind, prev);
    ctx.metadrive = metadrive;
    let ok = match params {
        BlockParams::First { .. } => unreachable!("the first block is built by first::build"),
        BlockParams::Straight { length } => straight::build(&mut ctx, socket, length),
        BlockParams::Curve { length, radius, angle_deg, clockwise } => {
            curve::build(&mut ctx, socket, length, radius, angle_deg.to_radians(), clockwise)
        }
        BlockParams::Ramp { length, extension_length } => {
            if kind == BlockType::InRamp {
                ramp::build_in(&mut ctx, socket, length, extension_length)
            } else {
                ramp::build_out(&mut ctx, socket, length, extension_length)
            }
        }
        BlockParams::Intersection => intersection::build(&mut ctx, socket, None),
        BlockParams::TIntersection { t_type } => intersection::build(&mut ctx, socket, Some(t_type as usize)),
        BlockParams::Roundabout { exit_radius, inner_radius } => roundabout::build(&mut ctx, socket, exit_radius, inner_radius),
    };
    (ctx.finish(kind, params), ok)
}

pub use first::ENTRANCE_LENGTH;
pub(crate) use first::build as build_first;

#[cfg(test)]
mod tests;
