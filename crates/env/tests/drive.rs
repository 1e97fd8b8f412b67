//! The MetaDrive task end to end: every registered drive id passes the env checker, stepping
//! does not allocate, and the events / rewards of scripted drives follow docs/metadrive-task.md
//! (#reward, #events-and-termination). The `#…` references in this file are sections of
//! docs/metadrive-task.md.

use crest_env::drive::{DRIVE_IDS, DriveConfig, DriveEnv, HorizonAs};
use crest_env::{Env, Event, check::check_env, make, make_with, registry};
use rand::SeedableRng;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// Counts allocations made by the current thread.
struct Counting;

thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocs() -> usize {
    ALLOCS.with(|c| c.get())
}

/// A lane-keeping driver: steer towards the centre line of the reward lane (the current lane
/// if it is on the reference road, else lane 0 of it), throttle up to `kmh`.
fn keep_lane(env: &DriveEnv, kmh: f64) -> [f32; 2] {
    let (map, ego, nav) = (env.map().unwrap(), env.ego().unwrap(), env.navigation().unwrap());
    let lane = map.network.lane(nav.reward_lane(map));
    let (s, r) = lane.local_coordinates(ego.position());
    let err = crest_sim::geom::wrap_angle(lane.heading_at(s + 3.0) - ego.heading());
    // r > 0 is right of the lane: steer left (positive).
    let throttle = if ego.speed_km_h() < kmh { 0.5 } else { 0.0 };
    [(2.0 * err + 0.3 * r).clamp(-1.0, 1.0) as f32, throttle]
}

#[test]
fn every_drive_id_passes_check_env() {
    for (id, _) in DRIVE_IDS {
        let mut env = make(id).unwrap();
        assert_eq!(env.observation_space().dim(), 259, "{id}");
        assert_eq!(env.action_space().dim(), 2, "{id}");
        if let Err(p) = check_env(env.as_mut(), 7, 300) {
            panic!("{id}: {p:?}");
        }
    }
    let ids: Vec<&str> = registry().iter().map(|s| s.id).collect();
    for (id, _) in DRIVE_IDS {
        assert!(ids.contains(&id), "{id} not registered");
    }
}

#[test]
fn step_does_not_allocate() {
    let mut env = make("MetaDrive-Tut-Hard-v0").unwrap();
    let mut obs = vec![0.0f32; 259];
    env.reset(Some(3), &mut obs).unwrap();
    let before = allocs();
    let mut n = 0;
    for t in 0..200 {
        let a = [((t as f32) * 0.05).sin() * 0.2, 0.6];
        let s = env.step(&a, &mut obs).unwrap();
        n += 1;
        if s.done() {
            break;
        }
    }
    assert_eq!(allocs() - before, 0, "{n} steps allocated");
}

#[test]
fn overrides_and_bad_input() {
    let env = make_with("MetaDrive-Tut-Hard-v0", [("vehicle_config.lidar.num_lasers", "72"), ("traffic_density", "0.2")]).unwrap();
    assert_eq!(env.observation_space().dim(), 91);
    assert!(make_with("MetaDrive-v0", [("no_such_key", "1")]).is_err());
    assert!(make_with("Pendulum-v1", [("horizon", "3")]).is_err());
    let mut env = make("MetaDrive-v0").unwrap();
    let mut obs = vec![0.0; 259];
    assert!(env.step(&[0.0, 0.0], &mut obs).is_err(), "step before reset");
    env.reset(Some(0), &mut obs).unwrap();
    assert!(env.step(&[f32::NAN, 0.0], &mut obs).is_err());
    assert!(env.step(&[0.0, f32::INFINITY], &mut obs).is_err());
    assert!(env.step(&[0.0], &mut obs).is_err());
    assert!(env.reset(Some(0), &mut [0.0; 10]).is_err(), "wrong obs buffer");
    // Out-of-range actions are clipped: same result as ±1.
    let mut a = DriveEnv::from_id("MetaDrive-Tut-Easy-v0", []).unwrap();
    let mut b = DriveEnv::from_id("MetaDrive-Tut-Easy-v0", []).unwrap();
    let (mut oa, mut ob) = (vec![0.0; 259], vec![0.0; 259]);
    a.reset(Some(1), &mut oa).unwrap();
    b.reset(Some(1), &mut ob).unwrap();
    for _ in 0..10 {
        let sa = a.step(&[5.0, 3.0], &mut oa).unwrap();
        let sb = b.step(&[1.0, 1.0], &mut ob).unwrap();
        assert_eq!((sa, &oa), (sb, &ob));
    }
}

