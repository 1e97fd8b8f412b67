//! Vehicle dynamics of the Bullet raycast vehicle that MetaDrive 0.4.3 drives
//! (docs/metadrive-task.md#time-and-actions), in two models ([`VehicleModel`]):
//!
//! * **raycast** (`raycast.rs`, the default for the ego and traffic): the chassis in 3D on four
//!   sprung wheel rays, stepped in Bullet 2.84's order with Bullet's formulas and constants,
//!   nothing fitted. It retraces MetaDrive's recorded traces to millimetres
//!   (`crates/sim/tests/vehicle_dynamics.rs`).
//! * **planar** (below; with `crest_raycast_ego` / `crest_raycast_traffic` false, and for
//!   pushed broken-down cars): the same impulses reduced to the plane, with quasi-static load
//!   transfer and four fitted constants. Cheaper per substep; it drifts by metres over a few
//!   hundred steps of turning.
//!
//! A [`Vehicle`] keeps the planar view (pose, velocity, yaw rate) for its callers either way:
//! contacts between substeps change it, and the raycast model's chassis follows.
//!
//! # The planar model
//!
//! The chassis is a rigid body in the plane (position, heading, velocity, yaw rate) with
//! four wheel contacts at `(+front_wheelbase | -rear_wheelbase, ±half_track)` in the body frame
//! (x forward, y left). Each env step holds the action for [`DECISION_REPEAT`] = 5 substeps
//! of [`PHYSICS_DT`] = 0.02 s. One substep follows the order of Bullet's
//! `btDiscreteDynamicsWorld` + `btRaycastVehicle::updateFriction`, reduced to the plane:
//!
//! 1. integrate the pose with the current velocity (`pos += v dt`, `heading += r dt`);
//! 2. per wheel, with `f`/`a` the wheel's forward/axle (left) unit vectors (front wheels turned
//!    by `steering · max_steering`, positive = left) and `v_c` the contact-point velocity:
//!    * side impulse `S = -c_side · (v_c·a) · m_eff(a)` — Bullet's `resolveSingleBilateral`
//!      with contact damping `c_side` (nominally 0.2) and the effective mass
//!      `m_eff(n) = 1 / (1/m + (h n_y)²/I_roll + (h n_x)²/I_pitch + (x n_y − y n_x)²/I_yaw)`
//!      at the contact point `h` below the centre of mass, with the chassis inertia of
//!      Bullet's compound-shape AABB box;
//!    * forward impulse `F = engine · dt` when the engine force is non-zero, otherwise the
//!      rolling-friction brake `clamp(-(v_c·f) · m_eff(f) / 4, ±brake)` (`brake` is an
//!      impulse per substep: 2.0 at throttle ≥ 0, `|a1| · max_brake_force` when braking);
//!    * friction ellipse: with `P = μ F_z dt`, if `(F/2)² + S² > P²` both impulses are scaled
//!      by `P / sqrt((F/2)² + S²)` (Bullet's `fwdFactor` 0.5 / skid rule).
//! 3. apply all impulses at once to the body (yaw moments from the horizontal lever arms).
//!
//! Wheel loads `F_z` are the static axle split (`m g l_r / 2L` front, `m g l_f / 2L` rear) plus
//! quasi-static pitch and roll transfer from the previous substep's impulses: forward impulses
//! act at lever `h`, side impulses at `roll_influence · h` (Bullet's roll influence 0.5);
//! pitch moment `M_p` moves `M_p / 2L` per wheel front↔rear, roll moment `M_r` moves
//! `M_r / 4 t` per wheel left↔right. `h` = suspension rest length 0.4 − static compression
//! g/160 (stiffness 40 per unit mass) + `chassis_to_wheel_axis`.
//!
//! **Reported pose.** Bullet reports bodies through motion-state interpolation with latency
//! (`m_latencyMotionStateInterpolation`): the pose MetaDrive reads back after a step is the
//! body pose *one substep earlier*. [`Vehicle::position`] and [`Vehicle::heading`] return that
//! reported pose (it is what MetaDrive's observations and collision checks see);
//! [`Vehicle::velocity`] is the current body velocity, as in MetaDrive.
//!
//! **Approximated / dropped** (relative to Bullet): no suspension dynamics (vertical, pitch and
//! roll motion are not simulated; load transfer is quasi-static), no roll/pitch-rate
//! contributions to contact velocities, the planar frame never tilts, terrain is flat,
//! no chassis–world collisions (handled elsewhere), and Bullet's float32 arithmetic is not
//! reproduced. After a full stop Bullet's brake limit-cycles (the car creeps backwards at
//! ≈0.07 m/s with reported speed flickering 0.4–0.9 km/h); this model rests at 0.
//!
//! # Fitted constants
//!
//! Four multipliers on the nominal Bullet constants ([`SIDE_DAMPING`], [`ROLL_TRANSFER_GAIN`],
//! [`PITCH_TRANSFER_GAIN`], [`FRICTION_GAIN`]) were fitted offline in Python with
//! `scipy.optimize.least_squares` (soft-L1 loss, f_scale 3, from the nominal values
//! 0.2 / 1 / 1 / 1) to the MetaDrive 0.4.3 traces in `crates/sim/tests/fixtures/dyn_*.csv`
//! (recorded by `python/fixtures/dynamics_fixtures.py`; all "default"-class traces except the 750/850 N
//! throttle runs), replaying each trace's actions open loop and minimising, every third step,
//! heading error / 0.05 rad, speed error / 1 km/h, position error / 2 m and yaw-rate error /
//! 0.05 rad/s, each trace weighted by 1/sqrt(length). The nominal constants already give a
//! cost of 1.92; the fit reaches 1.33. Measured gaps per trace are asserted in
//! `crates/sim/tests/vehicle_dynamics.rs`.

