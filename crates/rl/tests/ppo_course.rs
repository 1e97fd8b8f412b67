//! The course's PPO details (issue 14), each against the course's code
//! (CAWorks-ChrisA/ActorCriticSummarization `core/ppo_trainer.py`, `core/buffer.py`,
//! `core/network.py`), and the per-iteration diagnostics that `progress.csv` logs.

use crest_algo::algo::ppo::{LogStdMode, Ppo, PpoConfig, PpoInit};
use crest_algo::bookkeeping::{Hooks, ProgressRow};
use crest_algo::on_policy::{self, IterationStats, Minibatch, OnPolicyAgent, OnPolicyConfig, OnPolicyParts, OnPolicySchedule};
use crest_algo::presets::{Algo, preset};
use crest_algo::{OnPolicyDiagnostics, rng_stream};
use crest_env::{BoxSpace, VecEnv};
use crest_nn::TensorMap;

mod common;
use common::Ticker;

/// `V(s) = 0`; actions `5` on odd steps since reset, `0` on even ones; records every minibatch.
struct Probe {
    sched: OnPolicySchedule,
    advantages: Vec<f32>,
    sizes: Vec<usize>,
}

impl crest_algo::Policy for Probe {
    fn act(&mut self, _: &[f32], _: usize, out: &mut [f32]) {
        out.fill(0.0)
    }
}

impl OnPolicyAgent for Probe {
    fn schedule(&self) -> OnPolicySchedule {
        self.sched
    }
    fn normalize_obs(&mut self, raw: &[f32], _: usize, _: bool, out: &mut [f32]) {
        out.copy_from_slice(raw)
    }
    fn sample(&mut self, obs: &[f32], _: usize, _: &mut rand_chacha::ChaCha8Rng, a: &mut [f32], lp: &mut [f32], v: &mut [f32]) {
        a.iter_mut().zip(obs).for_each(|(a, &o)| *a = if o as u32 % 2 == 1 { 5.0 } else { 0.0 });
        lp.fill(0.0);
        v.fill(0.0);
    }
    fn values(&mut self, _: &[f32], _: usize, out: &mut [f32]) {
        out.fill(0.0)
    }
    fn update(&mut self, mb: &Minibatch) -> on_policy::OnPolicyStats {
        self.advantages.extend_from_slice(&mb.advantages);
        self.sizes.push(mb.size);
        on_policy::OnPolicyStats::default()
    }
    fn export(&self, _: &mut TensorMap) {}
    fn import(&mut self, _: &TensorMap) -> Result<(), crest_nn::CheckpointError> {
        Ok(())
    }
}

#[derive(Default)]
struct Rows(Vec<Option<OnPolicyDiagnostics>>);

impl Hooks for Rows {
    fn on_progress(&mut self, row: &ProgressRow) -> Result<(), crest_algo::bookkeeping::HookError> {
        self.0.push(row.on_policy);
        Ok(())
    }
}

/// One 13-step rollout of one `Ticker` env (reward k²/10, so advantages vary; 7-step episodes) with minibatches of 4, one epoch; returns the probe
/// and the iteration's statistics.
fn probe_run(drop_last: bool, normalize_rollout_advantages: bool) -> (Probe, IterationStats) {
    let sched =
        OnPolicySchedule { n_steps: 13, gamma: 0.9, gae_lambda: 0.8, n_epochs: 1, batch_size: 4, drop_last, normalize_rollout_advantages };
    let mut probe = Probe { sched, advantages: Vec::new(), sizes: Vec::new() };
    let mut envs = VecEnv::new(
        vec![Box::new(Ticker { k: 0.0, space: BoxSpace::uniform(1, -1.0, 1.0), horizon: 7.0, reward: |k| (k * k / 10.0) as f64 })],
        false,
    );
    let mut hooks = Rows::default();
    let mut its = Vec::new();
    let mut record = |it: &IterationStats| its.push(*it);
    let lc = OnPolicyConfig { timeout_as_terminal: true, ..OnPolicyConfig::default() };
    let parts = OnPolicyParts { envs: &mut envs, eval_env: None, hooks: &mut hooks, on_iteration: Some(&mut record) };
    on_policy::train(&mut probe, parts, &lc, 13, 0).unwrap();
    assert_eq!(its.len(), 1);
    (probe, its[0])
}

