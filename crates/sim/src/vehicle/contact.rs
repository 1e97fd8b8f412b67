//! Chassis–chassis contact between two vehicles: Bullet's rigid-body contact of two chassis
//! boxes, reduced to the plane and to one contact point per pair (MetaDrive's traffic cars
//! collide with each other through it; `collision_rules` has `(Vehicle, Vehicle, True)`).
//!
//! ```text
//!   overlap   separating-axis test of the two body-pose footprints; the axis of least
//!             overlap gives the normal n (from a to b) and the depth
//!   point     the centre of the other box's face clipped to the face of the box that owns
//!             that axis
//!   impulse   inelastic (restitution 0, Bullet's default) along n at that point, with
//!             Coulomb friction CHASSIS_FRICTION along the contact's tangent, both with the
//!             chassis' mass and yaw inertia (a parked car counts as immovable), solved as
//!             Bullet does: SOLVER_ITERATIONS passes of sequential impulses, accumulated
//!             and clamped
//!   position  split-impulse correction: the bodies move apart by SPLIT_ERP of the depth,
//!             shared by inverse mass, without adding velocity
//! ```
//!
//! Run after every substep ([`super::Vehicle::substep`]), as Bullet solves contacts every
//! substep. Approximated: one contact point instead of Bullet's manifold of up to four, no
//! vertical motion; tested against MetaDrive's
//! two-car collisions in `crates/sim/tests/collisions.rs`.

use super::Vehicle;
use crate::geom::{Obb, Vec2};

/// Friction between two chassis: Bullet multiplies the bodies' frictions, 0.5 each by
/// default (`btManifoldResult::calculateCombinedFriction`) [-].
pub const CHASSIS_FRICTION: f64 = 0.25;
/// Share of the penetration removed per substep by Bullet's split impulse (`erp2`) [-].
pub(super) const SPLIT_ERP: f64 = 0.8;
/// Passes of the contact solver per substep (`btContactSolverInfo::m_numIterations`).
pub(super) const SOLVER_ITERATIONS: usize = 10;

/// Resolves a contact between the chassis of `a` and `b` (at their body poses, the ones
/// Bullet collides) if they overlap: velocities change by the contact impulse and the bodies
/// are pushed apart. With `b_fixed`, `b` is immovable (a parked car). Returns whether they
/// touched. Does not allocate.
pub fn resolve_contact(a: &mut Vehicle, b: &mut Vehicle, b_fixed: bool) -> bool {
    let (pa, pb) = (a.params, b.params);
    let oa = Obb::new(a.body_pos, a.body_heading, pa.length, pa.width);
    let ob = Obb::new(b.body_pos, b.body_heading, pb.length, pb.width);
    let (ima, iia) = (1.0 / a.d.mass, 1.0 / a.d.i_yaw);
    let (imb, iib) = if b_fixed { (0.0, 0.0) } else { (1.0 / b.d.mass, 1.0 / b.d.i_yaw) };
    solve(
        Rigid { pos: &mut a.body_pos, vel: &mut a.vel, yaw_rate: &mut a.yaw_rate, inv_mass: ima, inv_inertia: iia },
        &oa,
        Rigid { pos: &mut b.body_pos, vel: &mut b.vel, yaw_rate: &mut b.yaw_rate, inv_mass: imb, inv_inertia: iib },
        &ob,
    )
}

/// One body of a contact: its body position [m], velocity [m/s] and yaw rate [rad/s], and its
/// inverse mass [1/kg] and inverse yaw inertia [1/(kg m²)] (0 for an immovable body).
struct Rigid<'a> {
    pos: &'a mut Vec2,
    vel: &'a mut Vec2,
    yaw_rate: &'a mut f64,
    inv_mass: f64,
    inv_inertia: f64,
}

