//! The image remap table: a precomputed bilinear remap (e.g. to undistort the detector's
//! input) in fixed-point integer arithmetic, SSE2 on x86-64.

use super::{CameraError, CameraModel, Intrinsics};

/// Sub-pixel resolution of the remap table: source positions are quantised to 1/32 pixel, as
/// in OpenCV's fixed-point maps (`INTER_BITS = 5`).
const REMAP_FRAC_BITS: u32 = 5;
const REMAP_TAB: usize = 1 << REMAP_FRAC_BITS;
/// Fixed-point bits of the bilinear weights (they sum to `1 << REMAP_WEIGHT_BITS`): with the
/// position quantised to 1/32 px, the weights `(32 - fx) * (32 - fy)`, `fx * (32 - fy)`,
/// `(32 - fx) * fy` and `fx * fy` are exact in 10 bits, so the interpolation is the exact bilinear
/// value at the quantised position, rounded once (half up). `255 * 2^10` is below `2^21`, so
/// three channels can be interpolated at once in the 21-bit lanes of one `u64` (one
/// multiplication per neighbour instead of three); the SSE2 path gives the same integers.
const REMAP_WEIGHT_BITS: u32 = 2 * REMAP_FRAC_BITS;
/// Per-lane rounding constant of the packed interpolation.
const REMAP_LANE_ROUND: u64 = (1 << (REMAP_WEIGHT_BITS - 1))
    | (1 << (REMAP_WEIGHT_BITS - 1 + 21))
    | (1 << (REMAP_WEIGHT_BITS - 1 + 42));

/// Three bytes in the 21-bit lanes of a `u64`.
#[inline]
fn pack3(b: &[u8]) -> u64 {
    match b {
        [r, g, bl, ..] => u64::from(*r) | (u64::from(*g) << 21) | (u64::from(*bl) << 42),
        _ => 0,
    }
}

/// A precomputed bilinear remap from a source image to an output image of fixed size, e.g. to
/// undistort the detector's input. Works on plain interleaved `u8` buffers (gray, RGB, RGBA, any
/// channel count) without an image crate. Output pixels whose source lies outside the image are
/// set to 0. Source positions are stored to 1/32 pixel (as OpenCV's fixed-point maps); the
/// bilinear weights of each of the 32 x 32 sub-pixel cells are exact in 10 fractional bits and
/// the interpolation is integer arithmetic with one rounding. Three-channel images go through
/// SSE2 on x86-64 (`safe_arch`: two 8-byte loads, one `pmaddwd` per row pair), elsewhere through
/// a `u64` lane-packing loop; both give the same bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct RemapTable {
    src_width: usize,
    src_height: usize,
    out_width: usize,
    out_height: usize,
    /// Source pixel index (`y * w + x`) of the top-left neighbour, `u32::MAX` outside.
    pub(super) index: Vec<u32>,
    /// Sub-pixel cell `fy * 32 + fx` of each output pixel, indexing `weights`.
    pub(super) cell: Vec<u16>,
    /// Bilinear weights (top-left, top-right, bottom-left, bottom-right) of each sub-pixel cell.
    weights: Vec<[u32; 4]>,
}

