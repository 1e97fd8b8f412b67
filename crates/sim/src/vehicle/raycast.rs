//! The raycast vehicle in three dimensions: the chassis as a rigid body with six degrees of
//! freedom on four sprung wheel rays, stepped in the order of Bullet 2.84 (the version in
//! Panda3D 1.10.13, which MetaDrive 0.4.3 drives) — `btDiscreteDynamicsWorld::
//! internalSingleStepSimulation` with one `btRaycastVehicle::updateVehicle` action.
//!
//! One substep of [`PHYSICS_DT`](super::PHYSICS_DT):
//!
//! ```text
//!   solver     v += g dt; ω += the implicit gyroscopic correction in the body frame
//!              (btRigidBody::computeGyroscopicImpulseImplicit_Body, on by default in 2.84);
//!              the chassis box's contact with the ground, for cars tall enough to reach
//!              it (`Body::ground_contact`)
//!   integrate  x += v dt; q = exp(ω dt / 2) q   (btTransformUtil::integrateTransform)
//!   rays       per wheel: from the hard point along the chassis' down axis, rest length +
//!              tyre radius long, against the ground plane z = 0; suspension length clamped
//!              to rest ± max travel (btRaycastVehicle::rayCast)
//!   springs    F = m [k (rest − len) − c v_rel] / cos, c = compression or relaxation
//!              damping by the sign of the contact point's velocity along the ray, F ≥ 0;
//!              impulse F dt (capped at the tuning's max suspension force) at the contact
//!              point (updateSuspension)
//!   friction   side: −0.2 (a·v_c) / K_a with K the impulse denominator at the contact
//!              (resolveSingleBilateral); forward: engine force · dt, or the rolling
//!              brake −(f·v_c) / K_f, clamped to ±brake (2.84's calcRollingFriction: later
//!              versions divide by the wheels on the ground); both scaled
//!              into the friction ellipse (F/2)² + S² ≤ (μ F_susp dt)², on every wheel
//!              once one slides; the side impulse
//!              acts at the contact point with its height along the chassis' up axis
//!              scaled by the roll influence 0.5 (updateFriction, ROLLING_INFLUENCE_FIX)
//! ```
//!
//! The ground is flat (z = 0), as under MetaDrive's roads and its infinite plane. The body
//! frame is x forward, y left, z up (Panda3D's is x right, y forward); the centre of mass is
//! the chassis origin, at the bottom of the chassis box, and the inertia is a solid box of the
//! chassis' extents about it, as `btCompoundShape::calculateLocalInertia` computes it.
//! Arithmetic is f64, Bullet's f32.

use super::contact::{SOLVER_ITERATIONS, SPLIT_ERP};
use super::params::VehicleParams;
use super::{FORWARD_FRICTION_FACTOR, GRAVITY, PHYSICS_DT, ROLL_INFLUENCE, SUSPENSION_REST_LENGTH, SUSPENSION_STIFFNESS};
use crate::geom::Vec2;
use std::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};

