//! The static road geometry seen by MetaDrive's `SideDetector` / `LaneLineDetector`
//! (docs/metadrive-task.md#side-and-lane-line-detectors, #events-and-termination), and a ray caster
//! over it.
//!
//! Built once per map from the lanes' painted lines ([`LineType`]):
//!
//! ```text
//!   lane line  = thin box along the lane at lateral ±w/2, half-width 0.0375 m
//!                (two parallel curves at ±w/2 ∓ 0.0375 here), s in [0, L];
//!                solid yellow / solid white / side -> Continuous, broken -> Broken
//!                (dashes of 1.5 m every 3 m: STRIPE_LENGTH), none -> nothing
//!   sidewalk   = beyond a Side line: lateral w/2+0.2 .. w/2+2.2, s in [0, L]: two long
//!                edges and two end caps -> Sidewalk
//! ```
//!
//! Each road contributes lane 0's left line and every lane's right line, so shared lines
//! between neighbouring lanes are not duplicated. Arcs are exact circles (MetaDrive uses 4 m
//! chords; the sagitta is < 0.08 m for PG radii). Heights are ignored (2-D).

use crate::geom::{Aabb, Vec2, wrap_angle};
use crate::road::network::{SIDEWALK_GAP, SIDEWALK_WIDTH};
use crate::road::{Lane, LaneShape, LineType, RoadNetwork};
use std::f64::consts::TAU;

/// Half of a lane line's box width [m] (`LANE_LINE_WIDTH / 4`,
/// docs/metadrive-task.md#events-and-termination).
pub const LANE_LINE_HALF_WIDTH: f64 = 0.0375;
/// Length of one broken-line dash [m]; dashes repeat every `2 * STRIPE_LENGTH`
/// (`DrivableAreaProperty.STRIPE_LENGTH`, read in md-0.2.x constants).
pub const STRIPE_LENGTH: f64 = 1.5;

/// What a piece of road geometry is, for detector masks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LineKind {
    /// Solid white / solid yellow / road-edge line (`CollisionGroup.ContinuousLaneLine`).
    Continuous,
    /// Broken line dash (`CollisionGroup.BrokenLaneLine`).
    Broken,
    /// Sidewalk edge (`CollisionGroup.Sidewalk`).
    Sidewalk,
}

impl LineKind {
    const fn bit(self) -> u8 {
        match self {
            Self::Continuous => 1,
            Self::Broken => 2,
            Self::Sidewalk => 4,
        }
    }
}

#[derive(Debug, Clone, Copy)]
enum Shape {
    /// Segment from `a` to `b`.
    Seg { a: Vec2, b: Vec2 },
    /// Arc of radius `rho` around `c`, from polar angle `phi0`, sweeping `angle` in direction `dir`.
    Arc { c: Vec2, rho: f64, phi0: f64, dir: f64, angle: f64 },
}

#[derive(Debug, Clone, Copy)]
struct Prim {
    shape: Shape,
    kind: LineKind,
    /// Lane length [m] for the dash pattern (used only by `Broken`).
    length: f64,
    bbox: Aabb,
}

/// The detectable static geometry of a road network. Build once per map.
#[derive(Debug, Clone, Default)]
pub struct RoadLines {
    prims: Vec<Prim>,
}

impl RoadLines {
    /// Collects lane lines and sidewalk edges of every lane of `net`.
    pub fn new(net: &RoadNetwork) -> Self {
        let mut out = Self::default();
        for road in net.roads() {
            for k in 0..road.lane_count() {
                let lane = net.lane(road.lane_id(k));
                if k == 0 {
                    out.add_line(lane, lane.lines[0], -1.0);
                }
                out.add_line(lane, lane.lines[1], 1.0);
                if lane.lines[1] == LineType::Side {
                    out.add_sidewalk(lane);
                }
            }
        }
        out
    }

    /// Number of primitives (segments and arcs).
    pub fn len(&self) -> usize {
        self.prims.len()
    }

    /// Whether there is no geometry.
    pub fn is_empty(&self) -> bool {
        self.prims.is_empty()
    }

    fn add_line(&mut self, lane: &Lane, ty: LineType, side: f64) {
        let kind = match ty {
            LineType::None => return,
            LineType::BrokenWhite | LineType::BrokenYellow => LineKind::Broken,
            LineType::SolidWhite | LineType::SolidYellow | LineType::Side => LineKind::Continuous,
        };
        for e in [-LANE_LINE_HALF_WIDTH, LANE_LINE_HALF_WIDTH] {
            self.add_curve(lane, kind, |s| side * lane.width_at(s) / 2.0 + e);
        }
    }

