//! Exact footprint-vs-painted-line and sidewalk contact tests
//! (docs/metadrive-task.md#events-and-termination), shared by [`crate::world::World`] and the env's
//! out-of-road events.
//!
//! ```text
//!          lane k, local frame (s along, r to the right)
//!   r = −w/2 ± 0.0375  ===== left line  (lines[0]) =====   touched if the footprint,
//!                          ego ▭ →                         mapped to (s, r), overlaps the
//!   r = +w/2 ± 0.0375  ===== right line (lines[1]) =====   band s ∈ [0, L], |r − r_line| ≤ 0.0375
//!   r = w/2+0.2 … w/2+2.2   sidewalk (right line = Side)
//! ```
//!
//! Every band ends with its lane: only the part of the footprint whose longitudinal
//! coordinate lies in `[0, L]` is tested, so a line never extends beyond its lane's ends (an
//! arc's line is not a full circle). The lanes tested are those whose surface holds the
//! footprint's centre or a corner. Straight lanes: the footprint's corners are mapped into
//! the lane frame (an isometry) and tested against the band by the separating-axis theorem
//! (exact). Arcs: the band is an annulus sector `ρ ∈ [ρ₀, ρ₁]` around the arc's centre; the
//! footprint is clipped to the sector and touches the band if its distance range from the
//! centre overlaps `[ρ₀, ρ₁]` (exact; arcs longer than π are split into two sectors).
//! Broken lines count as continuous bands (their 1.5 m gaps are ignored). Lines of the
//! clone's own ramp tapers (width-varying lanes) are not tested: their centre line starts on
//! the main lane's centre line, so their "edges" would cut through the main lane; their outer
//! edge is left to the on-lane test. Seed-exact tapers (decoration roads) have MetaDrive's
//! right line, tested wherever it lies ([`line_contacts`]). Allocation-free.

use crate::geom::{Obb, Vec2};
use crate::road::{Lane, LaneId, LaneShape, LineType, RoadNetwork, WidthProfile};

/// Half-width of a lane line's body [m] (`LANE_LINE_WIDTH / 4`).
pub const LINE_HALF_WIDTH: f64 = 0.0375;
pub use crate::road::network::{SIDEWALK_GAP, SIDEWALK_WIDTH};
/// Most lanes tested per query; more candidates are ignored [count].
const MAX_CANDIDATES: usize = 32;

/// What the footprint touches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LineContacts {
    /// A solid yellow line (the centre line).
    pub solid_yellow: bool,
    /// A solid white line or a road-edge (`Side`) line.
    pub solid_white: bool,
    /// A broken white or broken yellow line.
    pub broken: bool,
    /// A sidewalk.
    pub sidewalk: bool,
}

impl LineContacts {
    /// Whether a continuous (solid) line or a sidewalk is touched (`on_continuous_line_done`).
    pub fn continuous(&self) -> bool {
        self.solid_yellow || self.solid_white || self.sidewalk
    }
}

/// Whether the convex quadrilateral `q` (in `(s, r)` coordinates) overlaps the box
/// `[s0, s1] × [r0, r1]` (touching counts).
fn quad_overlaps_box(q: &[(f64, f64); 4], s0: f64, s1: f64, r0: f64, r1: f64) -> bool {
    let (mut smin, mut smax, mut rmin, mut rmax) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &(s, r) in q {
        smin = smin.min(s);
        smax = smax.max(s);
        rmin = rmin.min(r);
        rmax = rmax.max(r);
    }
    if smax < s0 || smin > s1 || rmax < r0 || rmin > r1 {
        return false;
    }
    let boxc = [(s0, r0), (s1, r0), (s1, r1), (s0, r1)];
    for i in 0..4 {
        let (a, b) = (q[i], q[(i + 1) % 4]);
        let n = (a.1 - b.1, b.0 - a.0);
        if n.0 == 0.0 && n.1 == 0.0 {
            continue;
        }
        let proj = |p: (f64, f64)| p.0 * n.0 + p.1 * n.1;
        let (mut qa, mut qb) = (f64::INFINITY, f64::NEG_INFINITY);
        for &p in q {
            let v = proj(p);
            qa = qa.min(v);
            qb = qb.max(v);
        }
        let (mut ba, mut bb) = (f64::INFINITY, f64::NEG_INFINITY);
        for &p in &boxc {
            let v = proj(p);
            ba = ba.min(v);
            bb = bb.max(v);
        }
        if qb < ba || bb < qa {
            return false;
        }
    }
    true
}

