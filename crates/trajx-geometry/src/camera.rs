//! The camera model: pinhole intrinsics, Brown-Conrady distortion, extrinsics, projection,
//! back-projection onto the road, an image remap table, and calibration files.
//!
//! Conventions:
//! * Pixels `[u, v]`: `u` right, `v` down, the centre of the top-left pixel at `(0, 0)` (OpenCV).
//! * The camera frame is OpenCV's optical frame: `x` right, `y` down, `z` along the optical axis.
//! * Distortion is OpenCV's `plumb_bob` model with coefficients `(k1, k2, p1, p2, k3)` acting on
//!   normalised coordinates `x = X / Z, y = Y / Z`:
//!   `x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)`, and symmetrically for
//!   `y_d` with `p1 (r^2 + 2 y^2) + 2 p2 x y`.
//! * Recorded ("distorted") pixels are `K * distort(x)`; undistorted pixels are `K * x` with the
//!   same `K` unless a remap table is built for a different output camera.
//! * The undistortion (inverse of the distortion) is solved by Newton's method with the
//!   analytic 2x2 Jacobian, stopping when the re-distorted point is within
//!   [`UndistortConfig::tolerance_px`] of the input, or when a Newton step is smaller than that
//!   (quadratic convergence leaves a residual of the order of the step squared): a convergence
//!   check, not a fixed iteration count as in OpenCV's `undistortPoints`. Non-convergence is
//!   an error.
//! * Extrinsics `camera_from_setup` ([`Pose3`]) put the camera in the Setup frame (`x` down the
//!   road, `y` left, `z` up). The road is the plane `z = 0` of the Setup frame: put the Setup
//!   origin on the ground below the mount and the mount height into the extrinsics.

use serde::{Deserialize, Serialize};

use crate::frames::Pose3;
use crate::homography::{Homography, HomographyError};

/// Errors of the camera model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraError {
    /// A parameter or input that must be finite is not.
    #[error("{what} is not finite: {value}")]
    NotFinite {
        /// Which value.
        what: &'static str,
        /// The value.
        value: f64,
    },
    /// A focal length or image size that must be positive is not.
    #[error("{what} must be positive, got {value}")]
    NotPositive {
        /// Which value.
        what: &'static str,
        /// The value.
        value: f64,
    },
    /// The iterative undistortion did not converge.
    #[error(
        "undistortion of pixel ({u_px}, {v_px}) did not converge in {iterations} iterations \
         (residual {residual_px:e} px)"
    )]
    NoConvergence {
        /// The pixel, u.
        u_px: f64,
        /// The pixel, v.
        v_px: f64,
        /// Iterations run.
        iterations: usize,
        /// Remaining residual, pixels.
        residual_px: f64,
    },
    /// An image buffer of the wrong size.
    #[error("image buffer has {got} bytes, expected {expected} ({width} x {height} x {channels})")]
    BufferSize {
        /// Bytes given.
        got: usize,
        /// Bytes expected.
        expected: usize,
        /// Width, pixels.
        width: usize,
        /// Height, pixels.
        height: usize,
        /// Channels.
        channels: usize,
    },
    /// A calibration file that could not be parsed.
    #[error("cannot parse {format} calibration: {detail}")]
    Parse {
        /// `"toml"`, `"json"` or `"camera_info yaml"`.
        format: &'static str,
        /// The parser's message.
        detail: String,
    },
    /// A calibration file that could not be written.
    #[error("cannot write {format} calibration: {detail}")]
    Serialize {
        /// The format.
        format: &'static str,
        /// The serialiser's message.
        detail: String,
    },
    /// A camera_info feature this model does not support.
    #[error("unsupported camera_info: {detail}")]
    Unsupported {
        /// What.
        detail: String,
    },
}

fn finite(what: &'static str, value: f64) -> Result<(), CameraError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(CameraError::NotFinite { what, value })
    }
}

/// Pinhole intrinsics in pixels (zero skew).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Focal length along `u`, pixels.
    pub fx_px: f64,
    /// Focal length along `v`, pixels.
    pub fy_px: f64,
    /// Principal point `u`, pixels.
    pub cx_px: f64,
    /// Principal point `v`, pixels.
    pub cy_px: f64,
}

impl Intrinsics {
    /// Checks the values.
    ///
    /// # Errors
    /// [`CameraError::NotFinite`], [`CameraError::NotPositive`] for focal lengths.
    pub fn validate(&self) -> Result<(), CameraError> {
        finite("fx_px", self.fx_px)?;
        finite("fy_px", self.fy_px)?;
        finite("cx_px", self.cx_px)?;
        finite("cy_px", self.cy_px)?;
        for (what, v) in [("fx_px", self.fx_px), ("fy_px", self.fy_px)] {
            if !(v > 0.0) {
                return Err(CameraError::NotPositive { what, value: v });
            }
        }
        Ok(())
    }

    /// Normalised coordinates of a pixel (no distortion involved).
    #[must_use]
    #[inline]
    pub fn normalise(&self, p_px: [f64; 2]) -> [f64; 2] {
        [
            (p_px[0] - self.cx_px) / self.fx_px,
            (p_px[1] - self.cy_px) / self.fy_px,
        ]
    }

    /// Pixel of normalised coordinates.
    #[must_use]
    #[inline]
    pub fn denormalise(&self, x: [f64; 2]) -> [f64; 2] {
        [
            self.fx_px * x[0] + self.cx_px,
            self.fy_px * x[1] + self.cy_px,
        ]
    }
}

