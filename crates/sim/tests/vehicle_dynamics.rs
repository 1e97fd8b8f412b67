//! Vehicle dynamics vs real MetaDrive 0.4.3 traces (`tests/fixtures/dyn_*.csv`, recorded by
//! `python/fixtures/dynamics_fixtures.py`), and the measured numbers of
//! docs/metadrive-task.md#measured-dynamics.
//!
//! Each fixture's actions are replayed open loop from the recorded initial pose; the asserted
//! tolerances are the measured gaps rounded up (roughly +25 %), so a regression shows.

use crest_sim::geom::{Vec2, wrap_angle};
use crest_sim::vehicle::{Vehicle, VehicleClass, VehicleModel, VehicleParams};

/// One recorded row: action applied at this step and the state after it.
#[derive(Debug, Clone, Copy)]
struct Row {
    steering: f64,
    throttle: f64,
    x: f64,
    y: f64,
    heading: f64,
    speed_kmh: f64,
    yaw_rate: f64,
}

struct Trace {
    name: &'static str,
    meta: Vec<(String, String)>,
    rows: Vec<Row>,
}

impl Trace {
    fn parse(name: &'static str, text: &str) -> Self {
        let mut meta = Vec::new();
        let mut rows = Vec::new();
        let mut header: Option<Vec<&str>> = None;
        for line in text.lines() {
            if let Some(kv) = line.strip_prefix("# ") {
                let (k, v) = kv.split_once('=').expect("meta line is key=value");
                meta.push((k.to_string(), v.to_string()));
            } else if line.is_empty() {
                continue;
            } else if let Some(h) = &header {
                let vals: Vec<f64> = line.split(',').map(|s| s.parse().unwrap()).collect();
                let col = |n: &str| vals[h.iter().position(|c| *c == n).unwrap()];
                rows.push(Row {
                    steering: col("steering"),
                    throttle: col("throttle"),
                    x: col("x"),
                    y: col("y"),
                    heading: col("heading"),
                    speed_kmh: col("speed_kmh"),
                    yaw_rate: col("yaw_rate"),
                });
            } else {
                header = Some(line.split(',').collect());
            }
        }
        Self { name, meta, rows }
    }

    fn get(&self, key: &str) -> &str {
        &self.meta.iter().find(|(k, _)| k == key).unwrap_or_else(|| panic!("{}: no {key}", self.name)).1
    }

    fn num(&self, key: &str) -> f64 {
        self.get(key).parse().unwrap()
    }

    fn params(&self) -> VehicleParams {
        let class = VehicleClass::from_key(self.get("vehicle")).unwrap();
        let p = class.params_with(self.num("max_engine_force"), self.num("max_brake_force"));
        // The Rust class table must agree with what MetaDrive reported.
        for (key, ours) in [
            ("mass", p.mass),
            ("wheel_friction", p.wheel_friction),
            ("max_steering", p.max_steering_deg),
            ("max_speed_km_h", p.max_speed_km_h),
            ("length", p.length),
            ("width", p.width),
            ("height", p.height),
            ("front_wheelbase", p.front_wheelbase),
            ("rear_wheelbase", p.rear_wheelbase),
            ("half_track", p.half_track),
            ("tire_radius", p.tire_radius),
            ("chassis_to_wheel_axis", p.chassis_to_wheel_axis),
        ] {
            assert!((self.num(key) - ours).abs() < 1e-4, "{}: {key} {} vs {ours}", self.name, self.num(key));
        }
        p
    }
}

/// Gaps between replay and recording over a whole trace.
#[derive(Debug, Default, Clone, Copy)]
struct Gaps {
    max_pos: f64,
    final_pos: f64,
    max_speed: f64,
    mean_speed: f64,
    max_heading: f64,
    max_yaw_rate: f64,
}

fn replay(t: &Trace) -> (Gaps, Vec<Vehicle>) {
    replay_with(t, VehicleModel::Planar)
}

fn replay_with(t: &Trace, model: VehicleModel) -> (Gaps, Vec<Vehicle>) {
    let r0 = t.rows[0];
    let mut v = Vehicle::with_model(t.params(), Vec2::new(r0.x, r0.y), r0.heading, model);
    let mut g = Gaps::default();
    let mut states = vec![v.clone()];
    for r in &t.rows[1..] {
        v.step([r.steering, r.throttle]);
        let dp = (v.position() - Vec2::new(r.x, r.y)).norm();
        let ds = (v.speed_km_h() - r.speed_kmh).abs();
        g.max_pos = g.max_pos.max(dp);
        g.final_pos = dp;
        g.max_speed = g.max_speed.max(ds);
        g.mean_speed += ds;
        g.max_heading = g.max_heading.max(wrap_angle(v.heading() - r.heading).abs());
        g.max_yaw_rate = g.max_yaw_rate.max((v.yaw_rate() - r.yaw_rate).abs());
        states.push(v.clone());
    }
    g.mean_speed /= (t.rows.len() - 1) as f64;
    (g, states)
}

