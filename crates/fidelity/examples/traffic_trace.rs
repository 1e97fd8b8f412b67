//! Traces where the clone's traffic departs from MetaDrive's (docs/fidelity.md, "Traffic
//! divergence, traced"). Two steps around `python/fixtures/traffic_trace_fixtures.py`:
//!
//! ```text
//! traffic_trace actions REQUEST.json [FIRST_SEED N STEPS]   the clone's expert on its own
//!     seed-exact scenario of each seed (as `crest-rl fidelity`'s expert+traffic), its actions
//!     as an export_scenario.py request (default seeds 1000..1019, 1000 steps)
//! .venv/bin/python python/fixtures/traffic_trace_fixtures.py REQUEST.json TRACE.json
//! TRACE_REQUEST=REQUEST.json traffic_trace compare TRACE.json OUT.json   the clone against it
//!     (without TRACE_REQUEST the `actions` mode is left out)
//! ```
//!
//! `TRACE_KEYS=key=value,…` sets env keys of the clone's scenarios in both steps (e.g.
//! `crest_traffic_routing=false` for the traffic routing before 2026-12-25).
//!
//! `compare` runs each seed's clone scenario three ways and compares every traffic car with
//! MetaDrive's, step by step:
//! - `actions`: `World::step` with the recorded ego actions (the closed loop);
//! - `placed`: the ego put at MetaDrive's recorded pose every step, the traffic free (the
//!   traffic's own divergence, without the ego's);
//! - `onestep`: the ego and every car put at MetaDrive's state of step k−1, one traffic step,
//!   compared with MetaDrive's step k (the one-step error of the dynamics, and whether the IDM
//!   decides the same on the same state; its internal state evolves on MetaDrive's states).
//!
//! It writes per car: first step > 1 cm, the first quantity to differ and the step window
//! around it, and the largest distance overall and over the first 300 steps.

use crest_env::Env;
use crest_env::drive::DriveEnv;
use crest_fidelity::ENV_ID;
use crest_fidelity::open_loop::run_clone;
use crest_sim::geom::{Vec2, wrap_angle};
use crest_sim::traffic::{CarState, EgoView, Traffic};
use crest_sim::vehicle::KinematicState;
use crest_sim::world::World;
use serde_json::{Value, json};
use std::collections::BTreeMap;

type Res<T> = Result<T, Box<dyn std::error::Error>>;

fn main() -> Res<()> {
    let args: Vec<String> = std::env::args().collect();
    match args.get(1).map(String::as_str) {
        Some("actions") if args.len() >= 3 => {
            let first: u64 = args.get(3).map_or(Ok(1000), |s| s.parse())?;
            let n: u64 = args.get(4).map_or(Ok(20), |s| s.parse())?;
            let steps: usize = args.get(5).map_or(Ok(1000), |s| s.parse())?;
            actions(&args[2], first, n, steps)
        }
        Some("compare") if args.len() >= 4 => compare(&args[2], &args[3]),
        _ => Err("usage: traffic_trace actions REQUEST.json [FIRST N STEPS] | compare TRACE.json OUT.json".into()),
    }
}

/// The env of the clone's scenarios, with the keys of `TRACE_KEYS`.
fn trace_env() -> Res<DriveEnv> {
    let keys = std::env::var("TRACE_KEYS").unwrap_or_default();
    let pairs: Vec<(&str, &str)> = keys.split(',').filter(|k| !k.is_empty()).filter_map(|kv| kv.split_once('=')).collect();
    Ok(DriveEnv::from_id(ENV_ID, pairs)?)
}

fn own_world(env: &mut DriveEnv, seed: u64) -> Res<World> {
    let mut obs = vec![0.0f32; env.observation_space().dim()];
    env.reset(Some(seed), &mut obs)?;
    Ok(env.world().ok_or("no world")?.clone())
}

