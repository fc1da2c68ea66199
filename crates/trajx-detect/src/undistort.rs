//! Undistortion of input frames with a remap table (paper III-B: undistort, then detect).
//!
//! A [`RemapTable`] says, for every pixel of the undistorted output, which (sub-pixel) position
//! of the distorted input to sample: the layout of OpenCV's `initUndistortRectifyMap` maps and
//! of the remap table that `trajx-geometry`'s camera model builds. Sampling is bilinear; outputs
//! whose source falls outside the input are black. [`Undistorting`] applies a table to every
//! frame of a source, so the detector's boxes are in undistorted pixels.

use image::RgbImage;

use crate::error::SourceError;
use crate::source::{Frame, FrameSource};

/// Per output pixel, the input position to sample.
#[derive(Debug, Clone, PartialEq)]
pub struct RemapTable {
    /// Output width, pixels.
    pub width_px: u32,
    /// Output height, pixels.
    pub height_px: u32,
    /// Input size `[width, height]` the table was made for, pixels.
    pub input_size_px: [u32; 2],
    /// Row-major input `x` per output pixel (`width * height` values).
    pub map_x: Vec<f32>,
    /// Row-major input `y` per output pixel.
    pub map_y: Vec<f32>,
}

impl RemapTable {
    /// Builds a table from a function giving, for an output pixel centre `(u, v)`, the input
    /// position to sample (for undistortion: the camera model's `distort` of the pixel).
    #[must_use]
    pub fn from_fn(
        width_px: u32,
        height_px: u32,
        input_size_px: [u32; 2],
        mut source_of: impl FnMut(f64, f64) -> [f64; 2],
    ) -> Self {
        let n = width_px as usize * height_px as usize;
        let mut map_x = Vec::with_capacity(n);
        let mut map_y = Vec::with_capacity(n);
        for v in 0..height_px {
            for u in 0..width_px {
                let [x, y] = source_of(f64::from(u), f64::from(v));
                #[allow(clippy::cast_possible_truncation)]
                {
                    map_x.push(x as f32);
                    map_y.push(y as f32);
                }
            }
        }
        Self {
            width_px,
            height_px,
            input_size_px,
            map_x,
            map_y,
        }
    }

    /// Applies the table to `input`.
    ///
    /// # Errors
    /// [`SourceError::Undistort`] when the input size differs from the table's, or the maps do
    /// not have `width * height` entries.
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    pub fn apply(&self, input: &RgbImage) -> Result<RgbImage, SourceError> {
        let [iw, ih] = self.input_size_px;
        if input.width() != iw || input.height() != ih {
            return Err(SourceError::Undistort {
                detail: format!(
                    "frame is {}x{}, the remap table was made for {iw}x{ih}",
                    input.width(),
                    input.height()
                ),
            });
        }
        let n = self.width_px as usize * self.height_px as usize;
        if self.map_x.len() != n || self.map_y.len() != n {
            return Err(SourceError::Undistort {
                detail: format!(
                    "maps have {} / {} entries, need {n}",
                    self.map_x.len(),
                    self.map_y.len()
                ),
            });
        }
        let src = input.as_raw();
        let (iw, ih) = (iw as usize, ih as usize);
        let mut out = vec![0u8; n * 3];
        for (i, (&x, &y)) in self.map_x.iter().zip(&self.map_y).enumerate() {
            if !(x >= 0.0 && y >= 0.0 && x <= (iw - 1) as f32 && y <= (ih - 1) as f32) {
                continue;
            }
            let (x0, y0) = (x.floor() as usize, y.floor() as usize);
            let (x1, y1) = ((x0 + 1).min(iw - 1), (y0 + 1).min(ih - 1));
            let (fx, fy) = (x - x0 as f32, y - y0 as f32);
            for c in 0..3 {
                let p = |xx: usize, yy: usize| f32::from(src[(yy * iw + xx) * 3 + c]);
                let top = p(x0, y0) * (1.0 - fx) + p(x1, y0) * fx;
                let bottom = p(x0, y1) * (1.0 - fx) + p(x1, y1) * fx;
                out[i * 3 + c] = (top * (1.0 - fy) + bottom * fy).round().clamp(0.0, 255.0) as u8;
            }
        }
        RgbImage::from_raw(self.width_px, self.height_px, out).ok_or_else(|| {
            SourceError::Undistort {
                detail: "output buffer size mismatch".into(),
            }
        })
    }
}

/// A source whose frames are undistorted with a [`RemapTable`].
#[derive(Debug)]
pub struct Undistorting<S> {
    inner: S,
    table: RemapTable,
}

impl<S: FrameSource> Undistorting<S> {
    /// Wraps `inner`.
    pub fn new(inner: S, table: RemapTable) -> Self {
        Self { inner, table }
    }
}

impl<S: FrameSource> FrameSource for Undistorting<S> {
    fn next_frame(&mut self) -> Result<Option<Frame>, SourceError> {
        let Some(frame) = self.inner.next_frame()? else {
            return Ok(None);
        };
        let image = self.table.apply(&frame.image)?;
        Ok(Some(Frame { image, ..frame }))
    }

    fn describe(&self) -> String {
        format!("undistorted {}", self.inner.describe())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identity_and_shift() {
        let img = RgbImage::from_fn(8, 6, |x, y| image::Rgb([(x * 30) as u8, (y * 40) as u8, 7]));
        let id = RemapTable::from_fn(8, 6, [8, 6], |u, v| [u, v]);
        assert_eq!(id.apply(&img).unwrap(), img);
        // Sampling half a pixel right averages neighbours; outside the input is black.
        let shift = RemapTable::from_fn(8, 6, [8, 6], |u, v| [u + 0.5, v]);
        let out = shift.apply(&img).unwrap();
        assert_eq!(out.get_pixel(0, 0)[0], 15);
        assert_eq!(out.get_pixel(7, 0), &image::Rgb([0, 0, 0]));
        let wrong = RgbImage::new(4, 4);
        assert!(matches!(
            id.apply(&wrong),
            Err(SourceError::Undistort { .. })
        ));
    }
}
