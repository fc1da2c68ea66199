//! The area filter of [`super`] with 256-bit AVX2 vectors, chosen at run time on x86-64 CPUs
//! that have AVX2 (every x86-64 server and desktop CPU since 2013–2015).
//!
//! It gives the same bits as the portable path (tested in `preprocess::tests`); the vector width,
//! the blocking and the multiply differ:
//!
//! - **Signed multiplies on centred values.** LLVM 22 lowers the unsigned high-half multiply
//!   (`vpmulhuw`, and the 128-bit one inside AVX2 code) into 32-bit zero-extends, multiplies and
//!   packs, which ran slower than the whole 128-bit path (measured). The signed `vpmulhw` is
//!   lowered as written, so the data are centred: a byte `v` becomes `(v ^ 0x80) << 8`, which is
//!   `(v - 128) * 256` as a signed number, and a filtered value `u` is kept as `u - 2^15`. With
//!   even Q16 weights `w` (see [`super::q16`]) the signed high half is exactly the unsigned one
//!   minus `w / 2`, so each output row and column starts its sum at the constant that puts the
//!   difference back; a weight of 2^15 or more (cells under two source pixels) is negative as a
//!   signed number, and its product also adds the data value, through a per-weight mask.
//! - **Vertical pass**: 32 source bytes per step. The in-lane unpacks leave each filtered row in
//!   a permuted order (per 32 bytes: `0..8, 16..24 | 8..16, 24..32`), undone by the transpose.
//! - **Transpose**: blocks of 16 output rows, so that one vector holds one source column of the
//!   16 rows (`vperm2i128`, then three in-lane unpack stages).
//! - **Horizontal pass**: the same windows and weights, 16 rows at a time.
//! - **Output**: 16x16 transposes back to rows, `vpmovzxwd` and `vcvtdq2ps`, 8 floats per store.
//!
//! The intrinsics are safe to call inside `#[target_feature(enable = "avx2")]` functions; the
//! one `unsafe` in the crate is the call into them from [`super::resize`], after run-time
//! detection. Memory is only touched through slices and by-value `bytemuck` casts.

use std::arch::x86_64::{
    __m128i, __m256, __m256i, _mm256_add_epi16, _mm256_and_si256, _mm256_castsi256_si128,
    _mm256_cvtepi32_ps, _mm256_cvtepu16_epi32, _mm256_div_ps, _mm256_extracti128_si256,
    _mm256_mul_ps, _mm256_mulhi_epi16, _mm256_permute2x128_si256, _mm256_set1_epi8, _mm256_set1_ps,
    _mm256_setzero_si256, _mm256_srli_epi16, _mm256_sub_ps, _mm256_unpackhi_epi8,
    _mm256_unpackhi_epi16, _mm256_unpackhi_epi32, _mm256_unpackhi_epi64, _mm256_unpacklo_epi8,
    _mm256_unpacklo_epi16, _mm256_unpacklo_epi32, _mm256_unpacklo_epi64, _mm256_xor_si256,
};

use bytemuck::{Zeroable, cast};

use wide::u16x8;

use super::{AreaPlan, Target};

/// Output rows per block: the lanes of one 16-bit vector.
const BLOCK: usize = 16;

/// Whether this CPU runs the AVX2 path (checked once by the standard library, then cached).
pub(crate) fn available() -> bool {
    std::arch::is_x86_feature_detected!("avx2")
}

/// Scratch buffers reused between frames.
#[derive(Debug, Clone, Default)]
pub(crate) struct Buffers {
    /// Sixteen vertically filtered rows, `per_row` vectors each, in the permuted order above.
    rows: Vec<__m256i>,
    /// One vector per source value (column), lanes = the sixteen rows.
    columns: Vec<__m256i>,
    /// Horizontal results per plane and output column, lanes = the sixteen rows.
    out: Vec<__m256i>,
}

