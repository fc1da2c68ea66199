//! Plane-to-plane homographies: `road_from_image` (pixels to metres on the road, paper III-B)
//! and image-to-image maps; fitting by normalised DLT, RANSAC and Levenberg-Marquardt.
//!
//! # Conditioning
//!
//! A [`Homography`] is stored as `H = T_out^-1 * core * T_in`, where `T_in` and `T_out` are
//! isotropic shift-and-scale maps ([`Conditioner`]) that bring the fitted points near the origin
//! at unit spread (Hartley 1997). This is what makes a fit to UTM coordinates (northings of
//! 5.6e6 m) work: the core matrix is well conditioned, nothing cancels at UTM magnitudes, and the
//! singularity checks are meaningful (they are made on the core). [`Homography::matrix`] gives
//! the composed 3x3 for interoperability (OpenCV, a config file); it is exact algebra but loses
//! precision when evaluated at large magnitudes, which [`Homography::apply`] does not.
//!
//! # Fitting ([`fit_homography`])
//!
//! 1. Checks: at least 4 pairs, finite, no duplicated points, not all on a line, and a DLT system
//!    with a one-dimensional null space (else [`HomographyError::Degenerate`]).
//! 2. Optional RANSAC ([`RansacConfig`]): minimal 4-point samples drawn with a seeded ChaCha8
//!    generator (deterministic), samples with three collinear points or inconsistent orientation
//!    (as in OpenCV) skipped, inliers by forward reprojection error below the threshold, adaptive
//!    stopping at the configured confidence.
//! 3. Normalised DLT on the (inlier) pairs, then Levenberg-Marquardt on the sum of squared forward
//!    reprojection errors `|H src_i - dst_i|^2` in destination units (the cost OpenCV's
//!    `findHomography` minimises; the OTVision test matches it to 0.1 mm).
//!
//! Residuals are reported per pair in destination units (metres for `road_from_image`), and
//! optional hold-out pairs, not used in the fit, report the calibration quality honestly.

use nalgebra::{DMatrix, Matrix3, SMatrix, SVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use trajx_core::Cov2;

/// Errors of homography construction, fitting and use.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HomographyError {
    /// Fewer than 4 point pairs.
    #[error("{got} point pairs given, a homography needs at least {need}")]
    TooFewPairs {
        /// Pairs given.
        got: usize,
        /// Pairs needed (4).
        need: usize,
    },
    /// Source and destination lists differ in length.
    #[error("{src_len} source points but {dst_len} destination points")]
    LengthMismatch {
        /// Source points.
        src_len: usize,
        /// Destination points.
        dst_len: usize,
    },
    /// A NaN or infinite coordinate.
    #[error("{side}[{index}] has a non-finite coordinate {value}")]
    NotFinite {
        /// `"src"`, `"dst"`, `"holdout_src"`, `"holdout_dst"` or `"matrix"`.
        side: &'static str,
        /// Index of the point (or matrix entry, row-major).
        index: usize,
        /// The value.
        value: f64,
    },
    /// Two points of one side coincide (relative to the spread of the points).
    #[error("{side}[{first}] and {side}[{second}] coincide (distance {distance:e})")]
    DuplicatePoints {
        /// `"src"` or `"dst"`.
        side: &'static str,
        /// First index.
        first: usize,
        /// Second index.
        second: usize,
        /// Their distance, in that side's units.
        distance: f64,
    },
    /// The points of one side are (nearly) on one line, or, for exactly 4 pairs, three of them are.
    #[error(
        "{side} points are collinear: the spread across their best line is {ratio:.3e} of the \
         spread along it"
    )]
    Collinear {
        /// `"src"` or `"dst"`.
        side: &'static str,
        /// Minor over major principal spread (0 = exactly collinear).
        ratio: f64,
    },
    /// The linear system does not determine a unique homography.
    #[error(
        "degenerate configuration: the DLT system has a null space of dimension > 1 \
         (second smallest over largest singular value {ratio:.3e})"
    )]
    Degenerate {
        /// `sigma_8 / sigma_1` of the normalised DLT matrix.
        ratio: f64,
    },
    /// The homography is (nearly) singular: it collapses the plane onto a line or point.
    #[error("near-singular homography: smallest over largest singular value {ratio:.3e}")]
    NearSingular {
        /// `sigma_3 / sigma_1` of the conditioned core matrix.
        ratio: f64,
    },
    /// RANSAC found too few inliers.
    #[error("RANSAC found {inliers} inliers within {threshold} (need {need})")]
    TooFewInliers {
        /// Inliers of the best model.
        inliers: usize,
        /// Minimum (4).
        need: usize,
        /// The threshold used, destination units.
        threshold: f64,
    },
    /// A configuration value out of range.
    #[error("configuration {field} = {value} is invalid: {reason}")]
    BadConfig {
        /// Field name.
        field: &'static str,
        /// Its value.
        value: f64,
        /// Why.
        reason: &'static str,
    },
}

/// An isotropic shift and scale `p -> scale * (p - centre)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Conditioner {
    /// Centre x (the points' centroid), input units.
    pub centre_x: f64,
    /// Centre y, input units.
    pub centre_y: f64,
    /// Scale factor (inverse units).
    pub scale: f64,
}

impl Conditioner {
    /// The identity.
    pub const IDENTITY: Self = Self {
        centre_x: 0.0,
        centre_y: 0.0,
        scale: 1.0,
    };

