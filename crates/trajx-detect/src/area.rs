//! Fixed-point area (box) filter for shrinking on both axes: OpenCV's `INTER_AREA` pixel-coverage
//! weights, computed with 16-bit integer SIMD (`wide`: SSE2 on x86-64, NEON on aarch64; the same
//! bits with AVX2 in [`avx2`]). On x86-64 CPUs with AVX-512 (F, BW, VBMI, VNNI), [`avx512`] runs
//! instead: OpenCV's order (horizontal first) with exact integer sums, closer to the exact
//! average; see there.
//!
//! A 1080p frame has 6 MB of pixels and every byte is part of some output's area, so this is the
//! path that decides the pre-processing cost of large frames. Per block of eight output rows:
//!
//! 1. **Vertical pass** (one source row at a time, contiguous, 16 bytes per step): each output
//!    row is `sum_k w_k * row_k` over the source rows its cell covers, with the byte widened to
//!    `v << 8` and multiplied by a Q16 weight keeping the high half (`pmulhuw`), accumulated in
//!    u16: the result is the vertically filtered value in Q8 (`0..=65280`; the weights sum to 1).
//! 2. **Transpose** of the eight rows (8x8 u16 blocks), so that one vector holds the same column of
//!    the eight output rows.
//! 3. **Horizontal pass**: each output column is `sum_k w_k * column_k` over a fixed window of `T`
//!    source pixels (zero weights pad shorter cells), again Q16 weights keeping the high half, now
//!    for the eight rows at once.
//! 4. **Output**: transposed back to rows, rounded to 8 bits (as OpenCV rounds the resized image),
//!    then `(value * scale - mean) / std` in f32, written into the planes in the model's colour
//!    order.
//!
//! Precision: the weights are exact to 2^-15 and every product is truncated to 1/256 of a grey
//! level, a bias of about half a step per tap that the final rounding compensates (`round_q8`).
//! The result is within 0.05 grey levels of the exact area average, so it differs from OpenCV's
//! float computation by at most one grey level, and only where the exact value lies within that
//! distance of a rounding boundary (measured: `tests/opencv_resize.rs`).

/// `f::<n>(args)` for a run-time tap count `n` in `1..=MAX_TAPS` (larger counts take 16); a
/// bracketed list after the function adds const arguments: `dispatch_taps!(n, f, [, BIG], ..)`.
macro_rules! dispatch_taps {
    ($n:expr, $f:ident, [$($c:tt)*], $($arg:expr),*) => {
        match $n {
            1 => $f::<1 $($c)*>($($arg),*),
            2 => $f::<2 $($c)*>($($arg),*),
            3 => $f::<3 $($c)*>($($arg),*),
            4 => $f::<4 $($c)*>($($arg),*),
            5 => $f::<5 $($c)*>($($arg),*),
            6 => $f::<6 $($c)*>($($arg),*),
            7 => $f::<7 $($c)*>($($arg),*),
            8 => $f::<8 $($c)*>($($arg),*),
            9 => $f::<9 $($c)*>($($arg),*),
            10 => $f::<10 $($c)*>($($arg),*),
            11 => $f::<11 $($c)*>($($arg),*),
            12 => $f::<12 $($c)*>($($arg),*),
            13 => $f::<13 $($c)*>($($arg),*),
            14 => $f::<14 $($c)*>($($arg),*),
            15 => $f::<15 $($c)*>($($arg),*),
            _ => $f::<16 $($c)*>($($arg),*),
        }
    };
    ($n:expr, $f:ident, $($arg:expr),*) => {
        dispatch_taps!($n, $f, [], $($arg),*)
    };
}

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx512;

use wide::{f32x4, f32x8, i32x8, u8x16, u16x8};

/// Whether [`resize`] runs the AVX2 kernel on this CPU (with [`AreaKernel::Avx2`]).
#[cfg(all(target_arch = "x86_64", test))]
pub(crate) fn avx2_available() -> bool {
    avx2::available()
}

/// Whether [`resize`] runs the AVX-512 kernel on this CPU (with [`AreaKernel::Auto`]).
#[cfg(all(target_arch = "x86_64", test))]
pub(crate) fn avx512_available() -> bool {
    avx512::available()
}

/// Whether the AVX-512 kernel's tables for `plan` use exact integer weights.
#[cfg(all(target_arch = "x86_64", test))]
pub(crate) fn avx512_exact(plan: &AreaPlan) -> bool {
    plan.avx512.exact()
}

/// Which implementation of the filter runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AreaKernel {
    /// The fastest the CPU has: AVX-512 (F, BW, VBMI, VNNI; OpenCV's order, horizontal first,
    /// f32 vertical sums), else AVX2, else the portable path.
    #[default]
    Auto,
    /// The 16-bit fixed-point filter with AVX2 where the CPU has it (x86-64), else the portable
    /// one: both give the same bits.
    Avx2,
    /// The portable 128-bit path (`wide`: SSE2 on x86-64, NEON on aarch64), whatever the CPU.
    Portable,
}

/// Largest number of taps per output on either axis handled here (a shrink factor up to about 15);
/// larger factors use the float row filter.
pub(crate) const MAX_TAPS: usize = 16;

