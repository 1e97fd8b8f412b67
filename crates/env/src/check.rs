//! The env checker: the contract every shipped env must keep (SB3's `check_env`).

use crate::api::Env;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Runs `steps` random steps from `reset(seed)` and reports every broken rule:
/// spaces well formed, observations of the right length, finite and inside the observation
/// space, finite rewards, a bad action rejected, and the same seed giving the same trajectory.
pub fn check_env(env: &mut dyn Env, seed: u64, steps: usize) -> Result<(), Vec<String>> {
    let mut problems = Vec::new();
    let (os, asp) = (env.observation_space().clone(), env.action_space().clone());
    if os.dim() == 0 || asp.dim() == 0 {
        problems.push("empty observation or action space".to_string());
    }
    if asp.low.iter().chain(&asp.high).any(|v| !v.is_finite()) || asp.low.iter().zip(&asp.high).any(|(l, h)| l >= h) {
        problems.push("action space bounds must be finite with low < high".to_string());
    }
    if env.max_episode_steps() == 0 {
        problems.push("max_episode_steps is 0".to_string());
    }
    let run = |env: &mut dyn Env, problems: &mut Vec<String>| -> Vec<(Vec<f32>, f64, bool, bool)> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
        let mut obs = vec![0.0; os.dim()];
        let mut trace = Vec::new();
        if let Err(e) = env.reset(Some(seed), &mut obs) {
            problems.push(format!("reset failed: {e}"));
            return trace;
        }
        trace.push((obs.clone(), 0.0, false, false));
        let mut action = vec![0.0; asp.dim()];
        for _ in 0..steps {
            action.iter_mut().zip(asp.low.iter().zip(&asp.high)).for_each(|(a, (l, h))| *a = rng.random_range(*l..=*h));
            match env.step(&action, &mut obs) {
                Ok(s) => {
                    trace.push((obs.clone(), s.reward, s.terminated, s.truncated));
                    if s.done() && env.reset(None, &mut obs).is_err() {
                        problems.push("reset after an episode failed".into());
                        break;
                    }
                }
                Err(e) => {
                    problems.push(format!("step failed on a valid action: {e}"));
                    break;
                }
            }
        }
        trace
    };
    let a = run(env, &mut problems);
    for (t, (obs, r, _, _)) in a.iter().enumerate() {
        if obs.iter().any(|v| !v.is_finite()) {
            problems.push(format!("non-finite observation at step {t}"));
            break;
        }
        if !os.contains(obs) {
            problems.push(format!("observation outside its space at step {t}: {obs:?}"));
            break;
        }
        if !r.is_finite() {
            problems.push(format!("non-finite reward at step {t}"));
            break;
        }
    }
    let b = run(env, &mut problems);
    if a != b {
        problems.push("the same seed and actions gave a different trajectory".into());
    }
    let mut obs = vec![0.0; os.dim()];
    let _ = env.reset(Some(seed), &mut obs);
    let nan = vec![f32::NAN; asp.dim()];
    if env.step(&nan, &mut obs).is_ok() {
        problems.push("a NaN action was accepted".into());
    }
    if env.step(&vec![0.0; asp.dim() + 1], &mut obs).is_ok() {
        problems.push("an action of the wrong length was accepted".into());
    }
    if problems.is_empty() { Ok(()) } else { Err(problems) }
}
