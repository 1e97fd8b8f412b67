//! Static objects: the layouts of MetaDrive's `TrafficObjectManager` (object_manager.py,
//! `prohibit_scene`, `break_down_scene`, `barrier_scene`), their contacts, and traffic
//! around them. Seed-exactness against real MetaDrive is `tests/seed_exact.rs`.

use super::*;
use crate::road::MapConfig;
use crate::traffic::{TrafficConfig, TrafficMode};
use crate::world::{World, WorldConfig};

fn world(seed: u64, blocks: &str, accident_prob: f64, seed_exact: bool, traffic: TrafficConfig) -> World {
    let map = MapConfig { map: crate::road::MapSpec::Sequence(blocks.into()), seed_exact, ..MapConfig::default() };
    World::new(seed, &WorldConfig { map, traffic, objects: ObjectConfig { accident_prob }, ..WorldConfig::default() }).unwrap()
}

fn kinds(w: &World) -> Vec<&'static str> {
    w.objects()
        .all()
        .iter()
        .map(|o| match o.kind {
            ObjectKind::Cone => "cone",
            ObjectKind::Warning => "warning",
            ObjectKind::Barrier => "barrier",
            ObjectKind::BrokenDown(..) => "car",
        })
        .collect()
}

#[test]
fn below_one_percent_nothing_is_placed_and_nothing_is_drawn() {
    // object_manager.py: `if abs(accident_prob - 0.0) < 1e-2: return` before any draw, so the
    // ego's and the traffic's draws are those of accident_prob = 0.
    for seed_exact in [false, true] {
        for seed in 0..20 {
            let cfg = TrafficConfig { density: 0.3, ..TrafficConfig::default() };
            let a = world(seed, "SCrR", 0.0, seed_exact, cfg.clone());
            let b = world(seed, "SCrR", 0.009, seed_exact, cfg);
            assert!(b.objects().is_empty());
            assert_eq!(a.ego().params(), b.ego().params());
            let cars =
                |w: &World| w.traffic().all_cars().iter().map(|c| (c.lane(), c.position(), *c.vehicle().params())).collect::<Vec<_>>();
            assert_eq!(cars(&a), cars(&b), "seed {seed}");
        }
    }
}

#[test]
fn only_straights_curves_and_ramps_get_scenes_and_each_gets_one_at_probability_one() {
    for seed in 0..30 {
        // X, T and O never; with probability 1 every S, C, r, R block gets exactly one scene.
        assert!(world(seed, "XTO", 1.0, true, TrafficConfig::default()).objects().is_empty());
        let w = world(seed, "SCrR", 1.0, true, TrafficConfig::default());
        // One accident lane per scene, each on a different block.
        let lanes = w.objects().accident_lanes();
        let blocks: Vec<u16> = lanes.iter().map(|&l| w.network().road(w.network().lane_road(l)).block).collect();
        assert_eq!(blocks, [1, 2, 3, 4], "seed {seed}: {:?}", kinds(&w));
    }
}

#[test]
fn construction_zone_is_metadrives_trapezoid_of_cones() {
    // prohibit_scene with a 3.5 m lane: lat_num = 3, 5 cone rows along 10 m, 12 cones at
    // longitudes s-12, s-10, .., s+10 around s = L - 15, laterals 0, 1, 2, 3 x6, 2, 1, 0 m from
    // the lane's outer edge.
    let mut seen = [false; 2];
    for seed in 0..60 {
        let w = world(seed, "S", 1.0, true, TrafficConfig::default());
        if kinds(&w).first() != Some(&"cone") {
            continue;
        }
        let net = w.network();
        let o = w.objects().all();
        assert_eq!(o.len(), 12);
        let lane = net.lane(o[0].lane);
        let road = net.road(net.lane_road(o[0].lane));
        let left = o[0].lane == road.lane_id(0);
        assert!(left || o[0].lane == road.lane_id(road.lane_count() - 1));
        seen[usize::from(left)] = true;
        let s = lane.length - 15.0;
        let lat = [0.0, 1.0, 2.0, 3.0, 3.0, 3.0, 3.0, 3.0, 3.0, 2.0, 1.0, 0.0];
        for (i, c) in o.iter().enumerate() {
            let (cs, cr) = lane.local_coordinates(c.position);
            let want_r = if left { lat[i] - 1.75 } else { 1.75 - lat[i] };
            assert!((cs - (s - 12.0 + 2.0 * i as f64)).abs() < 1e-9 && (cr - want_r).abs() < 1e-9, "seed {seed} cone {i}: {cs} {cr}");
            assert!(matches!(c.footprint(), Footprint::Circle(_, r) if r == CONE_RADIUS));
        }
    }
    assert_eq!(seen, [true, true], "both sides occur");
}

