//! Every config section and its keys: the table bare `--set` keys resolve against, and the
//! text `train --help` ends with. Its own module, so that `args` (which prints the help) and
//! `resolve` (which resolves keys) both read it and neither imports the other.

use crest_algo::algo::{DdpgConfig, PpoConfig, SacConfig, Td3Config};
use crest_algo::config::FieldDoc;
use crest_algo::off_policy::LoopConfig;
use crest_algo::on_policy::OnPolicyConfig;
use crest_algo::presets::RunSection;
use crest_algo::sampler::crest::SamplerConfig;
use toml::Value;

/// Every config section with its keys, for `train --help` and for resolving bare `--set` keys.
pub const SECTIONS: [(&str, &[FieldDoc]); 8] = [
    ("run", RunSection::FIELDS),
    ("loop", LoopConfig::FIELDS),
    ("on_policy", OnPolicyConfig::FIELDS),
    ("ddpg", DdpgConfig::FIELDS),
    ("td3", Td3Config::FIELDS),
    ("sac", SacConfig::FIELDS),
    ("ppo", PpoConfig::FIELDS),
    ("sampler", SamplerConfig::FIELDS),
];

/// Each section's built-in defaults as TOML (presets change some of them).
fn section_defaults(section: &str) -> Value {
    let v = match section {
        "run" => Value::try_from(RunSection::default()),
        "loop" => Value::try_from(LoopConfig::default()),
        "on_policy" => Value::try_from(OnPolicyConfig::default()),
        "ddpg" => Value::try_from(DdpgConfig::default()),
        "td3" => Value::try_from(Td3Config::default()),
        "sac" => Value::try_from(SacConfig::default()),
        "ppo" => Value::try_from(PpoConfig::default()),
        _ => Value::try_from(SamplerConfig::default()),
    };
    v.expect("configs serialise to TOML")
}

/// The text `train --help` ends with: every config key, its built-in default and its doc line.
pub fn config_help() -> String {
    let mut s = String::from(
        "Config keys (TOML sections; set with --config FILE or --set section.key=value). The value in brackets is the \
         built-in default; presets override some (see `crest-rl config --algo A --env E [--preset P]`):\n",
    );
    s.push_str(
        "\n[env]\n  <key>                the env's own config keys, e.g. MetaDrive's traffic_density, map, horizon (see `crest-rl envs`)\n",
    );
    for (section, fields) in SECTIONS {
        s.push_str(&format!("\n[{section}]\n"));
        let defaults = section_defaults(section);
        for f in fields {
            let d = match defaults.get(f.name) {
                Some(Value::Float(x)) if (*x as f32) as f64 == *x => format!(" [{}]", *x as f32),
                Some(v) => format!(" [{v}]"),
                None => String::new(),
            };
            s.push_str(&format!("  {:<20} {}{d}\n", f.name, f.doc.trim()));
        }
    }
    s
}