/// The plan's weights as 256-bit vectors, and the constants each sum starts from.
#[derive(Debug, Clone, Default)]
pub(crate) struct Tables {
    /// Per vertical weight: the weight splat, and its correction mask (all ones for a weight of
    /// 2^15 or more).
    y_w: Vec<[__m256i; 2]>,
    /// Per output row: `sum(w) / 2 - 2^15`, so that the sum ends as the filtered value minus 2^15.
    y_start: Vec<__m256i>,
    /// Whether any of an output row's weights needs the correction.
    y_big: Vec<bool>,
    /// Per horizontal weight, as `y_w`.
    x_w: Vec<[__m256i; 2]>,
    /// Per output column: `sum(w) / 2 + round_q8`, so that the sum ends rounded, in Q8.
    x_start: Vec<__m256i>,
    x_big: bool,
}

fn weight(v: u16) -> [__m256i; 2] {
    let mask = if v >= 0x8000 { u16::MAX } else { 0 };
    [cast([v; 16]), cast([mask; 16])]
}

fn half_sum(w: &[u16x8]) -> u16 {
    w.iter()
        .fold(0u16, |acc, v| acc.wrapping_add(v.as_array()[0] / 2))
}

impl Tables {
    pub(crate) fn new(
        y_range: &[(usize, usize)],
        y_w: &[u16x8],
        taps_x: usize,
        x_w: &[u16x8],
        round_q8: u16,
    ) -> Self {
        let big = |w: &[u16x8]| w.iter().any(|v| v.as_array()[0] >= 0x8000);
        let rows = y_range.iter().filter_map(|&(a, b)| y_w.get(a..b));
        Self {
            y_w: y_w.iter().map(|w| weight(w.as_array()[0])).collect(),
            y_start: rows
                .clone()
                .map(|w| cast([half_sum(w).wrapping_sub(0x8000); 16]))
                .collect(),
            y_big: rows.map(big).collect(),
            x_w: x_w.iter().map(|w| weight(w.as_array()[0])).collect(),
            x_start: x_w
                .chunks(taps_x.max(1))
                .map(|w| cast([half_sum(w).wrapping_add(round_q8); 16]))
                .collect(),
            x_big: big(x_w),
        }
    }
}

/// Signed high half of `a * w`, plus `a` where the weight is negative as a signed number.
#[target_feature(enable = "avx2")]
#[inline]
fn mul_high<const BIG: bool>(a: __m256i, w: &[__m256i; 2]) -> __m256i {
    let p = _mm256_mulhi_epi16(a, w[0]);
    if BIG {
        _mm256_add_epi16(p, _mm256_and_si256(a, w[1]))
    } else {
        p
    }
}

/// The resize of [`super::resize`] with AVX2; the caller checks [`available`].
#[target_feature(enable = "avx2")]
pub(crate) fn resize_avx2(
    plan: &AreaPlan,
    src: &[u8],
    bufs: &mut Buffers,
    target: &mut Target<'_>,
) {
    let stride = plan.src_w * 3;
    // Vectors per filtered row: 32 source bytes give two.
    let per_row = stride.div_ceil(32) * 2;
    let [dst_w, dst_h] = plan.dst;
    let window_end = plan.x_first.iter().max().copied().unwrap_or(0) + plan.taps_x;
    let zero = __m256i::zeroed();
    bufs.rows.resize(BLOCK * per_row, zero);
    bufs.columns
        .resize((per_row * 16).max(window_end * 3), zero);
    bufs.out.resize(3 * dst_w, zero);
    for block in 0..dst_h.div_ceil(BLOCK) {
        let oy0 = block * BLOCK;
        let rows = (dst_h - oy0).min(BLOCK);
        vertical_block(plan, src, oy0, rows, per_row, &mut bufs.rows);
        transpose_block(per_row, &bufs.rows, &mut bufs.columns);
        horizontal_dispatch(plan, &bufs.columns, &mut bufs.out);
        write_block(plan, oy0, rows, &bufs.out, target);
    }
}

