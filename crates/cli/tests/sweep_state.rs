//! A sweep guards its folder: one sweep at a time, a plan that matches its runs, finished
//! runs that are whole, and a grid whose points are distinct configurations.

mod common;

use common::*;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// One small Pendulum-v1 TD3 configuration, `seeds` seeds of `steps` steps each.
fn small(out: &Path, seeds: u32, steps: u32) -> Command {
    let mut c = bin();
    c.args(["sweep", "--algo", "td3", "--env", "Pendulum-v1", "--seeds", &seeds.to_string(), "--steps", &steps.to_string()]);
    for s in ["learning_starts=200", "hidden=[16,16]", "batch_size=32", "log_freq=200", "checkpoint_every=250"] {
        c.args(["--set", s]);
    }
    c.arg("--out").arg(out).stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::piped());
    c
}

fn exit2_line(o: &std::process::Output, needle: &str, what: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{what}: {err}");
    let last = err.lines().last().unwrap_or_default();
    assert!(last.starts_with("error: ") && last.contains(needle), "{what}: `{needle}` not in:\n{err}");
}

#[test]
fn two_spellings_of_one_grid_key_or_value_are_refused_before_anything_is_written() {
    let out = tmp("grid-alias");
    let o = out.to_str().unwrap();
    let base = ["sweep", "--algo", "td3", "--env", "Pendulum-v1", "--out", o];
    let cases: &[(&[&str], &str)] = &[
        (&["--grid", "gamma=0.9,0.8", "--grid", "td3.gamma=0.7"], "--grid gamma and --grid td3.gamma name one key (td3.gamma for td3)"),
        (&["--grid", "gamma=0.9,0.90"], "--grid gamma: `0.9` and `0.90` are one value"),
        (&["--grid", "loop.batch_size=64,32,6.4e1"], "`64` and `6.4e1` are one value"),
        (&["--grid", "env.g=9.8,9.80"], "are one value"),
        (&["--grid", "traffic_density=0.1,0.2"], "env keys take the `env.` prefix"),
    ];
    for (extra, needle) in cases {
        let r = bin().args(base).args(*extra).output().unwrap();
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(needle) && err.lines().count() == 1, "{extra:?}: {err}");
        assert!(!out.exists(), "{extra:?} wrote {o}");
    }
    // The same in a --file.
    let file = tmp("grid-alias.toml");
    std::fs::write(&file, "algos = [\"td3\"]\nenvs = [\"Pendulum-v1\"]\n[grid]\ngamma = [0.9, 0.8]\n\"td3.gamma\" = [0.7]\n").unwrap();
    let r = run(&["sweep", "--file", file.to_str().unwrap(), "--out", o]);
    exit2_line(&r, "name one key (td3.gamma for td3)", "--file");
    assert!(!out.exists());
    // Distinct values and keys still make a grid.
    let ok = run(&[
        "sweep",
        "--algo",
        "td3,ddpg",
        "--env",
        "Pendulum-v1",
        "--grid",
        "gamma=0.9,0.8",
        "--grid",
        "tau=0.01,0.02",
        "--out",
        o,
        "--backend",
        "slurm",
    ]);
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_file(file);
}