mod contact;
mod params;
mod raycast;

pub use contact::{CHASSIS_FRICTION, resolve_contact};
pub use params::{ParamRange, TRAFFIC_CLASSES, VehicleClass, VehicleParams};
pub use raycast::{DAMPING_COMPRESSION, DAMPING_RELAXATION, MAX_SUSPENSION_FORCE, MAX_SUSPENSION_TRAVEL};

/// Which dynamics a [`Vehicle`] integrates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VehicleModel {
    /// The planar approximation with quasi-static load transfer and fitted constants (this
    /// module's docs); the fallback of the env keys `crest_raycast_ego` and `crest_raycast_traffic`.
    Planar,
    /// The chassis in 3D on four sprung wheel rays, as Bullet's raycast vehicle
    /// (`raycast.rs`); the ego's default.
    Raycast,
}

use crate::geom::{Vec2, wrap_angle};

/// Bullet physics substep [s] (`physics_world_step_size`).
pub const PHYSICS_DT: f64 = 0.02;
/// Physics substeps per env step (`decision_repeat`).
pub const DECISION_REPEAT: usize = 5;
/// Duration of one env step [s].
pub const STEP_DT: f64 = PHYSICS_DT * DECISION_REPEAT as f64;
/// Gravity [m/s²].
pub const GRAVITY: f64 = 9.81;
/// Brake impulse per wheel and substep applied whenever throttle ≥ 0 [N s]
/// (docs/metadrive-task.md#time-and-actions). Bullet ignores it while the engine force is non-zero.
pub const IDLE_BRAKE: f64 = 2.0;
/// Bullet raycast-vehicle suspension rest length (Panda3D `create_wheel` default) [m].
pub const SUSPENSION_REST_LENGTH: f64 = 0.4;
/// MetaDrive `SUSPENSION_STIFFNESS` (Bullet scales it by the chassis mass) [1/s²].
pub const SUSPENSION_STIFFNESS: f64 = 40.0;
/// Bullet roll influence of the side impulses (MetaDrive `setRollInfluence(0.5)`) [-].
pub const ROLL_INFLUENCE: f64 = 0.5;
/// Bullet's weight of the forward impulse in the friction ellipse (`fwdFactor`) [-].
pub const FORWARD_FRICTION_FACTOR: f64 = 0.5;
/// Side-impulse contact damping: fraction of a wheel's lateral contact velocity removed per
/// substep (Bullet `resolveSingleBilateral` uses 0.2). **Fitted**: 0.2017.
pub const SIDE_DAMPING: f64 = 0.2017;
/// Multiplier on the quasi-static roll (left/right) load transfer. **Fitted**: 1.0516.
pub const ROLL_TRANSFER_GAIN: f64 = 1.0516;
/// Multiplier on the quasi-static pitch (front/rear) load transfer. **Fitted**: 1.0592.
pub const PITCH_TRANSFER_GAIN: f64 = 1.0592;
/// Multiplier on `wheel_friction` in the friction ellipse. **Fitted**: 0.99289
/// (effective μ 0.8936 for the default car's 0.9).
pub const FRICTION_GAIN: f64 = 0.99289;