/// Maximum suspension travel either side of the rest length (MetaDrive
/// `SUSPENSION_LENGTH` = 15 cm) [m].
pub const MAX_SUSPENSION_TRAVEL: f64 = 0.15;
/// Suspension damping while the spring extends (MetaDrive `setWheelsDampingRelaxation`)
/// [1/s, per unit mass].
pub const DAMPING_RELAXATION: f64 = 4.8;
/// Suspension damping while the spring compresses (`setWheelsDampingCompression`)
/// [1/s, per unit mass].
pub const DAMPING_COMPRESSION: f64 = 1.2;
/// Cap on each wheel's applied suspension force (`btVehicleTuning` default; MetaDrive
/// leaves it) [N].
pub const MAX_SUSPENSION_FORCE: f64 = 6000.0;
/// Contact damping of the side impulse (`resolveSingleBilateral`) [-].
const CONTACT_DAMPING: f64 = 0.2;
/// Bullet's limit on the rotation of one integration step (`ANGULAR_MOTION_THRESHOLD`) [rad].
const ANGULAR_MOTION_THRESHOLD: f64 = 0.5 * std::f64::consts::FRAC_PI_2;
/// Friction of the chassis on the ground: Bullet multiplies the chassis' 0.5 by the
/// terrain's 0.9 (`btManifoldResult::calculateCombinedFriction`) [-].
const GROUND_FRICTION: f64 = 0.45;
/// Penetration beyond which Bullet corrects positions by split impulse instead of velocity
/// (`m_splitImpulsePenetrationThreshold`) [m].
const SPLIT_THRESHOLD: f64 = 0.04;
/// Share of the split impulse's angular push that turns the body (`m_splitImpulseTurnErp`) [-].
const SPLIT_TURN_ERP: f64 = 0.1;
/// Share of last substep's contact impulses applied first (`m_warmstartingFactor`) [-].
const WARMSTART: f64 = 0.85;
/// Bullet's default contact breaking threshold, scaled by a shape's angular motion disc
/// (`gContactBreakingThreshold`) [m per m].
const CONTACT_BREAKING: f64 = 0.02;

/// A vector in 3D [m, m/s, rad/s, …].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct V3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl V3 {
    pub const fn new(x: f64, y: f64, z: f64) -> Self {
        Self { x, y, z }
    }
    fn dot(self, o: Self) -> f64 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    fn cross(self, o: Self) -> Self {
        Self::new(self.y * o.z - self.z * o.y, self.z * o.x - self.x * o.z, self.x * o.y - self.y * o.x)
    }
    fn normalized(self) -> Self {
        self * (1.0 / self.dot(self).sqrt())
    }
    fn mul_elem(self, o: Self) -> Self {
        Self::new(self.x * o.x, self.y * o.y, self.z * o.z)
    }
}

impl Add for V3 {
    type Output = V3;
    fn add(self, o: V3) -> V3 {
        V3::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}
impl Sub for V3 {
    type Output = V3;
    fn sub(self, o: V3) -> V3 {
        V3::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}
impl Mul<f64> for V3 {
    type Output = V3;
    fn mul(self, s: f64) -> V3 {
        V3::new(self.x * s, self.y * s, self.z * s)
    }
}
impl Neg for V3 {
    type Output = V3;
    fn neg(self) -> V3 {
        V3::new(-self.x, -self.y, -self.z)
    }
}
impl AddAssign for V3 {
    fn add_assign(&mut self, o: V3) {
        *self = *self + o;
    }
}
impl SubAssign for V3 {
    fn sub_assign(&mut self, o: V3) {
        *self = *self - o;
    }
}

/// A rotation matrix, by rows.
#[derive(Debug, Clone, Copy)]
struct M3([V3; 3]);

impl M3 {
    fn mul(&self, v: V3) -> V3 {
        V3::new(self.0[0].dot(v), self.0[1].dot(v), self.0[2].dot(v))
    }
    fn mul_t(&self, v: V3) -> V3 {
        self.0[0] * v.x + self.0[1] * v.y + self.0[2] * v.z
    }
    fn col(&self, k: usize) -> V3 {
        let c = |r: V3| [r.x, r.y, r.z][k];
        V3::new(c(self.0[0]), c(self.0[1]), c(self.0[2]))
    }
}

/// A unit quaternion `w + xi + yj + zk`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Quat {
    w: f64,
    v: V3,
}

impl Quat {
    /// The rotation by `yaw` [rad] about the world's up axis.
    pub fn from_yaw(yaw: f64) -> Self {
        let (s, c) = (0.5 * yaw).sin_cos();
        Self { w: c, v: V3::new(0.0, 0.0, s) }
    }
    fn mul(self, o: Self) -> Self {
        Self { w: self.w * o.w - self.v.dot(o.v), v: o.v * self.w + self.v * o.w + self.v.cross(o.v) }
    }
    fn normalized(self) -> Self {
        let n = 1.0 / (self.w * self.w + self.v.dot(self.v)).sqrt();
        Self { w: self.w * n, v: self.v * n }
    }
    fn matrix(self) -> M3 {
        let (w, x, y, z) = (self.w, self.v.x, self.v.y, self.v.z);
        M3([
            V3::new(1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)),
            V3::new(2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)),
            V3::new(2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)),
        ])
    }
}

