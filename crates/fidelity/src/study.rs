//! The whole comparison over a seed range.
//!
//! ```text
//!   1. export    MetaDrive's scenarios with its default traffic
//!   2. stats     the clone's own generator on the same seeds: blocks, route, traffic, spawn lane
//!   3. import    MetaDrive's scenarios into the clone
//!   4. clone     per seed: random, random_fwd (seeded by the seed), the expert without
//!                traffic, the expert with MetaDrive's traffic
//!   5. MetaDrive the same actions (traffic_density 0, resp. default traffic), recorded
//!   6. compare   open-loop drift and termination
//!   7. replay    MetaDrive's recorded states in the clone
//! ```

use crate::export::{Export, ExportRequest, ExportedScenario};
use crate::open_loop::{Comparison, Sequence, Traj, md_traj, run_clone};
use crate::replay::{ReplayStats, replay};
use crate::report::{FidelityReport, MapSide, MapStat, ScenarioResult};
use crate::{ENV_ID, FidelityError};
use crest_env::Env;
use crest_env::drive::{DriveConfig, DriveEnv};
use crest_sim::traffic::TrafficConfig;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;

/// Runs MetaDrive's exporter on a request (the caller's: a process at the CLI's edge).
pub type Exporter<'a> = dyn FnMut(&ExportRequest) -> Result<Export, FidelityError> + 'a;