/// Brown-Conrady distortion coefficients, OpenCV order and meaning (dimensionless, acting on
/// normalised coordinates).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Distortion {
    /// Radial, `r^2`.
    pub k1: f64,
    /// Radial, `r^4`.
    pub k2: f64,
    /// Tangential 1.
    pub p1: f64,
    /// Tangential 2.
    pub p2: f64,
    /// Radial, `r^6`.
    pub k3: f64,
}

impl Distortion {
    /// As OpenCV's `distCoeffs` vector `[k1, k2, p1, p2, k3]`.
    #[must_use]
    pub const fn to_opencv(&self) -> [f64; 5] {
        [self.k1, self.k2, self.p1, self.p2, self.k3]
    }

    /// From OpenCV's `[k1, k2, p1, p2, k3]`.
    #[must_use]
    pub const fn from_opencv(d: [f64; 5]) -> Self {
        Self {
            k1: d[0],
            k2: d[1],
            p1: d[2],
            p2: d[3],
            k3: d[4],
        }
    }

    /// Whether all coefficients are zero.
    #[must_use]
    pub fn is_zero(&self) -> bool {
        self.to_opencv().iter().all(|c| *c == 0.0)
    }

    /// Distorts normalised coordinates.
    #[must_use]
    #[inline]
    pub fn distort(&self, p: [f64; 2]) -> [f64; 2] {
        let [x, y] = p;
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        [
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        ]
    }

    /// Distorted point and the Jacobian `d distorted / d undistorted` (row-major).
    #[must_use]
    #[inline]
    pub fn distort_with_jacobian(&self, p: [f64; 2]) -> ([f64; 2], [[f64; 2]; 2]) {
        let [x, y] = p;
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        let dr = 2.0 * self.k1 + r2 * (4.0 * self.k2 + 6.0 * self.k3 * r2);
        let d = [
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        ];
        let cross = dr * x * y + 2.0 * self.p1 * x + 2.0 * self.p2 * y;
        let j = [
            [
                radial + dr * x * x + 2.0 * self.p1 * y + 6.0 * self.p2 * x,
                cross,
            ],
            [
                cross,
                radial + dr * y * y + 6.0 * self.p1 * y + 2.0 * self.p2 * x,
            ],
        ];
        (d, j)
    }
}

/// Settings of the iterative undistortion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UndistortConfig {
    /// Iteration limit (default 20; Newton needs 3-5 for ordinary lenses).
    pub max_iterations: usize,
    /// Convergence: the re-distorted point is this close to the input, pixels (default 1e-9).
    pub tolerance_px: f64,
}

impl Default for UndistortConfig {
    fn default() -> Self {
        Self {
            max_iterations: 20,
            tolerance_px: 1e-9,
        }
    }
}

/// Intrinsics and distortion of one camera, for one image size.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraModel {
    /// Image width, pixels.
    pub width_px: u32,
    /// Image height, pixels.
    pub height_px: u32,
    /// Pinhole intrinsics.
    pub intrinsics: Intrinsics,
    /// Lens distortion.
    pub distortion: Distortion,
}

impl CameraModel {
    /// A checked model.
    ///
    /// # Errors
    /// As [`Intrinsics::validate`]; [`CameraError::NotFinite`] for distortion coefficients;
    /// [`CameraError::NotPositive`] for a zero image size.
    pub fn new(
        width_px: u32,
        height_px: u32,
        intrinsics: Intrinsics,
        distortion: Distortion,
    ) -> Result<Self, CameraError> {
        let m = Self {
            width_px,
            height_px,
            intrinsics,
            distortion,
        };
        m.validate()?;
        Ok(m)
    }

    /// Checks the values (use after deserialising).
    ///
    /// # Errors
    /// As [`CameraModel::new`].
    pub fn validate(&self) -> Result<(), CameraError> {
        self.intrinsics.validate()?;
        for (what, v) in [
            ("k1", self.distortion.k1),
            ("k2", self.distortion.k2),
            ("p1", self.distortion.p1),
            ("p2", self.distortion.p2),
            ("k3", self.distortion.k3),
        ] {
            finite(what, v)?;
        }
        for (what, v) in [("width_px", self.width_px), ("height_px", self.height_px)] {
            if v == 0 {
                return Err(CameraError::NotPositive {
                    what,
                    value: f64::from(v),
                });
            }
        }
        Ok(())
    }

    /// Recorded (distorted) pixel of an ideal pinhole (undistorted) pixel.
    #[must_use]
    #[inline]
    pub fn distort_pixel(&self, p_px: [f64; 2]) -> [f64; 2] {
        let k = &self.intrinsics;
        k.denormalise(self.distortion.distort(k.normalise(p_px)))
    }

    /// Undistorted normalised coordinates of a recorded pixel.
    ///
    /// # Errors
    /// [`CameraError::NotFinite`] for NaN input, [`CameraError::NoConvergence`] when Newton's
    /// method does not reach the tolerance (far outside the image with strong distortion).
    #[inline]
    pub fn undistort_normalised(
        &self,
        p_px: [f64; 2],
        cfg: &UndistortConfig,
    ) -> Result<[f64; 2], CameraError> {
        finite("u_px", p_px[0])?;
        finite("v_px", p_px[1])?;
        let k = &self.intrinsics;
        let target = k.normalise(p_px);
        if self.distortion.is_zero() {
            return Ok(target);
        }
        // Convergence measured in pixels: scale the normalised residual by the focal lengths.
        let tol_x = cfg.tolerance_px / k.fx_px;
        let tol_y = cfg.tolerance_px / k.fy_px;
        let dd = &self.distortion;
        let mut x = newton_start(dd, target);
        for _ in 0..cfg.max_iterations {
            match newton_step(dd, x, target, [tol_x, tol_y]) {
                Newton::Done(xn) => return Ok(xn),
                Newton::Continue(xn) => x = xn,
                Newton::Stuck => break,
            }
        }
        let (d, _) = self.distortion.distort_with_jacobian(x);
        let res = [(d[0] - target[0]) * k.fx_px, (d[1] - target[1]) * k.fy_px];
        if res[0].abs() <= cfg.tolerance_px && res[1].abs() <= cfg.tolerance_px {
            return Ok(x);
        }
        Err(CameraError::NoConvergence {
            u_px: p_px[0],
            v_px: p_px[1],
            iterations: cfg.max_iterations,
            residual_px: res[0].hypot(res[1]),
        })
    }

