//! The one optimal-assignment solver of trajx-rs: the Hungarian (Kuhn-Munkres) method in its
//! `O(n^2 m)` shortest-augmenting-path form with row and column potentials (the e-maxx
//! formulation, 1-based with a virtual column 0).
//!
//! The tracker (`trajx-track`, gated pairs, forbidden pairs as `None`) and the grader
//! (`trajx-eval`, `scipy.optimize.linear_sum_assignment` conventions with NaN as "do not
//! pair") wrap it with their own conventions for forbidden pairs; the grader still shares no
//! association logic with the tracker (gates, costs), only this solver. It has no
//! dependencies, so the grader depending on it does not depend on the tracker.
//!
//! ```
//! // rows 0, 1, 2 to columns: the classic 3x3 example
//! let c = [[4.0, 1.0, 3.0], [2.0, 0.0, 5.0], [3.0, 2.0, 2.0]];
//! assert_eq!(trajx_assign::hungarian(3, 3, |r, k| c[r][k]), vec![(0, 1), (1, 0), (2, 2)]);
//! ```

/// The minimum-cost assignment of all `n` rows to distinct columns of `m >= n` columns, for
/// finite costs `cost(row, col)`: `(row, col)` pairs sorted by row. Ties are broken by index
/// order (deterministic). With `n > m`, or a non-finite cost, the result may leave rows out
/// (the search stops safely instead of looping); callers map forbidden pairs to a large finite
/// cost and transpose wide problems.
#[must_use]
pub fn hungarian(n: usize, m: usize, cost: impl Fn(usize, usize) -> f64) -> Vec<(usize, usize)> {
    let mut u = vec![0.0_f64; n + 1];
    let mut v = vec![0.0_f64; m + 1];
    // p[j]: row (1-based) assigned to column j, 0 = none; column 0 is the virtual start
    let mut p = vec![0_usize; m + 1];
    let mut way = vec![0_usize; m + 1];
    let mut minv = vec![f64::INFINITY; m + 1];
    let mut used = vec![false; m + 1];
    for i in 1..=n {
        p[0] = i;
        let mut j0 = 0_usize;
        minv.fill(f64::INFINITY);
        used.fill(false);
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0_usize;
            for j in 1..=m {
                if used[j] {
                    continue;
                }
                let cur = cost(i0 - 1, j - 1) - u[i0] - v[j];
                if cur < minv[j] {
                    minv[j] = cur;
                    way[j] = j0;
                }
                if minv[j] < delta {
                    delta = minv[j];
                    j1 = j;
                }
            }
            if j1 == 0 {
                // Cannot happen with finite costs and n <= m; bail out defensively.
                break;
            }
            for j in 0..=m {
                if used[j] {
                    u[p[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if p[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            p[j0] = p[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut out: Vec<(usize, usize)> = (1..=m)
        .filter(|&j| p[j] != 0)
        .map(|j| (p[j] - 1, j - 1))
        .collect();
    out.sort_unstable();
    out
}

#[cfg(test)]
mod tests {
    use super::hungarian;

    #[test]
    fn rectangular_problem_leaves_the_dearest_column_free() {
        // two rows, three columns: row 0 prefers column 2, row 1 column 2 too but loses it
        let c = [[5.0, 9.0, 1.0], [4.0, 8.0, 2.0]];
        assert_eq!(hungarian(2, 3, |r, k| c[r][k]), vec![(0, 2), (1, 0)]);
        assert!(hungarian(0, 3, |_, _| 0.0).is_empty());
    }
}
