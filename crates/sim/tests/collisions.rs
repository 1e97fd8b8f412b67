//! Issue 16 §5: traffic–traffic contacts against real MetaDrive 0.4.3, through
//! `fixtures/metadrive_collisions.json` (`python/fixtures/collision_fixtures.py`): two vehicles driven
//! into each other by fixed actions (rear-end, side-swipe, T-bone, oblique, head-on) and one
//! pair that passes by. From MetaDrive's state at the step after the velocities were set, the
//! clone steps both cars substep by substep with [`resolve_contact`] between substeps, and
//! its trajectories are compared with MetaDrive's, beside the same replay without contacts
//! (the cars passing through each other, as before contacts were modelled).

use crest_sim::geom::Vec2;
use crest_sim::vehicle::{DECISION_REPEAT, KinematicState, Vehicle, VehicleClass, resolve_contact};
use serde::Deserialize;

#[derive(Deserialize)]
struct Fixture {
    metadrive_version: String,
    cases: Vec<Case>,
}

#[derive(Deserialize)]
struct Case {
    name: String,
    classes: [String; 2],
    actions: [[f64; 2]; 2],
    forces: [[f64; 2]; 2],
    /// Per step, per car: x, y, heading, vx, vy, yaw rate.
    states: Vec<[[f64; 6]; 2]>,
    crash_steps: Vec<usize>,
}

fn fixture() -> Fixture {
    serde_json::from_str(include_str!("fixtures/metadrive_collisions.json")).unwrap()
}

/// The clone's run of a case: per step, both cars' (position, velocity); and the steps with a contact.
fn run(c: &Case, contacts: bool) -> (Vec<[(Vec2, Vec2); 2]>, Vec<usize>) {
    let mut cars: Vec<Vehicle> = (0..2)
        .map(|i| {
            let s = c.states[0][i];
            let params = VehicleClass::from_key(&c.classes[i]).unwrap().params_with(c.forces[i][0], c.forces[i][1]);
            let mut v = Vehicle::new(params, Vec2::new(s[0], s[1]), s[2]);
            v.set_state(&KinematicState::from_reported(Vec2::new(s[0], s[1]), s[2], Vec2::new(s[3], s[4]), s[5], 0.0, 0.0));
            v
        })
        .collect();
    let (mut out, mut touched) = (Vec::new(), Vec::new());
    for step in 1..c.states.len() {
        let ctl = [cars[0].begin_step(c.actions[0]), cars[1].begin_step(c.actions[1])];
        let mut hit = false;
        for _ in 0..DECISION_REPEAT {
            for (v, k) in cars.iter_mut().zip(&ctl) {
                v.substep(k);
            }
            if contacts {
                let (a, b) = cars.split_at_mut(1);
                hit |= resolve_contact(&mut a[0], &mut b[0], false);
            }
        }
        cars.iter_mut().for_each(Vehicle::end_step);
        if hit {
            touched.push(step);
        }
        out.push([(cars[0].position(), cars[0].velocity()), (cars[1].position(), cars[1].velocity())]);
    }
    (out, touched)
}

/// Mean over steps and cars of the position error [m] and the velocity error [m/s].
fn errors(c: &Case, run: &[[(Vec2, Vec2); 2]]) -> (f64, f64) {
    let (mut dp, mut dv, mut n) = (0.0, 0.0, 0.0);
    for (k, r) in run.iter().enumerate() {
        let want = &c.states[k + 1];
        for i in 0..2 {
            dp += (r[i].0 - Vec2::new(want[i][0], want[i][1])).norm();
            dv += (r[i].1 - Vec2::new(want[i][3], want[i][4])).norm();
            n += 1.0;
        }
    }
    (dp / n, dv / n)
}