    /// Undistorted (ideal pinhole) pixel of a recorded pixel, same intrinsics.
    ///
    /// # Errors
    /// As [`CameraModel::undistort_normalised`].
    pub fn undistort_pixel(
        &self,
        p_px: [f64; 2],
        cfg: &UndistortConfig,
    ) -> Result<[f64; 2], CameraError> {
        Ok(self
            .intrinsics
            .denormalise(self.undistort_normalised(p_px, cfg)?))
    }

    /// Undistorts many pixels into `out` (cleared first). Points that do not converge become NaN
    /// and are counted in the return value.
    pub fn undistort_pixels(
        &self,
        pts: &[[f64; 2]],
        cfg: &UndistortConfig,
        out: &mut Vec<[f64; 2]>,
    ) -> usize {
        out.clear();
        out.resize(pts.len(), [f64::NAN; 2]);
        let mut failed = 0;
        let mut scalar = |o: &mut [f64; 2], p: &[f64; 2]| match self.undistort_pixel(*p, cfg) {
            Ok(q) => *o = q,
            Err(_) => failed += 1,
        };
        let k = &self.intrinsics;
        let dd = &self.distortion;
        if dd.is_zero() {
            for (o, p) in out.iter_mut().zip(pts) {
                scalar(o, p);
            }
            return failed;
        }
        let tol = [cfg.tolerance_px / k.fx_px, cfg.tolerance_px / k.fy_px];
        if pts.len() < 4 * LANES {
            for (o, p) in out.iter_mut().zip(pts) {
                scalar(o, p);
            }
            return failed;
        }
        // A fixed number of Newton steps on `LANES` points at once, without branches, so the
        // compiler vectorises the lanes; then each point's residual is checked, and a point not
        // within the tolerance (or not finite) takes the single-point path with its own
        // convergence test. The count is the smallest that brings the image's corners and edge
        // midpoints (where distortion is strongest) within the tolerance. Measured on the
        // report's 1M-point grid (k1-k3, p1, p2; 2-core EPYC, one core): 4 steps, no point on
        // the slow path, 46 ms against 92 ms for the per-point convergence tests, largest
        // round-trip residual 7e-13 px.
        let lanes = Lanes::new(k, dd);
        let steps = self.fixed_newton_steps(&lanes, cfg, tol);
        let mut oc = out.chunks_exact_mut(LANES);
        let mut pc = pts.chunks_exact(LANES);
        for (o, p) in (&mut oc).zip(&mut pc) {
            let (x, ok) = lanes.undistort(p, steps, tol);
            for l in 0..LANES {
                if ok[l] {
                    o[l] = k.denormalise(x[l]);
                } else {
                    scalar(&mut o[l], &p[l]);
                }
            }
        }
        for (o, p) in oc.into_remainder().iter_mut().zip(pc.remainder()) {
            scalar(o, p);
        }
        failed
    }

    /// The Newton step count of [`CameraModel::undistort_pixels`]: the smallest (up to the
    /// iteration limit) that brings the image's four corners and four edge midpoints within
    /// `tol` (normalised units) from the radial start.
    fn fixed_newton_steps(&self, lanes: &Lanes, cfg: &UndistortConfig, tol: [f64; 2]) -> usize {
        let (w, h) = (f64::from(self.width_px), f64::from(self.height_px));
        let probe = [
            [0.0, 0.0],
            [w, 0.0],
            [0.0, h],
            [w, h],
            [w / 2.0, 0.0],
            [w / 2.0, h],
            [0.0, h / 2.0],
            [w, h / 2.0],
        ];
        (1..=cfg.max_iterations.max(1))
            .find(|&n| lanes.undistort(&probe, n, tol).1.iter().all(|ok| *ok))
            .unwrap_or(cfg.max_iterations)
    }

    /// Projects a point of the camera frame to a recorded pixel; `None` when it is not in front
    /// of the camera (`z <= 1e-9` m).
    #[must_use]
    pub fn project_camera(&self, p_cam: [f64; 3]) -> Option<[f64; 2]> {
        if !(p_cam[2] > 1e-9) {
            return None;
        }
        let x = [p_cam[0] / p_cam[2], p_cam[1] / p_cam[2]];
        let out = self.intrinsics.denormalise(self.distortion.distort(x));
        (out[0].is_finite() && out[1].is_finite()).then_some(out)
    }

    /// A remap table that undistorts whole images of this camera (see [`RemapTable`]).
    #[must_use]
    pub fn undistort_remap(&self) -> RemapTable {
        RemapTable::undistort(self, self.intrinsics, self.width_px, self.height_px)
    }

