//! Issue 26 §2: the ego as a body, against real MetaDrive 0.4.3, through
//! `fixtures/metadrive_ego_contacts.json` (`python/fixtures/ego_contact_fixtures.py`): the ego
//! (MetaDrive's `DefaultVehicle`) driven by a fixed action into a stopped car, a moving car,
//! the side of a stopped truck-sized car, a cone, a barrier and a warning tripod, with
//! crashes that do not end the episode. From MetaDrive's state at the step after the
//! velocities were set, the clone steps the bodies substep by substep, as `World` does with
//! `crest_ego_contacts` on: the ego and a car through the car-pair contact model
//! (`resolve_contact`), and the ego through static objects without a contact response, since
//! MetaDrive 0.4.3's ego drives through its cones, barriers and tripods (they only raise
//! `crash_object`, fixture header).

use crest_sim::geom::{Obb, Vec2};
use crest_sim::objects::{BARRIER_LENGTH, BARRIER_WIDTH};
use crest_sim::vehicle::{DECISION_REPEAT, KinematicState, Vehicle, VehicleClass, resolve_contact};
use serde::Deserialize;

#[derive(Deserialize)]
struct Fixture {
    metadrive_version: String,
    cases: Vec<Case>,
}

#[derive(Deserialize)]
struct Other {
    kind: String,
    class: Option<String>,
    forces: Option<[f64; 2]>,
    length: f64,
    width: f64,
    radius: Option<f64>,
}

#[derive(Deserialize)]
struct Case {
    name: String,
    other: Other,
    ego_forces: [f64; 2],
    /// The ego's action, the other car's (none for an object).
    actions: (Option<[f64; 2]>, Option<[f64; 2]>),
    /// Per step: ego, other; each x, y, heading, vx, vy, yaw rate.
    states: Vec<[[f64; 6]; 2]>,
    crash_vehicle_steps: Vec<usize>,
    crash_object_steps: Vec<usize>,
}

fn fixture() -> Fixture {
    serde_json::from_str(include_str!("fixtures/metadrive_ego_contacts.json")).unwrap()
}

fn vehicle(class: VehicleClass, forces: [f64; 2], s: [f64; 6]) -> Vehicle {
    let mut v = Vehicle::new(class.params_with(forces[0], forces[1]), Vec2::new(s[0], s[1]), s[2]);
    v.set_state(&KinematicState::from_reported(Vec2::new(s[0], s[1]), s[2], Vec2::new(s[3], s[4]), s[5], 0.0, 0.0));
    v
}

/// Per step: the ego's and the other body's positions; and the steps whose footprints
/// (reported poses) overlap, as `World`'s crash flags.
fn run(c: &Case, contacts: bool) -> (Vec<[Vec2; 2]>, Vec<usize>) {
    let s0 = c.states[0];
    let mut ego = vehicle(VehicleClass::Default, c.ego_forces, s0[0]);
    let mut car = (c.other.kind == "vehicle")
        .then(|| vehicle(VehicleClass::from_key(c.other.class.as_deref().unwrap()).unwrap(), c.other.forces.unwrap(), s0[1]));
    // The object's footprint as `World` tests it: a barrier lies across the lane (MetaDrive's
    // `TrafficBarrier.LENGTH` is its size across), cones and tripods are discs.
    let centre = Vec2::new(s0[1][0], s0[1][1]);
    let barrier = Obb::new(centre, s0[1][2], BARRIER_LENGTH, BARRIER_WIDTH);
    assert!(c.other.kind != "barrier" || (c.other.length, c.other.width) == (BARRIER_WIDTH, BARRIER_LENGTH));
    let (mut out, mut touched) = (Vec::new(), Vec::new());
    for step in 1..c.states.len() {
        let ke = ego.begin_step(c.actions.0.unwrap_or([0.0; 2]));
        let kc = car.as_mut().map(|v| v.begin_step(c.actions.1.unwrap_or([0.0; 2])));
        for _ in 0..DECISION_REPEAT {
            if let (Some(v), Some(k)) = (car.as_mut(), &kc) {
                v.substep(k);
            }
            ego.substep(&ke);
            if let (Some(v), true) = (car.as_mut(), contacts) {
                resolve_contact(&mut ego, v, false);
            }
        }
        ego.end_step();
        let p = ego.params();
        let fp = Obb::new(ego.position(), ego.heading(), p.length, p.width);
        let (hit, other) = match (car.as_mut(), c.other.radius) {
            (Some(v), _) => {
                v.end_step();
                (fp.overlaps(&Obb::new(v.position(), v.heading(), v.params().length, v.params().width)), v.position())
            }
            (None, Some(r)) => (fp.overlaps_circle(centre, r), centre),
            (None, None) => (fp.overlaps(&barrier), centre),
        };
        if hit {
            touched.push(step);
        }
        out.push([ego.position(), other]);
    }
    (out, touched)
}

/// Mean position error [m] over the steps of the ego and of the other body.
fn errors(c: &Case, run: &[[Vec2; 2]]) -> [f64; 2] {
    let mut e = [0.0; 2];
    for (k, r) in run.iter().enumerate() {
        for (i, e) in e.iter_mut().enumerate() {
            *e += (r[i] - Vec2::new(c.states[k + 1][i][0], c.states[k + 1][i][1])).norm() / run.len() as f64;
        }
    }
    e
}

#[test]
fn the_ego_touches_cars_and_passes_objects_as_in_metadrive() {
    let fx = fixture();
    assert_eq!(fx.metadrive_version, "0.4.3");
    assert_eq!(fx.cases.len(), 6);
    for c in &fx.cases {
        let (with, touched) = run(c, true);
        let (without, _) = run(c, false);
        let (e, b) = (errors(c, &with), errors(c, &without));
        let md = if c.other.kind == "vehicle" { &c.crash_vehicle_steps } else { &c.crash_object_steps };
        eprintln!(
            "{:<12} MetaDrive crash steps {:?}, clone overlaps {:?}; mean error ego {:.2} m, other {:.2} m (passing through: {:.2} m, {:.2} m)",
            c.name,
            md.iter().take(4).collect::<Vec<_>>(),
            touched.iter().take(4).collect::<Vec<_>>(),
            e[0],
            e[1],
            b[0],
            b[1]
        );
        assert!(!md.is_empty(), "{}: the fixture has a contact", c.name);
        assert!(e[0] < 1.0 && e[1] < 1.0, "{}: mean position errors {e:?} m", c.name);
        // The first crash flag within a step of MetaDrive's.
        let first = touched.first().copied().unwrap_or(usize::MAX);
        assert!(first.abs_diff(md[0]) <= 1, "{}: first contact {first} vs MetaDrive's {}", c.name, md[0]);
        if c.other.kind == "vehicle" {
            // Passing through the car is far from MetaDrive: the contact model is what brings it close.
            assert!(b[0].max(b[1]) > 2.0 * e[0].max(e[1]), "{}: contacts {e:?} vs none {b:?}", c.name);
        }
    }
}
