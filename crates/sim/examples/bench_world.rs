//! Micro benchmark of `World::step` (release build):
//! `cargo run --release -p crest-sim --example bench_world [steps]`.
//!
//! 1. Tut-Hard config (seeds 1000-1019), uniformly random ego actions, a new scenario when
//!    the ego is out of road / crashed or after 1000 steps (resets timed separately);
//! 2. the same with the ego ignoring contacts (it drives on off-road, triggered cars keep driving);
//! 3. respawn traffic mode (every car active from the start), to price active traffic.

use crest_sim::traffic::TrafficMode;
use crest_sim::world::{World, WorldConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::time::{Duration, Instant};

fn run(label: &str, cfg: &WorldConfig, steps: usize, stop_on_contact: bool) {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut seed = 1000u64;
    let mut reset_time = Duration::ZERO;
    let mut resets = 0usize;
    let t0 = Instant::now();
    let mut w = World::new(seed, cfg).expect("world");
    reset_time += t0.elapsed();
    let mut step_time = Duration::ZERO;
    let mut episode = 0usize;
    let (mut active, mut present) = (0usize, 0usize);
    let mut done_steps = 0usize;
    while done_steps < steps {
        let chunk = 256.min(steps - done_steps);
        let t = Instant::now();
        let mut need_reset = false;
        let mut k = 0;
        while k < chunk {
            let a = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
            let c = w.step(a);
            black_box(&c);
            k += 1;
            episode += 1;
            if (stop_on_contact && (c.out_of_road() || c.crash())) || episode >= 1000 {
                need_reset = true;
                break;
            }
        }
        step_time += t.elapsed();
        done_steps += k;
        active += w.traffic().active_count() * k;
        present += w.traffic().present_count() * k;
        if need_reset {
            seed = 1000 + (seed + 1 - 1000) % 20;
            let t = Instant::now();
            w = World::new(seed, cfg).expect("world");
            reset_time += t.elapsed();
            resets += 1;
            episode = 0;
        }
    }
    let us = step_time.as_secs_f64() * 1e6 / done_steps as f64;
    println!(
        "{label}: {done_steps} steps, {:.0} steps/s, {us:.3} us/step; mean cars present {:.1}, active {:.1}; {} resets, {:.1} us/reset (World::new incl. map generation)",
        1e6 / us,
        present as f64 / done_steps as f64,
        active as f64 / done_steps as f64,
        resets + 1,
        reset_time.as_secs_f64() * 1e6 / (resets + 1) as f64
    );
}

fn main() {
    let steps: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(2_000_000);
    let hard = WorldConfig::tut_hard();
    run("tut-hard, random actions, reset on contact", &hard, steps, true);
    run("tut-hard, random actions, no reset on contact", &hard, steps, false);
    let mut respawn = WorldConfig::tut_hard();
    respawn.traffic.mode = TrafficMode::Respawn;
    run("respawn traffic (all active), no reset on contact", &respawn, steps / 4, false);
    // Physics alone: one traffic-class vehicle step.
    let mut v = crest_sim::vehicle::Vehicle::new(crest_sim::vehicle::VehicleClass::M.nominal_params(), Default::default(), 0.0);
    let n = 1_000_000;
    let t = Instant::now();
    for i in 0..n {
        v.step([black_box(0.05 * ((i % 7) as f64 - 3.0) / 3.0), black_box(0.3)]);
    }
    black_box(v.position());
    println!("Vehicle::step alone: {:.3} us", t.elapsed().as_secs_f64() * 1e6 / n as f64);
    // Reset cost on a cached map.
    let w = World::new(1003, &hard).expect("world");
    let map = std::sync::Arc::clone(w.map_arc());
    let n = 2000;
    let t = Instant::now();
    for i in 0..n {
        black_box(World::from_map(std::sync::Arc::clone(&map), 1003 + i as u64, &hard).expect("world"));
    }
    println!("World::from_map on a cached map: {:.1} us", t.elapsed().as_secs_f64() * 1e6 / n as f64);
}