macro_rules! fixture {
    ($name:literal) => {
        Trace::parse($name, include_str!(concat!("fixtures/dyn_", $name, ".csv")))
    };
}

/// Tolerances: (max position [m], max speed [km/h], max heading [rad]).
fn check(t: &Trace, tol: (f64, f64, f64)) -> Gaps {
    check_with(t, VehicleModel::Planar, tol)
}

fn check_with(t: &Trace, model: VehicleModel, tol: (f64, f64, f64)) -> Gaps {
    let (g, _) = replay_with(t, model);
    println!(
        "{:<18} steps {:4}  pos max {:6.3} final {:6.3} m  speed max {:5.3} mean {:5.3} km/h  heading max {:5.3} rad  yaw rate max {:5.3} rad/s",
        t.name,
        t.rows.len() - 1,
        g.max_pos,
        g.final_pos,
        g.max_speed,
        g.mean_speed,
        g.max_heading,
        g.max_yaw_rate
    );
    assert!(g.max_pos <= tol.0, "{}: position gap {} > {}", t.name, g.max_pos, tol.0);
    assert!(g.max_speed <= tol.1, "{}: speed gap {} > {}", t.name, g.max_speed, tol.1);
    assert!(g.max_heading <= tol.2, "{}: heading gap {} > {}", t.name, g.max_heading, tol.2);
    g
}

#[test]
fn full_throttle_speed_curve() {
    for t in [fixture!("throttle_e750"), fixture!("throttle_e800"), fixture!("throttle_e850")] {
        check(&t, (0.06, 0.02, 1e-3));
    }
}

#[test]
fn braking_to_stop() {
    for (t, tol) in [
        (fixture!("brake_b80"), (0.5, 1.0, 1e-3)),
        (fixture!("brake_b130"), (0.5, 1.4, 1e-3)),
        (fixture!("brake_b180"), (0.4, 1.4, 1e-3)),
        (fixture!("brake_b130_t50"), (0.4, 1.0, 1e-3)),
        (fixture!("brake_b130_t20"), (0.1, 0.35, 1e-3)),
        (fixture!("brake_b130_t05"), (0.01, 0.01, 1e-3)),
        (fixture!("coast"), (0.01, 0.01, 1e-3)),
    ] {
        check(&t, tol);
    }
}

/// Braking distance from the start of the brake to standstill, model vs MetaDrive.
#[test]
fn braking_distance() {
    for (t, tol) in [
        (fixture!("brake_b80"), 0.5),
        (fixture!("brake_b130"), 0.5),
        (fixture!("brake_b180"), 0.5),
        (fixture!("brake_b130_t50"), 0.5),
        (fixture!("brake_b130_t20"), 0.2),
    ] {
        let (_, states) = replay(&t);
        let i0 = t.rows.iter().position(|r| r.throttle < 0.0).unwrap() - 1;
        // First step at which the recorded speed drops below 1.5 km/h.
        let stop = i0 + t.rows[i0..].iter().position(|r| r.speed_kmh < 1.5).unwrap();
        let real = t.rows[stop].x - t.rows[i0].x;
        let ours = states[stop].position().x - states[i0].position().x;
        println!("{:<18} braking distance: MetaDrive {real:.2} m, model {ours:.2} m", t.name);
        assert!((real - ours).abs() < tol, "{}: {real} vs {ours}", t.name);
    }
}

#[test]
fn constant_steering() {
    for (t, tol) in [
        (fixture!("steer_v10_s01"), (0.05, 0.01, 0.002)),
        (fixture!("steer_v10_s03"), (0.15, 0.06, 0.008)),
        (fixture!("steer_v10_s06"), (0.25, 0.15, 0.04)),
        (fixture!("steer_v10_s10"), (0.3, 0.2, 0.07)),
        (fixture!("steer_v30_s01"), (0.5, 0.15, 0.015)),
        (fixture!("steer_v30_s03"), (1.4, 0.85, 0.12)),
        (fixture!("steer_v30_sm03"), (1.4, 0.85, 0.12)),
        (fixture!("steer_v30_s06"), (0.5, 0.45, 0.03)),
        (fixture!("steer_v30_s10"), (0.5, 0.35, 0.04)),
        (fixture!("steer_v60_s01"), (3.0, 0.6, 0.075)),
        (fixture!("steer_v60_s03"), (2.1, 0.35, 0.05)),
        (fixture!("steer_v60_s06"), (2.3, 0.25, 0.1)),
        (fixture!("steer_v60_s10"), (1.4, 0.35, 0.095)),
        (fixture!("coast_turn"), (0.2, 0.22, 0.03)),
    ] {
        check(&t, tol);
    }
}

