//! One run of a sweep ([`run_task`]: the same code on every backend) and the local backend's
//! process pool.

use super::plan::RunOrder;
use super::progress::{Progress, cost};
use super::{SweepPlan, SweepRun};
use crate::CliError;
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// Whether `run` has finished (its directory is under `runs/`).
pub(super) fn is_finished(out: &Path, run: &SweepRun) -> bool {
    out.join("runs").join(&run.name).join("summary.json").is_file()
}

/// Refuses a sweep folder whose run directories disagree with its plan, before anything
/// runs: a run under `runs/` without a readable `summary.json` (damaged: removing it trains
/// it again), and a run under `runs/` or `work/` whose `config.toml` differs from the config
/// the plan gives it (`sweep.toml` edited after the run started).
pub(super) fn check_run_dirs(plan: &SweepPlan, out: &Path) -> Result<(), CliError> {
    for run in plan.runs() {
        let done = out.join("runs").join(&run.name);
        if done.exists() {
            crest_runlog::results::RunSummary::read(&done.join("summary.json")).map_err(|why| {
                CliError::input(format!("{why}; the finished run is damaged: remove {} to train it again", done.display()))
            })?;
        }
        for dir in [done, out.join("work").join(&run.name)] {
            let path = dir.join("config.toml");
            if !path.is_file() {
                continue;
            }
            // A key the run's config lacks (written before the key existed) is not an edit.
            let now = crate::resolve::resolve(&plan.train_args(&run))?.config();
            let then = crate::resolve::from_file_pinned(&path, crate::resolve::Pin::Like(&now))?.config();
            let changed = crate::resolve::config_diff(&then, &now);
            if !changed.is_empty() {
                return Err(CliError::input(format!(
                    "{} differs from what {} asks for ({}): restore sweep.toml, or start a new sweep with --out",
                    path.display(),
                    out.join("sweep.toml").display(),
                    changed.join(", ")
                )));
            }
        }
    }
    Ok(())
}

/// The running `crest-rl` binary.
pub(super) fn exe() -> Result<PathBuf, CliError> {
    std::env::current_exe().map_err(|e| CliError::runtime(format!("cannot find the crest-rl binary: {e}")))
}

/// What [`run_task`] did.
pub enum TaskOutcome {
    /// The run was already under `runs/`.
    AlreadyFinished,
    /// Trained from scratch, or resumed from step N, and moved under `runs/`.
    Finished { resumed_from: Option<u64>, wall_s: f64 },
}

impl std::fmt::Display for TaskOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TaskOutcome::AlreadyFinished => write!(f, "already finished"),
            TaskOutcome::Finished { resumed_from: None, wall_s } => write!(f, "finished in {wall_s:.0} s"),
            TaskOutcome::Finished { resumed_from: Some(s), wall_s } => write!(f, "resumed from step {s}, finished in {wall_s:.0} s"),
        }
    }
}

