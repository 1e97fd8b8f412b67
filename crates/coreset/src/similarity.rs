//! Similarity kernels and the dense / kNN-sparse similarity matrices facility location runs on.

use crate::SelectError;

/// How a Euclidean distance `d` (plain, **not** squared) becomes a similarity `s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kernel {
    /// submodlib's `euclidean_similarity`: `s = exp(−d / D)` with `D` the feature dimension
    /// (768 in DDPG-S, #classes in CREST). **The default** of both CREST and DDPG-S
    /// (docs/coreset-selection.md#selection). Nearly flat when distances are much smaller than `D`
    /// (#cost there).
    SubmodlibExp,
    /// `s = exp(−d / scale)` with an explicit scale (more contrast than `SubmodlibExp` when
    /// distances are small, docs/coreset-selection.md#cost, "Kernel scale"). `scale` must be finite
    /// and > 0.
    Exp {
        /// The length scale replacing `D`.
        scale: f32,
    },
    /// CRAIG / apricot: `s = max d − d`, with the maximum over all pairs of the set
    /// (docs/coreset-selection.md#selection).
    CraigMaxMinus,
}

impl Kernel {
    /// Checks the kernel's parameters.
    pub fn validate(self) -> Result<(), SelectError> {
        match self {
            Self::Exp { scale } if !(scale.is_finite() && scale > 0.0) => Err(SelectError::InvalidKernelScale { scale }),
            _ => Ok(()),
        }
    }

    /// The value the kernel maps `d` to, given the dimension and the set's maximum distance.
    #[inline]
    pub fn eval(self, d: f32, dim: usize, max_d: f32) -> f32 {
        match self {
            Self::SubmodlibExp => (-d * (1.0 / dim as f32)).exp(),
            Self::Exp { scale } => (-d / scale).exp(),
            Self::CraigMaxMinus => max_d - d,
        }
    }
}

/// A kNN-sparse similarity matrix: row `i` keeps the similarities to its `K` nearest points
/// (itself included), every other entry is 0. Stored both by row (`i → its neighbours j`) and
/// by column (`j → the rows i that keep j`), each list in ascending index order for the column
/// side.
#[derive(Clone, Debug)]
pub struct SparseSim {
    /// Number of points.
    pub n: usize,
    /// Row `i`'s entries are `row_idx/row_val[row_ptr[i]..row_ptr[i+1]]` (self first).
    pub row_ptr: Vec<usize>,
    /// Column index of each row entry.
    pub row_idx: Vec<u32>,
    /// Similarity of each row entry.
    pub row_val: Vec<f32>,
    /// Column `j`'s entries are `col_idx/col_val[col_ptr[j]..col_ptr[j+1]]`, rows ascending.
    pub col_ptr: Vec<usize>,
    /// Row index of each column entry.
    pub col_idx: Vec<u32>,
    /// Similarity of each column entry.
    pub col_val: Vec<f32>,
}

/// The similarity matrix `s_ij` (row `i` = the point being represented, column `j` = the
/// candidate representative).
#[derive(Clone, Debug)]
pub enum Similarity {
    /// All `n²` entries, row-major. Symmetric (both kernels are symmetric in `d`), so column
    /// `j` equals row `j`, which the optimisers use for contiguous access.
    Dense {
        /// Number of points.
        n: usize,
        /// `s[i·n + j]`.
        s: Vec<f32>,
    },
    /// Top-`K` per row (docs/coreset-selection.md#selection: submodlib sparse mode,
    /// `num_neighbors = 128`).
    Sparse(SparseSim),
}

impl Similarity {
    /// Number of points.
    pub fn n(&self) -> usize {
        match self {
            Self::Dense { n, .. } => *n,
            Self::Sparse(s) => s.n,
        }
    }

    /// `s_ij` (0 outside a sparse row's kept entries). O(1) dense, O(K) sparse.
    pub fn get(&self, i: usize, j: usize) -> f32 {
        match self {
            Self::Dense { n, s } => s[i * n + j],
            Self::Sparse(sp) => {
                let r = sp.row_ptr[i]..sp.row_ptr[i + 1];
                sp.row_idx[r.clone()].iter().position(|&c| c as usize == j).map_or(0.0, |p| sp.row_val[r.start + p])
            }
        }
    }

