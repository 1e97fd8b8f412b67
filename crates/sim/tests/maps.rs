//! Map generation: determinism, block strings, snapshots, geometry invariants and
//! statistics against MetaDrive 0.4.3.

use crest_sim::geom::Vec2;
use crest_sim::road::{LaneId, MapConfig, MapError, MapSpec, Node, RoadKey, generate};

/// MetaDrive 0.4.3, Tut-Hard seeds 1000-1019: (block string, route length [m])
/// (docs/metadrive-task.md#env-ids), shared with the CLI's `maps` test.
fn metadrive_hard() -> Vec<(&'static str, f64)> {
    include_str!("fixtures/metadrive_tut_hard_1000_1019.csv")
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("blocks"))
        .map(|l| l.split_once(',').map(|(b, r)| (b, r.parse().unwrap())).unwrap())
        .collect()
}

fn hard() -> MapConfig {
    MapConfig::default()
}

#[test]
fn deterministic_per_seed() {
    for seed in [0u64, 7, 1003] {
        let a = generate(seed, &hard()).unwrap();
        let b = generate(seed, &hard()).unwrap();
        assert_eq!(a.block_string(), b.block_string());
        assert_eq!(a.network.lanes(), b.network.lanes());
        assert_eq!(a.route, b.route);
        assert_eq!(a.destination, b.destination);
    }
    let strings: std::collections::HashSet<String> = (1000..1020).map(|s| generate(s, &hard()).unwrap().block_string()).collect();
    assert!(strings.len() >= 10, "maps barely depend on the seed: {strings:?}");
}

/// Regression snapshot of this generator (not MetaDrive's RNG stream):
/// (seed, blocks, roads, lanes, route length [m]).
#[test]
fn snapshots() {
    let expect: [(u64, &str, usize, usize, f64); 5] = [
        (1000, "IOOC", 52, 156, 581.4),
        (1001, "IXSC", 28, 84, 342.4),
        (1002, "IrSS", 20, 48, 309.0),
        (1005, "IrCO", 42, 114, 454.8),
        (1014, "ICCC", 16, 48, 509.6),
    ];
    for (seed, blocks, roads, lanes, len) in expect {
        let m = generate(seed, &hard()).unwrap();
        let got = (m.block_string(), m.network.roads().len(), m.network.lanes().len());
        assert_eq!(got, (blocks.to_string(), roads, lanes), "seed {seed}");
        assert!((m.route.length - len).abs() < 0.05, "seed {seed}: {}", m.route.length);
    }
}

#[test]
fn block_sequences() {
    for seq in ["S", "C", "r", "R", "X", "T", "O", "SCX", "CrRTO", "XXX", "OO"] {
        let cfg = MapConfig { map: MapSpec::Sequence(seq.into()), ..hard() };
        for seed in 0..5 {
            let m = generate(seed, &cfg).unwrap();
            assert_eq!(m.block_string(), format!("I{seq}"));
        }
    }
    let cfg = MapConfig { map: MapSpec::Sequence("SQ".into()), ..hard() };
    assert_eq!(generate(0, &cfg).unwrap_err(), MapError::UnknownBlock('Q'));
    let cfg = MapConfig { map: MapSpec::Sequence("SY".into()), ..hard() };
    assert_eq!(generate(0, &cfg).unwrap_err(), MapError::UnsupportedBlock('Y', "Split"));
    let cfg = MapConfig { lane_num: 0, ..hard() };
    assert!(matches!(generate(0, &cfg), Err(MapError::BadConfig(_))));
}

#[test]
fn easy_map_route() {
    // Tut-Easy: first block + one straight; MetaDrive's seed 1000 gives 50 + 59.85 m.
    let cfg = MapConfig { map: MapSpec::Sequence("S".into()), ..hard() };
    for seed in 0..20 {
        let m = generate(seed, &cfg).unwrap();
        assert!((90.0..=130.0).contains(&m.route.length));
        assert_eq!(m.route.nodes.len(), 4);
    }
}

#[test]
fn random_lane_width_and_num() {
    let cfg = MapConfig { random_lane_width: true, random_lane_num: true, ..hard() };
    let mut nums = std::collections::HashSet::new();
    for seed in 0..30 {
        let m = generate(seed, &cfg).unwrap();
        assert!((3.0..4.5).contains(&m.lane_width));
        assert!((2..=3).contains(&m.lane_num));
        nums.insert(m.lane_num);
        let spawn = m.network.road_lanes(m.spawn_road());
        assert_eq!(spawn.len(), m.lane_num);
        assert!((spawn[0].width - m.lane_width).abs() < 1e-12);
    }
    assert_eq!(nums.len(), 2);
}

