//! Commands that inspect the built-in driving simulator: `maps`, `trace`, `bench sim`.

use crate::CliError;
use crate::args::{BenchSimArgs, MapsArgs, TraceArgs};
use crate::cmd::common::{check_scenarios, drive_env, parse_seeds};
use crest_algo::rng_stream;
use crest_env::drive::DriveEnv;
use crest_env::{Env, Event};
use crest_runlog::csv::Cell;
use rand::Rng;
use std::time::Instant;

/// One scenario of `crest-rl maps`.
#[derive(serde::Serialize)]
struct MapRow {
    seed: u64,
    blocks: String,
    lane_num: usize,
    /// [m]
    lane_width: f64,
    /// [m]
    route_length: f64,
    traffic: usize,
    spawn_lane: String,
}

/// `crest-rl maps`: per scenario seed, the map and traffic MetaDrive would build, one row at a
/// time as it is built. Seeds outside the env's scenarios are an error.
pub fn maps(a: MapsArgs) -> Result<(), CliError> {
    let mut env = drive_env(&a.env, &a.set)?;
    let seeds = parse_seeds(&a.seeds)?;
    check_scenarios(&env, &a.env, &format!("--seeds {}", a.seeds), *seeds.start(), *seeds.end())?;
    let mut obs = vec![0.0f32; env.observation_space().dim()];
    if a.json {
        print!("[");
    } else {
        println!(
            "{:>8} {:<12} {:>8} {:>10} {:>16} {:>8}  spawn_lane",
            "seed", "blocks", "lane_num", "lane_width", "route_length_m", "traffic"
        );
    }
    for (k, seed) in seeds.enumerate() {
        env.reset(Some(seed), &mut obs).map_err(|e| CliError::runtime(e.to_string()))?;
        let w = env.world().expect("reset builds a world");
        let m = w.map();
        let spawn = w.network().lane_index(w.spawn_lane());
        let r = MapRow {
            seed,
            blocks: m.block_string(),
            lane_num: m.lane_num,
            lane_width: m.lane_width,
            route_length: m.route.length,
            traffic: w.traffic().all_cars().len(),
            spawn_lane: format!("{}->{}:{}", spawn.from, spawn.to, spawn.id),
        };
        if a.json {
            print!("{}{}", if k > 0 { "," } else { "" }, serde_json::to_string(&r).expect("rows serialise"));
        } else {
            println!(
                "{:>8} {:<12} {:>8} {:>10.2} {:>16.1} {:>8}  {}",
                r.seed, r.blocks, r.lane_num, r.lane_width, r.route_length, r.traffic, r.spawn_lane
            );
        }
    }
    if a.json {
        println!("]");
    }
    Ok(())
}

/// `crest-rl trace`: replays an action CSV open-loop and writes the ego's state per step.
pub fn trace(a: TraceArgs) -> Result<(), CliError> {
    let mut env = drive_env(&a.env, &a.set)?;
    let text =
        crest_runlog::read_text(&a.actions).map_err(|e| CliError::input(format!("cannot read --actions {}: {e}", a.actions.display())))?;
    let actions = parse_actions(&text).map_err(|e| CliError::input(format!("--actions {}: {e}", a.actions.display())))?;
    crate::cmd::check_new_file("--out", &a.out)?;
    check_scenarios(&env, &a.env, &format!("--seed {}", a.seed), a.seed, a.seed)?;
    let mut obs = vec![0.0f32; env.observation_space().dim()];
    env.reset(Some(a.seed), &mut obs).map_err(|e| CliError::runtime(e.to_string()))?;
    let mut header = vec!["step", "x", "y", "heading", "speed_km_h", "reward", "terminated", "truncated"];
    header.extend(Event::ALL.iter().map(|e| e.name()));
    let ego_row = |env: &DriveEnv, step: u64, s: Option<crest_env::Step>| -> Vec<Cell> {
        let v = env.ego().expect("reset builds a world");
        let p = v.position();
        let mut row = vec![step.into(), p.x.into(), p.y.into(), v.heading().into(), v.speed_km_h().into()];
        row.push(s.map(|s| s.reward).into());
        row.push(s.map(|s| s.terminated).into());
        row.push(s.map(|s| s.truncated).into());
        row.extend(Event::ALL.iter().map(|e| s.map(|s| s.info.events.contains(*e)).into()));
        row
    };
    crate::cmd::common::write_new_file("--out", &a.out, |tmp| {
        let io = |e: std::io::Error| CliError::runtime(format!("{}: {e}", a.out.display()));
        let mut w = crest_runlog::CsvWriter::create(tmp, &header).map_err(io)?;
        w.row(&ego_row(&env, 0, None)).map_err(io)?;
        for (k, act) in actions.iter().enumerate() {
            let s = env.step(act, &mut obs).map_err(|e| CliError::input(format!("--actions row {}: {e}", k + 1)))?;
            w.row(&ego_row(&env, k as u64 + 1, Some(s))).map_err(io)?;
            if s.done() {
                break;
            }
        }
        Ok(())
    })
}

