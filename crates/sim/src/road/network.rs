//! The road network: a directed graph of nodes whose edges are roads holding parallel lanes.
//!
//! As in MetaDrive's `NodeRoadNetwork`, a road is identified by its `(from, to)` node pair and
//! holds lanes numbered from 0 (leftmost, next to the centre line) to n-1 (rightmost).
//! Every PG road `(a, b)` has a mirrored negative road `(-b, -a)` on its left.
//!
//! ```text
//!   -b <================== -a     negative road (-b, -a), lanes 0..n-1 right-to-left here
//!   ---- solid yellow centre line ----
//!    a ==================> b      positive road (a, b), lane 0 at the top, lane n-1 at the edge
//! ```
//!
//! Lanes are stored flat; [`LaneId`] and [`RoadId`] are dense indices for hot paths, while
//! [`LaneIndex`] is MetaDrive's `(from, to, id)` triple.

use super::lane::{Lane, LineType};
use crate::geom::{Aabb, Vec2};
use std::collections::{HashMap, HashSet, VecDeque};
use std::fmt;
use std::hash::{BuildHasherDefault, Hasher};

/// Width of a sidewalk beyond a `Side` road edge [m] (`PGDrivableAreaProperty.SIDEWALK_WIDTH`).
pub const SIDEWALK_WIDTH: f64 = 2.0;
/// Gap between the road edge line and the sidewalk [m] (MetaDrive `construct_sidewalk`).
pub const SIDEWALK_GAP: f64 = 0.2;

/// Sample spacing of MetaDrive's lane polygons [m] (`PGLane.POLYGON_SAMPLE_RATE`).
pub const LANE_POLYGON_SAMPLE: f64 = 1.0;
/// How far beyond its convex hull a lane's localisation body is hit by MetaDrive's vertical
/// ray [m]: Bullet's convex margin (0.04), measured 0.04–0.05 on MetaDrive 0.4.3 maps.
pub const LANE_BODY_MARGIN: f64 = 0.045;

/// The points of MetaDrive's lane polygon (`StraightLane` / `CircularLane.polygon`): both
/// edges sampled every [`LANE_POLYGON_SAMPLE`] m at `s = 0, 1, …` while `s < length + 1` (the
/// last sample lies up to 1 m beyond the end); arcs also get each end's edge points pushed
/// 1 m further along the end's tangent. MetaDrive builds the lane's localisation body as the
/// convex hull of these points.
fn lane_polygon_points(l: &Lane) -> Vec<Vec2> {
    let n = ((l.length + LANE_POLYGON_SAMPLE) / LANE_POLYGON_SAMPLE).ceil().max(1.0) as usize;
    let last = (n - 1) as f64 * LANE_POLYGON_SAMPLE;
    let mut pts = Vec::new();
    match l.shape {
        super::lane::LaneShape::Straight { .. } if l.profile == super::lane::WidthProfile::Constant => {
            let w = 0.5 * l.width_at(0.0);
            for s in [0.0, last] {
                pts.push(l.position(s, -w));
                pts.push(l.position(s, w));
            }
        }
        _ => {
            for k in 0..n {
                let s = k as f64 * LANE_POLYGON_SAMPLE;
                let w = 0.5 * l.width_at(s.min(l.length));
                pts.push(l.position(s, -w));
                pts.push(l.position(s, w));
            }
            if matches!(l.shape, super::lane::LaneShape::Circular { .. }) {
                let (d0, d1) = (Vec2::from_heading(l.heading_at(0.0)), Vec2::from_heading(l.heading_at(l.length)));
                let w0 = 0.5 * l.width_at(0.0);
                let w1 = 0.5 * l.width_at(l.length);
                for r in [-w0, w0] {
                    pts.push(l.position(0.0, r) - d0 * LANE_POLYGON_SAMPLE);
                }
                for r in [-w1, w1] {
                    pts.push(l.position(last, r) + d1 * LANE_POLYGON_SAMPLE);
                }
            }
        }
    }
    pts
}

