//! MetaDrive's route navigation (`NodeNetworkNavigation`, md-0.4.3): checkpoints, the
//! reference-lane update rule, route completion, the destination test, and the road-derived
//! parts of `LidarStateObservation` (docs/metadrive-task.md#ego-state idx 0, 1, 2, 8 and
//! #navigation idx 9–18).
//!
//! ```text
//!   checkpoints: n0 ──road 0──> n1 ──road 1──> n2 ── ... ──> nK      (Map::route)
//!   target = [i, j]: current reference road = road i, next = road j (j = i on the last road)
//!   update: current lane = lane under the ego centre (prefer road i, then road j, else the
//!           nearest lane pointing the ego's way; keep the previous one when off-road);
//!           if that lane starts at a checkpoint n_k with k in j..K-1 and its s < 5 m,
//!           target becomes [k, k+1] (or [k, k] when road k is the last road).
//! ```
//!
//! Usage per env step, after the vehicle moved:
//! `nav.update(&map, pos, heading)`, then read [`Navigation::navi_obs`],
//! [`Navigation::ego_road_obs`], [`Navigation::route_completion`], [`Navigation::arrived`].
//! `update` never allocates.

use crate::geom::Vec2;
use crate::road::{Lane, LaneId, LaneShape, Map, Node, RoadId, RoadNetwork};

/// Farthest a checkpoint is represented [m]: longer offsets are rescaled to this length
/// (`BaseNavigation.NAVI_POINT_DIST`).
pub const NAVI_POINT_DIST: f64 = 50.0;
/// A new road becomes the reference road while the ego is < this far into it [m]
/// (`BaseNavigation.CKPT_UPDATE_RANGE`).
pub const CKPT_UPDATE_RANGE: f64 = 5.0;
/// Lane-width normaliser of the lane-offset observation [m] (`BaseMap.MAX_LANE_WIDTH`).
pub const MAX_LANE_WIDTH: f64 = 4.5;
/// Lane-count constant of the border normaliser (`BaseMap.MAX_LANE_NUM`).
pub const MAX_LANE_NUM: usize = 3;
/// Normaliser of the border distances [m]: `(MAX_LANE_NUM + 1) * MAX_LANE_WIDTH` = 18.
pub const BORDER_NORM: f64 = (MAX_LANE_NUM as f64 + 1.0) * MAX_LANE_WIDTH;
/// Largest Curve-block radius [m] (`BlockParameterSpace.CURVE[radius].max`), bend normaliser.
pub const CURVE_RADIUS_MAX: f64 = 60.0;
/// Largest Curve-block angle [deg] (`BlockParameterSpace.CURVE[angle].max`), angle normaliser.
pub const CURVE_ANGLE_MAX_DEG: f64 = 135.0;
/// Values per checkpoint in the navigation observation.
pub const CHECKPOINT_DIM: usize = 5;
/// Length of the navigation observation (2 checkpoints × 5), obs idx 9–18.
pub const NAVI_OBS_DIM: usize = 2 * CHECKPOINT_DIM;
/// Half-length of the arrival window around the final lane's end [m] (`_is_arrive_destination`).
pub const ARRIVE_RANGE: f64 = 5.0;

#[inline]
fn clip01(x: f64) -> f64 {
    // NaN maps to 0.
    if x > 0.0 { x.min(1.0) } else { 0.0 }
}

/// The road-derived ego-state observation values, each already normalised to [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EgoRoadObs {
    /// idx 0: distance to the left road border / 18, clipped.
    pub left: f32,
    /// idx 1: distance to the right road border / 18, clipped.
    pub right: f32,
    /// idx 2: `0.5 + 0.5*cos(heading, right normal of the rightmost reference lane)`; 0.5 = aligned.
    pub heading_diff: f32,
    /// idx 8: `clip01((2 r / 4.5 + 1) / 2)` with `r` [m] the lateral offset in the current lane.
    pub lane_offset: f32,
}

/// Route-following state of one vehicle (MetaDrive's `NodeNetworkNavigation`).
#[derive(Debug, Clone)]
pub struct Navigation {
    /// Route nodes (MetaDrive's `checkpoints`).
    checkpoints: Vec<Node>,
    /// `roads[k]` = road `(checkpoints[k], checkpoints[k+1])`.
    roads: Vec<RoadId>,
    /// `_target_checkpoints_index`.
    target: [usize; 2],
    current_road: RoadId,
    next_road: Option<RoadId>,
    final_lane: LaneId,
    current_lane: LaneId,
    on_lane: bool,
    total_length: f64,
    travelled_length: f64,
    last_long_in_ref_lane: f64,
    navi: [f32; NAVI_OBS_DIM],
}