    /// Hartley's normalisation: centroid to the origin, mean distance `sqrt(2)`. `None` when the
    /// points all coincide.
    #[must_use]
    pub fn hartley(pts: &[[f64; 2]]) -> Option<Self> {
        if pts.is_empty() {
            return None;
        }
        let n = pts.len() as f64;
        let (sx, sy) = pts
            .iter()
            .fold((0.0, 0.0), |(a, b), p| (a + p[0], b + p[1]));
        let (cx, cy) = (sx / n, sy / n);
        let mean_d = pts
            .iter()
            .map(|p| (p[0] - cx).hypot(p[1] - cy))
            .sum::<f64>()
            / n;
        if !(mean_d > 0.0) || !mean_d.is_finite() {
            return None;
        }
        Some(Self {
            centre_x: cx,
            centre_y: cy,
            scale: std::f64::consts::SQRT_2 / mean_d,
        })
    }

    #[inline]
    fn forward(&self, p: [f64; 2]) -> [f64; 2] {
        [
            self.scale * (p[0] - self.centre_x),
            self.scale * (p[1] - self.centre_y),
        ]
    }

    #[inline]
    fn backward(&self, q: [f64; 2]) -> [f64; 2] {
        [
            q[0] / self.scale + self.centre_x,
            q[1] / self.scale + self.centre_y,
        ]
    }

    fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(
            self.scale,
            0.0,
            -self.scale * self.centre_x,
            0.0,
            self.scale,
            -self.scale * self.centre_y,
            0.0,
            0.0,
            1.0,
        )
    }

    fn inverse_matrix(&self) -> Matrix3<f64> {
        let s = 1.0 / self.scale;
        Matrix3::new(s, 0.0, self.centre_x, 0.0, s, self.centre_y, 0.0, 0.0, 1.0)
    }
}

/// A homography `dst_from_src` of the projective plane, kept in conditioned form (see the
/// module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Homography {
    /// Conditioning of the input points.
    pub input: Conditioner,
    /// The conditioned core, row-major, Frobenius-normalised.
    pub core: [[f64; 3]; 3],
    /// Conditioning of the output points (applied in reverse).
    pub output: Conditioner,
}

fn to_m3(a: &[[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| a[i][j])
}
fn from_m3(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| m[(i, j)]))
}

/// Smallest over largest singular value of a 3x3.
fn sv_ratio(m: &Matrix3<f64>) -> f64 {
    let s = m.singular_values();
    let max = s.max();
    if max > 0.0 { s.min() / max } else { 0.0 }
}

/// Below this `sigma_min / sigma_max` of the conditioned core a homography is near-singular.
pub const SINGULAR_RATIO: f64 = 1e-10;

impl Homography {
    /// From a plain row-major 3x3 matrix (`p_dst ~ m * [x, y, 1]`), with identity conditioning.
    /// The sign of `m` is kept, so [`Homography::w_at`] is positive where `m`'s own
    /// `m[2] . [x, y, 1]` is; for a matrix from elsewhere (OpenCV normalises `m[2][2] = 1`, which
    /// says nothing about the road side) call [`Homography::oriented_towards`] with a pixel known
    /// to be on the road before using it for [`footpoint`](mod@crate::footpoint).
    ///
    /// # Errors
    /// [`HomographyError::NotFinite`], [`HomographyError::NearSingular`].
    pub fn from_matrix(m: [[f64; 3]; 3]) -> Result<Self, HomographyError> {
        Self::from_parts(
            Conditioner::IDENTITY,
            to_m3(&m),
            Conditioner::IDENTITY,
            false,
        )
    }

    /// `orient`: flip the sign so that `w > 0` at the conditioned origin (the fit points'
    /// centroid); otherwise the sign of `core` is kept.
    fn from_parts(
        input: Conditioner,
        core: Matrix3<f64>,
        output: Conditioner,
        orient: bool,
    ) -> Result<Self, HomographyError> {
        for (index, v) in core.transpose().iter().enumerate() {
            if !v.is_finite() {
                return Err(HomographyError::NotFinite {
                    side: "matrix",
                    index,
                    value: *v,
                });
            }
        }
        let norm = core.norm();
        if !(norm > 0.0) {
            return Err(HomographyError::NearSingular { ratio: 0.0 });
        }
        let mut core = core / norm;
        if orient && core[(2, 2)] < 0.0 {
            core = -core;
        }
        let ratio = sv_ratio(&core);
        if !(ratio > SINGULAR_RATIO) {
            return Err(HomographyError::NearSingular { ratio });
        }
        Ok(Self {
            input,
            core: from_m3(&core),
            output,
        })
    }

    /// The identity map.
    #[must_use]
    pub fn identity() -> Self {
        Self {
            input: Conditioner::IDENTITY,
            core: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            output: Conditioner::IDENTITY,
        }
    }

    /// The composed matrix `T_out^-1 * core * T_in`, scaled so its `[2][2]` entry is 1 when that
    /// is non-zero. Evaluate it yourself only at moderate magnitudes (see the module docs).
    #[must_use]
    pub fn matrix(&self) -> [[f64; 3]; 3] {
        let m = self.output.inverse_matrix() * to_m3(&self.core) * self.input.matrix();
        let m = if m[(2, 2)].abs() > 0.0 {
            m / m[(2, 2)]
        } else {
            m
        };
        from_m3(&m)
    }

    /// The same map with its sign chosen so that [`Homography::w_at`] is positive at `p` (a point
    /// known to lie on the valid side of the vanishing line, e.g. a surveyed road pixel).
    #[must_use]
    pub fn oriented_towards(&self, p: [f64; 2]) -> Self {
        if self.w_at(p) < 0.0 {
            Self {
                core: self.core.map(|row| row.map(|v| -v)),
                ..*self
            }
        } else {
            *self
        }
    }

    /// The inverse map `src_from_dst` (sign-preserving: `w > 0` on the image of the side where
    /// this map has `w > 0`).
    ///
    /// # Errors
    /// [`HomographyError::NearSingular`] (cannot happen for a homography built by this crate,
    /// whose core is checked, but reported rather than assumed).
    pub fn inverse(&self) -> Result<Self, HomographyError> {
        let core = to_m3(&self.core);
        let inv = core
            .try_inverse()
            .ok_or(HomographyError::NearSingular { ratio: 0.0 })?;
        Self::from_parts(self.output, inv, self.input, false)
    }

