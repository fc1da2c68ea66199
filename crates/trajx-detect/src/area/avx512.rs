//! The area filter of [`super`] with AVX-512, chosen at run time on x86-64 CPUs that have
//! AVX-512 F, BW, VBMI and VNNI (Intel Ice Lake and later, AMD Zen 4 and later).
//!
//! The order is OpenCV's own (`resizeArea_`): each source row is filtered horizontally once,
//! then the output rows are weighted sums of those rows. The byte permute of VBMI is what makes
//! the horizontal pass cheap in row order, so no transposes are needed:
//!
//! 1. **Horizontal pass, once per source row.** The output values of a row (`3 * dst_w`, RGB
//!    interleaved) are cut into groups of up to 16 whose taps all lie in one 128-byte window of
//!    the source row. Per group and per four taps, one two-source byte permute (`vpermt2b`)
//!    gathers the four source bytes of each of the 16 outputs into its 32-bit lane, and
//!    `vpdpbusd` adds their products with the weights. Several rows are filtered at a time, so
//!    that each group's tables are loaded once for all of them, and the sums go into a ring of
//!    the last filtered rows:
//!    - with integer weights whose row sums fit in 16 signed bits ([`Tables::packed`]: 1920 to
//!      352 sums to at most `60 * 255`), four rows at a time, and the sums of rows `2p` and
//!      `2p + 1` in the two halves of one 32-bit value;
//!    - otherwise two rows at a time (four where cells have more than eight taps,
//!      [`Tables::four_rows`]), as f32 (exact: integers under 2^24).
//! 2. **Vertical pass, once per output row**: `sum_k w_k * row_k` over the ring rows, with
//!    `vpdpwssd` on packed pairs (two rows per instruction, exact i32 sums) or with f32 weights
//!    (FMA), then rounded to the nearest grey level, ties to even, as OpenCV's
//!    `saturate_cast<uchar>` does.
//! 3. **Output**: `(value * scale - mean) / std` (or `value * scale`), with the same f32
//!    operations as the other kernels, de-interleaved into the planes with two `vpermt2ps` per
//!    16 values.
//!
//! **Weights.** Where the sizes allow (see [`exact_weights`]: 1920x1080 or 1280x720 to
//! 352x352, 416x416 or 640x640, and 640x480 to 352x352, for instance), the weights are the
//! cells' overlaps as small integers: 1920 to 352 has cells of 60/11 pixels, so the weights
//! times 60 are integers of at most 11 that sum to 60 (one signed byte each: one `vpdpbusd` per
//! four taps), and 1080 to 352 gives weights up to 44 summing to 135. Both passes then sum exact integers and the one
//! rounding is the final division by their total (8100), done as a product with its f32
//! reciprocal that provably lands on the same side of every rounding boundary
//! ([`MAX_EXACT_DIVISOR`]): every value is the grey level nearest to the exact area average.
//! Other sizes use Q16 weights, adjusted to sum to exactly 2^16 per cell, as their high and low
//! bytes (two `vpdpbusd` per four taps, the data centred to signed bytes, `v - 128`, and put
//! back by a per-output constant); the only rounding is then that of the weights to 2^-16.
//!
//! The result is not bit-identical to the 16-bit kernels, which truncate every product: it is
//! closer to the exact area average. Measured on a 1080p frame to 352x352 (integer weights):
//! no value is off the nearest grey level to the exact (f64) average, against 0.51 % for the
//! 16-bit kernels; on odd sizes with Q16 weights, at most 0.07 % (`preprocess::tests`). On a
//! real 1080p frame 9 of 371,712 values differ from OpenCV's `INTER_AREA` by one level
//! (OpenCV sums in f32), against 0.50 % for the 16-bit kernels (`tests/opencv_resize.rs`). It is
//! also faster. In one criterion run (`preprocess_1920x1080_cpu`, a Zen 4 VM), 1080p to 352x352
//! took 257 µs of CPU time, against 475 µs for the AVX2 kernel and 368 µs for this kernel
//! before packing and four-row filtering (two f32 rows per table load); merely reading the
//! frame's 6 MB took 79 µs. The kernel is bound by its instructions and its loads and stores,
//! not by memory: serving every row from L1 instead saved only about 15 %, prefetching ahead
//! saved nothing, and filtering in vertical strips (to keep a strip's tables in L1) was slower.
//!
//! As in [`super::avx2`], the intrinsics are safe inside `#[target_feature]` functions; the one
//! `unsafe` is the call into them from [`super::resize`] after run-time detection, and memory is
//! only touched through slices and by-value `bytemuck` casts.

use std::arch::x86_64::{
    __m512, __m512i, _MM_FROUND_NO_EXC, _MM_FROUND_TO_NEAREST_INT, _mm512_add_epi32,
    _mm512_cvtepi32_ps, _mm512_div_ps, _mm512_dpbusd_epi32, _mm512_dpwssd_epi32, _mm512_fmadd_ps,
    _mm512_mask_permutexvar_ps, _mm512_mul_ps, _mm512_or_si512, _mm512_permutex2var_epi8,
    _mm512_permutex2var_ps, _mm512_roundscale_ps, _mm512_set1_epi8, _mm512_set1_epi32,
    _mm512_set1_ps, _mm512_setzero_si512, _mm512_slli_epi32, _mm512_sub_ps, _mm512_xor_si512,
};

use bytemuck::{Zeroable, cast};

use super::{MAX_EXACT_DIVISOR, MAX_TAPS, Target, exact_weights};

/// Bytes of source row one group of outputs may draw from: the two 64-byte tables of
/// `vpermt2b`.
const WINDOW: usize = 128;

/// Outputs per group: the 32-bit lanes of one vector.
const LANES: usize = 16;

/// Slots of the ring of filtered rows: the most an output row reads, plus the three rows
/// filtered ahead with its last one in a batch of four (and one to spare).
const RING: usize = MAX_TAPS + 4;

/// Whether this CPU runs the AVX-512 path (checked by the standard library, then cached).
pub(crate) fn available() -> bool {
    std::arch::is_x86_feature_detected!("avx512f")
        && std::arch::is_x86_feature_detected!("avx512bw")
        && std::arch::is_x86_feature_detected!("avx512vbmi")
        && std::arch::is_x86_feature_detected!("avx512vnni")
}