/// Waits until `path` names the PID of a live process.
fn wait_for_lock(path: &Path, pid: u32) {
    let t = Instant::now();
    while std::fs::read_to_string(path).ok().as_deref() != Some(&pid.to_string()) {
        assert!(t.elapsed() < Duration::from_secs(60), "{} never named PID {pid}", path.display());
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_second_sweep_on_a_folder_in_use_is_refused_and_the_first_finishes() {
    let out = tmp("locked");
    let first = small(&out, 2, 4000).spawn().unwrap();
    wait_for_lock(&out.join(".lock"), first.id());
    let resumed = run(&["sweep", "--resume", out.to_str().unwrap()]);
    exit2_line(&resumed, &format!("in use by PID {}", first.id()), "--resume of a running sweep");
    let again = small(&out, 2, 4000).output().unwrap();
    exit2_line(&again, &format!("in use by PID {}", first.id()), "the same sweep again");
    let report = run(&["sweep", "--resume", out.to_str().unwrap(), "--report-only"]);
    assert_eq!(report.status.code(), Some(2), "a report while runs are written: {}", String::from_utf8_lossy(&report.stderr));
    let done = first.wait_with_output().unwrap();
    assert!(done.status.success(), "{}", String::from_utf8_lossy(&done.stderr));
    assert_eq!(entries(&out.join("runs")), ["td3-seed0", "td3-seed1"]);
    // Two sweeps started at once on a new folder: one runs, the other is refused.
    let fresh = tmp("locked-race");
    let (a, b) = (small(&fresh, 1, 600).spawn().unwrap(), small(&fresh, 1, 600).spawn().unwrap());
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    let codes = [a.status.code(), b.status.code()];
    assert!(codes.contains(&Some(0)), "{codes:?}");
    for o in [&a, &b].into_iter().filter(|o| o.status.code() != Some(0)) {
        exit2_line(o, "in use by PID", "the loser of the race");
    }
    assert_eq!(entries(&fresh.join("runs")), ["td3-seed0"]);
    let _ = std::fs::remove_dir_all(out);
    let _ = std::fs::remove_dir_all(fresh);
}

#[test]
fn a_resume_after_sweep_toml_was_edited_is_refused_naming_what_changed() {
    let out = tmp("edited-plan");
    let o = small(&out, 1, 600).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let toml_path = out.join("sweep.toml");
    let plan = read(&toml_path);
    let edits = [
        ("steps = 600", "steps = 700", "run.steps (600 → 700)"),
        ("\"Pendulum-v1\"", "\"MountainCarContinuous-v0\"", "run.env (\"Pendulum-v1\" → \"MountainCarContinuous-v0\")"),
        ("\"hidden=[16,16]\"", "\"hidden=[16,17]\"", "td3.hidden"),
    ];
    for (from, to, needle) in edits {
        assert!(plan.contains(from), "sweep.toml lacks `{from}`:\n{plan}");
        std::fs::write(&toml_path, plan.replace(from, to)).unwrap();
        for extra in [&[][..], &["--report-only"][..]] {
            let r = bin().args(["sweep", "--resume", out.to_str().unwrap()]).args(extra).output().unwrap();
            exit2_line(&r, needle, &format!("{to} {extra:?}"));
        }
    }
    std::fs::write(&toml_path, &plan).unwrap();
    let r = run(&["sweep", "--resume", out.to_str().unwrap(), "--report-only"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn a_finished_run_without_a_readable_summary_is_refused_not_retrained() {
    let out = tmp("damaged");
    let o = small(&out, 2, 600).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary = out.join("runs/td3-seed0/summary.json");
    let text = read(&summary);
    std::fs::write(&summary, "{ garbage").unwrap();
    for extra in [&[][..], &["--report-only"][..]] {
        let r = bin().args(["sweep", "--resume", out.to_str().unwrap()]).args(extra).output().unwrap();
        exit2_line(&r, "the finished run is damaged: remove", &format!("garbage summary {extra:?}"));
    }
    std::fs::remove_file(&summary).unwrap();
    let r = run(&["sweep", "--resume", out.to_str().unwrap()]);
    exit2_line(&r, "the finished run is damaged", "no summary");
    let t = run(&["sweep", "--task", "0", out.to_str().unwrap()]);
    exit2_line(&t, "has no summary.json", "--task of a damaged run");
    assert!(entries(&out.join("work")).iter().all(|e| e.ends_with(".lock")), "{:?}", entries(&out.join("work")));
    std::fs::write(&summary, text).unwrap();
    let r = run(&["sweep", "--resume", out.to_str().unwrap()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(String::from_utf8_lossy(&r.stderr).contains("0 runs to do"));
    let _ = std::fs::remove_dir_all(out);
}

/// Issue 23: the committed study regenerates its `stats.json` byte for byte with `--report-only`,
/// although its runs' configs were written before `crest_traffic_routing` and
/// `crest_ego_contacts` existed: a key a run's config lacks is not an edit of `sweep.toml`.
#[test]
fn the_committed_study_report_regenerates_byte_for_byte() {
    fn copy(from: &Path, to: &Path) {
        std::fs::create_dir_all(to).unwrap();
        for e in std::fs::read_dir(from).unwrap() {
            let e = e.unwrap();
            let name = e.file_name().to_string_lossy().into_owned();
            // Local checkpoints and TensorBoard files are not committed and not read.
            if name == "checkpoints" || name.starts_with("events.out") {
                continue;
            }
            if e.file_type().unwrap().is_dir() {
                copy(&e.path(), &to.join(&name));
            } else {
                std::fs::copy(e.path(), to.join(&name)).unwrap();
            }
        }
    }
    let study = root().join("docs/study");
    let out = tmp("study-report");
    copy(&study, &out);
    let o = run(&["reproduce", "--preset", "study", "--report-only", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(read(&out.join("stats.json")) == read(&study.join("stats.json")), "stats.json changed");
    let _ = std::fs::remove_dir_all(out);
}