    #[inline]
    fn core_apply(&self, q: [f64; 2]) -> (f64, f64, f64) {
        let h = &self.core;
        (
            h[0][0] * q[0] + h[0][1] * q[1] + h[0][2],
            h[1][0] * q[0] + h[1][1] * q[1] + h[1][2],
            h[2][0] * q[0] + h[2][1] * q[1] + h[2][2],
        )
    }

    /// The homogeneous scale `w` of the conditioned map at `p`: its sign tells on which side of
    /// the vanishing line `p` lies, zero on it. Fitted homographies are oriented so that `w > 0`
    /// at the centroid of their (inlier) fit points, i.e. on the side where those points lie: for
    /// `road_from_image`, below the horizon. [`Homography::inverse`] keeps the orientation;
    /// [`Homography::from_matrix`] keeps the given matrix's sign (see
    /// [`Homography::oriented_towards`]).
    #[must_use]
    pub fn w_at(&self, p: [f64; 2]) -> f64 {
        self.core_apply(self.input.forward(p)).2
    }

    /// Maps a point. `None` on the vanishing line (`w = 0`) or for non-finite input.
    #[must_use]
    #[inline]
    pub fn apply(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        let (x, y, w) = self.core_apply(self.input.forward(p));
        let out = self.output.backward([x / w, y / w]);
        (out[0].is_finite() && out[1].is_finite()).then_some(out)
    }

    /// Maps many points into `out` (cleared first); points on the vanishing line become NaN.
    pub fn apply_many(&self, pts: &[[f64; 2]], out: &mut Vec<[f64; 2]>) {
        out.clear();
        out.reserve(pts.len());
        // Fold the conditioners into the core for the hot loop, keeping the output shift
        // separate so large output magnitudes are added last (no cancellation).
        let h = to_m3(&self.core) * self.input.matrix();
        let s = 1.0 / self.output.scale;
        let (cx, cy) = (self.output.centre_x, self.output.centre_y);
        let (a, b, c) = (h[(0, 0)] * s, h[(0, 1)] * s, h[(0, 2)] * s);
        let (d, e, f) = (h[(1, 0)] * s, h[(1, 1)] * s, h[(1, 2)] * s);
        let (g, hh, i) = (h[(2, 0)], h[(2, 1)], h[(2, 2)]);
        // One pass over a slice iterator, so `extend` knows the length (no capacity check per
        // point) and writes each output once, and the branch-free body vectorises. Measured on
        // 1M points (the report's grid, 2-core EPYC, one core): 3.2 ms against 3.9-6.0 ms for
        // the former lock-step pairs through `flat_map` and 3.4-3.7 ms for explicit chunks of 8.
        out.extend(pts.iter().map(|p| {
            let inv = 1.0 / (g * p[0] + hh * p[1] + i);
            [
                (a * p[0] + b * p[1] + c) * inv + cx,
                (d * p[0] + e * p[1] + f) * inv + cy,
            ]
        }));
    }

    /// The 2x2 Jacobian `d dst / d src` at `p` (row-major: `[[du/dx, du/dy], [dv/dx, dv/dy]]`).
    /// `None` on the vanishing line.
    #[must_use]
    pub fn jacobian_at(&self, p: [f64; 2]) -> Option<[[f64; 2]; 2]> {
        let q = self.input.forward(p);
        let (x, y, w) = self.core_apply(q);
        if w == 0.0 || !w.is_finite() {
            return None;
        }
        let (u, v) = (x / w, y / w);
        let h = &self.core;
        // Chain rule: output scale^-1 * d(core)/dq * input scale.
        let k = self.input.scale / (self.output.scale * w);
        let j = [
            [k * (h[0][0] - u * h[2][0]), k * (h[0][1] - u * h[2][1])],
            [k * (h[1][0] - v * h[2][0]), k * (h[1][1] - v * h[2][1])],
        ];
        j.iter().flatten().all(|v| v.is_finite()).then_some(j)
    }

    /// Maps a point and its covariance to first order: `(H(p), J C J^T)`. `None` on the
    /// vanishing line.
    #[must_use]
    pub fn propagate(&self, p: [f64; 2], cov: &Cov2) -> Option<([f64; 2], Cov2)> {
        let q = self.apply(p)?;
        let j = self.jacobian_at(p)?;
        Some((q, sandwich(&j, cov)))
    }

    /// Forward reprojection error `|H src_i - dst_i|` per pair, destination units (infinite for
    /// a point on the vanishing line).
    #[must_use]
    pub fn residuals(&self, src: &[[f64; 2]], dst: &[[f64; 2]]) -> Vec<f64> {
        src.iter()
            .zip(dst)
            .map(|(s, d)| {
                self.apply(*s)
                    .map_or(f64::INFINITY, |p| (p[0] - d[0]).hypot(p[1] - d[1]))
            })
            .collect()
    }
}

/// `J C J^T` for 2x2 matrices, symmetrised.
#[must_use]
pub fn sandwich(j: &[[f64; 2]; 2], c: &Cov2) -> Cov2 {
    let jc = [
        [
            j[0][0] * c[0][0] + j[0][1] * c[1][0],
            j[0][0] * c[0][1] + j[0][1] * c[1][1],
        ],
        [
            j[1][0] * c[0][0] + j[1][1] * c[1][0],
            j[1][0] * c[0][1] + j[1][1] * c[1][1],
        ],
    ];
    let a = jc[0][0] * j[0][0] + jc[0][1] * j[0][1];
    let b = jc[0][0] * j[1][0] + jc[0][1] * j[1][1];
    let b2 = jc[1][0] * j[0][0] + jc[1][1] * j[0][1];
    let d = jc[1][0] * j[1][0] + jc[1][1] * j[1][1];
    let off = 0.5 * (b + b2);
    [[a, off], [off, d]]
}

