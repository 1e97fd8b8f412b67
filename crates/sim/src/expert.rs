//! A scripted expert driver for the ego: route-following lane keeping, lane changes where
//! the route needs them, curve-speed planning and IDM car following
//! (docs/metadrive-task.md#traffic).
//!
//! ```text
//!   per env step (act):
//!     1. track the target lane along the route roads (successor lane at each lane end)
//!     2. lane plan: per lane of the current route road, the fewest lane changes that still
//!        follow the remaining route (DP backwards over the route; changes only across
//!        non-solid lines); change one lane towards the best one when the target lane is
//!        clear (also to overtake a slow car when it costs nothing on the route)
//!     3. path = target lane + its successors along the route (≤ 8 lanes, look-ahead)
//!     4. steering: kinematic tracking law on the course angle, curvature
//!        κ_path + k_y·(r − r_ref) + k_θ·sin(φ − course), k_y = (ω/v)², k_θ = 2ζω/v,
//!        δ = atan(L·curvature) / max steer; r_ref = outward shift in sharp turns + a push
//!        away from continuous lines the footprint 0.4 s ahead would touch
//!     5. throttle: IDM; free term = idm::acceleration(v, v_target) (MetaDrive, δ = 10),
//!        v_target = min(cruise, curve speeds √(a_lat·R) reachable with `plan_decel`,
//!        a stop before the end of a lane that must be left); interaction term in SI units
//!        (bumper gap, s0, T, b) for the car ahead on the path or a predicted crossing
//!        conflict (constant-velocity car vs ego plans cruise / accelerate / brake: yield
//!        when only braking avoids it, hurry when accelerating avoids it)
//! ```
//!
//! [`Expert::act`] never allocates: the lane plan and the path live in fixed arrays.

use crate::geom::{Obb, Vec2, wrap_angle};
use crate::navigation::Navigation;
use crate::road::{Lane, LaneId, LaneShape, LineType, RoadId, RoadNetwork, WidthProfile};
use crate::traffic::idm;
use crate::world::{LINE_HALF_WIDTH, World};

/// Most lanes per road the lane planner handles (wider roads use their first 8).
pub const MAX_LANES: usize = 8;
/// Most lanes of the planned path (current target lane and successors).
pub const PATH_LANES: usize = 8;
/// Two lanes connect when the first one's end is this close to the second one's start [m].
const CONNECT_TOLERANCE: f64 = 0.1;
const INF: u32 = u32::MAX / 4;
/// Plan cost of entering a lane whose surface a tapered lane's solid line starts on
/// (counted like this many lane changes).
const HAZARD_COST: u32 = 4;
/// Acceleration at full throttle from rest [m/s²] (docs/metadrive-task.md#measured-dynamics:
/// ≈ 2.76).
const ACC_MAX: f64 = 2.8;
/// Deceleration at full brake [m/s²] (docs/metadrive-task.md#measured-dynamics: ≈ 11 with the 89 N
/// setting; lower bound).
const BRAKE_DECEL: f64 = 8.0;
/// Cars closer than this [m] are checked for crossing conflicts.
const CONFLICT_RADIUS: f64 = 35.0;
/// Prediction horizon of crossing conflicts [s].
const CONFLICT_HORIZON: f64 = 3.0;
/// Acceleration of the "pass first" plan of the conflict test [m/s²].
const GO_ACCEL: f64 = 2.0;
/// Deceleration of the "stop" plan of the conflict test [m/s²].
const STOP_DECEL: f64 = 4.0;
/// Speed aimed at while hurrying through a crossing conflict [km/h].
const RUSH_SPEED_KMH: f64 = 35.0;
/// Extra clearance of a crossing conflict [m].
const CONFLICT_MARGIN: f64 = 1.0;
/// Look-ahead of the line-clearance check [s].
const REPULSION_TIME: f64 = 0.4;
/// Clearance kept from continuous lines [m].
const LINE_CLEARANCE: f64 = 0.15;
/// Largest line-clearance correction [m].
const MAX_REPULSION: f64 = 1.0;
/// Distance ahead [m] over which sharp turns shift the tracked line outwards.
const SHIFT_LOOK_AHEAD: f64 = 15.0;
/// Route roads ahead of the current one checked for ramp tapers.
const HAZARD_ROADS: usize = 3;

