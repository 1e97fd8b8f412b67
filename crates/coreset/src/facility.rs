//! Facility location `f(S) = Σ_i max_{j∈S} s_ij` and its greedy maximisers.
//!
//! All optimisers break ties the same way: among equal gains, the **smallest index** wins.
//! Gains are sums of the same terms in the same order wherever they are computed, so naive,
//! lazy and exhaustive-stochastic greedy agree bit for bit.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use rand::Rng;

use crate::SelectError;
use crate::similarity::Similarity;

/// Memoised facility-location state: `b_i = max_{j∈S} s_ij` (0 for the empty set), as in
/// submodlib's `similarityWithNearestInEffectiveX` (docs/coreset-selection.md#selection).
#[derive(Clone, Debug)]
pub struct FacilityLocation<'a> {
    sim: &'a Similarity,
    best: Vec<f32>,
    selected: Vec<bool>,
}

impl<'a> FacilityLocation<'a> {
    /// The empty set over `sim`.
    pub fn new(sim: &'a Similarity) -> Self {
        let n = sim.n();
        Self { sim, best: vec![0.0; n], selected: vec![false; n] }
    }

    /// Marginal gain `Δ(j | S) = Σ_i max(0, s_ij − b_i)`.
    pub fn gain(&self, j: usize) -> f64 {
        match self.sim {
            Similarity::Dense { n, s } => dense_gain(&s[j * n..(j + 1) * n], &self.best),
            Similarity::Sparse(sp) => {
                let r = sp.col_ptr[j]..sp.col_ptr[j + 1];
                // Four independent f64 chains (fixed association: reproducible, monotone in b).
                let mut g = [0.0f64; 4];
                let idx = &sp.col_idx[r.clone()];
                let val = &sp.col_val[r];
                let mut ic = idx.chunks_exact(4);
                let mut vc = val.chunks_exact(4);
                for (i4, v4) in (&mut ic).zip(&mut vc) {
                    for l in 0..4 {
                        g[l] += (v4[l] - self.best[i4[l] as usize]).max(0.0) as f64;
                    }
                }
                for (&i, &v) in ic.remainder().iter().zip(vc.remainder()) {
                    g[0] += (v - self.best[i as usize]).max(0.0) as f64;
                }
                (g[0] + g[1]) + (g[2] + g[3])
            }
        }
    }

    /// Adds `j` to the set, updating `b`.
    pub fn insert(&mut self, j: usize) {
        self.selected[j] = true;
        match self.sim {
            Similarity::Dense { n, s } => {
                for (b, &v) in self.best.iter_mut().zip(&s[j * n..(j + 1) * n]) {
                    *b = b.max(v);
                }
            }
            Similarity::Sparse(sp) => {
                let r = sp.col_ptr[j]..sp.col_ptr[j + 1];
                for (&i, &v) in sp.col_idx[r.clone()].iter().zip(&sp.col_val[r]) {
                    let b = &mut self.best[i as usize];
                    *b = b.max(v);
                }
            }
        }
    }

    /// Whether `j` is in the set.
    pub fn contains(&self, j: usize) -> bool {
        self.selected[j]
    }

    /// `f(S) = Σ_i b_i`.
    pub fn value(&self) -> f64 {
        self.best.iter().map(|&b| b as f64).sum()
    }
}

/// `Σ max(0, s − b)` in 16 f32 lanes (fixed association, so the result is reproducible and
/// monotone in `b`), reduced in f64.
#[inline]
fn dense_gain(col: &[f32], best: &[f32]) -> f64 {
    const L: usize = 16;
    let mut acc = [0.0f32; L];
    let mut cc = col.chunks_exact(L);
    let mut bc = best.chunks_exact(L);
    for (c, b) in (&mut cc).zip(&mut bc) {
        for l in 0..L {
            acc[l] += (c[l] - b[l]).max(0.0);
        }
    }
    let mut tail = 0.0f64;
    for (&c, &b) in cc.remainder().iter().zip(bc.remainder()) {
        tail += (c - b).max(0.0) as f64;
    }
    acc.iter().map(|&a| a as f64).sum::<f64>() + tail
}

