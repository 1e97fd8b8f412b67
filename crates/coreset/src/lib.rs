//! `crest-coreset`: weighted coreset selection by facility location, as in CREST (Yang, Kang,
//! Mirzasoleiman, ICML 2023), CRAIG and the DDPG-S / ACS paper (docs/coreset-selection.md).
//!
//! Pure math: a feature matrix (row-major `f32`, `n × dim`) and a budget in, ordered indices,
//! per-element weights and the objective value out. No RL types, no IO, no global RNG (the only
//! randomness, stochastic greedy's sampling and the diversity selector's random start, comes
//! from the caller's `rng`), no threads.
//!
//! Pipeline of [`select`]:
//! 1. squared Euclidean distances `‖x‖² + ‖y‖² − 2xᵀy` (clamped at 0) through the crate's own
//!    Gram kernels ([`gram`], [`distance`]): Intel AMX int8 tiles on 24-bit fixed-point rows
//!    where the CPU has them, else packed AVX-512 / AVX2 / portable f32;
//! 2. a similarity kernel on the plain distance `d` ([`Kernel`]), dense or kNN-sparse
//!    ([`Similarity`]);
//! 3. a selector: facility location `f(S) = Σ_i max_{j∈S} s_ij` maximised by lazy / naive /
//!    stochastic greedy ([`facility`]), or the paper's §3 max-diversity greedy ([`diversity`]);
//! 4. cluster-count weights ([`weights`]).
//!
//! ```
//! use crest_coreset::{SelectConfig, select};
//! use rand::SeedableRng;
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
//! let x: Vec<f32> = (0..40 * 3).map(|v| ((v * 37) % 11) as f32).collect();
//! let sel = select(&x, 40, 3, 4, &SelectConfig::acs(), &mut rng).unwrap();
//! assert_eq!(sel.indices.len(), 4);
//! assert_eq!(sel.weights.len(), 4);
//! ```

#[cfg(target_arch = "x86_64")]
mod amx;
pub mod distance;
pub mod diversity;
pub mod facility;
pub mod gram;
pub mod similarity;
pub mod weights;

use std::fmt;

use rand::Rng;

pub use diversity::{DiversityStart, max_diversity_greedy};
pub use facility::{FacilityLocation, GreedyOutput, Optimizer, maximize};
pub use gram::KernelPath;
pub use similarity::{Kernel, Similarity, SparseSim};
pub use weights::{WeightMode, cluster_weights};

/// The most points one selection takes: its `n × n` distance matrix is built in memory
/// (n² × 4 bytes, 1.6 GB at this size).
pub const MAX_POINTS: usize = 20_000;

/// Why a selection could not run.
#[derive(Clone, Debug, PartialEq)]
pub enum SelectError {
    /// The set has no points (`n == 0`).
    EmptySet,
    /// The feature dimension is 0.
    ZeroDim,
    /// The feature slice does not hold `n × dim` values.
    ShapeMismatch {
        /// Length of the slice given.
        len: usize,
        /// Number of points claimed.
        n: usize,
        /// Dimension claimed.
        dim: usize,
    },
    /// `n` is too large to index (u32) or to hold the `n × n` matrix.
    TooLarge {
        /// Number of points claimed.
        n: usize,
    },
    /// A feature is NaN or infinite.
    NonFinite {
        /// Point index.
        row: usize,
        /// Feature index.
        col: usize,
    },
    /// A squared norm overflowed f32 (features too large for the GEMM trick).
    Overflow {
        /// Point index.
        row: usize,
    },
    /// The budget is 0.
    ZeroBudget,
    /// The budget exceeds the number of points.
    BudgetTooLarge {
        /// Requested budget.
        budget: usize,
        /// Number of points.
        n: usize,
    },
    /// `sparse_k` is `Some(0)` (K counts the point itself, so it must be ≥ 1).
    InvalidSparseK,
    /// Stochastic greedy's ε is not in (0, 1).
    InvalidEpsilon {
        /// The ε given.
        epsilon: f64,
    },
    /// [`Kernel::Exp`]'s scale is not finite and positive.
    InvalidKernelScale {
        /// The scale given.
        scale: f32,
    },
    /// [`DiversityStart::Index`] is out of range.
    InvalidStart {
        /// The index given.
        index: usize,
        /// Number of points.
        n: usize,
    },
}