#[test]
fn accident_scenes_put_the_tripod_ten_metres_behind_the_car() {
    let mut found = [false; 2];
    for seed in 0..80 {
        let w = world(seed, "S", 1.0, false, TrafficConfig::default());
        let o = w.objects().all();
        match kinds(&w).as_slice() {
            ["car", "warning"] => {
                let lane = w.network().lane(o[0].lane);
                let (s0, r0) = lane.local_coordinates(o[0].position);
                let (s1, r1) = lane.local_coordinates(o[1].position);
                assert!((s0 - s1 - 10.0).abs() < 1e-9 && r0.abs() < 1e-9 && r1.abs() < 1e-9);
                // In the lane's second half.
                assert!(s0 >= lane.length / 2.0 && s0 <= lane.length, "seed {seed}: {s0}");
                assert!(o[0].is_vehicle() && !o[1].is_vehicle());
                assert_eq!(o[1].lidar_footprint(), Footprint::Circle(o[1].position, WARNING_LIDAR_RADIUS));
                found[0] = true;
            }
            ["barrier"] => {
                let lane = w.network().lane(o[0].lane);
                assert!((o[0].heading - lane.heading_at(o[0].lane_s)).abs() < 1e-12);
                let Footprint::Box(b) = o[0].footprint() else { panic!("a barrier is a box") };
                assert_eq!((b.half_length, b.half_width), (0.15, 1.0));
                found[1] = true;
            }
            _ => {}
        }
    }
    assert_eq!(found, [true, true]);
}

#[test]
fn the_ego_crashes_into_objects_and_broken_down_cars() {
    let mut checked = [false; 2];
    for seed in 0..40 {
        let mut w = world(seed, "SC", 1.0, true, TrafficConfig { density: 0.0, ..TrafficConfig::default() });
        let objects = w.objects().all().to_vec();
        for o in objects {
            let away = w.ego().position();
            let mut at = |p: Vec2| {
                let s = crate::vehicle::KinematicState {
                    position: p,
                    heading: o.heading,
                    body_position: p,
                    body_heading: o.heading,
                    ..Default::default()
                };
                w.step_placed(&s, &[])
            };
            let c = at(o.position);
            if o.is_vehicle() {
                assert!(c.crash_vehicle && c.crashed_vehicles == 1 && !c.crash_object, "{o:?}: {c:?}");
                checked[0] = true;
            } else {
                assert!(c.crash_object && !c.crash_vehicle, "{o:?}: {c:?}");
                checked[1] = true;
            }
            let c = at(away);
            assert!(!c.crash_object && !c.crash_vehicle);
        }
    }
    assert_eq!(checked, [true, true]);
}

#[test]
fn traffic_spawns_beside_the_accident_lanes_and_brakes_for_objects() {
    // `_create_vehicles_once` skips accident lanes; IDM sees objects through its front search.
    for seed in 0..30 {
        for (mode, density) in [(TrafficMode::Trigger, 1.0), (TrafficMode::Hybrid, 0.6)] {
            let w = world(seed, "SCSrR", 1.0, true, TrafficConfig { density, mode, ..TrafficConfig::default() });
            for c in w.traffic().all_cars() {
                assert!(!w.objects().accident_lanes().contains(&c.lane()), "seed {seed}: a car on an accident lane");
            }
        }
        // Respawn traffic (which MetaDrive does not keep off accident lanes) runs into
        // nothing that lies ahead of it on its lane.
        let mut w =
            world(seed, "SCSrR", 1.0, false, TrafficConfig { density: 0.5, mode: TrafficMode::Respawn, ..TrafficConfig::default() });
        let footprints: Vec<Footprint> = w.objects().all().iter().map(|o| o.footprint()).collect();
        let hits = |w: &World| -> Vec<usize> {
            (0..w.traffic().all_cars().len())
                .filter(|&i| {
                    let car = &w.traffic().all_cars()[i];
                    car.is_present()
                        && footprints.iter().any(|f| match *f {
                            Footprint::Circle(c, r) => car.obb().overlaps_circle(c, r),
                            Footprint::Box(b) => car.obb().overlaps(&b),
                        })
                })
                .collect()
        };
        let at_spawn = hits(&w);
        for _ in 0..300 {
            w.step([0.0, -1.0]);
            for i in hits(&w) {
                assert!(at_spawn.contains(&i), "seed {seed}: car {i} drove into an object");
            }
        }
    }
}
