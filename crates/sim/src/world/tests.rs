use super::*;
use crate::road::{Lane, LineType, MapSpec, Node, RoadKey};
use crate::traffic::CarState;
use crate::traffic::TrafficConfig;

fn hard(seed: u64) -> World {
    World::new(seed, &WorldConfig::tut_hard()).unwrap()
}

#[test]
fn ego_spawn_lane_and_pose_follow_metadrive() {
    let mut lanes = [0usize; 3];
    for seed in 1000..1060u64 {
        let w = hard(seed);
        let net = w.network();
        let idx = net.lane_index(w.spawn_lane());
        assert_eq!((idx.from, idx.to), (Node::first(0), Node::first(1)));
        lanes[idx.id] += 1;
        // 5 m into the lane, centred, heading +x; lane i at y = (n-1-i) w.
        let p = w.ego().position();
        assert!((p.x - 5.0).abs() < 1e-9 && (p.y - (2 - idx.id) as f64 * 3.5).abs() < 1e-9);
        assert_eq!(w.ego_lane(), Some(w.spawn_lane()));
        let c = w.contacts();
        assert!(c.on_lane && !c.out_of_road() && !c.crash(), "seed {seed}: {c:?}");
    }
    assert!(lanes.iter().all(|&k| k > 5), "spawn lanes {lanes:?}");
    let cfg =
        WorldConfig { ego: EgoConfig { random_spawn_lane: false, spawn_lane_index: 1, ..EgoConfig::default() }, ..WorldConfig::default() };
    let w = World::new(7, &cfg).unwrap();
    assert_eq!(w.network().lane_index(w.spawn_lane()).id, 1);
    let bad =
        WorldConfig { ego: EgoConfig { random_spawn_lane: false, spawn_lane_index: 3, ..EgoConfig::default() }, ..WorldConfig::default() };
    assert!(matches!(World::new(7, &bad), Err(SimError::BadConfig(_))));
    let bad = WorldConfig { map: MapConfig { map: MapSpec::Sequence("Q".into()), ..MapConfig::default() }, ..WorldConfig::default() };
    assert!(matches!(World::new(7, &bad), Err(SimError::Map(_))));
}

#[test]
fn crash_with_a_traffic_car() {
    let mut w = hard(1000);
    let car = w.traffic().cars().next().unwrap().obb();
    // Put the ego just behind the car, same heading: 0.1 m gap, then overlapping.
    let len = w.ego().params().length;
    let dir = Vec2::from_heading(car.heading);
    let behind = car.center - dir * (car.half_length + len / 2.0 + 0.1);
    w.ego.reset(behind, car.heading);
    assert!(!w.compute_contacts().crash_vehicle);
    w.ego.reset(behind + dir * 0.2, car.heading);
    let c = w.compute_contacts();
    assert!(c.crash_vehicle && c.crashed_vehicles == 1 && c.crash());
}

#[test]
fn lines_sidewalk_and_off_road() {
    let mut w = World::new(
        3,
        &WorldConfig { map: MapConfig { map: MapSpec::Sequence("S".into()), ..MapConfig::default() }, ..WorldConfig::default() },
    )
    .unwrap();
    let half_w = w.ego().params().width / 2.0;
    // On (>>, >>>) at x = 30: lane 2 centred at y = 0, road edge at y = -1.75, centre line at y = 8.75.
    let at = |w: &mut World, y: f64| {
        w.ego.reset(Vec2::new(30.0, y), 0.0);
        w.compute_contacts()
    };
    let c = at(&mut w, 0.0);
    assert!(c.on_lane && !c.on_solid_line && !c.on_broken_line && !c.crash_sidewalk);
    // Straddling the broken line between lanes 1 and 2 (y = 1.75).
    let c = at(&mut w, 1.75);
    assert!(c.on_broken_line && !c.on_solid_line);
    // Body touching the road edge (centre still on the lane).
    let c = at(&mut w, -1.75 + half_w - 0.01);
    assert!(c.on_lane && c.on_solid_line && !c.on_yellow_line && c.out_of_road());
    let c = at(&mut w, -1.75 + half_w + 0.05);
    assert!(!c.on_solid_line);
    // Body reaching the sidewalk band (starts 0.2 m beyond the edge).
    let c = at(&mut w, -1.75 - 0.2 - half_w + 0.05);
    assert!(c.crash_sidewalk && !c.on_lane);
    // Touching the yellow centre line.
    let c = at(&mut w, 8.75 - half_w + 0.01);
    assert!(c.on_yellow_line && c.on_solid_line);
    // Far away: off every lane.
    let c = at(&mut w, -40.0);
    assert!(!c.on_lane && c.out_of_road() && !c.crash_sidewalk);
}