#[target_feature(enable = "avx2")]
fn vertical_block(
    plan: &AreaPlan,
    src: &[u8],
    oy0: usize,
    rows: usize,
    per_row: usize,
    out: &mut [__m256i],
) {
    let stride = plan.src_w * 3;
    for (r, out) in out.chunks_exact_mut(per_row).take(rows).enumerate() {
        let oy = oy0 + r;
        let (start, end) = plan.y_range[oy];
        let t = &plan.avx2;
        let (Some(w), Some(&init), Some(&big)) =
            (t.y_w.get(start..end), t.y_start.get(oy), t.y_big.get(oy))
        else {
            continue;
        };
        let first = plan.y_first[oy];
        if big {
            vertical_dispatch::<true>(src, stride, first, w, init, out);
        } else {
            vertical_dispatch::<false>(src, stride, first, w, init, out);
        }
    }
}

#[target_feature(enable = "avx2")]
fn vertical_dispatch<const BIG: bool>(
    src: &[u8],
    stride: usize,
    first: usize,
    w: &[[__m256i; 2]],
    init: __m256i,
    out: &mut [__m256i],
) {
    dispatch_taps!(w.len(), vertical_row, [, BIG], src, stride, first, w, init, out);
}

/// One vertically filtered output row over `N` source rows starting at `first`, centred (the
/// value minus 2^15): the sum starts at `init`.
#[target_feature(enable = "avx2")]
#[inline]
fn vertical_row<const N: usize, const BIG: bool>(
    src: &[u8],
    stride: usize,
    first: usize,
    w: &[[__m256i; 2]],
    init: __m256i,
    out: &mut [__m256i],
) {
    if src.len() < (first + N) * stride || out.len() < stride.div_ceil(32) * 2 || w.len() < N {
        return;
    }
    let rows: [&[u8]; N] =
        std::array::from_fn(|k| &src[(first + k) * stride..(first + k + 1) * stride]);
    let full = stride / 32;
    let chunks: [&[[u8; 32]]; N] = std::array::from_fn(|k| &rows[k].as_chunks::<32>().0[..full]);
    let mut wk = [[__m256i::zeroed(); 2]; N];
    wk.copy_from_slice(&w[..N]);
    let zero = _mm256_setzero_si256();
    let sign = _mm256_set1_epi8(i8::MIN);
    let (body, rest) = out.split_at_mut(2 * full);
    for (j, o) in body.as_chunks_mut::<2>().0.iter_mut().enumerate() {
        let mut lo = init;
        let mut hi = init;
        for k in 0..N {
            // `(v ^ 0x80) << 8`: the byte minus 128, times 256, as a signed number.
            let v = _mm256_xor_si256(cast(chunks[k][j]), sign);
            lo = _mm256_add_epi16(lo, mul_high::<BIG>(_mm256_unpacklo_epi8(zero, v), &wk[k]));
            hi = _mm256_add_epi16(hi, mul_high::<BIG>(_mm256_unpackhi_epi8(zero, v), &wk[k]));
        }
        o[0] = lo;
        o[1] = hi;
    }
    // A row length that is not a multiple of 32 bytes: the rest through a zero-padded copy.
    if rest.len() >= 2 {
        let mut lo = init;
        let mut hi = init;
        for k in 0..N {
            let mut tail = [0u8; 32];
            let r = &rows[k][full * 32..];
            tail[..r.len()].copy_from_slice(r);
            let v = _mm256_xor_si256(cast(tail), sign);
            lo = _mm256_add_epi16(lo, mul_high::<BIG>(_mm256_unpacklo_epi8(zero, v), &wk[k]));
            hi = _mm256_add_epi16(hi, mul_high::<BIG>(_mm256_unpackhi_epi8(zero, v), &wk[k]));
        }
        rest[0] = lo;
        rest[1] = hi;
    }
}