impl Navigation {
    /// Starts navigating `map.route` from `ego_position` [m] / `ego_heading` [rad]
    /// (MetaDrive `reset` + the first `update_localization`, so the observation is ready).
    ///
    /// The initial lane is the lane under the ego (no heading filter), preferring the first
    /// route road, else the closest lane. Quirk kept from md-0.4.3: the travelled length starts
    /// at the spawn's longitudinal position on the first road (5 m for the default spawn),
    /// so [`Navigation::route_completion`] is `5 / route length` right after reset.
    /// If the map's route is empty, the road of the initial lane is used as a one-road route.
    ///
    /// # Panics
    /// Only if the network has no lane at all (never for maps from `road::generate`).
    pub fn new(map: &Map, ego_position: Vec2, ego_heading: f64) -> Self {
        let net = &map.network;
        let first = map.route.roads.first().copied();
        let mut best_any: Option<(LaneId, f64)> = None;
        let mut best_first: Option<(LaneId, f64)> = None;
        net.for_each_lane_at(ego_position, |id, _, r| {
            let d = r.abs();
            if best_any.is_none_or(|(_, bd)| d < bd) {
                best_any = Some((id, d));
            }
            if Some(net.lane_road(id)) == first && best_first.is_none_or(|(_, bd)| d < bd) {
                best_first = Some((id, d));
            }
        });
        let lane = best_first.or(best_any).or_else(|| net.closest_lane(ego_position)).map(|(id, _)| id).expect("network without lanes");
        let (checkpoints, roads) = if map.route.roads.is_empty() {
            let k = net.road(net.lane_road(lane)).key;
            (vec![k.from, k.to], vec![net.lane_road(lane)])
        } else {
            (map.route.nodes.clone(), map.route.roads.clone())
        };
        let target = if roads.len() <= 1 { [0, 0] } else { [0, 1] };
        let last = *roads.last().expect("non-empty route");
        let final_lane = net.road(last).lane_id(net.road(last).lane_count() - 1);
        let total_length = roads.iter().map(|&r| net.road_lanes(r)[0].length).sum();
        let mut nav = Self {
            current_road: roads[0],
            next_road: (roads.len() > 1).then(|| roads[1]),
            checkpoints,
            roads,
            target,
            final_lane,
            current_lane: lane,
            on_lane: true,
            total_length,
            travelled_length: 0.0,
            last_long_in_ref_lane: 0.0,
            navi: [0.0; NAVI_OBS_DIM],
        };
        nav.update(map, ego_position, ego_heading);
        nav
    }

    /// One localisation step at the ego's new pose (MetaDrive `update_localization`):
    /// current lane, checkpoint update, travelled length, navigation observation.
    /// Allocation-free. `ego_position` [m], `ego_heading` [rad].
    pub fn update(&mut self, map: &Map, ego_position: Vec2, ego_heading: f64) {
        let net = &map.network;
        self.localize(map, ego_position, ego_heading);
        let lane = net.lane(self.current_lane);
        let (long, _) = lane.local_coordinates(ego_position);
        let start_node = net.road(net.lane_road(self.current_lane)).key.from;
        let need_update = self.update_target_checkpoints(start_node, long);

        // Route completion: progress along lane 0 of the (old) reference road.
        let (long_ref, _) = self.ref_lane0(map).local_coordinates(ego_position);
        let d = long_ref - self.last_long_in_ref_lane;
        if d.is_finite() {
            self.travelled_length += d;
        }
        self.last_long_in_ref_lane = long_ref;

        if need_update {
            let [i, j] = self.target;
            self.current_road = self.roads[i];
            self.last_long_in_ref_lane = self.ref_lane0(map).local_coordinates(ego_position).0;
            self.next_road = if self.checkpoints[i] == self.checkpoints[j] { None } else { Some(self.roads[j]) };
        }

        let n = self.current_lane_num(map) as f64;
        let w = self.current_lane_width(map);
        let lat = (n / 2.0 - 0.5) * w;
        let norm = CURVE_RADIUS_MAX + n * w;
        let l1 = self.ref_lane0(map);
        let l2 = match self.next_road {
            Some(r) => &net.road_lanes(r)[0],
            None => l1,
        };
        let fwd = Vec2::from_heading(ego_heading);
        for (k, ref_lane) in [l1, l2].into_iter().enumerate() {
            let v = checkpoint_values(ref_lane, lat, norm, ego_position, fwd);
            for (o, x) in self.navi[k * CHECKPOINT_DIM..(k + 1) * CHECKPOINT_DIM].iter_mut().zip(v) {
                *o = x as f32;
            }
        }
    }

