//! Issue 16 §5: static objects against real MetaDrive 0.4.3, through
//! `fixtures/metadrive_objects.json` (`python/fixtures/objects_fixtures.py`): `MetaDrive-v0` with
//! `accident_prob = 1.0` and no traffic, seeds 0–29, a lane keeper driving into the first
//! accident scene.
//!
//! * Lidar: at MetaDrive's recorded ego poses, the clone's lidar over the same seed-exact
//!   objects reads what MetaDrive's read.
//! * Open loop: MetaDrive's actions replayed in the clone end the same way (crash_object,
//!   or out_of_road) within 2 steps.

use crest_env::drive::DriveEnv;
use crest_env::{Env, Event};
use crest_sim::sensors::{Lidar, LidarConfig};
use serde::Deserialize;

#[derive(Deserialize)]
struct Fixture {
    metadrive_version: String,
    seeds: Vec<Seed>,
}

#[derive(Deserialize)]
struct Seed {
    seed: u64,
    actions: Vec<[f32; 2]>,
    end: (usize, String),
    lidar: Vec<LidarRecord>,
}

/// `(step, x [m], y [m], heading [rad], rays that hit as (index, distance / 50 m))`.
type LidarRecord = (usize, f64, f64, f64, Vec<(usize, f32)>);

fn fixture() -> Fixture {
    serde_json::from_str(include_str!("fixtures/metadrive_objects.json")).unwrap()
}

fn env() -> DriveEnv {
    DriveEnv::from_id("MetaDrive-v0", [("accident_prob", "1.0"), ("traffic_density", "0"), ("num_scenarios", "30")]).unwrap()
}

/// The fixture's name of an episode's end: the first of these events.
fn reason(events: crest_env::EventSet) -> &'static str {
    [
        (Event::CrashObject, "crash_object"),
        (Event::CrashVehicle, "crash_vehicle"),
        (Event::OutOfRoad, "out_of_road"),
        (Event::ArriveDest, "arrive_dest"),
        (Event::MaxStep, "max_step"),
    ]
    .into_iter()
    .find(|(e, _)| events.contains(*e))
    .map_or("other", |(_, name)| name)
}

#[test]
fn the_lidar_sees_metadrives_objects_where_metadrive_does() {
    let fx = fixture();
    assert_eq!(fx.metadrive_version, "0.4.3");
    let mut env = env();
    let mut obs = vec![0.0f32; env.observation_space().dim()];
    let lidar = Lidar::new(LidarConfig::default());
    let mut scan = vec![0.0f32; 240];
    // Rays either side sees something on; of those, both within 5 cm (1e-3 of 50 m); and
    // the grazing ones only one side sees (Bullet's cylinder is up to ~3 mm wider than its
    // 0.2 m radius near the edge, its convex ray cast being approximate).
    let (mut seen, mut close, mut one_side) = (0usize, 0usize, 0usize);
    for s in &fx.seeds {
        env.reset(Some(s.seed), &mut obs).unwrap();
        let w = env.world().unwrap();
        let boxes: Vec<_> = w.object_lidar_boxes().collect();
        let circles: Vec<_> = w.object_lidar_circles().collect();
        for (_, x, y, heading, hits) in &s.lidar {
            let origin = crest_sim::geom::Vec2::new(*x, *y);
            lidar.scan(origin, *heading, &boxes, &mut scan);
            lidar.add_circles(origin, *heading, &circles, &mut scan);
            let mut want = [1.0f32; 240];
            for &(i, v) in hits {
                want[i] = v;
            }
            for (&got, &want) in scan.iter().zip(&want) {
                if got < 1.0 || want < 1.0 {
                    seen += 1;
                    close += usize::from((got - want).abs() < 1e-3);
                    one_side += usize::from((got < 1.0) != (want < 1.0));
                }
            }
        }
    }
    eprintln!("{seen} rays see an object on either side: {close} within 5 cm, {one_side} on one side only");
    assert!(seen > 1000, "the fixture sees objects: {seen}");
    // Measured on the fixture: 1226 of 1267 within 5 cm, 25 on one side only (grazing rays,
    // and seed 2's broken-down car, which rolls away in MetaDrive).
    assert!(close as f64 >= 0.95 * seen as f64, "{close} of {seen} rays within 5 cm");
    assert!(one_side as f64 <= 0.03 * seen as f64, "{one_side} of {seen} rays seen on one side only");
}

#[test]
fn metadrives_actions_end_the_same_way_in_the_clone() {
    let fx = fixture();
    let mut env = env();
    let mut obs = vec![0.0f32; env.observation_space().dim()];
    let (mut same, mut crashes, mut same_crashes, mut report, mut offsets) = (0, 0, 0, Vec::new(), Vec::new());
    for s in &fx.seeds {
        env.reset(Some(s.seed), &mut obs).unwrap();
        let mut end = (s.actions.len(), "running");
        // MetaDrive's actions, then its last one held for a few steps (a crash may come later here).
        let last = *s.actions.last().unwrap();
        for (k, a) in s.actions.iter().chain(std::iter::repeat_n(&last, 10)).enumerate() {
            let st = env.step(a, &mut obs).unwrap();
            if st.done() {
                end = (k + 1, reason(st.info.events));
                break;
            }
        }
        let (want_step, want) = (s.end.0, s.end.1.as_str());
        crashes += usize::from(want == "crash_object");
        if end.1 == want && end.0.abs_diff(want_step) <= 2 {
            same += 1;
            same_crashes += usize::from(want == "crash_object");
            offsets.push(end.0 as i64 - want_step as i64);
        } else {
            report.push(format!("seed {}: clone {end:?}, MetaDrive ({want_step}, {want})", s.seed));
        }
    }
    eprintln!(
        "{same}/{} seeds end the same way within 2 steps, {same_crashes} of MetaDrive's {crashes} crash_object; clone step - MetaDrive's: {offsets:?}",
        fx.seeds.len()
    );
    for r in &report {
        eprintln!("  {r}");
    }
    // Measured: 25/30, 19 of 20 crashes; the others leave the road at another step, the
    // open-loop drift of 100-300 replayed lane-keeping steps, away from any object.
    assert!(crashes >= 15, "the fixture crashes into objects: {crashes}");
    assert!(same_crashes * 10 >= crashes * 9, "{same_crashes} of {crashes} crashes: {}", report.join("; "));
    assert!(same * 10 >= fx.seeds.len() * 8, "{same}/{}: {}", fx.seeds.len(), report.join("; "));
}
