//! tmp
use crest_sim::world::{World, WorldConfig};
#[test]
fn dump() {
    let mut w = WorldConfig::default();
    w.map.seed_exact = true;
    let w = World::new(137, &w).unwrap();
    let net = w.network();
    for bi in [2] {
        eprintln!(
            "block {bi}: {:?}",
            w.map()
                .intermediate_spawn_roads(bi, false)
                .iter()
                .map(|&r| (
                    net.road(r).key.to_string(),
                    (0..net.road(r).lane_count()).map(|k| net.lane(net.road(r).lane_id(k)).length).collect::<Vec<_>>()
                ))
                .collect::<Vec<_>>()
        );
    }
}