#[test]
fn driving_straight_triggers_the_first_block() {
    let cfg = WorldConfig { map: MapConfig { map: MapSpec::Sequence("SS".into()), ..MapConfig::default() }, ..WorldConfig::default() };
    let mut w = World::new(12, &cfg).unwrap();
    assert_eq!(w.traffic().triggered_blocks(), 0);
    let exit = w.network().road_id(RoadKey::new(Node::first(1), Node::first(2))).unwrap();
    let mut steps = 0;
    while w.traffic().triggered_blocks() == 0 {
        let c = w.step([0.0, 1.0]);
        assert!(!c.out_of_road());
        steps += 1;
        assert!(steps < 100);
    }
    // Triggered in the step after the ego's lane reached (>>, >>>).
    assert_eq!(w.network().lane_road(w.ego_lane().unwrap()), exit);
    assert!(w.traffic().all_cars().iter().filter(|c| c.block() == 2).all(|c| c.state() == CarState::Parked));
    assert_eq!(w.steps(), steps);
}

#[test]
fn deterministic_world() {
    let run = |seed: u64| {
        let mut w = hard(seed);
        let mut rng = ChaCha8Rng::seed_from_u64(99);
        let mut trace = Vec::new();
        for _ in 0..300 {
            let a = [rng.random_range(-0.3..0.3), rng.random_range(0.0..1.0)];
            let c = w.step(a);
            trace.push((w.ego().position(), c, w.traffic_obbs().map(|o| o.center).collect::<Vec<_>>()));
        }
        trace
    };
    assert_eq!(run(1005), run(1005));
    assert_ne!(run(1005), run(1006));
}

#[test]
fn from_map_reuses_a_cached_map() {
    let cfg = WorldConfig::tut_hard();
    let a = hard(1010);
    let b = World::from_map(Arc::clone(a.map_arc()), 1010, &cfg).unwrap();
    assert_eq!(a.ego().position(), b.ego().position());
    let pa: Vec<Obb> = a.traffic_obbs().collect();
    let pb: Vec<Obb> = b.traffic_obbs().collect();
    assert_eq!(pa, pb);
    let c = World::from_map(Arc::clone(a.map_arc()), 77, &cfg).unwrap();
    assert_ne!(pa, c.traffic_obbs().collect::<Vec<_>>());
}

/// The pre-fix line test: each lane's line bands extend beyond its ends (only a footprint
/// wholly outside `[0, L]` skips the lane), so an arc's line acts as a full circle.
fn unclipped_solid_line(net: &RoadNetwork, obb: &Obb) -> bool {
    let corners = obb.corners();
    let mut hit = false;
    for p in std::iter::once(obb.center).chain(corners) {
        net.for_each_lane_at(p, |id, _, _| {
            let lane = net.lane(id);
            let q = corners.map(|c| lane.local_coordinates(c));
            let (smin, smax) = q.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.0), b.max(p.0)));
            let (rmin, rmax) = q.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.1), b.max(p.1)));
            if smax < 0.0 || smin > lane.length {
                return;
            }
            let half = 0.5 * lane.width_at(lane.local_coordinates(obb.center).0.clamp(0.0, lane.length));
            for (side, line) in [(-half, lane.lines[0]), (half, lane.lines[1])] {
                hit |= line.is_solid() && rmin <= side + LINE_HALF_WIDTH && rmax >= side - LINE_HALF_WIDTH;
            }
        });
    }
    hit
}

#[test]
fn roundabout_entry_arc_is_not_out_of_road_regression() {
    // Regression: a car centred on a roundabout's entry (or exit) arc, near the ring, is not
    // out of road because of a ring lane's road-edge line continued behind the lane's start
    // (the old test treated an arc's lines as full circles). Lines end with their lane.
    let (mut checked, mut old_false_hits) = (0, 0);
    for seed in 0..6u64 {
        let cfg = WorldConfig {
            map: MapConfig { map: MapSpec::Sequence("O".into()), ..MapConfig::default() },
            traffic: TrafficConfig { density: 0.0, ..TrafficConfig::default() },
            ..WorldConfig::default()
        };
        let mut w = World::new(seed, &cfg).unwrap();
        let map = Arc::clone(w.map_arc());
        let net = &map.network;
        for road in net.roads() {
            let lanes: Vec<Lane> = (0..road.lane_count()).map(|k| *net.lane(road.lane_id(k))).collect();
            let n = lanes.len();
            // Entry / exit arcs: circular, junction lines (none except the outer road edge).
            let junction = lanes.iter().all(|l| matches!(l.shape, crate::road::LaneShape::Circular { .. }))
                && lanes[0].lines[0] == LineType::None
                && lanes[n - 1].lines[1] == LineType::Side;
            if !junction {
                continue;
            }
            for lane in &lanes {
                let mut s = 0.0;
                while s <= lane.length {
                    w.ego.reset(lane.position(s, 0.0), lane.heading_at(s));
                    let c = w.compute_contacts();
                    assert!(c.on_lane && !c.out_of_road(), "seed {seed} {:?} s {s:.2}: {c:?}", road.key);
                    old_false_hits += unclipped_solid_line(net, &w.ego_obb()) as usize;
                    checked += 1;
                    s += 0.5;
                }
            }
        }
    }
    assert!(checked > 500, "{checked}");
    // The old (unclipped) test does report a solid line at some of these poses.
    assert!(old_false_hits > 0, "the regression scene does not exercise the bug");
}

