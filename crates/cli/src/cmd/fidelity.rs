//! `crest-rl fidelity`: the clone (crest-sim) against real MetaDrive on the same scenarios.
//!
//! ```text
//!   1. export   python/export_scenario.py (.venv): MetaDrive-Tut-Hard-v0 per seed → JSON
//!               (blocks, lanes, route, spawn, traffic initial states)
//!   2. stats    real vs clone-generated (crest-rl maps): blocks, route length, traffic count
//!   3. import   JSON → crest_sim::import::ScenarioSpec → Map + ego + traffic
//!   4. actions  per seed: random (uniform box), random with throttle ≥ 0, the clone's
//!               expert on the imported map (no traffic), the expert with MetaDrive's traffic
//!   5. replay   the same actions in MetaDrive (traffic_density 0, resp. default traffic)
//!   6. compare  position / heading drift at steps 10, 50, 100, speed error, termination reason
//!   7. state    MetaDrive's recorded states (the exporter's `record`) put into the clone step by
//!      replay   step (DriveEnv::replay_step); observation per dimension, reward, events and
//!               navigation compared with MetaDrive's
//!   → Markdown report (--out), optional JSON on stdout (--json)
//! ```

use crate::CliError;
use crate::cmd::drive::parse_seeds;
use crest_env::drive::{DriveConfig, DriveEnv, ReplayStep, reward, step_events};
use crest_env::{Env, Event};
use crest_sim::expert::{Expert, ExpertConfig};
use crest_sim::geom::{Vec2, wrap_angle};
use crest_sim::import::{BlockSpec, LaneGeometry, LaneSpec, RoadSpec, Scenario, ScenarioSpec, VehicleSpec, import};
use crest_sim::navigation::Navigation;
use crest_sim::road::{LineType, WidthProfile};
use crest_sim::traffic::TrafficConfig;
use crest_sim::vehicle::{KinematicState, VehicleClass};
use crest_sim::world::World;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{Value, json};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::{Command, Stdio};

/// The exporter, relative to the repo root.
pub const EXPORT_SCRIPT: &str = "python/export_scenario.py";
/// The env compared (the course's Hard env; its scenarios are seeds 1000–1019).
pub const ENV_ID: &str = "MetaDrive-Tut-Hard-v0";
/// Steps at which drift is reported.
const DRIFT_AT: [usize; 3] = [10, 50, 100];

/// `crest-rl fidelity`.
#[derive(Debug, clap::Args)]
pub struct FidelityArgs {
    /// Scenario seeds of MetaDrive-Tut-Hard-v0, `A..B` inclusive (e.g. 1000..1019) or one seed.
    #[arg(long, default_value = "1000..1019")]
    pub seeds: String,
    /// Steps per open-loop action sequence.
    #[arg(long, default_value_t = 200)]
    pub steps: u64,
    /// Markdown report to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Also print all numbers as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs the exporter on `request` (see the script's docs) and returns its JSON output.
pub fn run_exporter(request: &Value) -> Result<Value, CliError> {
    let root = crest_bridge::find_root().map_err(|e| CliError::runtime(e.to_string()))?;
    let python = crest_bridge::find_python(&root);
    let script = root.join(EXPORT_SCRIPT);
    if !python.is_file() {
        return Err(CliError::runtime(format!("no Python at {}: run scripts/setup-python", python.display())));
    }
    static COUNTER: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("crest-fidelity-{}-{n}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| CliError::runtime(format!("{}: {e}", dir.display())))?;
    let (req, out) = (dir.join("request.json"), dir.join("out.json"));
    let result = (|| {
        std::fs::write(&req, request.to_string()).map_err(|e| CliError::runtime(format!("{}: {e}", req.display())))?;
        let o = Command::new(&python)
            .arg(&script)
            .arg(&req)
            .arg(&out)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .output()
            .map_err(|e| CliError::runtime(format!("cannot run {}: {e}", python.display())))?;
        if !o.status.success() {
            let err = String::from_utf8_lossy(&o.stderr);
            let tail: Vec<&str> = err.lines().rev().take(12).collect();
            let tail: Vec<&str> = tail.into_iter().rev().collect();
            return Err(CliError::runtime(format!("{EXPORT_SCRIPT} failed ({}):\n{}", o.status, tail.join("\n"))));
        }
        let text = std::fs::read_to_string(&out).map_err(|e| CliError::runtime(format!("{}: {e}", out.display())))?;
        serde_json::from_str(&text).map_err(|e| CliError::runtime(format!("{}: {e}", out.display())))
    })();
    let _ = std::fs::remove_dir_all(&dir);
    result
}

fn num(v: &Value, key: &str) -> Result<f64, String> {
    v.get(key).and_then(Value::as_f64).ok_or_else(|| format!("missing number `{key}`"))
}

fn text<'a>(v: &'a Value, key: &str) -> Result<&'a str, String> {
    v.get(key).and_then(Value::as_str).ok_or_else(|| format!("missing string `{key}`"))
}

fn vec2(v: &Value, key: &str) -> Result<Vec2, String> {
    let a = v.get(key).and_then(Value::as_array).ok_or_else(|| format!("missing point `{key}`"))?;
    match a.as_slice() {
        [x, y] => Ok(Vec2::new(x.as_f64().ok_or("bad x")?, y.as_f64().ok_or("bad y")?)),
        _ => Err(format!("`{key}` is not [x, y]")),
    }
}

fn line_type(name: &str) -> Result<LineType, String> {
    Ok(match name {
        "none" => LineType::None,
        "broken_white" => LineType::BrokenWhite,
        "broken_yellow" => LineType::BrokenYellow,
        "solid_white" => LineType::SolidWhite,
        "solid_yellow" => LineType::SolidYellow,
        "side" => LineType::Side,
        o => return Err(format!("unknown line type `{o}`")),
    })
}

fn lane_spec(v: &Value) -> Result<LaneSpec, String> {
    let geometry = match text(v, "type")? {
        "straight" => LaneGeometry::Straight { start: vec2(v, "start")?, end: vec2(v, "end")? },
        "circular" => LaneGeometry::Circular {
            center: vec2(v, "center")?,
            radius: num(v, "radius")?,
            start_phase: num(v, "start_phase")?,
            angle: num(v, "angle")?,
            clockwise: v.get("clockwise").and_then(Value::as_bool).ok_or("missing `clockwise`")?,
        },
        o => return Err(format!("unknown lane type `{o}`")),
    };
    let lines = v.get("line_types").and_then(Value::as_array).ok_or("missing `line_types`")?;
    let [l, r] = lines.as_slice() else { return Err("`line_types` is not [left, right]".into()) };
    let profile = match v.get("profile").and_then(Value::as_str).unwrap_or("constant") {
        "constant" => WidthProfile::Constant,
        "extend" => WidthProfile::Extend,
        "shrink" => WidthProfile::Shrink,
        o => return Err(format!("unknown profile `{o}`")),
    };
    Ok(LaneSpec {
        geometry,
        width: num(v, "width")?,
        lines: [line_type(l.as_str().ok_or("bad line")?)?, line_type(r.as_str().ok_or("bad line")?)?],
        profile,
        speed_limit_kmh: v.get("speed_limit").and_then(Value::as_f64).unwrap_or(crest_sim::road::lane::NO_SPEED_LIMIT_KMH),
    })
}

fn vehicle_spec(v: &Value) -> Result<VehicleSpec, String> {
    let lane = v.get("lane").and_then(Value::as_array).ok_or("missing `lane`")?;
    let [f, t, i] = lane.as_slice() else { return Err("`lane` is not [from, to, index]".into()) };
    let p = v.get("params").ok_or("missing `params`")?;
    let class = text(v, "class")?;
    Ok(VehicleSpec {
        lane: (
            f.as_str().ok_or("bad lane")?.to_string(),
            t.as_str().ok_or("bad lane")?.to_string(),
            i.as_u64().ok_or("bad lane index")? as usize,
        ),
        longitude: num(v, "longitude")?,
        lateral: num(v, "lateral")?,
        heading: num(v, "heading")?,
        class: VehicleClass::from_key(class).ok_or_else(|| format!("unknown vehicle class `{class}`"))?,
        max_engine_force: num(p, "max_engine_force")?,
        max_brake_force: num(p, "max_brake_force")?,
        wheel_friction: p.get("wheel_friction").and_then(Value::as_f64),
        max_steering_deg: p.get("max_steering").and_then(Value::as_f64),
        block: v.get("block").and_then(Value::as_u64).unwrap_or(0) as u16,
    })
}