fn actions(path: &str, first: u64, n: u64, steps: usize) -> Res<()> {
    let mut env = trace_env()?;
    let cfg = env.config().clone();
    let mut rollouts = BTreeMap::new();
    let seeds: Vec<u64> = (first..first + n).collect();
    for &seed in &seeds {
        let t = run_clone(own_world(&mut env, seed)?, None, steps, &cfg);
        eprintln!("seed {seed}: clone expert {} steps, {}", t.actions.len(), t.reason);
        rollouts.insert(seed.to_string(), vec![t.actions]);
    }
    let req = json!({"env": ENV_ID, "seeds": seeds, "rollouts": rollouts, "record": true});
    std::fs::write(path, serde_json::to_string(&req)?)?;
    Ok(())
}

/// One car at one step, either side.
#[derive(Clone, Debug, Default)]
struct CarStep {
    active: bool,
    pos: Vec2,
    heading: f64,
    speed_kmh: f64,
    lane: String,
    /// IDM action of the step (None: not decided, a parked car).
    act: Option<[f64; 2]>,
    /// MetaDrive only: target speed, overtake timer, routing target lane.
    target_kmh: f64,
    timer: i64,
    routing: String,
    vel: Vec2,
    yaw_rate: f64,
    /// MetaDrive only: the IDM's front object (slot, "ego", "object"), its distance, the steering target lane.
    front: Value,
    front_dist: Value,
    steer_lane: String,
}

fn md_car(v: &Value) -> Option<CarStep> {
    let a = v.as_array()?;
    let f = |i: usize| a[i].as_f64().unwrap_or(f64::NAN);
    let act = match (a[11].as_f64(), a[12].as_f64()) {
        (Some(s), Some(t)) => Some([s, t]),
        _ => None,
    };
    Some(CarStep {
        active: a[7].as_i64() == Some(1),
        pos: Vec2::new(f(0), f(1)),
        heading: f(2),
        vel: Vec2::new(f(3), f(4)),
        speed_kmh: f(5),
        lane: a[6].as_str().unwrap_or("").to_string(),
        target_kmh: f(8),
        timer: a[9].as_i64().unwrap_or(-1),
        routing: a[10].as_str().unwrap_or("").to_string(),
        act: if a[7].as_i64() == Some(1) { act } else { None },
        yaw_rate: f(13),
        front: a.get(14).cloned().unwrap_or(Value::Null),
        front_dist: a.get(15).cloned().unwrap_or(Value::Null),
        steer_lane: a.get(16).and_then(Value::as_str).unwrap_or("").to_string(),
    })
}

fn clone_cars(w: &World, t: &Traffic, slot: &[Option<usize>], n_md: usize) -> Vec<Option<CarStep>> {
    let net = w.network();
    let mut out = vec![None; n_md];
    for (j, c) in t.all_cars().iter().enumerate() {
        let Some(m) = slot[j] else { continue };
        if !c.is_present() {
            continue;
        }
        let li = net.lane_index(c.lane());
        let active = c.state() == CarState::Active;
        out[m] = Some(CarStep {
            active,
            pos: c.position(),
            heading: c.heading(),
            speed_kmh: c.vehicle().speed_km_h(),
            lane: format!("{}|{}|{}", li.from, li.to, li.id),
            act: active.then(|| c.action()),
            vel: c.velocity(),
            yaw_rate: 0.0,
            target_kmh: f64::NAN,
            timer: -1,
            routing: String::new(),
            front: Value::Null,
            front_dist: Value::Null,
            steer_lane: String::new(),
        });
    }
    out
}

fn ego_state(e: &[f64]) -> KinematicState {
    KinematicState::from_reported(Vec2::new(e[0], e[1]), e[2], Vec2::new(e[3], e[4]), e[5], e[6], e[7])
}

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array().map(|a| a.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect()).unwrap_or_default()
}