/// Tuning of the expert. All speeds km/h, distances m, accelerations m/s², angles rad.
#[derive(Debug, Clone, PartialEq)]
pub struct ExpertConfig {
    /// Cruise speed on a free straight road [km/h].
    pub cruise_speed_kmh: f64,
    /// Largest lateral acceleration planned through curves [m/s²].
    pub max_lateral_accel: f64,
    /// Deceleration used to slow down before curves and lane ends [m/s²].
    pub plan_decel: f64,
    /// Distance ahead along the path searched for cars and curves [m].
    pub look_ahead: f64,
    /// Preview time of the path curvature feed-forward [s] (covers the one-step action delay).
    pub preview_time: f64,
    /// Natural frequency of the lateral error dynamics [rad/s].
    pub lateral_bandwidth: f64,
    /// Damping ratio of the lateral error dynamics.
    pub lateral_damping: f64,
    /// Lateral error used by the feedback is clipped to this [m] (bounds lane-change sharpness).
    pub max_lateral_error: f64,
    /// Largest outward shift of the tracked line in sharp turns [m].
    pub max_outward_shift: f64,
    /// Free distance needed ahead of the ego in the target lane of a lane change [m].
    pub lane_change_front_gap: f64,
    /// Free distance needed behind the ego in the target lane of a lane change [m].
    pub lane_change_back_gap: f64,
    /// IDM jam distance between bumpers [m].
    pub jam_distance: f64,
    /// IDM time headway [s].
    pub time_headway: f64,
    /// IDM comfortable deceleration [m/s²].
    pub comfort_decel: f64,
    /// Overtake a car ahead slower than this [km/h] when an adjacent lane is free (0 = never).
    pub overtake_below_kmh: f64,
}

impl Default for ExpertConfig {
    /// The tuning used by the Tut-Hard success test.
    fn default() -> Self {
        Self {
            cruise_speed_kmh: 40.0,
            max_lateral_accel: 2.5,
            plan_decel: 2.5,
            look_ahead: 60.0,
            preview_time: 0.15,
            lateral_bandwidth: 2.0,
            lateral_damping: 1.0,
            max_lateral_error: 1.5,
            max_outward_shift: 0.6,
            lane_change_front_gap: 12.0,
            lane_change_back_gap: 12.0,
            jam_distance: 3.0,
            time_headway: 1.0,
            comfort_decel: 3.0,
            overtake_below_kmh: 22.0,
        }
    }
}

/// The scripted expert: `act` maps the world and the ego's navigation to a MetaDrive action.
#[derive(Debug, Clone)]
pub struct Expert {
    cfg: ExpertConfig,
    /// Lane the expert steers to (on route road `k`), `None` before the first `act`.
    target: Option<LaneId>,
    /// Index into the route roads of the target lane's road.
    k: usize,
    /// World step of the last `act` (reset detection).
    last_step: u64,
    path: [LaneId; PATH_LANES],
    /// Path distance from the ego to the start of each path lane [m].
    base: [f64; PATH_LANES],
    path_n: usize,
    /// Ego half length and half width [m].
    ego_half: (f64, f64),
}

/// A car (or conflict point) ahead: bumper gap [m], closing speed [m/s], its speed [km/h].
#[derive(Debug, Clone, Copy)]
struct Front {
    gap: f64,
    dv: f64,
    speed_kmh: f64,
}

impl Expert {
    /// A fresh expert with tuning `cfg`.
    pub fn new(cfg: &ExpertConfig) -> Self {
        Self {
            cfg: cfg.clone(),
            target: None,
            k: 0,
            last_step: 0,
            path: [LaneId(0); PATH_LANES],
            base: [0.0; PATH_LANES],
            path_n: 0,
            ego_half: (0.0, 0.0),
        }
    }

