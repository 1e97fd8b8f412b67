//! The one place in the workspace that names the matrix-multiply backend (`gemm`).
//!
//! All matrices are row-major `f32` slices. Transposes are expressed through strides,
//! so nothing is copied.

use std::sync::atomic::{AtomicUsize, Ordering};

/// Whether products, Adam steps and Polyak updates may be cut into pieces for the current
/// rayon pool (1 = the calling thread only).
static GEMM_THREADS: AtomicUsize = AtomicUsize::new(1);

/// Sets how many threads one matrix product, Adam step or Polyak update may use
/// (1 = no parallelism, the default). The pieces run on the current rayon pool; run the caller
/// inside it (`ThreadPool::install`) so that forking wakes no thread from outside.
///
/// This is process-wide configuration, not state: results do not depend on it (tested).
pub fn set_threads(threads: usize) {
    GEMM_THREADS.store(threads.max(1), Ordering::Relaxed);
}

/// Threads one matrix product, Adam step or Polyak update may use.
pub fn threads() -> usize {
    GEMM_THREADS.load(Ordering::Relaxed)
}

/// Whether a product is worth cutting into pieces for two threads.
///
/// Small products lose more to synchronisation than they gain. Pieces are cut again while they
/// stay large, so that a thread that ran out of work (one of the twin critics finished first, or
/// runs on a faster core) steals a quarter of its sibling's product instead of waiting for it.
fn worth_splitting(m: usize, n: usize, k: usize) -> bool {
    threads() > 1 && m * n * k >= 64 * 64 * 256 && (n >= 128 || m >= 256)
}

/// A strided view of a matrix: `elem(i, j) = data[i * rs + j * cs]`.
#[derive(Clone, Copy)]
struct View<'a> {
    data: &'a [f32],
    rs: usize,
    cs: usize,
}

