//! `LidarStateObservation` (docs/metadrive-task.md#observation): ego values, 10 navigation values,
//! the nearest vehicles, then the lidar, every value in [0, 1]. The `#…` references in this file are
//! sections of docs/metadrive-task.md.
//!
//! ```text
//!  default (259):
//!  idx  0 1      2        3      4        5  6        7         8           9..=13  14..=18  19..
//!       d_left   heading  speed  steering last action yaw rate  lat. offset ckpt 1  ckpt 2   lidar
//!       d_right  diff                     (steer, throttle)     in lane
//!
//!  general: [side | 6 ego values (idx 2–7 above) | lane | navi 10 | others 4·k | lidar]
//!    side   = d_left, d_right (2)      or the side-detector points (side_detector.num_lasers)
//!    lane   = lateral offset (1)       or the lane-line-detector points (lane_line_detector.num_lasers)
//!    others = k = lidar.num_others nearest vehicles × (x_fwd, y_left, vx_fwd, vy_left),
//!             only when the lidar is on (lidar.num_lasers > 0), see [`write_others`]
//! ```
//!
//! [`write_obs`] assembles it from what the sim reports after a step ([`ObsParts`]): the
//! road-derived ego values and the navigation part from `crest_sim::navigation::Navigation`,
//! speed / steering / yaw rate from the vehicle, the env's last action, the detector scans,
//! the nearest-vehicle features and the lidar scan. It writes into a caller buffer and never
//! allocates.
//!
//! The unit tests also hold an independent re-derivation of every default index from lane
//! geometry (`reference`), checked on hand-built situations and against `Navigation` on
//! generated maps.

use crest_sim::geom::{Obb, Vec2};
use crest_sim::navigation::EgoRoadObs;

/// `BaseMap.MAX_LANE_WIDTH` [m]: normaliser of the lateral values.
pub const MAX_LANE_WIDTH: f64 = 4.5;
/// `BaseMap.MAX_LANE_NUM` [count].
pub const MAX_LANE_NUM: f64 = 3.0;
/// Normaliser of the distances to the road borders, `(MAX_LANE_NUM + 1)·MAX_LANE_WIDTH` = 18 [m].
pub const BORDER_NORM: f64 = (MAX_LANE_NUM + 1.0) * MAX_LANE_WIDTH;
/// `BaseVehicle.MAX_STEERING` [deg]: divides the *normalised* steering (the #ego-state quirk).
pub const MAX_STEERING_NORM: f64 = 60.0;
/// Yaw-rate normaliser: heading change per env step [rad] at which idx 7 saturates.
pub const YAW_NORM: f64 = 0.1;
/// `NAVI_POINT_DIST` [m]: checkpoint vectors are clipped to this length and divided by it.
pub const NAVI_POINT_DIST: f64 = 50.0;
/// Largest Curve-block radius [m] (`BlockParameterSpace.CURVE` radius max).
pub const CURVE_MAX_RADIUS: f64 = 60.0;
/// Largest Curve-block angle [deg] (`BlockParameterSpace.CURVE` angle max).
pub const CURVE_MAX_ANGLE_DEG: f64 = 135.0;
/// Ego-state values before the navigation part [count].
pub const EGO_DIM: usize = 9;
/// Navigation values: two checkpoints × 5 [count].
pub const NAVI_DIM: usize = 10;
/// Values per nearest vehicle (`num_others`): relative position (forward, left) and relative
/// velocity (forward, left) [count].
pub const OTHER_DIM: usize = 4;

/// What the observation is made of, read from the sim after a step.
#[derive(Debug, Clone, Copy)]
pub struct ObsParts<'a> {
    /// idx 0, 1, 2, 8 from the navigation (`Navigation::ego_road_obs`), already in [0, 1].
    pub road: EgoRoadObs,
    /// idx 9–18 from the navigation (`Navigation::navi_obs`), already in [0, 1].
    pub navi: &'a [f32; NAVI_DIM],
    /// Ego speed [km/h].
    pub speed_km_h: f64,
    /// Ego class top speed (80) [km/h].
    pub max_speed_km_h: f64,
    /// Last normalised steering command in [−1, 1] (`vehicle.steering`) [-].
    pub steering: f64,
    /// The clipped action applied this step, `[steering, throttle]` (`[0, 0]` at reset) [-].
    pub last_action: [f64; 2],
    /// Ego heading after the step [rad].
    pub heading: f64,
    /// Ego heading before the step (= `heading` at reset) [rad].
    pub last_heading: f64,
    /// Side-detector values, hit distance / range, ray 0 to the left, counter-clockwise [-];
    /// they replace idx 0–1 (`road.left`, `road.right`) unless empty (detector off).
    pub side: &'a [f32],
    /// Lane-line-detector values, hit distance / range [-]; they replace the lateral offset
    /// (`road.lane_offset`, idx 8) unless empty (detector off).
    pub lane_line: &'a [f32],
    /// Nearest-vehicle features, [`OTHER_DIM`] per vehicle, already in [0, 1] (see
    /// [`write_others`]); placed between the navigation and the lidar [-].
    pub others: &'a [f32],
    /// Lidar values, hit distance / ray length, ray 0 straight ahead, counter-clockwise [-].
    pub lidar: &'a [f32],
}