    /// Forgets the episode state (also done automatically when the world's step counter
    /// goes back, e.g. on a new world).
    pub fn reset(&mut self) {
        self.target = None;
        self.k = 0;
        self.last_step = 0;
        self.path_n = 0;
    }

    /// The tuning.
    pub fn config(&self) -> &ExpertConfig {
        &self.cfg
    }

    /// The lane the expert currently steers to (`None` before the first `act`).
    pub fn target_lane(&self) -> Option<LaneId> {
        self.target
    }

    /// Action `[steering, throttle_brake]` in [-1, 1]² for the ego of `world` following the
    /// route of `nav` (call after `nav.update` at the current pose). Allocation-free.
    pub fn act(&mut self, world: &World, nav: &Navigation) -> [f64; 2] {
        let map = world.map();
        let net = &map.network;
        let route = nav.route_roads();
        let ego = world.ego();
        let p = ego.position();
        let v = ego.speed();
        if world.steps() < self.last_step || self.target.is_none_or(|t| t.0 as usize >= net.lanes().len()) || route.is_empty() {
            self.reset();
        }
        self.last_step = world.steps();
        self.ego_half = (0.5 * ego.params().length, 0.5 * ego.params().width);
        if route.is_empty() {
            return [0.0, -1.0];
        }
        let target = match self.target {
            Some(t) => t,
            None => self.init(net, route, nav.current_lane(), p),
        };
        let target = self.advance(net, route, target, p);
        // Lane plan on the current road.
        let mut raw = [INF; MAX_LANES];
        lane_plan(net, route, self.k, p, &mut raw);
        let road = net.road(route[self.k]);
        let n = road.lane_count().min(MAX_LANES);
        let cur = lane_pos(net, target);
        let (_, r_t) = net.lane(target).local_coordinates(p);
        let best = best_lane(net, route[self.k], &raw, cur, n);
        let mut must_change = false;
        let mut target = target;
        if let Some(m) = best
            && m != cur
        {
            must_change = true;
            let side = if m > cur { cur + 1 } else { cur - 1 };
            if r_t.abs() < 0.8 && self.lane_clear(world, road.lane_id(side), p) {
                target = road.lane_id(side);
            }
        } else if self.cfg.overtake_below_kmh > 0.0 && r_t.abs() < 0.5 {
            self.build_path(net, route, target, p);
            if let Some(f) = self.front(world, &mut false)
                && f.gap < 40.0
                && f.speed_kmh < self.cfg.overtake_below_kmh
            {
                for side in [cur.wrapping_sub(1), cur + 1] {
                    if side < n
                        && raw[side] <= raw[cur]
                        && changeable(net, route[self.k], cur, side)
                        && self.lane_clear(world, road.lane_id(side), p)
                    {
                        target = road.lane_id(side);
                        break;
                    }
                }
            }
        }
        self.target = Some(target);
        self.build_path(net, route, target, p);

        // Lateral control (kinematic tracking law on the course angle, gains scheduled with
        // speed): curvature = κ_path + k_y·(r − r_ref) + k_θ·sin(φ − course),
        // k_y = (ω/v)², k_θ = 2ζω/v. r_ref shifts the tracked line outwards by half-length²/R
        // before and in sharp turns, plus a push away from continuous lines the predicted
        // footprint would touch (see `line_repulsion`).
        let lane = net.lane(target);
        let (s_e, r) = lane.local_coordinates(p);
        let lane_heading = lane.heading_at(s_e.clamp(0.0, lane.length));
        let vel = ego.velocity();
        let course = if v > 1.0 { vel.y.atan2(vel.x) } else { ego.heading() };
        let e_h = wrap_angle(lane_heading - course);
        let (_, kappa) = self.path_heading_curvature(net, self.cfg.preview_time * v);
        let params = ego.params();
        let hl = 0.5 * params.length;
        let k_sharp = self.sharpest_curvature(net, SHIFT_LOOK_AHEAD);
        let r_ref = (hl * hl * k_sharp).clamp(-self.cfg.max_outward_shift, self.cfg.max_outward_shift);
        let r_ref = r_ref + line_repulsion(world, lane_heading);
        let vs = v.max(4.0);
        let ky = (self.cfg.lateral_bandwidth / vs).powi(2);
        let kt = 2.0 * self.cfg.lateral_damping * self.cfg.lateral_bandwidth / vs;
        let r_c = (r - r_ref).clamp(-self.cfg.max_lateral_error, self.cfg.max_lateral_error);
        let delta = (params.wheelbase() * (kappa + ky * r_c + kt * e_h.sin())).atan();
        let steering = (delta / params.max_steering_rad()).clamp(-1.0, 1.0);

        // Longitudinal control.
        let mut v_t = self.cfg.cruise_speed_kmh / 3.6;
        let b = self.cfg.plan_decel;
        for i in 0..self.path_n {
            let l = net.lane(self.path[i]);
            if self.base[i] > self.cfg.look_ahead {
                break;
            }
            if let Some((radius, _, _)) = l.arc() {
                let vc = (self.cfg.max_lateral_accel * radius).sqrt();
                let d = self.base[i].max(0.0);
                v_t = v_t.min((vc * vc + 2.0 * b * d).sqrt());
            }
        }
        if must_change && target == self.path[0] {
            // Still waiting to change lanes: stop before the lane ends.
            let rem = self.remaining_on_lane(net, p);
            v_t = v_t.min((2.0 * b * (rem - 8.0).max(0.0)).sqrt().max(if rem > 8.0 { 5.0 / 3.6 } else { 0.0 }));
        }
        // IDM in SI units: the free-road term is MetaDrive's (δ = 10), the interaction term
        // uses a bumper gap with jam distance s0, headway T and comfortable decelerations.
        let free = idm::acceleration(ego.speed_km_h(), v_t * 3.6, None);
        let mut acc = ACC_MAX * free;
        let mut rush = false;
        let front = self.front(world, &mut rush);
        if let Some(f) = front {
            let ss = self.cfg.jam_distance + v * self.cfg.time_headway + v * f.dv / (2.0 * (ACC_MAX * self.cfg.comfort_decel).sqrt());
            acc -= ACC_MAX * (ss.max(0.0) / f.gap.max(0.1)).powi(2);
        }
        if rush {
            // Hurry through a crossing conflict: a higher target speed overrides the gap terms
            // (the conflicting car, often also "ahead on the path", is crossing away).
            acc = acc.max(ACC_MAX * idm::acceleration(ego.speed_km_h(), (v_t * 3.6).max(RUSH_SPEED_KMH), None));
        }
        let thr = if acc >= 0.0 { acc / ACC_MAX } else { acc / BRAKE_DECEL };
        [steering, thr.clamp(-1.0, 1.0)]
    }