thread_local! {
    /// Floating-point operations of the products this thread asked for (2·m·n·k each).
    static FLOPS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// The floating-point operations (2·m·n·k per product) of every matrix product the calling
/// thread has asked for so far, whichever threads computed the pieces. The difference of two
/// readings is the product FLOPs of the work between them: a training step's FLOP floor is
/// that count divided by [`sgemm_peak`].
pub fn flops() -> u64 {
    FLOPS.with(|f| f.get())
}

/// The measured sgemm rate of this machine [FLOP/s]: the best of `reps` timed `n×n×n`
/// products through the same kernels (and [`threads`]) as training, after one untimed call.
/// The paper-size update's products are smaller (256×261×256), so its ratio to this floor
/// includes their lower efficiency: that is the point of the ratio.
pub fn sgemm_peak(n: usize, reps: usize) -> f64 {
    let a: Vec<f32> = (0..n * n).map(|i| ((i * 7919 % 1000) as f32 - 500.0) / 1000.0).collect();
    let mut out = vec![0.0f32; n * n];
    x_w(n, n, n, &a, &a, &mut out);
    let best = (0..reps.max(1))
        .map(|_| {
            let t = std::time::Instant::now();
            x_w(n, n, n, &a, &a, &mut out);
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min);
    2.0 * (n * n * n) as f64 / best.max(1e-12)
}

/// `dst[m×n] (=|+=) lhs[m×k] · rhs[k×n]`, with `dst` row-major and contiguous.
fn product(m: usize, n: usize, k: usize, dst: &mut [f32], accumulate: bool, lhs: View, rhs: View) {
    assert!(dst.len() >= m * n, "dst too small");
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !accumulate {
            dst[..m * n].fill(0.0);
        }
        return;
    }
    let need = |v: &View, r: usize, c: usize| (r - 1) * v.rs + (c - 1) * v.cs < v.data.len();
    assert!(need(&lhs, m, k), "lhs too small");
    assert!(need(&rhs, k, n), "rhs too small");
    FLOPS.with(|f| f.set(f.get() + 2 * (m * n * k) as u64));
    split(m, n, k, Dst(dst.as_mut_ptr()), n, accumulate, lhs, rhs);
}

/// `dst[m×n] (=|+=) lhs · rhs`, cut into independent halves of `dst` on two threads while
/// [`worth_splitting`] says so. gemm's own thread pool costs more than it gains at these sizes
/// (measured with `bench update`), and its block size along `k` depends on `k` alone, so the
/// pieces sum in the same order as one call: the result is bit-identical to one thread's.
#[allow(clippy::too_many_arguments)]
fn split(m: usize, n: usize, k: usize, dst: Dst, dst_rs: usize, accumulate: bool, lhs: View, rhs: View) {
    if !worth_splitting(m, n, k) {
        return kernel(m, n, k, dst, dst_rs, accumulate, lhs, rhs);
    }
    // gemm computes a row-major product as its transpose, so our columns are its rows, packed
    // in panels of 64 (AVX-512): cutting columns at multiples of 64 packs nothing twice and
    // leaves no ragged panels. Rows (its 6-wide columns) are cut only when columns are few.
    if n >= 128 {
        let h = (n / 2 / 64 * 64).max(64);
        let (rhs_hi, dst_hi) = (View { data: &rhs.data[h * rhs.cs..], ..rhs }, dst.offset(h));
        rayon::join(|| split(m, h, k, dst, dst_rs, accumulate, lhs, rhs), || split(m, n - h, k, dst_hi, dst_rs, accumulate, lhs, rhs_hi));
    } else {
        let h = (m / 2 / 6 * 6).max(6);
        let (lhs_hi, dst_hi) = (View { data: &lhs.data[h * lhs.rs..], ..lhs }, dst.offset(h * dst_rs));
        rayon::join(|| split(h, n, k, dst, dst_rs, accumulate, lhs, rhs), || split(m - h, n, k, dst_hi, dst_rs, accumulate, lhs_hi, rhs));
    }
}

/// The destination of one product: a raw pointer, so that two threads can write disjoint
/// (possibly interleaved) parts of the same row-major matrix.
#[derive(Clone, Copy)]
struct Dst(*mut f32);

// SAFETY: `product` hands each thread a disjoint set of destination elements.
unsafe impl Send for Dst {}
unsafe impl Sync for Dst {}

impl Dst {
    fn offset(self, by: usize) -> Dst {
        // SAFETY: callers stay inside the destination checked by `product`.
        Dst(unsafe { self.0.add(by) })
    }
}

/// `dst[m×n] (=|+=) lhs · rhs` on the calling thread; `dst` has row stride `dst_rs`.
#[allow(clippy::too_many_arguments)]
fn kernel(m: usize, n: usize, k: usize, dst: Dst, dst_rs: usize, accumulate: bool, lhs: View, rhs: View) {
    if m == 0 || n == 0 {
        return;
    }
    // SAFETY: `product` checked that every index of `lhs`, `rhs` and the `m×n` block of `dst`
    // (row stride `dst_rs`) lies inside its slice; `dst` does not alias `lhs` or `rhs`, and
    // concurrent calls write disjoint elements.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.0,
            1,
            dst_rs as isize,
            accumulate,
            lhs.data.as_ptr(),
            lhs.cs as isize,
            lhs.rs as isize,
            rhs.data.as_ptr(),
            rhs.cs as isize,
            rhs.rs as isize,
            if accumulate { 1.0 } else { 0.0 },
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

/// `out[b×n] = x[b×k] · w[k×n]` (a linear layer's forward; `w` is the weight in the
/// `[in × out]` layout of [`crate::Mlp`]).
///
/// gemm computes the transposed product and needs its left operand, here `w`, with unit row
/// stride; in this layout it reads `w` in place instead of repacking it at every call, which at
/// training batch sizes cost as much as a quarter of an update (docs/nn-engine.md).
pub fn x_w(b: usize, k: usize, n: usize, x: &[f32], w: &[f32], out: &mut [f32]) {
    product(b, n, k, out, false, View { data: x, rs: k, cs: 1 }, View { data: w, rs: n, cs: 1 });
}

/// `out[k×n] (=|+=) x[b×k]ᵀ · dy[b×n]` (a linear layer's weight gradient, `[in × out]`).
pub fn xt_dy(b: usize, k: usize, n: usize, x: &[f32], dy: &[f32], out: &mut [f32], accumulate: bool) {
    product(k, n, b, out, accumulate, View { data: x, rs: 1, cs: k }, View { data: dy, rs: n, cs: 1 });
}

/// `out[b×k] = dy[b×n] · w[k×n]ᵀ` (a linear layer's input gradient).
pub fn dy_wt(b: usize, n: usize, k: usize, dy: &[f32], w: &[f32], out: &mut [f32]) {
    product(b, k, n, out, false, View { data: dy, rs: n, cs: 1 }, View { data: w, rs: 1, cs: n });
}

/// `out[b×(k−r0)] = dy[b×n] · w[r0..k, :]ᵀ` (the input gradient of the inputs `r0..k` only).
pub fn dy_wt_rows(b: usize, n: usize, k: usize, r0: usize, dy: &[f32], w: &[f32], out: &mut [f32]) {
    dy_wt(b, n, k - r0, dy, &w[r0 * n..], out);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(m: usize, n: usize, k: usize, a: impl Fn(usize, usize) -> f32, b: impl Fn(usize, usize) -> f32) -> Vec<f32> {
        let mut out = vec![0.0; m * n];
        for i in 0..m {
            for j in 0..n {
                out[i * n + j] = (0..k).map(|p| a(i, p) * b(p, j)).sum();
            }
        }
        out
    }

    fn close(a: &[f32], b: &[f32]) {
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < 1e-4 * (1.0 + y.abs()), "{x} vs {y}");
        }
    }

    #[test]
    fn the_three_products_match_naive_loops() {
        let (b, k, n) = (7, 5, 3);
        let x: Vec<f32> = (0..b * k).map(|i| (i as f32 * 0.37).sin()).collect();
        // The weight in the [in × out] layout: w[p * n + j] is input p's weight to output j.
        let w: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
        let dy: Vec<f32> = (0..b * n).map(|i| (i as f32 * 0.53).sin()).collect();

        let mut out = vec![0.0; b * n];
        x_w(b, k, n, &x, &w, &mut out);
        close(&out, &naive(b, n, k, |i, p| x[i * k + p], |p, j| w[p * n + j]));

        let mut gw = vec![1.0; k * n];
        xt_dy(b, k, n, &x, &dy, &mut gw, false);
        let want = naive(k, n, b, |i, p| x[p * k + i], |p, j| dy[p * n + j]);
        close(&gw, &want);
        xt_dy(b, k, n, &x, &dy, &mut gw, true);
        close(&gw, &want.iter().map(|v| 2.0 * v).collect::<Vec<_>>());

        let mut gx = vec![0.0; b * k];
        dy_wt(b, n, k, &dy, &w, &mut gx);
        close(&gx, &naive(b, k, n, |i, p| dy[i * n + p], |p, j| w[j * n + p]));
        let mut tail = vec![0.0; b * 2];
        dy_wt_rows(b, n, k, 3, &dy, &w, &mut tail);
        close(&tail, &naive(b, 2, n, |i, p| dy[i * n + p], |p, j| w[(3 + j) * n + p]));
    }

    /// Splitting a product across two threads must not change a single bit.
    #[test]
    fn two_threads_give_the_same_bits_as_one() {
        let (b, k, n) = (256, 259, 256);
        let x: Vec<f32> = (0..b * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let w: Vec<f32> = (0..n * k).map(|i| (i as f32 * 0.11).cos()).collect();
        let dy: Vec<f32> = (0..b * n).map(|i| (i as f32 * 0.53).sin()).collect();
        let run = |threads: usize| {
            set_threads(threads);
            let (mut y, mut gw, mut gx) = (vec![0.0; b * n], vec![0.5; n * k], vec![0.0; b * k]);
            x_w(b, k, n, &x, &w, &mut y);
            xt_dy(b, k, n, &x, &dy, &mut gw, true);
            dy_wt(b, n, k, &dy, &w, &mut gx);
            set_threads(1);
            (y, gw, gx)
        };
        let (one, two) = (run(1), run(2));
        assert!(one.0 == two.0 && one.1 == two.1 && one.2 == two.2);
        let mut y = vec![0.0; b * n];
        x_w(b, k, n, &x, &w, &mut y);
        assert_eq!(y, one.0);
        // Few columns and many rows: the rows are cut instead.
        let (b2, n2) = (2 * b, 40);
        let x2: Vec<f32> = x.iter().chain(&x).copied().collect();
        let row_cut = |threads: usize| {
            set_threads(threads);
            let mut y = vec![0.0; b2 * n2];
            x_w(b2, k, n2, &x2, &w[..n2 * k], &mut y);
            set_threads(1);
            y
        };
        assert_eq!(row_cut(1), row_cut(2));
    }
}
