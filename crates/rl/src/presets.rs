//! Named settings and the fully resolved run configuration.
//!
//! - `paper`: the paper's DDPG/TD3 settings (docs/baseline-settings.md): 256-256, lr 5e-5,
//!   batch 256, 10k warm-up, noise 0.1, γ 0.99, τ 0.005, time-outs stored as terminal, as its
//!   code did;
//! - `zoo`: RL Baselines3 Zoo's tuned Pendulum settings: γ 0.98, lr 1e-3, 400-300, buffer 200k,
//!   10k warm-up, noise 0.1;
//! - `cleanrl`: CleanRL's defaults: 256-256, lr 3e-4, buffer 1e6, 25k warm-up, noise 0.1,
//!   policy delay 2 (its DDPG also delays the actor by 2).
//!
//! - `ddpg-s`: `paper` with the CREST sampler, for any off-policy algorithm.
//!
//! SAC and PPO have their own references per preset (see [`preset`]): PPO's `paper` is the
//! course's settings, `zoo` RL Zoo's Pendulum PPO, `cleanrl` SB3/CleanRL defaults.
//! Without `--preset`, Pendulum-v1 and MountainCarContinuous-v0 use `zoo`, MetaDrive ids `paper`.

use crate::algo::{DdpgConfig, PpoConfig, SacConfig, Td3Config};
use crate::config::ConfigError;
use crate::off_policy::LoopConfig;
use crate::on_policy::OnPolicyConfig;
use crate::sampler::SamplerKind;
use crate::sampler::crest::SamplerConfig;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The algorithms `crest-rl train --algo` accepts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Algo {
    /// Deep Deterministic Policy Gradient.
    Ddpg,
    /// DDPG trained on CREST coresets (the paper's DDPG-S): DDPG with `sampler.kind = "crest"`.
    DdpgS,
    /// Twin Delayed DDPG.
    Td3,
    /// Soft Actor-Critic.
    Sac,
    /// Proximal Policy Optimization (on-policy).
    Ppo,
}

impl Algo {
    /// Every algorithm with its CLI name.
    pub const ALL: [(Algo, &'static str); 5] =
        [(Algo::Ddpg, "ddpg"), (Algo::DdpgS, "ddpg-s"), (Algo::Td3, "td3"), (Algo::Sac, "sac"), (Algo::Ppo, "ppo")];

    /// Parses a CLI name.
    pub fn parse(name: &str) -> Option<Algo> {
        Self::ALL.iter().find(|(_, n)| *n == name).map(|(a, _)| *a)
    }
    /// The CLI name.
    pub fn name(self) -> &'static str {
        Self::ALL.iter().find(|(a, _)| *a == self).map(|(_, n)| *n).expect("listed")
    }
}

/// The names `--preset` accepts (`crest` = `paper` with the CREST sampler, for any algorithm).
pub const PRESETS: [&str; 4] = ["paper", "zoo", "cleanrl", "crest"];

/// Old preset names still accepted, with the preset each now means: `ddpg-s` read as
/// "DDPG-S for any algorithm", which clashed with `--algo ddpg-s`.
pub const PRESET_ALIASES: [(&str, &str); 1] = [("ddpg-s", "crest")];

/// The preset `name` means (an alias resolved), or `None` for an unknown name.
pub fn canonical_preset(name: &str) -> Option<&'static str> {
    PRESETS.iter().copied().find(|p| *p == name).or_else(|| PRESET_ALIASES.iter().find(|(a, _)| *a == name).map(|(_, p)| *p))
}

/// The preset used when none is given: `zoo` for the classic-control ids, `paper` otherwise.
pub fn default_preset(env_id: &str) -> &'static str {
    // Bridged ids (`gym:Pendulum-v1`, `metadrive:…`) follow the env they name.
    let id = env_id.split_once(':').map_or(env_id, |(_, id)| id);
    match id {
        "Pendulum-v1" | "MountainCarContinuous-v0" => "zoo",
        _ => "paper",
    }
}

crate::config_struct! {
    /// What to run.
    pub struct RunSection {
        /// Algorithm: ddpg, ddpg-s, td3, sac or ppo.
        pub algo: Algo = Algo::Td3,
        /// Env id (see `crest-rl envs`).
        pub env: String = "Pendulum-v1".into(),
        /// Env steps to train for.
        pub steps: u64 = 20_000,
        /// Run seed; every RNG of the run derives from it.
        pub seed: u64 = 0,
        /// The preset the defaults came from.
        pub preset: String = "zoo".into(),
    }
}