    fn init(&mut self, net: &RoadNetwork, route: &[RoadId], lane: LaneId, p: Vec2) -> LaneId {
        let road = net.lane_road(lane);
        if let Some(k) = route.iter().position(|&r| r == road) {
            self.k = k;
            lane
        } else {
            self.k = 0;
            closest_on_road(net, route[0], p)
        }
    }

    /// Moves the target lane to its route successor once the ego is past its end.
    fn advance(&mut self, net: &RoadNetwork, route: &[RoadId], mut target: LaneId, p: Vec2) -> LaneId {
        for _ in 0..4 {
            let l = net.lane(target);
            let (s, _) = l.local_coordinates(p);
            if s <= l.length || self.k + 1 >= route.len() {
                break;
            }
            self.k += 1;
            target = successor_on(net, target, route[self.k]).unwrap_or_else(|| closest_on_road(net, route[self.k], p));
        }
        self.target = Some(target);
        target
    }

    /// Path from `target` along the route, each next lane the successor the plan prefers.
    fn build_path(&mut self, net: &RoadNetwork, route: &[RoadId], target: LaneId, p: Vec2) {
        let (s, _) = net.lane(target).local_coordinates(p);
        self.path[0] = target;
        self.base[0] = -s;
        self.path_n = 1;
        let mut reach = net.lane(target).length - s;
        let mut kk = self.k;
        while self.path_n < PATH_LANES && kk + 1 < route.len() && reach < self.cfg.look_ahead + 20.0 {
            kk += 1;
            let prev = self.path[self.path_n - 1];
            let next = successor_on(net, prev, route[kk]).unwrap_or_else(|| closest_on_road(net, route[kk], net.lane(prev).end()));
            self.path[self.path_n] = next;
            self.base[self.path_n] = reach;
            self.path_n += 1;
            reach += net.lane(next).length;
        }
    }

