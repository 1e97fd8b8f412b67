//! `crest-rl sweep --backend slurm` with the real `sbatch`, on a throwaway one-node Slurm cluster on
//! loopback (its own munged, slurmctld and slurmd, started and stopped by this test through
//! `python/testing/slurm_cluster.py`, by the PIDs it started, never by name): the job array's runs
//! equal the local backend's byte for byte, and an array task cancelled mid-run with `scancel`
//! resumes when the same script is submitted again, ending byte-identical too.
//!
//! Needs Debian's slurm-wlm and munge (`scripts/setup-slurm` installs them) and root, as slurmd
//! does; without them this test fails, it never skips.

mod common;

use common::*;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

const TOOLS: [&str; 8] = ["munged", "slurmctld", "slurmd", "sbatch", "squeue", "scancel", "scontrol", "sinfo"];

/// A Slurm or MUNGE executable on PATH or in /usr/sbin (Debian puts the daemons there).
fn tool(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path).chain(["/usr/sbin", "/sbin"].map(PathBuf::from)).map(|d| d.join(name)).find(|p| p.is_file())
}

fn require_slurm() {
    let missing: Vec<&str> = TOOLS.into_iter().filter(|t| tool(t).is_none()).collect();
    assert!(
        missing.is_empty(),
        "{} not found: run scripts/setup-slurm first (it installs Debian's slurm-wlm and munge)",
        missing.join(", ")
    );
}

/// The test's cluster; dropping it stops every process of it (the daemons by the PIDs it started,
/// and the jobs' processes), nothing else.
struct Cluster {
    pidfile: PathBuf,
    handle: Value,
}

impl Cluster {
    fn start(dir: &Path) -> Cluster {
        std::fs::create_dir_all(dir).unwrap();
        let pidfile = dir.join("cluster.json");
        let o = Command::new(venv_python())
            .arg(root().join("python/testing/slurm_cluster.py"))
            .args(["start", "--dir"])
            .arg(dir.join("c"))
            .arg("--pidfile")
            .arg(&pidfile)
            .output()
            .unwrap();
        assert!(o.status.success(), "slurm_cluster.py start: {}", String::from_utf8_lossy(&o.stderr));
        let handle: Value = serde_json::from_slice(o.stdout.split(|&b| b == b'\n').find(|l| l.starts_with(b"{")).unwrap()).unwrap();
        Cluster { pidfile, handle }
    }

    /// A Slurm client command with the cluster's environment (SLURM_CONF).
    fn client(&self, name: &str) -> Command {
        let mut c = Command::new(tool(name).unwrap());
        for (k, v) in self.handle["env"].as_object().unwrap() {
            c.env(k, v.as_str().unwrap());
        }
        c
    }

    fn pids(&self) -> Vec<i64> {
        self.handle["pids"].as_object().unwrap().values().map(|v| v.as_i64().unwrap()).collect()
    }

    fn stop(&self, grace: &str) -> Output {
        Command::new(venv_python())
            .arg(root().join("python/testing/slurm_cluster.py"))
            .args(["stop", "--grace", grace, "--pidfile"])
            .arg(&self.pidfile)
            .output()
            .unwrap()
    }

    fn log_tail(&self) -> String {
        let log = self.handle["logs"]["slurmctld_log"].as_str().unwrap();
        let text = std::fs::read_to_string(log).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        lines[lines.len().saturating_sub(20)..].join("\n")
    }

