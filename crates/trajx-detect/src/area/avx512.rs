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
//!    gathers the four source bytes of each of the 16 outputs into its 32-bit lane, and two
//!    `vpdpbusd` add their products with the high and the low bytes of the Q16 weights (the
//!    data centred to signed bytes, `v - 128`, put back by a per-output constant). The sums are
//!    exact integers; the only rounding is that of the weights to 2^-16, adjusted to sum to
//!    exactly 1 per output. The results, as f32 (exact: under 2^24), go into a ring of the last
//!    filtered rows. Rows are filtered two at a time, so that each group's tables are loaded
//!    once for both.
//! 2. **Vertical pass, once per output row**: `sum_k w_k * row_k` over the ring rows with f32
//!    weights (FMA), then rounded to the nearest grey level, ties to even, as OpenCV's
//!    `saturate_cast<uchar>` does.
//! 3. **Output**: `(value * scale - mean) / std` (or `value * scale`), with the same f32
//!    operations as the other kernels, de-interleaved into the planes with two `vpermt2ps` per
//!    16 values.
//!
//! The result is not bit-identical to the 16-bit kernels, which truncate every product: it is
//! closer to the exact area average. Measured on a 1080p frame to 352x352: 0.015 % of the values
//! are not the nearest grey level to the exact (f64) average, against 0.51 % for the 16-bit
//! kernels (`preprocess::tests`); 0.01 % differ from OpenCV's `INTER_AREA` by one level,
//! against 0.50 % (`tests/opencv_resize.rs`). It is also somewhat faster: 1080p to 352x352 took
//! 488 µs of CPU time against the AVX2 kernel's 603 µs in one criterion run
//! (`preprocess_1920x1080_cpu`), bound by the permutes and the byte products.
//!
//! As in [`super::avx2`], the intrinsics are safe inside `#[target_feature]` functions; the one
//! `unsafe` is the call into them from [`super::resize`] after run-time detection, and memory is
//! only touched through slices and by-value `bytemuck` casts.

use std::arch::x86_64::{
    __m512, __m512i, _MM_FROUND_NO_EXC, _MM_FROUND_TO_NEAREST_INT, _mm512_add_epi32,
    _mm512_cvtepi32_ps, _mm512_div_ps, _mm512_dpbusd_epi32, _mm512_fmadd_ps,
    _mm512_mask_permutexvar_ps, _mm512_mul_ps, _mm512_permutex2var_epi8, _mm512_permutex2var_ps,
    _mm512_roundscale_ps, _mm512_set1_epi8, _mm512_set1_ps, _mm512_setzero_si512,
    _mm512_slli_epi32, _mm512_sub_ps, _mm512_xor_si512,
};

use bytemuck::{Zeroable, cast};

use super::{MAX_TAPS, Target};

/// Bytes of source row one group of outputs may draw from: the two 64-byte tables of
/// `vpermt2b`.
const WINDOW: usize = 128;

/// Outputs per group: the 32-bit lanes of one vector.
const LANES: usize = 16;

/// Slots of the ring of filtered rows: the most an output row reads, plus the row filtered
/// ahead with it in pairs (and one to spare).
const RING: usize = MAX_TAPS + 2;

/// Whether this CPU runs the AVX-512 path (checked by the standard library, then cached).
pub(crate) fn available() -> bool {
    std::arch::is_x86_feature_detected!("avx512f")
        && std::arch::is_x86_feature_detected!("avx512bw")
        && std::arch::is_x86_feature_detected!("avx512vbmi")
        && std::arch::is_x86_feature_detected!("avx512vnni")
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
    /// Bytes per source row.
    stride: usize,
    /// Output values per row (`3 * dst_w`).
    values: usize,
    groups: Vec<Group>,
    /// Groups of four taps per output (the largest cell's taps, divided by four, rounded up).
    quads: usize,
    /// Groups (a prefix of `groups`) whose window lies inside the source row.
    inside: usize,
    /// Per group: the centring constant of every output (`128 * sum(w)`), then per quad three
    /// vectors: the permute indices (the in-window byte offsets of four taps of every output,
    /// the four bytes of its lane), the high and the low bytes of the Q16 weights of those taps.
    table: Vec<__m512i>,
    /// Per output row: first source row and its f32 weights (in `y_w`), which include the
    /// 2^-16 of the horizontal weights.
    y_first: Vec<usize>,
    y_range: Vec<(usize, usize)>,
    y_w: Vec<f32>,
}

