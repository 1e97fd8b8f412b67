//! MetaDrive's `IDMPolicy` over the pre-step snapshot: the front/back search, the IDM + PID
//! action, the lane-change policy, and the end of a step (`finish`). The IDM and PID formulas
//! themselves are in `idm.rs`.

use super::draws::Draws;
use super::route::LaneGraph;
use super::{TrafficCar, idm};
use crate::geom::{Vec2, wrap_angle};
use crate::road::{LaneId, RoadId, RoadNetwork};

/// Snapshot of one object for the IDM's front/back search.
#[derive(Debug, Clone, Copy)]
pub(super) struct Snap {
    pub(super) pos: Vec2,
    pub(super) vel: Vec2,
    pub(super) speed_kmh: f64,
    pub(super) lane: Option<LaneId>,
    pub(super) s: f64,
}

/// Three lanes `[left, lane, right]` of `lane`'s road (None where absent).
pub(super) fn lane_triple(net: &RoadNetwork, lane: LaneId) -> ([Option<LaneId>; 3], usize, usize) {
    let road = net.road(net.lane_road(lane));
    let first = road.lane_id(0).0;
    let idx = (lane.0 - first) as usize;
    let n = road.lane_count();
    let left = (idx > 0).then(|| road.lane_id(idx - 1));
    let right = (idx + 1 < n).then(|| road.lane_id(idx + 1));
    ([left, Some(lane), right], idx, n)
}

/// Result of MetaDrive's `FrontBackObjects.get_find_front_back_objs` for `[left, lane, right]`.
#[derive(Debug, Clone, Copy)]
pub(super) struct FrontBack {
    pub(super) front: [Option<usize>; 3],
    pub(super) back: [Option<usize>; 3],
    /// `None` where the lane does not exist; the search distance when nothing was found.
    pub(super) front_d: [Option<f64>; 3],
    pub(super) back_d: [Option<f64>; 3],
}

pub(super) fn find_front_back(
    net: &RoadNetwork,
    g: &LaneGraph,
    snaps: &[Snap],
    me: usize,
    lanes: [Option<LaneId>; 3],
    pos: Vec2,
    max_distance: f64,
) -> FrontBack {
    let mut fb = FrontBack {
        front: [None; 3],
        back: [None; 3],
        front_d: lanes.map(|l| l.map(|_| max_distance)),
        back_d: lanes.map(|l| l.map(|_| max_distance)),
    };
    let mut cur_long = [0.0; 3];
    let mut left_long = [0.0; 3];
    for i in 0..3 {
        if let Some(l) = lanes[i] {
            let lane = net.lane(l);
            cur_long[i] = lane.local_coordinates(pos).0;
            left_long[i] = lane.length - cur_long[i];
        }
    }
    let mut found_front = [false; 3];
    let mut found_back = [false; 3];
    let r2 = idm::SURROUNDING_RADIUS * idm::SURROUNDING_RADIUS;
    for (j, o) in snaps.iter().enumerate() {
        let d = o.pos - pos;
        if j == me || d.dot(d) > r2 {
            continue;
        }
        let Some(ol) = o.lane else { continue };
        for i in 0..3 {
            let Some(l) = lanes[i] else { continue };
            let (Some(fd), Some(bd)) = (fb.front_d[i], fb.back_d[i]) else { continue };
            if ol == l {
                let long = o.s - cur_long[i];
                if fd > long && long > 0.0 {
                    fb.front_d[i] = Some(long);
                    fb.front[i] = Some(j);
                    found_front[i] = true;
                }
                if long < 0.0 && -long < bd {
                    fb.back_d[i] = Some(-long);
                    fb.back[i] = Some(j);
                    found_back[i] = true;
                }
            } else if !found_front[i] && g.is_previous(l, ol) {
                let long = o.s + left_long[i];
                if fd > long && long > 0.0 {
                    fb.front_d[i] = Some(long);
                    fb.front[i] = Some(j);
                }
            } else if !found_back[i] && g.is_previous(ol, l) {
                let long = net.lane(ol).length - o.s + cur_long[i];
                if bd > long {
                    fb.back_d[i] = Some(long);
                    fb.back[i] = Some(j);
                }
            }
        }
    }
    fb
}

