//! PPO — Schulman et al. 2017, <https://arxiv.org/abs/1707.06347> (reference: CleanRL
//! `ppo_continuous_action.py`, Stable-Baselines3 `PPO`).
//!
//! Separate policy and value MLPs; a diagonal Gaussian policy whose log-std is either one
//! state-independent parameter vector (SB3/CleanRL) or the second half of the policy head's
//! output (the course's/paper's); the clipped surrogate, a value loss with optional clipping,
//! an entropy bonus, advantage normalisation per minibatch (SB3) or per rollout (the course),
//! one gradient-norm clip over all parameters together, Adam (ε 1e-5 as both references by
//! default, 1e-8 in the `paper` preset as torch's default), orthogonal or normc init, and
//! optional running observation normalisation (SB3 `VecNormalize`, observations only).
//!
//! Differences from the references: the value loss is `mean((V − R)²)` as SB3 (CleanRL adds a
//! factor ½); with `clip_range_vf > 0` it is the PPO2/CleanRL `mean(max((V − R)², (V_clip − R)²))`
//! (SB3 uses `(V_clip − R)²` alone); a state-dependent log-std is clamped to [−20, 2] (gradient
//! zero outside) unless `clamp_log_std = false` (the course); normc gives the policy head a row
//! norm of 0.01 and the value head `vf_head_init` (1.0 as OpenAI baselines, 0.01 as the
//! course); the learning rate is constant. Actions are sampled in env units and
//! clipped to the box only when sent to the env (the log-probability is of the unclipped action).
//! Logged per minibatch ([`OnPolicyStats`]): `loss`, `policy_loss`, `value_loss`, `entropy`,
//! `approx_kl`, `clip_fraction`, `grad_norm`; per iteration also `explained_variance`, the mean
//! log-std of the sampled actions, the advantages' mean and std and the fraction of actions
//! outside the box ([`crate::OnPolicyDiagnostics`], progress.csv's last columns).

use crate::Policy;
use crate::config::ConfigError;
use crate::on_policy::{Minibatch, OnPolicyAgent, OnPolicyConfig, OnPolicySchedule, OnPolicyStats};
use crate::rollout::RunningMeanStd;
use crest_env::BoxSpace;
use crest_nn::distributions::{gaussian_entropy, gaussian_entropy_backward, gaussian_log_prob, gaussian_log_prob_backward};
use crest_nn::{Activation, Adam, AdamConfig, CheckpointError, Init, Mlp, MlpCache, Tensor, TensorMap, checkpoint};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// Bounds of a state-dependent log-std (SB3's and SAC's clamp).
pub const LOG_STD_BOUNDS: (f32, f32) = (-20.0, 2.0);

/// Where the policy's log-std comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LogStdMode {
    /// One learned parameter per action coordinate (SB3, CleanRL).
    StateIndependent,
    /// The policy head outputs `[mean, log_std]` (the course's and the paper's PPO).
    StateDependent,
}

/// How both networks are initialised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PpoInit {
    /// Orthogonal, gain √2 hidden, 0.01 policy head, 1.0 value head, zero bias (SB3, CleanRL).
    Orthogonal,
    /// OpenAI normc, row norm 1.0 hidden, 0.01 policy head, 1.0 value head, zero bias (the course).
    Normc,
}

/// Hidden-layer activation of both networks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HiddenActivation {
    /// tanh (SB3, CleanRL).
    Tanh,
    /// ReLU (the course).
    Relu,
}