/// `EgoConfig::contacts`: the ego driven at 10 m/s into a broken-down car pushes it ahead and
/// stays behind it, where without contacts it passes through and the car stays; its crash flag
/// is raised either way. An untouched broken-down car does not move at all.
#[test]
fn with_contacts_the_ego_pushes_a_broken_down_car() {
    // MetaDrive 0.4.3's broken-down car is a driverless vehicle (`set_break_down` leaves it
    // dynamic), so the ego pushes it as it pushes a stopped traffic car
    // (`crates/sim/tests/ego_contacts.rs`); without contacts it drives through it.
    use crate::objects::{ObjectConfig, ObjectKind};
    use crate::vehicle::KinematicState;
    let map = MapConfig { map: crate::road::MapSpec::Sequence("SSSS".into()), ..MapConfig::default() };
    let traffic = TrafficConfig { density: 0.0, ..TrafficConfig::default() };
    let mut checked = 0;
    for seed in 0..40 {
        for contacts in [true, false] {
            let ego = EgoConfig { contacts, ..EgoConfig::default() };
            let cfg = WorldConfig { map: map.clone(), traffic: traffic.clone(), ego, objects: ObjectConfig { accident_prob: 1.0 } };
            let mut w = World::new(seed, &cfg).unwrap();
            let Some((i, car)) = w.objects().all().iter().enumerate().find(|(_, o)| matches!(o.kind, ObjectKind::BrokenDown(..))) else {
                break;
            };
            let car = *car;
            let dir = Vec2::from_heading(car.heading);
            // Parked 8 m behind it, the ego leaves it exactly where it is.
            let still = KinematicState::from_reported(car.position - dir * 8.0, car.heading, Vec2::default(), 0.0, 0.0, 0.0);
            w.step_placed(&still, &[]);
            for _ in 0..10 {
                w.step([0.0, -1.0]);
            }
            assert_eq!(w.objects().all()[i], car, "seed {seed}: an untouched broken-down car does not move");
            // 15 m behind it, heading for it at 10 m/s.
            let start = car.position - dir * 15.0;
            w.step_placed(&KinematicState::from_reported(start, car.heading, dir * 10.0, 0.0, 0.0, 0.0), &[]);
            let mut crashed = false;
            for _ in 0..30 {
                crashed |= w.step([0.0, 0.0]).crash_vehicle;
            }
            let moved = (w.objects().all()[i].position - car.position).dot(dir);
            let along = (w.ego().position() - car.position).dot(dir);
            assert!(crashed, "seed {seed}, contacts {contacts}: the crash is flagged");
            if contacts {
                assert!(moved > 1.0, "seed {seed}: the ego pushes the car ahead ({moved:.2} m)");
                let gap = (w.ego().params().length + car_length(&car)) / 2.0;
                let apart = w.objects().all()[i].position - w.ego().position();
                assert!(apart.dot(dir) > gap - 0.3, "seed {seed}: the ego stays behind it ({:.2} m apart)", apart.dot(dir));
                assert!(w.ego().speed() < 9.0, "seed {seed}: and lost speed to it ({:.2} m/s)", w.ego().speed());
                checked += 1;
            } else {
                assert_eq!(moved, 0.0, "seed {seed}: without contacts the car stays");
                assert!(along > 5.0, "seed {seed}: without contacts it drives through ({along:.2} m along)");
            }
        }
    }
    assert!(checked >= 3, "broken-down cars in {checked} of 40 seeds");
}

fn car_length(o: &crate::objects::TrafficObject) -> f64 {
    match o.kind {
        crate::objects::ObjectKind::BrokenDown(_, p) => p.length,
        _ => unreachable!("a broken-down car"),
    }
}