/// Converts one exported scenario (an element of the exporter's `scenarios`) to the
/// simulator's plain import structs.
pub fn scenario_spec(v: &Value) -> Result<ScenarioSpec, String> {
    let arr = |key: &str| v.get(key).and_then(Value::as_array).ok_or_else(|| format!("missing list `{key}`"));
    let roads = arr("roads")?
        .iter()
        .map(|r| {
            let lanes = r.get("lanes").and_then(Value::as_array).ok_or("missing `lanes`")?;
            Ok(RoadSpec {
                from: text(r, "from")?.to_string(),
                to: text(r, "to")?.to_string(),
                lanes: lanes.iter().map(lane_spec).collect::<Result<_, String>>()?,
            })
        })
        .collect::<Result<Vec<_>, String>>()?;
    let blocks = arr("block_list")?
        .iter()
        .map(|b| {
            let id = text(b, "id")?.chars().next().ok_or("empty block id")?;
            let config = b
                .get("config")
                .and_then(Value::as_object)
                .map(|m| m.iter().filter_map(|(k, x)| x.as_f64().map(|x| (k.clone(), x))).collect())
                .unwrap_or_default();
            let sockets = b
                .get("sockets")
                .and_then(Value::as_array)
                .ok_or("missing `sockets`")?
                .iter()
                .map(|s| match s.as_array().map(Vec::as_slice) {
                    Some([a, b]) => Ok((a.as_str().unwrap_or("").to_string(), b.as_str().unwrap_or("").to_string())),
                    _ => Err("socket is not [from, to]".to_string()),
                })
                .collect::<Result<_, String>>()?;
            Ok(BlockSpec { id, config, sockets })
        })
        .collect::<Result<Vec<_>, String>>()?;
    Ok(ScenarioSpec {
        seed: v.get("seed").and_then(Value::as_u64).ok_or("missing `seed`")?,
        lane_width: num(v, "lane_width")?,
        lane_num: v.get("lane_num").and_then(Value::as_u64).ok_or("missing `lane_num`")? as usize,
        blocks,
        roads,
        route: arr("route")?.iter().map(|n| n.as_str().map(str::to_string).ok_or("bad route node")).collect::<Result<_, _>>()?,
        ego: vehicle_spec(v.get("ego").ok_or("missing `ego`")?)?,
        traffic: arr("traffic")?.iter().map(vehicle_spec).collect::<Result<_, _>>()?,
    })
}

/// Imports one exported scenario.
pub fn import_json(v: &Value) -> Result<Scenario, String> {
    import(&scenario_spec(v)?).map_err(|e| e.to_string())
}

/// One state of an open-loop trajectory.
#[derive(Debug, Clone, Copy)]
struct State {
    pos: Vec2,
    heading: f64,
    speed_kmh: f64,
}

/// An open-loop run: states (0 = start), the actions used, and how it ended.
#[derive(Debug, Clone)]
struct Traj {
    states: Vec<State>,
    actions: Vec<[f64; 2]>,
    reason: String,
}

/// Termination reason of a done step's events, MetaDrive's priority (crash before out of road).
fn reason_of(names: &[&str]) -> String {
    for n in ["arrive_dest", "crash_vehicle", "crash_object", "crash_building", "out_of_road", "crash_sidewalk", "max_step"] {
        if names.contains(&n) {
            return n.to_string();
        }
    }
    "other".to_string()
}

/// Runs the clone open loop: `actions`, or the expert when `None`, for at most `steps` steps.
fn run_clone(mut world: World, actions: Option<&[[f64; 2]]>, steps: usize, cfg: &DriveConfig) -> Traj {
    let state = |w: &World| State { pos: w.ego().position(), heading: w.ego().heading(), speed_kmh: w.ego().speed_km_h() };
    let mut nav = Navigation::new(world.map(), world.ego().position(), world.ego().heading());
    let mut expert = Expert::new(&ExpertConfig::default());
    let mut t = Traj { states: vec![state(&world)], actions: Vec::new(), reason: "none".into() };
    for k in 0..steps {
        let a = match actions {
            Some(a) => match a.get(k) {
                Some(a) => *a,
                None => break,
            },
            None => expert.act(&world, &nav),
        };
        let crash = world.step(a);
        nav.update(world.map(), world.ego().position(), world.ego().heading());
        t.actions.push(a);
        t.states.push(state(&world));
        let ev = step_events(&world, &nav, &crash, cfg);
        let (term, trunc) = reward::done(ev, cfg);
        if term || trunc {
            let names: Vec<&str> = ev.iter().map(Event::name).collect();
            t.reason = reason_of(&names);
            break;
        }
    }
    t
}

/// A MetaDrive rollout of the exporter as a trajectory.
fn md_traj(steps: &Value) -> Result<Traj, String> {
    let steps = steps.as_array().ok_or("rollout is not a list")?;
    let mut t = Traj { states: Vec::new(), actions: Vec::new(), reason: "none".into() };
    for s in steps {
        t.states.push(State { pos: Vec2::new(num(s, "x")?, num(s, "y")?), heading: num(s, "heading")?, speed_kmh: num(s, "speed_kmh")? });
        let done =
            s.get("terminated").and_then(Value::as_bool).unwrap_or(false) || s.get("truncated").and_then(Value::as_bool).unwrap_or(false);
        if done {
            let ev = s.get("events").and_then(Value::as_object);
            let names: Vec<&str> =
                ev.map(|m| m.iter().filter(|(_, v)| v.as_bool() == Some(true)).map(|(k, _)| k.as_str()).collect()).unwrap_or_default();
            t.reason = reason_of(&names);
        }
    }
    Ok(t)
}

/// Comparison of two trajectories of the same actions.
#[derive(Debug, Clone)]
struct Cmp {
    /// (position drift [m], heading drift [deg]) at each of [`DRIFT_AT`], when both got there.
    drift: [Option<(f64, f64)>; 3],
    /// Mean |speed difference| over the common steps [km/h].
    speed_err: f64,
    md_steps: usize,
    clone_steps: usize,
    md_reason: String,
    clone_reason: String,
}

fn compare(md: &Traj, cl: &Traj) -> Cmp {
    let n = md.states.len().min(cl.states.len());
    let at = |k: usize| {
        (k < n).then(|| {
            let (a, b) = (md.states[k], cl.states[k]);
            ((a.pos - b.pos).norm(), wrap_angle(a.heading - b.heading).abs().to_degrees())
        })
    };
    let speed_err =
        if n > 1 { (1..n).map(|k| (md.states[k].speed_kmh - cl.states[k].speed_kmh).abs()).sum::<f64>() / (n - 1) as f64 } else { 0.0 };
    Cmp {
        drift: DRIFT_AT.map(at),
        speed_err,
        md_steps: md.states.len() - 1,
        clone_steps: cl.states.len() - 1,
        md_reason: md.reason.clone(),
        clone_reason: cl.reason.clone(),
    }
}

fn mean(xs: impl Iterator<Item = f64>) -> (f64, f64, usize) {
    let v: Vec<f64> = xs.collect();
    if v.is_empty() {
        return (f64::NAN, f64::NAN, 0);
    }
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (m, v.iter().copied().fold(f64::NEG_INFINITY, f64::max), v.len())
}

/// The sequences compared, in request order.
const SEQS: [&str; 3] = ["random", "random_fwd", "expert"];