/// A fully resolved training configuration, as written to `config.toml`.
///
/// Exactly the sections that apply to `run.algo` are present: `[loop]` and `[sampler]` for the
/// off-policy algorithms, `[on_policy]` for PPO, and the algorithm's own section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// What to run.
    pub run: RunSection,
    /// The env's own config keys (MetaDrive's, e.g. `traffic_density`), as text.
    #[serde(default)]
    pub env: BTreeMap<String, String>,
    /// The off-policy loop (DDPG, DDPG-S, TD3, SAC).
    #[serde(rename = "loop", default, skip_serializing_if = "Option::is_none")]
    pub off_policy: Option<LoopConfig>,
    /// The on-policy loop (PPO).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub on_policy: Option<OnPolicyConfig>,
    /// DDPG settings (present when `run.algo = "ddpg"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ddpg: Option<DdpgConfig>,
    /// TD3 settings (present when `run.algo = "td3"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub td3: Option<Td3Config>,
    /// SAC settings (present when `run.algo = "sac"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sac: Option<SacConfig>,
    /// PPO settings (present when `run.algo = "ppo"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ppo: Option<PpoConfig>,
    /// The batch sampler of the off-policy algorithms (uniform, or CREST coresets).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sampler: Option<SamplerConfig>,
}

impl TrainConfig {
    /// `run` and `env` with no learner section yet.
    fn bare(run: RunSection, env: BTreeMap<String, String>) -> TrainConfig {
        TrainConfig { run, env, off_policy: None, on_policy: None, ddpg: None, td3: None, sac: None, ppo: None, sampler: None }
    }

    /// Transitions in each gradient update's batch: `sampler.coreset_size` under CREST,
    /// `ppo.batch_size` for PPO (its last minibatch of a pass may be smaller unless dropped),
    /// `loop.batch_size` otherwise (LaBER's scored large batch is not trained on). `None` when
    /// the config has no learner section.
    pub fn gradient_batch(&self) -> Option<usize> {
        if let Some(ppo) = &self.ppo {
            return Some(ppo.batch_size);
        }
        match &self.sampler {
            Some(s) if s.kind == SamplerKind::Crest => Some(s.coreset_size),
            _ => self.off_policy.as_ref().map(|l| l.batch_size),
        }
    }
}

/// The configuration `preset` gives `algo` on `env`; `None` for an unknown preset.
pub fn preset(name: &str, algo: Algo, env: &str) -> Option<TrainConfig> {
    let name = canonical_preset(name)?;
    let run = RunSection { algo, env: env.to_string(), preset: name.to_string(), ..RunSection::default() };
    let mut cfg = TrainConfig::bare(run, BTreeMap::new());
    if algo == Algo::Ppo {
        let (ppo, on) = match name {
            "paper" | "crest" => crate::algo::ppo::paper_settings(),
            "zoo" => crate::algo::ppo::pendulum_settings(),
            _ => (PpoConfig { normalize_obs: true, ..PpoConfig::default() }, OnPolicyConfig::default()),
        };
        cfg.ppo = Some(ppo);
        // The course's `done = terminated or truncated`: a time-out is not bootstrapped.
        cfg.on_policy = Some(OnPolicyConfig { timeout_as_terminal: matches!(name, "paper" | "crest"), ..on });
        return Some(cfg);
    }
    let (lp, gamma, lr, hidden, delay_ddpg) = match name {
        "paper" | "crest" => (
            LoopConfig {
                buffer_size: 1_000_000,
                batch_size: 256,
                learning_starts: 10_000,
                timeout_as_terminal: true,
                ..LoopConfig::default()
            },
            0.99,
            5e-5,
            vec![256, 256],
            1,
        ),
        "zoo" => (
            LoopConfig { buffer_size: 200_000, batch_size: 256, learning_starts: 10_000, ..LoopConfig::default() },
            0.98,
            1e-3,
            vec![400, 300],
            1,
        ),
        _ => (
            LoopConfig { buffer_size: 1_000_000, batch_size: 256, learning_starts: 25_000, ..LoopConfig::default() },
            0.99,
            3e-4,
            vec![256, 256],
            2,
        ),
    };
    let crest = name == "crest" || algo == Algo::DdpgS;
    cfg.sampler = Some(SamplerConfig { kind: if crest { SamplerKind::Crest } else { SamplerKind::Uniform }, ..SamplerConfig::default() });
    cfg.off_policy = Some(lp);
    match algo {
        Algo::Ddpg | Algo::DdpgS => {
            cfg.ddpg = Some(DdpgConfig { gamma, actor_lr: lr, critic_lr: lr, hidden, actor_every: delay_ddpg, ..DdpgConfig::default() })
        }
        Algo::Td3 => cfg.td3 = Some(Td3Config { gamma, actor_lr: lr, critic_lr: lr, hidden, ..Td3Config::default() }),
        Algo::Sac => {
            // SAC's own references: RL Zoo's Pendulum SAC (lr 1e-3, 256-256, γ 0.99, 100 warm-up
            // steps), CleanRL's defaults (policy lr 3e-4, Q lr 1e-3, 5k warm-up, policy every 2),
            // and the paper's off-policy settings (lr 5e-5, 256-256, 10k warm-up) for `paper`.
            let sac = SacConfig::default();
            let (sac, lp) = match name {
                "zoo" => (
                    SacConfig { actor_lr: 1e-3, critic_lr: 1e-3, alpha_lr: 1e-3, ..sac },
                    LoopConfig { learning_starts: 100, ..cfg.off_policy.clone().expect("set above") },
                ),
                "cleanrl" => (
                    SacConfig { actor_lr: 3e-4, critic_lr: 1e-3, alpha_lr: 1e-3, policy_frequency: 2, ..sac },
                    LoopConfig { learning_starts: 5_000, ..cfg.off_policy.clone().expect("set above") },
                ),
                _ => (SacConfig { actor_lr: lr, critic_lr: lr, alpha_lr: lr, ..sac }, cfg.off_policy.clone().expect("set above")),
            };
            cfg.sac = Some(sac);
            cfg.off_policy = Some(lp);
        }
        Algo::Ppo => unreachable!("handled above"),
    }
    Some(cfg)
}

