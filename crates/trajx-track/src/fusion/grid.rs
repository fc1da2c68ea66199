//! The gates' spatial index: which candidates a measurement at a point may gate with.
//!
//! Every gate of the tracker implies a per-axis bound, `dx^2 <= gate * (P_xx + R_xx)` and the
//! same in y (the squared Mahalanobis distance is at least either axis's share). Given the
//! largest `R_xx`, `R_yy` of a frame's measurements, each candidate's admissible measurements
//! therefore lie in an axis-aligned box around its predicted position. The boxes go into a
//! uniform grid in the Setup frame (one bucket per cell of the range the boxes span, or, when
//! that range is large for the number of candidates, cells hashed into a table about four
//! times the number of candidates; stored as one offset array and one item array, both
//! reused), a measurement
//! looks at the one cell it falls in, and each candidate gets at most one look per
//! measurement. Candidates whose box spans more than [`MAX_CELLS_PER_AXIS`] cells on an axis
//! (a vehicle not seen for a while) are looked at by every measurement instead. The cell size
//! is one and a half times the median box size, so a typical box covers one to four cells
//! whatever the widths.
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
    /// How cells map to buckets.
    layout: Layout,
    /// `items[start[b]..start[b + 1]]` are the candidates of bucket `b` (in no particular
    /// order).
    start: Vec<u32>,
    items: Vec<u32>,
    /// The candidates every measurement checks.
    everywhere: Vec<u32>,
    /// Scratch: the last candidate counted into each bucket of a hashed table (so a
    /// candidate whose cells share a bucket is entered once), the (bucket, candidate)
    /// entries in candidate order, the cell ranges of the candidates entered, and the boxes'
    /// sizes as bits (of non-negative floats: ordered as the floats).
    last: Vec<u32>,
    entries: Vec<(u32, u32)>,
    ranges: Vec<(u32, [i64; 4])>,
    sizes: Vec<u64>,
}

/// How a [`GateGrid`] maps its cells to buckets.
#[derive(Debug, Clone, Copy, Default)]
enum Layout {
    /// No candidate is entered in a cell.
    #[default]
    Empty,
    /// One bucket per cell of the range the entered boxes span (`i0..i0 + ni` by
    /// `j0..j0 + nj`, row by row): no hashing, and no two cells share a bucket.
    Dense { i0: i64, j0: i64, ni: i64, nj: i64 },
    /// Cells hashed into a table of `mask + 1` buckets (a power of two), when the boxes span
    /// more cells than [`DENSE_CELLS_PER_CANDIDATE`] per candidate.
    Hashed { mask: usize },
}

/// The cell size is taken from the median box of at most this many boxes.
const MEDIAN_SAMPLE: usize = 16;

/// The dense layout is used while the boxes' cell range has at most this many cells per
/// candidate (plus a few): its offset array then costs about what the hashed table does.
const DENSE_CELLS_PER_CANDIDATE: i64 = 8;

/// The bucket of cell `(i, j)`.
fn bucket(i: i64, j: i64, mask: usize) -> usize {
    let h = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    // the high bits are the best mixed
    ((h ^ (h >> 29)) as usize) & mask
}

impl GateGrid {
    /// The cell of a coordinate (saturating: far-off values share the outermost cells, which
    /// only adds candidates for the exact tests to refuse). Any non-decreasing map from
    /// coordinates to cells keeps every point of a box inside the box's cell range, which
    /// is all the index needs: this one truncates towards zero (no floor, which is a library
    /// call without SSE4.1), so the cell at zero is twice as wide as the others.
    #[inline]
    fn cell(&self, v: f64) -> i64 {
        (v * self.inv_cell) as i64
    }

