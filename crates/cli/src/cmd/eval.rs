//! `crest-rl eval`: deterministic episodes of a trained run's policy, or of the scripted expert.
//!
//! The expert reads the clone's world, so on real MetaDrive (`--expert --env metadrive:ID`) it
//! drives the clone's `ID` and its actions are then replayed, step for step, on the real env:
//! the same ego actions on both simulators, open loop (docs/fidelity.md).

use crate::CliError;
use crate::args::EvalArgs;
use crate::cmd::common::{Learner, make_envs};
use crest_algo::bookkeeping::termination_reason;
use crest_algo::presets::RunPlan;
use crest_env::Env;
use crest_nn::TensorMap;
use crest_sim::expert::{Expert, ExpertConfig};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The default held-out set of a run trained on `env`: scenarios disjoint from its training
/// ones. Tut-Hard trains on seeds 1000–1019, which Tut-Test (1000–1049, the course's) contains,
/// so its held-out set is Tut-HeldOut (1020–1049); the Tut-NEnv ids train on seeds from 0, so
/// Tut-Test is disjoint from them. Other envs have no scenario split: their own id.
fn held_out(env: &str) -> &str {
    match env {
        "MetaDrive-Tut-Hard-v0" => "MetaDrive-Tut-HeldOut-v0",
        e if e.starts_with("MetaDrive-Tut-") && e.ends_with("Env-v0") => "MetaDrive-Tut-Test-v0",
        e => e,
    }
}

/// The scenario seeds of a driving env id, for the output's description.
fn scenarios(env: &str) -> Option<(u64, u64)> {
    crest_env::drive::DriveConfig::preset(env).map(|c| (c.start_seed, c.start_seed + c.num_scenarios - 1))
}

/// One evaluation's numbers.
#[derive(Debug, serde::Serialize)]
struct Scores {
    env: String,
    episodes: usize,
    success_rate: f64,
    mean_return: f64,
    std_return: f64,
    terminations: BTreeMap<String, usize>,
    /// Every episode, in order (`--json` only), for per-scenario comparisons.
    #[serde(rename = "per_episode")]
    each: Vec<EpisodeScore>,
    /// With `--expert` on `metadrive:ID`: the expert's own episodes on the clone's `ID`, whose
    /// actions the real episodes replay.
    #[serde(skip_serializing_if = "Option::is_none")]
    expert_on_clone: Option<Box<Scores>>,
}

/// One evaluation episode.
#[derive(Debug, serde::Serialize)]
struct EpisodeScore {
    /// The seed it was reset with (a driving env maps it into its scenario range).
    reset_seed: u64,
    /// The scenario it ran, for a driving env.
    scenario: Option<u64>,
    #[serde(rename = "return")]
    ret: f64,
    /// Summed safe-RL cost (MetaDrive's per-step `cost`; 0 for envs without one).
    cost: f64,
    termination: String,
    steps: usize,
}

/// A run's config and a checkpoint of it (`checkpoints/final.safetensors` unless given), checked:
/// the checksum, the config unchanged since it was written, finite weights.
pub fn load_checkpoint(dir: &Path, checkpoint: Option<&Path>) -> Result<(RunPlan, TensorMap, PathBuf), CliError> {
    let plan = crate::resolve::from_file(&dir.join("config.toml"))?;
    let ckpt = checkpoint.map_or_else(|| dir.join("checkpoints/final.safetensors"), Path::to_path_buf);
    let (map, meta) = crate::cmd::common::read_checkpoint("checkpoint", &ckpt)?;
    crate::resolve::check_unchanged(&dir.join("config.toml"), &plan, &meta, &ckpt)?;
    if let Some((name, _)) = map.iter().find(|(n, t)| {
        (n.ends_with(".weight") || n.ends_with(".bias") || n.contains("log_std"))
            && t.f32s().is_some_and(|d| d.iter().any(|v| !v.is_finite()))
    }) {
        return Err(CliError::input(format!("{}: tensor `{name}` holds non-finite values; the policy cannot be scored", ckpt.display())));
    }
    Ok((plan, map, ckpt))
}