/// A run's resolved and checked plan: what to run, and the learner with exactly the sections
/// its loop needs. Built from a [`TrainConfig`] (a preset, a `config.toml`, `--set` values) by
/// [`RunPlan::new`], which is the one place a config read from anywhere is checked; a sweep is
/// a list of these.
#[derive(Debug, Clone, PartialEq)]
pub struct RunPlan {
    /// What to run.
    pub run: RunSection,
    /// The env's own config keys, as text.
    pub env: BTreeMap<String, String>,
    /// The learner and its loop.
    pub learner: LearnerPlan,
}

/// The learner of a run, by loop kind.
#[derive(Debug, Clone, PartialEq)]
pub enum LearnerPlan {
    /// DDPG, DDPG-S, TD3 or SAC over the off-policy loop with a batch sampler.
    OffPolicy {
        /// The loop's settings.
        lp: LoopConfig,
        /// How batches are drawn (uniform or CREST coresets).
        sampler: SamplerConfig,
        /// The algorithm and its settings.
        algo: OffPolicyAlgo,
    },
    /// PPO over the on-policy loop.
    OnPolicy {
        /// The loop's settings.
        lp: OnPolicyConfig,
        /// PPO's settings.
        ppo: PpoConfig,
    },
}

/// An off-policy algorithm with its settings.
#[derive(Debug, Clone, PartialEq)]
pub enum OffPolicyAlgo {
    /// DDPG (also DDPG-S, whose sampler is CREST).
    Ddpg(DdpgConfig),
    /// TD3.
    Td3(Td3Config),
    /// SAC.
    Sac(SacConfig),
}

