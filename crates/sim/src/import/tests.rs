use super::*;
use crate::road::{LaneShape, MapConfig, generate};
use crate::traffic::TrafficMode;

#[test]
fn node_names() {
    assert_eq!(parse_node(">").unwrap(), Node::first(0));
    assert_eq!(parse_node("->>>").unwrap(), Node::first(2).neg());
    assert_eq!(parse_node("12C3_4_").unwrap(), Node::new(12, b'C', 3, 4));
    assert_eq!(parse_node("-2X1_0_").unwrap(), Node::new(2, b'X', 1, 0).neg());
    assert_eq!(parse_node("decoration_").unwrap(), Node::decoration(DECORATION_BLOCK, b'D', 0, true));
    assert_eq!(parse_node("decoration_").unwrap().to_string(), "decoration_");
    for bad in ["", ">>>>", "1C0_0", "C0_0_", "1C0__", "x"] {
        assert!(parse_node(bad).is_err(), "{bad}");
    }
    // Names round-trip through the clone's Display.
    for n in [Node::first(1), Node::new(3, b'O', 2, 1).neg()] {
        assert_eq!(parse_node(&n.to_string()).unwrap(), n);
    }
}

/// The clone's map written as an import spec, the way the exporter writes MetaDrive's.
fn spec_of(map: &Map) -> ScenarioSpec {
    let net = &map.network;
    let lane_spec = |l: &Lane| LaneSpec {
        geometry: match l.shape {
            LaneShape::Straight { start, end, .. } => LaneGeometry::Straight { start, end },
            LaneShape::Circular { center, radius, start_phase, angle, dir } => {
                LaneGeometry::Circular { center, radius, start_phase, angle, clockwise: dir < 0.0 }
            }
        },
        width: l.width,
        lines: l.lines,
        profile: l.profile,
        speed_limit_kmh: l.speed_limit_kmh,
    };
    let roads = net
        .roads()
        .iter()
        .enumerate()
        .map(|(i, r)| RoadSpec {
            from: r.key.from.to_string(),
            to: r.key.to.to_string(),
            lanes: net.road_lanes(RoadId(i as u32)).iter().map(lane_spec).collect(),
        })
        .collect();
    let blocks = map
        .blocks
        .iter()
        .map(|b| BlockSpec {
            id: b.kind.id(),
            config: vec![],
            sockets: b.sockets.iter().map(|s| (s.positive.from.to_string(), s.positive.to.to_string())).collect(),
        })
        .collect();
    let ego = VehicleSpec {
        lane: (">".into(), ">>".into(), 1),
        longitude: 5.0,
        lateral: 0.0,
        heading: 0.0,
        class: VehicleClass::Default,
        max_engine_force: 800.0,
        max_brake_force: 130.0,
        wheel_friction: None,
        max_steering_deg: None,
        block: 0,
    };
    let s1 = map.blocks[1].sockets[0].positive;
    let car =
        VehicleSpec { lane: (s1.from.to_string(), s1.to.to_string(), 0), longitude: 10.0, class: VehicleClass::M, block: 1, ..ego.clone() };
    ScenarioSpec {
        seed: map.seed,
        lane_width: map.lane_width,
        lane_num: map.lane_num,
        blocks,
        roads,
        route: map.route.nodes.iter().map(|n| n.to_string()).collect(),
        ego,
        traffic: vec![car],
    }
}

#[test]
fn clone_maps_round_trip() {
    for seed in [1000, 1003, 1006, 1011] {
        let map = generate(seed, &MapConfig::default()).unwrap();
        let sc = import(&spec_of(&map)).unwrap();
        let (a, b) = (&map.network, &sc.map.network);
        assert_eq!(a.lanes().len(), b.lanes().len());
        for (la, lb) in a.lanes().iter().zip(b.lanes()) {
            assert!((la.length - lb.length).abs() < 1e-9);
            assert_eq!(la.lines, lb.lines);
            for k in 0..=4 {
                let s = la.length * k as f64 / 4.0;
                assert!((la.position(s, 0.7) - lb.position(s, 0.7)).norm() < 1e-9);
                assert!((la.heading_at(s) - lb.heading_at(s)).abs() < 1e-9);
            }
        }
        for (ra, rb) in a.roads().iter().zip(b.roads()) {
            assert_eq!((ra.key, ra.block), (rb.key, rb.block), "seed {seed}");
        }
        assert!((sc.map.route.length - map.route.length).abs() < 1e-9);
        assert_eq!(sc.map.destination, map.destination);
        assert_eq!(sc.map.block_string(), map.block_string());
        // Traffic: the one imported car, parked until its block triggers.
        let cfg = TrafficConfig { mode: TrafficMode::Trigger, ..TrafficConfig::default() };
        let w = sc.world(&cfg, 7, true).unwrap();
        assert_eq!(w.traffic().all_cars().len(), 1);
        assert_eq!(w.traffic().active_count(), 0);
        assert!((w.ego_position() - a.lane(a.road(map.spawn_road()).lane_id(1)).position(5.0, 0.0)).norm() < 1e-9);
        let w = sc.world(&cfg, 7, false).unwrap();
        assert_eq!(w.traffic().all_cars().len(), 0);
    }
}

#[test]
fn rejects_bad_specs() {
    let map = generate(1000, &MapConfig::default()).unwrap();
    let mut s = spec_of(&map);
    s.route = vec![">".into(), ">>>".into()];
    assert!(matches!(import(&s), Err(ImportError::Invalid(_))));
    let mut s = spec_of(&map);
    s.blocks[1].id = 'Q';
    assert_eq!(import(&s).unwrap_err(), ImportError::UnknownBlock('Q'));
    let mut s = spec_of(&map);
    s.ego.lane.2 = 9;
    assert!(import(&s).is_err());
}
