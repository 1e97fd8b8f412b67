//! `crest-rl sweep`: the product of algorithms × envs × a grid of `--set` values × seeds, each an
//! ordinary `train` run directory, on one machine (`local`), a Ray cluster (`ray`) or a Slurm job
//! array (`slurm`); then `results.md` with robust statistics and the figures.
//!
//! - `plan.rs`: [`SweepPlan`] (what `sweep.toml` holds), its runs, and the flags' expansion;
//! - `task.rs`: one run ([`task::run_task`]) and the local process pool;
//! - `progress.rs`: the local pool's live progress lines;
//! - `backends.rs`: the Ray driver and the Slurm job-array script;
//! - `report.rs`: `results.md`, `stats.json` and the figures.
//!
//! Layout of a sweep directory `OUT`:
//! - `sweep.toml`: the [`SweepPlan`], so `sweep --resume OUT` and `sweep --task K OUT` need nothing
//!   else; written before anything else;
//! - `.lock`: held by the sweep that runs there ([`LOCK_FILE`]);
//! - `work/<name>-seed<seed>/`: runs in progress (resumed from their last resume checkpoint);
//! - `runs/<name>-seed<seed>/`: finished runs, moved there whole by one rename, so `runs/` never
//!   holds a half-written run (a sweep.toml without `run_names` names them `<name>-s<seed>`);
//! - `logs/<name>-seed<seed>.log`: each run's console output;
//! - `results.md`, `stats.json` and the figures.

mod backends;
mod plan;
mod progress;
pub mod report;
mod task;

pub use plan::{Comparison, GroupSpec, PaperRow, RunNames, RunOrder, SweepPlan, SweepRun};

use crate::CliError;
use crate::args::{SweepArgs, SweepBackend};
use plan::{env_slug, plan_from_args};
use std::path::Path;
use std::time::Instant;
use task::{check_run_dirs, exe, is_finished, missing_evals, run_evals, run_local, run_task};

pub fn run(a: SweepArgs) -> Result<(), CliError> {
    if let Some(k) = a.task {
        let dir = a.dir.clone().ok_or_else(|| CliError::input("sweep --task K needs the sweep directory: crest-rl sweep --task K OUT"))?;
        let plan = SweepPlan::load(&dir)?;
        let runs = plan.runs();
        let run = runs.get(k).ok_or_else(|| CliError::input(format!("--task {k} is out of range: the sweep has {} runs", runs.len())))?;
        let outcome = run_task(&plan, run, &dir, &exe()?)?;
        eprintln!("{}: {outcome}", run.name);
        for (id, why) in run_evals(&plan, run, &dir, &exe()?) {
            eprintln!("{}: evaluation on {id} failed: {why}", run.name);
        }
        return Ok(());
    }
    let (plan, out) = match (&a.resume, &a.out) {
        (Some(dir), None) => (SweepPlan::load(dir)?, dir.clone()),
        (None, Some(out)) => {
            let plan = plan_from_args(&a)?;
            plan.validate()?;
            if holds_other(out) {
                return Err(not_a_sweep(out));
            }
            let plan = if out.join("sweep.toml").exists() {
                plan.continues(SweepPlan::load(out)?).ok_or_else(|| {
                    CliError::input(format!(
                        "{} holds a different sweep (its sweep.toml); use --resume {} or another --out",
                        out.display(),
                        out.display()
                    ))
                })?
            } else {
                plan
            };
            (plan, out.clone())
        }
        _ => return Err(CliError::input("give exactly one of --out DIR (a new sweep) and --resume DIR")),
    };
    start(&plan, &out, &a)
}

/// The file a sweep locks while it runs, so that a second sweep on one folder is refused.
pub const LOCK_FILE: &str = ".lock";

/// Whether `out` holds files but no sweep (its lock, and a `sweep.toml` being written under
/// the lock, do not count).
fn holds_other(out: &Path) -> bool {
    let of_a_sweep = |name: &std::ffi::OsStr| name == LOCK_FILE || name.to_string_lossy().starts_with("sweep.toml.");
    // Listed before `sweep.toml` is looked for: a sweep writes its plan before anything else, so
    // a folder whose listing showed another sweep's `runs/` has its `sweep.toml` by now.
    let other = std::fs::read_dir(out).is_ok_and(|d| d.flatten().any(|e| !of_a_sweep(&e.file_name())));
    other && !out.join("sweep.toml").exists()
}

fn not_a_sweep(out: &Path) -> CliError {
    CliError::input(format!("--out {} is not empty and holds no sweep; choose a new folder", out.display()))
}