/// `crest-rl fidelity`.
pub fn run(a: FidelityArgs) -> Result<(), CliError> {
    let seeds: Vec<u64> = parse_seeds(&a.seeds)?.collect();
    if a.steps == 0 {
        return Err(CliError::input("--steps must be positive"));
    }
    if a.out.exists() {
        return Err(CliError::input(format!("--out {} exists; choose a new file", a.out.display())));
    }
    if let Some(d) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d).map_err(|e| CliError::input(format!("--out {}: {e}", a.out.display())))?;
    }
    let steps = a.steps as usize;
    let t0 = std::time::Instant::now();
    // 1. Export with MetaDrive's default traffic.
    eprintln!("fidelity: exporting {} scenarios from MetaDrive", seeds.len());
    let real = run_exporter(&json!({"env": ENV_ID, "seeds": seeds}))?;
    let real_sc = real["scenarios"].as_array().cloned().unwrap_or_default();
    if real_sc.len() != seeds.len() {
        return Err(CliError::runtime("exporter returned the wrong number of scenarios"));
    }
    // 2. Map statistics of the clone's own generator.
    let mut env = DriveEnv::from_id(ENV_ID, []).map_err(|e| CliError::runtime(e.to_string()))?;
    let mut obs = vec![0.0f32; env.observation_space().dim()];
    let mut stats = Vec::new();
    for (seed, r) in seeds.iter().zip(&real_sc) {
        env.reset(Some(*seed), &mut obs).map_err(|e| CliError::runtime(e.to_string()))?;
        let w = env.world().expect("reset builds a world");
        let spawn = w.network().lane_index(w.spawn_lane());
        stats.push(json!({
            "seed": seed,
            "real": {"blocks": r["blocks"], "route_length": r["route_length"], "traffic": r["traffic"].as_array().map_or(0, Vec::len),
                     "spawn_lane": r["ego"]["lane"][2]},
            "clone": {"blocks": w.map().block_string(), "route_length": w.map().route.length, "traffic": w.traffic().all_cars().len(),
                      "spawn_lane": spawn.id},
        }));
    }
    // 3. Import, 4. the clone's runs.
    let drive_cfg = DriveConfig::preset(ENV_ID).expect("preset");
    let no_traffic = TrafficConfig { density: 0.0, ..TrafficConfig::default() };
    let traffic_cfg = TrafficConfig::default();
    let mut imported = Vec::new();
    let mut clone_runs: Vec<Vec<Traj>> = Vec::new();
    let mut clone_traffic_runs: Vec<Traj> = Vec::new();
    let mut random_inputs: Vec<[Vec<[f64; 2]>; 2]> = Vec::new();
    for (seed, r) in seeds.iter().zip(&real_sc) {
        let sc = import_json(r).map_err(|e| CliError::runtime(format!("seed {seed}: import: {e}")))?;
        let mut rng = ChaCha8Rng::seed_from_u64(*seed);
        let random: Vec<[f64; 2]> = (0..steps).map(|_| [rng.random_range(-1.0..=1.0), rng.random_range(-1.0..=1.0)]).collect();
        let fwd: Vec<[f64; 2]> = (0..steps).map(|_| [rng.random_range(-1.0..=1.0), rng.random_range(0.0..=1.0)]).collect();
        let world = || sc.world(&no_traffic, *seed, false).map_err(|e| CliError::runtime(format!("seed {seed}: {e}")));
        let runs = vec![
            run_clone(world()?, Some(&random), steps, &drive_cfg),
            run_clone(world()?, Some(&fwd), steps, &drive_cfg),
            run_clone(world()?, None, steps, &drive_cfg),
        ];
        let wt = sc.world(&traffic_cfg, *seed, true).map_err(|e| CliError::runtime(format!("seed {seed}: {e}")))?;
        clone_traffic_runs.push(run_clone(wt, None, steps, &drive_cfg));
        clone_runs.push(runs);
        // MetaDrive gets the whole random sequences; the expert's only as far as it drove.
        random_inputs.push([random, fwd]);
        imported.push(sc);
    }
    // 5. The same actions in MetaDrive: without traffic, then the traffic expert with traffic.
    eprintln!("fidelity: replaying {} action sequences in MetaDrive", seeds.len() * 4);
    let mut rollouts = serde_json::Map::new();
    for ((seed, runs), rnd) in seeds.iter().zip(&clone_runs).zip(&random_inputs) {
        rollouts.insert(seed.to_string(), json!([rnd[0], rnd[1], runs[2].actions]));
    }
    let md0 = run_exporter(
        &json!({"env": ENV_ID, "seeds": seeds, "overrides": [["traffic_density", "0"]], "rollouts": rollouts, "record": true}),
    )?;
    let mut rollouts = serde_json::Map::new();
    for (seed, t) in seeds.iter().zip(&clone_traffic_runs) {
        rollouts.insert(seed.to_string(), json!([t.actions]));
    }
    let md1 = run_exporter(&json!({"env": ENV_ID, "seeds": seeds, "rollouts": rollouts, "record": true}))?;
    // 6. Compare.
    let mut rows = Vec::new();
    let mut cmps: Vec<Vec<Cmp>> = vec![Vec::new(); SEQS.len() + 1];
    let mut spawn_mismatch = Vec::new();
    for (i, seed) in seeds.iter().enumerate() {
        let s0 = &md0["scenarios"][i];
        let s1 = &md1["scenarios"][i];
        for (name, s) in [("traffic_density=0", s0), ("traffic", s1)] {
            if s["ego"] != real_sc[i]["ego"] {
                spawn_mismatch.push(format!("{seed} ({name})"));
            }
        }
        let md_route = real_sc[i]["route_length"].as_f64().unwrap_or(f64::NAN);
        let mut row = json!({"seed": seed, "blocks": real_sc[i]["blocks"], "route_length_real": md_route,
                             "route_length_imported": imported[i].map.route.length});
        let mut seq_rows = Vec::new();
        for (k, name) in SEQS.iter().chain(["expert+traffic"].iter()).enumerate() {
            let md = if k < SEQS.len() { &s0["rollouts"][k] } else { &s1["rollouts"][0] };
            let md = md_traj(md).map_err(|e| CliError::runtime(format!("seed {seed}: {e}")))?;
            let cl = if k < SEQS.len() { &clone_runs[i][k] } else { &clone_traffic_runs[i] };
            let c = compare(&md, cl);
            seq_rows.push(json!({
                "seq": name, "drift": c.drift.iter().zip(DRIFT_AT).map(|(d, at)| json!({"step": at, "pos_m": d.map(|d| d.0), "heading_deg": d.map(|d| d.1)})).collect::<Vec<_>>(),
                "speed_err_kmh": c.speed_err, "steps_real": c.md_steps, "steps_clone": c.clone_steps,
                "reason_real": c.md_reason, "reason_clone": c.clone_reason,
            }));
            cmps[k].push(c);
        }
        row["open_loop"] = Value::Array(seq_rows);
        rows.push(row);
    }
    // 7. State replay: MetaDrive's recorded states put into the clone, step by step.
    eprintln!("fidelity: replaying MetaDrive's recorded states in the clone");
    let mut rep = ReplayStats::new(SEQS.len() + 1, drive_cfg.obs_dim());
    let mut env = DriveEnv::from_id(ENV_ID, []).map_err(|e| CliError::runtime(e.to_string()))?;
    for (i, seed) in seeds.iter().enumerate() {
        for k in 0..=SEQS.len() {
            let (s, r) = if k < SEQS.len() {
                (&md0["scenarios"][i], &md0["scenarios"][i]["rollouts"][k])
            } else {
                (&md1["scenarios"][i], &md1["scenarios"][i]["rollouts"][0])
            };
            replay(&mut env, s, r, &traffic_cfg, *seed, k, &mut rep).map_err(|e| CliError::runtime(format!("seed {seed}: replay: {e}")))?;
        }
    }
    let report =
        render(&seeds, &stats, &rows, &cmps, &spawn_mismatch, a.steps, &real["metadrive_version"], t0.elapsed().as_secs_f64(), &rep);
    std::fs::write(&a.out, report).map_err(|e| CliError::runtime(format!("{}: {e}", a.out.display())))?;
    eprintln!("fidelity: wrote {} in {:.0} s", a.out.display(), t0.elapsed().as_secs_f64());
    if a.json {
        println!(
            "{}",
            json!({"env": ENV_ID, "steps": a.steps, "map_stats": stats, "scenarios": rows, "spawn_mismatch": spawn_mismatch,
                   "state_replay": rep.to_json()})
        );
    }
    Ok(())
}

/// Tolerance of the state replay's agreement fractions.
const REPLAY_TOL: f64 = 1e-3;
/// MetaDrive's event keys compared by the state replay (the exporter's `EVENTS`).
const REPLAY_EVENTS: [&str; 7] =
    ["crash_vehicle", "crash_object", "crash_building", "crash_sidewalk", "out_of_road", "arrive_dest", "max_step"];
/// Observation groups of the default 259-d layout (crest_env::drive::obs): name, first index, end.
const OBS_GROUPS: [(&str, usize, usize); 10] = [
    ("ego: road borders d_left, d_right (0–1)", 0, 2),
    ("ego: heading diff (2)", 2, 3),
    ("ego: speed (3)", 3, 4),
    ("ego: steering (4)", 4, 5),
    ("ego: last action (5–6)", 5, 7),
    ("ego: yaw rate (7)", 7, 8),
    ("ego: lateral offset in lane (8)", 8, 9),
    ("navigation: checkpoint 1 (9–13)", 9, 14),
    ("navigation: checkpoint 2 (14–18)", 14, 19),
    ("lidar (19–258)", 19, 259),
];