/// The integer weights of an area axis, when it has them: with `g = gcd(src, dst)`, every cell
/// boundary is a multiple of `g / dst` source pixels, so the overlap weights, times
/// `S = src / g`, are integers that sum to `S` per cell. Recovered from the normalised weights
/// (`w * S` within 0.01 of an integer, checked) and `None` where the taps are not that (a
/// clipped last cell, a tap dropped as too small) or a weight exceeds `max_weight`.
pub(crate) fn exact_weights(
    src: usize,
    taps: &[(usize, &[f32])],
    max_weight: i32,
) -> Option<(i32, Vec<Vec<i32>>)> {
    let gcd = |mut a: usize, mut b: usize| {
        while b != 0 {
            (a, b) = (b, a % b);
        }
        a
    };
    let s = src / gcd(src, taps.len()).max(1);
    let s_i32 = i32::try_from(s).ok()?;
    let mut out = Vec::with_capacity(taps.len());
    for &(_, w) in taps {
        let mut cell = Vec::with_capacity(w.len());
        for &v in w {
            let scaled = f64::from(v) * s as f64;
            let k = scaled.round();
            if (scaled - k).abs() > 0.01 || k < 0.0 || k > f64::from(max_weight) {
                return None;
            }
            cell.push(k as i32);
        }
        if cell.iter().sum::<i32>() != s_i32 {
            return None;
        }
        out.push(cell);
    }
    Some((s_i32, out))
}

/// Largest `Sx * Sy` of [`exact_weights`] for which the integer path is exact: the sums stay
/// under 2^24 (exact in f32), and the product with the f32 reciprocal, off the exact quotient
/// by at most `2 * 255 * 2^-24`, cannot cross a rounding boundary, which exact quotients
/// `n / D` miss by at least `1 / (2 D)` (unless they are on it: a tie, either level nearest).
pub(crate) const MAX_EXACT_DIVISOR: i32 = 16_000;

/// Integer weight tables for one source size and one output size.
#[derive(Debug, Clone)]
pub(crate) struct AreaPlan {
    src_w: usize,
    dst: [usize; 2],
    /// Per output row: first source row and the range of its weights in `y_w`.
    y_first: Vec<usize>,
    y_range: Vec<(usize, usize)>,
    /// Q16 vertical weights, each splat over a vector (loaded from memory, never splat in the
    /// loop: LLVM otherwise widens the multiply instead of using `pmulhuw`).
    y_w: Vec<u16x8>,
    /// Window width of the horizontal pass, pixels.
    taps_x: usize,
    /// Per output column: first source pixel of its window (clamped so the window stays inside
    /// the padded row).
    x_first: Vec<usize>,
    /// `taps_x` Q16 weights per output column.
    x_w: Vec<u16x8>,
    /// Added before the shift to 8 bits: one half plus the mean truncation bias, in Q8.
    round_q8: u16,
    /// Tables of the AVX2 kernel.
    #[cfg(target_arch = "x86_64")]
    avx2: avx2::Tables,
    /// Tables of the AVX-512 kernel.
    #[cfg(target_arch = "x86_64")]
    avx512: avx512::Tables,
}

/// Q16 weight of a normalised float weight: an even number (a Q15 weight, doubled) saturated to
/// `u16::MAX - 1`. Even, so that the signed multiplies of the AVX2 kernel give the same bits
/// ([`avx2`]); a weight of 1 is 65534, 3e-5 low, which the rounding bias absorbs.
fn q16(w: f32) -> u16 {
    2 * (f64::from(w) * 32768.0).round().clamp(0.0, 32767.0) as u16
}

impl AreaPlan {
    /// Tables from per-axis taps `(first source index, weights)`; `None` when a cell has more than
    /// [`MAX_TAPS`] taps.
    pub(crate) fn new(
        src: [usize; 2],
        dst: [usize; 2],
        x_taps: &[(usize, &[f32])],
        y_taps: &[(usize, &[f32])],
    ) -> Option<Self> {
        let taps_x = x_taps.iter().map(|t| t.1.len()).max()?;
        let max_y = y_taps.iter().map(|t| t.1.len()).max()?;
        if taps_x > MAX_TAPS || max_y > MAX_TAPS || taps_x == 0 || max_y == 0 {
            return None;
        }
        let mut y_first = Vec::with_capacity(dst[1]);
        let mut y_range = Vec::with_capacity(dst[1]);
        let mut y_w = Vec::new();
        let mut tap_sum = 0usize;
        for &(first, w) in y_taps {
            y_first.push(first);
            y_range.push((y_w.len(), y_w.len() + w.len()));
            y_w.extend(w.iter().map(|&v| u16x8::splat(q16(v))));
            tap_sum += w.len();
        }
        let mut x_first = Vec::with_capacity(dst[0]);
        let mut x_w = Vec::with_capacity(dst[0] * taps_x);
        for &(first, w) in x_taps {
            let start = first.min(src[0].saturating_sub(taps_x));
            let mut window = vec![u16x8::ZERO; taps_x];
            for (k, &v) in w.iter().enumerate() {
                window[first - start + k] = u16x8::splat(q16(v));
            }
            x_first.push(start);
            x_w.extend(window);
        }
        // Mean truncation of each product: half a Q8 step per vertical tap (passed through the
        // horizontal weights, which sum to 1) and per non-zero horizontal tap.
        let x_sum: usize = x_taps.iter().map(|t| t.1.len()).sum();
        let bias = (tap_sum as f64 / dst[1] as f64 + x_sum as f64 / dst[0] as f64) / 2.0;
        let round_q8 = 128 + bias.round() as u16;
        #[cfg(target_arch = "x86_64")]
        let avx2 = avx2::Tables::new(&y_range, &y_w, taps_x, &x_w, round_q8);
        Some(Self {
            #[cfg(target_arch = "x86_64")]
            avx2,
            #[cfg(target_arch = "x86_64")]
            avx512: avx512::Tables::new(src, 3, x_taps, y_taps),
            src_w: src[0],
            dst,
            y_first,
            y_range,
            y_w,
            taps_x,
            x_first,
            x_w,
            round_q8,
        })
    }
}

