//! MetaDrive's `Lidar` (docs/metadrive-task.md#lidar): `num_lasers` rays from the ego centre, ray
//! `i` at `heading + start_phase_offset + i*2*pi/num_lasers` (index 0 straight ahead, increasing
//! counter-clockwise, i.e. to the left), value = hit distance / `distance`, 1.0 = no hit.
//!
//! ```text
//!             i = 60 (left)
//!                 |
//!   i = 120 ---- ego ----> i = 0 (heading)      240 rays, 1.5 deg apart
//!                 |
//!             i = 180 (right)
//! ```
//!
//! It sees only what the caller passes: the footprints ([`Obb`]) of other vehicles and traffic
//! objects (not the ego itself, not lane lines or sidewalks). Hits are exact 2-D ray–rectangle
//! intersections (same slab test as [`Obb::ray_hit`]; a ray starting inside a box reads 0).
//! Broad phase as MetaDrive's: boxes beyond `distance` + their circumradius are skipped, and
//! only rays inside a box's angular span `bearing ± asin(radius / dist)` are cast.

use crate::geom::{Obb, Vec2, wrap_angle};
use rand::Rng;

/// Lidar parameters (MetaDrive `vehicle_config["lidar"]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LidarConfig {
    /// Number of rays (default 240).
    pub num_lasers: usize,
    /// Range [m] (default 50).
    pub distance: f64,
    /// Angle of ray 0 relative to the heading [rad] (default 0).
    pub start_phase_offset: f64,
}

impl Default for LidarConfig {
    /// MetaDrive defaults: 240 rays, 50 m, ray 0 straight ahead.
    fn default() -> Self {
        Self { num_lasers: 240, distance: 50.0, start_phase_offset: 0.0 }
    }
}

/// A 2-D lidar with precomputed ray directions. Scans are allocation-free.
#[derive(Debug, Clone)]
pub struct Lidar {
    cfg: LidarConfig,
    /// `(cos, sin)` of each ray's angle relative to the heading.
    rays: Vec<(f64, f64)>,
    /// Angular spacing [rad].
    step: f64,
}

impl Lidar {
    /// A lidar with configuration `cfg` (a non-finite or negative `distance` scans nothing:
    /// every ray reads 1.0).
    pub fn new(cfg: LidarConfig) -> Self {
        let rays = super::ray_table(cfg.num_lasers, cfg.start_phase_offset);
        let step = if cfg.num_lasers > 0 { std::f64::consts::TAU / cfg.num_lasers as f64 } else { 0.0 };
        Self { cfg, rays, step }
    }

    /// Its configuration.
    pub fn config(&self) -> &LidarConfig {
        &self.cfg
    }

    /// Number of rays = number of values a scan writes.
    pub fn num_lasers(&self) -> usize {
        self.rays.len()
    }

    /// Scans from `origin` [m] with heading `heading` [rad] against `boxes` and writes
    /// `num_lasers` normalised distances into `out` (only `min(out.len(), num_lasers)` are
    /// written; the caller excludes the ego's own box).
    pub fn scan(&self, origin: Vec2, heading: f64, boxes: &[Obb], out: &mut [f32]) {
        let range = self.cfg.distance;
        let Some(out) = super::begin_scan(out, self.rays.len(), range, origin, heading) else { return };
        let n = out.len();
        let inv_range = 1.0 / range;
        for b in boxes {
            let p = b.center - origin;
            // Boxes beyond `range` plus an upper bound of their radius are skipped before the
            // exact test below (which would skip them too): most boxes are out of range.
            let far = range + b.half_length + b.half_width;
            if p.dot(p) > far * far * (1.0 + 1e-9) {
                continue;
            }
            let d = p.norm();
            let radius = b.half_length.hypot(b.half_width);
            if (d - radius).is_nan() || d - radius > range {
                continue;
            }
            let (sn, cs) = b.heading.sin_cos();
            let (f, l) = (Vec2::new(cs, sn), Vec2::new(-sn, cs));
            let q = origin - b.center;
            let (ox, oy) = (q.dot(f), q.dot(l));
            let (hl, hw) = (b.half_length, b.half_width);
            // Ray direction in the box frame = rotation by (heading - box heading + theta_i).
            let (rs, rc) = (heading - b.heading).sin_cos();
            let mut cast = |i: usize| {
                let (ci, si) = self.rays[i];
                let dx = rc * ci - rs * si;
                let dy = rs * ci + rc * si;
                if let Some(t) = slab(ox, oy, dx, dy, hl, hw, range) {
                    let v = (t * inv_range) as f32;
                    if v < out[i] {
                        out[i] = v;
                    }
                }
            };
            self.rays_towards(p, d, radius, heading, n, &mut cast);
        }
    }