/// Q16 integer weights of one cell that sum to exactly 2^16 (the largest weight takes the
/// rounding remainder), each below 2^16 so that it splits into two unsigned bytes (a single
/// weight of 1 is held as 2^16 - 1).
#[allow(clippy::cast_possible_truncation)]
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
    /// takes them (at most [`MAX_TAPS`] per cell, checked there).
    pub(crate) fn new(
        src_w: usize,
        x_taps: &[(usize, &[f32])],
        y_taps: &[(usize, &[f32])],
    ) -> Self {
        let stride = src_w * 3;
        let values = x_taps.len() * 3;
        let max_taps = x_taps.iter().map(|t| t.1.len()).max().unwrap_or(1);
        let quads = max_taps.div_ceil(4).clamp(1, MAX_TAPS / 4);
        let q: Vec<Vec<i32>> = x_taps.iter().map(|t| q16_weights(t.1)).collect();
        // Per output value: its first source byte and its Q16 weights (taps 3 bytes apart).
        let taps = |j: usize| -> (usize, &[i32]) { (3 * x_taps[j / 3].0 + j % 3, &q[j / 3]) };
        let mut t = Self {
            stride,
            values,
            quads,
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
                if b0 < base || b0 + 3 * w.len().saturating_sub(1) >= base + WINDOW {
                    break;
                }
                end += 1;
            }
            // A single output always fits: at most 16 taps span 46 bytes.
            let end = end.max(j + 1);
            t.groups.push(Group { base, first_out: j });
            let mut bias = [0i32; LANES];
            for (lane, b) in bias.iter_mut().enumerate().take(end - j) {
                *b = 128 * taps(j + lane).1.iter().sum::<i32>();
            }
            t.table.push(cast(bias));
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
                            // under 2^16.
                            #[allow(clippy::cast_possible_truncation)]
                            {
                                index[byte] = (b0 + 3 * tap - base) as u8;
                                high[byte] = (wk >> 8) as u8;
                                low[byte] = wk as u8;
                            }
                        }
                    }
                }
                t.table
                    .extend::<[__m512i; 3]>([cast(index), cast(high), cast(low)]);
            }
            j = end;
        }
        for &(first, w) in y_taps {
            t.y_first.push(first);
            t.y_range.push((t.y_w.len(), t.y_w.len() + w.len()));
            #[allow(clippy::cast_possible_truncation)]
            t.y_w.extend(w.iter().map(|&v| v / ONE_Q16 as f32));
        }
        t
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
    plan: &super::AreaPlan,
    src: &[u8],
    bufs: &mut Buffers,
    target: &mut Target<'_>,
) {
    let t = &plan.avx512;
    // Room for the last group's full vector, in whole vectors.
    let row_len = (t.values + 2 * LANES - 1) / LANES * LANES;
    bufs.ring.resize(RING * row_len / LANES, __m512::zeroed());
    bufs.held.clear();
    bufs.held.resize(RING, None);
    let src_h = src.len() / t.stride.max(1);
    bufs.row.resize(row_len / LANES, __m512::zeroed());
    let ring: &mut [f32] = bytemuck::cast_slice_mut(&mut bufs.ring);
    let out_row: &mut [f32] = bytemuck::cast_slice_mut(&mut bufs.row);
    bufs.spare.resize(row_len / LANES, __m512::zeroed());
    let spare: &mut [f32] = bytemuck::cast_slice_mut(&mut bufs.spare);
    for oy in 0..plan.dst[1] {
        let (Some(&first), Some(&(a, b))) = (t.y_first.get(oy), t.y_range.get(oy)) else {
            return;
        };
        let Some(w) = t.y_w.get(a..b) else {
            return;
        };
        for sy in first..first + w.len() {
            let slot = sy % RING;
            if bufs.held[slot] == Some(sy) {
                continue;
            }
            // Two rows at a time where the next one is still to come: each group's tables are
            // loaded once for both.
            let next = sy + 1;
            let pair = next < src_h && bufs.held[next % RING] != Some(next);
            let rows = if pair { 2 } else { 1 };
            let Some(rows_src) = src.get(sy * t.stride..(sy + rows) * t.stride) else {
                return;
            };
            let (row_a, row_b) = rows_src.split_at(t.stride);
            if pair {
                let Some((out_a, out_b)) = two_slots(ring, row_len, slot, next % RING) else {
                    return;
                };
                horizontal_dispatch(t, [row_a, row_b], [out_a, out_b]);
                bufs.held[next % RING] = Some(next);
            } else {
                // The second output of the pair goes to a scratch row.
                let Some(out_a) = ring.get_mut(slot * row_len..(slot + 1) * row_len) else {
                    return;
                };
                horizontal_dispatch(t, [row_a, row_a], [out_a, &mut spare[..]]);
            }
            bufs.held[slot] = Some(sy);
        }
        vertical_dispatch(ring, row_len, first, w, out_row);
        write_row(plan, oy, out_row, target);
    }
}