/// RANSAC settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RansacConfig {
    /// Inlier threshold on the forward reprojection error, destination units (OpenCV's
    /// `ransacReprojThreshold`; default 3.0, meant for pixels: use centimetres-scale values such
    /// as 0.1 for `road_from_image` in metres).
    pub threshold: f64,
    /// Maximum number of minimal samples (default 2000, as OpenCV).
    pub max_iterations: usize,
    /// Stop early once a sample set of all inliers has been drawn with this probability
    /// (default 0.995, as OpenCV).
    pub confidence: f64,
    /// Seed of the ChaCha8 sampler: the same input and seed give the same result.
    pub seed: u64,
}

impl Default for RansacConfig {
    fn default() -> Self {
        Self {
            threshold: 3.0,
            max_iterations: 2000,
            confidence: 0.995,
            seed: 0,
        }
    }
}

/// Homography fit settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HomographyConfig {
    /// RANSAC for outliers; `None` fits all pairs.
    pub ransac: Option<RansacConfig>,
    /// Levenberg-Marquardt refinement of the reprojection error (default on).
    pub refine: bool,
    /// Refinement iteration limit (default 100).
    pub max_refine_iterations: usize,
}

impl Default for HomographyConfig {
    fn default() -> Self {
        Self {
            ransac: None,
            refine: true,
            max_refine_iterations: 100,
        }
    }
}

/// Quality on pairs that were not used in the fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HoldoutReport {
    /// Forward reprojection error per hold-out pair, destination units.
    pub residuals: Vec<f64>,
    /// Root mean square of `residuals`.
    pub rms: f64,
    /// Largest of `residuals`.
    pub max: f64,
}

/// A fitted homography with its diagnostics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HomographyFit {
    /// `dst_from_src`.
    pub homography: Homography,
    /// Which pairs the final fit used (all `true` without RANSAC).
    pub inliers: Vec<bool>,
    /// Forward reprojection error per pair, destination units.
    pub residuals: Vec<f64>,
    /// Root mean square residual over the inliers, destination units.
    pub rms_inlier_residual: f64,
    /// RANSAC samples drawn (0 without RANSAC).
    pub ransac_iterations: usize,
    /// Levenberg-Marquardt iterations run (0 without refinement).
    pub refine_iterations: usize,
    /// Hold-out quality, when hold-out pairs were given.
    pub holdout: Option<HoldoutReport>,
}

fn check_pairs(src: &[[f64; 2]], dst: &[[f64; 2]]) -> Result<(), HomographyError> {
    if src.len() != dst.len() {
        return Err(HomographyError::LengthMismatch {
            src_len: src.len(),
            dst_len: dst.len(),
        });
    }
    if src.len() < 4 {
        return Err(HomographyError::TooFewPairs {
            got: src.len(),
            need: 4,
        });
    }
    for (side, pts) in [("src", src), ("dst", dst)] {
        for (index, p) in pts.iter().enumerate() {
            for v in p {
                if !v.is_finite() {
                    return Err(HomographyError::NotFinite {
                        side,
                        index,
                        value: *v,
                    });
                }
            }
        }
    }
    Ok(())
}

/// Principal spreads of a point set: `(minor / major, major)`.
fn spread_ratio(pts: &[[f64; 2]]) -> (f64, f64) {
    let n = pts.len() as f64;
    let (sx, sy) = pts
        .iter()
        .fold((0.0, 0.0), |(a, b), p| (a + p[0], b + p[1]));
    let (cx, cy) = (sx / n, sy / n);
    let (mut xx, mut xy, mut yy) = (0.0, 0.0, 0.0);
    for p in pts {
        let (dx, dy) = (p[0] - cx, p[1] - cy);
        xx += dx * dx;
        xy += dx * dy;
        yy += dy * dy;
    }
    let tr = xx + yy;
    let disc = ((xx - yy).powi(2) + 4.0 * xy * xy).sqrt();
    let l1 = 0.5 * (tr + disc);
    let l2 = (0.5 * (tr - disc)).max(0.0);
    if l1 > 0.0 {
        ((l2 / l1).sqrt(), l1.sqrt())
    } else {
        (0.0, 0.0)
    }
}

/// Relative tolerance for duplicate and collinear points.
const GEOM_EPS: f64 = 1e-9;

fn check_geometry(side: &'static str, pts: &[[f64; 2]]) -> Result<(), HomographyError> {
    let (ratio, major) = spread_ratio(pts);
    // Duplicates (O(n^2), fine for calibration-sized sets; large sets skip the scan).
    if pts.len() <= 2000 {
        for i in 0..pts.len() {
            for j in i + 1..pts.len() {
                let d = (pts[i][0] - pts[j][0]).hypot(pts[i][1] - pts[j][1]);
                if d <= GEOM_EPS * major.max(f64::MIN_POSITIVE) {
                    return Err(HomographyError::DuplicatePoints {
                        side,
                        first: i,
                        second: j,
                        distance: d,
                    });
                }
            }
        }
    }
    if ratio < 1e-7 {
        return Err(HomographyError::Collinear { side, ratio });
    }
    if pts.len() == 4 {
        for skip in 0..4 {
            let tri: Vec<[f64; 2]> = (0..4).filter(|k| *k != skip).map(|k| pts[k]).collect();
            let (r, _) = spread_ratio(&tri);
            if r < 1e-7 {
                return Err(HomographyError::Collinear { side, ratio: r });
            }
        }
    }
    Ok(())
}

