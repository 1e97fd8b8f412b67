//! "High" arguments: the fully resolved, checked [`RunPlan`] of a run.
//!
//! Precedence, lowest first: the preset's values → the `--config` file → `--set key=value`
//! → the explicit flags (`--algo`, `--env`, `--steps`, `--seed`). Unknown keys and wrong
//! types are rejected with the key's name.

use crate::CliError;
use crate::args::ConfigFlags;
use crate::keys::SECTIONS;
use crest_algo::presets::{self, Algo, RunPlan, TrainConfig};
use toml::Value;

/// Resolves and validates the configuration of `crest-rl train`.
pub fn resolve(a: &ConfigFlags) -> Result<RunPlan, CliError> {
    match &a.config {
        None => resolve_text(a, None),
        Some(p) => {
            let text = crest_runlog::read_text(p).map_err(|e| CliError::input(format!("cannot read --config {}: {e}", p.display())))?;
            resolve_text(a, Some(&text)).map_err(|e| CliError { message: format!("--config {}: {}", p.display(), e.message), ..e })
        }
    }
}

/// [`resolve`] with the `--config` file's text given (the flags' `config` path is not read).
pub fn resolve_text(a: &ConfigFlags, config_text: Option<&str>) -> Result<RunPlan, CliError> {
    let file: Option<Value> = match config_text {
        None => None,
        Some(text) => Some(toml::from_str(text).map_err(|e| CliError::input(one_line(&e.to_string())))?),
    };
    // `[run] algo`, `env`, `preset`: strings when given; anything else is an error, never a fallback.
    for key in ["algo", "env", "preset"] {
        if let Some(v) = file.as_ref().and_then(|f| f.get("run")).and_then(|r| r.get(key))
            && !v.is_str()
        {
            return Err(CliError::input(format!("[run] {key} must be a string, got {} ({})", one_line(&v.to_string()), v.type_str())));
        }
    }
    let from_file =
        |key: &str| file.as_ref().and_then(|f| f.get("run")).and_then(|r| r.get(key)).and_then(|v| v.as_str()).map(str::to_string);
    let algo_name = a.algo.clone().or_else(|| from_file("algo")).unwrap_or_else(|| "td3".into());
    let algo = Algo::parse(&algo_name).ok_or_else(|| {
        CliError::input(format!("unknown algorithm `{algo_name}` (expected one of: {})", Algo::ALL.map(|(_, n)| n).join(", ")))
    })?;
    let env = a.env.clone().or_else(|| from_file("env")).unwrap_or_else(|| "Pendulum-v1".into());
    if !crest_bridge::is_bridge_id(&env) {
        // Bridged ids start a worker process; they are checked when the run opens its envs.
        crest_env::make(&env).map_err(|e| CliError::input(e.to_string()))?;
    }
    let preset_name = a.preset.clone().or_else(|| from_file("preset")).unwrap_or_else(|| presets::default_preset(&env).into());
    let base = presets::preset(&preset_name, algo, &env)
        .ok_or_else(|| CliError::input(format!("unknown preset `{preset_name}` (expected one of: {})", presets::PRESETS.join(", "))))?;

    let mut tree = Value::try_from(&base).expect("configs serialise to TOML");
    if let Some(f) = file {
        merge(&mut tree, f, "")?;
    }
    for kv in &a.set {
        apply_set(&mut tree, kv)?;
    }
    let run = tree.get_mut("run").and_then(Value::as_table_mut).expect("run section");
    run.insert("algo".into(), Value::String(algo.name().into()));
    run.insert("env".into(), Value::String(env));
    // An old preset name is recorded under the name it now has.
    run.insert("preset".into(), Value::String(base.run.preset.clone()));
    if let Some(steps) = a.steps {
        if steps <= 0 {
            return Err(CliError::input(format!("--steps must be positive, got {steps}")));
        }
        run.insert("steps".into(), Value::Integer(steps));
    }
    if let Some(seed) = a.seed {
        let seed = i64::try_from(seed)
            .map_err(|_| CliError::input(format!("--seed must lie in 0..=2^63-1 (TOML integers are signed), got {seed}")))?;
        run.insert("seed".into(), Value::Integer(seed));
    }
    if let Some(kind) = &a.sampler {
        let table = tree
            .get_mut("sampler")
            .and_then(Value::as_table_mut)
            .ok_or_else(|| CliError::input(format!("--sampler applies to off-policy algorithms, not {}", algo.name())))?;
        table.insert("kind".into(), Value::String(kind.clone()));
    }
    // Env keys are text for the env to parse (`--set env.traffic_density=0.2` or a TOML number).
    if let Some(env) = tree.get_mut("env").and_then(Value::as_table_mut) {
        for (_, v) in env.iter_mut() {
            if !v.is_str() {
                *v = Value::String(v.to_string());
            }
        }
    }
    let mut cfg: TrainConfig =
        tree.try_into().map_err(|e: toml::de::Error| CliError::input(format!("invalid config: {}", one_line(&e.to_string()))))?;
    pin_clone_behaviour(&mut cfg, Pin::New);
    RunPlan::new(cfg).map_err(|e| CliError::input(e.to_string()))
}

