//! Micro benchmark of the sensors and the navigation update.
//!
//! `cargo run --release -p crest-sim --example bench_sensors`

use crest_sim::geom::{Obb, Vec2};
use crest_sim::navigation::Navigation;
use crest_sim::road::{MapConfig, generate};
use crest_sim::sensors::{Lidar, LidarConfig, RoadLines, SideDetector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::time::Instant;

fn time_us(iters: usize, mut f: impl FnMut(usize)) -> f64 {
    for i in 0..iters / 10 {
        f(i);
    }
    let t = Instant::now();
    for i in 0..iters {
        f(i);
    }
    t.elapsed().as_secs_f64() * 1e6 / iters as f64
}

fn main() {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    // 64 scenes of 20 car-sized boxes within 60 m of the ego (about half in lidar range).
    let scenes: Vec<(Vec2, f64, Vec<Obb>)> = (0..64)
        .map(|_| {
            let h = rng.random_range(-3.1..3.1);
            let boxes = (0..20)
                .map(|_| {
                    let c = Vec2::new(rng.random_range(-60.0..60.0), rng.random_range(-60.0..60.0));
                    Obb::new(c, rng.random_range(-3.1..3.1), 4.5, 1.9)
                })
                .collect();
            (Vec2::new(0.0, 0.0), h, boxes)
        })
        .collect();
    let lidar = Lidar::new(LidarConfig::default());
    let mut out = [0f32; 240];
    let us = time_us(200_000, |i| {
        let (o, h, b) = &scenes[i % scenes.len()];
        lidar.scan(*o, *h, b, &mut out);
        black_box(&out);
    });
    println!("lidar scan, 240 rays, 20 boxes: {us:.3} us");
    let near: Vec<Vec<Obb>> = scenes.iter().map(|(_, _, b)| b.iter().map(|x| Obb { center: x.center * 0.4, ..*x }).collect()).collect();
    let us = time_us(200_000, |i| {
        let (o, h, _) = &scenes[i % scenes.len()];
        lidar.scan(*o, *h, &near[i % near.len()], &mut out);
        black_box(&out);
    });
    println!("lidar scan, 240 rays, 20 boxes all within 35 m: {us:.3} us");

    // Navigation along the route of a default map, 1 m steps.
    let map = generate(1000, &MapConfig::default()).expect("map");
    let mut poses = Vec::new();
    for &r in &map.route.roads {
        let lanes = map.network.road_lanes(r);
        let l = lanes[lanes.len() - 1];
        let mut s = 0.0;
        while s <= l.length {
            poses.push((l.position(s, 0.3), l.heading_at(s)));
            s += 1.0;
        }
    }
    let (p0, h0) = poses[5];
    let mut nav = Navigation::new(&map, p0, h0);
    let mut k = 0usize;
    let us = time_us(200_000, |_| {
        k += 1;
        if k == poses.len() {
            k = 5;
            nav = Navigation::new(&map, p0, h0);
        }
        let (p, h) = poses[k];
        nav.update(&map, p, h);
        black_box(nav.navi_obs());
        black_box(nav.ego_road_obs(&map, p, h));
    });
    println!("navigation update + obs ({} poses, {} blocks): {us:.3} us", poses.len(), map.block_string());

    let lines = RoadLines::new(&map.network);
    let mut side = SideDetector::new(120, 50.0);
    let mut sout = [0f32; 120];
    let us = time_us(20_000, |i| {
        let (p, h) = poses[i % poses.len()];
        side.scan(&lines, p, h, &mut sout);
        black_box(&sout);
    });
    println!("side detector, 120 rays, 50 m ({} primitives): {us:.3} us", lines.len());
}
