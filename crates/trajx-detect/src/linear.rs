//! Two-tap resize of RGB frames in OpenCV's integer arithmetic: `INTER_LINEAR` (bilinear, half-pixel
//! centres), and the two-tap emulation `INTER_AREA` falls back to when an axis is enlarged.
//!
//! Each output pixel reads 2x2 source pixels, so at 1080p to 352x352 it touches 12 of the
//! frame's bytes per output pixel instead of every byte (the area filter): OpenCV's order and
//! fixed point (`resize.cpp`, `HResizeLinear` and `VResizeLinearVec_32s8u`), with the weights
//! `a` (columns) and `b` (rows) in 1/2048:
//!
//! - horizontal, per source row: `h = L * a0 + R * a1` (exact in `i32`);
//! - vertical: `v = ((((h0 >> 4) * b0) >> 16) + (((h1 >> 4) * b1) >> 16) + 2) >> 2`, the 16-bit
//!   high-half products of OpenCV's SIMD kernel (its scalar tail rounds `(h0 * b0 + h1 * b1 +
//!   2^21) >> 22` instead, a level apart at times);
//! - then `(v * scale - mean) / std` in f32, the operations of the lookup tables of
//!   [`crate::preprocess::Preprocessor::run`], so the same bits.
//!
//! Two kernels give the same bits (tested): the portable scalar one, and with AVX2 (chosen at
//! run time) eight output pixels at a time: per source row one 16-byte load at each output's
//! left pixel, a constant byte shuffle into `(L, R)` 16-bit pairs per channel, `vpmaddwd` with
//! the column's weights, the vertical pass in 16-bit lanes, and a shuffle of the eight RGB
//! results into the three planes. Columns whose 16-byte load would pass the row's end take the
//! scalar code.

use crate::area::Target;

/// The 1/2048 weights of a two-tap axis.
const ONE: i32 = 2048;

/// Per-axis tables of one source size and one output size.
#[derive(Debug, Clone)]
pub(crate) struct LinearPlan {
    src: [usize; 2],
    dst: [usize; 2],
    /// Per output column: the byte offset of its left source pixel (at most `3 * (src_w - 2)`,
    /// so the right one is inside the row), and the weights `(a0, a1)`.
    x_off: Vec<usize>,
    x_a: Vec<[i32; 2]>,
    /// Per output row: its two source rows (equal where one tap) and the weights `(b0, b1)`.
    y_rows: Vec<[usize; 2]>,
    y_b: Vec<[i32; 2]>,
    /// Per pair of output columns, the AVX2 kernel's `vpmaddwd` weights: `[a0, a1]` three times
    /// and two zeros, for each column of the pair.
    #[cfg(target_arch = "x86_64")]
    x_pairs: Vec<[i16; 16]>,
    /// Leading output columns whose 16-byte load stays inside the row (multiple of 8).
    simd_cols: usize,
}

/// An axis's taps as one left index and two weights, the left index at most `src - 2`.
fn axis(src: usize, taps: &[(usize, &[f32])]) -> Option<Vec<(usize, [i32; 2])>> {
    if src < 2 {
        return None;
    }
    let fixed = |w: f32| (f64::from(w) * f64::from(ONE)).round() as i32;
    taps.iter()
        .map(|&(first, w)| match *w {
            [w0, w1] if first + 1 < src => Some((first, [fixed(w0), fixed(w1)])),
            // One tap (a clamped border): the same value from a pair inside the image.
            [w0] if first + 1 < src => Some((first, [fixed(w0), 0])),
            [w0] if first + 1 == src => Some((first - 1, [0, fixed(w0)])),
            _ => None,
        })
        .collect()
}