#[test]
fn two_car_contacts_follow_metadrives() {
    let fx = fixture();
    assert_eq!(fx.metadrive_version, "0.4.3");
    let mut better = 0;
    for c in &fx.cases {
        let (with, touched) = run(c, true);
        let (without, _) = run(c, false);
        let (ep, ev) = errors(c, &with);
        let (bp, bv) = errors(c, &without);
        eprintln!(
            "{:<18} MetaDrive contact steps {:?}, clone {:?}; mean error with contacts {ep:.2} m {ev:.2} m/s, without {bp:.2} m {bv:.2} m/s",
            c.name,
            c.crash_steps.iter().take(3).collect::<Vec<_>>(),
            touched.iter().take(3).collect::<Vec<_>>()
        );
        if c.crash_steps.is_empty() {
            assert!(touched.is_empty(), "{}: no contact in MetaDrive, none in the clone", c.name);
            assert_eq!((ep, ev), (bp, bv));
            continue;
        }
        // The first contact at the same step (MetaDrive flags a contact on the step after it
        // starts, as the clone's contacts are tested after every substep: within one step).
        let first = touched.first().copied().unwrap_or(usize::MAX);
        assert!(first.abs_diff(c.crash_steps[0]) <= 1, "{}: first contact {first} vs {}", c.name, c.crash_steps[0]);
        better += usize::from(ep < bp && ev < bv);
        // Within a metre of MetaDrive on average (docs/fidelity.md: 0.00-0.67 m), but for the
        // oblique hit, whose spin the tyre model damps (3.39 m against 5.23 m without contacts).
        let bound = if c.name == "oblique" { 0.75 * bp } else { 1.0 };
        assert!(ep < bound, "{}: mean position error {ep:.2} m, bound {bound:.2} m", c.name);
    }
    let collided = fx.cases.iter().filter(|c| !c.crash_steps.is_empty()).count();
    assert!(collided >= 6, "the fixture collides: {collided}");
    assert_eq!(better, collided, "contacts bring every collision closer to MetaDrive's");
}

#[derive(Deserialize)]
struct ContactFixture {
    metadrive_version: String,
    steps: usize,
    /// (seed, car-steps, contact car-steps).
    seeds: Vec<(u64, usize, usize)>,
}

/// The clone's (car-steps, contact car-steps) on the fixture's scenarios: car-steps of cars in
/// the world, and of those, cars whose body footprint overlaps another car's after the step
/// while more than 6 m from the ego (as MetaDrive's `crash_vehicle` flag after a step).
fn clone_contacts(seed: u64, steps: usize, collisions: bool) -> (usize, usize) {
    use crest_sim::road::MapConfig;
    use crest_sim::traffic::{TrafficConfig, TrafficMode};
    use crest_sim::world::{World, WorldConfig};
    let cfg = WorldConfig {
        map: MapConfig { seed_exact: true, ..MapConfig::default() },
        traffic: TrafficConfig { density: 0.3, mode: TrafficMode::Respawn, bodies: collisions, ..TrafficConfig::default() },
        ..WorldConfig::default()
    };
    let mut w = World::new(seed, &cfg).unwrap();
    let (mut car_steps, mut contacts) = (0, 0);
    let mut boxes = Vec::new();
    for _ in 0..steps {
        w.step([0.0, -1.0]);
        boxes.clear();
        boxes.extend(w.traffic_body_obbs());
        let ego = w.ego_position();
        for (i, b) in boxes.iter().enumerate() {
            car_steps += 1;
            let far = (b.center - ego).norm() > 6.0;
            contacts += usize::from(far && boxes.iter().enumerate().any(|(j, o)| j != i && b.overlaps(o)));
        }
    }
    (car_steps, contacts)
}

/// MetaDrive's traffic touches itself (respawn traffic at density 0.3, 20 seeds, 300 steps:
/// `fixtures/metadrive_traffic_contacts.json`): 3.2% of car-steps, mostly cars shoving each
/// other at junctions for many steps. With contacts the clone's cars touch about as often
/// (measured 2.98%); passing through each other, they overlapped only briefly (1.25%).
#[test]
fn traffic_touches_itself_about_as_often_as_metadrives() {
    let fx: ContactFixture = serde_json::from_str(include_str!("fixtures/metadrive_traffic_contacts.json")).unwrap();
    assert_eq!(fx.metadrive_version, "0.4.3");
    let (mut md, mut on, mut off) = ((0, 0), (0, 0), (0, 0));
    for &(seed, car_steps, contacts) in &fx.seeds {
        let a = clone_contacts(seed, fx.steps, true);
        let b = clone_contacts(seed, fx.steps, false);
        assert_eq!((a.0, b.0), (car_steps, car_steps), "seed {seed}: the same cars in the world as MetaDrive's");
        md = (md.0 + car_steps, md.1 + contacts);
        on = (on.0 + a.0, on.1 + a.1);
        off = (off.0 + b.0, off.1 + b.1);
        eprintln!("seed {seed}: contact car-steps MetaDrive {contacts}, clone {} (without contacts {})", a.1, b.1);
    }
    let rate = |(n, k): (usize, usize)| k as f64 / n as f64;
    eprintln!("contact rate: MetaDrive {:.4}, clone {:.4}, clone without contacts {:.4}", rate(md), rate(on), rate(off));
    let ratio = rate(on) / rate(md);
    assert!((0.67..1.5).contains(&ratio), "the clone's contact rate is {ratio:.2}x MetaDrive's");
    assert!((rate(on) - rate(md)).abs() < (rate(off) - rate(md)).abs(), "contacts bring the rate closer to MetaDrive's");
}