/// Normalised DLT on already conditioned points; returns the core and `sigma_8 / sigma_1`.
fn dlt_core(src: &[[f64; 2]], dst: &[[f64; 2]]) -> Result<Matrix3<f64>, HomographyError> {
    let rows = (2 * src.len()).max(9);
    let mut a = DMatrix::<f64>::zeros(rows, 9);
    for (k, (s, d)) in src.iter().zip(dst).enumerate() {
        let (x, y, u, v) = (s[0], s[1], d[0], d[1]);
        let r = 2 * k;
        a.row_mut(r)
            .copy_from_slice(&[-x, -y, -1.0, 0.0, 0.0, 0.0, u * x, u * y, u]);
        a.row_mut(r + 1)
            .copy_from_slice(&[0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v]);
    }
    let svd = a.svd(false, true);
    let vt = svd.v_t.ok_or(HomographyError::Degenerate { ratio: 0.0 })?;
    let sv = &svd.singular_values;
    let mut order: Vec<usize> = (0..sv.len()).collect();
    order.sort_by(|i, j| sv[*j].total_cmp(&sv[*i]));
    let largest = sv[order[0]];
    let second_smallest = sv[order[7]];
    let ratio = if largest > 0.0 {
        second_smallest / largest
    } else {
        0.0
    };
    if !(ratio > 1e-10) {
        return Err(HomographyError::Degenerate { ratio });
    }
    let h = vt.row(order[8]);
    Ok(Matrix3::new(
        h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8],
    ))
}

/// Normalised DLT from at least 4 pairs, without refinement.
///
/// # Errors
/// [`HomographyError::TooFewPairs`], [`HomographyError::LengthMismatch`],
/// [`HomographyError::NotFinite`], [`HomographyError::DuplicatePoints`],
/// [`HomographyError::Collinear`], [`HomographyError::Degenerate`],
/// [`HomographyError::NearSingular`].
pub fn fit_dlt(src: &[[f64; 2]], dst: &[[f64; 2]]) -> Result<Homography, HomographyError> {
    check_pairs(src, dst)?;
    check_geometry("src", src)?;
    check_geometry("dst", dst)?;
    let (cs, cd) = conditioners(src, dst)?;
    let ns: Vec<_> = src.iter().map(|p| cs.forward(*p)).collect();
    let nd: Vec<_> = dst.iter().map(|p| cd.forward(*p)).collect();
    Homography::from_parts(cs, dlt_core(&ns, &nd)?, cd, true)
}

fn conditioners(
    src: &[[f64; 2]],
    dst: &[[f64; 2]],
) -> Result<(Conditioner, Conditioner), HomographyError> {
    let cs = Conditioner::hartley(src).ok_or(HomographyError::Collinear {
        side: "src",
        ratio: 0.0,
    })?;
    let cd = Conditioner::hartley(dst).ok_or(HomographyError::Collinear {
        side: "dst",
        ratio: 0.0,
    })?;
    Ok((cs, cd))
}

/// Fits `dst_from_src` (see the module docs for the steps).
///
/// # Errors
/// As [`fit_dlt`], plus [`HomographyError::TooFewInliers`] and [`HomographyError::BadConfig`].
pub fn fit_homography(
    src: &[[f64; 2]],
    dst: &[[f64; 2]],
    config: &HomographyConfig,
) -> Result<HomographyFit, HomographyError> {
    fit_homography_with_holdout(src, dst, &[], &[], config)
}

/// As [`fit_homography`], and reports the residuals on hold-out pairs that the fit does not see.
///
/// # Errors
/// As [`fit_homography`]; [`HomographyError::LengthMismatch`] / [`HomographyError::NotFinite`]
/// for bad hold-out lists.
pub fn fit_homography_with_holdout(
    src: &[[f64; 2]],
    dst: &[[f64; 2]],
    holdout_src: &[[f64; 2]],
    holdout_dst: &[[f64; 2]],
    config: &HomographyConfig,
) -> Result<HomographyFit, HomographyError> {
    check_pairs(src, dst)?;
    if holdout_src.len() != holdout_dst.len() {
        return Err(HomographyError::LengthMismatch {
            src_len: holdout_src.len(),
            dst_len: holdout_dst.len(),
        });
    }
    for (side, pts) in [("holdout_src", holdout_src), ("holdout_dst", holdout_dst)] {
        if let Some((index, v)) = pts
            .iter()
            .enumerate()
            .find_map(|(i, p)| p.iter().find(|v| !v.is_finite()).map(|v| (i, *v)))
        {
            return Err(HomographyError::NotFinite {
                side,
                index,
                value: v,
            });
        }
    }
    if config.ransac.is_none() {
        check_geometry("src", src)?;
        check_geometry("dst", dst)?;
    }
    let (cs, cd) = conditioners(src, dst)?;
    let ns: Vec<_> = src.iter().map(|p| cs.forward(*p)).collect();
    let nd: Vec<_> = dst.iter().map(|p| cd.forward(*p)).collect();

    let (mut inliers, ransac_iterations) = match &config.ransac {
        None => (vec![true; src.len()], 0),
        Some(r) => ransac(&ns, &nd, r, cd.scale)?,
    };
    let pick = |mask: &[bool], pts: &[[f64; 2]]| -> Vec<[f64; 2]> {
        pts.iter()
            .zip(mask)
            .filter(|(_, m)| **m)
            .map(|(p, _)| *p)
            .collect()
    };
    let mut core = dlt_core(&pick(&inliers, &ns), &pick(&inliers, &nd))?;
    let mut refine_iterations = 0;
    if let Some(r) = &config.ransac {
        // Re-select the inliers of the all-inlier DLT before refining.
        let thr = r.threshold * cd.scale;
        let again: Vec<bool> = ns
            .iter()
            .zip(&nd)
            .map(|(s, d)| core_err2(&core, *s, *d) < thr * thr)
            .collect();
        if again.iter().filter(|m| **m).count() >= 4 {
            inliers = again;
            core = dlt_core(&pick(&inliers, &ns), &pick(&inliers, &nd))?;
        }
    }
    if config.refine {
        let (c, it) = refine_lm(
            &core,
            &pick(&inliers, &ns),
            &pick(&inliers, &nd),
            config.max_refine_iterations,
        );
        core = c;
        refine_iterations = it;
    }
    let homography = Homography::from_parts(cs, core, cd, true)?;
    let residuals = homography.residuals(src, dst);
    let rms_inlier_residual = rms(residuals
        .iter()
        .zip(&inliers)
        .filter(|(_, m)| **m)
        .map(|(r, _)| *r));
    let holdout = (!holdout_src.is_empty()).then(|| {
        let residuals = homography.residuals(holdout_src, holdout_dst);
        HoldoutReport {
            rms: rms(residuals.iter().copied()),
            max: residuals.iter().copied().fold(0.0, f64::max),
            residuals,
        }
    });
    tracing::debug!(
        pairs = src.len(),
        inliers = inliers.iter().filter(|m| **m).count(),
        ransac_iterations,
        refine_iterations,
        rms_inlier_residual,
        "homography fitted"
    );
    Ok(HomographyFit {
        homography,
        inliers,
        residuals,
        rms_inlier_residual,
        ransac_iterations,
        refine_iterations,
        holdout,
    })
}