    /// MetaDrive `_get_current_lane` / `_update_current_lane`.
    fn localize(&mut self, map: &Map, p: Vec2, heading: f64) {
        let (lane, on_lane) = body_lane(&map.network, p, Vec2::from_heading(heading), self.current_road, self.next_road);
        self.on_lane = on_lane;
        if let Some(id) = lane {
            self.current_lane = id;
        }
    }

    /// MetaDrive `_update_target_checkpoints`; true if the reference roads change.
    fn update_target_checkpoints(&mut self, start_node: Node, long: f64) -> bool {
        let [i, j] = self.target;
        if i == j || long.is_nan() || long >= CKPT_UPDATE_RANGE {
            return false;
        }
        // Index of the lane's start node among checkpoints[j .. K-1] (the last node starts no road).
        let last = self.checkpoints.len() - 1;
        let Some(off) = self.checkpoints[j..last].iter().position(|&n| n == start_node) else {
            return false;
        };
        let idx = j + off;
        self.target = [idx, if idx + 1 == last { idx } else { idx + 1 }];
        true
    }

    fn ref_lane0<'m>(&self, map: &'m Map) -> &'m Lane {
        &map.network.road_lanes(self.current_road)[0]
    }

    /// The 10 navigation values (obs idx 9–18) computed by the last [`Navigation::update`].
    pub fn navi_obs(&self) -> &[f32; NAVI_OBS_DIM] {
        &self.navi
    }

    /// Copies the navigation values into `out[..10]` (as many as fit).
    pub fn write_navi_obs(&self, out: &mut [f32]) {
        let n = out.len().min(NAVI_OBS_DIM);
        out[..n].copy_from_slice(&self.navi[..n]);
    }

    /// The road-derived ego-state values (obs idx 0, 1, 2, 8) at pose `ego_position` [m],
    /// `ego_heading` [rad]; call after [`Navigation::update`] at the same pose.
    pub fn ego_road_obs(&self, map: &Map, ego_position: Vec2, ego_heading: f64) -> EgoRoadObs {
        let (left, right) = self.dist_to_left_right(map, ego_position);
        let (_, r) = map.network.lane(self.current_lane).local_coordinates(ego_position);
        EgoRoadObs {
            left: clip01(left / BORDER_NORM) as f32,
            right: clip01(right / BORDER_NORM) as f32,
            heading_diff: self.heading_diff(map, ego_position, ego_heading) as f32,
            lane_offset: clip01((r * 2.0 / MAX_LANE_WIDTH + 1.0) / 2.0) as f32,
        }
    }

    /// Distances to the left and right border of the reference road [m] (unclipped; MetaDrive
    /// `_dist_to_route_left_right`): `left = r(lane 0) + w/2`, `right = n*w - left`, with `w`
    /// the current lane's width and `n` the reference road's lane count.
    pub fn dist_to_left_right(&self, map: &Map, ego_position: Vec2) -> (f64, f64) {
        let (_, r) = self.ref_lane0(map).local_coordinates(ego_position);
        let left = r + self.current_lane_width(map) / 2.0;
        (left, self.current_lateral_range(map) - left)
    }

    /// MetaDrive `heading_diff(current_ref_lanes[-1])` in [0, 1]: `0.5 + 0.5*cos` of the angle
    /// between the heading [rad] and the rightmost reference lane's right-pointing normal
    /// (straight: normal of end − start; arc: radial direction at the ego position).
    /// 0.5 when aligned, 1.0 heading right, 0.0 heading left; 0 for a degenerate normal
    /// (as MetaDrive), 0.5 for a non-finite pose.
    pub fn heading_diff(&self, map: &Map, ego_position: Vec2, ego_heading: f64) -> f64 {
        let lanes = map.network.road_lanes(self.current_road);
        let lane = &lanes[lanes.len() - 1];
        let normal = match lane.shape {
            LaneShape::Straight { start, end, .. } => {
                let v = end - start;
                Vec2::new(v.y, -v.x)
            }
            LaneShape::Circular { center, dir, .. } => {
                if dir > 0.0 {
                    ego_position - center
                } else {
                    center - ego_position
                }
            }
        };
        let nn = normal.norm();
        if nn.is_nan() || nn <= 0.0 {
            return 0.0;
        }
        let c = Vec2::from_heading(ego_heading).dot(normal) / nn;
        if c.is_nan() {
            return 0.5;
        }
        c.clamp(-1.0, 1.0) / 2.0 + 0.5
    }

    /// MetaDrive `_is_arrive_destination`: with `(s, d)` the ego position [m] in the final
    /// lane F (rightmost lane of the last route road): `L_F − 5 < s < L_F + 5` and
    /// `(0.5 − n)·w ≤ d ≤ 0.5·w`, `n` = reference road lane count, `w` = current lane width.
    pub fn arrived(&self, map: &Map, ego_position: Vec2) -> bool {
        let f = map.network.lane(self.final_lane);
        let (s, d) = f.local_coordinates(ego_position);
        let w = self.current_lane_width(map);
        let n = self.current_lane_num(map) as f64;
        f.length - ARRIVE_RANGE < s && s < f.length + ARRIVE_RANGE && d <= 0.5 * w && d >= (0.5 - n) * w
    }

    /// Travelled length / total route length (MetaDrive `route_completion`; not clipped,
    /// may be slightly negative when reversing or exceed 1 past the end).
    pub fn route_completion(&self) -> f64 {
        if self.total_length > 0.0 { self.travelled_length / self.total_length } else { 0.0 }
    }

    /// Signed length travelled along the reference lanes [m].
    pub fn travelled_length(&self) -> f64 {
        self.travelled_length
    }

    /// Total route length: Σ length of lane 0 of every route road [m].
    pub fn total_length(&self) -> f64 {
        self.total_length
    }

    /// The ego's current lane (MetaDrive `vehicle.lane`): kept from the previous update when
    /// the ego is off every lane.
    pub fn current_lane(&self) -> LaneId {
        self.current_lane
    }

    /// Whether the ego centre was on some lane surface (any direction) at the last update
    /// (MetaDrive `vehicle.on_lane`; `!on_lane` is the default out-of-road test).
    pub fn on_lane(&self) -> bool {
        self.on_lane
    }

    /// The current reference road (MetaDrive `current_ref_lanes`' road).
    pub fn current_ref_road(&self) -> RoadId {
        self.current_road
    }

    /// The next reference road, `None` on the last route road.
    pub fn next_ref_road(&self) -> Option<RoadId> {
        self.next_road
    }

    /// The final lane: rightmost lane of the last route road.
    pub fn final_lane(&self) -> LaneId {
        self.final_lane
    }

    /// Route nodes (MetaDrive `checkpoints`).
    pub fn checkpoints(&self) -> &[Node] {
        &self.checkpoints
    }

    /// Route roads; `route_roads()[k]` joins `checkpoints()[k]` and `checkpoints()[k+1]`.
    pub fn route_roads(&self) -> &[RoadId] {
        &self.roads
    }

    /// MetaDrive `_target_checkpoints_index`: indices of the current and next reference road.
    pub fn target_checkpoints(&self) -> [usize; 2] {
        self.target
    }

    /// The lane the dense reward projects on (docs/metadrive-task.md#reward): the current lane if
    /// it belongs to the current reference road, else lane 0 of that road. The sign `positive_road`
    /// is +1 except on a negative reference road when the current lane is off it: see
    /// [`Navigation::reward_sign`].
    pub fn reward_lane(&self, map: &Map) -> LaneId {
        if map.network.lane_road(self.current_lane) == self.current_road {
            self.current_lane
        } else {
            map.network.road(self.current_road).lane_id(0)
        }
    }

    /// `positive_road` of docs/metadrive-task.md#reward: +1 if the current lane is on the reference
    /// road or the reference road is positive, −1 otherwise.
    pub fn reward_sign(&self, map: &Map) -> f64 {
        let net = &map.network;
        if net.lane_road(self.current_lane) == self.current_road || !net.road(self.current_road).key.is_negative() { 1.0 } else { -1.0 }
    }

    /// Width of the current lane [m] (MetaDrive `get_current_lane_width`, nominal width).
    pub fn current_lane_width(&self, map: &Map) -> f64 {
        map.network.lane(self.current_lane).width
    }

    /// Lane count of the current reference road (MetaDrive `get_current_lane_num`).
    pub fn current_lane_num(&self, map: &Map) -> usize {
        map.network.road(self.current_road).lane_count()
    }

    /// Lateral extent of the reference road [m]: current lane width × lane count
    /// (MetaDrive `get_current_lateral_range` outside Split/Merge blocks).
    pub fn current_lateral_range(&self, map: &Map) -> f64 {
        self.current_lane_width(map) * self.current_lane_num(map) as f64
    }

    /// World positions [m] of the two checkpoints of the observation (MetaDrive `get_checkpoints`).
    pub fn checkpoint_positions(&self, map: &Map) -> [Vec2; 2] {
        let lat = (self.current_lane_num(map) as f64 / 2.0 - 0.5) * self.current_lane_width(map);
        let l1 = self.ref_lane0(map);
        let l2 = self.next_road.map_or(l1, |r| &map.network.road_lanes(r)[0]);
        [l1.position(l1.length, lat), l2.position(l2.length, lat)]
    }
}