impl RemapTable {
    /// A table from a map `out pixel -> source pixel` (`None` = outside).
    #[must_use]
    pub fn from_fn(
        src_width: usize,
        src_height: usize,
        out_width: usize,
        out_height: usize,
        map: impl Fn([f64; 2]) -> Option<[f64; 2]>,
    ) -> Self {
        let n = out_width * out_height;
        let mut index = Vec::with_capacity(n);
        let mut cell = Vec::with_capacity(n);
        let tab = REMAP_TAB as f64;
        let (wmax, hmax) = (
            src_width.saturating_sub(1) as f64,
            src_height.saturating_sub(1) as f64,
        );
        let usable =
            src_width >= 2 && src_height >= 2 && src_width * src_height < u32::MAX as usize;
        for v in 0..out_height {
            for u in 0..out_width {
                let src = map([u as f64, v as f64]);
                let inside = src.filter(|s| {
                    usable && s[0] >= 0.0 && s[1] >= 0.0 && s[0] <= wmax && s[1] <= hmax
                });
                let Some([sx, sy]) = inside else {
                    index.push(u32::MAX);
                    cell.push(0);
                    continue;
                };
                // Quantise to 1/32 px first, then split into the integer cell and the fraction;
                // clamp the cell so the bottom/right neighbour exists (the fraction is then 1,
                // which the table cannot hold: such edge pixels take the last sub-pixel step).
                let (qx, qy) = ((sx * tab).round(), (sy * tab).round());
                let x0 = (qx / tab).floor().min(wmax - 1.0);
                let y0 = (qy / tab).floor().min(hmax - 1.0);
                let f = |q: f64, c: f64| ((q - c * tab) as usize).min(REMAP_TAB - 1);
                let idx = (y0 as usize) * src_width + x0 as usize;
                index.push(u32::try_from(idx).unwrap_or(u32::MAX));
                cell.push((f(qy, y0) * REMAP_TAB + f(qx, x0)) as u16);
            }
        }
        let tab32 = u32::try_from(REMAP_TAB).unwrap_or(32);
        let weights = (0..tab32 * tab32)
            .map(|k| {
                let (fx, fy) = (k % tab32, k / tab32);
                [
                    (tab32 - fx) * (tab32 - fy),
                    fx * (tab32 - fy),
                    (tab32 - fx) * fy,
                    fx * fy,
                ]
            })
            .collect();
        Self {
            src_width,
            src_height,
            out_width,
            out_height,
            index,
            cell,
            weights,
        }
    }

    /// The table that undistorts images of `model` into an ideal pinhole image with intrinsics
    /// `out` and size `out_width x out_height` (pass the model's own intrinsics and size to
    /// keep the geometry).
    #[must_use]
    pub fn undistort(
        model: &CameraModel,
        out: Intrinsics,
        out_width: u32,
        out_height: u32,
    ) -> Self {
        Self::from_fn(
            model.width_px as usize,
            model.height_px as usize,
            out_width as usize,
            out_height as usize,
            |p| {
                let x = out.normalise(p);
                let s = model.intrinsics.denormalise(model.distortion.distort(x));
                (s[0].is_finite() && s[1].is_finite()).then_some(s)
            },
        )
    }

    /// Output size `(width, height)`, pixels.
    #[must_use]
    pub const fn out_size(&self) -> (usize, usize) {
        (self.out_width, self.out_height)
    }

    /// Source size `(width, height)`, pixels.
    #[must_use]
    pub const fn src_size(&self) -> (usize, usize) {
        (self.src_width, self.src_height)
    }

    /// Remaps an interleaved image with `channels` bytes per pixel from `src` into `dst`.
    ///
    /// # Errors
    /// [`CameraError::BufferSize`] when a buffer does not match the table's sizes.
    pub fn remap(&self, src: &[u8], channels: usize, dst: &mut [u8]) -> Result<(), CameraError> {
        let expect_src = self.src_width * self.src_height * channels;
        if src.len() != expect_src || channels == 0 {
            return Err(CameraError::BufferSize {
                got: src.len(),
                expected: expect_src,
                width: self.src_width,
                height: self.src_height,
                channels,
            });
        }
        let expect_dst = self.out_width * self.out_height * channels;
        if dst.len() != expect_dst {
            return Err(CameraError::BufferSize {
                got: dst.len(),
                expected: expect_dst,
                width: self.out_width,
                height: self.out_height,
                channels,
            });
        }
        RemapBand {
            table: self,
            index: &self.index,
            cell: &self.cell,
        }
        .run(src, channels, dst);
        Ok(())
    }

