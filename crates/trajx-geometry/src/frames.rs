//! Rigid and similarity transforms between the frames of a site (paper Fig. 3), and their fits
//! from point correspondences.
//!
//! Transforms are named `b_from_a` and applied as `p_b = b_from_a * p_a`; composition reads
//! right to left: `c_from_a = c_from_b * b_from_a`.
//!
//! Points and free vectors are kept apart as types: a [`Point2`] is moved by the translation of a
//! transform, a [`Vector2`] (a velocity, a displacement) only by its rotation (and scale). The
//! `[f64; 2]` helpers [`Pose2::transform_point`] and [`Pose2::transform_vector`] do the same on
//! the plain arrays of `trajx-core`. Covariances of a point are rotated as `R C R^T` (times `s^2`
//! for a similarity).
//!
//! * [`Pose2`]: SE(2), e.g. `setup_from_road`, `map_from_setup`.
//! * [`Pose3`]: SE(3) with roll/pitch/yaw (`R = Rz(yaw) * Ry(pitch) * Rx(roll)`), e.g. a sensor
//!   mount pose `setup_from_radar` or a camera's `camera_from_setup`.
//! * [`Similarity2`]: scale, rotation and translation in the plane.
//! * [`fit_rigid2`] / [`fit_similarity2`]: least-squares fits (Umeyama 1991) of `dst_from_src`.

use std::ops::Mul;

use nalgebra::{Matrix2, Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};
use trajx_core::Cov2;

/// Errors of the frame transforms and their fits.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrameError {
    /// The two point lists of a fit differ in length.
    #[error("point lists differ in length: {src_len} source points, {dst_len} destination points")]
    LengthMismatch {
        /// Number of source points.
        src_len: usize,
        /// Number of destination points.
        dst_len: usize,
    },
    /// Not enough correspondences for the fit.
    #[error("{got} point pairs given, the fit needs at least {need}")]
    TooFewPoints {
        /// Pairs given.
        got: usize,
        /// Pairs needed.
        need: usize,
    },
    /// A coordinate or parameter is NaN or infinite.
    #[error("{what} is not finite: {value}")]
    NotFinite {
        /// Which value (e.g. `src[3].x`).
        what: String,
        /// The value.
        value: f64,
    },
    /// The points do not determine the transform (all coincident, or the cross-covariance
    /// vanishes so the rotation is undefined).
    #[error(
        "degenerate correspondences: source spread {src_spread_m:.3e} m, destination spread \
         {dst_spread_m:.3e} m, cross-covariance norm {cross_norm:.3e}; the rotation is undefined"
    )]
    Degenerate {
        /// RMS distance of the source points from their centroid.
        src_spread_m: f64,
        /// RMS distance of the destination points from their centroid.
        dst_spread_m: f64,
        /// Norm of the (normalised) cross-covariance that fixes the rotation.
        cross_norm: f64,
    },
    /// A 3x3 matrix that is not (close to) a rotation: singular or a reflection.
    #[error("not a rotation matrix: determinant {determinant}")]
    NotARotation {
        /// Its determinant (a rotation has +1).
        determinant: f64,
    },
    /// A similarity scale that is not strictly positive.
    #[error("similarity scale must be positive and finite, got {scale}")]
    BadScale {
        /// The scale.
        scale: f64,
    },
}

/// Wraps an angle to `(-pi, pi]` (trajx-core's, the one definition of every crate).
pub use trajx_core::wrap_angle;

/// A point of the plane in some frame, metres.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point2 {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
}

/// A free vector of the plane (displacement, velocity): moved by rotations, not translations.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector2 {
    /// x component.
    pub x: f64,
    /// y component.
    pub y: f64,
}

impl Point2 {
    /// A point from its coordinates.
    #[must_use]
    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }
    /// As `[x, y]`.
    #[must_use]
    pub const fn to_array(self) -> [f64; 2] {
        [self.x, self.y]
    }
}

impl Vector2 {
    /// A vector from its components.
    #[must_use]
    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }
    /// As `[x, y]`.
    #[must_use]
    pub const fn to_array(self) -> [f64; 2] {
        [self.x, self.y]
    }
    /// Euclidean length.
    #[must_use]
    pub fn norm(self) -> f64 {
        self.x.hypot(self.y)
    }
}