    fn add_sidewalk(&mut self, lane: &Lane) {
        let inner = |s: f64| lane.width_at(s) / 2.0 + SIDEWALK_GAP;
        self.add_curve(lane, LineKind::Sidewalk, inner);
        self.add_curve(lane, LineKind::Sidewalk, |s| inner(s) + SIDEWALK_WIDTH);
        for s in [0.0, lane.length] {
            let (a, b) = (lane.position(s, inner(s)), lane.position(s, inner(s) + SIDEWALK_WIDTH));
            self.push(Shape::Seg { a, b }, LineKind::Sidewalk, 0.0);
        }
    }

    /// The curve at lateral `lat(s)` [m] along `lane` (linear in s for straight lanes,
    /// constant for arcs, where width profiles do not occur).
    fn add_curve(&mut self, lane: &Lane, kind: LineKind, lat: impl Fn(f64) -> f64) {
        match lane.shape {
            LaneShape::Straight { .. } => {
                let a = lane.position(0.0, lat(0.0));
                let b = lane.position(lane.length, lat(lane.length));
                self.push(Shape::Seg { a, b }, kind, lane.length);
            }
            LaneShape::Circular { center, radius, start_phase, angle, dir } => {
                let rho = radius + lat(0.0) * dir;
                if rho > 0.0 {
                    self.push(Shape::Arc { c: center, rho, phi0: start_phase, dir, angle }, kind, lane.length);
                }
            }
        }
    }

    fn push(&mut self, shape: Shape, kind: LineKind, length: f64) {
        let bbox = match shape {
            Shape::Seg { a, b } => {
                let mut x = Aabb::EMPTY;
                x.include(a);
                x.include(b);
                x
            }
            Shape::Arc { c, rho, phi0, dir, angle } => Lane::circular(c, rho, phi0, angle, dir < 0.0, 0.0).aabb(1e-9),
        };
        self.prims.push(Prim { shape, kind, length, bbox });
    }
}

/// Nearest hit `t` in `[0, max]` of ray `o + t*d` (`d` unit) on `p`.
#[inline]
fn hit(p: &Prim, o: Vec2, d: Vec2, max: f64) -> Option<f64> {
    match p.shape {
        Shape::Seg { a, b } => {
            let e = b - a;
            let den = d.cross(e);
            if den.abs() < 1e-12 {
                return None;
            }
            let w = a - o;
            let t = w.cross(e) / den;
            let u = w.cross(d) / den;
            if !(0.0..=max).contains(&t) || !(0.0..=1.0).contains(&u) {
                return None;
            }
            (p.kind != LineKind::Broken || on_dash(u * p.length, p.length)).then_some(t)
        }
        Shape::Arc { c, rho, phi0, dir, angle } => {
            let m = o - c;
            let bq = m.dot(d);
            let disc = bq * bq - (m.dot(m) - rho * rho);
            if disc < 0.0 {
                return None;
            }
            let sq = disc.sqrt();
            for t in [-bq - sq, -bq + sq] {
                if !(0.0..=max).contains(&t) {
                    continue;
                }
                let q = m + d * t;
                let u = (dir * (q.y.atan2(q.x) - phi0)).rem_euclid(TAU);
                if u <= angle && (p.kind != LineKind::Broken || on_dash(u / angle * p.length, p.length)) {
                    return Some(t);
                }
            }
            None
        }
    }
}

/// Whether longitudinal `s` [m] lies on a dash of a broken line of length `len` [m]:
/// dashes `[2kS, 2kS + S]` for `k < floor(len / 2S)`.
#[inline]
fn on_dash(s: f64, len: f64) -> bool {
    let period = 2.0 * STRIPE_LENGTH;
    let k = (s / period).floor();
    k >= 0.0 && k < (len / period).floor() && s - k * period <= STRIPE_LENGTH
}

/// Parameters of a [`crate::sensors::SideDetector`] / [`crate::sensors::LaneLineDetector`]
/// (MetaDrive `vehicle_config["side_detector"]` / `["lane_line_detector"]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectorConfig {
    /// Number of rays (MetaDrive default 0 = disabled).
    pub num_lasers: usize,
    /// Range [m] (side detector 50, lane-line detector 20).
    pub distance: f64,
    /// Angle of ray 0 relative to the heading [rad] (pi/2 for both detectors: ray 0 points left).
    pub start_phase_offset: f64,
}