#[test]
fn reset_seed_picks_the_scenario_and_unseeded_draws_are_seeded() {
    let mut env = DriveEnv::from_id("MetaDrive-Tut-Hard-v0", []).unwrap();
    let mut obs = vec![0.0; 259];
    let info = env.reset(Some(1005), &mut obs).unwrap();
    assert_eq!((env.scenario(), info.drive.unwrap().env_seed), (Some(1005), 1005));
    env.reset(Some(3), &mut obs).unwrap();
    assert_eq!(env.scenario(), Some(1003));
    // Unseeded resets draw uniformly from the 20 scenarios, from the env's seeded stream.
    let mut seen = std::collections::BTreeSet::new();
    let mut draws = Vec::new();
    for _ in 0..200 {
        env.reset(None, &mut obs).unwrap();
        seen.insert(env.scenario().unwrap());
        draws.push(env.scenario().unwrap());
    }
    assert!(seen.len() == 20 && seen.iter().all(|s| (1000..1020).contains(s)), "{seen:?}");
    env.reset(Some(3), &mut obs).unwrap();
    let again: Vec<u64> = (0..200).map(|_| env.reset(None, &mut obs).map(|_| env.scenario().unwrap()).unwrap()).collect();
    assert_eq!(draws, again);
}

#[test]
fn driving_forward_earns_progress_and_speed_reward() {
    // Without traffic: MetaDrive's own seed 1000 parks a car in lidar range of the spawn.
    let mut env = DriveEnv::from_id("MetaDrive-Tut-Easy-v0", [("traffic_density", "0")]).unwrap();
    let mut obs = vec![0.0; 259];
    env.reset(Some(0), &mut obs).unwrap();
    // At rest the observation matches #ego-state: speed (0+1)/81, steering/actions 0.5, yaw 0.
    assert!((obs[3] - 1.0 / 81.0).abs() < 1e-6 && obs[4] == 0.5 && obs[5] == 0.5 && obs[6] == 0.5 && obs[7] == 0.0);
    assert!(obs[19..].iter().all(|&v| v == 1.0), "free road: lidar sees nothing");
    let mut total = 0.0;
    for _ in 0..30 {
        let p0 = env.ego().unwrap().position();
        let s = env.step(&[0.0, 1.0], &mut obs).unwrap();
        let p1 = env.ego().unwrap().position();
        let d = env.drive_info_check(s);
        // #reward on a straight along +x: Δs = Δx, speed term 0.1·v/80.
        let expect = (p1.x - p0.x) + 0.1 * env.ego().unwrap().speed_km_h() / 80.0;
        assert!((s.reward - expect).abs() < 1e-9, "{} vs {expect}", s.reward);
        assert_eq!(d.step_reward, s.reward);
        assert!(!s.done() && s.info.events.is_empty());
        total += s.reward;
    }
    assert!(total > 5.0, "{total}");
    assert!(obs[3] > 0.3 && obs[6] == 1.0);
}

trait InfoCheck {
    fn drive_info_check(&self, s: crest_env::Step) -> crest_env::DriveInfo;
}
impl InfoCheck for DriveEnv {
    fn drive_info_check(&self, s: crest_env::Step) -> crest_env::DriveInfo {
        let d = s.info.drive.expect("drive info");
        assert_eq!(d.env_seed, self.scenario().unwrap());
        assert!((d.velocity - self.ego().unwrap().speed()).abs() < 1e-12);
        d
    }
}

#[test]
fn leaving_the_road_terminates_with_penalty_and_cost() {
    let mut env = DriveEnv::from_id("MetaDrive-Tut-Easy-v0", []).unwrap();
    let mut obs = vec![0.0; 259];
    env.reset(Some(0), &mut obs).unwrap();
    let mut last = None;
    for _ in 0..200 {
        let s = env.step(&[-1.0, 0.8], &mut obs).unwrap();
        if s.done() {
            last = Some(s);
            break;
        }
    }
    let s = last.expect("a hard right turn leaves the road");
    assert!(s.info.events.contains(Event::OutOfRoad) && s.terminated && !s.truncated);
    assert_eq!(s.reward, -5.0);
    assert_eq!(s.info.drive.unwrap().cost, 1.0);
}

