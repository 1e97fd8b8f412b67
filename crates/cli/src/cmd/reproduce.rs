//! `crest-rl reproduce`: the paper's comparison (DDPG, DDPG-S, TD3 for 100k steps, PPO for 1M)
//! over several seeds, in parallel processes, with a results table and learning-curve plots.
//!
//! Each run is a `crest-rl train` child process writing `OUT/runs/<name>-s<seed>`; a run whose
//! `summary.json` exists is not run again, so an interrupted reproduction resumes.

use crate::CliError;
use crate::args::ReproduceArgs;
use crate::cmd::plot::{Group, figures, reference_groups, write_figures};
use crest_runlog::results::{mean_ci95, read_curve};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Instant;

/// One algorithm of a preset: its name in the table, and the `train` arguments.
struct Job {
    label: &'static str,
    key: &'static str,
    algo: &'static str,
    steps: u64,
    sets: Vec<&'static str>,
    /// The paper's published (success rate, episode reward, env samples, wall time [s]).
    paper: Option<(f64, f64, u64, Option<f64>)>,
}

fn plan(preset: &str) -> Result<Vec<Job>, CliError> {
    let job = |label, key, algo, steps, sets: &[&'static str], paper| Job { label, key, algo, steps, sets: sets.to_vec(), paper };
    // baselines.md, "The paper's experiment".
    let (ddpg, ddpg_s, td3, ppo) = (
        Some((0.44, 263.46, 100_000, Some(558.0))),
        Some((0.51, 282.02, 100_000, Some(5545.0))),
        Some((0.29, 234.17, 100_000, Some(521.0))),
        Some((0.30, 219.79, 1_020_000, None)),
    );
    Ok(match preset {
        "paper" => vec![
            job("DDPG", "ddpg", "ddpg", 100_000, &[], ddpg),
            job("DDPG-S", "ddpg-s", "ddpg-s", 100_000, &[], ddpg_s),
            job("TD3", "td3", "td3", 100_000, &[], td3),
            job("PPO", "ppo", "ppo", 1_000_000, &[], ppo),
        ],
        "paper-ablation" => vec![
            job("DDPG-S", "ddpg-s", "ddpg-s", 100_000, &[], ddpg_s),
            job(
                "DDPG-S, buffer 50k",
                "ddpg-s-buffer50k",
                "ddpg-s",
                100_000,
                &["loop.buffer_size=50000"],
                Some((0.52, 260.0, 100_000, None)),
            ),
            job(
                "DDPG-S, coreset 32",
                "ddpg-s-coreset32",
                "ddpg-s",
                100_000,
                &["sampler.coreset_size=32"],
                Some((f64::NAN, 160.0, 100_000, None)),
            ),
            job(
                "DDPG-S, 5 random sets",
                "ddpg-s-sets5",
                "ddpg-s",
                100_000,
                &["sampler.num_sets=5"],
                Some((f64::NAN, 165.0, 100_000, None)),
            ),
            job("DDPG, random 64 (no selection)", "ddpg-random64", "ddpg-s", 100_000, &["sampler.selector=random"], None),
        ],
        "quick" => {
            let off: &[&'static str] = &["loop.learning_starts=1000", "sampler.refresh_every=1000"];
            vec![
                job("DDPG", "ddpg", "ddpg", 4000, &off[..1], ddpg),
                job("DDPG-S", "ddpg-s", "ddpg-s", 4000, off, ddpg_s),
                job("TD3", "td3", "td3", 4000, &off[..1], td3),
                job("PPO", "ppo", "ppo", 20_000, &["ppo.n_steps=1000"], ppo),
            ]
        }
        other => return Err(CliError::input(format!("unknown reproduce preset `{other}` (expected paper, paper-ablation, quick)"))),
    })
}

/// One process to run.
struct Task {
    job: usize,
    seed: u64,
    dir: PathBuf,
    log: PathBuf,
}

pub fn run(a: ReproduceArgs) -> Result<(), CliError> {
    if a.seeds == 0 || a.jobs == 0 {
        return Err(CliError::input("--seeds and --jobs must be positive"));
    }
    let jobs = plan(&a.preset)?;
    if !crest_bridge::is_bridge_id(&a.env) {
        crest_env::make(&a.env).map_err(|e| CliError::input(e.to_string()))?;
    }
    let refs = match &a.reference {
        Some(d) => reference_groups(d, reference_prefix(&a.env))?,
        None => vec![],
    };
    let exe = std::env::current_exe().map_err(|e| CliError::runtime(format!("cannot find the crest-rl binary: {e}")))?;
    let (runs, logs) = (a.out.join("runs"), a.out.join("logs"));
    for d in [&runs, &logs] {
        std::fs::create_dir_all(d).map_err(|e| CliError::input(format!("cannot create {}: {e}", d.display())))?;
    }
    let mut todo = Vec::new();
    for (j, job) in jobs.iter().enumerate() {
        for seed in 0..a.seeds {
            let dir = runs.join(format!("{}-s{seed}", job.key));
            if dir.join("summary.json").exists() || a.report_only {
                continue;
            }
            if dir.exists() && std::fs::read_dir(&dir).map(|mut d| d.next().is_some()).unwrap_or(true) {
                return Err(CliError::input(format!("{} holds an unfinished run; remove it to run it again", dir.display())));
            }
            todo.push(Task { job: j, seed, log: logs.join(format!("{}-s{seed}.log", job.key)), dir });
        }
    }
    // Longest runs first, so the last ones to finish are short (per-update cost relative to
    // DDPG's, as measured on MetaDrive-Tut-Hard-v0; PPO's updates are cheap per env step).
    let per_step = |algo: &str| match algo {
        "td3" => 1.3,
        "ddpg-s" => 0.65,
        "ppo" => 0.03,
        _ => 1.0,
    };
    let cost = |j: &Job| j.steps as f64 * per_step(j.algo);
    todo.sort_by(|x, y| cost(&jobs[y.job]).total_cmp(&cost(&jobs[x.job])).then(x.seed.cmp(&y.seed)));
    let total = todo.len();
    if a.report_only {
        eprintln!("reproduce {}: report only, from the runs already finished in {}", a.preset, a.out.display());
    } else {
        let done = jobs.len() * a.seeds as usize - total;
        eprintln!("reproduce {}: {total} runs to do ({done} already done), {} at a time", a.preset, a.jobs);
    }
    let start = Instant::now();
    let mut running: Vec<(Task, Child, Instant)> = Vec::new();
    let (mut done, mut failed) = (0usize, Vec::new());
    let mut queue = todo.into_iter();
    loop {
        while running.len() < a.jobs {
            let Some(t) = queue.next() else { break };
            let job = &jobs[t.job];
            let log = std::fs::File::create(&t.log).map_err(|e| CliError::runtime(format!("cannot create {}: {e}", t.log.display())))?;
            let mut cmd = Command::new(&exe);
            cmd.args(["train", "--algo", job.algo, "--env", &a.env, "--preset", "paper", "--threads", "1"])
                .args(["--steps", &job.steps.to_string(), "--seed", &t.seed.to_string()])
                .arg("--out")
                .arg(&t.dir);
            for s in &job.sets {
                cmd.args(["--set", s]);
            }
            let child = cmd
                .stdin(Stdio::null())
                .stdout(log.try_clone().map_err(|e| CliError::runtime(e.to_string()))?)
                .stderr(log)
                .spawn()
                .map_err(|e| CliError::runtime(format!("cannot start a training run: {e}")))?;
            running.push((t, child, Instant::now()));
        }
        if running.is_empty() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
        let mut k = 0;
        while k < running.len() {
            match running[k].1.try_wait() {
                Ok(Some(status)) => {
                    let (t, _, began) = running.swap_remove(k);
                    done += 1;
                    let name = t.dir.file_name().unwrap_or_default().to_string_lossy().to_string();
                    if status.success() {
                        eprintln!(
                            "[{done}/{total}] {name} finished in {:.0} s (elapsed {:.0} s)",
                            began.elapsed().as_secs_f64(),
                            start.elapsed().as_secs_f64()
                        );
                    } else {
                        eprintln!("[{done}/{total}] {name} FAILED ({status}); see {}", t.log.display());
                        failed.push(name);
                    }
                }
                Ok(None) => k += 1,
                Err(e) => return Err(CliError::runtime(format!("waiting for a run: {e}"))),
            }
        }
    }
    let report = write_results(&a, &jobs, &refs, start.elapsed().as_secs_f64())?;
    println!("{report}");
    if failed.is_empty() { Ok(()) } else { Err(CliError::runtime(format!("{} runs failed: {}", failed.len(), failed.join(", ")))) }
}

/// The file-name prefix of the paper's logs for an env id.
fn reference_prefix(env: &str) -> &'static str {
    match env.trim_start_matches("metadrive:") {
        "MetaDrive-Tut-Hard-v0" => "tut-hard-",
        "Pendulum-v1" => "pendulum-",
        _ => "",
    }
}

fn read_summary(dir: &Path) -> Option<serde_json::Value> {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).ok()?).ok()
}

