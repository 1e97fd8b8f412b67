//! The chaos test of sweeps (issue 27): a 6-run local sweep is SIGKILLed at 20 moments drawn
//! from a seeded generator (the sweep process, one of its runs, or both) and resumed after
//! each; it ends with every `episodes.csv` byte-identical to an uninterrupted sweep's and
//! nothing left in `work/` but lock files.

mod common;

use common::*;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// SplitMix64: the test's own seeded generator (no global RNG).
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

/// Six TD3 runs on Pendulum-v1 (two values of tau × seeds 0–2), 10,000 steps each, resume
/// checkpoints every 500 steps.
fn sweep(out: &Path, resume: bool) -> Command {
    let mut c = bin();
    if resume {
        c.args(["sweep", "--resume", out.to_str().unwrap(), "--jobs", "2"]);
    } else {
        c.args(["sweep", "--algo", "td3", "--env", "Pendulum-v1", "--seeds", "3", "--steps", "10000", "--grid", "tau=0.005,0.02"]);
        for s in ["learning_starts=200", "hidden=[32,32]", "batch_size=32", "log_freq=500", "checkpoint_every=500"] {
            c.args(["--set", s]);
        }
        c.args(["--jobs", "2", "--out", out.to_str().unwrap()]);
    }
    c.stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::null());
    c
}

const RUNS: [&str; 6] =
    ["td3-tau=0.005-seed0", "td3-tau=0.005-seed1", "td3-tau=0.005-seed2", "td3-tau=0.02-seed0", "td3-tau=0.02-seed1", "td3-tau=0.02-seed2"];

/// The live children of `pid` (its `train` runs), from /proc.
fn children(pid: u32) -> Vec<u32> {
    let mut v = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(p) = e.file_name().to_string_lossy().parse::<u32>() else { continue };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{p}/stat")) else { continue };
        let fields: Vec<&str> = stat.rsplit_once(')').map_or("", |(_, rest)| rest).split_whitespace().collect();
        if fields.first() != Some(&"Z") && fields.get(1).and_then(|pp| pp.parse::<u32>().ok()) == Some(pid) {
            v.push(p);
        }
    }
    v.sort();
    v
}

fn kill(pid: u32) {
    // SAFETY: SIGKILL to a PID this test started (the sweep) or found as its child.
    unsafe { libc::kill(pid as libc::pid_t, libc::SIGKILL) };
}

#[test]
fn a_sweep_killed_at_twenty_moments_and_resumed_equals_an_uninterrupted_one() {
    let dir = tmp("chaos");
    let calm = dir.join("calm");
    let t = Instant::now();
    let o = sweep(&calm, false).status().unwrap();
    assert!(o.success());
    // Kill moments scale with this machine's speed: each 0.5–4% of the calm sweep's time after
    // the last, so twenty of them fall inside the sweep however fast the CPU.
    let calm_ms = t.elapsed().as_millis() as u64;

    let out = dir.join("chaos");
    let mut rng = SplitMix(27);
    let (mut kills, mut of_sweep, mut of_run, mut of_both, mut starts) = (0, 0, 0, 0, 0);
    let started = Instant::now();
    let mut live: Option<Child> = None;
    while kills < 20 {
        assert!(started.elapsed() < Duration::from_secs(600), "the chaos loop ran 10 minutes ({kills} kills)");
        let child = live.get_or_insert_with(|| {
            starts += 1;
            sweep(&out, out.join("sweep.toml").is_file()).spawn().unwrap()
        });
        let (wait, target) = (Duration::from_millis((calm_ms * (5 + rng.below(35)) / 1000).max(20)), rng.below(3));
        let t = Instant::now();
        let mut ended = false;
        while t.elapsed() < wait && !ended {
            ended = child.try_wait().unwrap().is_some();
            std::thread::sleep(Duration::from_millis(5));
        }
        if ended {
            live = None;
            if entries(&out.join("runs")).len() == RUNS.len() {
                break;
            }
            continue;
        }
        let runs = children(child.id());
        let sweep_pid = child.id();
        match (target, runs.as_slice()) {
            // A run alone: the sweep goes on with its other runs (and reports this one failed).
            (1, [_, ..]) => {
                kill(runs[rng.below(runs.len() as u64) as usize]);
                of_run += 1;
            }
            (2, [_, ..]) => {
                kill(runs[rng.below(runs.len() as u64) as usize]);
                kill(sweep_pid);
                of_both += 1;
            }
            _ => {
                kill(sweep_pid);
                of_sweep += 1;
            }
        }
        kills += 1;
        if target != 1 || runs.is_empty() {
            let _ = child.wait();
            live = None;
            // A killed sweep's runs die with it (PR_SET_PDEATHSIG); wait until they are gone,
            // so the next start never finds a run directory still locked.
            let t = Instant::now();
            while !children(sweep_pid).is_empty() && t.elapsed() < Duration::from_secs(10) {
                std::thread::sleep(Duration::from_millis(10));
            }
        }
    }
    if let Some(mut child) = live {
        let _ = child.wait();
    }
    // Then to the end, uninterrupted (a run killed on its own failed its sweep: rerun).
    let mut tries = 0;
    while entries(&out.join("runs")).len() < RUNS.len() {
        tries += 1;
        assert!(tries <= 3, "the sweep did not finish after the kills");
        let _ = sweep(&out, out.join("sweep.toml").is_file()).status().unwrap();
    }
    eprintln!(
        "chaos: {kills} kills (the sweep {of_sweep}, a run {of_run}, both {of_both}) over {starts} starts in {:.1} s (calm sweep {:.1} s)",
        started.elapsed().as_secs_f64(),
        calm_ms as f64 / 1e3
    );
    assert!(kills >= 20, "only {kills} kills before the sweep finished: the runs are too short for this test");
    assert_eq!(entries(&out.join("runs")), RUNS);
    for r in RUNS {
        assert_eq!(read(&calm.join("runs").join(r).join("episodes.csv")), read(&out.join("runs").join(r).join("episodes.csv")), "{r}");
        assert_eq!(
            read(&calm.join("runs").join(r).join("progress.csv")).lines().count(),
            read(&out.join("runs").join(r).join("progress.csv")).lines().count(),
            "{r}"
        );
    }
    let left: Vec<String> = entries(&out.join("work")).into_iter().filter(|e| !e.ends_with(".lock")).collect();
    assert!(left.is_empty(), "left in work/: {left:?}");
    let _ = std::fs::remove_dir_all(dir);
}
