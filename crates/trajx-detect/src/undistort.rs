//! Undistortion of input frames before detection (paper III-B: undistort, then detect).
//!
//! The remap table is `trajx-geometry`'s [`RemapTable`] (bilinear, 14-bit fixed-point weights,
//! on plain interleaved byte buffers), built from the camera's [`CameraModel`] with
//! [`CameraModel::undistort_remap`]: each output pixel is the ideal-pinhole pixel with the same
//! intrinsics and image size, sampled from the recorded frame at its distorted position; output
//! pixels whose source lies outside the frame are black. [`Undistorting`] applies it to every
//! frame of a source, so the detector's boxes are in undistorted pixels (which is what the
//! homography of the geometry crate expects when it was surveyed on undistorted images).

use image::RgbImage;
use trajx_geometry::CameraModel;
pub use trajx_geometry::RemapTable;

use crate::error::SourceError;
use crate::source::{Frame, FrameSource};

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

/// A source whose frames are undistorted with a remap table (or passed through untouched when
/// the camera has no distortion).
#[derive(Debug)]
pub struct Undistorting<S> {
    inner: S,
    table: Option<RemapTable>,
}

impl<S: FrameSource> Undistorting<S> {
    /// Undistorts the frames of `inner` with `table`.
    pub fn new(inner: S, table: RemapTable) -> Self {
        Self {
            inner,
            table: Some(table),
        }
    }

    /// Undistorts the frames of `inner` for `camera`; a camera whose distortion coefficients are
    /// all zero gets no table, and its frames pass through without a copy.
    pub fn for_camera(inner: S, camera: &CameraModel) -> Self {
        let table = (!camera.distortion.is_zero()).then(|| camera.undistort_remap());
        Self { inner, table }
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
        // The remap table is per RGB pixel: a YUV frame is converted first.
        let image = undistort_image(table, &frame.image.to_rgb())?.into();
        Ok(Some(Frame { image, ..frame }))
    }

    fn describe(&self) -> String {
        format!("undistorted {}", self.inner.describe())
    }
}
