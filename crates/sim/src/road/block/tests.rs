//! Geometry tests of single blocks.

use super::*;
use crate::road::network::RoadNetwork;

const W: f64 = 3.5;

fn first(n: usize) -> Vec<BuiltBlock> {
    vec![build_first(W, n, 50.0)]
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-6
}

#[test]
fn first_block_layout() {
    let b = &first(3)[0];
    assert_eq!(b.roads.len(), 4);
    let spawn = &b.roads[0];
    assert_eq!(spawn.key.to_string(), "(>, >>)");
    for (i, l) in spawn.lanes.iter().enumerate() {
        assert!(close(l.start().y, (2 - i) as f64 * W) && close(l.length, 10.0));
    }
    assert_eq!(spawn.lanes[0].lines, [LineType::SolidYellow, LineType::BrokenWhite]);
    assert_eq!(spawn.lanes[2].lines, [LineType::BrokenWhite, LineType::Side]);
    // Negative road: starts at x = 10, lane 0 next to the centre line at y = 3w.
    let neg = &b.roads[1];
    assert_eq!(neg.key.to_string(), "(->>, ->)");
    assert!(close(neg.lanes[0].start().y, 3.0 * W) && close(neg.lanes[2].start().y, 5.0 * W));
    assert!(close(neg.lanes[0].start().x, 10.0));
    assert_eq!(b.sockets[0].positive.to_string(), "(>>, >>>)");
}

#[test]
fn curve_lanes_are_concentric() {
    for clockwise in [false, true] {
        let prev = first(3);
        let params = BlockParams::Curve { length: 50.0, radius: 30.0, angle_deg: 90.0, clockwise };
        let (b, ok) = build(1, BlockType::Curve, params, prev[0].sockets[0], &prev, false);
        assert!(ok);
        let arc = &b.roads[0];
        let (r_right, a, cw) = arc.lanes[2].arc().unwrap();
        assert!(close(r_right, 30.0) && close(a, std::f64::consts::FRAC_PI_2) && cw == clockwise);
        let r0 = arc.lanes[0].arc().unwrap().0;
        assert!(close(r0, if clockwise { 37.0 } else { 23.0 }));
        // Tangent continuity with the first block and with the following straight.
        let end = prev[0].roads[2].lanes[2].end();
        assert!((arc.lanes[2].start() - end).norm() < 1e-9);
        let tail = &b.roads[2];
        assert!((tail.lanes[1].start() - arc.lanes[1].end()).norm() < 1e-9);
        let expect = if clockwise { -std::f64::consts::FRAC_PI_2 } else { std::f64::consts::FRAC_PI_2 };
        assert!(close(crate::geom::wrap_angle(tail.lanes[0].heading_at(0.0) - expect), 0.0));
        // The negative arc is on the left and runs backwards.
        let neg = &b.roads[1];
        assert!(neg.key.is_negative());
        assert!((neg.lanes[0].end() - arc.lanes[0].position(0.0, -W)).norm() < 1e-9);
    }
}

#[test]
fn intersection_topology() {
    let prev = first(3);
    let (x, ok) = build(1, BlockType::Intersection, BlockParams::Intersection, prev[0].sockets[0], &prev, false);
    assert!(ok);
    assert_eq!(x.sockets.len(), 3);
    // 4 arms x 3 turning roads + 3 exits x 2 directions.
    assert_eq!(x.roads.len(), 12 + 6);
    let mut net = RoadNetwork::new();
    for b in prev.iter().chain([&x]) {
        for r in &b.roads {
            net.add_road(r.key, b.index, &r.lanes);
        }
    }
    // Every exit is reachable from the spawn road; lane 0 lengths of the turns.
    for (k, s) in x.sockets.iter().enumerate() {
        let path = net.shortest_path(Node::first(0), s.positive.to).unwrap();
        assert_eq!(path.len(), 5);
        let turn = net.road_lanes(net.road_id(RoadKey::new(path[2], path[3])).unwrap())[0].length;
        let expect = match k {
            0 => (10.0 + 2.0 * W) * std::f64::consts::FRAC_PI_2,
            1 => 20.0 + 5.0 * W,
            _ => (10.0 + 3.0 * W) * std::f64::consts::FRAC_PI_2,
        };
        assert!(close(turn, expect), "{k} {turn} {expect}");
    }
    // Right exit goes -y, starting 10 m to the side; the exits' lanes connect to the turns.
    let right = &x.roads.iter().find(|r| r.key == x.sockets[0].positive).unwrap().lanes;
    assert!(close(right[2].start().x, 50.0 + 10.0) && close(right[2].start().y, -10.0));
}

