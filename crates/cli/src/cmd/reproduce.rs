//! `crest-rl reproduce`: the paper's comparison as named sweep presets: `paper` (DDPG, DDPG-S,
//! TD3 for 100k steps, PPO for 1M), `paper-ablation` (the appendix's DDPG-S variants), `quick`
//! (a demo in minutes), `study` (DDPG-S against DDPG and the controls that explain a
//! difference: uniform and random batches of 64, LaBER, prioritized replay; TD3, TD3-S and PPO;
//! every final policy scored on the held-out maps on the clone and on real MetaDrive) and
//! `study-smoke` (the study's arms at a size for tests). Each is a [`SweepPlan`] run by
//! `crest-rl sweep`'s code, so the runs, resumption, backends and report are the sweep's.

use crate::CliError;
use crate::args::{ReproduceArgs, SweepArgs};
use crate::cmd::sweep::{self, Comparison, GroupSpec, PaperRow, RunNames, RunOrder, SweepPlan};

/// The groups of a reproduce preset, with the paper's published numbers
/// (docs/baseline-settings.md#the-papers-experiment).
fn plan(preset: &str, env: &str, seeds: u64) -> Result<SweepPlan, CliError> {
    let job = |label: &str, key: &str, algo: &str, steps: u64, sets: &[&str], paper: Option<PaperRow>| GroupSpec {
        label: label.into(),
        key: key.into(),
        algo: algo.into(),
        preset: Some("paper".into()),
        steps: Some(steps),
        sets: sets.iter().map(|s| s.to_string()).collect(),
        paper,
        seeds: None,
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
        "study" | "study-smoke" => return Ok(study(preset, env, seeds)),
        other => return Err(CliError::input(format!("unknown reproduce preset `{other}` (expected {})", PRESETS.join(", ")))),
    };
    Ok(SweepPlan {
        title: format!("crest-rl reproduce --preset {preset} on {env}"),
        envs: vec![env.to_string()],
        seeds,
        threads: 1,
        groups,
        order: Default::default(),
        evals: vec![],
        comparison: None,
        eval_episodes: None,
        run_names: RunNames::Seed,
    })
}

/// The reproduce presets.
pub const PRESETS: [&str; 5] = ["paper", "paper-ablation", "quick", "study", "study-smoke"];

/// The seeds of each study arm when `--seeds` is not given: ten for DDPG, DDPG-S and the
/// controls of its batch (the comparison the study decides), five for the rest.
pub const STUDY_SEEDS: (u64, u64) = (10, 5);

