//! Lidar (#lidar, obs idx 19–258) and side / lane-line detectors (#side-and-lane-line-detectors)
//! on hand-built scenes. The `#…` references in this file are sections of docs/metadrive-task.md.

use crest_sim::geom::{Obb, Vec2};
use crest_sim::road::{Lane, LineType, MapConfig, Node, RoadKey, RoadNetwork, generate};
use crest_sim::sensors::lidar::add_noise;
use crest_sim::sensors::{LaneLineDetector, Lidar, LidarConfig, RoadLines, SideDetector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::{FRAC_PI_2, PI, TAU};

fn close(a: f32, b: f64, tol: f64) -> bool {
    (a as f64 - b).abs() <= tol
}

/// #lidar: index 0 straight ahead, counter-clockwise, 1.5° apart, value = distance / 50.
#[test]
fn lidar_order_and_normalisation() {
    let lidar = Lidar::new(LidarConfig::default());
    assert_eq!(lidar.num_lasers(), 240);
    let mut out = [0f32; 240];
    // A 4 × 2 m box whose rear face is 10 m straight ahead.
    let ahead = Obb::new(Vec2::new(12.0, 0.0), 0.0, 4.0, 2.0);
    lidar.scan(Vec2::new(0.0, 0.0), 0.0, &[ahead], &mut out);
    assert!(close(out[0], 0.2, 1e-6), "{}", out[0]);
    // Ray i at 1.5 i degrees hits the face x = 10 at 10 / cos while |y| <= 1.
    for i in [1usize, 2, 3, 4, 5] {
        let a = (1.5 * i as f64).to_radians();
        if 10.0 * a.tan() <= 1.0 {
            assert!(close(out[i], 10.0 / a.cos() / 50.0, 1e-5), "ray {i}");
            assert!(close(out[240 - i], 10.0 / a.cos() / 50.0, 1e-5), "ray -{i}");
        } else {
            assert_eq!(out[i], 1.0, "ray {i}");
        }
    }
    assert!(out[60..180].iter().all(|&v| v == 1.0));
    // Left (90° CCW) is index 60, right index 180, behind index 120.
    for (idx, center) in [(60usize, Vec2::new(0.0, 11.0)), (180, Vec2::new(0.0, -11.0)), (120, Vec2::new(-11.0, 0.0))] {
        let b = Obb::new(center, FRAC_PI_2 * (idx == 120) as u8 as f64, 4.0, 2.0);
        lidar.scan(Vec2::new(0.0, 0.0), 0.0, &[b], &mut out);
        assert!(close(out[idx], 0.2, 1e-6), "idx {idx}: {}", out[idx]);
        assert_eq!(out[0], 1.0);
    }
    // Bearing +7.5° at 20 m: ray 5 ([measured] a car at +7.2..8.3° is seen at 4–6).
    let b = Obb::new(Vec2::from_heading(7.5f64.to_radians()) * 20.0, 0.0, 0.5, 0.5);
    lidar.scan(Vec2::new(0.0, 0.0), 0.0, &[b], &mut out);
    let hit: Vec<usize> = (0..240).filter(|&i| out[i] < 1.0).collect();
    assert_eq!(hit, vec![5]);
    // The scan follows the ego's pose: heading +90° sees the +y box on ray 0.
    let b = Obb::new(Vec2::new(100.0, 112.0), 0.0, 2.0, 4.0);
    lidar.scan(Vec2::new(100.0, 100.0), FRAC_PI_2, &[b], &mut out);
    assert!(close(out[0], 0.2, 1e-6));
    // Out of range, empty scene, start inside a box.
    lidar.scan(Vec2::new(0.0, 0.0), 0.0, &[Obb::new(Vec2::new(52.1, 0.0), 0.0, 4.0, 2.0)], &mut out);
    assert!(out.iter().all(|&v| v == 1.0));
    lidar.scan(Vec2::new(0.0, 0.0), 0.0, &[Obb::new(Vec2::new(51.9, 0.0), 0.0, 4.0, 2.0)], &mut out);
    assert!(close(out[0], 49.9 / 50.0, 1e-6));
    lidar.scan(Vec2::new(0.0, 0.0), 0.0, &[Obb::new(Vec2::new(0.5, 0.0), 0.3, 4.0, 2.0)], &mut out);
    assert!(out.iter().all(|&v| v == 0.0));
    // The nearest of overlapping boxes wins.
    let near = Obb::new(Vec2::new(8.0, 0.0), 0.0, 2.0, 2.0);
    lidar.scan(Vec2::new(0.0, 0.0), 0.0, &[ahead, near], &mut out);
    assert!(close(out[0], 7.0 / 50.0, 1e-6));
}

/// Scans 200 random poses per lidar config against the boxes and cylinders `scene` draws
/// (after the pose) and checks every ray against brute force: `Obb::ray_hit` for boxes, the
/// ray–circle equation for cylinders.
fn check_random_scans(seed: u64, mut scene: impl FnMut(&mut ChaCha8Rng) -> (Vec<Obb>, Vec<(Vec2, f64)>)) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for cfg in [LidarConfig::default(), LidarConfig { num_lasers: 72, distance: 30.0, start_phase_offset: 0.3 }] {
        let lidar = Lidar::new(cfg);
        let n = cfg.num_lasers;
        let mut out = vec![0f32; n];
        for _ in 0..200 {
            let origin = Vec2::new(rng.random_range(-20.0..20.0), rng.random_range(-20.0..20.0));
            let heading = rng.random_range(-PI..PI);
            let (boxes, circles) = scene(&mut rng);
            lidar.scan(origin, heading, &boxes, &mut out);
            lidar.add_circles(origin, heading, &circles, &mut out);
            for (i, &v) in out.iter().enumerate() {
                let dir = Vec2::from_heading(heading + cfg.start_phase_offset + i as f64 * TAU / n as f64);
                let hit_circle = |&(c, r): &(Vec2, f64)| -> Option<f64> {
                    // |o + t d - c| = r, smallest t >= 0 (0 inside).
                    let p = origin - c;
                    if p.norm() <= r {
                        return Some(0.0);
                    }
                    let (b, k) = (p.dot(dir), p.dot(p) - r * r);
                    let disc = b * b - k;
                    (disc >= 0.0 && -b - disc.sqrt() >= 0.0).then(|| -b - disc.sqrt())
                };
                let t = boxes
                    .iter()
                    .filter_map(|b| b.ray_hit(origin, dir, cfg.distance))
                    .chain(circles.iter().filter_map(hit_circle))
                    .fold(cfg.distance, f64::min);
                assert!(close(v, t / cfg.distance, 1e-6), "ray {i}: {v} vs {}", t / cfg.distance);
            }
        }
    }
}