/// Reads a CSV with a `steering,throttle` header into actions.
pub fn parse_actions(text: &str) -> Result<Vec<[f32; 2]>, String> {
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header: Vec<&str> = lines.next().ok_or("empty file")?.split(',').map(str::trim).collect();
    let col = |name: &str| header.iter().position(|h| *h == name).ok_or(format!("no `{name}` column (header: {})", header.join(",")));
    let (si, ti) = (col("steering")?, col("throttle")?);
    if let Some(dup) = header.iter().enumerate().find(|(i, h)| header[..*i].contains(h)).map(|(_, h)| h) {
        return Err(format!("column `{dup}` appears twice"));
    }
    lines
        .enumerate()
        .map(|(k, l)| {
            let f: Vec<&str> = l.split(',').map(str::trim).collect();
            if f.len() > header.len() {
                return Err(format!("row {} has {} fields, the header {}", k + 1, f.len(), header.len()));
            }
            let num = |i: usize| -> Result<f32, String> {
                let v: f32 = f
                    .get(i)
                    .ok_or(format!("row {} is short", k + 1))?
                    .parse()
                    .map_err(|_| format!("row {}: `{}` is not a number", k + 1, f[i]))?;
                if v.is_finite() { Ok(v) } else { Err(format!("row {}: {v} is not finite", k + 1)) }
            };
            Ok([num(si)?, num(ti)?])
        })
        .collect()
}

/// `crest-rl bench sim`: env steps per second with uniform random actions, resets included.
pub fn bench_sim(a: BenchSimArgs) -> Result<(), CliError> {
    if a.steps == 0 {
        return Err(CliError::input("--steps must be positive"));
    }
    let keys = crate::cmd::common::parse_sets(&a.set)?;
    // A driving env's reset seed names a scenario: one outside them is refused, as maps, trace
    // and render refuse it, and none given means the first.
    let mut reset_seed = a.seed.unwrap_or(0);
    if crest_env::drive::DriveConfig::preset(&a.env).is_some() {
        let drive = drive_env(&a.env, &a.set)?;
        match a.seed {
            Some(s) => check_scenarios(&drive, &a.env, &format!("--seed {s}"), s, s)?,
            None => reset_seed = drive.config().start_seed,
        }
    }
    let mut env = crate::cmd::common::open_env(&a.env, &keys)?;
    let (d, k) = (env.observation_space().dim(), env.action_space().dim());
    let space = env.action_space().clone();
    let mut obs = vec![0.0f32; d];
    let mut act = vec![0.0f32; k];
    let mut rng = rng_stream(a.seed.unwrap_or(0), 1);
    env.reset(Some(reset_seed), &mut obs).map_err(|e| CliError::runtime(e.to_string()))?;
    let (mut episodes, start) = (0u64, Instant::now());
    for _ in 0..a.steps {
        act.iter_mut().zip(space.low.iter().zip(&space.high)).for_each(|(v, (l, h))| *v = rng.random_range(*l..=*h));
        let s = env.step(&act, &mut obs).map_err(|e| CliError::runtime(e.to_string()))?;
        if s.done() {
            episodes += 1;
            env.reset(None, &mut obs).map_err(|e| CliError::runtime(e.to_string()))?;
        }
    }
    let wall = start.elapsed().as_secs_f64();
    let sps = a.steps as f64 / wall.max(1e-9);
    if a.json {
        println!("{}", serde_json::json!({"env": a.env, "steps": a.steps, "episodes": episodes, "wall_s": wall, "steps_per_s": sps}));
    } else {
        println!(
            "{}: {} random-action steps ({episodes} episodes, resets included) in {wall:.3} s = {sps:.0} steps/s on one thread",
            a.env, a.steps
        );
    }
    Ok(())
}
