//! Issue 16 §3: with seed-exact draws a seed gives real MetaDrive 0.4.3's scenario, checked
//! against `fixtures/metadrive_seed_exact.json` (`python/seed_exact_fixtures.py`, which
//! documents the description hashed per seed) in six configurations: seeds 0–999 of the
//! default config, Tut-Hard 1000–1019, Tut-Test 1000–1049, `map=5`, `traffic_density=0.3`
//! and `random_lane_width=True` (seeds 0–99 each), and beyond the list
//! `random_lane_num` (with `random_lane_width`), a block-string map, respawn and hybrid
//! traffic (seeds 0–49 each).
//!
//! Per seed: the same block string, lane count, road and lane counts, ego spawn lane, ego and
//! traffic forces, destination, traffic count, lanes, longitudes and classes (exactly, through
//! the hash); the route length and lane width within 1e-6 m; the ego's pose within 1e-4 m /
//! rad; and the sums of the traffic positions within 1e-4 m per car. MetaDrive's positions
//! pass through Bullet's float32 transforms, hence 1e-4 m and not 1e-6 m.

use crest_sim::road::{LaneId, MapSpec, RoadNetwork};
use crest_sim::traffic::TrafficMode;
use crest_sim::world::{World, WorldConfig};
use serde::Deserialize;

#[derive(Deserialize)]
struct Fixture {
    metadrive_version: String,
    configs: Vec<Config>,
}

#[derive(Deserialize)]
struct Config {
    name: String,
    overrides: Vec<(String, String)>,
    seeds: Vec<Seed>,
    full: Vec<Full>,
}

#[derive(Deserialize)]
struct Seed {
    seed: u64,
    hash: String,
    route_length: f64,
    lane_width: f64,
    ego: [f64; 3],
    traffic: (usize, f64, f64),
}

#[derive(Deserialize)]
struct Full {
    seed: u64,
    description: String,
    traffic: Vec<[f64; 3]>,
}

fn fixture() -> Fixture {
    serde_json::from_str(include_str!("fixtures/metadrive_seed_exact.json")).unwrap()
}

/// The world config of a fixture configuration: MetaDrive's defaults, seed-exact, plus its overrides.
fn world_config(c: &Config) -> WorldConfig {
    let mut w = WorldConfig::default();
    w.map.seed_exact = true;
    for (key, value) in &c.overrides {
        let text = value.trim_matches('"');
        match key.as_str() {
            "num_scenarios" => {}
            "map" => w.map.map = text.parse().map_or_else(|_| MapSpec::Sequence(text.to_string()), MapSpec::Blocks),
            "traffic_density" => w.traffic.density = value.parse().unwrap(),
            "random_lane_width" => w.map.random_lane_width = value.parse().unwrap(),
            "random_lane_num" => w.map.random_lane_num = value.parse().unwrap(),
            "traffic_mode" => {
                w.traffic.mode = match text {
                    "respawn" => TrafficMode::Respawn,
                    "hybrid" => TrafficMode::Hybrid,
                    _ => TrafficMode::Trigger,
                }
            }
            other => panic!("{}: override {other} has no world-config counterpart here", c.name),
        }
    }
    w
}

fn fnv1a64(text: &str) -> String {
    let h = text.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3));
    format!("{h:016x}")
}

fn lane_key(net: &RoadNetwork, lane: LaneId) -> String {
    let i = net.lane_index(lane);
    format!("{},{},{}", i.from, i.to, i.id)
}

fn forces(p: &crest_sim::vehicle::VehicleParams) -> String {
    format!("{:08x},{:08x}", (p.max_engine_force as f32).to_bits(), (p.max_brake_force as f32).to_bits())
}

