//! Lane geometry: straight and circular lanes with MetaDrive's local-coordinate conventions.
//!
//! Every lane is a centre line parametrised by the longitudinal coordinate `s` [m]
//! (0 at the lane start, `length` at its end) and the lateral coordinate `r` [m],
//! **positive to the right** of the driving direction (md-0.4.x convention):
//!
//! ```text
//!            left line  (lines[0], r = -w/2)
//!   start ---------------------------------------> end     s ->
//!            right line (lines[1], r = +w/2)               r: + is right
//! ```
//!
//! * straight: `position(s, r) = start + s*u + r*n_right`, with `u` the unit direction and
//!   `n_right = (u.y, -u.x)`.
//! * circular: `dir = -1` if clockwise else `+1`; `phi = phi0 + dir*s/R`;
//!   `position(s, r) = center + (R + r*dir) * (cos phi, sin phi)`; heading `phi + dir*pi/2`;
//!   `length = R*angle`. The inverse wraps `phi - phi0` into [-pi, pi) as MetaDrive does, so
//!   points "behind" an arc get a negative `s`.

use crate::geom::{Aabb, Vec2, wrap_angle};
use std::f64::consts::FRAC_PI_2;

/// The kind of painted line on one side of a lane (MetaDrive's `PGLineType` + colour).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LineType {
    /// No line (junction interiors).
    None,
    /// Broken white line between same-direction lanes.
    BrokenWhite,
    /// Broken yellow line (the centre line crossing a T-junction's missing arm).
    BrokenYellow,
    /// Solid white line (ramps).
    SolidWhite,
    /// Solid yellow centre line between the two directions.
    SolidYellow,
    /// Solid white road edge with a sidewalk beyond it.
    Side,
}

impl LineType {
    /// Whether crossing this line is a violation (solid white, solid yellow or road edge).
    pub fn is_solid(self) -> bool {
        matches!(self, Self::SolidWhite | Self::SolidYellow | Self::Side)
    }
    /// Whether the line is yellow.
    pub fn is_yellow(self) -> bool {
        matches!(self, Self::BrokenYellow | Self::SolidYellow)
    }
}

/// How a lane's width varies along it (MetaDrive's `ExtendingLane`, used only by ramps).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WidthProfile {
    /// Constant width.
    Constant,
    /// Width grows linearly from 0 at the start to `width` at the end.
    Extend,
    /// Width shrinks linearly from `width` at the start to 0 at the end.
    Shrink,
}

/// Geometry of a lane centre line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LaneShape {
    /// A straight segment.
    Straight {
        /// Start point [m].
        start: Vec2,
        /// End point [m].
        end: Vec2,
        /// Unit direction from start to end.
        dir: Vec2,
        /// Heading of `dir` [rad].
        heading: f64,
    },
    /// A circular arc.
    Circular {
        /// Centre of the circle [m].
        center: Vec2,
        /// Radius of the centre line [m].
        radius: f64,
        /// Polar angle of the start point around `center` [rad].
        start_phase: f64,
        /// Swept angle, always > 0 [rad].
        angle: f64,
        /// +1 for counter-clockwise (left turn), -1 for clockwise (right turn).
        dir: f64,
    },
}

/// Default lane speed limit when none is set [km/h] (MetaDrive: effectively unlimited).
pub const NO_SPEED_LIMIT_KMH: f64 = 1000.0;

/// One lane: centre-line geometry, width, painted lines and speed limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lane {
    /// Centre-line geometry.
    pub shape: LaneShape,
    /// Length of the centre line [m].
    pub length: f64,
    /// Nominal width [m] (see [`Lane::width_at`] for ramps' varying width).
    pub width: f64,
    /// Width variation along the lane.
    pub profile: WidthProfile,
    /// Painted lines: `[left, right]` with respect to the driving direction.
    pub lines: [LineType; 2],
    /// Speed limit [km/h] (informational; MetaDrive's IDM does not read it).
    pub speed_limit_kmh: f64,
}