    /// Path heading [rad] and curvature [1/m] (+ = left) `ahead` metres down the path.
    fn path_heading_curvature(&self, net: &RoadNetwork, ahead: f64) -> (f64, f64) {
        let mut i = 0;
        while i + 1 < self.path_n && self.base[i + 1] <= ahead {
            i += 1;
        }
        let l = net.lane(self.path[i]);
        let s = (ahead - self.base[i]).clamp(0.0, l.length);
        let kappa = match l.shape {
            LaneShape::Circular { radius, dir, .. } => dir / radius,
            LaneShape::Straight { .. } => 0.0,
        };
        (l.heading_at(s), kappa)
    }

    /// Signed curvature [1/m] of the sharpest path lane overlapping `[0, ahead]` m ahead.
    fn sharpest_curvature(&self, net: &RoadNetwork, ahead: f64) -> f64 {
        let mut best = 0.0f64;
        for i in 0..self.path_n {
            if self.base[i] > ahead {
                break;
            }
            let l = net.lane(self.path[i]);
            if self.base[i] + l.length < 0.0 {
                continue;
            }
            if let LaneShape::Circular { radius, dir, .. } = l.shape
                && 1.0 / radius > best.abs()
            {
                best = dir / radius;
            }
        }
        best
    }

    /// Distance [m] from the ego at `p` [m] to the end of the first path lane.
    fn remaining_on_lane(&self, net: &RoadNetwork, p: Vec2) -> f64 {
        let l = net.lane(self.path[0]);
        l.length - l.local_coordinates(p).0
    }

    /// First path distance [m] of the ego plan `plan` (path distance [m] at time t [s]) at
    /// which the ego (inflated by [`CONFLICT_MARGIN`]) overlaps the car at `q` [m] moving
    /// with `u` [m/s], within [`CONFLICT_HORIZON`].
    fn conflict(&self, net: &RoadNetwork, q: Vec2, u: Vec2, obb: Obb, plan: impl Fn(f64) -> f64) -> Option<f64> {
        let mut t = 0.0;
        while t <= CONFLICT_HORIZON {
            let g = plan(t);
            let (e, eh) = self.path_pose(net, g);
            let me = Obb::new(e, eh, 2.0 * (self.ego_half.0 + CONFLICT_MARGIN), 2.0 * (self.ego_half.1 + CONFLICT_MARGIN));
            let other = Obb::new(q + u * t, obb.heading, 2.0 * obb.half_length, 2.0 * obb.half_width);
            if me.overlaps(&other) {
                return Some(g);
            }
            t += 0.2;
        }
        None
    }

    /// Pose (point [m], heading [rad]) `d` metres down the path's centre line.
    fn path_pose(&self, net: &RoadNetwork, d: f64) -> (Vec2, f64) {
        let mut i = 0;
        while i + 1 < self.path_n && self.base[i + 1] <= d {
            i += 1;
        }
        let l = net.lane(self.path[i]);
        let s = d - self.base[i];
        if s > l.length {
            // Past the end of the route: straight continuation.
            (l.end() + Vec2::from_heading(l.end_heading()) * (s - l.length), l.end_heading())
        } else {
            (l.position(s, 0.0), l.heading_at(s.max(0.0)))
        }
    }