/// Scratch buffers reused between frames.
#[derive(Debug, Clone, Default)]
pub(crate) struct AreaBuffers {
    /// Eight vertically filtered rows, row-major, `vectors_per_row` each.
    rows: Vec<u16x8>,
    /// The same transposed: one vector per source value (column), lanes = the eight rows.
    columns: Vec<u16x8>,
    /// Horizontal results per plane and output column, lanes = the eight rows.
    out: Vec<u16x8>,
    /// The implementation to run.
    pub(crate) kernel: AreaKernel,
    #[cfg(target_arch = "x86_64")]
    avx2: avx2::Buffers,
    #[cfg(target_arch = "x86_64")]
    avx512: avx512::Buffers,
    /// One vertically filtered source row of [`resize_plane`]'s portable path.
    plane_row: Vec<f32>,
}

/// Where and how the result is written: planar `[3, H, W]` with the content at `offset`.
pub(crate) struct Target<'a> {
    pub(crate) out: &'a mut [f32],
    /// Model input width and height, pixels.
    pub(crate) input_size: [usize; 2],
    /// Top-left corner of the content in the input, pixels.
    pub(crate) offset: [usize; 2],
    /// Source channel of each output plane.
    pub(crate) planes: [usize; 3],
    /// Per output plane: `(scale, mean, std)`.
    pub(crate) affine: [(f32, f32, f32); 3],
}

/// One vertically filtered output row over `N` source rows starting at `first`.
#[inline(always)]
fn vertical_row<const N: usize>(
    src: &[u8],
    stride: usize,
    first: usize,
    w: &[u16x8],
    tail: &mut [[u8; 16]; N],
    out: &mut [u16x8],
) {
    if src.len() < (first + N) * stride || out.len() < stride.div_ceil(16) * 2 {
        return;
    }
    let rows: [&[u8]; N] =
        std::array::from_fn(|k| &src[(first + k) * stride..(first + k + 1) * stride]);
    let full = stride / 16;
    // Sliced to the same length, so the indexing below needs no bounds checks.
    let chunks: [&[[u8; 16]]; N] = std::array::from_fn(|k| &rows[k].as_chunks::<16>().0[..full]);
    let w: [u16x8; N] = std::array::from_fn(|k| w.get(k).copied().unwrap_or(u16x8::ZERO));
    let (body, rest) = out.split_at_mut(2 * full);
    for (j, o) in body.as_chunks_mut::<2>().0.iter_mut().enumerate() {
        let mut lo = u16x8::ZERO;
        let mut hi = u16x8::ZERO;
        for k in 0..N {
            let v = u8x16::new(chunks[k][j]);
            lo += (u16x8::from_u8x16_low(v) << 8u32).mul_keep_high(w[k]);
            hi += (u16x8::from_u8x16_high(v) << 8u32).mul_keep_high(w[k]);
        }
        o[0] = lo;
        o[1] = hi;
    }
    // A row length that is not a multiple of 16 bytes: the rest through a zero-padded copy.
    if rest.len() >= 2 {
        for k in 0..N {
            tail[k] = [0; 16];
            let r = &rows[k][full * 16..];
            tail[k][..r.len()].copy_from_slice(r);
        }
        let mut lo = u16x8::ZERO;
        let mut hi = u16x8::ZERO;
        for k in 0..N {
            let v = u8x16::new(tail[k]);
            lo += (u16x8::from_u8x16_low(v) << 8u32).mul_keep_high(w[k]);
            hi += (u16x8::from_u8x16_high(v) << 8u32).mul_keep_high(w[k]);
        }
        rest[0] = lo;
        rest[1] = hi;
    }
}

fn vertical_dispatch<const N: usize>(
    src: &[u8],
    stride: usize,
    first: usize,
    w: &[u16x8],
    out: &mut [u16x8],
) {
    let mut tail = [[0u8; 16]; N];
    vertical_row::<N>(src, stride, first, w, &mut tail, out);
}

/// Horizontal pass for the eight rows in `columns`: `T` taps per output column.
#[inline(never)]
fn horizontal<const T: usize>(plan: &AreaPlan, columns: &[u16x8], out: &mut [u16x8]) {
    let n = plan.dst[0];
    let (p0, rest) = out.split_at_mut(n);
    let (p1, p2) = rest.split_at_mut(n);
    let weights = plan.x_w.as_chunks::<T>().0;
    for ((((&first, w), o0), o1), o2) in plan.x_first.iter().zip(weights).zip(p0).zip(p1).zip(p2) {
        let Some(window) = columns.get(first * 3..first * 3 + 3 * T) else {
            continue;
        };
        let mut acc = [u16x8::ZERO; 3];
        for (px, wk) in window.as_chunks::<3>().0.iter().zip(w) {
            acc[0] += px[0].mul_keep_high(*wk);
            acc[1] += px[1].mul_keep_high(*wk);
            acc[2] += px[2].mul_keep_high(*wk);
        }
        *o0 = acc[0];
        *o1 = acc[1];
        *o2 = acc[2];
    }
}

/// Vertical pass of the output rows `oy0..oy0 + rows` into `bufs.rows`.
#[inline(never)]
fn vertical_block(
    plan: &AreaPlan,
    src: &[u8],
    oy0: usize,
    rows: usize,
    per_row: usize,
    bufs: &mut AreaBuffers,
) {
    let stride = plan.src_w * 3;
    for (r, out) in bufs.rows.chunks_exact_mut(per_row).take(rows).enumerate() {
        let (start, end) = plan.y_range[oy0 + r];
        let w = &plan.y_w[start..end];
        dispatch_taps!(
            w.len(),
            vertical_dispatch,
            src,
            stride,
            plan.y_first[oy0 + r],
            w,
            out
        );
    }
}