/// Convex hull (counter-clockwise, no collinear points) of `pts` (Andrew's monotone chain).
fn convex_hull(mut pts: Vec<Vec2>) -> Vec<Vec2> {
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let chain = |it: &mut dyn Iterator<Item = Vec2>| {
        let mut h: Vec<Vec2> = Vec::new();
        for p in it {
            while h.len() >= 2 && (h[h.len() - 1] - h[h.len() - 2]).cross(p - h[h.len() - 2]) <= 0.0 {
                h.pop();
            }
            h.push(p);
        }
        h.pop();
        h
    };
    let mut lower = chain(&mut pts.iter().copied());
    lower.extend(chain(&mut pts.iter().rev().copied()));
    lower
}

/// Lengths [m] of the edges of `hull`, edge `i` from point `i` to point `i + 1` (cyclic).
fn edge_lengths(hull: &[Vec2]) -> impl Iterator<Item = f64> + '_ {
    (0..hull.len()).map(|i| (hull[(i + 1) % hull.len()] - hull[i]).norm())
}

/// Whether `p` lies in the convex polygon `hull` (counter-clockwise) grown by `margin`;
/// `edge_len` is [`edge_lengths`] of `hull`.
fn in_grown_hull(hull: &[Vec2], edge_len: &[f64], p: Vec2, margin: f64) -> bool {
    let n = hull.len();
    if n < 3 {
        return false;
    }
    let mut outside = false;
    for i in 0..n {
        let (a, b) = (hull[i], hull[(i + 1) % n]);
        let e = b - a;
        let d = e.cross(p - a) / edge_len[i];
        if d < -margin {
            return false;
        }
        outside |= d < 0.0;
    }
    if !outside {
        return true;
    }
    // Outside but within `margin` of every edge line: the distance to the boundary decides.
    (0..n).any(|i| {
        let (a, b) = (hull[i], hull[(i + 1) % n]);
        let e = b - a;
        let t = ((p - a).dot(e) / e.dot(e)).clamp(0.0, 1.0);
        (p - (a + e * t)).norm() <= margin
    })
}

/// A hash map keyed by the road graph's small keys ([`Node`], [`RoadKey`]), with
/// [`GraphHasher`]: std's SipHash was a fifth of a reset (routes are searched at every reset).
/// Nothing iterates these maps, so their order does not matter.
type GraphMap<K, V> = HashMap<K, V, BuildHasherDefault<GraphHasher>>;

/// A multiply-rotate hasher (the Fx hash of rustc) for keys of a few bytes; not for keys an
/// adversary chooses.
#[derive(Debug, Clone, Copy, Default)]
struct GraphHasher(u64);

impl GraphHasher {
    fn mix(&mut self, x: u64) {
        self.0 = (self.0.rotate_left(5) ^ x).wrapping_mul(0x517c_c1b7_2722_0a95);
    }
}

impl Hasher for GraphHasher {
    fn write(&mut self, bytes: &[u8]) {
        bytes.iter().for_each(|&b| self.mix(b as u64));
    }
    fn write_u8(&mut self, x: u8) {
        self.mix(x as u64);
    }
    fn write_u16(&mut self, x: u16) {
        self.mix(x as u64);
    }
    fn write_u32(&mut self, x: u32) {
        self.mix(x as u64);
    }
    fn write_u64(&mut self, x: u64) {
        self.mix(x);
    }
    fn write_usize(&mut self, x: usize) {
        self.mix(x as u64);
    }
    fn finish(&self) -> u64 {
        self.0
    }
}

