//! `crest-rl reproduce`: the paper's comparison as named sweep presets: `paper` (DDPG, DDPG-S,
//! TD3 for 100k steps, PPO for 1M), `paper-ablation` (the appendix's DDPG-S variants) and
//! `quick` (a demo in minutes). Each is a [`SweepPlan`] run by `crest-rl sweep`'s code, so the
//! runs, resumption, backends and report are the sweep's.

use crate::CliError;
use crate::args::{ReproduceArgs, SweepArgs};
use crate::cmd::sweep::{self, GroupSpec, PaperRow, SweepPlan};

/// The groups of a reproduce preset, with the paper's published numbers (baselines.md, "The
/// paper's experiment").
fn plan(preset: &str, env: &str, seeds: u64) -> Result<SweepPlan, CliError> {
    let job = |label: &str, key: &str, algo: &str, steps: u64, sets: &[&str], paper: Option<PaperRow>| GroupSpec {
        label: label.into(),
        key: key.into(),
        algo: algo.into(),
        preset: Some("paper".into()),
        steps: Some(steps),
        sets: sets.iter().map(|s| s.to_string()).collect(),
        paper,
    };
    let row = |success: f64, reward: f64, samples: u64, wall_s: Option<f64>| {
        Some(PaperRow { success: success.is_finite().then_some(success), reward: Some(reward), samples: Some(samples), wall_s })
    };
    let (ddpg, ddpg_s, td3, ppo) = (
        row(0.44, 263.46, 100_000, Some(558.0)),
        row(0.51, 282.02, 100_000, Some(5545.0)),
        row(0.29, 234.17, 100_000, Some(521.0)),
        row(0.30, 219.79, 1_020_000, None),
    );
    let groups = match preset {
        "paper" => vec![
            job("DDPG", "ddpg", "ddpg", 100_000, &[], ddpg),
            job("DDPG-S", "ddpg-s", "ddpg-s", 100_000, &[], ddpg_s),
            job("TD3", "td3", "td3", 100_000, &[], td3),
            job("PPO", "ppo", "ppo", 1_000_000, &[], ppo),
        ],
        "paper-ablation" => vec![
            job("DDPG-S", "ddpg-s", "ddpg-s", 100_000, &[], ddpg_s),
            job("DDPG-S, buffer 50k", "ddpg-s-buffer50k", "ddpg-s", 100_000, &["loop.buffer_size=50000"], row(0.52, 260.0, 100_000, None)),
            job(
                "DDPG-S, coreset 32",
                "ddpg-s-coreset32",
                "ddpg-s",
                100_000,
                &["sampler.coreset_size=32"],
                row(f64::NAN, 160.0, 100_000, None),
            ),
            job("DDPG-S, 5 random sets", "ddpg-s-sets5", "ddpg-s", 100_000, &["sampler.num_sets=5"], row(f64::NAN, 165.0, 100_000, None)),
            job("DDPG, random 64 (no selection)", "ddpg-random64", "ddpg-s", 100_000, &["sampler.selector=random"], None),
        ],
        "quick" => {
            // Small networks so that 25k steps (where the paper preset's returns start to
            // rise) fit the demo's few minutes; the sampler's refresh follows the warm-up.
            let off: &[&str] = &["hidden=[64,64]", "loop.learning_starts=2000", "sampler.refresh_every=2000"];
            vec![
                job("DDPG", "ddpg", "ddpg", 25_000, &off[..2], ddpg),
                job("DDPG-S", "ddpg-s", "ddpg-s", 25_000, off, ddpg_s),
                job("TD3", "td3", "td3", 25_000, &off[..2], td3),
                job("PPO", "ppo", "ppo", 50_000, &["ppo.n_steps=1000"], ppo),
            ]
        }
        other => return Err(CliError::input(format!("unknown reproduce preset `{other}` (expected paper, paper-ablation, quick)"))),
    };
    Ok(SweepPlan {
        title: format!("crest-rl reproduce --preset {preset} on {env}"),
        envs: vec![env.to_string()],
        seeds,
        threads: 1,
        groups,
    })
}

pub fn run(a: ReproduceArgs) -> Result<(), CliError> {
    let seeds = a.seeds.unwrap_or(if a.preset == "quick" { 1 } else { 3 });
    if seeds == 0 {
        return Err(CliError::input("--seeds must be positive"));
    }
    let plan = plan(&a.preset, &a.env, seeds)?;
    plan.check()?;
    if a.out.join("sweep.toml").exists() && SweepPlan::load(&a.out)? != plan {
        return Err(CliError::input(format!("{} holds a different sweep (its sweep.toml); choose another --out", a.out.display())));
    }
    let args = SweepArgs {
        algo: vec![],
        env: vec![],
        seeds: None,
        steps: None,
        preset: None,
        set: vec![],
        grid: vec![],
        file: None,
        out: Some(a.out.clone()),
        resume: None,
        task: None,
        dir: None,
        backend: a.backend,
        ray_address: a.ray_address,
        ray_storage: a.ray_storage,
        ray_max_retries: 3,
        jobs: a.jobs,
        threads: None,
        report_only: a.report_only,
        reference: a.reference,
        bootstrap_reps: a.bootstrap_reps,
    };
    sweep::start(&plan, &a.out, &args)
}
