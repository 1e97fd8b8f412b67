//! MetaDrive's IDM longitudinal law and PID lane keeping (docs/metadrive-task.md#traffic), as
//! pure functions.
//!
//! Units are those MetaDrive's `IDMPolicy` mixes: speeds in **km/h**, distances in **m**.
//! With `v` the own speed [km/h], `v0` the target speed [km/h], `d` the centre-to-centre gap
//! to the front object along the lane [m] and `dv` the closing speed [km/h]:
//!
//! ```text
//!   u  = 1 · (1 − (v / v0)^δ) − (d* / d)²          (second term only with a front object)
//!   d* = d0 + v·T + v·dv / (2·sqrt(a·b))
//!   δ = 10, d0 = 10 m, T = 1.5, a·b = 1·5
//! ```
//!
//! `u` is used unclipped as the normalised throttle/brake command (the vehicle clips it).

/// Cruise speed of traffic [km/h] (`NORMAL_SPEED`).
pub const NORMAL_SPEED_KMH: f64 = 30.0;
/// Target speed while waiting for a forced lane change [km/h] (`CREEP_SPEED`).
pub const CREEP_SPEED_KMH: f64 = 5.0;
/// Free-road exponent δ (`DELTA`).
pub const DELTA: f64 = 10.0;
/// Jam distance d0 [m] (`DISTANCE_WANTED`).
pub const DISTANCE_WANTED: f64 = 10.0;
/// Time headway T (`TIME_WANTED`) [s, but multiplied by km/h as coded].
pub const TIME_WANTED: f64 = 1.5;
/// Acceleration factor a (`ACC_FACTOR`).
pub const ACC_FACTOR: f64 = 1.0;
/// Deceleration factor (`DEACC_FACTOR`, negative).
pub const DEACC_FACTOR: f64 = -5.0;
/// Front/back search distance along lanes [m] (`MAX_LONG_DIST`).
pub const MAX_LONG_DIST: f64 = 30.0;
/// Speed assumed for a free adjacent lane when comparing lanes [km/h] (`MAX_SPEED`).
pub const MAX_SPEED_KMH: f64 = 100.0;
/// Steps between optional lane changes (`LANE_CHANGE_FREQ`).
pub const LANE_CHANGE_FREQ: u32 = 50;
/// Speed gain an adjacent lane must offer to overtake [km/h] (`LANE_CHANGE_SPEED_INCREASE`).
pub const LANE_CHANGE_SPEED_INCREASE: f64 = 10.0;
/// Free distance needed in the target lane, front and back [m] (`SAFE_LANE_CHANGE_DISTANCE`).
pub const SAFE_LANE_CHANGE_DISTANCE: f64 = 15.0;
/// Radius of the broad phase collecting surrounding objects [m] (lidar distance).
pub const SURROUNDING_RADIUS: f64 = 50.0;

/// MetaDrive `not_zero`: keeps `x` away from 0 by at least `eps`, preserving its sign.
pub fn not_zero(x: f64, eps: f64) -> f64 {
    if x.abs() > eps {
        x
    } else if x >= 0.0 {
        eps
    } else {
        -eps
    }
}

/// Desired gap d* [m] for own speed `v_kmh` [km/h] and closing speed `dv_kmh` [km/h]
/// (own velocity minus front velocity, projected on the own heading).
pub fn desired_gap(v_kmh: f64, dv_kmh: f64) -> f64 {
    let ab = -ACC_FACTOR * DEACC_FACTOR;
    DISTANCE_WANTED + v_kmh * TIME_WANTED + v_kmh * dv_kmh / (2.0 * ab.sqrt())
}

/// IDM command for own speed `v_kmh` [km/h], target speed `target_kmh` [km/h] and an optional
/// front object `(gap [m], closing speed [km/h])`. Unclipped normalised throttle (+) / brake (−).
pub fn acceleration(v_kmh: f64, target_kmh: f64, front: Option<(f64, f64)>) -> f64 {
    let v0 = not_zero(target_kmh, 1e-2);
    let mut u = ACC_FACTOR * (1.0 - (v_kmh.max(0.0) / v0).powf(DELTA));
    if let Some((d, dv)) = front {
        let ratio = desired_gap(v_kmh, dv) / not_zero(d, 1e-2);
        u -= ACC_FACTOR * ratio * ratio;
    }
    u
}

