//! `crest-rl sweep` from outside: the local backend, the Slurm per-task command, resuming a
//! killed sweep exactly, the report, and bad input.

mod common;

use common::*;
use std::path::Path;
use std::process::{Command, Stdio};

/// Four small Pendulum-v1 TD3 runs: two values of tau × seeds 0 and 1, resume checkpoints every 250 steps.
fn sweep_args(out: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        ["sweep", "--algo", "td3", "--env", "Pendulum-v1", "--seeds", "2", "--steps", "1500", "--grid", "tau=0.005,0.02"]
            .iter()
            .map(|s| s.to_string())
            .collect();
    for s in ["learning_starts=200", "hidden=[16,16]", "batch_size=32", "log_freq=200", "checkpoint_every=250"] {
        v.extend(["--set".to_string(), s.to_string()]);
    }
    v.extend(["--out".to_string(), out.to_str().unwrap().to_string()]);
    v
}

const RUNS: [&str; 4] = ["td3-tau=0.005-seed0", "td3-tau=0.005-seed1", "td3-tau=0.02-seed0", "td3-tau=0.02-seed1"];

#[test]
fn a_local_sweep_writes_every_run_the_statistics_and_resumes_as_a_no_op() {
    let out = tmp("local");
    let o = bin().args(sweep_args(&out)).arg("--jobs").arg("2").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(entries(&out.join("runs")), RUNS);
    for r in RUNS {
        assert!(out.join("runs").join(r).join("summary.json").is_file(), "{r}");
        assert!(entries(&out.join("runs").join(r)).iter().any(|f| f.starts_with("events.out.tfevents.")), "{r} has TensorBoard events");
    }
    // Nothing is left in progress: only finished runs, moved whole.
    assert!(entries(&out.join("work")).is_empty(), "{:?}", entries(&out.join("work")));
    let md = read(&out.join("results.md"));
    for needle in ["IQM", "probability of improvement", "TD3 (tau=0.005)", "TD3 (tau=0.02)", "P(TD3 (tau=0.02) > TD3 (tau=0.005)) = "] {
        assert!(md.contains(needle), "results.md lacks `{needle}`:\n{md}");
    }
    // Pendulum has no success rate: no success-rate figure.
    assert!(out.join("iqm_reward.png").is_file() && out.join("profile_reward.png").is_file());
    assert!(!out.join("curves_success.png").exists());
    let stats: serde_json::Value = serde_json::from_str(&read(&out.join("stats.json"))).unwrap();
    assert_eq!(stats[0]["groups"].as_array().unwrap().len(), 2);
    let p = stats[0]["improvement"][0]["probability"]["point"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&p));
    // The same sweep again is a no-op; so is --resume.
    let before = read(&out.join("runs").join(RUNS[0]).join("episodes.csv"));
    let again = bin().args(sweep_args(&out)).output().unwrap();
    assert!(String::from_utf8_lossy(&again.stderr).contains("0 runs to do"), "{}", String::from_utf8_lossy(&again.stderr));
    let resumed = run(&["sweep", "--resume", out.to_str().unwrap()]);
    assert!(resumed.status.success() && String::from_utf8_lossy(&resumed.stderr).contains("0 runs to do"));
    assert_eq!(read(&out.join("runs").join(RUNS[0]).join("episodes.csv")), before);
    let _ = std::fs::remove_dir_all(out);
}