/// The study's arms (`study`), or the same arms at a size for tests (`study-smoke`): 3,000
/// steps, 32-unit networks, a 1,000-step warm-up, selections every 500 updates from sets of 200,
/// and one evaluation episode per env. `seeds` = 0: each arm's own count ([`STUDY_SEEDS`]).
fn study(preset: &str, env: &str, seeds: u64) -> SweepPlan {
    let base = GroupSpec {
        label: String::new(),
        key: String::new(),
        algo: String::new(),
        preset: Some("paper".into()),
        steps: None,
        sets: vec![],
        paper: None,
        seeds: None,
    };
    let smoke = preset == "study-smoke";
    let (many, few) = if seeds > 0 { (seeds, seeds) } else { STUDY_SEEDS };
    let small: &[&str] = if smoke { &["hidden=[32,32]", "loop.learning_starts=1000"] } else { &[] };
    let crest_small: &[&str] = if smoke { &["sampler.refresh_every=500", "sampler.set_size=200", "sampler.num_sets=3"] } else { &[] };
    let arm = |label: &str, key: &str, algo: &str, sets: &[&str], crest: bool, n: u64| {
        let mut all: Vec<String> = small.iter().chain(if crest { crest_small } else { &[] }).map(|s| s.to_string()).collect();
        all.extend(sets.iter().map(|s| s.to_string()));
        let steps = if smoke { 3_000 } else { 100_000 };
        GroupSpec { label: label.into(), key: key.into(), algo: algo.into(), steps: Some(steps), sets: all, seeds: Some(n), ..base.clone() }
    };
    let mut groups = vec![
        arm("DDPG", "ddpg", "ddpg", &[], false, many),
        arm("DDPG-S", "ddpg-s", "ddpg-s", &[], true, many),
        arm("DDPG-U64", "ddpg-u64", "ddpg", &["loop.batch_size=64"], false, many),
        arm("DDPG-R64", "ddpg-r64", "ddpg-s", &["sampler.selector=random"], true, many),
        arm("DDPG-LaBER", "ddpg-laber", "ddpg", &["sampler.kind=laber", "loop.batch_size=64"], false, many),
        arm("DDPG-PER", "ddpg-per", "ddpg", &["sampler.kind=per"], false, few),
        arm("TD3", "td3", "td3", &[], false, few),
        arm("TD3-S", "td3-s", "td3", &["sampler.kind=crest"], true, few),
    ];
    let ppo_sets: &[&str] = if smoke { &["ppo.n_steps=200", "hidden=[32,32]"] } else { &[] };
    groups.push(GroupSpec {
        label: "PPO".into(),
        key: "ppo".into(),
        algo: "ppo".into(),
        steps: Some(if smoke { 4_000 } else { 1_000_000 }),
        sets: ppo_sets.iter().map(|s| s.to_string()).collect(),
        seeds: Some(few),
        ..base
    });
    let held_out = "MetaDrive-Tut-HeldOut-v0";
    SweepPlan {
        title: format!("crest-rl reproduce --preset {preset} on {env}"),
        envs: vec![env.to_string()],
        seeds: many.max(few),
        threads: 1,
        groups,
        order: RunOrder::SeedMajor,
        evals: vec![held_out.to_string(), format!("metadrive:{held_out}")],
        comparison: Some(Comparison {
            arm: "ddpg-s".into(),
            against: ["ddpg", "ddpg-u64", "ddpg-r64", "ddpg-laber", "ddpg-per"].map(String::from).to_vec(),
        }),
        eval_episodes: smoke.then_some(1),
        run_names: RunNames::Seed,
    }
}

pub fn run(a: ReproduceArgs) -> Result<(), CliError> {
    if a.seeds == Some(0) {
        return Err(CliError::input("--seeds must be positive"));
    }
    let seeds = match a.preset.as_str() {
        "study" | "study-smoke" => a.seeds.unwrap_or(0),
        "quick" => a.seeds.unwrap_or(1),
        _ => a.seeds.unwrap_or(3),
    };
    let mut plan = plan(&a.preset, &a.env, seeds)?;
    if !a.arms.is_empty() {
        let known: Vec<String> = plan.groups.iter().map(|g| g.key.clone()).collect();
        if let Some(bad) = a.arms.iter().find(|k| !known.contains(k)) {
            return Err(CliError::input(format!("--arms: preset {} has no arm `{bad}` (its arms: {})", a.preset, known.join(", "))));
        }
        plan.groups.retain(|g| a.arms.contains(&g.key));
        // The comparison keeps the controls that are left; without its arm there is none.
        if let Some(c) = &mut plan.comparison {
            c.against.retain(|k| a.arms.contains(k));
        }
        plan.comparison = plan.comparison.take().filter(|c| a.arms.contains(&c.arm) && !c.against.is_empty());
    }
    plan.validate()?;
    if a.out.join("sweep.toml").exists() {
        plan = plan.continues(SweepPlan::load(&a.out)?).ok_or_else(|| {
            CliError::input(format!("{} holds a different sweep (its sweep.toml); choose another --out", a.out.display()))
        })?;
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
        progress_every: a.progress_every,
        threads: None,
        report_only: a.report_only,
        reference: a.reference,
        bootstrap_reps: a.bootstrap_reps,
    };
    sweep::start(&plan, &a.out, &args)
}