/// Which values [`pin_clone_behaviour`] writes for the clone-behaviour keys a config lacks.
#[derive(Clone, Copy)]
pub enum Pin<'a> {
    /// The current defaults: a new run (a later change of a default never changes it).
    New,
    /// The values for a run directory written before a key existed, when the clone behaved
    /// as they do.
    Old,
    /// Those of another (pinned) config: to compare a run written before a key existed with a
    /// plan, without counting the key as an edit.
    Like(&'a TrainConfig),
}

/// Writes a driving env's clone-behaviour settings into the run's config where they are not
/// set there: seed-exact scenarios ([`SEED_EXACT_KEY`]), traffic collisions
/// ([`TRAFFIC_BODIES_KEY`]), MetaDrive's traffic routing ([`TRAFFIC_ROUTING_KEY`]), the ego's
/// contacts ([`EGO_CONTACTS_KEY`]), its line contacts on the body pose
/// ([`BODY_LINE_CONTACTS_KEY`]), and the raycast dynamics of the ego ([`RAYCAST_EGO_KEY`]) and
/// of traffic ([`RAYCAST_TRAFFIC_KEY`]), as `pin` says.
///
/// [`SEED_EXACT_KEY`]: crest_env::drive::SEED_EXACT_KEY
/// [`TRAFFIC_BODIES_KEY`]: crest_env::drive::TRAFFIC_BODIES_KEY
/// [`TRAFFIC_ROUTING_KEY`]: crest_env::drive::TRAFFIC_ROUTING_KEY
/// [`EGO_CONTACTS_KEY`]: crest_env::drive::EGO_CONTACTS_KEY
/// [`BODY_LINE_CONTACTS_KEY`]: crest_env::drive::BODY_LINE_CONTACTS_KEY
/// [`RAYCAST_EGO_KEY`]: crest_env::drive::RAYCAST_EGO_KEY
/// [`RAYCAST_TRAFFIC_KEY`]: crest_env::drive::RAYCAST_TRAFFIC_KEY
fn pin_clone_behaviour(cfg: &mut TrainConfig, pin: Pin) {
    use crest_env::drive::{
        BODY_LINE_CONTACTS_KEY, DriveConfig, EGO_CONTACTS_KEY, RAYCAST_EGO_KEY, RAYCAST_TRAFFIC_KEY, SEED_EXACT_KEY, TRAFFIC_BODIES_KEY,
        TRAFFIC_ROUTING_KEY,
    };
    if DriveConfig::preset(&cfg.run.env).is_none() {
        return;
    }
    // A config names a key by itself (seed-exact scenarios also by their older alias).
    let names = |key: &str, k: &str| if key == SEED_EXACT_KEY { DriveConfig::is_seed_exact_key(k) } else { k.trim() == key };
    // (key, a new run's value, an earlier run's value)
    let keys = [
        (SEED_EXACT_KEY, "true", "false"),
        (TRAFFIC_BODIES_KEY, "true", "false"),
        (TRAFFIC_ROUTING_KEY, "true", "false"),
        (EGO_CONTACTS_KEY, "auto", "false"),
        (BODY_LINE_CONTACTS_KEY, "true", "false"),
        (RAYCAST_EGO_KEY, "true", "false"),
        (RAYCAST_TRAFFIC_KEY, "true", "false"),
    ];
    for (key, now, before) in keys {
        if cfg.env.keys().any(|k| names(key, k)) {
            continue;
        }
        let value = match pin {
            Pin::New => now.to_string(),
            Pin::Old => before.to_string(),
            Pin::Like(other) => match other.env.iter().find(|(k, _)| names(key, k)) {
                Some((_, v)) => v.clone(),
                None => continue,
            },
        };
        cfg.env.insert(key.into(), value);
    }
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Deep-merges `over` into `base`; tables must exist in `base` (unknown sections are errors).
fn merge(base: &mut Value, over: Value, path: &str) -> Result<(), CliError> {
    match (base, over) {
        (Value::Table(b), Value::Table(o)) => {
            for (k, v) in o {
                let p = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                match b.get_mut(&k) {
                    Some(slot @ Value::Table(_)) if v.is_table() => merge(slot, v, &p)?,
                    Some(Value::Table(_)) => {
                        return Err(CliError::input(format!(
                            "`{p}` is a section: give it as a table ([{p}] or {p} = {{ … }}), not {}",
                            v.type_str()
                        )));
                    }
                    Some(_) if v.is_table() => return Err(CliError::input(format!("`{p}` is a value, not a section"))),
                    Some(slot) => *slot = v,
                    None if path.is_empty() => {
                        let known: Vec<&str> = SECTIONS.iter().map(|(s, _)| *s).collect();
                        return Err(CliError::input(if known.contains(&k.as_str()) {
                            format!("config section [{k}] does not apply to this algorithm")
                        } else {
                            format!("unknown config section [{k}] (known: {})", known.join(", "))
                        }));
                    }
                    None => {
                        b.insert(k, v);
                    }
                }
            }
            Ok(())
        }
        (slot, v) => {
            *slot = v;
            Ok(())
        }
    }
}

/// The section and field a `--set` key names in `tree`: `section.field` as given, a bare
/// key in the one section present that has it (`gamma` → `td3.gamma` for TD3).
fn locate(tree: &Value, key: &str) -> Result<(String, String), CliError> {
    if let Some((s, f)) = key.split_once('.') {
        return Ok((s.to_string(), f.to_string()));
    }
    let hits: Vec<&str> =
        SECTIONS.iter().filter(|(s, fields)| tree.get(*s).is_some() && fields.iter().any(|f| f.name == key)).map(|(s, _)| *s).collect();
    match hits.as_slice() {
        [s] => Ok((s.to_string(), key.to_string())),
        [] if crest_env::drive::DriveConfig::knows(key) => {
            Err(CliError::input(format!("unknown config key `{key}`: env keys take the `env.` prefix (env.{key})")))
        }
        [] => Err(CliError::input(format!("unknown config key `{key}` (see `crest-rl train --help`)"))),
        many => Err(CliError::input(format!(
            "config key `{key}` is ambiguous: use one of {}",
            many.iter().map(|s| format!("{s}.{key}")).collect::<Vec<_>>().join(", ")
        ))),
    }
}

/// The `section.field` that `key` names in the run `a` describes, for telling two spellings
/// of one key apart (`gamma` and `td3.gamma`).
pub fn canonical_key(a: &ConfigFlags, key: &str) -> Result<String, CliError> {
    let tree = Value::try_from(resolve(a)?.config()).expect("configs serialise to TOML");
    let (section, field) = locate(&tree, key.trim())?;
    Ok(format!("{section}.{field}"))
}

/// Applies one `key=value`; a bare key is looked up in the sections present.
fn apply_set(tree: &mut Value, kv: &str) -> Result<(), CliError> {
    let (key, raw) = kv.split_once('=').ok_or_else(|| CliError::input(format!("--set expects KEY=VALUE, got `{kv}`")))?;
    let key = key.trim();
    let (section, field) = locate(tree, key)?;
    if section == "run" && ["algo", "env", "preset"].contains(&field.as_str()) {
        return Err(CliError::input(format!("--set {key}: give it as --{field} (or [run] {field} in --config)")));
    }
    if section == "env" {
        let env = tree.get_mut("env").and_then(Value::as_table_mut).expect("env section");
        env.insert(field, Value::String(raw.trim().to_string()));
        return Ok(());
    }
    let table = tree
        .get_mut(&section)
        .and_then(Value::as_table_mut)
        .ok_or_else(|| CliError::input(format!("unknown or inapplicable config section `{section}` in --set {key}")))?;
    if !table.contains_key(&field) {
        return Err(CliError::input(format!("unknown config key `{section}.{field}` (see `crest-rl train --help`)")));
    }
    let value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| Value::String(raw.to_string()));
    table.insert(field, value);
    Ok(())
}