/// Transposes the 8x8 16-bit blocks in each 128-bit lane of `a`.
#[target_feature(enable = "avx2")]
#[inline]
fn transpose_lanes(a: [__m256i; 8]) -> [__m256i; 8] {
    let t0 = _mm256_unpacklo_epi16(a[0], a[1]);
    let t1 = _mm256_unpackhi_epi16(a[0], a[1]);
    let t2 = _mm256_unpacklo_epi16(a[2], a[3]);
    let t3 = _mm256_unpackhi_epi16(a[2], a[3]);
    let t4 = _mm256_unpacklo_epi16(a[4], a[5]);
    let t5 = _mm256_unpackhi_epi16(a[4], a[5]);
    let t6 = _mm256_unpacklo_epi16(a[6], a[7]);
    let t7 = _mm256_unpackhi_epi16(a[6], a[7]);
    let u0 = _mm256_unpacklo_epi32(t0, t2);
    let u1 = _mm256_unpackhi_epi32(t0, t2);
    let u2 = _mm256_unpacklo_epi32(t1, t3);
    let u3 = _mm256_unpackhi_epi32(t1, t3);
    let u4 = _mm256_unpacklo_epi32(t4, t6);
    let u5 = _mm256_unpackhi_epi32(t4, t6);
    let u6 = _mm256_unpacklo_epi32(t5, t7);
    let u7 = _mm256_unpackhi_epi32(t5, t7);
    [
        _mm256_unpacklo_epi64(u0, u4),
        _mm256_unpackhi_epi64(u0, u4),
        _mm256_unpacklo_epi64(u1, u5),
        _mm256_unpackhi_epi64(u1, u5),
        _mm256_unpacklo_epi64(u2, u6),
        _mm256_unpackhi_epi64(u2, u6),
        _mm256_unpacklo_epi64(u3, u7),
        _mm256_unpackhi_epi64(u3, u7),
    ]
}

/// The sixteen filtered rows in `rows` transposed into `columns` (natural byte order).
#[target_feature(enable = "avx2")]
fn transpose_block(per_row: usize, rows: &[__m256i], columns: &mut [__m256i]) {
    if rows.len() < BLOCK * per_row || columns.len() < per_row * 16 {
        return;
    }
    for j in 0..per_row {
        let mut low = [_mm256_setzero_si256(); 8];
        let mut high = [_mm256_setzero_si256(); 8];
        for r in 0..8 {
            let a = rows[r * per_row + j];
            let b = rows[(r + 8) * per_row + j];
            // Rows 0..8 in the low lane, rows 8..16 in the high lane.
            low[r] = _mm256_permute2x128_si256::<0x20>(a, b);
            high[r] = _mm256_permute2x128_si256::<0x31>(a, b);
        }
        // Vector `j` of a row holds bytes `base..base + 8` (low lane) and `base + 16..base + 24`
        // (high lane) of its 32-byte chunk.
        let base = 32 * (j / 2) + 8 * (j % 2);
        let low = transpose_lanes(low);
        let high = transpose_lanes(high);
        columns[base..base + 8].copy_from_slice(&low);
        columns[base + 16..base + 24].copy_from_slice(&high);
    }
}

#[target_feature(enable = "avx2")]
fn horizontal_dispatch(plan: &AreaPlan, columns: &[__m256i], out: &mut [__m256i]) {
    if plan.avx2.x_big {
        horizontal_taps::<true>(plan, columns, out);
    } else {
        horizontal_taps::<false>(plan, columns, out);
    }
}

#[target_feature(enable = "avx2")]
fn horizontal_taps<const BIG: bool>(plan: &AreaPlan, columns: &[__m256i], out: &mut [__m256i]) {
    dispatch_taps!(plan.taps_x, horizontal, [, BIG], plan, columns, out);
}

/// Horizontal pass for the sixteen rows in `columns`: `T` taps per output column. Each sum
/// starts at its column's constant and ends as the unsigned result plus the rounding, in Q8.
#[target_feature(enable = "avx2")]
fn horizontal<const T: usize, const BIG: bool>(
    plan: &AreaPlan,
    columns: &[__m256i],
    out: &mut [__m256i],
) {
    let n = plan.dst[0];
    if out.len() < 3 * n {
        return;
    }
    let (p0, rest) = out.split_at_mut(n);
    let (p1, p2) = rest.split_at_mut(n);
    let weights = plan.avx2.x_w.as_chunks::<T>().0;
    let starts = &plan.avx2.x_start;
    for (((((&first, w), &init), o0), o1), o2) in plan
        .x_first
        .iter()
        .zip(weights)
        .zip(starts)
        .zip(p0)
        .zip(p1)
        .zip(p2)
    {
        let Some(window) = columns.get(first * 3..first * 3 + 3 * T) else {
            continue;
        };
        let mut acc = [init; 3];
        for (px, wk) in window.as_chunks::<3>().0.iter().zip(w) {
            acc[0] = _mm256_add_epi16(acc[0], mul_high::<BIG>(px[0], wk));
            acc[1] = _mm256_add_epi16(acc[1], mul_high::<BIG>(px[1], wk));
            acc[2] = _mm256_add_epi16(acc[2], mul_high::<BIG>(px[2], wk));
        }
        *o0 = acc[0];
        *o1 = acc[1];
        *o2 = acc[2];
    }
}