    /// A remap table that undistorts a plane of this camera's images sampled `factor =
    /// [horizontal, vertical]` times more coarsely, as the chroma planes of YUV 4:2:0 frames
    /// (`[2, 2]`): a plane of `ceil(width / h) x ceil(height / v)` samples, each at the centre of
    /// its block of full-resolution pixels (full-resolution pixel `h * x + (h - 1) / 2`), moved
    /// as [`CameraModel::undistort_remap`] moves the pixel there. `[1, 1]` (or 0, taken as 1)
    /// gives that table itself.
    #[must_use]
    pub fn undistort_remap_subsampled(&self, factor: [u32; 2]) -> RemapTable {
        let [fx, fy] = factor.map(|f| f.max(1));
        let (w, h) = (self.width_px.div_ceil(fx), self.height_px.div_ceil(fy));
        let (fx, fy) = (f64::from(fx), f64::from(fy));
        let (ox, oy) = ((fx - 1.0) / 2.0, (fy - 1.0) / 2.0);
        RemapTable::from_fn(w as usize, h as usize, w as usize, h as usize, |[u, v]| {
            let x = self.intrinsics.normalise([fx * u + ox, fy * v + oy]);
            let s = self.intrinsics.denormalise(self.distortion.distort(x));
            let plane = [(s[0] - ox) / fx, (s[1] - oy) / fy];
            (plane[0].is_finite() && plane[1].is_finite()).then_some(plane)
        })
    }
}

/// One Newton update of the undistortion.
enum Newton {
    /// Converged at this point.
    Done([f64; 2]),
    /// Not yet: continue from this point.
    Continue([f64; 2]),
    /// Singular Jacobian: give up.
    Stuck,
}

/// Points undistorted [`LANES`] at a time (see [`CameraModel::undistort_pixels`]).
const LANES: usize = 8;

/// The coefficients of the lane-wise undistortion.
struct Lanes {
    k: Intrinsics,
    d: Distortion,
}

impl Lanes {
    fn new(k: &Intrinsics, d: &Distortion) -> Self {
        Self { k: *k, d: *d }
    }

    /// `steps` Newton steps from the radial start on the first [`LANES`] pixels of `p`
    /// (normalised results), and whether each re-distorts within `tol` of its target. Every
    /// lane does the same operations: no branch depends on a point.
    fn undistort(
        &self,
        p: &[[f64; 2]],
        steps: usize,
        tol: [f64; 2],
    ) -> ([[f64; 2]; LANES], [bool; LANES]) {
        let Distortion { k1, k2, k3, .. } = self.d;
        let (mut tx, mut ty) = ([f64::NAN; LANES], [f64::NAN; LANES]);
        let (mut x, mut y) = ([0.0; LANES], [0.0; LANES]);
        for (l, pl) in p.iter().take(LANES).enumerate() {
            [tx[l], ty[l]] = self.k.normalise(*pl);
        }
        for l in 0..LANES {
            let r2 = tx[l] * tx[l] + ty[l] * ty[l];
            let inv = 1.0 / (1.0 + r2 * (k1 + r2 * (k2 + r2 * k3)));
            x[l] = tx[l] * inv;
            y[l] = ty[l] * inv;
        }
        for _ in 0..steps {
            for l in 0..LANES {
                let ([dx, dy], [[j00, j01], [j10, j11]]) =
                    self.d.distort_with_jacobian([x[l], y[l]]);
                let (rx, ry) = (dx - tx[l], dy - ty[l]);
                let inv_det = 1.0 / (j00 * j11 - j01 * j10);
                x[l] -= (j11 * rx - j01 * ry) * inv_det;
                y[l] -= (j00 * ry - j10 * rx) * inv_det;
            }
        }
        let mut out = [[0.0; 2]; LANES];
        let mut ok = [false; LANES];
        for l in 0..LANES {
            let d = self.d.distort([x[l], y[l]]);
            ok[l] = (d[0] - tx[l]).abs() <= tol[0] && (d[1] - ty[l]).abs() <= tol[1];
            out[l] = [x[l], y[l]];
        }
        (out, ok)
    }
}

/// The starting point of the undistortion: one fixed-point step of the radial part,
/// `x = x_d / radial(x_d)`, which saves a Newton iteration for ordinary lenses; `x_d` itself
/// when that step is not usable.
#[inline]
fn newton_start(d: &Distortion, target: [f64; 2]) -> [f64; 2] {
    let r2 = target[0] * target[0] + target[1] * target[1];
    let radial = 1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3));
    if radial > 0.2 && radial < 5.0 {
        [target[0] / radial, target[1] / radial]
    } else {
        target
    }
}

/// One Newton step towards `distort(x) = target`. Converged when the residual is within `tol`
/// (normalised units), or when the step is: Newton converges quadratically, so the residual after
/// a step below the tolerance is of the order of the step squared.
#[inline]
fn newton_step(d: &Distortion, x: [f64; 2], target: [f64; 2], tol: [f64; 2]) -> Newton {
    let (dx, j) = d.distort_with_jacobian(x);
    let residual = [dx[0] - target[0], dx[1] - target[1]];
    if residual[0].abs() <= tol[0] && residual[1].abs() <= tol[1] {
        return Newton::Done(x);
    }
    let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
    if !(det.abs() > 1e-12) || !det.is_finite() {
        return Newton::Stuck;
    }
    let inv_det = 1.0 / det;
    let sx = (j[1][1] * residual[0] - j[0][1] * residual[1]) * inv_det;
    let sy = (j[0][0] * residual[1] - j[1][0] * residual[0]) * inv_det;
    let next = [x[0] - sx, x[1] - sy];
    if sx.abs() <= tol[0] && sy.abs() <= tol[1] {
        Newton::Done(next)
    } else {
        Newton::Continue(next)
    }
}

/// A camera with its pose: `camera_from_setup`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PinholeCamera {
    /// Intrinsics and distortion.
    pub model: CameraModel,
    /// Extrinsics: Setup frame to the camera's optical frame.
    pub camera_from_setup: Pose3,
}

