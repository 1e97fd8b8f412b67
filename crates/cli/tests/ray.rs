//! `crest-rl sweep --backend ray` on a real two-node Ray cluster on loopback, started and stopped
//! by this test through `python/testing/ray_cluster.py` (each node in its own process group, stopped by
//! that group, never by name): the same runs as the local backend, byte for byte, in both storage
//! modes, and a sweep whose second node is killed mid-run still finishes every run.

mod common;

use common::*;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

/// One node of the test's cluster; dropping it stops the node (its process group only).
struct Node {
    pidfile: PathBuf,
    handle: Value,
}

impl Node {
    fn start(args: &[&str], pidfile: PathBuf) -> Node {
        let o = Command::new(venv_python())
            .arg(root().join("python/testing/ray_cluster.py"))
            .args(args)
            .arg("--pidfile")
            .arg(&pidfile)
            .output()
            .unwrap();
        assert!(o.status.success(), "ray_cluster.py {args:?}: {}", String::from_utf8_lossy(&o.stderr));
        let handle: Value = serde_json::from_slice(o.stdout.split(|&b| b == b'\n').find(|l| l.starts_with(b"{")).unwrap()).unwrap();
        Node { pidfile, handle }
    }

    /// Stops the node; `grace` 0 = SIGKILL at once, as a crashed machine.
    fn stop(&self, grace: &str) -> Output {
        Command::new(venv_python())
            .arg(root().join("python/testing/ray_cluster.py"))
            .args(["stop", "--grace", grace, "--pidfile"])
            .arg(&self.pidfile)
            .output()
            .unwrap()
    }
}

impl Drop for Node {
    fn drop(&mut self) {
        if self.pidfile.exists() {
            let _ = self.stop("5");
        }
    }
}

/// A head (1 CPU) and a second node (1 CPU) joining it, on 127.0.0.0/8 only.
fn cluster(dir: &Path) -> (Node, Node) {
    std::fs::create_dir_all(dir).unwrap();
    let head = Node::start(&["head", "--num-cpus", "1"], dir.join("head.json"));
    let address = head.handle["address"].as_str().unwrap().to_string();
    let token = head.handle["token_path"].as_str().unwrap().to_string();
    let worker = Node::start(&["worker", "--address", &address, "--num-cpus", "1", "--token-path", &token], dir.join("worker.json"));
    (head, worker)
}

/// The issue's 4-run sweep: TD3 and DDPG on Pendulum-v1, seeds 0 and 1, 1,500 steps.
fn sweep(out: &Path, extra: &[&str], env: &Value) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_crest-rl"));
    c.args(["sweep", "--algo", "td3,ddpg", "--env", "Pendulum-v1", "--seeds", "2", "--steps", "1500"]);
    for s in ["learning_starts=500", "hidden=[64,64]", "checkpoint_every=500", "log_freq=250"] {
        c.args(["--set", s]);
    }
    c.arg("--out").arg(out).args(extra);
    if let Some(vars) = env.as_object() {
        for (k, v) in vars {
            c.env(k, v.as_str().unwrap_or_default());
        }
    }
    c
}

const RUNS: [&str; 4] = ["ddpg-seed0", "ddpg-seed1", "td3-seed0", "td3-seed1"];

fn assert_same_runs(local: &Path, other: &Path) {
    assert_eq!(entries(&other.join("runs")), RUNS, "{}", other.display());
    for r in RUNS {
        assert!(other.join("runs").join(r).join("summary.json").is_file(), "{r} finished whole");
        assert_eq!(read(&local.join("runs").join(r).join("episodes.csv")), read(&other.join("runs").join(r).join("episodes.csv")), "{r}");
    }
    // Only lock files may remain in work/: no run directory is left behind.
    assert!(
        entries(&other.join("work")).iter().all(|n| n.ends_with(".lock") || n.ends_with(".json")),
        "{:?}",
        entries(&other.join("work"))
    );
}