/// Eight 16-bit values as floats, `(v * scale - mean) / std` (or `v * scale` when `plain`).
#[target_feature(enable = "avx2")]
#[inline]
fn to_f32(values: __m128i, scale: __m256, mean: __m256, std: __m256, plain: bool) -> [f32; 8] {
    let v = _mm256_mul_ps(_mm256_cvtepi32_ps(_mm256_cvtepu16_epi32(values)), scale);
    let v = if plain {
        v
    } else {
        _mm256_div_ps(_mm256_sub_ps(v, mean), std)
    };
    cast(v)
}

/// Horizontal results of the block (already rounding-biased) shifted to 8 bits, scaled and
/// written into the planes.
#[target_feature(enable = "avx2")]
fn write_block(
    plan: &AreaPlan,
    oy0: usize,
    rows: usize,
    results: &[__m256i],
    target: &mut Target<'_>,
) {
    let dst_w = plan.dst[0];
    let [in_w, in_h] = target.input_size;
    let plane_len = in_w * in_h;
    for (p, &c) in target.planes.iter().enumerate() {
        let (scale, mean, std) = target.affine[p];
        // `x - 0` and `x / 1` are exact, so skipping them gives the same bits.
        let plain = mean == 0.0 && std == 1.0;
        let (scale_v, mean_v, std_v) = (
            _mm256_set1_ps(scale),
            _mm256_set1_ps(mean),
            _mm256_set1_ps(std),
        );
        let Some(results) = results.get(c * dst_w..(c + 1) * dst_w) else {
            continue;
        };
        let row_start =
            |r: usize| p * plane_len + (oy0 + r + target.offset[1]) * in_w + target.offset[0];
        let (groups, tail) = results.as_chunks::<16>();
        for (g, group) in groups.iter().enumerate() {
            let mut a = [_mm256_setzero_si256(); 16];
            for (slot, v) in a.iter_mut().zip(group) {
                *slot = _mm256_srli_epi16::<8>(*v);
            }
            let left = transpose_lanes([a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7]]);
            let right = transpose_lanes([a[8], a[9], a[10], a[11], a[12], a[13], a[14], a[15]]);
            // `left[k]`: row k (low lane) and row 8 + k (high lane) of columns 0..8 of the
            // group; `right[k]` the same for columns 8..16.
            for k in 0..8 {
                let halves = [
                    (k, 0, _mm256_castsi256_si128(left[k])),
                    (k, 8, _mm256_castsi256_si128(right[k])),
                    (k + 8, 0, _mm256_extracti128_si256::<1>(left[k])),
                    (k + 8, 8, _mm256_extracti128_si256::<1>(right[k])),
                ];
                for (r, dx, values) in halves {
                    if r >= rows {
                        continue;
                    }
                    let base = row_start(r) + g * 16 + dx;
                    let Some(dst) = target.out.get_mut(base..base + 8) else {
                        continue;
                    };
                    let Ok(dst) = <&mut [f32; 8]>::try_from(dst) else {
                        continue;
                    };
                    *dst = to_f32(values, scale_v, mean_v, std_v, plain);
                }
            }
        }
        // Fewer than sixteen columns left: one value at a time, with the same float operations.
        for (i, v) in tail.iter().enumerate() {
            let lanes: [u16; 16] = cast(_mm256_srli_epi16::<8>(*v));
            for (r, &value) in lanes.iter().take(rows).enumerate() {
                let x = f32::from(value) * scale;
                let x = if plain { x } else { (x - mean) / std };
                if let Some(dst) = target.out.get_mut(row_start(r) + groups.len() * 16 + i) {
                    *dst = x;
                }
            }
        }
    }
}