/// IDM policy `act`: `[steering, throttle_brake]` for car `me` from the snapshot.
pub(super) fn act(
    car: &mut TrafficCar,
    me: usize,
    net: &RoadNetwork,
    g: &LaneGraph,
    (route, merge, metadrive_routing): (&[RoadId], Option<RoadId>, bool),
    snaps: &[Snap],
    draws: &mut Draws,
) -> [f64; 2] {
    let pos = car.vehicle.position();
    let cur_road = route[car.route_pos as usize];
    // Early merge into a parallel road that leads on (see `Routes::merge`), once adjacent.
    let merge = merge.filter(|&m| {
        let road = net.road(m);
        let w = net.lane(road.lane_id(0)).width;
        (0..road.lane_count()).any(|k| net.lane(road.lane_id(k)).distance(pos) < 1.5 * w)
    });
    if let Some(m) = merge
        && net.lane_road(car.target) != m
    {
        let road = net.road(m);
        if let Some(l) =
            (0..road.lane_count()).map(|k| road.lane_id(k)).min_by(|&a, &b| net.lane(a).distance(pos).total_cmp(&net.lane(b).distance(pos)))
        {
            // MetaDrive's forced lane change: go when the target lane is free 15 m behind
            // and 5 m ahead, else creep and wait.
            let fb = find_front_back(net, g, snaps, me, [None, Some(l), None], pos, idm::MAX_LONG_DIST);
            let unsafe_change = fb.back_d[1].unwrap_or(0.0) < idm::SAFE_LANE_CHANGE_DISTANCE || fb.front_d[1].unwrap_or(0.0) < 5.0;
            if unsafe_change {
                car.target_speed_kmh = idm::CREEP_SPEED_KMH;
                let fb = find_front_back(net, g, snaps, me, [None, Some(car.target), None], pos, idm::MAX_LONG_DIST);
                return finish(car, net, snaps, (fb.front[1], fb.front_d[1], car.target));
            }
            car.target_speed_kmh = idm::NORMAL_SPEED_KMH;
            car.target = l;
        }
    }
    // move_to_next_road
    let success = if merge.is_some() {
        true
    } else if net.lane_road(car.target) != cur_road {
        // MetaDrive takes the first lane of the road that `is_previous_lane_of` or "has a
        // connection" (the road starts where the target's road ends): always lane 0 there.
        let road = net.road(cur_road);
        let connected = metadrive_routing && net.road(net.lane_road(car.target)).key.to == road.key.from;
        let first = connected.then(|| road.lane_id(0));
        match first.or_else(|| g.succ(car.target).iter().copied().find(|&l| net.lane_road(l) == cur_road)) {
            Some(l) => {
                car.target = l;
                true
            }
            None => {
                // The route continues on a road the lane does not lead into (ramp merges and
                // diverges, where MetaDrive's acceleration lane is an extra lane of the main
                // road): merge into the closest lane of that road instead of leaving the road.
                let road = net.road(cur_road);
                let closest = (0..road.lane_count())
                    .map(|k| road.lane_id(k))
                    .min_by(|&a, &b| net.lane(a).distance(pos).total_cmp(&net.lane(b).distance(pos)));
                match closest {
                    Some(l) => {
                        car.target = l;
                        true
                    }
                    None => false,
                }
            }
        }
    } else {
        if net.lane_road(car.lane) == cur_road && car.lane != car.target {
            car.target = car.lane;
            car.overtake_timer = draws.lane_change_timer(me);
        }
        true
    };
    let (front, front_d, steer_lane) = if success {
        lane_change_policy(car, me, net, g, route, snaps)
    } else {
        let fb = find_front_back(net, g, snaps, me, [None, Some(car.target), None], pos, idm::MAX_LONG_DIST);
        (fb.front[1], fb.front_d[1], car.target)
    };
    finish(car, net, snaps, (front, front_d, steer_lane))
}

