//! `gym:` ids through the worker: Pendulum against the native port, the env checker,
//! overrides, and every failure path (missing Python / package / id, a killed worker).

mod common;

use crest_bridge::{BridgeEnv, BridgeOptions};
use crest_env::classic::Pendulum;
use crest_env::{Env, EnvError, Event};

const PENDULUM: &str = "gym:Pendulum-v1";

fn pendulum() -> BridgeEnv {
    common::venv_python();
    BridgeEnv::new(PENDULUM, [], &BridgeOptions::default()).expect("gym:Pendulum-v1 starts (run scripts/setup-python?)")
}

fn close(a: &[f32], b: &[f32], tol: f32) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

#[test]
fn pendulum_matches_the_native_port_step_for_step() {
    let mut py = pendulum();
    assert_eq!(py.id(), PENDULUM);
    let native = Pendulum::new();
    assert_eq!(py.observation_space(), native.observation_space());
    assert_eq!(py.action_space(), native.action_space());
    assert_eq!(py.max_episode_steps(), native.max_episode_steps());
    for seed in [0u64, 7, 12345] {
        let (mut o_py, mut o_rs) = ([0.0f32; 3], [0.0f32; 3]);
        let mut rs = Pendulum::new();
        py.reset(Some(seed), &mut o_py).unwrap();
        rs.reset(Some(seed), &mut o_rs).unwrap();
        for t in 0..200 {
            // Put the native env in the bridged env's state (θ up to a multiple of 2π).
            rs.theta = (o_py[1] as f64).atan2(o_py[0] as f64);
            rs.theta_dot = o_py[2] as f64;
            // Torques beyond ±2 too: both sides must clip the same.
            let a = [3.0 * ((t as f32) * 0.37 + seed as f32).sin()];
            let s_py = py.step(&a, &mut o_py).unwrap();
            let s_rs = rs.step(&a, &mut o_rs).unwrap();
            assert!((s_py.reward - s_rs.reward).abs() < 1e-4, "seed {seed} step {t}: reward {} vs {}", s_py.reward, s_rs.reward);
            assert!(close(&o_py, &o_rs, 1e-4), "seed {seed} step {t}: obs {o_py:?} vs {o_rs:?}");
            assert_eq!((s_py.terminated, s_py.truncated), (s_rs.terminated, s_rs.truncated), "seed {seed} step {t}");
            assert_eq!(s_py.info, s_rs.info, "seed {seed} step {t}");
            assert!(py.last_env_step_ns() > 0);
        }
    }
}

#[test]
fn truncation_reports_max_step_and_reset_none_continues() {
    let mut py = pendulum();
    let mut obs = [0.0f32; 3];
    py.reset(Some(3), &mut obs).unwrap();
    for t in 1..=200 {
        let s = py.step(&[0.0], &mut obs).unwrap();
        assert_eq!(s.truncated, t == 200);
        assert!(!s.terminated);
        assert_eq!(s.info.events.contains(Event::MaxStep), t == 200);
        assert!(s.info.drive.is_none());
    }
    // reset(None) continues the env's RNG: two workers agree on it.
    let mut other = pendulum();
    let mut o2 = [0.0f32; 3];
    other.reset(Some(3), &mut o2).unwrap();
    py.reset(None, &mut obs).unwrap();
    other.reset(None, &mut o2).unwrap();
    assert_eq!(obs, o2);
}

#[test]
fn same_seed_same_start_across_workers() {
    let (mut a, mut b) = (pendulum(), pendulum());
    let (mut oa, mut ob) = ([0.0f32; 3], [0.0f32; 3]);
    a.reset(Some(42), &mut oa).unwrap();
    b.reset(Some(42), &mut ob).unwrap();
    assert_eq!(oa, ob);
    b.reset(Some(43), &mut ob).unwrap();
    assert_ne!(oa, ob);
}

#[test]
fn check_env_passes_on_pendulum() {
    let mut env = crest_bridge::make(PENDULUM, []).expect("make");
    crest_env::check::check_env(env.as_mut(), 11, 450).expect("check_env");
}