/// A road-graph node. Named like MetaDrive's node strings: `>`, `>>`, `>>>` for the first
/// block, `"{block}{ID}{part}_{road}_"` otherwise (e.g. `1C0_0_`), `-` prefixed when negative.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Node {
    /// Index of the block that created the node (0 = first block).
    pub block: u16,
    /// The block's one-character ID (ASCII), e.g. `b'C'`.
    pub kind: u8,
    /// Part of the block (intersection arm, roundabout quarter, ramp part).
    pub part: u8,
    /// Running road index inside the part.
    pub road: u8,
    /// Whether this is the mirrored node of a negative road.
    pub negative: bool,
}

impl Node {
    /// A positive node of block `block` with ID `kind`.
    pub const fn new(block: u16, kind: u8, part: u8, road: u8) -> Self {
        Self { block, kind, part, road, negative: false }
    }
    /// First-block node `>` (`k` = 0), `>>` (1) or `>>>` (2).
    pub const fn first(k: u8) -> Self {
        Self::new(0, b'I', 0, k)
    }
    /// The mirrored node (MetaDrive's `-` prefix); `n.neg().neg() == n`.
    pub const fn neg(self) -> Self {
        Self { negative: !self.negative, ..self }
    }
    /// An end of decoration lane `k` of block `block` (`end` false: its start). MetaDrive puts
    /// every ramp taper on one road `decoration -> decoration_` that joins no other road and
    /// offers no spawn slots; here each taper is a one-lane road between its own two
    /// decoration nodes, which print as MetaDrive's.
    pub const fn decoration(block: u16, kind: u8, k: u8, end: bool) -> Self {
        Self::new(block, kind, Self::DECORATION_PART, 2 * k + end as u8)
    }
    /// The `part` of decoration nodes.
    const DECORATION_PART: u8 = u8::MAX;
    /// Whether this is a decoration node ([`Node::decoration`]).
    pub const fn is_decoration(self) -> bool {
        self.part == Self::DECORATION_PART
    }
}

impl fmt::Display for Node {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_decoration() {
            return f.write_str(if self.road.is_multiple_of(2) { "decoration" } else { "decoration_" });
        }
        if self.negative {
            f.write_str("-")?;
        }
        if self.block == 0 {
            for _ in 0..=self.road {
                f.write_str(">")?;
            }
            Ok(())
        } else {
            write!(f, "{}{}{}_{}_", self.block, self.kind as char, self.part, self.road)
        }
    }
}

/// A road's identity: its start and end node.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RoadKey {
    /// Start node.
    pub from: Node,
    /// End node.
    pub to: Node,
}

impl RoadKey {
    /// The road from `from` to `to`.
    pub const fn new(from: Node, to: Node) -> Self {
        Self { from, to }
    }
    /// The mirrored opposite-direction road `(-to, -from)`.
    pub const fn neg(self) -> Self {
        Self { from: self.to.neg(), to: self.from.neg() }
    }
    /// Whether this is a negative (opposite-direction) road (MetaDrive: start node has `-`).
    pub const fn is_negative(self) -> bool {
        self.from.negative
    }
    /// Whether this is a decoration road ([`Node::decoration`]).
    pub const fn is_decoration(self) -> bool {
        self.from.is_decoration()
    }
}

impl fmt::Display for RoadKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "({}, {})", self.from, self.to)
    }
}

/// MetaDrive's lane index `(from, to, id)`; `id` 0 is the leftmost lane.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct LaneIndex {
    /// Start node of the road.
    pub from: Node,
    /// End node of the road.
    pub to: Node,
    /// Lane number in the road, 0 = leftmost.
    pub id: usize,
}

/// Dense index of a lane in a [`RoadNetwork`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct LaneId(pub u32);

/// Dense index of a road in a [`RoadNetwork`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RoadId(pub u32);

/// One road of the network.
#[derive(Debug, Clone, PartialEq)]
pub struct Road {
    /// `(from, to)` node pair.
    pub key: RoadKey,
    /// Index of the block that built the road.
    pub block: u16,
    first_lane: u32,
    lane_count: u32,
}