impl Lane {
    /// A straight lane from `start` to `end` [m] of width `width` [m], broken lines both sides.
    pub fn straight(start: Vec2, end: Vec2, width: f64) -> Self {
        let d = end - start;
        let length = d.norm();
        let dir = if length > 0.0 { d * (1.0 / length) } else { Vec2::new(1.0, 0.0) };
        Self {
            shape: LaneShape::Straight { start, end, dir, heading: dir.angle() },
            length,
            width,
            profile: WidthProfile::Constant,
            lines: [LineType::BrokenWhite; 2],
            speed_limit_kmh: NO_SPEED_LIMIT_KMH,
        }
    }

    /// MetaDrive's `StraightLane(start, end, width)` to the last bit: length
    /// `sqrt(dx² + dy²)` and direction `(end − start) / length` (where [`Lane::straight`]
    /// takes `hypot` and a reciprocal). Seed-exact ramps need it: a nominally 20 m connector
    /// is 19.99999999999998 m or 20.000000000000004 m in MetaDrive, one traffic slot or two.
    pub fn straight_metadrive(start: Vec2, end: Vec2, width: f64) -> Self {
        let d = end - start;
        let length = (d.x * d.x + d.y * d.y).sqrt();
        let dir = Vec2::new(d.x / length, d.y / length);
        Self { shape: LaneShape::Straight { start, end, dir, heading: dir.angle() }, length, ..Self::straight(start, end, width) }
    }

    /// A straight lane's start and end points as given to its constructor (MetaDrive's
    /// `lane.start`, `lane.end`; [`Lane::end`] is `position(length, 0)` instead).
    pub fn straight_ends(&self) -> Option<(Vec2, Vec2)> {
        match self.shape {
            LaneShape::Straight { start, end, .. } => Some((start, end)),
            LaneShape::Circular { .. } => None,
        }
    }

    /// A straight lane's unit direction as stored (MetaDrive's `lane.direction`).
    pub fn straight_direction(&self) -> Option<Vec2> {
        match self.shape {
            LaneShape::Straight { dir, .. } => Some(dir),
            LaneShape::Circular { .. } => None,
        }
    }

    /// MetaDrive's `CircularLane(center, radius, start_phase, angle, clockwise)` to the last
    /// bit: `start_phase` wrapped to (−π, π] by numpy's floor modulo (`wrap_to_pi`), and the
    /// length `|radius · (end_phase − start_phase)|` (where [`Lane::circular`] takes
    /// `radius · angle`).
    pub fn circular_metadrive(center: Vec2, radius: f64, start_phase: f64, angle: f64, clockwise: bool, width: f64) -> Self {
        let mut start_phase = start_phase.rem_euclid(2.0 * std::f64::consts::PI);
        if start_phase > std::f64::consts::PI {
            start_phase -= 2.0 * std::f64::consts::PI;
        }
        let mut out = Self::circular(center, radius, start_phase, angle, clockwise, width);
        out.length = (radius * (Self::end_phase(start_phase, angle, clockwise) - start_phase)).abs();
        out
    }

    fn end_phase(start_phase: f64, angle: f64, clockwise: bool) -> f64 {
        start_phase + if clockwise { -angle } else { angle }
    }

    /// MetaDrive's `ExtendStraightLane(self, extra)`: a straight lane from this straight
    /// lane's stored end to `position(length + extra, 0)`, built by
    /// [`Lane::straight_metadrive`]; a circular lane is extended by [`Lane::extend_straight`].
    pub fn extend_straight_metadrive(&self, extra: f64) -> Self {
        let Some((_, end)) = self.straight_ends() else { return self.extend_straight(extra) };
        let mut out = Self::straight_metadrive(end, self.position(self.length + extra, 0.0), self.width);
        out.lines = self.lines;
        out.speed_limit_kmh = self.speed_limit_kmh;
        out
    }

    /// One neighbour step of MetaDrive's `CreateRoadFrom`, `lateral` [m] to the right: a
    /// straight lane gets start and end `position(0 | length, lateral)` and keeps its length
    /// and direction (MetaDrive copies the lane and does not recompute them); a circular lane
    /// gets radius `radius + lateral·dir` and its length recomputed.
    pub fn side_metadrive(&self, lateral: f64) -> Self {
        let mut out = *self;
        match self.shape {
            LaneShape::Straight { dir, heading, .. } => {
                let (start, end) = (self.position(0.0, lateral), self.position(self.length, lateral));
                out.shape = LaneShape::Straight { start, end, dir, heading };
            }
            LaneShape::Circular { center, radius, start_phase, angle, dir } => {
                let radius = radius + lateral * dir;
                out.shape = LaneShape::Circular { center, radius, start_phase, angle, dir };
                out.length = (radius * (Self::end_phase(start_phase, angle, dir < 0.0) - start_phase)).abs();
            }
        }
        out
    }