/// `bufs.rows` (eight rows of `per_row` vectors) transposed into `bufs.columns`.
#[inline(never)]
fn transpose_block(per_row: usize, bufs: &mut AreaBuffers) {
    let rows = &bufs.rows[..8 * per_row];
    for (j, col) in bufs.columns[..per_row * 8]
        .as_chunks_mut::<8>()
        .0
        .iter_mut()
        .enumerate()
    {
        let block: [u16x8; 8] = std::array::from_fn(|r| rows[r * per_row + j]);
        *col = u16x8::transpose(block);
    }
}

/// Horizontal results of the block rounded, scaled and written into the planes.
#[inline(never)]
fn write_block(
    plan: &AreaPlan,
    oy0: usize,
    rows: usize,
    bufs: &AreaBuffers,
    target: &mut Target<'_>,
) {
    let dst_w = plan.dst[0];
    let [in_w, in_h] = target.input_size;
    let plane_len = in_w * in_h;
    let round = u16x8::splat(plan.round_q8);
    for (p, &c) in target.planes.iter().enumerate() {
        let (scale, mean, std) = target.affine[p];
        // `x - 0` and `x / 1` are exact, so skipping them gives the same bits.
        let plain = mean == 0.0 && std == 1.0;
        let (scale, mean, std) = (f32x8::splat(scale), f32x8::splat(mean), f32x8::splat(std));
        let results = &bufs.out[c * dst_w..(c + 1) * dst_w];
        let row_start =
            |r: usize| p * plane_len + (oy0 + r + target.offset[1]) * in_w + target.offset[0];
        let (groups, tail) = results.as_chunks::<8>();
        for (g, group) in groups.iter().enumerate() {
            let block: [u16x8; 8] = std::array::from_fn(|i| group[i].saturating_add(round) >> 8u32);
            let by_row = u16x8::transpose(block);
            for (r, values) in by_row.iter().take(rows).enumerate() {
                let base = row_start(r) + g * 8;
                let Some(dst) = target.out.get_mut(base..base + 8) else {
                    continue;
                };
                let Ok(dst) = <&mut [f32; 8]>::try_from(dst) else {
                    continue;
                };
                let v = f32x8::from_i32x8(i32x8::from_u16x8(*values)) * scale;
                *dst = if plain { v } else { (v - mean) / std }.to_array();
            }
        }
        if !tail.is_empty() {
            let block: [u16x8; 8] = std::array::from_fn(|i| {
                tail.get(i)
                    .map_or(u16x8::ZERO, |v| v.saturating_add(round) >> 8u32)
            });
            let by_row = u16x8::transpose(block);
            for (r, values) in by_row.iter().take(rows).enumerate() {
                let base = row_start(r) + groups.len() * 8;
                let v = f32x8::from_i32x8(i32x8::from_u16x8(*values)) * scale;
                let v = if plain { v } else { (v - mean) / std }.to_array();
                if let Some(dst) = target.out.get_mut(base..base + tail.len()) {
                    for (d, &x) in dst.iter_mut().zip(&v) {
                        *d = x;
                    }
                }
            }
        }
    }
}

/// Resizes `src` (packed RGB, `src_w * 3` bytes per row) into `target` with `plan`, with the
/// fastest kernel the CPU has that `bufs.kernel` allows (see [`AreaKernel`]).
pub(crate) fn resize(plan: &AreaPlan, src: &[u8], bufs: &mut AreaBuffers, target: &mut Target<'_>) {
    #[cfg(target_arch = "x86_64")]
    {
        let avx512 = bufs.kernel == AreaKernel::Auto && avx512::available();
        let avx2 = bufs.kernel != AreaKernel::Portable && avx2::available();
        // SAFETY: each kernel needs the instructions its `available` has just found on this
        // CPU; both read and write memory through slices and by-value casts only.
        #[expect(
            unsafe_code,
            reason = "a SIMD kernel whose CPU features were detected at run time (SAFETY above)"
        )]
        unsafe {
            if avx512 {
                avx512::resize_avx512(
                    (&plan.avx512, plan.dst),
                    src,
                    &mut bufs.avx512,
                    avx512::Output::Planes(target),
                );
                return;
            }
            if avx2 {
                avx2::resize_avx2(plan, src, &mut bufs.avx2, target);
                return;
            }
        }
    }
    resize_portable(plan, src, bufs, target);
}

/// The portable path of [`resize`].
fn resize_portable(plan: &AreaPlan, src: &[u8], bufs: &mut AreaBuffers, target: &mut Target<'_>) {
    let stride = plan.src_w * 3;
    // Vectors per filtered row: 16 source bytes give two.
    let per_row = stride.div_ceil(16) * 2;
    let [dst_w, dst_h] = plan.dst;
    let window_end = plan.x_first.iter().max().copied().unwrap_or(0) + plan.taps_x;
    bufs.rows.resize(8 * per_row, u16x8::ZERO);
    bufs.columns
        .resize((per_row * 8).max(window_end * 3), u16x8::ZERO);
    bufs.out.resize(3 * dst_w, u16x8::ZERO);
    for block in 0..dst_h.div_ceil(8) {
        let oy0 = block * 8;
        let rows = (dst_h - oy0).min(8);
        vertical_block(plan, src, oy0, rows, per_row, bufs);
        transpose_block(per_row, bufs);
        dispatch_taps!(plan.taps_x, horizontal, plan, &bufs.columns, &mut bufs.out);
        write_block(plan, oy0, rows, bufs, target);
    }
}