/// The constant-steering traces of the steady yaw-rate checks.
fn steady_turns() -> [Trace; 12] {
    [
        fixture!("steer_v10_s01"),
        fixture!("steer_v10_s03"),
        fixture!("steer_v10_s06"),
        fixture!("steer_v10_s10"),
        fixture!("steer_v30_s01"),
        fixture!("steer_v30_s03"),
        fixture!("steer_v30_s06"),
        fixture!("steer_v30_s10"),
        fixture!("steer_v60_s01"),
        fixture!("steer_v60_s03"),
        fixture!("steer_v60_s06"),
        fixture!("steer_v60_s10"),
    ]
}

/// Asserts `model`'s steady-state yaw rate (mean over the last 3 s of each constant-steering
/// trace) within `tol` of MetaDrive's, relative.
fn check_steady_yaw_rate(model: VehicleModel, tol: f64) {
    for t in steady_turns() {
        let (_, states) = replay_with(&t, model);
        let n = t.rows.len();
        let real: f64 = t.rows[n - 30..].iter().map(|r| r.yaw_rate).sum::<f64>() / 30.0;
        let ours: f64 = states[n - 30..].iter().map(|v| v.yaw_rate()).sum::<f64>() / 30.0;
        let rel = (ours - real).abs() / real.abs();
        println!("{:<18} steady yaw rate: MetaDrive {real:.5}, {model:?} {ours:.5} rad/s ({:.3} %)", t.name, rel * 100.0);
        assert!(rel < tol, "{}: {real} vs {ours}", t.name);
    }
}

/// The planar model's steady yaw rate, within 4 % of MetaDrive's.
#[test]
fn steady_state_yaw_rate() {
    check_steady_yaw_rate(VehicleModel::Planar, 0.04);
}

#[test]
fn random_actions() {
    for (t, tol) in [
        (fixture!("random_smooth"), (8.0, 0.85, 0.08)),
        (fixture!("random_uniform"), (0.2, 0.4, 0.02)),
        (fixture!("random_smooth_s"), (6.5, 1.3, 0.09)),
        (fixture!("random_smooth_m"), (8.7, 0.9, 0.07)),
        (fixture!("random_smooth_l"), (5.5, 2.8, 0.17)),
        (fixture!("random_smooth_xl"), (7.5, 3.6, 0.17)),
    ] {
        check(&t, tol);
    }
}

#[test]
fn replay_is_deterministic() {
    let t = fixture!("random_smooth");
    let (_, a) = replay(&t);
    let (_, b) = replay(&t);
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.position(), y.position());
        assert_eq!(x.heading(), y.heading());
        assert_eq!(x.velocity(), y.velocity());
    }
}

fn default_car(engine: f64, brake: f64) -> Vehicle {
    Vehicle::new(VehicleClass::Default.params_with(engine, brake), Vec2::new(5.0, 0.0), 0.0)
}

/// docs/metadrive-task.md#measured-dynamics [measured]: engine 759 N, full throttle from rest: 9.9,
/// 19.9, 29.8, 49.7, 79.5 km/h after 1, 2, 3, 5, 8 s; then hovers 80.3–81 km/h. (The recorded 0.4.3
/// traces hover in 79.94–81.03 km/h: +0.99 km/h steps with the engine on, −0.13 km/h with it cut,
/// so the saw tooth dips just below 80; asserted here as 79.85–81.05.)
#[test]
fn full_throttle_759_n_matches_the_measured_speeds() {
    let mut v = default_car(759.46, 89.46);
    let mut speeds = Vec::new();
    for _ in 0..200 {
        v.step([0.0, 1.0]);
        speeds.push(v.speed_km_h());
    }
    for (s, want) in [(1, 9.9), (2, 19.9), (3, 29.8), (5, 49.7), (8, 79.5)] {
        let got = speeds[s * 10 - 1];
        assert!((got - want).abs() < 0.1, "{s} s: {got} vs {want}");
    }
    for &s in &speeds[100..] {
        assert!((79.85..=81.05).contains(&s), "hover {s}");
    }
}

