//! YUV 4:2:0 frames, as video decoders (H.264, RTSP cameras) produce them: a full-resolution
//! luma plane and two chroma planes of half the width and height (rounded up).
//!
//! The detector takes them directly ([`crate::Detector::detect_yuv420`]): the planes are resized
//! to the model's input first and converted to RGB there, so a 1080p frame is never converted
//! at full size (see [`crate::preprocess::Preprocessor::run_yuv420`]). The colour conversion
//! is limited-range BT.601 (the H.264 default, and OpenH264's own), rounded to the nearest
//! level.
//!
//! ```
//! use trajx_detect::yuv::Yuv420Image;
//!
//! // A 4x2 grey frame: luma 126, no chroma.
//! let yuv = Yuv420Image::new(4, 2, vec![126; 8], vec![128; 2], vec![128; 2])?;
//! assert_eq!(yuv.chroma_dimensions(), (2, 1));
//! let rgb = yuv.to_rgb();
//! assert_eq!(rgb.get_pixel(3, 1).0, [128, 128, 128]);
//! # Ok::<(), trajx_detect::SourceError>(())
//! ```

use image::RgbImage;

use crate::error::SourceError;

/// Luma scale of limited-range BT.601: 219 levels (16 to 235) onto 255.
pub const Y_MUL: f32 = 255.0 / 219.0;
/// Red from V.
pub const RV_MUL: f32 = 255.0 / 224.0 * 1.402;
/// Green from U.
pub const GU_MUL: f32 = -255.0 / 224.0 * 1.772 * 0.114 / 0.587;
/// Green from V.
pub const GV_MUL: f32 = -255.0 / 224.0 * 1.402 * 0.299 / 0.587;
/// Blue from U.
pub const BU_MUL: f32 = 255.0 / 224.0 * 1.772;

/// RGB of one limited-range BT.601 sample, before rounding and clamping. Plain products and
/// sums in this order (no fused multiply-add), so that the vector code of the pre-processor
/// gives the same bits.
#[must_use]
pub fn rgb_from_yuv(y: f32, u: f32, v: f32) -> [f32; 3] {
    let luma = (y - 16.0) * Y_MUL;
    let (u, v) = (u - 128.0, v - 128.0);
    [
        luma + RV_MUL * v,
        luma + GU_MUL * u + GV_MUL * v,
        luma + BU_MUL * u,
    ]
}

/// One channel value rounded to the nearest level (ties to even) and clamped to `0..=255`
/// (NaN gives 0): clamped first, then rounded by adding 2^23, the same levels as rounding
/// first without a library call per value on CPUs without SSE4.1.
#[must_use]
pub fn level(v: f32) -> u8 {
    nearest_level(v) as u8
}

/// `v` clamped to `0..=255`, then rounded to the nearest integer, ties to even, by adding 2^23
/// (which leaves no fraction bits): the same levels as rounding first, without the library
/// call that `f32::round_ties_even` is on CPUs without SSE4.1, and in plain operations that
/// the compiler vectorises. The one rounding of the pre-processor's YUV path, of its float
/// plane filter and of [`level`].
#[inline(always)]
pub(crate) fn nearest_level(v: f32) -> f32 {
    (v.clamp(0.0, 255.0) + 8_388_608.0) - 8_388_608.0
}

/// A YUV 4:2:0 frame with tightly packed planes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Yuv420Image {
    width: u32,
    height: u32,
    y: Vec<u8>,
    u: Vec<u8>,
    v: Vec<u8>,
}

/// Chroma plane size of a `width` x `height` frame.
fn chroma(width: u32, height: u32) -> (u32, u32) {
    (width.div_ceil(2), height.div_ceil(2))
}

impl Yuv420Image {
    /// A frame from its planes: `width * height` luma bytes, then `ceil(width / 2) *
    /// ceil(height / 2)` bytes of U and of V.
    ///
    /// # Errors
    /// [`SourceError::Yuv420Plane`] naming the plane whose length does not fit.
    pub fn new(
        width: u32,
        height: u32,
        y: Vec<u8>,
        u: Vec<u8>,
        v: Vec<u8>,
    ) -> Result<Self, SourceError> {
        let (cw, ch) = chroma(width, height);
        let luma = width as usize * height as usize;
        let chroma = cw as usize * ch as usize;
        for (plane, got, expected) in [
            ("Y", y.len(), luma),
            ("U", u.len(), chroma),
            ("V", v.len(), chroma),
        ] {
            if got != expected {
                return Err(SourceError::Yuv420Plane {
                    width,
                    height,
                    plane,
                    got,
                    expected,
                });
            }
        }
        Ok(Self {
            width,
            height,
            y,
            u,
            v,
        })
    }