impl PinholeCamera {
    /// The rotation from a forward-left-up body frame to the optical frame (`x` right, `y` down,
    /// `z` forward).
    #[must_use]
    pub fn optical_from_body() -> Pose3 {
        // Rows: optical x = -body y, optical y = -body z, optical z = body x.
        Pose3::from_rotation_translation(
            [[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]],
            [0.0; 3],
        )
        .unwrap_or_default()
    }

    /// A camera mounted at `(x_m, y_m, z_m)` in the Setup frame, looking along its body `x`
    /// after yaw, pitch (positive looks down) and roll (`Rz(yaw) Ry(pitch) Rx(roll)` as in
    /// [`Pose3`]).
    #[must_use]
    pub fn from_mount(model: CameraModel, setup_from_body: &Pose3) -> Self {
        let camera_from_setup = Self::optical_from_body() * setup_from_body.inverse();
        Self {
            model,
            camera_from_setup,
        }
    }

    /// Projects a Setup-frame point `[x, y, z]` (metres) to a recorded (distorted) pixel `[u, v]`;
    /// `None` behind the camera.
    #[must_use]
    pub fn project_point_setup(&self, p_setup: [f64; 3]) -> Option<[f64; 2]> {
        self.model
            .project_camera(self.camera_from_setup.transform_point(p_setup))
    }

    /// The exact `road_from_image` homography of this camera for the plane `z = 0` of the Setup
    /// frame (Road = Setup), in *undistorted* pixels: `image ~ K [r1 r2 t] [x y 1]^T`, inverted.
    /// Distorted (recorded) pixels must be undistorted first; with zero distortion they are the
    /// same.
    ///
    /// # Errors
    /// [`HomographyError::NearSingular`] when the camera sees the plane edge-on (its centre on
    /// the plane).
    pub fn road_from_undistorted_image(&self) -> Result<Homography, HomographyError> {
        let k = &self.model.intrinsics;
        let r = self.camera_from_setup.rotation();
        let t = self.camera_from_setup.translation();
        let kmat = [
            [k.fx_px, 0.0, k.cx_px],
            [0.0, k.fy_px, k.cy_px],
            [0.0, 0.0, 1.0],
        ];
        // Columns r1, r2, t of the plane's projection.
        let cols = [[r[0][0], r[1][0], r[2][0]], [r[0][1], r[1][1], r[2][1]], t];
        let mut m = [[0.0; 3]; 3];
        for (i, row) in m.iter_mut().enumerate() {
            for (j, col) in cols.iter().enumerate() {
                row[j] = (0..3).map(|a| kmat[i][a] * col[a]).sum();
            }
        }
        Homography::from_matrix(m)?.inverse()
    }

    /// Back-projects a recorded pixel onto the road plane `z = 0` of the Setup frame. `None`
    /// when the ray does not hit the plane in front of the camera (at or above the horizon).
    ///
    /// # Errors
    /// As [`CameraModel::undistort_normalised`].
    pub fn backproject_to_ground(
        &self,
        p_px: [f64; 2],
        cfg: &UndistortConfig,
    ) -> Result<Option<[f64; 2]>, CameraError> {
        let x = self.model.undistort_normalised(p_px, cfg)?;
        let setup_from_camera = self.camera_from_setup.inverse();
        let o = setup_from_camera.translation();
        let d = setup_from_camera.transform_vector([x[0], x[1], 1.0]);
        if !(d[2] < -1e-12) || !(o[2] > 0.0) {
            return Ok(None);
        }
        let t = -o[2] / d[2];
        Ok(Some([o[0] + t * d[0], o[1] + t * d[1]]))
    }
}

mod calibration;
mod remap;

pub use calibration::CameraCalibration;
pub use remap::RemapTable;

#[cfg(test)]
mod tests {
    use super::remap::RemapBand;
    use super::*;

    /// A 1920x1080 roadside camera with noticeable barrel distortion.
    pub(crate) fn model() -> CameraModel {
        CameraModel::new(
            1920,
            1080,
            Intrinsics {
                fx_px: 1400.0,
                fy_px: 1395.0,
                cx_px: 965.0,
                cy_px: 538.0,
            },
            Distortion {
                k1: -0.32,
                k2: 0.12,
                p1: 0.0009,
                p2: -0.0006,
                k3: -0.02,
            },
        )
        .unwrap()
    }

    #[test]
    fn undistortion_round_trip_below_a_micro_pixel() {
        let m = model();
        let cfg = UndistortConfig::default();
        let mut worst = 0.0f64;
        for v in (0..=1080).step_by(20) {
            for u in (0..=1920).step_by(20) {
                let p = [f64::from(u), f64::from(v)];
                let und = m.undistort_pixel(p, &cfg).unwrap();
                let back = m.distort_pixel(und);
                worst = worst.max((back[0] - p[0]).hypot(back[1] - p[1]));
            }
        }
        assert!(worst < 1e-6, "worst round trip {worst} px");
        // The distortion is not negligible: the corner moves by tens of pixels.
        let c = m.undistort_pixel([0.0, 0.0], &cfg).unwrap();
        assert!(c[0].hypot(c[1]) > 50.0, "{c:?}");
    }

