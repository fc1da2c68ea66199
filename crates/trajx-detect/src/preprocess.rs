//! Pre-processing: resize (stretch or letterbox), colour order and scaling into a planar
//! `[1, 3, H, W]` float tensor.
//!
//! The resampling is separable, with per-axis weight tables that are cached for the last frame
//! size (video frames keep their size, so the tables are built once). `Area` follows OpenCV's
//! `INTER_AREA`: exact pixel-coverage weights when neither axis is enlarged, otherwise OpenCV's
//! two-tap emulation (`fx = (i + 1) - (floor(i * s) + 1) / s`) on both axes; `Bilinear` follows
//! `INTER_LINEAR` (half-pixel centres). Two-tap weights are quantised to OpenCV's 11 bits, and
//! two-tap resizes of RGB frames use OpenCV's integer arithmetic (`crate::linear`): at 1080p to
//! 352x352 every value equals OpenCV 5.1's `INTER_LINEAR` (`tests/opencv_resize.rs`). As in
//! OpenCV, the resized image is rounded to 8 bits before scaling.
//!
//! Three kernels, chosen per frame size:
//! - same size: a plain per-value lookup;
//! - two-tap (bilinear, or area with an enlarged axis): 2x2 source pixels per output pixel in
//!   OpenCV's fixed point, eight output pixels at a time with AVX2 (`crate::linear`);
//! - area shrinking on both axes (a camera frame into a detector): the SIMD filters of
//!   `area.rs`, chosen at run time: AVX-512 (OpenCV's order, exact integer sums; where the sizes
//!   have a large common divisor, as 1080p to 352x352, every value is the nearest level of the
//!   exact area average), else the 16-bit fixed-point filter with AVX2 or the portable 128-bit
//!   path (the same bits). Against OpenCV on a 1080p frame: 9 of 371,712 values differ by one
//!   level with AVX-512, 0.50 % with the 16-bit filter (`tests/opencv_resize.rs`). The float row
//!   filter remains for shrink factors above ~15 (more than 16 taps per cell).
//!
//! YUV 4:2:0 frames ([`Preprocessor::run_yuv420`]) are resized plane by plane and converted to
//! RGB at the model's size, in bands of eight output rows so that the resized
//! planes are converted while they are still in the first-level cache.
//!
//! Measured (`cargo bench -p trajx-detect --bench detect`, thread CPU time, one criterion run on
//! this 2-core Xeon VM): a 1920x1080 RGB frame to 352x352 with area averaging takes 0.44 ms with
//! AVX-512, 0.58 ms with AVX2 and 0.69 ms on the portable path (bilinear: 1.86 ms); merely
//! adding every byte of the 6 MB frame once takes 0.26 ms, a `memcpy` of it 0.49 ms. The same
//! frame in YUV 4:2:0 (3 MB) takes 0.34 ms through [`Preprocessor::run_yuv420`] (0.37 ms
//! before the bands, the fused conversion and the AVX-512 windows moved inside the rows).
//! On a 2-core AMD EPYC VM with AVX2 only (the same bench, load 4-6): area 0.83 ms, bilinear
//! (`crate::linear`) 0.71 ms, YUV 4:2:0 1.25 ms, adding every byte 0.23 ms; with the frame
//! out of the caches, as after an inference, bilinear reads less (two rows in three: 1.09 ms
//! against area's 1.71 ms and 0.90 ms to read the frame once, `benches/REPORT.md`).
use image::RgbImage;

pub use crate::area::AreaKernel;
use crate::area::{AreaBuffers, AreaPlan, PlanePlan, Target};
use crate::config::{ColourOrder, InputSpec, ResizeFilter, ResizeMode};
use crate::linear::LinearPlan;
use crate::yuv::{BU_MUL, GU_MUL, GV_MUL, RV_MUL, Y_MUL, Yuv420Image};

/// How model-input pixels map back to original-image pixels:
/// `input = original * scale + pad`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputTransform {
    /// Horizontal scale, input pixels per original pixel.
    pub scale_x: f64,
    /// Vertical scale, input pixels per original pixel.
    pub scale_y: f64,
    /// Left padding, input pixels.
    pub pad_x_px: f64,
    /// Top padding, input pixels.
    pub pad_y_px: f64,
    /// Original image width, pixels.
    pub original_width_px: u32,
    /// Original image height, pixels.
    pub original_height_px: u32,
}

impl InputTransform {
    /// A model-input point `[x, y]` in original-image pixels.
    #[must_use]
    pub fn to_original(&self, x_in: f64, y_in: f64) -> [f64; 2] {
        [
            (x_in - self.pad_x_px) / self.scale_x,
            (y_in - self.pad_y_px) / self.scale_y,
        ]
    }
}

/// Resampling weights along one axis: output `i` is `sum_k w[k] * src[first[i] + k]` over
/// `k in 0..len(i)`.
#[derive(Debug, Clone, Default)]
struct AxisWeights {
    first: Vec<usize>,
    offsets: Vec<usize>,
    weights: Vec<f32>,
}

impl AxisWeights {
    fn push(&mut self, taps: &[(usize, f64)]) {
        let first = taps.first().map_or(0, |t| t.0);
        self.first.push(first);
        // Taps are contiguous and ascending by construction.
        self.weights.extend(taps.iter().map(|t| t.1 as f32));
        self.offsets.push(self.weights.len());
    }

    /// The weights of both axes from `src` to `dst` pixels. As OpenCV: true area averaging only
    /// when neither axis is enlarged; otherwise its two-tap emulation on both axes.
    fn for_filter(filter: ResizeFilter, src: [usize; 2], dst: [usize; 2]) -> (Self, Self) {
        match filter {
            ResizeFilter::Area if src[0] >= dst[0] && src[1] >= dst[1] => {
                (Self::area(src[0], dst[0]), Self::area(src[1], dst[1]))
            }
            ResizeFilter::Area => (
                Self::two_tap(src[0], dst[0], true),
                Self::two_tap(src[1], dst[1], true),
            ),
            ResizeFilter::Bilinear => (
                Self::two_tap(src[0], dst[0], false),
                Self::two_tap(src[1], dst[1], false),
            ),
        }
    }

    fn taps(&self, i: usize) -> (usize, &[f32]) {
        let start = if i == 0 { 0 } else { self.offsets[i - 1] };
        (self.first[i], &self.weights[start..self.offsets[i]])
    }

    #[cfg(test)]
    fn len(&self) -> usize {
        self.first.len()
    }