    /// Builds the matrix from squared distances (n × n, symmetric, diagonal 0), consuming them.
    ///
    /// `sparse_k = None` keeps every entry; `Some(K)` keeps, per row, the point itself plus its
    /// `K − 1` nearest others (ties broken by the smaller index), like submodlib's per-row
    /// top-K heap; `K ≥ n` keeps everything (still stored sparse). The top-K similarities are
    /// the K smallest distances for every kernel here (all decrease with `d`).
    pub fn from_squared_distances(
        sq: Vec<f32>,
        n: usize,
        dim: usize,
        kernel: Kernel,
        sparse_k: Option<usize>,
    ) -> Result<Self, SelectError> {
        kernel.validate()?;
        if sq.len() != n * n {
            return Err(SelectError::ShapeMismatch { len: sq.len(), n, dim: n });
        }
        if n == 0 {
            return Err(SelectError::EmptySet);
        }
        let max_d = max_distance(&sq, kernel);
        match sparse_k {
            None => {
                let mut s = sq;
                s.iter_mut().for_each(|v| *v = kernel.eval(v.sqrt(), dim, max_d));
                Ok(Self::Dense { n, s })
            }
            Some(0) => Err(SelectError::InvalidSparseK),
            Some(k) => Ok(Self::Sparse(knn_sparse(&sq, n, dim, kernel, max_d, k.min(n)))),
        }
    }
}

/// The set's maximum distance, for [`Kernel::CraigMaxMinus`] (0 for the other kernels, which
/// ignore it).
fn max_distance(sq: &[f32], kernel: Kernel) -> f32 {
    match kernel {
        Kernel::CraigMaxMinus => sq.iter().fold(0.0f32, |m, &v| m.max(v)).sqrt(),
        _ => 0.0,
    }
}

/// [`max_distance`] reading only the upper triangle (diagonal included) of `sq` (`n × n`).
fn max_distance_upper(sq: &[f32], n: usize, kernel: Kernel) -> f32 {
    match kernel {
        Kernel::CraigMaxMinus => {
            (0..n).map(|i| sq[i * n + i..(i + 1) * n].iter().fold(0.0f32, |m, &v| m.max(v))).fold(0.0, f32::max).sqrt()
        }
        _ => 0.0,
    }
}

/// [`Similarity::from_squared_distances`] with `sparse_k = Some(k)`, into reused buffers,
/// reading only the upper triangle (diagonal included) of `sq` (`n × n` squared distances,
/// diagonal 0; the lower triangle may hold anything), so the caller need not mirror it.
/// `n ≥ 1`, `k ≥ 1`, and the kernel must be valid (internal; [`crate::Workspace`] checks all of it).
pub(crate) fn sparse_from_upper_into(
    sq: &[f32],
    n: usize,
    dim: usize,
    kernel: Kernel,
    k: usize,
    out: &mut SparseSim,
    scratch: &mut KnnScratch,
) {
    knn_sparse_into(sq, n, dim, kernel, max_distance_upper(sq, n, kernel), k.min(n), out, scratch);
}

/// Sort key of a candidate: squared distance bits (monotone for non-negative floats), then index.
#[inline]
fn key(d: f32, j: usize) -> u64 {
    ((d.to_bits() as u64) << 32) | j as u64
}

/// Rows handled together: row `i`'s entries left of the diagonal are column `i` of the upper
/// triangle, so `ROWS` consecutive rows read one cache line of each row above them.
const ROWS: usize = 16;

fn knn_sparse(sq: &[f32], n: usize, dim: usize, kernel: Kernel, max_d: f32, k: usize) -> SparseSim {
    let mut out = SparseSim::empty();
    knn_sparse_into(sq, n, dim, kernel, max_d, k, &mut out, &mut KnnScratch::default());
    out
}

/// Reusable buffers of the kNN sparsification.
#[derive(Clone, Debug, Default)]
pub(crate) struct KnnScratch {
    idx: Vec<u32>,
    sample: Vec<u32>,
    cand: Vec<u64>,
    fill: Vec<usize>,
    /// `strip[j·ROWS + r] = sq[j][i0 + r]`: the block's rows left of the diagonal, column-major.
    strip: Vec<f32>,
    /// Per row of the block: the indices `j < i0` whose distance passes the row's threshold.
    left: Vec<Vec<u32>>,
}

