//! Navigation (#ego-state idx 0/1/2/8, #navigation idx 9–18, #reward reference lane,
//! #events-and-termination arrive_dest, #info route_completion, #roads-and-route route) on
//! hand-built roads and generated maps. The `#…` references in this file are sections of
//! docs/metadrive-task.md.

use crest_sim::geom::Vec2;
use crest_sim::navigation::{BORDER_NORM, Navigation};
use crest_sim::road::{Lane, LineType, Map, MapConfig, Node, RoadKey, RoadNetwork, Route, generate};
use std::f64::consts::FRAC_PI_2;

const W: f64 = 3.5;
const N: usize = 3;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

/// `n` lanes to the left of the rightmost lane `basic` (lane 0 = leftmost), PG line types.
fn road_lanes(basic: Lane) -> Vec<Lane> {
    (0..N)
        .map(|k| {
            let left = if k == 0 { LineType::SolidYellow } else { LineType::BrokenWhite };
            let right = if k == N - 1 { LineType::Side } else { LineType::BrokenWhite };
            basic.offset(-((N - 1 - k) as f64) * W).with_lines(left, right)
        })
        .collect()
}

/// A map from a chain of rightmost lanes: road k joins node k and node k+1.
fn chain_map(basics: &[Lane]) -> Map {
    let node = |k: usize| if k < 3 { Node::first(k as u8) } else { Node::new(1, b'S', 0, k as u8) };
    let lanes: Vec<Vec<Lane>> = basics.iter().map(|&b| road_lanes(b)).collect();
    let keys: Vec<RoadKey> = (0..basics.len()).map(|k| RoadKey::new(node(k), node(k + 1))).collect();
    let network = RoadNetwork::from_roads(keys.iter().zip(&lanes).map(|(&k, l)| (k, 0u16, l.as_slice())));
    let nodes: Vec<Node> = (0..=basics.len()).map(node).collect();
    let roads = network.path_roads(&nodes);
    let length = roads.iter().map(|&r| network.road_lanes(r)[0].length).sum();
    Map {
        seed: 0,
        lane_width: W,
        lane_num: N,
        network,
        blocks: vec![],
        destination: *keys.last().unwrap(),
        route: Route { nodes, roads, length },
        seed_exact: false,
    }
}

/// Straight roads along +x: [0, 10], [10, 50], [50, 150]; rightmost lane on y = 0.
fn straight_map() -> Map {
    let a = Lane::straight(Vec2::new(0.0, 0.0), Vec2::new(10.0, 0.0), W);
    let b = a.extend_straight(40.0);
    let c = b.extend_straight(100.0);
    chain_map(&[a, b, c])
}

/// Straight [0, 10] then a right turn of radius 30 (rightmost lane) and 90°, then a straight
/// of 50 m heading -y.
fn curve_map() -> Map {
    let a = Lane::straight(Vec2::new(0.0, 0.0), Vec2::new(10.0, 0.0), W);
    let b = Lane::arc_from(a.end(), 0.0, 30.0, FRAC_PI_2, true, W);
    let c = Lane::straight_from(b.end(), b.end_heading(), 50.0, W);
    chain_map(&[a, b, c])
}

/// Drives along `lane` from `s0` to `s1` [m] in 1 m steps at lateral `r` [m].
fn drive(nav: &mut Navigation, map: &Map, lane: &Lane, s0: f64, s1: f64, r: f64) {
    let mut s = s0;
    while s <= s1 + 1e-9 {
        nav.update(map, lane.position(s, r), lane.heading_at(s));
        s += 1.0;
    }
}

fn rightmost(map: &Map, k: usize) -> Lane {
    let lanes = map.network.road_lanes(map.route.roads[k]);
    lanes[lanes.len() - 1]
}