impl From<[f64; 2]> for Point2 {
    fn from(p: [f64; 2]) -> Self {
        Self::new(p[0], p[1])
    }
}
impl From<[f64; 2]> for Vector2 {
    fn from(v: [f64; 2]) -> Self {
        Self::new(v[0], v[1])
    }
}
impl std::ops::Sub for Point2 {
    type Output = Vector2;
    fn sub(self, rhs: Self) -> Vector2 {
        Vector2::new(self.x - rhs.x, self.y - rhs.y)
    }
}
impl std::ops::Add<Vector2> for Point2 {
    type Output = Self;
    fn add(self, rhs: Vector2) -> Self {
        Self::new(self.x + rhs.x, self.y + rhs.y)
    }
}

/// Rotates a 2x2 covariance: `R C R^T` for the rotation by `yaw_rad`.
#[must_use]
pub fn rotate_cov2(cov: &Cov2, yaw_rad: f64) -> Cov2 {
    let (s, c) = yaw_rad.sin_cos();
    let r = Matrix2::new(c, -s, s, c);
    let m = Matrix2::new(cov[0][0], cov[0][1], cov[1][0], cov[1][1]);
    let out = r * m * r.transpose();
    // Symmetrise: rounding must not make the result fail `check_cov2`.
    let off = 0.5 * (out[(0, 1)] + out[(1, 0)]);
    [[out[(0, 0)], off], [off, out[(1, 1)]]]
}

/// A rigid transform of the plane, SE(2): rotation by `yaw_rad` (counter-clockwise), then
/// translation by `(x_m, y_m)`. As `b_from_a`, `(x_m, y_m)` is the origin of frame `a` seen in
/// frame `b` and `yaw_rad` the angle of `a`'s x axis in `b`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose2 {
    /// Translation x, metres.
    pub x_m: f64,
    /// Translation y, metres.
    pub y_m: f64,
    /// Rotation, radians, counter-clockwise.
    pub yaw_rad: f64,
}

impl Default for Pose2 {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Pose2 {
    /// The identity.
    pub const IDENTITY: Self = Self {
        x_m: 0.0,
        y_m: 0.0,
        yaw_rad: 0.0,
    };

    /// From translation and rotation (the yaw is kept as given; [`Pose2::compose`] and
    /// [`Pose2::inverse`] wrap their results to `(-pi, pi]`).
    #[must_use]
    pub const fn new(x_m: f64, y_m: f64, yaw_rad: f64) -> Self {
        Self { x_m, y_m, yaw_rad }
    }

    /// As [`Pose2::new`], checking the numbers are finite.
    ///
    /// # Errors
    /// [`FrameError::NotFinite`] naming the field.
    pub fn try_new(x_m: f64, y_m: f64, yaw_rad: f64) -> Result<Self, FrameError> {
        check_finite("x_m", x_m)?;
        check_finite("y_m", y_m)?;
        check_finite("yaw_rad", yaw_rad)?;
        Ok(Self::new(x_m, y_m, yaw_rad))
    }

    /// The inverse: `a_from_b` for `self = b_from_a`.
    #[must_use]
    pub fn inverse(&self) -> Self {
        let (s, c) = self.yaw_rad.sin_cos();
        // R^T * (-t)
        Self::new(
            -(c * self.x_m + s * self.y_m),
            -(-s * self.x_m + c * self.y_m),
            wrap_angle(-self.yaw_rad),
        )
    }

    /// `self * a_from_x`: for `self = b_from_a`, gives `b_from_x`.
    #[must_use]
    pub fn compose(&self, a_from_x: &Self) -> Self {
        let [x, y] = self.transform_point([a_from_x.x_m, a_from_x.y_m]);
        Self::new(x, y, wrap_angle(self.yaw_rad + a_from_x.yaw_rad))
    }

    /// Maps a point: rotation then translation.
    #[must_use]
    pub fn transform_point(&self, p: [f64; 2]) -> [f64; 2] {
        let [x, y] = self.transform_vector(p);
        [x + self.x_m, y + self.y_m]
    }

    /// Maps a free vector (velocity, displacement): rotation only.
    #[must_use]
    pub fn transform_vector(&self, v: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.yaw_rad.sin_cos();
        [c * v[0] - s * v[1], s * v[0] + c * v[1]]
    }

    /// Maps a point's (or vector's) covariance: `R C R^T`.
    #[must_use]
    pub fn transform_cov(&self, cov: &Cov2) -> Cov2 {
        rotate_cov2(cov, self.yaw_rad)
    }

    /// Maps a heading angle (radians, counter-clockwise from x) into the target frame, wrapped.
    #[must_use]
    pub fn transform_heading(&self, heading_rad: f64) -> f64 {
        wrap_angle(heading_rad + self.yaw_rad)
    }

