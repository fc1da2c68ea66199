//! Optimal assignment over a dense rectangular cost matrix with forbidden pairs, on the
//! workspace's one solver ([`trajx_assign::hungarian`], shared with the grader).

/// Solves the rectangular assignment problem: each row gets at most one column, each column at
/// most one row, and among the assignments with the most allowed pairs, the total cost is
/// minimal. `cost[r * cols + c]` is the cost of pairing row `r` with column `c`, or `None`
/// when the pair is forbidden (outside a gate). Costs must be finite; non-finite costs are
/// treated as forbidden. Returns, per row, the assigned column.
///
/// Deterministic: ties are broken by index order.
#[must_use]
pub fn solve(rows: usize, cols: usize, cost: &[Option<f64>]) -> Vec<Option<usize>> {
    if rows == 0 || cols == 0 || cost.len() != rows * cols {
        return vec![None; rows];
    }
    // Forbidden pairs get a cost larger than any sum of allowed costs, so the optimum first
    // maximises the number of allowed pairs; they are dropped afterwards.
    let mut max_abs = 0.0_f64;
    for c in cost.iter().flatten() {
        if c.is_finite() {
            max_abs = max_abs.max(c.abs());
        }
    }
    let big = (max_abs + 1.0) * (rows.max(cols) as f64 + 1.0) * 2.0;
    let at = |r: usize, c: usize| match cost[r * cols + c] {
        Some(v) if v.is_finite() => v,
        _ => big,
    };
    let transposed = rows > cols;
    let (n, m) = if transposed {
        (cols, rows)
    } else {
        (rows, cols)
    };
    let pairs = if transposed {
        trajx_assign::hungarian(n, m, |i, j| at(j, i))
    } else {
        trajx_assign::hungarian(n, m, at)
    };
    let mut out = vec![None; rows];
    for (i, j) in pairs {
        let (r, c) = if transposed { (j, i) } else { (i, j) };
        if matches!(cost[r * cols + c], Some(x) if x.is_finite()) {
            out[r] = Some(c);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn brute(rows: usize, cols: usize, cost: &[Option<f64>]) -> (usize, f64) {
        // best (count, -cost) over all partial injections rows -> cols
        #[expect(
            clippy::too_many_arguments,
            reason = "a recursive brute-force search that threads its state through the calls"
        )]
        fn rec(
            r: usize,
            rows: usize,
            cols: usize,
            cost: &[Option<f64>],
            used: &mut Vec<bool>,
            n: usize,
            s: f64,
            best: &mut (usize, f64),
        ) {
            if r == rows {
                if n > best.0 || (n == best.0 && s < best.1) {
                    *best = (n, s);
                }
                return;
            }
            rec(r + 1, rows, cols, cost, used, n, s, best);
            for c in 0..cols {
                if let (false, Some(x)) = (used[c], cost[r * cols + c]) {
                    used[c] = true;
                    rec(r + 1, rows, cols, cost, used, n + 1, s + x, best);
                    used[c] = false;
                }
            }
        }
        let mut best = (0, 0.0);
        rec(
            0,
            rows,
            cols,
            cost,
            &mut vec![false; cols],
            0,
            0.0,
            &mut best,
        );
        best
    }

    #[test]
    fn classic_example() {
        let c = [4.0, 1.0, 3.0, 2.0, 0.0, 5.0, 3.0, 2.0, 2.0].map(Some);
        let a = solve(3, 3, &c);
        assert_eq!(a, vec![Some(1), Some(0), Some(2)]);
    }

    proptest! {
        #[test]
        fn optimal_against_brute_force(
            rows in 0usize..5,
            cols in 0usize..5,
            vals in proptest::collection::vec(proptest::option::weighted(0.7, 0.0..10.0f64), 25),
        ) {
            let cost: Vec<Option<f64>> = vals[..rows * cols].to_vec();
            let a = solve(rows, cols, &cost);
            let mut seen = vec![false; cols];
            let mut n = 0;
            let mut s = 0.0;
            for (r, c) in a.iter().enumerate() {
                if let Some(c) = *c {
                    prop_assert!(!seen[c]);
                    seen[c] = true;
                    let x = cost[r * cols + c];
                    prop_assert!(x.is_some());
                    n += 1;
                    s += x.unwrap_or(0.0);
                }
            }
            let (bn, bs) = brute(rows, cols, &cost);
            prop_assert_eq!(n, bn);
            prop_assert!((s - bs).abs() < 1e-9, "{} vs {}", s, bs);
        }
    }
}