#[test]
fn t_intersection_removes_one_arm() {
    for t in 0..3u8 {
        let prev = first(2);
        let (b, ok) = build(1, BlockType::TIntersection, BlockParams::TIntersection { t_type: t }, prev[0].sockets[0], &prev, false);
        assert!(ok);
        assert_eq!(b.sockets.len(), 2);
        // 3 arms x 2 turning roads + 2 exits x 2.
        let keys: Vec<String> = b.roads.iter().map(|r| r.key.to_string()).collect();
        assert_eq!(b.roads.len(), 6 + 4, "t={t} {keys:?}");
        let sides = b.roads.iter().filter(|r| r.lanes.last().unwrap().lines[1] == LineType::Side).count();
        // 2 right turns + 4 exit roads + 1 repainted through road.
        assert_eq!(sides, 2 + 4 + 1, "t={t}");
    }
}

#[test]
fn roundabout_ring_closes() {
    let prev = first(3);
    let params = BlockParams::Roundabout { exit_radius: 10.0, inner_radius: 30.0 };
    let (b, ok) = build(1, BlockType::Roundabout, params, prev[0].sockets[0], &prev, false);
    assert!(ok);
    assert_eq!(b.sockets.len(), 3);
    let find = |k: RoadKey| b.roads.iter().find(|r| r.key == k).unwrap();
    for part in 0..4u8 {
        let ring = find(RoadKey::new(Node::new(1, b'O', part, 1), Node::new(1, b'O', (part + 1) % 4, 0)));
        let next_entry = b.roads.iter().find(|r| r.key.to == Node::new(1, b'O', (part + 1) % 4, 0) && r.key != ring.key).unwrap();
        for k in 0..3 {
            let gap = (ring.lanes[k].end() - next_entry.lanes[k].end()).norm();
            assert!(gap < 1e-6, "part {part} lane {k} gap {gap}");
        }
    }
}

#[test]
fn ramps_connect() {
    for kind in [BlockType::InRamp, BlockType::OutRamp] {
        let prev = first(3);
        let params = BlockParams::Ramp { length: 30.0, extension_length: 25.0 };
        let (b, ok) = build(1, kind, params, prev[0].sockets[0], &prev, false);
        assert!(ok, "{kind:?}");
        assert_eq!(b.sockets.len(), 1);
        // Every one-lane ramp road starts where its predecessor ends.
        for r in b.roads.iter().filter(|r| r.lanes.len() == 1) {
            if let Some(p) = b.roads.iter().find(|p| p.lanes.len() == 1 && p.key.to == r.key.from) {
                assert!((p.lanes[0].end() - r.lanes[0].start()).norm() < 1e-6, "{kind:?} {}", r.key);
            }
        }
    }
}

#[test]
fn crossing_detected() {
    let prev = first(3);
    let ctx = BlockCtx::new(1, BlockType::Straight, &prev);
    // Heading -y across the first block at x = 25: its right side (-x) hits the lanes.
    let across = Lane::straight(crate::geom::Vec2::new(25.0, 30.0), crate::geom::Vec2::new(25.0, -30.0), W);
    assert!(ctx.crosses(&across, 1.0));
    // Parallel and 20 m away: no hit.
    let away = Lane::straight(crate::geom::Vec2::new(0.0, -20.0), crate::geom::Vec2::new(50.0, -20.0), W);
    assert!(!ctx.crosses(&away, 2.5));
    // Only the outer sides are tested (MetaDrive `detect_one_side`): a straight laid over
    // the first block's own negative road is not rejected.
    let prev_socket = prev[0].sockets[0];
    let back = Socket { positive: prev_socket.negative, negative: prev_socket.positive };
    let (_, ok) = build(1, BlockType::Straight, BlockParams::Straight { length: 50.0 }, back, &prev, false);
    assert!(ok);
}