/// `cfg` as TOML text, each f32 value written as its shortest round-trip decimal (`gamma =
/// 0.99`, not the widened `0.9900000095367432`). A float is shortened only if the config read
/// back is unchanged, so f64 keys keep their exact values.
pub fn config_toml(cfg: &TrainConfig) -> String {
    let mut tree = Value::try_from(cfg).expect("configs serialise to TOML");
    let mut paths = Vec::new();
    float_paths(&tree, &mut Vec::new(), &mut paths);
    for path in paths {
        let Some(slot) = lookup(&mut tree, &path) else { continue };
        let Value::Float(x) = *slot else { continue };
        let short: f64 = format!("{}", x as f32).parse().unwrap_or(x);
        if short == x || (x as f32) as f64 != x {
            continue;
        }
        *slot = Value::Float(short);
        if tree.clone().try_into::<TrainConfig>().ok().as_ref() != Some(cfg) {
            *lookup(&mut tree, &path).expect("just found") = Value::Float(x);
        }
    }
    toml::to_string(&tree).expect("configs serialise to TOML")
}

fn float_paths(v: &Value, at: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match v {
        Value::Float(_) => out.push(at.clone()),
        Value::Table(t) => {
            for (k, x) in t {
                at.push(k.clone());
                float_paths(x, at, out);
                at.pop();
            }
        }
        _ => {}
    }
}