/// #ego-state idx 0, 1 ([measured] spawn on lane 2 of 3: 0.4861, 0.0972), idx 2, idx 8.
#[test]
fn ego_road_obs_on_a_straight() {
    let map = straight_map();
    let nav = Navigation::new(&map, Vec2::new(5.0, 0.0), 0.0);
    let o = nav.ego_road_obs(&map, Vec2::new(5.0, 0.0), 0.0);
    assert!(close(o.left as f64, 8.75 / 18.0, 1e-6) && close(o.left as f64, 0.4861, 1e-4), "{o:?}");
    assert!(close(o.right as f64, 1.75 / 18.0, 1e-6) && close(o.right as f64, 0.0972, 1e-4));
    assert_eq!(BORDER_NORM, 18.0);
    assert!(close(o.heading_diff as f64, 0.5, 1e-7));
    assert!(close(o.lane_offset as f64, 0.5, 1e-7));
    // Heading 0.1 rad to the left: 0.5 + 0.5 sin(lane - ego) = 0.5 - 0.5 sin(0.1).
    let o = nav.ego_road_obs(&map, Vec2::new(5.0, 0.0), 0.1);
    assert!(close(o.heading_diff as f64, 0.5 - 0.5 * 0.1f64.sin(), 1e-6));
    // 0.5 m left of the lane centre: r = -0.5 -> (2*(-0.5)/4.5 + 1)/2.
    let mut nav = nav;
    nav.update(&map, Vec2::new(6.0, 0.5), 0.0);
    let o = nav.ego_road_obs(&map, Vec2::new(6.0, 0.5), 0.0);
    assert!(close(o.lane_offset as f64, (1.0 - 1.0 / 4.5) / 2.0, 1e-6));
    assert!(close(o.left as f64, 8.25 / 18.0, 1e-6) && close(o.right as f64, 2.25 / 18.0, 1e-6));
    // Far left of the road the border values clip at 0.
    let (l, r) = nav.dist_to_left_right(&map, Vec2::new(6.0, 30.0));
    assert!(l < 0.0 && r > 10.5);
}

/// #navigation idx 9–18 on a straight: [measured] checkpoint 3.5 m left and 5 m ahead
/// -> 0.55, 0.535.
#[test]
fn navi_obs_on_a_straight() {
    let map = straight_map();
    let nav = Navigation::new(&map, Vec2::new(5.0, 0.0), 0.0);
    let v = nav.navi_obs();
    let want = [0.55, 0.535, 0.0, 0.5, 0.5, (45.0 / 50.0 + 1.0) / 2.0, 0.535, 0.0, 0.5, 0.5];
    for (i, (&a, &b)) in v.iter().zip(&want).enumerate() {
        assert!(close(a as f64, b, 1e-6), "idx {}: {a} vs {b}", 9 + i);
    }
    let [c1, c2] = nav.checkpoint_positions(&map);
    assert!(close(c1.x, 10.0, 1e-9) && close(c1.y, 3.5, 1e-9) && close(c2.x, 50.0, 1e-9));
    // Facing backwards: the checkpoints are behind (x < 0.5) and to the right (y < 0.5).
    let mut nav = nav;
    nav.update(&map, Vec2::new(5.0, 0.0), std::f64::consts::PI);
    let v = nav.navi_obs();
    assert!(close(v[0] as f64, 0.45, 1e-6) && close(v[1] as f64, 0.465, 1e-6));
    // Checkpoints farther than 50 m are rescaled to 50 m: straight ahead reads 1.0.
    let far = Navigation::new(&map, Vec2::new(5.0, 3.5), 0.0);
    let mut out = [0f32; 10];
    far.write_navi_obs(&mut out);
    assert!(close(out[5] as f64, 0.95, 1e-6) && close(out[6] as f64, 0.5, 1e-6));
}