#[test]
fn lane_keeping_arrives_on_free_roads() {
    // (env, seed-exact, fewest arrivals): the slow lane keeper reaches the end of most of the
    // clone's own maps, but only 8 of MetaDrive's 20 Tut-Hard maps, whose first junctions turn
    // right more often: it leaves the road in the 10 m right turn. Real MetaDrive agrees: the
    // same action streams end the same way there (seeds 1000, 1001, 1002, 1016, 1019 checked
    // through `python/runtime/export_scenario.py`, end steps within one step; docs/fidelity.md).
    for (id, exact, fewest) in
        [("MetaDrive-Tut-Easy-v0", "true", 3), ("MetaDrive-Tut-Hard-v0", "false", 15), ("MetaDrive-Tut-Hard-v0", "true", 7)]
    {
        let mut env = DriveEnv::from_id(id, [("traffic_density", "0"), ("crest_seed_exact", exact)]).unwrap();
        let mut obs = vec![0.0; 259];
        let mut arrived = 0;
        let episodes = if id.contains("Easy") { 3 } else { 20 };
        for ep in 0..episodes {
            env.reset(Some(1000 + ep), &mut obs).unwrap();
            for _ in 0..1000 {
                let a = keep_lane(&env, 30.0);
                let s = env.step(&a, &mut obs).unwrap();
                if s.done() {
                    if s.info.events.contains(Event::ArriveDest) {
                        assert_eq!(s.reward, 10.0);
                        assert!(s.terminated);
                        assert!(s.info.drive.unwrap().route_completion > 0.9);
                        arrived += 1;
                    }
                    break;
                }
            }
        }
        assert!(arrived >= fewest, "{id} (seed-exact {exact}): arrived {arrived} of {episodes}");
    }
}

#[test]
fn traffic_is_seen_and_crashes_end_episodes() {
    let mut env = DriveEnv::from_id("MetaDrive-Tut-Hard-v0", []).unwrap();
    let mut obs = vec![0.0; 259];
    let (mut crashes, mut seen) = (0, false);
    for ep in 0..20 {
        env.reset(Some(1000 + ep), &mut obs).unwrap();
        for _ in 0..1000 {
            let a = keep_lane(&env, 40.0);
            let s = env.step(&a, &mut obs).unwrap();
            seen |= obs[19..].iter().any(|&v| v < 1.0);
            if s.done() {
                let e = s.info.events;
                if e.contains(Event::CrashVehicle) {
                    crashes += 1;
                    assert!(s.terminated && s.info.drive.unwrap().crash);
                    // #reward: arrive_dest (+10) first, then out_of_road or crash_vehicle
                    // (−5 each).
                    let expect = if e.contains(Event::ArriveDest) { 10.0 } else { -5.0 };
                    assert_eq!(s.reward, expect);
                    assert_eq!(s.info.drive.unwrap().cost, 1.0);
                }
                break;
            }
        }
    }
    assert!(seen, "the lidar never saw a traffic car");
    assert!(crashes > 0, "a blind lane keeper never hit traffic");
}

#[test]
fn horizon_truncates_or_terminates_as_configured() {
    let run = |horizon_as: HorizonAs| {
        let cfg = DriveConfig { horizon: Some(20), horizon_as, ..DriveConfig::preset("MetaDrive-Tut-Easy-v0").unwrap() };
        let mut env = DriveEnv::new("t", cfg).unwrap();
        let mut obs = vec![0.0; 259];
        env.reset(Some(0), &mut obs).unwrap();
        for t in 1..=20 {
            let s = env.step(&[0.0, 0.0], &mut obs).unwrap();
            if t < 20 {
                assert!(!s.done());
            } else {
                assert!(s.info.events.contains(Event::MaxStep));
                return (s.terminated, s.truncated);
            }
        }
        unreachable!()
    };
    assert_eq!(run(HorizonAs::Truncated), (false, true));
    assert_eq!(run(HorizonAs::Terminated), (true, false));
    assert_eq!(run(HorizonAs::Both), (true, true));
    assert_eq!(make("MetaDrive-Tut-Hard-v0").unwrap().max_episode_steps(), 1000);
    assert_eq!(make("MetaDrive-Tut-Easy-v0").unwrap().max_episode_steps(), 200);
}