/// `crest-rl eval`: scores a trained run (or the expert) on a set of scenarios.
pub fn run(a: EvalArgs) -> Result<(), CliError> {
    if a.episodes == Some(0) {
        return Err(CliError::input("--episodes must be positive"));
    }
    if !(a.action_noise.is_finite() && (0.0..=1.0).contains(&a.action_noise)) {
        return Err(CliError::input(format!("--action-noise must lie in [0, 1], got {}", a.action_noise)));
    }
    let mut noise = ActionNoise::new(a.action_noise as f32, a.noise_seed);
    // A run being trained (or resumed) holds its directory's lock: evaluate it once it is done.
    let _lock = match &a.run {
        Some(dir) => Some(crest_runlog::ReadLock::acquire(dir).map_err(|e| CliError::input(e.to_string()))?),
        None => None,
    };
    let (env_id, env_keys, mut driver, train_env) = match (&a.run, a.expert) {
        (Some(dir), false) => {
            let (plan, map, ckpt) = load_checkpoint(dir, a.checkpoint.as_deref())?;
            let env = a.env.clone().unwrap_or_else(|| held_out(&plan.run.env).to_string());
            let probe = make_envs(&env, &[], 1, false)?;
            let mut learner = Learner::build(&plan, probe.obs_dim(), probe.first().action_space())?;
            learner.import(&map).map_err(|e| CliError::input(format!("{}: {e}", ckpt.display())))?;
            // The training scenarios beside the held-out ones, when the held-out set is the default.
            let train_env = (a.env.is_none() && env != plan.run.env && scenarios(&plan.run.env).is_some()).then(|| plan.run.env.clone());
            (env, plan.env.clone(), Driver::Trained(learner), train_env)
        }
        (None, true) => {
            let env = a.env.clone().ok_or_else(|| CliError::input("--expert needs --env"))?;
            (env, BTreeMap::new(), Driver::Expert(Box::new(Expert::new(&ExpertConfig::default()))), None)
        }
        _ => return Err(CliError::input("give exactly one of --run DIR and --expert")),
    };
    let mut env_keys = env_keys;
    for (k, v) in crate::cmd::common::parse_sets(&a.set)? {
        env_keys.insert(k.trim().to_string(), v.trim().to_string());
    }
    let keys: Vec<(&str, &str)> = env_keys.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
    // By default one episode per scenario of a driving env (its whole set, real MetaDrive's
    // `metadrive:ID` as ID's), else 20.
    let count = |env: &str| {
        let id = env.strip_prefix("metadrive:").unwrap_or(env);
        a.episodes.or_else(|| crest_env::drive::DriveConfig::preset(id).map(|c| c.num_scenarios as usize)).unwrap_or(20)
    };
    let held = match (&driver, env_id.strip_prefix("metadrive:")) {
        (Driver::Expert(_), Some(clone_id)) => {
            if crest_env::drive::DriveConfig::preset(clone_id).is_none() {
                return Err(CliError::input(format!("the expert drives only driving envs, not {clone_id}")));
            }
            let mut recorded = Vec::new();
            let n = count(&env_id);
            let on_clone = episodes(clone_id, &keys, &mut driver, n, a.seed, &mut noise, Some(&mut recorded))?;
            let mut replay = Driver::Replay(recorded);
            let mut real = episodes(&env_id, &keys, &mut replay, n, a.seed, &mut noise, None)?;
            real.expert_on_clone = Some(Box::new(on_clone));
            real
        }
        _ => episodes(&env_id, &keys, &mut driver, count(&env_id), a.seed, &mut noise, None)?,
    };
    let training = match &train_env {
        Some(t) => Some(episodes(t, &keys, &mut driver, count(t), 0, &mut noise, None)?),
        None => None,
    };
    let describe = |s: &Scores| match scenarios(&s.env) {
        Some((lo, hi)) => format!("{} (scenarios {lo}–{hi})", s.env),
        None => s.env.clone(),
    };
    if a.json {
        let mut v = serde_json::to_value(&held).expect("plain data serialises");
        if let Some(t) = &training {
            v["training"] = serde_json::to_value(t).expect("plain data serialises");
        }
        println!("{v}");
    } else {
        let line = |what: &str, s: &Scores| {
            println!(
                "{what} {}: {} episodes, success rate {:.2}, return {:.1} ± {:.1} (sd)",
                describe(s),
                s.episodes,
                s.success_rate,
                s.mean_return,
                s.std_return
            )
        };
        if let Some(c) = &held.expert_on_clone {
            line("expert on the clone's", c);
            for (r, n) in &c.terminations {
                println!("  {r:<16} {n}");
            }
        }
        let what = match (&held.expert_on_clone, training.is_some()) {
            (Some(_), _) => "its actions replayed on",
            (None, true) => "held-out",
            (None, false) => "eval on",
        };
        line(what, &held);
        for (r, c) in &held.terminations {
            println!("  {r:<16} {c}");
        }
        if let Some(t) = &training {
            line("training set", t);
            for (r, c) in &t.terminations {
                println!("  {r:<16} {c}");
            }
        }
    }
    Ok(())
}

