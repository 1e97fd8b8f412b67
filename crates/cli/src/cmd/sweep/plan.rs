//! A sweep's plan: its configurations, envs and seeds ([`SweepPlan`], the `sweep.toml` format),
//! the runs it expands to, and the flag or `--file` form it is built from.

use crate::CliError;
use crate::args::{ConfigFlags, SweepArgs};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The published numbers of one configuration, shown beside ours.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperRow {
    /// Final success rate.
    pub success: Option<f64>,
    /// Final episode reward.
    pub reward: Option<f64>,
    /// Env samples of the run.
    pub samples: Option<u64>,
    /// Wall time [s].
    pub wall_s: Option<f64>,
}

/// One configuration of a sweep (an "algorithm" in the statistics): its seeds are its runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroupSpec {
    /// Name in tables and legends.
    pub label: String,
    /// Directory-name stem: runs are `<key>-s<seed>` (plus the env, when a sweep has several).
    pub key: String,
    /// `train --algo`.
    pub algo: String,
    /// `train --preset` (default: the env's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<String>,
    /// `train --steps` (default: the preset's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steps: Option<u64>,
    /// `train --set` values, in order.
    #[serde(default)]
    pub sets: Vec<String>,
    /// The paper's numbers for this configuration, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub paper: Option<PaperRow>,
    /// Seeds 0 to seeds − 1 of this configuration (default: the sweep's `seeds`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seeds: Option<u64>,
}

/// A focused comparison: one configuration against its controls, by group key.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Comparison {
    /// The configuration under test (e.g. `ddpg-s`).
    pub arm: String,
    /// The configurations it is compared with, the first being the main one (e.g. `ddpg`).
    pub against: Vec<String>,
}

/// The order in which the local backend starts a sweep's runs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RunOrder {
    /// The most expensive runs first, so that the last ones to finish are short.
    #[default]
    LongestFirst,
    /// Seed 0 of every configuration, then seed 1, …, so that a sweep stopped part-way has
    /// about as many seeds of every configuration.
    SeedMajor,
}

impl RunOrder {
    fn is_default(&self) -> bool {
        *self == RunOrder::LongestFirst
    }
}

/// How a sweep names its run directories.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RunNames {
    /// `<key>-s<seed>`, what sweeps wrote before `seed` names (read when `sweep.toml` has no
    /// `run_names`): DDPG's seed 0 is `ddpg-s0`, DDPG-S's `ddpg-s-s0`.
    #[default]
    Short,
    /// `<key>-seed<seed>`, which no configuration key can be mistaken for.
    Seed,
}

impl RunNames {
    fn is_default(&self) -> bool {
        *self == RunNames::Short
    }
}

/// A whole sweep, as `OUT/sweep.toml` holds it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepPlan {
    /// Title of the report.
    pub title: String,
    /// Env ids (the statistics' tasks).
    pub envs: Vec<String>,
    /// Seeds 0 to seeds − 1 of every group on every env.
    pub seeds: u64,
    /// `train --threads` of each run (and a Ray task's `num_cpus`).
    pub threads: usize,
    /// The configurations.
    pub groups: Vec<GroupSpec>,
    /// The order the local backend starts runs in.
    #[serde(default, skip_serializing_if = "RunOrder::is_default")]
    pub order: RunOrder,
    /// Env ids every finished run's final policy is evaluated on (`crest-rl eval --run R --env
    /// ID --json`, written to `runs/<name>/eval-<ID>.json`), e.g. held-out scenarios on the clone
    /// and on real MetaDrive (`metadrive:ID`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub evals: Vec<String>,
    /// One configuration compared with each of its controls in the report (P(arm > control) on
    /// every score, the power statement); without it the report compares every pair.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub comparison: Option<Comparison>,
    /// Episodes of each of those evaluations (default: `eval`'s, one per scenario).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eval_episodes: Option<usize>,
    /// How run directories are named (new sweeps: `seed`).
    #[serde(default, skip_serializing_if = "RunNames::is_default")]
    pub run_names: RunNames,
}

/// One run of a sweep: task `index` of the plan.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRun {
    /// Task index (`sweep --task K`, `SLURM_ARRAY_TASK_ID`).
    pub index: usize,
    /// Run-directory name, `<key>[-<env>]-seed<seed>` (`-s<seed>` in sweeps written before).
    pub name: String,
    /// Index into [`SweepPlan::groups`].
    pub group: usize,
    /// Env id.
    pub env: String,
    /// Run seed.
    pub seed: u64,
}