#[inline]
fn clip01(x: f64) -> f32 {
    // NaN maps to 0 so that a degenerate input never leaves [0, 1].
    if x >= 1.0 {
        1.0
    } else if x > 0.0 {
        x as f32
    } else {
        0.0
    }
}

#[inline]
fn clip01_f32(x: f32) -> f32 {
    if x >= 1.0 {
        1.0
    } else if x > 0.0 {
        x
    } else {
        0.0
    }
}

/// Speed value, idx 3 (#ego-state): `clip01((speed_km_h + 1) / (max_speed_km_h + 1))`.
pub fn speed_value(speed_km_h: f64, max_speed_km_h: f64) -> f32 {
    clip01((speed_km_h + 1.0) / (max_speed_km_h + 1.0))
}

/// Steering value, idx 4 (#ego-state quirk): `clip01((steering / 60 + 1) / 2)` of the *normalised*
/// steering, so it stays within 0.5 ± 0.0083.
pub fn steering_value(steering: f64) -> f32 {
    clip01((steering / MAX_STEERING_NORM + 1.0) / 2.0)
}

/// Action value, idx 5–6 (#ego-state): `clip01((a + 1) / 2)`.
pub fn action_value(a: f64) -> f32 {
    clip01((a + 1.0) / 2.0)
}

/// Yaw-rate value, idx 7 (#ego-state): `β = arccos(clip(cos(θ − θ_before), 0, 1))`,
/// `clip01(β / 0.1)` (unsigned; saturates at 0.1 rad per step).
pub fn yaw_value(heading: f64, last_heading: f64) -> f32 {
    let cos_beta = (heading - last_heading).cos();
    clip01(cos_beta.clamp(0.0, 1.0).acos() / YAW_NORM)
}

/// Sequential writer into an observation buffer: values past its end are dropped.
struct Cursor<'a> {
    out: &'a mut [f32],
    at: usize,
}

impl Cursor<'_> {
    #[inline]
    fn push(&mut self, v: f32) {
        if let Some(o) = self.out.get_mut(self.at) {
            *o = clip01_f32(v);
        }
        self.at += 1;
    }
    #[inline]
    fn extend(&mut self, vs: &[f32]) {
        for &v in vs {
            self.push(v);
        }
    }
}

/// Observation length [count] (#observation): side part (2 or `side_lasers`), 6 ego values, lane
/// part (1 or `lane_line_lasers`), 10 navigation values, then, if `lidar_lasers > 0`,
/// `4 · num_others` nearest-vehicle values and the `lidar_lasers` rays.
pub fn obs_len(side_lasers: usize, lane_line_lasers: usize, lidar_lasers: usize, num_others: usize) -> usize {
    let side = if side_lasers == 0 { 2 } else { side_lasers };
    let lane = if lane_line_lasers == 0 { 1 } else { lane_line_lasers };
    let lidar = if lidar_lasers == 0 { 0 } else { lidar_lasers + OTHER_DIM * num_others };
    6 + side + lane + NAVI_DIM + lidar
}

/// Writes the observation (#observation) in MetaDrive's order: side part (idx 0–1 or the
/// side-detector points), heading diff, speed, steering, last action, yaw rate, lane part (lateral
/// offset or the lane-line-detector points), navigation, nearest vehicles, lidar; every value
/// clipped to [0, 1] (NaN → 0). `out.len()` should be the sum of the parts' lengths (see
/// [`obs_len`]); a shorter buffer gets the prefix that fits, a longer one keeps its tail.
pub fn write_obs(p: &ObsParts, out: &mut [f32]) {
    let mut c = Cursor { out, at: 0 };
    if p.side.is_empty() {
        c.push(p.road.left);
        c.push(p.road.right);
    } else {
        c.extend(p.side);
    }
    c.push(p.road.heading_diff);
    c.push(speed_value(p.speed_km_h, p.max_speed_km_h));
    c.push(steering_value(p.steering));
    c.push(action_value(p.last_action[0]));
    c.push(action_value(p.last_action[1]));
    c.push(yaw_value(p.heading, p.last_heading));
    if p.lane_line.is_empty() {
        c.push(p.road.lane_offset);
    } else {
        c.extend(p.lane_line);
    }
    c.extend(p.navi);
    c.extend(p.others);
    c.extend(p.lidar);
}

/// The ego as the nearest-vehicle features see it.
#[derive(Debug, Clone, Copy)]
pub struct OthersEgo {
    /// Position [m].
    pub position: Vec2,
    /// Heading [rad].
    pub heading: f64,
    /// World-frame velocity [km/h].
    pub velocity_km_h: Vec2,
    /// Class top speed [km/h] (velocity normaliser).
    pub max_speed_km_h: f64,
    /// Lidar range [m]: vehicles whose body comes within it are detected (MetaDrive's
    /// broad-phase cylinder), and the position normaliser.
    pub distance: f64,
}

/// A candidate for the nearest-vehicle features.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Other {
    /// Centre distance to the ego [m] (sort key).
    pub dist: f64,
    /// The four normalised features [-].
    pub features: [f32; OTHER_DIM],
}