/// The Slurm backend writes a job-array script; each index, run as Slurm would run it
/// (`SLURM_ARRAY_TASK_ID` set), trains one run. Task 0 is killed mid-run (its whole process
/// group) and run again: it resumes from its checkpoint, and every run equals the local sweep's.
#[test]
fn slurm_array_tasks_killed_and_rerun_equal_the_local_sweep() {
    let (local, slurm) = (tmp("ref"), tmp("slurm"));
    let o = bin().args(sweep_args(&local)).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = bin().args(sweep_args(&slurm)).args(["--backend", "slurm"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let script = slurm.join("sweep.sbatch");
    let text = read(&script);
    assert!(
        text.contains("#SBATCH --array=0-3") && text.contains("sweep --task \"$(( SLURM_ARRAY_TASK_ID + ${CREST_TASK_OFFSET:-0} ))\""),
        "{text}"
    );
    assert!(entries(&slurm.join("runs")).is_empty(), "the slurm backend starts nothing");
    let task = |k: usize| {
        use std::os::unix::process::CommandExt;
        let mut c = Command::new("bash");
        c.arg(&script).env("SLURM_ARRAY_TASK_ID", k.to_string()).stdout(Stdio::null()).stderr(Stdio::null()).process_group(0);
        c
    };
    // Kill task 0 once its run has written a resume checkpoint.
    let mut child = task(0).spawn().unwrap();
    // Task order is group-major, then seed: task 0 is the first grid value's seed 0.
    let name_of_task0 = RUNS[0];
    let ckpts = slurm.join("work").join(name_of_task0).join("checkpoints");
    let has_step = || entries(&ckpts).iter().any(|n| n.starts_with("step_") && n.ends_with(".safetensors"));
    while !has_step() {
        assert!(child.try_wait().unwrap().is_none(), "task 0 finished before it could be killed; lengthen it");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    // The task's own process group (bash exec'd into `crest-rl sweep --task`, and its `train` child).
    let pgid = i32::try_from(child.id()).unwrap();
    assert!(pgid > 1);
    // SAFETY: signals only the process group this test created (`process_group(0)` above).
    assert_eq!(unsafe { libc::kill(-pgid, libc::SIGKILL) }, 0);
    child.wait().unwrap();
    assert!(!slurm.join("runs").join(name_of_task0).exists(), "killed before it finished");
    for k in 0..4 {
        let st = task(k).status().unwrap();
        assert!(st.success(), "task {k}");
    }
    assert!(read(&slurm.join("logs").join(format!("{name_of_task0}.log"))).contains("resuming"));
    for r in RUNS {
        assert_eq!(read(&local.join("runs").join(r).join("episodes.csv")), read(&slurm.join("runs").join(r).join("episodes.csv")), "{r}");
    }
    let report = run(&["sweep", "--resume", slurm.to_str().unwrap(), "--report-only"]);
    assert!(report.status.success(), "{}", String::from_utf8_lossy(&report.stderr));
    // Same runs, same seeded bootstrap: the same statistics.
    assert_eq!(read(&local.join("stats.json")), read(&slurm.join("stats.json")));
    for d in [local, slurm] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn bad_sweeps_get_one_clear_line_exit_2_and_write_nothing() {
    let out = tmp("bad");
    let o = out.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["sweep", "--algo", "td3", "--env", "Pendulum-v1", "--grid", "tau", "--out", o], "--grid expects KEY=V1,V2"),
        (&["sweep", "--algo", "td4", "--env", "Pendulum-v1", "--out", o], "unknown algorithm `td4`"),
        (&["sweep", "--algo", "td3", "--env", "Pendulum-v1", "--set", "nope=1", "--out", o], "unknown config key `nope`"),
        (&["sweep", "--algo", "td3", "--env", "Pendulum-v1", "--seeds", "0", "--out", o], "at least one"),
        (&["sweep", "--algo", "td3", "--out", o], "needs --algo and --env"),
        (&["sweep", "--algo", "td3", "--env", "Pendulum-v1,Pendulum-v1", "--out", o], "would share the directory"),
        (&["sweep", "--algo", "td3", "--env", "Pendulum-v1", "--threads", "5000", "--out", o], "--threads must lie in 1..=1024"),
        (&["sweep", "--algo", "td3", "--env", "Pendulum-v1", "--seeds", "18446744073709551615", "--out", o], "more than 100000 runs"),
        (
            &["sweep", "--algo", "td3", "--env", "Pendulum-v1", "--bootstrap-reps", "10", "--out", o],
            "--bootstrap-reps must be at least 100",
        ),
        (&["sweep", "--resume", o], "cannot read"),
        (&["sweep", "--task", "0", o], "cannot read"),
    ];
    for (args, needle) in cases {
        let r = run(args);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle) && err.lines().count() == 1, "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} wrote {}", out.display());
    }
    // A different sweep into a sweep's directory, and a task index past the end.
    let ok = bin().args(sweep_args(&out)).args(["--backend", "slurm"]).output().unwrap();
    assert!(ok.status.success());
    let other = run(&["sweep", "--algo", "ddpg", "--env", "Pendulum-v1", "--out", o]);
    assert_eq!(other.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&other.stderr).contains("holds a different sweep"));
    let past = run(&["sweep", "--task", "4", o]);
    assert_eq!(past.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&past.stderr).contains("out of range: the sweep has 4 runs"));
    let _ = std::fs::remove_dir_all(out);
}

