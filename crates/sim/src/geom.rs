//! Planar geometry helpers shared by roads and vehicles.

use std::ops::{Add, Mul, Neg, Sub};

/// A point or vector in the world plane [m].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Vec2 {
    /// x coordinate [m].
    pub x: f64,
    /// y coordinate [m].
    pub y: f64,
}

impl Vec2 {
    /// Builds a vector from its coordinates [m].
    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }
    /// Unit vector at `heading` [rad] from the x axis.
    pub fn from_heading(heading: f64) -> Self {
        let (s, c) = heading.sin_cos();
        Self { x: c, y: s }
    }
    /// Dot product.
    pub fn dot(self, o: Self) -> f64 {
        self.x * o.x + self.y * o.y
    }
    /// z component of the 3-D cross product.
    pub fn cross(self, o: Self) -> f64 {
        self.x * o.y - self.y * o.x
    }
    /// Euclidean length.
    pub fn norm(self) -> f64 {
        self.x.hypot(self.y)
    }
    /// Angle from the x axis [rad], in (-pi, pi].
    pub fn angle(self) -> f64 {
        self.y.atan2(self.x)
    }
    /// The vector turned by +90 degrees (to the left).
    pub fn perp(self) -> Self {
        Self { x: -self.y, y: self.x }
    }
    /// The vector rotated by `angle` [rad].
    pub fn rotate(self, angle: f64) -> Self {
        let (s, c) = angle.sin_cos();
        Self { x: c * self.x - s * self.y, y: s * self.x + c * self.y }
    }
}

impl Add for Vec2 {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y)
    }
}
impl Sub for Vec2 {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y)
    }
}
impl Mul<f64> for Vec2 {
    type Output = Self;
    fn mul(self, k: f64) -> Self {
        Self::new(self.x * k, self.y * k)
    }
}
impl Neg for Vec2 {
    type Output = Self;
    fn neg(self) -> Self {
        Self::new(-self.x, -self.y)
    }
}

/// An axis-aligned bounding box in the world plane [m].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Lower-left corner [m].
    pub min: Vec2,
    /// Upper-right corner [m].
    pub max: Vec2,
}

impl Aabb {
    /// The empty box (contains nothing; the identity of [`Aabb::include`]).
    pub const EMPTY: Self = Self { min: Vec2::new(f64::INFINITY, f64::INFINITY), max: Vec2::new(f64::NEG_INFINITY, f64::NEG_INFINITY) };
    /// Grows the box to contain `p` [m].
    pub fn include(&mut self, p: Vec2) {
        self.min.x = self.min.x.min(p.x);
        self.min.y = self.min.y.min(p.y);
        self.max.x = self.max.x.max(p.x);
        self.max.y = self.max.y.max(p.y);
    }
    /// The smallest box containing both boxes.
    pub fn union(self, o: Self) -> Self {
        Self {
            min: Vec2::new(self.min.x.min(o.min.x), self.min.y.min(o.min.y)),
            max: Vec2::new(self.max.x.max(o.max.x), self.max.y.max(o.max.y)),
        }
    }
    /// The box grown by `margin` [m] on every side.
    pub fn expand(self, margin: f64) -> Self {
        Self { min: Vec2::new(self.min.x - margin, self.min.y - margin), max: Vec2::new(self.max.x + margin, self.max.y + margin) }
    }
    /// Whether `p` [m] lies inside or on the border.
    pub fn contains(&self, p: Vec2) -> bool {
        p.x >= self.min.x && p.x <= self.max.x && p.y >= self.min.y && p.y <= self.max.y
    }
    /// Whether the two boxes overlap (touching counts).
    pub fn overlaps(&self, o: &Self) -> bool {
        self.min.x <= o.max.x && o.min.x <= self.max.x && self.min.y <= o.max.y && o.min.y <= self.max.y
    }
    /// Euclidean distance [m] from `p` to the box (0 inside).
    pub fn distance(&self, p: Vec2) -> f64 {
        let dx = (self.min.x - p.x).max(p.x - self.max.x).max(0.0);
        let dy = (self.min.y - p.y).max(p.y - self.max.y).max(0.0);
        dx.hypot(dy)
    }
}