/// Compares the clone with MetaDrive on `seeds` of [`ENV_ID`], open-loop sequences of at most
/// `steps` steps; `progress` receives one line per phase.
pub fn run(seeds: &[u64], steps: usize, export: &mut Exporter, progress: &mut dyn FnMut(&str)) -> Result<FidelityReport, FidelityError> {
    let t0 = std::time::Instant::now();
    let clone_err = |e: &dyn std::fmt::Display| FidelityError::Clone(e.to_string());
    // 1. Export with MetaDrive's default traffic.
    progress(&format!("exporting {} scenarios from MetaDrive", seeds.len()));
    let real = export(&ExportRequest::scenarios(ENV_ID, seeds))?;
    if real.scenarios.len() != seeds.len() {
        return Err(FidelityError::Export(format!("{} scenarios for {} seeds", real.scenarios.len(), seeds.len())));
    }
    // 2. Map statistics of the clone's own generator (seed-exact by default).
    let mut env = DriveEnv::from_id(ENV_ID, []).map_err(|e| clone_err(&e))?;
    let mut obs = vec![0.0f32; env.observation_space().dim()];
    let mut map_stats = Vec::new();
    for r in &real.scenarios {
        env.reset(Some(r.seed), &mut obs).map_err(|e| clone_err(&e))?;
        let w = env.world().expect("reset builds a world");
        map_stats.push(MapStat {
            seed: r.seed,
            real: MapSide { blocks: r.blocks.clone(), route_length: r.route_length, traffic: r.traffic.len(), spawn_lane: r.ego.lane.2 },
            clone: MapSide {
                blocks: w.map().block_string(),
                route_length: w.map().route.length,
                traffic: w.traffic().all_cars().len(),
                spawn_lane: w.network().lane_index(w.spawn_lane()).id,
            },
        });
    }
    // 3. Import, 4. the clone's runs.
    let drive_cfg = DriveConfig::preset(ENV_ID).expect("preset");
    let no_traffic = TrafficConfig { density: 0.0, ..TrafficConfig::default() };
    let traffic_cfg = TrafficConfig::default();
    let mut clone_runs: Vec<[Traj; 4]> = Vec::new();
    let mut rollouts0 = BTreeMap::new();
    let mut rollouts1 = BTreeMap::new();
    let mut route_imported = Vec::new();
    for r in &real.scenarios {
        let seed = r.seed;
        let sc = r.import()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let random: Vec<[f64; 2]> = (0..steps).map(|_| [rng.random_range(-1.0..=1.0), rng.random_range(-1.0..=1.0)]).collect();
        let fwd: Vec<[f64; 2]> = (0..steps).map(|_| [rng.random_range(-1.0..=1.0), rng.random_range(0.0..=1.0)]).collect();
        let imported = || sc.world(&no_traffic, seed, false).map_err(|e| FidelityError::Import { seed, why: e.to_string() });
        // The traffic run is the clone's own scenario (seed-exact: MetaDrive's map and traffic).
        env.reset(Some(seed), &mut obs).map_err(|e| clone_err(&e))?;
        let own = env.world().expect("reset builds a world").clone();
        let runs = [
            run_clone(imported()?, Some(&random), steps, &drive_cfg),
            run_clone(imported()?, Some(&fwd), steps, &drive_cfg),
            run_clone(imported()?, None, steps, &drive_cfg),
            run_clone(own, None, steps, &drive_cfg),
        ];
        // MetaDrive gets the whole random sequences; the experts' only as far as they drove.
        rollouts0.insert(seed.to_string(), vec![random, fwd, runs[2].actions.clone()]);
        rollouts1.insert(seed.to_string(), vec![runs[3].actions.clone()]);
        route_imported.push(sc.map.route.length);
        clone_runs.push(runs);
    }
    // 5. The same actions in MetaDrive: without traffic, then the traffic expert with traffic.
    progress(&format!("replaying {} action sequences in MetaDrive", seeds.len() * 4));
    let request = |overrides: Vec<(String, String)>, rollouts| ExportRequest {
        env: ENV_ID.into(),
        seeds: seeds.to_vec(),
        overrides,
        rollouts,
        record: true,
    };
    let md0 = export(&request(vec![("traffic_density".into(), "0".into())], rollouts0))?;
    let md1 = export(&request(Vec::new(), rollouts1))?;
    let rollout = |i: usize, seq: Sequence| -> Result<(&ExportedScenario, &[_]), FidelityError> {
        let (sc, k) = match seq {
            Sequence::ExpertTraffic => (md1.scenarios.get(i), 0),
            _ => (md0.scenarios.get(i), seq as usize),
        };
        let sc = sc.ok_or_else(|| FidelityError::Export(format!("no scenario {i} in a replay")))?;
        let roll = sc.rollouts.get(k).ok_or_else(|| FidelityError::Export(format!("seed {}: no rollout {}", sc.seed, seq.name())))?;
        Ok((sc, roll.as_slice()))
    };
    // 6. Compare.
    let mut scenarios = Vec::new();
    let mut spawn_mismatch = Vec::new();
    for (i, r) in real.scenarios.iter().enumerate() {
        for (name, s) in [("traffic_density=0", md0.scenarios.get(i)), ("traffic", md1.scenarios.get(i))] {
            if s.is_none_or(|s| s.ego != r.ego) {
                spawn_mismatch.push(format!("{} ({name})", r.seed));
            }
        }
        let mut open_loop = Vec::new();
        for seq in Sequence::ALL {
            let md = md_traj(rollout(i, seq)?.1);
            open_loop.push(Comparison::new(seq, &md, &clone_runs[i][seq as usize]));
        }
        scenarios.push(ScenarioResult {
            seed: r.seed,
            blocks: r.blocks.clone(),
            route_length_real: r.route_length,
            route_length_imported: route_imported[i],
            open_loop,
        });
    }
    // 7. State replay: MetaDrive's recorded states put into the clone, step by step.
    progress("replaying MetaDrive's recorded states in the clone");
    let mut env = DriveEnv::from_id(ENV_ID, []).map_err(|e| clone_err(&e))?;
    let mut state_replay = ReplayStats::new(drive_cfg.obs_dim());
    for i in 0..seeds.len() {
        for seq in Sequence::ALL {
            let (sc, roll) = rollout(i, seq)?;
            replay(&mut env, sc, roll, &traffic_cfg, seq, &mut state_replay)?;
        }
    }
    Ok(FidelityReport {
        env: ENV_ID,
        metadrive_version: real.metadrive_version,
        seeds: seeds.to_vec(),
        steps: steps as u64,
        wall_s: t0.elapsed().as_secs_f64(),
        map_stats,
        scenarios,
        spawn_mismatch,
        state_replay,
    })
}