impl fmt::Display for SelectError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::EmptySet => write!(f, "coreset selection needs at least one point (n = 0)"),
            Self::ZeroDim => write!(f, "feature dimension is 0"),
            Self::ShapeMismatch { len, n, dim } => write!(f, "feature slice has {len} values, expected n × dim = {n} × {dim}"),
            Self::TooLarge { n } => write!(f, "n = {n} points is too many: at most {MAX_POINTS}, whose n × n distance matrix takes 1.6 GB"),
            Self::NonFinite { row, col } => write!(f, "feature ({row}, {col}) is NaN or infinite"),
            Self::Overflow { row } => write!(f, "squared norm of point {row} overflows f32; rescale the features"),
            Self::ZeroBudget => write!(f, "budget must be at least 1"),
            Self::BudgetTooLarge { budget, n } => write!(f, "budget {budget} exceeds the number of points {n}"),
            Self::InvalidSparseK => write!(f, "sparse_k must be at least 1 (it counts the point itself)"),
            Self::InvalidEpsilon { epsilon } => write!(f, "stochastic greedy epsilon {epsilon} is not in (0, 1)"),
            Self::InvalidKernelScale { scale } => write!(f, "kernel scale {scale} is not finite and positive"),
            Self::InvalidStart { index, n } => write!(f, "diversity start index {index} is out of range for {n} points"),
        }
    }
}

impl std::error::Error for SelectError {}

/// Which rule picks the coreset.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Selector {
    /// Facility location (representativeness, k-medoid-like). **What the CREST and DDPG-S code
    /// run** (docs/coreset-selection.md#selection).
    FacilityLocation,
    /// The DDPG-S paper's §3 text: greedy maximisation of the average distance to the chosen
    /// points (docs/coreset-selection.md#paper-text-and-code). Ignores the optimiser; the kernel is
    /// used for the weights and the reported `gain` only.
    MaxDiversity {
        /// How the first element is chosen.
        start: DiversityStart,
    },
}

/// Everything [`select`] needs besides the data and the budget.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SelectConfig {
    /// Similarity kernel. Paper default (CREST and DDPG-S): [`Kernel::SubmodlibExp`].
    pub kernel: Kernel,
    /// `None`: dense `n × n` similarities (CREST's `mode="dense"`); `Some(K)`: keep each
    /// point's K most similar points, itself included (DDPG-S: submodlib sparse, K = 128).
    pub sparse_k: Option<usize>,
    /// Facility-location maximiser. Paper default: [`Optimizer::Lazy`].
    pub optimizer: Optimizer,
    /// Weight post-processing. DDPG-S: [`WeightMode::Raw`]; CREST's trainer: [`WeightMode::MeanOne`].
    pub weights: WeightMode,
    /// Selection rule. Paper code: [`Selector::FacilityLocation`].
    pub selector: Selector,
}

impl SelectConfig {
    /// DDPG-S / ACS as run by its code (docs/coreset-selection.md#selection): `exp(−d/D)`, sparse
    /// K = 128, lazy greedy, raw cluster counts, facility location.
    pub fn acs() -> Self {
        Self {
            kernel: Kernel::SubmodlibExp,
            sparse_k: Some(128),
            optimizer: Optimizer::Lazy,
            weights: WeightMode::Raw,
            selector: Selector::FacilityLocation,
        }
    }

    /// CREST per-class selection (docs/coreset-selection.md#selection, #weights): dense
    /// `exp(−d/C)`, lazy greedy, weights normalised to mean 1 (CREST normalises over the union of
    /// its mini-batch coresets; for one call that is this).
    pub fn crest() -> Self {
        Self { sparse_k: None, weights: WeightMode::MeanOne, ..Self::acs() }
    }

    /// CRAIG (docs/coreset-selection.md#selection): dense `max d − d`, lazy greedy, raw counts.
    pub fn craig() -> Self {
        Self { kernel: Kernel::CraigMaxMinus, sparse_k: None, ..Self::acs() }
    }
}

impl Default for SelectConfig {
    /// [`SelectConfig::acs`].
    fn default() -> Self {
        Self::acs()
    }
}