    /// A circular lane around `center` [m] of radius `radius` [m], starting at polar angle
    /// `start_phase` [rad] and sweeping `angle` [rad] (> 0), clockwise or not.
    pub fn circular(center: Vec2, radius: f64, start_phase: f64, angle: f64, clockwise: bool, width: f64) -> Self {
        debug_assert!(angle > 0.0 && radius > 0.0);
        Self {
            shape: LaneShape::Circular { center, radius, start_phase, angle, dir: if clockwise { -1.0 } else { 1.0 } },
            length: radius * angle,
            width,
            profile: WidthProfile::Constant,
            lines: [LineType::BrokenWhite; 2],
            speed_limit_kmh: NO_SPEED_LIMIT_KMH,
        }
    }

    /// An arc tangent to heading `heading` [rad] at point `start` [m], of radius `radius` [m]
    /// and swept angle `angle` [rad]; `clockwise` = right turn (centre on the right).
    pub fn arc_from(start: Vec2, heading: f64, radius: f64, angle: f64, clockwise: bool, width: f64) -> Self {
        let n_right = Vec2::new(heading.sin(), -heading.cos());
        let (center, phase) =
            if clockwise { (start + n_right * radius, (-n_right).angle()) } else { (start - n_right * radius, n_right.angle()) };
        Self::circular(center, radius, phase, angle, clockwise, width)
    }

    /// A straight lane of `length` [m] starting at `start` [m] with heading `heading` [rad].
    pub fn straight_from(start: Vec2, heading: f64, length: f64, width: f64) -> Self {
        Self::straight(start, start + Vec2::from_heading(heading) * length, width)
    }

    /// Same lane with new painted lines `[left, right]`.
    pub fn with_lines(mut self, left: LineType, right: LineType) -> Self {
        self.lines = [left, right];
        self
    }

    /// Same lane with a speed limit [km/h].
    pub fn with_speed_limit(mut self, kmh: f64) -> Self {
        self.speed_limit_kmh = kmh;
        self
    }

    /// Same lane with a width profile.
    pub fn with_profile(mut self, profile: WidthProfile) -> Self {
        self.profile = profile;
        self
    }

    /// World position [m] of the point at longitudinal `s` [m] and lateral `r` [m] (+ right).
    #[inline]
    pub fn position(&self, s: f64, r: f64) -> Vec2 {
        match self.shape {
            LaneShape::Straight { start, dir, .. } => Vec2::new(start.x + s * dir.x + r * dir.y, start.y + s * dir.y - r * dir.x),
            LaneShape::Circular { center, radius, start_phase, dir, .. } => {
                let phi = start_phase + dir * s / radius;
                let (sn, cs) = phi.sin_cos();
                let rr = radius + r * dir;
                Vec2::new(center.x + rr * cs, center.y + rr * sn)
            }
        }
    }

    /// Local coordinates `(s, r)` [m] of world point `p` [m]: longitudinal from the start and
    /// lateral, positive to the right. Inverse of [`Lane::position`] near the lane.
    #[inline]
    pub fn local_coordinates(&self, p: Vec2) -> (f64, f64) {
        match self.shape {
            LaneShape::Straight { start, dir, .. } => {
                let dx = p.x - start.x;
                let dy = p.y - start.y;
                (dx * dir.x + dy * dir.y, dx * dir.y - dy * dir.x)
            }
            LaneShape::Circular { center, radius, start_phase, dir, .. } => {
                let dx = p.x - center.x;
                let dy = p.y - center.y;
                let dphi = wrap_angle(dy.atan2(dx) - start_phase);
                let rho = dx.hypot(dy);
                (dir * dphi * radius, dir * (rho - radius))
            }
        }
    }