    /// OpenCV's two-tap interpolation with its 11-bit fixed-point weights: `INTER_LINEAR`
    /// (half-pixel centres) or, with `area_mode`, the variant OpenCV's `INTER_AREA` falls back to
    /// when one axis is enlarged.
    ///
    /// As OpenCV computes them (`resize.cpp`): the scale as `1 / (dst / src)` in f64, the
    /// fraction in f32, each weight rounded to 1/2048 ties to even (measured: OpenCV 5.1's
    /// `INTER_LINEAR` of a 1080p frame to 352x352, every value equal to [`crate::linear`]'s).
    fn two_tap(src: usize, dst: usize, area_mode: bool) -> Self {
        let mut out = Self::default();
        let inv_scale = dst as f64 / src as f64;
        let scale = 1.0 / inv_scale;
        let quantise = |w: f32| f64::from((w * 2048.0).round_ties_even() / 2048.0);
        for i in 0..dst {
            let (mut s, mut frac) = if area_mode {
                let s = (i as f64 * scale).floor();
                let f = ((i as f64 + 1.0) - (s + 1.0) * inv_scale) as f32;
                (s as i64, if f <= 0.0 { 0.0 } else { f - f.floor() })
            } else {
                let f = ((i as f64 + 0.5) * scale - 0.5) as f32;
                let s = f.floor();
                (s as i64, f - s)
            };
            if s < 0 {
                s = 0;
                frac = 0.0;
            }
            if s >= src as i64 - 1 {
                s = src as i64 - 1;
                frac = 0.0;
            }
            let s = s as usize;
            let (w0, w1) = (quantise(1.0 - frac), quantise(frac));
            if w1 > 0.0 {
                out.push(&[(s, w0), (s + 1, w1)]);
            } else {
                out.push(&[(s, w0)]);
            }
        }
        out
    }

    /// OpenCV `INTER_AREA` taps for shrinking (pixel-coverage averaging); `dst <= src`.
    fn area(src: usize, dst: usize) -> Self {
        let mut out = Self::default();
        let scale = src as f64 / dst as f64;
        let mut taps = Vec::with_capacity(scale.ceil() as usize + 2);
        for i in 0..dst {
            taps.clear();
            let f1 = i as f64 * scale;
            let f2 = f1 + scale;
            let s1 = f1.ceil() as usize;
            let s2 = (f2.floor() as usize).min(src);
            let cell = scale.min(src as f64 - f1);
            if s1 as f64 - f1 > 1e-3 {
                taps.push((s1 - 1, (s1 as f64 - f1) / cell));
            }
            for s in s1..s2 {
                taps.push((s, 1.0 / cell));
            }
            if f2 - s2 as f64 > 1e-3 && s2 < src {
                taps.push((s2, (f2 - s2 as f64).min(1.0).min(cell) / cell));
            }
            out.push(&taps);
        }
        out
    }
}

#[derive(Debug, Clone)]
struct Plan {
    src: [usize; 2],
    dst: [usize; 2],
    filter: ResizeFilter,
    x: AxisWeights,
    y: AxisWeights,
    /// Every output pixel reads at most 2x2 source pixels (two-tap filters): gather them
    /// directly instead of filtering whole source rows.
    two_tap: bool,
    /// Area averaging on both axes with at most [`crate::area::MAX_TAPS`] taps per cell: the
    /// fixed-point SIMD filter of [`crate::area`] (else the float row filter).
    area: Option<AreaPlan>,
    /// Two-tap plans in OpenCV's integer arithmetic ([`crate::linear`]); `None` for a source
    /// axis under two pixels (the float gather then).
    linear: Option<LinearPlan>,
}

/// Turns frames into model input, reusing its buffers and weight tables between frames.
#[derive(Debug, Clone)]
pub struct Preprocessor {
    spec: InputSpec,
    input_size_px: [usize; 2],
    plan: Option<Plan>,
    horizontal: Vec<f32>,
    row: Vec<f32>,
    area_buffers: AreaBuffers,
    lut: [[f32; 256]; 3],
    /// Tables of [`Preprocessor::run_yuv420`] for the last frame size.
    yuv: Option<YuvPlan>,
    /// Scratch of the Y, U and V planes' filters (each plane's filtered rows carry over from one
    /// band of output rows to the next).
    plane_buffers: [AreaBuffers; 3],
    /// One band of the resized Y, U and V planes (rounded values, [`YUV_BAND_ROWS`] rows of the
    /// content width each).
    yuv_values: [Vec<f32>; 3],
}

/// Output rows of [`Preprocessor::run_yuv420`] resized per plane before they are converted:
/// few enough that the band stays in the first-level cache (3 x 8 x 352 values are 33 KiB),
/// instead of whole resized planes going through the second-level one.
const YUV_BAND_ROWS: usize = 8;

/// Resampling tables of the three planes of a YUV 4:2:0 frame of size `src` into `content`.
#[derive(Debug, Clone)]
struct YuvPlan {
    src: [usize; 2],
    content: [usize; 2],
    filter: ResizeFilter,
    luma: PlanePlan,
    chroma: PlanePlan,
}

impl YuvPlan {
    /// Per plane the weights [`Preprocessor::run`] would use for an RGB frame of that plane's
    /// size: area averaging where both axes shrink, else OpenCV's two-tap emulation of it on
    /// both axes; bilinear for [`ResizeFilter::Bilinear`].
    fn new(src: [usize; 2], content: [usize; 2], filter: ResizeFilter) -> Self {
        let plan = |s: [usize; 2]| {
            let (x, y) = AxisWeights::for_filter(filter, s, content);
            let x_taps: Vec<_> = (0..content[0]).map(|i| x.taps(i)).collect();
            let y_taps: Vec<_> = (0..content[1]).map(|i| y.taps(i)).collect();
            PlanePlan::new(s, &x_taps, &y_taps)
        };
        Self {
            src,
            content,
            filter,
            luma: plan(src),
            chroma: plan([src[0].div_ceil(2), src[1].div_ceil(2)]),
        }
    }
}

impl Preprocessor {
    /// A pre-processor for a model input of `input_size_px = [width, height]`.
    #[must_use]
    pub fn new(spec: &InputSpec, input_size_px: [usize; 2]) -> Self {
        let mut lut = [[0.0f32; 256]; 3];
        for (plane, table) in lut.iter_mut().enumerate() {
            for (v, slot) in table.iter_mut().enumerate() {
                let value = v as f32;
                *slot = (value * spec.scale - spec.mean[plane]) / spec.std[plane];
            }
        }
        Self {
            spec: spec.clone(),
            input_size_px,
            plan: None,
            horizontal: Vec::new(),
            row: Vec::new(),
            area_buffers: AreaBuffers::default(),
            lut,
            yuv: None,
            plane_buffers: Default::default(),
            yuv_values: Default::default(),
        }
    }

    /// Chooses the implementation of the area filter (default [`AreaKernel::Auto`]), for
    /// benchmarks and diagnosis: [`AreaKernel::Avx2`] and [`AreaKernel::Portable`] give the same
    /// bits; the AVX-512 kernel of `Auto` is closer to the exact average. For YUV planes,
    /// anything but `Auto` selects the float filter of CPUs without AVX-512: compiled for AVX2
    /// with [`AreaKernel::Avx2`] (where the CPU has it), for the baseline with
    /// [`AreaKernel::Portable`]; both give the same bits.
    pub fn set_area_kernel(&mut self, kernel: AreaKernel) {
        self.area_buffers.kernel = kernel;
        for bufs in &mut self.plane_buffers {
            bufs.kernel = kernel;
        }
    }

