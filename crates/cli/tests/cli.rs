//! The command line from outside: smoke runs, determinism, the run directory, bad input.

mod common;

use common::*;
use std::path::Path;
use std::process::Output;

/// A tiny, fast TD3/DDPG configuration for smoke runs.
const SMALL: [&str; 8] = ["--set", "learning_starts=200", "--set", "hidden=[16,16]", "--set", "batch_size=32", "--set", "log_freq=200"];

fn train(algo: &str, seed: &str, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["train", "--algo", algo, "--env", "Pendulum-v1", "--steps", "1000", "--seed", seed, "--out", out.to_str().unwrap()];
    args.extend_from_slice(&SMALL);
    args.extend_from_slice(extra);
    run(&args)
}

#[test]
fn envs_lists_the_classic_ids_as_json() {
    let out = run(&["envs", "--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let pend = v.as_array().unwrap().iter().find(|e| e["id"] == "Pendulum-v1").unwrap();
    assert_eq!((pend["obs_dim"].as_u64(), pend["action_dim"].as_u64()), (Some(3), Some(1)));
    assert!(v.as_array().unwrap().iter().any(|e| e["id"] == "MountainCarContinuous-v0"));
}

#[test]
fn a_training_run_writes_the_whole_run_directory() {
    for algo in ["td3", "ddpg"] {
        let d = tmp(&format!("smoke-{algo}"));
        let out = train(algo, "3", &d, &[]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let progress = read(&d.join("progress.csv"));
        assert!(progress.starts_with(
            "log_dir,frame_per_second,episode_reward,total_steps,total_episodes,total_time,target_q,actor_loss,critic_loss,success_rate,current_q1,reward,"
        ));
        assert!(progress.lines().count() >= 3, "{progress}");
        let episodes = read(&d.join("episodes.csv"));
        assert!(episodes.starts_with("episode,total_steps,return,length,success,termination,cost\n"));
        assert_eq!(episodes.lines().count(), 1 + 5, "1000 steps are five 200-step episodes");
        assert!(episodes.lines().nth(1).unwrap().ends_with(",200,0,max_step,0"), "Pendulum has no cost");
        let summary: serde_json::Value = serde_json::from_str(&read(&d.join("summary.json"))).unwrap();
        for k in ["total_steps", "episodes", "episode_reward", "success_rate", "wall_s", "steps_per_s"] {
            assert!(summary.get(k).is_some(), "summary lacks {k}");
        }
        assert_eq!(summary["total_steps"], 1000);
        let cfg = read(&d.join("config.toml"));
        assert!(cfg.contains(&format!("algo = \"{algo}\"")) && cfg.contains("preset = \"zoo\""), "{cfg}");
        let ckpt = std::fs::read(d.join("checkpoints/final.safetensors")).unwrap();
        assert!(ckpt.len() > 1000);

        // The saved config reproduces the run, and the checkpoint loads.
        let d2 = tmp(&format!("smoke-{algo}-again"));
        let cfg_path = d.join("config.toml");
        let ckpt_path = d.join("checkpoints/final.safetensors");
        let out =
            run(&["train", "--config", cfg_path.to_str().unwrap(), "--out", d2.to_str().unwrap(), "--load", ckpt_path.to_str().unwrap()]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        assert_eq!(read(&d2.join("config.toml")), cfg);
        let _ = std::fs::remove_dir_all(&d);
        let _ = std::fs::remove_dir_all(&d2);
    }
}

/// Drops the wall-clock columns (frame_per_second, total_time, selection_share) from progress.csv.
fn without_clock(csv: &str) -> Vec<String> {
    csv.lines()
        .map(|l| l.split(',').enumerate().filter(|(i, _)| ![1, 5, 14].contains(i)).map(|(_, c)| c).collect::<Vec<_>>().join(","))
        .collect()
}

/// A run started before the PPO diagnostics columns (a 17-column progress.csv) resumes with
/// its own header and keeps writing 17-column rows, equal to the uninterrupted run's first 17.
#[test]
fn a_run_with_the_older_progress_columns_resumes_with_them() {
    let (whole, cut) = (tmp("old-columns-whole"), tmp("old-columns-cut"));
    let extra = ["--set", "loop.checkpoint_every=600"];
    for d in [&whole, &cut] {
        let out = train("td3", "5", d, &extra);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    // Make `cut` an unfinished run of the old layout: no summary, no final checkpoint, the
    // progress rows its step-600 checkpoint covers, 17 columns each.
    std::fs::remove_file(cut.join("summary.json")).unwrap();
    std::fs::remove_file(cut.join("checkpoints/final.safetensors")).unwrap();
    let narrow = |t: &str| t.lines().map(|l| l.split(',').take(17).collect::<Vec<_>>().join(",") + "\n").collect::<String>();
    std::fs::write(cut.join("progress.csv"), narrow(&read(&cut.join("progress.csv")))).unwrap();
    let out = run(&["train", "--resume", cut.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let resumed = read(&cut.join("progress.csv"));
    assert!(resumed.lines().all(|l| l.split(',').count() == 17), "{resumed}");
    assert!(resumed.lines().count() >= 3);
    assert_eq!(without_clock(&resumed), without_clock(&narrow(&read(&whole.join("progress.csv")))));
    assert_eq!(read(&cut.join("episodes.csv")), read(&whole.join("episodes.csv")));
    let _ = std::fs::remove_dir_all(&whole);
    let _ = std::fs::remove_dir_all(&cut);
}

#[test]
fn the_same_seed_gives_identical_logs_and_another_seed_does_not() {
    let (a, b, c) = (tmp("det-a"), tmp("det-b"), tmp("det-c"));
    for (d, seed) in [(&a, "7"), (&b, "7"), (&c, "8")] {
        let out = train("td3", seed, d, &[]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    assert_eq!(std::fs::read(a.join("episodes.csv")).unwrap(), std::fs::read(b.join("episodes.csv")).unwrap());
    assert_eq!(without_clock(&read(&a.join("progress.csv"))), without_clock(&read(&b.join("progress.csv"))));
    assert_ne!(read(&a.join("episodes.csv")), read(&c.join("episodes.csv")));
    for d in [a, b, c] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// Runs a bad command: exit code 2, one `error:` line, and nothing left in `out`.
fn rejects(args: &[&str], out_dir: &Path, needle: &str) {
    let out = run(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(needle), "{args:?}: `{err}` lacks `{needle}`");
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(!out_dir.exists() || std::fs::read_dir(out_dir).unwrap().next().is_none(), "{args:?} wrote into {}", out_dir.display());
}

#[test]
fn bad_input_gets_one_clear_line_and_exit_code_2() {
    let d = tmp("bad");
    let o = d.to_str().unwrap();
    let base = |extra: &[&'static str]| -> Vec<String> {
        let mut v: Vec<String> = ["train", "--env", "Pendulum-v1", "--steps", "500", "--out", o].iter().map(|s| s.to_string()).collect();
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    let cases: Vec<(Vec<String>, &str)> = vec![
        (base(&["--algo", "ppo2"]), "unknown algorithm `ppo2`"),
        (
            {
                let mut v = base(&["--algo", "td3"]);
                v[2] = "Pendulum-v9".into();
                v
            },
            "unknown env id `Pendulum-v9`",
        ),
        (base(&["--algo", "td3", "--set", "gama=0.9"]), "unknown config key `gama`"),
        (base(&["--algo", "td3", "--set", "td3.gama=0.9"]), "unknown config key `td3.gama`"),
        (base(&["--algo", "td3", "--set", "batch_size=abc"]), "batch_size"),
        (base(&["--algo", "td3", "--set", "gamma=1.5"]), "td3.gamma must lie in [0, 1]"),
        (base(&["--algo", "td3", "--set", "actor_every=2"]), "unknown config key `actor_every`"),
        (base(&["--algo", "td3", "--preset", "fast"]), "unknown preset `fast`"),
        (base(&["--algo", "td3", "--threads", "0"]), "--threads must lie in 1..=1024, got 0"),
        (
            base(&["--algo", "ddpg-s", "--set", "sampler.distances=f64"]),
            "unknown variant `f64`, expected `auto` or `f32` in `sampler.distances`",
        ),
    ];
    for (args, needle) in &cases {
        let a: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
        rejects(&a, &d, needle);
    }
    rejects(&["train", "--algo", "td3", "--steps", "0", "--out", o], &d, "--steps must be positive");
    rejects(&["train", "--algo", "td3", "--steps=-5", "--out", o], &d, "--steps must be positive");

    // A config file with an unknown section, a mistyped value, or that is not TOML at all.
    std::fs::create_dir_all(&d).unwrap();
    let cfgdir = tmp("bad-cfg");
    std::fs::create_dir_all(&cfgdir).unwrap();
    for (text, needle) in [
        ("[tdd3]\ngamma = 0.9\n", "unknown config section [tdd3]"),
        ("[loop]\nbatch_size = \"big\"\n", "batch_size"),
        ("not toml ][", "--config"),
    ] {
        let f = cfgdir.join("c.toml");
        std::fs::write(&f, text).unwrap();
        rejects(&["train", "--algo", "td3", "--config", f.to_str().unwrap(), "--out", o], &d, needle);
    }
    rejects(&["train", "--config", "/nonexistent/c.toml", "--out", o], &d, "cannot read --config");

    // A corrupt checkpoint, and one of another architecture.
    let f = cfgdir.join("bad.safetensors");
    std::fs::write(&f, b"\x10\x00\x00\x00\x00\x00\x00\x00{not json}").unwrap();
    rejects(&["train", "--algo", "td3", "--load", f.to_str().unwrap(), "--out", o], &d, "not a valid safetensors checkpoint");
    let small = tmp("bad-small");
    assert!(train("td3", "1", &small, &[]).status.success());
    let ck = small.join("checkpoints/final.safetensors");
    rejects(&["train", "--algo", "td3", "--env", "Pendulum-v1", "--load", ck.to_str().unwrap(), "--out", o], &d, "actor.0.weight");
    rejects(
        &["train", "--algo", "ddpg", "--env", "Pendulum-v1", "--set", "hidden=[16,16]", "--load", ck.to_str().unwrap(), "--out", o],
        &d,
        "critic",
    );

    // A non-empty --out is refused and left untouched.
    let busy = tmp("busy");
    std::fs::create_dir_all(&busy).unwrap();
    std::fs::write(busy.join("keep.txt"), "mine").unwrap();
    let out = train("td3", "1", &busy, &[]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("is not empty"));
    assert_eq!(std::fs::read_dir(&busy).unwrap().count(), 1);
    assert_eq!(read(&busy.join("keep.txt")), "mine");
    for p in [d, cfgdir, small, busy] {
        let _ = std::fs::remove_dir_all(p);
    }
}

#[test]
fn maps_prints_metadrives_scenarios_and_the_clones_own_draws_match_on_average() {
    let out = run(&["maps", "--env", "MetaDrive-Tut-Hard-v0", "--seeds", "1000..1019", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 20);
    assert_eq!(rows[0]["seed"], 1000);
    for k in ["blocks", "lane_num", "lane_width", "route_length", "traffic", "spawn_lane"] {
        assert!(rows[0].get(k).is_some(), "maps lacks {k}");
    }
    // Seed-exact by default (issue 16): MetaDrive 0.4.3's block strings and route lengths
    // [m, one decimal] for Tut-Hard 1000–1019 (docs/metadrive-task.md#env-ids).
    let metadrive: Vec<(&str, f64)> = include_str!("../../sim/tests/fixtures/metadrive_tut_hard_1000_1019.csv")
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("blocks"))
        .map(|l| l.split_once(',').map(|(b, r)| (b, r.parse().unwrap())).unwrap())
        .collect();
    assert_eq!(metadrive.len(), 20);
    for (r, &(blocks, route)) in rows.iter().zip(&metadrive) {
        assert_eq!(r["blocks"], blocks, "seed {}", r["seed"]);
        assert!((r["route_length"].as_f64().unwrap() - route).abs() < 0.051, "seed {}: {}", r["seed"], r["route_length"]);
    }
    // The clone's own draws (`crest_seed_exact=false`) match MetaDrive only on average:
    // 373.9 m of route and 9.3 cars over these seeds.
    let out = run(&["maps", "--env", "MetaDrive-Tut-Hard-v0", "--seeds", "1000..1019", "--json", "--set", "crest_seed_exact=false"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = v.as_array().unwrap();
    let route = rows.iter().map(|r| r["route_length"].as_f64().unwrap()).sum::<f64>() / 20.0;
    let traffic = rows.iter().map(|r| r["traffic"].as_f64().unwrap()).sum::<f64>() / 20.0;
    assert!((route / 373.9 - 1.0).abs() < 0.15, "route length {route}");
    assert!((traffic / 9.3 - 1.0).abs() < 0.15, "traffic {traffic}");
    assert!(rows.iter().all(|r| r["blocks"].as_str().unwrap().starts_with('I') && r["blocks"].as_str().unwrap().len() == 4));
    let same = rows.iter().zip(&metadrive).filter(|(r, (b, _))| r["blocks"] == *b).count();
    assert!(same < 5, "the clone's own draws are not MetaDrive's: {same}/20 block strings agree");
}

/// A new driving run pins the seed-exact and traffic-collision keys in its config.toml, and a
/// run directory written before a key existed reads as the clone's behaviour then (its own
/// draws, cars passing through each other), so it resumes and evaluates on the scenarios it
/// was trained on.
#[test]
fn runs_pin_seed_exact_scenarios_and_older_runs_keep_the_clones_draws() {
    let out = run(&["config", "--algo", "td3", "--env", "MetaDrive-Tut-Hard-v0"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("crest_seed_exact = \"true\""));
    assert!(String::from_utf8_lossy(&out.stdout).contains("crest_traffic_bodies = \"true\""));
    let out = run(&["config", "--algo", "td3", "--env", "MetaDrive-Tut-Hard-v0", "--set", "env.crest_seed_exact_map=false"]);
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(text.contains("crest_seed_exact_map = \"false\"") && !text.contains("crest_seed_exact = "), "{text}");
    // An older run's config.toml: no key.
    let d = tmp("legacy-config");
    std::fs::create_dir_all(&d).unwrap();
    let full = String::from_utf8_lossy(&run(&["config", "--algo", "td3", "--env", "MetaDrive-Tut-Hard-v0"]).stdout).to_string();
    let legacy: String = full.lines().filter(|l| !l.starts_with("crest_")).map(|l| format!("{l}\n")).collect();
    std::fs::write(d.join("config.toml"), &legacy).unwrap();
    let plan = crest_cli::resolve::from_file(&d.join("config.toml")).unwrap();
    assert_eq!(plan.env.get("crest_seed_exact").map(String::as_str), Some("false"));
    assert_eq!(plan.env.get("crest_traffic_bodies").map(String::as_str), Some("false"));
    // One written between the two keys: seed-exact, no collisions.
    let between: String = full.lines().filter(|l| !l.starts_with("crest_traffic")).map(|l| format!("{l}\n")).collect();
    std::fs::write(d.join("config.toml"), between).unwrap();
    let plan = crest_cli::resolve::from_file(&d.join("config.toml")).unwrap();
    assert_eq!(plan.env.get("crest_seed_exact").map(String::as_str), Some("true"));
    assert_eq!(plan.env.get("crest_traffic_bodies").map(String::as_str), Some("false"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn trace_replays_actions_and_stops_or_continues_as_the_done_switches_say() {
    let d = tmp("trace");
    std::fs::create_dir_all(&d).unwrap();
    let actions = d.join("a.csv");
    // Full throttle while steering hard right: the car leaves the road within a few seconds.
    let mut text = String::from("steering,throttle\n");
    (0..300).for_each(|_| text.push_str("-1.0,1.0\n"));
    std::fs::write(&actions, text).unwrap();
    let (a, o1, o2) = (actions.to_str().unwrap(), d.join("t1.csv"), d.join("t2.csv"));
    let out = run(&["trace", "--env", "MetaDrive-Tut-Hard-v0", "--seed", "1000", "--actions", a, "--out", o1.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let t1 = read(&o1);
    assert!(t1.starts_with("step,x,y,heading,speed_km_h,reward,terminated,truncated,"));
    let last = t1.lines().last().unwrap();
    assert!(t1.lines().count() < 301 && last.contains(",1,0,"), "the episode ends off the road: {last}");
    let o2s = o2.to_str().unwrap();
    let out = run(&[
        "trace",
        "--env",
        "MetaDrive-Tut-Hard-v0",
        "--seed",
        "1000",
        "--actions",
        a,
        "--out",
        o2s,
        "--set",
        "out_of_road_done=false",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(read(&o2).lines().count(), 1 + 1 + 300, "with out_of_road_done=false the trace runs all 300 actions");
    let o5 = d.join("t5.csv");
    let out = run(&[
        "trace",
        "--env",
        "MetaDrive-Tut-Hard-v0",
        "--seed",
        "1",
        "--actions",
        a,
        "--out",
        o5.to_str().unwrap(),
        "--set",
        "no_such_key=1",
    ]);
    assert_eq!(out.status.code(), Some(2));
    // Bad action files: a non-number and a missing column.
    std::fs::write(&actions, "steering,throttle\n0.1,abc\n").unwrap();
    let out = run(&["trace", "--env", "MetaDrive-Tut-Hard-v0", "--seed", "1", "--actions", a, "--out", d.join("t3.csv").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a number"));
    std::fs::write(&actions, "steer,throttle\n0.1,0.2\n").unwrap();
    let out = run(&["trace", "--env", "MetaDrive-Tut-Hard-v0", "--seed", "1", "--actions", a, "--out", d.join("t4.csv").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no `steering` column"));
    let out = run(&["maps", "--env", "Pendulum-v1", "--seeds", "1..2"]);
    assert_eq!(out.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bench_sim_reports_steps_per_second_as_json() {
    let out = run(&["bench", "sim", "--env", "MetaDrive-Tut-Hard-v0", "--steps", "2000", "--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["steps_per_s"].as_f64().unwrap() > 0.0);
    assert_eq!(v["steps"], 2000);
    // Env overrides: one error line and exit 2 for a malformed or unknown one.
    let out = run(&["bench", "sim", "--steps", "200", "--set", "crest_traffic_bodies=false", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for bad in ["crest_traffic_bodies", "no_such_key=1"] {
        let out = run(&["bench", "sim", "--steps", "200", "--set", bad]);
        assert_eq!(out.status.code(), Some(2), "--set {bad}");
        assert_eq!(String::from_utf8_lossy(&out.stderr).lines().count(), 1, "--set {bad}: one error line");
    }
}

#[test]
fn render_draws_a_png_and_animates_an_expert_episode_as_a_gif() {
    let d = tmp("render");
    std::fs::create_dir_all(&d).unwrap();
    let (png, gif) = (d.join("m.png"), d.join("run.gif"));
    let out = run(&["render", "--env", "MetaDrive-Tut-Hard-v0", "--seed", "1003", "--out", png.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(&std::fs::read(&png).unwrap()[..8], b"\x89PNG\r\n\x1a\n");
    let out = run(&[
        "render",
        "--env",
        "MetaDrive-Tut-Hard-v0",
        "--seed",
        "1003",
        "--episode",
        "--long-side",
        "300",
        "--out",
        gif.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(&std::fs::read(&gif).unwrap()[..6], b"GIF89a");
    // An existing output file is never overwritten, and a picture must be a .png.
    assert_eq!(run(&["render", "--env", "MetaDrive-Tut-Hard-v0", "--seed", "1003", "--out", png.to_str().unwrap()]).status.code(), Some(2));
    let other = d.join("x.gif");
    assert_eq!(run(&["render", "--env", "MetaDrive-Tut-Hard-v0", "--seed", "1", "--out", other.to_str().unwrap()]).status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn eval_runs_a_trained_run_and_the_expert() {
    let d = tmp("eval");
    assert!(train("td3", "2", &d, &[]).status.success());
    let out = run(&["eval", "--run", d.to_str().unwrap(), "--episodes", "3", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!((v["env"].as_str(), v["episodes"].as_u64()), (Some("Pendulum-v1"), Some(3)));
    assert_eq!(v["terminations"]["max_step"], 3);
    let out = run(&["eval", "--expert", "--env", "MetaDrive-Tut-Hard-v0", "--episodes", "4", "--seed", "1000", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["success_rate"].as_f64().unwrap() > 0.0, "{v}");
    // --set changes the evaluation env's keys: the expert's Safe episodes go on after a crash
    // unless crashes end them again; each episode reports its summed cost.
    let safe = |extra: &[&str]| {
        let o = bin().args(["eval", "--expert", "--env", "MetaDrive-Safe-v0", "--episodes", "6", "--json"]).args(extra).output().unwrap();
        assert!(o.status.success(), "{extra:?}: {}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()["per_episode"].clone()
    };
    let (goes_on, ends) = (safe(&[]), safe(&["--set", "crash_vehicle_done=true", "--set", "crash_object_done=true"]));
    assert_ne!(goes_on, ends);
    assert!(goes_on.as_array().unwrap().iter().all(|e| e["cost"].as_f64().is_some()), "{goes_on}");
    for (kv, what) in [("crash_vehicle_done", "KEY=VALUE"), ("crest_ego_contacts=maybe", "crest_ego_contacts")] {
        let o = run(&["eval", "--expert", "--env", "MetaDrive-Safe-v0", "--set", kv]);
        assert_eq!(o.status.code(), Some(2), "{kv}");
        assert!(String::from_utf8_lossy(&o.stderr).contains(what), "{kv}: {}", String::from_utf8_lossy(&o.stderr));
    }
    // Bad input: neither source, a missing run, a corrupt checkpoint.
    assert_eq!(run(&["eval", "--episodes", "1"]).status.code(), Some(2));
    assert_eq!(run(&["eval", "--run", "/nonexistent/run"]).status.code(), Some(2));
    let bad = d.join("bad.safetensors");
    std::fs::write(&bad, b"nope").unwrap();
    let out = run(&["eval", "--run", d.to_str().unwrap(), "--checkpoint", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    // --action-noise: 0 is the deterministic evaluation; a draw is reproducible by its seed and
    // moves the returns; out-of-range values are refused.
    let per_episode = |extra: &[&str]| {
        let o = bin().args(["eval", "--run", d.to_str().unwrap(), "--episodes", "3", "--json"]).args(extra).output().unwrap();
        assert!(o.status.success(), "{extra:?}: {}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()["per_episode"].clone()
    };
    let plain = per_episode(&[]);
    assert_eq!(per_episode(&["--action-noise", "0"]), plain);
    let noisy = per_episode(&["--action-noise", "0.1", "--noise-seed", "3"]);
    assert_ne!(noisy, plain);
    assert_eq!(per_episode(&["--action-noise", "0.1", "--noise-seed", "3"]), noisy);
    assert_ne!(per_episode(&["--action-noise", "0.1", "--noise-seed", "4"]), noisy);
    for bad in ["-1", "nan", "2"] {
        let o = run(&["eval", "--run", d.to_str().unwrap(), "--action-noise", bad]);
        assert_eq!(o.status.code(), Some(2), "--action-noise {bad}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// Resumes the stopped run `b` and checks it ends exactly as the uninterrupted run `a`: the same
/// episodes, progress rows (but the clock) and final checkpoint.
fn resume_equals(a: &Path, b: &Path) {
    let out = run(&["train", "--resume", b.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(read(&a.join("episodes.csv")), read(&b.join("episodes.csv")));
    assert_eq!(without_clock(&read(&a.join("progress.csv"))), without_clock(&read(&b.join("progress.csv"))));
    assert_eq!(
        std::fs::read(a.join("checkpoints/final.safetensors")).unwrap(),
        std::fs::read(b.join("checkpoints/final.safetensors")).unwrap()
    );
}

/// issue 5 §5: a run killed midway and resumed with `--resume` ends exactly as the uninterrupted run.
fn killed_and_resumed_equals_uninterrupted(name: &str, args: &[&str]) {
    let (a, b) = (tmp(&format!("{name}-whole")), tmp(&format!("{name}-killed")));
    let with_out = |d: &Path| {
        let mut v: Vec<String> = args.iter().map(|s| s.to_string()).collect();
        v.extend(["--out".to_string(), d.to_str().unwrap().to_string()]);
        v
    };
    let whole = bin().args(with_out(&a)).output().unwrap();
    assert!(whole.status.success(), "{}", String::from_utf8_lossy(&whole.stderr));
    let mut child = bin().args(with_out(&b)).stdout(std::process::Stdio::null()).stderr(std::process::Stdio::null()).spawn().unwrap();
    let has_step = || {
        std::fs::read_dir(b.join("checkpoints"))
            .map(|d| {
                d.filter_map(|e| e.ok()).any(|e| {
                    // A finished checkpoint, not the temporary file it is written to first.
                    let n = e.file_name().to_string_lossy().to_string();
                    n.starts_with("step_") && n.ends_with(".safetensors")
                })
            })
            .unwrap_or(false)
    };
    while !has_step() {
        if child.try_wait().unwrap().is_some() {
            panic!("the run finished before it could be killed; lengthen it");
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!b.join("summary.json").exists(), "killed before the end");
    resume_equals(&a, &b);
    // A finished run cannot be resumed again.
    assert_eq!(run(&["train", "--resume", b.to_str().unwrap()]).status.code(), Some(2));
    for d in [a, b] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_killed_td3_run_resumes_exactly() {
    killed_and_resumed_equals_uninterrupted(
        "resume-td3",
        &[
            "train",
            "--algo",
            "td3",
            "--env",
            "Pendulum-v1",
            "--steps",
            "8000",
            "--seed",
            "4",
            "--set",
            "learning_starts=500",
            "--set",
            "hidden=[32,32]",
            "--set",
            "batch_size=64",
            "--set",
            "checkpoint_every=1500",
            "--set",
            "log_freq=400",
        ],
    );
}

#[test]
fn a_killed_ddpg_s_run_on_the_driving_env_resumes_exactly() {
    // The coreset sampler's state and the driving env (saved at an episode start) come back too.
    killed_and_resumed_equals_uninterrupted(
        "resume-ddpg-s",
        &[
            "train",
            "--algo",
            "ddpg-s",
            "--env",
            "MetaDrive-Tut-Hard-v0",
            "--steps",
            "4000",
            "--seed",
            "1",
            "--set",
            "learning_starts=500",
            "--set",
            "hidden=[32,32]",
            "--set",
            "checkpoint_every=1000",
            "--set",
            "refresh_every=500",
            "--set",
            "set_size=300",
            "--set",
            "num_sets=3",
            "--set",
            "log_freq=300",
        ],
    );
}

#[test]
fn killed_runs_with_2_and_4_driving_envs_resume_exactly() {
    // issue 12 §1: with several env copies one is nearly always mid-episode; the resume
    // checkpoint must still be written on time (it saves each episode's actions and replays them).
    for (algo, n) in [("td3", "2"), ("ppo", "4")] {
        let key = if algo == "ppo" { "on_policy.num_envs" } else { "loop.num_envs" };
        let num_envs = format!("{key}={n}");
        let mut args =
            vec!["train", "--algo", algo, "--env", "MetaDrive-Tut-Hard-v0", "--steps", "6000", "--seed", "3", "--set", &num_envs];
        args.extend(["--set", "hidden=[16,16]", "--set", "log_freq=500"]);
        if algo == "ppo" {
            args.extend(["--set", "n_steps=250", "--set", "n_epochs=2", "--set", "on_policy.checkpoint_every=1000"]);
        } else {
            args.extend(["--set", "learning_starts=500", "--set", "loop.checkpoint_every=1000"]);
        }
        killed_and_resumed_equals_uninterrupted(&format!("resume-{n}-envs"), &args);
    }
}

#[test]
fn a_killed_ppo_run_resumes_exactly() {
    // The on-policy loop: optimiser, observation statistics (f64), RNGs and env states come back.
    killed_and_resumed_equals_uninterrupted(
        "resume-ppo",
        &[
            "train",
            "--algo",
            "ppo",
            "--env",
            "Pendulum-v1",
            "--steps",
            "24000",
            "--seed",
            "2",
            "--set",
            "n_steps=512",
            "--set",
            "n_epochs=4",
            "--set",
            "hidden=[32,32]",
            "--set",
            "checkpoint_every=4000",
            "--set",
            "log_freq=1000",
        ],
    );
}

#[test]
fn a_killed_run_on_a_bridged_gymnasium_env_resumes_exactly() {
    // The Python worker pickles the Gymnasium env (wrappers, RNG, step counter) into the checkpoint.
    killed_and_resumed_equals_uninterrupted(
        "resume-gym",
        &[
            "train",
            "--algo",
            "td3",
            "--env",
            "gym:Pendulum-v1",
            "--steps",
            "6000",
            "--seed",
            "3",
            "--set",
            "learning_starts=500",
            "--set",
            "hidden=[32,32]",
            "--set",
            "batch_size=64",
            "--set",
            "checkpoint_every=1300",
            "--set",
            "log_freq=400",
        ],
    );
}

#[test]
fn a_bad_bridge_timeout_is_one_clear_error() {
    let d = tmp("bad-timeout");
    let out = bin()
        .env("CREST_BRIDGE_TIMEOUT_S", "soon")
        .args(["train", "--algo", "td3", "--env", "gym:Pendulum-v1", "--steps", "100", "--out", d.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("CREST_BRIDGE_TIMEOUT_S") && err.contains("soon"), "{err}");
    assert!(!d.exists(), "nothing written");
}

#[test]
fn resume_refuses_what_it_cannot_continue() {
    let d = tmp("resume-bad");
    // checkpoint_every = 0 writes no resume checkpoint.
    let out = train("td3", "1", &d, &["--set", "checkpoint_every=0"]);
    assert!(out.status.success());
    std::fs::remove_file(d.join("summary.json")).unwrap();
    let out = run(&["train", "--resume", d.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no resume checkpoint"));
    assert_eq!(run(&["train", "--resume", "/nonexistent/run"]).status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&d);

    // issue 27: a run without episodes.csv said "resuming … from step 500" and cut progress.csv
    // back before its exit 2. Now: one error line, nothing touched.
    let d = tmp("resume-no-episodes");
    assert!(train("td3", "1", &d, &["--set", "checkpoint_every=250"]).status.success());
    std::fs::remove_file(d.join("summary.json")).unwrap();
    std::fs::remove_file(d.join("episodes.csv")).unwrap();
    let progress = read(&d.join("progress.csv"));
    let out = run(&["train", "--resume", d.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.code() == Some(2) && err.lines().count() == 1 && err.contains("it has no episodes.csv"), "{err}");
    assert_eq!(read(&d.join("progress.csv")), progress);
    let _ = std::fs::remove_dir_all(&d);
}

/// issue 27: a refused run prints its one error line, without the warning a valid run with the
/// same --steps would print first.
#[test]
fn a_refused_run_prints_no_warning_before_its_error() {
    let d = tmp("warn-then-refuse");
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("other.txt"), "x").unwrap();
    let args = |out: &Path| {
        let o = out.to_str().unwrap().to_string();
        ["train", "--algo", "td3", "--env", "Pendulum-v1", "--steps", "100", "--set", "learning_starts=500", "--out", &o].map(String::from)
    };
    let out = bin().args(args(&d)).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.code() == Some(2) && err.lines().count() == 1 && err.starts_with("error:"), "{err}");
    let fresh = tmp("warn-valid");
    let out = bin().args(args(&fresh)).output().unwrap();
    assert!(out.status.success() && String::from_utf8_lossy(&out.stderr).contains("warning: --steps 100"));
    let _ = std::fs::remove_dir_all(&d);
    let _ = std::fs::remove_dir_all(&fresh);
}

/// `bench coreset` on every Gram path this CPU has: one JSON object naming the path that ran,
/// and the same selection from each on the benchmark's clustered data (the recipe of
/// docs/coreset-selection.md#selection); a path name it does not know is refused with exit code 2.
#[test]
fn bench_coreset_runs_on_every_available_path() {
    let mut selections = Vec::new();
    for path in ["auto", "amx", "avx512", "avx2", "portable"] {
        let out = run(&["bench", "coreset", "--n", "300", "--dim", "40", "--k", "8", "--runs", "2", "--path", path, "--json"]);
        if out.status.code() == Some(2) && path != "auto" && path != "portable" {
            // This CPU lacks the path: refused with one line naming it.
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(err.contains("--path") && err.trim().lines().count() == 1, "{path}: {err}");
            continue;
        }
        assert!(out.status.success(), "{path}: {}", String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert!(v["median_ms"].as_f64().unwrap() > 0.0);
        let ran = v["path"].as_str().unwrap().to_lowercase();
        if path != "auto" {
            assert_eq!(ran, path);
        }
        let idx: Vec<u64> = v["indices"].as_array().unwrap().iter().map(|i| i.as_u64().unwrap()).collect();
        assert_eq!(idx.len(), 8);
        selections.push((path, idx));
    }
    assert!(selections.len() >= 2, "auto and portable always run");
    for (path, idx) in &selections {
        assert_eq!(idx, &selections[0].1, "{path} selects differently from {}", selections[0].0);
    }
    assert_eq!(run(&["bench", "coreset", "--path", "gpu"]).status.code(), Some(2));
}

/// A 300-step TD3 run on the clone's Tut-Hard in `d`, enough to evaluate.
fn train_tut_hard_briefly(d: &Path) {
    let (env, o) = ("MetaDrive-Tut-Hard-v0", d.to_str().unwrap());
    let sets = ["--set", "learning_starts=100", "--set", "hidden=[8,8]", "--set", "batch_size=32"];
    let out = run(&[&["train", "--algo", "td3", "--env", env, "--steps", "300", "--out", o][..], &sets].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

/// A Tut-Hard run is evaluated by default on scenarios disjoint from its 20 training maps
/// (Tut-HeldOut, 1020–1049), one episode each, with its training maps reported beside.
#[test]
fn eval_defaults_to_held_out_scenarios_beside_the_training_set() {
    let d = tmp("eval-held-out");
    train_tut_hard_briefly(&d);
    let out = run(&["eval", "--run", d.to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!((v["env"].as_str(), v["episodes"].as_u64()), (Some("MetaDrive-Tut-HeldOut-v0"), Some(30)), "{v}");
    assert_eq!((v["training"]["env"].as_str(), v["training"]["episodes"].as_u64()), (Some("MetaDrive-Tut-Hard-v0"), Some(20)), "{v}");
    let text = run(&["eval", "--run", d.to_str().unwrap(), "--episodes", "2"]);
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        text.contains("held-out MetaDrive-Tut-HeldOut-v0 (scenarios 1020–1049)") && text.contains("training set MetaDrive-Tut-Hard-v0"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_run_trained_on_the_clone_evaluates_on_real_metadrive() {
    // issue 16 §4: `eval --env metadrive:ID` scores a clone-trained run on real MetaDrive. The
    // run's config pins the clone's own keys (crest_seed_exact, crest_traffic_bodies), which
    // the worker must not hand to MetaDrive: it rejects keys it does not know.
    common::venv_python();
    let d = tmp("eval-real");
    train_tut_hard_briefly(&d);
    let config = read(&d.join("config.toml"));
    assert!(config.contains("crest_traffic_bodies = \"true\"") && config.contains("crest_seed_exact = \"true\""), "{config}");
    let out = run(&["eval", "--run", d.to_str().unwrap(), "--env", "metadrive:MetaDrive-Tut-Hard-v0", "--episodes", "1", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!((v["env"].as_str(), v["episodes"].as_u64()), (Some("metadrive:MetaDrive-Tut-Hard-v0"), Some(1)), "{v}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn the_expert_on_real_metadrive_replays_its_clone_actions() {
    // A bridged id without a clone twin is one clear error, before any MetaDrive starts.
    let none = tmp("expert-bad");
    rejects(&["eval", "--expert", "--env", "metadrive:CartPole-v1"], &none, "the expert drives only driving envs, not CartPole-v1");
    // issue 26 §3: the expert reads the clone's world, so on `metadrive:ID` it drives the clone's
    // ID and the real env replays its actions. The clone side is the plain expert evaluation,
    // and a replayed episode never outlives the actions it was given.
    common::venv_python();
    let args = |env: &str| ["eval", "--expert", "--env", env, "--episodes", "2", "--seed", "3", "--json"].map(String::from);
    let out = run(&args("metadrive:MetaDrive-Safe-v0").iter().map(String::as_str).collect::<Vec<_>>());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let real: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let plain = run(&args("MetaDrive-Safe-v0").iter().map(String::as_str).collect::<Vec<_>>());
    let plain: serde_json::Value = serde_json::from_slice(&plain.stdout).unwrap();
    let clone = &real["expert_on_clone"];
    assert_eq!(clone["per_episode"], plain["per_episode"], "{real}");
    assert!(plain.get("expert_on_clone").is_none());
    for (r, c) in real["per_episode"].as_array().unwrap().iter().zip(clone["per_episode"].as_array().unwrap()) {
        assert_eq!(r["reset_seed"], c["reset_seed"]);
        let (rs, cs) = (r["steps"].as_u64().unwrap(), c["steps"].as_u64().unwrap());
        assert!(rs <= cs, "the real episode ran {rs} steps on {cs} actions: {real}");
        if r["termination"] == "actions_ended" {
            assert_eq!(rs, cs, "{real}");
        }
    }
}

#[test]
fn envs_names_the_bridged_families_and_the_driving_config_keys() {
    let out = run(&["envs"]);
    let text = String::from_utf8_lossy(&out.stdout);
    for needle in ["gym:<Gymnasium id>", "metadrive:<id>", "traffic_density", "num_scenarios", "MetaDrive-Tut-HeldOut-v0"] {
        assert!(text.contains(needle), "`crest-rl envs` lacks `{needle}`:\n{text}");
    }
}

#[test]
fn sigint_and_sigterm_write_a_resume_checkpoint_and_exit_130_and_143() {
    // issue 12 §1: a stopped run exits 128 + the signal, with a resume checkpoint written where
    // it stood (checkpoint_every = 0: no periodic one) and the resume command printed; resumed,
    // it ends exactly as the uninterrupted run.
    for (sig, code, algo) in [(libc::SIGINT, 130, "ddpg"), (libc::SIGTERM, 143, "ppo")] {
        let (a, b) = (tmp(&format!("signal-{code}-whole")), tmp(&format!("signal-{code}-stopped")));
        let mut args = vec!["train", "--algo", algo, "--env", "MetaDrive-Tut-Hard-v0", "--steps", "12000", "--seed", "5"];
        args.extend(["--set", "hidden=[16,16]", "--set", "log_freq=200"]);
        if algo == "ppo" {
            args.extend(["--set", "on_policy.num_envs=2", "--set", "n_steps=200", "--set", "n_epochs=2", "--set", "checkpoint_every=0"]);
        } else {
            args.extend(["--set", "loop.num_envs=2", "--set", "learning_starts=300", "--set", "checkpoint_every=0"]);
        }
        let with_out = |d: &Path| {
            let mut v: Vec<&str> = args.clone();
            v.extend(["--out", d.to_str().unwrap()]);
            v.into_iter().map(String::from).collect::<Vec<_>>()
        };
        let whole = bin().args(with_out(&a)).output().unwrap();
        assert!(whole.status.success(), "{}", String::from_utf8_lossy(&whole.stderr));
        let child = bin().args(with_out(&b)).stdout(std::process::Stdio::null()).stderr(std::process::Stdio::piped()).spawn().unwrap();
        // Stop it once it has logged a few progress rows.
        while std::fs::read_to_string(b.join("progress.csv")).map_or(0, |s| s.lines().count()) < 4 {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        // SAFETY: signalling our own child by PID.
        unsafe { libc::kill(child.id() as libc::pid_t, sig) };
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{err}");
        assert!(err.contains(&format!("crest-rl train --resume {}", b.display())), "{err}");
        assert!(!b.join("summary.json").exists(), "stopped before the end");
        resume_equals(&a, &b);
        for d in [a, b] {
            let _ = std::fs::remove_dir_all(d);
        }
    }
}

#[test]
fn bridged_env_keys_are_checked_before_anything_is_written() {
    // issue 12 §1: a Gymnasium kwarg the env takes but cannot use fails its first step (one
    // line, exit 2, no run dir); `metadrive:` values the clone rejects are rejected before
    // MetaDrive starts.
    common::venv_python();
    let d = tmp("bridge-keys");
    let o = d.to_str().unwrap();
    let base = ["train", "--algo", "td3", "--steps", "300", "--set", "learning_starts=100", "--out", o];
    fn with<'a>(base: &[&'a str], extra: &[&'a str]) -> Vec<&'a str> {
        base.iter().chain(extra).copied().collect()
    }
    rejects(
        &with(&base, &["--env", "gym:Pendulum-v1", "--set", "env.g=abc"]),
        &d,
        "fails its first step: env failed: gym:Pendulum-v1: TypeError",
    );
    rejects(&with(&base, &["--env", "gym:Pendulum-v1", "--set", "env.nonsense=1"]), &d, "unexpected keyword argument 'nonsense'");
    for (kv, needle) in [
        ("env.traffic_density=-3", "traffic_density must be in [0, 1], got -3"),
        ("env.map=999", "map must be 1..=100 blocks, got 999"),
        ("env.vehicle_config.lidar.num_lasers=-1", "vehicle_config.lidar.num_lasers"),
        ("env.horizon=0", "horizon must be ≥ 1"),
    ] {
        rejects(&with(&base, &["--env", "metadrive:MetaDrive-Tut-Hard-v0", "--set", kv]), &d, needle);
    }
}

#[test]
fn a_python_failure_mid_run_is_one_line_with_the_traceback_in_error_log() {
    // issue 12 §1: "Python tracebacks go to a log file in the run dir; the screen gets one line."
    // A Gymnasium env (module:id, imported by gymnasium.make) whose step fails after 150 steps.
    common::venv_python();
    let (d, m) = (tmp("py-failure"), tmp("py-failure-mod"));
    std::fs::create_dir_all(&m).unwrap();
    std::fs::write(
        m.join("crest_failing_env.py"),
        "import gymnasium as gym, numpy as np\n\
         class Failing(gym.Env):\n\
         \x20   observation_space = gym.spaces.Box(-1, 1, (2,), np.float32)\n\
         \x20   action_space = gym.spaces.Box(-1, 1, (1,), np.float32)\n\
         \x20   def reset(self, seed=None, options=None):\n\
         \x20       super().reset(seed=seed); self.t = 0\n\
         \x20       return np.zeros(2, np.float32), {}\n\
         \x20   def step(self, a):\n\
         \x20       self.t += 1\n\
         \x20       if self.t > 150: raise RuntimeError('the simulator lost its state')\n\
         \x20       return np.zeros(2, np.float32), 0.0, False, False, {}\n\
         gym.register('Failing-v0', entry_point=Failing, max_episode_steps=1000)\n",
    )
    .unwrap();
    let out = bin()
        .env("PYTHONPATH", &m)
        .args(["train", "--algo", "td3", "--env", "gym:crest_failing_env:Failing-v0", "--steps", "400"])
        .args(["--set", "learning_starts=100", "--set", "hidden=[8]", "--out", d.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    assert!(err.contains("RuntimeError: the simulator lost its state") && err.contains("error.log"), "{err}");
    let log = read(&d.join("error.log"));
    assert!(log.contains("Traceback") && log.contains("crest_failing_env.py"), "{log}");
    for p in [d, m] {
        let _ = std::fs::remove_dir_all(p);
    }
}

#[test]
fn the_checkpoint_metadata_runs_the_actor_in_numpy() {
    // issue 12 §3: the checkpoint's `__metadata__` says how to run the actor; the numpy snippet
    // of docs/checkpoints.md, run on DDPG, SAC and PPO (normalised observations) checkpoints,
    // gives crest-rl's own actions. Counters are integer tensors.
    let py = venv_python();
    let doc = read(&root().join("docs/checkpoints.md"));
    let snippet =
        doc.split("```python\n").find(|b| b.starts_with("# crest-rl: tested")).expect("the tested snippet").split("```").next().unwrap();
    let script = format!(
        "{snippet}\nimport sys\nt, m = load(sys.argv[1])\nprint(json.dumps(act(t, json.loads(m['crest.actor']), json.loads(sys.argv[2])).tolist()))\n"
    );
    let obs: Vec<f32> = (0..6).flat_map(|i| [(i as f32).cos(), (i as f32).sin(), 2.0 * i as f32 - 5.0]).collect();
    let obs_json = serde_json::to_string(&obs.chunks(3).collect::<Vec<_>>()).unwrap();
    for (algo, counter) in [("ddpg", "ddpg.updates"), ("sac", "sac.updates"), ("ppo", "pi_adam.step")] {
        let d = tmp(&format!("meta-{algo}"));
        let o = d.to_str().unwrap();
        let mut args =
            vec!["train", "--algo", algo, "--env", "Pendulum-v1", "--steps", "1200", "--seed", "3", "--out", o, "--set", "hidden=[16,16]"];
        if algo == "ppo" {
            args.extend(["--set", "normalize_obs=true", "--set", "n_steps=400"]);
        } else {
            args.extend(["--set", "learning_starts=300", "--set", "batch_size=32"]);
        }
        let out = run(&args);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let ckpt = d.join("checkpoints/final.safetensors");
        let (map, meta) = crest_nn::checkpoint::decode_with(&std::fs::read(&ckpt).unwrap()).unwrap();
        assert_eq!((meta["crest.algo"].as_str(), meta["crest.env"].as_str()), (algo, "Pendulum-v1"));
        assert_eq!((meta["crest.obs_dim"].as_str(), meta["crest.act_dim"].as_str()), ("3", "1"));
        let spec: serde_json::Value = serde_json::from_str(&meta["crest.actor"]).unwrap();
        assert_eq!(spec["sizes"], serde_json::json!([3, 16, 16, if algo == "sac" { 2 } else { 1 }]), "{spec}");
        assert_eq!(spec["action_scale"], serde_json::json!([2.0]), "{spec}");
        assert!(matches!(map[counter].data, crest_nn::checkpoint::Data::I64(ref v) if v[0] > 0), "{counter} is not a positive I64");
        // crest-rl's own actions.
        let plan = crest_cli::resolve::from_file(&d.join("config.toml")).unwrap();
        let space = crest_env::BoxSpace::new(vec![-2.0], vec![2.0]);
        let mut learner = crest_cli::cmd::common::Learner::build(&plan, 3, &space).unwrap();
        learner.import(&map).unwrap();
        let mut ours = vec![0.0f32; 6];
        learner.act(&obs, 6, &mut ours);
        let r = std::process::Command::new(&py).args(["-c", &script, ckpt.to_str().unwrap(), &obs_json]).output().unwrap();
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        let theirs: Vec<Vec<f64>> = serde_json::from_slice(&r.stdout).unwrap();
        for (k, (a, b)) in ours.iter().zip(theirs.iter().flatten()).enumerate() {
            assert!((*a as f64 - b).abs() < 1e-4, "{algo} obs {k}: crest-rl {a}, numpy {b}");
        }
        assert!(ours.iter().any(|a| a.abs() > 1e-3), "{algo}: trivial actions {ours:?}");
        let _ = std::fs::remove_dir_all(&d);
    }
}

#[test]
fn render_animates_a_trained_run_with_the_overlay_and_a_follow_camera() {
    // issue 12 §3: `render --run DIR --episode` drives the ego with the run's policy; frames
    // carry the step's numbers (top left) and a legend (bottom left); `auto` follows the ego
    // on maps too large for a readable whole-map frame.
    let py = venv_python();
    let d = tmp("render-run");
    let o = d.to_str().unwrap();
    let out = run(&[
        "train",
        "--algo",
        "ddpg",
        "--env",
        "MetaDrive-Tut-Hard-v0",
        "--steps",
        "600",
        "--seed",
        "1",
        "--out",
        o,
        "--set",
        "learning_starts=300",
        "--set",
        "hidden=[8]",
        "--set",
        "batch_size=16",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let count_frames = |gif: &Path| {
        let code = "import sys\nfrom PIL import Image\nim = Image.open(sys.argv[1]).convert('RGB')\nprint(Image.open(sys.argv[1]).n_frames, im.size[0], im.size[1], *im.getpixel((8, 8)))";
        let r = std::process::Command::new(&py).args(["-c", code, gif.to_str().unwrap()]).output().unwrap();
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        String::from_utf8_lossy(&r.stdout).split_whitespace().map(|v| v.parse::<u32>().unwrap()).collect::<Vec<_>>()
    };
    for (view, size) in [("follow", (960, 540)), ("full", (1000, 0))] {
        let gif = d.join(format!("{view}.gif"));
        let r = run(&["render", "--run", o, "--seed", "1004", "--episode", "--view", view, "--out", gif.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(r.status.success() && err.contains("ddpg policy"), "{err}");
        let v = count_frames(&gif);
        assert!(v[0] >= 2, "{view}: {v:?} frames");
        if size.1 > 0 {
            assert_eq!((v[1], v[2]), size, "{view}: size");
        } else {
            assert_eq!(v[1].max(v[2]), size.0, "{view}: long side");
        }
        // The overlay box (the theme's white marker, 85% over the ground) sits at the top left.
        assert!(v[3..].iter().all(|&c| c > 235), "{view}: top-left pixel {:?} is not the overlay", &v[3..]);
    }
    // --run draws episodes only; a run that does not exist is bad input.
    let png = d.join("x.png");
    assert_eq!(run(&["render", "--run", o, "--seed", "1004", "--out", png.to_str().unwrap()]).status.code(), Some(2));
    assert_eq!(
        run(&["render", "--run", "/nonexistent", "--seed", "1", "--episode", "--out", d.join("y.gif").to_str().unwrap()]).status.code(),
        Some(2)
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn sizes_seeds_and_output_paths_are_checked_before_any_work() {
    // issue 12: an adversarial sweep of 491 bad invocations found these panicking (capacity
    // overflow), aborting (allocation failure), hanging, or failing with exit 1 after the fact.
    let d = tmp("sizes");
    std::fs::create_dir_all(&d).unwrap();
    let file = d.join("f");
    std::fs::write(&file, b"x").unwrap();
    let o = d.join("out");
    let o = o.to_str().unwrap();
    let png = d.join("out.png");
    let png = png.to_str().unwrap();
    let under_file = file.join("o.png");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["train", "--algo", "ppo", "--env", "Pendulum-v1", "--set", "n_steps=9223372036854775807", "--out", o],
            "ppo.n_steps and ppo.batch_size must be at most",
        ),
        (
            vec!["train", "--algo", "td3", "--env", "Pendulum-v1", "--set", "loop.buffer_size=9223372036854775807", "--out", o],
            "loop.buffer_size (9223372036854775807) exceeds",
        ),
        (vec!["train", "--algo", "td3", "--env", "Pendulum-v1", "--set", "hidden=[100000000]", "--out", o], "td3.hidden allows at most"),
        (
            vec!["train", "--algo", "td3", "--env", "Pendulum-v1", "--set", "updates_per_step=1e9", "--out", o],
            "loop.updates_per_step must lie in (0, 1000]",
        ),
        (
            vec!["train", "--algo", "td3", "--env", "Pendulum-v1", "--set", "updates_per_step=0", "--out", o],
            "loop.updates_per_step must lie in (0, 1000]",
        ),
        (
            vec![
                "train",
                "--algo",
                "td3",
                "--env",
                "MetaDrive-Tut-Hard-v0",
                "--steps",
                "100000000",
                "--set",
                "buffer_size=100000000",
                "--out",
                o,
            ],
            "more than the",
        ),
        (vec!["bench", "update", "--hidden", "1000000", "--iters", "1"], "--hidden must be at most"),
        (vec!["bench", "coreset", "--n", "1000000000", "--dim", "768", "--runs", "1"], "--n must be at most"),
        (vec!["eval", "--expert", "--env", "MetaDrive-Tut-Hard-v0", "--seed", "9223372036854775808"], "9223372036854775808"),
        (
            vec!["render", "--env", "MetaDrive-Tut-Easy-v0", "--seed", "7", "--out", png],
            "lies outside MetaDrive-Tut-Easy-v0's scenarios 1000..1000",
        ),
        (vec!["render", "--env", "MetaDrive-Tut-Easy-v0", "--seed", "1000", "--out", under_file.to_str().unwrap()], "is not a directory"),
        (vec!["render", "--env", "MetaDrive-Tut-Easy-v0", "--seed", "1000", "--out", "x.jpg"], "needs a .png --out"),
        (vec!["plot", "/nonexistent", "--out", file.to_str().unwrap()], "is a file"),
        (vec!["train", "--resume", d.to_str().unwrap()], "is not a run directory"),
    ];
    for (args, needle) in cases {
        let r = run(&args);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: `{err}` lacks `{needle}`");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
    assert!(!Path::new(o).exists() && !Path::new(png).exists(), "a refused command wrote {o}");
    assert!(!d.join(".lock").exists(), "--resume of a non-run folder locked it");
    let _ = std::fs::remove_dir_all(&d);
}
