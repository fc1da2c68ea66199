//! The gates' spatial index: which candidates a measurement at a point may gate with.
//!
//! Every gate of the tracker implies a per-axis bound, `dx^2 <= gate * (P_xx + R_xx)` and the
//! same in y (the squared Mahalanobis distance is at least either axis's share). Given the
//! largest `R_xx`, `R_yy` of a frame's measurements, each candidate's admissible measurements
//! therefore lie in an axis-aligned box around its predicted position. The boxes go into a
//! uniform grid in the Setup frame (cells hashed into a table about four times the number of
//! candidates, stored as one offset array and one item array, both reused), a measurement
//! looks at the one cell it falls in, and each candidate gets at most one look per
//! measurement. Candidates whose box spans more than [`MAX_CELLS_PER_AXIS`] cells on an axis
//! (a vehicle not seen for a while) are looked at by every measurement instead. The cell size
//! is twice the median box size, so a typical box covers one to four cells whatever the
//! widths.
//!
//! The index only narrows the candidates; the caller applies the exact tests (the same pairs
//! are found as with all pairs tested).

/// A candidate whose box spans more cells than this on an axis is checked by every
/// measurement instead of being entered into the grid.
const MAX_CELLS_PER_AXIS: i64 = 4;

/// A candidate's gate box: its predicted position and the half-widths of the box, metres.
#[derive(Debug, Clone, Copy)]
pub(super) struct GateBox {
    pub x_m: f64,
    pub y_m: f64,
    pub half_x_m: f64,
    pub half_y_m: f64,
}

/// See the module docs. All buffers are reused across frames.
#[derive(Debug, Clone, Default)]
pub(super) struct GateGrid {
    inv_cell: f64,
    /// Table size minus one (a power of two).
    mask: usize,
    /// `items[start[b]..start[b + 1]]` are the candidates of bucket `b` (in no particular
    /// order).
    start: Vec<u32>,
    items: Vec<u32>,
    /// The candidates every measurement checks.
    everywhere: Vec<u32>,
    /// Scratch: the last candidate counted into each bucket (so a candidate whose cells
    /// share a bucket is entered once), the (bucket, candidate) entries in candidate order,
    /// and the boxes' sizes as bits (of non-negative floats: ordered as the floats).
    last: Vec<u32>,
    entries: Vec<(u32, u32)>,
    sizes: Vec<u64>,
}

/// The bucket of cell `(i, j)`.
fn bucket(i: i64, j: i64, mask: usize) -> usize {
    let h = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    // the high bits are the best mixed
    ((h ^ (h >> 29)) as usize) & mask
}

impl GateGrid {
    /// The cell of a coordinate (saturating: far-off values share the outermost cells, which
    /// only adds candidates for the exact tests to refuse).
    fn cell(&self, v: f64) -> i64 {
        // floor without the library call (`f64::floor` is one without SSE4.1)
        let q = v * self.inv_cell;
        let i = q as i64;
        if (i as f64) > q { i - 1 } else { i }
    }