/// The constants of one vehicle's rig, derived once from its [`VehicleParams`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct Rig {
    mass: f64,
    /// Half the chassis' length and width: the corners of its bottom face [m].
    half_length: f64,
    half_width: f64,
    /// Distance below which the chassis' contact with the ground is kept: Bullet's breaking
    /// threshold times the compound shape's angular motion disc (its box's centre distance
    /// plus its bounding radius) [m].
    breaking: f64,
    /// Principal moments about the body axes (roll, pitch, yaw) [kg m²].
    inertia: V3,
    inv_inertia: V3,
    /// Wheel hard points in the body frame: front left, front right, rear left, rear right [m].
    hard_points: [V3; 4],
    tire_radius: f64,
    friction: f64,
}

impl Rig {
    pub fn new(p: &VehicleParams) -> Self {
        let (l, w, h) = (p.length, p.width, p.height);
        let m = p.mass;
        let inertia = V3::new(m / 12.0 * (w * w + h * h), m / 12.0 * (l * l + h * h), m / 12.0 * (l * l + w * w));
        let z = p.tire_radius - p.chassis_to_wheel_axis;
        let (lf, lr, t) = (p.front_wheelbase, p.rear_wheelbase, p.half_track);
        Self {
            mass: m,
            half_length: 0.5 * l,
            half_width: 0.5 * w,
            breaking: CONTACT_BREAKING * (0.5 * h + 0.5 * (l * l + w * w + h * h).sqrt()),
            inertia,
            inv_inertia: V3::new(1.0 / inertia.x, 1.0 / inertia.y, 1.0 / inertia.z),
            hard_points: [V3::new(lf, t, z), V3::new(lf, -t, z), V3::new(-lr, t, z), V3::new(-lr, -t, z)],
            tire_radius: p.tire_radius,
            friction: p.wheel_friction,
        }
    }

    /// Height of the centre of mass above the ground at rest, all springs at their static
    /// compression `g / (4 k)` [m].
    pub fn rest_height(&self) -> f64 {
        let compression = GRAVITY / (4.0 * SUSPENSION_STIFFNESS);
        SUSPENSION_REST_LENGTH - compression + self.tire_radius - self.hard_points[0].z
    }
}

/// The chassis' state: the centre of mass, orientation and velocities in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Body {
    pub pos: V3,
    rot: Quat,
    pub vel: V3,
    /// Angular velocity [rad/s].
    pub ang: V3,
    /// The chassis' contact manifold with the ground, by corner of the bottom face.
    ground: [Option<GroundPoint>; 4],
}

/// A point of the chassis' contact manifold with the ground (`btManifoldPoint`): a corner of
/// the bottom face, where on the ground it touched, and the impulses of its last solve (warm
/// start).
#[derive(Debug, Clone, Copy, PartialEq)]
struct GroundPoint {
    /// The point on the ground, fixed when the corner was (re)added [m].
    on_ground: V3,
    normal: f64,
    lateral: f64,
}

/// What one substep applies per wheel: the sine and cosine of the front-wheel angle, the
/// engine force [N] and the brake impulse limit [N s].
#[derive(Debug, Clone, Copy)]
pub(crate) struct Controls {
    pub steer_sin_cos: (f64, f64),
    pub engine: f64,
    pub brake: f64,
}