fn cell((m, h): (f64, f64), digits: usize) -> String {
    if m.is_nan() { "–".into() } else { format!("{m:.digits$} ± {h:.digits$}") }
}

/// Writes `results.md` and the figures; returns the table.
fn write_results(a: &ReproduceArgs, jobs: &[Job], refs: &[Group], elapsed: f64) -> Result<String, CliError> {
    let runs = a.out.join("runs");
    let mut groups = Vec::new();
    let mut table = String::new();
    let _ = writeln!(
        table,
        "| algorithm | seeds | final success rate | final episode reward | env samples | wall time per run [s] | steps/s | paper: success | paper: reward | paper: samples | paper: wall time [s] |"
    );
    let _ = writeln!(table, "|---|---|---|---|---|---|---|---|---|---|---|");
    for job in jobs {
        let dirs: Vec<PathBuf> = (0..a.seeds).map(|s| runs.join(format!("{}-s{s}", job.key))).collect();
        let sums: Vec<serde_json::Value> = dirs.iter().filter_map(|d| read_summary(d)).collect();
        let get = |k: &str| -> Vec<f64> { sums.iter().filter_map(|s| s[k].as_f64()).collect() };
        let curves: Vec<_> = dirs.iter().filter_map(|d| read_curve(&d.join("progress.csv")).ok()).collect();
        groups.push(Group { label: job.label.to_string(), curves, reference: false });
        let (ps, pr, pn, pw) = job.paper.unwrap_or((f64::NAN, f64::NAN, 0, None));
        let fmt = |v: f64, d: usize| if v.is_nan() { "–".to_string() } else { format!("{v:.d$}") };
        let _ = writeln!(
            table,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            job.label,
            sums.len(),
            cell(mean_ci95(&get("success_rate")), 2),
            cell(mean_ci95(&get("episode_reward")), 1),
            get("total_steps").first().map_or("–".into(), |v| format!("{v:.0}")),
            cell(mean_ci95(&get("wall_s")), 0),
            cell(mean_ci95(&get("steps_per_s")), 0),
            fmt(ps, 2),
            fmt(pr, 2),
            if pn > 0 { pn.to_string() } else { "–".into() },
            pw.map_or("–".into(), |w| format!("{w:.0}")),
        );
    }
    groups.extend(refs.iter().map(|g| Group { label: g.label.clone(), curves: g.curves.clone(), reference: true }));
    let figs = figures(&groups, &format!("{} ({})", a.env, a.preset));
    let names = write_figures(&a.out, "curves", &figs)?;
    let mut md = String::new();
    let _ = writeln!(md, "# crest-rl reproduce --preset {} on {}\n", a.preset, a.env);
    let _ = writeln!(
        md,
        "{} seed(s) per algorithm, {} run(s) at a time on this machine; this invocation took {elapsed:.0} s of wall time.\n",
        a.seeds, a.jobs
    );
    let _ = writeln!(
        md,
        "\"Final\" = mean over the last 100 finished episodes at the end of the run (the paper's definition); each cell is the mean over seeds ± the half-width of its 95% Student-t confidence interval (0 with one seed). Paper numbers are single runs (baselines.md).\n"
    );
    md.push_str(&table);
    let _ = writeln!(md, "\nLearning curves (mean over seeds, band = min–max over seeds; dashed = the paper's own logs, if given):\n");
    for n in names.iter().filter(|n| n.ends_with(".png")) {
        let _ = writeln!(md, "![{n}]({n})");
    }
    let _ = writeln!(md, "\nEvery run's directory is under `runs/`, its console output under `logs/`.");
    std::fs::write(a.out.join("results.md"), &md).map_err(|e| CliError::runtime(format!("cannot write results.md: {e}")))?;
    Ok(md)
}