/// Name of index `i` of the default 259-d observation.
fn obs_dim_name(i: usize) -> String {
    const EGO: [&str; 9] =
        ["d_left", "d_right", "heading_diff", "speed", "steering", "last_steer", "last_throttle", "yaw_rate", "lane_offset"];
    const NAVI: [&str; 5] = ["x_fwd", "y_left", "bend_radius", "direction", "angle"];
    match i {
        0..=8 => EGO[i].to_string(),
        9..=18 => format!("ckpt{}.{}", (i - 9) / 5 + 1, NAVI[(i - 9) % 5]),
        _ => format!("lidar[{}] ({:.1}°)", i - 19, (i - 19) as f64 * 1.5),
    }
}

/// Absolute errors: count, count within [`REPLAY_TOL`], sum, max and where the max was.
#[derive(Debug, Clone, Default)]
struct ErrStat {
    n: u64,
    within: u64,
    sum: f64,
    max: f64,
    at: String,
}

impl ErrStat {
    fn add(&mut self, err: f64, at: impl FnOnce() -> String) {
        let err = if err.is_nan() { f64::INFINITY } else { err };
        self.n += 1;
        self.within += u64::from(err <= REPLAY_TOL);
        self.sum += err;
        if err > self.max || self.n == 1 {
            self.max = err;
            self.at = at();
        }
    }
    fn merge(&mut self, o: &ErrStat) {
        if o.n == 0 {
            return;
        }
        if o.max > self.max || self.n == 0 {
            self.max = o.max;
            self.at.clone_from(&o.at);
        }
        self.n += o.n;
        self.within += o.within;
        self.sum += o.sum;
    }
    fn mean(&self) -> f64 {
        if self.n == 0 { f64::NAN } else { self.sum / self.n as f64 }
    }
    fn frac(&self) -> f64 {
        if self.n == 0 { f64::NAN } else { self.within as f64 / self.n as f64 }
    }
    fn to_json(&self) -> Value {
        json!({"n": self.n, "within_1e-3": self.within, "mean": self.mean(), "max": self.max, "max_at": self.at})
    }
}

/// One event's agreement over the replayed steps.
#[derive(Debug, Clone, Default)]
struct EventStat {
    real: u64,
    clone: u64,
    differ: u64,
    examples: Vec<String>,
}

/// Everything the state replay measured, per sequence (index into the report's sequence names).
#[derive(Debug, Clone)]
struct ReplayStats {
    dim: usize,
    /// `[sequence][obs index]`.
    obs: Vec<Vec<ErrStat>>,
    /// Lidar rays where either side sees something (< 1), per sequence.
    lidar_hit: Vec<ErrStat>,
    /// Reward of every replayed step, per sequence.
    reward: Vec<ErrStat>,
    /// Reward of the steps without any event on either side, per sequence.
    reward_dense: Vec<ErrStat>,
    events: Vec<EventStat>,
    rollouts: Vec<usize>,
    steps: Vec<usize>,
    /// (same reference road, same current lane, states compared).
    nav: [u64; 3],
    nav_examples: Vec<String>,
    /// Largest |MetaDrive speed_km_h − 3.6·|velocity|| [km/h] (what a state of position,
    /// heading, velocity cannot carry).
    speed_repr: ErrStat,
    /// Largest distance between MetaDrive's `last_position` and the previous recorded position [m].
    last_pos_gap: f64,
    /// Largest distance between MetaDrive's reset poses (ego, cars) and the imported ones [m].
    reset_gap: f64,
    /// Recorded cars without a clone car (and vice versa), and vehicles outside the export order.
    unmatched: u64,
    unknown: u64,
}

impl ReplayStats {
    fn new(seqs: usize, dim: usize) -> Self {
        Self {
            dim,
            obs: vec![vec![ErrStat::default(); dim]; seqs],
            lidar_hit: vec![ErrStat::default(); seqs],
            reward: vec![ErrStat::default(); seqs],
            reward_dense: vec![ErrStat::default(); seqs],
            events: vec![EventStat::default(); REPLAY_EVENTS.len()],
            rollouts: vec![0; seqs],
            steps: vec![0; seqs],
            nav: [0; 3],
            nav_examples: Vec::new(),
            speed_repr: ErrStat::default(),
            last_pos_gap: 0.0,
            reset_gap: 0.0,
            unmatched: 0,
            unknown: 0,
        }
    }

    /// Per-dimension errors merged over the sequences.
    fn obs_all(&self) -> Vec<ErrStat> {
        let mut all = vec![ErrStat::default(); self.dim];
        for seq in &self.obs {
            for (a, d) in all.iter_mut().zip(seq) {
                a.merge(d);
            }
        }
        all
    }

    fn group(dims: &[ErrStat], a: usize, b: usize) -> ErrStat {
        let mut g = ErrStat::default();
        for d in dims.get(a..b.min(dims.len())).unwrap_or(&[]) {
            g.merge(d);
        }
        g
    }

    fn to_json(&self) -> Value {
        let all = self.obs_all();
        let groups: Vec<Value> = OBS_GROUPS
            .iter()
            .map(|(n, a, b)| json!({"group": n, "first": a, "end": b, "err": Self::group(&all, *a, *b).to_json()}))
            .collect();
        let mut reward = ErrStat::default();
        self.reward.iter().for_each(|r| reward.merge(r));
        json!({
            "steps": self.steps, "rollouts": self.rollouts, "obs_groups": groups,
            "obs_dims": all.iter().map(ErrStat::to_json).collect::<Vec<_>>(),
            "reward": reward.to_json(), "reward_per_sequence": self.reward.iter().map(ErrStat::to_json).collect::<Vec<_>>(),
            "events": REPLAY_EVENTS.iter().zip(&self.events).map(|(n, e)| json!({"event": n, "real": e.real, "clone": e.clone, "differ": e.differ, "examples": e.examples})).collect::<Vec<_>>(),
            "navigation": {"same_ref_road": self.nav[0], "same_lane": self.nav[1], "n": self.nav[2]},
            "speed_repr_kmh": self.speed_repr.to_json(), "last_position_gap_m": self.last_pos_gap, "reset_gap_m": self.reset_gap,
            "unmatched_cars": self.unmatched, "unknown_vehicles": self.unknown,
        })
    }
}

fn f64_list(v: &Value, key: &str) -> Result<Vec<f64>, String> {
    v.get(key)
        .and_then(Value::as_array)
        .ok_or_else(|| format!("missing list `{key}`"))?
        .iter()
        .map(|x| x.as_f64().ok_or_else(|| format!("non-number in `{key}`")))
        .collect()
}

/// The clone's name of a road / lane in MetaDrive's spelling.
fn road_name(w: &World, road: crest_sim::road::RoadId) -> [String; 2] {
    let k = w.network().road(road).key;
    [k.from.to_string(), k.to.to_string()]
}