/// Runs one task: trains `work/<name>` (resuming it from its last resume checkpoint, if any)
/// as a `train` child process, then renames it to `runs/<name>`. Holds an exclusive lock on
/// `work/<name>.lock` meanwhile, so two workers never train the same run.
pub fn run_task(plan: &SweepPlan, run: &SweepRun, out: &Path, exe: &Path) -> Result<TaskOutcome, CliError> {
    if is_finished(out, run) {
        return Ok(TaskOutcome::AlreadyFinished);
    }
    let io = |what: &str, p: &Path, e: std::io::Error| CliError::runtime(format!("cannot {what} {}: {e}", p.display()));
    let (work_root, logs) = (out.join("work"), out.join("logs"));
    for d in [&work_root, &logs, &out.join("runs")] {
        std::fs::create_dir_all(d).map_err(|e| io("create", d, e))?;
    }
    let _lock = crest_runlog::DirLock::acquire(&work_root.join(format!("{}.lock", run.name)))
        .map_err(|e| CliError::runtime(format!("run {}: {e}", run.name)))?;
    if is_finished(out, run) {
        return Ok(TaskOutcome::AlreadyFinished);
    }
    let done = out.join("runs").join(&run.name);
    if done.exists() {
        return Err(CliError::input(format!(
            "{} has no summary.json: the finished run is damaged; remove it to train it again",
            done.display()
        )));
    }
    let work = work_root.join(&run.name);
    let started = Instant::now();
    let mut resumed_from = None;
    if !work.join("summary.json").is_file() {
        let argv: Vec<String> = match crate::cmd::train::latest_step(&work) {
            Some(step) => {
                resumed_from = Some(step);
                vec!["train".into(), "--resume".into(), work.display().to_string()]
            }
            None => {
                if work.exists() {
                    // Started but never reached a resume checkpoint: nothing worth keeping, unless
                    // a `train` still writes it (its lock says so).
                    drop(crest_runlog::RunDir::open_existing(&work).map_err(|e| CliError::runtime(format!("run {}: {e}", run.name)))?);
                    std::fs::remove_dir_all(&work).map_err(|e| io("remove", &work, e))?;
                }
                plan.train_argv(run, &work)
            }
        };
        let log_path = logs.join(format!("{}.log", run.name));
        let log = std::fs::OpenOptions::new().create(true).append(true).open(&log_path).map_err(|e| io("open", &log_path, e))?;
        let mut cmd = Command::new(exe);
        // SAFETY: `prctl` in the forked child before exec; it allocates nothing and touches no lock.
        unsafe {
            use std::os::unix::process::CommandExt;
            // The `train` child dies with this process (a killed Ray worker or job step), so an
            // orphan never keeps writing work/<name> while a retry trains it again.
            cmd.pre_exec(|| {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL as libc::c_ulong, 0, 0, 0) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let mut child = cmd
            .args(&argv)
            .stdin(Stdio::null())
            .stdout(log.try_clone().map_err(|e| io("open", &log_path, e))?)
            .stderr(log)
            .spawn()
            .map_err(|e| CliError::runtime(format!("cannot start run {}: {e}", run.name)))?;
        let status = wait_forwarding_stop(&mut child).map_err(|e| CliError::runtime(format!("run {}: {e}", run.name)))?;
        if let Some(sig) = crate::signals::received() {
            return Err(CliError {
                code: crate::signals::exit_code(sig),
                message: format!("run {} interrupted by {} ({status})", run.name, crate::signals::name(sig)),
            });
        }
        if !status.success() {
            return Err(CliError::runtime(format!("run {} failed ({status}); see {}", run.name, log_path.display())));
        }
    }
    std::fs::rename(&work, &done).map_err(|e| io("move the finished run to", &done, e))?;
    // A process that opens the lock file after this still sees the run finished once it locks.
    let _ = std::fs::remove_file(work_root.join(format!("{}.lock", run.name)));
    Ok(TaskOutcome::Finished { resumed_from, wall_s: started.elapsed().as_secs_f64() })
}

/// Evaluates the finished `run` on each of the plan's `evals` it has no result for yet
/// (`crest-rl eval --run runs/<name> --env ID --json`, written atomically to
/// `runs/<name>/eval-<ID>.json`). A failed evaluation writes nothing, appends its message to
/// `logs/<name>.log` and is returned as `(id, why)`: the run stays finished, and the next
/// `sweep --resume` tries again.
pub fn run_evals(plan: &SweepPlan, run: &SweepRun, out: &Path, exe: &Path) -> Vec<(String, String)> {
    let dir = out.join("runs").join(&run.name);
    let mut failed = Vec::new();
    for id in &plan.evals {
        let path = dir.join(SweepPlan::eval_file(id));
        if path.is_file() {
            continue;
        }
        let mut argv = vec!["eval".to_string(), "--run".into(), dir.display().to_string(), "--env".into(), id.clone(), "--json".into()];
        if let Some(n) = plan.eval_episodes {
            argv.extend(["--episodes".into(), n.to_string()]);
        }
        let result = Command::new(exe)
            .args(&argv)
            .stdin(Stdio::null())
            .output()
            .map_err(|e| format!("cannot start crest-rl eval: {e}"))
            .and_then(|o| match o.status.success() {
                true => Ok(o.stdout),
                false => Err(format!("{} ({})", String::from_utf8_lossy(&o.stderr).trim(), o.status)),
            })
            .and_then(|json| crest_runlog::write_atomic(&path, &json).map_err(|e| format!("cannot write {}: {e}", path.display())));
        if let Err(why) = result {
            let log = out.join("logs").join(format!("{}.log", run.name));
            if let Ok(mut f) = std::fs::OpenOptions::new().create(true).append(true).open(&log) {
                use std::io::Write;
                let _ = writeln!(f, "eval on {id} failed: {why}");
            }
            failed.push((id.clone(), why));
        }
    }
    failed
}

/// The runs of `todo` whose evaluations are incomplete although their training finished.
pub(super) fn missing_evals(plan: &SweepPlan, out: &Path, runs: &[SweepRun]) -> Vec<SweepRun> {
    runs.iter()
        .filter(|r| is_finished(out, r))
        .filter(|r| plan.evals.iter().any(|id| !out.join("runs").join(&r.name).join(SweepPlan::eval_file(id)).is_file()))
        .cloned()
        .collect()
}

/// Waits for a `train` child; once this process is asked to stop, asks the child too
/// (SIGTERM: it writes a resume checkpoint and exits), so a stop sent to the sweep alone
/// reaches its runs. A Ctrl-C at a terminal reaches them directly as well.
fn wait_forwarding_stop(child: &mut std::process::Child) -> std::io::Result<std::process::ExitStatus> {
    let mut forwarded = false;
    loop {
        if let Some(status) = child.try_wait()? {
            return Ok(status);
        }
        if !forwarded && crate::signals::received().is_some() {
            forwarded = true;
            // SAFETY: `kill` on our own child's PID, which `try_wait` has not reaped yet.
            unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
}

/// The local backend: `jobs` runs at a time, each a `train` child process, with live progress
/// on stderr (off a terminal, a line every `every`). Returns the failed runs.
pub(super) fn run_local(
    plan: &SweepPlan,
    out: &Path,
    mut todo: Vec<SweepRun>,
    jobs: usize,
    every: Duration,
) -> Result<Vec<String>, CliError> {
    match plan.order {
        RunOrder::LongestFirst => todo.sort_by(|x, y| cost(plan, y).total_cmp(&cost(plan, x)).then(x.index.cmp(&y.index))),
        RunOrder::SeedMajor => todo.sort_by_key(|r| (r.seed, r.group, r.index)),
    }
    let exe = exe()?;
    let progress = Progress::new(plan, out, &todo, every);
    let workers = jobs.min(todo.len().max(1));
    let queue = Mutex::new(VecDeque::from(todo));
    let failed = Mutex::new(Vec::new());
    let active = AtomicUsize::new(workers);
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| {
                loop {
                    if crate::signals::received().is_some() {
                        break;
                    }
                    let Some(run) = queue.lock().expect("queue").pop_front() else { break };
                    progress.started(&run);
                    let r = run_task(plan, &run, out, &exe);
                    let evals = if r.is_ok() { run_evals(plan, &run, out, &exe) } else { vec![] };
                    progress.finished(&run, |d, total, elapsed| {
                        let mut lines: Vec<String> =
                            evals.iter().map(|(id, why)| format!("[{d}/{total}] {}: evaluation on {id} failed: {why}", run.name)).collect();
                        lines.push(match &r {
                            Ok(o) => format!("[{d}/{total}] {}: {o} (elapsed {elapsed:.0} s)", run.name),
                            Err(e) => format!("[{d}/{total}] {} FAILED: {}", run.name, e.message),
                        });
                        lines
                    });
                    if r.is_err() {
                        failed.lock().expect("failed").push(run.name.clone());
                    }
                }
                active.fetch_sub(1, Ordering::SeqCst);
            });
        }
        // The monitor: a tick every interval while any worker runs.
        s.spawn(|| {
            let mut last = Instant::now();
            while active.load(Ordering::SeqCst) > 0 {
                std::thread::sleep(Duration::from_millis(100));
                if last.elapsed() >= progress.interval() && active.load(Ordering::SeqCst) > 0 {
                    progress.tick();
                    last = Instant::now();
                }
            }
        });
    });
    Ok(failed.into_inner().expect("failed"))
}