/// Side detector, lane-line detector and nearest-vehicle options (docs/metadrive-task.md#lidar,
/// #side-and-lane-line-detectors).
const SENSORS: [(&str, &str); 3] = [
    ("vehicle_config.side_detector.num_lasers", "30"),
    ("vehicle_config.lane_line_detector.num_lasers", "12"),
    ("vehicle_config.lidar.num_others", "4"),
];

#[test]
fn sensor_options_set_obs_length() {
    let cases: [(&[(&str, &str)], usize); 5] = [
        (&SENSORS[..1], 259 - 2 + 30),
        (&SENSORS[1..2], 259 - 1 + 12),
        (&SENSORS[2..], 259 + 16),
        (&SENSORS, 259 - 3 + 30 + 12 + 16),
        (&[("vehicle_config.lidar.num_others", "4"), ("vehicle_config.lidar.num_lasers", "0")], 19),
    ];
    for (kv, dim) in cases {
        let mut env = make_with("MetaDrive-Tut-Hard-v0", kv.iter().copied()).unwrap();
        assert_eq!(env.observation_space().dim(), dim, "{kv:?}");
        let mut obs = vec![f32::NAN; dim];
        env.reset(Some(2), &mut obs).unwrap();
        env.step(&[0.1, 0.5], &mut obs).unwrap();
        assert!(obs.iter().all(|v| (0.0..=1.0).contains(v)), "{kv:?}");
    }
}

/// Ego on the rightmost lane (centred on y = 0) of the straight first block: road edge at
/// y = −1.75, broken line at y = 1.75, yellow centre line at y = 8.75 (lines are boxes of
/// half-width 0.0375 m).
fn easy_rightmost(extra: &[(&str, &str)], longitude: &str) -> (DriveEnv, Vec<f32>) {
    let mut kv =
        vec![("random_spawn_lane_index", "false"), ("vehicle_config.spawn_lane_index", "2"), ("vehicle_config.spawn_longitude", longitude)];
    kv.extend_from_slice(extra);
    let mut env = DriveEnv::from_id("MetaDrive-Tut-Easy-v0", kv).unwrap();
    let mut obs = vec![f32::NAN; env.observation_space().dim()];
    env.reset(Some(0), &mut obs).unwrap();
    let p = env.ego().unwrap().position();
    assert!(p.y.abs() < 1e-9 && env.ego().unwrap().heading().abs() < 1e-9, "{p:?}");
    (env, obs)
}

#[test]
fn side_detector_sees_road_edge_and_centre_line() {
    // 4 rays from heading + 90°, counter-clockwise: left, back, right, forward; range 50 m.
    // Solid lines and sidewalks only: left → centre line, right → road edge.
    let (_, obs) = easy_rightmost(&[("vehicle_config.side_detector.num_lasers", "4")], "6.5");
    assert_eq!(obs.len(), 259 - 2 + 4);
    assert!((obs[0] - (8.75 - 0.0375) / 50.0).abs() < 1e-6, "left {}", obs[0]);
    assert!((obs[2] - (1.75 - 0.0375) / 50.0).abs() < 1e-6, "right {}", obs[2]);
    assert_eq!(obs[1], 1.0, "nothing behind on the lane's centre line");
    // Then heading diff 0.5 and speed (0 + 1)/81 as in the default layout, shifted by 2.
    assert!(obs[4] == 0.5 && (obs[5] - 1.0 / 81.0).abs() < 1e-6);
}

#[test]
fn lane_line_detector_sees_broken_dashes() {
    // Range 20 m; its 4 points replace idx 8. Broken dashes cover s in [6, 7.5] (3 m period):
    // at s = 6.5 the left ray hits the broken line, at s = 5 it passes a gap and reaches the
    // centre line.
    let kv = [("vehicle_config.lane_line_detector.num_lasers", "4"), ("vehicle_config.lane_line_detector.distance", "20")];
    let (_, obs) = easy_rightmost(&kv, "6.5");
    assert_eq!(obs.len(), 259 - 1 + 4);
    assert!((obs[8] - (1.75 - 0.0375) / 20.0).abs() < 1e-6, "left {}", obs[8]);
    assert!((obs[10] - (1.75 - 0.0375) / 20.0).abs() < 1e-6, "right {}", obs[10]);
    let (_, obs) = easy_rightmost(&kv, "5");
    assert!((obs[8] - (8.75 - 0.0375) / 20.0).abs() < 1e-6, "left through a gap {}", obs[8]);
    assert_eq!(obs.len(), 262);
}