    /// Builds the index over `boxes` (candidate `k` is `boxes[k]`).
    pub(super) fn build(&mut self, boxes: &[GateBox]) {
        let n = boxes.len();
        self.everywhere.clear();
        self.items.clear();
        // the cell size: twice the median of the boxes' larger side (a typical box covers
        // one to four cells; smaller cells cost more entries than they save tests)
        self.sizes.clear();
        self.sizes.extend(
            boxes
                .iter()
                .map(|b| (4.0 * b.half_x_m.max(b.half_y_m)).to_bits()),
        );
        let cell_m = if self.sizes.is_empty() {
            1.0
        } else {
            let mid = self.sizes.len() / 2;
            let (_, m, _) = self.sizes.select_nth_unstable(mid);
            f64::from_bits(*m)
        };
        self.inv_cell = if cell_m.is_finite() && cell_m > 0.0 {
            1.0 / cell_m
        } else {
            1.0
        };
        let table = (4 * n).next_power_of_two().max(16);
        self.mask = table - 1;
        self.start.clear();
        self.start.resize(table + 1, 0);
        self.last.clear();
        self.last.resize(table, u32::MAX);
        self.entries.clear();
        for (k, b) in boxes.iter().enumerate() {
            let [i0, i1, j0, j1] = [
                self.cell(b.x_m - b.half_x_m),
                self.cell(b.x_m + b.half_x_m),
                self.cell(b.y_m - b.half_y_m),
                self.cell(b.y_m + b.half_y_m),
            ];
            let fits = i1.saturating_sub(i0) < MAX_CELLS_PER_AXIS
                && j1.saturating_sub(j0) < MAX_CELLS_PER_AXIS
                && b.half_x_m.is_finite()
                && b.half_y_m.is_finite();
            if !fits {
                self.everywhere.push(k as u32);
                continue;
            }
            for i in i0..=i1 {
                for j in j0..=j1 {
                    let bk = bucket(i, j, self.mask);
                    if self.last[bk] != k as u32 {
                        self.last[bk] = k as u32;
                        self.start[bk] += 1;
                        self.entries.push((bk as u32, k as u32));
                    }
                }
            }
        }
        // each bucket's end (the running sum in a register: through memory it was a chain of
        // store-to-load forwards)
        let mut end = 0;
        for s in &mut self.start {
            end += *s;
            *s = end;
        }
        self.items.resize(end as usize, 0);
        // fill from each bucket's end down, so that `start[b]` ends at the bucket's start
        for &(bk, k) in &self.entries {
            let bk = bk as usize;
            self.start[bk] -= 1;
            self.items[self.start[bk] as usize] = k;
        }
    }

    /// The candidates a measurement at `(x, y)` may gate with: those of its cell's bucket
    /// (possibly with others that share the bucket), then those checked everywhere. Each
    /// candidate at most once.
    pub(super) fn near(&self, x: f64, y: f64) -> impl Iterator<Item = usize> + '_ {
        let bk = bucket(self.cell(x), self.cell(y), self.mask);
        let (a, b) = if self.start.len() > bk + 1 {
            (self.start[bk] as usize, self.start[bk + 1] as usize)
        } else {
            (0, 0)
        };
        self.items[a..b]
            .iter()
            .chain(&self.everywhere)
            .map(|&k| k as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Every box containing a point is among the point's candidates, once.
        #[test]
        fn finds_every_box_containing_the_point(
            boxes in proptest::collection::vec((-50.0..50.0f64, -50.0..50.0f64, 0.01..20.0f64, 0.01..20.0f64), 0..60),
            points in proptest::collection::vec((-60.0..60.0f64, -60.0..60.0f64), 1..20),
        ) {
            let boxes: Vec<GateBox> = boxes
                .into_iter()
                .map(|(x_m, y_m, half_x_m, half_y_m)| GateBox { x_m, y_m, half_x_m, half_y_m })
                .collect();
            let mut g = GateGrid::default();
            g.build(&boxes);
            for (x, y) in points {
                let mut near: Vec<usize> = g.near(x, y).collect();
                let n = near.len();
                near.sort_unstable();
                near.dedup();
                prop_assert_eq!(near.len(), n, "a candidate listed twice");
                for (k, b) in boxes.iter().enumerate() {
                    if (x - b.x_m).abs() <= b.half_x_m && (y - b.y_m).abs() <= b.half_y_m {
                        prop_assert!(near.binary_search(&k).is_ok(), "box {} missed", k);
                    }
                }
            }
        }
    }

    #[test]
    fn empty_and_degenerate_inputs() {
        let mut g = GateGrid::default();
        assert_eq!(g.near(1.0, 2.0).count(), 0);
        g.build(&[]);
        assert_eq!(g.near(1.0, 2.0).count(), 0);
        let b = GateBox {
            x_m: f64::NAN,
            y_m: 0.0,
            half_x_m: f64::INFINITY,
            half_y_m: 0.0,
        };
        g.build(&[
            b,
            GateBox {
                x_m: 0.0,
                y_m: 0.0,
                half_x_m: 0.0,
                half_y_m: 0.0,
            },
        ]);
        let near: Vec<usize> = g.near(0.0, 0.0).collect();
        assert_eq!(near, vec![1, 0]);
    }
}