/// #navigation values 3–5 on an arc, and #ego-state idx 2 on an arc (radial normal).
#[test]
fn navi_obs_on_a_curve() {
    let map = curve_map();
    let mut nav = Navigation::new(&map, Vec2::new(5.0, 0.0), 0.0);
    // Ahead on the spawn road: checkpoint 2 is the curve's end -> curve values in slots 2.
    let v = *nav.navi_obs();
    assert!(close(v[7] as f64, 37.0 / (60.0 + 3.0 * 3.5), 1e-6), "{v:?}");
    assert!(close(v[8] as f64, 1.0, 1e-9)); // clockwise (right turn)
    assert!(close(v[9] as f64, (90.0 / 135.0 + 1.0) / 2.0, 1e-6));
    assert_eq!((v[2], v[3], v[4]), (0.0, 0.5, 0.5));
    // Drive onto the arc: the curve becomes checkpoint 1.
    let a = rightmost(&map, 0);
    let b = rightmost(&map, 1);
    drive(&mut nav, &map, &a, 5.0, 10.0, 0.0);
    let half = b.length / 2.0;
    drive(&mut nav, &map, &b, 0.0, half, 0.0);
    nav.update(&map, b.position(half, 0.0), b.heading_at(half));
    assert_eq!(nav.current_ref_road(), map.route.roads[1]);
    let v = *nav.navi_obs();
    assert!(close(v[2] as f64, 37.0 / 70.5, 1e-6) && v[3] == 1.0);
    // Checkpoint 1 = lane 0 end at lateral 3.5 = (43.5, -30); expressed in the ego frame.
    let pos = b.position(half, 0.0);
    let h = b.heading_at(half);
    let d = Vec2::new(43.5, -30.0) - pos;
    let f = Vec2::from_heading(h);
    assert!(close(v[0] as f64, (d.dot(f) / 50.0 + 1.0) / 2.0, 1e-6));
    assert!(close(v[1] as f64, (d.dot(f.perp()) / 50.0 + 1.0) / 2.0, 1e-6) && v[1] < 0.5);
    // Checkpoint 2 is the straight after the arc.
    assert_eq!((v[7], v[8], v[9]), (0.0, 0.5, 0.5));
    // Tangent heading on the arc is aligned; 0.1 rad to the right reads 0.5 + 0.5 sin(0.1).
    let o = nav.ego_road_obs(&map, pos, h);
    assert!(close(o.heading_diff as f64, 0.5, 1e-6), "{o:?}");
    let o = nav.ego_road_obs(&map, pos, h - 0.1);
    assert!(close(o.heading_diff as f64, 0.5 + 0.5 * 0.1f64.sin(), 1e-6));
    // A left (counter-clockwise) arc reads direction 0.0.
    let a = Lane::straight(Vec2::new(0.0, 0.0), Vec2::new(10.0, 0.0), W);
    let b = Lane::arc_from(a.end(), 0.0, 30.0, 1.0, false, W);
    let map = chain_map(&[a, b]);
    let nav = Navigation::new(&map, Vec2::new(5.0, 0.0), 0.0);
    let v = nav.navi_obs();
    assert_eq!(v[8], 0.0);
    assert!(close(v[7] as f64, 23.0 / 70.5, 1e-6));
}

/// #navigation update rule: the reference road advances once the ego is < 5 m into the next road.
#[test]
fn checkpoints_advance_within_5_m_of_the_next_road() {
    let map = straight_map();
    let mut nav = Navigation::new(&map, Vec2::new(5.0, 0.0), 0.0);
    assert_eq!(nav.target_checkpoints(), [0, 1]);
    assert_eq!(nav.current_ref_road(), map.route.roads[0]);
    assert_eq!(nav.next_ref_road(), Some(map.route.roads[1]));
    nav.update(&map, Vec2::new(9.0, 0.0), 0.0);
    assert_eq!(nav.target_checkpoints(), [0, 1]);
    // On the joint the current road is preferred; 2 m into the next road it switches.
    nav.update(&map, Vec2::new(10.0, 0.0), 0.0);
    assert_eq!(nav.target_checkpoints(), [0, 1]);
    nav.update(&map, Vec2::new(12.0, 0.0), 0.0);
    assert_eq!(nav.target_checkpoints(), [1, 2]);
    assert_eq!(nav.current_ref_road(), map.route.roads[1]);
    assert_eq!(map.network.lane_road(nav.current_lane()), map.route.roads[1]);
    // Jumping 6 m into a road is too late: no update.
    let mut late = Navigation::new(&map, Vec2::new(5.0, 0.0), 0.0);
    late.update(&map, Vec2::new(16.0, 0.0), 0.0);
    assert_eq!(late.target_checkpoints(), [0, 1]);
    // Last road: both checkpoints on it, no next road.
    drive(&mut nav, &map, &rightmost(&map, 1), 3.0, 40.0, 0.0);
    drive(&mut nav, &map, &rightmost(&map, 2), 0.0, 3.0, 0.0);
    assert_eq!(nav.target_checkpoints(), [2, 2]);
    assert_eq!(nav.next_ref_road(), None);
    let v = nav.navi_obs();
    assert_eq!(v[..5], v[5..]);
    // Off the road: on_lane false, the lane is kept.
    let lane = nav.current_lane();
    nav.update(&map, Vec2::new(60.0, -20.0), 0.0);
    assert!(!nav.on_lane());
    assert_eq!(nav.current_lane(), lane);
    // Reward lane (#reward): the current lane when it is on the reference road.
    assert_eq!(nav.reward_lane(&map), lane);
    assert_eq!(nav.reward_sign(&map), 1.0);
}