/// Constants derived once from [`VehicleParams`].
#[derive(Debug, Clone, Copy)]
struct Derived {
    mass: f64,
    i_yaw: f64,
    /// Contact point below the centre of mass [m].
    h: f64,
    wheel: [Vec2; 4],
    static_load: [f64; 4],
    /// 1 / m_eff of the rear wheels along (forward, axle), and of the front wheels' axle at zero steer.
    inv_m_rear: [(f64, f64); 2],
    i_roll: f64,
    i_pitch: f64,
    mu: f64,
    max_steer: f64,
    wheelbase: f64,
    half_track: f64,
}

impl Derived {
    fn new(p: &VehicleParams) -> Self {
        let (l, w, h_box) = (p.length, p.width, p.height);
        let m = p.mass;
        // Bullet's btCompoundShape inertia: a solid box of the compound AABB.
        let i_yaw = m / 12.0 * (l * l + w * w);
        let i_roll = m / 12.0 * (w * w + h_box * h_box);
        let i_pitch = m / 12.0 * (l * l + h_box * h_box);
        let h = SUSPENSION_REST_LENGTH - GRAVITY / (4.0 * SUSPENSION_STIFFNESS) + p.chassis_to_wheel_axis;
        let (lf, lr, t) = (p.front_wheelbase, p.rear_wheelbase, p.half_track);
        let wheelbase = lf + lr;
        let wheel = [Vec2::new(lf, t), Vec2::new(lf, -t), Vec2::new(-lr, t), Vec2::new(-lr, -t)];
        let front = m * GRAVITY * lr / (2.0 * wheelbase);
        let rear = m * GRAVITY * lf / (2.0 * wheelbase);
        let mut d = Self {
            mass: m,
            i_yaw,
            h,
            wheel,
            static_load: [front, front, rear, rear],
            inv_m_rear: [(0.0, 0.0); 2],
            i_roll,
            i_pitch,
            mu: p.wheel_friction * FRICTION_GAIN,
            max_steer: p.max_steering_rad(),
            wheelbase,
            half_track: t,
        };
        for k in 0..2 {
            let r = wheel[2 + k];
            d.inv_m_rear[k] = (d.inv_eff_mass(r, Vec2::new(1.0, 0.0)), d.inv_eff_mass(r, Vec2::new(0.0, 1.0)));
        }
        d
    }

    /// Bullet's impulse denominator `1/m + n·((I⁻¹(r×n))×r)` for a horizontal unit direction
    /// `n` at the contact point `(r.x, r.y, -h)` [1/kg].
    fn inv_eff_mass(&self, r: Vec2, n: Vec2) -> f64 {
        let roll = self.h * n.y;
        let pitch = self.h * n.x;
        let yaw = r.x * n.y - r.y * n.x;
        1.0 / self.mass + roll * roll / self.i_roll + pitch * pitch / self.i_pitch + yaw * yaw / self.i_yaw
    }
}