impl LinearPlan {
    /// Tables from per-axis taps `(first source index, weights)` of at most two taps each;
    /// `None` when a tap does not fit (a source axis under two pixels).
    pub(crate) fn new(
        src: [usize; 2],
        dst: [usize; 2],
        x_taps: &[(usize, &[f32])],
        y_taps: &[(usize, &[f32])],
    ) -> Option<Self> {
        let x = axis(src[0], x_taps)?;
        let y = axis(src[1], y_taps)?;
        let row_len = 3 * src[0];
        let x_off: Vec<usize> = x.iter().map(|t| 3 * t.0).collect();
        let fits = x_off.iter().take_while(|&&o| o + 16 <= row_len).count();
        #[cfg(target_arch = "x86_64")]
        let x_pairs = x
            .chunks(2)
            .map(|pair| {
                let mut v = [0i16; 16];
                for (k, (_, [a0, a1])) in pair.iter().enumerate() {
                    for c in 0..3 {
                        v[8 * k + 2 * c] = *a0 as i16;
                        v[8 * k + 2 * c + 1] = *a1 as i16;
                    }
                }
                v
            })
            .collect();
        Some(Self {
            src,
            dst,
            x_off,
            x_a: x.iter().map(|t| t.1).collect(),
            y_rows: y.iter().map(|&(r, _)| [r, r + 1]).collect(),
            y_b: y.iter().map(|t| t.1).collect(),
            #[cfg(target_arch = "x86_64")]
            x_pairs,
            simd_cols: fits / 8 * 8,
        })
    }
}

/// Whether this CPU runs the AVX2 kernel.
#[cfg(target_arch = "x86_64")]
pub(crate) fn avx2_available() -> bool {
    std::arch::is_x86_feature_detected!("avx2")
}

/// Resizes `src` (packed RGB, `plan.src`) into `target`; with `simd` the AVX2 kernel where the
/// CPU has it (the same bits as the portable one).
pub(crate) fn resize(plan: &LinearPlan, src: &[u8], target: &mut Target<'_>, simd: bool) {
    let [src_w, src_h] = plan.src;
    if src.len() < 3 * src_w * src_h {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if simd && avx2_available() {
        // SAFETY: the CPU has AVX2 (checked just above); the kernel reads and writes memory
        // through slices and by-value casts only.
        #[expect(
            unsafe_code,
            reason = "a SIMD kernel whose CPU features were detected at run time (SAFETY above)"
        )]
        unsafe {
            avx2::resize(plan, src, target);
        }
        return;
    }
    let _ = simd;
    for oy in 0..plan.dst[1] {
        rows_scalar(plan, src, target, oy, 0);
    }
}

/// The output plane of each source channel (`planes` is a permutation).
fn plane_of(planes: [usize; 3]) -> [usize; 3] {
    [0, 1, 2].map(|c| planes.iter().position(|&p| p == c).unwrap_or(c))
}

/// The value of one channel: the two rows' horizontal sums, vertical pass, rounding.
#[inline(always)]
fn value(h0: i32, h1: i32, [b0, b1]: [i32; 2]) -> f32 {
    let v = ((((h0 >> 4) * b0) >> 16) + (((h1 >> 4) * b1) >> 16) + 2) >> 2;
    v.clamp(0, 255) as f32
}

