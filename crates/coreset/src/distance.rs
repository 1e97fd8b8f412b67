//! Pairwise Euclidean distances through the Gram matrix: `‖x‖² + ‖y‖² − 2xᵀy`, clamped at 0.

use crate::SelectError;
use crate::gram::{GramScratch, KernelPath, mirror_upper, squared_distances_upper};

/// Checks the shape and values of a feature matrix (row-major `n × dim`).
pub fn validate(features: &[f32], n: usize, dim: usize) -> Result<(), SelectError> {
    if n == 0 {
        return Err(SelectError::EmptySet);
    }
    if dim == 0 {
        return Err(SelectError::ZeroDim);
    }
    if n > crate::MAX_POINTS {
        return Err(SelectError::TooLarge { n });
    }
    let expected = n.checked_mul(dim).ok_or(SelectError::TooLarge { n })?;
    n.checked_mul(n).and_then(|nn| nn.checked_mul(4)).ok_or(SelectError::TooLarge { n })?;
    if features.len() != expected {
        return Err(SelectError::ShapeMismatch { len: features.len(), n, dim });
    }
    // Branch-free scan per chunk (vectorises); the exact position only on failure.
    const CHUNK: usize = 4096;
    if let Some(c) = features.chunks(CHUNK).position(|c| c.iter().fold(false, |bad, v| bad | !v.is_finite())) {
        let p = c * CHUNK + features[c * CHUNK..].iter().position(|v| !v.is_finite()).unwrap_or(0);
        return Err(SelectError::NonFinite { row: p / dim, col: p % dim });
    }
    Ok(())
}

/// Squared Euclidean distances (n × n, row-major, symmetric, diagonal exactly 0).
///
/// Computed as `max(0, G_ii + G_jj − 2 G_ij)` with `G = X·Xᵀ` from the crate's own kernel
/// ([`crate::gram`]). Using the Gram diagonal as the norms makes exact duplicates come out at
/// exactly 0. The matrix is exactly symmetric (the lower half is a copy of the upper half).
pub fn squared_distances(features: &[f32], n: usize, dim: usize) -> Result<Vec<f32>, SelectError> {
    squared_distances_with(features, n, dim, KernelPath::detect())
}

/// [`squared_distances`] on a chosen micro-kernel path (for tests and comparisons).
pub fn squared_distances_with(features: &[f32], n: usize, dim: usize, path: KernelPath) -> Result<Vec<f32>, SelectError> {
    validate(features, n, dim)?;
    let mut m = Vec::new();
    squared_distances_into(features, n, dim, path, &mut DistScratch::default(), &mut m, true)?;
    Ok(m)
}

/// Reusable buffers for [`squared_distances_into`].
#[derive(Clone, Debug, Default)]
pub(crate) struct DistScratch {
    gram: GramScratch,
    norms: Vec<f32>,
}

/// The body of [`squared_distances_with`] into a reused buffer (`out` is resized to `n × n`;
/// its old contents are overwritten, so a reused buffer is not cleared first). The features
/// must already be validated. With `full = false` only the upper triangle (diagonal included)
/// is written, for readers that need no more (the kNN sparsification).
pub(crate) fn squared_distances_into(
    features: &[f32],
    n: usize,
    dim: usize,
    path: KernelPath,
    scratch: &mut DistScratch,
    out: &mut Vec<f32>,
    full: bool,
) -> Result<(), SelectError> {
    out.resize(n * n, 0.0);
    // The distance epilogue runs on each tile as it is produced; then the upper half is copied
    // down (exactly symmetric).
    squared_distances_upper(features, n, dim, path, &mut scratch.gram, &mut scratch.norms, out)
        .map_err(|row| SelectError::Overflow { row })?;
    if full {
        mirror_upper(out, n);
    }
    Ok(())
}

/// Euclidean distances (n × n): the square root of [`squared_distances`].
pub fn distances(features: &[f32], n: usize, dim: usize) -> Result<Vec<f32>, SelectError> {
    let mut m = squared_distances(features, n, dim)?;
    m.iter_mut().for_each(|v| *v = v.sqrt());
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Distances against a naive difference loop, on every kernel path.
    /// Source: docs/coreset-selection.md, #cost (the GEMM trick ‖x‖²+‖y‖²−2xᵀy) and #selection
    /// (plain Euclidean d).
    #[test]
    fn distances_match_naive_loop() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        for &(n, d) in &[(1, 3), (7, 5), (40, 33), (97, 70)] {
            let x: Vec<f32> = (0..n * d).map(|_| rng.random_range(-2.0..2.0)).collect();
            for path in [KernelPath::Amx, KernelPath::Avx512, KernelPath::Avx2, KernelPath::Portable] {
                if !path.available() {
                    continue;
                }
                let m = squared_distances_with(&x, n, d, path).unwrap();
                for i in 0..n {
                    for j in 0..n {
                        let want: f64 = (0..d).map(|k| (x[i * d + k] as f64 - x[j * d + k] as f64).powi(2)).sum();
                        let got = m[i * n + j] as f64;
                        assert!((got - want).abs() < 1e-4 * (1.0 + want), "{path:?} ({i},{j}): {got} vs {want}");
                        assert_eq!(m[i * n + j].to_bits(), m[j * n + i].to_bits(), "not symmetric");
                    }
                    assert_eq!(m[i * n + i], 0.0);
                }
            }
        }
    }

    /// Exact duplicate rows are at distance exactly 0 (random subsets are drawn with
    /// replacement, docs/coreset-selection.md#schedule, so duplicates happen).
    #[test]
    fn duplicates_at_zero() {
        let x = [0.3f32, -1.7, 2.5, 0.3, -1.7, 2.5, 1.0, 1.0, 1.0];
        let m = squared_distances(&x, 3, 3).unwrap();
        assert_eq!(m[1], 0.0);
        assert_eq!(m[3], 0.0);
        assert!(m[2] > 0.0);
    }

    #[test]
    fn bad_input_is_an_error() {
        assert_eq!(squared_distances(&[], 0, 3), Err(SelectError::EmptySet));
        assert_eq!(squared_distances(&[1.0], 1, 0), Err(SelectError::ZeroDim));
        assert_eq!(squared_distances(&[1.0, 2.0], 1, 3), Err(SelectError::ShapeMismatch { len: 2, n: 1, dim: 3 }));
        assert_eq!(squared_distances(&[1.0, f32::NAN], 2, 1), Err(SelectError::NonFinite { row: 1, col: 0 }));
        assert_eq!(squared_distances(&[1e30, 1.0], 2, 1), Err(SelectError::Overflow { row: 0 }));
    }
}