/// The contact of `a` (footprint `oa`) and `b` (footprint `ob`), as the module docs say.
fn solve(a: Rigid, oa: &Obb, b: Rigid, ob: &Obb) -> bool {
    let d = ob.center - oa.center;
    // A bound on the two circumradii without square roots (hypot(l, w) <= l + w).
    let reach = oa.half_length + oa.half_width + ob.half_length + ob.half_width;
    if d.dot(d) > reach * reach {
        return false;
    }
    let Some((n, depth, point)) = penetration(oa, ob) else { return false };
    let (ima, iia, imb, iib) = (a.inv_mass, a.inv_inertia, b.inv_mass, b.inv_inertia);
    let (ra, rb) = (point - oa.center, point - ob.center);
    let at = |vel: Vec2, yaw_rate: f64, r: Vec2| vel + Vec2::new(-yaw_rate * r.y, yaw_rate * r.x);
    let (va, wa, vb, wb) = (a.vel, a.yaw_rate, b.vel, b.yaw_rate);
    let rel = at(*vb, *wb, rb) - at(*va, *wa, ra);
    let tangent = rel - n * rel.dot(n);
    let t = if tangent.norm() > 1e-9 { tangent * (1.0 / tangent.norm()) } else { n.perp() };
    let k = |dir: Vec2| ima + imb + ra.cross(dir).powi(2) * iia + rb.cross(dir).powi(2) * iib;
    let (kn, kt) = (k(n), k(t));
    let apply = |va: &mut Vec2, wa: &mut f64, vb: &mut Vec2, wb: &mut f64, j: Vec2| {
        *va = *va - j * ima;
        *wa -= ra.cross(j) * iia;
        *vb = *vb + j * imb;
        *wb += rb.cross(j) * iib;
    };
    // Bullet's sequential impulses with accumulated clamping: the normal impulse stays >= 0
    // (restitution 0), the friction impulse within CHASSIS_FRICTION of it.
    let (mut jn, mut jt) = (0.0f64, 0.0f64);
    for _ in 0..SOLVER_ITERATIONS {
        let vn = (at(*vb, *wb, rb) - at(*va, *wa, ra)).dot(n);
        let new = (jn - vn / kn).max(0.0);
        apply(va, wa, vb, wb, n * (new - jn));
        jn = new;
        let vt = (at(*vb, *wb, rb) - at(*va, *wa, ra)).dot(t);
        let new = (jt - vt / kt).clamp(-CHASSIS_FRICTION * jn, CHASSIS_FRICTION * jn);
        apply(va, wa, vb, wb, t * (new - jt));
        jt = new;
    }
    let share = ima / (ima + imb);
    let push = n * (SPLIT_ERP * depth);
    *a.pos = *a.pos - push * share;
    *b.pos = *b.pos + push * (1.0 - share);
    true
}