    /// As [`RemapTable::remap`], splitting the output rows over `threads` scoped threads
    /// (`threads <= 1` runs on the caller's thread). The result is identical.
    ///
    /// # Errors
    /// As [`RemapTable::remap`].
    pub fn remap_parallel(
        &self,
        src: &[u8],
        channels: usize,
        dst: &mut [u8],
        threads: usize,
    ) -> Result<(), CameraError> {
        if threads <= 1 || self.out_height < 2 {
            return self.remap(src, channels, dst);
        }
        // Validate sizes once, through the serial path's checks on an empty band.
        let expect_dst = self.out_width * self.out_height * channels;
        let expect_src = self.src_width * self.src_height * channels;
        if src.len() != expect_src || channels == 0 || dst.len() != expect_dst {
            return self.remap(src, channels, dst);
        }
        let rows = self.out_height.div_ceil(threads.min(self.out_height));
        let band_px = rows * self.out_width;
        std::thread::scope(|scope| {
            for ((out, index), cell) in dst
                .chunks_mut(band_px * channels)
                .zip(self.index.chunks(band_px))
                .zip(self.cell.chunks(band_px))
            {
                let band = RemapBand {
                    table: self,
                    index,
                    cell,
                };
                scope.spawn(move || band.run(src, channels, out));
            }
        });
        Ok(())
    }
}

/// A horizontal band of a [`RemapTable`]'s output (the whole table for [`RemapTable::remap`]).
pub(super) struct RemapBand<'a> {
    pub(super) table: &'a RemapTable,
    pub(super) index: &'a [u32],
    pub(super) cell: &'a [u16],
}