impl Road {
    /// Number of lanes.
    pub fn lane_count(&self) -> usize {
        self.lane_count as usize
    }
    /// Id of lane `k` (0 = leftmost).
    pub fn lane_id(&self, k: usize) -> LaneId {
        debug_assert!(k < self.lane_count());
        LaneId(self.first_lane + k as u32)
    }
}

/// A road graph with flat lane storage and precomputed bounding boxes.
#[derive(Debug, Clone, Default)]
pub struct RoadNetwork {
    roads: Vec<Road>,
    lanes: Vec<Lane>,
    lane_road: Vec<RoadId>,
    /// Centre-line box of each lane.
    lane_box: Vec<Aabb>,
    /// Box of each lane grown by half its width plus the sidewalk.
    lane_box_wide: Vec<Aabb>,
    /// Convex hulls of MetaDrive's lane polygons (localisation bodies), flat, and each lane's
    /// range in it.
    hull_points: Vec<Vec2>,
    /// Length [m] of the hull edge starting at each point of `hull_points`.
    hull_edge_len: Vec<f64>,
    hull_range: Vec<(u32, u32)>,
    lookup: GraphMap<RoadKey, RoadId>,
    out_edges: GraphMap<Node, Vec<RoadId>>,
    /// Lanes of decoration roads ([`Node::decoration`]: seed-exact and imported ramp tapers).
    decoration_lanes: Vec<LaneId>,
    bounds: Option<Aabb>,
    grid: LaneGrid,
}

/// Side of a spatial-index cell [m].
const GRID_CELL: f64 = 8.0;

/// Uniform grid over the network bounds; each cell lists the lanes whose wide box
/// (surface + sidewalk) overlaps it, in CSR form.
#[derive(Debug, Clone, Default)]
struct LaneGrid {
    origin: Vec2,
    nx: usize,
    ny: usize,
    starts: Vec<u32>,
    items: Vec<u32>,
}

impl LaneGrid {
    fn build(bounds: Aabb, boxes: &[Aabb]) -> Self {
        let nx = (((bounds.max.x - bounds.min.x) / GRID_CELL).floor() as usize + 1).max(1);
        let ny = (((bounds.max.y - bounds.min.y) / GRID_CELL).floor() as usize + 1).max(1);
        let mut g = Self { origin: bounds.min, nx, ny, starts: vec![0; nx * ny + 1], items: Vec::new() };
        let probe = Self { origin: bounds.min, nx, ny, starts: Vec::new(), items: Vec::new() };
        let range = |b: &Aabb| {
            let (x0, y0) = probe.cell_of(b.min);
            let (x1, y1) = probe.cell_of(b.max);
            (x0, y0, x1, y1)
        };
        let mut counts = vec![0u32; nx * ny];
        for b in boxes {
            let (x0, y0, x1, y1) = range(b);
            for y in y0..=y1 {
                for x in x0..=x1 {
                    counts[y * nx + x] += 1;
                }
            }
        }
        for (c, &k) in counts.iter().enumerate() {
            g.starts[c + 1] = g.starts[c] + k;
        }
        g.items = vec![0; g.starts[nx * ny] as usize];
        let mut fill = g.starts.clone();
        for (i, b) in boxes.iter().enumerate() {
            let (x0, y0, x1, y1) = range(b);
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let c = y * nx + x;
                    g.items[fill[c] as usize] = i as u32;
                    fill[c] += 1;
                }
            }
        }
        g
    }

    /// Cell coordinates of `p`, clamped to the grid.
    fn cell_of(&self, p: Vec2) -> (usize, usize) {
        let x = ((p.x - self.origin.x) / GRID_CELL).floor().max(0.0) as usize;
        let y = ((p.y - self.origin.y) / GRID_CELL).floor().max(0.0) as usize;
        (x.min(self.nx - 1), y.min(self.ny - 1))
    }

    /// Cell `(x, y)` containing `p` and the distance [m] from `p` to that cell's border;
    /// `None` if `p` is outside the grid.
    fn locate(&self, p: Vec2) -> Option<(usize, usize, f64)> {
        if self.nx == 0 {
            return None;
        }
        let fx = (p.x - self.origin.x) / GRID_CELL;
        let fy = (p.y - self.origin.y) / GRID_CELL;
        if fx < 0.0 || fy < 0.0 || fx >= self.nx as f64 || fy >= self.ny as f64 {
            return None;
        }
        let (x, y) = (fx as usize, fy as usize);
        let (ux, uy) = (fx - x as f64, fy - y as f64);
        Some((x, y, GRID_CELL * ux.min(1.0 - ux).min(uy).min(1.0 - uy)))
    }

    /// Lanes listed in cell `(x, y)`.
    fn cell(&self, x: usize, y: usize) -> &[u32] {
        let c = y * self.nx + x;
        &self.items[self.starts[c] as usize..self.starts[c + 1] as usize]
    }

    /// Lanes listed in the cell containing `p` (empty outside the grid).
    fn query(&self, p: Vec2) -> &[u32] {
        match self.locate(p) {
            Some((x, y, _)) => self.cell(x, y),
            None => &[],
        }
    }
}