crate::config_struct! {
    /// PPO hyperparameters; the defaults are Stable-Baselines3's.
    pub struct PpoConfig {
        /// Adam learning rate of every parameter (constant).
        pub lr: f32 = 3e-4,
        /// Adam ε (SB3 and CleanRL use 1e-5 for PPO).
        pub adam_eps: f32 = 1e-5,
        /// Steps per env per rollout.
        pub n_steps: usize = 2048,
        /// Transitions per minibatch.
        pub batch_size: usize = 64,
        /// Passes over each rollout.
        pub n_epochs: usize = 10,
        /// Discount factor γ.
        pub gamma: f32 = 0.99,
        /// GAE λ.
        pub gae_lambda: f32 = 0.95,
        /// Clip range ε of the probability ratio.
        pub clip_range: f32 = 0.2,
        /// Clip range of the value change from its collection-time estimate (0 = no value clipping).
        pub clip_range_vf: f32 = 0.0,
        /// Weight of the entropy bonus.
        pub ent_coef: f32 = 0.0,
        /// Weight of the value loss.
        pub vf_coef: f32 = 0.5,
        /// Clip the joint L2 norm of all gradients to this before the Adam step (0 = no clipping).
        pub max_grad_norm: f32 = 0.5,
        /// Normalise the advantages to mean 0, std 1 (per minibatch unless advantage_norm_per_rollout).
        pub normalize_advantage: bool = true,
        /// With normalize_advantage: once over the whole rollout with the std floored at 1e-4 (the course), not per minibatch with std + 1e-8 (SB3).
        pub advantage_norm_per_rollout: bool = false,
        /// Skip the last, smaller minibatch of each epoch (torch BatchSampler drop_last, the course) instead of training on it (SB3).
        pub drop_last_batch: bool = false,
        /// Hidden layer widths of the policy and of the value network.
        pub hidden: Vec<usize> = vec![64, 64],
        /// Hidden-layer activation: tanh or relu.
        pub activation: HiddenActivation = HiddenActivation::Tanh,
        /// Weight init: orthogonal or normc.
        pub init: PpoInit = PpoInit::Orthogonal,
        /// Scale of the value head's initial weights: its orthogonal gain or normc row norm (SB3/CleanRL 1.0, the course 0.01).
        pub vf_head_init: f32 = 1.0,
        /// Log-std: state_independent (a parameter) or state_dependent (policy head output).
        pub log_std: LogStdMode = LogStdMode::StateIndependent,
        /// Initial log-std (the parameter's value, or the log-std head's bias).
        pub log_std_init: f32 = 0.0,
        /// Clamp a state-dependent log-std to [−20, 2] (SB3, SAC); the course leaves it unbounded.
        pub clamp_log_std: bool = true,
        /// Normalise observations by running mean and std (SB3 VecNormalize, observations only).
        pub normalize_obs: bool = false,
        /// Clip normalised observations to ±this.
        pub clip_obs: f32 = 10.0,
    }
}

impl PpoConfig {
    /// Checks that the settings can run.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let pos = [("lr", self.lr), ("adam_eps", self.adam_eps), ("clip_range", self.clip_range), ("clip_obs", self.clip_obs)];
        if let Some((k, v)) = pos.iter().find(|(_, v)| !(v.is_finite() && *v > 0.0)) {
            return Err(ConfigError(format!("ppo.{k} must be positive, got {v}")));
        }
        let nonneg = [
            ("clip_range_vf", self.clip_range_vf),
            ("ent_coef", self.ent_coef),
            ("vf_coef", self.vf_coef),
            ("max_grad_norm", self.max_grad_norm),
        ];
        if let Some((k, v)) = nonneg.iter().find(|(_, v)| !(v.is_finite() && *v >= 0.0)) {
            return Err(ConfigError(format!("ppo.{k} must be ≥ 0, got {v}")));
        }
        if !(0.0..=1.0).contains(&self.gamma) || !(0.0..=1.0).contains(&self.gae_lambda) {
            return Err(ConfigError(format!(
                "ppo.gamma and ppo.gae_lambda must lie in [0, 1], got {} and {}",
                self.gamma, self.gae_lambda
            )));
        }
        if self.n_steps == 0 || self.batch_size == 0 || self.n_epochs == 0 {
            return Err(ConfigError::new("ppo.n_steps, ppo.batch_size and ppo.n_epochs must be ≥ 1"));
        }
        crate::config::check_hidden("ppo", &self.hidden)?;
        if self.n_steps > crate::config::MAX_TRANSITIONS || self.batch_size > crate::config::MAX_TRANSITIONS {
            return Err(ConfigError(format!("ppo.n_steps and ppo.batch_size must be at most {}", crate::config::MAX_TRANSITIONS)));
        }
        if !self.log_std_init.is_finite() {
            return Err(ConfigError::new("ppo.log_std_init must be finite"));
        }
        if !(self.vf_head_init.is_finite() && self.vf_head_init > 0.0) {
            return Err(ConfigError(format!("ppo.vf_head_init must be positive, got {}", self.vf_head_init)));
        }
        Ok(())
    }
}