#[derive(Clone, Copy, PartialEq)]
enum Mode {
    Actions,
    Placed,
    /// As `Placed`, and the traffic sees MetaDrive's ego lane (its triggers fire as MetaDrive's).
    PlacedLane,
    /// As `Placed`, and the traffic sees the ego lane of the clone's `Navigation` (MetaDrive's
    /// localisation on the lanes' bodies) instead of `World::ego_lane` (exact lane surfaces).
    PlacedNav,
    OneStep,
}

fn lane_names(w: &World) -> BTreeMap<String, crest_sim::road::LaneId> {
    let net = w.network();
    (0..net.lanes().len() as u32)
        .map(|i| {
            let id = crest_sim::road::LaneId(i);
            let li = net.lane_index(id);
            (format!("{}|{}|{}", li.from, li.to, li.id), id)
        })
        .collect()
}

fn md_ego_lane(step: &Value, names: &BTreeMap<String, crest_sim::road::LaneId>) -> Option<crest_sim::road::LaneId> {
    let l = step["ego_lane"].as_array()?;
    names.get(&format!("{}|{}|{}", l[0].as_str()?, l[1].as_str()?, l[2].as_i64()?)).copied()
}

/// The clone's car states per step (index 0 = reset) under `mode`.
/// The clone's car states per step (index 0 = reset) under `mode`, and (placed modes) the steps
/// where `World::ego_lane`, resp. `Navigation::current_lane`, differ from MetaDrive's ego lane.
type ModeRun = (Vec<Vec<Option<CarStep>>>, Vec<usize>, Vec<usize>);
fn run_mode(world0: &World, steps: &[Value], slot: &[Option<usize>], n_md: usize, mode: Mode, routing: bool) -> ModeRun {
    let mut w = world0.clone();
    let mut t = world0.traffic().clone();
    let mut out = vec![clone_cars(&w, &t, slot, n_md)];
    let names = lane_names(&w);
    let mut nav = crest_sim::navigation::Navigation::new(w.map(), w.ego().position(), w.ego().heading());
    let mut ego_lane_mismatch: Vec<usize> = Vec::new();
    let mut nav_mismatch: Vec<usize> = Vec::new();
    let md_steps: Vec<Vec<Option<CarStep>>> =
        steps.iter().map(|s| s["cars"].as_array().map(|a| a.iter().map(md_car).collect()).unwrap_or_default()).collect();
    // The recorded ego actions are MetaDrive's applied ones only through the ego state; the
    // action sequence is the request's (clone expert), the same as MetaDrive replayed.
    for k in 1..steps.len() {
        match mode {
            Mode::Actions => {
                // As `DriveEnv::step` with `crest_traffic_routing`: the traffic sees the ego's navigation lane.
                let a = f64s(&steps[k]["action"]);
                if routing {
                    w.set_traffic_ego_lane(nav.current_lane());
                }
                w.step([a[0], a[1]]);
                nav.update(w.map(), w.ego().position(), w.ego().heading());
                out.push(clone_cars(&w, w.traffic(), slot, n_md));
                continue;
            }
            Mode::Placed | Mode::PlacedLane | Mode::PlacedNav | Mode::OneStep => {
                if mode == Mode::OneStep {
                    // MetaDrive's state of step k−1 for every car in both.
                    for (j, m) in slot.iter().enumerate() {
                        let Some(m) = m else { continue };
                        let prev = md_steps[k - 1].get(*m).cloned().flatten();
                        let Some(p) = prev else { continue };
                        if !t.all_cars()[j].is_present() || t.all_cars()[j].state() != CarState::Active {
                            continue;
                        }
                        let (s, th) = p.act.map_or((0.0, 0.0), |a| (a[0].clamp(-1.0, 1.0), a[1].clamp(-1.0, 1.0)));
                        let st = KinematicState::from_reported(p.pos, p.heading, p.vel, p.yaw_rate, s, th);
                        t.set_car_state(w.network(), j, Some(&st));
                    }
                }
                let lane = match mode {
                    Mode::PlacedLane => md_ego_lane(&steps[k - 1], &names),
                    Mode::PlacedNav => Some(nav.current_lane()),
                    _ => w.ego_lane(),
                };
                let view = EgoView { position: w.ego().position(), velocity: w.ego().velocity(), lane };
                let map = w.map_arc().clone();
                t.step(&map.network, &view);
                let e = f64s(&steps[k]["ego"]);
                w.step_placed(&ego_state(&e), &[]);
                nav.update(w.map(), w.ego().position(), w.ego().heading());
                if w.ego_lane() != md_ego_lane(&steps[k], &names) {
                    ego_lane_mismatch.push(k);
                }
                if Some(nav.current_lane()) != md_ego_lane(&steps[k], &names) {
                    nav_mismatch.push(k);
                }
                out.push(clone_cars(&w, &t, slot, n_md));
            }
        }
    }
    (out, ego_lane_mismatch, nav_mismatch)
}