impl SparseSim {
    /// A matrix over no points, whose buffers [`knn_sparse_into`] fills (and reuses).
    pub(crate) fn empty() -> Self {
        Self {
            n: 0,
            row_ptr: Vec::new(),
            row_idx: Vec::new(),
            row_val: Vec::new(),
            col_ptr: Vec::new(),
            col_idx: Vec::new(),
            col_val: Vec::new(),
        }
    }
}

/// The kNN sparsification of `sq` (`n × n`, symmetric, diagonal 0, of which only the upper
/// triangle is read) with `1 ≤ k ≤ n` into `out`, reusing its buffers and `scratch`.
///
/// Per row, the `k − 1` nearest others are selected exactly (ties by index): a strided sample
/// of the row gives a distance threshold that keeps ~1.5·(k − 1) candidates, the exact
/// selection runs on those only, and a row whose threshold keeps too few falls back to all
/// points. Rows go in blocks of [`ROWS`]: the block's entries left of the diagonal are copied
/// from the columns above it once, and filtered for all rows of the block at once.
#[allow(clippy::too_many_arguments)]
fn knn_sparse_into(sq: &[f32], n: usize, dim: usize, kernel: Kernel, max_d: f32, k: usize, out: &mut SparseSim, scratch: &mut KnnScratch) {
    let others = k - 1;
    let SparseSim { n: out_n, row_ptr, row_idx, row_val, col_ptr, col_idx, col_val } = out;
    *out_n = n;
    row_ptr.clear();
    row_idx.clear();
    row_val.clear();
    row_ptr.reserve(n + 1);
    row_idx.reserve(n * k);
    row_val.reserve(n * k);
    row_ptr.push(0);
    let KnnScratch { idx, sample, cand, fill, strip, left } = scratch;
    left.resize_with(ROWS, Vec::new);
    if idx.len() < n + 32 {
        idx.resize(n + 32, 0);
    }
    strip.resize(n * ROWS, 0.0);
    let self_val = kernel.eval(0.0, dim, max_d);
    for i0 in (0..n).step_by(ROWS) {
        let i1 = (i0 + ROWS).min(n);
        for j in 0..i1 - 1 {
            let c0 = i0.max(j + 1);
            if c0 == i0 && i1 - i0 == ROWS {
                // Fixed length: an inlined 64-byte copy rather than a `memmove` call.
                let src: &[f32; ROWS] = sq[j * n + i0..j * n + i1].try_into().expect("ROWS floats");
                strip[j * ROWS..(j + 1) * ROWS].copy_from_slice(src);
            } else {
                strip[j * ROWS + c0 - i0..j * ROWS + i1 - i0].copy_from_slice(&sq[j * n + c0..j * n + i1]);
            }
        }
        let row = |i: usize| Row { strip: &strip[..], r: i - i0, i, hi: &sq[i * n + i..(i + 1) * n] };
        // Each row's threshold, then the entries left of the block through all thresholds at once.
        let mut thresholds = [None; ROWS];
        if others > 0 {
            for i in i0..i1 {
                thresholds[i - i0] = threshold(row(i), others, sample);
            }
        }
        filter_left(strip, i0, i1 - i0, &thresholds, left);
        for i in i0..i1 {
            row_idx.push(i as u32);
            row_val.push(self_val);
            if others > 0 {
                let rw = row(i);
                select_nearest(rw, others, thresholds[i - i0], &left[i - i0], idx, cand);
                for &c in &cand[..others] {
                    let j = (c & 0xffff_ffff) as usize;
                    row_idx.push(j as u32);
                    row_val.push(kernel.eval(rw.get(j).sqrt(), dim, max_d));
                }
            }
            row_ptr.push(row_idx.len());
        }
    }
    // Column side by counting sort; rows are visited in ascending order, so each column list
    // ends up sorted by row.
    col_ptr.clear();
    col_ptr.resize(n + 1, 0);
    for &j in row_idx.iter() {
        col_ptr[j as usize + 1] += 1;
    }
    for j in 0..n {
        col_ptr[j + 1] += col_ptr[j];
    }
    fill.clear();
    fill.extend_from_slice(col_ptr);
    col_idx.clear();
    col_idx.resize(row_idx.len(), 0);
    col_val.clear();
    col_val.resize(row_idx.len(), 0.0);
    for i in 0..n {
        for e in row_ptr[i]..row_ptr[i + 1] {
            let j = row_idx[e] as usize;
            col_idx[fill[j]] = i as u32;
            col_val[fill[j]] = row_val[e];
            fill[j] += 1;
        }
    }
}