#[test]
fn map_invariants() {
    for blocks in [3usize, 8] {
        let cfg = MapConfig { map: MapSpec::Blocks(blocks), ..hard() };
        for seed in 0..40 {
            let m = generate(seed, &cfg).unwrap();
            let net = &m.network;
            assert_eq!(m.blocks.len(), blocks + 1);
            // Spawn road: lane i centred at y = (n-1-i) * w, from x = 0.
            for (i, l) in net.road_lanes(m.spawn_road()).iter().enumerate() {
                let p = l.start();
                assert!(p.x.abs() < 1e-9 && (p.y - (m.lane_num - 1 - i) as f64 * m.lane_width).abs() < 1e-9);
            }
            // Destination: a socket of the last block; route from ">" to its end.
            assert!(m.blocks.last().unwrap().sockets.iter().any(|s| s.positive == m.destination));
            assert_eq!(m.route.nodes[0], Node::first(0));
            assert_eq!(*m.route.nodes.last().unwrap(), m.destination.to);
            // Route roads connect: lane 0 of each road starts where the previous one ends.
            for w in m.route.roads.windows(2) {
                let a = net.road_lanes(w[0])[0].end();
                let b = net.road_lanes(w[1])[0].start();
                assert!((a - b).norm() < 1e-6, "seed {seed}: gap {}", (a - b).norm());
            }
            // Roads with a solid yellow centre line are two-way (except the one-way ring
            // arcs of roundabouts, whose inner edge is painted yellow as in MetaDrive).
            for r in net.roads() {
                let lanes = net.road_lanes(net.road_id(r.key).unwrap());
                let (a, b) = (r.key.from, r.key.to);
                let ring = a.kind == b'O' && b.kind == b'O' && a.block == b.block && !(a.road == 2 && b.road == 3);
                if lanes[0].lines[0] == crest_sim::road::LineType::SolidYellow && !ring {
                    assert!(net.road_id(r.key.neg()).is_some(), "no mirror for {}", r.key);
                }
            }
            // Local coordinates round-trip on every lane; points on the centre line are on road.
            for (i, l) in net.lanes().iter().enumerate() {
                for k in 0..=4 {
                    let s = l.length * k as f64 / 4.0;
                    let p = l.position(s, 0.7);
                    let (s2, r2) = l.local_coordinates(p);
                    assert!((s - s2).abs() < 1e-6 && (r2 - 0.7).abs() < 1e-6);
                    if (1..4).contains(&k) && l.width_at(s) > 2.0 {
                        let mid = l.position(s, 0.0);
                        assert!(net.on_road(mid));
                        let (id, d) = net.closest_lane(mid).unwrap();
                        assert!(d < 1e-6, "lane {i}: closest {id:?} at {d}");
                    }
                }
            }
        }
    }
}

#[test]
fn spatial_queries_match_brute_force() {
    for seed in [1000u64, 1008, 1017] {
        let m = generate(seed, &hard()).unwrap();
        let net = &m.network;
        let b = net.bounds().unwrap().expand(30.0);
        let mut on = 0;
        for i in 0..3000 {
            let t = i as f64 / 3000.0;
            let p = Vec2::new(b.min.x + (b.max.x - b.min.x) * t, b.min.y + (b.max.y - b.min.y) * ((t * 97.31).fract()));
            let (_, d) = net.closest_lane(p).unwrap();
            let brute = net.lanes().iter().map(|l| l.distance(p)).fold(f64::INFINITY, f64::min);
            assert!((d - brute).abs() < 1e-12);
            let mut got = Vec::new();
            net.for_each_lane_at(p, |id, _, _| got.push(id.0 as usize));
            let want: Vec<usize> = (0..net.lanes().len()).filter(|&k| net.lanes()[k].contains(p)).collect();
            assert_eq!(got, want);
            on += usize::from(!want.is_empty());
        }
        assert!(on > 30, "too few on-road samples: {on}");
    }
}

#[test]
fn spawn_lane_lookup() {
    let m = generate(1000, &hard()).unwrap();
    let net = &m.network;
    // Ego spawns 5 m into (">", ">>"), lateral 0, on the chosen lane.
    for k in 0..m.lane_num {
        let id = net.road(m.spawn_road()).lane_id(k);
        let p = net.lane(id).position(5.0, 0.0);
        let mut found: Vec<LaneId> = Vec::new();
        net.for_each_lane_at(p, |l, _, _| found.push(l));
        assert_eq!(found, vec![id]);
        assert_eq!(net.closest_lane(p).unwrap().0, id);
        let idx = net.lane_index(id);
        assert_eq!((idx.from, idx.to, idx.id), (Node::first(0), Node::first(1), k));
        assert!(net.road_id(RoadKey::new(idx.from, idx.to)).is_some());
    }
}