/// A vehicle's state as MetaDrive reports it, to place a vehicle with [`Vehicle::set_state`]
/// (e.g. to replay recorded states instead of integrating the dynamics).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct KinematicState {
    /// Reported position [m].
    pub position: Vec2,
    /// Reported heading [rad].
    pub heading: f64,
    /// World-frame velocity [m/s].
    pub velocity: Vec2,
    /// Yaw rate, counter-clockwise positive [rad/s].
    pub yaw_rate: f64,
    /// Normalised steering command in [-1, 1].
    pub steering: f64,
    /// Throttle (> 0) / brake (< 0) command in [-1, 1].
    pub throttle_brake: f64,
    /// Body (Bullet's current transform) position, one substep ahead of `position` [m].
    pub body_position: Vec2,
    /// Body heading [rad].
    pub body_heading: f64,
}

impl KinematicState {
    /// The state of a vehicle known by its reported pose and velocities only (e.g. recorded
    /// from MetaDrive, which does not expose Bullet's body transform): the body pose is
    /// estimated one substep ([`PHYSICS_DT`]) ahead, `position + velocity·dt`,
    /// `heading + yaw_rate·dt`.
    pub fn from_reported(position: Vec2, heading: f64, velocity: Vec2, yaw_rate: f64, steering: f64, throttle_brake: f64) -> Self {
        Self {
            position,
            heading,
            velocity,
            yaw_rate,
            steering,
            throttle_brake,
            body_position: position + velocity * PHYSICS_DT,
            body_heading: wrap_angle(heading + yaw_rate * PHYSICS_DT),
        }
    }
}

/// One vehicle: parameters plus dynamic state. Positions in world coordinates [m], heading
/// counter-clockwise from +x [rad].
#[derive(Debug, Clone)]
pub struct Vehicle {
    params: VehicleParams,
    d: Derived,
    /// Body pose (Bullet's current transform).
    body_pos: Vec2,
    body_heading: f64,
    /// Reported pose (Bullet's interpolated motion state: one substep behind).
    pos: Vec2,
    heading: f64,
    /// World-frame velocity [m/s].
    vel: Vec2,
    /// Yaw rate [rad/s].
    yaw_rate: f64,
    /// Pitch / roll moments of the last substep's wheel impulses [N m].
    pitch_moment: f64,
    roll_moment: f64,
    steering: f64,
    throttle_brake: f64,
    /// The 3D chassis of [`VehicleModel::Raycast`]; `None` for the planar model.
    chassis: Option<Chassis>,
}

/// The raycast model's rig and body, and the planar heading last written from it (to see
/// when a caller turned the vehicle).
#[derive(Debug, Clone, Copy)]
struct Chassis {
    rig: raycast::Rig,
    body: raycast::Body,
    yaw_written: f64,
}

/// What every substep of one env step applies ([`Vehicle::begin_step`]): the engine force
/// [N] and brake [N s] per wheel, and each wheel's (forward, axle) directions and inverse
/// effective masses.
#[derive(Debug, Clone, Copy)]
pub struct StepControls {
    /// Sine and cosine of the front-wheel angle.
    steer_sin_cos: (f64, f64),
    engine: f64,
    brake: f64,
    dirs: [(Vec2, Vec2); 4],
    inv_m: [(f64, f64); 4],
}

/// Clips an action component to [-1, 1]; NaN becomes 0.
fn clip_action(a: f64) -> f64 {
    if a.is_nan() { 0.0 } else { a.clamp(-1.0, 1.0) }
}

impl Vehicle {
    /// A vehicle at rest at `position` [m] with `heading` [rad], with the planar model.
    pub fn new(params: VehicleParams, position: Vec2, heading: f64) -> Self {
        Self::with_model(params, position, heading, VehicleModel::Planar)
    }

    /// A vehicle at rest at `position` [m] with `heading` [rad], integrating `model`.
    pub fn with_model(params: VehicleParams, position: Vec2, heading: f64, model: VehicleModel) -> Self {
        let chassis = match model {
            VehicleModel::Planar => None,
            VehicleModel::Raycast => {
                let rig = raycast::Rig::new(&params);
                Some(Chassis { rig, body: raycast::Body::at_rest(position, 0.0, heading), yaw_written: 0.0 })
            }
        };
        let mut v = Self {
            params,
            d: Derived::new(&params),
            body_pos: position,
            body_heading: heading,
            pos: position,
            heading,
            vel: Vec2::default(),
            yaw_rate: 0.0,
            pitch_moment: 0.0,
            roll_moment: 0.0,
            steering: 0.0,
            throttle_brake: 0.0,
            chassis,
        };
        v.reset(position, heading);
        v
    }