/// Resampling of one 8-bit plane (the luma or a chroma plane of a YUV 4:2:0 frame) into its
/// rounded values, with any separable weights of at most [`MAX_TAPS`] taps (area averaging,
/// two-tap): with AVX-512 the kernel of [`avx512`] with one channel, else a float filter
/// (vertical pass over whole rows, then horizontal), compiled for AVX2 where the CPU has it,
/// which takes an integer path with the AVX-512 kernel's results where the sizes have integer
/// weights ([`ExactPlane`]). 1080p I420 to 352x352 without AVX-512, in one A/B run on a Zen 4
/// VM (best 10th percentile): 950 -> 755 µs for the baseline build with the integer path;
/// the AVX2 build, 570 µs either way, takes 500 µs with its own horizontal pass
/// ([`plane_horizontal_avx2`]).
#[derive(Debug, Clone)]
pub(crate) struct PlanePlan {
    src: [usize; 2],
    dst: [usize; 2],
    x: Vec<(usize, Vec<f32>)>,
    y: Vec<(usize, Vec<f32>)>,
    /// The horizontal taps as windows of one width (the most taps of any output), each moved
    /// inside the row and padded with zero weights, `taps_x` weights per output: the portable
    /// filter's fixed-length inner loop.
    taps_x: usize,
    x_first: Vec<usize>,
    x_w: Vec<f32>,
    /// The same weights per block of [`PLANE_BLOCK`] outputs, transposed: `taps_x` vectors
    /// per block, lane `j` the weight of the block's output `j` (where `taps_x <=
    /// PLANE_WINDOW`).
    x_wt: Vec<f32x4>,
    /// The same per block of eight outputs, for the AVX2 build ([`plane_horizontal_avx2`]).
    #[cfg(target_arch = "x86_64")]
    x_wt8: Vec<[f32; 8]>,
    /// Integer weights for the float filter, where the sizes have them (see
    /// [`ExactPlane`]); `x_w` and `x_wt` then hold the integer horizontal weights.
    exact: Option<ExactPlane>,
    /// `None` where a cell has more than [`MAX_TAPS`] taps.
    #[cfg(target_arch = "x86_64")]
    avx512: Option<avx512::Tables>,
}

/// The float filter's integer path: with the integer weights of [`exact_weights`] on both
/// axes (`Sy * 255` under 2^16, `Sx * Sy` at most [`MAX_EXACT_DIVISOR`]), the vertical pass
/// adds u16 products (exact, and eight to sixteen lanes per instruction instead of four to
/// eight f32 ones), the horizontal pass adds exact integers in f32, and the one rounding is of
/// the product with `1 / (Sx * Sy)`: the same operations, and so the same values, as the
/// AVX-512 kernel's integer path (1920x1080 to 352x352 and its 960x540 chroma, for instance).
#[derive(Debug, Clone)]
struct ExactPlane {
    /// Per output row, its integer vertical weights.
    y_w: Vec<Vec<u16>>,
    /// `1 / (Sx * Sy)`.
    scale: f32,
}

impl PlanePlan {
    /// Whether the float filter takes the integer path ([`ExactPlane`]).
    #[cfg(test)]
    pub(crate) fn is_exact(&self) -> bool {
        self.exact.is_some()
    }

    /// Tables from per-axis taps `(first source index, weights)` for a `src` plane into `dst`
    /// (`dst = [x_taps.len(), y_taps.len()]`).
    pub(crate) fn new(
        src: [usize; 2],
        x_taps: &[(usize, &[f32])],
        y_taps: &[(usize, &[f32])],
    ) -> Self {
        let fits = {
            let max = |t: &[(usize, &[f32])]| t.iter().map(|c| c.1.len()).max().unwrap_or(0);
            (1..=MAX_TAPS).contains(&max(x_taps)) && (1..=MAX_TAPS).contains(&max(y_taps))
        };
        // The integer path's tables and its horizontal weights, where the sizes allow it (every
        // cell sums to its `S`, so no cell is empty).
        let exact = match (
            exact_weights(src[0], x_taps, i32::MAX),
            exact_weights(src[1], y_taps, i32::MAX),
        ) {
            (Some((sx, x)), Some((sy, y)))
                if fits
                    && sy * 255 <= i32::from(u16::MAX)
                    && sx.checked_mul(sy).is_some_and(|d| d <= MAX_EXACT_DIVISOR) =>
            {
                let y_w = y
                    .iter()
                    .map(|c| c.iter().map(|&v| v as u16).collect())
                    .collect();
                let scale = 1.0 / (sx * sy) as f32;
                Some((ExactPlane { y_w, scale }, x))
            }
            _ => None,
        };
        let taps_x = x_taps.iter().map(|c| c.1.len()).max().unwrap_or(0);
        let mut x_first = Vec::with_capacity(x_taps.len());
        let mut x_w = vec![0.0f32; x_taps.len() * taps_x];
        for (j, (&(first, w), window)) in x_taps
            .iter()
            .zip(x_w.chunks_exact_mut(taps_x.max(1)))
            .enumerate()
        {
            let start = first.min(src[0].saturating_sub(taps_x));
            for (k, &v) in w.iter().enumerate() {
                if let Some(slot) = window.get_mut(first - start + k) {
                    // The integer weight on the integer path (exact in f32), else the
                    // normalised one; the window's zero padding stays zero.
                    let integer = exact
                        .as_ref()
                        .and_then(|(_, x)| x.get(j)?.get(k))
                        .map(|&i| i as f32);
                    *slot = integer.unwrap_or(v);
                }
            }
            x_first.push(start);
        }
        let exact = exact.map(|(e, _)| e);
        let mut x_wt = Vec::new();
        #[cfg(target_arch = "x86_64")]
        let mut x_wt8 = Vec::new();
        if taps_x <= PLANE_WINDOW {
            for block in x_w.chunks_exact(taps_x.max(1) * PLANE_BLOCK) {
                for k in 0..taps_x {
                    x_wt.push(f32x4::new(std::array::from_fn(|j| block[j * taps_x + k])));
                }
            }
            #[cfg(target_arch = "x86_64")]
            for block in x_w.chunks_exact(taps_x.max(1) * 8) {
                for k in 0..taps_x {
                    x_wt8.push(std::array::from_fn(|j| block[j * taps_x + k]));
                }
            }
        }
        Self {
            src,
            dst: [x_taps.len(), y_taps.len()],
            taps_x,
            x_first,
            x_w,
            x_wt,
            #[cfg(target_arch = "x86_64")]
            x_wt8,
            exact,
            x: x_taps.iter().map(|&(f, w)| (f, w.to_vec())).collect(),
            y: y_taps.iter().map(|&(f, w)| (f, w.to_vec())).collect(),
            #[cfg(target_arch = "x86_64")]
            avx512: fits.then(|| avx512::Tables::new(src, 1, x_taps, y_taps)),
        }
    }
}