    /// The homogeneous 3x3 matrix `[[R, t], [0, 1]]`.
    #[must_use]
    pub fn to_matrix(&self) -> [[f64; 3]; 3] {
        let (s, c) = self.yaw_rad.sin_cos();
        [[c, -s, self.x_m], [s, c, self.y_m], [0.0, 0.0, 1.0]]
    }
}

impl Mul for Pose2 {
    type Output = Self;
    fn mul(self, rhs: Self) -> Self {
        self.compose(&rhs)
    }
}
impl Mul<Point2> for Pose2 {
    type Output = Point2;
    fn mul(self, p: Point2) -> Point2 {
        self.transform_point(p.to_array()).into()
    }
}
impl Mul<Vector2> for Pose2 {
    type Output = Vector2;
    fn mul(self, v: Vector2) -> Vector2 {
        self.transform_vector(v.to_array()).into()
    }
}

fn check_finite(what: &str, value: f64) -> Result<(), FrameError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(FrameError::NotFinite {
            what: what.to_owned(),
            value,
        })
    }
}

/// A rigid transform of space, SE(3), given as a translation and roll/pitch/yaw.
///
/// The rotation is `R = Rz(yaw) * Ry(pitch) * Rx(roll)` (intrinsic z-y'-x'', the usual
/// vehicle/sensor convention): as `setup_from_sensor`, the sensor is first yawed, then pitched,
/// then rolled about its own axes. Internally the rotation matrix is kept, so composition is exact
/// and does not go through the angles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose3 {
    rotation: Matrix3<f64>,
    translation: Vector3<f64>,
}

/// The serialised form of a [`Pose3`]: translation in metres, angles in radians.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose3Params {
    /// Translation x, metres.
    pub x_m: f64,
    /// Translation y, metres.
    pub y_m: f64,
    /// Translation z, metres.
    pub z_m: f64,
    /// Roll about x, radians.
    pub roll_rad: f64,
    /// Pitch about y, radians.
    pub pitch_rad: f64,
    /// Yaw about z, radians.
    pub yaw_rad: f64,
}

impl Serialize for Pose3 {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.params().serialize(s)
    }
}
impl<'de> Deserialize<'de> for Pose3 {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let p = Pose3Params::deserialize(d)?;
        Ok(Self::from_params(&p))
    }
}

impl Default for Pose3 {
    fn default() -> Self {
        Self::identity()
    }
}

impl Pose3 {
    /// The identity.
    #[must_use]
    pub fn identity() -> Self {
        Self {
            rotation: Matrix3::identity(),
            translation: Vector3::zeros(),
        }
    }

    /// From translation (metres) and roll/pitch/yaw (radians), see the type docs.
    #[must_use]
    pub fn from_xyz_rpy(
        x_m: f64,
        y_m: f64,
        z_m: f64,
        roll_rad: f64,
        pitch_rad: f64,
        yaw_rad: f64,
    ) -> Self {
        let r = Rotation3::from_euler_angles(roll_rad, pitch_rad, yaw_rad);
        Self {
            rotation: *r.matrix(),
            translation: Vector3::new(x_m, y_m, z_m),
        }
    }

    /// From the serialised parameters.
    #[must_use]
    pub fn from_params(p: &Pose3Params) -> Self {
        Self::from_xyz_rpy(p.x_m, p.y_m, p.z_m, p.roll_rad, p.pitch_rad, p.yaw_rad)
    }