    /// The dynamics this vehicle integrates.
    pub fn model(&self) -> VehicleModel {
        if self.chassis.is_some() { VehicleModel::Raycast } else { VehicleModel::Planar }
    }

    /// Puts the vehicle at rest at `position` [m] with `heading` [rad] (MetaDrive spawn: with
    /// the raycast model, level and half the chassis height above the ground, from where it
    /// settles on its springs).
    pub fn reset(&mut self, position: Vec2, heading: f64) {
        let heading = wrap_angle(heading);
        if let Some(ch) = &mut self.chassis {
            ch.body = raycast::Body::at_rest(position, 0.5 * self.params.height, heading);
            ch.yaw_written = heading;
        }
        self.body_pos = position;
        self.body_heading = heading;
        self.pos = position;
        self.heading = heading;
        self.vel = Vec2::default();
        self.yaw_rate = 0.0;
        self.pitch_moment = 0.0;
        self.roll_moment = 0.0;
        self.steering = 0.0;
        self.throttle_brake = 0.0;
    }

    /// Puts the vehicle in `state` (reported and body pose, velocities, commands);
    /// load-transfer moments are cleared, and the raycast model's chassis is level at its rest
    /// height without roll or pitch motion, its vertical velocity the `g dt` a resting chassis
    /// carries after a substep (its springs' impulse meets the next substep's gravity). The
    /// next [`Vehicle::step`] integrates from there.
    pub fn set_state(&mut self, state: &KinematicState) {
        if let Some(ch) = &mut self.chassis {
            let heading = wrap_angle(state.body_heading);
            ch.body = raycast::Body::at_rest(state.body_position, ch.rig.rest_height(), heading);
            ch.body.vel = raycast::V3::new(state.velocity.x, state.velocity.y, GRAVITY * PHYSICS_DT);
            ch.body.ang = raycast::V3::new(0.0, 0.0, state.yaw_rate);
            ch.yaw_written = heading;
        }
        self.body_pos = state.body_position;
        self.body_heading = wrap_angle(state.body_heading);
        self.pos = state.position;
        self.heading = wrap_angle(state.heading);
        self.vel = state.velocity;
        self.yaw_rate = state.yaw_rate;
        self.pitch_moment = 0.0;
        self.roll_moment = 0.0;
        self.steering = state.steering;
        self.throttle_brake = state.throttle_brake;
    }

    /// The vehicle's state (the inverse of [`Vehicle::set_state`] but for the load-transfer
    /// moments).
    pub fn state(&self) -> KinematicState {
        KinematicState {
            position: self.pos,
            heading: self.heading,
            velocity: self.vel,
            yaw_rate: self.yaw_rate,
            steering: self.steering,
            throttle_brake: self.throttle_brake,
            body_position: self.body_pos,
            body_heading: self.body_heading,
        }
    }

    /// Body position: Bullet's current transform, one substep ahead of the reported
    /// [`Vehicle::position`] (what ray casts and contact tests see) [m].
    pub fn body_position(&self) -> Vec2 {
        self.body_pos
    }

    /// Body heading [rad] (see [`Vehicle::body_position`]).
    pub fn body_heading(&self) -> f64 {
        self.body_heading
    }

    /// Sets the world-frame velocity [m/s] (e.g. to spawn a moving car).
    pub fn set_velocity(&mut self, velocity: Vec2) {
        self.vel = velocity;
    }

    /// The vehicle's parameters.
    pub fn params(&self) -> &VehicleParams {
        &self.params
    }

    /// Position of the chassis origin (centre of mass) as MetaDrive reports it [m].
    pub fn position(&self) -> Vec2 {
        self.pos
    }