fn mean_std(x: &[f32]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().map(|&v| v as f64).sum::<f64>() / n;
    (m, (x.iter().map(|&v| (v as f64 - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt())
}

/// `core/buffer.py`: `BatchSampler(SubsetRandomSampler(range(N)), 256, drop_last=True)`;
/// `core/ppo_trainer.py::update`: `(A − A.mean()) / max(A.std(), 1e-4)` over the whole rollout,
/// before the epochs.
#[test]
fn the_last_partial_minibatch_is_dropped_and_advantages_are_normalised_per_rollout() {
    let (raw, it) = probe_run(false, false);
    assert_eq!(raw.sizes, vec![4, 4, 4, 1], "SB3 trains on the last partial minibatch");
    let (dropped, _) = probe_run(true, false);
    assert_eq!(dropped.sizes, vec![4, 4, 4], "torch's drop_last skips it");

    // The diagnostics describe the raw advantages, whatever the normalisation.
    let (m, sd) = mean_std(&raw.advantages);
    assert!((it.adv_mean as f64 - m).abs() < 1e-5 && (it.adv_std as f64 - sd).abs() < 1e-5, "{it:?} vs {m} {sd}");
    assert!(sd > 0.1, "the ramp's rewards make the advantages vary: {sd}");

    let (normed, it2) = probe_run(false, true);
    assert_eq!((it2.adv_mean, it2.adv_std), (it.adv_mean, it.adv_std));
    // Same shuffle (same seed), so row k of one run is row k of the other.
    for (n, r) in normed.advantages.iter().zip(&raw.advantages) {
        let want = ((*r as f64 - m) / sd) as f32;
        assert!((n - want).abs() < 1e-5, "{n} vs {want}");
    }
    let (m2, sd2) = mean_std(&normed.advantages);
    assert!(m2.abs() < 1e-6 && (sd2 - 1.0).abs() < 1e-5, "{m2} {sd2}");
}

/// The probe's actions are 5 on the odd steps of each 7-step episode and 0 on the even ones:
/// steps 1, 3, 5 of episode 1 (obs 0..6) and 1, 3, 5 of episode 2 (obs 0..5) are odd, so 6
/// of 13 coordinates leave the box [−1, 1]. The probe has no log-std.
#[test]
fn the_diagnostics_count_actions_outside_the_box() {
    let (_, it) = probe_run(false, false);
    assert_eq!(it.action_outside, 6.0 / 13.0);
    assert!(it.log_std.is_nan());
    let d = it.diagnostics();
    assert_eq!((d.iteration, d.adv_mean, d.action_outside), (1, it.adv_mean, it.action_outside));
    // The resume round trip (NaN ≠ NaN, so compared as text).
    assert_eq!(format!("{:?}", OnPolicyDiagnostics::from_f64s(&d.to_f64s()).unwrap()), format!("{d:?}"));
}

/// `core/network.py::PPOModel` has no bound on the log-std head; SB3 clamps to [−20, 2]. With
/// the head's bias at 3 and its weights ≈ 0.01, the sampled log-std is exactly 2 clamped and
/// within 0.1 of 3 unclamped; a state-independent log-std reports its parameter.
#[test]
fn the_log_std_is_clamped_only_when_asked_and_reported_as_sampled() {
    let space = BoxSpace::uniform(2, -1.0, 1.0);
    let obs: Vec<f32> = (0..4 * 3).map(|k| (k as f32 * 0.37).sin()).collect();
    let (mut a, mut lp, mut v) = (vec![0.0; 8], vec![0.0; 4], vec![0.0; 4]);
    for (mode, clamp, want, tol) in [
        (LogStdMode::StateDependent, true, 2.0, 0.0),
        (LogStdMode::StateDependent, false, 3.0, 0.1),
        (LogStdMode::StateIndependent, true, 3.0, 0.0),
    ] {
        let cfg = PpoConfig {
            hidden: vec![8],
            log_std: mode,
            log_std_init: 3.0,
            clamp_log_std: clamp,
            init: PpoInit::Normc,
            ..PpoConfig::default()
        };
        let mut ppo = Ppo::new(cfg, 3, &space, &mut rng_stream(3, 0)).unwrap();
        assert_eq!(ppo.take_sampled_log_std(), None, "nothing sampled yet");
        ppo.sample(&obs, 4, &mut rng_stream(3, 1), &mut a, &mut lp, &mut v);
        ppo.sample(&obs, 4, &mut rng_stream(3, 2), &mut a, &mut lp, &mut v);
        let got = ppo.take_sampled_log_std().unwrap();
        assert!((got - want).abs() <= tol, "{mode:?} clamp {clamp}: {got}");
        assert_eq!(ppo.take_sampled_log_std(), None, "taking resets the mean");
    }
}

/// `core/network.py::build_one_mlp` gives both networks a normc head of row norm 0.01.
#[test]
fn the_value_head_init_scale_is_a_knob() {
    let space = BoxSpace::uniform(2, -1.0, 1.0);
    for scale in [0.01f32, 1.0] {
        let cfg = PpoConfig { hidden: vec![16, 16], init: PpoInit::Normc, vf_head_init: scale, ..PpoConfig::default() };
        let ppo = Ppo::new(cfg, 5, &space, &mut rng_stream(1, 0)).unwrap();
        let head = *ppo.value.layers().last().unwrap();
        let row = &ppo.value.params[head.w..head.w + head.inp];
        let norm = row.iter().map(|w| w * w).sum::<f32>().sqrt();
        assert!((norm - scale).abs() < 1e-5 * scale.max(1.0), "{scale}: {norm}");
    }
    let bad = PpoConfig { vf_head_init: 0.0, ..PpoConfig::default() };
    assert!(bad.validate().unwrap_err().to_string().contains("ppo.vf_head_init"));
}

/// The `paper` preset is the course's code, detail for detail; `crest` (and its old name `ddpg-s`) gives PPO the same.
#[test]
fn the_paper_preset_is_the_courses_ppo() {
    for name in ["paper", "crest", "ddpg-s"] {
        let cfg = preset(name, Algo::Ppo, "MetaDrive-Tut-Hard-v0").unwrap();
        let (p, l) = (cfg.ppo.unwrap(), cfg.on_policy.unwrap());
        // torch.optim.Adam's default ε; build_one_mlp's 0.01 value head; no clamp on the log-std.
        assert_eq!((p.adam_eps, p.vf_head_init, p.clamp_log_std), (1e-8, 0.01, false), "{name}");
        // update(): normalised once per rollout; feed_forward_generator: drop_last=True.
        assert!(p.normalize_advantage && p.advantage_norm_per_rollout && p.drop_last_batch, "{name}");
        // step_envs: done = terminated or truncated, mask 0 for both.
        assert!(l.timeout_as_terminal, "{name}");
        assert!(!p.normalize_obs && p.ent_coef == 0.0 && p.vf_coef == 1.0 && p.max_grad_norm == 10.0);
    }
}
