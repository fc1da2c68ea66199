//! Optimal linear assignment (the Hungarian / Kuhn-Munkres problem), written for the grader.
//!
//! The tracker crate has its own association code (gates, costs); the grader deliberately shares
//! none of it, so a bug in one cannot hide in the other. Both run the workspace's one solver,
//! [`trajx_assign::hungarian`] (a crate without dependencies, so the grader still does not
//! depend on the tracker), under their own conventions for forbidden pairs.
//!
//! [`linear_sum_assignment`] follows the conventions of `scipy.optimize.linear_sum_assignment` as
//! py-motmetrics calls it: the cost matrix may be rectangular, and entries that are NaN or
//! infinite mean "do not pair". Such entries are replaced by a constant so large that a solution
//! with more real pairs always wins (py-motmetrics' `add_expensive_edges`), so the result is a
//! minimum-cost matching among the maximum-cardinality matchings, and forbidden pairs are dropped
//! from the answer.
//!
//! The solver is the shortest-augmenting-path form of the Hungarian method with row and column
//! potentials, `O(n^2 m)` for `n <= m` ([`trajx_assign`]).

/// A dense, row-major cost matrix.
#[derive(Debug, Clone, PartialEq)]
pub struct CostMatrix {
    rows: usize,
    cols: usize,
    data: Vec<f64>,
}

impl CostMatrix {
    /// A `rows x cols` matrix with every entry "do not pair" (NaN).
    #[must_use]
    pub fn forbidden(rows: usize, cols: usize) -> Self {
        Self {
            rows,
            cols,
            data: vec![f64::NAN; rows * cols],
        }
    }

    /// A matrix from row-major data; `None` when `data.len() != rows * cols`.
    #[must_use]
    pub fn from_row_major(rows: usize, cols: usize, data: Vec<f64>) -> Option<Self> {
        (data.len() == rows * cols).then_some(Self { rows, cols, data })
    }

    /// Number of rows.
    #[must_use]
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns.
    #[must_use]
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// The entry at `(r, c)`; NaN when out of range.
    #[must_use]
    pub fn get(&self, r: usize, c: usize) -> f64 {
        if r < self.rows && c < self.cols {
            self.data[r * self.cols + c]
        } else {
            f64::NAN
        }
    }

    /// Sets the entry at `(r, c)` (ignored when out of range).
    pub fn set(&mut self, r: usize, c: usize, value: f64) {
        if r < self.rows && c < self.cols {
            self.data[r * self.cols + c] = value;
        }
    }
}

/// The optimal assignment of rows to columns: `(row, col)` pairs sorted by row, forbidden
/// (non-finite) pairs excluded. See the module docs for the semantics.
#[must_use]
pub fn linear_sum_assignment(costs: &CostMatrix) -> Vec<(usize, usize)> {
    let (n, m) = (costs.rows, costs.cols);
    if n == 0 || m == 0 {
        return Vec::new();
    }
    let finite_max = costs
        .data
        .iter()
        .filter(|v| v.is_finite())
        .fold(None, |acc: Option<f64>, v| {
            Some(acc.map_or(v.abs(), |a| a.max(v.abs())))
        });
    let Some(max_abs) = finite_max else {
        return Vec::new();
    };
    // py-motmetrics: c = max|cost| + 1, large = 2 r c + 1 with r = min(rows, cols).
    let large = 2.0 * (n.min(m) as f64) * (max_abs + 1.0) + 1.0;
    let cleaned = |r: usize, c: usize| {
        let v = costs.get(r, c);
        if v.is_finite() { v } else { large }
    };
    let pairs = if n <= m {
        trajx_assign::hungarian(n, m, cleaned)
    } else {
        let mut t: Vec<(usize, usize)> = trajx_assign::hungarian(m, n, |r, c| cleaned(c, r))
            .into_iter()
            .map(|(r, c)| (c, r))
            .collect();
        t.sort_unstable();
        t
    };
    pairs
        .into_iter()
        .filter(|&(r, c)| costs.get(r, c).is_finite())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Best (cardinality, -cost) over all injective maps by brute force.
    fn brute(c: &CostMatrix) -> (usize, f64) {
        fn rec(
            c: &CostMatrix,
            r: usize,
            used: &mut Vec<bool>,
            card: usize,
            cost: f64,
            best: &mut (usize, f64),
        ) {
            if r == c.rows() {
                if card > best.0 || (card == best.0 && cost < best.1) {
                    *best = (card, cost);
                }
                return;
            }
            rec(c, r + 1, used, card, cost, best);
            for j in 0..c.cols() {
                let v = c.get(r, j);
                if !used[j] && v.is_finite() {
                    used[j] = true;
                    rec(c, r + 1, used, card + 1, cost + v, best);
                    used[j] = false;
                }
            }
        }
        let mut best = (0, 0.0);
        rec(c, 0, &mut vec![false; c.cols()], 0, 0.0, &mut best);
        best
    }

    #[test]
    fn textbook_square_case() {
        let c = CostMatrix::from_row_major(3, 3, vec![4.0, 1.0, 3.0, 2.0, 0.0, 5.0, 3.0, 2.0, 2.0])
            .unwrap();
        assert_eq!(linear_sum_assignment(&c), vec![(0, 1), (1, 0), (2, 2)]);
    }

    #[test]
    fn forbidden_pairs_are_never_returned() {
        let c = CostMatrix::from_row_major(2, 2, vec![f64::NAN, 1.0, f64::NAN, 0.5]).unwrap();
        assert_eq!(linear_sum_assignment(&c), vec![(1, 1)]);
        assert!(linear_sum_assignment(&CostMatrix::forbidden(3, 2)).is_empty());
        assert!(linear_sum_assignment(&CostMatrix::forbidden(0, 2)).is_empty());
    }

    fn arb_matrix() -> impl Strategy<Value = CostMatrix> {
        (1usize..6, 1usize..6).prop_flat_map(|(r, c)| {
            proptest::collection::vec(prop_oneof![4 => 0.0..10.0f64, 1 => Just(f64::NAN)], r * c)
                .prop_map(move |d| CostMatrix::from_row_major(r, c, d).unwrap())
        })
    }

    proptest! {
        /// Law: the solver finds a maximum-cardinality matching of minimum cost among those,
        /// using each row and column at most once and no forbidden pair.
        #[test]
        fn optimal_against_brute_force(c in arb_matrix()) {
            let sol = linear_sum_assignment(&c);
            let mut rows = std::collections::HashSet::new();
            let mut cols = std::collections::HashSet::new();
            for &(r, j) in &sol {
                prop_assert!(rows.insert(r) && cols.insert(j));
                prop_assert!(c.get(r, j).is_finite());
            }
            let cost: f64 = sol.iter().map(|&(r, j)| c.get(r, j)).sum();
            let (card, best) = brute(&c);
            prop_assert_eq!(sol.len(), card);
            prop_assert!((cost - best).abs() < 1e-9, "cost {} best {}", cost, best);
        }
    }
}