/// Per car: the comparison of the clone's run with MetaDrive's.
fn compare_car(md: &[Vec<Option<CarStep>>], cl: &[Vec<Option<CarStep>>], m: usize) -> Value {
    let n = md.len().min(cl.len());
    let get = |v: &[Vec<Option<CarStep>>], k: usize| v[k].get(m).cloned().flatten();
    let mut first_cm: Option<usize> = None;
    let mut first_half: Option<usize> = None;
    let (mut max_all, mut max_300) = (0.0f64, 0.0f64);
    let mut firsts: BTreeMap<&str, usize> = BTreeMap::new();
    let mut moving_steps = 0usize;
    let mut within_all = true;
    let mut within_300 = true;
    let mut first_active_md = None;
    let mut first_active_cl = None;
    let mut parked_max = 0.0f64;
    for k in 0..n {
        let (a, b) = (get(md, k), get(cl, k));
        let mut mark = |name: &'static str| {
            firsts.entry(name).or_insert(k);
        };
        if a.as_ref().is_some_and(|a| a.active) && first_active_md.is_none() {
            first_active_md = Some(k);
        }
        if b.as_ref().is_some_and(|b| b.active) && first_active_cl.is_none() {
            first_active_cl = Some(k);
        }
        let active = a.as_ref().is_some_and(|a| a.active) || b.as_ref().is_some_and(|b| b.active);
        if !active {
            if let (Some(a), Some(b)) = (&a, &b) {
                parked_max = parked_max.max((a.pos - b.pos).norm());
            }
            continue;
        }
        match (&a, &b) {
            (Some(a), Some(b)) => {
                let d = (a.pos - b.pos).norm();
                moving_steps += 1;
                max_all = max_all.max(d);
                if k <= 300 {
                    max_300 = max_300.max(d);
                }
                if d > 0.5 {
                    within_all = false;
                    if k <= 300 {
                        within_300 = false;
                    }
                    first_half.get_or_insert(k);
                }
                if d > 0.01 {
                    first_cm.get_or_insert(k);
                    mark("position");
                }
                if d > 0.1 {
                    mark("position > 0.1 m");
                }
                if wrap_angle(a.heading - b.heading).abs() > 1e-3 {
                    mark("heading");
                }
                if (a.speed_kmh - b.speed_kmh).abs() > 0.036 {
                    mark("speed");
                }
                if a.lane != b.lane {
                    mark("lane");
                }
                if a.active != b.active {
                    mark("active (trigger)");
                }
                match (a.act, b.act) {
                    (Some(x), Some(y)) => {
                        if (x[1] - y[1]).abs() > 1e-3 {
                            mark("idm acc");
                        }
                        if (x[1] - y[1]).abs() > 0.1 {
                            mark("idm acc > 0.1");
                        }
                        if (x[0] - y[0]).abs() > 1e-3 {
                            mark("steer");
                        }
                        if (x[0] - y[0]).abs() > 0.02 {
                            mark("steer > 0.02");
                        }
                    }
                    (None, None) => {}
                    _ => mark("active (trigger)"),
                }
            }
            (None, None) => {}
            _ => {
                mark("presence (removed)");
                first_cm.get_or_insert(k);
                if a.is_some() != b.is_some() && (a.as_ref().is_some_and(|a| a.active) || b.as_ref().is_some_and(|b| b.active)) {
                    // Counted as outside 0.5 m while one side has it and the other not.
                    within_all = false;
                    if k <= 300 {
                        within_300 = false;
                    }
                    first_half.get_or_insert(k);
                }
            }
        }
    }
    let first_q = firsts.iter().min_by_key(|(_, k)| **k).map(|(q, k)| (q.to_string(), *k));
    let same_step: Vec<&str> =
        first_q.as_ref().map_or(Vec::new(), |(_, k0)| firsts.iter().filter(|(_, k)| *k == k0).map(|(q, _)| *q).collect());
    // Windows around the first centimetre and the first half metre.
    let window_at = |k0: Option<usize>, before: usize, after: usize| -> Vec<Value> {
        k0.map_or(Vec::new(), |k0| {
        (k0.saturating_sub(before)..(k0 + after).min(n))
            .map(|k| {
                let (a, b) = (get(md, k), get(cl, k));
                json!({
                    "k": k,
                    "md": a.as_ref().map(|a| json!([a.pos.x, a.pos.y, a.heading, a.speed_kmh, a.lane, a.act, a.target_kmh, a.timer, a.routing, a.active, a.front, a.front_dist, a.steer_lane])),
                    "clone": b.as_ref().map(|b| json!([b.pos.x, b.pos.y, b.heading, b.speed_kmh, b.lane, b.act, b.active])),
                    "d": match (&a, &b) { (Some(a), Some(b)) => json!((a.pos - b.pos).norm()), _ => Value::Null },
                })
            })
            .collect()
    })
    };
    let window = window_at(first_cm, 3, 3);
    let window_half = window_at(first_half, 8, 3);
    let window_lane = window_at(firsts.get("lane").copied(), 4, 3);
    let window_dm = window_at(firsts.get("position > 0.1 m").copied(), 6, 2);
    json!({
        "car": m,
        "moving_steps": moving_steps,
        "first_active_md": first_active_md,
        "first_active_clone": first_active_cl,
        "first_cm": first_cm,
        "first_half_m": first_half,
        "first_quantity": first_q,
        "same_step": same_step,
        "firsts": firsts,
        "parked_max_m": parked_max,
        "max_m": max_all,
        "max_300_m": max_300,
        "within_half_all": within_all,
        "within_half_300": within_300,
        "window": window,
        "window_half": window_half,
        "window_lane": window_lane,
        "window_dm": window_dm,
    })
}