fn rms(it: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = it.fold((0.0, 0usize), |(s, n), r| (s + r * r, n + 1));
    if n == 0 { 0.0 } else { (s / n as f64).sqrt() }
}

#[inline]
fn core_err2(h: &Matrix3<f64>, s: [f64; 2], d: [f64; 2]) -> f64 {
    let x = h[(0, 0)] * s[0] + h[(0, 1)] * s[1] + h[(0, 2)];
    let y = h[(1, 0)] * s[0] + h[(1, 1)] * s[1] + h[(1, 2)];
    let w = h[(2, 0)] * s[0] + h[(2, 1)] * s[1] + h[(2, 2)];
    let (dx, dy) = (x / w - d[0], y / w - d[1]);
    let e = dx * dx + dy * dy;
    if e.is_nan() { f64::INFINITY } else { e }
}

fn cross3(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// Whether a minimal sample is usable: no three points collinear on either side and the
/// orientations of all four triangles either all kept or all flipped (a homography that maps
/// the four points in front of the camera cannot mix them).
fn sample_ok(s: &[[f64; 2]; 4], d: &[[f64; 2]; 4]) -> bool {
    const TRI: [[usize; 3]; 4] = [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]];
    let mut negative = 0;
    for t in TRI {
        let a = cross3(s[t[0]], s[t[1]], s[t[2]]);
        let b = cross3(d[t[0]], d[t[1]], d[t[2]]);
        // Conditioned coordinates are O(1): an absolute tolerance is meaningful.
        if a.abs() < 1e-6 || b.abs() < 1e-6 {
            return false;
        }
        if (a > 0.0) != (b > 0.0) {
            negative += 1;
        }
    }
    negative == 0 || negative == 4
}

/// Exact homography through 4 conditioned pairs (h33 = 1), via an 8x8 LU solve.
fn minimal_solve(s: &[[f64; 2]; 4], d: &[[f64; 2]; 4]) -> Option<Matrix3<f64>> {
    let mut a = SMatrix::<f64, 8, 8>::zeros();
    let mut b = SVector::<f64, 8>::zeros();
    for k in 0..4 {
        let (x, y, u, v) = (s[k][0], s[k][1], d[k][0], d[k][1]);
        let r = 2 * k;
        a[(r, 0)] = x;
        a[(r, 1)] = y;
        a[(r, 2)] = 1.0;
        a[(r, 6)] = -u * x;
        a[(r, 7)] = -u * y;
        b[r] = u;
        a[(r + 1, 3)] = x;
        a[(r + 1, 4)] = y;
        a[(r + 1, 5)] = 1.0;
        a[(r + 1, 6)] = -v * x;
        a[(r + 1, 7)] = -v * y;
        b[r + 1] = v;
    }
    let h = a.lu().solve(&b)?;
    let m = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0);
    (m.iter().all(|v| v.is_finite()) && sv_ratio(&m) > SINGULAR_RATIO).then_some(m)
}

fn ransac(
    ns: &[[f64; 2]],
    nd: &[[f64; 2]],
    cfg: &RansacConfig,
    dst_scale: f64,
) -> Result<(Vec<bool>, usize), HomographyError> {
    if !(cfg.threshold > 0.0 && cfg.threshold.is_finite()) {
        return Err(HomographyError::BadConfig {
            field: "ransac.threshold",
            value: cfg.threshold,
            reason: "must be positive and finite",
        });
    }
    if !(cfg.confidence > 0.0 && cfg.confidence < 1.0) {
        return Err(HomographyError::BadConfig {
            field: "ransac.confidence",
            value: cfg.confidence,
            reason: "must be in (0, 1)",
        });
    }
    let n = ns.len();
    let thr2 = (cfg.threshold * dst_scale).powi(2);
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut best_count = 0usize;
    let mut best_cost = f64::INFINITY;
    let mut best_mask = vec![false; n];
    let mut mask = vec![false; n];
    let mut needed = cfg.max_iterations;
    let mut it = 0;
    // Bound the draws of degenerate samples too, so a hopeless input cannot spin.
    let mut draws = 0usize;
    let max_draws = cfg.max_iterations.saturating_mul(10).max(100);
    while it < needed && draws < max_draws {
        draws += 1;
        let mut idx = [0usize; 4];
        let mut k = 0;
        while k < 4 {
            let c = rng.gen_range(0..n);
            if !idx[..k].contains(&c) {
                idx[k] = c;
                k += 1;
            }
        }
        let s = idx.map(|i| ns[i]);
        let d = idx.map(|i| nd[i]);
        if !sample_ok(&s, &d) {
            continue;
        }
        it += 1;
        let Some(h) = minimal_solve(&s, &d) else {
            continue;
        };
        let mut count = 0;
        let mut cost = 0.0;
        for ((m, s), d) in mask.iter_mut().zip(ns).zip(nd) {
            let e = core_err2(&h, *s, *d);
            *m = e < thr2;
            if *m {
                count += 1;
                cost += e;
            }
        }
        if count > best_count || (count == best_count && cost < best_cost) {
            best_count = count;
            best_cost = cost;
            best_mask.copy_from_slice(&mask);
            let w = count as f64 / n as f64;
            let p_good = w.powi(4);
            if p_good >= 1.0 {
                needed = it;
            } else if p_good > 0.0 {
                let k = (1.0 - cfg.confidence).ln() / (1.0 - p_good).ln();
                let k = if k.is_finite() {
                    k.ceil() as usize
                } else {
                    needed
                };
                needed = needed.min(k.max(1));
            }
        }
    }
    if best_count < 4 {
        return Err(HomographyError::TooFewInliers {
            inliers: best_count,
            need: 4,
            threshold: cfg.threshold,
        });
    }
    Ok((best_mask, it))
}