/// An oriented rectangle: a vehicle's or an object's footprint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obb {
    /// Centre [m].
    pub center: Vec2,
    /// Heading of the long axis [rad].
    pub heading: f64,
    /// Half of the length, along the heading [m].
    pub half_length: f64,
    /// Half of the width, across the heading [m].
    pub half_width: f64,
}

impl Obb {
    /// A rectangle of `length × width` [m] centred at `center`, long axis at `heading` [rad].
    pub fn new(center: Vec2, heading: f64, length: f64, width: f64) -> Self {
        Self { center, heading, half_length: length / 2.0, half_width: width / 2.0 }
    }

    /// The four corners, counter-clockwise from front-left [m].
    pub fn corners(&self) -> [Vec2; 4] {
        let f = Vec2::from_heading(self.heading);
        let l = f.perp();
        let (a, b) = (f * self.half_length, l * self.half_width);
        let c = self.center;
        [c + a + b, c - a + b, c - a - b, c + a - b]
    }

    /// Whether the two rectangles overlap (touching counts), by the separating-axis test.
    pub fn overlaps(&self, o: &Obb) -> bool {
        let d = o.center - self.center;
        // First against an upper bound of the circumradii's sum (cheaper; it rejects what the
        // exact bounding-circle test below rejects, never more).
        let far = self.half_length + self.half_width + o.half_length + o.half_width;
        if d.dot(d) > far * far * (1.0 + 1e-9) {
            return false;
        }
        let r = self.half_length.hypot(self.half_width) + o.half_length.hypot(o.half_width);
        if d.dot(d) > r * r {
            return false;
        }
        let axes = [
            Vec2::from_heading(self.heading),
            Vec2::from_heading(self.heading).perp(),
            Vec2::from_heading(o.heading),
            Vec2::from_heading(o.heading).perp(),
        ];
        axes.iter().all(|ax| {
            let extent = |b: &Obb| {
                let f = Vec2::from_heading(b.heading);
                b.half_length * f.dot(*ax).abs() + b.half_width * f.perp().dot(*ax).abs()
            };
            d.dot(*ax).abs() <= extent(self) + extent(o)
        })
    }

    /// Whether the rectangle overlaps the disc of `radius` [m] around `center` [m] (touching
    /// counts): the closest point of the rectangle is within `radius`.
    pub fn overlaps_circle(&self, center: Vec2, radius: f64) -> bool {
        let f = Vec2::from_heading(self.heading);
        let p = center - self.center;
        let dx = (p.dot(f).abs() - self.half_length).max(0.0);
        let dy = (p.dot(f.perp()).abs() - self.half_width).max(0.0);
        dx * dx + dy * dy <= radius * radius
    }

    /// Distance [m] along the unit direction `dir` from `origin` to the rectangle's boundary,
    /// if the ray hits it within `max` [m] (0 when `origin` is inside). Slab test in the box frame.
    pub fn ray_hit(&self, origin: Vec2, dir: Vec2, max: f64) -> Option<f64> {
        let f = Vec2::from_heading(self.heading);
        let l = f.perp();
        let p = origin - self.center;
        let (ox, oy) = (p.dot(f), p.dot(l));
        let (dx, dy) = (dir.dot(f), dir.dot(l));
        let (mut t0, mut t1) = (0.0f64, max);
        for (o, d, h) in [(ox, dx, self.half_length), (oy, dy, self.half_width)] {
            if d.abs() < 1e-12 {
                if o.abs() > h {
                    return None;
                }
            } else {
                let (a, b) = ((-h - o) / d, (h - o) / d);
                let (a, b) = if a < b { (a, b) } else { (b, a) };
                t0 = t0.max(a);
                t1 = t1.min(b);
                if t0 > t1 {
                    return None;
                }
            }
        }
        Some(t0)
    }
}