    /// A frame copied from planes with row strides (bytes from one row to the next), as
    /// decoders hand them out.
    ///
    /// # Errors
    /// [`SourceError::Yuv420Plane`] when a plane is too short for its rows, or a stride is
    /// shorter than its row.
    pub fn from_strided(
        width: u32,
        height: u32,
        planes: [&[u8]; 3],
        strides: [usize; 3],
    ) -> Result<Self, SourceError> {
        let (cw, ch) = chroma(width, height);
        let sizes = [(width, height), (cw, ch), (cw, ch)];
        let mut out: [Vec<u8>; 3] = Default::default();
        for (k, name) in ["Y", "U", "V"].into_iter().enumerate() {
            let (w, h) = (sizes[k].0 as usize, sizes[k].1 as usize);
            let stride = strides[k];
            let expected = if h == 0 { 0 } else { stride * (h - 1) + w };
            if planes[k].len() < expected || stride < w {
                return Err(SourceError::Yuv420Plane {
                    width,
                    height,
                    plane: name,
                    got: planes[k].len(),
                    expected: expected.max(w * h),
                });
            }
            let mut plane = Vec::with_capacity(w * h);
            for r in 0..h {
                plane.extend_from_slice(&planes[k][r * stride..r * stride + w]);
            }
            out[k] = plane;
        }
        let [y, u, v] = out;
        Self::new(width, height, y, u, v)
    }

    /// Width, pixels.
    #[must_use]
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height, pixels.
    #[must_use]
    pub fn height(&self) -> u32 {
        self.height
    }