/// The clone's description of a scenario, in the fixture's format.
fn describe(w: &World) -> String {
    let (map, net) = (w.map(), w.network());
    let mut parts = vec![
        format!("blocks={}", map.block_string()),
        format!("lane_num={}", map.lane_num),
        format!("roads={}", net.roads().iter().filter(|r| !r.key.is_decoration()).count()),
        format!("lanes={}", net.roads().iter().filter(|r| !r.key.is_decoration()).map(|r| r.lane_count()).sum::<usize>()),
        format!("decorations={}", net.roads().iter().filter(|r| r.key.is_decoration()).count()),
        format!("ego={}", lane_key(net, w.spawn_lane())),
        format!("ego_forces={}", forces(w.ego().params())),
        format!("destination={}", map.destination.to),
    ];
    let cars: Vec<String> = w
        .traffic()
        .all_cars()
        .iter()
        .map(|c| {
            let long = c.lane_coordinates().0;
            assert_eq!(long, long.round(), "spawn longitudes are multiples of 10 m");
            format!("{}@{}:{}:{}", lane_key(net, c.lane()), long as i64, c.class().key(), forces(c.vehicle().params()))
        })
        .collect();
    parts.push(format!("traffic={}", cars.join("|")));
    parts.join(";")
}

#[test]
fn seed_exact_scenarios_are_metadrives_in_every_fixture_configuration() {
    let fx = fixture();
    assert_eq!(fx.metadrive_version, "0.4.3");
    let names: Vec<&str> = fx.configs.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "default",
            "tut-hard",
            "tut-test",
            "map-5",
            "traffic-density-0.3",
            "random-lane-width",
            "random-lane-num",
            "block-string",
            "respawn",
            "hybrid"
        ]
    );
    let mut report = Vec::new();
    for c in &fx.configs {
        let cfg = world_config(c);
        let mut same = 0;
        for s in &c.seeds {
            let w = World::new(s.seed, &cfg).unwrap_or_else(|e| panic!("{} seed {}: {e}", c.name, s.seed));
            let text = describe(&w);
            if let Some(f) = c.full.iter().find(|f| f.seed == s.seed) {
                assert_eq!(text, f.description, "{} seed {}: description", c.name, s.seed);
                let cars = w.traffic().all_cars();
                assert_eq!(cars.len(), f.traffic.len());
                for (car, want) in cars.iter().zip(&f.traffic) {
                    let (p, h) = (car.position(), car.heading());
                    let dh = (h - want[2] + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
                    assert!(
                        (p.x - want[0]).abs() < 1e-4 && (p.y - want[1]).abs() < 1e-4 && dh.abs() < 1e-4,
                        "{} seed {}: car at {p:?} {h} vs {want:?}",
                        c.name,
                        s.seed
                    );
                }
            }
            let map = w.map();
            let ego = w.ego();
            let (n, sx, sy) =
                w.traffic().all_cars().iter().fold((0, 0.0, 0.0), |(n, x, y), c| (n + 1, x + c.position().x, y + c.position().y));
            let dh = (ego.heading() - s.ego[2] + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
            let ok = fnv1a64(&text) == s.hash
                && (map.route.length - s.route_length).abs() < 1e-6
                && (map.lane_width - s.lane_width).abs() < 1e-6
                && (ego.position().x - s.ego[0]).abs() < 1e-4
                && (ego.position().y - s.ego[1]).abs() < 1e-4
                && dh.abs() < 1e-4
                && n == s.traffic.0
                && (sx - s.traffic.1).abs() < 1e-4 * n.max(1) as f64
                && (sy - s.traffic.2).abs() < 1e-4 * n.max(1) as f64;
            if ok {
                same += 1;
            } else if report.len() < 40 {
                report.push(format!(
                    "{} seed {}: {text} | route {} vs {} | ego {:?} vs {:?} | traffic ({n}, {sx}, {sy}) vs {:?}",
                    c.name,
                    s.seed,
                    map.route.length,
                    s.route_length,
                    (ego.position(), ego.heading()),
                    s.ego,
                    s.traffic
                ));
            }
        }
        eprintln!("{}: {same}/{} seeds are MetaDrive's", c.name, c.seeds.len());
        if same < c.seeds.len() {
            report.push(format!("{}: {same}/{}", c.name, c.seeds.len()));
        }
    }
    assert!(report.is_empty(), "scenarios differ from MetaDrive's:\n{}", report.join("\n"));
}