/// Writes into `idx` the indices `j` (ascending) with `row[j].to_bits() ≤ t`; returns their
/// count. `idx` must hold at least `row.len() + 16` entries.
fn filter_le(row: &[f32], t: u32, idx: &mut [u32]) -> usize {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: AVX-512F is present; `idx` is long enough (checked inside).
        return unsafe { filter_le_avx512(row, t, idx) };
    }
    let mut c = 0;
    for (j, &v) in row.iter().enumerate() {
        idx[c] = j as u32;
        c += (v.to_bits() <= t) as usize;
    }
    c
}

/// [`filter_le`] with AVX-512 compress stores, 16 entries a step.
///
/// # Safety
/// The CPU must support AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn filter_le_avx512(row: &[f32], t: u32, idx: &mut [u32]) -> usize {
    use std::arch::x86_64::*;
    assert!(idx.len() >= row.len() + 16 && row.len() <= u32::MAX as usize, "filter_le: idx too short");
    let tv = _mm512_set1_epi32(t as i32);
    let step = _mm512_set1_epi32(16);
    let mut jv = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
    let mut c = 0;
    let mut chunks = row.chunks_exact(16);
    for ch in &mut chunks {
        // SAFETY: `ch` holds 16 floats; at most 16 indices are stored at `c ≤ j < row.len()`,
        // inside `idx` (asserted above).
        unsafe {
            let v = _mm512_loadu_si512(ch.as_ptr().cast());
            let m = _mm512_cmple_epu32_mask(v, tv);
            _mm512_mask_compressstoreu_epi32(idx.as_mut_ptr().add(c).cast(), m, jv);
            c += m.count_ones() as usize;
        }
        jv = _mm512_add_epi32(jv, step);
    }
    let base = row.len() - chunks.remainder().len();
    for (j, &v) in chunks.remainder().iter().enumerate() {
        idx[c] = (base + j) as u32;
        c += (v.to_bits() <= t) as usize;
    }
    c
}

/// One row `i` of the distance matrix: its entries left of the diagonal in column `r` of the
/// block's strip, the rest (`hi`, from the diagonal on) in the upper triangle.
#[derive(Clone, Copy)]
struct Row<'a> {
    strip: &'a [f32],
    r: usize,
    i: usize,
    hi: &'a [f32],
}

impl Row<'_> {
    fn len(&self) -> usize {
        self.i + self.hi.len()
    }
    fn get(&self, j: usize) -> f32 {
        if j < self.i { self.strip[j * ROWS + self.r] } else { self.hi[j - self.i] }
    }
}

/// The distance threshold of a row's candidates (as f32 bits), from a strided sample; `None`
/// where the row is too short for sampling to pay or the sample cannot rank `m`.
fn threshold(row: Row, m: usize, sample: &mut Vec<u32>) -> Option<u32> {
    const STEP: usize = 8;
    let (n, i) = (row.len(), row.i);
    let others = n - 1;
    if m >= others || others < 512 {
        return None;
    }
    sample.clear();
    sample.extend((0..i).step_by(STEP).map(|j| row.strip[j * ROWS + row.r].to_bits()));
    let first_hi = i.div_ceil(STEP) * STEP;
    sample.extend((first_hi..n).step_by(STEP).filter(|&j| j != i).map(|j| row.hi[j - i].to_bits()));
    // Expected sample rank of the m-th nearest, with margin.
    let r = ((m as f64 * sample.len() as f64 / others as f64) * 1.5) as usize + 4;
    // Non-negative f32 order = bit-pattern order.
    (r < sample.len()).then(|| *sample.select_nth_unstable(r).1)
}