/// The course's/paper's PPO, detail for detail as its code (`core/ppo_trainer.py`,
/// `core/network.py`, `core/buffer.py` of CAWorks-ChrisA/ActorCriticSummarization): 10 envs ×
/// 2,000 steps per iteration, lr 5e-5, Adam ε 1e-8 (torch's default), 10 epochs, minibatch 256
/// with the last partial one dropped, clip 0.2, γ 0.99, λ 0.95, normc init (value head 0.01, as
/// `build_one_mlp` gives both networks), 256-256 ReLU, an unclamped state-dependent log-std,
/// value weight 1.0, entropy weight 0, one gradient-norm clip at 10 over both networks,
/// advantages normalised once per rollout, no reward or observation scaling.
pub fn paper_settings() -> (PpoConfig, OnPolicyConfig) {
    let ppo = PpoConfig {
        lr: 5e-5,
        adam_eps: 1e-8,
        vf_head_init: 0.01,
        clamp_log_std: false,
        advantage_norm_per_rollout: true,
        drop_last_batch: true,
        n_steps: 2000,
        batch_size: 256,
        n_epochs: 10,
        gamma: 0.99,
        gae_lambda: 0.95,
        clip_range: 0.2,
        vf_coef: 1.0,
        ent_coef: 0.0,
        max_grad_norm: 10.0,
        hidden: vec![256, 256],
        activation: HiddenActivation::Relu,
        init: PpoInit::Normc,
        log_std: LogStdMode::StateDependent,
        ..PpoConfig::default()
    };
    (ppo, OnPolicyConfig { num_envs: 10, ..OnPolicyConfig::default() })
}

/// RL Baselines3 Zoo's Pendulum-v1 PPO (without gSDE, which crest-rl lacks): 4 envs × 1,024 steps,
/// γ 0.9, λ 0.95, 10 epochs, minibatch 64, lr 1e-3, clip 0.2, entropy 0, plus observation
/// normalisation; the rest SB3 defaults. The acceptance settings of `examples/ppo_pendulum.rs`.
pub fn pendulum_settings() -> (PpoConfig, OnPolicyConfig) {
    let ppo = PpoConfig {
        n_steps: 1024,
        gamma: 0.9,
        gae_lambda: 0.95,
        n_epochs: 10,
        lr: 1e-3,
        clip_range: 0.2,
        normalize_obs: true,
        ..PpoConfig::default()
    };
    (ppo, OnPolicyConfig { num_envs: 4, ..OnPolicyConfig::default() })
}

/// PPO's networks, optimisers and observation statistics.
pub struct Ppo {
    cfg: PpoConfig,
    /// Policy network: `obs → mean` (state-independent) or `obs → [mean, log_std]`.
    pub policy: Mlp,
    /// Value network `obs → V`.
    pub value: Mlp,
    /// State-independent log-std `[act_dim]` (unused when state-dependent).
    pub log_std: Vec<f32>,
    /// Running observation statistics, when normalisation is on.
    pub obs_rms: Option<RunningMeanStd>,
    pi_opt: Adam,
    vf_opt: Adam,
    log_std_opt: Adam,
    pi_grads: Vec<f32>,
    vf_grads: Vec<f32>,
    log_std_grads: Vec<f32>,
    pi_cache: MlpCache,
    vf_cache: MlpCache,
    low: Vec<f32>,
    high: Vec<f32>,
    act_dim: usize,
    /// Sum and count of the log-stds of the actions sampled since the last report.
    sampled_log_std: (f64, usize),
    s: Scratch,
}

/// Reused per-minibatch buffers.
#[derive(Default)]
struct Scratch {
    mean: Vec<f32>,
    lstd: Vec<f32>,
    logp: Vec<f32>,
    ent: Vec<f32>,
    d_logp: Vec<f32>,
    d_ent: Vec<f32>,
    d_mean: Vec<f32>,
    d_lstd: Vec<f32>,
    d_lstd_ent: Vec<f32>,
    d_out: Vec<f32>,
    adv: Vec<f32>,
    d_v: Vec<f32>,
    eps: Vec<f32>,
    norm: Vec<f32>,
}

/// (policy, value) inits; `vf_head` scales the value head.
fn inits(init: PpoInit, vf_head: f32) -> (Init, Init) {
    match init {
        PpoInit::Orthogonal => {
            (Init::Orthogonal { gain: 2f32.sqrt(), last_gain: 0.01 }, Init::Orthogonal { gain: 2f32.sqrt(), last_gain: vf_head })
        }
        PpoInit::Normc => (Init::Normc { std: 1.0, last_std: 0.01 }, Init::Normc { std: 1.0, last_std: vf_head }),
    }
}