    /// Most constraining car: the nearest one ahead on the path (or right in front of the
    /// ego), or the nearest predicted crossing conflict (constant-velocity prediction of the
    /// car against the ego driving down the path at `max(v, 2 m/s)`), as a bumper gap.
    fn front(&self, world: &World, rush: &mut bool) -> Option<Front> {
        let net = world.network();
        let ego = world.ego();
        let p = ego.position();
        let fwd = ego.heading_dir();
        let ehw = 0.5 * ego.params().width;
        let ehl = 0.5 * ego.params().length;
        let v = ego.speed();
        let v_plan = v.max(2.0);
        let mut best: Option<Front> = None;
        let r2 = (self.cfg.look_ahead + 10.0).powi(2);
        let mut keep = |gap: f64, dv: f64, speed: f64| {
            if best.is_none_or(|b: Front| gap < b.gap) {
                best = Some(Front { gap, dv, speed_kmh: speed * 3.6 });
            }
        };
        for c in world.traffic().cars() {
            let q = c.position();
            let d = q - p;
            if d.dot(d) > r2 {
                continue;
            }
            let obb = c.obb();
            let u = c.velocity();
            let mut gap = f64::INFINITY;
            // Body frame test: right in front of the ego.
            let x = d.dot(fwd);
            let y = d.dot(fwd.perp());
            if x > 0.0 && x < 15.0 && y.abs() < ehw + obb.half_width + 0.4 {
                gap = x;
            }
            // Along the path.
            for i in 0..self.path_n {
                let l = net.lane(self.path[i]);
                let (s, r) = l.local_coordinates(q);
                if s < -1.0 || s > l.length + 1.0 {
                    continue;
                }
                if r.abs() < 0.5 * l.width + obb.half_width * 0.8 {
                    let g = self.base[i] + s;
                    if g > 0.0 {
                        gap = gap.min(g);
                    }
                    break;
                }
            }
            if gap < self.cfg.look_ahead {
                keep(gap - ehl - obb.half_length, (ego.velocity() - u).dot(fwd), c.speed());
                continue;
            }
            // Crossing conflict (a car following in the ego's lane is its own business).
            let follower = x < -ehl && y.abs() < 2.5 && u.dot(fwd) > 0.85 * u.norm();
            if follower || d.dot(d) > CONFLICT_RADIUS * CONFLICT_RADIUS {
                continue;
            }
            // Three ego plans down the path: constant speed (≥ 2 m/s), accelerating, braking.
            let cruise = |t: f64| v_plan * t;
            let go = |t: f64| v * t + 0.5 * GO_ACCEL * t * t;
            let stop = |t: f64| {
                let ts = v / STOP_DECEL;
                let tt = t.min(ts);
                v * tt - 0.5 * STOP_DECEL * tt * tt
            };
            let Some(g) = self.conflict(net, q, u, obb, cruise) else { continue };
            if self.conflict(net, q, u, obb, go).is_none() || self.conflict(net, q, u, obb, stop).is_some() {
                // Passing first works (or stopping would not help): hurry through.
                *rush = true;
            } else if g > 0.5 {
                keep(g, v, 0.0);
            }
        }
        best
    }

    /// Whether lane `lane` is free `lane_change_back_gap` behind and `lane_change_front_gap`
    /// ahead of the ego's projection on it.
    fn lane_clear(&self, world: &World, lane: LaneId, p: Vec2) -> bool {
        let net = world.network();
        let l = net.lane(lane);
        if l.profile != WidthProfile::Constant {
            return false;
        }
        let (s0, _) = l.local_coordinates(p);
        let v = world.ego().speed();
        world.traffic().cars().all(|c| {
            let (s, r) = l.local_coordinates(c.position());
            if r.abs() > 0.5 * l.width + c.obb().half_width {
                return true;
            }
            let ds = s - s0;
            // Cars behind that are faster need more room.
            let closing = (c.speed() - v).max(0.0);
            !(ds < self.cfg.lane_change_front_gap && ds > -(self.cfg.lane_change_back_gap + 3.0 * closing))
        })
    }
}

