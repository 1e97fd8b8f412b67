//! MetaDrive's export format into the clone: a hand-made export against the clone's own
//! lanes, and the lanes no MetaDrive map has (the `scenario_json` fuzz target's findings).

use crest_fidelity::export::{ExportedScenario, parse_scenario};
use crest_sim::geom::{Vec2, wrap_angle};
use crest_sim::road::{Lane, LineType};
use crest_sim::traffic::TrafficConfig;
use crest_sim::vehicle::VehicleClass;
use serde_json::{Value, json};
use std::f64::consts::FRAC_PI_2;

/// A hand-made export: the first block's two roads (straight) and one road of a right curve
/// (circular), as MetaDrive writes them.
const HAND_MADE: &str = r#"{
  "seed": 7, "blocks": "IC", "lane_width": 3.5, "lane_num": 1,
  "block_list": [{"id": "I", "config": {}, "sockets": [[">>", ">>>"]]},
                 {"id": "C", "config": {"length": 40, "radius": 30, "angle": 90, "dir": 1, "name": "x"}, "sockets": [["1C0_0_", "1C0_1_"]]}],
  "roads": [
    {"from": ">", "to": ">>", "lanes": [{"type": "straight", "start": [0, 0], "end": [10, 0], "width": 3.5,
      "line_types": ["solid_yellow", "side"], "profile": "constant", "speed_limit": 80}]},
    {"from": ">>", "to": ">>>", "lanes": [{"type": "straight", "start": [10, 0], "end": [50, 0], "width": 3.5,
      "line_types": ["solid_yellow", "side"], "speed_limit": null}]},
    {"from": ">>>", "to": "1C0_0_", "lanes": [{"type": "circular", "center": [50, -30], "radius": 30,
      "start_phase": 1.5707963267948966, "angle": 1.5707963267948966, "clockwise": true, "width": 3.5,
      "line_types": ["solid_yellow", "side"]}]},
    {"from": "1C0_0_", "to": "1C0_1_", "lanes": [{"type": "straight", "start": [80, -30], "end": [80, -70], "width": 3.5,
      "line_types": ["broken_white", "side"]}]}
  ],
  "route": [">", ">>", ">>>", "1C0_0_", "1C0_1_"], "route_length": 137.1238898038469,
  "ego": {"lane": [">", ">>", 0], "longitude": 5, "lateral": 0, "position": [5, 0], "heading": 0, "class": "default",
          "params": {"max_engine_force": 800, "max_brake_force": 130, "wheel_friction": 0.9, "max_steering": 40, "mass": null}},
  "traffic": [{"lane": ["1C0_0_", "1C0_1_", 0], "longitude": 10, "lateral": 0, "position": [80, -40], "heading": -1.57,
               "class": "m", "params": {"max_engine_force": 700, "max_brake_force": 100}, "block": 1}]
}"#;

#[test]
fn a_hand_made_export_imports_as_the_clones_own_lanes() {
    let exported = parse_scenario(HAND_MADE).unwrap();
    let spec = exported.spec().unwrap();
    // Only the numeric config entries reach the block ("name" is dropped), in key order.
    let keys: Vec<&str> = spec.blocks[1].config.iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(keys, ["angle", "dir", "length", "radius"]);
    let sc = exported.import().unwrap();
    let net = &sc.map.network;
    let straight = Lane::straight(Vec2::new(10.0, 0.0), Vec2::new(50.0, 0.0), 3.5);
    let arc = Lane::arc_from(Vec2::new(50.0, 0.0), 0.0, 30.0, FRAC_PI_2, true, 3.5);
    for (road, want) in [(1usize, straight), (2, arc)] {
        let got = net.road_lanes(crest_sim::road::RoadId(road as u32))[0];
        assert!((got.length - want.length).abs() < 1e-9);
        for k in 0..=8 {
            let s = want.length * k as f64 / 8.0;
            for r in [-1.5, 0.0, 1.0] {
                assert!((got.position(s, r) - want.position(s, r)).norm() < 1e-9, "road {road} s {s} r {r}");
            }
            assert!(wrap_angle(got.heading_at(s) - want.heading_at(s)).abs() < 1e-9);
        }
        assert_eq!(got.lines, [LineType::SolidYellow, LineType::Side]);
    }
    assert!((sc.map.route.length - exported.route_length).abs() < 1e-9);
    assert_eq!(sc.map.block_string(), "IC");
    assert_eq!(sc.traffic.len(), 1);
    assert_eq!(sc.traffic[0].class, VehicleClass::M);
    let w = sc.world(&TrafficConfig::default(), 1, true).unwrap();
    assert!((w.ego_position() - Vec2::new(5.0, 0.0)).norm() < 1e-12);
    assert_eq!(w.ego().params().max_engine_force, 800.0);
    // Parked until the ego reaches (>>, >>>).
    assert_eq!(w.traffic().active_count(), 0);
}

#[test]
fn malformed_exports_are_errors_that_name_the_field() {
    for (edit, needle) in [
        (json!({"roads": []}), "missing field"),
        (json!({"ego": {"class": "tank"}}), ""),
        (json!({"block_list": [{"id": "", "sockets": []}]}), "empty block id"),
    ] {
        let mut v: Value = serde_json::from_str(HAND_MADE).unwrap();
        if let Some(ego) = edit.get("ego") {
            v["ego"]["class"] = ego["class"].clone();
        } else if edit.get("roads").is_some() {
            v = edit.clone();
        } else {
            v["block_list"] = edit["block_list"].clone();
        }
        let r = serde_json::from_value::<ExportedScenario>(v)
            .map_err(|e| e.to_string())
            .and_then(|s| s.import().map(|_| ()).map_err(|e| e.to_string()));
        let err = r.expect_err("accepted");
        let needle = if needle.is_empty() { "unknown vehicle class `tank`" } else { needle };
        assert!(err.contains(needle), "{err}");
    }
}

/// The `scenario_json` fuzz target's hang (an arc of 7e28 rad sampled point by point for its
/// bounding box), and its kin: lanes no MetaDrive map has are errors, at once.
#[test]
fn absurd_lanes_are_errors_not_hangs() {
    let base: Value = serde_json::from_str(HAND_MADE).unwrap();
    for (road, key, value, needle) in [
        (2, "angle", json!(7e28), "arc angle"),
        (2, "radius", json!(-3.0), "arc centre or radius"),
        // The rerun's hang: a start phase of 1e20 rad, where `k += 1.0` stands still.
        (2, "start_phase", json!(1e20), "start phase"),
        (0, "end", json!([1e300, 0.0]), "beyond"),
        (0, "width", json!(0.0), "width"),
    ] {
        let mut v = base.clone();
        v["roads"][road]["lanes"][0][key] = value;
        let exported: ExportedScenario = serde_json::from_value(v).unwrap();
        let err = exported.import().map(|_| ()).expect_err(&format!("{key}: accepted")).to_string();
        assert!(err.contains(needle), "{key}: {err}");
    }
}