/// A convex polygon of at most 8 vertices, on the stack.
#[derive(Clone, Copy)]
struct Poly {
    v: [Vec2; 8],
    n: usize,
}

impl Poly {
    fn from_quad(q: &[Vec2; 4]) -> Self {
        let mut v = [Vec2::default(); 8];
        v[..4].copy_from_slice(q);
        Self { v, n: 4 }
    }

    /// The part with `nrm · (p − c) ≥ 0` (Sutherland–Hodgman against one half-plane).
    fn clip(&self, c: Vec2, nrm: Vec2) -> Self {
        let mut out = Self { v: [Vec2::default(); 8], n: 0 };
        for i in 0..self.n {
            let (a, b) = (self.v[i], self.v[(i + 1) % self.n]);
            let (da, db) = (nrm.dot(a - c), nrm.dot(b - c));
            if da >= 0.0 && out.n < 8 {
                out.v[out.n] = a;
                out.n += 1;
            }
            if (da >= 0.0) != (db >= 0.0) && out.n < 8 {
                out.v[out.n] = a + (b - a) * (da / (da - db));
                out.n += 1;
            }
        }
        out
    }

    /// Distance range `[min, max]` [m] from `c` (min 0 if `c` is inside); `None` if empty.
    fn distance_range(&self, c: Vec2) -> Option<(f64, f64)> {
        if self.n == 0 {
            return None;
        }
        let (mut dmin, mut dmax) = (f64::INFINITY, 0.0f64);
        let (mut pos, mut neg) = (false, false);
        for i in 0..self.n {
            let (a, b) = (self.v[i], self.v[(i + 1) % self.n]);
            dmax = dmax.max((a - c).norm());
            let e = b - a;
            let ee = e.dot(e);
            let t = if ee > 0.0 { ((c - a).dot(e) / ee).clamp(0.0, 1.0) } else { 0.0 };
            dmin = dmin.min((a + e * t - c).norm());
            let side = e.cross(c - a);
            pos |= side > 0.0;
            neg |= side < 0.0;
        }
        let inside = self.n >= 3 && !(pos && neg);
        Some((if inside { 0.0 } else { dmin }, dmax))
    }
}

/// Whether the footprint overlaps the band `s ∈ [0, L]`, `r ∈ [r0, r1]` of `lane`; `q` holds
/// the corners in lane coordinates, `corners` in world coordinates.
fn band_hit(lane: &Lane, q: &[(f64, f64); 4], corners: &[Vec2; 4], r0: f64, r1: f64) -> bool {
    match lane.shape {
        LaneShape::Straight { .. } => quad_overlaps_box(q, 0.0, lane.length, r0, r1),
        LaneShape::Circular { center, radius, start_phase, angle, dir } => {
            // The part of the footprint inside the arc's sector (two half-planes through the
            // centre, exact for sweeps ≤ π; longer arcs are split in two halves), then its
            // distance range from the centre.
            let (p0, p1) = (radius + dir * r0, radius + dir * r1);
            let (lo, hi) = if p0 < p1 { (p0, p1) } else { (p1, p0) };
            let poly = Poly::from_quad(corners);
            let sector = |phase: f64, sweep: f64| {
                let t0 = Vec2::from_heading(phase).perp() * dir;
                let t1 = Vec2::from_heading(phase + dir * sweep).perp() * dir;
                poly.clip(center, t0).clip(center, -t1).distance_range(center).is_some_and(|(dmin, dmax)| dmax >= lo && dmin <= hi)
            };
            if angle <= std::f64::consts::PI {
                sector(start_phase, angle)
            } else {
                let half = 0.5 * angle;
                sector(start_phase, half) || sector(start_phase + dir * half, half)
            }
        }
    }
}