#[test]
fn overrides_are_gym_make_kwargs() {
    common::venv_python();
    let mut env = crest_bridge::make(PENDULUM, [("max_episode_steps", "5"), ("g", "9.81")]).unwrap();
    assert_eq!(env.max_episode_steps(), 5);
    let mut obs = [0.0f32; 3];
    env.reset(Some(0), &mut obs).unwrap();
    let done: Vec<bool> = (0..5).map(|_| env.step(&[0.0], &mut obs).unwrap().truncated).collect();
    assert_eq!(done, [false, false, false, false, true]);
    match crest_bridge::make(PENDULUM, [("nonsense", "1")]) {
        Err(EnvError::Config(m)) => assert!(m.contains("nonsense"), "{m}"),
        other => panic!("expected a config error, got {:?}", other.err()),
    }
}

#[test]
fn vector_env_of_workers() {
    common::venv_python();
    let mut v = crest_bridge::make_vec(PENDULUM, [], 3, true).unwrap();
    assert_eq!((v.len(), v.obs_dim(), v.act_dim()), (3, 3, 1));
    v.reset(5).unwrap();
    for _ in 0..210 {
        v.step(&[0.5, -0.5, 1.0]).unwrap();
    }
    assert!(v.obs.iter().all(|x| x.is_finite()));
}

#[test]
fn unknown_ids_are_unknown_id_errors() {
    common::venv_python();
    for id in ["gym:NoSuchEnv-v0", "gym:Pendulum-v9", "metadrive:NoSuch-v0", "Pendulum-v1", "gym:", "carla:Town01"] {
        match crest_bridge::make(id, []) {
            Err(EnvError::UnknownId(got)) => assert_eq!(got, id),
            other => panic!("{id}: expected UnknownId, got {:?}", other.err()),
        }
    }
    assert!(crest_bridge::is_bridge_id("gym:Pendulum-v1") && crest_bridge::is_bridge_id("metadrive:MetaDrive-v0"));
    assert!(!crest_bridge::is_bridge_id("MetaDrive-Tut-Hard-v0"));
}

#[test]
fn missing_python_says_to_run_setup() {
    let opts = BridgeOptions { python: Some("/nonexistent/crest/.venv/bin/python".into()), root: None, timeout: None };
    match BridgeEnv::new(PENDULUM, [], &opts) {
        Err(EnvError::Runtime(m)) => assert!(m.contains("scripts/setup-python") && m.contains("/nonexistent/"), "{m}"),
        other => panic!("expected Runtime, got {:?}", other.err()),
    }
    let opts = BridgeOptions { python: None, root: Some("/nonexistent/crest".into()), timeout: None };
    match BridgeEnv::new(PENDULUM, [], &opts) {
        Err(EnvError::Runtime(m)) => assert!(m.contains("crest_worker.py"), "{m}"),
        other => panic!("expected Runtime, got {:?}", other.err()),
    }
}