impl Ppo {
    /// Fresh networks for the given spaces, initialised from `rng` (policy first, then value).
    pub fn new(cfg: PpoConfig, obs_dim: usize, action_space: &BoxSpace, rng: &mut ChaCha8Rng) -> Result<Self, ConfigError> {
        cfg.validate()?;
        let a = action_space.dim();
        if obs_dim == 0 || a == 0 {
            return Err(ConfigError(format!("PPO needs non-empty observations and actions, got {obs_dim} and {a}")));
        }
        let act = match cfg.activation {
            HiddenActivation::Tanh => Activation::Tanh,
            HiddenActivation::Relu => Activation::Relu,
        };
        let (pi_init, vf_init) = inits(cfg.init, cfg.vf_head_init);
        let head = if cfg.log_std == LogStdMode::StateDependent { 2 * a } else { a };
        let sizes = |out: usize| -> Vec<usize> { std::iter::once(obs_dim).chain(cfg.hidden.iter().copied()).chain([out]).collect() };
        let mut policy = Mlp::new(&sizes(head), act, Activation::Identity, pi_init, rng);
        let value = Mlp::new(&sizes(1), act, Activation::Identity, vf_init, rng);
        if cfg.log_std == LogStdMode::StateDependent {
            let last = policy.layers()[policy.layers().len() - 1];
            policy.params[last.b + a..last.b + 2 * a].fill(cfg.log_std_init);
        }
        let adam = |n: usize| Adam::new(AdamConfig { eps: cfg.adam_eps, ..AdamConfig::with_lr(cfg.lr) }, n);
        Ok(Self {
            pi_opt: adam(policy.num_params()),
            vf_opt: adam(value.num_params()),
            log_std_opt: adam(a),
            pi_grads: vec![0.0; policy.num_params()],
            vf_grads: vec![0.0; value.num_params()],
            log_std_grads: vec![0.0; a],
            pi_cache: MlpCache::new(&policy, 1),
            vf_cache: MlpCache::new(&value, 1),
            log_std: vec![cfg.log_std_init; a],
            obs_rms: cfg.normalize_obs.then(|| RunningMeanStd::new(obs_dim)),
            policy,
            value,
            low: action_space.low.clone(),
            high: action_space.high.clone(),
            act_dim: a,
            sampled_log_std: (0.0, 0),
            cfg,
            s: Scratch::default(),
        })
    }

    /// The settings.
    pub fn config(&self) -> &PpoConfig {
        &self.cfg
    }

    /// Gradients of the last [`Ppo::loss_and_grads`]: (policy net, value net, log-std parameter).
    pub fn grads(&self) -> (&[f32], &[f32], &[f32]) {
        (&self.pi_grads, &self.vf_grads, &self.log_std_grads)
    }

    /// Policy forward pass: fills `s.mean` and `s.lstd` `[n × act_dim]`.
    fn distribution(&mut self, obs: &[f32], n: usize) {
        let a = self.act_dim;
        let out = self.policy.forward(obs, n, &mut self.pi_cache);
        let (mean, lstd) = (&mut self.s.mean, &mut self.s.lstd);
        mean.resize(n * a, 0.0);
        lstd.resize(n * a, 0.0);
        match self.cfg.log_std {
            LogStdMode::StateIndependent => {
                mean.copy_from_slice(out);
                lstd.chunks_exact_mut(a).for_each(|r| r.copy_from_slice(&self.log_std));
            }
            LogStdMode::StateDependent => {
                let (lo, hi) = if self.cfg.clamp_log_std { LOG_STD_BOUNDS } else { (f32::NEG_INFINITY, f32::INFINITY) };
                for (b, row) in out.chunks_exact(2 * a).enumerate() {
                    mean[b * a..(b + 1) * a].copy_from_slice(&row[..a]);
                    for j in 0..a {
                        lstd[b * a + j] = row[a + j].clamp(lo, hi);
                    }
                }
            }
        }
    }