    /// From a row-major rotation matrix and a translation. The matrix is re-orthonormalised
    /// (nearest rotation by SVD), so small rounding in the input is tolerated.
    ///
    /// # Errors
    /// [`FrameError::NotFinite`] for NaN/infinite entries, [`FrameError::NotARotation`] when the
    /// matrix is singular or a reflection.
    pub fn from_rotation_translation(
        rotation: [[f64; 3]; 3],
        translation_m: [f64; 3],
    ) -> Result<Self, FrameError> {
        for (i, row) in rotation.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                check_finite(&format!("rotation[{i}][{j}]"), *v)?;
            }
        }
        for (i, v) in translation_m.iter().enumerate() {
            check_finite(&format!("translation_m[{i}]"), *v)?;
        }
        let m = Matrix3::from_fn(|i, j| rotation[i][j]);
        let r = nearest_rotation(&m).ok_or(FrameError::NotARotation {
            determinant: m.determinant(),
        })?;
        Ok(Self {
            rotation: r,
            translation: Vector3::from(translation_m),
        })
    }

    /// Translation (metres) and roll/pitch/yaw (radians). At pitch `±pi/2` (gimbal lock) roll is
    /// reported as 0 and the yaw absorbs it.
    #[must_use]
    pub fn params(&self) -> Pose3Params {
        let r = Rotation3::from_matrix_unchecked(self.rotation);
        let (roll_rad, pitch_rad, yaw_rad) = r.euler_angles();
        Pose3Params {
            x_m: self.translation.x,
            y_m: self.translation.y,
            z_m: self.translation.z,
            roll_rad,
            pitch_rad,
            yaw_rad,
        }
    }

    /// The rotation matrix, row-major.
    #[must_use]
    pub fn rotation(&self) -> [[f64; 3]; 3] {
        let r = &self.rotation;
        [
            [r[(0, 0)], r[(0, 1)], r[(0, 2)]],
            [r[(1, 0)], r[(1, 1)], r[(1, 2)]],
            [r[(2, 0)], r[(2, 1)], r[(2, 2)]],
        ]
    }

    /// The translation, metres.
    #[must_use]
    pub fn translation(&self) -> [f64; 3] {
        [self.translation.x, self.translation.y, self.translation.z]
    }

    /// The inverse: `a_from_b` for `self = b_from_a`.
    #[must_use]
    pub fn inverse(&self) -> Self {
        let rt = self.rotation.transpose();
        Self {
            rotation: rt,
            translation: -(rt * self.translation),
        }
    }

    /// `self * a_from_x`: for `self = b_from_a`, gives `b_from_x`.
    #[must_use]
    pub fn compose(&self, a_from_x: &Self) -> Self {
        Self {
            rotation: self.rotation * a_from_x.rotation,
            translation: self.rotation * a_from_x.translation + self.translation,
        }
    }

    /// Maps a point: rotation then translation.
    #[must_use]
    pub fn transform_point(&self, p: [f64; 3]) -> [f64; 3] {
        let q = self.rotation * Vector3::from(p) + self.translation;
        [q.x, q.y, q.z]
    }

    /// Maps a free vector: rotation only.
    #[must_use]
    pub fn transform_vector(&self, v: [f64; 3]) -> [f64; 3] {
        let q = self.rotation * Vector3::from(v);
        [q.x, q.y, q.z]
    }

    /// Maps a 3x3 covariance: `R C R^T`.
    #[must_use]
    pub fn transform_cov(&self, cov: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
        let c = Matrix3::from_fn(|i, j| cov[i][j]);
        let o = self.rotation * c * self.rotation.transpose();
        let mut out = [[0.0; 3]; 3];
        for (i, row) in out.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = 0.5 * (o[(i, j)] + o[(j, i)]);
            }
        }
        out
    }

    /// The planar part: `(x, y)` translation and the heading of the transformed x axis projected
    /// on the plane. Exact when roll and pitch are zero; for a mount pose with small roll/pitch
    /// it is the SE(2) that a planar tracker should use (the direction the sensor's boresight
    /// points on the ground).
    #[must_use]
    pub fn to_pose2(&self) -> Pose2 {
        let yaw = self.rotation[(1, 0)].atan2(self.rotation[(0, 0)]);
        Pose2::new(self.translation.x, self.translation.y, yaw)
    }
}

impl Mul for Pose3 {
    type Output = Self;
    fn mul(self, rhs: Self) -> Self {
        self.compose(&rhs)
    }
}

/// The rotation nearest to `m` (Frobenius), `None` when `m` is singular or a reflection.
fn nearest_rotation(m: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let det = m.determinant();
    if !(det > 1e-9) {
        return None;
    }
    let svd = m.svd(true, true);
    let u = svd.u?;
    let vt = svd.v_t?;
    let mut r = u * vt;
    if r.determinant() < 0.0 {
        return None;
    }
    // Guard against rounding.
    r.iter_mut().for_each(|v| {
        if v.abs() < 1e-300 {
            *v = 0.0;
        }
    });
    Some(r)
}

/// A similarity of the plane: `p_b = scale * R(yaw) * p_a + t`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Similarity2 {
    /// Scale factor, dimensionless (> 0).
    pub scale: f64,
    /// Rotation, radians, counter-clockwise.
    pub yaw_rad: f64,
    /// Translation x, metres.
    pub x_m: f64,
    /// Translation y, metres.
    pub y_m: f64,
}