/// Lateral correction [m] (+ right, in the frame of a lane with heading `ref_heading` [rad])
/// that keeps the ego footprint predicted [`REPULSION_TIME`] ahead at least
/// [`LINE_CLEARANCE`] from every continuous line, using the same lane/line test as
/// [`crate::world::Contacts`] (so it also avoids lines extended past their lane ends).
fn line_repulsion(world: &World, ref_heading: f64) -> f64 {
    let net = world.network();
    let ego = world.ego();
    let pr = ego.params();
    let pos = ego.position() + ego.velocity() * REPULSION_TIME;
    let obb = Obb::new(pos, ego.heading() + ego.yaw_rate() * REPULSION_TIME, pr.length, pr.width);
    let corners = obb.corners();
    let mut lanes = [LaneId(0); 16];
    let mut n = 0;
    for q in [obb.center, corners[0], corners[1], corners[2], corners[3]] {
        net.for_each_lane_at(q, |id, _, _| {
            if n < lanes.len() && !lanes[..n].contains(&id) {
                lanes[n] = id;
                n += 1;
            }
        });
    }
    let (mut push_left, mut push_right) = (0.0f64, 0.0f64);
    for &id in &lanes[..n] {
        let lane = net.lane(id);
        let (mut smin, mut smax, mut rmin, mut rmax) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for q in corners {
            let (s, r) = lane.local_coordinates(q);
            smin = smin.min(s);
            smax = smax.max(s);
            rmin = rmin.min(r);
            rmax = rmax.max(r);
        }
        if smax < 0.0 || smin > lane.length {
            continue;
        }
        let half = 0.5 * lane.width_at(lane.local_coordinates(obb.center).0.clamp(0.0, lane.length)) - LINE_HALF_WIDTH - LINE_CLEARANCE;
        let same = Vec2::from_heading(lane.heading_at(lane.local_coordinates(obb.center).0.clamp(0.0, lane.length)))
            .dot(Vec2::from_heading(ref_heading))
            >= 0.0;
        let (_, rc) = lane.local_coordinates(obb.center);
        // Right line, when the footprint is left of it (its centre inside).
        if lane.lines[1].is_solid() && rc < half && rmax > half {
            let d = rmax - half;
            if same { push_left = push_left.max(d) } else { push_right = push_right.max(d) }
        }
        if lane.lines[0].is_solid() && rc > -half && rmin < -half {
            let d = -half - rmin;
            if same { push_right = push_right.max(d) } else { push_left = push_left.max(d) }
        }
    }
    (push_right - push_left).clamp(-MAX_REPULSION, MAX_REPULSION)
}

/// Index of `lane` within its road (0 = leftmost).
fn lane_pos(net: &RoadNetwork, lane: LaneId) -> usize {
    let road = net.road(net.lane_road(lane));
    (lane.0 - road.lane_id(0).0) as usize
}

/// The lane of road `road` that starts where `lane` ends.
fn successor_on(net: &RoadNetwork, lane: LaneId, road: RoadId) -> Option<LaneId> {
    let end = net.lane(lane).end();
    let rd = net.road(road);
    (0..rd.lane_count()).map(|k| rd.lane_id(k)).find(|&id| (net.lane(id).start() - end).norm() < CONNECT_TOLERANCE)
}

/// The lane of road `road` closest to `p` (MetaDrive lane distance).
fn closest_on_road(net: &RoadNetwork, road: RoadId, p: Vec2) -> LaneId {
    let rd = net.road(road);
    let mut best = (rd.lane_id(0), f64::INFINITY);
    for k in 0..rd.lane_count() {
        let id = rd.lane_id(k);
        let d = net.lane(id).distance(p);
        if d < best.1 {
            best = (id, d);
        }
    }
    best.0
}