    /// Builds the index over `boxes` (candidate `k` is `boxes[k]`).
    pub(super) fn build(&mut self, boxes: &[GateBox]) {
        let n = boxes.len();
        self.everywhere.clear();
        self.items.clear();
        // the cell size: 1.5 times the median of the boxes' larger side (a typical box
        // covers one to four cells; at twice it a measurement looked at 3.3 candidates for
        // 1.1 that passed the per-axis test, at N = 50; smaller cells cost more entries than
        // they save tests), of at most MEDIAN_SAMPLE boxes spread over the list (the size
        // only tunes the index)
        self.sizes.clear();
        let step = n.div_ceil(MEDIAN_SAMPLE).max(1);
        self.sizes.extend(
            boxes
                .iter()
                .step_by(step)
                .map(|b| (3.0 * b.half_x_m.max(b.half_y_m)).to_bits()),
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
        // the boxes' cell ranges, and the range they span together
        self.ranges.clear();
        let (mut lo_i, mut hi_i, mut lo_j, mut hi_j) = (i64::MAX, i64::MIN, i64::MAX, i64::MIN);
        for (k, b) in boxes.iter().enumerate() {
            let range = [
                self.cell(b.x_m - b.half_x_m),
                self.cell(b.x_m + b.half_x_m),
                self.cell(b.y_m - b.half_y_m),
                self.cell(b.y_m + b.half_y_m),
            ];
            let [i0, i1, j0, j1] = range;
            let fits = i1.saturating_sub(i0) < MAX_CELLS_PER_AXIS
                && j1.saturating_sub(j0) < MAX_CELLS_PER_AXIS
                && b.half_x_m.is_finite()
                && b.half_y_m.is_finite();
            if !fits {
                self.everywhere.push(k as u32);
                continue;
            }
            (lo_i, hi_i, lo_j, hi_j) = (lo_i.min(i0), hi_i.max(i1), lo_j.min(j0), hi_j.max(j1));
            self.ranges.push((k as u32, range));
        }
        self.entries.clear();
        self.start.clear();
        if self.ranges.is_empty() {
            self.layout = Layout::Empty;
            return;
        }
        let span = |lo: i64, hi: i64| hi.checked_sub(lo).and_then(|d| d.checked_add(1));
        let dense_max = DENSE_CELLS_PER_CANDIDATE * n as i64 + 64;
        let dense = match (span(lo_i, hi_i), span(lo_j, hi_j)) {
            (Some(ni), Some(nj)) => ni.checked_mul(nj).is_some_and(|c| c <= dense_max),
            _ => false,
        };
        if dense {
            let (ni, nj) = (hi_i - lo_i + 1, hi_j - lo_j + 1);
            self.layout = Layout::Dense {
                i0: lo_i,
                j0: lo_j,
                ni,
                nj,
            };
            self.start.resize((ni * nj) as usize + 1, 0);
            let nj = nj as usize;
            for &(k, [i0, i1, j0, j1]) in &self.ranges {
                // relative cells, below `ni`, `nj`: the exclusive ends cannot overflow
                let (i0, i1) = ((i0 - lo_i) as usize, (i1 - lo_i) as usize);
                let (j0, j1) = ((j0 - lo_j) as usize, (j1 - lo_j) as usize);
                for i in i0..i1 + 1 {
                    for j in j0..j1 + 1 {
                        let bk = i * nj + j;
                        self.start[bk] += 1;
                        self.entries.push((bk as u32, k));
                    }
                }
            }
        } else {
            let table = (4 * n).next_power_of_two().max(16);
            let mask = table - 1;
            self.layout = Layout::Hashed { mask };
            self.start.resize(table + 1, 0);
            self.last.clear();
            self.last.resize(table, u32::MAX);
            for &(k, [i0, i1, j0, j1]) in &self.ranges {
                for i in i0..=i1 {
                    for j in j0..=j1 {
                        let bk = bucket(i, j, mask);
                        if self.last[bk] != k {
                            self.last[bk] = k;
                            self.start[bk] += 1;
                            self.entries.push((bk as u32, k));
                        }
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
        let (start, items) = (&mut self.start[..], &mut self.items[..]);
        for &(bk, k) in &self.entries {
            let bk = bk as usize;
            start[bk] -= 1;
            items[start[bk] as usize] = k;
        }
    }

    /// The bucket of the cell a point at `(x, y)` falls in, if any candidate can be there.
    fn bucket_of(&self, x: f64, y: f64) -> Option<usize> {
        match self.layout {
            Layout::Empty => None,
            Layout::Dense { i0, j0, ni, nj } => {
                let i = self.cell(x).checked_sub(i0)?;
                let j = self.cell(y).checked_sub(j0)?;
                ((0..ni).contains(&i) && (0..nj).contains(&j)).then(|| (i * nj + j) as usize)
            }
            Layout::Hashed { mask } => Some(bucket(self.cell(x), self.cell(y), mask)),
        }
    }

    /// The candidates a measurement at `(x, y)` may gate with: those of its cell's bucket
    /// (possibly with others that share the bucket), then those checked everywhere. Each
    /// candidate at most once.
    pub(super) fn near(&self, x: f64, y: f64) -> impl Iterator<Item = usize> + '_ {
        let (a, b) = match self.bucket_of(x, y) {
            Some(bk) if self.start.len() > bk + 1 => {
                (self.start[bk] as usize, self.start[bk + 1] as usize)
            }
            _ => (0, 0),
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
        /// Every box containing a point is among the point's candidates, once: for boxes
        /// close together (the dense layout) and spread far apart (the hashed one), at
        /// random points and at the boxes' corners.
        #[test]
        fn finds_every_box_containing_the_point(
            boxes in proptest::collection::vec((-50.0..50.0f64, -50.0..50.0f64, 0.01..20.0f64, 0.01..20.0f64), 0..60),
            points in proptest::collection::vec((-60.0..60.0f64, -60.0..60.0f64), 1..20),
            spread in prop_oneof![Just(1.0), Just(1e4)],
        ) {
            let boxes: Vec<GateBox> = boxes
                .into_iter()
                .map(|(x_m, y_m, half_x_m, half_y_m)| GateBox {
                    x_m: x_m * spread,
                    y_m: y_m * spread,
                    half_x_m,
                    half_y_m,
                })
                .collect();
            let mut g = GateGrid::default();
            g.build(&boxes);
            let corners = boxes.iter().flat_map(|b| {
                [
                    (b.x_m - b.half_x_m, b.y_m - b.half_y_m),
                    (b.x_m + b.half_x_m, b.y_m + b.half_y_m),
                    (b.x_m, b.y_m),
                ]
            });
            let points: Vec<(f64, f64)> = points
                .into_iter()
                .map(|(x, y)| (x * spread, y * spread))
                .chain(corners)
                .collect();
            if spread > 1.0 && boxes.len() > 20 {
                prop_assert!(matches!(g.layout, Layout::Hashed { .. }), "{:?}", g.layout);
            }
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

    /// A scene of vehicles' gates (a 10 x 5 lattice, 2 m boxes): the dense layout, each
    /// centre finding its own box.
    #[test]
    fn a_scene_of_gates_uses_the_dense_layout() {
        let boxes: Vec<GateBox> = (0..50)
            .map(|k| GateBox {
                x_m: 10.0 * f64::from(k % 10),
                y_m: 4.0 * f64::from(k / 10),
                half_x_m: 1.0,
                half_y_m: 1.0,
            })
            .collect();
        let mut g = GateGrid::default();
        g.build(&boxes);
        assert!(matches!(g.layout, Layout::Dense { .. }), "{:?}", g.layout);
        for (k, b) in boxes.iter().enumerate() {
            assert!(g.near(b.x_m, b.y_m).any(|c| c == k), "box {k}");
        }
        assert_eq!(g.near(-100.0, 0.0).count(), 0);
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
