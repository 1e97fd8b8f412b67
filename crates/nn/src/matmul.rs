//! The one place in the workspace that names the matrix-multiply backend (`gemm`).
//!
//! All matrices are row-major `f32` slices. Transposes are expressed through strides,
//! so nothing is copied.

use std::sync::atomic::{AtomicUsize, Ordering};

/// Threads `gemm` may use for one product (1 = the calling thread only).
static GEMM_THREADS: AtomicUsize = AtomicUsize::new(1);

/// Sets how many threads one matrix product may use (1 = no parallelism, the default).
///
/// This is process-wide configuration, not state: results do not depend on it.
pub fn set_threads(threads: usize) {
    GEMM_THREADS.store(threads.max(1), Ordering::Relaxed);
}

/// Threads one matrix product may use.
pub fn threads() -> usize {
    GEMM_THREADS.load(Ordering::Relaxed)
}

fn parallelism(m: usize, n: usize, k: usize) -> gemm::Parallelism {
    let t = threads();
    // Small products lose more to synchronisation than they gain, and a product that already
    // runs on a pool thread (e.g. one of the twin critics) leaves the other threads to its sibling.
    if t <= 1 || m * n * k < 64 * 64 * 64 || rayon::current_thread_index().is_some() {
        gemm::Parallelism::None
    } else {
        gemm::Parallelism::Rayon(t)
    }
}

/// A strided view of a matrix: `elem(i, j) = data[i * rs + j * cs]`.
#[derive(Clone, Copy)]
struct View<'a> {
    data: &'a [f32],
    rs: usize,
    cs: usize,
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
    // SAFETY: the asserts above keep every index the kernel touches inside the three slices,
    // and `dst` is borrowed mutably, so it cannot alias `lhs` or `rhs`.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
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
            parallelism(m, n, k),
        );
    }
}

/// `out[b×n] = x[b×k] · w[n×k]ᵀ` (a linear layer's forward, PyTorch weight layout).
pub fn x_wt(b: usize, k: usize, n: usize, x: &[f32], w: &[f32], out: &mut [f32]) {
    product(b, n, k, out, false, View { data: x, rs: k, cs: 1 }, View { data: w, rs: 1, cs: k });
}

/// `out[n×k] (=|+=) dy[b×n]ᵀ · x[b×k]` (a linear layer's weight gradient).
pub fn dyt_x(b: usize, n: usize, k: usize, dy: &[f32], x: &[f32], out: &mut [f32], accumulate: bool) {
    product(n, k, b, out, accumulate, View { data: dy, rs: 1, cs: n }, View { data: x, rs: k, cs: 1 });
}

/// `out[b×k] = dy[b×n] · w[n×k]` (a linear layer's input gradient).
pub fn dy_w(b: usize, n: usize, k: usize, dy: &[f32], w: &[f32], out: &mut [f32]) {
    product(b, k, n, out, false, View { data: dy, rs: n, cs: 1 }, View { data: w, rs: k, cs: 1 });
}

/// `out[b×(k−c0)] = dy[b×n] · w[n×k][:, c0..]` (the input gradient of the columns `c0..k` only).
pub fn dy_w_cols(b: usize, n: usize, k: usize, c0: usize, dy: &[f32], w: &[f32], out: &mut [f32]) {
    product(b, k - c0, n, out, false, View { data: dy, rs: n, cs: 1 }, View { data: &w[c0..], rs: k, cs: 1 });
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
        let w: Vec<f32> = (0..n * k).map(|i| (i as f32 * 0.11).cos()).collect();
        let dy: Vec<f32> = (0..b * n).map(|i| (i as f32 * 0.53).sin()).collect();

        let mut out = vec![0.0; b * n];
        x_wt(b, k, n, &x, &w, &mut out);
        close(&out, &naive(b, n, k, |i, p| x[i * k + p], |p, j| w[j * k + p]));

        let mut gw = vec![1.0; n * k];
        dyt_x(b, n, k, &dy, &x, &mut gw, false);
        let want = naive(n, k, b, |i, p| dy[p * n + i], |p, j| x[p * k + j]);
        close(&gw, &want);
        dyt_x(b, n, k, &dy, &x, &mut gw, true);
        close(&gw, &want.iter().map(|v| 2.0 * v).collect::<Vec<_>>());

        let mut gx = vec![0.0; b * k];
        dy_w(b, n, k, &dy, &w, &mut gx);
        close(&gx, &naive(b, k, n, |i, p| dy[i * n + p], |p, j| w[p * k + j]));
        let mut tail = vec![0.0; b * 2];
        dy_w_cols(b, n, k, 3, &dy, &w, &mut tail);
        close(&tail, &naive(b, 2, n, |i, p| dy[i * n + p], |p, j| w[p * k + 3 + j]));
    }
}