#[test]
fn ray_sweeps_equal_local_ones_and_survive_a_killed_node() {
    let dir = tmp("cluster");
    let local = dir.join("local");
    let t = Instant::now();
    let o = sweep(&local, &["--jobs", "2"], &Value::Null).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let local_s = t.elapsed().as_secs_f64();

    let (head, worker) = cluster(&dir.join("nodes"));
    let address = head.handle["address"].as_str().unwrap().to_string();
    let env = head.handle["env"].clone();
    let mut times = Vec::new();
    for storage in ["shared", "archive"] {
        let out = dir.join(storage);
        let t = Instant::now();
        let o = sweep(&out, &["--backend", "ray", "--ray-address", &address, "--ray-storage", storage], &env).output().unwrap();
        assert!(o.status.success(), "{storage}: {}\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
        times.push((storage, t.elapsed().as_secs_f64()));
        assert_same_runs(&local, &out);
        assert!(read(&out.join("results.md")).contains("probability of improvement"));
    }

    // Fault: kill the second node (SIGKILL to its process group) while both nodes train.
    let out = dir.join("fault");
    let t = Instant::now();
    let mut child = sweep(&out, &["--backend", "ray", "--ray-address", &address], &env)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let busy = || entries(&out.join("work")).iter().filter(|n| RUNS.contains(&n.as_str())).count() >= 2;
    let deadline = Instant::now() + Duration::from_secs(120);
    while !busy() {
        assert!(child.try_wait().unwrap().is_none(), "the sweep ended before both nodes were busy");
        assert!(Instant::now() < deadline, "the nodes never both started a run");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(500));
    let killed = worker.stop("0");
    assert!(killed.status.success(), "{}", String::from_utf8_lossy(&killed.stderr));
    let _ = std::fs::remove_file(&worker.pidfile);
    let o = child.wait_with_output().unwrap();
    let fault_s = t.elapsed().as_secs_f64();
    assert!(o.status.success(), "{}\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert_same_runs(&local, &out);
    eprintln!(
        "local (2 jobs) {local_s:.1} s; ray {}; with a node killed {fault_s:.1} s",
        times.iter().map(|(s, t)| format!("{s} {t:.1} s")).collect::<Vec<_>>().join(", ")
    );
    let stopped = head.stop("5");
    assert!(stopped.status.success(), "{}", String::from_utf8_lossy(&stopped.stderr));
    let _ = std::fs::remove_file(&head.pidfile);
    let _ = std::fs::remove_dir_all(dir);
}

/// The `sh` block of docs/sweeps.md that sets up a Ray cluster.
fn documented_ray_commands() -> Vec<String> {
    let doc = read(&root().join("docs/sweeps.md"));
    let block = doc.split("```sh\n").find(|b| b.contains("--backend ray")).expect("docs/sweeps.md has the Ray block");
    block.split("```").next().unwrap().lines().map(|l| l.split('#').next().unwrap().trim().to_string()).filter(|l| !l.is_empty()).collect()
}

/// docs/sweeps.md's Ray commands as written: the token made by `ray get-auth-token --generate`
/// (in a throwaway HOME, so ~/.ray/auth_token is the test's own), a head that reads it from
/// there, and a sweep whose driver reads it from there too (no RAY_AUTH_TOKEN_PATH anywhere).
/// Then a run that fails on Ray: the sweep names it with the reason, and its log keeps its
/// output and the error.
#[test]
fn the_documented_ray_commands_run_a_sweep_and_a_failed_run_says_why() {
    let cmds = documented_ray_commands();
    assert_eq!(cmds[0], "ray get-auth-token --generate > /dev/null", "{cmds:?}");
    assert!(cmds[1].starts_with("ray start --head --port 6379"), "{cmds:?}");
    let dir = tmp("documented");
    let home = dir.join("home");
    std::fs::create_dir_all(&home).unwrap();
    let ray = venv_python().with_file_name("ray");
    let generated =
        Command::new(&ray).args(["get-auth-token", "--generate"]).env("HOME", &home).env_remove("RAY_AUTH_TOKEN_PATH").output().unwrap();
    assert!(generated.status.success(), "{}", String::from_utf8_lossy(&generated.stderr));
    assert_eq!(std::fs::read(home.join(".ray/auth_token")).unwrap().len(), 64, "a token in HOME/.ray/auth_token");

    // The head, as `ray start --head --port P` on loopback (ray_cluster.py adds only what keeps it there).
    std::fs::create_dir_all(dir.join("nodes")).unwrap();
    let pidfile = dir.join("nodes/head.json");
    let o = Command::new(venv_python())
        .arg(root().join("python/testing/ray_cluster.py"))
        .args(["head", "--num-cpus", "1", "--home-token", "--pidfile"])
        .arg(&pidfile)
        .env("HOME", &home)
        .env_remove("RAY_AUTH_TOKEN_PATH")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let handle: Value = serde_json::from_slice(o.stdout.split(|&b| b == b'\n').find(|l| l.starts_with(b"{")).unwrap()).unwrap();
    let head = Node { pidfile, handle };
    assert!(head.handle["env"].get("RAY_AUTH_TOKEN_PATH").is_none());
    let address = head.handle["address"].as_str().unwrap().to_string();
    let env = head.handle["env"].clone();

    let out = dir.join("sweep");
    let o = sweep(&out, &["--backend", "ray", "--ray-address", &address], &env)
        .env("HOME", &home)
        .env_remove("RAY_AUTH_TOKEN_PATH")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert_eq!(entries(&out.join("runs")), RUNS);

    // A run that fails once it starts (a bridged env id is checked when the run opens it).
    let bad = dir.join("bad");
    let mut c = Command::new(env!("CARGO_BIN_EXE_crest-rl"));
    c.args(["sweep", "--algo", "td3", "--env", "gym:NoSuchEnv-v9", "--seeds", "1", "--steps", "300", "--backend", "ray"]);
    c.args(["--ray-address", &address, "--ray-max-retries", "0", "--out"]).arg(&bad).env("HOME", &home).env_remove("RAY_AUTH_TOKEN_PATH");
    for (k, v) in env.as_object().unwrap() {
        c.env(k, v.as_str().unwrap());
    }
    let o = c.output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let last = err.lines().last().unwrap();
    assert!(last.starts_with("error: 1 runs failed: td3-seed0 (exit status 1 on node ") && last.contains("logs/td3-seed0.log"), "{err}");
    let log = read(&bad.join("logs/td3-seed0.log"));
    assert!(log.contains("NoSuchEnv") && log.contains("=== ray_sweep: failed: exit status 1"), "{log}");
    drop(head);

    // No cluster at all: every run's log says why nothing started.
    let none = dir.join("none");
    let o = sweep(&none, &["--backend", "ray", "--ray-address", "127.0.0.1:9"], &Value::Null).env("HOME", &home).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.lines().last().unwrap().contains("td3-seed0 (cannot connect to Ray at 127.0.0.1:9"), "{err}");
    assert!(read(&none.join("logs/ddpg-seed1.log")).contains("not started: cannot connect to Ray"));
    let _ = std::fs::remove_dir_all(dir);
}