#[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
fn horizontal_dispatch(t: &Tables, rows: [&[u8]; 2], out: [&mut [f32]; 2]) {
    match t.quads {
        1 => horizontal::<1>(t, rows, out),
        2 => horizontal::<2>(t, rows, out),
        3 => horizontal::<3>(t, rows, out),
        _ => horizontal::<4>(t, rows, out),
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
/// groups of four taps per output.
#[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
fn horizontal<const Q: usize>(t: &Tables, rows: [&[u8]; 2], out: [&mut [f32]; 2]) {
    let [out_a, out_b] = out;
    // `vpdpbusd` multiplies unsigned bytes (the weights' high and low bytes) by signed ones
    // (the data, centred: `v ^ 0x80` is `v - 128`), four per 32-bit lane.
    let sign = _mm512_set1_epi8(i8::MIN);
    let tables = t.table.chunks_exact(1 + 3 * Q);
    for (i, (g, table)) in t.groups.iter().zip(tables).enumerate() {
        let range = g.first_out..g.first_out + LANES;
        let (Some(da), Some(db)) = (out_a.get_mut(range.clone()), out_b.get_mut(range)) else {
            return;
        };
        let (Ok(da), Ok(db)) = (
            <&mut [f32; LANES]>::try_from(da),
            <&mut [f32; LANES]>::try_from(db),
        ) else {
            return;
        };
        let inside = i < t.inside;
        let (Some(wa), Some(wb)) = (
            window(rows[0], g.base, inside),
            window(rows[1], g.base, inside),
        ) else {
            return;
        };
        let Some((&bias, quads)) = table.split_first() else {
            return;
        };
        let wa = [_mm512_xor_si512(wa[0], sign), _mm512_xor_si512(wa[1], sign)];
        let wb = [_mm512_xor_si512(wb[0], sign), _mm512_xor_si512(wb[1], sign)];
        let zero = _mm512_setzero_si512();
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
        let sum = |high, low| {
            let s = _mm512_add_epi32(_mm512_add_epi32(_mm512_slli_epi32::<8>(high), low), bias);
            cast::<__m512, [f32; LANES]>(_mm512_cvtepi32_ps(s))
        };
        *da = sum(high_a, low_a);
        *db = sum(high_b, low_b);
    }
}

#[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
fn vertical_dispatch(ring: &[f32], row_len: usize, first: usize, w: &[f32], out: &mut [f32]) {
    dispatch_taps!(w.len(), vertical, ring, row_len, first, w, out);
}

/// One output row from `N` ring rows: the weighted sum, rounded to the nearest grey level.
#[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
fn vertical<const N: usize>(
    ring: &[f32],
    row_len: usize,
    first: usize,
    w: &[f32],
    out: &mut [f32],
) {
    let vectors = out.len() / LANES;
    let rows: [&[[f32; LANES]]; N] = std::array::from_fn(|k| {
        let slot = (first + k) % RING;
        ring.get(slot * row_len..(slot + 1) * row_len)
            .map_or(&[][..], |r| r.as_chunks::<LANES>().0)
    });
    if rows.iter().any(|r| r.len() < vectors) {
        return;
    }
    // Sliced to the same length, so the indexing below needs no bounds checks.
    let rows: [&[[f32; LANES]]; N] = std::array::from_fn(|k| &rows[k][..vectors]);
    let wk: [__m512; N] = std::array::from_fn(|k| _mm512_set1_ps(w.get(k).copied().unwrap_or(0.0)));
    for (j, o) in out.as_chunks_mut::<LANES>().0.iter_mut().enumerate() {
        let mut acc = _mm512_mul_ps(cast(rows[0][j]), wk[0]);
        for k in 1..N {
            acc = _mm512_fmadd_ps(cast(rows[k][j]), wk[k], acc);
        }
        let rounded =
            _mm512_roundscale_ps::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(acc);
        *o = cast(rounded);
    }
}

/// Permute indices and lane masks that take channel `c` out of 48 interleaved values.
fn deinterleave_indices(c: usize) -> ([u32; LANES], [u32; LANES], u16) {
    let mut from_ab = [0u32; LANES];
    let mut from_c = [0u32; LANES];
    let mut mask = 0u16;
    for i in 0..LANES {
        let v = 3 * i + c;
        #[allow(clippy::cast_possible_truncation)]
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
fn write_row(plan: &super::AreaPlan, oy: usize, row: &[f32], target: &mut Target<'_>) {
    let dst_w = plan.dst[0];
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

    #[test]
    fn groups_cover_every_output_once_inside_their_window() {
        let w = [0.2f32; 5];
        let x_taps: Vec<(usize, &[f32])> = (0..37).map(|i| (i * 5, &w[..])).collect();
        let y_taps: Vec<(usize, &[f32])> = vec![(0, &w[..])];
        let t = Tables::new(185, &x_taps, &y_taps);
        assert_eq!(t.values, 111);
        let firsts: Vec<usize> = t.groups.iter().map(|g| g.first_out).collect();
        assert_eq!(firsts[0], 0);
        assert!(
            firsts
                .windows(2)
                .all(|p| p[1] > p[0] && p[1] - p[0] <= LANES)
        );
        assert_eq!(t.table.len(), t.groups.len() * (1 + t.quads * 3));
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