/// Brute force over every ray with `Obb::ray_hit` agrees with the pruned scan.
#[test]
fn lidar_matches_brute_force() {
    check_random_scans(7, |rng| {
        let boxes = (0..20)
            .map(|_| {
                let c = Vec2::new(rng.random_range(-70.0..70.0), rng.random_range(-70.0..70.0));
                Obb::new(c, rng.random_range(-PI..PI), rng.random_range(0.5..12.0), rng.random_range(0.5..3.0))
            })
            .collect();
        (boxes, Vec::new())
    });
}

/// Cylinders (traffic cones, tripods): `add_circles` agrees with a brute-force ray–circle
/// intersection on every ray, keeps the nearer of a box and a circle, and reads 0 from inside.
#[test]
fn lidar_circles_match_brute_force() {
    check_random_scans(11, |rng| {
        let boxes = vec![Obb::new(Vec2::new(rng.random_range(-40.0..40.0), rng.random_range(-40.0..40.0)), 0.3, 4.0, 2.0)];
        let circles = (0..30)
            .map(|_| (Vec2::new(rng.random_range(-60.0..60.0), rng.random_range(-60.0..60.0)), rng.random_range(0.1..1.5)))
            .collect();
        (boxes, circles)
    });
    let lidar = Lidar::new(LidarConfig::default());
    let mut out = [0f32; 240];
    lidar.scan(Vec2::new(0.0, 0.0), 0.0, &[], &mut out);
    lidar.add_circles(Vec2::new(0.0, 0.0), 0.0, &[(Vec2::new(0.1, 0.0), 0.5)], &mut out);
    assert!(out.iter().all(|&v| v == 0.0), "inside a cylinder every ray reads 0");
}

/// Short output buffers, zero rays, NaN poses and noise never panic; noise stays in [0, 1].
#[test]
fn lidar_bad_input_and_noise() {
    let lidar = Lidar::new(LidarConfig::default());
    let b = [Obb::new(Vec2::new(12.0, 0.0), 0.0, 4.0, 2.0)];
    let mut short = [0f32; 10];
    lidar.scan(Vec2::new(0.0, 0.0), 0.0, &b, &mut short);
    assert!(close(short[0], 0.2, 1e-6));
    let mut out = [0.5f32; 240];
    lidar.scan(Vec2::new(f64::NAN, 0.0), 0.0, &b, &mut out);
    assert!(out.iter().all(|&v| v == 1.0));
    Lidar::new(LidarConfig { num_lasers: 0, ..Default::default() }).scan(Vec2::new(0.0, 0.0), 0.0, &b, &mut out);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    lidar.scan(Vec2::new(0.0, 0.0), 0.0, &b, &mut out);
    add_noise(&mut out, 0.1, 0.2, &mut rng);
    assert!(out.iter().all(|v| (0.0..=1.0).contains(v)));
    assert!(out.iter().filter(|&&v| v == 0.0).count() > 20);
}