impl RoadNetwork {
    /// An empty network.
    pub fn new() -> Self {
        Self::default()
    }

    /// Builds a network from `(road, block, lanes)` triples (lanes leftmost first).
    /// Panics on a duplicate road or a road without lanes.
    pub fn from_roads<'a>(roads: impl IntoIterator<Item = (RoadKey, u16, &'a [Lane])>) -> Self {
        let mut n = Self::new();
        for (key, block, lanes) in roads {
            n.push_road(key, block, lanes);
        }
        n.rebuild_index();
        n
    }

    /// Adds a road with its lanes (leftmost first); returns its id. Rebuilds the spatial
    /// index (O(lanes)); prefer [`RoadNetwork::from_roads`] for many roads.
    /// Panics if the road already exists or has no lane.
    pub fn add_road(&mut self, key: RoadKey, block: u16, lanes: &[Lane]) -> RoadId {
        let id = self.push_road(key, block, lanes);
        self.rebuild_index();
        id
    }

    fn rebuild_index(&mut self) {
        self.grid = match self.bounds {
            Some(b) => LaneGrid::build(b, &self.lane_box_wide),
            None => LaneGrid::default(),
        };
    }

    fn push_road(&mut self, key: RoadKey, block: u16, lanes: &[Lane]) -> RoadId {
        assert!(!lanes.is_empty(), "road {key} has no lane");
        let id = RoadId(self.roads.len() as u32);
        assert!(self.lookup.insert(key, id).is_none(), "duplicate road {key}");
        self.roads.push(Road { key, block, first_lane: self.lanes.len() as u32, lane_count: lanes.len() as u32 });
        for l in lanes {
            if key.is_decoration() {
                self.decoration_lanes.push(LaneId(self.lanes.len() as u32));
            }
            let b = l.aabb(0.0);
            self.lanes.push(*l);
            self.lane_road.push(id);
            self.lane_box.push(b);
            let wide = b.expand(0.5 * l.width + SIDEWALK_GAP + SIDEWALK_WIDTH);
            self.lane_box_wide.push(wide);
            let a = self.hull_points.len() as u32;
            let hull = convex_hull(lane_polygon_points(l));
            self.hull_edge_len.extend(edge_lengths(&hull));
            self.hull_points.extend(hull);
            self.hull_range.push((a, self.hull_points.len() as u32));
            self.bounds = Some(self.bounds.map_or(wide, |x| x.union(wide)));
        }
        self.out_edges.entry(key.from).or_default().push(id);
        id
    }

    /// Lanes of the decoration roads (ramp tapers drawn but never routed), in insertion order.
    pub fn decoration_lanes(&self) -> &[LaneId] {
        &self.decoration_lanes
    }

    /// All roads, in insertion order.
    pub fn roads(&self) -> &[Road] {
        &self.roads
    }

    /// All lanes, in insertion order (road by road, leftmost first).
    pub fn lanes(&self) -> &[Lane] {
        &self.lanes
    }

    /// The road with this id.
    pub fn road(&self, id: RoadId) -> &Road {
        &self.roads[id.0 as usize]
    }

    /// The id of road `key`, if present.
    pub fn road_id(&self, key: RoadKey) -> Option<RoadId> {
        self.lookup.get(&key).copied()
    }

    /// Lanes of a road, leftmost first.
    pub fn road_lanes(&self, id: RoadId) -> &[Lane] {
        let r = &self.roads[id.0 as usize];
        &self.lanes[r.first_lane as usize..(r.first_lane + r.lane_count) as usize]
    }

    /// The lane with this id.
    #[inline]
    pub fn lane(&self, id: LaneId) -> &Lane {
        &self.lanes[id.0 as usize]
    }

    /// The road a lane belongs to.
    #[inline]
    pub fn lane_road(&self, id: LaneId) -> RoadId {
        self.lane_road[id.0 as usize]
    }

    /// MetaDrive `(from, to, id)` index of a lane.
    pub fn lane_index(&self, id: LaneId) -> LaneIndex {
        let r = &self.roads[self.lane_road[id.0 as usize].0 as usize];
        LaneIndex { from: r.key.from, to: r.key.to, id: (id.0 - r.first_lane) as usize }
    }

    /// Dense id of a MetaDrive lane index, if present.
    pub fn lane_id(&self, index: LaneIndex) -> Option<LaneId> {
        let r = &self.roads[self.road_id(RoadKey::new(index.from, index.to))?.0 as usize];
        (index.id < r.lane_count()).then(|| r.lane_id(index.id))
    }

    /// Roads leaving `node`.
    pub fn roads_from(&self, node: Node) -> &[RoadId] {
        self.out_edges.get(&node).map_or(&[], |v| v.as_slice())
    }

    /// Roads that continue road `id` (those starting at its end node).
    pub fn successors(&self, id: RoadId) -> &[RoadId] {
        self.roads_from(self.roads[id.0 as usize].key.to)
    }

    /// Box containing every lane and sidewalk [m] (`None` when empty).
    pub fn bounds(&self) -> Option<Aabb> {
        self.bounds
    }

    /// The lane minimising MetaDrive's lane distance ([`Lane::distance`]) to `p` [m], with
    /// that distance [m]; `None` only for an empty network. Exact, pruned by bounding boxes.
    pub fn closest_lane(&self, p: Vec2) -> Option<(LaneId, f64)> {
        // Lanes absent from p's cell are farther than the cell border (their boxes include
        // the lane surface and sidewalk), so a candidate closer than the border is exact.
        // Same argument for the 3x3 block of cells with the border one cell farther.
        if let Some((x, y, border)) = self.grid.locate(p) {
            let lanes = &self.lanes;
            let visit = |cands: &[u32], best: &mut Option<(LaneId, f64)>| {
                for &i in cands {
                    let d = lanes[i as usize].distance(p);
                    if best.is_none_or(|(_, bd)| d < bd) {
                        *best = Some((LaneId(i), d));
                    }
                }
            };
            let mut best = None;
            visit(self.grid.cell(x, y), &mut best);
            if best.is_some_and(|(_, d)| d <= border) {
                return best;
            }
            for cy in y.saturating_sub(1)..=(y + 1).min(self.grid.ny - 1) {
                for cx in x.saturating_sub(1)..=(x + 1).min(self.grid.nx - 1) {
                    if (cx, cy) != (x, y) {
                        visit(self.grid.cell(cx, cy), &mut best);
                    }
                }
            }
            if best.is_some_and(|(_, d)| d <= border + GRID_CELL) {
                return best;
            }
        }
        let mut best: Option<(LaneId, f64)> = None;
        for (i, b) in self.lane_box.iter().enumerate() {
            if let Some((_, d)) = best
                && b.distance(p) >= d
            {
                continue;
            }
            let d = self.lanes[i].distance(p);
            if best.is_none_or(|(_, bd)| d < bd) {
                best = Some((LaneId(i as u32), d));
            }
        }
        best
    }

    /// Calls `f(lane, s, r)` for every lane whose surface contains `p` [m]
    /// (`|r| <= width/2`, `0 <= s <= length`). Allocation-free.
    pub fn for_each_lane_at(&self, p: Vec2, mut f: impl FnMut(LaneId, f64, f64)) {
        for &i in self.grid.query(p) {
            let i = i as usize;
            if !self.lane_box_wide[i].contains(p) {
                continue;
            }
            let l = &self.lanes[i];
            let (s, r) = l.local_coordinates(p);
            if l.contains_local(s, r) {
                f(LaneId(i as u32), s, r);
            }
        }
    }

    /// Calls `f(lane, s, r)` for every lane whose MetaDrive localisation body contains `p`
    /// [m]: the convex hull of the lane polygon (see `lane_polygon_points`: up to 1 m beyond
    /// a straight lane's end, 1–2 m beyond an arc's ends, and the inner side of an arc up to
    /// its chord) grown by [`LANE_BODY_MARGIN`]. This is what MetaDrive's vertical ray
    /// (`ray_localization`, `on_lane`) hits; [`RoadNetwork::for_each_lane_at`] is the exact
    /// lane surface. Allocation-free.
    pub fn for_each_lane_body_at(&self, p: Vec2, mut f: impl FnMut(LaneId, f64, f64)) {
        for &i in self.grid.query(p) {
            let i = i as usize;
            if !self.lane_box_wide[i].contains(p) {
                continue;
            }
            let (a, b) = self.hull_range[i];
            let (a, b) = (a as usize, b as usize);
            if in_grown_hull(&self.hull_points[a..b], &self.hull_edge_len[a..b], p, LANE_BODY_MARGIN) {
                let (s, r) = self.lanes[i].local_coordinates(p);
                f(LaneId(i as u32), s, r);
            }
        }
    }

    /// Whether `p` [m] is on any lane surface.
    pub fn on_road(&self, p: Vec2) -> bool {
        let mut hit = false;
        self.for_each_lane_at(p, |_, _, _| hit = true);
        hit
    }

    /// Whether `p` [m] is on a sidewalk: beyond a lane whose right line is [`LineType::Side`],
    /// at lateral `w/2 + SIDEWALK_GAP ..= w/2 + SIDEWALK_GAP + SIDEWALK_WIDTH`, `0 <= s <= length`.
    pub fn on_sidewalk(&self, p: Vec2) -> bool {
        for &i in self.grid.query(p) {
            let i = i as usize;
            let l = &self.lanes[i];
            if l.lines[1] != LineType::Side || !self.lane_box_wide[i].contains(p) {
                continue;
            }
            let (s, r) = l.local_coordinates(p);
            let inner = 0.5 * l.width_at(s) + SIDEWALK_GAP;
            if (0.0..=l.length).contains(&s) && r >= inner && r <= inner + SIDEWALK_WIDTH {
                return true;
            }
        }
        false
    }

    /// Breadth-first shortest path (fewest roads) from node `from` to node `to`, as the list
    /// of visited nodes including both ends (MetaDrive's `shortest_path`). Ties are broken by
    /// road insertion order. `None` if unreachable; `Some(vec![from])` if `from == to`.
    pub fn shortest_path(&self, from: Node, to: Node) -> Option<Vec<Node>> {
        let mut parent: GraphMap<Node, Node> = GraphMap::default();
        let mut seen: HashSet<Node, BuildHasherDefault<GraphHasher>> = HashSet::default();
        seen.insert(from);
        let mut queue = VecDeque::from([from]);
        while let Some(n) = queue.pop_front() {
            if n == to {
                let mut path = vec![to];
                let mut cur = to;
                while let Some(&p) = parent.get(&cur) {
                    path.push(p);
                    cur = p;
                }
                path.reverse();
                return Some(path);
            }
            for &r in self.roads_from(n) {
                let next = self.roads[r.0 as usize].key.to;
                if seen.insert(next) {
                    parent.insert(next, n);
                    queue.push_back(next);
                }
            }
        }
        None
    }

    /// Roads along a node path (consecutive pairs). Panics if a pair is not a road.
    pub fn path_roads(&self, nodes: &[Node]) -> Vec<RoadId> {
        nodes.windows(2).map(|w| self.road_id(RoadKey::new(w[0], w[1])).expect("path pair is not a road")).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn net() -> RoadNetwork {
        let mut n = RoadNetwork::new();
        let a = Node::first(0);
        let b = Node::first(1);
        let c = Node::first(2);
        let l0 = Lane::straight(Vec2::new(0.0, 3.5), Vec2::new(10.0, 3.5), 3.5);
        let l1 = Lane::straight(Vec2::new(0.0, 0.0), Vec2::new(10.0, 0.0), 3.5).with_lines(LineType::BrokenWhite, LineType::Side);
        n.add_road(RoadKey::new(a, b), 0, &[l0, l1]);
        let m0 = Lane::straight(Vec2::new(10.0, 3.5), Vec2::new(50.0, 3.5), 3.5);
        n.add_road(RoadKey::new(b, c), 0, &[m0]);
        let back = Lane::straight(Vec2::new(50.0, 7.0), Vec2::new(0.0, 7.0), 3.5);
        n.add_road(RoadKey::new(c.neg(), a.neg()), 0, &[back]);
        n
    }

    #[test]
    fn names() {
        assert_eq!(Node::first(2).to_string(), ">>>");
        assert_eq!(Node::first(1).neg().to_string(), "->>");
        assert_eq!(Node::new(3, b'X', 1, 0).neg().to_string(), "-3X1_0_");
        let k = RoadKey::new(Node::first(1), Node::first(2));
        assert_eq!(k.neg().to_string(), "(->>>, ->>)");
        assert!(k.neg().is_negative() && k.neg().neg() == k);
    }

    #[test]
    fn queries() {
        let n = net();
        let (id, d) = n.closest_lane(Vec2::new(5.0, 0.5)).unwrap();
        assert_eq!(n.lane_index(id).id, 1);
        assert!((d - 0.5).abs() < 1e-12);
        let (id, _) = n.closest_lane(Vec2::new(30.0, 6.0)).unwrap();
        assert!(n.road(n.lane_road(id)).key.is_negative());
        let mut hits = vec![];
        n.for_each_lane_at(Vec2::new(5.0, 1.75), |l, _, _| hits.push(l));
        assert_eq!(hits.len(), 2); // on the line between lanes 0 and 1 (inclusive test)
        assert!(n.on_sidewalk(Vec2::new(5.0, -3.0)) && !n.on_sidewalk(Vec2::new(5.0, -1.0)));
        assert!(!n.on_road(Vec2::new(5.0, -3.0)));
        let path = n.shortest_path(Node::first(0), Node::first(2)).unwrap();
        assert_eq!(path.len(), 3);
        assert_eq!(n.path_roads(&path).len(), 2);
        assert!(n.shortest_path(Node::first(2), Node::first(0)).is_none());
        let r0 = n.road_id(RoadKey::new(Node::first(0), Node::first(1))).unwrap();
        assert_eq!(n.successors(r0).len(), 1);
        let li = LaneIndex { from: Node::first(0), to: Node::first(1), id: 1 };
        assert_eq!(n.lane_index(n.lane_id(li).unwrap()), li);
    }
}
