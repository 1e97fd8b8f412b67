//! Spawning at reset (MetaDrive's `PGTrafficManager.reset`): per block, the candidate lanes,
//! slots every 10 m, the car count and classes, the trigger groups, and the respawn lanes.
//! Which roads a block offers is the block's rule (`road/block/spawn.rs`).

use super::draws::Draws;
use super::idm::Pid;
use super::policy::Snap;
use super::route::{LaneGraph, Routes};
use super::{
    CarSpec, CarState, LANDING_STEPS, MIN_DENSITY, PARKED_SETTLE_STEPS, Traffic, TrafficCar, TrafficConfig, TrafficError, TrafficMode,
    VEHICLE_GAP, idm,
};
use crate::geom::Vec2;
use crate::objects::Objects;
use crate::road::{LaneId, Map, Node, RoadId, RoadKey, RoadNetwork, Socket};
use crate::vehicle::{Vehicle, VehicleClass, VehicleModel, VehicleParams};
use std::collections::HashMap;

/// Blocks' cars waiting for their trigger road.
#[derive(Debug, Clone, Copy)]
pub(super) struct Trigger {
    pub(super) road: Option<RoadId>,
    pub(super) cars: (u32, u32),
}

/// Spawn slots `(lane, longitude)` of `roads` and the total lane length [m].
pub(super) fn slots(net: &RoadNetwork, roads: &[RoadId]) -> (Vec<(LaneId, f64)>, f64) {
    let mut out = Vec::new();
    let mut total = 0.0;
    for &r in roads {
        let rd = net.road(r);
        for k in 0..rd.lane_count() {
            let id = rd.lane_id(k);
            let len = net.lane(id).length;
            total += len;
            for i in 0..(len / VEHICLE_GAP) as usize {
                out.push((id, i as f64 * VEHICLE_GAP));
            }
        }
    }
    (out, total)
}

/// MetaDrive's trigger-mode car count for candidate lanes of total length `total_length` [m]:
/// `floor(floor(total_length / 10) * density)` (docs/metadrive-task.md#traffic).
pub fn block_vehicle_count(total_length: f64, density: f64) -> usize {
    ((total_length / VEHICLE_GAP).floor() * density).floor().max(0.0) as usize
}