impl SweepPlan {
    /// The sweep to continue in a folder whose `sweep.toml` holds `existing`, when this plan
    /// asks for the same runs: `existing` itself (so a sweep written before run names said
    /// `seed` keeps its names); `None` for another sweep.
    pub fn continues(&self, existing: SweepPlan) -> Option<SweepPlan> {
        (SweepPlan { run_names: self.run_names, ..existing.clone() } == *self).then_some(existing)
    }

    /// Every run, in task order: env-major, then group, then seed.
    pub fn runs(&self) -> Vec<SweepRun> {
        let mut v = Vec::new();
        for env in &self.envs {
            for (g, group) in self.groups.iter().enumerate() {
                for seed in 0..self.group_seeds(g) {
                    let stem = if self.envs.len() > 1 { format!("{}-{}", group.key, env_slug(env)) } else { group.key.clone() };
                    let tag = match self.run_names {
                        RunNames::Short => "s",
                        RunNames::Seed => "seed",
                    };
                    v.push(SweepRun { index: v.len(), name: format!("{stem}-{tag}{seed}"), group: g, env: env.clone(), seed });
                }
            }
        }
        v
    }

    /// Seeds of group `g`: its own count, else the sweep's.
    pub fn group_seeds(&self, g: usize) -> u64 {
        self.groups[g].seeds.unwrap_or(self.seeds)
    }

    /// Where the evaluation of `run` on env `id` goes, inside its run directory.
    pub fn eval_file(id: &str) -> String {
        format!("eval-{}.json", env_slug(id))
    }

    /// The config flags of `run`'s `train`.
    pub fn train_args(&self, run: &SweepRun) -> ConfigFlags {
        let g = &self.groups[run.group];
        ConfigFlags {
            algo: Some(g.algo.clone()),
            env: Some(run.env.clone()),
            steps: g.steps.map(|s| s as i64),
            seed: Some(run.seed),
            preset: g.preset.clone(),
            set: g.sets.clone(),
            ..ConfigFlags::default()
        }
    }

    /// The same `train` arguments as a command line (after `crest-rl`).
    pub(super) fn train_argv(&self, run: &SweepRun, out: &Path) -> Vec<String> {
        let a = self.train_args(run);
        let mut v: Vec<String> = vec!["train".into()];
        let mut push = |k: &str, val: String| {
            v.push(k.into());
            v.push(val);
        };
        push("--algo", a.algo.unwrap_or_default());
        push("--env", a.env.unwrap_or_default());
        if let Some(p) = a.preset {
            push("--preset", p);
        }
        if let Some(s) = a.steps {
            push("--steps", s.to_string());
        }
        push("--seed", run.seed.to_string());
        push("--threads", self.threads.to_string());
        for s in a.set {
            push("--set", s);
        }
        push("--out", out.display().to_string());
        v
    }

    /// Checks every run's config (as `train` would) before anything is written.
    pub fn validate(&self) -> Result<(), CliError> {
        if self.seeds == 0
            || self.threads == 0
            || self.envs.is_empty()
            || self.groups.is_empty()
            || self.groups.iter().any(|g| g.seeds == Some(0))
        {
            return Err(CliError::input("a sweep needs at least one algorithm, one env, one seed and one thread per run"));
        }
        if self.threads > crate::cmd::MAX_THREADS {
            return Err(CliError::input(format!("--threads must lie in 1..={}, got {}", crate::cmd::MAX_THREADS, self.threads)));
        }
        const MAX_RUNS: u64 = 100_000;
        let per_env = (0..self.groups.len()).try_fold(0u64, |n, g| n.checked_add(self.group_seeds(g)));
        let n = per_env.and_then(|n| n.checked_mul(self.envs.len() as u64));
        if n.is_none_or(|n| n > MAX_RUNS) {
            return Err(CliError::input(format!("the sweep has more than {MAX_RUNS} runs")));
        }
        let mut keys: Vec<&str> = self.groups.iter().map(|g| g.key.as_str()).collect();
        keys.sort();
        if let Some(w) = keys.windows(2).find(|w| w[0] == w[1]) {
            return Err(CliError::input(format!("two sweep groups share the key `{}`", w[0])));
        }
        for g in &self.groups {
            let ok = g.key.starts_with(|c: char| c.is_ascii_alphanumeric() || c == '_')
                && g.key.chars().all(|c| c.is_ascii_alphanumeric() || "-_.=+".contains(c));
            if !ok {
                return Err(CliError::input(format!(
                    "sweep group key `{}` must start with a letter, digit or _ and hold only those and -.=+",
                    g.key
                )));
            }
        }
        if let Some(c) = &self.comparison
            && let Some(k) = std::iter::once(&c.arm).chain(&c.against).find(|k| !self.groups.iter().any(|g| &g.key == *k))
        {
            return Err(CliError::input(format!("the sweep's comparison names `{k}`, which is none of its groups' keys")));
        }
        let mut names: Vec<String> = self.runs().into_iter().map(|r| r.name).collect();
        names.sort();
        if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
            return Err(CliError::input(format!("two runs of the sweep would share the directory `{}` (an env listed twice?)", w[0])));
        }
        // One seed per (group, env) resolves the whole config; the seed changes nothing else.
        for run in self.runs().iter().filter(|r| r.seed == 0) {
            crate::resolve::resolve(&self.train_args(run))
                .map_err(|e| CliError::input(format!("sweep run {}: {}", run.name, e.message)))?;
        }
        Ok(())
    }

    /// Reads `OUT/sweep.toml`.
    pub fn load(dir: &Path) -> Result<SweepPlan, CliError> {
        let path = dir.join("sweep.toml");
        let text = crest_runlog::read_text(&path).map_err(|e| CliError::input(format!("cannot read {}: {e}", path.display())))?;
        let plan: SweepPlan = toml::from_str(&text).map_err(|e| {
            CliError::input(format!("{}: {}", path.display(), e.to_string().split_whitespace().collect::<Vec<_>>().join(" ")))
        })?;
        plan.validate()?;
        Ok(plan)
    }
}