/// One wheel's ray contact.
#[derive(Debug, Clone, Copy, Default)]
struct Contact {
    /// Relative position of the contact from the centre of mass [m].
    rel: V3,
    /// Suspension force before the cap [N].
    force: f64,
}

impl Body {
    /// At rest, level, with the centre of mass at `position` and `height` [m], heading `yaw`.
    pub fn at_rest(position: Vec2, height: f64, yaw: f64) -> Self {
        Self {
            pos: V3::new(position.x, position.y, height),
            rot: Quat::from_yaw(yaw),
            vel: V3::default(),
            ang: V3::default(),
            ground: [None; 4],
        }
    }

    /// The heading of the chassis' forward axis projected on the ground [rad].
    pub fn yaw(&self) -> f64 {
        let f = self.rot.matrix().col(0);
        f.y.atan2(f.x)
    }

    /// Turns the body about the world's up axis by `delta` [rad] (a planar caller set the
    /// heading).
    pub fn turn(&mut self, delta: f64) {
        self.rot = Quat::from_yaw(delta).mul(self.rot).normalized();
    }

    /// Bullet's `applyImpulse`: the impulse `j` [N s] at `rel` from the centre of mass, with the
    /// world inverse inertia `inv_i`.
    fn apply_impulse(&mut self, rig: &Rig, inv_i: &M3, j: V3, rel: V3) {
        self.vel += j * (1.0 / rig.mass);
        self.ang += inv_i.mul(rel.cross(j));
    }

    /// Bullet's implicit gyroscopic correction of the angular velocity over `dt`, in the body
    /// frame: one Newton step of `I (ω' − ω) + dt ω' × I ω' = 0`.
    fn gyroscopic(&self, rig: &Rig, r: &M3, dt: f64) -> V3 {
        let wb = r.mul_t(self.ang);
        let i = rig.inertia;
        let iw = wb.mul_elem(i);
        let f = wb.cross(iw) * dt;
        // J = I + (skew(ω) I − skew(I ω)) dt, by rows.
        let skew = |v: V3| [V3::new(0.0, -v.z, v.y), V3::new(v.z, 0.0, -v.x), V3::new(-v.y, v.x, 0.0)];
        let (s0, s1) = (skew(wb), skew(iw));
        let diag = [V3::new(i.x, 0.0, 0.0), V3::new(0.0, i.y, 0.0), V3::new(0.0, 0.0, i.z)];
        let j: [V3; 3] = std::array::from_fn(|k| diag[k] + (s0[k].mul_elem(i) - s1[k]) * dt);
        let det = j[0].dot(j[1].cross(j[2]));
        if det.abs() < f64::EPSILON {
            return V3::default();
        }
        // Cramer's rule, as btMatrix3x3::solve33.
        let cols = M3(j);
        let (c0, c1, c2) = (cols.col(0), cols.col(1), cols.col(2));
        let x = V3::new(f.dot(c1.cross(c2)), c0.dot(f.cross(c2)), c0.dot(c1.cross(f))) * (1.0 / det);
        r.mul(wb - x) - self.ang
    }