/// Creates `out` if needed and takes its sweep lock ([`LOCK_FILE`]); exit 2 while another
/// sweep holds it.
fn lock(out: &Path) -> Result<crest_runlog::DirLock, CliError> {
    std::fs::create_dir_all(out).map_err(|e| CliError::runtime(format!("cannot create {}: {e}", out.display())))?;
    crest_runlog::DirLock::acquire(&out.join(LOCK_FILE)).map_err(|e| match e.kind() {
        std::io::ErrorKind::WouldBlock => CliError::input(format!("another sweep runs in {}: {e}", out.display())),
        _ => CliError::runtime(format!("cannot lock {}: {e}", out.display())),
    })
}

/// Writes `sweep.toml` (if new), runs what is left on the chosen backend, and writes the report.
pub fn start(plan: &SweepPlan, out: &Path, a: &SweepArgs) -> Result<(), CliError> {
    if a.jobs == Some(0) {
        return Err(CliError::input("--jobs must be positive"));
    }
    if a.bootstrap_reps < report::MIN_REPS {
        return Err(CliError::input(format!("--bootstrap-reps must be at least {}, got {}", report::MIN_REPS, a.bootstrap_reps)));
    }
    let refs = match &a.reference {
        Some(d) => crate::cmd::plot::reference_groups(d, report::reference_prefix(&plan.envs[0]))?,
        None => vec![],
    };
    if a.report_only && !plan.runs().iter().any(|r| is_finished(out, r)) {
        return Err(CliError::input(format!("--report-only: {} holds no finished run of this sweep", out.display())));
    }
    let _lock = lock(out)?;
    // Checked again under the lock: another sweep may have started here since.
    if out.join("sweep.toml").exists() {
        if SweepPlan::load(out)? != *plan {
            return Err(CliError::input(format!("{} holds a different sweep (its sweep.toml); choose another --out", out.display())));
        }
    } else if holds_other(out) {
        return Err(not_a_sweep(out));
    } else {
        // sweep.toml first: a folder that holds anything of a sweep holds its plan.
        let text = toml::to_string(plan).expect("sweep plans serialise to TOML");
        crest_runlog::write_atomic(&out.join("sweep.toml"), text.as_bytes())
            .map_err(|e| CliError::runtime(format!("cannot write {}: {e}", out.join("sweep.toml").display())))?;
    }
    check_run_dirs(plan, out)?;
    for d in ["runs", "work", "logs"] {
        std::fs::create_dir_all(out.join(d)).map_err(|e| CliError::runtime(format!("cannot create {}: {e}", out.join(d).display())))?;
    }
    let runs = plan.runs();
    let mut todo: Vec<SweepRun> = runs.iter().filter(|r| !is_finished(out, r)).cloned().collect();
    if !a.report_only && a.backend == SweepBackend::Local {
        // Finished runs still missing an evaluation (one that failed before) go through the
        // pool again: their training is skipped, their evaluations retried.
        todo.extend(missing_evals(plan, out, &runs));
        todo.sort_by_key(|r| r.index);
    }
    let start = Instant::now();
    let mut failed = Vec::new();
    if a.report_only {
        eprintln!("sweep: report only, from the {} finished runs in {}", runs.len() - todo.len(), out.display());
    } else {
        let finished = runs.iter().filter(|r| is_finished(out, r)).count();
        eprintln!(
            "sweep: {} runs to do ({finished} already finished); each run's console output goes to {}",
            runs.len() - finished,
            out.join("logs").join("<name>.log").display()
        );
        match a.backend {
            SweepBackend::Local => {
                let jobs =
                    a.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()) / plan.threads.max(1)).max(1);
                failed = run_local(plan, out, todo, jobs, std::time::Duration::from_secs_f64(a.progress_every))?;
            }
            SweepBackend::Ray => failed = backends::run_ray(plan, out, &todo, a)?,
            SweepBackend::Slurm => {
                let script = backends::write_slurm(plan, out, &exe()?)?;
                println!(
                    "wrote {}; submit it with `sbatch {}`, then run `crest-rl sweep --resume {} --report-only`",
                    script.display(),
                    script.display(),
                    out.display()
                );
                return Ok(());
            }
        }
    }
    if let Some(sig) = crate::signals::received() {
        return Err(CliError {
            code: crate::signals::exit_code(sig),
            message: format!(
                "interrupted by {}; the runs wrote resume checkpoints: continue with crest-rl sweep --resume {}",
                crate::signals::name(sig),
                out.display()
            ),
        });
    }
    let md = report::write(plan, out, &refs, start.elapsed().as_secs_f64(), a.bootstrap_reps)?;
    println!("{md}");
    if failed.is_empty() {
        return Ok(());
    }
    Err(CliError::runtime(format!(
        "{} runs failed: {}; each run's log is in {}",
        failed.len(),
        failed.join(", "),
        out.join("logs").display()
    )))
}
