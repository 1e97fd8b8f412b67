//! Where a car is and where it goes: the lane successor graph, the routes computed at reset,
//! and the localisation after each physics step.

use super::{CONNECT_TOLERANCE, TrafficCar};
use crate::navigation::body_lane;
use crate::road::{LaneId, RoadId, RoadNetwork};

/// Lane successor graph in CSR form: lanes of successor roads starting at a lane's end.
#[derive(Debug, Clone, Default)]
pub(super) struct LaneGraph {
    pub(super) start: Vec<u32>,
    pub(super) next: Vec<LaneId>,
}

impl LaneGraph {
    pub(super) fn build(net: &RoadNetwork) -> Self {
        let mut g = Self { start: Vec::with_capacity(net.lanes().len() + 1), next: Vec::new() };
        g.start.push(0);
        for (i, lane) in net.lanes().iter().enumerate() {
            let road = net.lane_road(LaneId(i as u32));
            let end = lane.end();
            for &r in net.successors(road) {
                let rd = net.road(r);
                for k in 0..rd.lane_count() {
                    let id = rd.lane_id(k);
                    if (net.lane(id).start() - end).norm() < CONNECT_TOLERANCE {
                        g.next.push(id);
                    }
                }
            }
            g.start.push(g.next.len() as u32);
        }
        g
    }
    pub(super) fn succ(&self, l: LaneId) -> &[LaneId] {
        &self.next[self.start[l.0 as usize] as usize..self.start[l.0 as usize + 1] as usize]
    }
    /// MetaDrive `a.is_previous_lane_of(b)`.
    pub(super) fn is_previous(&self, a: LaneId, b: LaneId) -> bool {
        self.succ(a).contains(&b)
    }
}

/// Precomputed routes, flat.
#[derive(Debug, Clone, Default)]
pub(super) struct Routes {
    pub(super) roads: Vec<RoadId>,
    /// Per route road: a parallel road ending at the same node that leads into the next
    /// route road when this one does not (ramp deceleration lanes), to merge into early.
    pub(super) merge: Vec<Option<RoadId>>,
    pub(super) spans: Vec<(u32, u32)>,
}

impl Routes {
    pub(super) fn get(&self, i: u32) -> &[RoadId] {
        let (a, b) = self.spans[i as usize];
        &self.roads[a as usize..b as usize]
    }
    pub(super) fn merge_road(&self, i: u32, pos: usize) -> Option<RoadId> {
        let (a, _) = self.spans[i as usize];
        self.merge[a as usize + pos]
    }
    pub(super) fn push(&mut self, net: &RoadNetwork, g: &LaneGraph, roads: &[RoadId]) -> u32 {
        let a = self.roads.len() as u32;
        let leads = |from: RoadId, to: RoadId| {
            let r = net.road(from);
            (0..r.lane_count()).any(|k| g.succ(r.lane_id(k)).iter().any(|&l| net.lane_road(l) == to))
        };
        for w in roads.windows(2) {
            let m = if leads(w[0], w[1]) {
                None
            } else {
                let end = net.road(w[0]).key.to;
                (0..net.roads().len() as u32).map(RoadId).find(|&m| m != w[0] && net.road(m).key.to == end && leads(m, w[1]))
            };
            self.merge.push(m);
        }
        if !roads.is_empty() {
            self.merge.push(None);
        }
        self.roads.extend_from_slice(roads);
        self.spans.push((a, self.roads.len() as u32));
        (self.spans.len() - 1) as u32
    }
}

/// Updates the car's lane, `(s, r)` and route position after its physics step; returns
/// whether its centre is on some lane surface (MetaDrive `on_lane`). With `bodies` (MetaDrive's
/// routing, [`super::TrafficConfig::metadrive_routing`]) the car is localised as its
/// navigation localises it, on the lanes' bodies, which reach 1–2 m past a lane's end: a lane
/// of its road while one covers it, else of its route's next road (`navigation::body_lane`); otherwise,
/// or where no body covers it, by the exact lane surfaces, moving on at the lane's end.
pub(super) fn localize(car: &mut TrafficCar, net: &RoadNetwork, g: &LaneGraph, route: &[RoadId], bodies: bool) -> bool {
    let p = car.vehicle.position();
    let next_road = route.get(car.route_pos as usize + 1).copied();
    if bodies && let (Some(lane), _) = body_lane(net, p, car.vehicle.heading_dir(), net.lane_road(car.lane), next_road) {
        let (s, r) = net.lane(lane).local_coordinates(p);
        (car.lane, car.lane_s, car.lane_r) = (lane, s, r);
        if next_road == Some(net.lane_road(lane)) {
            car.route_pos += 1;
        }
        return net.lane(lane).contains_local(s, r) || net.on_road(p);
    }
    let mut lane = car.lane;
    let (mut s, mut r) = net.lane(lane).local_coordinates(p);
    let mut advance = false;
    for _ in 0..3 {
        if s <= net.lane(lane).length {
            break;
        }
        let succ = g.succ(lane);
        let on_route = succ.iter().find(|&&x| Some(net.lane_road(x)) == next_road);
        let Some(&n) = on_route.or(succ.first()) else { break };
        // Leaving the road where the route continues on a road that this lane does not
        // lead into: the route still advances (the IDM then merges, see `act`).
        let end = net.road(net.lane_road(lane)).key.to;
        if on_route.is_none() && next_road.is_some_and(|nr| net.road(nr).key.from == end) {
            advance = true;
        }
        lane = n;
        (s, r) = net.lane(lane).local_coordinates(p);
    }
    let road = net.road(net.lane_road(lane));
    let n = road.lane_count();
    if n > 1 {
        let k = (lane.0 - road.lane_id(0).0) as i64;
        let w = net.lane(lane).width;
        let nk = (k + (r / w).round() as i64).clamp(0, n as i64 - 1);
        if nk != k {
            lane = road.lane_id(nk as usize);
            (s, r) = net.lane(lane).local_coordinates(p);
        }
    }
    if !net.lane(lane).contains_local(s, r) && lane != car.target {
        let (ts, tr) = net.lane(car.target).local_coordinates(p);
        if net.lane(car.target).contains_local(ts, tr) {
            (lane, s, r) = (car.target, ts, tr);
        }
    }
    car.lane = lane;
    car.lane_s = s;
    car.lane_r = r;
    if advance || next_road == Some(net.lane_road(lane)) {
        car.route_pos += 1;
    }
    net.lane(lane).contains_local(s, r) || net.on_road(p)
}
