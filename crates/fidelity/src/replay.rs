//! The state replay: MetaDrive's recorded states put into the clone step by step
//! (`DriveEnv::replay_step`: no dynamics, then the clone's own navigation update, events,
//! reward and observation), compared with what MetaDrive returned.

use crate::FidelityError;
use crate::export::{ExportedScenario, RecordedStep, point};
use crate::open_loop::Sequence;
use crest_env::Env;
use crest_env::drive::{DriveEnv, ReplayStep};
use crest_sim::geom::Vec2;
use crest_sim::traffic::TrafficConfig;
use crest_sim::vehicle::KinematicState;
use crest_sim::world::World;
use serde::Serialize;

/// Tolerance of the agreement fractions.
pub const REPLAY_TOL: f64 = 1e-3;
/// MetaDrive's event keys compared (the exporter's `EVENTS`).
pub const REPLAY_EVENTS: [&str; 7] =
    ["crash_vehicle", "crash_object", "crash_building", "crash_sidewalk", "out_of_road", "arrive_dest", "max_step"];
/// Observation groups of the default 259-d layout (crest_env::drive::obs): name, first index, end.
pub const OBS_GROUPS: [(&str, usize, usize); 10] = [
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
pub fn obs_dim_name(i: usize) -> String {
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
#[derive(Debug, Clone, Default, Serialize)]
pub struct ErrStat {
    /// Entries.
    pub n: u64,
    /// Entries within [`REPLAY_TOL`].
    pub within: u64,
    /// Sum of the errors.
    pub sum: f64,
    /// Largest error.
    pub max: f64,
    /// Where the largest was (seed sequence@step …).
    pub at: String,
}

impl ErrStat {
    /// Adds one error (NaN counts as infinite); `at` names it if it is the largest.
    pub fn add(&mut self, err: f64, at: impl FnOnce() -> String) {
        let err = if err.is_nan() { f64::INFINITY } else { err };
        self.n += 1;
        self.within += u64::from(err <= REPLAY_TOL);
        self.sum += err;
        if err > self.max || self.n == 1 {
            self.max = err;
            self.at = at();
        }
    }

    /// Adds another's entries.
    pub fn merge(&mut self, o: &ErrStat) {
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

    /// Mean error (NaN when empty).
    pub fn mean(&self) -> f64 {
        if self.n == 0 { f64::NAN } else { self.sum / self.n as f64 }
    }

    /// Fraction within [`REPLAY_TOL`] (NaN when empty).
    pub fn frac(&self) -> f64 {
        if self.n == 0 { f64::NAN } else { self.within as f64 / self.n as f64 }
    }

    /// The merge of `dims[a..b]`.
    pub fn group(dims: &[ErrStat], a: usize, b: usize) -> ErrStat {
        let mut g = ErrStat::default();
        for d in dims.get(a..b.min(dims.len())).unwrap_or(&[]) {
            g.merge(d);
        }
        g
    }

    /// The merge of all of `stats`.
    pub fn merged<'a>(stats: impl IntoIterator<Item = &'a ErrStat>) -> ErrStat {
        let mut g = ErrStat::default();
        stats.into_iter().for_each(|s| g.merge(s));
        g
    }
}

/// One event's agreement over the replayed steps.
#[derive(Debug, Clone, Default, Serialize)]
pub struct EventStat {
    /// The event's key.
    pub event: &'static str,
    /// Steps where MetaDrive reports it.
    pub real: u64,
    /// Steps where the clone reports it.
    pub clone: u64,
    /// Steps where they differ.
    pub differ: u64,
    /// The first few differing steps (seed sequence@step real/clone).
    pub examples: Vec<String>,
}

/// Agreement of the navigation state.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct NavAgreement {
    /// States with the same reference road.
    pub same_ref_road: u64,
    /// States with the same current lane.
    pub same_lane: u64,
    /// States compared.
    pub n: u64,
}

/// Everything the state replay measured, per sequence (indexed as [`Sequence::ALL`]).
#[derive(Debug, Clone, Serialize)]
pub struct ReplayStats {
    /// `[sequence][obs index]`.
    pub obs: Vec<Vec<ErrStat>>,
    /// Lidar rays where either side sees something (< 1), per sequence.
    pub lidar_hit: Vec<ErrStat>,
    /// Reward of every replayed step, per sequence.
    pub reward: Vec<ErrStat>,
    /// Reward of the steps without any event on either side, per sequence.
    pub reward_dense: Vec<ErrStat>,
    /// Per event of [`REPLAY_EVENTS`].
    pub events: Vec<EventStat>,
    /// Rollouts replayed, per sequence.
    pub rollouts: Vec<usize>,
    /// States replayed (step 0 included), per sequence.
    pub steps: Vec<usize>,
    /// Navigation agreement.
    pub navigation: NavAgreement,
    /// The first few navigation differences.
    pub nav_examples: Vec<String>,
    /// |MetaDrive speed_km_h − 3.6·|velocity|| [km/h] (what a state of position, heading,
    /// velocity cannot carry).
    pub speed_repr_kmh: ErrStat,
    /// Largest distance between MetaDrive's `last_position` and the previous recorded position [m].
    pub last_position_gap_m: f64,
    /// Largest distance between MetaDrive's reset poses (ego, cars) and the imported ones [m].
    pub reset_gap_m: f64,
    /// Recorded cars without a clone car, and vice versa.
    pub unmatched_cars: u64,
    /// Vehicles outside the export order.
    pub unknown_vehicles: u64,
}

impl ReplayStats {
    /// Empty statistics for observations of `dim` values.
    pub fn new(dim: usize) -> Self {
        let seqs = Sequence::ALL.len();
        Self {
            obs: vec![vec![ErrStat::default(); dim]; seqs],
            lidar_hit: vec![ErrStat::default(); seqs],
            reward: vec![ErrStat::default(); seqs],
            reward_dense: vec![ErrStat::default(); seqs],
            events: REPLAY_EVENTS.iter().map(|&event| EventStat { event, ..EventStat::default() }).collect(),
            rollouts: vec![0; seqs],
            steps: vec![0; seqs],
            navigation: NavAgreement::default(),
            nav_examples: Vec::new(),
            speed_repr_kmh: ErrStat::default(),
            last_position_gap_m: 0.0,
            reset_gap_m: 0.0,
            unmatched_cars: 0,
            unknown_vehicles: 0,
        }
    }

    /// Per-dimension errors merged over the sequences.
    pub fn obs_all(&self) -> Vec<ErrStat> {
        let dim = self.obs.first().map_or(0, Vec::len);
        let mut all = vec![ErrStat::default(); dim];
        for seq in &self.obs {
            for (a, d) in all.iter_mut().zip(seq) {
                a.merge(d);
            }
        }
        all
    }
}

/// The clone's name of a road in MetaDrive's spelling.
fn road_name(w: &World, road: crest_sim::road::RoadId) -> [String; 2] {
    let k = w.network().road(road).key;
    [k.from.to_string(), k.to.to_string()]
}

/// Replays one recorded MetaDrive rollout of scenario `sc` in the clone: the scenario is
/// imported with the rollout's reset traffic, each recorded ego and car state is put into the
/// clone by `DriveEnv::replay_step`, and observation, reward, events and navigation are
/// compared with MetaDrive's at every step (step 0: the reset observation).
pub fn replay(
    env: &mut DriveEnv,
    sc: &ExportedScenario,
    roll: &[RecordedStep],
    cfg: &TrafficConfig,
    seq: Sequence,
    rep: &mut ReplayStats,
) -> Result<(), FidelityError> {
    let (seed, name) = (sc.seed, seq.name());
    let s = seq as usize;
    let bad = |why: String| FidelityError::Import { seed, why: format!("replay of {name}: {why}") };
    let first = roll.first().ok_or_else(|| bad("empty rollout".into()))?;
    let init = first.traffic_init.as_deref().ok_or_else(|| bad("rollout was not recorded (no `traffic_init`)".into()))?;
    // The scenario with the rollout's own reset traffic (MetaDrive re-creates the cars per reset).
    let imported = crest_sim::import::import(&sc.spec_with(Some(init))?).map_err(|e| bad(e.to_string()))?;
    let world = imported.world(cfg, seed, true).map_err(|e| bad(e.to_string()))?;
    // Clone car j ↔ recorded slot m, by reset position.
    let init_pos: Vec<Vec2> = init.iter().map(|t| point(t.position)).collect();
    let mut used = vec![false; init_pos.len()];
    let mut slot: Vec<Option<usize>> = Vec::new();
    for c in world.traffic().all_cars() {
        let dist = |m: usize| (init_pos[m] - c.position()).norm();
        let best = (0..init_pos.len()).filter(|&m| !used[m]).min_by(|&a, &b| dist(a).total_cmp(&dist(b)));
        let m = best.filter(|&m| dist(m) < 0.1);
        if let Some(m) = m {
            used[m] = true;
            rep.reset_gap_m = rep.reset_gap_m.max(dist(m));
        }
        slot.push(m);
    }
    rep.unmatched_cars += slot.iter().filter(|m| m.is_none()).count() as u64 + used.iter().filter(|u| !**u).count() as u64;
    let dim = env.observation_space().dim();
    let mut obs = vec![0.0f32; dim];
    env.reset_world(world, &mut obs).map_err(|e| bad(e.to_string()))?;
    rep.rollouts[s] += 1;
    let mut traffic: Vec<(usize, Option<KinematicState>)> = Vec::with_capacity(slot.len());
    let mut prev = Vec2::default();
    for (k, rec) in roll.iter().enumerate() {
        let e = rec.ego.as_ref().ok_or_else(|| bad("recorded step without `ego`".into()))?;
        let pos = Vec2::new(e.x, e.y);
        let vel = Vec2::new(e.vx, e.vy);
        rep.speed_repr_kmh.add((e.speed_kmh - vel.norm() * 3.6).abs(), || format!("{seed} {name}@{k}"));
        rep.unknown_vehicles += rec.unknown;
        let step = if k == 0 {
            rep.reset_gap_m = rep.reset_gap_m.max((pos - env.ego().expect("reset").position()).norm());
            None
        } else {
            rep.last_position_gap_m = rep.last_position_gap_m.max((point(e.last_position) - prev).norm());
            let ego = KinematicState::from_reported(pos, e.heading, vel, e.yaw_rate, e.steering, e.throttle_brake);
            let cars = rec.traffic.as_deref().ok_or_else(|| bad("recorded step without `traffic`".into()))?;
            traffic.clear();
            for (j, m) in slot.iter().enumerate() {
                let Some(m) = m else { continue };
                let st = match cars.get(*m) {
                    Some(Some(c)) => {
                        if c.len() < 5 {
                            return Err(bad("car state is not [x, y, heading, vx, vy, yaw_rate]".into()));
                        }
                        let yaw = c.get(5).copied().unwrap_or(0.0);
                        Some(KinematicState::from_reported(Vec2::new(c[0], c[1]), c[2], Vec2::new(c[3], c[4]), yaw, 0.0, 0.0))
                    }
                    _ => None,
                };
                traffic.push((j, st));
            }
            let rs = ReplayStep { action: [e.action[0] as f32, e.action[1] as f32], ego, traffic: &traffic };
            Some(env.replay_step(&rs, &mut obs).map_err(|e| bad(e.to_string()))?)
        };
        prev = pos;
        rep.steps[s] += 1;
        // Observation.
        let md = rec.obs.as_deref().ok_or_else(|| bad("recorded step without `obs`".into()))?;
        if md.len() != dim {
            return Err(bad(format!("MetaDrive observation has {} values, the clone {dim}", md.len())));
        }
        for (d, (&r, &c)) in md.iter().zip(&obs).enumerate() {
            let err = (r - c as f64).abs();
            rep.obs[s][d].add(err, || format!("{seed} {name}@{k}: real {r:.4} clone {c:.4}"));
            if d >= 19 && (r < 1.0 || c < 1.0) {
                rep.lidar_hit[s].add(err, || format!("{seed} {name}@{k} {}: real {r:.4} clone {c:.4}", obs_dim_name(d)));
            }
        }
        // Navigation.
        let (w, nav) = (env.world().expect("episode"), env.navigation().expect("episode"));
        let ref_road = road_name(w, nav.current_ref_road());
        let li = w.network().lane_index(nav.current_lane());
        let same_ref = e.ref_road.as_ref().is_some_and(|(a, b)| [a, b] == [&ref_road[0], &ref_road[1]]);
        let same_lane = e.lane.as_ref().is_some_and(|(f, t, i)| *f == li.from.to_string() && *t == li.to.to_string() && *i == li.id as u64);
        let n = &mut rep.navigation;
        (n.same_ref_road, n.same_lane, n.n) = (n.same_ref_road + u64::from(same_ref), n.same_lane + u64::from(same_lane), n.n + 1);
        if (!same_ref || !same_lane) && rep.nav_examples.len() < 8 {
            rep.nav_examples.push(format!(
                "{seed} {name}@{k}: ref road real {:?} clone ({}, {}); lane real {:?} clone ({}, {}, {})",
                e.ref_road, ref_road[0], ref_road[1], e.lane, li.from, li.to, li.id
            ));
        }
        // Reward and events.
        let Some(st) = step else { continue };
        let mut any = false;
        let mut names = Vec::new();
        for es in &mut rep.events {
            let r = rec.events.get(es.event).copied().unwrap_or(false);
            let c = st.info.events.iter().any(|x| x.name() == es.event);
            any |= r || c;
            es.real += u64::from(r);
            es.clone += u64::from(c);
            if r != c {
                es.differ += 1;
                if es.examples.len() < 6 {
                    es.examples.push(format!("{seed} {name}@{k} {}/{}", u8::from(r), u8::from(c)));
                }
            }
            if r || c {
                names.push(format!("{} {}/{}", es.event, u8::from(r), u8::from(c)));
            }
        }
        let err = (rec.reward - st.reward).abs();
        rep.reward[s].add(err, || format!("{seed} {name}@{k}: real {:.4} clone {:.4} [{}]", rec.reward, st.reward, names.join(", ")));
        if !any {
            rep.reward_dense[s].add(err, || format!("{seed} {name}@{k}: real {:.4} clone {:.4}", rec.reward, st.reward));
        }
    }
    Ok(())
}