/// Refuses a grid with two spellings of one key (`gamma` and `td3.gamma`, for each algorithm)
/// or of one value (`0.9` and `0.90`): each would run one configuration twice under two labels.
fn check_grid(
    grid: &[(String, Vec<String>)],
    algos: &[String],
    env: &str,
    preset: &Option<String>,
    sets: &[String],
) -> Result<(), CliError> {
    for (k, vals) in grid {
        let ids: Vec<String> = vals.iter().map(|v| value_identity(v)).collect();
        if let Some(j) = (1..ids.len()).find(|&j| ids[..j].contains(&ids[j])) {
            let i = ids.iter().position(|x| *x == ids[j]).expect("found above");
            return Err(CliError::input(format!("--grid {k}: `{}` and `{}` are one value; give it once", vals[i], vals[j])));
        }
    }
    for algo in algos {
        let flags = ConfigFlags {
            algo: Some(algo.clone()),
            env: Some(env.to_string()),
            preset: preset.clone(),
            set: sets.to_vec(),
            ..ConfigFlags::default()
        };
        let mut seen: Vec<(String, &str)> = Vec::new();
        for (k, _) in grid {
            let key = crate::resolve::canonical_key(&flags, k).map_err(|e| CliError::input(format!("--grid {k}: {}", e.message)))?;
            if let Some((_, first)) = seen.iter().find(|(c, _)| *c == key) {
                return Err(CliError::input(format!(
                    "--grid {first} and --grid {k} name one key ({key} for {algo}); give all its values in one --grid {key}=V1,V2,…"
                )));
            }
            seen.push((key, k));
        }
    }
    Ok(())
}

/// What a grid value means, for finding two spellings of one value: a TOML number by its
/// value (`0.9`, `0.90` and `9e-1` are one), anything else by its text.
fn value_identity(v: &str) -> String {
    match toml::from_str::<toml::Table>(&format!("v = {v}")).ok().and_then(|mut t| t.remove("v")) {
        Some(toml::Value::Float(x)) if x.fract() == 0.0 && x.abs() < 2f64.powi(53) => (x as i64).to_string(),
        Some(toml::Value::Float(x)) => format!("{x:?}"),
        Some(toml::Value::Integer(i)) => i.to_string(),
        Some(other) => other.to_string(),
        None => v.trim().to_string(),
    }
}

/// Splits `v1,v2,…` at the commas outside brackets, so list values survive (`[64,64],[256,256]`).
fn split_values(s: &str) -> Vec<String> {
    let (mut out, mut cur, mut depth) = (Vec::new(), String::new(), 0i32);
    for c in s.chars() {
        match c {
            '[' => depth += 1,
            ']' => depth -= 1,
            ',' if depth == 0 => {
                out.push(cur.trim().to_string());
                cur.clear();
                continue;
            }
            _ => {}
        }
        cur.push(c);
    }
    out.push(cur.trim().to_string());
    out
}

/// A grid value as a directory-name part: `[64, 64]` → `64x64`.
fn value_slug(v: &str) -> String {
    let v: String = v.chars().filter(|c| !"[] \"'".contains(*c)).collect();
    v.replace(',', "x")
}

/// An env id as a directory-name part (`gym:Pendulum-v1` → `gym_Pendulum-v1`).
pub(super) fn env_slug(env: &str) -> String {
    env.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '.' { c } else { '_' }).collect()
}