impl Similarity2 {
    /// From its parts.
    ///
    /// # Errors
    /// [`FrameError::BadScale`] for a scale that is not finite and positive,
    /// [`FrameError::NotFinite`] for other non-finite parts.
    pub fn new(scale: f64, yaw_rad: f64, x_m: f64, y_m: f64) -> Result<Self, FrameError> {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(FrameError::BadScale { scale });
        }
        check_finite("yaw_rad", yaw_rad)?;
        check_finite("x_m", x_m)?;
        check_finite("y_m", y_m)?;
        Ok(Self {
            scale,
            yaw_rad,
            x_m,
            y_m,
        })
    }

    /// A rigid transform as a similarity of scale 1.
    #[must_use]
    pub fn from_pose2(p: &Pose2) -> Self {
        Self {
            scale: 1.0,
            yaw_rad: p.yaw_rad,
            x_m: p.x_m,
            y_m: p.y_m,
        }
    }

    /// The inverse.
    #[must_use]
    pub fn inverse(&self) -> Self {
        let inv_s = 1.0 / self.scale;
        let (s, c) = self.yaw_rad.sin_cos();
        Self {
            scale: inv_s,
            yaw_rad: wrap_angle(-self.yaw_rad),
            x_m: -inv_s * (c * self.x_m + s * self.y_m),
            y_m: -inv_s * (-s * self.x_m + c * self.y_m),
        }
    }

    /// `self * a_from_x`.
    #[must_use]
    pub fn compose(&self, a_from_x: &Self) -> Self {
        let [x, y] = self.transform_point([a_from_x.x_m, a_from_x.y_m]);
        Self {
            scale: self.scale * a_from_x.scale,
            yaw_rad: wrap_angle(self.yaw_rad + a_from_x.yaw_rad),
            x_m: x,
            y_m: y,
        }
    }

    /// Maps a point.
    #[must_use]
    pub fn transform_point(&self, p: [f64; 2]) -> [f64; 2] {
        let [x, y] = self.transform_vector(p);
        [x + self.x_m, y + self.y_m]
    }

    /// Maps a free vector: scaled rotation.
    #[must_use]
    pub fn transform_vector(&self, v: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.yaw_rad.sin_cos();
        [
            self.scale * (c * v[0] - s * v[1]),
            self.scale * (s * v[0] + c * v[1]),
        ]
    }

    /// Maps a covariance: `s^2 R C R^T`.
    #[must_use]
    pub fn transform_cov(&self, cov: &Cov2) -> Cov2 {
        let r = rotate_cov2(cov, self.yaw_rad);
        let s2 = self.scale * self.scale;
        [[s2 * r[0][0], s2 * r[0][1]], [s2 * r[1][0], s2 * r[1][1]]]
    }
}

impl Mul for Similarity2 {
    type Output = Self;
    fn mul(self, rhs: Self) -> Self {
        self.compose(&rhs)
    }
}
impl Mul<Point2> for Similarity2 {
    type Output = Point2;
    fn mul(self, p: Point2) -> Point2 {
        self.transform_point(p.to_array()).into()
    }
}
impl Mul<Vector2> for Similarity2 {
    type Output = Vector2;
    fn mul(self, v: Vector2) -> Vector2 {
        self.transform_vector(v.to_array()).into()
    }
}

/// Centred sums shared by the Umeyama fits.
struct Centred {
    mu_src: [f64; 2],
    mu_dst: [f64; 2],
    /// `sum |s - mu_s|^2`.
    var_src: f64,
    /// `sum |d - mu_d|^2`.
    var_dst: f64,
    /// `sum (s . d)` over centred points.
    a: f64,
    /// `sum (s x d)` over centred points.
    b: f64,
}

fn centred(src: &[[f64; 2]], dst: &[[f64; 2]], need: usize) -> Result<Centred, FrameError> {
    if src.len() != dst.len() {
        return Err(FrameError::LengthMismatch {
            src_len: src.len(),
            dst_len: dst.len(),
        });
    }
    if src.len() < need {
        return Err(FrameError::TooFewPoints {
            got: src.len(),
            need,
        });
    }
    for (name, pts) in [("src", src), ("dst", dst)] {
        for (i, p) in pts.iter().enumerate() {
            check_finite(&format!("{name}[{i}].x"), p[0])?;
            check_finite(&format!("{name}[{i}].y"), p[1])?;
        }
    }
    let n = src.len() as f64;
    let mean = |pts: &[[f64; 2]]| {
        let (sx, sy) = pts
            .iter()
            .fold((0.0, 0.0), |(x, y), p| (x + p[0], y + p[1]));
        [sx / n, sy / n]
    };
    let mu_src = mean(src);
    let mu_dst = mean(dst);
    let (mut var_src, mut var_dst, mut a, mut b) = (0.0, 0.0, 0.0, 0.0);
    for (s, d) in src.iter().zip(dst) {
        let (sx, sy) = (s[0] - mu_src[0], s[1] - mu_src[1]);
        let (dx, dy) = (d[0] - mu_dst[0], d[1] - mu_dst[1]);
        var_src += sx * sx + sy * sy;
        var_dst += dx * dx + dy * dy;
        a += sx * dx + sy * dy;
        b += sx * dy - sy * dx;
    }
    let cross = a.hypot(b);
    let norm = (var_src * var_dst).sqrt();
    if !(norm > 0.0) || cross <= 1e-12 * norm {
        return Err(FrameError::Degenerate {
            src_spread_m: (var_src / n).sqrt(),
            dst_spread_m: (var_dst / n).sqrt(),
            cross_norm: if norm > 0.0 { cross / norm } else { 0.0 },
        });
    }
    Ok(Centred {
        mu_src,
        mu_dst,
        var_src,
        var_dst,
        a,
        b,
    })
}