#[test]
fn num_others_describes_the_nearest_cars() {
    // 4 values per car between the navigation (idx 9–18) and the lidar: relative position
    // (forward, left) / 50 and relative velocity / 80 km/h, each (x + 1) / 2; missing → 0.
    let mut env = DriveEnv::from_id("MetaDrive-Tut-Hard-v0", [("vehicle_config.lidar.num_others", "2")]).unwrap();
    let mut obs = vec![0.0; 267];
    let mut checked = 0;
    for seed in 1000..1010 {
        env.reset(Some(seed), &mut obs).unwrap();
        for t in 0..150 {
            let w = env.world().unwrap();
            let ego = w.ego();
            let (fwd, left) =
                (crest_sim::geom::Vec2::from_heading(ego.heading()), crest_sim::geom::Vec2::from_heading(ego.heading()).perp());
            let mut cars: Vec<(f64, [f64; 4])> = w
                .traffic()
                .cars()
                .filter(|c| {
                    // Detected: some point of its body within 50 m (sampled on a fine grid).
                    let b = c.obb();
                    let (f, l) = (crest_sim::geom::Vec2::from_heading(b.heading), crest_sim::geom::Vec2::from_heading(b.heading).perp());
                    (0..=20).any(|i| {
                        (0..=20).any(|j| {
                            let p = b.center + f * (b.half_length * (i as f64 / 10.0 - 1.0)) + l * (b.half_width * (j as f64 / 10.0 - 1.0));
                            (p - ego.position()).norm() <= 50.0
                        })
                    })
                })
                .map(|c| {
                    let d = c.position() - ego.position();
                    let v = (c.velocity() - ego.velocity()) * 3.6;
                    let n = |x: f64, s: f64| ((x / s + 1.0) / 2.0).clamp(0.0, 1.0);
                    (d.norm(), [n(d.dot(fwd), 50.0), n(d.dot(left), 50.0), n(v.dot(fwd), 80.0), n(v.dot(left), 80.0)])
                })
                .collect();
            cars.sort_by(|a, b| a.0.total_cmp(&b.0));
            for k in 0..2 {
                let want = cars.get(k).map_or([0.0; 4], |c| c.1);
                for i in 0..4 {
                    let got = obs[19 + 4 * k + i] as f64;
                    assert!((got - want[i]).abs() < 2e-3, "seed {seed} t {t} car {k} value {i}: {got} vs {}", want[i]);
                }
            }
            checked += cars.len().min(2);
            let a = keep_lane(&env, 40.0);
            if env.step(&a, &mut obs).unwrap().done() {
                break;
            }
        }
    }
    assert!(checked > 100, "{checked}");
}

#[test]
fn sensor_options_pass_check_env_and_do_not_allocate() {
    let mut env = make_with("MetaDrive-Tut-Hard-v0", SENSORS).unwrap();
    if let Err(p) = check_env(env.as_mut(), 7, 300) {
        panic!("{p:?}");
    }
    let mut obs = vec![0.0f32; env.observation_space().dim()];
    env.reset(Some(3), &mut obs).unwrap();
    let before = allocs();
    for t in 0..200 {
        let a = [((t as f32) * 0.05).sin() * 0.2, 0.6];
        if env.step(&a, &mut obs).unwrap().done() {
            break;
        }
    }
    assert_eq!(allocs() - before, 0, "stepping with the detectors and num_others allocated");
}

/// One recorded step of the clone: the action, the ego's state and every car's state
/// (`None` = not in the world) after it, and what `step` returned.
struct Recorded {
    action: [f32; 2],
    ego: crest_sim::vehicle::KinematicState,
    traffic: Vec<(usize, Option<crest_sim::vehicle::KinematicState>)>,
    obs: Vec<f32>,
    step: crest_env::Step,
}

fn car_states(env: &DriveEnv) -> Vec<(usize, Option<crest_sim::vehicle::KinematicState>)> {
    let cars = env.world().unwrap().traffic().all_cars();
    cars.iter().enumerate().map(|(i, c)| (i, c.is_present().then(|| c.vehicle().state()))).collect()
}