/// Nearest-vehicle features (MetaDrive `Lidar.get_surrounding_vehicles_info`, #lidar,
/// `add_others_navi = False`): of the vehicles whose footprint comes within `ego.distance`
/// of the ego centre, the `out.len() / 4` nearest by centre distance, each as
/// `clip01((x_f / distance + 1) / 2)`, `clip01((y_l / distance + 1) / 2)`,
/// `clip01((vx_f / max_speed_km_h + 1) / 2)`, `clip01((vy_l / max_speed_km_h + 1) / 2)`, with
/// `(x_f, y_l)` the other's centre and `(vx_f, vy_l)` its velocity minus the ego's [km/h], in
/// the ego frame (forward, left); missing vehicles are four zeros. `cars` yields each other
/// vehicle's footprint [m, rad] and world velocity [km/h]. `scratch` is a reusable buffer
/// (no allocation once its capacity reaches `out.len() / 4`).
pub fn write_others(ego: &OthersEgo, cars: impl Iterator<Item = (Obb, Vec2)>, scratch: &mut Vec<Other>, out: &mut [f32]) {
    let k = out.len() / OTHER_DIM;
    out.fill(0.0);
    scratch.clear();
    if k == 0 || !(ego.distance > 0.0 && ego.max_speed_km_h > 0.0) {
        return;
    }
    let fwd = Vec2::from_heading(ego.heading);
    let left = fwd.perp();
    for (b, vel) in cars {
        let d = b.center - ego.position;
        let dist = d.norm();
        // Footprint distance from the ego centre (0 inside): the broad-phase overlap test.
        let (sn, cs) = b.heading.sin_cos();
        let (lx, ly) = (d.x * cs + d.y * sn, -d.x * sn + d.y * cs);
        let gap = ((lx.abs() - b.half_length).max(0.0)).hypot((ly.abs() - b.half_width).max(0.0));
        if gap.is_nan() || gap > ego.distance {
            continue;
        }
        let pos = scratch.partition_point(|o| o.dist <= dist);
        if pos >= k {
            continue;
        }
        let rv = vel - ego.velocity_km_h;
        let features = [
            clip01((d.dot(fwd) / ego.distance + 1.0) / 2.0),
            clip01((d.dot(left) / ego.distance + 1.0) / 2.0),
            clip01((rv.dot(fwd) / ego.max_speed_km_h + 1.0) / 2.0),
            clip01((rv.dot(left) / ego.max_speed_km_h + 1.0) / 2.0),
        ];
        if scratch.len() == k {
            scratch.pop();
        }
        scratch.insert(pos, Other { dist, features });
    }
    for (o, c) in out.chunks_exact_mut(OTHER_DIM).zip(scratch.iter()) {
        o.copy_from_slice(&c.features);
    }
}

/// An independent re-derivation of the observation from lane geometry (tests only).
#[cfg(test)]
pub(crate) mod reference {
    use super::*;
    use crest_sim::geom::Vec2;
    use crest_sim::road::{Lane, LaneShape};

    /// What the observation is made of, read from the sim after a step.
    #[derive(Debug, Clone, Copy)]
    pub struct ObsInput<'a> {
        /// Ego position as reported [m].
        pub position: Vec2,
        /// Ego heading [rad].
        pub heading: f64,
        /// Ego heading before this step (= `heading` at reset) [rad].
        pub last_heading: f64,
        /// Ego speed [km/h].
        pub speed_km_h: f64,
        /// Ego class top speed (80) [km/h].
        pub max_speed_km_h: f64,
        /// Last normalised steering command in [−1, 1] (`vehicle.steering`) [-].
        pub steering: f64,
        /// The clipped action applied this step, `[steering, throttle]` (`[0, 0]` at reset) [-].
        pub last_action: [f64; 2],
        /// The ego's current lane (`vehicle.lane`): idx 8 and the width `w` [m] of #ego-state and
        /// #navigation.
        pub lane: &'a Lane,
        /// `current_ref_lanes[0]`: the leftmost lane of the current reference road.
        pub ref_first: &'a Lane,
        /// `current_ref_lanes[-1]`: the rightmost lane of the current reference road.
        pub ref_last: &'a Lane,
        /// Lanes of the current reference road, `n` of #observation [count].
        pub ref_lane_num: usize,
        /// Lane 0 of the checkpoint roads: the current reference road, then the next route road
        /// (again the current one on the last road).
        pub checkpoints: [&'a Lane; 2],
        /// Lidar ray values, hit distance / ray length, ray 0 straight ahead, counter-clockwise [-].
        pub lidar: &'a [f32],
    }

    /// `heading_diff` (#ego-state idx 2): `0.5 + 0.5·clip(cos∠(heading, n_right), −1, 1)`, with
    /// `n_right` the right normal of a straight lane, or for an arc the radial direction at
    /// `position` pointing right of travel (outwards on a left turn, inwards on a right turn).
    pub fn heading_diff(lane: &Lane, position: Vec2, heading: f64) -> f64 {
        let lateral = match lane.shape {
            LaneShape::Straight { start, end, .. } => {
                let v = end - start;
                Vec2::new(v.y, -v.x)
            }
            LaneShape::Circular { center, dir, .. } => {
                if dir > 0.0 {
                    position - center
                } else {
                    center - position
                }
            }
        };
        let n = lateral.norm();
        if n < 1e-6 {
            return 0.0;
        }
        let cos = Vec2::from_heading(heading).dot(lateral) / n;
        cos.clamp(-1.0, 1.0) / 2.0 + 0.5
    }