/// Greedy maximiser of facility location.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Optimizer {
    /// Minoux lazy greedy with a max-heap of stale upper bounds; same selection as
    /// [`Optimizer::Naive`], far fewer gain evaluations. **The default** of CREST and DDPG-S
    /// (submodlib `"LazyGreedy"`, docs/coreset-selection.md#selection).
    Lazy,
    /// Evaluates every remaining candidate each round: `O(k·n)` gains. The reference.
    Naive,
    /// Stochastic greedy (Mirzasoleiman et al. 2015, submodlib `StochasticGreedy`): each round
    /// evaluates `⌈(n/k)·ln(1/ε)⌉` remaining candidates drawn uniformly without replacement;
    /// `(1 − 1/e − ε)` in expectation. When the sample covers all remaining candidates it is
    /// exactly naive greedy. `epsilon` must lie in (0, 1).
    Stochastic {
        /// The ε knob (submodlib's default is 0.01).
        epsilon: f64,
    },
}

impl Optimizer {
    /// Checks the optimiser's parameters.
    pub fn validate(self) -> Result<(), SelectError> {
        match self {
            Self::Stochastic { epsilon } if !(epsilon > 0.0 && epsilon < 1.0) => Err(SelectError::InvalidEpsilon { epsilon }),
            _ => Ok(()),
        }
    }
}

/// Result of a greedy run.
#[derive(Clone, Debug, PartialEq)]
pub struct GreedyOutput {
    /// Selected indices in selection order.
    pub order: Vec<usize>,
    /// `f(S)` of the selected set.
    pub value: f64,
    /// Number of marginal-gain evaluations (the cost measure of docs/coreset-selection.md#cost).
    pub evaluations: usize,
}

/// Maximises facility location over `sim` with `budget` picks (no early stop on zero gain,
/// like submodlib with `stopIfZeroGain=False`). `budget` must be in `1..=n`.
pub fn maximize(sim: &Similarity, budget: usize, optimizer: Optimizer, rng: &mut impl Rng) -> Result<GreedyOutput, SelectError> {
    optimizer.validate()?;
    let n = sim.n();
    if n == 0 {
        return Err(SelectError::EmptySet);
    }
    if budget == 0 {
        return Err(SelectError::ZeroBudget);
    }
    if budget > n {
        return Err(SelectError::BudgetTooLarge { budget, n });
    }
    Ok(match optimizer {
        Optimizer::Naive => naive_greedy(sim, budget),
        Optimizer::Lazy => lazy_greedy(sim, budget),
        Optimizer::Stochastic { epsilon } => stochastic_greedy(sim, budget, epsilon, rng),
    })
}

/// Naive greedy (internal: `budget ∈ 1..=n` checked by [`maximize`]).
fn naive_greedy(sim: &Similarity, budget: usize) -> GreedyOutput {
    let n = sim.n();
    let mut fl = FacilityLocation::new(sim);
    let mut order = Vec::with_capacity(budget);
    let mut evaluations = 0;
    for _ in 0..budget {
        let mut best = (f64::NEG_INFINITY, usize::MAX);
        for j in (0..n).filter(|&j| !fl.contains(j)) {
            let g = fl.gain(j);
            evaluations += 1;
            if g > best.0 {
                best = (g, j);
            }
        }
        fl.insert(best.1);
        order.push(best.1);
    }
    GreedyOutput { order, value: fl.value(), evaluations }
}

/// Heap entry: an upper bound on `j`'s gain, valid (exact) if computed in round `round`.
#[derive(Clone, Copy, Debug)]
struct Bound {
    gain: f64,
    idx: usize,
    round: usize,
}