/// `left[r]` = the indices `j < i0` (ascending) whose distance to row `i0 + r` is within that
/// row's threshold, for every row of the block that has one.
fn filter_left(strip: &[f32], i0: usize, rows: usize, thresholds: &[Option<u32>; ROWS], left: &mut [Vec<u32>]) {
    left.iter_mut().for_each(Vec::clear);
    let t: [u32; ROWS] = std::array::from_fn(|r| thresholds[r].filter(|_| r < rows).unwrap_or(0));
    let active: u32 = (0..rows).filter(|&r| thresholds[r].is_some()).map(|r| 1u32 << r).sum();
    if active == 0 {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: AVX-512F is present; `strip` holds `i0 · ROWS` floats (checked inside).
        return unsafe { filter_left_avx512(strip, i0, &t, active, left) };
    }
    for j in 0..i0 {
        let col = &strip[j * ROWS..(j + 1) * ROWS];
        for (r, l) in left.iter_mut().enumerate().filter(|(r, _)| active & (1 << r) != 0) {
            if col[r].to_bits() <= t[r] {
                l.push(j as u32);
            }
        }
    }
}

/// [`filter_left`] comparing all `ROWS` rows of one column `j` in one AVX-512 instruction.
///
/// # Safety
/// The CPU must support AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn filter_left_avx512(strip: &[f32], i0: usize, t: &[u32; ROWS], active: u32, left: &mut [Vec<u32>]) {
    use std::arch::x86_64::*;
    assert!(strip.len() >= i0 * ROWS && left.len() >= ROWS, "filter_left: short buffers");
    // SAFETY: `t` holds 16 u32s.
    let tv = unsafe { _mm512_loadu_si512(t.as_ptr().cast()) };
    for j in 0..i0 {
        // SAFETY: column j of the strip is inside it (asserted above).
        let v = unsafe { _mm512_loadu_si512(strip.as_ptr().add(j * ROWS).cast()) };
        let mut m = _mm512_cmple_epu32_mask(v, tv) as u32 & active;
        while m != 0 {
            left[m.trailing_zeros() as usize].push(j as u32);
            m &= m - 1;
        }
    }
}