    /// Whether the last frame went through the two-tap kernels of [`crate::linear`].
    #[cfg(test)]
    pub(crate) fn used_linear(&self) -> bool {
        self.plan
            .as_ref()
            .is_some_and(|pl| pl.two_tap && pl.linear.is_some())
    }

    /// Number of floats of the input tensor (`3 * width * height`).
    #[must_use]
    pub fn tensor_len(&self) -> usize {
        3 * self.input_size_px[0] * self.input_size_px[1]
    }

    /// Content size, its top-left corner in the model input, and the mapping back to the
    /// original pixels, for a frame of `width` x `height`.
    fn layout(&self, width: u32, height: u32) -> ([usize; 2], [usize; 2], InputTransform) {
        let (src_w, src_h) = (width as usize, height as usize);
        let [in_w, in_h] = self.input_size_px;
        match self.spec.resize {
            ResizeMode::Stretch => (
                [in_w, in_h],
                [0, 0],
                InputTransform {
                    scale_x: in_w as f64 / src_w as f64,
                    scale_y: in_h as f64 / src_h as f64,
                    pad_x_px: 0.0,
                    pad_y_px: 0.0,
                    original_width_px: width,
                    original_height_px: height,
                },
            ),
            ResizeMode::Letterbox { .. } => {
                // Ultralytics `LetterBox`: gain r, content round(size * r), centred with the
                // odd pixel of padding on the right / bottom.
                let r = (in_w as f64 / src_w as f64).min(in_h as f64 / src_h as f64);
                let cw = ((src_w as f64 * r).round() as usize).clamp(1, in_w);
                let ch = ((src_h as f64 * r).round() as usize).clamp(1, in_h);
                let left = ((in_w - cw) as f64 / 2.0 - 0.1).round().max(0.0) as usize;
                let top = ((in_h - ch) as f64 / 2.0 - 0.1).round().max(0.0) as usize;
                (
                    [cw, ch],
                    [left, top],
                    InputTransform {
                        scale_x: r,
                        scale_y: r,
                        pad_x_px: left as f64,
                        pad_y_px: top as f64,
                        original_width_px: width,
                        original_height_px: height,
                    },
                )
            }
        }
    }

    /// Source channel of each output plane.
    fn planes(&self) -> [usize; 3] {
        match self.spec.colour {
            ColourOrder::Rgb => [0usize, 1, 2],
            ColourOrder::Bgr => [2, 1, 0],
        }
    }

    /// The letterbox padding (every value; the content is written over it).
    fn fill_padding(&self, out: &mut [f32]) {
        let plane_len = self.input_size_px[0] * self.input_size_px[1];
        if let ResizeMode::Letterbox { pad_value } = self.spec.resize {
            for (p, lut) in self.lut.iter().enumerate() {
                if let Some(plane) = out.get_mut(p * plane_len..(p + 1) * plane_len) {
                    plane.fill(lut[pad_value as usize]);
                }
            }
        }
    }

    /// Fills `out` like [`Preprocessor::run`] from a YUV 4:2:0 frame (as video decoders give
    /// them) without converting it at full size: the three planes are resized to the content
    /// size with the weights `run` would use for a frame of their size (area averaging, or its
    /// two-tap emulation where a plane is enlarged, as the chroma of a small frame may be) and
    /// rounded to 8 bits, then converted to RGB (limited-range BT.601 as
    /// [`Yuv420Image::to_rgb`], rounded) and scaled into the planes. The result is exactly
    /// `run` on the RGB of the resized planes (`image` must be non-empty: the detector checks).
    /// It differs from `run` on `image.to_rgb()` (which resizes after converting) where the
    /// conversion clips or rounds: on a real 1080p frame to
    /// 352x352 by 0.32 levels on average, by more than three at 59 of 371,712 values (saturated
    /// edges), at most 13 (`tests/yuv_preprocess.rs`).
    pub fn run_yuv420(&mut self, image: &Yuv420Image, out: &mut [f32]) -> InputTransform {
        let (content, offset, transform) = self.layout(image.width(), image.height());
        let [cw, ch] = content;
        self.fill_padding(out);
        if image.width() == 0 || image.height() == 0 {
            return transform;
        }
        let src = [image.width() as usize, image.height() as usize];
        let filter = self.spec.filter;
        if !self
            .yuv
            .as_ref()
            .is_some_and(|p| p.src == src && p.content == content && p.filter == filter)
        {
            self.yuv = Some(YuvPlan::new(src, content, filter));
        }
        let Some(plan) = self.yuv.as_ref() else {
            return transform;
        };
        let [in_w, in_h] = self.input_size_px;
        let affine: [(f32, f32, f32); 3] =
            std::array::from_fn(|p| (self.spec.scale, self.spec.mean[p], self.spec.std[p]));
        let planes = self.planes();
        // Band by band: each plane's rows of the band, then their conversion, while the band
        // is still in cache.
        for band in (0..ch).step_by(YUV_BAND_ROWS) {
            let rows = YUV_BAND_ROWS.min(ch - band);
            for (k, ((values, bufs), plane)) in self
                .yuv_values
                .iter_mut()
                .zip(&mut self.plane_buffers)
                .zip([image.y(), image.u(), image.v()])
                .enumerate()
            {
                values.resize(cw * rows, 0.0);
                let p = if k == 0 { &plan.luma } else { &plan.chroma };
                crate::area::resize_plane(p, plane, bufs, band, values);
            }
            write_yuv_as_rgb(
                &self.yuv_values,
                [cw, rows],
                planes,
                affine,
                out,
                ([in_w, in_h], [offset[0], offset[1] + band]),
            );
        }
        transform
    }