/// Levenberg-Marquardt on the forward reprojection error in conditioned coordinates (8
/// parameters, `h33` fixed at its current value). Returns the refined core and the iterations.
fn refine_lm(
    h0: &Matrix3<f64>,
    src: &[[f64; 2]],
    dst: &[[f64; 2]],
    max_iterations: usize,
) -> (Matrix3<f64>, usize) {
    // Scale so h33 = 1 (the conditioned centroid maps near the conditioned centroid, so h33 is
    // far from 0; when it is not, refinement is skipped).
    if h0[(2, 2)].abs() < 1e-8 * h0.norm() {
        tracing::warn!("homography refinement skipped: h33 is near zero in conditioned form");
        return (*h0, 0);
    }
    let h0 = h0 / h0[(2, 2)];
    // Row-major parameters h11..h32.
    let mut p = SVector::<f64, 8>::from_column_slice(&[
        h0[(0, 0)],
        h0[(0, 1)],
        h0[(0, 2)],
        h0[(1, 0)],
        h0[(1, 1)],
        h0[(1, 2)],
        h0[(2, 0)],
        h0[(2, 1)],
    ]);
    let to_h =
        |p: &SVector<f64, 8>| Matrix3::new(p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], 1.0);
    let cost = |p: &SVector<f64, 8>| {
        let h = to_h(p);
        src.iter()
            .zip(dst)
            .map(|(s, d)| core_err2(&h, *s, *d))
            .sum::<f64>()
    };
    let mut c = cost(&p);
    let mut lambda = 1e-3;
    let mut it = 0;
    while it < max_iterations {
        it += 1;
        let mut jtj = SMatrix::<f64, 8, 8>::zeros();
        let mut jtr = SVector::<f64, 8>::zeros();
        for (s, d) in src.iter().zip(dst) {
            let (x, y) = (s[0], s[1]);
            let w = p[6] * x + p[7] * y + 1.0;
            let u = (p[0] * x + p[1] * y + p[2]) / w;
            let v = (p[3] * x + p[4] * y + p[5]) / w;
            let ju = SVector::<f64, 8>::from_column_slice(&[
                x / w,
                y / w,
                1.0 / w,
                0.0,
                0.0,
                0.0,
                -u * x / w,
                -u * y / w,
            ]);
            let jv = SVector::<f64, 8>::from_column_slice(&[
                0.0,
                0.0,
                0.0,
                x / w,
                y / w,
                1.0 / w,
                -v * x / w,
                -v * y / w,
            ]);
            jtj += ju * ju.transpose() + jv * jv.transpose();
            jtr += ju * (u - d[0]) + jv * (v - d[1]);
        }
        let mut improved = false;
        for _ in 0..10 {
            let mut a = jtj;
            for k in 0..8 {
                a[(k, k)] += lambda * jtj[(k, k)].max(1e-12);
            }
            let Some(step) = a.cholesky().map(|ch| ch.solve(&(-jtr))) else {
                lambda *= 10.0;
                continue;
            };
            let q = p + step;
            let cq = cost(&q);
            if cq.is_finite() && cq <= c {
                let rel = (c - cq) / c.max(f64::MIN_POSITIVE);
                let small_step = step.norm() <= 1e-14 * (p.norm() + 1e-14);
                p = q;
                c = cq;
                lambda = (lambda / 10.0).max(1e-12);
                improved = !(rel < 1e-14 || small_step);
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    (to_h(&p), it)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A realistic road_from_image: 1920x1080 camera looking down a road.
    fn truth() -> Homography {
        Homography::from_matrix([
            [0.0123, -0.0021, 3.1],
            [0.0004, -0.0951, 101.0],
            [0.00002, -0.0021, 1.0],
        ])
        .unwrap()
    }

    #[test]
    fn inverse_and_jacobian() {
        let h = truth();
        let inv = h.inverse().unwrap();
        for p in [[100.0, 900.0], [960.0, 700.0], [1800.0, 1000.0]] {
            let q = h.apply(p).unwrap();
            let back = inv.apply(q).unwrap();
            assert!((back[0] - p[0]).abs() < 1e-8 && (back[1] - p[1]).abs() < 1e-8);
            // Jacobian against central differences.
            let j = h.jacobian_at(p).unwrap();
            let eps = 1e-3;
            for k in 0..2 {
                let mut a = p;
                let mut b = p;
                a[k] += eps;
                b[k] -= eps;
                let (qa, qb) = (h.apply(a).unwrap(), h.apply(b).unwrap());
                for r in 0..2 {
                    let fd = (qa[r] - qb[r]) / (2.0 * eps);
                    assert!(
                        (fd - j[r][k]).abs() < 1e-6 * (1.0 + fd.abs()),
                        "J[{r}][{k}]"
                    );
                }
            }
            let (_, c) = h.propagate(p, &[[1.0, 0.0], [0.0, 1.0]]).unwrap();
            assert!(trajx_core::check_cov2("c", &c).is_ok());
            assert!((c[0][0] - (j[0][0].powi(2) + j[0][1].powi(2))).abs() < 1e-12);
        }
        // The composed matrix is the same map.
        let m = Homography::from_matrix(h.inverse().unwrap().inverse().unwrap().matrix()).unwrap();
        let q = m.apply([960.0, 700.0]).unwrap();
        let r = h.apply([960.0, 700.0]).unwrap();
        assert!((q[0] - r[0]).abs() < 1e-9 && (q[1] - r[1]).abs() < 1e-9);
        let mut out = Vec::new();
        let pts = [[100.0, 900.0], [960.0, 700.0]];
        h.apply_many(&pts, &mut out);
        for (p, q) in pts.iter().zip(&out) {
            let r = h.apply(*p).unwrap();
            assert!((r[0] - q[0]).abs() < 1e-9 && (r[1] - q[1]).abs() < 1e-9);
        }
    }

    #[test]
    fn orientation_marks_the_fitted_side() {
        let h = truth();
        // The vanishing line of `truth` is 0.00002 u - 0.0021 v + 1 = 0, near v = 476 + u / 105.
        let road = [960.0, 900.0];
        let sky = [960.0, 100.0];
        let oriented = h.oriented_towards(road);
        assert!(oriented.w_at(road) > 0.0 && oriented.w_at(sky) < 0.0);
        assert_eq!(oriented.apply(road), h.apply(road));
        let flipped = h.oriented_towards(sky);
        assert!(flipped.w_at(road) < 0.0);
        // Fits are oriented towards their points; the inverse keeps it.
        let src = [
            [200.0, 1000.0],
            [1700.0, 1000.0],
            [1100.0, 600.0],
            [800.0, 620.0],
        ];
        let dst: Vec<_> = src.iter().map(|p| h.apply(*p).unwrap()).collect();
        let fit = fit_dlt(&src, &dst).unwrap();
        assert!(fit.w_at(road) > 0.0 && fit.w_at(sky) < 0.0);
        let inv = fit.inverse().unwrap();
        assert!(inv.w_at(fit.apply(road).unwrap()) > 0.0);
    }

    #[test]
    fn typed_errors() {
        let sq = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let e = fit_dlt(&sq[..3], &sq[..3]).unwrap_err();
        assert!(
            matches!(e, HomographyError::TooFewPairs { got: 3, need: 4 }),
            "{e}"
        );
        let line = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0], [5.0, 5.0]];
        let e = fit_dlt(&line, &line).unwrap_err();
        assert!(
            matches!(e, HomographyError::Collinear { side: "src", .. }),
            "{e}"
        );
        let three = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [0.0, 1.0]];
        let e = fit_dlt(&three, &sq).unwrap_err();
        assert!(matches!(e, HomographyError::Collinear { .. }), "{e}");
        let dup = [[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [3.0, 7.0]];
        let e = fit_dlt(&dup, &dup).unwrap_err();
        assert!(
            matches!(
                e,
                HomographyError::DuplicatePoints {
                    side: "src",
                    first: 1,
                    second: 2,
                    ..
                }
            ),
            "{e}"
        );
        let mut nan = sq;
        nan[2][1] = f64::NAN;
        let e = fit_dlt(&nan, &sq).unwrap_err();
        assert!(
            matches!(
                e,
                HomographyError::NotFinite {
                    side: "src",
                    index: 2,
                    ..
                }
            ),
            "{e}"
        );
        let e = Homography::from_matrix([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 0.0, 1.0]])
            .unwrap_err();
        assert!(matches!(e, HomographyError::NearSingular { .. }), "{e}");
        // Collapsing the square onto a line: the destination is collinear.
        let flat = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]];
        let e = fit_dlt(&sq, &flat).unwrap_err();
        assert!(
            matches!(e, HomographyError::Collinear { side: "dst", .. }),
            "{e}"
        );
        let e = fit_dlt(&sq, &sq[..]).map(|_| ());
        assert!(e.is_ok());
        assert!(matches!(
            fit_dlt(&sq, &sq[..3]),
            Err(HomographyError::LengthMismatch { .. })
        ));
    }

    #[test]
    fn exact_four_point_fit_and_holdout() {
        let h = truth();
        let src = [
            [200.0, 1000.0],
            [1700.0, 1000.0],
            [1100.0, 600.0],
            [800.0, 620.0],
        ];
        let dst: Vec<_> = src.iter().map(|p| h.apply(*p).unwrap()).collect();
        let hold = [[960.0, 800.0], [300.0, 900.0]];
        let hold_dst: Vec<_> = hold.iter().map(|p| h.apply(*p).unwrap()).collect();
        let fit =
            fit_homography_with_holdout(&src, &dst, &hold, &hold_dst, &HomographyConfig::default())
                .unwrap();
        let report = fit.holdout.unwrap();
        assert!(report.max < 1e-8, "{report:?}");
        assert!(fit.rms_inlier_residual < 1e-9);
    }

    proptest! {
        #[test]
        fn inverse_law(x in 0.0..1920.0f64, y in 560.0..1080.0f64) {
            let h = truth();
            let q = h.apply([x, y]).unwrap();
            let back = h.inverse().unwrap().apply(q).unwrap();
            prop_assert!((back[0] - x).abs() < 1e-7 && (back[1] - y).abs() < 1e-7);
            let twice = h.inverse().unwrap().inverse().unwrap().apply([x, y]).unwrap();
            prop_assert!((twice[0] - q[0]).abs() < 1e-9 * (1.0 + q[0].abs()));
        }
    }
}