/// Gaussian noise on evaluation actions (`--action-noise`), from its own seeded generator.
struct ActionNoise {
    /// N(0, sigma²) per component; `None` for sigma 0 (nothing drawn).
    normal: Option<rand_distr::Normal<f32>>,
    rng: rand_chacha::ChaCha8Rng,
}

impl ActionNoise {
    /// Noise of standard deviation `sigma` [action units] (checked finite and ≥ 0 by the caller).
    fn new(sigma: f32, seed: u64) -> Self {
        let normal = (sigma > 0.0).then(|| rand_distr::Normal::new(0.0, sigma).expect("sigma is finite and positive"));
        ActionNoise { normal, rng: crest_algo::rng_stream(seed, 0) }
    }

    /// Adds the noise to `act` and clips it to `[lo, hi]` per component.
    fn apply(&mut self, act: &mut [f32], lo: &[f32], hi: &[f32]) {
        use rand_distr::Distribution;
        let Some(normal) = &self.normal else { return };
        for ((x, l), h) in act.iter_mut().zip(lo).zip(hi) {
            *x = (*x + normal.sample(&mut self.rng)).clamp(*l, *h);
        }
    }
}

/// Runs `n` episodes on `env_id` (deterministic unless `noise` draws); episode `k` resets with
/// seed `seed + k`, which a driving env maps into its scenario range. With `record`, each
/// episode's stepped actions (after the noise) are appended to it, one `Vec` per episode.
/// A replayed episode gets no noise of its own, and one that outlives its actions ends there
/// (termination `actions_ended`).
fn episodes(
    env_id: &str,
    keys: &[(&str, &str)],
    driver: &mut Driver,
    n: usize,
    seed: u64,
    noise: &mut ActionNoise,
    mut record: Option<&mut Vec<Vec<f32>>>,
) -> Result<Scores, CliError> {
    let mut env = if crest_env::drive::DriveConfig::preset(env_id).is_some() {
        EvalEnv::Drive(Box::new(
            crest_env::drive::DriveEnv::from_id(env_id, keys.iter().copied()).map_err(|e| CliError::input(e.to_string()))?,
        ))
    } else if matches!(driver, Driver::Expert(_)) {
        return Err(CliError::input(format!("the expert drives only driving envs, not {env_id}")));
    } else {
        EvalEnv::Other(crate::cmd::common::open_env(env_id, keys)?)
    };
    let (d, k) = (env.get().observation_space().dim(), env.get().action_space().dim());
    let (mut obs, mut act) = (vec![0.0f32; d], vec![0.0f32; k]);
    let (lo, hi) = (env.get().action_space().low.clone(), env.get().action_space().high.clone());
    let (mut returns, mut successes, mut reasons) = (Vec::new(), 0usize, BTreeMap::<String, usize>::new());
    let mut each = Vec::with_capacity(n);
    for ep in 0..n {
        // Episode `ep` resets with seed `seed + ep`; driving envs map it into their scenario range.
        env.get().reset(Some(seed + ep as u64), &mut obs).map_err(|e| CliError::runtime(e.to_string()))?;
        let scenario = match &env {
            EvalEnv::Drive(de) => de.scenario(),
            EvalEnv::Other(_) => None,
        };
        let (mut ret, mut cost, mut steps) = (0.0, 0.0, 0usize);
        if let Some(r) = record.as_deref_mut() {
            r.push(Vec::new());
        }
        let termination = loop {
            match (&mut *driver, &env) {
                (Driver::Trained(l), _) => l.act(&obs, 1, &mut act),
                (Driver::Expert(x), EvalEnv::Drive(de)) => {
                    let v = x.act(de.world().expect("world"), de.navigation().expect("navigation"));
                    act.copy_from_slice(&[v[0] as f32, v[1] as f32]);
                }
                (Driver::Expert(_), EvalEnv::Other(_)) => unreachable!("rejected above"),
                (Driver::Replay(all), _) => match all.get(ep).and_then(|e| e.get(steps * k..(steps + 1) * k)) {
                    Some(a) => act.copy_from_slice(a),
                    None => {
                        *reasons.entry("actions_ended".into()).or_default() += 1;
                        break "actions_ended".to_string();
                    }
                },
            }
            if !matches!(driver, Driver::Replay(_)) {
                noise.apply(&mut act, &lo, &hi);
            }
            if let Some(r) = record.as_deref_mut() {
                r.last_mut().expect("pushed above").extend_from_slice(&act);
            }
            let s = env.get().step(&act, &mut obs).map_err(|e| CliError::runtime(e.to_string()))?;
            ret += s.reward;
            cost += s.info.drive.map_or(0.0, |d| d.cost);
            steps += 1;
            if s.done() {
                successes += s.info.events.is_success() as usize;
                let reason = termination_reason(s.info.events, s.terminated);
                *reasons.entry(reason.clone()).or_default() += 1;
                break reason;
            }
        };
        if let Driver::Expert(x) = driver {
            x.reset();
        }
        returns.push(ret);
        each.push(EpisodeScore { reset_seed: seed + ep as u64, scenario, ret, cost, termination, steps });
    }
    let count = returns.len() as f64;
    let mean = returns.iter().sum::<f64>() / count;
    let sd = (returns.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (count - 1.0).max(1.0)).sqrt();
    Ok(Scores {
        env: env_id.to_string(),
        episodes: returns.len(),
        success_rate: successes as f64 / count,
        mean_return: mean,
        std_return: sd,
        terminations: reasons,
        each,
        expert_on_clone: None,
    })
}

/// The env of an evaluation: the expert needs the driving env's world, a trained policy only the trait.
enum EvalEnv {
    Drive(Box<crest_env::drive::DriveEnv>),
    Other(Box<dyn Env>),
}

impl EvalEnv {
    fn get(&mut self) -> &mut dyn Env {
        match self {
            EvalEnv::Drive(e) => e.as_mut(),
            EvalEnv::Other(e) => e.as_mut(),
        }
    }
}

/// Who drives: a trained run's deterministic policy, the scripted expert, or recorded actions
/// (`[steps × action_dim]` per episode).
enum Driver {
    Trained(Learner),
    Expert(Box<Expert>),
    Replay(Vec<Vec<f32>>),
}