impl RunPlan {
    /// Checks `cfg`: the sections present are exactly those `run.algo` uses, and each holds
    /// values that can run (each section's checks live beside its type).
    pub fn new(cfg: TrainConfig) -> Result<RunPlan, ConfigError> {
        let TrainConfig { run, env, off_policy, on_policy, ddpg, td3, sac, ppo, sampler } = cfg;
        if run.steps == 0 {
            return Err(ConfigError::new("run.steps must be positive"));
        }
        if run.seed > i64::MAX as u64 {
            return Err(ConfigError::new(format!("run.seed must lie in 0..=2^63-1 (TOML integers are signed), got {}", run.seed)));
        }
        let algo = run.algo;
        let name = algo.name();
        let present = [
            ("loop", off_policy.is_some()),
            ("on_policy", on_policy.is_some()),
            ("ddpg", ddpg.is_some()),
            ("td3", td3.is_some()),
            ("sac", sac.is_some()),
            ("ppo", ppo.is_some()),
            ("sampler", sampler.is_some()),
        ];
        let wanted: &[&str] = match algo {
            Algo::Ddpg | Algo::DdpgS => &["loop", "ddpg", "sampler"],
            Algo::Td3 => &["loop", "td3", "sampler"],
            Algo::Sac => &["loop", "sac", "sampler"],
            Algo::Ppo => &["on_policy", "ppo"],
        };
        for (section, here) in present {
            match (here, wanted.contains(&section)) {
                (true, false) => return Err(ConfigError::new(format!("config section [{section}] does not apply to algo {name}"))),
                (false, true) => return Err(ConfigError::new(format!("algo {name} needs a [{section}] config section"))),
                _ => {}
            }
        }
        let learner = if let (Some(lp), Some(ppo)) = (on_policy, ppo) {
            lp.validate()?;
            ppo.validate()?;
            let rollout = ppo.n_steps * lp.num_envs;
            if rollout > crate::config::MAX_TRANSITIONS {
                return Err(ConfigError::new(format!(
                    "a rollout (ppo.n_steps × on_policy.num_envs = {rollout}) exceeds {} transitions",
                    crate::config::MAX_TRANSITIONS
                )));
            }
            if ppo.batch_size > rollout {
                return Err(ConfigError::new(format!(
                    "ppo.batch_size ({}) exceeds a rollout (ppo.n_steps × on_policy.num_envs = {rollout})",
                    ppo.batch_size
                )));
            }
            LearnerPlan::OnPolicy { lp, ppo }
        } else {
            let (lp, sampler) = (off_policy.expect("checked above"), sampler.expect("checked above"));
            lp.validate()?;
            sampler.validate()?;
            if algo == Algo::DdpgS && sampler.kind != SamplerKind::Crest {
                return Err(ConfigError::new("algo ddpg-s needs sampler.kind = \"crest\" (use --algo ddpg for uniform batches)"));
            }
            let algo = match (ddpg, td3, sac) {
                (Some(d), _, _) => OffPolicyAlgo::Ddpg(d),
                (_, Some(t), _) => OffPolicyAlgo::Td3(t),
                (_, _, Some(s)) => OffPolicyAlgo::Sac(s),
                _ => unreachable!("checked above"),
            };
            match &algo {
                OffPolicyAlgo::Ddpg(d) => d.validate()?,
                OffPolicyAlgo::Td3(t) => t.validate()?,
                OffPolicyAlgo::Sac(s) => s.validate()?,
            }
            LearnerPlan::OffPolicy { lp, sampler, algo }
        };
        // The off-policy loop steps every copy once per iteration: more copies than steps would
        // overshoot the budget before the first check. (PPO runs whole rollouts regardless.)
        if let LearnerPlan::OffPolicy { lp, .. } = &learner
            && lp.num_envs as u64 > run.steps
        {
            return Err(ConfigError::new(format!("loop.num_envs ({}) exceeds run.steps ({})", lp.num_envs, run.steps)));
        }
        Ok(RunPlan { run, env, learner })
    }

    /// The plan as the config it came from (what `config.toml` holds).
    pub fn config(&self) -> TrainConfig {
        let mut c = TrainConfig::bare(self.run.clone(), self.env.clone());
        match &self.learner {
            LearnerPlan::OffPolicy { lp, sampler, algo } => {
                c.off_policy = Some(lp.clone());
                c.sampler = Some(sampler.clone());
                match algo {
                    OffPolicyAlgo::Ddpg(d) => c.ddpg = Some(d.clone()),
                    OffPolicyAlgo::Td3(t) => c.td3 = Some(t.clone()),
                    OffPolicyAlgo::Sac(s) => c.sac = Some(s.clone()),
                }
            }
            LearnerPlan::OnPolicy { lp, ppo } => {
                c.on_policy = Some(lp.clone());
                c.ppo = Some(ppo.clone());
            }
        }
        c
    }