/// An earlier measurement (docs/metadrive-task.md#measured-dynamics) gave 11.0 / 22.1 / 33.1 km/h
/// at 1 / 2 / 3 s with 784 N. Re-measured on MetaDrive 0.4.3 (seed 1000, engine 783.99 N,
/// `a=[0,1]`): 10.26 / 20.53 / 30.79 km/h — the acceleration is exactly 4·F/m, so that 784 N line
/// is not reproduced; this test
/// asserts the re-measured values.
#[test]
fn full_throttle_784_n_matches_the_remeasured_speeds() {
    let mut v = default_car(783.99, 113.99);
    let mut speeds = Vec::new();
    for _ in 0..30 {
        v.step([0.0, 1.0]);
        speeds.push(v.speed_km_h());
    }
    for (s, want) in [(1, 10.26), (2, 20.53), (3, 30.79)] {
        let got = speeds[s * 10 - 1];
        assert!((got - want).abs() < 0.02, "{s} s: {got} vs {want}");
    }
}

/// docs/metadrive-task.md#measured-dynamics [measured]: full brake (89 N setting) from 80.2 km/h:
/// ~4.0 km/h per 0.1 s, stop in 20 steps (2 s).
#[test]
fn full_brake_89_n_stops_in_about_20_steps() {
    let mut v = default_car(759.46, 89.46);
    while v.speed_km_h() < 80.2 {
        v.step([0.0, 1.0]);
    }
    let mut prev = v.speed_km_h();
    let mut steps = 0;
    while v.speed_km_h() > 0.5 {
        v.step([0.0, -1.0]);
        steps += 1;
        let dv = prev - v.speed_km_h();
        if v.speed_km_h() > 5.0 {
            assert!((3.6..=4.4).contains(&dv), "step {steps}: dv {dv}");
        }
        prev = v.speed_km_h();
        assert!(steps <= 25);
    }
    assert!((19..=22).contains(&steps), "stopped after {steps} steps");
}

/// docs/metadrive-task.md#measured-dynamics [measured]: coasting with full left steer (`a=[+1, 0]`)
/// from 24.9 km/h: yaw rate ramps 0.24 → 1.1 rad/s over 0.8 s, speed falls to 9 km/h in 3 s.
#[test]
fn coasting_full_steer_yaw_rate_and_speed() {
    let mut v = default_car(759.46, 89.46);
    while v.speed_km_h() < 24.9 {
        v.step([0.0, 1.0]);
    }
    let mut yaw = Vec::new();
    let mut speed = Vec::new();
    for _ in 0..30 {
        v.step([1.0, 0.0]);
        yaw.push(v.yaw_rate());
        speed.push(v.speed_km_h());
    }
    assert!((0.15..0.35).contains(&yaw[0]), "first yaw rate {}", yaw[0]);
    assert!((0.9..1.3).contains(&yaw[7]), "yaw rate at 0.8 s {}", yaw[7]);
    assert!((7.5..10.5).contains(&speed[29]), "speed at 3 s {}", speed[29]);
}

/// docs/metadrive-task.md#time-and-actions, #measured-dynamics: positive steering turns left
/// (heading grows, +y); `a=[+1, 0.5]` for 20 steps turned the heading from 0 to +0.58 rad.
#[test]
fn positive_steering_turns_left() {
    let mut v = default_car(759.46, 89.46);
    for _ in 0..20 {
        v.step([1.0, 0.5]);
    }
    assert!(v.position().y > 0.0);
    assert!((v.heading() - 0.58).abs() < 0.1, "heading {}", v.heading());
}

#[test]
fn engine_cut_and_idle_brake() {
    // Above 80 km/h the engine is off and only the 2.0 brake acts: 4·2/(0.02·m) m/s².
    let mut v = default_car(800.0, 130.0);
    v.set_velocity(Vec2::new(90.0 / 3.6, 0.0));
    v.step([0.0, 1.0]);
    let decel = (90.0 / 3.6 - v.speed()) / 0.1;
    assert!((decel - 8.0 / (0.02 * 1100.0)).abs() < 1e-6, "{decel}");
    // At rest with zero throttle it stays put.
    let mut v = default_car(800.0, 130.0);
    for _ in 0..10 {
        v.step([0.5, 0.0]);
    }
    assert_eq!(v.speed(), 0.0);
    assert_eq!(v.position(), Vec2::new(5.0, 0.0));
}

#[test]
fn actions_are_clipped() {
    let mut a = default_car(800.0, 130.0);
    let mut b = default_car(800.0, 130.0);
    for _ in 0..20 {
        a.step([3.0, 7.0]);
        b.step([1.0, 1.0]);
    }
    assert_eq!(a.position(), b.position());
    assert_eq!(a.steering(), 1.0);
    a.step([f64::NAN, f64::NAN]);
    assert_eq!(a.steering(), 0.0);
    assert!(a.position().x.is_finite());
}