    /// Heading as MetaDrive reports it [rad], in [-pi, pi).
    pub fn heading(&self) -> f64 {
        self.heading
    }

    /// Unit vector along the reported heading.
    pub fn heading_dir(&self) -> Vec2 {
        Vec2::from_heading(self.heading)
    }

    /// World-frame velocity [m/s].
    pub fn velocity(&self) -> Vec2 {
        self.vel
    }

    /// Speed, the norm of the planar velocity [m/s].
    pub fn speed(&self) -> f64 {
        self.vel.norm()
    }

    /// Speed [km/h] (MetaDrive `speed_km_h`).
    pub fn speed_km_h(&self) -> f64 {
        self.vel.norm() * 3.6
    }

    /// Yaw rate, counter-clockwise positive [rad/s].
    pub fn yaw_rate(&self) -> f64 {
        self.yaw_rate
    }

    /// Last normalised steering command in [-1, 1] (MetaDrive `vehicle.steering`).
    pub fn steering(&self) -> f64 {
        self.steering
    }

    /// Last throttle (> 0) / brake (< 0) command in [-1, 1].
    pub fn throttle_brake(&self) -> f64 {
        self.throttle_brake
    }

    /// One env step (0.1 s): clips `action = [steering, throttle_brake]` to [-1, 1]² and holds
    /// it for [`DECISION_REPEAT`] substeps. Does not allocate.
    pub fn step(&mut self, action: [f64; 2]) {
        let c = self.begin_step(action);
        for _ in 0..DECISION_REPEAT {
            self.substep(&c);
        }
        self.end_step();
    }

    /// The first part of [`Vehicle::step`], for stepping several vehicles substep by substep
    /// (e.g. to resolve their contacts between substeps, [`resolve_contact`]): takes the
    /// action and returns what every substep of this env step applies. Then call
    /// [`Vehicle::substep`] [`DECISION_REPEAT`] times and [`Vehicle::end_step`] once.
    pub fn begin_step(&mut self, action: [f64; 2]) -> StepControls {
        let steering = clip_action(action[0]);
        let tb = clip_action(action[1]);
        self.steering = steering;
        self.throttle_brake = tb;
        // Engine cut-off is checked once per env step, on the speed before it
        // (docs/metadrive-task.md#time-and-actions).
        let (engine, brake) = if tb >= 0.0 {
            let e = if self.speed_km_h() > self.params.max_speed_km_h { 0.0 } else { self.params.max_engine_force * tb };
            (e, IDLE_BRAKE)
        } else {
            (0.0, -tb * self.params.max_brake_force)
        };
        let delta = steering * self.d.max_steer;
        let (sd, cd) = delta.sin_cos();
        let ff = Vec2::new(cd, sd);
        let fa = Vec2::new(-sd, cd);
        let dirs = [(ff, fa), (ff, fa), (Vec2::new(1.0, 0.0), Vec2::new(0.0, 1.0)), (Vec2::new(1.0, 0.0), Vec2::new(0.0, 1.0))];
        let mut inv_m = [(0.0, 0.0); 4];
        for (k, im) in inv_m.iter_mut().enumerate() {
            *im = if k < 2 {
                (self.d.inv_eff_mass(self.d.wheel[k], ff), self.d.inv_eff_mass(self.d.wheel[k], fa))
            } else {
                self.d.inv_m_rear[k - 2]
            };
        }
        StepControls { steer_sin_cos: (sd, cd), engine, brake, dirs, inv_m }
    }

    /// The end of [`Vehicle::step`], after its substeps.
    pub fn end_step(&mut self) {
        self.body_heading = wrap_angle(self.body_heading);
        self.heading = wrap_angle(self.heading);
        if let Some(ch) = &mut self.chassis {
            ch.yaw_written = self.body_heading;
        }
    }