    /// PPO's loss on `mb` and its gradients (into [`Ppo::grads`]), without an optimiser step.
    ///
    /// `L = −mean(min(r·Â, clip(r, 1 ± ε)·Â)) − ent_coef·mean(H) + vf_coef·L_V`, with
    /// `r = exp(log π(a|s) − log π_old(a|s))` and `Â` the (optionally normalised) advantages.
    pub fn loss_and_grads(&mut self, mb: &Minibatch) -> OnPolicyStats {
        let (b, a) = (mb.size, self.act_dim);
        let c = &self.cfg;
        let (clip, clip_vf, ent_coef, vf_coef, mode, clamp) =
            (c.clip_range, c.clip_range_vf, c.ent_coef, c.vf_coef, c.log_std, c.clamp_log_std);
        if b == 0 {
            self.pi_grads.fill(0.0);
            self.vf_grads.fill(0.0);
            self.log_std_grads.fill(0.0);
            return OnPolicyStats::default();
        }
        let inv = 1.0 / b as f32;
        // ALGO LOGIC: advantage normalisation per minibatch (unbiased std, as torch's .std());
        // per rollout, the loop has done it already.
        let s = &mut self.s;
        s.adv.clear();
        s.adv.extend_from_slice(&mb.advantages);
        if c.normalize_advantage && !c.advantage_norm_per_rollout && b > 1 {
            let m = s.adv.iter().map(|&x| x as f64).sum::<f64>() / b as f64;
            let var = s.adv.iter().map(|&x| (x as f64 - m).powi(2)).sum::<f64>() / (b - 1) as f64;
            let sd = var.sqrt() as f32;
            s.adv.iter_mut().for_each(|x| *x = (*x - m as f32) / (sd + 1e-8));
        }

        // ALGO LOGIC: clipped surrogate. d/dlogp is −r·Â/B where the unclipped term is the minimum.
        self.distribution(&mb.obs, b);
        let s = &mut self.s;
        for v in [&mut s.logp, &mut s.ent, &mut s.d_logp, &mut s.d_ent] {
            v.resize(b, 0.0);
        }
        gaussian_log_prob(&mb.actions, &s.mean, &s.lstd, &mut s.logp);
        gaussian_entropy(&s.lstd, &mut s.ent);
        let (lo, hi) = (1.0 - clip, 1.0 + clip);
        let (mut pg, mut kl, mut clipped) = (0.0f64, 0.0f64, 0usize);
        for k in 0..b {
            let log_ratio = s.logp[k] - mb.old_log_probs[k];
            let r = log_ratio.exp();
            let (u, c) = (r * s.adv[k], r.clamp(lo, hi) * s.adv[k]);
            pg -= u.min(c) as f64;
            s.d_logp[k] = if u <= c { -r * s.adv[k] * inv } else { 0.0 };
            kl += ((r - 1.0) - log_ratio) as f64;
            clipped += ((r - 1.0).abs() > clip) as usize;
        }
        // ALGO LOGIC: entropy bonus, loss −ent_coef·mean(H).
        let entropy = s.ent.iter().map(|&h| h as f64).sum::<f64>() / b as f64;
        s.d_ent.fill(-ent_coef * inv);
        for v in [&mut s.d_mean, &mut s.d_lstd, &mut s.d_lstd_ent] {
            v.resize(b * a, 0.0);
        }
        gaussian_log_prob_backward(&mb.actions, &s.mean, &s.lstd, &s.d_logp, &mut s.d_mean, &mut s.d_lstd);
        gaussian_entropy_backward(&s.d_ent, &mut s.d_lstd_ent);
        s.d_lstd.iter_mut().zip(&s.d_lstd_ent).for_each(|(g, e)| *g += e);
        match mode {
            LogStdMode::StateIndependent => {
                self.log_std_grads.fill(0.0);
                for row in s.d_lstd.chunks_exact(a) {
                    self.log_std_grads.iter_mut().zip(row).for_each(|(g, d)| *g += d);
                }
                self.policy.backward(&mut self.pi_cache, &s.d_mean, Some(&mut self.pi_grads), None);
            }
            LogStdMode::StateDependent => {
                self.log_std_grads.fill(0.0);
                s.d_out.resize(2 * b * a, 0.0);
                let out = self.pi_cache.output();
                for k in 0..b {
                    s.d_out[2 * k * a..(2 * k + 1) * a].copy_from_slice(&s.d_mean[k * a..(k + 1) * a]);
                    for j in 0..a {
                        let raw = out[2 * k * a + a + j];
                        let inside = !clamp || (LOG_STD_BOUNDS.0..=LOG_STD_BOUNDS.1).contains(&raw);
                        s.d_out[(2 * k + 1) * a + j] = if inside { s.d_lstd[k * a + j] } else { 0.0 };
                    }
                }
                self.policy.backward(&mut self.pi_cache, &s.d_out, Some(&mut self.pi_grads), None);
            }
        }

        // ALGO LOGIC: value loss mean((V − R)²), or mean(max((V − R)², (V_clip − R)²)) with clipping.
        let v = self.value.forward(&mb.obs, b, &mut self.vf_cache);
        s.d_v.resize(b, 0.0);
        let mut vl = 0.0f64;
        for (k, &vk) in v.iter().enumerate() {
            let e = vk - mb.returns[k];
            let (mut l, mut d) = (e * e, 2.0 * e);
            if clip_vf > 0.0 {
                let dv = vk - mb.old_values[k];
                let ec = mb.old_values[k] + dv.clamp(-clip_vf, clip_vf) - mb.returns[k];
                if ec * ec > l {
                    l = ec * ec;
                    d = if dv.abs() < clip_vf { 2.0 * ec } else { 0.0 };
                }
            }
            vl += l as f64;
            s.d_v[k] = vf_coef * d * inv;
        }
        self.value.backward(&mut self.vf_cache, &s.d_v, Some(&mut self.vf_grads), None);

        let (policy_loss, value_loss) = ((pg / b as f64) as f32, (vl / b as f64) as f32);
        OnPolicyStats {
            loss: policy_loss - ent_coef * entropy as f32 + vf_coef * value_loss,
            policy_loss,
            value_loss,
            entropy: entropy as f32,
            approx_kl: (kl / b as f64) as f32,
            clip_fraction: clipped as f32 * inv,
            grad_norm: 0.0,
        }
    }

