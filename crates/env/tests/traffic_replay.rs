//! Issue 26 §1: the clone's traffic against MetaDrive 0.4.3's, car by car, in the closed loop,
//! through `fixtures/metadrive_traffic_replay.json` (`python/fixtures/traffic_replay_fixture.py`
//! from a `traffic_trace_fixtures.py` trace): the ego actions of the clone's expert replayed
//! in `MetaDrive-Tut-Hard-v0` on seeds 1000–1005, and every traffic car's position at every step
//! until MetaDrive's episode ended. The clone replays the same actions through `DriveEnv::step`;
//! a car counts as following MetaDrive's when it stays within 0.5 m of it at every step
//! (docs/fidelity.md, "Traffic divergence, traced").

use crest_env::Env;
use crest_env::drive::DriveEnv;
use crest_sim::geom::Vec2;
use serde::Deserialize;
use std::collections::BTreeMap;

#[derive(Deserialize)]
struct Fixture {
    metadrive_version: String,
    env: String,
    seeds: BTreeMap<String, Seed>,
}

#[derive(Deserialize)]
struct Seed {
    actions: Vec<[f64; 2]>,
    init: Vec<[f64; 2]>,
    /// Per step, per car (MetaDrive's export order): position, or none when not in the world.
    cars: Vec<Vec<Option<[f64; 2]>>>,
}

/// Of the cars that move in MetaDrive's episodes: (cars, cars within 0.5 m of MetaDrive's at
/// every step, cars within 0.5 m over the first 300 steps).
fn follow(fx: &Fixture, keys: &[(&str, &str)]) -> (usize, usize, usize) {
    let (mut moving, mut whole, mut early) = (0, 0, 0);
    for (seed, s) in &fx.seeds {
        let mut env = DriveEnv::from_id(&fx.env, keys.iter().copied()).unwrap();
        let mut obs = vec![0.0f32; env.observation_space().dim()];
        env.reset(Some(seed.parse().unwrap()), &mut obs).unwrap();
        let pos = |env: &DriveEnv| -> Vec<Option<Vec2>> {
            env.world().unwrap().traffic().all_cars().iter().map(|c| c.is_present().then(|| c.position())).collect()
        };
        // MetaDrive's car i is the clone's car at the same reset position.
        let start = pos(&env);
        let slot: Vec<Option<usize>> =
            s.init.iter().map(|p| start.iter().position(|q| q.is_some_and(|q| (q - Vec2::new(p[0], p[1])).norm() < 0.01))).collect();
        assert!(slot.iter().all(Option::is_some), "seed {seed}: every MetaDrive car has its clone");
        let mut far = vec![(false, false); s.init.len()];
        let mut ended = false;
        for (k, md) in s.cars.iter().enumerate().skip(1) {
            if !ended {
                let a = s.actions[k - 1];
                ended = env.step(&[a[0] as f32, a[1] as f32], &mut obs).unwrap().done();
            }
            let cl = pos(&env);
            for (i, m) in md.iter().enumerate() {
                let Some(m) = m else { continue };
                let c = slot[i].and_then(|j| cl[j]);
                let off = c.is_none_or(|c| (c - Vec2::new(m[0], m[1])).norm() > 0.5);
                far[i] = (far[i].0 || off, far[i].1 || (off && k <= 300));
            }
        }
        for (i, f) in far.iter().enumerate() {
            let track: Vec<Vec2> = s.cars.iter().filter_map(|c| c[i].map(|p| Vec2::new(p[0], p[1]))).collect();
            if track.iter().any(|p| (*p - track[0]).norm() > 0.5) {
                moving += 1;
                whole += usize::from(!f.0);
                early += usize::from(!f.1);
            }
        }
    }
    (moving, whole, early)
}

/// With MetaDrive's routing (triggers on the ego's navigation lane, `move_to_next_road`'s lane
/// 0, cars localised on lane bodies) the clone's traffic follows MetaDrive's far more often
/// than with the routing of before, when most cars parted from MetaDrive's within a few
/// steps of their trigger; and with the ego and the cars as Bullet's raycast vehicles more
/// often than with the planar model. Not yet the goal (95% of cars within 0.5 m over the
/// episode).
#[test]
fn traffic_follows_metadrives_in_the_closed_loop() {
    let fx: Fixture = serde_json::from_str(include_str!("fixtures/metadrive_traffic_replay.json")).unwrap();
    assert_eq!(fx.metadrive_version, "0.4.3");
    let now = follow(&fx, &[]);
    let before = follow(&fx, &[("crest_traffic_routing", "false")]);
    let planar = follow(&fx, &[("crest_raycast_ego", "false"), ("crest_raycast_traffic", "false")]);
    eprintln!(
        "cars within 0.5 m of MetaDrive's (moving, whole episode, first 300 steps): now {now:?}, old routing {before:?}, planar {planar:?}"
    );
    assert!(now.0 >= 40 && now.0 == before.0 && now.0 == planar.0, "{now:?} {before:?} {planar:?}");
    let share = |(n, k): (usize, usize)| k as f64 / n as f64;
    assert!(share((now.0, now.1)) >= 0.6, "{now:?}");
    assert!(share((now.0, now.1)) >= share((before.0, before.1)) + 0.2, "{now:?} vs {before:?}");
    assert!(share((now.0, now.2)) >= share((before.0, before.2)) + 0.2, "{now:?} vs {before:?}");
    assert!(share((now.0, now.1)) >= share((planar.0, planar.1)) + 0.15, "{now:?} vs {planar:?}");
}