    /// Fills `out` (length [`Preprocessor::tensor_len`], planar `[3, H, W]`) from `image` and
    /// returns the mapping back to original pixels. `image` must be non-empty (the detector
    /// checks).
    pub fn run(&mut self, image: &RgbImage, out: &mut [f32]) -> InputTransform {
        let (src_w, src_h) = (image.width() as usize, image.height() as usize);
        let [in_w, in_h] = self.input_size_px;
        let (content, offset, transform) = self.layout(image.width(), image.height());
        let plane_len = in_w * in_h;
        let planes = self.planes();
        self.fill_padding(out);
        if src_w == 0 || src_h == 0 || out.len() < self.tensor_len() {
            return transform;
        }
        let [cw, ch] = content;
        let src = image.as_raw();
        if [src_w, src_h] == content {
            // Already at the model's size: no resampling, only the lookup into the planes.
            for (p, &c) in planes.iter().enumerate() {
                let lut = &self.lut[p];
                for y in 0..ch {
                    let base = p * plane_len + (y + offset[1]) * in_w + offset[0];
                    let dst = &mut out[base..base + cw];
                    let row = &src[y * src_w * 3..(y + 1) * src_w * 3];
                    for (slot, px) in dst.iter_mut().zip(row.chunks_exact(3)) {
                        *slot = lut[usize::from(px[c])];
                    }
                }
            }
            return transform;
        }
        self.ensure_plan([src_w, src_h], content);
        let Some(plan) = self.plan.as_ref() else {
            return transform;
        };
        if let Some(linear) = plan.linear.as_ref() {
            let mut target = Target {
                out,
                input_size: [in_w, in_h],
                offset,
                planes,
                affine: std::array::from_fn(|p| {
                    (self.spec.scale, self.spec.mean[p], self.spec.std[p])
                }),
            };
            let simd = self.area_buffers.kernel != AreaKernel::Portable;
            crate::linear::resize(linear, src, &mut target, simd);
            return transform;
        }
        if plan.two_tap {
            let stride = src_w * 3;
            for oy in 0..ch {
                let (fy, wy) = plan.y.taps(oy);
                let base = (oy + offset[1]) * in_w + offset[0];
                for ox in 0..cw {
                    let (fx, wx) = plan.x.taps(ox);
                    let mut acc = [0.0f32; 3];
                    for (ky, &wyk) in wy.iter().enumerate() {
                        let row = (fy + ky) * stride;
                        for (kx, &wxk) in wx.iter().enumerate() {
                            let w = wyk * wxk;
                            let px = &src[row + (fx + kx) * 3..row + (fx + kx) * 3 + 3];
                            acc[0] += w * f32::from(px[0]);
                            acc[1] += w * f32::from(px[1]);
                            acc[2] += w * f32::from(px[2]);
                        }
                    }
                    for (p, &c) in planes.iter().enumerate() {
                        out[p * plane_len + base + ox] =
                            self.lut[p][(acc[c] + 0.5).clamp(0.0, 255.0) as usize];
                    }
                }
            }
            return transform;
        }
        if let Some(area) = plan.area.as_ref() {
            let mut affine = [(0.0, 0.0, 1.0); 3];
            for (p, slot) in affine.iter_mut().enumerate() {
                *slot = (self.spec.scale, self.spec.mean[p], self.spec.std[p]);
            }
            let mut target = Target {
                out,
                input_size: [in_w, in_h],
                offset,
                planes,
                affine,
            };
            crate::area::resize(area, src, &mut self.area_buffers, &mut target);
            return transform;
        }
        // Per output row: the vertical pass over whole source rows (contiguous, vectorisable),
        // then the horizontal pass, rounding to 8 bits, then the per-plane lookup.
        self.row.resize(src_w * 3, 0.0);
        self.horizontal.resize(cw * 3, 0.0);
        for oy in 0..ch {
            self.row.fill(0.0);
            let (first, w) = plan.y.taps(oy);
            for (k, &wk) in w.iter().enumerate() {
                let src_row = &src[(first + k) * src_w * 3..(first + k + 1) * src_w * 3];
                for (acc, &v) in self.row.iter_mut().zip(src_row) {
                    *acc += wk * f32::from(v);
                }
            }
            for ox in 0..cw {
                let (first, w) = plan.x.taps(ox);
                let px = &self.row[first * 3..(first + w.len()) * 3];
                let mut acc = [0.0f32; 3];
                for (wk, p) in w.iter().zip(px.chunks_exact(3)) {
                    acc[0] += wk * p[0];
                    acc[1] += wk * p[1];
                    acc[2] += wk * p[2];
                }
                self.horizontal[ox * 3..ox * 3 + 3].copy_from_slice(&acc);
            }
            let base = (oy + offset[1]) * in_w + offset[0];
            for (p, &c) in planes.iter().enumerate() {
                let lut = &self.lut[p];
                let dst = &mut out[p * plane_len + base..p * plane_len + base + cw];
                for (slot, v) in dst.iter_mut().zip(self.horizontal.chunks_exact(3)) {
                    // Round half up (OpenCV's fixed-point rounding); `f32::round` would be a
                    // libm call per value on baseline x86-64.
                    *slot = lut[(v[c] + 0.5).clamp(0.0, 255.0) as usize];
                }
            }
        }
        transform
    }

    fn ensure_plan(&mut self, src: [usize; 2], dst: [usize; 2]) {
        let filter = self.spec.filter;
        if self
            .plan
            .as_ref()
            .is_some_and(|p| p.src == src && p.dst == dst && p.filter == filter)
        {
            return;
        }
        let (x, y) = AxisWeights::for_filter(filter, src, dst);
        let max_taps = |a: &AxisWeights| {
            a.offsets
                .iter()
                .scan(0, |prev, &o| {
                    let n = o - *prev;
                    *prev = o;
                    Some(n)
                })
                .max()
                .unwrap_or(0)
        };
        let two_tap = max_taps(&x) <= 2 && max_taps(&y) <= 2;
        let x_taps: Vec<_> = (0..dst[0]).map(|i| x.taps(i)).collect();
        let y_taps: Vec<_> = (0..dst[1]).map(|i| y.taps(i)).collect();
        let (area, linear) = if two_tap {
            (None, LinearPlan::new(src, dst, &x_taps, &y_taps))
        } else {
            (AreaPlan::new(src, dst, &x_taps, &y_taps), None)
        };
        self.plan = Some(Plan {
            src,
            dst,
            filter,
            x,
            y,
            two_tap,
            area,
            linear,
        });
    }
}