/// The 5 values of one checkpoint (MetaDrive `_get_info_for_checkpoint`): `ref_lane` = lane 0 of
/// the road, `lat` [m] = lateral of the checkpoint on it, `norm` [m] = bend-radius normaliser.
fn checkpoint_values(ref_lane: &Lane, lat: f64, norm: f64, pos: Vec2, fwd: Vec2) -> [f64; CHECKPOINT_DIM] {
    let mut d = ref_lane.position(ref_lane.length, lat) - pos;
    let dn = d.norm();
    if dn > NAVI_POINT_DIST {
        d = d * (NAVI_POINT_DIST / dn);
    }
    // Ego frame: x forward, y left (md-0.4.x: the second value is positive to the left).
    let x = d.dot(fwd);
    let y = d.dot(fwd.perp());
    let (bend, dir, angle) = match ref_lane.shape {
        LaneShape::Circular { radius, angle, dir, .. } => (radius / norm, -dir, angle),
        LaneShape::Straight { .. } => (0.0, 0.0, 0.0),
    };
    [
        clip01((x / NAVI_POINT_DIST + 1.0) / 2.0),
        clip01((y / NAVI_POINT_DIST + 1.0) / 2.0),
        clip01(bend),
        clip01((dir + 1.0) / 2.0),
        clip01((angle.to_degrees() / CURVE_ANGLE_MAX_DEG + 1.0) / 2.0),
    ]
}

