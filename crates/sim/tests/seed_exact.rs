//! Issue 16 §3: with seed-exact draws a seed gives real MetaDrive 0.4.3's scenario, checked
//! against `fixtures/metadrive_seed_exact.json` (`python/fixtures/seed_exact_fixtures.py`, which
//! documents the description hashed per seed) in six configurations: seeds 0–999 of the
//! default config, Tut-Hard 1000–1019, Tut-Test 1000–1049, `map=5`, `traffic_density=0.3`
//! and `random_lane_width=True` (seeds 0–99 each), and beyond the list
//! `random_lane_num` (with `random_lane_width`), a block-string map, respawn and hybrid
//! traffic, and inverse traffic (`need_inverse_traffic`, density 0.3) (seeds 0–49 each); and for §5 static objects: `accident_prob=0.8` (seeds 0–99),
//! 1.0 with random lane counts and widths and density 0.3, and 0.5 with hybrid traffic
//! (seeds 0–49 each), where each object's kind, lane and position must be MetaDrive's too.
//!
//! Per seed: the same block string, lane count, road and lane counts, ego spawn lane, ego and
//! traffic forces, destination, traffic count, lanes, longitudes and classes (exactly, through
//! the hash); the route length and lane width within 1e-6 m; the ego's pose within 1e-4 m /
//! rad; and the sums of the traffic positions within 1e-4 m per car. MetaDrive's positions
//! pass through Bullet's float32 transforms, hence 1e-4 m and not 1e-6 m.

use crest_sim::objects::ObjectKind;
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
    /// Only where objects were placed.
    #[serde(default)]
    objects: Option<(usize, f64, f64)>,
}

#[derive(Deserialize)]
struct Full {
    seed: u64,
    description: String,
    traffic: Vec<[f64; 3]>,
    #[serde(default)]
    objects: Vec<[f64; 3]>,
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
            "accident_prob" => w.objects.accident_prob = value.parse().unwrap(),
            "need_inverse_traffic" => w.traffic.need_inverse_traffic = value.parse().unwrap(),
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
    if !w.objects().is_empty() {
        let objects: Vec<String> = w
            .objects()
            .all()
            .iter()
            .map(|o| {
                let kind = match o.kind {
                    ObjectKind::Cone => "Cone".to_string(),
                    ObjectKind::Warning => "Warning".to_string(),
                    ObjectKind::Barrier => "Barrier".to_string(),
                    ObjectKind::BrokenDown(class, p) => format!("BrokenDown:{}:{}", class.key(), forces(&p)),
                };
                format!("{kind}@{}", lane_key(net, o.lane))
            })
            .collect();
        parts.push(format!("objects={}", objects.join("|")));
    }
    parts.join(";")
}

/// Whether the poses `(x, y, heading)` are within 1e-4 m / rad of the fixture's.
fn same_pose(p: crest_sim::geom::Vec2, h: f64, want: &[f64; 3]) -> bool {
    let dh = (h - want[2] + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    (p.x - want[0]).abs() < 1e-4 && (p.y - want[1]).abs() < 1e-4 && dh.abs() < 1e-4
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
            "hybrid",
            "inverse-traffic",
            "accident",
            "accident-lanes",
            "accident-hybrid"
        ]
    );
    let mut report = Vec::new();
    // Objects seen per kind (cone, warning, barrier, broken-down car) and per block type
    // (S, C, r, R), so that the fixture is known to cover every scene.
    let (mut kinds, mut blocks) = ([0usize; 4], [0usize; 4]);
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
                    assert!(same_pose(p, h, want), "{} seed {}: car at {p:?} {h} vs {want:?}", c.name, s.seed);
                }
                let objects = w.objects().all();
                assert_eq!(objects.len(), f.objects.len(), "{} seed {}: objects", c.name, s.seed);
                for (o, want) in objects.iter().zip(&f.objects) {
                    assert!(same_pose(o.position, o.heading, want), "{} seed {}: object {o:?} vs {want:?}", c.name, s.seed);
                }
            }
            let map = w.map();
            let ego = w.ego();
            let (n, sx, sy) =
                w.traffic().all_cars().iter().fold((0, 0.0, 0.0), |(n, x, y), c| (n + 1, x + c.position().x, y + c.position().y));
            let objects = w.objects().all();
            for o in objects {
                kinds[match o.kind {
                    ObjectKind::Cone => 0,
                    ObjectKind::Warning => 1,
                    ObjectKind::Barrier => 2,
                    ObjectKind::BrokenDown(..) => 3,
                }] += 1;
                let block = w.network().road(w.network().lane_road(o.lane)).block as usize;
                if let Some(k) = "SCrR".find(w.map().block_string().as_bytes()[block] as char) {
                    blocks[k] += 1;
                }
            }
            let (on, ox, oy) = objects.iter().fold((0, 0.0, 0.0), |(n, x, y), o| (n + 1, x + o.position.x, y + o.position.y));
            let same_objects = match s.objects {
                None => on == 0,
                Some((n, x, y)) => on == n && (ox - x).abs() < 1e-4 * n as f64 && (oy - y).abs() < 1e-4 * n as f64,
            };
            let ok = fnv1a64(&text) == s.hash
                && same_objects
                && (map.route.length - s.route_length).abs() < 1e-6
                && (map.lane_width - s.lane_width).abs() < 1e-6
                && same_pose(ego.position(), ego.heading(), &s.ego)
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
    eprintln!("objects per kind (cone, warning, barrier, car) {kinds:?}, per block (S, C, r, R) {blocks:?}");
    assert!(kinds.iter().chain(&blocks).all(|&n| n > 0), "the fixture covers every object kind and block");
    assert!(report.is_empty(), "scenarios differ from MetaDrive's:\n{}", report.join("\n"));
}