/// The resized Y, U and V planes (`content` each, rounded values) converted to RGB, rounded,
/// scaled (`(v * scale - mean) / std` per output plane, the same operations as the lookup
/// tables of [`Preprocessor::run`]) and written into the planes at `offset`, one row of all
/// three channels at a time.
fn write_yuv_as_rgb(
    yuv: &[Vec<f32>; 3],
    [cw, ch]: [usize; 2],
    planes: [usize; 3],
    affine: [(f32, f32, f32); 3],
    out: &mut [f32],
    ([in_w, in_h], offset): ([usize; 2], [usize; 2]),
) {
    let plane_len = in_w * in_h;
    // The output plane of each channel (`planes` is a permutation: RGB or BGR).
    let Some(plane_of) = [0, 1, 2]
        .map(|c| planes.iter().position(|&p| p == c))
        .into_iter()
        .collect::<Option<Vec<usize>>>()
    else {
        return;
    };
    let channel_affine = [0, 1, 2].map(|c| affine[plane_of[c]]);
    // `x - 0` and `x / 1` are exact, so skipping them gives the same bits.
    let plain = affine.iter().all(|&(_, m, s)| m == 0.0 && s == 1.0);
    #[cfg(target_arch = "x86_64")]
    let avx512 = std::arch::is_x86_feature_detected!("avx512f");
    for oy in 0..ch {
        let row = |k: usize| yuv[k].get(oy * cw..(oy + 1) * cw).unwrap_or(&[]);
        let rows = [row(0), row(1), row(2)];
        if rows.iter().any(|r| r.len() < cw) {
            return;
        }
        let base = (oy + offset[1]) * in_w + offset[0];
        let Ok(planes_out) = out.get_disjoint_mut(
            [0, 1, 2].map(|p: usize| p * plane_len + base..p * plane_len + base + cw),
        ) else {
            return;
        };
        let mut planes_out = planes_out.map(Some);
        let (Some(r), Some(g), Some(b)) = (
            planes_out[plane_of[0]].take(),
            planes_out[plane_of[1]].take(),
            planes_out[plane_of[2]].take(),
        ) else {
            return;
        };
        let dst = [r, g, b];
        #[cfg(target_arch = "x86_64")]
        if avx512 {
            // SAFETY: the CPU has AVX-512 F (checked above); the function touches memory
            // through its slices only.
            #[expect(
                unsafe_code,
                reason = "a SIMD kernel whose CPU features were detected at run time (SAFETY above)"
            )]
            unsafe {
                if plain {
                    convert_row_avx512::<true>(rows, channel_affine, dst);
                } else {
                    convert_row_avx512::<false>(rows, channel_affine, dst);
                }
            }
            continue;
        }
        if plain {
            convert_row::<true>(rows, channel_affine, dst);
        } else {
            convert_row::<false>(rows, channel_affine, dst);
        }
    }
}

/// One row of [`write_yuv_as_rgb`], all three channels (`dst` and `affine` in R, G, B
/// order): `crate::yuv::rgb_from_yuv` and `crate::yuv::level` with the same operations in the
/// same order (`x * 1 - 0` skipped with `PLAIN`), in plain scalar code that the compiler
/// vectorises (four lanes with SSE2, sixteen in [`convert_row_avx512`]). The luma term and
/// the centred chroma are computed once for the three channels.
#[inline(always)]
fn convert_row<const PLAIN: bool>(
    [y, u, v]: [&[f32]; 3],
    affine: [(f32, f32, f32); 3],
    [r, g, b]: [&mut [f32]; 3],
) {
    let n = y
        .len()
        .min(u.len())
        .min(v.len())
        .min(r.len())
        .min(g.len())
        .min(b.len());
    let (y, u, v) = (&y[..n], &u[..n], &v[..n]);
    let (r, g, b) = (&mut r[..n], &mut g[..n], &mut b[..n]);
    // The value of `level` (adding 2^23 also makes -0.0 0.0).
    let out = |c: f32, (scale, mean, std): (f32, f32, f32)| {
        let level = crate::yuv::nearest_level(c);
        let value = level * scale;
        if PLAIN { value } else { (value - mean) / std }
    };
    for i in 0..n {
        let luma = (y[i] - 16.0) * Y_MUL;
        let (du, dv) = (u[i] - 128.0, v[i] - 128.0);
        r[i] = out(luma + RV_MUL * dv, affine[0]);
        g[i] = out(luma + GU_MUL * du + GV_MUL * dv, affine[1]);
        b[i] = out(luma + BU_MUL * du, affine[2]);
    }
}