#[test]
fn replaying_recorded_states_reproduces_step() {
    // The replay path (states placed instead of integrated) must give exactly what `step`
    // gave: observation, reward, events, done flags, info. Lane keeping into traffic (crashes,
    // lidar hits, triggered and removed cars) and a weaving random-ish drive (out of road).
    let mut checked = (0, 0, 0);
    for (seed, weave) in [(1000u64, false), (1004, false), (1009, false), (1001, true), (1013, true)] {
        let mut env = DriveEnv::from_id("MetaDrive-Tut-Hard-v0", []).unwrap();
        let mut obs0 = vec![0.0f32; 259];
        env.reset(Some(seed), &mut obs0).unwrap();
        let world0 = env.world().unwrap().clone();
        let mut run = Vec::new();
        for t in 0..400 {
            let a = if weave { [((t as f32) * 0.37).sin(), 0.4 + 0.6 * ((t as f32) * 0.11).cos()] } else { keep_lane(&env, 45.0) };
            let mut obs = vec![0.0f32; 259];
            let step = env.step(&a, &mut obs).unwrap();
            let done = step.done();
            run.push(Recorded { action: a, ego: env.ego().unwrap().state(), traffic: car_states(&env), obs, step });
            if done {
                break;
            }
        }
        // Replay into a fresh env from the same reset, and from the reset world given directly.
        for direct in [false, true] {
            let mut re = DriveEnv::from_id("MetaDrive-Tut-Hard-v0", []).unwrap();
            let mut obs = vec![0.0f32; 259];
            if direct {
                re.reset_world(world0.clone(), &mut obs).unwrap();
                assert!(re.snapshot().is_none());
            } else {
                re.reset(Some(seed), &mut obs).unwrap();
            }
            assert_eq!(obs, obs0, "seed {seed}: reset observation");
            for (k, r) in run.iter().enumerate() {
                let before = allocs();
                let s =
                    re.replay_step(&crest_env::drive::ReplayStep { action: r.action, ego: r.ego, traffic: &r.traffic }, &mut obs).unwrap();
                assert_eq!(allocs() - before, 0, "seed {seed} step {k}: replay_step allocated");
                assert_eq!(obs, r.obs, "seed {seed} step {k}: observation");
                assert_eq!(s.reward.to_bits(), r.step.reward.to_bits(), "seed {seed} step {k}: reward");
                assert_eq!(s.info.events, r.step.info.events, "seed {seed} step {k}: events");
                assert_eq!((s.terminated, s.truncated), (r.step.terminated, r.step.truncated), "seed {seed} step {k}");
                assert_eq!(s.info.drive, r.step.info.drive, "seed {seed} step {k}: info");
            }
        }
        let last = &run.last().unwrap().step;
        checked.0 += run.len();
        checked.1 += usize::from(last.info.events.contains(Event::CrashVehicle));
        checked.2 += usize::from(last.info.events.contains(Event::OutOfRoad));
    }
    assert!(checked.0 > 500, "{checked:?}");
    assert!(checked.1 > 0 && checked.2 > 0, "no crash / no out-of-road in the replayed runs: {checked:?}");
    // Bad input: a car index out of range.
    let mut env = DriveEnv::from_id("MetaDrive-Tut-Hard-v0", []).unwrap();
    let mut obs = vec![0.0f32; 259];
    env.reset(Some(1000), &mut obs).unwrap();
    let ego = env.ego().unwrap().state();
    let n = env.world().unwrap().traffic().all_cars().len();
    assert!(env.replay_step(&crest_env::drive::ReplayStep { action: [0.0; 2], ego, traffic: &[(n, None)] }, &mut obs).is_err());
}