/// A selected coreset.
#[derive(Clone, Debug, PartialEq)]
pub struct Selection {
    /// Selected point indices, in selection order.
    pub indices: Vec<usize>,
    /// One weight per selected point (cluster counts, see [`cluster_weights`]).
    pub weights: Vec<f32>,
    /// Facility-location value `f(S) = Σ_i max_{j∈S} s_ij` of the selection under the configured
    /// kernel (also for [`Selector::MaxDiversity`], so selectors can be compared).
    pub gain: f64,
    /// Marginal gain of each pick given the ones before it, in selection order (what submodlib's
    /// `maximize` returns beside each index); they sum to `gain` up to rounding.
    pub gains: Vec<f64>,
    /// Marginal-gain evaluations the optimiser made (0 for the diversity selector).
    pub evaluations: usize,
}

/// Selects `budget` of the `n` points in `features` (row-major `n × dim`) and weights them.
///
/// Errors (never panics) on an empty set, a zero dimension, a slice of the wrong length, NaN or
/// infinite features, a budget of 0 or above `n`, and invalid knobs. Deterministic for a given
/// `rng` state on a given CPU path (see [`gram`] for the one cross-CPU caveat).
///
/// Convenience wrapper around [`Workspace::select`] with a fresh workspace; callers that select
/// repeatedly should keep a [`Workspace`] so the `n × n` buffers are allocated once.
pub fn select(
    features: &[f32],
    n: usize,
    dim: usize,
    budget: usize,
    cfg: &SelectConfig,
    rng: &mut impl Rng,
) -> Result<Selection, SelectError> {
    Workspace::new().select(features, n, dim, budget, cfg, rng)
}

/// Reusable buffers for repeated selections: the `n × n` distance matrix, the Gram kernel's
/// packed block, the kNN scratch and the sparse similarity lists. Keeping one across calls
/// means nothing large is allocated or page-faulted per selection. The results are identical
/// to [`select`]'s.
#[derive(Clone, Debug, Default)]
pub struct Workspace {
    /// The Gram kernel path; `None` picks the fastest this CPU has ([`KernelPath::detect`]).
    path: Option<KernelPath>,
    dist: distance::DistScratch,
    sq: Vec<f32>,
    knn: similarity::KnnScratch,
    sparse: Option<SparseSim>,
}

impl Workspace {
    /// An empty workspace whose distances run on `path` (one the CPU lacks falls back to the
    /// portable kernel). For comparing paths, or for bit-identical selections across machines
    /// with and without AMX (pick an f32 path; see [`gram`]).
    pub fn with_path(path: KernelPath) -> Self {
        Self { path: Some(path), ..Self::default() }
    }

    /// An empty workspace; its buffers grow on first use and are then reused.
    pub fn new() -> Self {
        Self::default()
    }

    /// [`select`] on this workspace's buffers: same arguments, errors and results.
    pub fn select(
        &mut self,
        features: &[f32],
        n: usize,
        dim: usize,
        budget: usize,
        cfg: &SelectConfig,
        rng: &mut impl Rng,
    ) -> Result<Selection, SelectError> {
        distance::validate(features, n, dim)?;
        if budget == 0 {
            return Err(SelectError::ZeroBudget);
        }
        if budget > n {
            return Err(SelectError::BudgetTooLarge { budget, n });
        }
        cfg.kernel.validate()?;
        cfg.optimizer.validate()?;
        if cfg.sparse_k == Some(0) {
            return Err(SelectError::InvalidSparseK);
        }
        if let Selector::MaxDiversity { start: DiversityStart::Index(index) } = cfg.selector
            && index >= n
        {
            return Err(SelectError::InvalidStart { index, n });
        }
        // The kNN sparsification reads the upper triangle only; the rest needs the whole matrix.
        let full = cfg.sparse_k.is_none() || matches!(cfg.selector, Selector::MaxDiversity { .. });
        let path = self.path.unwrap_or_else(KernelPath::detect);
        distance::squared_distances_into(features, n, dim, path, &mut self.dist, &mut self.sq, full)?;
        let diverse = match cfg.selector {
            Selector::MaxDiversity { start } => Some(max_diversity_greedy(&self.sq, n, budget, start, rng)?),
            Selector::FacilityLocation => None,
        };
        let sim = match cfg.sparse_k {
            Some(k) => {
                let mut sp = self.sparse.take().unwrap_or_else(SparseSim::empty);
                similarity::sparse_from_upper_into(&self.sq, n, dim, cfg.kernel, k, &mut sp, &mut self.knn);
                Similarity::Sparse(sp)
            }
            None => Similarity::from_squared_distances(std::mem::take(&mut self.sq), n, dim, cfg.kernel, None)?,
        };
        let out = run_selector(&sim, diverse, budget, cfg, rng);
        // Hand the buffers back for the next call (the dense one now holds similarities; it is
        // overwritten before it is read again).
        match sim {
            Similarity::Sparse(sp) => self.sparse = Some(sp),
            Similarity::Dense { s, .. } => self.sq = s,
        }
        out
    }
}