/// Leaves in `cand[..m]` the keys of the `m` nearest points `j ≠ i` of `row` (exact, ties by
/// index), from the candidates within threshold `t` (`left`: those left of the block, already
/// filtered), or from all points where there is no threshold or it keeps too few.
fn select_nearest(row: Row, m: usize, t: Option<u32>, left: &[u32], idx: &mut [u32], cand: &mut Vec<u64>) {
    let (n, i) = (row.len(), row.i);
    cand.clear();
    if let Some(t) = t {
        // Ascending j: left of the block, the block left of the diagonal, then the rest.
        let i0 = i - row.r;
        cand.extend(left.iter().map(|&j| key(row.get(j as usize), j as usize)));
        cand.extend((i0..i).map(|j| (j, row.get(j))).filter(|&(_, v)| v.to_bits() <= t).map(|(j, v)| key(v, j)));
        let c = filter_le(row.hi, t, idx);
        cand.extend(idx[..c].iter().map(|&j| j as usize + i).filter(|&j| j != i).map(|j| key(row.hi[j - i], j)));
        if cand.len() > m {
            cand.select_nth_unstable(m - 1);
            return;
        } else if cand.len() == m {
            return;
        }
        cand.clear();
    }
    cand.extend((0..n).filter(|&j| j != i).map(|j| key(row.get(j), j)));
    if m < cand.len() {
        cand.select_nth_unstable(m - 1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::distance::{squared_distances, squared_distances_with};
    use crate::gram::KernelPath;
    use rand::{Rng, SeedableRng};

    /// submodlib `euclidean_similarity` on its own test features (helper.cpp `main`:
    /// (4.5,13.5), (5,13.5), (5.5,13.5)): d = 0.5 and 1.0, D = 2, so s = e^(−0.25), e^(−0.5).
    /// CRAIG: max d − d = 1 − d. Source: docs/coreset-selection.md#selection (both kernels).
    #[test]
    fn kernel_values_by_hand() {
        let x = [4.5f32, 13.5, 5.0, 13.5, 5.5, 13.5];
        // The f32 product is exact on these values (the AMX path rounds 4.5/13.5 to 24 bits).
        let sq = squared_distances_with(&x, 3, 2, KernelPath::Portable).unwrap();
        let s = Similarity::from_squared_distances(sq.clone(), 3, 2, Kernel::SubmodlibExp, None).unwrap();
        let want =
            [[1.0, (-0.25f64).exp(), (-0.5f64).exp()], [(-0.25f64).exp(), 1.0, (-0.25f64).exp()], [(-0.5f64).exp(), (-0.25f64).exp(), 1.0]];
        for (i, row) in want.iter().enumerate() {
            for (j, &w) in row.iter().enumerate() {
                assert!((s.get(i, j) as f64 - w).abs() < 1e-6, "exp ({i},{j})");
            }
        }
        let c = Similarity::from_squared_distances(sq.clone(), 3, 2, Kernel::CraigMaxMinus, None).unwrap();
        let want_c = [[1.0, 0.5, 0.0], [0.5, 1.0, 0.5], [0.0, 0.5, 1.0]];
        for (i, row) in want_c.iter().enumerate() {
            for (j, &w) in row.iter().enumerate() {
                assert!((c.get(i, j) as f64 - w).abs() < 1e-6, "craig ({i},{j})");
            }
        }
        let e = Similarity::from_squared_distances(sq, 3, 2, Kernel::Exp { scale: 0.5 }, None).unwrap();
        assert!((e.get(0, 2) as f64 - (-2.0f64).exp()).abs() < 1e-6);
    }

    /// Sparse kNN keeps self plus the K − 1 nearest others, exactly (against a full sort),
    /// with consistent row and column views. Source: docs/coreset-selection.md#selection (row i
    /// keeps its 128 largest similarities, its own entry s_ii = 1 included).
    #[test]
    fn sparse_knn_keeps_self_and_k_neighbours() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for &(n, d, k) in &[(600, 8, 128), (1000, 4, 17), (50, 3, 128), (700, 2, 1)] {
            // Coarse values make distance ties common.
            let x: Vec<f32> = (0..n * d).map(|_| rng.random_range(0..6) as f32).collect();
            let sq = squared_distances(&x, n, d).unwrap();
            let sim = Similarity::from_squared_distances(sq.clone(), n, d, Kernel::SubmodlibExp, Some(k)).unwrap();
            let Similarity::Sparse(s) = &sim else { unreachable!() };
            let kk = k.min(n);
            for i in 0..n {
                let r = s.row_ptr[i]..s.row_ptr[i + 1];
                assert_eq!(r.len(), kk);
                assert_eq!(s.row_idx[r.start] as usize, i, "self first");
                assert_eq!(s.row_val[r.start], 1.0);
                let mut got: Vec<usize> = s.row_idx[r.start + 1..r.end].iter().map(|&j| j as usize).collect();
                got.sort_unstable();
                let mut all: Vec<(u32, usize)> = (0..n).filter(|&j| j != i).map(|j| (sq[i * n + j].to_bits(), j)).collect();
                all.sort_unstable();
                let mut want: Vec<usize> = all[..kk - 1].iter().map(|&(_, j)| j).collect();
                want.sort_unstable();
                assert_eq!(got, want, "row {i}");
            }
            for j in 0..n {
                let c = s.col_ptr[j]..s.col_ptr[j + 1];
                assert!(s.col_idx[c.clone()].windows(2).all(|w| w[0] < w[1]));
                for e in c {
                    let i = s.col_idx[e] as usize;
                    assert_eq!(sim.get(i, j).to_bits(), s.col_val[e].to_bits());
                }
            }
        }
    }

    #[test]
    fn bad_kernel_parameters() {
        let sq = vec![0.0; 4];
        assert_eq!(
            Similarity::from_squared_distances(sq.clone(), 2, 1, Kernel::Exp { scale: 0.0 }, None).unwrap_err(),
            SelectError::InvalidKernelScale { scale: 0.0 }
        );
        assert_eq!(Similarity::from_squared_distances(sq, 2, 1, Kernel::SubmodlibExp, Some(0)).unwrap_err(), SelectError::InvalidSparseK);
    }
}