#[derive(Deserialize)]
struct RespawnSeed {
    seed: u64,
    /// (step, lane "from,to,index", longitude [m], class key), in MetaDrive's respawn order.
    respawns: Vec<(usize, String, f64, String)>,
}

/// The clone's respawns in a respawn-mode scenario (density 0.3, the ego braking at its spawn):
/// per step, the cars put back on a respawn lane, in the order they drew.
fn clone_respawns(seed: u64, steps: usize) -> Vec<(usize, String, f64, String)> {
    let cfg = WorldConfig {
        map: crest_sim::road::MapConfig { seed_exact: true, ..Default::default() },
        traffic: crest_sim::traffic::TrafficConfig { density: 0.3, mode: TrafficMode::Respawn, ..Default::default() },
        ..WorldConfig::default()
    };
    let mut w = World::new(seed, &cfg).unwrap();
    let mut out = Vec::new();
    let mut before: Vec<crest_sim::geom::Vec2> = w.traffic().all_cars().iter().map(|c| c.position()).collect();
    for step in 1..=steps {
        w.step([0.0, -1.0]);
        let net = w.network();
        let order = w.traffic().metadrive_order();
        let mut now = Vec::new();
        for (i, c) in w.traffic().all_cars().iter().enumerate() {
            if (c.position() - before[i]).norm() > 5.0 {
                let rank = order.iter().position(|&j| j == i).unwrap();
                now.push((rank, (step, lane_key(net, c.lane()), c.lane_coordinates().0, c.class().key().to_string())));
            }
            before[i] = c.position();
        }
        now.sort_by_key(|n| n.0);
        out.extend(now.into_iter().map(|n| n.1));
    }
    out
}

/// Respawns draw from the traffic stream as MetaDrive's do (`fixtures/metadrive_respawns.json`,
/// `python/fixtures/respawn_fixtures.py`: respawn traffic at density 0.3, seeds 0–9, 300 steps, the ego
/// braking): the k-th respawn's lane and longitude are MetaDrive's k-th, whichever car leaves
/// and whenever. Which car leaves when depends on the traffic's motion, which drifts from
/// MetaDrive's (`docs/fidelity.md`), so steps and classes are measured, not required.
#[test]
fn respawn_draws_follow_metadrives_traffic_stream() {
    let fx: Vec<RespawnSeed> = serde_json::from_str(include_str!("fixtures/metadrive_respawns.json")).unwrap();
    let (mut compared, mut same_step, mut early, mut same_class) = (0, 0, 0, 0);
    for s in &fx {
        let clone = clone_respawns(s.seed, 300);
        for (k, (want, got)) in s.respawns.iter().zip(&clone).enumerate() {
            assert_eq!(want.1, got.1, "seed {} respawn {k}: lane", s.seed);
            assert!((want.2 - got.2).abs() < 1e-6, "seed {} respawn {k}: longitude {} vs {}", s.seed, got.2, want.2);
            compared += 1;
            same_step += usize::from(want.0 == got.0);
            early += usize::from(got.0 < want.0);
            same_class += usize::from(want.3 == got.3);
        }
    }
    eprintln!("{compared} respawns compared: same lane and longitude all; same step {same_step}, earlier {early}, same class {same_class}");
    assert!(compared >= 30, "the fixture respawns: {compared}");
}