/// Contacts of `footprint` (a `length × width` rectangle in world coordinates [m, rad]) with
/// the lines and sidewalk band of one lane, each clipped to the lane's `s ∈ [0, length]`.
pub fn lane_line_contacts(lane: &Lane, footprint: &Obb) -> LineContacts {
    let corners = footprint.corners();
    let mut s_mid = 0.0;
    let mut q = [(0.0, 0.0); 4];
    for (o, c) in q.iter_mut().zip(corners) {
        *o = lane.local_coordinates(c);
        s_mid += o.0 / 4.0;
    }
    let mut out = LineContacts::default();
    if lane.profile != WidthProfile::Constant {
        // Ramp tapers: in crest-sim their centre line starts (or ends) on the main lane's
        // centre line, so their "edges" would cut through the main lane; their outer edge is
        // left to the on-lane test.
        return out;
    }
    let half = 0.5 * lane.width_at(s_mid.clamp(0.0, lane.length));
    for (k, &t) in lane.lines.iter().enumerate() {
        if t == LineType::None {
            continue;
        }
        let r_line = if k == 0 { -half } else { half };
        if !band_hit(lane, &q, &corners, r_line - LINE_HALF_WIDTH, r_line + LINE_HALF_WIDTH) {
            continue;
        }
        match t {
            LineType::SolidYellow => out.solid_yellow = true,
            LineType::SolidWhite | LineType::Side => out.solid_white = true,
            LineType::BrokenWhite | LineType::BrokenYellow => out.broken = true,
            LineType::None => {}
        }
    }
    if lane.lines[1] == LineType::Side {
        let inner = half + SIDEWALK_GAP;
        out.sidewalk = band_hit(lane, &q, &corners, inner, inner + SIDEWALK_WIDTH);
    }
    out
}

/// Contacts of `footprint` with the lines and sidewalks of every lane under its centre or a
/// corner (at most 32 lanes), plus sidewalk surfaces under its centre or a corner.
pub fn line_contacts(net: &RoadNetwork, footprint: &Obb) -> LineContacts {
    let mut ids = [LaneId(0); MAX_CANDIDATES];
    let mut n = 0;
    let corners = footprint.corners();
    for p in std::iter::once(footprint.center).chain(corners) {
        net.for_each_lane_at(p, |id, _, _| {
            if n < MAX_CANDIDATES && !ids[..n].contains(&id) {
                ids[n] = id;
                n += 1;
            }
        });
    }
    let mut out = LineContacts::default();
    for &id in &ids[..n] {
        let c = lane_line_contacts(net.lane(id), footprint);
        out.solid_yellow |= c.solid_yellow;
        out.solid_white |= c.solid_white;
        out.broken |= c.broken;
        out.sidewalk |= c.sidewalk;
    }
    if !out.sidewalk {
        out.sidewalk = std::iter::once(footprint.center).chain(corners).any(|p| net.on_sidewalk(p));
    }
    out.solid_white |=
        net.decoration_lanes().iter().map(|&id| net.lane(id)).any(|l| l.lines[1] != LineType::None && taper_line(l).overlaps(footprint));
    out
}