impl RemapBand<'_> {
    fn run(&self, src: &[u8], channels: usize, dst: &mut [u8]) {
        match channels {
            1 => self.remap_n::<1>(src, dst),
            #[cfg(target_arch = "x86_64")]
            3 => self.remap_rgb_sse2(src, dst),
            #[cfg(not(target_arch = "x86_64"))]
            3 => self.remap_rgb(src, dst),
            4 => self.remap_n::<4>(src, dst),
            _ => self.remap_any(src, channels, dst),
        }
    }

    /// Three channels with SSE2: per output pixel, one 8-byte load per source row (the two
    /// neighbours and two spare bytes), widened to 16 bits, the rows interleaved, and one
    /// `pmaddwd` per half against the cell's weights `[w00 w10] x 3, [w01 w11]` / `[w01 w11] x 2`:
    /// the left neighbour's three channels and the right neighbour's red in the first result,
    /// its green and blue in the second; a 4-byte lane shift lines them up for one addition.
    /// Pixels whose 8-byte loads would pass the end of the image (the last cell of the bottom
    /// row) take the scalar loop's arithmetic.
    #[cfg(target_arch = "x86_64")]
    pub(super) fn remap_rgb_sse2(&self, src: &[u8], dst: &mut [u8]) {
        use safe_arch::{
            add_i32_m128i, bitor_m128i, byte_shl_imm_u128_m128i, byte_shr_imm_u128_m128i,
            get_i32_from_m128i_s, m128i, mul_i16_horizontal_add_m128i, pack_i16_to_u8_m128i,
            pack_i32_to_i16_m128i, set_i64_m128i_s, set_splat_i32_m128i, shr_imm_u32_m128i,
            unpack_high_i16_m128i, unpack_low_i8_m128i, unpack_low_i16_m128i, zeroed_m128i,
        };
        let stride = self.table.src_width * 3;
        // Per cell: the weights as the two `pmaddwd` operands (at most 1024, fit i16).
        let weights: Vec<[m128i; 2]> = self
            .table
            .weights
            .iter()
            .map(|w| {
                let [a, b, c, d] = w.map(|v| i16::try_from(v).unwrap_or(i16::MAX));
                [
                    m128i::from([a, c, a, c, a, c, b, d]),
                    m128i::from([b, d, b, d, 0, 0, 0, 0]),
                ]
            })
            .collect();
        let zero = zeroed_m128i();
        let round = set_splat_i32_m128i(1 << (REMAP_WEIGHT_BITS - 1));
        let load8 = |b: &[u8]| -> Option<m128i> {
            let bytes: [u8; 8] = b.get(..8)?.try_into().ok()?;
            Some(unpack_low_i8_m128i(
                set_i64_m128i_s(i64::from_le_bytes(bytes)),
                zero,
            ))
        };
        for ((out, &idx), &k) in dst.chunks_exact_mut(3).zip(self.index).zip(self.cell) {
            let base = idx as usize * 3;
            // `u32::MAX` (outside) makes the `get` fail as well.
            let rows = src
                .get(base..base + stride + 8)
                .and_then(|c| Some((load8(c)?, load8(c.get(stride..)?)?)));
            let (Some((upper, lower)), Some(w)) = (rows, weights.get(usize::from(k))) else {
                self.remap_rgb_pixel(src, stride, idx, k, out);
                continue;
            };
            // [u0 l0 u1 l1 u2 l2 u3 l3] and [u4 l4 u5 l5 ..]: channel c of the left neighbour
            // is lane pair c, of the right neighbour lane pair c + 3.
            let a = mul_i16_horizontal_add_m128i(unpack_low_i16_m128i(upper, lower), w[0]);
            let b = mul_i16_horizontal_add_m128i(unpack_high_i16_m128i(upper, lower), w[1]);
            // a = [L.r, L.g, L.b, R.r], b = [R.g, R.b, 0, 0] -> [R.r, R.g, R.b, 0].
            let right = bitor_m128i(
                byte_shr_imm_u128_m128i::<12>(a),
                byte_shl_imm_u128_m128i::<4>(b),
            );
            let sum = shr_imm_u32_m128i::<{ REMAP_WEIGHT_BITS as i32 }>(add_i32_m128i(
                add_i32_m128i(a, right),
                round,
            ));
            let bytes = pack_i16_to_u8_m128i(pack_i32_to_i16_m128i(sum, zero), zero);
            let [r, g, bl, _] = get_i32_from_m128i_s(bytes).to_le_bytes();
            out.copy_from_slice(&[r, g, bl]);
        }
    }

    /// Three channels: both rows of the 2x2 cell as fixed 6-byte slices, all three channels
    /// interpolated at once in the lanes of a `u64` (the portable path, and the pixels the SSE2
    /// path cannot load eight bytes for). On x86-64 the whole-band loop runs only in the test that
    /// compares it with the SSE2 path.
    #[cfg_attr(
        all(target_arch = "x86_64", not(test)),
        expect(
            dead_code,
            reason = "on x86-64 only the test that compares it with the SSE2 path calls it"
        )
    )]
    pub(super) fn remap_rgb(&self, src: &[u8], dst: &mut [u8]) {
        let stride = self.table.src_width * 3;
        for ((out, &idx), &k) in dst.chunks_exact_mut(3).zip(self.index).zip(self.cell) {
            self.remap_rgb_pixel(src, stride, idx, k, out);
        }
    }

    /// One output pixel of [`Self::remap_rgb`] (zero outside).
    #[inline]
    fn remap_rgb_pixel(&self, src: &[u8], stride: usize, idx: u32, k: u16, out: &mut [u8]) {
        let lanes = |b: &[u8], o: usize| {
            u64::from(b[o]) | (u64::from(b[o + 1]) << 21) | (u64::from(b[o + 2]) << 42)
        };
        // `u32::MAX` (outside) makes both `get`s fail: no separate test needed.
        let base = idx as usize * 3;
        let (Some(up), Some(lo), Some(w)) = (
            src.get(base..base + 6),
            src.get(base + stride..base + stride + 6),
            self.table.weights.get(usize::from(k)),
        ) else {
            out.fill(0);
            return;
        };
        let v = lanes(up, 0) * u64::from(w[0])
            + lanes(up, 3) * u64::from(w[1])
            + lanes(lo, 0) * u64::from(w[2])
            + lanes(lo, 3) * u64::from(w[3])
            + REMAP_LANE_ROUND;
        {
            out[0] = (v >> REMAP_WEIGHT_BITS) as u8;
            out[1] = (v >> (REMAP_WEIGHT_BITS + 21)) as u8;
            out[2] = (v >> (REMAP_WEIGHT_BITS + 42)) as u8;
        }
    }

    fn remap_n<const C: usize>(&self, src: &[u8], dst: &mut [u8]) {
        let stride = self.table.src_width * C;
        let round = 1u32 << (REMAP_WEIGHT_BITS - 1);
        for ((out, &idx), &k) in dst.chunks_exact_mut(C).zip(self.index).zip(self.cell) {
            let base = idx as usize * C;
            // One slice covering both rows of the 2x2 cell: a single bounds check, and the
            // constant offsets below are provably inside it.
            let cell = if idx == u32::MAX {
                None
            } else {
                src.get(base..base + stride + 2 * C)
            };
            let (Some(cell), Some(w)) = (cell, self.table.weights.get(usize::from(k))) else {
                out.fill(0);
                continue;
            };
            // Fixed-length views of the two rows: the compiler drops the index checks.
            let (Some(upper), Some(lower)) = (cell.get(..2 * C), cell.get(stride..stride + 2 * C))
            else {
                out.fill(0);
                continue;
            };
            // Channels in groups of three, packed (see `REMAP_WEIGHT_BITS`), the rest one by one.
            let packed = if C >= 3 { 3 } else { 0 };
            if packed == 3 {
                let w64 = w.map(u64::from);
                let v = pack3(upper) * w64[0]
                    + pack3(&upper[C..]) * w64[1]
                    + pack3(lower) * w64[2]
                    + pack3(&lower[C..]) * w64[3]
                    + REMAP_LANE_ROUND;
                {
                    out[0] = (v >> REMAP_WEIGHT_BITS) as u8;
                    out[1] = (v >> (REMAP_WEIGHT_BITS + 21)) as u8;
                    out[2] = (v >> (REMAP_WEIGHT_BITS + 42)) as u8;
                }
            }
            for c in packed..C {
                let v = u32::from(upper[c]) * w[0]
                    + u32::from(upper[c + C]) * w[1]
                    + u32::from(lower[c]) * w[2]
                    + u32::from(lower[c + C]) * w[3];
                {
                    out[c] = ((v + round) >> REMAP_WEIGHT_BITS) as u8;
                }
            }
        }
    }

    fn remap_any(&self, src: &[u8], channels: usize, dst: &mut [u8]) {
        let stride = self.table.src_width * channels;
        let round = 1u32 << (REMAP_WEIGHT_BITS - 1);
        for ((out, &idx), &k) in dst
            .chunks_exact_mut(channels)
            .zip(self.index)
            .zip(self.cell)
        {
            let base = idx as usize * channels;
            let rows = (idx != u32::MAX)
                .then(|| {
                    Some((
                        src.get(base..base + 2 * channels)?,
                        src.get(base + stride..base + stride + 2 * channels)?,
                    ))
                })
                .flatten();
            let (Some((r0, r1)), Some(w)) = (rows, self.table.weights.get(usize::from(k))) else {
                out.fill(0);
                continue;
            };
            for c in 0..channels {
                let v = u32::from(r0[c]) * w[0]
                    + u32::from(r0[c + channels]) * w[1]
                    + u32::from(r1[c]) * w[2]
                    + u32::from(r1[c + channels]) * w[3];
                {
                    out[c] = ((v + round) >> REMAP_WEIGHT_BITS) as u8;
                }
            }
        }
    }
}
