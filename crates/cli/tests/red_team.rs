//! The second red-team round (issue 27): inputs that read forever, outputs left half-written
//! on a full disk, resume checkpoints that lie about their step, and messages that did not
//! say what to do. Each case failed before its fix.

mod common;

use common::*;
use std::path::{Path, PathBuf};
use std::process::Output;

/// A tiny Pendulum TD3 run with resume checkpoints every 250 steps, trained to 600 steps.
fn small_run(dir: &Path) -> PathBuf {
    let o = run(&[
        "train",
        "--algo",
        "td3",
        "--env",
        "Pendulum-v1",
        "--steps",
        "600",
        "--set",
        "learning_starts=200",
        "--set",
        "hidden=[16,16]",
        "--set",
        "checkpoint_every=250",
        "--set",
        "log_freq=100",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    dir.to_path_buf()
}

fn assert_exit2(o: &Output, needle: &str, what: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{what}: {err}");
    assert!(err.contains(needle) && err.trim().lines().count() == 1, "{what}: `{needle}` not in one line:\n{err}");
}

/// `crest-rl args…` under `ulimit -f blocks` (SIGXFSZ ignored, so a write past the limit
/// fails with EFBIG, as on a full disk).
fn with_file_limit(blocks: u32, args: &[&str]) -> Output {
    let exe = env!("CARGO_BIN_EXE_crest-rl");
    let quoted: Vec<String> = args.iter().map(|a| format!("'{}'", a.replace('\'', r"'\''"))).collect();
    std::process::Command::new("bash")
        .arg("-c")
        .arg(format!("trap '' XFSZ; ulimit -f {blocks}; exec '{exe}' {}", quoted.join(" ")))
        .output()
        .unwrap()
}

#[test]
fn devices_fifos_and_directories_are_refused_before_anything_is_read() {
    let d = tmp("devzero");
    let run_dir = small_run(&d.join("run"));
    std::fs::create_dir_all(d.join("fifo-dir")).unwrap();
    let fifo = d.join("fifo-dir/pipe");
    assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    // The newest resume checkpoint becomes a symlink to /dev/zero.
    let ckpts = run_dir.join("checkpoints");
    let latest = ckpts.join("step_500.safetensors");
    assert!(latest.is_file(), "{:?}", entries(&ckpts));
    let resume_dir = d.join("resume");
    std::fs::create_dir_all(&resume_dir).unwrap();
    for f in ["config.toml", "progress.csv", "episodes.csv", "eval.csv"] {
        std::fs::copy(run_dir.join(f), resume_dir.join(f)).unwrap();
    }
    std::fs::create_dir_all(resume_dir.join("checkpoints")).unwrap();
    std::os::unix::fs::symlink("/dev/zero", resume_dir.join("checkpoints/step_500.safetensors")).unwrap();
    let r = run_dir.to_str().unwrap();
    let fifo_s = fifo.to_str().unwrap();
    let out = |n: &str| d.join(n).to_str().unwrap().to_string();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (vec!["train".into(), "--resume".into(), resume_dir.to_str().unwrap().into()], "not a regular file"),
        (vec!["eval".into(), "--run".into(), r.into(), "--checkpoint".into(), "/dev/zero".into()], "not a regular file"),
        (vec!["eval".into(), "--run".into(), r.into(), "--checkpoint".into(), fifo_s.into()], "not a regular file"),
        (
            ["train", "--algo", "td3", "--env", "Pendulum-v1", "--steps", "300", "--load", "/dev/zero", "--out", &out("load")]
                .map(String::from)
                .to_vec(),
            "not a regular file",
        ),
        (
            ["trace", "--env", "MetaDrive-Tut-Easy-v0", "--seed", "1000", "--actions", "/dev/zero", "--out", &out("t.csv")]
                .map(String::from)
                .to_vec(),
            "not a regular file",
        ),
        (["plot", "/dev/zero", "--out", &out("plot")].map(String::from).to_vec(), "not a regular file"),
        (["plot", fifo_s, "--out", &out("plot")].map(String::from).to_vec(), "not a regular file"),
        (["train", "--config", "/dev/zero", "--out", &out("cfg")].map(String::from).to_vec(), "not a regular file"),
        (["sweep", "--file", "/dev/zero", "--out", &out("sw")].map(String::from).to_vec(), "not a regular file"),
        (["sweep", "--file", d.to_str().unwrap(), "--out", &out("sw")].map(String::from).to_vec(), "is a directory"),
    ];
    for (args, needle) in cases {
        let t = std::time::Instant::now();
        let o = bin().args(&args).output().unwrap();
        assert_exit2(&o, needle, &format!("{args:?}"));
        assert!(t.elapsed().as_secs() < 30, "{args:?} took {:?}", t.elapsed());
    }
    for n in ["load", "t.csv", "plot", "cfg", "sw"] {
        assert!(!d.join(n).exists(), "{n} was written");
    }
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn a_checkpoint_renamed_to_another_step_or_a_missing_log_is_refused_and_nothing_is_cut() {
    let d = tmp("renamed");
    let dir = small_run(&d.join("run"));
    // Make it resumable again: drop the summary and the final checkpoint, as a killed run has.
    std::fs::remove_file(dir.join("summary.json")).unwrap();
    let c = dir.join("checkpoints");
    std::fs::rename(c.join("step_500.safetensors"), c.join("step_9999.safetensors")).unwrap();
    let o = run(&["train", "--resume", dir.to_str().unwrap()]);
    assert_exit2(&o, "holds step 500, not the step 9999 its name says", "renamed checkpoint");
    std::fs::rename(c.join("step_9999.safetensors"), c.join("step_500.safetensors")).unwrap();
    // Without episodes.csv: refused before progress.csv is touched, and nothing printed first.
    let progress = std::fs::read(dir.join("progress.csv")).unwrap();
    std::fs::rename(dir.join("episodes.csv"), d.join("episodes.csv")).unwrap();
    let o = run(&["train", "--resume", dir.to_str().unwrap()]);
    assert_exit2(&o, "it has no", "no episodes.csv");
    assert!(!String::from_utf8_lossy(&o.stderr).contains("resuming"));
    assert_eq!(std::fs::read(dir.join("progress.csv")).unwrap(), progress, "progress.csv was rewritten");
    // An episodes.csv cut short of the checkpoint's rows: the same, progress.csv untouched.
    let episodes = read(&d.join("episodes.csv"));
    std::fs::write(dir.join("episodes.csv"), episodes.lines().next().unwrap().to_string() + "\n").unwrap();
    let o = run(&["train", "--resume", dir.to_str().unwrap()]);
    assert_exit2(&o, "the checkpoint expects", "short episodes.csv");
    assert_eq!(std::fs::read(dir.join("progress.csv")).unwrap(), progress, "progress.csv was rewritten");
    // Restored, it resumes.
    std::fs::write(dir.join("episodes.csv"), episodes).unwrap();
    let o = run(&["train", "--resume", dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn a_full_disk_leaves_no_half_written_output_to_block_a_rerun() {
    let d = tmp("fulldisk");
    std::fs::create_dir_all(&d).unwrap();
    let run_dir = small_run(&d.join("run"));
    std::fs::write(d.join("actions.csv"), "steering,throttle\n".to_string() + &"0.0,0.5\n".repeat(300)).unwrap();
    let p = |n: &str| d.join(n).to_str().unwrap().to_string();
    let progress = run_dir.join("progress.csv");
    let jobs: Vec<(Vec<String>, &str)> = vec![
        (
            ["trace", "--env", "MetaDrive-Tut-Easy-v0", "--seed", "1000", "--actions", &p("actions.csv"), "--out", &p("t.csv")]
                .map(String::from)
                .to_vec(),
            "t.csv",
        ),
        (["render", "--env", "MetaDrive-Tut-Easy-v0", "--seed", "1000", "--out", &p("map.png")].map(String::from).to_vec(), "map.png"),
        (["plot", progress.to_str().unwrap(), "--out", &p("plot")].map(String::from).to_vec(), "plot"),
        (
            [
                "sweep",
                "--algo",
                "td3",
                "--env",
                "Pendulum-v1",
                "--seeds",
                "1",
                "--steps",
                "300",
                "--set",
                "learning_starts=100",
                "--out",
                &p("sweep"),
            ]
            .map(String::from)
            .to_vec(),
            "sweep",
        ),
    ];
    for (args, name) in &jobs {
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = with_file_limit(1, &refs);
        assert_ne!(o.status.code(), Some(0), "{name} under a 1 KiB file limit: {}", String::from_utf8_lossy(&o.stderr));
        let left: Vec<String> = entries(&d).into_iter().filter(|e| e.starts_with(name) && e.as_str() != "sweep").collect();
        assert!(left.is_empty(), "{name}: left {left:?}");
        // Then, with room, the same command succeeds.
        let o = bin().args(args).output().unwrap();
        assert!(o.status.success(), "{name} rerun: {}", String::from_utf8_lossy(&o.stderr));
    }
    assert!(d.join("sweep/runs/td3-seed0/summary.json").is_file());
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn messages_that_did_not_say_what_to_do_now_do() {
    let d = tmp("messages");
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("inf.csv"), "total_steps,episode_reward,success_rate\n0,1,0\ninf,2,0\n").unwrap();
    std::fs::write(d.join("neg.csv"), "total_steps,episode_reward,success_rate\n-5,1,0\n").unwrap();
    let p = |n: &str| d.join(n).to_str().unwrap().to_string();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            ["fidelity", "--seeds", "5", "--steps", "5", "--out", &p("f.md")].map(String::from).to_vec(),
            "--seeds 5 lies outside MetaDrive-Tut-Hard-v0's scenarios 1000..1019",
        ),
        (
            ["render", "--env", "MetaDrive-Tut-Easy-v0", "--seed", "1000", "--long-side", "100000000", "--out", &p("r.png")]
                .map(String::from)
                .to_vec(),
            "--long-side must be at most 8192",
        ),
        (["plot", &p("inf.csv"), "--out", &p("pi")].map(String::from).to_vec(), "row 2: total_steps `inf` must be a finite number ≥ 0"),
        (["plot", &p("neg.csv"), "--out", &p("pn")].map(String::from).to_vec(), "row 1: total_steps `-5` must be a finite number ≥ 0"),
        (
            ["train", "--env", "MetaDrive-Tut-Easy-v0", "--algo", "td3", "--set", "traffic_density=0.1", "--out", &p("tr")]
                .map(String::from)
                .to_vec(),
            "env keys take the `env.` prefix (env.traffic_density)",
        ),
    ];
    for (args, needle) in cases {
        let t = std::time::Instant::now();
        let o = bin().args(&args).output().unwrap();
        assert_exit2(&o, needle, &format!("{args:?}"));
        assert!(t.elapsed().as_secs() < 5, "{args:?} took {:?}", t.elapsed());
    }
    for n in ["f.md", "r.png", "pi", "pn", "tr"] {
        assert!(!d.join(n).exists(), "{n} was written");
    }
    let _ = std::fs::remove_dir_all(d);
}