/// The right line of a seed-exact (MetaDrive) taper, a decoration lane: MetaDrive draws it at
/// `min(w/2, width_at(s) − w/2)`, a straight segment from the left edge at the narrow end to
/// the right edge at the wide end (`ExtendingLane.get_polyline`), wherever the taper points
/// (after a curve it cuts across the main road). A band `2 · LINE_HALF_WIDTH` wide [m].
fn taper_line(lane: &Lane) -> Obb {
    let h = 0.5 * lane.width;
    let (a, b) = match lane.profile {
        WidthProfile::Shrink => (lane.position(0.0, h), lane.position(lane.length, -h)),
        _ => (lane.position(0.0, -h), lane.position(lane.length, h)),
    };
    let d = b - a;
    Obb::new((a + b) * 0.5, d.y.atan2(d.x), d.norm(), 2.0 * LINE_HALF_WIDTH)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::road::{Node, RoadKey};

    const W: f64 = 3.5;

    /// A 3-lane road along +x (lane 2 centred on y = 0), yellow centre line on the left,
    /// `Side` edge on the right, broken lines between.
    fn net() -> RoadNetwork {
        let lanes: Vec<Lane> = (0..3)
            .map(|k| {
                let y = (2 - k) as f64 * W;
                let l = Lane::straight(Vec2::new(0.0, y), Vec2::new(100.0, y), W);
                let left = if k == 0 { LineType::SolidYellow } else { LineType::BrokenWhite };
                let right = if k == 2 { LineType::Side } else { LineType::BrokenWhite };
                l.with_lines(left, right)
            })
            .collect();
        RoadNetwork::from_roads([(RoadKey::new(Node::first(0), Node::first(1)), 0, lanes.as_slice())])
    }

    fn car(x: f64, y: f64, heading: f64) -> Obb {
        Obb::new(Vec2::new(x, y), heading, 4.515, 1.852)
    }

    /// MetaDrive 0.4.3 `ExtendingLane.get_polyline` (component/lane/extension_lane.py): a
    /// taper's right line runs at `min(w/2, width_at(s) − w/2)`, from the narrow end's left edge
    /// to the wide end's right edge. A seed-exact (decoration) taper laid along +x across the
    /// road: a car on that diagonal touches a solid line, one clear of it does not, and the
    /// same taper as an ordinary road (the clone's own maps) is not tested.
    #[test]
    fn seed_exact_taper_line_is_metadrives_diagonal() {
        let taper = Lane::straight(Vec2::new(30.0, 0.0), Vec2::new(60.0, 0.0), W)
            .with_profile(WidthProfile::Extend)
            .with_lines(LineType::None, LineType::SolidWhite);
        let deco = RoadKey::new(Node::decoration(1, b'R', 0, false), Node::decoration(1, b'R', 0, true));
        let with = |key: RoadKey| {
            let n = net();
            let mut roads: Vec<(RoadKey, u16, Vec<Lane>)> =
                n.roads().iter().map(|r| (r.key, r.block, (0..r.lane_count()).map(|k| *n.lane(r.lane_id(k))).collect())).collect();
            roads.push((key, 1, vec![taper]));
            RoadNetwork::from_roads(roads.iter().map(|(k, b, l)| (*k, *b, l.as_slice())))
        };
        // The line: (30, +1.75) to (60, −1.75) (r > 0 is right, −y here); at x = 45 it is at y = 0.
        let on_line = car(45.0, 0.0, 0.0);
        assert!(line_contacts(&with(deco), &on_line).solid_white);
        assert!(!line_contacts(&with(deco), &car(80.0, 0.0, 0.0)).solid_white);
        let own = RoadKey::new(Node::new(1, b'R', 1, 0), Node::new(1, b'R', 1, 1));
        assert!(!line_contacts(&with(own), &on_line).solid_white);
    }

    #[test]
    fn centred_car_touches_nothing() {
        let n = net();
        assert_eq!(line_contacts(&n, &car(50.0, 0.0, 0.0)), LineContacts::default());
        assert_eq!(line_contacts(&n, &car(50.0, W, 0.0)), LineContacts::default());
    }

    #[test]
    fn broken_line_between_lanes() {
        let n = net();
        // Half-width 0.926: the body reaches the broken line at y = 1.75 once y > 0.7865.
        let c = line_contacts(&n, &car(50.0, 0.80, 0.0));
        assert!(c.broken && !c.continuous(), "{c:?}");
        assert!(!line_contacts(&n, &car(50.0, 0.77, 0.0)).broken);
    }

    #[test]
    fn road_edge_and_sidewalk_contacts() {
        let n = net();
        // Right edge line at y = −1.75: body touches at y < −1.75 + 0.0375 + 0.926.
        assert!(line_contacts(&n, &car(50.0, -0.80, 0.0)).solid_white);
        assert!(!line_contacts(&n, &car(50.0, -0.77, 0.0)).solid_white);
        // Sidewalk from y = −1.95 outwards: touched at y < −1.95 + 0.926.
        let c = line_contacts(&n, &car(50.0, -1.05, 0.0));
        assert!(c.solid_white && c.sidewalk);
        assert!(!line_contacts(&n, &car(50.0, -1.0, 0.0)).sidewalk);
    }

    #[test]
    fn centre_line_and_rotated_body() {
        let n = net();
        // Yellow line at y = 8.75 (left of lane 0).
        assert!(line_contacts(&n, &car(50.0, 2.0 * W + 0.80, 0.0)).solid_yellow);
        // Rotated by 30° in the middle of lane 2: the corner reach is 2.2575·sin30 + 0.926·cos30 ≈ 1.93 m > 1.75.
        let c = line_contacts(&n, &car(50.0, 0.0, 30f64.to_radians()));
        assert!(c.solid_white && c.broken);
        // Off the end of the road the band ends too.
        assert!(!line_contacts(&n, &car(103.0, -0.80, 0.0)).solid_white);
    }

    #[test]
    fn arc_lane_contacts() {
        // Right turn of radius 30 (centre line); right line at radius 30 − 1.75.
        let l = Lane::arc_from(Vec2::new(0.0, 0.0), 0.0, 30.0, 1.5, true, W).with_lines(LineType::SolidYellow, LineType::Side);
        let p = l.position(10.0, 0.8);
        let h = l.heading_at(10.0);
        assert!(lane_line_contacts(&l, &car(p.x, p.y, h)).solid_white);
        let p = l.position(10.0, 0.7);
        assert!(!lane_line_contacts(&l, &car(p.x, p.y, h)).solid_white);
        let p = l.position(10.0, -0.8);
        assert!(lane_line_contacts(&l, &car(p.x, p.y, h)).solid_yellow);
        // On a right turn the right side's closest point is its edge midpoint, not a corner
        // (sagitta ≈ 0.09 m): touched at r = 0.79 although no corner reaches the band.
        let p = l.position(10.0, 0.79);
        assert!(lane_line_contacts(&l, &car(p.x, p.y, h)).solid_white);
    }

    #[test]
    fn arc_band_ends_at_the_arc() {
        // A right turn starting at x = 0; a car wholly before it (x < 0), offset to the right,
        // does not touch the arc's right line even though its radius range would.
        let l = Lane::arc_from(Vec2::new(0.0, 0.0), 0.0, 10.0, 1.0, true, W).with_lines(LineType::None, LineType::Side);
        assert!(!lane_line_contacts(&l, &car(-2.6, -1.2, 0.3)).solid_white);
        let p = l.position(3.0, 0.9);
        assert!(lane_line_contacts(&l, &car(p.x, p.y, l.heading_at(3.0))).solid_white);
    }

    #[test]
    fn long_arc_band_is_split_not_a_full_circle() {
        // A 270° left turn (radius 20) from phase 0: its right (outer) edge at radius 21.75
        // exists for phases 0..270°, not in the 90° gap before its start.
        let l =
            Lane::circular(Vec2::new(0.0, 0.0), 20.0, 0.0, 1.5 * std::f64::consts::PI, false, W).with_lines(LineType::None, LineType::Side);
        let on_edge = |phase: f64| {
            let p = Vec2::from_heading(phase) * 21.5;
            lane_line_contacts(&l, &car(p.x, p.y, phase + std::f64::consts::FRAC_PI_2)).solid_white
        };
        assert!(on_edge(200f64.to_radians()) && on_edge(100f64.to_radians()));
        assert!(!on_edge(315f64.to_radians()));
    }

    #[test]
    fn sat_quad_box() {
        let q = [(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (0.0, 1.0)];
        assert!(quad_overlaps_box(&q, 1.0, 3.0, 0.5, 2.0));
        assert!(!quad_overlaps_box(&q, 2.1, 3.0, 0.0, 1.0));
        // A diamond whose bounding box overlaps the box but whose edges do not.
        let d = [(1.0, 0.0), (2.0, 1.0), (1.0, 2.0), (0.0, 1.0)];
        assert!(!quad_overlaps_box(&d, 1.8, 3.0, 1.8, 3.0));
        assert!(quad_overlaps_box(&d, 1.4, 3.0, 1.4, 3.0));
    }
}
