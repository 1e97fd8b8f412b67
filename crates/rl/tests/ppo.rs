//! PPO: the losses' gradients against central finite differences, checkpoints, and a short
//! learning run on Pendulum-v1.

// Finite differences perturb parameters by index; index loops read best here.
#![allow(clippy::needless_range_loop)]

mod common;

use common::Ticker;
use crest_algo::algo::ppo::{HiddenActivation, LogStdMode, Ppo, PpoConfig, PpoInit};
use crest_algo::bookkeeping::{EpisodeRecord, Hooks, ProgressRow};
use crest_algo::on_policy::{self, IterationStats, Minibatch, OnPolicyAgent, OnPolicyConfig, OnPolicyParts};
use crest_algo::{Policy, rng_stream};
use crest_env::{BoxSpace, VecEnv};
use crest_nn::TensorMap;
use rand::Rng;

const EPS: f32 = 1e-3;

/// A tiny PPO (3 → 5 → 5 → 2 actions) on a hand-made minibatch whose probability ratios and
/// value changes sit well inside and well outside the clip ranges, away from the kinks.
fn setup(mode: LogStdMode, vf_clip: f32) -> (Ppo, Minibatch) {
    let cfg = PpoConfig {
        hidden: vec![5, 5],
        activation: HiddenActivation::Tanh,
        init: PpoInit::Orthogonal,
        log_std: mode,
        log_std_init: -0.3,
        ent_coef: 0.05,
        vf_coef: 0.7,
        clip_range: 0.2,
        clip_range_vf: vf_clip,
        ..PpoConfig::default()
    };
    let space = BoxSpace::uniform(2, -1.0, 1.0);
    let mut ppo = Ppo::new(cfg, 3, &space, &mut rng_stream(7, 0)).unwrap();
    // Larger output weights, so that the mean and log-std depend visibly on the parameters.
    let last = *ppo.policy.layers().last().unwrap();
    let mut rng = rng_stream(7, 9);
    for p in &mut ppo.policy.params[last.w..] {
        *p = rng.random_range(-0.8..0.8);
    }
    let b = 8;
    let obs: Vec<f32> = (0..b * 3).map(|_| rng.random_range(-1.5..1.5)).collect();
    let actions: Vec<f32> = (0..b * 2).map(|_| rng.random_range(-1.0..1.0)).collect();
    let advantages: Vec<f32> = (0..b).map(|k| if k % 3 == 0 { -1.0 - k as f32 * 0.1 } else { 0.5 + k as f32 * 0.2 }).collect();
    let returns: Vec<f32> = (0..b).map(|_| rng.random_range(-2.0..2.0)).collect();
    let mut mb = Minibatch { size: b, obs, actions, old_log_probs: vec![0.0; b], old_values: vec![0.0; b], advantages, returns };
    // Current log-probs and values, to place the old ones at chosen ratios / value offsets.
    let mut v = vec![0.0; b];
    ppo.values(&mb.obs, b, &mut v);
    let logp = log_probs(&ppo, &mb);
    let ratios = [0.5f32, 0.95, 1.05, 1.6, 0.7, 1.0, 1.4, 0.9];
    for k in 0..b {
        mb.old_log_probs[k] = logp[k] - ratios[k].ln();
        mb.old_values[k] = v[k] - if k % 2 == 0 { 0.05 } else { 0.6 * (mb.returns[k] - v[k]).signum() };
    }
    (ppo, mb)
}

/// log π(a|s) of the minibatch's actions under the current policy (2 action coordinates).
fn log_probs(ppo: &Ppo, mb: &Minibatch) -> Vec<f32> {
    use crest_nn::distributions::gaussian_log_prob;
    let a = 2;
    let b = mb.size;
    let out = {
        let mut cache = crest_nn::MlpCache::new(&ppo.policy, b);
        ppo.policy.forward(&mb.obs, b, &mut cache).to_vec()
    };
    let head = out.len() / b;
    let (mut mean, mut lstd) = (vec![0.0; b * a], vec![0.0; b * a]);
    for k in 0..b {
        for j in 0..a {
            mean[k * a + j] = out[k * head + j];
            lstd[k * a + j] = if head == 2 * a { out[k * head + a + j] } else { ppo.log_std[j] };
        }
    }
    let mut lp = vec![0.0; b];
    gaussian_log_prob(&mb.actions, &mean, &lstd, &mut lp);
    lp
}