    /// Heading of the lane [rad] at longitudinal `s` [m].
    #[inline]
    pub fn heading_at(&self, s: f64) -> f64 {
        match self.shape {
            LaneShape::Straight { heading, .. } => heading,
            LaneShape::Circular { radius, start_phase, dir, .. } => start_phase + dir * s / radius + dir * FRAC_PI_2,
        }
    }

    /// Width [m] at longitudinal `s` [m].
    #[inline]
    pub fn width_at(&self, s: f64) -> f64 {
        match self.profile {
            WidthProfile::Constant => self.width,
            WidthProfile::Extend => (s / self.length) * self.width,
            WidthProfile::Shrink => self.width - (s / self.length) * self.width,
        }
    }

    /// Start point of the centre line [m].
    pub fn start(&self) -> Vec2 {
        self.position(0.0, 0.0)
    }

    /// End point of the centre line [m].
    pub fn end(&self) -> Vec2 {
        self.position(self.length, 0.0)
    }

    /// Heading at the end [rad].
    pub fn end_heading(&self) -> f64 {
        self.heading_at(self.length)
    }

    /// Whether the point with local coordinates `(s, r)` [m] is on the lane surface:
    /// `|r| <= width_at(s)/2` and `0 <= s <= length` (MetaDrive's `point_on_lane`).
    #[inline]
    pub fn contains_local(&self, s: f64, r: f64) -> bool {
        (0.0..=self.length).contains(&s) && r.abs() <= self.width_at(s) * 0.5
    }

    /// Whether world point `p` [m] is on the lane surface (see [`Lane::contains_local`]).
    #[inline]
    pub fn contains(&self, p: Vec2) -> bool {
        let (s, r) = self.local_coordinates(p);
        self.contains_local(s, r)
    }

    /// MetaDrive's lane distance [m]: `|r| + max(s - length, 0) + max(-s, 0)`.
    /// It is never smaller than the Euclidean distance to the centre line.
    #[inline]
    pub fn distance(&self, p: Vec2) -> f64 {
        let (s, r) = self.local_coordinates(p);
        r.abs() + (s - self.length).max(0.0) + (-s).max(0.0)
    }

    /// The parallel lane shifted by `lateral` [m] (+ right), same direction, lines and width.
    /// Straight: both end points move; circular: the radius becomes `R + lateral*dir`.
    pub fn offset(&self, lateral: f64) -> Self {
        let mut out = *self;
        match self.shape {
            LaneShape::Straight { start, end, dir, heading } => {
                let n = Vec2::new(dir.y, -dir.x) * lateral;
                out.shape = LaneShape::Straight { start: start + n, end: end + n, dir, heading };
            }
            LaneShape::Circular { center, radius, start_phase, angle, dir } => {
                let radius = radius + lateral * dir;
                out.shape = LaneShape::Circular { center, radius, start_phase, angle, dir };
                out.length = radius * angle;
            }
        }
        out
    }

    /// The lane at lateral offset `lateral` [m] running the opposite way (same lines/width).
    /// Used to build the negative road of a two-way road.
    pub fn reversed_at(&self, lateral: f64) -> Self {
        let mut out = *self;
        match self.shape {
            LaneShape::Straight { .. } => {
                let a = self.position(self.length, lateral);
                let b = self.position(0.0, lateral);
                out.shape = Self::straight(a, b, self.width).shape;
            }
            LaneShape::Circular { center, radius, start_phase, angle, dir } => {
                let radius = radius + lateral * dir;
                out.shape = LaneShape::Circular { center, radius, start_phase: start_phase + dir * angle, angle, dir: -dir };
                out.length = radius * angle;
            }
        }
        out
    }

    /// MetaDrive's `CreateAdverseRoad` reference lane: [`Lane::reversed_at`] built with
    /// [`Lane::straight_metadrive`] / [`Lane::circular_metadrive`].
    pub fn reversed_metadrive(&self, lateral: f64) -> Self {
        let mut out = match self.shape {
            LaneShape::Straight { .. } => {
                Self::straight_metadrive(self.position(self.length, lateral), self.position(0.0, lateral), self.width)
            }
            LaneShape::Circular { center, radius, start_phase, angle, dir } => {
                Self::circular_metadrive(center, radius + lateral * dir, start_phase + dir * angle, angle, dir > 0.0, self.width)
            }
        };
        (out.profile, out.lines, out.speed_limit_kmh) = (self.profile, self.lines, self.speed_limit_kmh);
        out
    }