    /// Env copies the loop steps, whether they may step on threads, and the evaluation period
    /// [env steps] (0 = none).
    pub fn envs(&self) -> (usize, bool, u64) {
        match &self.learner {
            LearnerPlan::OffPolicy { lp, .. } => (lp.num_envs, lp.threaded_envs, lp.eval_every),
            LearnerPlan::OnPolicy { lp, .. } => (lp.num_envs, lp.threaded_envs, lp.eval_every),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// docs/baseline-settings.md: the paper's DDPG/TD3 settings (its repository's `train_ACS.py`,
    /// the course's `train_td3.py`) and RL Zoo's Pendulum settings (`hyperparams/td3.yml`).
    #[test]
    fn presets_carry_the_published_numbers() {
        let p = preset("paper", Algo::Ddpg, "MetaDrive-Tut-Hard-v0").unwrap();
        let d = p.ddpg.unwrap();
        assert_eq!((d.gamma, d.tau, d.actor_lr, d.critic_lr, d.hidden.clone()), (0.99, 0.005, 5e-5, 5e-5, vec![256, 256]));
        let l = p.off_policy.unwrap();
        assert_eq!((l.batch_size, l.learning_starts, l.exploration_noise), (256, 10_000, 0.1));
        assert!(l.timeout_as_terminal);
        let z = preset("zoo", Algo::Td3, "Pendulum-v1").unwrap();
        let t = z.td3.unwrap();
        assert_eq!((t.gamma, t.actor_lr, t.hidden.clone()), (0.98, 1e-3, vec![400, 300]));
        let zl = z.off_policy.unwrap();
        assert_eq!((zl.buffer_size, zl.learning_starts), (200_000, 10_000));
        assert!(!zl.timeout_as_terminal);
        let c = preset("cleanrl", Algo::Td3, "Pendulum-v1").unwrap().td3.unwrap();
        assert_eq!((c.actor_lr, c.policy_noise, c.noise_clip, c.policy_delay), (3e-4, 0.2, 0.5, 2));
        assert!(preset("nope", Algo::Td3, "Pendulum-v1").is_none());
        // docs/coreset-selection.md (#schedule, #selection, #weights): every 2,500 updates, 15 sets
        // of 2,000, 64 per set, sparse kNN exp(−d/768), raw weights.
        let s = preset("paper", Algo::DdpgS, "MetaDrive-Tut-Hard-v0").unwrap().sampler.unwrap();
        assert_eq!(
            (s.kind, s.refresh_every, s.num_sets, s.set_size, s.coreset_size, s.sparse_k),
            (SamplerKind::Crest, 2500, 15, 2000, 64, 128)
        );
        assert!(s.paper_embedding && s.new_per_batch == 0);
        assert_eq!(preset("crest", Algo::Td3, "Pendulum-v1").unwrap().sampler.unwrap().kind, SamplerKind::Crest);
        // The old name still works and means the same preset, recorded under its new name.
        let (old, new) = (preset("ddpg-s", Algo::Td3, "Pendulum-v1").unwrap(), preset("crest", Algo::Td3, "Pendulum-v1").unwrap());
        assert_eq!((old.run.preset.as_str(), format!("{old:?}")), ("crest", format!("{new:?}")));
        assert_eq!(preset("paper", Algo::Ddpg, "Pendulum-v1").unwrap().sampler.unwrap().kind, SamplerKind::Uniform);
        // docs/baseline-settings.md#ppo: the course's PPO (`train_ppo.py`), 10 envs × 2,000 steps,
        // lr 5e-5, minibatch 256.
        let p = preset("paper", Algo::Ppo, "MetaDrive-Tut-Hard-v0").unwrap();
        assert!(p.off_policy.is_none() && p.sampler.is_none());
        let (pp, on) = (p.ppo.unwrap(), p.on_policy.unwrap());
        assert_eq!((on.num_envs, pp.n_steps, pp.lr, pp.batch_size, pp.n_epochs), (10, 2000, 5e-5, 256, 10));
        assert_eq!(default_preset("Pendulum-v1"), "zoo");
        assert_eq!(default_preset("MetaDrive-Tut-Hard-v0"), "paper");
        assert_eq!(default_preset("gym:Pendulum-v1"), "zoo");
        assert_eq!(default_preset("metadrive:MetaDrive-Tut-Hard-v0"), "paper");
    }

    /// The samples each update trains on: DDPG-S's coreset of 64, DDPG's batch of 256, PPO's minibatch of 256.
    #[test]
    fn gradient_batch_names_what_the_gradient_sees() {
        let env = "MetaDrive-Tut-Hard-v0";
        assert_eq!(preset("paper", Algo::DdpgS, env).unwrap().gradient_batch(), Some(64));
        assert_eq!(preset("paper", Algo::Ddpg, env).unwrap().gradient_batch(), Some(256));
        assert_eq!(preset("paper", Algo::Ppo, env).unwrap().gradient_batch(), Some(256));
        let mut laber = preset("paper", Algo::Ddpg, env).unwrap();
        laber.sampler.as_mut().unwrap().kind = SamplerKind::Laber;
        laber.off_policy.as_mut().unwrap().batch_size = 64;
        assert_eq!(laber.gradient_batch(), Some(64));
    }
}
