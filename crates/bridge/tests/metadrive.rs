//! `metadrive:` ids through the worker: the course configs, events, drive info, the checker.

mod common;

use crest_bridge::{BridgeEnv, BridgeOptions};
use crest_env::{Env, EnvError, Event};

fn md<'a>(id: &str, overrides: impl IntoIterator<Item = (&'a str, &'a str)>) -> BridgeEnv {
    common::venv_python();
    BridgeEnv::new(id, overrides, &BridgeOptions::default()).unwrap_or_else(|e| panic!("{id}: {e} (run scripts/setup-python?)"))
}

#[test]
fn check_env_passes_on_tut_hard() {
    let mut env = md("metadrive:MetaDrive-Tut-Hard-v0", []);
    assert_eq!((env.observation_space().dim(), env.action_space().dim()), (259, 2));
    assert_eq!(env.max_episode_steps(), 1000);
    crest_env::check::check_env(&mut env, 1003, 200).expect("check_env");
    // MetaDrive's Bullet/Panda3D state cannot be saved: no snapshot, so no resume checkpoint.
    assert!(env.snapshot().is_none());
}

#[test]
fn tut_easy_config_events_and_drive_info() {
    // Zero action: the car stays on its spawn point, so only the horizon can end the episode.
    let mut env = md("metadrive:MetaDrive-Tut-Easy-v0", [("horizon", "5")]);
    assert_eq!(env.max_episode_steps(), 5);
    let mut obs = vec![0.0f32; 259];
    let info = env.reset(Some(0), &mut obs).unwrap();
    let d = info.drive.expect("drive info at reset");
    assert_eq!(d.env_seed, 1000, "Easy has the one scenario 1000");
    assert!(info.events.is_empty());
    let mut last = None;
    for t in 1..=5 {
        let s = env.step(&[0.0, 0.0], &mut obs).unwrap();
        let d = s.info.drive.expect("drive info");
        assert_eq!(d.episode_length, t);
        assert!(d.route_completion > 0.0 && d.route_completion < 0.2, "{d:?}");
        assert_eq!((d.steering, d.acceleration, d.cost), (0.0, 0.0, 0.0));
        last = Some(s);
    }
    // Course semantics (md-0.4.1.2): the horizon terminates, with the max_step event.
    let s = last.unwrap();
    assert!(s.terminated && !s.truncated, "{s:?}");
    assert!(s.info.events.contains(Event::MaxStep));
    assert!(env.last_info_json().contains("\"max_step\":true"));

    // MetaDrive 0.4.3's own semantics on request: the horizon truncates.
    let mut env = md("metadrive:MetaDrive-Tut-Easy-v0", [("horizon", "3"), ("truncate_as_terminate", "false")]);
    env.reset(Some(1000), &mut obs).unwrap();
    let ends: Vec<(bool, bool)> = (0..3).map(|_| env.step(&[0.0, 0.0], &mut obs).map(|s| (s.terminated, s.truncated)).unwrap()).collect();
    assert_eq!(ends, [(false, false), (false, false), (false, true)]);
}

#[test]
fn driving_off_the_road_ends_with_out_of_road_and_cost() {
    let mut env = md("metadrive:MetaDrive-Tut-Hard-v0", []);
    let mut obs = vec![0.0f32; 259];
    let info = env.reset(Some(1005), &mut obs).unwrap();
    assert_eq!(info.drive.unwrap().env_seed, 1005);
    for _ in 0..300 {
        let s = env.step(&[1.0, 1.0], &mut obs).unwrap();
        if s.done() {
            assert!(s.terminated && s.info.events.contains(Event::OutOfRoad), "{s:?}");
            assert_eq!(s.reward, -5.0);
            let d = s.info.drive.unwrap();
            assert_eq!(d.cost, 1.0);
            assert!(d.velocity > 1.0 && d.steering == 1.0 && d.acceleration == 1.0, "{d:?}");
            return;
        }
        assert!(s.info.events.is_empty(), "{s:?}");
    }
    panic!("full left lock at full throttle never left the road");
}

#[test]
fn bad_metadrive_config_is_a_config_error() {
    common::venv_python();
    match crest_bridge::make("metadrive:MetaDrive-v0", [("no_such_key", "1")]) {
        Err(EnvError::Config(m)) => assert!(m.contains("no_such_key"), "{m}"),
        other => panic!("expected Config, got {:?}", other.err()),
    }
}

#[test]
fn metadrive_v0_takes_nested_keys() {
    let mut env = md("metadrive:MetaDrive-v0", [("vehicle_config.lidar.num_lasers", "120"), ("environment_num", "3"), ("map", "S")]);
    assert_eq!(env.observation_space().dim(), 139);
    assert_eq!(env.max_episode_steps(), 1000);
    let mut obs = vec![0.0f32; 139];
    // Seeds outside [0, 3) map to start_seed + seed mod 3.
    let i = env.reset(Some(7), &mut obs).unwrap();
    assert_eq!(i.drive.unwrap().env_seed, 1);
}
