//! `VecEnv`: stepping copies in parallel (the calling thread and pool threads taking copies
//! from a shared counter) gives exactly what stepping them one after another gives.

use crest_env::{Env, EnvError, VecEnv, make};
use rand::{Rng, SeedableRng};

fn copies(n: usize) -> Vec<Box<dyn Env>> {
    (0..n).map(|_| make("MetaDrive-Tut-Hard-v0").unwrap()).collect()
}

/// Observations, final observations and `(reward, terminated, truncated)` of a run.
type Trace = (Vec<f32>, Vec<f32>, Vec<(f64, bool, bool)>);

/// The trace of `steps` vector steps under seeded random forward-biased actions.
fn run(v: &mut VecEnv, steps: usize) -> Trace {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    v.reset(1000).unwrap();
    let (mut obs, mut fin, mut out) = (Vec::new(), Vec::new(), Vec::new());
    let mut act = vec![0.0f32; 2 * v.len()];
    for _ in 0..steps {
        for a in act.chunks_exact_mut(2) {
            a[0] = rng.random_range(-0.3..=0.3);
            a[1] = rng.random_range(0.0..=1.0);
        }
        let s = v.step(&act).unwrap();
        out.extend(s.iter().map(|s| (s.reward, s.terminated, s.truncated)));
        obs.extend_from_slice(&v.obs);
        fin.extend_from_slice(&v.final_obs);
    }
    (obs, fin, out)
}

#[test]
fn parallel_steps_equal_sequential_steps() {
    let want = run(&mut VecEnv::new(copies(12), false), 400);
    assert!(want.2.iter().filter(|s| s.1 || s.2).count() >= 12, "the run must cross episode ends");
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let got = pool.install(|| run(&mut VecEnv::new(copies(12), true), 400));
        assert!(got == want, "{threads} threads, called from a pool thread");
    }
    let got = run(&mut VecEnv::new(copies(12), true), 400);
    assert!(got == want, "global pool, called from outside it");
}

/// An env whose step fails.
struct Failing(Box<dyn Env>);

impl Env for Failing {
    fn id(&self) -> &str {
        self.0.id()
    }
    fn observation_space(&self) -> &crest_env::BoxSpace {
        self.0.observation_space()
    }
    fn action_space(&self) -> &crest_env::BoxSpace {
        self.0.action_space()
    }
    fn max_episode_steps(&self) -> usize {
        self.0.max_episode_steps()
    }
    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<crest_env::Info, EnvError> {
        self.0.reset(seed, obs)
    }
    fn step(&mut self, _: &[f32], _: &mut [f32]) -> Result<crest_env::Step, EnvError> {
        Err(EnvError::Runtime(format!("copy {} failed", self.0.id())))
    }
}

#[test]
fn a_failing_copy_fails_the_step_threaded_or_not() {
    for threaded in [false, true] {
        let mut envs = copies(6);
        envs[4] = Box::new(Failing(make("MetaDrive-Tut-Hard-v0").unwrap()));
        let mut v = VecEnv::new(envs, threaded);
        v.reset(1000).unwrap();
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        let err = pool.install(|| v.step(&[0.0; 12]).map(|_| ()).unwrap_err());
        assert!(err.to_string().contains("failed"), "threaded {threaded}: {err}");
    }
}