#[test]
fn a_snapshot_mid_episode_restores_the_same_episode() {
    // issue 12 §1: with several env copies, some copy is always mid-episode, so a snapshot
    // must be possible at any step. Restored into a fresh env, the episode goes on bit for bit:
    // observations (lidar noise included), rewards, events, termination.
    let keys = [("vehicle_config.lidar.gaussian_noise", "0.05")];
    for (seed, at) in [(1000u64, 0usize), (1003, 1), (1007, 57), (1000, 120)] {
        let mut a = DriveEnv::from_id("MetaDrive-Tut-Hard-v0", keys).unwrap();
        let mut obs_a = vec![0.0f32; 259];
        a.reset(Some(seed), &mut obs_a).unwrap();
        let drive = |env: &DriveEnv, t: usize| {
            let k = keep_lane(env, 50.0);
            [k[0] + ((t as f32) * 0.3).sin() * 0.05, k[1]]
        };
        for t in 0..at {
            let act = drive(&a, t);
            assert!(!a.step(&act, &mut obs_a).unwrap().done(), "seed {seed}: ended before step {at}");
        }
        let state = a.snapshot().expect("a generated episode can always be saved");
        let mut b = DriveEnv::from_id("MetaDrive-Tut-Hard-v0", keys).unwrap();
        let mut obs_b = vec![0.0f32; 259];
        b.restore(&state, &mut obs_b).unwrap();
        assert_eq!(obs_a, obs_b, "seed {seed} step {at}: restored observation");
        let mut ended = false;
        for t in at..at + 300 {
            let act = drive(&a, t);
            let (sa, sb) = (a.step(&act, &mut obs_a).unwrap(), b.step(&act, &mut obs_b).unwrap());
            assert_eq!(obs_a, obs_b, "seed {seed} step {t}: observation");
            assert_eq!(sa.reward.to_bits(), sb.reward.to_bits(), "seed {seed} step {t}: reward");
            assert_eq!((sa.info.events, sa.terminated, sa.truncated), (sb.info.events, sb.terminated, sb.truncated));
            if sa.done() {
                ended = true;
                break;
            }
        }
        // The next episode (an unseeded reset draws its scenario) is the same too.
        if ended {
            a.reset(None, &mut obs_a).unwrap();
            b.reset(None, &mut obs_b).unwrap();
            assert_eq!((a.scenario(), &obs_a), (b.scenario(), &obs_b), "seed {seed}: next episode");
        }
    }
    // A corrupt snapshot is an error, not a panic or a wrong episode.
    let mut env = DriveEnv::from_id("MetaDrive-Tut-Hard-v0", []).unwrap();
    let mut obs = vec![0.0f32; 259];
    env.reset(Some(1000), &mut obs).unwrap();
    let state = env.snapshot().unwrap();
    assert!(env.restore(&state[..state.len() - 1], &mut obs).is_err());
    assert!(env.restore(&[0u8; 8], &mut obs).is_err());
}

#[test]
fn a_snapshot_in_the_format_before_mid_episode_snapshots_still_restores() {
    // Resume checkpoints written before mid-episode snapshots (CHANGELOG.md) hold (scenario, traffic seed, RNG, noise RNG).
    let mut env = DriveEnv::from_id("MetaDrive-Tut-Hard-v0", []).unwrap();
    let mut obs = vec![0.0f32; 259];
    env.reset(Some(1005), &mut obs).unwrap();
    let mut old = crest_env::snapshot::Writer::default();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1005);
    let noise = rand_chacha::ChaCha8Rng::seed_from_u64(1005);
    let _: u64 = rand::Rng::random(&mut rng);
    old.u64(1005).u64(1005).rng(&rng).rng(&noise);
    let mut back = DriveEnv::from_id("MetaDrive-Tut-Hard-v0", []).unwrap();
    let mut obs_b = vec![0.0f32; 259];
    back.restore(&old.0, &mut obs_b).unwrap();
    assert_eq!((back.scenario(), &obs_b), (Some(1005), &obs));
}

/// An FNV-1a digest of every observation and reward of 60,000 steps on Tut-Hard and 60,000
/// on the held-out maps, resets included, under seeded random forward-biased actions.
fn episode_digest(keys: &[(&str, &str)]) -> String {
    use rand::Rng;
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |b: &[u8]| {
        for &x in b {
            h = (h ^ x as u64).wrapping_mul(0x100_0000_01b3);
        }
    };
    for id in ["MetaDrive-Tut-Hard-v0", "MetaDrive-Tut-HeldOut-v0"] {
        let mut env = DriveEnv::from_id(id, keys.iter().copied()).unwrap();
        let mut obs = vec![0.0f32; env.observation_space().dim()];
        env.reset(Some(0), &mut obs).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        for _ in 0..60_000 {
            let a = [rng.random_range(-0.3f32..=0.3), rng.random_range(0.0f32..=1.0)];
            let s = env.step(&a, &mut obs).unwrap();
            obs.iter().for_each(|o| eat(&o.to_le_bytes()));
            eat(&s.reward.to_le_bytes());
            if s.done() {
                env.reset(None, &mut obs).unwrap();
                obs.iter().for_each(|o| eat(&o.to_le_bytes()));
            }
        }
    }
    format!("{h:016x}")
}

