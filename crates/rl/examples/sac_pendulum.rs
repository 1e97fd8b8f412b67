//! SAC on Pendulum-v1 through the library's off-policy loop, one line per seed.
//!
//! `cargo run --release -p crest-algo --example sac_pendulum -- [steps] [hidden] [seeds…]`,
//! e.g. `-- 20000 256 0 1 2` (the defaults). Settings: RL Baselines3 Zoo's Pendulum SAC (SB3's
//! defaults with lr 1e-3: γ 0.99, batch 256, 100 random warm-up steps); exploration is the
//! loop's Gaussian noise 0.1 around the deterministic policy. Measured (2-core Xeon, shared):
//! last-10 returns −207.9, −147.4, −153.0 for seeds 0, 1, 2 after 20k steps, 150–180 s each.

use crest_algo::algo::{Sac, SacConfig};
use crest_algo::bookkeeping::Hooks;
use crest_algo::off_policy::{self, LoopConfig, LoopParts};
use crest_algo::rng_stream;
use crest_algo::sampler::Uniform;
use crest_env::VecEnv;

/// Discards everything the loop reports.
struct Quiet;

impl Hooks for Quiet {}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let steps: u64 = args.first().map(|s| s.parse()).transpose()?.unwrap_or(20_000);
    let hidden: usize = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(256);
    let mut seeds: Vec<u64> = args.iter().skip(2).map(|s| s.parse()).collect::<Result<_, _>>()?;
    if seeds.is_empty() {
        seeds = vec![0, 1, 2];
    }
    for seed in seeds {
        let mut envs = VecEnv::new(vec![crest_env::make("Pendulum-v1")?], false);
        let space = envs.first().action_space().clone();
        let cfg = SacConfig {
            gamma: 0.99,
            hidden: vec![hidden, hidden],
            actor_lr: 1e-3,
            critic_lr: 1e-3,
            alpha_lr: 1e-3,
            ..SacConfig::default()
        };
        let mut agent = Sac::new(cfg, envs.obs_dim(), &space, &mut rng_stream(seed, 0));
        let lc = LoopConfig { learning_starts: 100, batch_size: 256, buffer_size: 200_000, ..LoopConfig::default() };
        let parts = LoopParts { envs: &mut envs, eval_env: None, sampler: &mut Uniform::default(), hooks: &mut Quiet };
        let s = off_policy::train(&mut agent, parts, &lc, steps, seed)?;
        println!(
            "seed {seed}: last-10 return {:.1}, last-100 {:.1}, alpha {:.4}, {} steps in {:.1} s",
            s.last10_reward,
            s.episode_reward,
            agent.alpha(),
            s.total_steps,
            s.wall_s
        );
    }
    Ok(())
}