fn compare(trace: &str, out: &str) -> Res<()> {
    let tr: Value = serde_json::from_str(&std::fs::read_to_string(trace)?)?;
    let req_actions: Option<Value> = match std::env::var("TRACE_REQUEST") {
        Ok(p) => Some(serde_json::from_str(&std::fs::read_to_string(p)?)?),
        Err(_) => None,
    };
    let mut env = trace_env()?;
    let mut result = serde_json::Map::new();
    let seeds = tr["seeds"].as_object().ok_or("no seeds")?;
    for (seed_s, rec) in seeds {
        let seed: u64 = seed_s.parse()?;
        let world = own_world(&mut env, seed)?;
        let init = rec["init"].as_array().ok_or("no init")?;
        let mut steps: Vec<Value> = rec["steps"].as_array().ok_or("no steps")?.clone();
        // Actions: the request's (what MetaDrive replayed).
        if let Some(req) = &req_actions {
            let acts = req["rollouts"][seed_s.as_str()][0].as_array().ok_or("no actions")?;
            for (k, s) in steps.iter_mut().enumerate().skip(1) {
                s["action"] = acts[k - 1].clone();
            }
        }
        // Clone car j ↔ MetaDrive slot m, by reset position.
        let init_pos: Vec<Vec2> = init
            .iter()
            .map(|v| {
                let p = f64s(&v["position"]);
                Vec2::new(p[0], p[1])
            })
            .collect();
        let mut used = vec![false; init_pos.len()];
        let mut slot = Vec::new();
        let mut reset_gap = 0.0f64;
        for c in world.traffic().all_cars() {
            let dist = |m: usize| (init_pos[m] - c.position()).norm();
            let best = (0..init_pos.len()).filter(|&m| !used[m]).min_by(|&a, &b| dist(a).total_cmp(&dist(b)));
            let m = best.filter(|&m| dist(m) < 0.1);
            if let Some(m) = m {
                used[m] = true;
                reset_gap = reset_gap.max(dist(m));
            }
            slot.push(m);
        }
        let unmatched = slot.iter().filter(|m| m.is_none()).count() + used.iter().filter(|u| !**u).count();
        let md: Vec<Vec<Option<CarStep>>> =
            steps.iter().map(|s| s["cars"].as_array().map(|a| a.iter().map(md_car).collect()).unwrap_or_default()).collect();
        let mut modes = serde_json::Map::new();
        for (name, mode) in [
            ("actions", Mode::Actions),
            ("placed", Mode::Placed),
            ("placed_lane", Mode::PlacedLane),
            ("placed_nav", Mode::PlacedNav),
            ("onestep", Mode::OneStep),
        ] {
            if mode == Mode::Actions && req_actions.is_none() {
                continue;
            }
            let (cl, lane_mis, nav_mis) = run_mode(&world, &steps, &slot, init.len(), mode, env.config().crest_traffic_routing);
            let cars: Vec<Value> = (0..init.len()).map(|m| compare_car(&md, &cl, m)).collect();
            modes.insert(name.into(), Value::Array(cars));
            if mode == Mode::Placed {
                modes.insert("ego_lane_mismatch".into(), json!(lane_mis));
                modes.insert("nav_lane_mismatch".into(), json!(nav_mis));
            }
        }
        eprintln!("seed {seed}: {} steps, {} cars, unmatched {unmatched}, reset gap {reset_gap:.2e}", steps.len() - 1, init.len());
        result.insert(seed_s.clone(), json!({"steps": steps.len() - 1, "cars": init.len(), "unmatched": unmatched, "modes": modes}));
    }
    // Shares of the cars that moved (active on either side at some step) within 0.5 m of
    // MetaDrive's at every step, over the whole recorded episode and its first 300 steps.
    for mode in ["actions", "placed", "placed_lane", "placed_nav", "onestep"] {
        let cars: Vec<&Value> = result
            .values()
            .filter_map(|r| r["modes"][mode].as_array())
            .flatten()
            .filter(|c| c["moving_steps"].as_u64().unwrap_or(0) > 0)
            .collect();
        let share = |k: &str| cars.iter().filter(|c| c[k].as_bool() == Some(true)).count();
        let mut first_q: BTreeMap<String, usize> = BTreeMap::new();
        for c in &cars {
            let q = c["first_quantity"][0].as_str().unwrap_or("none").to_string();
            *first_q.entry(q).or_default() += 1;
        }
        println!(
            "{mode:12} cars {:3}  within 0.5 m: whole {:3} ({:.3}), first 300 steps {:3} ({:.3})  first quantity > tol: {first_q:?}",
            cars.len(),
            share("within_half_all"),
            share("within_half_all") as f64 / cars.len().max(1) as f64,
            share("within_half_300"),
            share("within_half_300") as f64 / cars.len().max(1) as f64,
        );
    }
    std::fs::write(out, serde_json::to_string_pretty(&Value::Object(result))?)?;
    Ok(())
}