/// Replays one recorded MetaDrive rollout (`roll`, of the exporter with `record`) in the clone:
/// the scenario `sc` is imported with the rollout's reset traffic, each recorded ego and car
/// state is put into the clone by `DriveEnv::replay_step`, and observation, reward, events and
/// navigation are compared with MetaDrive's at every step (step 0: the reset observation).
#[allow(clippy::too_many_arguments)]
fn replay(
    env: &mut DriveEnv,
    sc: &Value,
    roll: &Value,
    cfg: &TrafficConfig,
    seed: u64,
    seq: usize,
    rep: &mut ReplayStats,
) -> Result<(), String> {
    const SEQ_NAMES: [&str; 4] = ["random", "random_fwd", "expert", "expert+traffic"];
    let seq_name = SEQ_NAMES.get(seq).copied().unwrap_or("?");
    let steps = roll.as_array().ok_or("rollout is not a list")?;
    let first = steps.first().ok_or("empty rollout")?;
    let init = first.get("traffic_init").and_then(Value::as_array).ok_or("rollout was not recorded (no `traffic_init`)")?;
    // The scenario with the rollout's own reset traffic (MetaDrive re-creates the cars per reset).
    let mut spec = serde_json::Map::new();
    for key in ["seed", "lane_width", "lane_num", "block_list", "roads", "route", "ego"] {
        spec.insert(key.to_string(), sc.get(key).cloned().ok_or_else(|| format!("scenario lacks `{key}`"))?);
    }
    spec.insert("traffic".into(), Value::Array(init.clone()));
    let imported = import_json(&Value::Object(spec))?;
    let world = imported.world(cfg, seed, true).map_err(|e| e.to_string())?;
    // Clone car j ↔ recorded slot m, by reset position.
    let init_pos: Vec<Vec2> = init.iter().map(|t| vec2(t, "position")).collect::<Result<_, _>>()?;
    let mut used = vec![false; init_pos.len()];
    let mut slot: Vec<Option<usize>> = Vec::new();
    for c in world.traffic().all_cars() {
        let best = (0..init_pos.len())
            .filter(|&m| !used[m])
            .min_by(|&a, &b| (init_pos[a] - c.position()).norm().total_cmp(&(init_pos[b] - c.position()).norm()));
        let m = best.filter(|&m| (init_pos[m] - c.position()).norm() < 0.1);
        if let Some(m) = m {
            used[m] = true;
            rep.reset_gap = rep.reset_gap.max((init_pos[m] - c.position()).norm());
        }
        slot.push(m);
    }
    rep.unmatched += slot.iter().filter(|m| m.is_none()).count() as u64 + used.iter().filter(|u| !**u).count() as u64;
    let dim = env.observation_space().dim();
    let mut obs = vec![0.0f32; dim];
    env.reset_world(world, &mut obs).map_err(|e| e.to_string())?;
    rep.rollouts[seq] += 1;
    let mut traffic: Vec<(usize, Option<KinematicState>)> = Vec::with_capacity(slot.len());
    let mut prev = Vec2::default();
    for (k, rec) in steps.iter().enumerate() {
        let e = rec.get("ego").ok_or("recorded step without `ego`")?;
        let pos = Vec2::new(num(e, "x")?, num(e, "y")?);
        let vel = Vec2::new(num(e, "vx")?, num(e, "vy")?);
        rep.speed_repr.add((num(e, "speed_kmh")? - vel.norm() * 3.6).abs(), || format!("{seed} {seq_name}@{k}"));
        rep.unknown += rec.get("unknown").and_then(Value::as_u64).unwrap_or(0);
        let step = if k == 0 {
            rep.reset_gap = rep.reset_gap.max((pos - env.ego().expect("reset").position()).norm());
            None
        } else {
            rep.last_pos_gap = rep.last_pos_gap.max((vec2(e, "last_position")? - prev).norm());
            let act = f64_list(e, "action")?;
            let [a0, a1] = act.as_slice() else { return Err("`action` is not [steer, throttle]".into()) };
            let yaw = e.get("yaw_rate").and_then(Value::as_f64).unwrap_or(0.0);
            let ego = KinematicState::from_reported(pos, num(e, "heading")?, vel, yaw, num(e, "steering")?, num(e, "throttle_brake")?);
            let cars = rec.get("traffic").and_then(Value::as_array).ok_or("recorded step without `traffic`")?;
            traffic.clear();
            for (j, m) in slot.iter().enumerate() {
                let Some(m) = m else { continue };
                let st = match cars.get(*m) {
                    Some(Value::Array(c)) => {
                        let c: Vec<f64> = c.iter().filter_map(Value::as_f64).collect();
                        if c.len() < 5 {
                            return Err("car state is not [x, y, heading, vx, vy, yaw_rate]".into());
                        }
                        let yaw = c.get(5).copied().unwrap_or(0.0);
                        Some(KinematicState::from_reported(Vec2::new(c[0], c[1]), c[2], Vec2::new(c[3], c[4]), yaw, 0.0, 0.0))
                    }
                    _ => None,
                };
                traffic.push((j, st));
            }
            let rs = ReplayStep { action: [*a0 as f32, *a1 as f32], ego, traffic: &traffic };
            Some(env.replay_step(&rs, &mut obs).map_err(|e| e.to_string())?)
        };
        prev = pos;
        rep.steps[seq] += 1;
        // Observation.
        let md = f64_list(rec, "obs")?;
        if md.len() != dim {
            return Err(format!("MetaDrive observation has {} values, the clone {dim}", md.len()));
        }
        for (d, (&r, &c)) in md.iter().zip(&obs).enumerate() {
            let err = (r - c as f64).abs();
            rep.obs[seq][d].add(err, || format!("{seed} {seq_name}@{k}: real {r:.4} clone {c:.4}"));
            if d >= 19 && (r < 1.0 || c < 1.0) {
                rep.lidar_hit[seq].add(err, || format!("{seed} {seq_name}@{k} {}: real {r:.4} clone {c:.4}", obs_dim_name(d)));
            }
        }
        // Navigation.
        let (w, nav) = (env.world().expect("episode"), env.navigation().expect("episode"));
        let ref_road = road_name(w, nav.current_ref_road());
        let li = w.network().lane_index(nav.current_lane());
        let md_ref: Option<Vec<&str>> = e.get("ref_road").and_then(Value::as_array).map(|a| a.iter().filter_map(Value::as_str).collect());
        let md_lane = e.get("lane").and_then(Value::as_array);
        let same_ref = md_ref.as_deref().is_some_and(|r| r == [ref_road[0].as_str(), ref_road[1].as_str()]);
        let same_lane = md_lane.is_some_and(|l| {
            l.len() == 3
                && l[0].as_str() == Some(&li.from.to_string())
                && l[1].as_str() == Some(&li.to.to_string())
                && l[2].as_u64() == Some(li.id as u64)
        });
        rep.nav[0] += u64::from(same_ref);
        rep.nav[1] += u64::from(same_lane);
        rep.nav[2] += 1;
        if (!same_ref || !same_lane) && rep.nav_examples.len() < 8 {
            rep.nav_examples.push(format!(
                "{seed} {seq_name}@{k}: ref road real {:?} clone ({}, {}); lane real {} clone ({}, {}, {})",
                md_ref.unwrap_or_default(),
                ref_road[0],
                ref_road[1],
                md_lane.map_or("?".into(), |l| Value::Array(l.clone()).to_string()),
                li.from,
                li.to,
                li.id
            ));
        }
        // Reward and events.
        let Some(st) = step else { continue };
        let md_ev = rec.get("events").and_then(Value::as_object).ok_or("recorded step without `events`")?;
        let mut any = false;
        let mut names = Vec::new();
        for (i, name) in REPLAY_EVENTS.iter().enumerate() {
            let r = md_ev.get(*name).and_then(Value::as_bool).unwrap_or(false);
            let c = st.info.events.iter().any(|x| x.name() == *name);
            any |= r || c;
            let es = &mut rep.events[i];
            es.real += u64::from(r);
            es.clone += u64::from(c);
            if r != c {
                es.differ += 1;
                if es.examples.len() < 6 {
                    es.examples.push(format!("{seed} {seq_name}@{k} {}/{}", u8::from(r), u8::from(c)));
                }
            }
            if r || c {
                names.push(format!("{name} {}/{}", u8::from(r), u8::from(c)));
            }
        }
        let r = num(rec, "reward")?;
        let err = (r - st.reward).abs();
        rep.reward[seq].add(err, || format!("{seed} {seq_name}@{k}: real {r:.4} clone {:.4} [{}]", st.reward, names.join(", ")));
        if !any {
            rep.reward_dense[seq].add(err, || format!("{seed} {seq_name}@{k}: real {r:.4} clone {:.4}", st.reward));
        }
    }
    Ok(())
}

