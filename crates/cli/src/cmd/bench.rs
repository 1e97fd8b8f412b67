//! `crest-rl bench …`: speed measurements (never timed tests).

use crate::CliError;
use crate::args::{BenchCoresetArgs, BenchUpdateArgs, GramPath};
use crest_algo::algo::{Ddpg, DdpgConfig};
use crest_algo::buffer::Batch;
use crest_algo::{Agent, rng_stream};
use crest_coreset::{KernelPath, SelectConfig, Workspace};
use crest_env::BoxSpace;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use std::time::Instant;

/// Largest `bench update --batch` [rows].
const MAX_BENCH_BATCH: usize = 65_536;
/// Largest `bench coreset --n` [points]: its distance matrix is n × n floats (1.6 GB here).
const MAX_BENCH_SET: usize = crest_coreset::MAX_POINTS;
/// Largest `bench coreset --dim`.
const MAX_BENCH_DIM: usize = 65_536;

/// Side of the square products that measure the machine's sgemm peak.
const PEAK_N: usize = 1024;

/// The paper's DDPG update: actor 259→h→h→2 (tanh), critic 261→h→h→1, Adam on both, Polyak
/// on both targets, one random batch reused. Prints the median time per update, its product
/// FLOPs (counted, not estimated), this machine's measured sgemm peak, and their ratio: the
/// update's time over its FLOP floor.
pub fn update(a: BenchUpdateArgs) -> Result<(), CliError> {
    if a.hidden == 0 || a.batch == 0 || a.iters == 0 {
        return Err(CliError::input("--hidden, --batch and --iters must be positive"));
    }
    if a.hidden > crest_algo::config::MAX_WIDTH || a.batch > MAX_BENCH_BATCH {
        return Err(CliError::input(format!(
            "--hidden must be at most {} and --batch at most {MAX_BENCH_BATCH}",
            crest_algo::config::MAX_WIDTH
        )));
    }
    let (obs_dim, act_dim) = (259, 2);
    let mut rng = rng_stream(0, 0);
    let cfg = DdpgConfig { hidden: vec![a.hidden, a.hidden], actor_lr: 1e-4, critic_lr: 1e-4, ..DdpgConfig::default() };
    let mut agent = Ddpg::new(cfg, obs_dim, &BoxSpace::uniform(act_dim, -1.0, 1.0), &mut rng);
    let n = a.batch;
    let mut r = |k: usize, lo: f32, hi: f32| (0..k).map(|_| rng.random_range(lo..hi)).collect::<Vec<f32>>();
    let batch = Batch {
        size: n,
        obs: r(n * obs_dim, -1.0, 1.0),
        act: r(n * act_dim, -1.0, 1.0),
        rew: r(n, -1.0, 1.0),
        next_obs: r(n * obs_dim, -1.0, 1.0),
        done: (0..n).map(|i| (i % 50 == 0) as u8 as f32).collect(),
        weight: vec![1.0; n],
        index: (0..n).collect(),
    };
    let mut urng = rng_stream(0, 3);
    let f0 = crest_nn::matmul::flops();
    agent.update(&batch, &mut urng);
    let flops = crest_nn::matmul::flops() - f0;
    for _ in 0..19 {
        agent.update(&batch, &mut urng);
    }
    let mut times: Vec<f64> = (0..a.iters)
        .map(|_| {
            let t = Instant::now();
            agent.update(&batch, &mut urng);
            t.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    let peak = crest_nn::matmul::sgemm_peak(PEAK_N, 20);
    let floor_us = flops as f64 / peak * 1e6;
    let cpu = crate::cmd::common::cpu_description().unwrap_or_else(|| "unknown CPU".into());
    if a.json {
        let json = serde_json::json!({
            "median_us": median, "hidden": a.hidden, "batch": a.batch, "threads": a.threads, "iters": a.iters,
            "flops": flops, "sgemm_gflops": peak / 1e9, "floor_us": floor_us, "floor_ratio": median / floor_us, "cpu": cpu,
        });
        println!("{json}");
    } else {
        println!(
            "DDPG update, obs 259, action 2, hidden {h}-{h}, batch {}: median {median:.0} µs over {} updates ({} thread(s)); \
             {:.3} GFLOP of products, sgemm peak {:.1} GFLOP/s ({PEAK_N}³), floor {floor_us:.0} µs, {:.2}× the floor; {cpu}",
            a.batch,
            a.iters,
            a.threads,
            flops as f64 / 1e9,
            peak / 1e9,
            median / floor_us,
            h = a.hidden
        );
    }
    Ok(())
}

/// One coreset selection as DDPG-S makes it (docs/coreset-selection.md#selection: kNN-sparse
/// K = 128, `exp(−d/D)`, lazy greedy, raw weights) on synthetic data (40 Gaussian clusters,
/// centres N(0, 1), spread 0.5; docs/coreset-selection.md#cost), through a reused `Workspace` as
/// the sampler keeps one. Prints the median wall time over `--runs` selections.
pub fn coreset(a: BenchCoresetArgs) -> Result<(), CliError> {
    if a.n == 0 || a.dim == 0 || a.runs == 0 || a.k == 0 || a.k > a.n {
        return Err(CliError::input("--n, --dim, --k and --runs must be positive, and --k at most --n"));
    }
    if a.n > MAX_BENCH_SET || a.dim > MAX_BENCH_DIM {
        return Err(CliError::input(format!("--n must be at most {MAX_BENCH_SET} (an n × n matrix) and --dim at most {MAX_BENCH_DIM}")));
    }
    if let Some(path) = &a.dump {
        crate::cmd::check_new_file("--dump", path)?;
    }
    let mut rng = rng_stream(0, 0);
    let normal = |rng: &mut _| -> f32 { StandardNormal.sample(rng) };
    let centres: Vec<f32> = (0..40 * a.dim).map(|_| normal(&mut rng)).collect();
    let mut x = Vec::with_capacity(a.n * a.dim);
    for _ in 0..a.n {
        let c = rng.random_range(0..40);
        x.extend((0..a.dim).map(|j| centres[c * a.dim + j] + 0.5 * normal(&mut rng)));
    }
    if let Some(path) = &a.dump {
        let bytes: Vec<u8> = x.iter().flat_map(|v| v.to_le_bytes()).collect();
        std::fs::write(path, &bytes).map_err(|e| CliError::runtime(format!("--dump {}: {e}", path.display())))?;
    }
    let path = match a.path {
        GramPath::Auto => KernelPath::detect(),
        GramPath::Amx => KernelPath::Amx,
        GramPath::Avx512 => KernelPath::Avx512,
        GramPath::Avx2 => KernelPath::Avx2,
        GramPath::Portable => KernelPath::Portable,
    };
    if !path.available() {
        return Err(CliError::input(format!("--path: this CPU (or OS) has no {path:?} kernel")));
    }
    let (cfg, mut ws) = (SelectConfig::acs(), Workspace::with_path(path));
    // What actually runs (AMX hands dimensions above its limit to AVX-512).
    let path = path.resolve(a.dim);
    let mut select = |rng: &mut _| ws.select(&x, a.n, a.dim, a.k, &cfg, rng).map_err(|e| CliError::runtime(format!("selection: {e}")));
    // The first call page-faults the buffers; it is not timed.
    let sel = select(&mut rng)?;
    let mut times = Vec::with_capacity(a.runs);
    for _ in 0..a.runs {
        let t = Instant::now();
        std::hint::black_box(select(&mut rng)?);
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    // The selection's floor: its upper-triangle Gram (n(n+1)/2 dot products of length dim) at
    // this machine's sgemm peak; the kNN, the greedy and the weights add no products.
    let flops = (a.n * (a.n + 1) / 2 * a.dim * 2) as u64;
    let peak = crest_nn::matmul::sgemm_peak(PEAK_N, 20);
    let floor_ms = flops as f64 / peak * 1e3;
    let cpu = crate::cmd::common::cpu_description().unwrap_or_else(|| "unknown CPU".into());
    if a.json {
        let json = serde_json::json!({
            "median_ms": median, "min_ms": times[0], "runs": a.runs, "n": a.n, "dim": a.dim, "k": a.k,
            "path": format!("{path:?}"), "gain": sel.gain, "evaluations": sel.evaluations, "indices": sel.indices, "weights": sel.weights,
            "flops": flops, "sgemm_gflops": peak / 1e9, "floor_ms": floor_ms, "floor_ratio": median / floor_ms, "cpu": cpu,
        });
        println!("{json}");
    } else {
        println!(
            "coreset selection, n {} dim {} k {}: median {median:.2} ms, min {:.2} ms over {} runs (1 thread, {path:?} Gram; gain {:.4}); \
             Gram floor {floor_ms:.1} ms at the sgemm peak {:.1} GFLOP/s, {:.2}× the floor; {cpu}",
            a.n,
            a.dim,
            a.k,
            times[0],
            a.runs,
            sel.gain,
            peak / 1e9,
            median / floor_ms
        );
    }
    Ok(())
}