    #[test]
    fn batched_undistortion_agrees_with_the_single_point_path() {
        let m = model();
        let cfg = UndistortConfig::default();
        let mut pts: Vec<[f64; 2]> = (0..=1080)
            .step_by(9)
            .flat_map(|v| {
                (0..=1920)
                    .step_by(13)
                    .map(move |u| [f64::from(u), f64::from(v)])
            })
            .collect();
        pts.insert(5, [f64::NAN, 3.0]);
        pts.insert(17, [-40_000.0, -30_000.0]);
        pts.push([1.0, 2.0]);
        let mut out = Vec::new();
        let failed = m.undistort_pixels(&pts, &cfg, &mut out);
        assert_eq!(failed, 2);
        // the batch takes a fixed number of steps, the single point its own: both within the
        // tolerance of the input when re-distorted, so within twice of each other
        for (p, q) in pts.iter().zip(&out) {
            match m.undistort_pixel(*p, &cfg) {
                Ok(r) => {
                    let d = m.distort_pixel(*q);
                    assert!((d[0] - p[0]).abs() <= cfg.tolerance_px, "{p:?} -> {q:?}");
                    assert!((d[1] - p[1]).abs() <= cfg.tolerance_px, "{p:?} -> {q:?}");
                    assert!(
                        (r[0] - q[0]).hypot(r[1] - q[1]) < 1e-6,
                        "{p:?}: {r:?} vs {q:?}"
                    );
                }
                Err(_) => assert!(q[0].is_nan() && q[1].is_nan()),
            }
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let d = model().distortion;
        for p in [[0.3, -0.2], [-0.6, 0.35], [0.01, 0.02]] {
            let (_, j) = d.distort_with_jacobian(p);
            let eps = 1e-7;
            for k in 0..2 {
                let (mut a, mut b) = (p, p);
                a[k] += eps;
                b[k] -= eps;
                let (da, db) = (d.distort(a), d.distort(b));
                for r in 0..2 {
                    let fd = (da[r] - db[r]) / (2.0 * eps);
                    assert!(
                        (fd - j[r][k]).abs() < 1e-6,
                        "J[{r}][{k}] {fd} vs {}",
                        j[r][k]
                    );
                }
            }
        }
    }

    #[test]
    fn errors_are_typed() {
        let m = model();
        assert!(matches!(
            m.undistort_pixel([f64::NAN, 0.0], &UndistortConfig::default()),
            Err(CameraError::NotFinite { .. })
        ));
        let mut bad = m;
        bad.intrinsics.fx_px = 0.0;
        assert!(matches!(
            bad.validate(),
            Err(CameraError::NotPositive { what: "fx_px", .. })
        ));
        // Far outside the image, the barrel model folds over: no convergence, an error.
        let r = m.undistort_pixel([-40_000.0, -30_000.0], &UndistortConfig::default());
        assert!(matches!(r, Err(CameraError::NoConvergence { .. })), "{r:?}");
        let table = m.undistort_remap();
        let mut dst = vec![0u8; 10];
        assert!(matches!(
            table.remap(&[0u8; 5], 1, &mut dst),
            Err(CameraError::BufferSize { .. })
        ));
    }

    #[test]
    fn projection_and_ground_back_projection() {
        // 8 m up, looking down the road pitched 12 degrees down.
        let setup_from_body = Pose3::from_xyz_rpy(0.0, 0.0, 8.0, 0.0, 12f64.to_radians(), 0.0);
        let cam = PinholeCamera::from_mount(model(), &setup_from_body);
        let p = [40.0, -2.5, 0.0];
        let px = cam.project_point_setup(p).unwrap();
        assert!(
            px[0] > 965.0,
            "a point on the right of the road is right of centre: {px:?}"
        );
        let back = cam
            .backproject_to_ground(px, &UndistortConfig::default())
            .unwrap()
            .unwrap();
        assert!(
            (back[0] - 40.0).abs() < 1e-6 && (back[1] + 2.5).abs() < 1e-6,
            "{back:?}"
        );
        assert!(
            cam.project_point_setup([-10.0, 0.0, 0.0]).is_none(),
            "behind"
        );
        // The optical axis hits the ground at 8 / tan(12 deg) and projects to the principal point
        // (distortion is zero there).
        let d = 8.0 / 12f64.to_radians().tan();
        let c = cam.project_point_setup([d, 0.0, 0.0]).unwrap();
        assert!(
            (c[0] - 965.0).abs() < 1e-6 && (c[1] - 538.0).abs() < 1e-6,
            "{c:?}"
        );
        // The exact homography of a distortion-free copy agrees with projection.
        let mut ideal = cam;
        ideal.model.distortion = Distortion::default();
        let h = ideal.road_from_undistorted_image().unwrap();
        for q in [[40.0, -2.5], [25.0, 6.0], [90.0, 0.5]] {
            let px = ideal.project_point_setup([q[0], q[1], 0.0]).unwrap();
            let r = h.apply(px).unwrap();
            assert!(
                (r[0] - q[0]).abs() < 1e-6 && (r[1] - q[1]).abs() < 1e-6,
                "{r:?} vs {q:?}"
            );
            assert!(h.w_at(px) > 0.0, "in front of the camera is w > 0");
        }
        // A pixel above the horizon does not hit the ground.
        assert!(
            cam.backproject_to_ground([960.0, 0.0], &UndistortConfig::default())
                .unwrap()
                .is_none()
        );
    }

    /// The SSE2 three-channel loop and the portable `u64` loop give the same bytes, on a noisy
    /// image whose table has outside pixels, and on a table whose cells reach the bottom-right
    /// corner (the last cell, where the 8-byte loads would pass the end).
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn remap_sse2_equals_the_portable_loop() {
        let (w, h) = (97usize, 61usize);
        let src: Vec<u8> = (0..w * h * 3)
            .map(|i| u8::try_from((i * 7919 + (i / 3) * 31) % 251).unwrap_or(0))
            .collect();
        let barrel = CameraModel::new(
            97,
            61,
            Intrinsics {
                fx_px: 60.0,
                fy_px: 60.0,
                cx_px: 48.0,
                cy_px: 30.0,
            },
            Distortion::from_opencv([0.3, 0.1, 0.001, -0.002, 0.0]),
        )
        .unwrap()
        .undistort_remap();
        assert!(barrel.index.contains(&u32::MAX), "some pixels map outside");
        let corner = RemapTable::from_fn(w, h, w, h, |p| {
            Some([(p[0] + 0.3).min(96.0), (p[1] + 0.7).min(60.0)])
        });
        let last_cell = u32::try_from((h - 2) * w + w - 2).unwrap();
        assert_eq!(
            corner.index.last(),
            Some(&last_cell),
            "the bottom-right cell is used"
        );
        for table in [barrel, corner] {
            let band = RemapBand {
                table: &table,
                index: &table.index,
                cell: &table.cell,
            };
            let mut a = vec![1u8; w * h * 3];
            let mut b = vec![2u8; w * h * 3];
            band.remap_rgb_sse2(&src, &mut a);
            band.remap_rgb(&src, &mut b);
            assert_eq!(a, b);
        }
    }

    #[test]
    fn remap_matches_direct_bilinear_sampling() {
        // A smooth synthetic RGB image (gradients), so bilinear interpolation is exact up to
        // rounding.
        let m = CameraModel::new(
            320,
            240,
            Intrinsics {
                fx_px: 250.0,
                fy_px: 250.0,
                cx_px: 160.0,
                cy_px: 120.0,
            },
            model().distortion,
        )
        .unwrap();
        let (w, h) = (320usize, 240usize);
        let mut src = vec![0u8; w * h * 3];
        for y in 0..h {
            for x in 0..w {
                let i = (y * w + x) * 3;
                {
                    src[i] = (x * 255 / (w - 1)) as u8;
                    src[i + 1] = (y * 255 / (h - 1)) as u8;
                    src[i + 2] = 77;
                }
            }
        }
        let t = m.undistort_remap();
        let mut dst = vec![0u8; w * h * 3];
        t.remap(&src, 3, &mut dst).unwrap();
        let mut checked = 0;
        for v in (0..h).step_by(7) {
            for u in (0..w).step_by(7) {
                let s = m.distort_pixel([u as f64, v as f64]);
                let i = (v * w + u) * 3;
                if s[0] < 0.0 || s[1] < 0.0 || s[0] > 319.0 || s[1] > 239.0 {
                    assert_eq!(&dst[i..i + 3], &[0, 0, 0]);
                    continue;
                }
                // Bilinear sampling of the actual bytes, in f64, at the position quantised to
                // 1/32 px as the table stores it.
                let s = [(s[0] * 32.0).round() / 32.0, (s[1] * 32.0).round() / 32.0];
                let sample = |c: usize| {
                    let (x0, y0) = (
                        (s[0].floor() as usize).min(w - 2),
                        (s[1].floor() as usize).min(h - 2),
                    );
                    let (fx, fy) = (s[0] - x0 as f64, s[1] - y0 as f64);
                    let at = |x: usize, y: usize| f64::from(src[(y * w + x) * 3 + c]);
                    (1.0 - fy) * ((1.0 - fx) * at(x0, y0) + fx * at(x0 + 1, y0))
                        + fy * ((1.0 - fx) * at(x0, y0 + 1) + fx * at(x0 + 1, y0 + 1))
                };
                for c in 0..2 {
                    let e = sample(c);
                    assert!(
                        (f64::from(dst[i + c]) - e).abs() <= 0.51,
                        "{u},{v},{c}: {} vs {e}",
                        dst[i + c]
                    );
                }
                assert_eq!(dst[i + 2], 77);
                checked += 1;
            }
        }
        assert!(checked > 1000);
    }

    #[test]
    fn parallel_remap_is_identical() {
        let m = model();
        let t = m.undistort_remap();
        let (w, h) = t.src_size();
        let src: Vec<u8> = (0..w * h * 3)
            .map(|i| u8::try_from((i * 7 + i / 5) % 256).unwrap())
            .collect();
        let mut a = vec![0u8; src.len()];
        let mut b = vec![1u8; src.len()];
        t.remap(&src, 3, &mut a).unwrap();
        t.remap_parallel(&src, 3, &mut b, 3).unwrap();
        assert!(a == b);
        assert!(matches!(
            t.remap_parallel(&src[1..], 3, &mut b, 2),
            Err(CameraError::BufferSize { .. })
        ));
    }

    #[test]
    fn subsampled_remap_is_the_full_table_at_factor_one_and_the_identity_without_distortion() {
        let m = model();
        assert_eq!(m.undistort_remap_subsampled([1, 1]), m.undistort_remap());
        assert_eq!(m.undistort_remap_subsampled([0, 0]), m.undistort_remap());
        // Odd sizes round up, as the chroma planes of YUV 4:2:0 frames do.
        let odd = CameraModel::new(
            65,
            49,
            Intrinsics {
                fx_px: 50.0,
                fy_px: 50.0,
                cx_px: 32.5,
                cy_px: 24.5,
            },
            Distortion::from_opencv([0.0; 5]),
        )
        .unwrap();
        let t = odd.undistort_remap_subsampled([2, 2]);
        assert_eq!(t.src_size(), (33, 25));
        assert_eq!(t.out_size(), (33, 25));
        // Without distortion every sample stays where it is (up to the last row and column,
        // whose right or bottom neighbour is outside the plane).
        let src: Vec<u8> = (0..33 * 25)
            .map(|i| u8::try_from(i % 251).unwrap())
            .collect();
        let mut dst = vec![0u8; src.len()];
        t.remap(&src, 1, &mut dst).unwrap();
        for y in 0..24 {
            for x in 0..32 {
                assert_eq!(dst[y * 33 + x], src[y * 33 + x], "sample ({x}, {y})");
            }
        }
    }

    #[test]
    fn subsampled_remap_moves_samples_as_the_full_table_moves_pixels() {
        // A chroma sample goes where the full-resolution pixel at its centre goes: on a
        // plane that is a smooth ramp, remapping the 2x2-subsampled plane and sampling it back
        // up agrees with remapping the full plane to within a level where the ramp is steady.
        let m = CameraModel::new(
            128,
            96,
            Intrinsics {
                fx_px: 100.0,
                fy_px: 100.0,
                cx_px: 64.0,
                cy_px: 48.0,
            },
            model().distortion,
        )
        .unwrap();
        let ramp = |x: f64, y: f64| x * 1.5 + y * 0.75;
        let full: Vec<u8> = (0..96 * 128)
            .map(|i| ramp(f64::from(i % 128), f64::from(i / 128)).round() as u8)
            .collect();
        // The 2x2 means of the ramp: the ramp at each block's centre.
        let half: Vec<u8> = (0..48 * 64)
            .map(|i| {
                ramp(f64::from(2 * (i % 64)) + 0.5, f64::from(2 * (i / 64)) + 0.5).round() as u8
            })
            .collect();
        let (mut full_out, mut half_out) = (vec![0u8; full.len()], vec![0u8; half.len()]);
        m.undistort_remap().remap(&full, 1, &mut full_out).unwrap();
        m.undistort_remap_subsampled([2, 2])
            .remap(&half, 1, &mut half_out)
            .unwrap();
        let mut worst = 0i32;
        for y in (16..80).step_by(2) {
            for x in (16..112).step_by(2) {
                // The block's centre in the full-resolution output, between its four pixels.
                let block = [
                    full_out[y * 128 + x],
                    full_out[y * 128 + x + 1],
                    full_out[(y + 1) * 128 + x],
                    full_out[(y + 1) * 128 + x + 1],
                ];
                let centre = f64::from(block.iter().map(|&v| i32::from(v)).sum::<i32>()) / 4.0;
                let got = f64::from(half_out[(y / 2) * 64 + x / 2]);
                worst = worst.max((got - centre).abs().ceil() as i32);
            }
        }
        assert!(worst <= 2, "worst difference {worst} levels");
    }

    #[test]
    fn remap_channel_counts_agree() {
        let m = CameraModel::new(
            64,
            48,
            Intrinsics {
                fx_px: 50.0,
                fy_px: 50.0,
                cx_px: 32.0,
                cy_px: 24.0,
            },
            model().distortion,
        )
        .unwrap();
        let t = m.undistort_remap();
        let n = 64 * 48;
        // Channel k of pixel i is a pseudo-random byte.
        let byte =
            |i: usize, k: usize| u8::try_from((i * 31 + k * 17 + (i * i) % 7) % 256).unwrap();
        let mut outs = Vec::new();
        for ch in 1..=5usize {
            let src: Vec<u8> = (0..n * ch).map(|j| byte(j / ch, j % ch)).collect();
            let mut dst = vec![0u8; n * ch];
            t.remap(&src, ch, &mut dst).unwrap();
            outs.push(dst);
        }
        // Channel 0 of every layout is the same image, so it must come out the same.
        for (ch, out) in outs.iter().enumerate().skip(1) {
            for i in 0..n {
                assert_eq!(
                    out[i * (ch + 1)],
                    outs[0][i],
                    "pixel {i} with {} channels",
                    ch + 1
                );
            }
        }
    }

    #[test]
    fn calibration_files_round_trip() {
        let c = CameraCalibration {
            model: model(),
            camera_from_setup: Some(Pose3::from_xyz_rpy(1.0, 2.0, 3.0, 0.1, 0.2, 0.3)),
            rms_reprojection_px: Some(0.21),
        };
        let t = c.to_toml().unwrap();
        let back = CameraCalibration::from_toml(&t).unwrap();
        assert_eq!(back.model, c.model);
        let j = c.to_json().unwrap();
        let back = CameraCalibration::from_json(&j).unwrap();
        assert_eq!(back.model, c.model);
        assert!(back.camera_from_setup.is_some());
        let y = c.to_camera_info_yaml("cam0").unwrap();
        let back = CameraCalibration::from_camera_info_yaml(&y).unwrap();
        assert_eq!(back.model, c.model);
        assert!(matches!(
            CameraCalibration::from_toml("model = 3"),
            Err(CameraError::Parse { format: "toml", .. })
        ));
    }

    #[test]
    fn imports_ros_camera_info_layout() {
        // The layout written by ROS camera_calibration (ost.yaml).
        let yaml = "image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [612.5, 0, 318.2, 0, 611.9, 241.7, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.41, 0.19, 0.0012, -0.0007, 0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [520.1, 0, 317.0, 0, 0, 560.2, 240.9, 0, 0, 0, 1, 0]
";
        let c = CameraCalibration::from_camera_info_yaml(yaml).unwrap();
        assert_eq!(c.model.width_px, 640);
        assert!((c.model.intrinsics.fy_px - 611.9).abs() < 1e-12);
        assert!((c.model.intrinsics.cy_px - 241.7).abs() < 1e-12);
        assert!((c.model.distortion.p1 - 0.0012).abs() < 1e-12);
        let other = yaml.replace("plumb_bob", "equidistant");
        assert!(matches!(
            CameraCalibration::from_camera_info_yaml(&other),
            Err(CameraError::Unsupported { .. })
        ));
    }
}
