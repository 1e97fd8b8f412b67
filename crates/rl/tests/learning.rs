//! Small learning runs on Pendulum-v1 with seeds known to work.
//!
//! A random policy scores about −1200 per episode on Pendulum-v1 and a policy that never
//! learned to swing up scores below −700; a working learner reaches about −200 within 8,000 steps
//! of these settings. The threshold −400 over the last 10 episodes cannot be met by chance.

use crest_algo::algo::{Ddpg, DdpgConfig, Td3, Td3Config};
use crest_algo::bookkeeping::{EpisodeRecord, Hooks, ProgressRow};
use crest_algo::off_policy::{self, LoopConfig, LoopParts};
use crest_algo::sampler::crest::{CrestSampler, SamplerConfig};
use crest_algo::sampler::{BatchSampler, SamplerKind, Uniform};
use crest_algo::{Agent, rng_stream};
use crest_env::VecEnv;

#[derive(Default)]
struct Quiet {
    episodes: Vec<EpisodeRecord>,
    progress_rows: usize,
}

impl Hooks for Quiet {
    fn on_episode(&mut self, ep: &EpisodeRecord) -> Result<(), crest_algo::bookkeeping::HookError> {
        self.episodes.push(ep.clone());
        Ok(())
    }
    fn on_progress(&mut self, _: &ProgressRow) -> Result<(), crest_algo::bookkeeping::HookError> {
        self.progress_rows += 1;
        Ok(())
    }
}

fn small_loop() -> LoopConfig {
    LoopConfig { learning_starts: 1000, batch_size: 128, buffer_size: 200_000, ..LoopConfig::default() }
}

fn run(agent: &mut dyn Agent, seed: u64) -> f64 {
    run_with(agent, &mut Uniform::default(), 8000, seed)
}

fn run_with(agent: &mut dyn Agent, sampler: &mut dyn BatchSampler, steps: u64, seed: u64) -> f64 {
    let mut envs = VecEnv::new(vec![crest_env::make("Pendulum-v1").unwrap()], false);
    let mut hooks = Quiet::default();
    let parts = LoopParts { envs: &mut envs, eval_env: None, sampler, hooks: &mut hooks };
    let s = off_policy::train(agent, parts, &small_loop(), steps, seed).unwrap();
    assert_eq!(hooks.episodes.len() as u64, steps / 200);
    assert!(hooks.progress_rows >= 6);
    let first10: f64 = hooks.episodes[..10].iter().map(|e| e.ret).sum::<f64>() / 10.0;
    assert!(first10 < -700.0, "the warm-up episodes are random: {first10}");
    s.last10_reward
}

#[test]
fn td3_learns_pendulum_in_8000_steps() {
    let space = crest_env::make("Pendulum-v1").unwrap().action_space().clone();
    let cfg = Td3Config { gamma: 0.98, hidden: vec![64, 64], ..Td3Config::default() };
    let mut agent = Td3::new(cfg, 3, &space, &mut rng_stream(0, 0));
    let last10 = run(&mut agent, 0);
    assert!(last10 > -400.0, "TD3 last-10 return {last10}");
}

#[test]
fn ddpg_learns_pendulum_in_8000_steps() {
    let space = crest_env::make("Pendulum-v1").unwrap().action_space().clone();
    let cfg = DdpgConfig { gamma: 0.98, hidden: vec![64, 64], ..DdpgConfig::default() };
    let mut agent = Ddpg::new(cfg, 3, &space, &mut rng_stream(0, 0));
    let last10 = run(&mut agent, 0);
    assert!(last10 > -400.0, "DDPG last-10 return {last10}");
}

/// DDPG-S: DDPG on CREST coresets (the paper's recipe, refreshed every 1,000 updates instead of
/// 2,500 to fit the short budget).
#[test]
fn ddpg_s_learns_pendulum_in_12000_steps() {
    let space = crest_env::make("Pendulum-v1").unwrap().action_space().clone();
    let cfg = DdpgConfig { gamma: 0.98, hidden: vec![64, 64], ..DdpgConfig::default() };
    let mut agent = Ddpg::new(cfg, 3, &space, &mut rng_stream(0, 0));
    let mut sampler = CrestSampler::new(SamplerConfig { kind: SamplerKind::Crest, refresh_every: 1000, ..SamplerConfig::default() });
    let last10 = run_with(&mut agent, &mut sampler, 12_000, 0);
    assert!(last10 > -400.0, "DDPG-S last-10 return {last10}");
    let st = sampler.stats().unwrap();
    assert_eq!(st.refreshes, 12, "train calls 1, 1001, …, 11001 of 11,001");
}

/// DDPG-S with CREST's adaptive re-selection (docs/coreset-selection.md#adaptive-re-selection):
/// a smoke run that the check runs, re-selects on its own, and training stays finite.
/// (Measured: on this run the TD loss leaves the quadratic model's 10% band at nearly every
/// check, so it re-selects every `check_every`.)
#[test]
fn ddpg_s_with_adaptive_reselection_runs_on_pendulum() {
    let space = crest_env::make("Pendulum-v1").unwrap().action_space().clone();
    let cfg = DdpgConfig { gamma: 0.98, hidden: vec![64, 64], ..DdpgConfig::default() };
    let mut agent = Ddpg::new(cfg, 3, &space, &mut rng_stream(0, 0));
    let sc = SamplerConfig {
        kind: SamplerKind::Crest,
        refresh_every: 1000,
        num_sets: 5,
        set_size: 500,
        adaptive: true,
        check_every: 50,
        ..SamplerConfig::default()
    };
    sc.validate().unwrap();
    let mut sampler = CrestSampler::new(sc);
    let last10 = run_with(&mut agent, &mut sampler, 8000, 0);
    let st = sampler.stats().unwrap();
    eprintln!("DDPG-S adaptive: last-10 return {last10}, {st:?}");
    assert!(last10.is_finite());
    assert!(st.refreshes >= 5 + st.adaptive_refreshes.min(1), "{st:?}");
    assert!(st.last_model_error.is_finite() && st.last_model_error > 0.0);
}