/// PID steering towards `steer_lane` and IDM acceleration behind `front`.
pub(super) fn finish(
    car: &mut TrafficCar,
    net: &RoadNetwork,
    snaps: &[Snap],
    (front, front_d, steer_lane): (Option<usize>, Option<f64>, LaneId),
) -> [f64; 2] {
    let pos = car.vehicle.position();
    // steering_control
    let lane = net.lane(steer_lane);
    let (s, r) = lane.local_coordinates(pos);
    let he = wrap_angle(lane.heading_at(s + 1.0) - car.vehicle.heading());
    let steering = idm::steering(&mut car.heading_pid, &mut car.lateral_pid, he, r);
    // acceleration
    let v = car.vehicle.speed_km_h();
    let front = front.map(|j| {
        let o = &snaps[j];
        let dv = (car.vehicle.velocity() - o.vel).dot(car.vehicle.heading_dir()) * 3.6;
        (front_d.unwrap_or(idm::MAX_LONG_DIST), dv)
    });
    [steering, idm::acceleration(v, car.target_speed_kmh, front)]
}

/// IDM policy `lane_change_policy`: (front object, its distance [m], steering target lane).
pub(super) fn lane_change_policy(
    car: &mut TrafficCar,
    me: usize,
    net: &RoadNetwork,
    g: &LaneGraph,
    route: &[RoadId],
    snaps: &[Snap],
) -> (Option<usize>, Option<f64>, LaneId) {
    let pos = car.vehicle.position();
    let (lanes, idx, n) = lane_triple(net, car.target);
    let fb = find_front_back(net, g, snaps, me, lanes, pos, idm::MAX_LONG_DIST);
    let cur_road = net.road(route[car.route_pos as usize]);
    let mut available = 0..n;
    if let Some(&next) = route.get(car.route_pos as usize + 1) {
        let next_road = net.road(next);
        let nn = next_road.lane_count();
        if n > nn {
            let diff = n - nn;
            let range = if g.is_previous(cur_road.lane_id(0), next_road.lane_id(0)) { 0..nn } else { diff..n };
            available = range.clone();
            if !range.contains(&idx) {
                let (side, lane) = if idx + 1 > range.end { (0, lanes[0]) } else { (2, lanes[2]) };
                let unsafe_change =
                    fb.back_d[side].unwrap_or(0.0) < idm::SAFE_LANE_CHANGE_DISTANCE || fb.front_d[side].unwrap_or(0.0) < 5.0;
                if unsafe_change || lane.is_none() {
                    car.target_speed_kmh = idm::CREEP_SPEED_KMH;
                    return (fb.front[1], fb.front_d[1], car.target);
                }
                car.target_speed_kmh = idm::NORMAL_SPEED_KMH;
                return (fb.front[side], fb.front_d[side], lane.unwrap_or(car.target));
            }
        }
    }
    let speed = |j: usize| snaps[j].speed_kmh;
    let v = car.vehicle.speed_km_h();
    if (v - idm::NORMAL_SPEED_KMH).abs() > 3.0
        && let Some(f) = fb.front[1]
        && (speed(f) - idm::NORMAL_SPEED_KMH).abs() > 3.0
        && car.overtake_timer > idm::LANE_CHANGE_FREQ
    {
        // As coded: an adjacent front car's speed counts even when it is close.
        let side_speed = |k: usize| -> Option<f64> {
            if let Some(j) = fb.front[k] {
                Some(speed(j))
            } else {
                let safe = fb.front_d[k].is_some_and(|d| d > idm::SAFE_LANE_CHANGE_DISTANCE)
                    && fb.back_d[k].is_some_and(|d| d > idm::SAFE_LANE_CHANGE_DISTANCE);
                safe.then_some(idm::MAX_SPEED_KMH)
            }
        };
        let front_speed = speed(f);
        if let Some(ls) = side_speed(0)
            && ls - front_speed > idm::LANE_CHANGE_SPEED_INCREASE
            && idx >= 1
            && available.contains(&(idx - 1))
            && let Some(l) = lanes[0]
        {
            return (fb.front[0], fb.front_d[0], l);
        }
        if let Some(rs) = side_speed(2)
            && rs - front_speed > idm::LANE_CHANGE_SPEED_INCREASE
            && available.contains(&(idx + 1))
            && let Some(l) = lanes[2]
        {
            return (fb.front[2], fb.front_d[2], l);
        }
    }
    car.target_speed_kmh = idm::NORMAL_SPEED_KMH;
    car.overtake_timer += 1;
    (fb.front[1], fb.front_d[1], car.target)
}