impl PartialEq for Bound {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Bound {}
impl PartialOrd for Bound {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Bound {
    /// Larger gain first; on equal gains, the smaller index first.
    fn cmp(&self, other: &Self) -> Ordering {
        self.gain.total_cmp(&other.gain).then_with(|| other.idx.cmp(&self.idx))
    }
}

/// Lazy greedy. A popped bound that is fresh for this round dominates every other bound in
/// (gain, −index) order, and bounds only over-estimate (submodularity; also exactly in floating
/// point, since each term `max(0, s − b)` and the fixed-order sums are monotone in `b`), so the
/// pick equals naive greedy's, ties included.
fn lazy_greedy(sim: &Similarity, budget: usize) -> GreedyOutput {
    let n = sim.n();
    let mut fl = FacilityLocation::new(sim);
    let mut heap: BinaryHeap<Bound> = (0..n).map(|j| Bound { gain: fl.gain(j), idx: j, round: 0 }).collect();
    let mut evaluations = n;
    let mut order = Vec::with_capacity(budget);
    for round in 0..budget {
        loop {
            let Some(top) = heap.pop() else { unreachable!("budget ≤ n leaves candidates in the heap") };
            if top.round == round {
                fl.insert(top.idx);
                order.push(top.idx);
                break;
            }
            heap.push(Bound { gain: fl.gain(top.idx), idx: top.idx, round });
            evaluations += 1;
        }
    }
    GreedyOutput { order, value: fl.value(), evaluations }
}

/// Sample size of stochastic greedy: `⌈(n/k)·ln(1/ε)⌉`, at least 1.
pub fn stochastic_sample_size(n: usize, budget: usize, epsilon: f64) -> usize {
    let s = (n as f64 / budget as f64 * (1.0 / epsilon).ln()).ceil();
    if s.is_finite() && s >= 1.0 { s.min(usize::MAX as f64) as usize } else { 1 }
}

/// Stochastic greedy; the remaining candidates are kept in a vector and sampled with a partial
/// Fisher–Yates shuffle, so a given `rng` state gives a given selection.
fn stochastic_greedy(sim: &Similarity, budget: usize, epsilon: f64, rng: &mut impl Rng) -> GreedyOutput {
    let n = sim.n();
    let size = stochastic_sample_size(n, budget, epsilon);
    let mut fl = FacilityLocation::new(sim);
    let mut remaining: Vec<usize> = (0..n).collect();
    let mut order = Vec::with_capacity(budget);
    let mut evaluations = 0;
    for _ in 0..budget {
        let m = remaining.len();
        let s = size.min(m);
        if s < m {
            for t in 0..s {
                let u = rng.random_range(t..m);
                remaining.swap(t, u);
            }
        }
        let mut best = (f64::NEG_INFINITY, usize::MAX, 0usize);
        for (pos, &j) in remaining[..s].iter().enumerate() {
            let g = fl.gain(j);
            evaluations += 1;
            if g > best.0 || (g == best.0 && j < best.1) {
                best = (g, j, pos);
            }
        }
        fl.insert(best.1);
        order.push(best.1);
        // The explicit tie rule above makes the pick independent of the vector's order.
        remaining.swap_remove(best.2);
    }
    GreedyOutput { order, value: fl.value(), evaluations }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::distance::squared_distances;
    use crate::similarity::Kernel;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn random_sim(seed: u64, n: usize, d: usize, coarse: bool, kernel: Kernel, k: Option<usize>) -> Similarity {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let x: Vec<f32> = (0..n * d).map(|_| if coarse { rng.random_range(0..3) as f32 } else { rng.random_range(-1.0f32..1.0) }).collect();
        Similarity::from_squared_distances(squared_distances(&x, n, d).unwrap(), n, d, kernel, k).unwrap()
    }

    /// Lazy greedy selects exactly what naive greedy selects, on random data of several seeds
    /// and sizes, dense and sparse, both kernels, and on coarse data full of exact ties.
    /// Source: docs/coreset-selection.md#cost (lazy greedy selected as naive did, for both
    /// kernels).
    #[test]
    fn lazy_equals_naive() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        for seed in 0..4 {
            for &(n, d, k) in &[(30, 3, 10), (120, 8, 20), (300, 16, 64)] {
                for coarse in [false, true] {
                    for kernel in [Kernel::SubmodlibExp, Kernel::CraigMaxMinus, Kernel::Exp { scale: 0.5 }] {
                        for sparse in [None, Some(7), Some(128)] {
                            let sim = random_sim(seed * 1000 + n as u64, n, d, coarse, kernel, sparse);
                            let a = maximize(&sim, k, Optimizer::Naive, &mut rng).unwrap();
                            let b = maximize(&sim, k, Optimizer::Lazy, &mut rng).unwrap();
                            assert_eq!(a.order, b.order, "seed {seed} n {n} coarse {coarse} {kernel:?} {sparse:?}");
                            assert_eq!(a.value.to_bits(), b.value.to_bits());
                            assert!(b.evaluations <= a.evaluations + n);
                        }
                    }
                }
            }
        }
    }