    /// Lowers the values a [`Lidar::scan`] wrote into `out` where a ray hits one of the
    /// upright cylinders `(centre [m], radius [m])` first (cones, warning tripods): exact 2-D
    /// ray–circle intersections, with the same broad phase as boxes.
    pub fn add_circles(&self, origin: Vec2, heading: f64, circles: &[(Vec2, f64)], out: &mut [f32]) {
        let range = self.cfg.distance;
        let n = out.len().min(self.rays.len());
        if !(range.is_finite() && range > 0.0) || n == 0 {
            return;
        }
        let inv_range = 1.0 / range;
        let (hs, hc) = heading.sin_cos();
        for &(center, radius) in circles {
            let p = center - origin;
            let d = p.norm();
            if (d - radius).is_nan() || d - radius > range {
                continue;
            }
            let mut cast = |i: usize| {
                let (ci, si) = self.rays[i];
                let dir = Vec2::new(hc * ci - hs * si, hs * ci + hc * si);
                // Closest approach along the ray, then back by the chord's half length.
                let along = p.dot(dir);
                let miss2 = p.dot(p) - along * along;
                if miss2 > radius * radius || along < 0.0 && d > radius {
                    return;
                }
                let t = if d <= radius { 0.0 } else { along - (radius * radius - miss2).sqrt() };
                if t <= range {
                    let v = (t * inv_range) as f32;
                    if v < out[i] {
                        out[i] = v;
                    }
                }
            };
            self.rays_towards(p, d, radius, heading, n, &mut cast);
        }
    }

    /// Calls `cast(i)` for the rays `i < n` that can hit a shape of circumradius `radius` [m]
    /// whose centre is at `p` [m] from the sensor, `d = |p|` away: all of them from inside it,
    /// else those within its angular span.
    fn rays_towards(&self, p: Vec2, d: f64, radius: f64, heading: f64, n: usize, cast: &mut impl FnMut(usize)) {
        if d <= radius {
            (0..n).for_each(cast);
            return;
        }
        let bearing = wrap_angle(p.y.atan2(p.x) - heading - self.cfg.start_phase_offset);
        super::for_rays_in_cone(bearing, (radius / d).asin(), self.step, self.rays.len() as i64, n, cast);
    }
}

/// Slab test of the ray `o + t*d`, `0 <= t <= max`, against the box `|x| <= hl, |y| <= hw`
/// (box frame); entry distance, 0 if `o` is inside.
#[inline(always)]
fn slab(ox: f64, oy: f64, dx: f64, dy: f64, hl: f64, hw: f64, max: f64) -> Option<f64> {
    let (mut t0, mut t1) = (0.0f64, max);
    for (o, d, h) in [(ox, dx, hl), (oy, dy, hw)] {
        if d.abs() < 1e-12 {
            if o.abs() > h {
                return None;
            }
        } else {
            let inv = 1.0 / d;
            let (a, b) = ((-h - o) * inv, (h - o) * inv);
            let (a, b) = if a < b { (a, b) } else { (b, a) };
            t0 = t0.max(a);
            t1 = t1.min(b);
        }
    }
    (t0 <= t1).then_some(t0)
}

/// MetaDrive's optional lidar noise (`gaussian_noise`, `dropout_prob`, both 0 by default):
/// adds N(0, sigma) to every point and clips to [0, 1], then zeroes each point with
/// probability `dropout_prob`. Uses the caller's RNG (the simulator has no global RNG).
pub fn add_noise(points: &mut [f32], gaussian_noise: f64, dropout_prob: f64, rng: &mut impl Rng) {
    if gaussian_noise > 0.0 {
        for p in points.iter_mut() {
            // Box–Muller.
            let u1 = 1.0 - rng.random::<f64>();
            let u2 = rng.random::<f64>();
            let z = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
            *p = (*p as f64 + gaussian_noise * z).clamp(0.0, 1.0) as f32;
        }
    }
    if dropout_prob > 0.0 {
        for p in points.iter_mut() {
            if rng.random::<f64>() < dropout_prob {
                *p = 0.0;
            }
        }
    }
}