    /// One physics substep ([`PHYSICS_DT`]) under `c` (from [`Vehicle::begin_step`]).
    pub fn substep(&mut self, c: &StepControls) {
        let (engine, brake, dirs, inv_m) = (c.engine, c.brake, &c.dirs, &c.inv_m);
        let dt = PHYSICS_DT;
        let d = &self.d;
        // Reported pose lags one substep (motion-state interpolation latency).
        self.pos = self.body_pos;
        self.heading = self.body_heading;
        if let Some(ch) = &mut self.chassis {
            // The planar state is the caller's: contacts between substeps change it.
            let b = &mut ch.body;
            (b.pos.x, b.pos.y, b.vel.x, b.vel.y, b.ang.z) = (self.body_pos.x, self.body_pos.y, self.vel.x, self.vel.y, self.yaw_rate);
            let turned = wrap_angle(self.body_heading - ch.yaw_written);
            if turned != 0.0 {
                b.turn(turned);
            }
            b.substep(&ch.rig, &raycast::Controls { steer_sin_cos: c.steer_sin_cos, engine: c.engine, brake: c.brake });
            self.body_pos = Vec2::new(b.pos.x, b.pos.y);
            self.body_heading = b.yaw();
            ch.yaw_written = self.body_heading;
            self.vel = Vec2::new(b.vel.x, b.vel.y);
            self.yaw_rate = b.ang.z;
            return;
        }
        // Integrate the pose, then compute wheel impulses on the new pose (Bullet order).
        self.body_pos = self.body_pos + self.vel * dt;
        self.body_heading += self.yaw_rate * dt;
        // Body-frame velocity: `vel.rotate(-body_heading)`, with the sine and cosine shared
        // with the rotation back below (sin is odd and cos even, exactly, in libm).
        let (sn, cs) = self.body_heading.sin_cos();
        let u = Vec2::new(cs * self.vel.x + sn * self.vel.y, cs * self.vel.y - sn * self.vel.x);
        let r = self.yaw_rate;

        // Quasi-static wheel loads [N].
        let pitch_dl = -self.pitch_moment / (2.0 * d.wheelbase) * PITCH_TRANSFER_GAIN;
        let roll_dl = self.roll_moment / (4.0 * d.half_track) * ROLL_TRANSFER_GAIN;
        let mut load = d.static_load;
        load[0] += pitch_dl - roll_dl;
        load[1] += pitch_dl + roll_dl;
        load[2] += -pitch_dl - roll_dl;
        load[3] += -pitch_dl + roll_dl;

        let mut fwd = [0.0; 4];
        let mut side = [0.0; 4];
        for k in 0..4 {
            let w = d.wheel[k];
            let (f, a) = dirs[k];
            let vc = Vec2::new(u.x - r * w.y, u.y + r * w.x);
            let (inv_f, inv_a) = inv_m[k];
            let mut s = -SIDE_DAMPING * vc.dot(a) / inv_a;
            let mut fi = if engine != 0.0 { engine * dt } else { (-vc.dot(f) / inv_f / 4.0).clamp(-brake, brake) };
            let max_imp = load[k].max(0.0) * dt * d.mu;
            let x = fi * FORWARD_FRICTION_FACTOR;
            let imp2 = x * x + s * s;
            if imp2 > max_imp * max_imp {
                let skid = max_imp / imp2.sqrt();
                fi *= skid;
                s *= skid;
            }
            fwd[k] = fi;
            side[k] = s;
        }

        let mut p = Vec2::default();
        let mut mz = 0.0;
        let (mut pf, mut ps) = (Vec2::default(), Vec2::default());
        for k in 0..4 {
            let (f, a) = dirs[k];
            let jf = f * fwd[k];
            let js = a * side[k];
            let j = jf + js;
            pf = pf + jf;
            ps = ps + js;
            p = p + j;
            mz += d.wheel[k].cross(j);
        }
        let u = u + p * (1.0 / d.mass);
        self.yaw_rate += mz / d.i_yaw;
        self.pitch_moment = (pf.x * d.h + ps.x * d.h * ROLL_INFLUENCE) / dt;
        self.roll_moment = (pf.y * d.h + ps.y * d.h * ROLL_INFLUENCE) / dt;
        self.vel = Vec2::new(cs * u.x - sn * u.y, sn * u.x + cs * u.y);
    }
}