    /// The straight continuation of a straight lane: starts at this lane's end, same heading,
    /// `length` [m] long (MetaDrive's `ExtendStraightLane`).
    pub fn extend_straight(&self, length: f64) -> Self {
        let mut out = Self::straight_from(self.end(), self.end_heading(), length, self.width);
        out.lines = self.lines;
        out.speed_limit_kmh = self.speed_limit_kmh;
        out
    }

    /// Whether the lane is straight.
    pub fn is_straight(&self) -> bool {
        matches!(self.shape, LaneShape::Straight { .. })
    }

    /// For an arc: `(radius [m], swept angle [rad], clockwise)`; `None` for straight lanes.
    pub fn arc(&self) -> Option<(f64, f64, bool)> {
        match self.shape {
            LaneShape::Straight { .. } => None,
            LaneShape::Circular { radius, angle, dir, .. } => Some((radius, angle, dir < 0.0)),
        }
    }

    /// For an arc: its start phase [rad] (polar angle of the start around the centre).
    pub fn arc_start_phase(&self) -> Option<f64> {
        match self.shape {
            LaneShape::Straight { .. } => None,
            LaneShape::Circular { start_phase, .. } => Some(start_phase),
        }
    }

    /// Axis-aligned box [m] containing every point within `margin` [m] of the centre line.
    pub fn aabb(&self, margin: f64) -> Aabb {
        let mut b = Aabb::EMPTY;
        match self.shape {
            LaneShape::Straight { start, end, .. } => {
                b.include(start);
                b.include(end);
            }
            LaneShape::Circular { center, radius, start_phase, angle, dir } => {
                b.include(self.start());
                b.include(self.end());
                // Axis extremes crossed by the arc: phases k*pi/2 inside the swept range.
                // Phases taken modulo 2π first: a huge phase would make `k += 1` a no-op.
                let lo = (if dir > 0.0 { start_phase } else { start_phase - angle }).rem_euclid(std::f64::consts::TAU);
                let hi = lo + angle.min(std::f64::consts::TAU);
                let mut k = (lo / FRAC_PI_2).ceil();
                while k * FRAC_PI_2 <= hi {
                    let phi = k * FRAC_PI_2;
                    b.include(center + Vec2::new(phi.cos(), phi.sin()) * radius);
                    k += 1.0;
                }
            }
        }
        b.expand(margin)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn straight_conventions() {
        let l = Lane::straight(Vec2::new(0.0, 0.0), Vec2::new(10.0, 0.0), 3.5);
        assert!(close(l.length, 10.0));
        // +r is to the right (-y when heading +x).
        let p = l.position(4.0, 1.0);
        assert!(close(p.x, 4.0) && close(p.y, -1.0));
        let (s, r) = l.local_coordinates(Vec2::new(3.0, 2.0));
        assert!(close(s, 3.0) && close(r, -2.0));
        assert!(l.contains(Vec2::new(5.0, 1.7)) && !l.contains(Vec2::new(5.0, 1.8)));
        assert!(!l.contains(Vec2::new(-0.1, 0.0)));
        assert!(close(l.distance(Vec2::new(12.0, 1.0)), 3.0));
    }

    #[test]
    fn circular_left_turn_known_values() {
        // Counter-clockwise quarter circle of radius 10 around the origin, starting at (10, 0).
        let l = Lane::circular(Vec2::new(0.0, 0.0), 10.0, 0.0, FRAC_PI_2, false, 3.5);
        assert!(close(l.length, 10.0 * FRAC_PI_2));
        let e = l.end();
        assert!(close(e.x, 0.0) && close(e.y, 10.0));
        assert!(close(l.heading_at(0.0), FRAC_PI_2));
        assert!(close(l.end_heading(), PI));
        // Right of a left turn is away from the centre.
        let p = l.position(0.0, 2.0);
        assert!(close(p.x, 12.0) && close(p.y, 0.0));
        let (s, r) = l.local_coordinates(Vec2::new(0.0, 8.0));
        assert!(close(s, l.length) && close(r, -2.0));
    }

    #[test]
    fn circular_right_turn_known_values() {
        // Heading +x at the origin, right turn of radius 20: centre at (0, -20).
        let l = Lane::arc_from(Vec2::new(0.0, 0.0), 0.0, 20.0, FRAC_PI_2, true, 3.5);
        let LaneShape::Circular { center, .. } = l.shape else { panic!() };
        assert!(close(center.x, 0.0) && close(center.y, -20.0));
        assert!(close(l.heading_at(0.0), 0.0));
        let e = l.end();
        assert!(close(e.x, 20.0) && close(e.y, -20.0));
        assert!(close(wrap_angle(l.end_heading()), -FRAC_PI_2));
        // Right of a right turn is towards the centre.
        let p = l.position(0.0, 2.0);
        assert!(close(p.x, 0.0) && close(p.y, -2.0));
        let (s, r) = l.local_coordinates(Vec2::new(0.0, 3.0));
        assert!(close(s, 0.0) && close(r, -3.0));
    }

    #[test]
    fn round_trips() {
        let lanes = [
            Lane::straight(Vec2::new(1.0, 2.0), Vec2::new(-30.0, 17.0), 3.5),
            Lane::arc_from(Vec2::new(5.0, -3.0), 0.7, 30.0, 2.0, true, 3.5),
            Lane::arc_from(Vec2::new(-5.0, 3.0), -2.5, 12.0, 2.3, false, 3.0),
        ];
        for l in lanes {
            for i in 0..=20 {
                let s = l.length * i as f64 / 20.0;
                for r in [-1.7, -0.3, 0.0, 0.9, 1.75] {
                    let p = l.position(s, r);
                    let (s2, r2) = l.local_coordinates(p);
                    assert!((s - s2).abs() < 1e-9 && (r - r2).abs() < 1e-9, "{l:?} {s} {r} -> {s2} {r2}");
                }
                // Heading is the derivative direction of the centre line.
                let h = l.heading_at(s);
                let a = l.position(s, 0.0);
                let b = l.position(s + 1e-6, 0.0);
                assert!(wrap_angle((b - a).angle() - h).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn offset_and_reverse() {
        let l = Lane::arc_from(Vec2::new(0.0, 0.0), 0.0, 20.0, 1.0, true, 3.5);
        let left = l.offset(-3.5);
        assert!(close(left.arc().unwrap().0, 23.5));
        let p = left.position(0.0, 0.0);
        assert!(close(p.y, 3.5));
        let back = l.reversed_at(-7.0);
        assert!(close(back.start().x, l.position(l.length, -7.0).x));
        assert!(close(back.end().y, l.position(0.0, -7.0).y));
        assert!(close(wrap_angle(back.heading_at(0.0) - l.end_heading() - PI), 0.0));
        let s = Lane::straight(Vec2::new(0.0, 0.0), Vec2::new(10.0, 0.0), 3.5);
        let rs = s.reversed_at(-3.5);
        assert!(close(rs.start().x, 10.0) && close(rs.start().y, 3.5) && close(rs.heading_at(0.0), PI));
    }

    #[test]
    fn aabb_covers_arc() {
        let l = Lane::circular(Vec2::new(0.0, 0.0), 10.0, -0.2, 2.0, false, 3.5);
        let b = l.aabb(0.0);
        for i in 0..=100 {
            assert!(b.expand(1e-9).contains(l.position(l.length * i as f64 / 100.0, 0.0)));
        }
        assert!(close(b.max.x, 10.0) && close(b.max.y, 10.0));
        let cw = Lane::circular(Vec2::new(0.0, 0.0), 10.0, 0.2, 2.0, true, 3.5);
        let b = cw.aabb(0.0);
        assert!(close(b.max.x, 10.0) && close(b.min.y, -10.0));
    }

    #[test]
    fn extension_widths() {
        let l = Lane::straight(Vec2::new(0.0, 0.0), Vec2::new(10.0, 0.0), 4.0).with_profile(WidthProfile::Shrink);
        assert!(close(l.width_at(0.0), 4.0) && close(l.width_at(5.0), 2.0));
        let l = l.with_profile(WidthProfile::Extend);
        assert!(close(l.width_at(10.0), 4.0));
    }
}
