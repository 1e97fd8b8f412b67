//! The DDPG-S paper's §3 selector, "Greedy CoreSet Selection for Maximized Intra-set
//! Diversity": start from an initial element, then repeatedly add the point with the largest
//! **average Euclidean distance to the already chosen points**
//! (docs/coreset-selection.md#paper-text-and-code). The paper's code does not use it (it runs
//! facility location); it is offered as an alternative.

use rand::Rng;

use crate::SelectError;

/// How the diversity greedy picks its first element (the paper leaves it open).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DiversityStart {
    /// A uniformly random element, drawn from the caller's rng. **The default.**
    Random,
    /// A given index (must be `< n`).
    Index(usize),
}

/// Max-average-distance greedy on squared distances `sq` (n × n, symmetric). Returns the
/// selection order. Ties go to the smaller index. The average over the chosen set has the same
/// argmax as the sum, which is what is kept (in f64), so each step costs `O(n)`.
pub fn max_diversity_greedy(
    sq: &[f32],
    n: usize,
    budget: usize,
    start: DiversityStart,
    rng: &mut impl Rng,
) -> Result<Vec<usize>, SelectError> {
    if n == 0 {
        return Err(SelectError::EmptySet);
    }
    if sq.len() != n * n {
        return Err(SelectError::ShapeMismatch { len: sq.len(), n, dim: n });
    }
    if budget == 0 {
        return Err(SelectError::ZeroBudget);
    }
    if budget > n {
        return Err(SelectError::BudgetTooLarge { budget, n });
    }
    let first = match start {
        DiversityStart::Random => rng.random_range(0..n),
        DiversityStart::Index(i) if i < n => i,
        DiversityStart::Index(i) => return Err(SelectError::InvalidStart { index: i, n }),
    };
    let mut chosen = vec![false; n];
    let mut sum = vec![0.0f64; n];
    let mut order = Vec::with_capacity(budget);
    let mut next = first;
    loop {
        chosen[next] = true;
        order.push(next);
        if order.len() == budget {
            return Ok(order);
        }
        for (s, &d2) in sum.iter_mut().zip(&sq[next * n..(next + 1) * n]) {
            *s += d2.sqrt() as f64;
        }
        let mut best = (f64::NEG_INFINITY, usize::MAX);
        for (j, &s) in sum.iter().enumerate() {
            if !chosen[j] && s > best.0 {
                best = (s, j);
            }
        }
        next = best.1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::distance::squared_distances;
    use rand::SeedableRng;

    /// Points on a line at 0, 1, 2, 10, 11. From 0: farthest is 11 (index 4); then averages
    /// to {0, 11}: 1 → 5.5, 2 → 5.5, 10 → 5.5 — a three-way tie, the smaller index (1) wins;
    /// then to {0, 11, 1}: 2 → 12/3, 10 → 20/3, so 10 (index 3).
    /// Source: the paper's §3 definition (docs/coreset-selection.md#paper-text-and-code).
    #[test]
    fn hand_made_line() {
        let x = [0.0f32, 1.0, 2.0, 10.0, 11.0];
        let sq = squared_distances(&x, 5, 1).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let order = max_diversity_greedy(&sq, 5, 4, DiversityStart::Index(0), &mut rng).unwrap();
        assert_eq!(order, vec![0, 4, 1, 3]);
        // Square corners plus the centre: from the centre, the corners come out in index order
        // (all tie on the first step), and the centre-first start is honoured.
        let sq2 = squared_distances(&[0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.5, 0.5], 5, 2).unwrap();
        let o2 = max_diversity_greedy(&sq2, 5, 3, DiversityStart::Index(4), &mut rng).unwrap();
        assert_eq!(o2, vec![4, 0, 3]);
    }

    #[test]
    fn bad_start_and_random_start() {
        let sq = squared_distances(&[0.0, 1.0, 3.0], 3, 1).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        assert_eq!(
            max_diversity_greedy(&sq, 3, 2, DiversityStart::Index(3), &mut rng).unwrap_err(),
            SelectError::InvalidStart { index: 3, n: 3 }
        );
        let o = max_diversity_greedy(&sq, 3, 3, DiversityStart::Random, &mut rng).unwrap();
        let mut s = o.clone();
        s.sort_unstable();
        assert_eq!(s, vec![0, 1, 2]);
    }
}