/// A sweep file (`--file`): the flag form as TOML.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepRequest {
    /// Title of the report.
    title: Option<String>,
    /// Algorithms.
    #[serde(default)]
    algos: Vec<String>,
    /// Env ids.
    #[serde(default)]
    envs: Vec<String>,
    /// Seeds per configuration.
    seeds: Option<u64>,
    /// Env steps per run.
    steps: Option<u64>,
    /// Preset.
    preset: Option<String>,
    /// `--set` values for every run.
    #[serde(default)]
    set: Vec<String>,
    /// Grid axes: key → values.
    #[serde(default)]
    grid: toml::Table,
    /// Threads per run.
    threads: Option<usize>,
}

/// The plan the flags (or `--file`) describe.
pub(super) fn plan_from_args(a: &SweepArgs) -> Result<SweepPlan, CliError> {
    let mut req = match &a.file {
        Some(p) => {
            let text = crest_runlog::read_text(p).map_err(|e| CliError::input(format!("cannot read --file {}: {e}", p.display())))?;
            toml::from_str::<SweepRequest>(&text).map_err(|e| {
                CliError::input(format!("--file {}: {}", p.display(), e.to_string().split_whitespace().collect::<Vec<_>>().join(" ")))
            })?
        }
        None => SweepRequest::default(),
    };
    let mut grid: Vec<(String, Vec<String>)> = Vec::new();
    for (k, v) in std::mem::take(&mut req.grid) {
        let vals = match v {
            toml::Value::Array(xs) => {
                xs.iter().map(|x| x.as_str().map_or_else(|| x.to_string().replace(' ', ""), str::to_string)).collect()
            }
            x => vec![x.as_str().map_or_else(|| x.to_string(), str::to_string)],
        };
        grid.push((k, vals));
    }
    for g in &a.grid {
        let (k, vs) = g.split_once('=').ok_or_else(|| CliError::input(format!("--grid expects KEY=V1,V2,…, got `{g}`")))?;
        let vals: Vec<String> = split_values(vs);
        if vals.is_empty() || vals.iter().any(|v| v.is_empty()) {
            return Err(CliError::input(format!("--grid {g}: every value must be non-empty")));
        }
        grid.push((k.trim().to_string(), vals));
    }
    if let Some(k) = grid.iter().enumerate().find(|(i, (k, _))| grid[..*i].iter().any(|(j, _)| j == k)).map(|(_, (k, _))| k) {
        return Err(CliError::input(format!("--grid {k} is given twice (give all its values in one --grid {k}=V1,V2,…)")));
    }
    let algos = if a.algo.is_empty() { req.algos } else { a.algo.clone() };
    let envs = if a.env.is_empty() { req.envs } else { a.env.clone() };
    if algos.is_empty() || envs.is_empty() {
        return Err(CliError::input("sweep needs --algo and --env (or a --file with algos and envs, or --resume DIR)"));
    }
    let steps = match a.steps {
        Some(s) if s <= 0 => return Err(CliError::input(format!("--steps must be positive, got {s}"))),
        Some(s) => Some(s as u64),
        None => req.steps,
    };
    let preset = a.preset.clone().or(req.preset);
    let mut sets = req.set;
    sets.extend(a.set.iter().cloned());
    check_grid(&grid, &algos, &envs[0], &preset, &sets)?;
    // The grid's product, first axis slowest.
    let mut combos: Vec<Vec<(String, String)>> = vec![vec![]];
    for (k, vals) in &grid {
        combos = combos.iter().flat_map(|c| vals.iter().map(move |v| [c.clone(), vec![(k.clone(), v.clone())]].concat())).collect();
    }
    let mut groups = Vec::new();
    for algo in &algos {
        for combo in &combos {
            let tag: Vec<String> = combo.iter().map(|(k, v)| format!("{}={}", k.rsplit('.').next().unwrap_or(k), value_slug(v))).collect();
            let mut key = algo.clone();
            let mut label = algo.to_uppercase();
            if !tag.is_empty() {
                key = format!("{key}-{}", tag.join("-"));
                label = format!("{label} ({})", tag.join(", "));
            }
            let mut s = sets.clone();
            s.extend(combo.iter().map(|(k, v)| format!("{k}={v}")));
            groups.push(GroupSpec { label, key, algo: algo.clone(), preset: preset.clone(), steps, sets: s, paper: None, seeds: None });
        }
    }
    Ok(SweepPlan {
        title: req.title.unwrap_or_else(|| format!("sweep: {} on {}", algos.join(", "), envs.join(", "))),
        envs,
        seeds: a.seeds.or(req.seeds).unwrap_or(3),
        threads: a.threads.or(req.threads).unwrap_or(1),
        groups,
        order: RunOrder::default(),
        evals: vec![],
        comparison: None,
        eval_episodes: None,
        run_names: RunNames::Seed,
    })
}