/// A run's config.toml edited so it no longer fits its algorithm is refused with exit 2, not a panic.
#[test]
fn an_edited_config_that_no_longer_fits_its_algorithm_is_refused() {
    let dir = tmp("edited");
    let o = run(&[
        "train",
        "--algo",
        "td3",
        "--env",
        "Pendulum-v1",
        "--steps",
        "300",
        "--set",
        "learning_starts=100",
        "--set",
        "hidden=[8,8]",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cfg = read(&dir.join("config.toml")).replace("algo = \"td3\"", "algo = \"ddpg\"");
    std::fs::write(dir.join("config.toml"), cfg).unwrap();
    let r = run(&["eval", "--run", dir.to_str().unwrap(), "--episodes", "1"]);
    assert_eq!(r.status.code(), Some(2), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(
        String::from_utf8_lossy(&r.stderr).contains("algo ddpg needs a [ddpg] config section"),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    let _ = std::fs::remove_dir_all(dir);
}

/// The event file a run writes reads back with the pinned `tensorboard` package's reader
/// (CRCs checked) and holds the progress rows' numbers at their steps.
#[test]
fn tensorboard_reads_a_runs_event_file_back() {
    let dir = tmp("tb");
    let o = run(&[
        "train",
        "--algo",
        "td3",
        "--env",
        "Pendulum-v1",
        "--steps",
        "1400",
        "--set",
        "learning_starts=200",
        "--set",
        "hidden=[8,8]",
        "--set",
        "log_freq=200",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../python/testing/read_tfevents.py");
    let r = Command::new(venv_python()).arg(&script).arg(&dir).output().unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(v["file_version"], "brain.Event:2");
    let progress = read(&dir.join("progress.csv"));
    let mut lines = progress.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let rows: Vec<Vec<String>> = lines.map(|l| l.split(',').map(str::to_string).collect()).collect();
    assert!(rows.len() >= 3, "{progress}");
    for (tag, column) in [("rollout/episode_reward", "episode_reward"), ("train/critic_loss", "critic_loss"), ("train/updates", "updates")]
    {
        let points = v["scalars"][tag].as_array().unwrap_or_else(|| panic!("no {tag} in {v}"));
        let expected: Vec<(u64, f64)> = rows
            .iter()
            .filter(|r| !r[col(column)].is_empty())
            .map(|r| (r[col("total_steps")].parse().unwrap(), r[col(column)].parse().unwrap()))
            .collect();
        assert_eq!(points.len(), expected.len(), "{tag}");
        for (p, (step, value)) in points.iter().zip(expected) {
            assert_eq!(p[0].as_u64().unwrap(), step, "{tag}");
            let got = p[2].as_f64().unwrap();
            assert!((got - value).abs() <= 1e-6 * value.abs().max(1.0), "{tag} at {step}: {got} vs {value}");
        }
    }
    // A flipped byte is caught by the reader's CRC check.
    let file = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .find(|e| e.file_name().to_string_lossy().starts_with("events.out.tfevents."))
        .unwrap();
    let mut bytes = std::fs::read(file.path()).unwrap();
    let k = bytes.len() - 8;
    bytes[k] ^= 0x01;
    std::fs::write(file.path(), bytes).unwrap();
    let bad = Command::new(venv_python()).arg(&script).arg(&dir).output().unwrap();
    assert_eq!(bad.status.code(), Some(1), "{}", String::from_utf8_lossy(&bad.stdout));
    let _ = std::fs::remove_dir_all(dir);
}

/// A sweep file says what the flags say: the same plan, so the same sweep.toml.
#[test]
fn a_sweep_file_is_the_flag_form_as_toml() {
    let (a, b) = (tmp("file-flags"), tmp("file-toml"));
    let o = bin().args(sweep_args(&a)).args(["--backend", "slurm"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::create_dir_all(&b).unwrap();
    let file = b.with_extension("toml");
    std::fs::write(
        &file,
        "algos = [\"td3\"]\nenvs = [\"Pendulum-v1\"]\nseeds = 2\nsteps = 1500\n\
         set = [\"learning_starts=200\", \"hidden=[16,16]\", \"batch_size=32\", \"log_freq=200\", \"checkpoint_every=250\"]\n\
         title = \"sweep: td3 on Pendulum-v1\"\n[grid]\ntau = [0.005, 0.02]\n",
    )
    .unwrap();
    let o = run(&["sweep", "--file", file.to_str().unwrap(), "--backend", "slurm", "--out", b.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(read(&a.join("sweep.toml")), read(&b.join("sweep.toml")));
    // An unknown key in a sweep file is an error naming it.
    std::fs::write(&file, "algos = [\"td3\"]\nenvs = [\"Pendulum-v1\"]\nseed = 2\n").unwrap();
    let c = tmp("file-bad");
    let r = run(&["sweep", "--file", file.to_str().unwrap(), "--out", c.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("unknown field `seed`"), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(!c.exists());
    for d in [a, b] {
        let _ = std::fs::remove_dir_all(d);
    }
    let _ = std::fs::remove_file(file);
}

/// Two `train` processes released at the same instant onto one `--out`: one wins, the other
/// exits 2 without touching the winner's files.
#[test]
fn two_trains_racing_for_one_run_directory_never_mix() {
    for k in 0..8 {
        let dir = tmp(&format!("race{k}"));
        let spawn = |seed: &str| {
            bin()
                .args(["train", "--algo", "td3", "--env", "Pendulum-v1", "--steps", "400", "--seed", seed])
                .args(["--set", "learning_starts=100", "--set", "hidden=[8,8]", "--out", dir.to_str().unwrap()])
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        };
        let (a, b) = (spawn("1"), spawn("2"));
        let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
        let codes = [a.status.code(), b.status.code()];
        assert!(codes == [Some(0), Some(2)] || codes == [Some(2), Some(0)], "try {k}: {codes:?}");
        let (winner, loser) = if codes[0] == Some(0) { ("1", &b) } else { ("2", &a) };
        let err = String::from_utf8_lossy(&loser.stderr);
        assert!(err.contains("is in use by PID") || err.contains("is not empty"), "{err}");
        assert!(read(&dir.join("config.toml")).contains(&format!("seed = {winner}\n")), "try {k}: the winner's config");
        let _ = std::fs::remove_dir_all(dir);
    }
}

/// Values that would fail late, or run unbounded, are refused before anything is written.
#[test]
fn late_failures_and_unbounded_values_are_refused_up_front() {
    let out = tmp("late");
    let o = out.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["--algo", "sac", "--set", "sac.alpha=inf"], "sac.alpha must lie in (0, 1000]"),
        (&["--algo", "sac", "--set", "log_std_min=nan"], "sac.log_std_min must be finite"),
        (&["--algo", "sac", "--set", "target_entropy_per_dim=-inf"], "sac.target_entropy_per_dim must be finite"),
        (&["--algo", "td3", "--set", "td3.policy_noise=inf"], "td3.policy_noise and td3.noise_clip must be finite"),
        (&["--algo", "td3", "--set", "loop.buffer_size=10"], "must be at least loop.batch_size"),
        (&["--algo", "td3", "--set", "loop.num_envs=2000"], "loop.num_envs (2000) exceeds 1024"),
        (&["--algo", "td3", "--steps", "4", "--set", "loop.num_envs=8"], "loop.num_envs (8) exceeds run.steps (4)"),
        (&["--algo", "ppo", "--set", "ppo.batch_size=100000"], "exceeds a rollout"),
        (&["--algo", "ddpg-s", "--set", "sampler.set_size=100"], "sampler.sparse_k (128) exceeds sampler.set_size (100)"),
        // issue 27: these aborted with "memory allocation of 160000000000 bytes failed".
        (&["--algo", "ddpg-s", "--set", "sampler.set_size=200000"], "sampler.set_size must be at most 20000"),
        (&["--algo", "ddpg-s", "--set", "sampler.set_size=20000"], "× sampler.set_size must be at most 200000 points"),
        (&["--algo", "td3", "--threads", "100000"], "--threads must lie in 1..=1024"),
        (&["--algo", "td3", "--seed", "9223372036854775808"], "--seed must lie in 0..=2^63-1"),
    ];
    for (extra, needle) in cases {
        let r = bin().args(["train", "--env", "Pendulum-v1", "--out", o]).args(*extra).output().unwrap();
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(needle) && err.lines().count() == 1, "{extra:?}: {err}");
        assert!(!out.exists(), "{extra:?} wrote {o}");
    }
    // A wrongly typed `[run]` value in --config is an error, not a silent td3 / Pendulum-v1.
    let cfg = tmp("late-config.toml");
    // `run= 2` panicked ("run section"); found by the `config` fuzz target (fuzz/README.md).
    for (text, needle) in [
        ("[run]\nalgo = 5\n", "[run] algo must be a string, got 5"),
        ("[run]\nenv = [\"x\"]\n", "[run] env must be a string"),
        ("run= 2", "`run` is a section: give it as a table"),
        ("[run]\nseed = { a = 1 }\n", "`run.seed` is a value, not a section"),
    ] {
        std::fs::write(&cfg, text).unwrap();
        let r = run(&["train", "--config", cfg.to_str().unwrap(), "--out", o]);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{text}: {err}");
        assert!(err.contains(needle) && err.lines().count() == 1 && !out.exists(), "{text}: {err}");
    }
    let _ = std::fs::remove_file(&cfg);
    // issue 27: `config` checks the env's own keys as `train` does.
    for (env, kv, needle) in [
        ("MetaDrive-Tut-Hard-v0", "env.trafic_density=0.1", "trafic_density"),
        ("MetaDrive-Tut-Hard-v0", "env.traffic_density=-5", "traffic_density"),
        ("Pendulum-v1", "env.g=5", "g"),
    ] {
        let r = run(&["config", "--algo", "td3", "--env", env, "--set", kv]);
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(r.status.code() == Some(2) && err.contains(needle) && err.lines().count() == 1 && r.stdout.is_empty(), "{kv}: {err}");
    }
    // `config` resolves what `train` resolves, so it refuses the same sizes.
    let r = run(&["config", "--algo", "ddpg-s", "--env", "Pendulum-v1", "--set", "sampler.set_size=200000"]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.code() == Some(2) && err.contains("sampler.set_size must be at most 20000") && r.stdout.is_empty(), "{err}");
    // `--set run.env=…` was silently overwritten by --env's default.
    let r = run(&["train", "--set", "env=Pendulum-v1", "--out", o]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.code() == Some(2) && err.contains("give it as --env"), "{err}");
    let r = run(&["maps", "--env", "MetaDrive-Tut-Hard-v0", "--seeds", "0..100000000000"]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("at most 100000 at a time"));
    let r = run(&["maps", "--env", "MetaDrive-Tut-Hard-v0", "--seeds", "1000", "--set", "map=\"\""]);
    assert!(r.status.code() == Some(2) && String::from_utf8_lossy(&r.stderr).contains("map must name at least one block"));
    // Seeds outside the env's scenarios are an error, not a silent wrap into 1000–1019.
    for seeds in ["0..5", "1019..1020", "7"] {
        let r = run(&["maps", "--env", "MetaDrive-Tut-Hard-v0", "--seeds", seeds]);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{seeds}: {err}");
        assert!(err.contains("outside MetaDrive-Tut-Hard-v0's scenarios 1000..1019") && r.stdout.is_empty(), "{seeds}: {err}");
    }
}

/// config.toml writes f32 values as their shortest decimals and keeps f64 values exact; the
/// `config` command prints the same text without running anything.
#[test]
fn config_values_are_shortest_decimals_and_config_prints_them() {
    let r = run(&["config", "--algo", "ddpg-s", "--env", "MetaDrive-Tut-Hard-v0", "--set", "sampler.epsilon=0.1000000014901161"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = String::from_utf8_lossy(&r.stdout);
    for line in ["gamma = 0.99\n", "actor_lr = 0.00005\n", "tau = 0.005\n", "exploration_noise = 0.1\n"] {
        assert!(text.contains(line), "no `{}` in\n{text}", line.trim());
    }
    // An f64 key that happens to equal an f32 keeps every digit.
    assert!(text.contains("epsilon = 0.1000000014901161"), "{text}");
    let help = run(&["train", "--help"]);
    let help = String::from_utf8_lossy(&help.stdout);
    for needle in ["ddpg-s", "sac", "ppo", "Discount factor γ. [0.99]"] {
        assert!(help.contains(needle), "train --help lacks `{needle}`");
    }
}

/// Grid values may be lists (`[8,8],[16,16]`): split outside brackets, named `8x8`.
#[test]
fn grids_over_list_values_name_their_runs_readably() {
    let out = tmp("grid-lists");
    let o = run(&[
        "sweep",
        "--algo",
        "td3",
        "--env",
        "Pendulum-v1",
        "--seeds",
        "1",
        "--grid",
        "hidden=[8,8],[16,16]",
        "--backend",
        "slurm",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let plan = read(&out.join("sweep.toml"));
    assert!(plan.contains("key = \"td3-hidden=8x8\"") && plan.contains("\"hidden=[16,16]\""), "{plan}");
    let _ = std::fs::remove_dir_all(out);
}

/// A checkpoint remembers the config it was written with and a checksum of its tensors: an
/// edited config.toml (the seed) or a flipped bit is refused with exit 2, naming what changed.
#[test]
fn edited_configs_and_flipped_checkpoint_bits_are_refused() {
    let dir = tmp("integrity");
    let o = run(&[
        "train",
        "--algo",
        "td3",
        "--env",
        "Pendulum-v1",
        "--steps",
        "600",
        "--seed",
        "3",
        "--set",
        "learning_starts=100",
        "--set",
        "hidden=[8,8]",
        "--set",
        "checkpoint_every=200",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let eval = || run(&["eval", "--run", dir.to_str().unwrap(), "--episodes", "1", "--env", "Pendulum-v1"]);
    assert!(eval().status.success());
    let cfg = read(&dir.join("config.toml"));
    std::fs::write(dir.join("config.toml"), cfg.replace("seed = 3\n", "seed = 4\n")).unwrap();
    let r = eval();
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(err.contains("run.seed (3 → 4)"), "{err}");
    std::fs::write(dir.join("config.toml"), &cfg).unwrap();
    // Flip the lowest bit of the last tensor byte of the final checkpoint.
    let ck = dir.join("checkpoints/final.safetensors");
    let mut bytes = std::fs::read(&ck).unwrap();
    let k = bytes.len() - 1;
    bytes[k] ^= 1;
    std::fs::write(&ck, bytes).unwrap();
    let r = eval();
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(err.contains("checksum mismatch"), "{err}");
    let _ = std::fs::remove_dir_all(dir);
}

/// MetaDrive's `map` as a block count is bounded (the BIG search fails far beyond it), so a
/// huge map fails before the run directory exists instead of after.
#[test]
fn a_huge_map_is_refused_before_anything_is_written() {
    let out = tmp("map999");
    let r = run(&[
        "train",
        "--algo",
        "td3",
        "--env",
        "MetaDrive-Tut-Hard-v0",
        "--steps",
        "100",
        "--set",
        "env.map=999",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.status.code(), Some(2), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(String::from_utf8_lossy(&r.stderr).contains("map must be 1..=100 blocks, got 999"));
    assert!(!out.exists());
}

#[test]
fn a_sweep_told_to_stop_passes_it_to_its_runs_and_resumes() {
    // issue 12 §1: SIGTERM to the sweep process alone reaches its `train` children, which write
    // resume checkpoints where they stand; the sweep exits 143 and names `sweep --resume`; the
    // resumed sweep continues each run from its checkpoint and finishes.
    let out = tmp("sweep-stop");
    let o = out.to_str().unwrap();
    let mut args = vec!["sweep", "--algo", "td3", "--env", "Pendulum-v1", "--seeds", "1", "--steps", "40000", "--jobs", "1"];
    for s in ["learning_starts=200", "hidden=[16,16]", "batch_size=32", "log_freq=200", "checkpoint_every=0"] {
        args.extend(["--set", s]);
    }
    args.extend(["--out", o]);
    let child = bin().args(&args).stdout(std::process::Stdio::null()).stderr(std::process::Stdio::piped()).spawn().unwrap();
    let progress = out.join("work/td3-seed0/progress.csv");
    let t0 = std::time::Instant::now();
    while std::fs::read_to_string(&progress).map_or(0, |s| s.lines().count()) < 4 {
        assert!(t0.elapsed().as_secs() < 120, "the run never logged");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    // SAFETY: signalling our own child (the sweep process only, not its group).
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
    let r = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(143), "{err}");
    assert!(err.contains(&format!("crest-rl sweep --resume {o}")), "{err}");
    let ckpts = entries(&out.join("work/td3-seed0/checkpoints"));
    assert!(ckpts.iter().any(|c| c.starts_with("step_")), "no resume checkpoint written on the stop: {ckpts:?}");
    assert!(!out.join("runs/td3-seed0").exists());
    let r = run(&["sweep", "--resume", o]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{err}");
    assert!(err.contains("resumed from step"), "{err}");
    assert!(out.join("runs/td3-seed0/summary.json").is_file());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn sweep_trace_and_output_bad_inputs_found_by_the_adversarial_sweep_are_refused() {
    // issue 12: each of these ran (or overwrote, or failed late) before; now exit 2, one line.
    let d = tmp("adv");
    std::fs::create_dir_all(d.join("busy")).unwrap();
    std::fs::write(d.join("busy/notes.txt"), b"mine").unwrap();
    std::fs::write(d.join("exists.bin"), b"x").unwrap();
    std::fs::write(d.join("long.csv"), "steering,throttle\n0.1,0.5,GARBAGE\n").unwrap();
    std::fs::write(d.join("dup.csv"), "steering,steering,throttle\n0.1,0.2,0.5\n").unwrap();
    let p = |n: &str| d.join(n).to_str().unwrap().to_string();
    let base = ["sweep", "--algo", "td3", "--env", "Pendulum-v1", "--steps", "50", "--seeds", "1", "--set", "learning_starts=10"];
    let with = |extra: &[&str]| base.iter().map(|s| s.to_string()).chain(extra.iter().map(|s| s.to_string())).collect::<Vec<_>>();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (with(&["--out", &p("busy")]), "is not empty and holds no sweep"),
        (with(&["--grid", "gamma=0.9,,0.8", "--out", &p("g1")]), "every value must be non-empty"),
        (with(&["--grid", "gamma=0.9", "--grid", "gamma=0.7", "--out", &p("g2")]), "--grid gamma is given twice"),
        (
            ["reproduce", "--preset", "quick", "--report-only", "--out", &p("empty")].iter().map(|s| s.to_string()).collect(),
            "holds no finished run",
        ),
        (
            ["trace", "--env", "MetaDrive-Tut-Easy-v0", "--seed", "1000", "--actions", &p("long.csv"), "--out", &p("t1.csv")]
                .iter()
                .map(|s| s.to_string())
                .collect(),
            "row 1 has 3 fields",
        ),
        (
            ["trace", "--env", "MetaDrive-Tut-Easy-v0", "--seed", "1000", "--actions", &p("dup.csv"), "--out", &p("t2.csv")]
                .iter()
                .map(|s| s.to_string())
                .collect(),
            "column `steering` appears twice",
        ),
        // issue 27: maps, trace and render refused a seed outside the scenarios; bench sim played another scenario.
        (
            ["bench", "sim", "--steps", "10", "--seed", "5"].iter().map(|s| s.to_string()).collect(),
            "--seed 5 lies outside MetaDrive-Tut-Hard-v0's scenarios 1000..1019",
        ),
        (
            ["bench", "coreset", "--n", "10", "--dim", "4", "--k", "2", "--runs", "1", "--dump", &p("exists.bin")]
                .iter()
                .map(|s| s.to_string())
                .collect(),
            "--dump",
        ),
        (
            ["fidelity", "--seeds", "1000", "--steps", "5", "--out", &p("exists.bin")].iter().map(|s| s.to_string()).collect(),
            "exists; choose a new file",
        ),
    ];
    for (args, needle) in cases {
        let r = bin().args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle) && err.trim().lines().count() == 1, "{args:?}: `{err}` lacks `{needle}`");
    }
    assert_eq!(entries(&d.join("busy")), ["notes.txt"], "the busy folder was written into");
    assert_eq!(std::fs::read(d.join("exists.bin")).unwrap(), b"x");
    for n in ["g1", "g2", "empty", "t1.csv", "t2.csv"] {
        assert!(!d.join(n).exists(), "{n} was written");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// Issue 23's acceptance: the study's arms at a smoke size (2 seeds, 3,000 steps; PPO 4,000)
/// write every report section, the real-MetaDrive column included, and `--report-only`
/// rebuilds `stats.json` byte for byte. Two seeds are too few for any verdict to count.
#[test]
fn the_study_at_smoke_size_writes_every_section_and_scores_on_real_metadrive() {
    venv_python();
    let out = tmp("study-smoke");
    let o = run(&["reproduce", "--preset", "study-smoke", "--seeds", "2", "--jobs", "2", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let arms = ["ddpg", "ddpg-s", "ddpg-u64", "ddpg-r64", "ddpg-laber", "ddpg-per", "td3", "td3-s", "ppo"];
    let mut names: Vec<String> = arms.iter().flat_map(|a| (0..2).map(move |s| format!("{a}-seed{s}"))).collect();
    names.sort();
    assert_eq!(entries(&out.join("runs")), names);
    for r in &names {
        let d = out.join("runs").join(r);
        let real: serde_json::Value = serde_json::from_str(&read(&d.join("eval-metadrive_MetaDrive-Tut-HeldOut-v0.json"))).unwrap();
        assert_eq!((real["env"].as_str(), real["episodes"].as_u64()), (Some("metadrive:MetaDrive-Tut-HeldOut-v0"), Some(1)), "{r}: {real}");
        assert!(d.join("eval-MetaDrive-Tut-HeldOut-v0.json").is_file(), "{r}");
        let config = read(&d.join("config.toml"));
        if r.starts_with("ddpg-laber") {
            assert!(config.contains("kind = \"laber\"") && config.contains("batch_size = 64"), "{config}");
        }
        if r.starts_with("ddpg-per") {
            assert!(config.contains("kind = \"per\""), "{config}");
        }
    }
    let md = read(&out.join("results.md"));
    for needle in [
        "### Deterministic success of the final policy on `MetaDrive-Tut-HeldOut-v0`",
        "### Deterministic success of the final policy on `metadrive:MetaDrive-Tut-HeldOut-v0`",
        "### DDPG-S against each control",
        "| final training success (the paper's metric) | DDPG-LaBER | 2, 2 |",
        "| held-out success on `metadrive:MetaDrive-Tut-HeldOut-v0` | DDPG-PER | 2, 2 |",
        "### How many seeds settle DDPG-S against DDPG",
        "the question is not settled",
        "### Cost per configuration",
        "iqm_success_samples.png",
        "iqm_success_time.png",
        "IQM episode cost [95% CI]",
    ] {
        assert!(md.contains(needle), "results.md lacks `{needle}`:\n{md}");
    }
    // Two seeds decide nothing: no row may claim an unqualified win.
    assert!(!md.contains("(the interval excludes 0.5)"), "{md}");
    let stats: serde_json::Value = serde_json::from_str(&read(&out.join("stats.json"))).unwrap();
    let env = &stats[0];
    assert_eq!(env["held_out"].as_array().unwrap().len(), 2, "{env}");
    // Five controls × (training success + two held-out envs).
    assert_eq!(env["versus"].as_array().unwrap().len(), 15, "{env}");
    assert!(env["power"]["settled"].as_str().unwrap().starts_with("not settled"), "{env}");
    // Every arm's final episode cost: a run's mean over its last 100 episodes, 0 or more.
    for g in env["groups"].as_array().unwrap() {
        assert!(g["cost_iqm"]["point"].as_f64().is_some_and(|c| c >= 0.0), "{g}");
    }
    for f in ["iqm_success_samples.png", "iqm_success_time.png", "profile_success.png"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let before = read(&out.join("stats.json"));
    let again = run(&["reproduce", "--preset", "study-smoke", "--seeds", "2", "--report-only", "--out", out.to_str().unwrap()]);
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
    assert_eq!(read(&out.join("stats.json")), before, "--report-only changed stats.json");
    let _ = std::fs::remove_dir_all(out);
}

/// Issue 24: off a terminal the local backend prints one aggregate progress line every
/// `--progress-every` seconds (runs done, the running runs' steps and steps/s, the share of the
/// work, where the logs are), and no terminal control codes.
#[test]
fn a_sweep_off_a_terminal_prints_aggregate_progress_lines() {
    let out = tmp("progress");
    let t = std::time::Instant::now();
    let o = run(&[
        "sweep",
        "--algo",
        "td3",
        "--env",
        "Pendulum-v1",
        "--seeds",
        "2",
        "--steps",
        "30000",
        "--set",
        "learning_starts=200",
        "--set",
        "hidden=[16,16]",
        "--progress-every",
        "0.5",
        "--out",
        out.to_str().unwrap(),
    ]);
    let elapsed = t.elapsed().as_secs_f64();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.lines().next().unwrap().contains("each run's console output goes to"), "{err}");
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("sweep: ") && l.contains(" runs done, ")).collect();
    assert!(!lines.is_empty(), "no progress line in {elapsed:.1} s:\n{err}");
    assert!(lines.len() as f64 <= elapsed / 0.5 + 2.0, "{} lines in {elapsed:.1} s", lines.len());
    for l in &lines {
        assert!(l.contains("/2 runs done") && l.contains("% of the work") && l.contains("(each run's output: "), "{l}");
    }
    assert!(lines.iter().any(|l| l.contains("/30000 steps, ") && l.contains(" steps/s")), "{err}");
    // Pendulum has no success rate, so none is shown; no escape codes off a terminal.
    assert!(!err.contains("success(100)") && !err.contains('\x1b'), "{err}");
    let _ = std::fs::remove_dir_all(out);
}

/// Issue 24: run directories are named `<arm>-seed<k>`; a sweep written before (its
/// `sweep.toml` without `run_names`, its runs `<arm>-s<k>`) still resumes under its own names,
/// is accepted by the command line that made it, and reports every run.
#[test]
fn sweeps_written_with_short_run_names_still_resume_and_report() {
    let out = tmp("old-names");
    let o = out.to_str().unwrap();
    let args = [
        "sweep",
        "--algo",
        "td3",
        "--env",
        "Pendulum-v1",
        "--seeds",
        "2",
        "--steps",
        "600",
        "--set",
        "learning_starts=200",
        "--set",
        "hidden=[8,8]",
        "--out",
        o,
    ];
    let first = run(&args);
    assert!(first.status.success(), "{}", String::from_utf8_lossy(&first.stderr));
    assert_eq!(entries(&out.join("runs")), ["td3-seed0", "td3-seed1"]);
    // Turn it into what an older sweep wrote: no run_names, `-s<k>` names; td3-s1 unfinished.
    let toml = read(&out.join("sweep.toml"));
    assert!(toml.contains("run_names = \"seed\""), "{toml}");
    std::fs::write(out.join("sweep.toml"), toml.replace("run_names = \"seed\"\n", "")).unwrap();
    std::fs::rename(out.join("runs/td3-seed0"), out.join("runs/td3-s0")).unwrap();
    std::fs::remove_dir_all(out.join("runs/td3-seed1")).unwrap();
    let again = run(&args);
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(again.status.success() && err.contains("1 runs to do (1 already finished)"), "{err}");
    assert_eq!(entries(&out.join("runs")), ["td3-s0", "td3-s1"]);
    let resumed = run(&["sweep", "--resume", o, "--report-only"]);
    assert!(resumed.status.success(), "{}", String::from_utf8_lossy(&resumed.stderr));
    assert!(read(&out.join("results.md")).contains("2 of 2 runs finished"));
    let _ = std::fs::remove_dir_all(out);
}