fn assert_close(analytic: f32, numeric: f32, what: &str) {
    let tol = 2e-3 + 3e-2 * analytic.abs().max(numeric.abs());
    assert!((analytic - numeric).abs() <= tol, "{what}: analytic {analytic} vs numeric {numeric}");
}

/// Which parameter vector a finite difference perturbs.
#[derive(Clone, Copy, Debug)]
enum Which {
    Policy,
    Value,
    LogStd,
}

fn param(ppo: &mut Ppo, w: Which) -> &mut Vec<f32> {
    match w {
        Which::Policy => &mut ppo.policy.params,
        Which::Value => &mut ppo.value.params,
        Which::LogStd => &mut ppo.log_std,
    }
}

fn check(mode: LogStdMode, vf_clip: f32) {
    let (mut ppo, mb) = setup(mode, vf_clip);
    let stats = ppo.loss_and_grads(&mb);
    assert!(stats.clip_fraction > 0.2 && stats.clip_fraction < 0.8, "the minibatch exercises both branches: {stats:?}");
    let (gp, gv, gl) = ppo.grads();
    let (gp, gv, gl) = (gp.to_vec(), gv.to_vec(), gl.to_vec());
    let mut groups = vec![(Which::Policy, gp), (Which::Value, gv)];
    if mode == LogStdMode::StateIndependent {
        groups.push((Which::LogStd, gl));
    } else {
        assert!(gl.iter().all(|&g| g == 0.0));
    }
    for (w, g) in groups {
        let mut nonzero = 0;
        for i in 0..g.len() {
            let p = param(&mut ppo, w)[i];
            param(&mut ppo, w)[i] = p + EPS;
            let up = ppo.loss_and_grads(&mb).loss;
            param(&mut ppo, w)[i] = p - EPS;
            let down = ppo.loss_and_grads(&mb).loss;
            param(&mut ppo, w)[i] = p;
            assert_close(g[i], (up - down) / (2.0 * EPS), &format!("{w:?} param {i} ({mode:?}, vf_clip {vf_clip})"));
            nonzero += (g[i].abs() > 1e-4) as usize;
        }
        assert!(nonzero * 2 > g.len(), "{w:?}: most gradients are non-zero ({nonzero} of {})", g.len());
    }
}

#[test]
fn loss_gradients_match_finite_differences_state_independent() {
    check(LogStdMode::StateIndependent, 0.0);
}

#[test]
fn loss_gradients_match_finite_differences_state_dependent() {
    check(LogStdMode::StateDependent, 0.0);
}

#[test]
fn loss_gradients_match_finite_differences_with_value_clipping() {
    check(LogStdMode::StateIndependent, 0.2);
}

#[test]
fn surrogate_is_minus_the_mean_advantage_at_ratio_one() {
    let (mut ppo, mut mb) = setup(LogStdMode::StateIndependent, 0.0);
    mb.old_log_probs = log_probs(&ppo, &mb);
    let s = ppo.loss_and_grads(&mb);
    // Normalised advantages have mean 0, so the surrogate is 0 and nothing is clipped;
    // the entropy of N(μ, e^{−0.6}·I₂) is 2·(½ + log √(2π) − 0.3).
    assert!(s.policy_loss.abs() < 1e-5 && s.clip_fraction == 0.0 && s.approx_kl.abs() < 1e-6, "{s:?}");
    assert!((s.entropy - 2.0 * (0.5 + 0.918_938_5 - 0.3)).abs() < 1e-5, "{s:?}");
}

#[test]
fn bad_settings_are_errors() {
    let space = BoxSpace::uniform(1, -2.0, 2.0);
    for cfg in [
        PpoConfig { batch_size: 0, ..PpoConfig::default() },
        PpoConfig { lr: f32::NAN, ..PpoConfig::default() },
        PpoConfig { gamma: 1.5, ..PpoConfig::default() },
        PpoConfig { hidden: vec![0], ..PpoConfig::default() },
    ] {
        assert!(Ppo::new(cfg, 3, &space, &mut rng_stream(0, 0)).is_err());
    }
    assert!(Ppo::new(PpoConfig::default(), 0, &space, &mut rng_stream(0, 0)).is_err());
}