#[test]
fn parameter_sampling() {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for class in VehicleClass::ALL {
        let e = class.engine_force_range();
        let b = class.brake_force_range();
        for _ in 0..100 {
            let p = class.sample_params(&mut rng);
            assert!((e.lo..=e.hi).contains(&p.max_engine_force));
            assert!((b.lo..=b.hi).contains(&p.max_brake_force));
            assert_eq!(p.mass, class.nominal_params().mass);
        }
    }
    let mut r1 = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut r2 = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    assert_eq!(VehicleClass::Default.sample_params(&mut r1), VehicleClass::Default.sample_params(&mut r2));
    let p = VehicleClass::StaticDefault.sample_params(&mut r1);
    assert_eq!((p.max_engine_force, p.max_brake_force), (800.0, 150.0));
}

/// The raycast model (`crest_sim::vehicle::VehicleModel::Raycast`: Bullet's raycast vehicle in
/// 3D, stepped in Bullet 2.84's order) against every trace, with the measured gaps rounded up.
/// It retraces MetaDrive to millimetres, Bullet's limit cycle after a stop under the brake
/// included (a creep backwards at 0.065 m/s, the reported speed alternating 0.39 / 0.86 km/h),
/// except the tall L and XL cars after their drop from the spawn height, whose chassis lands
/// on the ground: their contact with it follows Bullet's manifold and solver, and its friction
/// impulses come out about 10% off Bullet's on the first contact (not traced).
#[test]
fn the_raycast_model_retraces_every_trace() {
    for (t, tol) in [
        (fixture!("throttle_e750"), (0.03, 0.01, 1e-4)),
        (fixture!("throttle_e800"), (0.04, 0.01, 1e-4)),
        (fixture!("throttle_e850"), (0.055, 0.015, 1e-4)),
        (fixture!("brake_b80"), (0.003, 0.11, 1e-4)),
        (fixture!("brake_b130"), (0.002, 0.002, 1e-4)),
        (fixture!("brake_b180"), (0.002, 0.002, 1e-4)),
        (fixture!("brake_b130_t50"), (0.002, 0.002, 1e-4)),
        (fixture!("brake_b130_t20"), (0.012, 0.004, 1e-4)),
        (fixture!("brake_b130_t05"), (0.004, 0.002, 1e-4)),
        (fixture!("coast"), (0.007, 0.005, 1e-4)),
        (fixture!("coast_turn"), (0.002, 0.002, 1e-3)),
        (fixture!("steer_v10_s01"), (0.003, 0.003, 1e-3)),
        (fixture!("steer_v10_s03"), (0.003, 0.003, 1e-3)),
        (fixture!("steer_v10_s06"), (0.003, 0.003, 1e-3)),
        (fixture!("steer_v10_s10"), (0.003, 0.003, 1e-3)),
        (fixture!("steer_v30_s01"), (0.004, 0.003, 1e-3)),
        (fixture!("steer_v30_s03"), (0.003, 0.003, 1e-3)),
        (fixture!("steer_v30_sm03"), (0.003, 0.003, 1e-3)),
        (fixture!("steer_v30_s06"), (0.003, 0.003, 1e-3)),
        (fixture!("steer_v30_s10"), (0.003, 0.003, 1e-3)),
        (fixture!("steer_v60_s01"), (0.003, 0.003, 1e-3)),
        (fixture!("steer_v60_s03"), (0.003, 0.003, 1e-3)),
        (fixture!("steer_v60_s06"), (0.003, 0.003, 1e-3)),
        (fixture!("steer_v60_s10"), (0.003, 0.003, 1e-3)),
        (fixture!("random_smooth"), (0.03, 0.003, 1e-3)),
        (fixture!("random_uniform"), (0.004, 0.02, 1e-3)),
        (fixture!("random_smooth_s"), (0.008, 0.003, 1e-3)),
        (fixture!("random_smooth_m"), (0.025, 0.003, 1e-3)),
        (fixture!("random_smooth_l"), (0.45, 0.06, 0.008)),
        (fixture!("random_smooth_xl"), (2.5, 0.3, 0.022)),
    ] {
        check_with(&t, VehicleModel::Raycast, tol);
    }
}

/// The raycast model's steady yaw rate equals MetaDrive's within 0.05 % on every
/// constant-steering trace (the planar model's is off by up to 2.1 %).
#[test]
fn the_raycast_model_turns_at_metadrive_s_yaw_rate() {
    check_steady_yaw_rate(VehicleModel::Raycast, 5e-4);
}
