//! The cluster backends of `crest-rl sweep`: a Ray driver (`python/runtime/ray_sweep.py`, one Ray task
//! per run) and a Slurm job-array script. Both run `crest-rl sweep --task K OUT` per run, the
//! same code as the local backend.

use super::{SweepPlan, SweepRun};
use crate::CliError;
use crate::args::{RayStorage, SweepArgs};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The Ray driver's plan file.
#[derive(Serialize)]
struct RayPlan<'a> {
    tasks: Vec<RayTask<'a>>,
}

#[derive(Serialize)]
struct RayTask<'a> {
    index: usize,
    name: &'a str,
    num_cpus: usize,
}

/// Runs `todo` as Ray tasks through `python/runtime/ray_sweep.py` on the cluster at `--ray-address`;
/// returns the runs that did not finish, each with the driver's reason.
pub fn run_ray(plan: &SweepPlan, out: &Path, todo: &[SweepRun], a: &SweepArgs) -> Result<Vec<String>, CliError> {
    if todo.is_empty() {
        return Ok(vec![]);
    }
    let root = crest_bridge::find_root().map_err(|e| CliError::runtime(e.to_string()))?;
    let python = crest_bridge::find_python(&root);
    let out = absolute(out)?;
    let tasks = todo.iter().map(|r| RayTask { index: r.index, name: &r.name, num_cpus: plan.threads }).collect();
    let plan_path = out.join("work").join("ray-plan.json");
    crest_runlog::write_atomic(&plan_path, &crest_runlog::to_json(&RayPlan { tasks }))
        .map_err(|e| CliError::runtime(format!("cannot write {}: {e}", plan_path.display())))?;
    let storage = match a.ray_storage {
        RayStorage::Shared => "shared",
        RayStorage::Archive => "archive",
    };
    let mut child = Command::new(&python)
        .arg(root.join("python/runtime/ray_sweep.py"))
        .args(["--address", &a.ray_address, "--storage", storage, "--max-retries", &a.ray_max_retries.to_string()])
        .arg("--exe")
        .arg(super::exe()?)
        .arg("--out")
        .arg(&out)
        .arg("--plan")
        .arg(&plan_path)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .map_err(|e| CliError::runtime(format!("cannot start the Ray driver with {}: {e}", python.display())))?;
    // The driver's stderr passes through; its `failed: NAME: why` lines, and the reason when
    // it reached no cluster, become the sweep's account of each failed run.
    let (mut why, mut driver_error) = (std::collections::BTreeMap::new(), None);
    for line in std::io::BufRead::lines(std::io::BufReader::new(child.stderr.take().expect("piped"))).map_while(Result::ok) {
        eprintln!("{line}");
        if let Some((name, reason)) = line.strip_prefix("failed: ").and_then(|l| l.split_once(": ")) {
            why.insert(name.to_string(), reason.to_string());
        } else if let Some(reason) = line.strip_prefix("ray_sweep: ") {
            driver_error = Some(reason.to_string());
        }
    }
    let status = child.wait().map_err(|e| CliError::runtime(format!("the Ray driver: {e}")))?;
    if status.code() == Some(2) {
        return Err(CliError::input(format!("the Ray driver refused its arguments: {}", driver_error.unwrap_or_default())));
    }
    Ok(todo
        .iter()
        .filter(|r| !super::is_finished(&out, r))
        .map(|r| match why.get(&r.name).or(driver_error.as_ref()) {
            Some(reason) => format!("{} ({reason})", r.name),
            None => r.name.clone(),
        })
        .collect())
}

/// Writes `OUT/sweep.sbatch`: a Slurm job array with one index per run, each running
/// `crest-rl sweep --task $SLURM_ARRAY_TASK_ID OUT`. Returns its path.
pub fn write_slurm(plan: &SweepPlan, out: &Path, exe: &Path) -> Result<PathBuf, CliError> {
    let out = absolute(out)?;
    let n = plan.runs().len();
    let q = |p: &Path| format!("'{}'", p.display().to_string().replace('\'', r"'\''"));
    // Slurm's default MaxArraySize is 1001: larger sweeps are submitted in chunks, each with
    // CREST_TASK_OFFSET set (the script's header says how).
    const CHUNK: usize = 1000;
    let last = n.min(CHUNK) - 1;
    let chunks: String = (1..n.div_ceil(CHUNK))
        .map(|c| {
            format!("#   sbatch --array=0-{} --export=ALL,CREST_TASK_OFFSET={} sweep.sbatch\n", (n - c * CHUNK).min(CHUNK) - 1, c * CHUNK)
        })
        .collect();
    let more = if chunks.is_empty() { String::new() } else { format!("# More than {CHUNK} runs: also submit\n{chunks}") };
    let script = format!(
        "#!/usr/bin/env bash\n\
         # {title}: {n} runs, one Slurm array index each (written by crest-rl sweep --backend slurm).\n\
         # Finished runs are skipped and unfinished ones resume, so resubmitting is safe.\n\
         {more}\
         #SBATCH --job-name=crest-sweep\n\
         #SBATCH --array=0-{last}\n\
         #SBATCH --cpus-per-task={threads}\n\
         #SBATCH --output=\"{logs}/slurm-%A_%a.out\"\n\
         set -euo pipefail\n\
         exec {exe} sweep --task \"$(( SLURM_ARRAY_TASK_ID + ${{CREST_TASK_OFFSET:-0}} ))\" {out}\n",
        title = plan.title.replace('\n', " "),
        threads = plan.threads,
        logs = out.join("logs").display().to_string().replace('%', "%%").replace('"', "\\\""),
        exe = q(exe),
        out = q(&out),
    );
    let path = out.join("sweep.sbatch");
    crest_runlog::write_atomic(&path, script.as_bytes()).map_err(|e| CliError::runtime(format!("cannot write {}: {e}", path.display())))?;
    Ok(path)
}

fn absolute(p: &Path) -> Result<PathBuf, CliError> {
    std::path::absolute(p).map_err(|e| CliError::input(format!("bad path {}: {e}", p.display())))
}
