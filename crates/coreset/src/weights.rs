//! Per-element weights: the size of each selected element's cluster
//! (docs/coreset-selection.md#weights).

use crate::similarity::Similarity;

/// What the cluster counts are turned into.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WeightMode {
    /// Raw counts `γ_j` (mean ≈ n/k). **The DDPG-S default** (its code does not normalise
    /// them, docs/coreset-selection.md#weights) and what CREST's selection routine returns per
    /// subset.
    Raw,
    /// `γ · k / Σγ`, mean 1: what CREST's trainer and CRAIG's deep-net trainer apply
    /// (docs/coreset-selection.md#weights).
    MeanOne,
}

/// Cluster-count weights of the selected `order` (indices into `sim`).
///
/// Every point `i` with `max_{j∈S} s_ij > 0` adds 1 to the weight of its most similar selected
/// element (ties: the earliest selected). Points with no positive similarity to the set (in
/// sparse mode: none of the selected is among its K nearest) are skipped. Zero counts become 1.
/// With a dense exp kernel every point counts, so the raw weights sum to `n` unless some
/// selected element is left with an empty cluster.
pub fn cluster_weights(sim: &Similarity, order: &[usize], mode: WeightMode) -> Vec<f32> {
    let n = sim.n();
    let mut counts = vec![0u64; order.len()];
    match sim {
        Similarity::Dense { s, .. } => {
            for i in 0..n {
                let row = &s[i * n..(i + 1) * n];
                let mut best = (0.0f32, usize::MAX);
                for (p, &j) in order.iter().enumerate() {
                    if row[j] > best.0 {
                        best = (row[j], p);
                    }
                }
                if best.1 != usize::MAX {
                    counts[best.1] += 1;
                }
            }
        }
        Similarity::Sparse(sp) => {
            let mut pos = vec![usize::MAX; n];
            for (p, &j) in order.iter().enumerate() {
                if pos[j] == usize::MAX {
                    pos[j] = p;
                }
            }
            for i in 0..n {
                let mut best = (0.0f32, usize::MAX);
                for e in sp.row_ptr[i]..sp.row_ptr[i + 1] {
                    let p = pos[sp.row_idx[e] as usize];
                    let v = sp.row_val[e];
                    if p != usize::MAX && (v > best.0 || (v == best.0 && v > 0.0 && p < best.1)) {
                        best = (v, p);
                    }
                }
                if best.1 != usize::MAX {
                    counts[best.1] += 1;
                }
            }
        }
    }
    let mut w: Vec<f32> = counts.iter().map(|&c| c.max(1) as f32).collect();
    if mode == WeightMode::MeanOne {
        let total: f64 = w.iter().map(|&v| v as f64).sum();
        let scale = order.len() as f64 / total;
        w.iter_mut().for_each(|v| *v = (*v as f64 * scale) as f32);
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::distance::squared_distances;
    use crate::similarity::Kernel;

    /// Two groups on a line; medoids 1 and 4: {0,1,2} → 1, {3,4,5,6} → 4; the point 2.5 sits
    /// in the middle (tie) and goes to the earlier selected. Sparse K = 2 drops point 6's link
    /// to any medoid. Source: docs/coreset-selection.md#weights.
    #[test]
    fn counts_by_hand() {
        let x = [0.0f32, 1.0, 2.0, 4.0, 5.0, 6.0, 9.0];
        let sq = squared_distances(&x, 7, 1).unwrap();
        let dense = Similarity::from_squared_distances(sq.clone(), 7, 1, Kernel::SubmodlibExp, None).unwrap();
        assert_eq!(cluster_weights(&dense, &[1, 4], WeightMode::Raw), vec![3.0, 4.0]);
        // Tie: point 2 at 2.0 is equidistant from medoids 0.0 and 4.0 (indices 0, 3).
        assert_eq!(cluster_weights(&dense, &[3, 0], WeightMode::Raw), vec![5.0, 2.0]);
        assert_eq!(cluster_weights(&dense, &[0, 3], WeightMode::Raw), vec![3.0, 4.0]);
        let mo = cluster_weights(&dense, &[1, 4], WeightMode::MeanOne);
        assert!((mo[0] - 6.0 / 7.0).abs() < 1e-6 && (mo[1] - 8.0 / 7.0).abs() < 1e-6);
        // K = 2: 6 (at 9.0) keeps itself and 5 (6.0), no medoid → skipped; 3 keeps 3 and 4.
        let sparse = Similarity::from_squared_distances(sq, 7, 1, Kernel::SubmodlibExp, Some(2)).unwrap();
        assert_eq!(cluster_weights(&sparse, &[1, 4], WeightMode::Raw), vec![3.0, 3.0]);
        assert_eq!(cluster_weights(&sparse, &[6, 1], WeightMode::Raw), vec![1.0, 3.0]);
        // A duplicate selected after its twin gets no point (ties go to the earlier): weight 1.
        let dup = squared_distances(&[0.0, 0.0, 5.0], 3, 1).unwrap();
        let dup = Similarity::from_squared_distances(dup, 3, 1, Kernel::SubmodlibExp, None).unwrap();
        assert_eq!(cluster_weights(&dup, &[0, 1], WeightMode::Raw), vec![3.0, 1.0]);
    }
}