/// The separating-axis test with the axis of least overlap: the unit normal from `a` to `b`,
/// the depth [m] and the contact point [m], or `None` when the boxes are apart. The point is
/// the centre of the incident face clipped to the reference face (Box2D's polygon clipping):
/// a flat rear-end pushes through the middle of the overlap, a corner hit at the corner.
fn penetration(a: &Obb, b: &Obb) -> Option<(Vec2, f64, Vec2)> {
    let d = b.center - a.center;
    let fa = Vec2::from_heading(a.heading);
    let fb = Vec2::from_heading(b.heading);
    let extent = |o: &Obb, f: Vec2, ax: Vec2| o.half_length * f.dot(ax).abs() + o.half_width * f.perp().dot(ax).abs();
    let mut best: Option<(Vec2, f64, bool)> = None;
    for (ax, own_a) in [(fa, true), (fa.perp(), true), (fb, false), (fb.perp(), false)] {
        let dist = d.dot(ax);
        let overlap = extent(a, fa, ax) + extent(b, fb, ax) - dist.abs();
        if overlap < 0.0 {
            return None;
        }
        if best.is_none_or(|(_, o, _)| overlap < o) {
            best = Some((if dist < 0.0 { ax * -1.0 } else { ax }, overlap, own_a));
        }
    }
    let (n, depth, own_a) = best?;
    // Reference face: the owner's face facing the other box.
    let (reference, incident, nr) = if own_a { (a, b, n) } else { (b, a, n * -1.0) };
    let face = |o: &Obb, normal: Vec2| -> (Vec2, Vec2, f64) {
        // (face centre, tangent, half length along it) of o's face with outward `normal`.
        let f = Vec2::from_heading(o.heading);
        if f.dot(normal).abs() >= f.perp().dot(normal).abs() {
            let s = f.dot(normal).signum();
            (o.center + f * (s * o.half_length), f.perp(), o.half_width)
        } else {
            let s = f.perp().dot(normal).signum();
            (o.center + f.perp() * (s * o.half_width), f, o.half_length)
        }
    };
    let (rc, rt, rh) = face(reference, nr);
    let (ic, it, ih) = face(incident, nr * -1.0);
    // Clip the incident face to the reference face's extent along its tangent.
    let (p0, p1) = (ic - it * ih, ic + it * ih);
    let (s0, s1) = ((p0 - rc).dot(rt), (p1 - rc).dot(rt));
    let clip = |s: f64| -> Vec2 {
        let u = if (s1 - s0).abs() > 1e-12 { ((s - s0) / (s1 - s0)).clamp(0.0, 1.0) } else { 0.0 };
        p0 + (p1 - p0) * u
    };
    let (lo, hi) = (s0.min(s1).max(-rh), s0.max(s1).min(rh));
    let (q0, q1) = if lo <= hi { (clip(lo), clip(hi)) } else { (p0, p1) };
    // Keep the clipped points inside the reference box; the deeper one if neither is.
    let (d0, d1) = ((q0 - rc).dot(nr), (q1 - rc).dot(nr));
    let point = match (d0 <= 0.0, d1 <= 0.0) {
        (true, true) => (q0 + q1) * 0.5,
        (true, false) => q0,
        (false, true) => q1,
        (false, false) if d0 < d1 => q0,
        (false, false) => q1,
    };
    Some((n, depth, point))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::{KinematicState, VehicleClass};

    fn car(x: f64, y: f64, heading: f64, v: Vec2) -> Vehicle {
        let mut c = Vehicle::new(VehicleClass::M.nominal_params(), Vec2::new(x, y), heading);
        let p = Vec2::new(x, y);
        c.set_state(&KinematicState { position: p, heading, velocity: v, body_position: p, body_heading: heading, ..Default::default() });
        c
    }

    #[test]
    fn an_inelastic_head_on_contact_conserves_momentum_and_stops_the_approach() {
        // Equal masses, 4.6 m long, centres 4.5 m apart on one axis: 0.1 m deep.
        let (mut a, mut b) = (car(0.0, 0.0, 0.0, Vec2::new(5.0, 0.0)), car(4.5, 0.0, 0.0, Vec2::new(-1.0, 0.0)));
        let p0 = a.vel + b.vel;
        assert!(resolve_contact(&mut a, &mut b, false));
        assert!(((a.vel + b.vel) - p0).norm() < 1e-9, "momentum");
        assert!((a.vel.x - 2.0).abs() < 1e-9 && (b.vel.x - 2.0).abs() < 1e-9, "restitution 0: {:?} {:?}", a.vel, b.vel);
        // Pushed apart by 0.8 of the 0.1 m depth, half each.
        assert!((b.body_pos.x - a.body_pos.x - 4.58).abs() < 1e-9);
        // A separating pair only moves apart.
        let (mut a, mut b) = (car(0.0, 0.0, 0.0, Vec2::new(-1.0, 0.0)), car(4.5, 0.0, 0.0, Vec2::new(1.0, 0.0)));
        assert!(resolve_contact(&mut a, &mut b, false));
        assert_eq!((a.vel, b.vel), (Vec2::new(-1.0, 0.0), Vec2::new(1.0, 0.0)));
    }

    #[test]
    fn a_fixed_car_does_not_move_and_apart_cars_do_not_touch() {
        let (mut a, mut b) = (car(0.0, 0.0, 0.0, Vec2::new(5.0, 0.0)), car(4.5, 0.0, 0.0, Vec2::default()));
        assert!(resolve_contact(&mut a, &mut b, true));
        assert_eq!((b.vel, b.body_pos, b.yaw_rate), (Vec2::default(), Vec2::new(4.5, 0.0), 0.0));
        assert!(a.vel.x.abs() < 1e-9 && (a.body_pos.x + 0.08).abs() < 1e-9);
        let (mut a, mut b) = (car(0.0, 0.0, 0.0, Vec2::new(5.0, 0.0)), car(4.7, 0.0, 0.0, Vec2::default()));
        assert!(!resolve_contact(&mut a, &mut b, false));
        // Side by side 1.9 m apart (1.85 m wide): apart.
        let (mut a, mut b) = (car(0.0, 0.0, 0.0, Vec2::new(5.0, 0.0)), car(1.0, 1.9, 0.0, Vec2::default()));
        assert!(!resolve_contact(&mut a, &mut b, false));
    }

    #[test]
    fn random_contacts_conserve_momentum_stop_the_approach_and_push_apart() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let classes = [VehicleClass::S, VehicleClass::M, VehicleClass::L, VehicleClass::XL];
        let (mut touched, mut worst) = (0, 0.0f64);
        for _ in 0..5000 {
            let random_car = |rng: &mut rand_chacha::ChaCha8Rng| {
                let class = classes[rng.random_range(0..4)];
                let p = Vec2::new(rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0));
                let h = rng.random_range(-3.2..3.2);
                let v = Vec2::new(rng.random_range(-15.0..15.0), rng.random_range(-15.0..15.0));
                let mut c = Vehicle::new(class.nominal_params(), p, h);
                c.set_state(&KinematicState {
                    position: p,
                    heading: h,
                    velocity: v,
                    yaw_rate: rng.random_range(-1.0..1.0),
                    body_position: p,
                    body_heading: h,
                    ..Default::default()
                });
                c
            };
            let (mut a, mut b) = (random_car(&mut rng), random_car(&mut rng));
            let obb = |v: &Vehicle| Obb::new(v.body_pos, v.body_heading, v.params.length, v.params.width);
            let Some((n, depth, point)) = penetration(&obb(&a), &obb(&b)) else {
                assert!(!resolve_contact(&mut a, &mut b, false));
                continue;
            };
            touched += 1;
            let (ca, cb) = (a.body_pos, b.body_pos);
            // Linear and angular momentum about the origin, at the pre-push centres.
            let momentum = |a: &Vehicle, b: &Vehicle| {
                let lin = a.vel * a.d.mass + b.vel * b.d.mass;
                let ang = a.d.mass * ca.cross(a.vel) + a.d.i_yaw * a.yaw_rate + b.d.mass * cb.cross(b.vel) + b.d.i_yaw * b.yaw_rate;
                (lin, ang)
            };
            let (l0, w0) = momentum(&a, &b);
            let at = |v: &Vehicle, c: Vec2| v.vel + Vec2::new(-v.yaw_rate * (point - c).y, v.yaw_rate * (point - c).x);
            let before = (at(&b, cb) - at(&a, ca)).dot(n);
            assert!(resolve_contact(&mut a, &mut b, false));
            let (l1, w1) = momentum(&a, &b);
            assert!((l1 - l0).norm() <= 1e-9 * l0.norm().max(1.0), "linear momentum");
            assert!((w1 - w0).abs() <= 1e-9 * w0.abs().max(1.0), "angular momentum");
            // Next to no approach left at the contact point (friction, solved in turn with the
            // normal impulse, can leave a little).
            let after = (at(&b, cb) - at(&a, ca)).dot(n);
            worst = worst.max(-after / before.abs().max(1e-9));
            assert!(after >= -1e-5 * before.abs() - 1e-9, "still approaching: {after} from {before}");
            // Pushed apart along n by 0.8 of the depth.
            let apart = (b.body_pos - a.body_pos).dot(n) - (cb - ca).dot(n);
            assert!((apart - 0.8 * depth).abs() < 1e-9, "push {apart} for depth {depth}");
            assert!(a.vel.x.is_finite() && a.yaw_rate.is_finite() && b.vel.x.is_finite() && b.yaw_rate.is_finite());
        }
        assert!(touched > 1000, "the random pairs touch: {touched}");
        eprintln!("{touched} contacts; worst approach left: {worst:.2e} of the initial");
    }

    #[test]
    fn an_off_centre_hit_spins_the_struck_car() {
        // a drives into b's rear left corner region: b gets a yaw rate, total momentum kept.
        let (mut a, mut b) = (car(0.0, 1.2, 0.0, Vec2::new(6.0, 0.0)), car(4.5, 0.0, 0.0, Vec2::default()));
        let p0 = a.vel + b.vel;
        assert!(resolve_contact(&mut a, &mut b, false));
        assert!(((a.vel + b.vel) - p0).norm() < 1e-9);
        assert!(b.yaw_rate.abs() > 0.01 && b.vel.x > 0.0, "{} {:?}", b.yaw_rate, b.vel);
    }
}