    /// One physics substep under `c`.
    pub fn substep(&mut self, rig: &Rig, c: &Controls) {
        let dt = PHYSICS_DT;
        // The solver: gravity, the gyroscopic term, and the chassis' contact with the ground.
        let r0 = self.rot.matrix();
        let gyro = self.gyroscopic(rig, &r0, dt);
        self.vel.z -= GRAVITY * dt;
        self.ang += gyro;
        self.ground_contact(rig, &r0, dt);
        // Integrate the transform (exponential map).
        self.pos += self.vel * dt;
        self.rot = integrate(self.rot, self.ang, dt);

        // The vehicle action, on the new transform.
        let r = self.rot.matrix();
        let inv_i = world_inverse_inertia(&r, rig.inv_inertia);
        let down = -r.col(2);
        let up = r.col(2);
        let normal = V3::new(0.0, 0.0, 1.0);
        let ray_len = SUSPENSION_REST_LENGTH + rig.tire_radius;
        let mut contacts: [Option<Contact>; 4] = [None; 4];
        for (k, hp) in rig.hard_points.iter().enumerate() {
            let source = self.pos + r.mul(*hp);
            // The ray against the ground plane.
            if source.z < 0.0 || down.z >= 0.0 {
                continue;
            }
            let dist = source.z / -down.z;
            if dist > ray_len {
                continue;
            }
            let point = source + down * dist;
            let len = (dist - rig.tire_radius)
                .clamp(SUSPENSION_REST_LENGTH - MAX_SUSPENSION_TRAVEL, SUSPENSION_REST_LENGTH + MAX_SUSPENSION_TRAVEL);
            let rel = point - self.pos;
            let denominator = normal.dot(down);
            let (rel_vel, inv_cos) = if denominator >= -0.1 {
                (0.0, 10.0)
            } else {
                let inv = -1.0 / denominator;
                (normal.dot(self.vel + self.ang.cross(rel)) * inv, inv)
            };
            let damping = if rel_vel < 0.0 { DAMPING_COMPRESSION } else { DAMPING_RELAXATION };
            let spring = SUSPENSION_STIFFNESS * (SUSPENSION_REST_LENGTH - len) * inv_cos - damping * rel_vel;
            contacts[k] = Some(Contact { rel, force: (spring * rig.mass).max(0.0) });
        }
        for ct in contacts.iter().flatten() {
            self.apply_impulse(rig, &inv_i, normal * (ct.force.min(MAX_SUSPENSION_FORCE) * dt), ct.rel);
        }

        // Friction, from the velocities after the springs.
        let right = -r.col(1);
        let mut impulses = [(V3::default(), 0.0, V3::default(), 0.0, V3::default()); 4];
        let mut sliding = false;
        let mut skid = [1.0; 4];
        for k in 0..4 {
            let Some(ct) = contacts[k] else { continue };
            // The axle: the chassis' right axis, turned by the steering about the up axis
            // (front wheels), projected on the ground.
            let steer = if k < 2 { c.steer_sin_cos } else { (0.0, 1.0) };
            let axle = right * steer.1 + up.cross(right) * steer.0;
            let axle = (axle - normal * axle.dot(normal)).normalized();
            let fwd = normal.cross(axle).normalized();
            let v_c = self.vel + self.ang.cross(ct.rel);
            let denom = |n: V3| 1.0 / rig.mass + ct.rel.cross(n).dot(inv_i.mul(ct.rel.cross(n)));
            let side = -CONTACT_DAMPING * axle.dot(v_c) / denom(axle);
            let forward = if c.engine != 0.0 { c.engine * dt } else { (-fwd.dot(v_c) / denom(fwd)).clamp(-c.brake, c.brake) };
            let max_imp = ct.force * dt * rig.friction;
            let x = forward * FORWARD_FRICTION_FACTOR;
            let imp2 = x * x + side * side;
            if imp2 > max_imp * max_imp {
                sliding = true;
                skid[k] = max_imp / imp2.sqrt();
            }
            impulses[k] = (fwd, forward, axle, side, ct.rel);
        }
        for k in 0..4 {
            let (fwd, mut forward, axle, mut side, rel) = impulses[k];
            // Bullet scales only wheels whose side impulse is not exactly zero; in its f32
            // arithmetic a rolling wheel's never is, so the guard is left out.
            if sliding && skid[k] < 1.0 {
                forward *= skid[k];
                side *= skid[k];
            }
            if forward != 0.0 {
                self.apply_impulse(rig, &inv_i, fwd * forward, rel);
            }
            if side != 0.0 {
                let rel = rel - up * (up.dot(rel) * (1.0 - ROLL_INFLUENCE));
                self.apply_impulse(rig, &inv_i, axle * side, rel);
            }
        }
    }
}