/// Section 5 of the report: the state replay.
fn render_replay(o: &mut String, rep: &ReplayStats, names: &[&str]) {
    let _ = writeln!(o, "\n## 5. State replay\n");
    let total: usize = rep.steps.iter().sum();
    let _ = writeln!(
        o,
        "MetaDrive's recorded states (the exporter's `record`: ego pose, velocity, steering/throttle and applied action, \
         every traffic car's pose and velocity) are put into the clone at every step of the four open-loop runs of \
         section 3 (`DriveEnv::replay_step`: no dynamics, then the clone's own navigation update, events, reward and \
         observation), and compared with what MetaDrive returned. {total} states ({} rollouts: {}), step 0 = reset. \
         Errors are absolute; \"≤1e-3\" = fraction of (step, dim) entries within 1e-3.\n",
        rep.rollouts.iter().sum::<usize>(),
        names.iter().zip(&rep.steps).map(|(n, s)| format!("{n} {s}")).collect::<Vec<_>>().join(", ")
    );
    let all = rep.obs_all();
    let _ = writeln!(o, "### Observation per group\n");
    let _ = writeln!(o, "| group | entries | max abs err | mean abs err | ≤1e-3 | worst at (seed seq@step) |\n|---|---|---|---|---|---|");
    let mut lidar_hit = ErrStat::default();
    rep.lidar_hit.iter().for_each(|s| lidar_hit.merge(s));
    let row = |o: &mut String, name: &str, g: &ErrStat| {
        let _ = writeln!(o, "| {name} | {} | {:.2e} | {:.2e} | {:.4} | {} |", g.n, g.max, g.mean(), g.frac(), g.at);
    };
    let mut whole = ErrStat::default();
    for (name, a, b) in OBS_GROUPS {
        let g = ReplayStats::group(&all, a, b);
        whole.merge(&g);
        row(o, name, &g);
    }
    row(o, "lidar, rays where either side sees a car", &lidar_hit);
    row(o, "**all 259**", &whole);
    let _ = writeln!(o, "\nFraction of entries within 1e-3, per sequence:\n");
    let _ = writeln!(o, "| group | {} |\n|---|{}", names.join(" | "), "---|".repeat(names.len()));
    for (name, a, b) in OBS_GROUPS {
        let cells: Vec<String> = rep.obs.iter().map(|dims| fmt_frac(ReplayStats::group(dims, a, b).frac())).collect();
        let _ = writeln!(o, "| {name} | {} |", cells.join(" | "));
    }
    let mut worst: Vec<(usize, &ErrStat)> = all.iter().enumerate().collect();
    worst.sort_by(|a, b| b.1.max.total_cmp(&a.1.max));
    let _ = writeln!(o, "\nWorst dimensions (by max abs error):\n");
    let _ = writeln!(o, "| idx | name | max abs err | mean abs err | ≤1e-3 | worst at |\n|---|---|---|---|---|---|");
    for (i, d) in worst.iter().take(12) {
        let _ = writeln!(o, "| {i} | {} | {:.2e} | {:.2e} | {:.4} | {} |", obs_dim_name(*i), d.max, d.mean(), d.frac(), d.at);
    }
    // Reward.
    let _ = writeln!(o, "\n### Reward\n");
    let _ = writeln!(
        o,
        "| sequence | steps | max abs err | mean abs err | ≤1e-3 | steps without events: max / ≤1e-3 | worst at |\n|---|---|---|---|---|---|---|"
    );
    let mut tot = ErrStat::default();
    let mut dense = ErrStat::default();
    for (k, name) in names.iter().enumerate() {
        let (r, d) = (&rep.reward[k], &rep.reward_dense[k]);
        tot.merge(r);
        dense.merge(d);
        let _ = writeln!(
            o,
            "| {name} | {} | {:.2e} | {:.2e} | {:.4} | {:.2e} / {:.4} | {} |",
            r.n,
            r.max,
            r.mean(),
            r.frac(),
            d.max,
            d.frac(),
            r.at
        );
    }
    let _ = writeln!(
        o,
        "| **all** | {} | {:.2e} | {:.2e} | {:.4} | {:.2e} / {:.4} | {} |",
        tot.n,
        tot.max,
        tot.mean(),
        tot.frac(),
        dense.max,
        dense.frac(),
        tot.at
    );
    // Events.
    let _ = writeln!(o, "\n### Events\n");
    let _ = writeln!(
        o,
        "Per event, over the {} replayed steps after reset: steps where MetaDrive / the clone report it, and the steps where they differ (seed seq@step real/clone).\n",
        total - rep.rollouts.iter().sum::<usize>()
    );
    let _ = writeln!(o, "| event | real | clone | differ | examples |\n|---|---|---|---|---|");
    for (name, e) in REPLAY_EVENTS.iter().zip(&rep.events) {
        let _ = writeln!(
            o,
            "| {name} | {} | {} | {} | {} |",
            e.real,
            e.clone,
            e.differ,
            if e.examples.is_empty() { "–".into() } else { e.examples.join("; ") }
        );
    }
    // Navigation and state checks.
    let n = rep.nav[2].max(1) as f64;
    let _ = writeln!(
        o,
        "\nNavigation: the clone's reference road equals MetaDrive's (`current_ref_lanes`) in {:.4} of the states, its current lane \
         (`vehicle.lane`) in {:.4}.{}\n",
        rep.nav[0] as f64 / n,
        rep.nav[1] as f64 / n,
        if rep.nav_examples.is_empty() { String::new() } else { format!(" First differences: {}.", rep.nav_examples.join("; ")) }
    );
    let _ = writeln!(
        o,
        "State checks: reset poses (ego and cars) imported vs MetaDrive's reset, max {:.1e} m; MetaDrive's `last_position` vs its \
         previous recorded position, max {:.1e} m; recorded cars not matched to an imported car (or vice versa): {}; vehicles \
         outside the exported traffic: {}; MetaDrive's `speed_km_h` vs 3.6·|velocity| (the clone's speed), max {:.2e} km/h, \
         mean {:.2e} (at {}).",
        rep.reset_gap,
        rep.last_pos_gap,
        rep.unmatched,
        rep.unknown,
        rep.speed_repr.max,
        rep.speed_repr.mean(),
        rep.speed_repr.at
    );
    let _ = writeln!(
        o,
        "\nFixes made through the state replay (each in crest-sim, used by `step` as well):\n\n\
         - Lidar targets: MetaDrive's rays hit Bullet's body transforms, one physics substep (0.02 s) ahead of the reported \
           (motion-state interpolated) poses the cars are recorded at; the clone cast against the reported poses. The \
           lidar now casts against each car's body pose (`World::traffic_body_obbs`; a replayed car's body pose is \
           estimated as position + velocity·0.02 s, heading + yaw rate·0.02 s). Measured before the fix on seeds \
           1000–1002: lidar entries within 1e-3 0.9904, rays seeing a car 0.65.\n\
         - Lane localisation (`vehicle.lane`, reference-road switching, `on_lane`): MetaDrive's vertical ray hits the lanes' \
           localisation bodies, the convex hulls of the lane polygons sampled every 1 m (reaching up to 1 m beyond a \
           straight lane's end and 1–2 m beyond an arc's ends, and filling an arc's inner side up to its chord) plus \
           Bullet's ≈0.045 m margin (measured by probing MetaDrive's maps), then sorts by lane distance \
           (`|r|` + overshoot). The clone used the exact lane surface, so it switched to the next road up to 2 m early, \
           which moved both checkpoints and the reward lane. `Navigation` now localises with \
           `RoadNetwork::for_each_lane_body_at`. Before the fix (seeds 1000–1002): same reference road in 0.989 of the \
           states, navigation entries within 1e-3 0.990, reward within 1e-3 0.9895.\n\n\
         Remaining gaps:\n\n\
         - Lidar rays grazing a car's corner or side (hit in one, miss in the other): the body pose of a replayed car is \
           an estimate, and Bullet's ray test against the box (float32, convex margin) differs from the exact slab test \
           at grazing incidence.\n\
         - `out_of_road`: the clone misses some of MetaDrive's `out_of_road` steps (table above; MetaDrive's run ends \
           there, the same early termination as in section 3), and these are the only steps whose reward differs by \
           more than 1e-3 (−5 terminal value vs the dense reward). Likely cause, not confirmed: MetaDrive decides line \
           and sidewalk contacts with Bullet on the chassis body (one substep ahead) against the line ghost boxes \
           (4 m segments), the clone geometrically on the reported footprint.\n\
         - `World`'s own ego lane (traffic triggers) still uses the exact lane surface."
    );
}

fn fmt_frac(x: f64) -> String {
    if x.is_nan() { "–".into() } else { format!("{x:.4}") }
}

fn block_mix(strings: &[String]) -> [usize; 7] {
    let ids = ['S', 'C', 'r', 'R', 'X', 'T', 'O'];
    let mut n = [0; 7];
    for s in strings {
        for c in s.chars().skip(1) {
            if let Some(i) = ids.iter().position(|&x| x == c) {
                n[i] += 1;
            }
        }
    }
    n
}

fn fmt_opt(x: f64) -> String {
    if x.is_nan() { "–".into() } else { format!("{x:.2}") }
}

