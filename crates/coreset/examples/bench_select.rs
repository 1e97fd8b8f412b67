//! One DDPG-S-style coreset selection (crest.md §1.4: n = 2000, dim = 768, k = 64, kNN-sparse
//! K = 128, `exp(−d/D)`, lazy greedy, raw weights) on one thread; prints the median of `--runs`
//! timings as JSON.
//!
//! ```sh
//! cargo run --release -p crest-coreset --example bench_select [-- --runs 10 --dump /tmp/feat.f32 --selection]
//! ```
//!
//! Data: 40 Gaussian clusters (centres N(0, 1), spread 0.5), the synthetic set of crest.md §5.
//! `--dump PATH` writes the features as raw little-endian f32 so `bench/coreset_numpy.py
//! --features PATH` can time (and check) the identical selection.

use std::time::Instant;

use crest_coreset::{SelectConfig, Workspace, distance, select};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn normal(rng: &mut impl Rng) -> f32 {
    // Box–Muller; one value per call is plenty here.
    let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.random();
    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
}

/// This thread's CPU time in ms (Linux; elsewhere 0), less sensitive than wall time to other
/// processes on a shared machine.
fn thread_cpu_ms() -> f64 {
    #[cfg(target_os = "linux")]
    {
        #[repr(C)]
        struct Timespec {
            sec: i64,
            nsec: i64,
        }
        unsafe extern "C" {
            fn clock_gettime(clock: i32, tp: *mut Timespec) -> i32;
        }
        const CLOCK_THREAD_CPUTIME_ID: i32 = 3;
        let mut t = Timespec { sec: 0, nsec: 0 };
        // SAFETY: `t` is a valid, writable timespec (64-bit Linux layout).
        if unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut t) } == 0 {
            return t.sec as f64 * 1e3 + t.nsec as f64 * 1e-6;
        }
    }
    0.0
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |name: &str| args.iter().position(|a| a == name).and_then(|p| args.get(p + 1)).cloned();
    let num = |name: &str, default: usize| arg(name).map_or(default, |v| v.parse().expect("a number"));
    let (n, dim, k, runs) = (num("--n", 2000), num("--dim", 768), num("--k", 64), num("--runs", 10));

    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let centres: Vec<f32> = (0..40 * dim).map(|_| normal(&mut rng)).collect();
    let mut x = Vec::with_capacity(n * dim);
    for _ in 0..n {
        let c = rng.random_range(0..40);
        for j in 0..dim {
            x.push(centres[c * dim + j] + 0.5 * normal(&mut rng));
        }
    }
    if let Some(path) = arg("--dump") {
        let bytes: Vec<u8> = x.iter().flat_map(|v| v.to_le_bytes()).collect();
        std::fs::write(&path, bytes).expect("write --dump file");
    }

    let cfg = SelectConfig::acs();
    let mut times = Vec::with_capacity(runs);
    let mut cpu_times = Vec::with_capacity(runs);
    let mut free_times = Vec::with_capacity(runs);
    let mut dist_times = Vec::with_capacity(runs);
    let mut sel = None;
    // The caller-kept workspace (buffers reused across calls) is what `median_ms` times; the
    // free function `select` (fresh buffers each call) is timed too.
    let mut ws = Workspace::new();
    for _ in 0..runs.max(1) + 1 {
        let (t, c) = (Instant::now(), thread_cpu_ms());
        let s = ws.select(&x, n, dim, k, &cfg, &mut rng).expect("selection");
        times.push(t.elapsed().as_secs_f64() * 1e3);
        cpu_times.push(thread_cpu_ms() - c);
        let t = Instant::now();
        let s2 = select(&x, n, dim, k, &cfg, &mut rng).expect("selection");
        free_times.push(t.elapsed().as_secs_f64() * 1e3);
        assert_eq!(s, s2, "workspace and free function disagree");
        let t = Instant::now();
        std::hint::black_box(distance::squared_distances(&x, n, dim).expect("distances"));
        dist_times.push(t.elapsed().as_secs_f64() * 1e3);
        sel = Some(s);
    }
    // The first run warms caches and page-faults the buffers; drop it.
    times.remove(0);
    cpu_times.remove(0);
    free_times.remove(0);
    dist_times.remove(0);
    let sel = sel.expect("at least one run");
    let head: Vec<String> = sel.indices.iter().take(8).map(|i| i.to_string()).collect();
    if args.iter().any(|a| a == "--selection") {
        // Full selection, one JSON line, for before/after equality checks.
        let idx: Vec<String> = sel.indices.iter().map(|i| i.to_string()).collect();
        let w: Vec<String> = sel.weights.iter().map(|w| w.to_string()).collect();
        eprintln!("{{\"indices\": [{}], \"weights\": [{}], \"gain_bits\": {}}}", idx.join(", "), w.join(", "), sel.gain.to_bits());
    }
    println!(
        "{{\"median_ms\": {:.3}, \"min_ms\": {:.3}, \"cpu_median_ms\": {:.3}, \"free_fn_median_ms\": {:.3}, \"distances_median_ms\": {:.3}, \"runs\": {}, \"n\": {n}, \"dim\": {dim}, \"k\": {k}, \
         \"evaluations\": {}, \"gain\": {:.6}, \"weight_sum\": {}, \"indices_head\": [{}], \"path\": \"{:?}\"}}",
        median(&mut times),
        times[0],
        median(&mut cpu_times),
        median(&mut free_times),
        median(&mut dist_times),
        times.len(),
        sel.evaluations,
        sel.gain,
        sel.weights.iter().sum::<f32>(),
        head.join(", "),
        crest_coreset::gram::KernelPath::detect(),
    );
}