/// Least-squares rigid fit `dst_from_src` (minimises `sum |dst_i - T src_i|^2`; Umeyama 1991 in
/// closed form for the plane, no reflections). Needs at least 2 distinct points.
///
/// # Errors
/// [`FrameError::LengthMismatch`], [`FrameError::TooFewPoints`] (< 2), [`FrameError::NotFinite`],
/// [`FrameError::Degenerate`] when the points do not fix the rotation.
pub fn fit_rigid2(src: &[[f64; 2]], dst: &[[f64; 2]]) -> Result<Pose2, FrameError> {
    let c = centred(src, dst, 2)?;
    let yaw = c.b.atan2(c.a);
    let rot = Pose2::new(0.0, 0.0, yaw);
    let [rx, ry] = rot.transform_vector(c.mu_src);
    Ok(Pose2::new(c.mu_dst[0] - rx, c.mu_dst[1] - ry, yaw))
}

/// Least-squares similarity fit `dst_from_src` (Umeyama 1991: rotation from the cross-covariance,
/// scale `trace(D S) / var_src`). Needs at least 2 distinct points.
///
/// # Errors
/// As [`fit_rigid2`].
pub fn fit_similarity2(src: &[[f64; 2]], dst: &[[f64; 2]]) -> Result<Similarity2, FrameError> {
    let c = centred(src, dst, 2)?;
    let yaw = c.b.atan2(c.a);
    let scale = c.a.hypot(c.b) / c.var_src;
    if !(scale.is_finite() && scale > 0.0) {
        return Err(FrameError::BadScale { scale });
    }
    let _ = c.var_dst;
    let (s, co) = yaw.sin_cos();
    let rx = scale * (co * c.mu_src[0] - s * c.mu_src[1]);
    let ry = scale * (s * c.mu_src[0] + co * c.mu_src[1]);
    Similarity2::new(scale, yaw, c.mu_dst[0] - rx, c.mu_dst[1] - ry)
}