    /// All-equal points: every gain ties, so the order must be 0, 1, 2, … for both.
    #[test]
    fn ties_pick_smallest_index() {
        let sim = Similarity::from_squared_distances(vec![0.0; 25], 5, 2, Kernel::SubmodlibExp, None).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        for opt in [Optimizer::Naive, Optimizer::Lazy, Optimizer::Stochastic { epsilon: 1e-9 }] {
            assert_eq!(maximize(&sim, 4, opt, &mut rng).unwrap().order, vec![0, 1, 2, 3]);
        }
    }

    /// ε → 0 makes the sample cover all remaining candidates, so stochastic greedy is naive
    /// (hence lazy) greedy. Source: docs/coreset-selection.md#selection (sample size
    /// (n/k)·log(1/ε)).
    #[test]
    fn stochastic_tiny_epsilon_equals_lazy() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for seed in 0..3 {
            for sparse in [None, Some(16)] {
                let sim = random_sim(seed, 200, 6, seed == 2, Kernel::SubmodlibExp, sparse);
                let a = maximize(&sim, 20, Optimizer::Lazy, &mut rng).unwrap();
                let b = maximize(&sim, 20, Optimizer::Stochastic { epsilon: 1e-30 }, &mut rng).unwrap();
                assert_eq!(a.order, b.order);
            }
        }
    }

    /// A real sample (ε = 0.01): deterministic for a seeded rng, the documented number of
    /// evaluations, and close to greedy's value on random data.
    #[test]
    fn stochastic_sampled_is_reproducible_and_close() {
        let sim = random_sim(9, 400, 8, false, Kernel::Exp { scale: 1.0 }, Some(32));
        let run = |seed| maximize(&sim, 40, Optimizer::Stochastic { epsilon: 0.01 }, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
        let (a, b) = (run(1), run(1));
        assert_eq!(a, b);
        assert_eq!(stochastic_sample_size(400, 40, 0.01), 47);
        assert_eq!(a.evaluations, 47 * 40);
        let lazy = maximize(&sim, 40, Optimizer::Lazy, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
        assert!(a.value >= 0.95 * lazy.value, "{} vs {}", a.value, lazy.value);
    }

    #[test]
    fn bad_budget_and_epsilon() {
        let sim = random_sim(0, 10, 2, false, Kernel::SubmodlibExp, None);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        assert_eq!(maximize(&sim, 0, Optimizer::Lazy, &mut rng).unwrap_err(), SelectError::ZeroBudget);
        assert_eq!(maximize(&sim, 11, Optimizer::Lazy, &mut rng).unwrap_err(), SelectError::BudgetTooLarge { budget: 11, n: 10 });
        assert_eq!(
            maximize(&sim, 3, Optimizer::Stochastic { epsilon: 1.0 }, &mut rng).unwrap_err(),
            SelectError::InvalidEpsilon { epsilon: 1.0 }
        );
    }
}