/// [`convert_row`] compiled for AVX-512.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn convert_row_avx512<const PLAIN: bool>(
    rows: [&[f32]; 3],
    affine: [(f32, f32, f32); 3],
    dst: [&mut [f32]; 3],
) {
    convert_row::<PLAIN>(rows, affine, dst);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The row conversion, portable and (where the CPU has it) AVX-512, gives the bits of
    /// `yuv::rgb_from_yuv` and `yuv::level` for every luma level and a grid of chroma levels,
    /// through every channel, with and without a mean and deviation.
    #[test]
    fn row_conversion_gives_the_scalar_bits() {
        let mut y = Vec::new();
        let (mut u, mut v) = (Vec::new(), Vec::new());
        for yy in 0..256u16 {
            for uu in (0..256u16).step_by(3) {
                for vv in (0..256u16).step_by(3) {
                    y.push(f32::from(yy));
                    u.push(f32::from(uu));
                    v.push(f32::from(vv));
                }
            }
        }
        #[cfg(target_arch = "x86_64")]
        let avx512 = std::arch::is_x86_feature_detected!("avx512f");
        #[cfg(not(target_arch = "x86_64"))]
        let avx512 = false;
        if !avx512 {
            eprintln!("no AVX-512: checking the portable conversion only");
        }
        for affine in [
            [(1.0 / 255.0, 0.0, 1.0); 3],
            [
                (1.0 / 255.0, 0.485, 0.229),
                (1.0 / 255.0, 0.456, 0.224),
                (1.0 / 255.0, 0.406, 0.225),
            ],
        ] {
            let plain = affine.iter().all(|&(_, m, s)| m == 0.0 && s == 1.0);
            let rows = [&y[..], &u[..], &v[..]];
            let mut portable = [(); 3].map(|()| vec![f32::NAN; y.len()]);
            let mut fast = portable.clone();
            {
                let [r, g, b] = &mut portable;
                let dst = [&mut r[..], &mut g[..], &mut b[..]];
                if plain {
                    convert_row::<true>(rows, affine, dst);
                } else {
                    convert_row::<false>(rows, affine, dst);
                }
            }
            #[cfg(target_arch = "x86_64")]
            if avx512 {
                let [r, g, b] = &mut fast;
                let dst = [&mut r[..], &mut g[..], &mut b[..]];
                // SAFETY: AVX-512 F checked above.
                #[expect(
                    unsafe_code,
                    reason = "a SIMD kernel whose CPU features were detected at run time (SAFETY above)"
                )]
                unsafe {
                    if plain {
                        convert_row_avx512::<true>(rows, affine, dst);
                    } else {
                        convert_row_avx512::<false>(rows, affine, dst);
                    }
                }
            }
            for (name, got) in [("portable", &portable), ("AVX-512", &fast)] {
                if name == "AVX-512" && !avx512 {
                    continue;
                }
                for (c, &(scale, mean, std)) in affine.iter().enumerate() {
                    let bad = (0..y.len())
                        .filter(|&i| {
                            let level = crate::yuv::rgb_from_yuv(y[i], u[i], v[i])
                                .map(crate::yuv::level)[c];
                            let want = (f32::from(level) * scale - mean) / std;
                            got[c][i].to_bits() != want.to_bits()
                        })
                        .count();
                    assert_eq!(bad, 0, "{name}, channel {c}, {affine:?}");
                }
            }
        }
    }

    fn sums(a: &AxisWeights) -> Vec<f32> {
        (0..a.len()).map(|i| a.taps(i).1.iter().sum()).collect()
    }

    #[test]
    fn weights_are_partitions_of_unity() {
        for (s, d) in [
            (500, 352),
            (1920, 352),
            (335, 352),
            (7, 3),
            (3, 7),
            (1080, 640),
        ] {
            let mut all = vec![
                AxisWeights::two_tap(s, d, false),
                AxisWeights::two_tap(s, d, true),
            ];
            if d <= s {
                all.push(AxisWeights::area(s, d));
            }
            for a in all {
                assert_eq!(a.len(), d);
                for (i, sum) in sums(&a).into_iter().enumerate() {
                    assert!((sum - 1.0).abs() < 1e-3, "{s}->{d} output {i}: {sum}");
                }
                for i in 0..a.len() {
                    let (first, w) = a.taps(i);
                    assert!(first + w.len() <= s);
                }
            }
        }
    }

    /// The portable plane filter's fixed-length loops (windows of one width padded with zero
    /// weights, all vertical taps in one pass, four outputs per block) give the bits of adding
    /// one product at a time onto zero, per tap and per output: area and two-tap weights,
    /// shrinking and enlarged, and more taps than the fixed-length loops take. Where the sizes
    /// have integer weights (1920x1080 and 960x540 to 352x352), the integer path instead: the
    /// exact integer sum times `1 / (Sx * Sy)`, rounded, which is also what the AVX-512 kernel
    /// gives (checked bit for bit where the CPU has it).
    #[test]
    fn portable_plane_filter_gives_the_per_tap_sums_bits() {
        let mut exact_cases = 0;
        for (src, dst, filter) in [
            (
                [1920usize, 1080usize],
                [352usize, 352usize],
                ResizeFilter::Area,
            ),
            ([960, 540], [352, 352], ResizeFilter::Area),
            ([1003, 757], [416, 234], ResizeFilter::Area),
            ([200, 150], [352, 352], ResizeFilter::Area),
            ([640, 480], [352, 352], ResizeFilter::Bilinear),
            ([4000, 300], [150, 100], ResizeFilter::Area),
            ([97, 35], [13, 7], ResizeFilter::Area),
        ] {
            let (x, y) = AxisWeights::for_filter(filter, src, dst);
            let x_taps: Vec<_> = (0..dst[0]).map(|i| x.taps(i)).collect();
            let y_taps: Vec<_> = (0..dst[1]).map(|i| y.taps(i)).collect();
            let plan = PlanePlan::new(src, &x_taps, &y_taps);
            let plane: Vec<u8> = (0..src[0] * src[1])
                .map(|i| u8::try_from((i * 7 + (i / src[0]) * 13 + (i * i) % 11) % 256).unwrap())
                .collect();
            // The baseline build and (where the CPU has it) the same filter compiled for AVX2.
            let mut outputs = Vec::new();
            for kernel in [AreaKernel::Portable, AreaKernel::Avx2] {
                let mut bufs = AreaBuffers::default();
                bufs.kernel = kernel;
                let mut got = vec![f32::NAN; dst[0] * dst[1]];
                crate::area::resize_plane(&plan, &plane, &mut bufs, 0, &mut got);
                outputs.push(got);
            }
            let integer = plan.is_exact().then(|| {
                let (sx, wx) = crate::area::exact_weights(src[0], &x_taps, i32::MAX).unwrap();
                let (sy, wy) = crate::area::exact_weights(src[1], &y_taps, i32::MAX).unwrap();
                (1.0 / (sx * sy) as f32, wx, wy)
            });
            let mut row = vec![0.0f32; src[0]];
            let mut differ = [0, 0];
            for (oy, &(first, wy)) in y_taps.iter().enumerate() {
                row.fill(0.0);
                for (k, &w) in wy.iter().enumerate() {
                    for (acc, &v) in row.iter_mut().zip(&plane[(first + k) * src[0]..]) {
                        *acc += w * f32::from(v);
                    }
                }
                for (ox, &(fx, wx)) in x_taps.iter().enumerate() {
                    let want = if let Some((scale, iwx, iwy)) = &integer {
                        let mut sum = 0i64;
                        for (ky, &a) in iwy[oy].iter().enumerate() {
                            for (kx, &b) in iwx[ox].iter().enumerate() {
                                let v = plane[(first + ky) * src[0] + fx + kx];
                                sum += i64::from(a) * i64::from(b) * i64::from(v);
                            }
                        }
                        (sum as f32 * scale).round_ties_even().clamp(0.0, 255.0)
                    } else {
                        let sum: f32 = row[fx..fx + wx.len()]
                            .iter()
                            .zip(wx)
                            .map(|(v, w)| v * w)
                            .sum();
                        sum.round_ties_even().clamp(0.0, 255.0)
                    };
                    for (d, got) in differ.iter_mut().zip(&outputs) {
                        if got[oy * dst[0] + ox].to_bits() != want.to_bits() {
                            *d += 1;
                        }
                    }
                }
            }
            assert_eq!(
                differ,
                [0, 0],
                "{src:?} -> {dst:?} {filter:?}: baseline, AVX2"
            );
            #[cfg(target_arch = "x86_64")]
            if integer.is_some() && crate::area::avx512_available() {
                let mut bufs = AreaBuffers::default();
                let mut avx512 = vec![f32::NAN; dst[0] * dst[1]];
                crate::area::resize_plane(&plan, &plane, &mut bufs, 0, &mut avx512);
                assert!(
                    avx512
                        .iter()
                        .zip(&outputs[0])
                        .all(|(a, b)| a.to_bits() == b.to_bits()),
                    "{src:?} -> {dst:?}: AVX-512"
                );
            }
            exact_cases += usize::from(integer.is_some());
        }
        assert_eq!(exact_cases, 3, "cases on the integer path");
    }

    #[test]
    fn area_of_integer_factor_is_the_block_mean() {
        let a = AxisWeights::area(6, 3);
        for i in 0..3 {
            let (first, w) = a.taps(i);
            assert_eq!(first, 2 * i);
            assert_eq!(w, &[0.5, 0.5]);
        }
    }

    #[test]
    fn letterbox_pads_and_maps_back() {
        let spec = InputSpec::ultralytics();
        let mut p = Preprocessor::new(&spec, [64, 64]);
        let img = RgbImage::from_pixel(128, 64, image::Rgb([255, 0, 0]));
        let mut out = vec![0.0; p.tensor_len()];
        let t = p.run(&img, &mut out);
        assert!((t.scale_x - 0.5).abs() < 1e-12);
        assert!((t.pad_y_px - 16.0).abs() < 1e-12);
        // Top rows are padding (114/255 in every plane), the middle is pure red in RGB order.
        assert!((out[0] - 114.0 / 255.0).abs() < 1e-6);
        assert!((out[32 * 64 + 10] - 1.0).abs() < 1e-6);
        assert!(out[64 * 64 + 32 * 64 + 10].abs() < 1e-6);
        let [x, y] = t.to_original(32.0, 32.0);
        assert!((x - 64.0).abs() < 1e-9 && (y - 32.0).abs() < 1e-9);
    }

    #[test]
    fn same_size_is_a_plain_lookup() {
        let img = RgbImage::from_fn(5, 4, |x, y| image::Rgb([(x * 50) as u8, (y * 60) as u8, 9]));
        for spec in [InputSpec::fastestdet(), InputSpec::ultralytics()] {
            let mut p = Preprocessor::new(&spec, [5, 4]);
            let mut out = vec![0.0; p.tensor_len()];
            p.run(&img, &mut out);
            // Same size: every value is its pixel's channel, scaled.
            for y in 0..4u32 {
                for x in 0..5u32 {
                    let px = img.get_pixel(x, y);
                    let (first, last) = match spec.colour {
                        ColourOrder::Rgb => (px[0], px[2]),
                        ColourOrder::Bgr => (px[2], px[0]),
                    };
                    let i = (y * 5 + x) as usize;
                    assert!((out[i] - f32::from(first) / 255.0).abs() < 1e-6);
                    assert!((out[2 * 20 + i] - f32::from(last) / 255.0).abs() < 1e-6);
                }
            }
        }
    }

    #[test]
    fn two_tap_gather_equals_the_row_filter() {
        let img = RgbImage::from_fn(97, 61, |x, y| {
            image::Rgb([(x * 7 + y * 3) as u8, (x * y) as u8, ((x ^ y) * 4) as u8])
        });
        for spec in [InputSpec::fastestdet(), InputSpec::ultralytics()] {
            // 97x61 -> 40x80: one axis enlarged, so both filters are two-tap.
            let mut p = Preprocessor::new(&spec, [40, 80]);
            let mut linear = vec![0.0; p.tensor_len()];
            p.run(&img, &mut linear);
            assert!(
                p.plan
                    .as_ref()
                    .is_some_and(|pl| pl.two_tap && pl.linear.is_some())
            );
            // The float gather (sources under two pixels wide), then the row filter.
            let mut outputs = Vec::new();
            for two_tap in [true, false] {
                if let Some(plan) = p.plan.as_mut() {
                    plan.linear = None;
                    plan.two_tap = two_tap;
                }
                let mut out = vec![0.0; p.tensor_len()];
                p.run(&img, &mut out);
                outputs.push(out);
            }
            for other in &outputs {
                for (a, b) in linear.iter().zip(other) {
                    assert!((a - b).abs() <= 1.0 / 255.0 + 1e-6, "{a} vs {b}");
                }
            }
        }
    }

    /// A synthetic frame with edges, gradients and texture on every channel.
    fn kernel_frame(w: u32, h: u32) -> RgbImage {
        RgbImage::from_fn(w, h, |x, y| {
            let v = |a: u32, b: u32| ((x * a + y * b + (x * y) / 7) % 256) as u8;
            image::Rgb([v(3, 1), v(1, 5), ((x / 9) ^ (y / 5)).wrapping_mul(37) as u8])
        })
    }

    /// Frame sizes, input specs and model sizes that exercise the area kernels' edge cases.
    fn kernel_cases() -> Vec<(u32, u32, InputSpec, [usize; 2])> {
        let letterbox = InputSpec {
            filter: ResizeFilter::Area,
            ..InputSpec::ultralytics()
        };
        vec![
            (1920, 1080, InputSpec::fastestdet(), [352, 352]),
            (1920, 1080, letterbox.clone(), [640, 640]),
            (1003, 757, InputSpec::fastestdet(), [101, 67]),
            (1003, 757, letterbox.clone(), [333, 333]),
            (997, 611, InputSpec::fastestdet(), [70, 41]),
            (9, 7, InputSpec::fastestdet(), [3, 2]),
            (640, 480, InputSpec::fastestdet(), [44, 33]),
            // Shrinks under 2x: weights of 2^15 and more, the signed multiply's correction.
            (640, 480, InputSpec::fastestdet(), [352, 352]),
            (500, 400, letterbox, [333, 333]),
            (401, 203, InputSpec::fastestdet(), [397, 202]),
        ]
    }

    /// The area average of every output value in f64 from the plan's weights, in grey levels,
    /// per plane (the model's colour order), for a stretched (not letterboxed) input.
    fn exact_area(p: &Preprocessor, img: &RgbImage) -> Vec<f64> {
        let plan = p.plan.as_ref().expect("planned");
        let [w, h] = plan.dst;
        let planes = match p.spec.colour {
            ColourOrder::Rgb => [0usize, 1, 2],
            ColourOrder::Bgr => [2, 1, 0],
        };
        let src = img.as_raw();
        let stride = img.width() as usize * 3;
        let mut out = vec![0.0; 3 * w * h];
        for oy in 0..h {
            let (fy, wy) = plan.y.taps(oy);
            for ox in 0..w {
                let (fx, wx) = plan.x.taps(ox);
                for (pl, &c) in planes.iter().enumerate() {
                    let mut acc = 0.0f64;
                    for (ky, &a) in wy.iter().enumerate() {
                        for (kx, &b) in wx.iter().enumerate() {
                            let v = src[(fy + ky) * stride + (fx + kx) * 3 + c];
                            acc += f64::from(a) * f64::from(b) * f64::from(v);
                        }
                    }
                    out[pl * w * h + oy * w + ox] = acc;
                }
            }
        }
        out
    }

    /// The default kernel (AVX-512 where the CPU has it: horizontal first, exact integer sums,
    /// f32 vertical sums, ties to even) and the 16-bit fixed-point one against the exact area
    /// average (f64), over the stretched cases of [`kernel_cases`]: both round it to one of
    /// its two nearest grey levels, the AVX-512 kernel to the nearest one for all but 0.1 % of
    /// the values (its Q16 weights are off by up to 2^-17 each, so values within a few
    /// thousandths of a level of a half go either way; measured 0.015 % at 1080p against the
    /// 16-bit kernel's 0.51 %) and never less often than the 16-bit one. Without AVX-512 the default is the
    /// AVX2 kernel, which must then give its bits.
    #[test]
    fn avx512_kernel_is_closest_to_the_exact_area_average() {
        #[cfg(target_arch = "x86_64")]
        let avx512 = crate::area::avx512_available();
        #[cfg(not(target_arch = "x86_64"))]
        let avx512 = false;
        if !avx512 {
            eprintln!("no AVX-512 (F, BW, VBMI, VNNI) on this CPU: checking the AVX2 fallback");
        }
        let run = |p: &mut Preprocessor, img: &RgbImage, kernel: AreaKernel| {
            p.set_area_kernel(kernel);
            let mut out = vec![f32::NAN; p.tensor_len()];
            p.run(img, &mut out);
            out
        };
        let mut exact_cases = 0;
        for (w, h, spec, size) in kernel_cases() {
            let img = kernel_frame(w, h);
            let mut p = Preprocessor::new(&spec, size);
            let auto = run(&mut p, &img, AreaKernel::Auto);
            let fixed = run(&mut p, &img, AreaKernel::Avx2);
            assert!(
                p.plan.as_ref().is_some_and(|pl| pl.area.is_some()),
                "{w}x{h}"
            );
            if !avx512 {
                assert!(
                    auto.iter()
                        .zip(&fixed)
                        .all(|(a, b)| a.to_bits() == b.to_bits())
                );
                continue;
            }
            if spec.resize != ResizeMode::Stretch {
                continue;
            }
            let exact = exact_area(&p, &img);
            // Values not rounded to the nearest level (more than half a level off).
            let off = |out: &[f32]| {
                let mut n = 0usize;
                for (a, e) in out.iter().zip(&exact) {
                    let d = (f64::from(*a) * 255.0 - e).abs();
                    assert!(d < 1.0, "{w}x{h} -> {size:?}: {} vs exact {e}", a * 255.0);
                    n += usize::from(d > 0.5 + 1e-4);
                }
                n
            };
            let (n_auto, n_fixed) = (off(&auto), off(&fixed));
            println!(
                "{w}x{h} -> {size:?}: {n_auto} (AVX-512) and {n_fixed} (16-bit) of {} values \
                 not at the nearest level",
                exact.len()
            );
            assert!(n_auto * 1000 < exact.len(), "{w}x{h} -> {size:?}: {n_auto}");
            // Integer weights (sizes with a large common divisor, as 1920x1080 to 352x352):
            // every value is a nearest level of the exact average.
            #[cfg(target_arch = "x86_64")]
            if p.plan
                .as_ref()
                .and_then(|pl| pl.area.as_ref())
                .is_some_and(crate::area::avx512_exact)
            {
                exact_cases += 1;
                assert_eq!(n_auto, 0, "{w}x{h} -> {size:?}");
            }
            assert!(
                n_auto <= n_fixed,
                "{w}x{h} -> {size:?}: {n_auto} > {n_fixed}"
            );
        }
        // 1920x1080 and 640x480 to 352x352 have integer weights, the others not.
        assert!(
            !avx512 || exact_cases >= 2,
            "{exact_cases} cases with integer weights"
        );
    }

    /// The AVX2 area kernel gives the same bits as the portable one: frame sizes whose rows are
    /// and are not multiples of 32 bytes, rows shorter than one vector, output widths and heights
    /// that are not multiples of 16, letterboxing, both colour orders, from 2 to 15 taps per
    /// cell, and shrinks under 2x (weights of one half and more).
    #[test]
    fn area_kernels_give_the_same_bits() {
        #[cfg(target_arch = "x86_64")]
        assert!(
            crate::area::avx2_available() || std::env::var_os("TRAJX_NO_AVX2_OK").is_some(),
            "this x86-64 CPU has no AVX2: the comparison would only run the portable path \
             (set TRAJX_NO_AVX2_OK=1 to accept that)"
        );
        for (w, h, spec, size) in kernel_cases() {
            let img = kernel_frame(w, h);
            let mut p = Preprocessor::new(&spec, size);
            p.set_area_kernel(AreaKernel::Avx2);
            let mut auto = vec![0.0; p.tensor_len()];
            p.run(&img, &mut auto);
            assert!(
                p.plan.as_ref().is_some_and(|pl| pl.area.is_some()),
                "{w}x{h}"
            );
            p.set_area_kernel(AreaKernel::Portable);
            let mut portable = vec![f32::NAN; p.tensor_len()];
            p.run(&img, &mut portable);
            let differ = auto
                .iter()
                .zip(&portable)
                .filter(|(a, b)| a.to_bits() != b.to_bits())
                .count();
            assert_eq!(differ, 0, "{w}x{h} -> {size:?}: {differ} values differ");
        }
    }

    /// The fixed-point area filter against the float row filter (exact coverage weights in f32):
    /// at most one grey level apart, for under 2 % of the values (shrink factors 2.2-17), over sizes with row lengths that are not multiples
    /// of 16 bytes, output widths that are not multiples of 8, a block of fewer than 8 rows,
    /// letterboxing and both colour orders.
    #[test]
    fn fixed_point_area_matches_the_float_filter() {
        let img = RgbImage::from_fn(1003, 757, |x, y| {
            let v = |a: u32, b: u32| ((x * a + y * b + (x * y) / 7) % 256) as u8;
            image::Rgb([v(3, 1), v(1, 5), ((x / 9) ^ (y / 5)) as u8])
        });
        let spec_letterbox = InputSpec {
            filter: ResizeFilter::Area,
            ..InputSpec::ultralytics()
        };
        for (spec, size) in [
            (InputSpec::fastestdet(), [352, 352]),
            (InputSpec::fastestdet(), [101, 67]),
            (InputSpec::fastestdet(), [70, 52]),
            (spec_letterbox.clone(), [320, 320]),
            (spec_letterbox, [97, 131]),
        ] {
            let mut p = Preprocessor::new(&spec, size);
            let mut fixed = vec![0.0; p.tensor_len()];
            p.run(&img, &mut fixed);
            assert!(
                p.plan.as_ref().is_some_and(|pl| pl.area.is_some()),
                "{size:?} takes the fixed-point path"
            );
            if let Some(plan) = p.plan.as_mut() {
                plan.area = None;
            }
            let mut float = vec![0.0; p.tensor_len()];
            p.run(&img, &mut float);
            let mut differ = 0usize;
            for (a, b) in fixed.iter().zip(&float) {
                let d = (a - b).abs() * 255.0;
                assert!(d < 1.0 + 1e-3, "{size:?}: {a} vs {b}");
                differ += usize::from(d > 0.5);
            }
            println!("{size:?}: {differ} of {} values differ by one", fixed.len());
            assert!(
                differ * 50 < fixed.len(),
                "{size:?}: {differ} of {} values differ",
                fixed.len()
            );
        }
        // Shrinking by more than the fixed-point tables hold (17 taps): the float filter.
        let mut p = Preprocessor::new(&InputSpec::fastestdet(), [58, 40]);
        let mut out = vec![0.0; p.tensor_len()];
        p.run(&img, &mut out);
        assert!(
            p.plan
                .as_ref()
                .is_some_and(|pl| !pl.two_tap && pl.area.is_none())
        );
    }

    #[test]
    fn bgr_swaps_planes() {
        let mut p = Preprocessor::new(&InputSpec::fastestdet(), [4, 4]);
        let img = RgbImage::from_pixel(8, 8, image::Rgb([255, 0, 51]));
        let mut out = vec![0.0; p.tensor_len()];
        p.run(&img, &mut out);
        assert!((out[0] - 0.2).abs() < 1e-6, "blue plane first");
        assert!((out[32] - 1.0).abs() < 1e-6, "red plane last");
    }
}