/// Route length statistics over the Tut-Hard scenarios (seeds 1000-1019, default config)
/// vs MetaDrive 0.4.3's measured values. The maps differ (different RNG), so only the
/// distribution is compared. Measured here: mean 378.3 m vs 373.9 m (+1.2 %); the test
/// asks for within 15 %.
#[test]
fn hard_route_length_statistics() {
    let mean_md = metadrive_hard().iter().map(|x| x.1).sum::<f64>() / 20.0;
    let lens: Vec<f64> = (1000..1020u64).map(|s| generate(s, &hard()).unwrap().route.length).collect();
    let mean = lens.iter().sum::<f64>() / 20.0;
    assert!((mean - mean_md).abs() / mean_md < 0.15, "mean {mean:.1} vs MetaDrive {mean_md:.1}");
    // Same ballpark per map: MetaDrive's range is 253.6 - 558.4 m.
    for l in &lens {
        assert!((150.0..800.0).contains(l), "{l}");
    }
    // Block-type mix over many seeds follows the V2 probabilities (C 0.3, X 0.15, T 0.15, ...).
    let mut c = 0usize;
    let mut total = 0usize;
    for s in 0..300u64 {
        let m = generate(s, &hard()).unwrap();
        c += m.block_string().chars().filter(|&ch| ch == 'C').count();
        total += 3;
    }
    let share = c as f64 / total as f64;
    assert!((0.25..0.37).contains(&share), "C share {share}");
}

#[derive(serde::Deserialize)]
struct BlockDist {
    metadrive_version: String,
    default_config: String,
    versions: std::collections::BTreeMap<String, BlockDistVersion>,
    sampled: BlockDistSampled,
}

#[derive(serde::Deserialize)]
struct BlockDistVersion {
    accepted: bool,
    #[serde(default)]
    blocks: Vec<(String, String, f64)>,
}

#[derive(serde::Deserialize)]
struct BlockDistSampled {
    seeds: usize,
    counts: std::collections::BTreeMap<String, usize>,
}

/// Issue 16 §5: MetaDrive 0.4.3's BIG cannot draw the `y`/`Y` bottleneck blocks under any
/// config (`fixtures/metadrive_block_dist.json`, `python/fixtures/block_dist_fixtures.py`): the only
/// distribution it accepts ("v2", `blocks_prob_dist.py`; "v1" raises) gives them, and every
/// other block the clone does not build, probability 0, and its 300 default maps place none.
/// The clone samples the same distribution, and names those blocks in its error when a block
/// string asks for one.
#[test]
fn bigs_block_distribution_is_metadrives_and_never_draws_the_unbuilt_blocks() {
    let fx: BlockDist = serde_json::from_str(include_str!("fixtures/metadrive_block_dist.json")).unwrap();
    assert_eq!((fx.metadrive_version.as_str(), fx.default_config.as_str()), ("0.4.3", "PGBlockDistConfig"));
    let accepted: Vec<&String> = fx.versions.iter().filter(|(_, v)| v.accepted).map(|(k, _)| k).collect();
    assert_eq!(accepted, ["v2"], "BIG has one distribution");
    let v2 = &fx.versions["v2"].blocks;
    let drawn: Vec<(char, f64)> = v2.iter().filter(|b| b.2 > 0.0).map(|(_, id, p)| (id.chars().next().unwrap(), *p)).collect();
    let clone: Vec<(char, f64)> = crest_sim::road::BlockType::V2_DISTRIBUTION.iter().map(|(b, p)| (b.id(), *p)).collect();
    assert_eq!(drawn, clone, "the clone samples MetaDrive's distribution, in its order");
    let zero: Vec<(char, &str)> =
        v2.iter().filter(|b| b.2 == 0.0).map(|(name, id, _)| (id.chars().next().unwrap(), name.as_str())).collect();
    let unbuilt: Vec<(char, &str)> = crest_sim::road::BlockType::METADRIVE_UNBUILT.iter().map(|&(c, n)| (c, n)).collect();
    assert_eq!(zero, unbuilt, "exactly the blocks of probability 0 are the ones the clone does not build");
    assert!(zero.iter().any(|z| z.0 == 'y') && zero.iter().any(|z| z.0 == 'Y'));
    // Sampled: only the drawn blocks, 3 per map.
    assert_eq!(fx.sampled.counts.values().sum::<usize>(), 3 * fx.sampled.seeds);
    assert!(fx.sampled.counts.keys().all(|id| drawn.iter().any(|d| id.starts_with(d.0))), "{:?}", fx.sampled.counts);
}
