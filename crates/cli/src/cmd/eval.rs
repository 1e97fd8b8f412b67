//! `crest-rl eval`: deterministic episodes of a trained run's policy, or of the scripted expert.

use crate::CliError;
use crate::args::EvalArgs;
use crate::cmd::train::{Learner, make_envs};
use crest_algo::off_policy::termination_reason;
use crest_env::Env;
use crest_sim::expert::{Expert, ExpertConfig};
use std::collections::BTreeMap;

/// Held-out scenarios for the course's training ids (metadrive.md §1.1: Tut-Test starts at 2000).
fn held_out(env: &str) -> &str {
    if env.starts_with("MetaDrive-Tut-") && env != "MetaDrive-Tut-Test-v0" { "MetaDrive-Tut-Test-v0" } else { env }
}

pub fn run(a: EvalArgs) -> Result<(), CliError> {
    if a.episodes == 0 {
        return Err(CliError::input("--episodes must be positive"));
    }
    // A run being trained (or resumed) holds its directory's lock: evaluate it once it is done.
    let _lock = match &a.run {
        Some(dir) => Some(crest_runlog::ReadLock::acquire(dir).map_err(|e| CliError::input(e.to_string()))?),
        None => None,
    };
    let (env_id, env_keys, mut driver) = match (&a.run, a.expert) {
        (Some(dir), false) => {
            let plan = crate::spec::from_file(&dir.join("config.toml"))?;
            let ckpt = a.checkpoint.clone().unwrap_or_else(|| dir.join("checkpoints/final.safetensors"));
            let bytes = std::fs::read(&ckpt).map_err(|e| CliError::input(format!("cannot read checkpoint {}: {e}", ckpt.display())))?;
            let (map, meta) = crest_nn::checkpoint::decode_with(&bytes).map_err(|e| CliError::input(format!("{}: {e}", ckpt.display())))?;
            crate::spec::check_unchanged(&dir.join("config.toml"), &plan, &meta, &ckpt)?;
            if let Some((name, _)) = map.iter().find(|(n, t)| {
                (n.ends_with(".weight") || n.ends_with(".bias") || n.contains("log_std")) && t.data.iter().any(|v| !v.is_finite())
            }) {
                return Err(CliError::input(format!(
                    "{}: tensor `{name}` holds non-finite values; the policy cannot be scored",
                    ckpt.display()
                )));
            }
            let env = a.env.clone().unwrap_or_else(|| held_out(&plan.run.env).to_string());
            let probe = make_envs(&env, &[], 1, false)?;
            let mut learner = Learner::build(&plan, probe.obs_dim(), probe.first().action_space())?;
            learner.import(&map).map_err(|e| CliError::input(format!("{}: {e}", ckpt.display())))?;
            (env, plan.env.clone(), Driver::Trained(learner))
        }
        (None, true) => {
            let env = a.env.clone().ok_or_else(|| CliError::input("--expert needs --env"))?;
            (env, BTreeMap::new(), Driver::Expert(Box::new(Expert::new(&ExpertConfig::default()))))
        }
        _ => return Err(CliError::input("give exactly one of --run DIR and --expert")),
    };
    let keys: Vec<(&str, &str)> = env_keys.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
    let mut env = if crest_env::drive::DriveConfig::preset(&env_id).is_some() {
        EvalEnv::Drive(Box::new(
            crest_env::drive::DriveEnv::from_id(&env_id, keys.iter().copied()).map_err(|e| CliError::input(e.to_string()))?,
        ))
    } else if matches!(driver, Driver::Expert(_)) {
        return Err(CliError::input(format!("the expert drives only driving envs, not {env_id}")));
    } else {
        EvalEnv::Other(crate::cmd::train::open_env(&env_id, &keys)?)
    };
    let (d, k) = (env.get().observation_space().dim(), env.get().action_space().dim());
    let (mut obs, mut act) = (vec![0.0f32; d], vec![0.0f32; k]);
    let (mut returns, mut successes, mut reasons) = (Vec::new(), 0usize, BTreeMap::<String, usize>::new());
    for ep in 0..a.episodes {
        // Episode `ep` resets with seed `seed + ep`; driving envs map it into their scenario range.
        env.get().reset(Some(a.seed + ep as u64), &mut obs).map_err(|e| CliError::runtime(e.to_string()))?;
        let mut ret = 0.0;
        loop {
            match (&mut driver, &env) {
                (Driver::Trained(l), _) => l.act(&obs, 1, &mut act),
                (Driver::Expert(x), EvalEnv::Drive(de)) => {
                    let v = x.act(de.world().expect("world"), de.navigation().expect("navigation"));
                    act.copy_from_slice(&[v[0] as f32, v[1] as f32]);
                }
                (Driver::Expert(_), EvalEnv::Other(_)) => unreachable!("rejected above"),
            }
            let s = env.get().step(&act, &mut obs).map_err(|e| CliError::runtime(e.to_string()))?;
            ret += s.reward;
            if s.done() {
                successes += s.info.events.is_success() as usize;
                *reasons.entry(termination_reason(s.info.events, s.terminated)).or_default() += 1;
                break;
            }
        }
        if let Driver::Expert(x) = &mut driver {
            x.reset();
        }
        returns.push(ret);
    }
    let n = returns.len() as f64;
    let mean = returns.iter().sum::<f64>() / n;
    let sd = (returns.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt();
    let rate = successes as f64 / n;
    if a.json {
        println!(
            "{}",
            serde_json::json!({"env": env_id, "episodes": returns.len(), "success_rate": rate, "mean_return": mean, "std_return": sd, "terminations": reasons})
        );
    } else {
        println!("{env_id}: {} episodes, success rate {rate:.2}, return {mean:.1} ± {sd:.1} (sd)", returns.len());
        for (r, c) in &reasons {
            println!("  {r:<16} {c}");
        }
    }
    Ok(())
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

/// Who drives: a trained run's deterministic policy, or the scripted expert.
enum Driver {
    Trained(Learner),
    Expert(Box<Expert>),
}