    /// Clips the joint gradient norm and takes one Adam step on every parameter; returns the norm before clipping.
    fn step(&mut self) -> f32 {
        let state_indep = self.cfg.log_std == LogStdMode::StateIndependent;
        let groups: [&[f32]; 3] = [&self.pi_grads, &self.vf_grads, if state_indep { &self.log_std_grads } else { &[] }];
        let norm = groups.iter().flat_map(|g| g.iter()).map(|&g| (g as f64) * (g as f64)).sum::<f64>().sqrt() as f32;
        // As torch.nn.utils.clip_grad_norm_: scale by max_norm/(norm + 1e-6) when that is below 1.
        let coef = self.cfg.max_grad_norm / (norm + 1e-6);
        if self.cfg.max_grad_norm > 0.0 && coef < 1.0 {
            for g in [&mut self.pi_grads, &mut self.vf_grads, &mut self.log_std_grads] {
                g.iter_mut().for_each(|x| *x *= coef);
            }
        }
        self.pi_opt.step(&mut self.policy.params, &self.pi_grads);
        self.vf_opt.step(&mut self.value.params, &self.vf_grads);
        if state_indep {
            self.log_std_opt.step(&mut self.log_std, &self.log_std_grads);
        }
        norm
    }
}

impl Policy for Ppo {
    /// The mean, clipped to the action box, of the normalised observations.
    fn act(&mut self, raw_obs: &[f32], n: usize, out: &mut [f32]) {
        let mut norm = std::mem::take(&mut self.s.norm);
        norm.resize(raw_obs.len(), 0.0);
        self.normalize_obs(raw_obs, n, false, &mut norm);
        self.distribution(&norm, n);
        self.s.norm = norm;
        let a = self.act_dim;
        for (k, (o, &m)) in out.iter_mut().zip(&self.s.mean).enumerate() {
            *o = m.clamp(self.low[k % a], self.high[k % a]);
        }
    }
}

impl OnPolicyAgent for Ppo {
    fn schedule(&self) -> OnPolicySchedule {
        let c = &self.cfg;
        OnPolicySchedule {
            n_steps: c.n_steps,
            gamma: c.gamma,
            gae_lambda: c.gae_lambda,
            n_epochs: c.n_epochs,
            batch_size: c.batch_size,
            drop_last: c.drop_last_batch,
            normalize_rollout_advantages: c.normalize_advantage && c.advantage_norm_per_rollout,
        }
    }

    fn normalize_obs(&mut self, raw: &[f32], n: usize, update: bool, out: &mut [f32]) {
        match self.obs_rms.as_mut() {
            Some(rms) => {
                if update {
                    rms.update(raw, n);
                }
                rms.normalize(raw, self.cfg.clip_obs, out);
            }
            None => out.copy_from_slice(raw),
        }
    }