fn lookup<'a>(v: &'a mut Value, path: &[String]) -> Option<&'a mut Value> {
    path.iter().try_fold(v, |v, k| v.get_mut(k.as_str()))
}

/// The checkpoint `__metadata__` key holding the run's config.toml text.
pub const CONFIG_KEY: &str = "crest.config";

/// Refuses a run whose `config.toml` (read as `plan`) differs from the config its checkpoint
/// `ckpt` was written with (stored under [`CONFIG_KEY`]), naming the changed keys. Checkpoints
/// written before the key existed pass.
pub fn check_unchanged(
    path: &std::path::Path,
    plan: &RunPlan,
    meta: &std::collections::BTreeMap<String, String>,
    ckpt: &std::path::Path,
) -> Result<(), CliError> {
    let Some(stored) = meta.get(CONFIG_KEY) else { return Ok(()) };
    let bad = |e: String| CliError::input(format!("{}: its stored config does not parse: {e}", ckpt.display()));
    let mut then_cfg: TrainConfig = toml::from_str(stored).map_err(|e| bad(e.to_string()))?;
    pin_clone_behaviour(&mut then_cfg, Pin::Old);
    let changed = config_diff(&then_cfg, &plan.config());
    if changed.is_empty() {
        return Ok(());
    }
    Err(CliError::input(format!(
        "{} changed since {} was written: {}; restore it to resume or evaluate this run",
        path.display(),
        ckpt.display(),
        changed.join(", ")
    )))
}

/// Every key whose value differs between two configs, as `key (old → new)`; empty when they
/// are equal.
pub fn config_diff(then: &TrainConfig, now: &TrainConfig) -> Vec<String> {
    if then == now {
        return vec![];
    }
    let mut changed = Vec::new();
    let as_toml = |c: &TrainConfig| Value::try_from(c).expect("configs serialise to TOML");
    diff(&as_toml(then), &as_toml(now), "", &mut changed);
    if changed.is_empty() {
        changed.push("a value below display precision".into());
    }
    changed
}

/// Appends `key (old → new)` for every leaf that differs between `a` and `b`.
fn diff(a: &Value, b: &Value, at: &str, out: &mut Vec<String>) {
    match (a, b) {
        (Value::Table(x), Value::Table(y)) => {
            let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            for k in keys {
                let p = if at.is_empty() { k.clone() } else { format!("{at}.{k}") };
                match (x.get(k), y.get(k)) {
                    (Some(u), Some(v)) => diff(u, v, &p, out),
                    (Some(u), None) => out.push(format!("{p} ({u} → removed)")),
                    (None, Some(v)) => out.push(format!("{p} (absent → {v})")),
                    (None, None) => {}
                }
            }
        }
        (u, v) if u != v => out.push(format!("{at} ({u} → {v})")),
        _ => {}
    }
}

/// Reads a run's fully resolved `config.toml` (a driving env's run written before seed-exact
/// scenarios existed keeps the clone's own draws, see [`pin_clone_behaviour`]).
pub fn from_file(path: &std::path::Path) -> Result<RunPlan, CliError> {
    from_file_pinned(path, Pin::Old)
}

/// A run directory's `config.toml` as [`from_file`] reads it, its missing clone-behaviour keys
/// written as `pin` says.
pub fn from_file_pinned(path: &std::path::Path, pin: Pin) -> Result<RunPlan, CliError> {
    let text = crest_runlog::read_text(path).map_err(|e| CliError::input(format!("cannot read {}: {e}", path.display())))?;
    let mut cfg: TrainConfig =
        toml::from_str(&text).map_err(|e| CliError::input(format!("{}: {}", path.display(), one_line(&e.to_string()))))?;
    pin_clone_behaviour(&mut cfg, pin);
    RunPlan::new(cfg).map_err(|e| CliError::input(format!("{}: {e}", path.display())))
}