impl Body {
    /// The chassis box against the ground, as Bullet's collision pipeline and sequential-impulse
    /// solver treat it (`btConvexPlaneCollisionAlgorithm`, `btPersistentManifold`,
    /// `btSequentialImpulseConstraintSolver`, 2.84 defaults):
    ///
    /// ```text
    ///   manifold  each substep the lowest corner of the bottom face joins (or replaces its own
    ///             point in) the manifold if it is within the breaking threshold of the ground;
    ///             points whose corner rose past the threshold or slid as far are dropped
    ///   setup     per point, the last solve's impulses × 0.85 (warm start); the normal row's
    ///             target: no approach faster than the gap closes (a speculative contact), or a
    ///             push-out of 0.8 of a penetration per substep, through the velocity while it
    ///             is shallower than 4 cm, else as a split impulse that moves without velocity;
    ///             one friction row along the point's sliding direction, limited to 0.45 × the
    ///             normal impulse
    ///   solve     10 passes: all normal rows (accumulated ≥ 0), then all friction rows
    /// ```
    ///
    /// Only tall vehicles reach the ground, as they fall from their spawn height onto capped
    /// springs.
    fn ground_contact(&mut self, rig: &Rig, r: &M3, dt: f64) {
        // The bottom face's corners relative to the centre of mass.
        let corners: [V3; 4] = std::array::from_fn(|k| {
            let (sx, sy) = ([1.0, 1.0, -1.0, -1.0][k], [1.0, -1.0, 1.0, -1.0][k]);
            r.mul(V3::new(sx * rig.half_length, sy * rig.half_width, 0.0))
        });
        let corner = |k: usize| corners[k];
        // Collision detection: add the deepest corner, then refresh the manifold.
        let deepest = (0..4).min_by(|&a, &b| corners[a].z.total_cmp(&corners[b].z)).unwrap_or(0);
        let low = self.pos + corner(deepest);
        if low.z < rig.breaking {
            let kept = self.ground[deepest].map_or((0.0, 0.0), |g| (g.normal, g.lateral));
            self.ground[deepest] = Some(GroundPoint { on_ground: V3::new(low.x, low.y, 0.0), normal: kept.0, lateral: kept.1 });
        }
        for (k, slot) in self.ground.iter_mut().enumerate() {
            if let Some(g) = slot {
                let c = self.pos + corner(k);
                let (dx, dy) = (c.x - g.on_ground.x, c.y - g.on_ground.y);
                if c.z > rig.breaking || dx * dx + dy * dy > rig.breaking * rig.breaking {
                    *slot = None;
                }
            }
        }
        if self.ground.iter().all(Option::is_none) {
            return;
        }
        let inv_i = world_inverse_inertia(r, rig.inv_inertia);
        let denom = |rel: V3, d: V3| 1.0 / rig.mass + rel.cross(d).dot(inv_i.mul(rel.cross(d)));
        let n = V3::new(0.0, 0.0, 1.0);
        // Setup: (corner, rel, normal target rhs [m/s], split target [m/s], friction direction).
        let mut rows = [(0usize, V3::default(), 0.0, 0.0, V3::default()); 4];
        let mut count = 0;
        for k in 0..4 {
            let Some(g) = self.ground[k] else { continue };
            let rel = corner(k);
            let gap = self.pos.z + rel.z;
            let v = self.vel + self.ang.cross(rel);
            let tangential = v - n * v.dot(n);
            let t2 = tangential.dot(tangential);
            let dir = if t2 > f32::EPSILON as f64 { tangential * (1.0 / t2.sqrt()) } else { V3::new(0.0, -1.0, 0.0) };
            let (target, split) = if gap > 0.0 {
                (-gap / dt, 0.0)
            } else if gap > -SPLIT_THRESHOLD {
                (-gap * SPLIT_ERP / dt, 0.0)
            } else {
                (0.0, -gap * SPLIT_ERP / dt)
            };
            // Warm start.
            let (wn, wl) = (g.normal * WARMSTART, g.lateral * WARMSTART);
            self.apply_impulse(rig, &inv_i, n * wn + dir * wl, rel);
            self.ground[k] = Some(GroundPoint { normal: wn, lateral: wl, ..g });
            rows[count] = (k, rel, target, split, dir);
            count += 1;
        }
        let rows = &rows[..count];
        for _ in 0..SOLVER_ITERATIONS {
            for &(k, rel, target, _, _) in rows {
                let g = self.ground[k].as_mut().expect("a row's point");
                let vn = (self.vel + self.ang.cross(rel)).dot(n);
                let new = (g.normal + (target - vn) / denom(rel, n)).max(0.0);
                let delta = new - g.normal;
                g.normal = new;
                self.apply_impulse(rig, &inv_i, n * delta, rel);
            }
            for &(k, rel, _, _, dir) in rows {
                let g = self.ground[k].as_mut().expect("a row's point");
                if g.normal <= 0.0 {
                    continue;
                }
                let limit = GROUND_FRICTION * g.normal;
                let vt = (self.vel + self.ang.cross(rel)).dot(dir);
                let new = (g.lateral - vt / denom(rel, dir)).clamp(-limit, limit);
                let delta = new - g.lateral;
                g.lateral = new;
                self.apply_impulse(rig, &inv_i, dir * delta, rel);
            }
        }
        // Split impulse: push velocities that move the body this substep without staying.
        if rows.iter().any(|row| row.3 > 0.0) {
            let (mut push, mut turn) = (V3::default(), V3::default());
            let mut acc = [0.0; 4];
            for _ in 0..SOLVER_ITERATIONS {
                for (i, &(_, rel, _, split, _)) in rows.iter().enumerate() {
                    if split <= 0.0 {
                        continue;
                    }
                    let vn = (push + turn.cross(rel)).dot(n);
                    let new = (acc[i] + (split - vn) / denom(rel, n)).max(0.0);
                    let j = n * (new - acc[i]);
                    acc[i] = new;
                    push += j * (1.0 / rig.mass);
                    turn += inv_i.mul(rel.cross(j));
                }
            }
            self.pos += push * dt;
            self.rot = integrate(self.rot, turn * SPLIT_TURN_ERP, dt);
        }
    }
}