/// Resizes the plane `src` (`plan.src`, row-major, no padding) into output rows
/// `first_row..first_row + out.len() / dst_w` of `plan.dst` (row-major, in `out`): every value
/// the weighted sum rounded to the nearest grey level. A plane may be resized in several calls
/// with the same `bufs`, in row order: with AVX-512 the filtered source rows carry over from
/// one call to the next in `bufs` (so `bufs` holds one plane's rows; a call with
/// `first_row == 0` starts a new frame). Does nothing when the lengths do not fit the plan
/// (the caller checks them).
pub(crate) fn resize_plane(
    plan: &PlanePlan,
    src: &[u8],
    bufs: &mut AreaBuffers,
    first_row: usize,
    out: &mut [f32],
) {
    let ([src_w, src_h], [dst_w, dst_h]) = (plan.src, plan.dst);
    let rows = out.len() / dst_w.max(1);
    if src.len() < src_w * src_h || first_row + rows > dst_h {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    {
        let avx512 = plan
            .avx512
            .as_ref()
            .filter(|_| bufs.kernel == AreaKernel::Auto && avx512::available());
        let avx2 = bufs.kernel != AreaKernel::Portable && avx2::available();
        // SAFETY: each kernel needs the instructions its `available` has just found on this
        // CPU; both read and write memory through slices and by-value casts only.
        #[expect(
            unsafe_code,
            reason = "a SIMD kernel whose CPU features were detected at run time (SAFETY above)"
        )]
        unsafe {
            if let Some(tables) = avx512 {
                avx512::resize_avx512(
                    (tables, plan.dst),
                    &src[..src_w * src_h],
                    &mut bufs.avx512,
                    avx512::Output::Rows {
                        first: first_row,
                        values: out,
                    },
                );
                return;
            }
            if avx2 {
                plane_filter_avx2(plan, src, bufs, first_row, out);
                return;
            }
        }
    }
    plane_filter(plan, src, bufs, first_row, out, |p, r, s, o| {
        dispatch_taps!(p.taps_x, plane_horizontal, p, r, s, o);
    });
}

/// [`plane_filter`] compiled for AVX2 (eight lanes in the vertical pass; the same operations,
/// so the same bits: the compiler does not fuse multiplies and adds).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn plane_filter_avx2(
    plan: &PlanePlan,
    src: &[u8],
    bufs: &mut AreaBuffers,
    first_row: usize,
    out: &mut [f32],
) {
    plane_filter(plan, src, bufs, first_row, out, |p, r, s, o| {
        dispatch_taps!(p.taps_x, plane_horizontal_avx2, p, r, s, o);
    });
}