#[allow(clippy::too_many_arguments)]
fn render(
    seeds: &[u64],
    stats: &[Value],
    rows: &[Value],
    cmps: &[Vec<Cmp>],
    spawn_mismatch: &[String],
    steps: u64,
    version: &Value,
    wall: f64,
    rep: &ReplayStats,
) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "# Fidelity: crest-sim vs MetaDrive {}\n", version.as_str().unwrap_or("?"));
    let _ = writeln!(
        o,
        "Generated by `crest-rl fidelity --seeds {}..{} --steps {steps}` ({ENV_ID}, {:.0} s). \
         Real = metadrive-simulator in `.venv` via `{EXPORT_SCRIPT}`; clone = crest-sim.\n",
        seeds.first().unwrap_or(&0),
        seeds.last().unwrap_or(&0),
        wall
    );
    // Map statistics.
    let _ = writeln!(o, "## 1. Map statistics (clone's own generator vs MetaDrive, same seed)\n");
    let _ = writeln!(
        o,
        "| seed | blocks real | blocks clone | route m real | route m clone | traffic real | traffic clone | spawn lane real | spawn lane clone |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|");
    let (mut rr, mut rc, mut tr, mut tc, mut same) = (0.0, 0.0, 0.0, 0.0, 0);
    let (mut br, mut bc) = (Vec::new(), Vec::new());
    for s in stats {
        let (r, c) = (&s["real"], &s["clone"]);
        let _ = writeln!(
            o,
            "| {} | {} | {} | {:.1} | {:.1} | {} | {} | {} | {} |",
            s["seed"],
            r["blocks"].as_str().unwrap_or(""),
            c["blocks"].as_str().unwrap_or(""),
            r["route_length"].as_f64().unwrap_or(0.0),
            c["route_length"].as_f64().unwrap_or(0.0),
            r["traffic"],
            c["traffic"],
            r["spawn_lane"],
            c["spawn_lane"]
        );
        rr += r["route_length"].as_f64().unwrap_or(0.0);
        rc += c["route_length"].as_f64().unwrap_or(0.0);
        tr += r["traffic"].as_f64().unwrap_or(0.0);
        tc += c["traffic"].as_f64().unwrap_or(0.0);
        same += usize::from(r["blocks"] == c["blocks"]);
        br.push(r["blocks"].as_str().unwrap_or("").to_string());
        bc.push(c["blocks"].as_str().unwrap_or("").to_string());
    }
    let n = stats.len().max(1) as f64;
    let _ = writeln!(o, "| **mean** | | | **{:.1}** | **{:.1}** | **{:.2}** | **{:.2}** | | |\n", rr / n, rc / n, tr / n, tc / n);
    let (mr, mc) = (block_mix(&br), block_mix(&bc));
    let _ = writeln!(o, "Identical block strings: {same}/{}. Block mix over the seeds (count of each type after `I`):\n", stats.len());
    let _ = writeln!(o, "| | S | C | r | R | X | T | O |\n|---|---|---|---|---|---|---|---|");
    let _ = writeln!(o, "| real | {} |", mr.map(|x| x.to_string()).join(" | "));
    let _ = writeln!(o, "| clone | {} |", mc.map(|x| x.to_string()).join(" | "));
    let _ =
        writeln!(o, "| V2 expectation | {} |\n", [0.1, 0.3, 0.1, 0.1, 0.15, 0.15, 0.1].map(|p| format!("{:.1}", p * 3.0 * n)).join(" | "));
    let _ = writeln!(
        o,
        "The clone's generator draws from its own RNG (ChaCha8, not numpy MT19937), so per-seed maps differ by design; \
         only the distributions are comparable. For the comparisons below the clone runs on MetaDrive's maps, imported.\n"
    );
    // Import check.
    let _ = writeln!(o, "## 2. Import of MetaDrive's maps\n");
    let worst = rows
        .iter()
        .map(|r| {
            let (a, b) = (r["route_length_real"].as_f64().unwrap_or(0.0), r["route_length_imported"].as_f64().unwrap_or(0.0));
            (a - b).abs() / a.max(1e-9)
        })
        .fold(0.0, f64::max);
    let _ = writeln!(
        o,
        "All {} scenarios imported (lanes, line types, blocks/sockets, route, spawn, traffic initial states). \
         Largest relative route-length difference imported vs MetaDrive: {worst:.2e}. \
         Ego spawn/parameters identical between the default-traffic export and both replays: {}.\n",
        rows.len(),
        if spawn_mismatch.is_empty() { "yes".to_string() } else { format!("no — {}", spawn_mismatch.join(", ")) }
    );
    // Open loop.
    let _ = writeln!(o, "## 3. Open loop on the imported maps\n");
    let _ = writeln!(
        o,
        "Same action sequences in both simulators, from MetaDrive's spawn pose and ego parameters (engine/brake force, friction). \
         Sequences: `random` = i.i.d. uniform steering and throttle in [-1, 1]; `random_fwd` = steering in [-1, 1], throttle in [0, 1]; \
         `expert` = the clone's expert driving the imported map without traffic, its actions replayed in MetaDrive with \
         `traffic_density=0` (only as many as the clone ran: a MetaDrive run that outlives the clone's ends with reason `none`); `expert+traffic` = the expert with MetaDrive's traffic imported as parked trigger-mode cars \
         (MetaDrive with its default traffic). At most {steps} steps; a run stops at its first termination. \
         Drift = |position difference| (m) and |heading difference| (deg) at step k, over the seeds where both runs reached step k (n).\n"
    );
    let names = ["random", "random_fwd", "expert", "expert+traffic"];
    let _ = writeln!(
        o,
        "| sequence | pos@10 m mean/max (n) | pos@50 | pos@100 | head@10 deg mean/max | head@50 | head@100 | speed err km/h mean | same termination reason | mean steps real / clone |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|---|");
    for (k, name) in names.iter().enumerate() {
        let c = &cmps[k];
        let mut cells = Vec::new();
        for j in 0..3 {
            let (m, mx, n) = mean(c.iter().filter_map(|x| x.drift[j].map(|d| d.0)));
            cells.push(format!("{}/{} ({n})", fmt_opt(m), fmt_opt(mx)));
        }
        for j in 0..3 {
            let (m, mx, _) = mean(c.iter().filter_map(|x| x.drift[j].map(|d| d.1)));
            cells.push(format!("{}/{}", fmt_opt(m), fmt_opt(mx)));
        }
        let (se, _, _) = mean(c.iter().map(|x| x.speed_err));
        let agree = c.iter().filter(|x| x.md_reason == x.clone_reason).count();
        let (sr, _, _) = mean(c.iter().map(|x| x.md_steps as f64));
        let (sc, _, _) = mean(c.iter().map(|x| x.clone_steps as f64));
        let _ = writeln!(o, "| {name} | {} | {:.2} | {agree}/{} | {sr:.0} / {sc:.0} |", cells.join(" | "), se, c.len());
    }
    let _ = writeln!(o, "\nPer seed (position drift m @10/50/100, termination reason real / clone, steps real / clone):\n");
    let _ = writeln!(o, "| seed | blocks | {} |", names.join(" | "));
    let _ = writeln!(o, "|---|---|{}", "---|".repeat(names.len()));
    for r in rows {
        let cells: Vec<String> = r["open_loop"]
            .as_array()
            .map(|v| {
                v.iter()
                    .map(|s| {
                        let d: Vec<String> = s["drift"]
                            .as_array()
                            .map(|d| d.iter().map(|x| x["pos_m"].as_f64().map_or("–".into(), |p| format!("{p:.2}"))).collect())
                            .unwrap_or_default();
                        format!(
                            "{} · {}/{} · {}/{}",
                            d.join("/"),
                            s["reason_real"].as_str().unwrap_or(""),
                            s["reason_clone"].as_str().unwrap_or(""),
                            s["steps_real"],
                            s["steps_clone"]
                        )
                    })
                    .collect()
            })
            .unwrap_or_default();
        let _ = writeln!(o, "| {} | {} | {} |", r["seed"], r["blocks"].as_str().unwrap_or(""), cells.join(" | "));
    }
    gaps(&mut o, seeds, cmps, &names);
    render_replay(&mut o, rep, &names);
    o
}