    /// `sbatch --parsable SCRIPT`: the job id.
    fn submit(&self, script: &Path) -> String {
        let o = self.client("sbatch").arg("--parsable").arg(script).output().unwrap();
        assert!(o.status.success(), "sbatch: {}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).trim().split(';').next().unwrap().to_string()
    }

    /// Waits until no task of job `id` is pending, running or completing.
    fn wait_done(&self, id: &str, limit: Duration) {
        let deadline = Instant::now() + limit;
        loop {
            let o = self.client("squeue").args(["-h", "-o", "%i %T", "-j", id]).output().unwrap();
            let (out, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
            assert!(o.status.success() || err.contains("Invalid job id"), "squeue: {err}");
            if out.trim().is_empty() {
                return;
            }
            assert!(Instant::now() < deadline, "job {id} still queued after {limit:?}:\n{out}\nslurmctld.log:\n{}", self.log_tail());
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    /// (array task id, JobState, ExitCode) of every task of job `id`, from `scontrol show job`.
    fn tasks(&self, id: &str) -> Vec<(String, String, String)> {
        let o = self.client("scontrol").args(["show", "job", "-o", id]).output().unwrap();
        assert!(o.status.success(), "scontrol: {}", String::from_utf8_lossy(&o.stderr));
        let field = |line: &str, key: &str| {
            line.split_whitespace().find_map(|f| f.strip_prefix(key).and_then(|v| v.strip_prefix('='))).unwrap_or_default().to_string()
        };
        let mut v: Vec<_> = String::from_utf8_lossy(&o.stdout)
            .lines()
            .filter(|l| !l.trim().is_empty())
            .map(|l| (field(l, "ArrayTaskId"), field(l, "JobState"), field(l, "ExitCode")))
            .collect();
        v.sort();
        v
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        if self.pidfile.exists() {
            let _ = self.stop("5");
        }
    }
}

/// Live (not zombie) process `pid`?
fn alive(pid: i64) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .is_ok_and(|s| s.rsplit_once(')').is_some_and(|(_, rest)| !rest.trim_start().starts_with('Z')))
}

/// TD3 and DDPG on Pendulum-v1, seeds 0 and 1, tiny nets; 30,000 steps, so that a run lasts a few
/// seconds and is cancelled well before its end (its first resume checkpoint comes at step 1,000).
fn sweep(out: &Path, extra: &[&str]) -> Command {
    let mut c = bin();
    c.args(["sweep", "--algo", "td3,ddpg", "--env", "Pendulum-v1", "--seeds", "2", "--steps", "30000"]);
    for s in ["learning_starts=200", "hidden=[16,16]", "batch_size=32", "log_freq=1000", "checkpoint_every=1000"] {
        c.args(["--set", s]);
    }
    c.arg("--out").arg(out).args(extra);
    c
}

const RUNS: [&str; 4] = ["ddpg-seed0", "ddpg-seed1", "td3-seed0", "td3-seed1"];
/// Task order is group-major, then seed: array index 0 is td3 (the first --algo) seed 0.
const TASK0: &str = "td3-seed0";

fn assert_same_runs(local: &Path, other: &Path) {
    assert_eq!(entries(&other.join("runs")), RUNS, "{}", other.display());
    for r in RUNS {
        assert!(other.join("runs").join(r).join("summary.json").is_file(), "{r} finished whole");
        assert_eq!(read(&local.join("runs").join(r).join("episodes.csv")), read(&other.join("runs").join(r).join("episodes.csv")), "{r}");
    }
}

fn ok(o: &Output, what: &str) {
    assert!(o.status.success(), "{what}: {}\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
}

#[test]
fn sbatch_arrays_equal_the_local_sweep_and_a_cancelled_task_resumes_on_resubmit() {
    require_slurm();
    let dir = tmp("slurm");
    let limit = Duration::from_secs(180);
    let local = dir.join("local");
    let t = Instant::now();
    ok(&sweep(&local, &["--jobs", "2"]).output().unwrap(), "local sweep");
    let local_s = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let cluster = Cluster::start(&dir.join("cluster"));
    let start_s = t.elapsed().as_secs_f64();

    // The whole array, submitted as docs/sweeps.md says.
    let out = dir.join("array");
    ok(&sweep(&out, &["--backend", "slurm"]).output().unwrap(), "sweep --backend slurm");
    assert!(entries(&out.join("runs")).is_empty(), "the slurm backend starts nothing");
    let t = Instant::now();
    let id = cluster.submit(&out.join("sweep.sbatch"));
    cluster.wait_done(&id, limit);
    let array_s = t.elapsed().as_secs_f64();
    let done: Vec<_> = (0..4).map(|k| (k.to_string(), "COMPLETED".to_string(), "0:0".to_string())).collect();
    assert_eq!(cluster.tasks(&id), done, "job {id}");
    assert_same_runs(&local, &out);
    ok(&run(&["sweep", "--resume", out.to_str().unwrap(), "--report-only"]), "report");
    assert_eq!(read(&local.join("stats.json")), read(&out.join("stats.json")));
    assert!(read(&out.join("logs").join(format!("slurm-{id}_0.out"))).contains(&format!("{TASK0}: finished")));

    // Task 0 cancelled with scancel once its run has written a resume checkpoint, then the same
    // script submitted again: finished runs are skipped, the cancelled one resumes.
    let out = dir.join("cancel");
    ok(&sweep(&out, &["--backend", "slurm"]).output().unwrap(), "sweep --backend slurm");
    let t = Instant::now();
    let id = cluster.submit(&out.join("sweep.sbatch"));
    let ckpts = out.join("work").join(TASK0).join("checkpoints");
    let deadline = Instant::now() + limit;
    while !entries(&ckpts).iter().any(|n| n.starts_with("step_") && n.ends_with(".safetensors")) {
        assert!(Instant::now() < deadline, "task 0 never wrote a checkpoint:\n{}", cluster.log_tail());
        assert!(!out.join("runs").join(TASK0).exists(), "task 0 finished before it could be cancelled; lengthen it");
        std::thread::sleep(Duration::from_millis(10));
    }
    ok(&cluster.client("scancel").arg(format!("{id}_0")).output().unwrap(), "scancel");
    cluster.wait_done(&id, limit);
    let cancel_s = t.elapsed().as_secs_f64();
    let tasks = cluster.tasks(&id);
    assert_eq!(tasks[0].0, "0");
    assert_eq!(tasks[0].1, "CANCELLED", "{tasks:?}");
    assert!(tasks[1..].iter().all(|(_, s, e)| s == "COMPLETED" && e == "0:0"), "{tasks:?}");
    assert!(!out.join("runs").join(TASK0).exists(), "task 0 was cancelled before it finished; lengthen it");
    assert!(read(&out.join("logs").join(format!("slurm-{id}_0.out"))).contains("CANCELLED"));
    let t = Instant::now();
    let again = cluster.submit(&out.join("sweep.sbatch"));
    cluster.wait_done(&again, limit);
    let resubmit_s = t.elapsed().as_secs_f64();
    assert_eq!(cluster.tasks(&again), done, "job {again}");
    assert!(read(&out.join("logs").join(format!("{TASK0}.log"))).contains("resuming"));
    assert!(read(&out.join("logs").join(format!("slurm-{again}_0.out"))).contains(&format!("{TASK0}: resumed from step")));
    for k in 1..4 {
        assert!(read(&out.join("logs").join(format!("slurm-{again}_{k}.out"))).contains("already finished"), "task {k} skipped");
    }
    assert_same_runs(&local, &out);

    // Every daemon this test started is gone.
    let pids = cluster.pids();
    let t = Instant::now();
    let stopped = cluster.stop("5");
    ok(&stopped, "slurm_cluster.py stop");
    let stop_s = t.elapsed().as_secs_f64();
    let _ = std::fs::remove_file(&cluster.pidfile);
    for pid in pids {
        assert!(!alive(pid), "daemon {pid} outlived stop");
    }
    eprintln!(
        "local (2 jobs) {local_s:.1} s; cluster up in {start_s:.1} s; array {array_s:.1} s; with task 0 cancelled {cancel_s:.1} s, \
         resubmitted {resubmit_s:.1} s; stop {stop_s:.1} s"
    );
    let _ = std::fs::remove_dir_all(dir);
}