/// The clone's episodes bit for bit: with the keys a run directory written before
/// `crest_traffic_routing` is resumed with (`pin_clone_behaviour`), those of commit 4459e0e (the
/// simulator the study's clone columns were evaluated with); with line contacts on the reported
/// pose, those of the commit that made MetaDrive's traffic routing the default; with the planar
/// ego, those of the commit that moved line contacts to the body pose; with planar traffic,
/// those of the commit that made the ego Bullet's raycast vehicle; with the defaults, those of
/// the commit that made traffic cars raycast vehicles too. A speed-up must keep all five; a change of the clone's behaviour changes the last on purpose, says so in
/// CHANGELOG.md, and comes with a key whose old value keeps the others.
#[test]
fn the_clones_episodes_are_unchanged_bit_for_bit() {
    let (old_lines, planar, planar_traffic) =
        (("crest_body_line_contacts", "false"), ("crest_raycast_ego", "false"), ("crest_raycast_traffic", "false"));
    assert_eq!(episode_digest(&[("crest_traffic_routing", "false"), old_lines, planar, planar_traffic]), "87d076bbab4bb44b");
    assert_eq!(episode_digest(&[old_lines, planar, planar_traffic]), "55b750dde3097785");
    assert_eq!(episode_digest(&[planar, planar_traffic]), "1dffc4eb6cd36a6b");
    assert_eq!(episode_digest(&[planar_traffic]), "5e5c825281a880f8");
    assert_eq!(episode_digest(&[]), "b2090b1acc8753b9");
}

/// `MetaDrive-Safe-v0` is MetaDrive 0.4.3's `SafeMetaDriveEnv` (`safe_metadrive_env.py`,
/// `default_config`): 100 scenarios, accident_prob 0.8, traffic 0.05, cost 1 per crash or
/// leaving the road, and crashes that do not end the episode; `info` carries the episode's
/// `total_cost` (`cost_function`), the running sum of the steps' costs. A lane keeper meets
/// the accident scenes on its lane and drives on after hitting them.
#[test]
fn the_safe_env_costs_crashes_without_ending_the_episode() {
    let c = DriveConfig::preset(crest_env::drive::SAFE_ID).unwrap();
    assert_eq!((c.num_scenarios, c.start_seed, c.accident_prob, c.traffic_density), (100, 0, 0.8, 0.05));
    assert!(!c.crash_vehicle_done && !c.crash_object_done && c.out_of_road_done);
    assert_eq!((c.crash_vehicle_cost, c.crash_object_cost, c.out_of_road_cost), (1.0, 1.0, 1.0));
    assert_eq!(c.cost_to_reward, Some(false));
    assert!(c.reports_total_cost() && !DriveConfig::preset("MetaDrive-v0").unwrap().reports_total_cost());
    let mut env = DriveEnv::from_id(crest_env::drive::SAFE_ID, []).unwrap();
    let mut obs = vec![0.0; env.observation_space().dim()];
    let (mut crashes_survived, mut costly_episodes) = (0, 0);
    for seed in 0..30 {
        env.reset(Some(seed), &mut obs).unwrap();
        let mut sum = 0.0;
        for _ in 0..400 {
            let s = env.step(&keep_lane(&env, 40.0), &mut obs).unwrap();
            let d = s.info.drive.unwrap();
            let crash = s.info.events.contains(Event::CrashVehicle) || s.info.events.contains(Event::CrashObject);
            let out = s.info.events.contains(Event::OutOfRoad);
            // MetaDrive's cost_function: out of road first, then vehicle, then object.
            assert_eq!(d.cost, if out || crash { 1.0 } else { 0.0 }, "seed {seed}");
            sum += d.cost;
            assert_eq!(d.total_cost, Some(sum), "seed {seed}");
            if crash && !out && !s.info.events.contains(Event::ArriveDest) {
                assert!(
                    !s.terminated,
                    "seed {seed}: a crash does not end the episode ({:?})",
                    s.info.events.iter().map(|e| e.name()).collect::<Vec<_>>()
                );
                crashes_survived += 1;
            }
            if s.done() {
                break;
            }
        }
        costly_episodes += usize::from(sum > 0.0);
    }
    assert!(crashes_survived >= 10 && costly_episodes >= 5, "{crashes_survived} crash steps survived, {costly_episodes} costly episodes");
    // The other ids do not report total_cost, as MetaDrive's other classes do not.
    let mut env = DriveEnv::from_id("MetaDrive-Tut-Hard-v0", []).unwrap();
    env.reset(Some(0), &mut obs).unwrap();
    assert_eq!(env.step(&[0.0, 0.5], &mut obs).unwrap().info.drive.unwrap().total_cost, None);
}