/// [`plane_horizontal`] with AVX2 vectors: eight outputs per block, their windows transposed
/// with AVX shuffles (the 4x4 transposes of the portable build are 128-bit); the same
/// operations in the same order, so the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn plane_horizontal_avx2<const T: usize>(
    plan: &PlanePlan,
    row: &[f32],
    scale: f32,
    out: &mut [f32],
) {
    use std::arch::x86_64::{
        __m256, _mm256_add_ps, _mm256_max_ps, _mm256_min_ps, _mm256_mul_ps, _mm256_permute2f128_ps,
        _mm256_set1_ps, _mm256_setzero_ps, _mm256_shuffle_ps, _mm256_sub_ps, _mm256_unpackhi_ps,
        _mm256_unpacklo_ps,
    };
    const B: usize = 8;
    let blocks = out.len() / B;
    if T > PLANE_WINDOW || plan.x_wt8.len() < blocks * T {
        plane_horizontal::<T>(plan, row, scale, out);
        return;
    }
    let (body, tail) = out.split_at_mut(blocks * B);
    let firsts = plan.x_first.as_chunks::<B>().0;
    let (lo, hi) = (_mm256_setzero_ps(), _mm256_set1_ps(255.0));
    let shift = _mm256_set1_ps(8_388_608.0);
    let scale_v = _mm256_set1_ps(scale);
    for ((o, first), w) in body
        .as_chunks_mut::<B>()
        .0
        .iter_mut()
        .zip(firsts)
        .zip(plan.x_wt8.chunks_exact(T.max(1)))
    {
        let mut r = [_mm256_setzero_ps(); B];
        for (v, &f) in r.iter_mut().zip(first) {
            let Some(t) = row
                .get(f..f + PLANE_WINDOW)
                .and_then(|t| <&[f32; PLANE_WINDOW]>::try_from(t).ok())
            else {
                return;
            };
            *v = bytemuck::cast(*t);
        }
        // 8x8 transpose: lane j of `taps[k]` is tap k of output j.
        let u = |a: __m256, b: __m256| (_mm256_unpacklo_ps(a, b), _mm256_unpackhi_ps(a, b));
        let (t0, t1) = u(r[0], r[1]);
        let (t2, t3) = u(r[2], r[3]);
        let (t4, t5) = u(r[4], r[5]);
        let (t6, t7) = u(r[6], r[7]);
        let q = |a: __m256, b: __m256| {
            (
                _mm256_shuffle_ps::<0x44>(a, b),
                _mm256_shuffle_ps::<0xEE>(a, b),
            )
        };
        let (s0, s1) = q(t0, t2);
        let (s2, s3) = q(t1, t3);
        let (s4, s5) = q(t4, t6);
        let (s6, s7) = q(t5, t7);
        let taps = [
            _mm256_permute2f128_ps::<0x20>(s0, s4),
            _mm256_permute2f128_ps::<0x20>(s1, s5),
            _mm256_permute2f128_ps::<0x20>(s2, s6),
            _mm256_permute2f128_ps::<0x20>(s3, s7),
            _mm256_permute2f128_ps::<0x31>(s0, s4),
            _mm256_permute2f128_ps::<0x31>(s1, s5),
            _mm256_permute2f128_ps::<0x31>(s2, s6),
            _mm256_permute2f128_ps::<0x31>(s3, s7),
        ];
        let mut sum = _mm256_setzero_ps();
        for (t, w) in taps.iter().zip(w) {
            sum = _mm256_add_ps(sum, _mm256_mul_ps(*t, bytemuck::cast(*w)));
        }
        let sum = _mm256_mul_ps(sum, scale_v);
        let v = _mm256_sub_ps(
            _mm256_add_ps(_mm256_min_ps(_mm256_max_ps(sum, lo), hi), shift),
            shift,
        );
        *o = bytemuck::cast(v);
    }
    plane_outputs::<T>(plan, row, scale, blocks * B, tail);
}

/// The float filter of [`resize_plane`] on CPUs without AVX-512: per output row, the vertical
/// pass over whole source rows (in u16 on the integer path of [`ExactPlane`]), then the
/// horizontal pass.
#[inline(always)]
fn plane_filter(
    plan: &PlanePlan,
    src: &[u8],
    bufs: &mut AreaBuffers,
    first_row: usize,
    out: &mut [f32],
    horizontal: impl Fn(&PlanePlan, &[f32], f32, &mut [f32]),
) {
    let ([src_w, _], [dst_w, _]) = (plan.src, plan.dst);
    let rows = out.len() / dst_w.max(1);
    // Zero-padded for the eight-value window loads of `plane_horizontal`.
    bufs.plane_row.resize(src_w + PLANE_WINDOW, 0.0);
    let wanted = plan.y.iter().enumerate().skip(first_row).take(rows);
    let scale = plan.exact.as_ref().map_or(1.0, |e| e.scale);
    for ((oy, (first, wy)), out_row) in wanted.zip(out.chunks_exact_mut(dst_w.max(1))) {
        let Some(block) = src.get(first * src_w..(first + wy.len()) * src_w) else {
            return;
        };
        if let Some(w) = plan.exact.as_ref().and_then(|e| e.y_w.get(oy)) {
            dispatch_taps!(
                w.len(),
                plane_vertical_exact,
                block,
                src_w,
                w,
                &mut bufs.plane_row
            );
        } else if (1..=MAX_TAPS).contains(&wy.len()) {
            dispatch_taps!(
                wy.len(),
                plane_vertical,
                block,
                src_w,
                wy,
                &mut bufs.plane_row
            );
        } else {
            // More taps than the fixed-length loops take: one pass per tap.
            bufs.plane_row.fill(0.0);
            for (row, &w) in block.chunks_exact(src_w.max(1)).zip(wy) {
                for (acc, &v) in bufs.plane_row[..src_w].iter_mut().zip(row) {
                    *acc += w * f32::from(v);
                }
            }
        }
        if (1..=MAX_TAPS).contains(&plan.taps_x) {
            horizontal(plan, &bufs.plane_row, scale, out_row);
        } else {
            for ((first, wx), o) in plan.x.iter().zip(out_row.iter_mut()) {
                let taps = bufs.plane_row.get(*first..first + wx.len()).unwrap_or(&[]);
                let sum: f32 = taps.iter().zip(wx).map(|(v, w)| v * w).sum();
                *o = crate::yuv::nearest_level(sum);
            }
        }
    }
}

/// The first `n` bytes of each of the `N` rows of `block` (`src_w` bytes each), or `None` when
/// a row is shorter: sliced to the same length, so that the loops index them without bounds
/// checks.
#[inline(always)]
fn block_rows<const N: usize>(block: &[u8], src_w: usize, n: usize) -> Option<[&[u8]; N]> {
    let rows: [&[u8]; N] =
        std::array::from_fn(|k| block.get(k * src_w..(k + 1) * src_w).unwrap_or(&[]));
    rows.iter()
        .all(|r| r.len() >= n)
        .then(|| std::array::from_fn(|k| &rows[k][..n]))
}