/// #info route_completion and #events-and-termination arrive_dest on a straight route.
#[test]
fn route_completion_and_arrival_on_a_straight() {
    let map = straight_map();
    let mut nav = Navigation::new(&map, Vec2::new(5.0, 0.0), 0.0);
    assert!(close(nav.total_length(), 150.0, 1e-9));
    // md-0.4.3 quirk: the spawn's 5 m along the first road count as travelled.
    assert!(close(nav.route_completion(), 5.0 / 150.0, 1e-9));
    assert!(!nav.arrived(&map, Vec2::new(5.0, 0.0)));
    drive(&mut nav, &map, &rightmost(&map, 0), 6.0, 10.0, 0.0);
    drive(&mut nav, &map, &rightmost(&map, 1), 1.0, 40.0, 0.0);
    drive(&mut nav, &map, &rightmost(&map, 2), 1.0, 90.0, 0.0);
    assert!(close(nav.route_completion(), 140.0 / 150.0, 1e-9), "{}", nav.route_completion());
    assert!(!nav.arrived(&map, Vec2::new(140.0, 0.0))); // s = 90 on the final lane
    drive(&mut nav, &map, &rightmost(&map, 2), 91.0, 99.0, 0.0);
    assert!(close(nav.route_completion(), 149.0 / 150.0, 1e-9));
    assert!(nav.arrived(&map, Vec2::new(149.0, 0.0)));
    // Window: L-5 < s < L+5 and (0.5-n)w <= d <= 0.5w (any lane of the last road).
    assert!(nav.arrived(&map, Vec2::new(146.0, 7.0))); // lane 0, d = -7
    assert!(!nav.arrived(&map, Vec2::new(149.0, 9.0))); // d = -9 < -8.75
    assert!(!nav.arrived(&map, Vec2::new(149.0, -2.0))); // d = 2 > 1.75
    assert!(nav.arrived(&map, Vec2::new(154.9, 0.0)) && !nav.arrived(&map, Vec2::new(155.0, 0.0)));
    assert!(!nav.arrived(&map, Vec2::new(145.0, 0.0)));
}

/// #roads-and-route + #navigation on generated maps: driving the route's rightmost lanes visits
/// every road, completes ≈ 1 and arrives; no panics on bad input.
#[test]
fn generated_routes_complete() {
    for seed in [0u64, 3, 1000, 1001, 1002, 1005, 1014] {
        let map = generate(seed, &MapConfig::default()).unwrap();
        let spawn = rightmost(&map, 0);
        let mut nav = Navigation::new(&map, spawn.position(5.0, 0.0), spawn.heading_at(5.0));
        let k = map.route.roads.len();
        assert!(close(nav.total_length(), map.route.length, 1e-9));
        let mut s0 = 6.0;
        for i in 0..k {
            let lane = rightmost(&map, i);
            let end = if i + 1 == k { lane.length - 1.0 } else { lane.length };
            drive(&mut nav, &map, &lane, s0, end, 0.0);
            s0 = 1.0;
            let want = if i + 1 == k { [i, i] } else { [i, i + 1] };
            if i > 0 {
                assert_eq!(nav.target_checkpoints(), want, "seed {seed} road {i}/{k} {}", map.block_string());
            }
            assert!(nav.on_lane());
        }
        let rc = nav.route_completion();
        assert!((0.97..=1.02).contains(&rc), "seed {seed}: completion {rc}");
        let last = rightmost(&map, k - 1);
        assert!(nav.arrived(&map, last.position(last.length - 1.0, 0.0)), "seed {seed}");
        for v in nav.navi_obs() {
            assert!((0.0..=1.0).contains(v));
        }
        // Bad input never panics and keeps values in [0, 1].
        nav.update(&map, Vec2::new(f64::NAN, 1.0), f64::INFINITY);
        nav.update(&map, Vec2::new(1e9, -1e9), 0.0);
        let o = nav.ego_road_obs(&map, Vec2::new(f64::NAN, 0.0), 0.0);
        for x in [o.left, o.right, o.heading_diff, o.lane_offset].into_iter().chain(nav.navi_obs().iter().copied()) {
            assert!((0.0..=1.0).contains(&x), "seed {seed}: {x}");
        }
    }
}