/// Where [`resize_avx512`] writes its rows.
pub(crate) enum Output<'a, 'b> {
    /// Scaled and de-interleaved into the model's planes (three interleaved channels).
    Planes(&'a mut Target<'b>),
    /// The rounded values of output rows `first..first + values.len() / (dst_w * channels)`,
    /// `dst_w * channels` per row, one row after another. A frame may be resized in several
    /// calls, in order: the ring of filtered rows carries over from one to the next, so each
    /// source row is still filtered once. A call with `first == 0` starts a new frame.
    Rows { first: usize, values: &'a mut [f32] },
}

/// Up to 16 consecutive output values of a row whose taps lie in one window.
#[derive(Debug, Clone, Copy)]
struct Group {
    /// First source byte of the window.
    base: usize,
    /// Index of the group's first output value (`3 * x + channel`).
    first_out: usize,
}

/// Tables for one source size and one output size.
#[derive(Debug, Clone, Default)]
pub(crate) struct Tables {
    /// Interleaved channels per pixel (3 for RGB, 1 for a plane).
    channels: usize,
    /// Bytes per source row.
    stride: usize,
    /// Output values per row (`channels * dst_w`).
    values: usize,
    groups: Vec<Group>,
    /// Groups of four taps per output (the largest cell's taps, divided by four, rounded up).
    quads: usize,
    /// Groups (a prefix of `groups`) whose window lies inside the source row.
    inside: usize,
    /// Integer weights (see [`exact_weights`]): then `table` holds per group and quad two
    /// vectors, the permute indices (the in-window byte offsets of four taps of every output,
    /// the four bytes of its lane) and the weights of those taps as signed bytes. Otherwise
    /// (Q16 weights) per group the centring constant of every output (`128 * sum(w)`), then per
    /// quad three vectors: the permute indices, the high and the low bytes of the weights.
    exact: bool,
    table: Vec<__m512i>,
    /// Per output row: first source row and its f32 weights (in `y_w`): the integer weights
    /// when `exact`, else the normalised weights times the 2^-16 of the horizontal weights.
    y_first: Vec<usize>,
    y_range: Vec<(usize, usize)>,
    y_w: Vec<f32>,
    /// Factor of the vertical sums before rounding: `1 / (Sx * Sy)` when `exact` (the integer
    /// weights of an output sum to `Sx * Sy`), else 1.
    out_scale: f32,
    /// Whether f32 rows are filtered four at a time where four are due, not two: where cells
    /// have more than eight taps (`quads >= 3`; 3840x2160 to 352x352, say). Measured in one
    /// A/B probe (10th percentiles over six alternating runs, RGB and I420 frames to 352x352):
    /// 3840x2160 2979-3426 -> 2120-2350 µs RGB and 1436-1616 -> 1185-1333 µs I420, 2563x1441
    /// (three quads too) 869-1390 -> 635-866 µs RGB; 1003x757 (one quad, two rows) unchanged.
    /// A test runs every size both ways and checks that they give the same bits.
    four_rows: bool,
    /// Integer weights whose horizontal sums fit in 16 signed bits (`255 * Sx < 2^15`): then
    /// the ring holds source rows in pairs `(2p, 2p + 1)`, the sums of both in one 32-bit lane
    /// (row `2p` in the low half), and the vertical pass adds two rows per `vpdpwssd` with
    /// the weights in `yp_w`. Half the stores and ring traffic of f32 rows, and the same
    /// integers (measured: `preprocess_1920x1080_cpu/area`).
    packed: bool,
    /// Per output row when `packed`: its first pair and the range of its pair weights in
    /// `yp_w`, each `w(2p) | w(2p + 1) << 16` (zero for a row outside the cell).
    yp_first: Vec<usize>,
    yp_range: Vec<(usize, usize)>,
    yp_w: Vec<i32>,
}

/// Vectors of `Tables::table` per group.
fn table_stride(exact: bool, quads: usize) -> usize {
    if exact { 2 * quads } else { 1 + 3 * quads }
}

/// Q16 integer weights of one cell that sum to exactly 2^16 (the largest weight takes the
/// rounding remainder), each below 2^16 so that it splits into two unsigned bytes (a single
/// weight of 1 is held as 2^16 - 1).
fn q16_weights(w: &[f32]) -> Vec<i32> {
    let mut q: Vec<i32> = w
        .iter()
        .map(|&v| (f64::from(v) * ONE_Q16).round().clamp(0.0, ONE_Q16 - 1.0) as i32)
        .collect();
    let total: i32 = q.iter().sum();
    if let Some(big) = (0..q.len()).max_by_key(|&i| q[i]) {
        q[big] = (q[big] + (1 << 16) - total).clamp(0, (1 << 16) - 1);
    }
    q
}

/// 1 in the Q16 weights.
const ONE_Q16: f64 = 65536.0;

impl Tables {
    /// Tables from per-axis taps `(first source index, weights)`, as [`super::AreaPlan::new`]
    /// takes them (at most [`MAX_TAPS`] per cell, checked there), for pixels of `channels`
    /// interleaved bytes (1 to 3).
    pub(crate) fn new(
        src: [usize; 2],
        channels: usize,
        x_taps: &[(usize, &[f32])],
        y_taps: &[(usize, &[f32])],
    ) -> Self {
        let c = channels.clamp(1, 3);
        let stride = src[0] * c;
        let values = x_taps.len() * c;
        let max_taps = x_taps.iter().map(|t| t.1.len()).max().unwrap_or(1);
        let quads = max_taps.div_ceil(4).clamp(1, MAX_TAPS / 4);
        let integer = match (
            exact_weights(src[0], x_taps, i32::from(i8::MAX)),
            exact_weights(src[1], y_taps, i32::MAX),
        ) {
            (Some((sx, x)), Some((sy, y)))
                if sx.checked_mul(sy).is_some_and(|d| d <= MAX_EXACT_DIVISOR) =>
            {
                Some(([sx, sy], x, y))
            }
            _ => None,
        };
        let exact = integer.is_some();
        let q: Vec<Vec<i32>> = match &integer {
            Some((_, x, _)) => x.clone(),
            None => x_taps.iter().map(|t| q16_weights(t.1)).collect(),
        };
        // Per output value: its first source byte and its weights (taps `c` bytes apart).
        let taps = |j: usize| -> (usize, &[i32]) { (c * x_taps[j / c].0 + j % c, &q[j / c]) };
        let mut t = Self {
            channels: c,
            stride,
            values,
            quads,
            exact,
            out_scale: 1.0,
            four_rows: quads >= 3,
            ..Self::default()
        };
        let mut j = 0;
        while j < values {
            let (base, _) = taps(j);
            let mut end = j;
            while end < values && end - j < LANES {
                let (b0, w) = taps(end);
                // Cells start further right from one output to the next (shrinking), so
                // `b0 < base` does not happen; it would end the group all the same.
                let last = b0.saturating_add(c.saturating_mul(w.len().saturating_sub(1)));
                if b0 < base || last >= base.saturating_add(WINDOW) {
                    break;
                }
                end += 1;
            }
            // A single output always fits: at most 16 taps span 46 bytes.
            let end = end.max(j + 1);
            // A window that would run past the row's end is moved back to end with the row
            // (its taps still lie in it), so that it is loaded from the row like the others
            // instead of being copied into a padded buffer; only rows shorter than a window
            // need the padding.
            let base = if base + WINDOW > stride && stride >= WINDOW {
                stride - WINDOW
            } else {
                base
            };
            t.groups.push(Group { base, first_out: j });
            if !exact {
                let mut bias = [0i32; LANES];
                for (lane, b) in bias.iter_mut().enumerate().take(end - j) {
                    *b = 128 * taps(j + lane).1.iter().sum::<i32>();
                }
                t.table.push(cast(bias));
            }
            if base + WINDOW <= stride {
                t.inside = t.groups.len();
            }
            for quad in 0..quads {
                let mut index = [0u8; 64];
                let mut high = [0u8; 64];
                let mut low = [0u8; 64];
                for lane in 0..(end - j) {
                    let (b0, w) = taps(j + lane);
                    for k in 0..4 {
                        let tap = 4 * quad + k;
                        if let Some(&wk) = w.get(tap) {
                            let byte = 4 * lane + k;
                            // Below 128 by the window test above; the bytes of a weight
                            // under 2^16 (an integer weight is under 128: one byte).
                            {
                                index[byte] = (b0 + c * tap - base) as u8;
                                high[byte] = (wk >> 8) as u8;
                                low[byte] = wk as u8;
                            }
                        }
                    }
                }
                if exact {
                    t.table.extend::<[__m512i; 2]>([cast(index), cast(low)]);
                } else {
                    t.table
                        .extend::<[__m512i; 3]>([cast(index), cast(high), cast(low)]);
                }
            }
            j = end;
        }
        for (i, &(first, w)) in y_taps.iter().enumerate() {
            t.y_first.push(first);
            t.y_range.push((t.y_w.len(), t.y_w.len() + w.len()));
            match &integer {
                // Integers under 2^24: exact in f32.
                Some((_, _, y)) => t.y_w.extend(y[i].iter().map(|&v| v as f32)),
                None => t.y_w.extend(w.iter().map(|&v| v / ONE_Q16 as f32)),
            }
        }
        if let Some(([sx, sy], _, y)) = &integer {
            {
                t.out_scale = 1.0 / (sx * sy) as f32;
            }
            t.packed = 255 * sx <= i32::from(i16::MAX);
            if t.packed {
                for (&(first, _), w) in y_taps.iter().zip(y) {
                    let pairs = (first / 2)..(first + w.len()).div_ceil(2);
                    t.yp_first.push(pairs.start);
                    t.yp_range.push((t.yp_w.len(), t.yp_w.len() + pairs.len()));
                    let weight = |row: usize| {
                        row.checked_sub(first)
                            .and_then(|k| w.get(k))
                            .copied()
                            .unwrap_or(0)
                    };
                    // Both under 2^15 (`Sy <= MAX_EXACT_DIVISOR`).
                    t.yp_w.extend(
                        pairs.map(|p| (weight(2 * p) & 0xffff) | (weight(2 * p + 1) << 16)),
                    );
                }
            }
        }
        t
    }
}

impl Tables {
    /// Whether the weights are the exact integers of [`exact_weights`].
    #[cfg(test)]
    pub(crate) fn exact(&self) -> bool {
        self.exact
    }
}

/// Scratch buffers reused between frames.
#[derive(Debug, Clone, Default)]
pub(crate) struct Buffers {
    /// The last [`RING`] horizontally filtered source rows, `row_len` values each.
    /// Held as vectors so that rows start on 64-byte boundaries (full groups store aligned).
    ring: Vec<__m512>,
    /// Source row held by each ring slot.
    held: Vec<Option<usize>>,
    /// One output row, rounded, interleaved.
    row: Vec<__m512>,
    /// Where the second row of a pair goes when only one row is filtered.
    spare: Vec<__m512>,
}

/// The ring rows of two different slots, mutably.
fn two_slots(
    ring: &mut [f32],
    row_len: usize,
    a: usize,
    b: usize,
) -> Option<(&mut [f32], &mut [f32])> {
    let mut rows = ring.chunks_exact_mut(row_len.max(1));
    if a < b {
        let first = rows.nth(a)?;
        Some((first, rows.nth(b - a - 1)?))
    } else if b < a {
        let first = rows.nth(b)?;
        Some((rows.nth(a - b - 1)?, first))
    } else {
        None
    }
}

/// The resize of [`super::resize`] with AVX-512; the caller checks [`available`].
#[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
pub(crate) fn resize_avx512(
    (t, dst): (&Tables, [usize; 2]),
    src: &[u8],
    bufs: &mut Buffers,
    mut output: Output<'_, '_>,
) {
    // Room for the last group's full vector, in whole vectors.
    let row_len = (t.values + 2 * LANES - 1) / LANES * LANES;
    let n = t.values;
    let rows = match &output {
        Output::Planes(_) => 0..dst[1],
        Output::Rows { first, values } => *first..(*first + values.len() / n.max(1)).min(dst[1]),
    };
    bufs.ring.resize(RING * row_len / LANES, __m512::zeroed());
    if rows.start == 0 {
        bufs.held.clear();
    }
    bufs.held.resize(RING, None);
    bufs.row.resize(row_len / LANES, __m512::zeroed());
    bufs.spare.resize(row_len / LANES, __m512::zeroed());
    let src_h = src.len() / t.stride.max(1);
    let first_row = rows.start;
    for oy in rows {
        let taps = if t.packed {
            fill_ring_packed(t, src, src_h, row_len, bufs, oy).map(Taps::Pairs)
        } else {
            fill_ring(t, src, src_h, row_len, bufs, oy).map(Taps::Rows)
        };
        let Some(taps) = taps else {
            return;
        };
        let ring: &[f32] = bytemuck::cast_slice(&bufs.ring);
        let out_row: &mut [f32] = bytemuck::cast_slice_mut(&mut bufs.row);
        match &mut output {
            Output::Planes(target) if t.channels == 3 => {
                vertical_dispatch(ring, row_len, taps, t.out_scale, out_row);
                write_row(dst[0], oy, out_row, target);
            }
            Output::Planes(_) => return,
            Output::Rows { values, .. } => {
                let at = (oy - first_row) * n;
                let Some(d) = values.get_mut(at..at + n) else {
                    return;
                };
                if n % LANES == 0 {
                    // Rows of whole vectors (352 values, say) straight into place.
                    vertical_dispatch(ring, row_len, taps, t.out_scale, d);
                } else {
                    vertical_dispatch(ring, row_len, taps, t.out_scale, out_row);
                    if let Some(v) = out_row.get(..n) {
                        d.copy_from_slice(v);
                    }
                }
            }
        }
    }
}

/// The ring rows an output row sums and their weights.
#[derive(Clone, Copy)]
enum Taps<'t> {
    /// First source row and the f32 weights of it and the next ones.
    Rows((usize, &'t [f32])),
    /// First pair of source rows and the packed weights of it and the next ones
    /// ([`Tables::packed`]).
    Pairs((usize, &'t [i32])),
}

/// [`fill_ring`] for [`Tables::packed`]: the ring slot of pair `p` holds the sums of source
/// rows `2p` and `2p + 1`; returns the first pair of output row `oy` and its pair weights.
#[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
fn fill_ring_packed<'t>(
    t: &'t Tables,
    src: &[u8],
    src_h: usize,
    row_len: usize,
    bufs: &mut Buffers,
    oy: usize,
) -> Option<(usize, &'t [i32])> {
    let (&first, &(a, b)) = (t.yp_first.get(oy)?, t.yp_range.get(oy)?);
    let w = t.yp_w.get(a..b)?;
    let ring: &mut [f32] = bytemuck::cast_slice_mut(&mut bufs.ring);
    let row = |sy: usize| src.get(sy * t.stride..(sy + 1) * t.stride);
    // A last row without a partner pairs with itself (its weight is zero).
    let pair = |p: usize| -> Option<[&[u8]; 2]> {
        let a = row(2 * p)?;
        Some([a, row(2 * p + 1).unwrap_or(a)])
    };
    let pairs_h = src_h.div_ceil(2);
    let spare: &mut [f32] = bytemuck::cast_slice_mut(&mut bufs.spare);
    for p in first..first + w.len() {
        let slot = p % RING;
        if bufs.held[slot] == Some(p) {
            continue;
        }
        // Two pairs at once where the next one is still to come.
        let next = p + 1;
        let [a, b] = pair(p)?;
        if next < pairs_h && bufs.held[next % RING] != Some(next) {
            let (out_a, out_b) = two_slots(ring, row_len, slot, next % RING)?;
            let [c, d] = pair(next)?;
            pairs_dispatch::<true>(t, [a, b, c, d], [out_a, out_b]);
            bufs.held[next % RING] = Some(next);
        } else {
            let out = ring.get_mut(slot * row_len..(slot + 1) * row_len)?;
            pairs_dispatch::<false>(t, [a, b, a, b], [out, &mut spare[..]]);
        }
        bufs.held[slot] = Some(p);
    }
    Some((first, w))
}

/// Filters the source rows that output row `oy` reads into the ring, those not there yet, and
/// returns that row's first source row and vertical weights.
#[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
fn fill_ring<'t>(
    t: &'t Tables,
    src: &[u8],
    src_h: usize,
    row_len: usize,
    bufs: &mut Buffers,
    oy: usize,
) -> Option<(usize, &'t [f32])> {
    let (&first, &(a, b)) = (t.y_first.get(oy)?, t.y_range.get(oy)?);
    let w = t.y_w.get(a..b)?;
    let ring: &mut [f32] = bytemuck::cast_slice_mut(&mut bufs.ring);
    let spare: &mut [f32] = bytemuck::cast_slice_mut(&mut bufs.spare);
    for sy in first..first + w.len() {
        let slot = sy % RING;
        if bufs.held[slot] == Some(sy) {
            continue;
        }
        // Four rows at a time where `four_rows` and the next three are still to come: each
        // group's tables are loaded once for all of them.
        let due = |r: usize| r < src_h && bufs.held[r % RING] != Some(r);
        if t.four_rows && (1..4).all(|k| due(sy + k)) {
            let slot_range = |r: usize| (r % RING) * row_len..(r % RING + 1) * row_len;
            let out = ring
                .get_disjoint_mut([
                    slot_range(sy),
                    slot_range(sy + 1),
                    slot_range(sy + 2),
                    slot_range(sy + 3),
                ])
                .ok()?;
            let row = |r: usize| src.get(r * t.stride..(r + 1) * t.stride);
            four_dispatch(t, [row(sy)?, row(sy + 1)?, row(sy + 2)?, row(sy + 3)?], out);
            for r in sy..sy + 4 {
                bufs.held[r % RING] = Some(r);
            }
            continue;
        }
        // Two rows at a time where the next one is still to come.
        let next = sy + 1;
        let pair = next < src_h && bufs.held[next % RING] != Some(next);
        let rows = if pair { 2 } else { 1 };
        let rows_src = src.get(sy * t.stride..(sy + rows) * t.stride)?;
        let (row_a, row_b) = rows_src.split_at(t.stride);
        if pair {
            let (out_a, out_b) = two_slots(ring, row_len, slot, next % RING)?;
            horizontal_dispatch(t, [row_a, row_b], [out_a, out_b]);
            bufs.held[next % RING] = Some(next);
        } else {
            // The second output of the pair goes to a scratch row.
            let out_a = ring.get_mut(slot * row_len..(slot + 1) * row_len)?;
            horizontal_dispatch(t, [row_a, row_a], [out_a, &mut spare[..]]);
        }
        bufs.held[slot] = Some(sy);
    }
    Some((first, w))
}

#[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
fn pairs_dispatch<const TWO: bool>(t: &Tables, rows: [&[u8]; 4], out: [&mut [f32]; 2]) {
    match t.quads {
        1 => horizontal_pairs::<1, TWO>(t, rows, out),
        2 => horizontal_pairs::<2, TWO>(t, rows, out),
        3 => horizontal_pairs::<3, TWO>(t, rows, out),
        _ => horizontal_pairs::<4, TWO>(t, rows, out),
    }
}

#[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
fn four_dispatch(t: &Tables, rows: [&[u8]; 4], out: [&mut [f32]; 4]) {
    match (t.quads, t.exact) {
        (1, true) => horizontal_four::<1, true>(t, rows, out),
        (2, true) => horizontal_four::<2, true>(t, rows, out),
        (3, true) => horizontal_four::<3, true>(t, rows, out),
        (_, true) => horizontal_four::<4, true>(t, rows, out),
        (1, false) => horizontal_four::<1, false>(t, rows, out),
        (2, false) => horizontal_four::<2, false>(t, rows, out),
        (3, false) => horizontal_four::<3, false>(t, rows, out),
        (_, false) => horizontal_four::<4, false>(t, rows, out),
    }
}

#[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
fn horizontal_dispatch(t: &Tables, rows: [&[u8]; 2], out: [&mut [f32]; 2]) {
    match (t.quads, t.exact) {
        (1, true) => horizontal::<1, true>(t, rows, out),
        (2, true) => horizontal::<2, true>(t, rows, out),
        (3, true) => horizontal::<3, true>(t, rows, out),
        (_, true) => horizontal::<4, true>(t, rows, out),
        (1, false) => horizontal::<1, false>(t, rows, out),
        (2, false) => horizontal::<2, false>(t, rows, out),
        (3, false) => horizontal::<3, false>(t, rows, out),
        (_, false) => horizontal::<4, false>(t, rows, out),
    }
}

/// The 128-byte window of a group in a source row, as two vectors (zero-padded past the row's
/// end).
#[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
#[inline]
fn window(row: &[u8], base: usize, inside: bool) -> Option<[__m512i; 2]> {
    let window: [[u8; 64]; 2] = if inside {
        cast(
            *row.get(base..base + WINDOW)
                .map(<&[u8; WINDOW]>::try_from)?
                .ok()?,
        )
    } else {
        let mut padded = [0u8; WINDOW];
        let rest = row.get(base..).unwrap_or(&[]);
        let n = rest.len().min(WINDOW);
        padded[..n].copy_from_slice(&rest[..n]);
        cast(padded)
    };
    Some([cast(window[0]), cast(window[1])])
}

/// Horizontal pass of two source rows (the same row twice when only one is wanted): `Q`
/// groups of four taps per output, integer weights (`EXACT`) or Q16 ones.
#[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
fn horizontal<const Q: usize, const EXACT: bool>(
    t: &Tables,
    rows: [&[u8]; 2],
    out: [&mut [f32]; 2],
) {
    let [out_a, out_b] = out;
    let tables = t.table.chunks_exact(table_stride(EXACT, Q));
    for (i, (g, table)) in t.groups.iter().zip(tables).enumerate() {
        let (Some(da), Some(db)) = (lanes(out_a, g.first_out), lanes(out_b, g.first_out)) else {
            return;
        };
        let inside = i < t.inside;
        let (Some(wa), Some(wb)) = (
            window(rows[0], g.base, inside),
            window(rows[1], g.base, inside),
        ) else {
            return;
        };
        let Some((sum_a, sum_b)) = group_sums::<Q, EXACT>(table, wa, wb) else {
            return;
        };
        *da = cast(_mm512_cvtepi32_ps(sum_a));
        *db = cast(_mm512_cvtepi32_ps(sum_b));
    }
}

/// [`horizontal`] for four source rows, so that each group's tables are loaded once for all
/// four: where cells have more than eight taps (`quads >= 3`, [`Tables::four_rows`]).
#[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
fn horizontal_four<const Q: usize, const EXACT: bool>(
    t: &Tables,
    rows: [&[u8]; 4],
    out: [&mut [f32]; 4],
) {
    let [out_0, out_1, out_2, out_3] = out;
    let tables = t.table.chunks_exact(table_stride(EXACT, Q));
    for (i, (g, table)) in t.groups.iter().zip(tables).enumerate() {
        let f = g.first_out;
        let (Some(d0), Some(d1), Some(d2), Some(d3)) = (
            lanes(out_0, f),
            lanes(out_1, f),
            lanes(out_2, f),
            lanes(out_3, f),
        ) else {
            return;
        };
        let inside = i < t.inside;
        let (Some(w0), Some(w1), Some(w2), Some(w3)) = (
            window(rows[0], g.base, inside),
            window(rows[1], g.base, inside),
            window(rows[2], g.base, inside),
            window(rows[3], g.base, inside),
        ) else {
            return;
        };
        let (Some((s0, s1)), Some((s2, s3))) = (
            group_sums::<Q, EXACT>(table, w0, w1),
            group_sums::<Q, EXACT>(table, w2, w3),
        ) else {
            return;
        };
        *d0 = cast(_mm512_cvtepi32_ps(s0));
        *d1 = cast(_mm512_cvtepi32_ps(s1));
        *d2 = cast(_mm512_cvtepi32_ps(s2));
        *d3 = cast(_mm512_cvtepi32_ps(s3));
    }
}

/// The 16 values of `out` from `first` on, if it has them.
fn lanes(out: &mut [f32], first: usize) -> Option<&mut [f32; LANES]> {
    out.get_mut(first..first + LANES)
        .and_then(|d| <&mut [f32; LANES]>::try_from(d).ok())
}

/// One group's sums over the windows of two rows (`table`: the group's tables).
#[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
#[inline]
fn group_sums<const Q: usize, const EXACT: bool>(
    table: &[__m512i],
    wa: [__m512i; 2],
    wb: [__m512i; 2],
) -> Option<(__m512i, __m512i)> {
    let zero = _mm512_setzero_si512();
    if EXACT {
        let (mut acc_a, mut acc_b) = (zero, zero);
        for quad in table.as_chunks::<2>().0.iter().take(Q) {
            let taps_a = _mm512_permutex2var_epi8(wa[0], quad[0], wa[1]);
            let taps_b = _mm512_permutex2var_epi8(wb[0], quad[0], wb[1]);
            acc_a = _mm512_dpbusd_epi32(acc_a, taps_a, quad[1]);
            acc_b = _mm512_dpbusd_epi32(acc_b, taps_b, quad[1]);
        }
        return Some((acc_a, acc_b));
    }
    // `vpdpbusd` multiplies unsigned bytes by signed ones, four per 32-bit lane: the data by
    // the integer weights (under 128), or the weights' high and low bytes by the data centred
    // to signed bytes (`v ^ 0x80` is `v - 128`).
    let sign = _mm512_set1_epi8(i8::MIN);
    let (&bias, quads) = table.split_first()?;
    let wa = [_mm512_xor_si512(wa[0], sign), _mm512_xor_si512(wa[1], sign)];
    let wb = [_mm512_xor_si512(wb[0], sign), _mm512_xor_si512(wb[1], sign)];
    let (mut high_a, mut low_a, mut high_b, mut low_b) = (zero, zero, zero, zero);
    for quad in quads.as_chunks::<3>().0.iter().take(Q) {
        let taps_a = _mm512_permutex2var_epi8(wa[0], quad[0], wa[1]);
        let taps_b = _mm512_permutex2var_epi8(wb[0], quad[0], wb[1]);
        high_a = _mm512_dpbusd_epi32(high_a, quad[1], taps_a);
        low_a = _mm512_dpbusd_epi32(low_a, quad[2], taps_a);
        high_b = _mm512_dpbusd_epi32(high_b, quad[1], taps_b);
        low_b = _mm512_dpbusd_epi32(low_b, quad[2], taps_b);
    }
    // `sum(w * (v - 128)) + 128 * sum(w)`: the exact Q16 sum.
    let sum =
        |high, low| _mm512_add_epi32(_mm512_add_epi32(_mm512_slli_epi32::<8>(high), low), bias);
    Some((sum(high_a, low_a), sum(high_b, low_b)))
}

/// The horizontal pass of [`Tables::packed`]: the source row pair `rows[0..2]`, and with `TWO`
/// also `rows[2..4]` (so that each group's tables are loaded once for both pairs). The two sums
/// of a pair go into one 32-bit value per output (the first row's in the low half), as bit
/// patterns in an f32 ring row: `out[0]`, and `out[1]` for the second pair.
#[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
fn horizontal_pairs<const Q: usize, const TWO: bool>(
    t: &Tables,
    rows: [&[u8]; 4],
    out: [&mut [f32]; 2],
) {
    let [out_0, out_1] = out;
    let tables = t.table.chunks_exact(table_stride(true, Q));
    for (i, (g, table)) in t.groups.iter().zip(tables).enumerate() {
        let Some(d0) = lanes(out_0, g.first_out) else {
            return;
        };
        let inside = i < t.inside;
        let (Some(w0), Some(w1)) = (
            window(rows[0], g.base, inside),
            window(rows[1], g.base, inside),
        ) else {
            return;
        };
        let (w2, w3) = if TWO {
            let (Some(w2), Some(w3)) = (
                window(rows[2], g.base, inside),
                window(rows[3], g.base, inside),
            ) else {
                return;
            };
            (w2, w3)
        } else {
            (w0, w1)
        };
        let zero = _mm512_setzero_si512();
        let (mut a0, mut a1, mut a2, mut a3) = (zero, zero, zero, zero);
        for quad in table.as_chunks::<2>().0.iter().take(Q) {
            a0 = _mm512_dpbusd_epi32(a0, _mm512_permutex2var_epi8(w0[0], quad[0], w0[1]), quad[1]);
            a1 = _mm512_dpbusd_epi32(a1, _mm512_permutex2var_epi8(w1[0], quad[0], w1[1]), quad[1]);
            if TWO {
                a2 = _mm512_dpbusd_epi32(
                    a2,
                    _mm512_permutex2var_epi8(w2[0], quad[0], w2[1]),
                    quad[1],
                );
                a3 = _mm512_dpbusd_epi32(
                    a3,
                    _mm512_permutex2var_epi8(w3[0], quad[0], w3[1]),
                    quad[1],
                );
            }
        }
        *d0 = cast(_mm512_or_si512(a0, _mm512_slli_epi32::<16>(a1)));
        if TWO {
            let Some(d1) = lanes(out_1, g.first_out) else {
                return;
            };
            *d1 = cast(_mm512_or_si512(a2, _mm512_slli_epi32::<16>(a3)));
        }
    }
}

#[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
fn vertical_dispatch(
    ring: &[f32],
    row_len: usize,
    taps: Taps<'_>,
    out_scale: f32,
    out: &mut [f32],
) {
    match taps {
        Taps::Rows((first, w)) => {
            dispatch_taps!(w.len(), vertical, ring, row_len, first, w, out_scale, out);
        }
        Taps::Pairs((first, w)) => match w.len() {
            1 => vertical_pairs::<1>(ring, row_len, first, w, out_scale, out),
            2 => vertical_pairs::<2>(ring, row_len, first, w, out_scale, out),
            3 => vertical_pairs::<3>(ring, row_len, first, w, out_scale, out),
            4 => vertical_pairs::<4>(ring, row_len, first, w, out_scale, out),
            5 => vertical_pairs::<5>(ring, row_len, first, w, out_scale, out),
            6 => vertical_pairs::<6>(ring, row_len, first, w, out_scale, out),
            7 => vertical_pairs::<7>(ring, row_len, first, w, out_scale, out),
            8 => vertical_pairs::<8>(ring, row_len, first, w, out_scale, out),
            _ => vertical_pairs::<9>(ring, row_len, first, w, out_scale, out),
        },
    }
}

/// [`vertical`] over `P` ring slots of packed row pairs ([`Tables::packed`]): two rows per
/// `vpdpwssd`, then the same rounding of the same integer sums.
#[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
fn vertical_pairs<const P: usize>(
    ring: &[f32],
    row_len: usize,
    first: usize,
    w: &[i32],
    out_scale: f32,
    out: &mut [f32],
) {
    let Some(rows) = ring_rows::<P>(ring, row_len, first, out.len() / LANES) else {
        return;
    };
    let wk: [__m512i; P] =
        std::array::from_fn(|k| _mm512_set1_epi32(w.get(k).copied().unwrap_or(0)));
    let scale = _mm512_set1_ps(out_scale);
    for (j, o) in out.as_chunks_mut::<LANES>().0.iter_mut().enumerate() {
        let mut acc = _mm512_setzero_si512();
        for k in 0..P {
            acc = _mm512_dpwssd_epi32(acc, cast(rows[k][j]), wk[k]);
        }
        // Exact integers under 2^24 (`MAX_EXACT_DIVISOR`), as in `vertical`.
        *o = cast(rounded(_mm512_cvtepi32_ps(acc), scale));
    }
}

/// Ring slots `first..first + N` (mod [`RING`]), `vectors` vectors each, or `None` when a row
/// is shorter.
fn ring_rows<const N: usize>(
    ring: &[f32],
    row_len: usize,
    first: usize,
    vectors: usize,
) -> Option<[&[[f32; LANES]]; N]> {
    let rows: [&[[f32; LANES]]; N] = std::array::from_fn(|k| {
        let slot = (first + k) % RING;
        ring.get(slot * row_len..(slot + 1) * row_len)
            .map_or(&[][..], |r| r.as_chunks::<LANES>().0)
    });
    // Sliced to the same length, so the indexing in the loops needs no bounds checks.
    rows.iter()
        .all(|r| r.len() >= vectors)
        .then(|| std::array::from_fn(|k| &rows[k][..vectors]))
}

/// `acc * scale` rounded to the nearest integer, ties to even.
#[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
#[inline]
fn rounded(acc: __m512, scale: __m512) -> __m512 {
    _mm512_roundscale_ps::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(_mm512_mul_ps(
        acc, scale,
    ))
}

/// One output row from `N` ring rows: the weighted sum times `out_scale`, rounded to the
/// nearest grey level.
#[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
fn vertical<const N: usize>(
    ring: &[f32],
    row_len: usize,
    first: usize,
    w: &[f32],
    out_scale: f32,
    out: &mut [f32],
) {
    let Some(rows) = ring_rows::<N>(ring, row_len, first, out.len() / LANES) else {
        return;
    };
    let wk: [__m512; N] = std::array::from_fn(|k| _mm512_set1_ps(w.get(k).copied().unwrap_or(0.0)));
    let scale = _mm512_set1_ps(out_scale);
    for (j, o) in out.as_chunks_mut::<LANES>().0.iter_mut().enumerate() {
        let mut acc = _mm512_mul_ps(cast(rows[0][j]), wk[0]);
        for k in 1..N {
            acc = _mm512_fmadd_ps(cast(rows[k][j]), wk[k], acc);
        }
        // Exact integer sums times the reciprocal of their divisor (see `MAX_EXACT_DIVISOR`),
        // or times 1.
        *o = cast(rounded(acc, scale));
    }
}

/// Permute indices and lane masks that take channel `c` out of 48 interleaved values.
fn deinterleave_indices(c: usize) -> ([u32; LANES], [u32; LANES], u16) {
    let mut from_ab = [0u32; LANES];
    let mut from_c = [0u32; LANES];
    let mut mask = 0u16;
    for i in 0..LANES {
        let v = 3 * i + c;
        if v < 32 {
            from_ab[i] = v as u32;
        } else {
            from_c[i] = (v - 32) as u32;
            mask |= 1 << i;
        }
    }
    (from_ab, from_c, mask)
}

/// One output row (`row`: rounded values, interleaved) scaled and written into the planes.
#[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
fn write_row(dst_w: usize, oy: usize, row: &[f32], target: &mut Target<'_>) {
    let [in_w, in_h] = target.input_size;
    let plane_len = in_w * in_h;
    let groups = dst_w / LANES;
    for (p, &c) in target.planes.iter().enumerate() {
        let (scale, mean, std) = target.affine[p];
        // `x - 0` and `x / 1` are exact, so skipping them gives the same bits.
        let plain = mean == 0.0 && std == 1.0;
        let (scale_v, mean_v, std_v) = (
            _mm512_set1_ps(scale),
            _mm512_set1_ps(mean),
            _mm512_set1_ps(std),
        );
        let (from_ab, from_c, mask) = deinterleave_indices(c);
        let (from_ab, from_c): (__m512i, __m512i) = (cast(from_ab), cast(from_c));
        let start = p * plane_len + (oy + target.offset[1]) * in_w + target.offset[0];
        let Some(dst) = target.out.get_mut(start..start + dst_w) else {
            continue;
        };
        let (body, tail) = dst.split_at_mut(groups * LANES);
        let chunks = row.as_chunks::<{ 3 * LANES }>().0;
        for (d, src) in body.as_chunks_mut::<LANES>().0.iter_mut().zip(chunks) {
            let [a, b, cc]: [[f32; LANES]; 3] = cast(*src);
            let v = _mm512_permutex2var_ps(cast(a), from_ab, cast(b));
            let v = _mm512_mask_permutexvar_ps(v, mask, from_c, cast(cc));
            let v = _mm512_mul_ps(v, scale_v);
            let v = if plain {
                v
            } else {
                _mm512_div_ps(_mm512_sub_ps(v, mean_v), std_v)
            };
            *d = cast(v);
        }
        for (i, d) in tail.iter_mut().enumerate() {
            let x = row
                .get(3 * (groups * LANES + i) + c)
                .copied()
                .unwrap_or(0.0)
                * scale;
            *d = if plain { x } else { (x - mean) / std };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn q16_weights_sum_to_one() {
        for w in [
            &[0.3f32, 0.3, 0.4][..],
            &[1.0 / 3.0; 3],
            &[0.1, 0.18, 0.18, 0.18, 0.18, 0.18],
            &[1.0],
        ] {
            let q = q16_weights(w);
            let sum: i32 = q.iter().sum();
            assert!(q.iter().all(|&v| (0..1 << 16).contains(&v)), "{w:?}: {q:?}");
            // A single weight of 1 is held as 2^16 - 1, the one value short.
            assert!(
                sum == 1 << 16 || (w.len() == 1 && sum == (1 << 16) - 1),
                "{w:?}: {q:?}"
            );
        }
    }

    /// The area weights of `src` pixels shrunk to `dst`: per output, its first source pixel
    /// and the overlaps divided by the cell size.
    fn weights(src: usize, dst: usize) -> Vec<(usize, Vec<f32>)> {
        let scale = src as f64 / dst as f64;
        (0..dst)
            .map(|i| {
                let (f1, f2) = (i as f64 * scale, (i + 1) as f64 * scale);
                let first = f1.floor() as usize;
                let last = (f2.ceil() as usize).min(src);
                let w = (first..last)
                    .map(|k| {
                        let overlap = (f2.min(k as f64 + 1.0) - f1.max(k as f64)).max(0.0);
                        (overlap / scale) as f32
                    })
                    .collect();
                (first, w)
            })
            .collect()
    }

    fn as_taps(w: &[(usize, Vec<f32>)]) -> Vec<(usize, &[f32])> {
        w.iter().map(|(f, w)| (*f, &w[..])).collect()
    }

    /// Pseudo-random RGB bytes of a `size` frame.
    fn noise(size: [usize; 2]) -> Vec<u8> {
        (0..size[0] * size[1] * 3)
            .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
            .collect()
    }

    /// `pixels` (RGB) resized with `plan` into the model's planes (BGR order, scaled by 1/255).
    fn rgb_planes(plan: &super::super::AreaPlan, pixels: &[u8], dst: [usize; 2]) -> Vec<f32> {
        let mut out = vec![f32::NAN; 3 * dst[0] * dst[1]];
        let mut target = Target {
            out: &mut out,
            input_size: dst,
            offset: [0, 0],
            planes: [2, 1, 0],
            affine: [(1.0 / 255.0, 0.0, 1.0); 3],
        };
        let mut bufs = super::super::AreaBuffers::default();
        super::super::resize(plan, pixels, &mut bufs, &mut target);
        out
    }

    /// `plane` resized with `plan` in bands of three output rows (the ring carrying over).
    fn plane_bands(plan: &super::super::PlanePlan, plane: &[u8], dst: [usize; 2]) -> Vec<f32> {
        let mut out = vec![f32::NAN; dst[0] * dst[1]];
        let mut bufs = super::super::AreaBuffers::default();
        for (band, rows) in out.chunks_mut(3 * dst[0]).enumerate() {
            super::super::resize_plane(plan, plane, &mut bufs, 3 * band, rows);
        }
        out
    }

    /// Whether `a` and `b` are finite and the same bits.
    fn same_bits(a: &[f32], b: &[f32]) -> bool {
        a.iter().all(|v| v.is_finite())
            && a.len() == b.len()
            && a.iter().zip(b).all(|(a, b)| a.to_bits() == b.to_bits())
    }

    /// For each size, the tables (checked with `expect`) against a copy with `change` applied:
    /// RGB and banded plane results must have the same bits.
    fn compare_tables(
        sizes: &[([usize; 2], [usize; 2])],
        expect: impl Fn(&Tables) -> bool,
        change: impl Fn(&mut Tables),
    ) {
        for &(src, dst) in sizes {
            let (xw, yw) = (weights(src[0], dst[0]), weights(src[1], dst[1]));
            let (x_taps, y_taps) = (as_taps(&xw), as_taps(&yw));
            let name = format!("{src:?} -> {dst:?}");
            let pixels = noise(src);
            let plan = super::super::AreaPlan::new(src, dst, &x_taps, &y_taps).expect(&name);
            assert!(expect(&plan.avx512), "{name}: not the tables wanted");
            let mut changed = plan.clone();
            change(&mut changed.avx512);
            assert!(
                same_bits(
                    &rgb_planes(&plan, &pixels, dst),
                    &rgb_planes(&changed, &pixels, dst)
                ),
                "{name}: RGB"
            );
            let plane = &pixels[..src[0] * src[1]];
            let plan = super::super::PlanePlan::new(src, &x_taps, &y_taps);
            assert!(
                plan.avx512.as_ref().is_some_and(&expect),
                "{name}: plane tables"
            );
            let mut changed = plan.clone();
            if let Some(t) = changed.avx512.as_mut() {
                change(t);
            }
            assert!(
                same_bits(
                    &plane_bands(&plan, plane, dst),
                    &plane_bands(&changed, plane, dst)
                ),
                "{name}: plane"
            );
        }
    }

    /// The packed path (row pairs in 16-bit halves, two pairs per table load, `vpdpwssd`)
    /// gives the bits of the f32 rows it replaces: RGB into planes and planes in bands of three
    /// rows (the ring carrying over), for odd source heights (the last row paired with itself),
    /// one and several pairs per output row, and 1080p.
    #[test]
    fn packed_row_pairs_give_the_bits_of_f32_rows() {
        if !available() {
            eprintln!("no AVX-512 (F, BW, VBMI, VNNI) on this CPU: the packed path does not run");
            return;
        }
        compare_tables(
            &[
                ([1920, 1080], [352, 352]),
                ([640, 480], [352, 352]),
                ([45, 15], [8, 5]),
                ([97, 35], [13, 7]),
                ([33, 21], [11, 7]),
                ([130, 9], [20, 9]),
            ],
            |t| t.packed,
            |t| t.packed = false,
        );
    }

    /// f32 rows (Q16 weights, and integer ones too wide to pack) filtered four at a time give
    /// the bits of two at a time, each size run both ways: 4K to 352x352 (four by default: its
    /// divisor is too large for the integer path), odd sizes, shrinks under 2x, and source
    /// heights that leave one, two or three rows for the last batch.
    #[test]
    fn four_row_batches_give_the_bits_of_pairs() {
        if !available() {
            eprintln!("no AVX-512 (F, BW, VBMI, VNNI) on this CPU: the kernel does not run");
            return;
        }
        compare_tables(
            &[
                ([3840, 2160], [352, 352]),
                ([1003, 757], [101, 67]),
                ([997, 611], [70, 41]),
                ([401, 203], [397, 202]),
                ([151, 21], [100, 10]),
                ([1003, 22], [333, 7]),
            ],
            |t| !t.packed,
            |t| t.four_rows = !t.four_rows,
        );
        // 4K to 352x352 takes four rows by default, the others two.
        let (xw, yw) = (weights(3840, 352), weights(2160, 352));
        let plan =
            super::super::AreaPlan::new([3840, 2160], [352, 352], &as_taps(&xw), &as_taps(&yw));
        assert!(plan.is_some_and(|p| p.avx512.four_rows && !p.avx512.exact));
    }

    /// 1920 to 352 has cells of 60/11 pixels: integer weights of at most 11 that sum to 60;
    /// 1003 to 101 (coprime) has weights of up to 101 summing to 1003, too large a divisor
    /// with any height for the exact path (`MAX_EXACT_DIVISOR`).
    #[test]
    fn exact_weights_are_the_integer_overlaps() {
        let hd = weights(1920, 352);
        let taps: Vec<(usize, &[f32])> = hd.iter().map(|(f, w)| (*f, &w[..])).collect();
        let (s, w) = exact_weights(1920, &taps, 127).expect("integer weights");
        assert_eq!(s, 60);
        assert!(w.iter().all(|c| c.iter().sum::<i32>() == 60));
        assert_eq!(w.iter().flatten().max(), Some(&11));
        assert_eq!(&w[0][..], &[11, 11, 11, 11, 11, 5]);
        // Weights over the limit are refused.
        assert!(exact_weights(1920, &taps, 10).is_none());
        let odd = weights(1003, 101);
        let taps: Vec<(usize, &[f32])> = odd.iter().map(|(f, w)| (*f, &w[..])).collect();
        let (s, w) = exact_weights(1003, &taps, 127).expect("integer weights");
        assert_eq!((s, w.iter().flatten().max()), (1003, Some(&101)));
        assert!(s * 16 > MAX_EXACT_DIVISOR);
        // Not the weights of 1003 pixels: the sums are checked.
        let halves = [0.5f32, 0.5];
        assert!(exact_weights(5, &[(0, &halves[..])], 127).is_none());
    }

    #[test]
    fn groups_cover_every_output_once_inside_their_window() {
        let w = [0.2f32; 5];
        let x_taps: Vec<(usize, &[f32])> = (0..37).map(|i| (i * 5, &w[..])).collect();
        let y_taps: Vec<(usize, &[f32])> = vec![(0, &w[..])];
        let t = Tables::new([185, 1], 3, &x_taps, &y_taps);
        assert_eq!(t.values, 111);
        let firsts: Vec<usize> = t.groups.iter().map(|g| g.first_out).collect();
        assert_eq!(firsts[0], 0);
        assert!(
            firsts
                .windows(2)
                .all(|p| p[1] > p[0] && p[1] - p[0] <= LANES)
        );
        assert_eq!(
            t.table.len(),
            t.groups.len() * table_stride(t.exact, t.quads)
        );
        // Rows of at least a window: every window is moved inside the row.
        assert_eq!(t.inside, t.groups.len());
        assert!(
            t.inside <= t.groups.len()
                && t.groups[..t.inside]
                    .iter()
                    .all(|g| g.base + WINDOW <= t.stride)
        );
        for (g, group) in t.groups.iter().enumerate() {
            let end = t.groups.get(g + 1).map_or(t.values, |n| n.first_out);
            for j in group.first_out..end {
                let last = 3 * x_taps[j / 3].0 + j % 3 + 3 * 4;
                assert!(last < group.base + WINDOW && 3 * x_taps[j / 3].0 + j % 3 >= group.base);
            }
        }
    }
}