    fn sample(&mut self, obs: &[f32], n: usize, rng: &mut ChaCha8Rng, actions: &mut [f32], log_probs: &mut [f32], values: &mut [f32]) {
        self.distribution(obs, n);
        let s = &mut self.s;
        s.eps.resize(n * self.act_dim, 0.0);
        s.eps.iter_mut().for_each(|e| *e = StandardNormal.sample(rng));
        for (((x, &m), &l), &e) in actions.iter_mut().zip(&s.mean).zip(&s.lstd).zip(&s.eps) {
            *x = m + l.exp() * e;
        }
        gaussian_log_prob(actions, &s.mean, &s.lstd, log_probs);
        self.sampled_log_std.0 += s.lstd.iter().map(|&l| l as f64).sum::<f64>();
        self.sampled_log_std.1 += s.lstd.len();
        values.copy_from_slice(self.value.forward(obs, n, &mut self.vf_cache));
    }

    fn take_sampled_log_std(&mut self) -> Option<f64> {
        let (sum, count) = std::mem::take(&mut self.sampled_log_std);
        (count > 0).then(|| sum / count as f64)
    }

    fn values(&mut self, obs: &[f32], n: usize, out: &mut [f32]) {
        out.copy_from_slice(self.value.forward(obs, n, &mut self.vf_cache));
    }

    fn update(&mut self, mb: &Minibatch) -> OnPolicyStats {
        let mut stats = self.loss_and_grads(mb);
        stats.grad_norm = self.step();
        stats
    }

    fn actor_spec(&self) -> Option<crate::actor_spec::ActorSpec> {
        let scale: Vec<f32> = self.low.iter().zip(&self.high).map(|(l, h)| 0.5 * (h - l)).collect();
        let bias: Vec<f32> = self.low.iter().zip(&self.high).map(|(l, h)| 0.5 * (h + l)).collect();
        let mut spec = crate::actor_spec::ActorSpec::of("pi", &self.policy, self.act_dim, "clip", scale, bias);
        spec.obs_norm = self.obs_rms.as_ref().map(|_| crate::actor_spec::ObsNorm {
            tensors: "obs_rms".into(),
            epsilon: crate::rollout::RMS_EPSILON,
            clip: self.cfg.clip_obs,
        });
        Some(spec)
    }

    fn export(&self, map: &mut TensorMap) {
        self.policy.export("pi", map);
        self.pi_opt.export(&self.policy, "pi_adam", map);
        self.value.export("vf", map);
        self.vf_opt.export(&self.value, "vf_adam", map);
        if self.cfg.log_std == LogStdMode::StateIndependent {
            let a = self.act_dim;
            map.insert("log_std".into(), Tensor::f32(vec![a], self.log_std.clone()));
            map.insert("log_std_adam.exp_avg".into(), Tensor::f32(vec![a], self.log_std_opt.m.clone()));
            map.insert("log_std_adam.exp_avg_sq".into(), Tensor::f32(vec![a], self.log_std_opt.v.clone()));
            map.insert("log_std_adam.step".into(), Tensor::vector(crest_nn::checkpoint::Data::I64(vec![self.log_std_opt.t as i64])));
        }
        if let Some(rms) = &self.obs_rms {
            rms.export("obs_rms", map);
        }
    }

    fn import(&mut self, map: &TensorMap) -> Result<(), CheckpointError> {
        self.policy.import("pi", map)?;
        let pi = self.policy.clone();
        self.pi_opt.import(&pi, "pi_adam", map)?;
        self.value.import("vf", map)?;
        let vf = self.value.clone();
        self.vf_opt.import(&vf, "vf_adam", map)?;
        if self.cfg.log_std == LogStdMode::StateIndependent {
            let a = self.act_dim;
            self.log_std = checkpoint::take(map, "log_std", &[a])?;
            self.log_std_opt.m = checkpoint::take(map, "log_std_adam.exp_avg", &[a])?;
            self.log_std_opt.v = checkpoint::take(map, "log_std_adam.exp_avg_sq", &[a])?;
            self.log_std_opt.t = checkpoint::take_i64(map, "log_std_adam.step")? as u64;
        }
        if let Some(rms) = self.obs_rms.as_mut() {
            rms.import("obs_rms", map)?;
        }
        Ok(())
    }
}