    /// `(width, height)`, pixels.
    #[must_use]
    pub fn dimensions(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// `(width, height)` of the chroma planes.
    #[must_use]
    pub fn chroma_dimensions(&self) -> (u32, u32) {
        chroma(self.width, self.height)
    }

    /// The luma plane, row-major.
    #[must_use]
    pub fn y(&self) -> &[u8] {
        &self.y
    }

    /// The U (Cb) plane, row-major.
    #[must_use]
    pub fn u(&self) -> &[u8] {
        &self.u
    }

    /// The V (Cr) plane, row-major.
    #[must_use]
    pub fn v(&self) -> &[u8] {
        &self.v
    }

    /// The frame in RGB: each pixel with the chroma of its 2x2 block.
    #[must_use]
    pub fn to_rgb(&self) -> RgbImage {
        let (w, h) = (self.width as usize, self.height as usize);
        let cw = self.chroma_dimensions().0 as usize;
        let mut out = vec![0u8; w * h * 3];
        for (row, dst) in out.chunks_exact_mut((w * 3).max(1)).enumerate() {
            let luma = self.y.get(row * w..(row + 1) * w).unwrap_or(&[]);
            let c0 = (row / 2) * cw;
            let (u, v) = (
                self.u.get(c0..c0 + cw).unwrap_or(&[]),
                self.v.get(c0..c0 + cw).unwrap_or(&[]),
            );
            // Two pixels per chroma sample: the chroma terms of `rgb_from_yuv` once for both,
            // added in its order, so the bits are the same.
            for ((pixels, ys), (&u, &v)) in
                dst.chunks_mut(6).zip(luma.chunks(2)).zip(u.iter().zip(v))
            {
                let (du, dv) = (f32::from(u) - 128.0, f32::from(v) - 128.0);
                let (r, gu, gv, b) = (RV_MUL * dv, GU_MUL * du, GV_MUL * dv, BU_MUL * du);
                for (px, &y) in pixels.chunks_exact_mut(3).zip(ys) {
                    let luma = (f32::from(y) - 16.0) * Y_MUL;
                    px[0] = level(luma + r);
                    px[1] = level(luma + gu + gv);
                    px[2] = level(luma + b);
                }
            }
        }
        RgbImage::from_raw(self.width, self.height, out).unwrap_or_default()
    }

    /// The frame of an RGB image in limited-range BT.601, each chroma sample the mean of its
    /// 2x2 block (for tests and benchmarks of the YUV path on RGB data).
    #[must_use]
    pub fn from_rgb(image: &RgbImage) -> Self {
        let (width, height) = image.dimensions();
        let (cw, ch) = chroma(width, height);
        let (w, h) = (width as usize, height as usize);
        let px = |x: usize, y: usize| {
            let p = image
                .as_raw()
                .get((y * w + x) * 3..(y * w + x) * 3 + 3)
                .unwrap_or(&[0; 3]);
            [p[0], p[1], p[2]].map(f32::from)
        };
        let mut y_plane = Vec::with_capacity(w * h);
        for y in 0..h {
            for x in 0..w {
                let [r, g, b] = px(x, y);
                y_plane.push(level(
                    16.0 + (0.299 * r + 0.587 * g + 0.114 * b) * 219.0 / 255.0,
                ));
            }
        }
        let (mut u_plane, mut v_plane) = (Vec::new(), Vec::new());
        for cy in 0..ch as usize {
            for cx in 0..cw as usize {
                let mut sum = [0.0f32; 3];
                let mut n = 0.0f32;
                for (x, y) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    let (x, y) = (2 * cx + x, 2 * cy + y);
                    if x < w && y < h {
                        let p = px(x, y);
                        for k in 0..3 {
                            sum[k] += p[k];
                        }
                        n += 1.0;
                    }
                }
                let [r, g, b] = sum.map(|s| s / n);
                let luma = 0.299 * r + 0.587 * g + 0.114 * b;
                u_plane.push(level(128.0 + (b - luma) / 1.772 * 224.0 / 255.0));
                v_plane.push(level(128.0 + (r - luma) / 1.402 * 224.0 / 255.0));
            }
        }
        Self {
            width,
            height,
            y: y_plane,
            u: u_plane,
            v: v_plane,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn to_rgb_is_rgb_from_yuv_of_every_pixel() {
        // Odd sizes: the last column and row have a chroma sample of their own.
        let (w, h) = (37u32, 9u32);
        let (cw, ch) = ((w as usize).div_ceil(2), (h as usize).div_ceil(2));
        let byte = |i: usize, k: usize| u8::try_from((i * 73 + k * 31 + i * i % 17) % 256).unwrap();
        let y: Vec<u8> = (0..w as usize * h as usize).map(|i| byte(i, 0)).collect();
        let u: Vec<u8> = (0..cw * ch).map(|i| byte(i, 1)).collect();
        let v: Vec<u8> = (0..cw * ch).map(|i| byte(i, 2)).collect();
        let img = Yuv420Image::new(w, h, y.clone(), u.clone(), v.clone()).unwrap();
        let rgb = img.to_rgb();
        for (x, yy, px) in rgb.enumerate_pixels() {
            let (x, yy) = (x as usize, yy as usize);
            let c = (yy / 2) * cw + x / 2;
            let want = rgb_from_yuv(
                f32::from(y[yy * w as usize + x]),
                f32::from(u[c]),
                f32::from(v[c]),
            )
            .map(level);
            assert_eq!(px.0, want, "pixel ({x}, {yy})");
        }
    }

    #[test]
    fn level_is_rounding_ties_to_even_then_clamping() {
        for i in -40_000..=40_000 {
            // Steps of 1/128 from -312.5 to 312.5: every tie and its neighbours.
            let v = i as f32 / 128.0;
            let want = v.round_ties_even().clamp(0.0, 255.0) as u8;
            assert_eq!(level(v), want, "{v}");
        }
        assert_eq!(level(f32::NAN), 0);
        assert_eq!(level(f32::INFINITY), 255);
        assert_eq!(level(f32::NEG_INFINITY), 0);
    }

    #[test]
    fn wrong_plane_sizes_are_named() {
        let err = Yuv420Image::new(4, 3, vec![0; 12], vec![0; 4], vec![0; 3]).unwrap_err();
        assert!(
            matches!(
                err,
                SourceError::Yuv420Plane {
                    plane: "V",
                    got: 3,
                    expected: 4,
                    ..
                }
            ),
            "{err}"
        );
        let err =
            Yuv420Image::from_strided(4, 2, [&[0; 8], &[0; 2], &[0; 1]], [4, 2, 2]).unwrap_err();
        assert!(
            matches!(err, SourceError::Yuv420Plane { plane: "V", .. }),
            "{err}"
        );
        // A stride shorter than its row.
        let err =
            Yuv420Image::from_strided(4, 2, [&[0; 8], &[0; 2], &[0; 2]], [3, 2, 2]).unwrap_err();
        assert!(
            matches!(err, SourceError::Yuv420Plane { plane: "Y", .. }),
            "{err}"
        );
    }

    #[test]
    fn strided_planes_drop_their_padding() {
        let y: Vec<u8> = (0..2 * 6).map(|v| v as u8).collect();
        let yuv = Yuv420Image::from_strided(3, 2, [&y, &[1, 2, 0, 3, 4], &[5, 6, 0]], [6, 3, 3])
            .expect("fits");
        assert_eq!(yuv.y(), &[0, 1, 2, 6, 7, 8]);
        assert_eq!((yuv.u(), yuv.v()), (&[1u8, 2][..], &[5u8, 6][..]));
    }

    #[test]
    fn bt601_limited_range_end_points_and_round_trip() {
        assert_eq!(
            rgb_from_yuv(235.0, 128.0, 128.0).map(level),
            [255, 255, 255]
        );
        assert_eq!(rgb_from_yuv(16.0, 128.0, 128.0).map(level), [0, 0, 0]);
        // RGB -> YUV -> RGB on flat 2x2 blocks: within two levels (8-bit YUV rounding).
        let img = RgbImage::from_fn(8, 8, |x, y| {
            let b = ((x / 2) * 4 + (y / 2)) as u8;
            image::Rgb([b * 15, 255 - b * 13, b.wrapping_mul(37)])
        });
        let back = Yuv420Image::from_rgb(&img).to_rgb();
        for (a, b) in img.as_raw().iter().zip(back.as_raw()) {
            assert!(a.abs_diff(*b) <= 2, "{a} vs {b}");
        }
    }
}