/// Whether a car may change from lane `a` to lane `b` of `road`: only broken lines between them
/// and `b` has a constant width. Junction interiors (no lines) are not changed in.
fn changeable(net: &RoadNetwork, road: RoadId, a: usize, b: usize) -> bool {
    let lanes: &[Lane] = net.road_lanes(road);
    if b >= lanes.len() || lanes[b].profile != WidthProfile::Constant {
        return false;
    }
    let broken = |t: LineType| matches!(t, LineType::BrokenWhite | LineType::BrokenYellow);
    (a.min(b)..a.max(b)).all(|i| broken(lanes[i].lines[1]) && broken(lanes[i + 1].lines[0]))
}

/// Whether a tapered (varying-width) lane of another road starts or ends on the surface of
/// `lane` beyond longitude `s_min` [m]: its solid edge then cuts through `lane` (ramp tapers).
fn tapered_hazard(net: &RoadNetwork, lane: LaneId, s_min: f64) -> bool {
    let l = net.lane(lane);
    let road = net.lane_road(lane);
    net.lanes().iter().enumerate().any(|(i, x)| {
        x.profile != WidthProfile::Constant
            && net.lane_road(LaneId(i as u32)) != road
            && [x.start(), x.end()].into_iter().any(|q| {
                let (s, r) = l.local_coordinates(q);
                s >= s_min && s <= l.length + 0.5 && r.abs() < 0.5 * l.width
            })
    })
}

/// For each lane of route road `k`: the fewest lane changes needed on the rest of the route
/// when staying in that lane to the road's end (`INF` if the lane does not lead on); lanes
/// crossed by a ramp taper within the next few roads cost [`HAZARD_COST`] extra.
/// `p` [m] is the ego position (hazards behind it on road `k` are ignored).
fn lane_plan(net: &RoadNetwork, route: &[RoadId], k: usize, p: Vec2, raw_out: &mut [u32; MAX_LANES]) {
    let last = route.len() - 1;
    let mut next_cost = [0u32; MAX_LANES];
    for j in (k..=last).rev() {
        let road = net.road(route[j]);
        let n = road.lane_count().min(MAX_LANES);
        let mut raw = [INF; MAX_LANES];
        for (l, c) in raw.iter_mut().enumerate().take(n) {
            let id = road.lane_id(l);
            *c = if j == last {
                0
            } else {
                successor_on(net, id, route[j + 1]).map_or(INF, |m| next_cost[lane_pos(net, m).min(MAX_LANES - 1)])
            };
            if *c < INF && j <= k + HAZARD_ROADS {
                let s_min = if j == k { net.lane(id).local_coordinates(p).0 - 3.0 } else { f64::NEG_INFINITY };
                if tapered_hazard(net, id, s_min) {
                    *c += HAZARD_COST;
                }
            }
        }
        if j == k {
            *raw_out = raw;
            return;
        }
        let mut cost = [INF; MAX_LANES];
        for (l, c) in cost.iter_mut().enumerate().take(n) {
            for (m, &rm) in raw.iter().enumerate().take(n) {
                if rm < INF && (l == m || changeable(net, route[j], l, m)) {
                    *c = (*c).min(rm + l.abs_diff(m) as u32);
                }
            }
        }
        next_cost = cost;
    }
}

/// The lane to head for on `road` from lane `cur`: `cur` if it is as good as any reachable
/// lane, else the nearest reachable lane of least total cost. `None` if nothing leads on.
fn best_lane(net: &RoadNetwork, road: RoadId, raw: &[u32; MAX_LANES], cur: usize, n: usize) -> Option<usize> {
    let mut best: Option<(u32, u32, usize, usize)> = None;
    for (m, &rm) in raw.iter().enumerate().take(n) {
        if rm >= INF || !(m == cur || changeable(net, road, cur, m)) {
            continue;
        }
        let key = (rm + cur.abs_diff(m) as u32, rm, cur.abs_diff(m), m);
        if best.is_none_or(|b| key < b) {
            best = Some(key);
        }
    }
    best.map(|b| b.3)
}
