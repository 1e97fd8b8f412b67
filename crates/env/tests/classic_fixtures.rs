//! The classic-control ports against trajectories recorded from Gymnasium 1.0.0
//! (`python/fixtures/classic_fixtures.py`; the files' README describes the columns).

use crest_env::classic::{MountainCarContinuous, Pendulum};
use crest_env::{Env, check::check_env};

struct Row {
    seed: u64,
    step: usize,
    state: [f64; 2],
    action: f64,
    obs: Vec<f64>,
    reward: f64,
    terminated: bool,
    truncated: bool,
}

fn rows(text: &str, obs_dim: usize) -> Vec<Row> {
    text.lines()
        .skip_while(|l| l.starts_with('#'))
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let num = |i: usize| f[i].parse::<f64>().unwrap_or_else(|_| panic!("bad number {:?}", f[i]));
            Row {
                seed: f[0].parse().unwrap(),
                step: f[1].parse().unwrap(),
                state: [num(2), num(3)],
                action: num(4),
                obs: (0..obs_dim).map(|i| num(5 + i)).collect(),
                reward: num(5 + obs_dim),
                terminated: num(6 + obs_dim) != 0.0,
                truncated: num(7 + obs_dim) != 0.0,
            }
        })
        .collect()
}

fn close(a: f64, b: f64, tol: f64, what: &str) {
    assert!((a - b).abs() <= tol * (1.0 + b.abs()), "{what}: ours {a} vs gymnasium {b}");
}

/// Replays every recorded episode from its recorded initial state. With `resync`, the env is put
/// into the recorded state before every step, so each step is checked on its own (Gymnasium is
/// fed `f64` actions, we `f32` ones, and that last-bit difference accumulates over ~1000 steps).
fn replay<E: Env>(rows: &[Row], mut env: E, set_state: impl Fn(&mut E, [f64; 2]), tol: f64, resync: bool) -> usize {
    let d = env.observation_space().dim();
    let mut obs = vec![0.0f32; d];
    let mut checked = 0;
    for r in rows {
        if r.step == 0 {
            env.reset(Some(r.seed), &mut obs).unwrap();
            set_state(&mut env, r.state);
            continue;
        }
        if resync {
            let prev = rows.iter().find(|p| p.seed == r.seed && p.step + 1 == r.step).unwrap();
            set_state(&mut env, prev.state);
        }
        let s = env.step(&[r.action as f32], &mut obs).unwrap();
        let what = format!("seed {} step {}", r.seed, r.step);
        for (o, want) in obs.iter().zip(&r.obs) {
            close(*o as f64, *want, tol, &format!("{what} obs"));
        }
        close(s.reward, r.reward, tol, &format!("{what} reward"));
        assert_eq!((s.terminated, s.truncated), (r.terminated, r.truncated), "{what} flags");
        checked += 1;
    }
    checked
}

#[test]
fn pendulum_matches_gymnasium_step_for_step() {
    let rows = rows(include_str!("fixtures/pendulum_v1.csv"), 3);
    let n = replay(
        &rows,
        Pendulum::new(),
        |e, s| {
            e.theta = s[0];
            e.theta_dot = s[1];
        },
        1e-4,
        false,
    );
    assert_eq!(n, 1000);
}

#[test]
fn mountain_car_matches_gymnasium_step_for_step() {
    let rows = rows(include_str!("fixtures/mountain_car_continuous_v0.csv"), 2);
    let n = replay(
        &rows,
        MountainCarContinuous::new(),
        |e, s| {
            e.position = s[0];
            e.velocity = s[1];
        },
        1e-6,
        true,
    );
    assert!(n > 3000, "{n}");
    assert!(rows.iter().any(|r| r.terminated), "the fixture reaches the goal");
}

#[test]
fn reset_distributions_match_gymnasium() {
    let mut env = Pendulum::new();
    let mut obs = [0.0f32; 3];
    let (mut lo, mut hi) = (f64::MAX, f64::MIN);
    for seed in 0..2000 {
        env.reset(Some(seed), &mut obs).unwrap();
        assert!(env.theta >= -std::f64::consts::PI && env.theta < std::f64::consts::PI);
        assert!(env.theta_dot.abs() <= 1.0);
        lo = lo.min(env.theta);
        hi = hi.max(env.theta);
    }
    assert!(lo < -3.0 && hi > 3.0, "theta covers U[-pi, pi]: [{lo}, {hi}]");
    let mut car = MountainCarContinuous::new();
    let mut obs = [0.0f32; 2];
    for seed in 0..500 {
        car.reset(Some(seed), &mut obs).unwrap();
        assert!((-0.6..-0.4).contains(&car.position) && car.velocity == 0.0);
    }
}

#[test]
fn every_shipped_env_passes_the_checker() {
    for spec in crest_env::registry() {
        let mut env = crest_env::make(spec.id).unwrap();
        check_env(env.as_mut(), 3, 1500).unwrap_or_else(|p| panic!("{}: {p:?}", spec.id));
    }
}

#[test]
fn unknown_ids_are_errors() {
    assert!(crest_env::make("Pendulum-v9").is_err());
}
