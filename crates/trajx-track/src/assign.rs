//! Optimal assignment (the Hungarian method in its O(n^2 m) shortest-augmenting-path form, with
//! row and column potentials) over a dense rectangular cost matrix, plus forbidden pairs.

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
    #[allow(clippy::cast_precision_loss)]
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
    let a = |i: usize, j: usize| if transposed { at(j, i) } else { at(i, j) };
    // e-maxx formulation, 1-based with a virtual column 0.
    let mut u = vec![0.0; n + 1];
    let mut v = vec![0.0; m + 1];
    let mut p = vec![0usize; m + 1];
    let mut way = vec![0usize; m + 1];
    let mut minv = vec![0.0; m + 1];
    let mut used = vec![false; m + 1];
    for i in 1..=n {
        p[0] = i;
        let mut j0 = 0usize;
        minv.iter_mut().for_each(|x| *x = f64::INFINITY);
        used.iter_mut().for_each(|x| *x = false);
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0usize;
            for j in 1..=m {
                if !used[j] {
                    let cur = a(i0 - 1, j - 1) - u[i0] - v[j];
                    if cur < minv[j] {
                        minv[j] = cur;
                        way[j] = j0;
                    }
                    if minv[j] < delta {
                        delta = minv[j];
                        j1 = j;
                    }
                }
            }
            if j1 == 0 {
                // cannot happen with finite costs; bail out safely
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
    let mut out = vec![None; rows];
    for (j, &pj) in p.iter().enumerate().skip(1) {
        if pj == 0 {
            continue;
        }
        let (r, c) = if transposed {
            (j - 1, pj - 1)
        } else {
            (pj - 1, j - 1)
        };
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
        #[allow(clippy::too_many_arguments)]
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