/// Section 4 of the report: fixes and the gaps left.
fn gaps(o: &mut String, seeds: &[u64], cmps: &[Vec<Cmp>], names: &[&str]) {
    let _ = writeln!(o, "\n## 4. Fixes and remaining gaps\n");
    let _ = writeln!(
        o,
        "Fixes made for this comparison: the import itself (new `crest_sim::import`, `World::from_parts`, \
         `Traffic::from_cars`); MetaDrive's `decoration` road (ramp tapers, one road holding every taper lane) maps to \
         two synthetic `D` nodes. No change to the clone's dynamics or traffic; the fixes found by the state replay \
         (lidar targets, lane localisation) are listed in section 5.\n"
    );
    let _ = writeln!(o, "Termination disagreements (reason differs or end step differs by > 5; seed real@step / clone@step):\n");
    let mut any = false;
    for (k, name) in names.iter().enumerate() {
        let bad: Vec<String> = cmps[k]
            .iter()
            .zip(seeds)
            .filter(|(c, _)| c.md_reason != c.clone_reason || c.md_steps.abs_diff(c.clone_steps) > 5)
            .map(|(c, s)| format!("{s} {}@{} / {}@{}", c.md_reason, c.md_steps, c.clone_reason, c.clone_steps))
            .collect();
        if !bad.is_empty() {
            any = true;
            let _ = writeln!(o, "- `{name}`: {}", bad.join("; "));
        }
    }
    if !any {
        let _ = writeln!(o, "- none");
    }
    let _ = writeln!(
        o,
        "\nRemaining gaps:\n\n\
         - Map generation: same block distribution, but not MetaDrive's numpy RNG stream, so per-seed maps, spawn lanes and \
           traffic counts differ (only the means are comparable).\n\
         - Out-of-road timing: with pose drift below 0.5 m, MetaDrive can end an episode several steps earlier than the clone \
           (see the list above). Likely causes, not yet confirmed: lines of ramp tapers / width-varying lanes, which the \
           clone's contact test skips, and MetaDrive's Bullet contact with line bodies versus the clone's geometric band test.\n\
         - Traffic: MetaDrive's cars start from their exported states, but their later motion (IDM/PID, trigger timing) is \
           compared only through the ego's crash events; car trajectories are not compared yet.\n\
         - Reward and observation are not compared in the open loop; see the state replay (section 5)."
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crest_sim::road::Lane;
    use std::f64::consts::FRAC_PI_2;

    /// A hand-made export: the first block's two roads (straight) and one road of a right
    /// curve (circular), as MetaDrive writes them.
    const HAND_MADE: &str = r#"{
      "seed": 7, "blocks": "IC", "lane_width": 3.5, "lane_num": 1,
      "block_list": [{"id": "I", "config": {}, "sockets": [[">>", ">>>"]]},
                     {"id": "C", "config": {"length": 40, "radius": 30, "angle": 90, "dir": 1}, "sockets": [["1C0_0_", "1C0_1_"]]}],
      "roads": [
        {"from": ">", "to": ">>", "lanes": [{"type": "straight", "start": [0, 0], "end": [10, 0], "width": 3.5,
          "line_types": ["solid_yellow", "side"], "profile": "constant", "speed_limit": 80}]},
        {"from": ">>", "to": ">>>", "lanes": [{"type": "straight", "start": [10, 0], "end": [50, 0], "width": 3.5,
          "line_types": ["solid_yellow", "side"]}]},
        {"from": ">>>", "to": "1C0_0_", "lanes": [{"type": "circular", "center": [50, -30], "radius": 30,
          "start_phase": 1.5707963267948966, "angle": 1.5707963267948966, "clockwise": true, "width": 3.5,
          "line_types": ["solid_yellow", "side"]}]},
        {"from": "1C0_0_", "to": "1C0_1_", "lanes": [{"type": "straight", "start": [80, -30], "end": [80, -70], "width": 3.5,
          "line_types": ["broken_white", "side"]}]}
      ],
      "route": [">", ">>", ">>>", "1C0_0_", "1C0_1_"], "route_length": 137.1238898038469,
      "ego": {"lane": [">", ">>", 0], "longitude": 5, "lateral": 0, "position": [5, 0], "heading": 0, "class": "default",
              "params": {"max_engine_force": 800, "max_brake_force": 130, "wheel_friction": 0.9, "max_steering": 40}},
      "traffic": [{"lane": ["1C0_0_", "1C0_1_", 0], "longitude": 10, "lateral": 0, "position": [80, -40], "heading": -1.57,
                   "class": "m", "params": {"max_engine_force": 700, "max_brake_force": 100}, "block": 1}]
    }"#;

    #[test]
    fn hand_made_round_trip() {
        let v: Value = serde_json::from_str(HAND_MADE).unwrap();
        let sc = import_json(&v).unwrap();
        let net = &sc.map.network;
        // The clone's own lanes for the same geometry.
        let straight = Lane::straight(Vec2::new(10.0, 0.0), Vec2::new(50.0, 0.0), 3.5);
        let arc = Lane::arc_from(Vec2::new(50.0, 0.0), 0.0, 30.0, FRAC_PI_2, true, 3.5);
        for (road, want) in [(1usize, straight), (2, arc)] {
            let got = net.road_lanes(crest_sim::road::RoadId(road as u32))[0];
            assert!((got.length - want.length).abs() < 1e-9);
            for k in 0..=8 {
                let s = want.length * k as f64 / 8.0;
                for r in [-1.5, 0.0, 1.0] {
                    assert!((got.position(s, r) - want.position(s, r)).norm() < 1e-9, "road {road} s {s} r {r}");
                }
                assert!(wrap_angle(got.heading_at(s) - want.heading_at(s)).abs() < 1e-9);
            }
            assert_eq!(got.lines, [LineType::SolidYellow, LineType::Side]);
        }
        assert!((sc.map.route.length - v["route_length"].as_f64().unwrap()).abs() < 1e-9);
        assert_eq!(sc.map.block_string(), "IC");
        assert_eq!(sc.traffic.len(), 1);
        assert_eq!(sc.traffic[0].class, VehicleClass::M);
        let w = sc.world(&TrafficConfig::default(), 1, true).unwrap();
        assert!((w.ego_position() - Vec2::new(5.0, 0.0)).norm() < 1e-12);
        assert_eq!(w.ego().params().max_engine_force, 800.0);
        // Parked until the ego reaches (>>, >>>).
        assert_eq!(w.traffic().active_count(), 0);
        assert!(scenario_spec(&json!({"roads": []})).is_err());
    }

    /// The `scenario_json` fuzz target's hang (an arc of 7e28 rad sampled point by point for
    /// its bounding box), and its kin: lanes no MetaDrive map has are errors, at once.
    #[test]
    fn absurd_lanes_are_errors_not_hangs() {
        let base: Value = serde_json::from_str(HAND_MADE).unwrap();
        for (road, key, value, needle) in [
            (2, "angle", json!(7e28), "arc angle"),
            (2, "radius", json!(-3.0), "arc centre or radius"),
            // The rerun's hang: a start phase of 1e20 rad, where `k += 1.0` stands still.
            (2, "start_phase", json!(1e20), "start phase"),
            (0, "end", json!([1e300, 0.0]), "beyond"),
            (0, "width", json!(0.0), "width"),
        ] {
            let mut v = base.clone();
            v["roads"][road]["lanes"][0][key] = value;
            let r = scenario_spec(&v).and_then(|s| crest_sim::import::import(&s).map(|_| ()).map_err(|e| e.to_string()));
            let err = r.expect_err(&format!("{key}: accepted"));
            assert!(err.contains(needle), "{key}: {err}");
        }
    }

    /// Real MetaDrive (the venv of scripts/setup-python): export seed 1000 and import it.
    #[test]
    fn export_and_import_metadrive_seed_1000() {
        let root = crest_bridge::find_root().unwrap();
        if !crest_bridge::find_python(&root).is_file() {
            eprintln!("skipped: no .venv (run scripts/setup-python)");
            return;
        }
        let out = run_exporter(&json!({"env": ENV_ID, "seeds": [1000]})).unwrap();
        let s = &out["scenarios"][0];
        assert_eq!(s["blocks"], "IRXX");
        let sc = import_json(s).unwrap();
        let md = s["route_length"].as_f64().unwrap();
        assert!((sc.map.route.length - md).abs() <= 0.01 * md, "{} vs {md}", sc.map.route.length);
        assert_eq!(sc.map.block_string(), "IRXX");
        assert_eq!(sc.traffic.len(), s["traffic"].as_array().unwrap().len());
        let w = sc.world(&TrafficConfig::default(), 1000, true).unwrap();
        let p = &s["ego"]["position"];
        assert!((w.ego_position() - Vec2::new(p[0].as_f64().unwrap(), p[1].as_f64().unwrap())).norm() < 1e-6);
        assert!(w.contacts().on_lane && !w.contacts().out_of_road());
    }
}