#[test]
fn missing_packages_say_to_run_setup() {
    let py = common::venv_python();
    let dir = common::temp_dir("nosite");
    // `python -S`: no site-packages, so neither numpy nor gymnasium can be imported.
    let bare = common::script(&dir, "python", &format!("exec '{}' -S \"$@\"", py.display()));
    let opts = BridgeOptions { python: Some(bare), root: None, timeout: None };
    for id in [PENDULUM, "metadrive:MetaDrive-Tut-Hard-v0"] {
        match BridgeEnv::new(id, [], &opts) {
            Err(EnvError::Runtime(m)) => {
                assert!(m.contains("is not installed") && m.contains("scripts/setup-python") && m.contains(id), "{m}")
            }
            other => panic!("{id}: expected Runtime, got {:?}", other.err()),
        }
    }
    // A gym id whose module is missing.
    match crest_bridge::make("gym:no_such_module:Foo-v0", []) {
        Err(EnvError::Runtime(m)) => assert!(m.contains("no_such_module") && m.contains("not installed"), "{m}"),
        other => panic!("expected Runtime, got {:?}", other.err()),
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_killed_worker_is_a_runtime_error_naming_the_id_and_its_stderr() {
    let py = common::venv_python();
    let dir = common::temp_dir("kill");
    let noisy = common::script(&dir, "python", &format!("echo 'worker-says-hello' >&2\nexec '{}' \"$@\"", py.display()));
    let mut env = BridgeEnv::new(PENDULUM, [], &BridgeOptions { python: Some(noisy), root: None, timeout: None }).unwrap();
    let mut obs = [0.0f32; 3];
    env.reset(Some(0), &mut obs).unwrap();
    env.step(&[0.1], &mut obs).unwrap();
    let pid = env.worker_pid();
    let st = std::process::Command::new("kill").args(["-9", &pid.to_string()]).status().unwrap();
    assert!(st.success());
    let err = env.step(&[0.1], &mut obs).unwrap_err();
    let EnvError::Runtime(m) = &err else { panic!("expected Runtime, got {err:?}") };
    assert!(m.contains(PENDULUM) && m.contains(&pid.to_string()), "{m}");
    assert!(m.contains("signal: 9"), "{m}");
    assert!(m.contains("worker-says-hello"), "{m}");
    // Every later call repeats it.
    assert_eq!(env.reset(None, &mut obs).unwrap_err(), err);
    assert_eq!(env.step(&[0.1], &mut obs).unwrap_err(), err);
    drop(env);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn bad_calls_are_errors_not_panics() {
    let mut env = pendulum();
    let mut obs = [0.0f32; 3];
    // Gymnasium's OrderEnforcing: step before reset.
    assert!(matches!(env.step(&[0.0], &mut obs), Err(EnvError::Runtime(_))));
    env.reset(Some(0), &mut obs).unwrap();
    assert!(matches!(env.step(&[f32::NAN], &mut obs), Err(EnvError::InvalidAction(_))));
    assert!(matches!(env.step(&[0.0, 0.0], &mut obs), Err(EnvError::InvalidAction(_))));
    assert!(matches!(env.step(&[0.0], &mut [0.0; 2]), Err(EnvError::Runtime(_))));
    // The worker survives all of these.
    env.step(&[0.0], &mut obs).unwrap();
}

#[test]
fn dropping_the_env_ends_its_worker() {
    let env = pendulum();
    let pid = env.worker_pid();
    assert!(common::alive(pid));
    drop(env);
    assert!(!common::alive(pid), "worker {pid} outlived its env");
}

#[test]
fn a_hung_worker_is_killed_after_the_timeout_with_a_clear_error() {
    let dir = common::temp_dir("hung");
    // An "interpreter" that starts, says something on stderr, and never answers.
    let hung = common::script(&dir, "python", "echo 'worker-is-thinking' >&2\nexec sleep 1000");
    let opts = BridgeOptions { python: Some(hung), root: None, timeout: Some(std::time::Duration::from_millis(500)) };
    let t = std::time::Instant::now();
    let err = match BridgeEnv::new(PENDULUM, [], &opts) {
        Err(e) => e,
        Ok(_) => panic!("a worker that never answers cannot make an env"),
    };
    let waited = t.elapsed().as_secs_f64();
    let EnvError::Runtime(m) = &err else { panic!("expected Runtime, got {err:?}") };
    assert!(m.contains("no reply for 0.5 s") && m.contains("CREST_BRIDGE_TIMEOUT_S") && m.contains(PENDULUM), "{m}");
    assert!(m.contains("worker-is-thinking"), "{m}");
    assert!(waited >= 0.5, "gave up after {waited} s, before the timeout");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_snapshot_restores_the_gymnasium_env_exactly() {
    common::venv_python();
    let mut env = BridgeEnv::new(PENDULUM, [], &BridgeOptions::default()).unwrap();
    let mut obs = [0.0f32; 3];
    env.reset(Some(7), &mut obs).unwrap();
    for k in 0..5 {
        env.step(&[0.3 * k as f32 - 0.6], &mut obs).unwrap();
    }
    let state = env.snapshot().expect("Pendulum pickles");
    let at_snapshot = obs;
    let run = |env: &mut BridgeEnv| -> Vec<(f64, bool, [f32; 3])> {
        let mut o = [0.0f32; 3];
        (0..200)
            .map(|k| {
                let s = env.step(&[((k % 7) as f32 - 3.0) / 2.0], &mut o).unwrap();
                (s.reward, s.truncated, o)
            })
            .collect()
    };
    let first = run(&mut env);
    let mut restored = [0.0f32; 3];
    env.restore(&state, &mut restored).unwrap();
    assert_eq!(restored, at_snapshot, "restore writes the observation at the snapshot");
    let again = run(&mut env);
    assert_eq!(first, again, "the same actions after a restore give the same transitions");
    // The time limit's step counter came back too: step 5 + 195 = 200 is the first truncated one.
    assert!(first[194].1 && !first[193].1, "{:?}", &first[193..195]);
    // Restoring garbage is a runtime error, not a crash.
    assert!(matches!(env.restore(b"not a pickle", &mut restored), Err(EnvError::Runtime(_))));
}