/// Generic ray caster over [`RoadLines`] with a mask of [`LineKind`]s (MetaDrive
/// `DistanceDetector`). Per primitive, only the rays inside its angular span (bounding circle)
/// are cast. Scans reuse internal buffers (no allocation once warm).
#[derive(Debug, Clone)]
pub struct DistanceDetector {
    cfg: DetectorConfig,
    mask: u8,
    rays: Vec<(f64, f64)>,
    step: f64,
    best: Vec<f64>,
}

impl DistanceDetector {
    /// A detector seeing the kinds in `kinds`.
    pub fn new(cfg: DetectorConfig, kinds: &[LineKind]) -> Self {
        let n = cfg.num_lasers;
        Self {
            rays: super::ray_table(n, cfg.start_phase_offset),
            step: if n > 0 { TAU / n as f64 } else { 0.0 },
            mask: kinds.iter().fold(0, |m, k| m | k.bit()),
            cfg,
            best: vec![0.0; n],
        }
    }

    /// Its configuration.
    pub fn config(&self) -> &DetectorConfig {
        &self.cfg
    }

    /// Number of rays = number of values a scan writes (0 = disabled).
    pub fn num_lasers(&self) -> usize {
        self.rays.len()
    }

    /// Whether the detector is enabled (MetaDrive `available`: `num_lasers > 0 and distance > 0`).
    pub fn available(&self) -> bool {
        !self.rays.is_empty() && self.cfg.distance > 0.0
    }

    /// Scans from `origin` [m] with heading `heading` [rad] and writes
    /// `min(out.len(), num_lasers)` values hit distance / range (1.0 = no hit) into `out`.
    pub fn scan(&mut self, lines: &RoadLines, origin: Vec2, heading: f64, out: &mut [f32]) {
        let range = self.cfg.distance;
        let Some(out) = super::begin_scan(out, self.rays.len(), range, origin, heading) else { return };
        let n = out.len();
        let reach = Aabb { min: origin, max: origin }.expand(range);
        let best = &mut self.best[..n];
        best.fill(range);
        let (hs, hc) = heading.sin_cos();
        let total = self.rays.len() as i64;
        for p in &lines.prims {
            if p.kind.bit() & self.mask == 0 || !p.bbox.overlaps(&reach) {
                continue;
            }
            let mut cast = |i: usize| {
                let (c, s) = self.rays[i];
                let d = Vec2::new(hc * c - hs * s, hs * c + hc * s);
                if let Some(t) = hit(p, origin, d, best[i]) {
                    best[i] = t;
                }
            };
            // Bounding circle of the primitive's box: only rays within its angular span.
            let center = (p.bbox.min + p.bbox.max) * 0.5;
            let radius = (p.bbox.max - p.bbox.min).norm() * 0.5;
            let v = center - origin;
            let dist = v.norm();
            if dist - radius > range {
                continue;
            }
            if dist <= radius {
                (0..n).for_each(&mut cast);
                continue;
            }
            let bearing = wrap_angle(v.y.atan2(v.x) - heading - self.cfg.start_phase_offset);
            super::for_rays_in_cone(bearing, (radius / dist).asin(), self.step, total, n, &mut cast);
        }
        for (o, &b) in out.iter_mut().zip(best.iter()) {
            *o = (b / range) as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::road::{MapConfig, generate};

    /// The angular-span pruning gives the same result as casting every ray at every primitive.
    #[test]
    fn pruned_scan_matches_brute_force() {
        let map = generate(1000, &MapConfig::default()).unwrap();
        let lines = RoadLines::new(&map.network);
        let kinds = [LineKind::Continuous, LineKind::Broken, LineKind::Sidewalk];
        let cfg = DetectorConfig { num_lasers: 90, distance: 40.0, start_phase_offset: 0.7 };
        let mut det = DistanceDetector::new(cfg, &kinds);
        let mut out = vec![0f32; 90];
        for lane in map.network.lanes().iter().step_by(7) {
            for (s, r) in [(0.3, 0.0), (0.5, 1.0), (0.9, -2.5)] {
                let p = lane.position(lane.length * s, r);
                let h = lane.heading_at(lane.length * s) + r;
                det.scan(&lines, p, h, &mut out);
                for (i, &v) in out.iter().enumerate() {
                    let d = Vec2::from_heading(h + 0.7 + i as f64 * TAU / 90.0);
                    let t = lines.prims.iter().filter_map(|q| hit(q, p, d, 40.0)).fold(40.0, f64::min);
                    assert!(((v as f64) - t / 40.0).abs() < 1e-6, "ray {i}: {v} vs {}", t / 40.0);
                }
            }
        }
    }
}