/// Root-mean-square residual of a fitted transform on the pairs, metres.
#[must_use]
pub fn rms_residual_m(
    dst_from_src: impl Fn([f64; 2]) -> [f64; 2],
    src: &[[f64; 2]],
    dst: &[[f64; 2]],
) -> f64 {
    if src.is_empty() {
        return 0.0;
    }
    let sum: f64 = src
        .iter()
        .zip(dst)
        .map(|(s, d)| {
            let p = dst_from_src(*s);
            (p[0] - d[0]).powi(2) + (p[1] - d[1]).powi(2)
        })
        .sum();
    let n = src.len().min(dst.len()) as f64;
    (sum / n).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn close2(a: [f64; 2], b: [f64; 2], tol: f64) -> bool {
        (a[0] - b[0]).abs() < tol && (a[1] - b[1]).abs() < tol
    }

    fn arb_pose2() -> impl Strategy<Value = Pose2> {
        (-1e3..1e3f64, -1e3..1e3f64, -10.0..10.0f64).prop_map(|(x, y, a)| Pose2::new(x, y, a))
    }
    fn arb_pose3() -> impl Strategy<Value = Pose3> {
        (
            (-1e2..1e2f64, -1e2..1e2f64, -1e2..1e2f64),
            (-3.1..3.1f64, -1.5..1.5f64, -3.1..3.1f64),
        )
            .prop_map(|((x, y, z), (r, p, w))| Pose3::from_xyz_rpy(x, y, z, r, p, w))
    }
    fn arb_sim2() -> impl Strategy<Value = Similarity2> {
        (0.01..100.0f64, -4.0..4.0f64, -1e3..1e3f64, -1e3..1e3f64)
            .prop_map(|(s, a, x, y)| Similarity2::new(s, a, x, y).unwrap())
    }
    fn arb_pt() -> impl Strategy<Value = [f64; 2]> {
        (-1e3..1e3f64, -1e3..1e3f64).prop_map(|(x, y)| [x, y])
    }

    #[test]
    fn pose2_known_values() {
        // Frame a is at (10, 5) in b, rotated 90 degrees: a's x axis points along b's y.
        let b_from_a = Pose2::new(10.0, 5.0, std::f64::consts::FRAC_PI_2);
        assert!(close2(
            b_from_a.transform_point([1.0, 0.0]),
            [10.0, 6.0],
            1e-12
        ));
        assert!(close2(
            b_from_a.transform_vector([1.0, 0.0]),
            [0.0, 1.0],
            1e-12
        ));
        let p: Point2 = b_from_a * Point2::new(0.0, 2.0);
        assert!(close2(p.to_array(), [8.0, 5.0], 1e-12));
        let v: Vector2 = b_from_a * Vector2::new(0.0, 2.0);
        assert!(close2(v.to_array(), [-2.0, 0.0], 1e-12));
        let c = b_from_a.transform_cov(&[[4.0, 0.0], [0.0, 1.0]]);
        assert!((c[0][0] - 1.0).abs() < 1e-12 && (c[1][1] - 4.0).abs() < 1e-12);
        assert!(c[0][1].abs() < 1e-12);
    }

    #[test]
    fn pose3_mount_pose() {
        // A radar 2 m up, yawed 90 degrees left: its boresight x points along setup y.
        let setup_from_radar =
            Pose3::from_xyz_rpy(1.0, 0.0, 2.0, 0.0, 0.0, 0.5 * std::f64::consts::PI);
        let p = setup_from_radar.transform_point([10.0, 0.0, 0.0]);
        assert!(
            (p[0] - 1.0).abs() < 1e-12 && (p[1] - 10.0).abs() < 1e-12 && (p[2] - 2.0).abs() < 1e-12
        );
        // Pitch down by 0.1 rad: a point on the boresight drops.
        let pitched = Pose3::from_xyz_rpy(0.0, 0.0, 0.0, 0.0, 0.1, 0.0);
        let q = pitched.transform_point([10.0, 0.0, 0.0]);
        assert!(q[2] < 0.0, "positive pitch about y turns x down: {q:?}");
        let pp = setup_from_radar.params();
        assert!((pp.yaw_rad - 0.5 * std::f64::consts::PI).abs() < 1e-12);
        let planar = setup_from_radar.to_pose2();
        assert!((planar.yaw_rad - 0.5 * std::f64::consts::PI).abs() < 1e-12);
    }

    #[test]
    fn degenerate_fits_are_errors() {
        assert!(matches!(
            fit_rigid2(&[[1.0, 1.0]], &[[2.0, 2.0]]),
            Err(FrameError::TooFewPoints { got: 1, need: 2 })
        ));
        assert!(matches!(
            fit_rigid2(&[[1.0, 1.0], [1.0, 1.0]], &[[0.0, 0.0], [3.0, 0.0]]),
            Err(FrameError::Degenerate { .. })
        ));
        assert!(matches!(
            fit_similarity2(&[[1.0, 1.0], [2.0, 1.0]], &[[0.0, 0.0]]),
            Err(FrameError::LengthMismatch { .. })
        ));
        assert!(matches!(
            fit_similarity2(&[[f64::NAN, 1.0], [2.0, 1.0]], &[[0.0, 0.0], [1.0, 1.0]]),
            Err(FrameError::NotFinite { .. })
        ));
        assert!(matches!(
            Similarity2::new(0.0, 0.0, 0.0, 0.0),
            Err(FrameError::BadScale { .. })
        ));
        let singular = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]];
        assert!(matches!(
            Pose3::from_rotation_translation(singular, [0.0; 3]),
            Err(FrameError::NotARotation { .. })
        ));
        let reflection = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]];
        assert!(matches!(
            Pose3::from_rotation_translation(reflection, [0.0; 3]),
            Err(FrameError::NotARotation { .. })
        ));
    }

    #[test]
    fn pose3_serde_round_trip() {
        let p = Pose3::from_xyz_rpy(1.0, -2.0, 3.0, 0.1, -0.2, 0.3);
        let json = serde_json::to_string(&p).unwrap();
        assert!(json.contains("roll_rad"), "{json}");
        let back: Pose3 = serde_json::from_str(&json).unwrap();
        for (a, b) in p
            .rotation()
            .iter()
            .flatten()
            .zip(back.rotation().iter().flatten())
        {
            assert!((a - b).abs() < 1e-12);
        }
    }

    proptest! {
        #[test]
        fn pose2_inverse_and_composition(a in arb_pose2(), b in arb_pose2(), c in arb_pose2(), p in arb_pt(), v in arb_pt()) {
            let id = a * a.inverse();
            prop_assert!(close2(id.transform_point(p), p, 1e-8));
            prop_assert!(close2(a.inverse().transform_point(a.transform_point(p)), p, 1e-8));
            // (a*b)*p == a*(b*p)
            prop_assert!(close2((a * b).transform_point(p), a.transform_point(b.transform_point(p)), 1e-8));
            // associativity
            prop_assert!(close2(((a * b) * c).transform_point(p), (a * (b * c)).transform_point(p), 1e-7));
            // (a*b)^-1 == b^-1 * a^-1
            prop_assert!(close2((a * b).inverse().transform_point(p), (b.inverse() * a.inverse()).transform_point(p), 1e-7));
            // vectors ignore translation and keep length
            let w = a.transform_vector(v);
            prop_assert!(close2(w, Pose2::new(0.0, 0.0, a.yaw_rad).transform_point(v), 1e-9));
            prop_assert!((w[0].hypot(w[1]) - v[0].hypot(v[1])).abs() < 1e-9);
            // covariance rotation preserves trace and determinant
            let cov = [[v[0].abs() + 1.0, 0.3], [0.3, v[1].abs() + 1.0]];
            let r = a.transform_cov(&cov);
            prop_assert!(((r[0][0] + r[1][1]) - (cov[0][0] + cov[1][1])).abs() < 1e-6);
            let det = |m: &Cov2| m[0][0] * m[1][1] - m[0][1] * m[1][0];
            prop_assert!((det(&r) - det(&cov)).abs() < 1e-6 * det(&cov).abs().max(1.0));
            prop_assert!(trajx_core::check_cov2("r", &r).is_ok());
        }

        #[test]
        fn pose3_inverse_and_composition(a in arb_pose3(), b in arb_pose3(), x in -1e2..1e2f64, y in -1e2..1e2f64, z in -1e2..1e2f64) {
            let p = [x, y, z];
            let close3 = |u: [f64; 3], w: [f64; 3], tol: f64| u.iter().zip(w).all(|(a, b)| (a - b).abs() < tol);
            prop_assert!(close3(a.inverse().transform_point(a.transform_point(p)), p, 1e-9));
            prop_assert!(close3((a * b).transform_point(p), a.transform_point(b.transform_point(p)), 1e-9));
            prop_assert!(close3((a * b).inverse().transform_point(p), (b.inverse() * a.inverse()).transform_point(p), 1e-9));
            let back = Pose3::from_params(&a.params());
            prop_assert!(close3(back.transform_point(p), a.transform_point(p), 1e-9));
            let v = a.transform_vector(p);
            let n = |u: [f64; 3]| (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
            prop_assert!((n(v) - n(p)).abs() < 1e-9);
        }

        #[test]
        fn similarity_inverse_and_composition(a in arb_sim2(), b in arb_sim2(), p in arb_pt()) {
            let tol = 1e-7 * (1.0 + p[0].abs() + p[1].abs()) * a.scale.max(1.0 / a.scale) * b.scale.max(1.0 / b.scale);
            prop_assert!(close2(a.inverse().transform_point(a.transform_point(p)), p, tol * 100.0));
            prop_assert!(close2((a * b).transform_point(p), a.transform_point(b.transform_point(p)), tol * 1e3));
        }

        #[test]
        fn umeyama_recovers_transforms(t in arb_sim2(), pts in proptest::collection::vec(arb_pt(), 3..20)) {
            let dst: Vec<[f64; 2]> = pts.iter().map(|p| t.transform_point(*p)).collect();
            // Random points may be near-coincident; skip those (the degenerate case is tested above).
            prop_assume!(pts.iter().any(|p| (p[0] - pts[0][0]).hypot(p[1] - pts[0][1]) > 1.0));
            let s = fit_similarity2(&pts, &dst).unwrap();
            prop_assert!((s.scale - t.scale).abs() < 1e-9 * t.scale);
            prop_assert!(wrap_angle(s.yaw_rad - t.yaw_rad).abs() < 1e-9);
            prop_assert!(rms_residual_m(|p| s.transform_point(p), &pts, &dst) < 1e-7 * t.scale.max(1.0) * 1e3);
            let rigid = Pose2::new(t.x_m, t.y_m, t.yaw_rad);
            let dst_r: Vec<[f64; 2]> = pts.iter().map(|p| rigid.transform_point(*p)).collect();
            let r = fit_rigid2(&pts, &dst_r).unwrap();
            prop_assert!(wrap_angle(r.yaw_rad - rigid.yaw_rad).abs() < 1e-9);
            prop_assert!((r.x_m - rigid.x_m).abs() < 1e-6 && (r.y_m - rigid.y_m).abs() < 1e-6);
        }
    }
}