impl Traffic {
    pub(super) fn build(
        map: &Map,
        cfg: &TrafficConfig,
        draws: Draws,
        given: Option<&[CarSpec]>,
        objects: &Objects,
    ) -> Result<Self, TrafficError> {
        if !(cfg.density.is_finite() && (0.0..=1.0).contains(&cfg.density)) {
            return Err(TrafficError::BadDensity(cfg.density));
        }
        let net = &map.network;
        let mut t = Traffic {
            mode: cfg.mode,
            cars: Vec::new(),
            triggers: Vec::new(),
            next_trigger: 0,
            respawn_lanes: Vec::new(),
            respawn_routes: Vec::new(),
            respawn_route_ids: Vec::new(),
            routes: Routes::default(),
            graph: LaneGraph::build(net),
            draws,
            random_params: cfg.random_params,
            snaps: Vec::new(),
            object_snaps: objects
                .all()
                .iter()
                .map(|o| Snap { pos: o.position, vel: Vec2::default(), speed_kmh: 0.0, lane: Some(o.lane), s: o.lane_s })
                .collect(),
            bodies: cfg.bodies,
            metadrive_routing: cfg.metadrive_routing,
            raycast: cfg.raycast,
            pairs: Vec::new(),
            controls: Vec::new(),
            ego_pairs: Vec::new(),
            loose_controls: Vec::new(),
            metadrive_order: Vec::new(),
            leavers: Vec::new(),
        };
        let reserve = |t: &mut Traffic| {
            let n = t.cars.len();
            t.snaps = Vec::with_capacity(n + 1 + t.object_snaps.len());
            t.controls = vec![None; n];
            t.pairs = Vec::with_capacity(8 * n);
            t.ego_pairs = Vec::with_capacity(n);
            t.leavers = Vec::with_capacity(n);
            t.metadrive_order = Vec::with_capacity(n);
            // MetaDrive's list starts with the cars active from the start, in spawn order.
            if t.draws.is_metadrive() {
                t.metadrive_order.extend((0..n).filter(|&i| t.cars[i].state == CarState::Active));
            }
        };
        // Destinations: sockets of the last block. With MetaDrive's draws a car born on a
        // negative road (the respawn roads of X, T and O are negative) heads for the first
        // block instead: its only socket's negative road, whose end is `->>`
        // (`NodeNetworkNavigation.auto_assign_task`).
        let dests: Vec<Socket> = map.blocks.last().map(|b| b.sockets.clone()).unwrap_or_default();
        let fixed = t.draws.fixed_destination();
        let back = fixed.and(map.blocks.first().and_then(|b| b.sockets.first()).map(|s| s.negative.to));
        let target = |road: RoadId, d: usize| match back {
            Some(node) if net.road(road).key.is_negative() => node,
            _ => dests[d].positive.to,
        };
        let mut route_cache: HashMap<(RoadId, usize), u32> = HashMap::new();
        let mut route_for = |t: &mut Traffic, road: RoadId, d: usize| -> u32 {
            *route_cache.entry((road, d)).or_insert_with(|| {
                let mut r = vec![road];
                if let Some(nodes) = net.shortest_path(net.road(road).key.to, target(road, d)) {
                    r.extend(net.path_roads(&nodes));
                }
                t.routes.push(net, &t.graph, &r)
            })
        };
        // Destination candidates for a start node (sockets touching it are skipped; MetaDrive's
        // draws give one socket for every car).
        let dest_candidates = |start: Node| -> Vec<usize> {
            if let Some(d) = fixed {
                return vec![d];
            }
            let c: Vec<usize> = (0..dests.len()).filter(|&i| !dests[i].has_node(start)).collect();
            if c.is_empty() { (0..dests.len()).collect() } else { c }
        };

        // Respawn lanes (XOR over blocks, as MetaDrive's `_get_available_respawn_lanes`).
        let mut rroads: Vec<RoadKey> = Vec::new();
        for bi in 0..map.blocks.len() {
            for k in map.respawn_roads(bi) {
                if let Some(p) = rroads.iter().position(|&x| x == k) {
                    rroads.remove(p);
                } else {
                    rroads.push(k);
                }
            }
        }
        for k in rroads {
            if let Some(r) = net.road_id(k) {
                let rd = net.road(r);
                for i in 0..rd.lane_count() {
                    t.respawn_lanes.push(rd.lane_id(i));
                }
            }
        }
        if cfg.mode != TrafficMode::Trigger && !dests.is_empty() {
            for i in 0..t.respawn_lanes.len() {
                let road = net.lane_road(t.respawn_lanes[i]);
                let a = t.respawn_route_ids.len() as u32;
                for d in dest_candidates(net.road(road).key.from) {
                    let id = route_for(&mut t, road, d);
                    t.respawn_route_ids.push(id);
                }
                t.respawn_routes.push((a, t.respawn_route_ids.len() as u32));
            }
        }
        if (given.is_none() && cfg.density.abs() < MIN_DENSITY) || dests.is_empty() {
            reserve(&mut t);
            return Ok(t);
        }

        let mut spawn_with =
            |t: &mut Traffic, lane: LaneId, long: f64, lat: f64, block: u16, state: CarState, cp: Option<(VehicleClass, VehicleParams)>| {
                let (class, params) = match cp {
                    Some(cp) => cp,
                    None => {
                        let class = t.draws.class();
                        (class, t.draws.params(class, cfg.random_params))
                    }
                };
                let l = net.lane(lane);
                let road = net.lane_road(lane);
                let d = t.draws.destination(&dest_candidates(net.road(road).key.from));
                let route = route_for(t, road, d);
                let timer = t.draws.spawn_timer(t.cars.len());
                // A sampled car spawned active drops onto the road first (given cars carry
                // their recorded state).
                // (A raycast car falls on its own; a parked one settles first.)
                let landing = if cfg.bodies && !cfg.raycast && state == CarState::Active && cp.is_none() {
                    LANDING_STEPS
                } else if cfg.raycast && state == CarState::Parked {
                    PARKED_SETTLE_STEPS
                } else {
                    0
                };
                let model = if cfg.raycast { VehicleModel::Raycast } else { VehicleModel::Planar };
                t.cars.push(TrafficCar {
                    vehicle: Vehicle::with_model(params, l.position(long, lat), l.heading_at(long), model),
                    class,
                    state,
                    landing,
                    block,
                    lane,
                    lane_s: long,
                    lane_r: lat,
                    target: lane,
                    route,
                    route_pos: 0,
                    heading_pid: Pid::HEADING,
                    lateral_pid: Pid::LATERAL,
                    target_speed_kmh: idm::NORMAL_SPEED_KMH,
                    overtake_timer: timer,
                    action: [0.0; 2],
                });
            };

        if let Some(cars) = given {
            let trigger = cfg.mode != TrafficMode::Respawn;
            if trigger {
                for bi in 1..map.blocks.len() {
                    let a = t.cars.len() as u32;
                    for c in cars.iter().filter(|c| c.block as usize == bi) {
                        spawn_with(&mut t, c.lane, c.longitude, c.lateral, c.block, CarState::Parked, Some((c.class, c.params)));
                    }
                    let road = map.pre_block_socket(bi).and_then(|s| net.road_id(s.positive));
                    t.triggers.push(Trigger { road, cars: (a, t.cars.len() as u32) });
                }
            }
            for c in cars.iter().filter(|c| !trigger || c.block == 0 || c.block as usize >= map.blocks.len()) {
                spawn_with(&mut t, c.lane, c.longitude, c.lateral, c.block, CarState::Active, Some((c.class, c.params)));
            }
            reserve(&mut t);
            return Ok(t);
        }
        let mut spawn =
            |t: &mut Traffic, lane: LaneId, long: f64, block: u16, state: CarState| spawn_with(t, lane, long, 0.0, block, state, None);
        match cfg.mode {
            TrafficMode::Trigger | TrafficMode::Hybrid => {
                for bi in 1..map.blocks.len() {
                    let mut roads = map.intermediate_spawn_roads(bi, false);
                    if cfg.need_inverse_traffic {
                        let mut inverse = map.inverse_spawn_roads(bi);
                        t.draws.shuffle_inverse_roads(&mut inverse);
                        roads.extend(inverse);
                    }
                    let (mut cand, total) = slots(net, &roads);
                    // MetaDrive counts the accident lanes' length but offers none of their slots.
                    cand.retain(|(lane, _)| !objects.accident_lanes().contains(lane));
                    let count = block_vehicle_count(total, cfg.density).min(cand.len());
                    t.draws.shuffle(&mut cand);
                    let a = t.cars.len() as u32;
                    for &(lane, long) in &cand[..count] {
                        spawn(&mut t, lane, long, bi as u16, CarState::Parked);
                    }
                    let road = map.pre_block_socket(bi).and_then(|s| net.road_id(s.positive));
                    t.triggers.push(Trigger { road, cars: (a, t.cars.len() as u32) });
                }
            }
            TrafficMode::Respawn => {
                for i in 0..t.respawn_lanes.len() {
                    let lane = t.respawn_lanes[i];
                    let (mut cand, _) = slots(net, &[net.lane_road(lane)]);
                    cand.retain(|c| c.0 == lane);
                    let count = ((cand.len() as f64) * cfg.density).ceil() as usize;
                    t.draws.shuffle(&mut cand);
                    let block = net.road(net.lane_road(lane)).block;
                    for &(l, long) in &cand[..count.min(cand.len())] {
                        spawn(&mut t, l, long, block, CarState::Active);
                    }
                }
            }
        }
        reserve(&mut t);
        Ok(t)
    }
}