/// The inverse inertia tensor in the world frame, `R diag(inv) Rᵀ` (Bullet's
/// `m_invInertiaTensorWorld`, updated with the transform).
fn world_inverse_inertia(r: &M3, inv: V3) -> M3 {
    let row = |i: usize| {
        let ri = r.0[i].mul_elem(inv);
        V3::new(ri.dot(r.0[0]), ri.dot(r.0[1]), ri.dot(r.0[2]))
    };
    M3([row(0), row(1), row(2)])
}

/// `btTransformUtil::integrateTransform`'s rotation: `q` turned by the world-frame angular
/// velocity `w` [rad/s] over `dt` [s].
fn integrate(q: Quat, w: V3, dt: f64) -> Quat {
    let mut angle = w.dot(w).sqrt();
    if angle * dt > ANGULAR_MOTION_THRESHOLD {
        angle = ANGULAR_MOTION_THRESHOLD / dt;
    }
    let axis =
        if angle < 0.001 { w * (0.5 * dt - dt * dt * dt * 0.020833333333 * angle * angle) } else { w * ((0.5 * angle * dt).sin() / angle) };
    let dq = Quat { w: (0.5 * angle * dt).cos(), v: axis };
    dq.mul(q).normalized()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::VehicleClass;

    /// Bullet's springs carry the weight: dropped from its spawn height and free to roll (no
    /// brake), the chassis comes to rest with the springs' impulse per substep equal to gravity's
    /// (so the velocity after a substep is `g dt` upwards, as MetaDrive reports at rest), and the
    /// centre of mass within 2 mm of the level rest height `g / (4 k)` below the springs' rest
    /// length (the axles carry unequal loads, so the chassis pitches slightly).
    #[test]
    fn the_chassis_settles_on_its_springs() {
        for class in [VehicleClass::Default, VehicleClass::S, VehicleClass::M] {
            let p = class.nominal_params();
            let rig = Rig::new(&p);
            let mut b = Body::at_rest(Vec2::default(), 0.5 * p.height, 0.3);
            let free = Controls { steer_sin_cos: (0.0, 1.0), engine: 0.0, brake: 0.0 };
            for _ in 0..3000 {
                b.substep(&rig, &free);
            }
            assert!((b.pos.z - rig.rest_height()).abs() < 2e-3, "{class:?}: {} vs {}", b.pos.z, rig.rest_height());
            assert!((b.vel.z - GRAVITY * PHYSICS_DT).abs() < 1e-9, "{class:?}: {:?}", b.vel);
            assert!(b.vel.x.hypot(b.vel.y) < 1e-9 && b.ang.dot(b.ang).sqrt() < 1e-9, "{class:?} still moves");
            assert!((b.yaw() - 0.3).abs() < 1e-9, "{class:?}");
        }
    }

    /// With the wheels off the ground the chassis falls freely: `v_z = −g t`.
    #[test]
    fn a_chassis_off_the_ground_falls_freely() {
        let p = VehicleClass::Default.nominal_params();
        let rig = Rig::new(&p);
        let mut b = Body::at_rest(Vec2::default(), 10.0, 0.0);
        let c = Controls { steer_sin_cos: (0.0, 1.0), engine: 800.0, brake: 0.0 };
        for k in 1..=20 {
            b.substep(&rig, &c);
            assert!((b.vel.z + GRAVITY * PHYSICS_DT * k as f64).abs() < 1e-12);
            assert_eq!((b.vel.x, b.vel.y), (0.0, 0.0));
        }
    }

    /// `btTransformUtil::integrateTransform`: a constant angular velocity turns the body by
    /// `|ω| dt` per substep about `ω`, through both branches of the exponential map.
    #[test]
    fn the_exponential_map_turns_by_the_angular_velocity() {
        for w in [0.01, 0.04, 1.3] {
            let q = integrate(Quat::from_yaw(0.2), V3::new(0.0, 0.0, w), PHYSICS_DT);
            let f = q.matrix().col(0);
            assert!((f.y.atan2(f.x) - (0.2 + w * PHYSICS_DT)).abs() < 1e-12, "{w}");
        }
    }

    /// Bullet's gyroscopic correction vanishes for a spin about a principal axis and, for a
    /// tumbling body, is Euler's equation `I dω/dt = −ω × I ω` to first order in `dt`.
    #[test]
    fn the_gyroscopic_step_follows_euler_s_equation() {
        let rig = Rig::new(&VehicleClass::Default.nominal_params());
        let mut b = Body::at_rest(Vec2::default(), 10.0, 0.0);
        b.ang = V3::new(0.0, 0.0, 2.0);
        let g = b.gyroscopic(&rig, &b.rot.matrix(), PHYSICS_DT);
        assert!(g.dot(g).sqrt() < 1e-15, "{g:?}");
        b.ang = V3::new(0.3, -0.2, 1.0);
        let euler = -b.ang.cross(b.ang.mul_elem(rig.inertia));
        for dt in [1e-3, 1e-4] {
            let rate = b.gyroscopic(&rig, &b.rot.matrix(), dt).mul_elem(rig.inertia) * (1.0 / dt);
            let err = (rate - euler).dot(rate - euler).sqrt() / euler.dot(euler).sqrt();
            assert!(err < 20.0 * dt, "dt {dt}: {rate:?} vs {euler:?}");
        }
    }
}
