//! Named settings and the fully resolved run configuration.
//!
//! - `paper`: the paper's DDPG/TD3 settings (baselines.md): 256-256, lr 5e-5, batch 256,
//!   10k warm-up, noise 0.1, γ 0.99, τ 0.005, time-outs stored as terminal, as its code did;
//! - `zoo`: RL Baselines3 Zoo's tuned Pendulum settings: γ 0.98, lr 1e-3, 400-300, buffer 200k,
//!   10k warm-up, noise 0.1;
//! - `cleanrl`: CleanRL's defaults: 256-256, lr 3e-4, buffer 1e6, 25k warm-up, noise 0.1,
//!   policy delay 2 (its DDPG also delays the actor by 2).
//!
//! Without `--preset`, Pendulum-v1 and MountainCarContinuous-v0 use `zoo`, MetaDrive ids `paper`.

use crate::algo::{DdpgConfig, Td3Config};
use crate::crest::SamplerConfig;
use crate::off_policy::LoopConfig;
use crate::sampler::SamplerKind;
use serde::{Deserialize, Serialize};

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
}

impl Algo {
    /// Every algorithm with its CLI name.
    pub const ALL: [(Algo, &'static str); 3] = [(Algo::Ddpg, "ddpg"), (Algo::DdpgS, "ddpg-s"), (Algo::Td3, "td3")];

    /// Parses a CLI name.
    pub fn parse(name: &str) -> Option<Algo> {
        Self::ALL.iter().find(|(_, n)| *n == name).map(|(a, _)| *a)
    }
    /// The CLI name.
    pub fn name(self) -> &'static str {
        Self::ALL.iter().find(|(a, _)| *a == self).map(|(_, n)| *n).expect("listed")
    }
}

/// The names `--preset` accepts (`ddpg-s` = `paper` with the CREST sampler, for any algorithm).
pub const PRESETS: [&str; 4] = ["paper", "zoo", "cleanrl", "ddpg-s"];

/// The preset used when none is given: `zoo` for the classic-control ids, `paper` otherwise.
pub fn default_preset(env_id: &str) -> &'static str {
    match env_id {
        "Pendulum-v1" | "MountainCarContinuous-v0" => "zoo",
        _ => "paper",
    }
}

crate::config_struct! {
    /// What to run.
    pub struct RunSection {
        /// Algorithm: ddpg or td3.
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// What to run.
    pub run: RunSection,
    /// The off-policy loop.
    #[serde(rename = "loop")]
    pub off_policy: LoopConfig,
    /// DDPG settings (present when `run.algo = "ddpg"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ddpg: Option<DdpgConfig>,
    /// TD3 settings (present when `run.algo = "td3"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub td3: Option<Td3Config>,
    /// The batch sampler (uniform, or CREST coresets).
    #[serde(default)]
    pub sampler: SamplerConfig,
}

/// The configuration `preset` gives `algo` on `env`; `None` for an unknown preset.
pub fn preset(name: &str, algo: Algo, env: &str) -> Option<TrainConfig> {
    let run = RunSection { algo, env: env.to_string(), preset: name.to_string(), ..RunSection::default() };
    let (lp, gamma, lr, hidden, delay_ddpg) = match name {
        "paper" | "ddpg-s" => (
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
        "cleanrl" => (
            LoopConfig { buffer_size: 1_000_000, batch_size: 256, learning_starts: 25_000, ..LoopConfig::default() },
            0.99,
            3e-4,
            vec![256, 256],
            2,
        ),
        _ => return None,
    };
    let crest = name == "ddpg-s" || algo == Algo::DdpgS;
    let sampler = SamplerConfig { kind: if crest { SamplerKind::Crest } else { SamplerKind::Uniform }, ..SamplerConfig::default() };
    let mut cfg = TrainConfig { run, off_policy: lp, ddpg: None, td3: None, sampler };
    match algo {
        Algo::Ddpg | Algo::DdpgS => {
            cfg.ddpg = Some(DdpgConfig { gamma, actor_lr: lr, critic_lr: lr, hidden, actor_every: delay_ddpg, ..DdpgConfig::default() })
        }
        Algo::Td3 => cfg.td3 = Some(Td3Config { gamma, actor_lr: lr, critic_lr: lr, hidden, ..Td3Config::default() }),
    }
    Some(cfg)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// baselines.md, "Hyperparameters actually used" and RL Zoo's Pendulum settings.
    #[test]
    fn presets_carry_the_published_numbers() {
        let p = preset("paper", Algo::Ddpg, "MetaDrive-Tut-Hard-v0").unwrap();
        let d = p.ddpg.unwrap();
        assert_eq!((d.gamma, d.tau, d.actor_lr, d.critic_lr, d.hidden.clone()), (0.99, 0.005, 5e-5, 5e-5, vec![256, 256]));
        assert_eq!((p.off_policy.batch_size, p.off_policy.learning_starts, p.off_policy.exploration_noise), (256, 10_000, 0.1));
        assert!(p.off_policy.timeout_as_terminal);
        let z = preset("zoo", Algo::Td3, "Pendulum-v1").unwrap();
        let t = z.td3.unwrap();
        assert_eq!((t.gamma, t.actor_lr, t.hidden.clone()), (0.98, 1e-3, vec![400, 300]));
        assert_eq!((z.off_policy.buffer_size, z.off_policy.learning_starts), (200_000, 10_000));
        assert!(!z.off_policy.timeout_as_terminal);
        let c = preset("cleanrl", Algo::Td3, "Pendulum-v1").unwrap().td3.unwrap();
        assert_eq!((c.actor_lr, c.policy_noise, c.noise_clip, c.policy_delay), (3e-4, 0.2, 0.5, 2));
        assert!(preset("nope", Algo::Td3, "Pendulum-v1").is_none());
        // crest.md §1.6: every 2,500 updates, 15 sets of 2,000, 64 per set, sparse kNN exp(−d/768), raw weights.
        let s = preset("paper", Algo::DdpgS, "MetaDrive-Tut-Hard-v0").unwrap().sampler;
        assert_eq!(
            (s.kind, s.refresh_every, s.num_sets, s.set_size, s.coreset_size, s.sparse_k),
            (SamplerKind::Crest, 2500, 15, 2000, 64, 128)
        );
        assert!(s.paper_embedding && s.new_per_batch == 0);
        assert_eq!(preset("ddpg-s", Algo::Td3, "Pendulum-v1").unwrap().sampler.kind, SamplerKind::Crest);
        assert_eq!(preset("paper", Algo::Ddpg, "Pendulum-v1").unwrap().sampler.kind, SamplerKind::Uniform);
        assert_eq!(default_preset("Pendulum-v1"), "zoo");
        assert_eq!(default_preset("MetaDrive-Tut-Hard-v0"), "paper");
    }
}