#[test]
fn checkpoints_round_trip() {
    for mode in [LogStdMode::StateIndependent, LogStdMode::StateDependent] {
        let space = BoxSpace::uniform(1, -2.0, 2.0);
        let cfg = PpoConfig { log_std: mode, normalize_obs: true, hidden: vec![4], ..PpoConfig::default() };
        let mut a = Ppo::new(cfg.clone(), 3, &space, &mut rng_stream(0, 0)).unwrap();
        a.normalize_obs(&[1.0, 2.0, 3.0, 0.0, 1.0, 5.0], 2, true, &mut [0.0; 6]);
        a.log_std[0] = -0.7;
        let mut map = TensorMap::new();
        a.export(&mut map);
        let mut b = Ppo::new(cfg, 3, &space, &mut rng_stream(1, 0)).unwrap();
        b.import(&map).unwrap();
        assert_eq!(a.policy.params, b.policy.params);
        assert_eq!(a.value.params, b.value.params);
        assert_eq!(a.obs_rms.as_ref().unwrap().count as f32, b.obs_rms.as_ref().unwrap().count as f32);
        let (mut x, mut y) = (vec![0.0; 1], vec![0.0; 1]);
        a.act(&[0.3, -0.2, 1.0], 1, &mut x);
        b.act(&[0.3, -0.2, 1.0], 1, &mut y);
        assert_eq!(x, y);
    }
}

#[derive(Default)]
struct Quiet {
    episodes: Vec<EpisodeRecord>,
    progress_rows: usize,
    checkpoints: usize,
}

impl Hooks for Quiet {
    fn on_episode(&mut self, ep: &EpisodeRecord) -> Result<(), crest_algo::bookkeeping::HookError> {
        self.episodes.push(ep.clone());
        Ok(())
    }
    fn on_progress(&mut self, row: &ProgressRow) -> Result<(), crest_algo::bookkeeping::HookError> {
        assert!(row.update.is_none() || row.updates > 0);
        self.progress_rows += 1;
        Ok(())
    }
    fn on_checkpoint(&mut self, _: u64, _: &TensorMap, _: bool) -> Result<(), crest_algo::bookkeeping::HookError> {
        self.checkpoints += 1;
        Ok(())
    }
}

/// A random policy scores about −1200 per episode on Pendulum-v1 and one that never learned
/// to swing up below −700. The acceptance settings (`pendulum_settings`: 4 envs × 1,024 steps)
/// reach −368 / −169 / −300 (seeds 0 / 1 / 2) over the last 10 episodes after 15 rollouts
/// (61,440 steps, about 4 s in release); −600 cannot be met by chance.
#[test]
fn ppo_learns_pendulum() {
    let (cfg, lc) = crest_algo::algo::ppo::pendulum_settings();
    let space = crest_env::make("Pendulum-v1").unwrap().action_space().clone();
    let mut agent = Ppo::new(cfg, 3, &space, &mut rng_stream(0, 0)).unwrap();
    let envs = (0..lc.num_envs).map(|_| crest_env::make("Pendulum-v1").unwrap()).collect();
    let mut envs = VecEnv::new(envs, false);
    let mut hooks = Quiet::default();
    let mut iterations = Vec::new();
    let mut record = |it: &IterationStats| iterations.push(*it);
    let parts = OnPolicyParts { envs: &mut envs, eval_env: None, hooks: &mut hooks, on_iteration: Some(&mut record) };
    let s = on_policy::train(&mut agent, parts, &lc, 60_000, 0).unwrap();
    assert_eq!(s.total_steps, 61_440, "whole rollouts of 4096 steps");
    assert_eq!(hooks.episodes.len(), 4 * 76);
    assert!(hooks.progress_rows >= 50 && hooks.checkpoints == 1);
    assert_eq!(iterations.len(), 15);
    assert_eq!(s.updates, 15 * 10 * 64);
    let first10: f64 = hooks.episodes[..10].iter().map(|e| e.ret).sum::<f64>() / 10.0;
    assert!(first10 < -700.0, "the first episodes are near random: {first10}");
    assert!(s.last10_reward > -600.0, "PPO last-10 return {}", s.last10_reward);
    let last = iterations.last().unwrap();
    assert!(last.explained_variance > 0.5, "the value function explains the returns: {last:?}");
}

