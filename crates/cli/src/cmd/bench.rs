//! `crest-rl bench …`: speed measurements (never timed tests).

use crate::CliError;
use crate::args::BenchUpdateArgs;
use crest_algo::algo::{Ddpg, DdpgConfig};
use crest_algo::buffer::Batch;
use crest_algo::{Agent, rng_stream};
use crest_env::BoxSpace;
use rand::Rng;
use std::time::Instant;

/// The DDPG update of spec/nn.md: actor 259→h→h→2 (tanh), critic 261→h→h→1, Adam on both,
/// Polyak on both targets, one random batch reused.
pub fn update(a: BenchUpdateArgs) -> Result<(), CliError> {
    if a.hidden == 0 || a.batch == 0 || a.iters == 0 {
        return Err(CliError::input("--hidden, --batch and --iters must be positive"));
    }
    let (obs_dim, act_dim) = (259, 2);
    let mut rng = rng_stream(0, 0);
    let cfg = DdpgConfig { hidden: vec![a.hidden, a.hidden], actor_lr: 1e-4, critic_lr: 1e-4, ..DdpgConfig::default() };
    let mut agent = Ddpg::new(cfg, obs_dim, &BoxSpace::uniform(act_dim, -1.0, 1.0), &mut rng);
    let n = a.batch;
    let mut r = |k: usize, lo: f32, hi: f32| (0..k).map(|_| rng.random_range(lo..hi)).collect::<Vec<f32>>();
    let batch = Batch {
        size: n,
        obs: r(n * obs_dim, -1.0, 1.0),
        act: r(n * act_dim, -1.0, 1.0),
        rew: r(n, -1.0, 1.0),
        next_obs: r(n * obs_dim, -1.0, 1.0),
        done: (0..n).map(|i| (i % 50 == 0) as u8 as f32).collect(),
        weight: vec![1.0; n],
        index: (0..n).collect(),
    };
    let mut urng = rng_stream(0, 3);
    for _ in 0..20 {
        agent.update(&batch, &mut urng);
    }
    let mut times: Vec<f64> = (0..a.iters)
        .map(|_| {
            let t = Instant::now();
            agent.update(&batch, &mut urng);
            t.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    if a.json {
        println!(
            "{}",
            serde_json::json!({"median_us": median, "hidden": a.hidden, "batch": a.batch, "threads": a.threads, "iters": a.iters})
        );
    } else {
        println!(
            "DDPG update, obs 259, action 2, hidden {h}-{h}, batch {}: median {median:.0} µs over {} updates ({} thread(s))",
            a.batch,
            a.iters,
            a.threads,
            h = a.hidden
        );
    }
    Ok(())
}