    /// Writes the ego part (#ego-state, idx 0–8) into `out[..9]`.
    pub fn write_ego(inp: &ObsInput, out: &mut [f32]) {
        let w = inp.lane.width;
        let n = inp.ref_lane_num as f64;
        let (_, lat_ref) = inp.ref_first.local_coordinates(inp.position);
        let d_left = lat_ref + w / 2.0;
        let d_right = n * w - d_left;
        out[0] = clip01(d_left / BORDER_NORM);
        out[1] = clip01(d_right / BORDER_NORM);
        out[2] = clip01(heading_diff(inp.ref_last, inp.position, inp.heading));
        out[3] = clip01((inp.speed_km_h + 1.0) / (inp.max_speed_km_h + 1.0));
        out[4] = clip01((inp.steering / MAX_STEERING_NORM + 1.0) / 2.0);
        out[5] = clip01((inp.last_action[0] + 1.0) / 2.0);
        out[6] = clip01((inp.last_action[1] + 1.0) / 2.0);
        let cos_beta = Vec2::from_heading(inp.heading).dot(Vec2::from_heading(inp.last_heading));
        let beta = cos_beta.clamp(0.0, 1.0).acos();
        out[7] = clip01(beta / YAW_NORM);
        let (_, lat) = inp.lane.local_coordinates(inp.position);
        out[8] = clip01((lat * 2.0 / MAX_LANE_WIDTH + 1.0) / 2.0);
    }

    /// Writes the navigation part (#navigation) into `out[..10]`.
    pub fn write_navi(inp: &ObsInput, out: &mut [f32]) {
        let w = inp.lane.width;
        let n = inp.ref_lane_num as f64;
        let fwd = Vec2::from_heading(inp.heading);
        let left = fwd.perp();
        for (k, lane) in inp.checkpoints.iter().enumerate() {
            let p = lane.position(lane.length, (n / 2.0 - 0.5) * w);
            let mut d = p - inp.position;
            let norm = d.norm();
            if norm > NAVI_POINT_DIST {
                d = d * (NAVI_POINT_DIST / norm);
            }
            let (x_f, y_l) = (d.dot(fwd), d.dot(left));
            let (bend, dir, angle_deg) = match lane.shape {
                LaneShape::Circular { radius, angle, dir, .. } => (radius / (CURVE_MAX_RADIUS + n * w), -dir, angle.to_degrees()),
                LaneShape::Straight { .. } => (0.0, 0.0, 0.0),
            };
            let o = &mut out[5 * k..5 * k + 5];
            o[0] = clip01((x_f / NAVI_POINT_DIST + 1.0) / 2.0);
            o[1] = clip01((y_l / NAVI_POINT_DIST + 1.0) / 2.0);
            o[2] = clip01(bend);
            o[3] = clip01((dir + 1.0) / 2.0);
            o[4] = clip01((angle_deg / CURVE_MAX_ANGLE_DEG + 1.0) / 2.0);
        }
    }

