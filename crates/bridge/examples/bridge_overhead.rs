//! The bridge's cost per step: the round trip of `BridgeEnv::step` on `gym:Pendulum-v1`
//! against Gymnasium's own `env.step`, timed in the worker and, separately, by a plain Python
//! loop in this same session.
//!
//! `cargo run --release -p crest-bridge --example bridge_overhead [-- STEPS [ID]]`
//! (default 20000 steps of `gym:Pendulum-v1`; needs `scripts/setup-python`).

use crest_bridge::{BridgeEnv, BridgeOptions};
use crest_env::Env;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let steps: usize = args.next().map(|s| s.parse()).transpose()?.unwrap_or(20_000);
    let id = args.next().unwrap_or_else(|| "gym:Pendulum-v1".to_string());
    let mut env = BridgeEnv::new(&id, [], &BridgeOptions::default())?;
    let mut obs = vec![0.0f32; env.observation_space().dim()];
    let act_dim = env.action_space().dim();
    let action: Vec<f32> = (0..act_dim).map(|i| 0.3 - 0.1 * i as f32).collect();
    env.reset(Some(0), &mut obs)?;
    let mut run = |env: &mut BridgeEnv, n: usize| -> Result<(f64, f64), crest_env::EnvError> {
        let (mut wall, mut inner) = (0u128, 0u128);
        for _ in 0..n {
            let t = Instant::now();
            let s = env.step(&action, &mut obs)?;
            wall += t.elapsed().as_nanos();
            inner += env.last_env_step_ns() as u128;
            if s.done() {
                env.reset(None, &mut obs)?;
            }
        }
        Ok((wall as f64 / n as f64 / 1e3, inner as f64 / n as f64 / 1e3))
    };
    run(&mut env, steps / 10 + 100)?; // warm-up
    let (wall, inner) = run(&mut env, steps)?;

    // Gymnasium alone, same interpreter, same action, no bridge.
    let inner_id = id.strip_prefix("gym:").unwrap_or(&id);
    let python = crest_bridge::find_python(&crest_bridge::find_root()?);
    let code = format!(
        "import time, numpy as np, gymnasium as gym\n\
         e = gym.make({inner_id:?}); e.reset(seed=0); a = np.array({action:?}, dtype=np.float32)\n\
         def run(n):\n\
         \x20   t = time.perf_counter_ns()\n\
         \x20   for _ in range(n):\n\
         \x20       r = e.step(a)\n\
         \x20       if r[2] or r[3]: e.reset()\n\
         \x20   return (time.perf_counter_ns() - t) / n / 1e3\n\
         run({warm}); print(run({steps}))\n",
        warm = steps / 10 + 100
    );
    let out = std::process::Command::new(&python).args(["-c", &code]).output()?;
    if !out.status.success() {
        return Err(format!("python timing loop failed: {}", String::from_utf8_lossy(&out.stderr)).into());
    }
    let plain: f64 = String::from_utf8_lossy(&out.stdout).trim().parse()?;

    println!("{id}, {steps} steps, Python {}:", env.python_version());
    println!("  bridge round trip per step         {wall:8.2} µs");
    println!("  env.step inside the worker         {inner:8.2} µs");
    println!("  env.step in a plain Python loop    {plain:8.2} µs");
    println!("  overhead (round trip − worker)     {:8.2} µs", wall - inner);
    println!("  overhead (round trip − plain loop) {:8.2} µs", wall - plain);
    Ok(())
}
