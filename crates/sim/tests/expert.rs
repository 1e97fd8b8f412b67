//! Scripted expert (issue 3 §9): success on `MetaDrive-Tut-Hard-v0` (seeds 1000–1019,
//! density 0.1, trigger traffic) and drivability of generated maps without traffic.

use crest_sim::expert::{Expert, ExpertConfig};
use crest_sim::navigation::Navigation;
use crest_sim::world::{World, WorldConfig};

// Achieved (deterministic): Tut-Hard 19/20 (seed 1003: hit from the side inside the X
// junction by a traffic car that does not see the ego); no traffic 49/50 (seed 172368:
// `Contacts` counts a ring lane's road-edge line for footprint corners before that lane's
// start, at a roundabout entry).

/// Episode horizon of the Tut envs [steps].
const HORIZON: u64 = 1000;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Outcome {
    Arrived(u64),
    CrashVehicle(u64),
    OutOfRoad(u64),
    Timeout(f64),
}

fn run(seed: u64, cfg: &WorldConfig) -> Outcome {
    let mut world = World::new(seed, cfg).expect("world");
    let mut nav = Navigation::new(world.map(), world.ego().position(), world.ego().heading());
    let mut expert = Expert::new(&ExpertConfig::default());
    for step in 1..=HORIZON {
        let a = expert.act(&world, &nav);
        assert!(a.iter().all(|x| (-1.0..=1.0).contains(x)), "action {a:?}");
        let c = world.step(a);
        nav.update(world.map(), world.ego().position(), world.ego().heading());
        if c.crash_vehicle {
            return Outcome::CrashVehicle(step);
        }
        if c.out_of_road() {
            return Outcome::OutOfRoad(step);
        }
        if nav.arrived(world.map(), world.ego().position()) {
            return Outcome::Arrived(step);
        }
    }
    Outcome::Timeout(nav.route_completion())
}

fn report(name: &str, seeds: &[u64], cfg: &WorldConfig) -> f64 {
    let mut ok = 0;
    for &s in seeds {
        let o = run(s, cfg);
        let blocks = World::new(s, cfg).unwrap().map().block_string();
        if matches!(o, Outcome::Arrived(_)) {
            ok += 1;
        } else {
            eprintln!("{name}: seed {s} ({blocks}) failed: {o:?}");
        }
    }
    let rate = ok as f64 / seeds.len() as f64;
    eprintln!("{name}: success {ok}/{} = {rate:.2}", seeds.len());
    rate
}

#[test]
fn tut_hard_success_rate() {
    let seeds: Vec<u64> = (1000..1020).collect();
    let rate = report("tut-hard", &seeds, &WorldConfig::tut_hard());
    assert!(rate >= 0.8, "expert success rate {rate}");
}

#[test]
fn maps_drivable_without_traffic() {
    let mut cfg = WorldConfig::tut_hard();
    cfg.traffic.density = 0.0;
    // 50 seeds from a fixed splitmix64 stream.
    let mut x: u64 = 0x5eed;
    let seeds: Vec<u64> = (0..50)
        .map(|_| {
            x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = x;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            (z ^ (z >> 31)) % 1_000_000
        })
        .collect();
    let rate = report("no-traffic", &seeds, &cfg);
    assert!(rate >= 0.98, "no-traffic success rate {rate}");
}
