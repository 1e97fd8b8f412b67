//! PPO's acceptance check on Pendulum-v1: the mean return of the last 10 episodes finished
//! within 200,000 env steps, for seeds 0, 1, 2, with `algo::ppo::pendulum_settings()` (the RL
//! Baselines3 Zoo's Pendulum PPO without gSDE: 4 envs × 1,024 steps, γ 0.9, λ 0.95, 10 epochs,
//! minibatch 64, lr 1e-3, clip 0.2, observation normalisation). Target: ≥ −400 on every seed.
//!
//! `cargo run --release -p crest-algo --example ppo_pendulum [steps] [seeds…]`

use crest_algo::algo::ppo::{Ppo, pendulum_settings};
use crest_algo::bookkeeping::{EpisodeRecord, Hooks};
use crest_algo::on_policy::{self, OnPolicyParts};
use crest_algo::rng_stream;
use crest_env::VecEnv;

/// Keeps the finished episodes.
#[derive(Default)]
struct Episodes(Vec<EpisodeRecord>);

impl Hooks for Episodes {
    fn on_episode(&mut self, ep: &EpisodeRecord) -> Result<(), crest_algo::bookkeeping::HookError> {
        self.0.push(ep.clone());
        Ok(())
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let steps: u64 = args.first().map(|s| s.parse()).transpose()?.unwrap_or(200_000);
    let seeds: Vec<u64> = if args.len() > 1 { args[1..].iter().map(|s| s.parse()).collect::<Result<_, _>>()? } else { vec![0, 1, 2] };
    let (cfg, lc) = pendulum_settings();
    println!("PPO Pendulum-v1, {steps} steps, {} envs × {} steps per rollout, {cfg:?}", lc.num_envs, cfg.n_steps);
    let mut ok = true;
    for seed in seeds {
        let space = crest_env::make("Pendulum-v1")?.action_space().clone();
        let mut agent = Ppo::new(cfg.clone(), 3, &space, &mut rng_stream(seed, 0))?;
        let envs = (0..lc.num_envs).map(|_| crest_env::make("Pendulum-v1")).collect::<Result<Vec<_>, _>>()?;
        let mut envs = VecEnv::new(envs, false);
        let mut hooks = Episodes::default();
        let parts = OnPolicyParts { envs: &mut envs, eval_env: None, hooks: &mut hooks, on_iteration: None };
        let s = on_policy::train(&mut agent, parts, &lc, steps, seed)?;
        // Only episodes finished within the budget count (the last rollout may end past it).
        let within: Vec<f64> = hooks.0.iter().filter(|e| e.total_steps <= steps).map(|e| e.ret).collect();
        let last10 = within.iter().rev().take(10).sum::<f64>() / within.len().clamp(1, 10) as f64;
        let curve: Vec<String> =
            within.chunks(within.len().div_ceil(10).max(1)).map(|c| format!("{:.0}", c.iter().sum::<f64>() / c.len() as f64)).collect();
        println!(
            "seed {seed}: last-10 return {last10:.1} ({} episodes, {} steps run, {} updates), wall {:.1} s; curve {}",
            within.len(),
            s.total_steps,
            s.updates,
            s.wall_s,
            curve.join(" ")
        );
        ok &= last10 >= -400.0;
    }
    println!("{}", if ok { "PASS: every seed ≥ −400" } else { "FAIL: some seed < −400" });
    Ok(())
}