/// Wraps an angle [rad] into [-pi, pi).
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    (a + PI).rem_euclid(TAU) - PI
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_angle_stays_in_range() {
        for k in -20..20 {
            let a = k as f64 * 0.7;
            let w = wrap_angle(a);
            assert!((-std::f64::consts::PI..std::f64::consts::PI).contains(&w));
            assert!(((a - w) / std::f64::consts::TAU).fract().abs() < 1e-9 || ((a - w) / std::f64::consts::TAU).fract().abs() > 1.0 - 1e-9);
        }
    }

    #[test]
    fn obb_circle_overlap_is_the_closest_point_test() {
        let a = Obb::new(Vec2::new(0.0, 0.0), std::f64::consts::FRAC_PI_2, 4.0, 2.0);
        // Rotated 90°: the box spans |x| <= 1, |y| <= 2.
        assert!(a.overlaps_circle(Vec2::new(1.4, 0.0), 0.5) && !a.overlaps_circle(Vec2::new(1.6, 0.0), 0.5));
        assert!(a.overlaps_circle(Vec2::new(0.0, 2.4), 0.5) && !a.overlaps_circle(Vec2::new(0.0, 2.6), 0.5));
        // Off a corner (1, 2) by (0.3, 0.3): 0.424 m away.
        assert!(a.overlaps_circle(Vec2::new(1.3, 2.3), 0.43) && !a.overlaps_circle(Vec2::new(1.3, 2.3), 0.42));
        assert!(a.overlaps_circle(Vec2::new(0.2, -0.3), 0.01), "a centre inside overlaps");
    }

    #[test]
    fn obb_overlap_and_ray_hits() {
        let a = Obb::new(Vec2::new(0.0, 0.0), 0.0, 4.0, 2.0);
        assert!(a.overlaps(&Obb::new(Vec2::new(3.9, 0.0), 0.0, 4.0, 2.0)));
        assert!(!a.overlaps(&Obb::new(Vec2::new(4.1, 0.0), 0.0, 4.0, 2.0)));
        // Rotated 45°: its corner reaches sqrt(2)·1 = 1.414 m from its centre along x.
        let r = Obb::new(Vec2::new(3.3, 0.0), std::f64::consts::FRAC_PI_4, 2.0, 2.0);
        assert!(a.overlaps(&r));
        let r = Obb::new(Vec2::new(3.5, 0.0), std::f64::consts::FRAC_PI_4, 2.0, 2.0);
        assert!(!a.overlaps(&r));
        // A ray along +x from (-10, 0.5) hits the back face at x = -2.
        let t = a.ray_hit(Vec2::new(-10.0, 0.5), Vec2::new(1.0, 0.0), 50.0).unwrap();
        assert!((t - 8.0).abs() < 1e-12);
        assert!(a.ray_hit(Vec2::new(-10.0, 1.5), Vec2::new(1.0, 0.0), 50.0).is_none());
        assert!(a.ray_hit(Vec2::new(-10.0, 0.5), Vec2::new(1.0, 0.0), 7.0).is_none());
        assert_eq!(a.ray_hit(Vec2::new(0.5, 0.5), Vec2::new(0.0, 1.0), 50.0), Some(0.0));
        let c = a.corners();
        assert_eq!(c[0], Vec2::new(2.0, 1.0));
    }

    #[test]
    fn rotate_quarter_turn() {
        let v = Vec2::new(1.0, 0.0).rotate(std::f64::consts::FRAC_PI_2);
        assert!((v.x).abs() < 1e-12 && (v.y - 1.0).abs() < 1e-12);
        assert_eq!(Vec2::new(1.0, 2.0).perp(), Vec2::new(-2.0, 1.0));
    }
}