/// The lane MetaDrive's navigation puts a vehicle at `p` [m] heading along `fwd` on
/// (`_get_current_lane`), and whether any lane body lies under `p` (`on_lane`). MetaDrive's
/// vertical ray hits the lanes' localisation bodies (convex hulls of the lane polygons, reaching
/// beyond the lane ends); of those whose direction agrees with the heading (`ray_localization`'s
/// heading filter), the closest by lane distance (lateral offset plus the overshoot past an end)
/// of road `cur`, else of road `next`, else of any road.
pub fn body_lane(net: &RoadNetwork, p: Vec2, fwd: Vec2, cur: RoadId, next: Option<RoadId>) -> (Option<LaneId>, bool) {
    let mut on_lane = false;
    let mut best: [Option<(LaneId, f64)>; 3] = [None; 3];
    net.for_each_lane_body_at(p, |id, s, r| {
        on_lane = true;
        let lane = net.lane(id);
        if Vec2::from_heading(lane.heading_at(s)).dot(fwd) <= 0.0 {
            return;
        }
        let d = r.abs() + (s - lane.length).max(0.0) + (-s).max(0.0);
        let road = net.lane_road(id);
        for (k, hit) in [road == cur, Some(road) == next, true].into_iter().enumerate() {
            if hit && best[k].is_none_or(|(_, bd)| d < bd) {
                best[k] = Some((id, d));
            }
        }
    });
    (best.into_iter().flatten().next().map(|(id, _)| id), on_lane)
}