/// Steps 3–4 of the pipeline on a built similarity matrix.
fn run_selector(
    sim: &Similarity,
    diverse: Option<Vec<usize>>,
    budget: usize,
    cfg: &SelectConfig,
    rng: &mut impl Rng,
) -> Result<Selection, SelectError> {
    let (indices, gain, evaluations) = match diverse {
        Some(order) => {
            let mut fl = FacilityLocation::new(sim);
            order.iter().for_each(|&j| fl.insert(j));
            (order, fl.value(), 0)
        }
        None => {
            let out = maximize(sim, budget, cfg.optimizer, rng)?;
            (out.order, out.value, out.evaluations)
        }
    };
    let weights = cluster_weights(sim, &indices, cfg.weights);
    let mut fl = FacilityLocation::new(sim);
    let gains = indices
        .iter()
        .map(|&j| {
            let g = fl.gain(j);
            fl.insert(j);
            g
        })
        .collect();
    Ok(Selection { indices, weights, gain, gains, evaluations })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn data(seed: u64, n: usize, d: usize) -> Vec<f32> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n * d).map(|_| rng.random_range(-1.0f32..1.0)).collect()
    }

    /// Dense exp kernel: every point has positive similarity to every medoid, so the raw
    /// weights are cluster sizes summing to the set size n. Source:
    /// docs/coreset-selection.md#weights (every similarity is positive in dense mode; Σγ ≤ 2000,
    /// equality when nobody is skipped).
    #[test]
    fn dense_weights_sum_to_n() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        for seed in 0..3 {
            let (n, d, k) = (150 + 50 * seed as usize, 10, 12);
            let x = data(seed, n, d);
            for cfg in [SelectConfig::crest(), SelectConfig { weights: WeightMode::Raw, ..SelectConfig::crest() }] {
                let s = select(&x, n, d, k, &cfg, &mut rng).unwrap();
                let total: f64 = s.weights.iter().map(|&w| w as f64).sum();
                let want = if cfg.weights == WeightMode::Raw { n as f64 } else { k as f64 };
                assert!((total - want).abs() < 1e-3, "{total} vs {want}");
                assert!(s.weights.iter().all(|&w| w > 0.0));
            }
        }
    }

    /// The ACS configuration end to end: K = 128 on 2000 × 768 would be the paper; here a
    /// smaller set. Lazy and naive agree through `select`, the selection is distinct indices,
    /// raw weights are ≥ 1 and sum to at most n.
    #[test]
    fn acs_end_to_end() {
        let (n, d, k) = (400, 24, 16);
        let x = data(4, n, d);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let a = select(&x, n, d, k, &SelectConfig::acs(), &mut rng).unwrap();
        let b = select(&x, n, d, k, &SelectConfig { optimizer: Optimizer::Naive, ..SelectConfig::acs() }, &mut rng).unwrap();
        assert_eq!(a.indices, b.indices);
        assert_eq!(a.weights, b.weights);
        let mut s = a.indices.clone();
        s.sort_unstable();
        s.dedup();
        assert_eq!(s.len(), k);
        assert!(a.weights.iter().all(|&w| w >= 1.0));
        assert!(a.weights.iter().map(|&w| w as f64).sum::<f64>() <= n as f64 + k as f64);
    }

    /// The diversity selector through `select`: the gain is the facility-location value of its
    /// set, which facility location itself should not lose to.
    #[test]
    fn diversity_selector_through_select() {
        let (n, d, k) = (120, 6, 8);
        let x = data(5, n, d);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let cfg = SelectConfig { selector: Selector::MaxDiversity { start: DiversityStart::Index(0) }, ..SelectConfig::craig() };
        let div = select(&x, n, d, k, &cfg, &mut rng).unwrap();
        assert_eq!(div.indices[0], 0);
        assert_eq!(div.evaluations, 0);
        let fl = select(&x, n, d, k, &SelectConfig::craig(), &mut rng).unwrap();
        assert!(fl.gain >= div.gain);
    }

    /// Regression: selections on a fixed data set, captured from the implementation before the
    /// fused-epilogue / workspace rewrite (indices, weights and the gain's bits). The same
    /// workspace is reused across sizes and configurations, which must not change anything.
    #[test]
    fn fixed_data_selections_unchanged() {
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        let (n, d) = (700usize, 40usize);
        let x: Vec<f32> = (0..n * d).map(|_| rng.random_range(-1.0f32..1.0)).collect();
        type Want = (&'static str, SelectConfig, [usize; 12], [f32; 12], u64);
        let cases: [Want; 4] = [
            (
                "acs",
                SelectConfig::acs(),
                [615, 99, 6, 30, 584, 10, 43, 642, 425, 560, 315, 640],
                [78.0, 93.0, 47.0, 59.0, 52.0, 62.0, 55.0, 49.0, 70.0, 43.0, 46.0, 46.0],
                4648785401032474624,
            ),
            (
                "acs16",
                SelectConfig { sparse_k: Some(16), ..SelectConfig::acs() },
                [425, 99, 10, 615, 642, 30, 43, 6, 584, 560, 227, 391],
                [55.0, 64.0, 49.0, 61.0, 42.0, 51.0, 39.0, 38.0, 44.0, 38.0, 39.0, 34.0],
                4647553348833116160,
            ),
            (
                "crest",
                SelectConfig::crest(),
                [615, 99, 10, 30, 642, 425, 43, 584, 560, 6, 315, 640],
                [1.3371428, 1.5942857, 1.0628572, 1.0114286, 0.84, 1.2, 0.94285715, 0.8914286, 0.73714286, 0.8057143, 0.7885714, 0.7885714],
                4648785401032474624,
            ),
            (
                "craig",
                SelectConfig::craig(),
                [615, 99, 10, 30, 642, 425, 43, 584, 560, 6, 315, 640],
                [78.0, 93.0, 62.0, 59.0, 49.0, 70.0, 55.0, 52.0, 43.0, 47.0, 46.0, 46.0],
                4657154341522112512,
            ),
        ];
        // The gains' bits were captured on the FMA paths (AVX-512 and AVX2 agree bit for bit).
        let fma = [KernelPath::Avx512, KernelPath::Avx2].into_iter().find(|p| p.available());
        let mut ws = Workspace::with_path(fma.unwrap_or(KernelPath::Portable));
        for (name, cfg, idx, w, gain) in cases {
            // A different, larger selection first, so the workspace holds stale, bigger buffers.
            let other = data(9, 900, 7);
            ws.select(&other, 900, 7, 5, &cfg, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
            let mut fresh = Workspace::with_path(fma.unwrap_or(KernelPath::Portable));
            for s in [
                ws.select(&x, n, d, 12, &cfg, &mut ChaCha8Rng::seed_from_u64(0)).unwrap(),
                fresh.select(&x, n, d, 12, &cfg, &mut ChaCha8Rng::seed_from_u64(0)).unwrap(),
            ] {
                assert_eq!(s.indices, idx, "{name}");
                assert_eq!(s.weights, w, "{name}");
                if fma.is_some() {
                    assert_eq!(s.gain.to_bits(), gain, "{name}");
                }
            }
            // The default path (AMX where the CPU has it) makes the same choices; its gain
            // differs from the f32 paths' only in the last bits.
            let s = select(&x, n, d, 12, &cfg, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
            assert_eq!((&s.indices[..], &s.weights[..]), (&idx[..], &w[..]), "{name} on {:?}", KernelPath::detect());
            let g = f64::from_bits(gain);
            assert!((s.gain - g).abs() <= 1e-6 * g, "{name}: gain {} vs {g}", s.gain);
        }
    }

    /// The AMX path selects what the AVX-512 path selects on the benchmark's shape (random
    /// sets of 2000 points in 768 dimensions, the paper's DDPG-S selection,
    /// docs/coreset-selection.md#selection), with uniform and with heavy-tailed features; weights
    /// differ only through f32-level ties.
    #[test]
    fn amx_and_avx512_select_the_same() {
        if !(KernelPath::Amx.available() && KernelPath::Avx512.available()) {
            return;
        }
        let (n, d) = (2000, 768);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let uniform: Vec<f32> = (0..n * d).map(|_| rng.random_range(-1.0f32..1.0)).collect();
        // Rows of very different scale, with a few large entries each.
        let heavy: Vec<f32> = (0..n * d)
            .map(|i| {
                let row_scale = 10f32.powi((i / d % 7) as i32 - 3);
                let v: f32 = rng.random_range(-1.0..1.0);
                row_scale * if rng.random_bool(0.01) { 50.0 * v } else { v }
            })
            .collect();
        for (name, x) in [("uniform", &uniform), ("heavy", &heavy)] {
            let [a, b] = [KernelPath::Amx, KernelPath::Avx512]
                .map(|p| Workspace::with_path(p).select(x, n, d, 64, &SelectConfig::acs(), &mut ChaCha8Rng::seed_from_u64(0)).unwrap());
            assert_eq!(a.indices, b.indices, "{name}");
            // A point may change cluster only where its two nearest medoids are a tie at f32
            // resolution (relative gap below 1e-6 in f64), and each such move shifts 2 weight.
            let dist = |i: usize, j: usize| (0..d).map(|k| (f64::from(x[i * d + k]) - f64::from(x[j * d + k])).powi(2)).sum::<f64>().sqrt();
            let ties = (0..n)
                .filter(|&i| {
                    let mut ds: Vec<f64> = a.indices.iter().map(|&j| dist(i, j)).collect();
                    ds.sort_by(f64::total_cmp);
                    ds[1] - ds[0] < 1e-6 * ds[1]
                })
                .count();
            let moved: f32 = a.weights.iter().zip(&b.weights).map(|(p, q)| (p - q).abs()).sum();
            assert!(moved <= 2.0 * ties as f32, "{name}: weights moved by {moved} with {ties} ties");
            assert!((a.gain - b.gain).abs() <= 1e-6 * b.gain, "{name}: {} vs {}", a.gain, b.gain);
        }
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let cfg = SelectConfig::acs();
        assert_eq!(select(&[], 0, 4, 1, &cfg, &mut rng), Err(SelectError::EmptySet));
        assert_eq!(select(&[0.0; 8], 2, 4, 3, &cfg, &mut rng), Err(SelectError::BudgetTooLarge { budget: 3, n: 2 }));
        assert_eq!(select(&[0.0; 8], 2, 4, 0, &cfg, &mut rng), Err(SelectError::ZeroBudget));
        assert_eq!(select(&[0.0, f32::NAN], 2, 1, 1, &cfg, &mut rng), Err(SelectError::NonFinite { row: 1, col: 0 }));
        assert_eq!(select(&[0.0, f32::INFINITY], 1, 2, 1, &cfg, &mut rng), Err(SelectError::NonFinite { row: 0, col: 1 }));
        assert_eq!(select(&[0.0; 3], 2, 2, 1, &cfg, &mut rng), Err(SelectError::ShapeMismatch { len: 3, n: 2, dim: 2 }));
        assert_eq!(select(&[0.0; 4], 2, 2, 1, &SelectConfig { sparse_k: Some(0), ..cfg }, &mut rng), Err(SelectError::InvalidSparseK));
        let bad_start = SelectConfig { selector: Selector::MaxDiversity { start: DiversityStart::Index(2) }, ..cfg };
        assert_eq!(select(&[0.0; 4], 2, 2, 1, &bad_start, &mut rng), Err(SelectError::InvalidStart { index: 2, n: 2 }));
        let msg = SelectError::BudgetTooLarge { budget: 3, n: 2 }.to_string();
        assert!(msg.contains("budget 3") && msg.contains('2'));
        // Single point, budget 1: trivially itself with weight 1.
        let one = select(&[1.0, 2.0], 1, 2, 1, &cfg, &mut rng).unwrap();
        assert_eq!((one.indices, one.weights), (vec![0], vec![1.0]));
    }
}
