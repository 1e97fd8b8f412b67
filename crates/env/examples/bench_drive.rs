//! Single-thread throughput of a drive env, resets included.
//!
//! `cargo run --release -p crest-env --example bench_drive -- [ID] [STEPS]`
//! (default `MetaDrive-Tut-Hard-v0`, 200000 steps). Two policies: uniform random actions
//! (short episodes, many resets) and a lane keeper (long episodes); then resets alone (the
//! scenarios in turn, maps cached), in microseconds per reset.

use crest_env::Env;
use crest_env::drive::DriveEnv;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

fn lane_keeper(env: &DriveEnv) -> [f32; 2] {
    let (map, ego, nav) = (env.map().unwrap(), env.ego().unwrap(), env.navigation().unwrap());
    let lane = map.network.lane(nav.reward_lane(map));
    let (s, r) = lane.local_coordinates(ego.position());
    let err = crest_sim::geom::wrap_angle(lane.heading_at(s + 3.0) - ego.heading());
    [(2.0 * err + 0.3 * r).clamp(-1.0, 1.0) as f32, if ego.speed_km_h() < 40.0 { 0.5 } else { 0.0 }]
}

fn main() {
    let mut args = std::env::args().skip(1);
    let id = args.next().unwrap_or_else(|| "MetaDrive-Tut-Hard-v0".into());
    let steps: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(200_000);
    for policy in ["random", "lane-keeper"] {
        let mut env = DriveEnv::from_id(&id, []).expect("drive id");
        let mut obs = vec![0.0f32; env.observation_space().dim()];
        env.reset(Some(0), &mut obs).unwrap();
        // Warm the map cache so that the timing is the steady state.
        for s in 0..env.config().num_scenarios {
            env.reset(Some(s), &mut obs).unwrap();
        }
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (mut episodes, mut arrived) = (0usize, 0usize);
        let t = Instant::now();
        for _ in 0..steps {
            let a = if policy == "random" { [rng.random_range(-1.0..=1.0), rng.random_range(-1.0..=1.0)] } else { lane_keeper(&env) };
            let s = env.step(&a, &mut obs).unwrap();
            if s.done() {
                episodes += 1;
                arrived += s.info.events.is_success() as usize;
                env.reset(None, &mut obs).unwrap();
            }
        }
        let dt = t.elapsed().as_secs_f64();
        println!(
            "{id} {policy:<11}: {steps} steps in {dt:.3} s = {:.0} steps/s (1 thread, lidar {} rays), {episodes} episodes, {arrived} arrived",
            steps as f64 / dt,
            env.config().vehicle_config.lidar.num_lasers
        );
    }
    let mut env = DriveEnv::from_id(&id, []).expect("drive id");
    let mut obs = vec![0.0f32; env.observation_space().dim()];
    let n = env.config().num_scenarios;
    for s in 0..n {
        env.reset(Some(s), &mut obs).unwrap();
    }
    let resets = 20 * n as usize;
    let t = Instant::now();
    for k in 0..resets {
        env.reset(Some(k as u64 % n), &mut obs).unwrap();
    }
    let dt = t.elapsed().as_secs_f64();
    println!("{id} resets     : {resets} in {dt:.3} s = {:.1} µs per reset (1 thread, maps cached)", dt / resets as f64 * 1e6);
}