#[test]
fn paper_settings_match_the_baselines_table() {
    let (p, l) = crest_algo::algo::ppo::paper_settings();
    assert_eq!((l.num_envs, p.n_steps, p.batch_size, p.n_epochs), (10, 2000, 256, 10));
    assert_eq!((p.lr, p.clip_range, p.gae_lambda, p.vf_coef, p.ent_coef, p.max_grad_norm), (5e-5, 0.2, 0.95, 1.0, 0.0, 10.0));
    assert_eq!(
        (p.hidden.clone(), p.init, p.log_std, p.activation),
        (vec![256, 256], PpoInit::Normc, LogStdMode::StateDependent, HiddenActivation::Relu)
    );
    let d = OnPolicyConfig::default();
    assert_eq!(d.num_envs, 1);
}

/// `V(s) = s`, actions 0; records the value targets it is trained on.
struct Probe {
    returns: Vec<f32>,
}

impl crest_algo::Policy for Probe {
    fn act(&mut self, _: &[f32], _: usize, out: &mut [f32]) {
        out.fill(0.0)
    }
}

impl OnPolicyAgent for Probe {
    fn schedule(&self) -> on_policy::OnPolicySchedule {
        on_policy::OnPolicySchedule {
            n_steps: 3,
            gamma: 1.0,
            gae_lambda: 1.0,
            n_epochs: 1,
            batch_size: 3,
            drop_last: false,
            normalize_rollout_advantages: false,
        }
    }
    fn normalize_obs(&mut self, raw: &[f32], _: usize, _: bool, out: &mut [f32]) {
        out.copy_from_slice(raw)
    }
    fn sample(&mut self, obs: &[f32], _: usize, _: &mut rand_chacha::ChaCha8Rng, a: &mut [f32], lp: &mut [f32], v: &mut [f32]) {
        a.fill(0.0);
        lp.fill(0.0);
        v.copy_from_slice(obs);
    }
    fn values(&mut self, obs: &[f32], _: usize, out: &mut [f32]) {
        out.copy_from_slice(obs)
    }
    fn update(&mut self, mb: &Minibatch) -> on_policy::OnPolicyStats {
        self.returns.extend_from_slice(&mb.returns);
        on_policy::OnPolicyStats::default()
    }
    fn export(&self, _: &mut TensorMap) {}
    fn import(&mut self, _: &TensorMap) -> Result<(), crest_nn::CheckpointError> {
        Ok(())
    }
}

/// With γ = λ = 1 and zero rewards every value target of an episode truncated at `[3]` is
/// `V([3]) = 3`; bootstrapping from the reset observation `[0]` would give 0, as does treating
/// the time-out as terminal (the sum of the zero rewards).
#[test]
fn truncation_bootstraps_from_the_final_observation() {
    for (timeout_as_terminal, want) in [(false, 3.0f32), (true, 0.0)] {
        let space = BoxSpace::uniform(1, -10.0, 10.0);
        let mut envs = VecEnv::new(vec![Box::new(Ticker { k: 0.0, space, horizon: 3.0, reward: |_| 0.0 })], false);
        let mut probe = Probe { returns: Vec::new() };
        let mut hooks = Quiet::default();
        let lc = OnPolicyConfig { timeout_as_terminal, ..OnPolicyConfig::default() };
        let parts = OnPolicyParts { envs: &mut envs, eval_env: None, hooks: &mut hooks, on_iteration: None };
        let s = on_policy::train(&mut probe, parts, &lc, 6, 0).unwrap();
        assert_eq!((s.total_steps, s.episodes, s.updates), (6, 2, 2));
        assert_eq!(probe.returns.len(), 6);
        assert!(probe.returns.iter().all(|&r| r == want), "timeout_as_terminal {timeout_as_terminal}: {:?}", probe.returns);
    }
}
