//! N copies of an env stepped together, with Gymnasium's auto-reset.
//!
//! When copy `i` finishes an episode, its last observation is kept in `final_obs` row `i` and
//! the copy is reset at once, so `obs` row `i` already holds the next episode's first
//! observation. Bootstrapping a truncated transition must use `final_obs`, never `obs`.

use crate::api::{Env, EnvError, Step};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, PoisonError};

/// N envs with auto-reset.
pub struct VecEnv {
    envs: Vec<Box<dyn Env>>,
    obs_dim: usize,
    act_dim: usize,
    threaded: bool,
    /// Current observations `[n × obs_dim]`.
    pub obs: Vec<f32>,
    /// Final observations of the episodes that ended in the last step `[n × obs_dim]`
    /// (rows of envs that did not finish hold a copy of their `obs` row).
    pub final_obs: Vec<f32>,
    /// Results of the last step, one per env.
    pub steps: Vec<Step>,
}

impl VecEnv {
    /// Wraps `envs` (all of the same id); `threaded` steps them on rayon's pool.
    pub fn new(envs: Vec<Box<dyn Env>>, threaded: bool) -> Self {
        assert!(!envs.is_empty(), "a vector env needs at least one env");
        let obs_dim = envs[0].observation_space().dim();
        let act_dim = envs[0].action_space().dim();
        let n = envs.len();
        Self {
            envs,
            obs_dim,
            act_dim,
            threaded,
            obs: vec![0.0; n * obs_dim],
            final_obs: vec![0.0; n * obs_dim],
            steps: vec![Step::default(); n],
        }
    }

    /// Number of envs.
    pub fn len(&self) -> usize {
        self.envs.len()
    }
    /// Whether there are no envs (never true).
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }
    /// Observation length of one env.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    /// Action length of one env.
    pub fn act_dim(&self) -> usize {
        self.act_dim
    }
    /// The first env, for its spaces and id.
    pub fn first(&self) -> &dyn Env {
        self.envs[0].as_ref()
    }

    /// Resets every env, env `i` with `seed + i` (CleanRL's convention).
    pub fn reset(&mut self, seed: u64) -> Result<(), EnvError> {
        let d = self.obs_dim;
        for (i, (env, obs)) in self.envs.iter_mut().zip(self.obs.chunks_exact_mut(d)).enumerate() {
            env.reset(Some(seed.wrapping_add(i as u64)), obs)?;
        }
        self.final_obs.copy_from_slice(&self.obs);
        Ok(())
    }

    /// Every env's [`Env::snapshot`], or `None` unless all of them can be saved now.
    pub fn snapshot(&mut self) -> Option<Vec<Vec<u8>>> {
        self.envs.iter_mut().map(|e| e.snapshot()).collect()
    }

    /// Restores every env from `states` (one per env) and refreshes `obs` and `final_obs`.
    pub fn restore(&mut self, states: &[Vec<u8>]) -> Result<(), EnvError> {
        if states.len() != self.envs.len() {
            return Err(EnvError::Runtime(format!("{} env states for {} envs", states.len(), self.envs.len())));
        }
        let d = self.obs_dim;
        for ((env, st), obs) in self.envs.iter_mut().zip(states).zip(self.obs.chunks_exact_mut(d)) {
            env.restore(st, obs)?;
        }
        self.final_obs.copy_from_slice(&self.obs);
        Ok(())
    }

    /// Steps every env with its row of `actions` `[n × act_dim]`; finished envs auto-reset.
    pub fn step(&mut self, actions: &[f32]) -> Result<&[Step], EnvError> {
        assert_eq!(actions.len(), self.envs.len() * self.act_dim, "one action row per env");
        let (d, a, n) = (self.obs_dim, self.act_dim, self.envs.len());
        let helpers = if self.threaded { rayon::current_num_threads().min(n) - 1 } else { 0 };
        let slots = self
            .envs
            .iter_mut()
            .zip(actions.chunks_exact(a))
            .zip(self.obs.chunks_exact_mut(d).zip(self.final_obs.chunks_exact_mut(d)))
            .zip(self.steps.iter_mut())
            .map(|(((env, act), (obs, fin)), out)| Slot { env, act, obs, fin, out });
        if helpers == 0 {
            return slots.into_iter().try_for_each(Slot::step).map(|()| self.steps.as_slice());
        }
        // The calling thread steps copies too, beside `helpers` pool threads: it does not sleep
        // while the pool wakes up (a wake-up costs about a tenth of a 64-copy step), and copies
        // are taken one at a time from a shared counter, so a copy that resets does not hold
        // back a whole share.
        let slots: Vec<Mutex<Option<Slot>>> = slots.map(|s| Mutex::new(Some(s))).collect();
        let next = AtomicUsize::new(0);
        let failed: Mutex<Option<(usize, EnvError)>> = Mutex::new(None);
        let work = || {
            loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(slot) = slots.get(i) else { break };
                let slot = slot.lock().unwrap_or_else(PoisonError::into_inner).take();
                if let Some(Err(e)) = slot.map(Slot::step) {
                    let mut first = failed.lock().unwrap_or_else(PoisonError::into_inner);
                    if first.as_ref().is_none_or(|(j, _)| i < *j) {
                        *first = Some((i, e));
                    }
                }
            }
        };
        rayon::in_place_scope(|s| {
            for _ in 0..helpers {
                s.spawn(|_| work());
            }
            work();
        });
        drop(slots);
        match failed.into_inner().unwrap_or_else(PoisonError::into_inner) {
            Some((_, e)) => Err(e),
            None => Ok(&self.steps),
        }
    }
}

/// One env's share of a vector step.
struct Slot<'a> {
    env: &'a mut Box<dyn Env>,
    act: &'a [f32],
    obs: &'a mut [f32],
    fin: &'a mut [f32],
    out: &'a mut Step,
}

impl Slot<'_> {
    fn step(self) -> Result<(), EnvError> {
        let s = self.env.step(self.act, self.obs)?;
        self.fin.copy_from_slice(self.obs);
        if s.done() {
            self.env.reset(None, self.obs)?;
        }
        *self.out = s;
        Ok(())
    }
}