/// [`plane_vertical`] with the integer weights of [`ExactPlane`]: the exact u16 sum (under
/// 2^16 by `ExactPlane`'s bound), as f32.
#[inline(always)]
fn plane_vertical_exact<const N: usize>(block: &[u8], src_w: usize, w: &[u16], out: &mut [f32]) {
    let n = out.len().min(src_w);
    let Some(rows) = block_rows::<N>(block, src_w, n) else {
        return;
    };
    let w: [u16; N] = std::array::from_fn(|k| w.get(k).copied().unwrap_or(0));
    let out = &mut out[..n];
    for i in 0..n {
        let mut acc = w[0].wrapping_mul(u16::from(rows[0][i]));
        for k in 1..N {
            acc = acc.wrapping_add(w[k].wrapping_mul(u16::from(rows[k][i])));
        }
        out[i] = f32::from(acc);
    }
}

/// `out = sum_k w_k * row_k` over the `N` rows of `block` (`src_w` bytes each), in that order
/// (the same bits as adding the products one tap at a time onto zero): one pass, which the
/// compiler vectorises.
#[inline(always)]
fn plane_vertical<const N: usize>(block: &[u8], src_w: usize, w: &[f32], out: &mut [f32]) {
    let n = out.len().min(src_w);
    let Some(rows) = block_rows::<N>(block, src_w, n) else {
        return;
    };
    let w: [f32; N] = std::array::from_fn(|k| w.get(k).copied().unwrap_or(0.0));
    let out = &mut out[..n];
    for i in 0..n {
        let mut acc = w[0] * f32::from(rows[0][i]);
        for k in 1..N {
            acc += w[k] * f32::from(rows[k][i]);
        }
        out[i] = acc;
    }
}

/// Outputs per block of [`plane_horizontal`]: the lanes of one `f32x4`, whose 4x4
/// transpose is a few shuffles with SSE and NEON (the eight-lane one is not, without AVX at
/// build time).
const PLANE_BLOCK: usize = 4;

/// Most taps per output of the blocked horizontal pass (two window vectors per output), and the
/// zero padding after a filtered row that its window loads need.
const PLANE_WINDOW: usize = 8;

/// The horizontal pass over one vertically filtered row (`row`: zero-padded by
/// [`PLANE_WINDOW`] values): `T` taps per output from its window (zero weights where the cell
/// is narrower), times `scale` (1, or `1 / (Sx * Sy)` on [`ExactPlane`]'s integer path),
/// rounded to the nearest level. With `T <= 8`, four outputs at a time: their
/// eight-value windows are loaded as vectors and transposed, so that each tap is one vector
/// product for the four outputs with the transposed weights (`PlanePlan::x_wt`). Each output
/// still adds its products in tap order onto zero: the same bits as one output at a time.
#[inline(always)]
fn plane_horizontal<const T: usize>(plan: &PlanePlan, row: &[f32], scale: f32, out: &mut [f32]) {
    let blocks = if T <= PLANE_WINDOW && plan.x_wt.len() >= out.len() / PLANE_BLOCK * T {
        out.len() / PLANE_BLOCK
    } else {
        0
    };
    let (body, tail) = out.split_at_mut(blocks * PLANE_BLOCK);
    let firsts = plan.x_first.as_chunks::<PLANE_BLOCK>().0;
    let wt = plan.x_wt.chunks_exact(T.max(1));
    let (lo, hi) = (f32x4::splat(0.0), f32x4::splat(255.0));
    let shift = f32x4::splat(8_388_608.0);
    // `x * 1` is exact: the same bits as without the product.
    let scale_v = f32x4::splat(scale);
    for ((o, first), w) in body
        .as_chunks_mut::<PLANE_BLOCK>()
        .0
        .iter_mut()
        .zip(firsts)
        .zip(wt)
    {
        // Per output, its taps 0..4 and 4..8.
        let mut win = [[f32x4::ZERO; PLANE_BLOCK]; 2];
        for (j, &f) in first.iter().enumerate() {
            let Some(t) = row
                .get(f..f + PLANE_WINDOW)
                .and_then(|t| <&[f32; PLANE_WINDOW]>::try_from(t).ok())
            else {
                return;
            };
            let [a, b]: [[f32; 4]; 2] = bytemuck::cast(*t);
            win[0][j] = f32x4::new(a);
            win[1][j] = f32x4::new(b);
        }
        // Lane j of `taps[k]`: tap k of output j.
        let low = f32x4::transpose(win[0]);
        let high = if T > 4 {
            f32x4::transpose(win[1])
        } else {
            [f32x4::ZERO; 4]
        };
        let mut sum = f32x4::ZERO;
        for (t, w) in low.iter().chain(&high).zip(w).take(T) {
            sum += *t * *w;
        }
        // `yuv::nearest_level` on four lanes: the sums of finite values are finite, so the
        // maximum and minimum without NaN handling are its clamp.
        let sum = sum * scale_v;
        *o = ((sum.fast_max(lo).fast_min(hi) + shift) - shift).to_array();
    }
    plane_outputs::<T>(plan, row, scale, blocks * PLANE_BLOCK, tail);
}

/// Outputs `done..done + out.len()` of [`plane_horizontal`] one at a time.
#[inline(always)]
fn plane_outputs<const T: usize>(
    plan: &PlanePlan,
    row: &[f32],
    scale: f32,
    done: usize,
    out: &mut [f32],
) {
    let weights = plan.x_w.as_chunks::<T>().0;
    for ((o, &first), w) in out
        .iter_mut()
        .zip(plan.x_first.iter().skip(done))
        .zip(weights.iter().skip(done))
    {
        let Some(t) = row
            .get(first..first + T)
            .and_then(|t| <&[f32; T]>::try_from(t).ok())
        else {
            continue;
        };
        let mut sum = 0.0f32;
        for k in 0..T {
            sum += t[k] * w[k];
        }
        *o = crate::yuv::nearest_level(sum * scale);
    }
}
