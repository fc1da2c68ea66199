//! Undistortion of input frames before detection (paper III-B: undistort, then detect).
//!
//! The remap table is `trajx-geometry`'s [`RemapTable`] (bilinear, 14-bit fixed-point weights,
//! on plain interleaved byte buffers), built from the camera's [`CameraModel`] with
//! [`CameraModel::undistort_remap`]: each output pixel is the ideal-pinhole pixel with the same
//! intrinsics and image size, sampled from the recorded frame at its distorted position; output
//! pixels whose source lies outside the frame are black. [`Undistorting`] applies it to every
//! frame of a source, so the detector's boxes are in undistorted pixels (which is what the
//! homography of the geometry crate expects when it was surveyed on undistorted images).
//!
//! YUV 4:2:0 frames (video) are undistorted plane by plane ([`undistort_yuv420`]): the luma
//! with the camera's table at one byte per pixel, the chroma planes with
//! [`CameraModel::undistort_remap_subsampled`]'s half-resolution table, each chroma sample
//! taken as sited at the centre of its 2x2 block of luma pixels (as [`Yuv420Image::to_rgb`]
//! and [`Yuv420Image::from_rgb`] treat it). The frame stays YUV, so the detector still resizes
//! it before converting it, and no full-size colour conversion is made.

use image::RgbImage;
use trajx_geometry::CameraModel;
pub use trajx_geometry::RemapTable;

use crate::error::SourceError;
use crate::source::{Frame, FrameImage, FrameSource};
use crate::yuv::Yuv420Image;

/// Undistorts one RGB frame with `table`.
///
/// # Errors
/// [`SourceError::Undistort`] when the frame's size differs from the table's source size.
pub fn undistort_image(table: &RemapTable, image: &RgbImage) -> Result<RgbImage, SourceError> {
    let (out_w, out_h) = table.out_size();
    let mut out = vec![0u8; out_w * out_h * 3];
    table
        .remap(image.as_raw(), 3, &mut out)
        .map_err(|e| SourceError::Undistort {
            detail: format!("{}x{} frame: {e}", image.width(), image.height()),
        })?;
    let (w, h) = (
        u32::try_from(out_w).map_err(|_| SourceError::Undistort {
            detail: format!("output width {out_w} too large"),
        })?,
        u32::try_from(out_h).map_err(|_| SourceError::Undistort {
            detail: format!("output height {out_h} too large"),
        })?,
    );
    RgbImage::from_raw(w, h, out).ok_or_else(|| SourceError::Undistort {
        detail: "output buffer size mismatch".into(),
    })
}

/// Undistorts one YUV 4:2:0 frame plane by plane: the luma with `luma` (the camera's table),
/// the chroma planes with `chroma` (its half-resolution table,
/// [`CameraModel::undistort_remap_subsampled`] with `[2, 2]`).
///
/// # Errors
/// [`SourceError::Undistort`] when a plane's size differs from its table's source size, or the
/// tables' output sizes are not a frame and its chroma.
pub fn undistort_yuv420(
    luma: &RemapTable,
    chroma: &RemapTable,
    image: &Yuv420Image,
) -> Result<Yuv420Image, SourceError> {
    // Formatted only for an error, not for every frame.
    let frame = || format!("{}x{} YUV 4:2:0 frame", image.width(), image.height());
    let remap = |table: &RemapTable, plane: &[u8], name: &str| {
        let (w, h) = table.out_size();
        let mut out = vec![0u8; w * h];
        table
            .remap(plane, 1, &mut out)
            .map(|()| out)
            .map_err(|e| SourceError::Undistort {
                detail: format!("{name} plane of a {}: {e}", frame()),
            })
    };
    let (y, u, v) = (
        remap(luma, image.y(), "Y")?,
        remap(chroma, image.u(), "U")?,
        remap(chroma, image.v(), "V")?,
    );
    let (w, h) = luma.out_size();
    let size = |n: usize| {
        u32::try_from(n).map_err(|_| SourceError::Undistort {
            detail: format!("output size {n} too large"),
        })
    };
    Yuv420Image::new(size(w)?, size(h)?, y, u, v).map_err(|e| SourceError::Undistort {
        detail: format!("{}: the tables do not fit together: {e}", frame()),
    })
}

/// A source whose frames are undistorted with a remap table (or passed through untouched when
/// the camera has no distortion).
#[derive(Debug)]
pub struct Undistorting<S> {
    inner: S,
    table: Option<RemapTable>,
    /// The half-resolution table of YUV 4:2:0 chroma planes; without it, YUV frames are
    /// converted to RGB and undistorted as RGB.
    chroma: Option<RemapTable>,
}

impl<S: FrameSource> Undistorting<S> {
    /// Undistorts the frames of `inner` with `table`. YUV frames are converted to RGB first
    /// (there is no chroma table: [`Undistorting::for_camera`] builds one).
    pub fn new(inner: S, table: RemapTable) -> Self {
        Self {
            inner,
            table: Some(table),
            chroma: None,
        }
    }

    /// Undistorts the frames of `inner` for `camera`, YUV 4:2:0 frames plane by plane; a camera
    /// whose distortion coefficients are all zero gets no table, and its frames pass through
    /// without a copy.
    pub fn for_camera(inner: S, camera: &CameraModel) -> Self {
        let active = !camera.distortion.is_zero();
        Self {
            inner,
            table: active.then(|| camera.undistort_remap()),
            chroma: active.then(|| camera.undistort_remap_subsampled([2, 2])),
        }
    }

    /// True when frames are remapped.
    #[must_use]
    pub fn is_active(&self) -> bool {
        self.table.is_some()
    }
}

impl<S: FrameSource> FrameSource for Undistorting<S> {
    fn next_frame(&mut self) -> Result<Option<Frame>, SourceError> {
        let Some(frame) = self.inner.next_frame()? else {
            return Ok(None);
        };
        let Some(table) = &self.table else {
            return Ok(Some(frame));
        };
        let image = match (&frame.image, &self.chroma) {
            (FrameImage::Yuv420(yuv), Some(chroma)) => undistort_yuv420(table, chroma, yuv)?.into(),
            // Without a chroma table a YUV frame is converted first.
            (image, _) => undistort_image(table, &image.to_rgb())?.into(),
        };
        Ok(Some(Frame { image, ..frame }))
    }

    fn describe(&self) -> String {
        format!("undistorted {}", self.inner.describe())
    }
}