    /// Writes the whole observation: ego (9), navigation (10), then `inp.lidar` clipped to [0, 1]
    /// (NaN → 0). `out.len()` must be `19 + inp.lidar.len()`; otherwise only the common prefix of
    /// the lidar part is written.
    pub fn write_obs_ref(inp: &ObsInput, out: &mut [f32]) {
        if out.len() < EGO_DIM + NAVI_DIM {
            return;
        }
        write_ego(inp, &mut out[..EGO_DIM]);
        write_navi(inp, &mut out[EGO_DIM..EGO_DIM + NAVI_DIM]);
        for (o, &v) in out[EGO_DIM + NAVI_DIM..].iter_mut().zip(inp.lidar) {
            *o = clip01(v as f64);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::reference::*;
    use super::*;
    use crest_sim::geom::Vec2;
    use crest_sim::road::Lane;
    use std::f64::consts::{FRAC_PI_2, PI};

    const W: f64 = 3.5;

    /// Lane `k` (0 = leftmost) of a 3-lane road along +x, 100 m, lane 2 centred on y = 0.
    fn road_lane(k: usize) -> Lane {
        let y = (2 - k) as f64 * W;
        Lane::straight(Vec2::new(0.0, y), Vec2::new(100.0, y), W)
    }

    struct Scene {
        lanes: [Lane; 3],
        lidar: Vec<f32>,
    }

    fn scene() -> Scene {
        Scene { lanes: [road_lane(0), road_lane(1), road_lane(2)], lidar: vec![1.0; 240] }
    }

    fn input(s: &Scene, lane: usize, pos: Vec2) -> ObsInput<'_> {
        ObsInput {
            position: pos,
            heading: 0.0,
            last_heading: 0.0,
            speed_km_h: 0.0,
            max_speed_km_h: 80.0,
            steering: 0.0,
            last_action: [0.0, 0.0],
            lane: &s.lanes[lane],
            ref_first: &s.lanes[0],
            ref_last: &s.lanes[2],
            ref_lane_num: 3,
            checkpoints: [&s.lanes[0], &s.lanes[0]],
            lidar: &s.lidar,
        }
    }

    fn obs(inp: &ObsInput) -> Vec<f32> {
        let mut o = vec![f32::NAN; 19 + inp.lidar.len()];
        write_obs_ref(inp, &mut o);
        o
    }

    fn close(a: f32, b: f64) -> bool {
        (a as f64 - b).abs() < 1e-6
    }

    #[test]
    fn idx0_1_border_distances_over_18_m_clipped() {
        // #ego-state [measured]: spawn on lane 2 of 3 (w 3.5): idx0 = 8.75/18, idx1 = 1.75/18.
        let s = scene();
        let o = obs(&input(&s, 2, Vec2::new(5.0, 0.0)));
        assert!(close(o[0], 8.75 / 18.0) && close(o[1], 1.75 / 18.0), "{} {}", o[0], o[1]);
        // On lane 0, 1 m left of its centre: d_left = −1 + 1.75, d_right = 10.5 − 0.75.
        let o = obs(&input(&s, 0, Vec2::new(5.0, 2.0 * W + 1.0)));
        assert!(close(o[0], 0.75 / 18.0) && close(o[1], 9.75 / 18.0));
        // Beyond the left border: clipped to 0; far right beyond 18 m: d_left clipped to 1.
        let o = obs(&input(&s, 0, Vec2::new(5.0, 2.0 * W + 3.0)));
        assert_eq!(o[0], 0.0);
        let o = obs(&input(&s, 2, Vec2::new(5.0, -20.0)));
        assert_eq!((o[0], o[1]), (1.0, 0.0));
    }

    #[test]
    fn idx2_heading_diff_on_straights_and_arcs() {
        // #ego-state: aligned = 0.5; equivalent to 0.5 + 0.5·sin(φ_lane − θ_v).
        let s = scene();
        let mut inp = input(&s, 2, Vec2::new(5.0, 0.0));
        assert!(close(obs(&inp)[2], 0.5));
        for th in [0.3, -0.7, 1.2, FRAC_PI_2, -FRAC_PI_2, 2.5] {
            inp.heading = th;
            assert!(close(obs(&inp)[2], 0.5 + 0.5 * (0.0 - th).sin()), "θ {th}");
        }
        // Arcs: left turn (CCW) around the origin, ego on the lane heading along it.
        let arc = Lane::circular(Vec2::new(0.0, 0.0), 20.0, -FRAC_PI_2, FRAC_PI_2, false, W);
        let p = arc.position(10.0, 0.0);
        let h = arc.heading_at(10.0);
        assert!((heading_diff(&arc, p, h) - 0.5).abs() < 1e-12);
        // Turned towards the outside (right of travel on a left turn) → > 0.5.
        assert!((heading_diff(&arc, p, h - 0.4) - (0.5 + 0.5 * 0.4f64.sin())).abs() < 1e-12);
        // Right turn (CW): right of travel points to the centre.
        let cw = Lane::arc_from(Vec2::new(0.0, 0.0), 0.0, 30.0, 1.0, true, W);
        let p = cw.position(12.0, 0.5);
        let h = cw.heading_at(12.0);
        assert!((heading_diff(&cw, p, h - 0.3) - (0.5 + 0.5 * 0.3f64.sin())).abs() < 1e-9);
    }

    #[test]
    fn idx3_speed_over_max_speed_plus_one() {
        // #ego-state: (v_kmh + 1)/81; rest → 0.0123; clipped at 1.
        let s = scene();
        let mut inp = input(&s, 2, Vec2::new(5.0, 0.0));
        assert!(close(obs(&inp)[3], 1.0 / 81.0));
        inp.speed_km_h = 40.0;
        assert!(close(obs(&inp)[3], 41.0 / 81.0));
        inp.speed_km_h = 95.0;
        assert_eq!(obs(&inp)[3], 1.0);
    }

    #[test]
    fn idx4_steering_divided_by_60_stays_near_half() {
        // #ego-state [measured]: 0.5083 after steering +1 (normalised steering divided by 60).
        let s = scene();
        let mut inp = input(&s, 2, Vec2::new(5.0, 0.0));
        assert!(close(obs(&inp)[4], 0.5));
        inp.steering = 1.0;
        assert!(close(obs(&inp)[4], 0.5 + 0.5 / 60.0));
        assert!((obs(&inp)[4] - 0.5083).abs() < 1e-4);
        inp.steering = -1.0;
        assert!(close(obs(&inp)[4], 0.5 - 0.5 / 60.0));
    }

    #[test]
    fn idx5_6_last_action_mapped_to_unit_interval() {
        // #ego-state: (a + 1)/2; 0.5 at reset.
        let s = scene();
        let mut inp = input(&s, 2, Vec2::new(5.0, 0.0));
        let o = obs(&inp);
        assert_eq!((o[5], o[6]), (0.5, 0.5));
        inp.last_action = [-1.0, 0.6];
        let o = obs(&inp);
        assert!(close(o[5], 0.0) && close(o[6], 0.8));
    }

    #[test]
    fn idx7_unsigned_yaw_rate_saturates_and_wraps() {
        // #ego-state: β = arccos(clip(cos Δθ, 0, 1)) / 0.1, unsigned, saturating at 1.
        let s = scene();
        let mut inp = input(&s, 2, Vec2::new(5.0, 0.0));
        assert_eq!(obs(&inp)[7], 0.0);
        inp.heading = 0.05;
        assert!((obs(&inp)[7] - 0.5).abs() < 1e-5);
        inp.heading = -0.05;
        assert!((obs(&inp)[7] - 0.5).abs() < 1e-5);
        inp.heading = 0.2;
        assert_eq!(obs(&inp)[7], 1.0);
        // Wrap-around: −π+0.01 → π−0.01 is a 0.02 rad turn.
        inp.last_heading = PI - 0.01;
        inp.heading = -PI + 0.01;
        assert!((obs(&inp)[7] - 0.2).abs() < 1e-5);
    }

    #[test]
    fn idx8_lateral_offset_in_current_lane() {
        // #ego-state: clip01((2d/4.5 + 1)/2), centred = 0.5, d positive to the right.
        let s = scene();
        let o = obs(&input(&s, 1, Vec2::new(5.0, W)));
        assert!(close(o[8], 0.5));
        let o = obs(&input(&s, 1, Vec2::new(5.0, W - 1.0)));
        assert!(close(o[8], (2.0 / 4.5 + 1.0) / 2.0));
        let o = obs(&input(&s, 1, Vec2::new(5.0, W + 3.0)));
        assert_eq!(o[8], 0.0);
    }

    #[test]
    fn idx9_18_navigation_on_a_straight() {
        // #navigation [measured]: spawn on lane 2, checkpoint 3.5 m left and 5 m ahead
        // → 0.55, 0.535.
        let short: Vec<Lane> =
            (0..3).map(|k| Lane::straight(Vec2::new(0.0, (2 - k) as f64 * W), Vec2::new(10.0, (2 - k) as f64 * W), W)).collect();
        let s = scene();
        let mut inp = input(&s, 2, Vec2::new(5.0, 0.0));
        inp.checkpoints = [&short[0], &s.lanes[0]];
        let o = obs(&inp);
        assert!(close(o[9], 0.55) && close(o[10], 0.535), "{} {}", o[9], o[10]);
        // Straight: bend 0, direction 0.5, angle 0.5.
        assert_eq!((o[11], o[12], o[13]), (0.0, 0.5, 0.5));
        // Checkpoint 2: (100, 3.5) is 95 m ahead → clipped to 50 m: x_f = 50·95/|Δ|.
        let (dx, dy) = (95.0f64, 3.5f64);
        let k = 50.0 / dx.hypot(dy);
        assert!(close(o[14], (dx * k / 50.0 + 1.0) / 2.0) && close(o[15], (dy * k / 50.0 + 1.0) / 2.0));
        assert_eq!((o[16], o[17], o[18]), (0.0, 0.5, 0.5));
        // In the ego frame: heading +90° makes "ahead" the world +y axis.
        inp.heading = FRAC_PI_2;
        let o = obs(&inp);
        assert!(close(o[9], (3.5 / 50.0 + 1.0) / 2.0) && close(o[10], (-5.0 / 50.0 + 1.0) / 2.0));
    }

    #[test]
    fn idx9_18_navigation_on_arcs() {
        // #navigation: arc → bend R/(60 + n·w); dir: clockwise → 1.0, counter-clockwise → 0.0;
        // angle (deg/135 + 1)/2.
        let s = scene();
        let right = Lane::arc_from(Vec2::new(100.0, 2.0 * W), 0.0, 40.0, 90f64.to_radians(), true, W);
        let left = Lane::arc_from(Vec2::new(100.0, 2.0 * W), 0.0, 30.0, 45f64.to_radians(), false, W);
        let mut inp = input(&s, 2, Vec2::new(5.0, 0.0));
        inp.checkpoints = [&right, &left];
        let o = obs(&inp);
        assert!(close(o[11], 40.0 / (60.0 + 3.0 * W)) && close(o[12], 1.0) && close(o[13], (90.0 / 135.0 + 1.0) / 2.0));
        assert!(close(o[16], 30.0 / (60.0 + 3.0 * W)) && close(o[17], 0.0) && close(o[18], (45.0 / 135.0 + 1.0) / 2.0));
        // The checkpoint is the lane group's lateral centre at the arc's end: (n/2 − 0.5)·w
        // right of lane 0 → for the right turn ending heading −y at x = 140: (140 − 3.5, …).
        let p = right.position(right.length, W);
        assert!((p.x - (140.0 - W)).abs() < 1e-9);
    }

    #[test]
    fn idx19_lidar_copied_and_clipped() {
        // #lidar: value = hit distance / 50, 1.0 = no hit; index 0 ahead. Copied,
        // clipped to [0, 1].
        let mut s = scene();
        s.lidar[0] = 0.25;
        s.lidar[5] = 1.5;
        s.lidar[6] = -0.1;
        s.lidar[7] = f32::NAN;
        let o = obs(&input(&s, 2, Vec2::new(5.0, 0.0)));
        assert_eq!(o.len(), 259);
        assert_eq!((o[19], o[24], o[25], o[26], o[27], o[258]), (0.25, 1.0, 0.0, 0.0, 1.0, 1.0));
        assert!(o.iter().all(|v| (0.0..=1.0).contains(v)));
    }

    fn parts<'a>(navi: &'a [f32; 10], lidar: &'a [f32]) -> ObsParts<'a> {
        ObsParts {
            road: EgoRoadObs { left: 0.4861, right: 0.0972, heading_diff: 0.5, lane_offset: 0.5 },
            navi,
            speed_km_h: 0.0,
            max_speed_km_h: 80.0,
            steering: 0.0,
            last_action: [0.0, 0.0],
            heading: 0.3,
            last_heading: 0.3,
            side: &[],
            lane_line: &[],
            others: &[],
            lidar,
        }
    }

    #[test]
    fn write_obs_order_and_values() {
        // #observation: 9 ego values, 10 navigation values, then the lidar; all in [0, 1].
        let navi = [0.55, 0.535, 0.0, 0.5, 0.5, 0.6, 0.5, 0.2, 1.0, 0.9];
        let mut lidar = vec![1.0f32; 240];
        lidar[3] = 0.3;
        lidar[4] = 2.0;
        let mut p = parts(&navi, &lidar);
        let mut o = vec![f32::NAN; 259];
        write_obs(&p, &mut o);
        assert_eq!(&o[..9], &[0.4861, 0.0972, 0.5, 1.0 / 81.0, 0.5, 0.5, 0.5, 0.0, 0.5]);
        assert_eq!(&o[9..19], &navi);
        assert_eq!((o[22], o[23], o[258]), (0.3, 1.0, 1.0));
        // idx 3–7 from the vehicle and the action.
        p.speed_km_h = 40.0;
        p.steering = 1.0;
        p.last_action = [1.0, -0.5];
        p.heading = 0.35;
        write_obs(&p, &mut o);
        assert!(close(o[3], 41.0 / 81.0) && close(o[4], 0.5 + 0.5 / 60.0) && close(o[5], 1.0) && close(o[6], 0.25));
        assert!((o[7] - 0.5).abs() < 1e-4);
        // Out-of-range or NaN inputs are clipped into [0, 1].
        p.road.left = f32::NAN;
        p.road.right = 3.0;
        p.speed_km_h = f64::NAN;
        write_obs(&p, &mut o);
        assert_eq!((o[0], o[1], o[3]), (0.0, 1.0, 0.0));
        // A short buffer gets the prefix.
        let mut short = [9.0f32; 5];
        write_obs(&p, &mut short);
        assert_eq!(short[4], o[4]);
    }
    #[test]
    fn detector_and_nearest_vehicle_layout() {
        // #side-and-lane-line-detectors: side points replace idx 0–1, lane-line points replace
        // idx 8; #lidar: the nearest-vehicle values sit between the navigation and the lidar.
        let navi = [0.55, 0.535, 0.0, 0.5, 0.5, 0.6, 0.5, 0.2, 1.0, 0.9];
        let lidar = [0.25f32; 6];
        let side = [0.1f32, 0.2, 0.3];
        let lane = [0.7f32, 0.8];
        let others = [0.9f32, 0.6, 0.5, 2.0];
        let mut p = parts(&navi, &lidar);
        p.side = &side;
        p.lane_line = &lane;
        p.others = &others;
        let n = obs_len(3, 2, 6, 1);
        assert_eq!(n, 3 + 6 + 2 + 10 + 4 + 6);
        let mut o = vec![f32::NAN; n];
        write_obs(&p, &mut o);
        assert_eq!(&o[..3], &side);
        assert_eq!(&o[3..9], &[0.5, 1.0 / 81.0, 0.5, 0.5, 0.5, 0.0]);
        assert_eq!(&o[9..11], &lane);
        assert_eq!(&o[11..21], &navi);
        assert_eq!(&o[21..25], &[0.9, 0.6, 0.5, 1.0]);
        assert_eq!(&o[25..], &lidar);
        // Defaults: 259; no lidar → no others either (MetaDrive's observation_space).
        assert_eq!(obs_len(0, 0, 240, 0), 259);
        assert_eq!(obs_len(0, 0, 0, 4), 19);
        assert_eq!(obs_len(0, 0, 240, 4), 275);
    }

    #[test]
    fn nearest_vehicle_features_in_the_ego_frame() {
        // Ego at the origin heading +y (90°) at 36 km/h; lidar range 50 m, top speed 80 km/h.
        let ego = OthersEgo {
            position: Vec2::new(0.0, 0.0),
            heading: FRAC_PI_2,
            velocity_km_h: Vec2::new(0.0, 36.0),
            max_speed_km_h: 80.0,
            distance: 50.0,
        };
        let car = |x: f64, y: f64| Obb::new(Vec2::new(x, y), FRAC_PI_2, 4.0, 2.0);
        // A: 10 m ahead, 2 m to the left (world −x), 54 km/h forward → rel (+18, 0) km/h.
        // B: 20 m behind, stopped → rel (−36, 0). C: 51 m to the right, its body 50 m away
        // (detected; its centre is beyond the range, y_l/50 < −1 → clipped to 0). D: 60 m away, not detected.
        let cars = [
            (car(0.0, -20.0), Vec2::new(0.0, 0.0)),
            (car(-2.0, 10.0), Vec2::new(0.0, 54.0)),
            (car(51.0, 0.0), Vec2::new(0.0, 36.0)),
            (car(0.0, 60.0), Vec2::new(0.0, 36.0)),
        ];
        let mut scratch = Vec::with_capacity(4);
        let mut out = [f32::NAN; 16];
        write_others(&ego, cars.iter().copied(), &mut scratch, &mut out);
        let want_a = [(10.0 / 50.0 + 1.0) / 2.0, (2.0 / 50.0 + 1.0) / 2.0, (18.0 / 80.0 + 1.0) / 2.0, 0.5];
        let want_b = [(-20.0 / 50.0 + 1.0) / 2.0, 0.5, (-36.0 / 80.0 + 1.0) / 2.0, 0.5];
        let want_c = [0.5, 0.0, 0.5, 0.5];
        for (k, w) in [want_a, want_b, want_c].iter().enumerate() {
            for i in 0..4 {
                assert!((out[4 * k + i] as f64 - w[i]).abs() < 1e-6, "vehicle {k} value {i}: {} vs {}", out[4 * k + i], w[i]);
            }
        }
        assert_eq!(&out[12..], &[0.0; 4], "missing vehicles are zeros");
        // Only the nearest k are kept.
        let mut two = [0f32; 8];
        write_others(&ego, cars.iter().copied(), &mut scratch, &mut two);
        assert_eq!(&two[..], &out[..8]);
    }

    #[test]
    fn navigation_matches_reference_on_generated_maps() {
        // Every index 0–18 of the production path (Navigation + vehicle values) equals the
        // independent re-derivation from lane geometry, along lane-keeping drives.
        use crest_sim::navigation::Navigation;
        use crest_sim::road::{MapConfig, generate};
        use crest_sim::vehicle::{Vehicle, VehicleClass};
        let lidar = vec![1.0f32; 240];
        let mut checked = 0;
        for seed in [1000u64, 1001, 1003, 1005, 1007, 1009, 1014, 1018] {
            let map = generate(seed, &MapConfig::default()).unwrap();
            let net = &map.network;
            let spawn = net.road(map.spawn_road());
            let lane0 = *net.lane(spawn.lane_id(1));
            let mut ego = Vehicle::new(VehicleClass::Default.nominal_params(), lane0.position(5.0, 0.0), lane0.heading_at(5.0));
            let mut nav = Navigation::new(&map, ego.position(), ego.heading());
            let mut last_action = [0.0, 0.0];
            let mut last_heading = ego.heading();
            for _ in 0..400 {
                let (pos, h) = (ego.position(), ego.heading());
                let road = nav.current_ref_road();
                let lanes = net.road_lanes(road);
                let next = nav.next_ref_road().map_or(&lanes[0], |r| &net.road_lanes(r)[0]);
                let inp = ObsInput {
                    position: pos,
                    heading: h,
                    last_heading,
                    speed_km_h: ego.speed_km_h(),
                    max_speed_km_h: 80.0,
                    steering: ego.steering(),
                    last_action,
                    lane: net.lane(nav.current_lane()),
                    ref_first: &lanes[0],
                    ref_last: &lanes[lanes.len() - 1],
                    ref_lane_num: lanes.len(),
                    checkpoints: [&lanes[0], next],
                    lidar: &lidar,
                };
                let mut want = vec![0.0f32; 259];
                write_obs_ref(&inp, &mut want);
                let parts = ObsParts {
                    road: nav.ego_road_obs(&map, pos, h),
                    navi: nav.navi_obs(),
                    speed_km_h: ego.speed_km_h(),
                    max_speed_km_h: 80.0,
                    steering: ego.steering(),
                    last_action,
                    heading: h,
                    last_heading,
                    side: &[],
                    lane_line: &[],
                    others: &[],
                    lidar: &lidar,
                };
                let mut got = vec![0.0f32; 259];
                write_obs(&parts, &mut got);
                for i in 0..259 {
                    assert!((got[i] - want[i]).abs() < 1e-5, "seed {seed} idx {i}: {} vs {}", got[i], want[i]);
                }
                checked += 1;
                // Drive: follow the reward lane at ≤ 30 km/h.
                let l = net.lane(nav.reward_lane(&map));
                let (s, r) = l.local_coordinates(pos);
                let err = crest_sim::geom::wrap_angle(l.heading_at(s + 3.0) - h);
                let a = [(2.0 * err + 0.3 * r).clamp(-1.0, 1.0), if ego.speed_km_h() < 30.0 { 0.5 } else { 0.0 }];
                last_heading = h;
                ego.step(a);
                last_action = a;
                nav.update(&map, ego.position(), ego.heading());
                if !nav.on_lane() || nav.arrived(&map, ego.position()) {
                    break;
                }
            }
        }
        assert!(checked > 1000, "{checked}");
    }
}