/// MetaDrive's discrete PID (`PIDController`): accumulates the error sum and difference per
/// call. [`Pid::correction`] returns `kp·e + ki·Σe + kd·Δe` for the error `e` it is given,
/// i.e. MetaDrive's `get_result` applied to the negated error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pid {
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain (per step).
    pub ki: f64,
    /// Derivative gain (per step).
    pub kd: f64,
    p: f64,
    i: f64,
}

impl Pid {
    /// Heading controller gains (1.7, 0.01, 3.5) [1/rad].
    pub const HEADING: Pid = Pid::new(1.7, 0.01, 3.5);
    /// Lateral controller gains (0.3, 0.002, 0.05) [1/m].
    pub const LATERAL: Pid = Pid::new(0.3, 0.002, 0.05);

    /// A controller with zero state.
    pub const fn new(kp: f64, ki: f64, kd: f64) -> Self {
        Self { kp, ki, kd, p: 0.0, i: 0.0 }
    }

    /// Feeds error `e` and returns `kp·e + ki·Σe + kd·(e − e_prev)`.
    pub fn correction(&mut self, e: f64) -> f64 {
        self.i += e;
        let d = e - self.p;
        self.p = e;
        self.kp * e + self.ki * self.i + self.kd * d
    }

    /// Clears the accumulated state.
    pub fn reset(&mut self) {
        self.p = 0.0;
        self.i = 0.0;
    }
}

/// Steering command (+ = left) of MetaDrive's lane keeping: heading PID on
/// `wrap(φ_lane(s+1) − θ)` [rad] plus lateral PID on the lateral offset `r` [m] (+ right of
/// the lane, so a car right of the lane steers left).
pub fn steering(heading_pid: &mut Pid, lateral_pid: &mut Pid, heading_error: f64, lateral_right: f64) -> f64 {
    heading_pid.correction(heading_error) + lateral_pid.correction(lateral_right)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_road_values() {
        // docs/metadrive-task.md#traffic: u = 1 − (v/30)^10.
        assert_eq!(acceleration(0.0, 30.0, None), 1.0);
        assert!((acceleration(15.0, 30.0, None) - (1.0 - 0.5f64.powi(10))).abs() < 1e-15);
        assert!(acceleration(30.0, 30.0, None).abs() < 1e-15);
        assert!((acceleration(33.0, 30.0, None) - (1.0 - 1.1f64.powi(10))).abs() < 1e-12);
        // Creep target: at 5 km/h the free term vanishes.
        assert!(acceleration(5.0, CREEP_SPEED_KMH, None).abs() < 1e-15);
    }

    #[test]
    fn desired_gap_and_front_term_by_hand() {
        // v = 20 km/h, dv = 4 km/h: d* = 10 + 20·1.5 + 20·4/(2·sqrt 5) = 40 + 17.888544 = 57.888544 m.
        let ds = desired_gap(20.0, 4.0);
        assert!((ds - (40.0 + 80.0 / (2.0 * 5f64.sqrt()))).abs() < 1e-12);
        assert!((ds - 57.888_543_82).abs() < 1e-6);
        // Gap 25 m: u = 1 − (20/30)^10 − (57.888544/25)² = 0.982658 − 5.361733 = −4.379075.
        let u = acceleration(20.0, 30.0, Some((25.0, 4.0)));
        assert!((u - (-4.379_075_14)).abs() < 1e-6, "{u}");
        // At rest behind a stopped car 20 m ahead: d* = d0 = 10, u = 1 − 0.25 = 0.75.
        assert!((acceleration(0.0, 30.0, Some((20.0, 0.0))) - 0.75).abs() < 1e-15);
        // Negative gap is kept away from zero, sign preserved.
        assert_eq!(not_zero(0.0, 1e-2), 1e-2);
        assert_eq!(not_zero(-1e-3, 1e-2), -1e-2);
    }

    #[test]
    fn pid_accumulates() {
        let mut p = Pid::HEADING;
        // First call: Δe = e.
        assert!((p.correction(0.1) - (1.7 * 0.1 + 0.01 * 0.1 + 3.5 * 0.1)).abs() < 1e-15);
        // Second call with the same error: Σe = 0.2, Δe = 0.
        assert!((p.correction(0.1) - (0.17 + 0.002)).abs() < 1e-15);
        p.reset();
        assert_eq!(p.correction(0.0), 0.0);
    }
}