/// One 3-lane road along +x from 0 to 30 m, rightmost lane centred on y = 0, PG lines.
fn road() -> RoadNetwork {
    let w = 3.5;
    let basic = Lane::straight(Vec2::new(0.0, 0.0), Vec2::new(30.0, 0.0), w);
    let lanes: Vec<Lane> = (0..3)
        .map(|k| {
            let left = if k == 0 { LineType::SolidYellow } else { LineType::BrokenWhite };
            let right = if k == 2 { LineType::Side } else { LineType::BrokenWhite };
            basic.offset(-((2 - k) as f64) * w).with_lines(left, right)
        })
        .collect();
    RoadNetwork::from_roads([(RoadKey::new(Node::first(0), Node::first(1)), 0, lanes.as_slice())])
}

/// #side-and-lane-line-detectors side detector: ray 0 left (heading + 90°) hits the yellow centre
/// line's near face, the opposite ray the road edge; broken lines are invisible to it.
#[test]
fn side_detector_sees_solid_lines_not_broken_ones() {
    let lines = RoadLines::new(&road());
    let mut det = SideDetector::new(2, 50.0);
    assert!(det.available() && !SideDetector::new(0, 50.0).available());
    let mut out = [0f32; 2];
    det.scan(&lines, Vec2::new(10.0, 0.0), 0.0, &mut out);
    assert!(close(out[0], (8.75 - 0.0375) / 50.0, 1e-6), "{out:?}");
    assert!(close(out[1], (1.75 - 0.0375) / 50.0, 1e-6), "{out:?}");
    // Off the road beyond the edge, the right ray sees the sidewalk's inner face first
    // from the road side, and the left ray the edge line from outside.
    det.scan(&lines, Vec2::new(10.0, -1.9), 0.0, &mut out);
    assert!(close(out[1], (0.05) / 50.0, 1e-6), "{out:?}");
    // Heading along -y: ray 0 points +x, past the road end: no hit.
    det.scan(&lines, Vec2::new(10.0, 0.0), -FRAC_PI_2, &mut out);
    assert_eq!(out[0], 1.0);
    // 4 rays: left, behind, right, ahead.
    let mut det = SideDetector::new(4, 50.0);
    let mut out4 = [0f32; 4];
    det.scan(&lines, Vec2::new(10.0, 0.0), 0.0, &mut out4);
    assert!(close(out4[0], (8.75 - 0.0375) / 50.0, 1e-6) && close(out4[2], (1.75 - 0.0375) / 50.0, 1e-6));
    assert_eq!((out4[1], out4[3]), (1.0, 1.0));
}

/// #side-and-lane-line-detectors lane-line detector: also sees broken-line dashes (1.5 m
/// every 3 m).
#[test]
fn lane_line_detector_sees_broken_dashes() {
    let lines = RoadLines::new(&road());
    let mut det = LaneLineDetector::new(2, 20.0);
    let mut out = [0f32; 2];
    // x = 0.75 is on a dash: the left ray stops at the broken line at y = 1.75.
    det.scan(&lines, Vec2::new(0.75, 0.0), 0.0, &mut out);
    assert!(close(out[0], (1.75 - 0.0375) / 20.0, 1e-6), "{out:?}");
    assert!(close(out[1], (1.75 - 0.0375) / 20.0, 1e-6));
    // x = 2.25 is in a gap of both broken lines: the ray reaches the centre line.
    det.scan(&lines, Vec2::new(2.25, 0.0), 0.0, &mut out);
    assert!(close(out[0], (8.75 - 0.0375) / 20.0, 1e-6), "{out:?}");
    // The side detector ignores the dash.
    let mut side = SideDetector::new(2, 20.0);
    side.scan(&lines, Vec2::new(0.75, 0.0), 0.0, &mut out);
    assert!(close(out[0], (8.75 - 0.0375) / 20.0, 1e-6));
}

/// Detectors on generated maps (arcs, junctions) stay in [0, 1] and see the road edges.
#[test]
fn detectors_on_generated_maps_stay_in_range() {
    for seed in [0u64, 1000, 1005] {
        let map = generate(seed, &MapConfig::default()).unwrap();
        let lines = RoadLines::new(&map.network);
        assert!(!lines.is_empty());
        let mut side = SideDetector::new(120, 50.0);
        let mut lane = LaneLineDetector::new(120, 20.0);
        let mut out = vec![0f32; 120];
        for &r in &map.route.roads {
            let lanes = map.network.road_lanes(r);
            let l = lanes[lanes.len() - 1];
            let p = l.position(l.length / 2.0, 0.0);
            side.scan(&lines, p, l.heading_at(l.length / 2.0), &mut out);
            assert!(out.iter().all(|v| (0.0..=1.0).contains(v)));
            // With a road edge, some ray hits it within 2 m (the edge is at w/2).
            if l.lines[1] == LineType::Side {
                assert!(out.iter().any(|&v| v < 0.04), "seed {seed}: {out:?}");
            }
            lane.scan(&lines, p, l.heading_at(l.length / 2.0), &mut out);
            assert!(out.iter().all(|v| (0.0..=1.0).contains(v)));
        }
    }
}