/// Output row `oy` from column `first_col` on, in scalar code.
fn rows_scalar(
    plan: &LinearPlan,
    src: &[u8],
    target: &mut Target<'_>,
    oy: usize,
    first_col: usize,
) {
    let stride = 3 * plan.src[0];
    let [in_w, in_h] = target.input_size;
    let plane_len = in_w * in_h;
    let plane_of = plane_of(target.planes);
    let ([r0, r1], b) = (plan.y_rows[oy], plan.y_b[oy]);
    let (Some(s0), Some(s1)) = (
        src.get(r0 * stride..(r0 + 1) * stride),
        src.get(r1.min(plan.src[1] - 1) * stride..(r1.min(plan.src[1] - 1) + 1) * stride),
    ) else {
        return;
    };
    let base = (oy + target.offset[1]) * in_w + target.offset[0];
    for ox in first_col..plan.dst[0] {
        let (o, [a0, a1]) = (plan.x_off[ox], plan.x_a[ox]);
        let (Some(p0), Some(p1)) = (s0.get(o..o + 6), s1.get(o..o + 6)) else {
            return;
        };
        for c in 0..3 {
            let h0 = i32::from(p0[c]) * a0 + i32::from(p0[c + 3]) * a1;
            let h1 = i32::from(p1[c]) * a0 + i32::from(p1[c + 3]) * a1;
            let p = plane_of[c];
            let (scale, mean, std) = target.affine[p];
            if let Some(slot) = target.out.get_mut(p * plane_len + base + ox) {
                *slot = (value(h0, h1, b) * scale - mean) / std;
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::{
        __m128i, __m256, __m256i, _mm_srli_si128, _mm_unpackhi_epi8, _mm_unpacklo_epi8,
        _mm256_adds_epi16, _mm256_castsi128_si256, _mm256_castsi256_si128, _mm256_cvtepi32_ps,
        _mm256_cvtepu8_epi32, _mm256_div_ps, _mm256_extracti128_si256, _mm256_inserti128_si256,
        _mm256_madd_epi16, _mm256_mul_ps, _mm256_mulhi_epi16, _mm256_packs_epi32,
        _mm256_packus_epi16, _mm256_set1_epi16, _mm256_set1_ps, _mm256_setr_epi8,
        _mm256_shuffle_epi8, _mm256_srai_epi16, _mm256_srai_epi32, _mm256_sub_ps,
    };

    use bytemuck::cast;

    use super::{LinearPlan, Target, plane_of, rows_scalar};

    /// Sixteen source bytes from `o` on (the caller keeps `o + 16` inside the row).
    #[inline(always)]
    fn load16(row: &[u8], o: usize) -> __m128i {
        let bytes: [u8; 16] = row
            .get(o..o + 16)
            .and_then(|s| s.try_into().ok())
            .unwrap_or([0; 16]);
        cast(bytes)
    }

    /// The kernel of [`super::resize`]; the caller checks AVX2.
    #[target_feature(enable = "avx2")]
    pub(super) fn resize(plan: &LinearPlan, src: &[u8], target: &mut Target<'_>) {
        let [src_w, src_h] = plan.src;
        let stride = 3 * src_w;
        let [in_w, in_h] = target.input_size;
        let plane_len = in_w * in_h;
        let plane_of = plane_of(target.planes);
        let affine = target
            .affine
            .map(|(s, m, d)| (_mm256_set1_ps(s), _mm256_set1_ps(m), _mm256_set1_ps(d)));
        let plain = target.affine.iter().all(|&(_, m, d)| m == 0.0 && d == 1.0);
        // Left pixel's bytes 0..3, right pixel's 3..6, into 16-bit pairs (L, R) per channel.
        let pairs = _mm256_setr_epi8(
            0, -1, 3, -1, 1, -1, 4, -1, 2, -1, 5, -1, -1, -1, -1, -1, 0, -1, 3, -1, 1, -1, 4, -1,
            2, -1, 5, -1, -1, -1, -1, -1,
        );
        // Per lane, four outputs' R, G, B, 0 bytes into the R, G and B bytes of the four.
        let channels = _mm256_setr_epi8(
            0, 4, 8, 12, 1, 5, 9, 13, 2, 6, 10, 14, -1, -1, -1, -1, 0, 4, 8, 12, 1, 5, 9, 13, 2, 6,
            10, 14, -1, -1, -1, -1,
        );
        let two = _mm256_set1_epi16(2);
        for oy in 0..plan.dst[1] {
            let ([r0, r1], [b0, b1]) = (plan.y_rows[oy], plan.y_b[oy]);
            let r1 = r1.min(src_h - 1);
            let (Some(s0), Some(s1)) = (
                src.get(r0 * stride..(r0 + 1) * stride),
                src.get(r1 * stride..(r1 + 1) * stride),
            ) else {
                return;
            };
            let (vb0, vb1) = (_mm256_set1_epi16(b0 as i16), _mm256_set1_epi16(b1 as i16));
            let base = (oy + target.offset[1]) * in_w + target.offset[0];
            for x in (0..plan.simd_cols).step_by(8) {
                // Columns x + 2k and x + 2k + 1 in the two lanes: h >> 4 as i32 [R, G, B, 0].
                let h = |row: &[u8], k: usize| -> __m256i {
                    let (o0, o1) = (plan.x_off[x + 2 * k], plan.x_off[x + 2 * k + 1]);
                    let v = _mm256_inserti128_si256::<1>(
                        _mm256_castsi128_si256(load16(row, o0)),
                        load16(row, o1),
                    );
                    let w: __m256i = cast(plan.x_pairs[x / 2 + k]);
                    _mm256_srai_epi32::<4>(_mm256_madd_epi16(_mm256_shuffle_epi8(v, pairs), w))
                };
                // Lane 0: columns x, x+2 (then x+4, x+6); lane 1: x+1, x+3 (x+5, x+7).
                let vertical = |row: &[u8], vb: __m256i| -> [__m256i; 2] {
                    let a = _mm256_packs_epi32(h(row, 0), h(row, 1));
                    let b = _mm256_packs_epi32(h(row, 2), h(row, 3));
                    [_mm256_mulhi_epi16(a, vb), _mm256_mulhi_epi16(b, vb)]
                };
                let [a0, c0] = vertical(s0, vb0);
                let [a1, c1] = vertical(s1, vb1);
                let va = _mm256_srai_epi16::<2>(_mm256_adds_epi16(_mm256_adds_epi16(a0, a1), two));
                let vc = _mm256_srai_epi16::<2>(_mm256_adds_epi16(_mm256_adds_epi16(c0, c1), two));
                // Lane 0: R, G, B of columns x, x+2, x+4, x+6; lane 1 of x+1, x+3, ...
                let bytes = _mm256_shuffle_epi8(_mm256_packus_epi16(va, vc), channels);
                let (even, odd) = (
                    _mm256_castsi256_si128(bytes),
                    _mm256_extracti128_si256::<1>(bytes),
                );
                // R of the eight columns in order, then G; B.
                let rg = _mm_unpacklo_epi8(even, odd);
                let b = _mm_unpackhi_epi8(even, odd);
                for (c, v) in [(0, rg), (1, _mm_srli_si128::<8>(rg)), (2, b)] {
                    let p = plane_of[c];
                    let (scale, mean, std) = affine[p];
                    let mut f: __m256 =
                        _mm256_mul_ps(_mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(v)), scale);
                    if !plain {
                        f = _mm256_div_ps(_mm256_sub_ps(f, mean), std);
                    }
                    let start = p * plane_len + base + x;
                    if let Some(dst) = target.out.get_mut(start..start + 8) {
                        dst.copy_from_slice(&cast::<__m256, [f32; 8]>(f));
                    }
                }
            }
            rows_scalar(plan, src, target, oy, plan.simd_cols);
        }
    }
}

#[cfg(test)]
mod tests {
    use image::RgbImage;

    use crate::config::{ColourOrder, InputSpec, ResizeFilter, ResizeMode};
    use crate::preprocess::{AreaKernel, Preprocessor};

    /// A synthetic frame with edges, gradients and texture on every channel.
    fn frame(w: u32, h: u32) -> RgbImage {
        RgbImage::from_fn(w, h, |x, y| {
            let v = |a: u32, b: u32| ((x * a + y * b + (x * y) / 7) % 256) as u8;
            image::Rgb([v(3, 1), v(1, 5), ((x / 9) ^ (y / 5)).wrapping_mul(37) as u8])
        })
    }

    /// The value of output `(ox, oy)`, channel `c`, straight from the formula of the module
    /// docs in i64, with OpenCV's weights computed here from its definitions (`INTER_LINEAR`:
    /// `fx = (dx + 0.5) * scale - 0.5` in f32, clamped at the borders, weights rounded to
    /// 1/2048 ties to even).
    fn reference(img: &RgbImage, dst: [usize; 2], ox: usize, oy: usize, c: usize) -> u8 {
        let tap = |src: usize, dst: usize, i: usize| -> (usize, usize, i64, i64) {
            let f = ((i as f64 + 0.5) / (dst as f64 / src as f64) - 0.5) as f32;
            let (mut s, mut frac) = (f.floor(), f - f.floor());
            if s < 0.0 {
                (s, frac) = (0.0, 0.0);
            }
            if s >= (src - 1) as f32 {
                (s, frac) = ((src - 1) as f32, 0.0);
            }
            let s = s as usize;
            let w1 = (frac * 2048.0).round_ties_even() as i64;
            let w0 = ((1.0 - frac) * 2048.0).round_ties_even() as i64;
            (s, (s + 1).min(src - 1), w0, w1)
        };
        let (x0, x1, a0, a1) = tap(img.width() as usize, dst[0], ox);
        let (y0, y1, b0, b1) = tap(img.height() as usize, dst[1], oy);
        let px = |x: usize, y: usize| i64::from(img.get_pixel(x as u32, y as u32)[c]);
        let h0 = px(x0, y0) * a0 + px(x1, y0) * a1;
        let h1 = px(x0, y1) * a0 + px(x1, y1) * a1;
        let v = ((((h0 >> 4) * b0) >> 16) + (((h1 >> 4) * b1) >> 16) + 2) >> 2;
        v.clamp(0, 255) as u8
    }

    /// The AVX2 kernel gives the portable kernel's bits, and both the formula's values: sizes
    /// whose rows are and are not multiples of 16 bytes, output widths that are not multiples
    /// of 8 (the scalar tail), enlarged axes, letterboxing, both colour orders, a mean and
    /// deviation, and a 1080p frame to 352x352.
    #[test]
    fn kernels_give_the_same_bits_and_the_formula() {
        #[cfg(target_arch = "x86_64")]
        assert!(
            super::avx2_available() || std::env::var_os("TRAJX_NO_AVX2_OK").is_some(),
            "this x86-64 CPU has no AVX2: the comparison would only run the portable path \
             (set TRAJX_NO_AVX2_OK=1 to accept that)"
        );
        let bilinear_stretch = InputSpec {
            filter: ResizeFilter::Bilinear,
            ..InputSpec::fastestdet()
        };
        let normalised = InputSpec {
            mean: [0.485, 0.456, 0.406],
            std: [0.229, 0.224, 0.225],
            ..InputSpec::darknet()
        };
        let cases = [
            (1920, 1080, bilinear_stretch.clone(), [352, 352]),
            (1920, 1080, InputSpec::ultralytics(), [640, 640]),
            (1003, 757, bilinear_stretch.clone(), [101, 67]),
            (997, 611, normalised, [333, 187]),
            (97, 61, InputSpec::fastestdet(), [40, 80]),
            (500, 335, InputSpec::ultralytics(), [352, 352]),
            (2, 2, bilinear_stretch.clone(), [9, 5]),
            (37, 3, bilinear_stretch, [13, 2]),
        ];
        for (w, h, spec, size) in cases {
            let img = frame(w, h);
            let mut p = Preprocessor::new(&spec, size);
            let mut simd = vec![f32::NAN; p.tensor_len()];
            p.run(&img, &mut simd);
            assert!(p.used_linear(), "{w}x{h} -> {size:?}");
            p.set_area_kernel(AreaKernel::Portable);
            let mut portable = vec![f32::NAN; p.tensor_len()];
            p.run(&img, &mut portable);
            let differ = simd
                .iter()
                .zip(&portable)
                .filter(|(a, b)| a.to_bits() != b.to_bits())
                .count();
            assert_eq!(differ, 0, "{w}x{h} -> {size:?}: {differ} values differ");
            if spec.resize != ResizeMode::Stretch
                || spec.std != [1.0; 3]
                || spec.filter != ResizeFilter::Bilinear
            {
                continue;
            }
            let plane = size[0] * size[1];
            for oy in 0..size[1] {
                for ox in 0..size[0] {
                    for (k, c) in [0, 1, 2].into_iter().enumerate() {
                        let plane_index = match spec.colour {
                            ColourOrder::Rgb => k,
                            ColourOrder::Bgr => 2 - k,
                        };
                        let want = f32::from(reference(&img, size, ox, oy, c)) * spec.scale;
                        let got = portable[plane_index * plane + oy * size[0] + ox];
                        assert_eq!(
                            got.to_bits(),
                            want.to_bits(),
                            "{w}x{h} -> {size:?} ({ox}, {oy}) channel {c}: {got} vs {want}"
                        );
                    }
                }
            }
        }
    }
}
