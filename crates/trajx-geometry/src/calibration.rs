//! Camera calibration from checkerboard views by Zhang's method (Zhang 2000, "A flexible new
//! technique for camera calibration"), as the paper does before recording (III-B).
//!
//! 1. Per view, the homography `image_from_board` of the board plane ([`fit_homography`]: DLT
//!    and Levenberg-Marquardt).
//! 2. Closed-form intrinsics from the homographies (Zhang's `V b = 0`, with zero skew imposed),
//!    computed on conditioned pixel coordinates for numerical stability. When the views do not
//!    determine `b` (the board was only translated, or only turned about the optical axis:
//!    "coplanar-only motion", all board planes parallel), this is
//!    [`CalibrationError::DegenerateMotion`].
//! 3. Closed-form poses per view from `K^-1 H`, orthonormalised.
//! 4. Joint Levenberg-Marquardt over the intrinsics `(fx, fy, cx, cy)`, the distortion
//!    `(k1, k2, p1, p2, k3)` and every view's pose (Rodrigues vector and translation),
//!    minimising the sum of squared reprojection errors, the cost OpenCV's `calibrateCamera`
//!    minimises. Jacobians by central differences (exploiting that a pose only moves its own
//!    view's corners).
//!
//! The RMS reprojection error is `sqrt(sum |r_i|^2 / N)` over all `N` corners, the figure
//! OpenCV's `calibrateCamera` returns.

use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

use crate::camera::{CameraModel, Distortion, Intrinsics};
use crate::frames::Pose3;
use crate::homography::{HomographyConfig, HomographyError, fit_homography};

/// Errors of the calibration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    /// Not enough views.
    #[error("{got} views given, calibration needs at least {need}")]
    TooFewViews {
        /// Views given.
        got: usize,
        /// Views needed.
        need: usize,
    },
    /// A view with too few corners.
    #[error("view {view} has {got} corners, calibration needs at least {need} per view")]
    TooFewCorners {
        /// The view.
        view: usize,
        /// Corners in it.
        got: usize,
        /// Corners needed.
        need: usize,
    },
    /// A view whose board and image point lists differ in length.
    #[error("view {view}: {object_len} board points but {image_len} image points")]
    LengthMismatch {
        /// The view.
        view: usize,
        /// Board points.
        object_len: usize,
        /// Image points.
        image_len: usize,
    },
    /// A view whose homography cannot be fitted (collinear corners, NaN, ...).
    #[error("view {view}: {source}")]
    View {
        /// The view.
        view: usize,
        /// Why its homography failed.
        source: HomographyError,
    },
    /// The views do not determine the intrinsics: all board planes (nearly) parallel.
    #[error(
        "degenerate motion: the views do not determine the focal length (relative standard \
         deviation {focal_rel_std:.3e} > {limit:.1e}); the board planes are (nearly) parallel: \
         tilt the board differently in different views"
    )]
    DegenerateMotion {
        /// Relative standard deviation of the worse determined focal length after refinement
        /// (infinite when the normal equations are singular).
        focal_rel_std: f64,
        /// The configured limit ([`CalibrationConfig::max_focal_rel_std`]).
        limit: f64,
    },
    /// The closed form gave no real intrinsics (noise overwhelms the views' geometry).
    #[error("closed-form intrinsics are not real: {detail}")]
    NoClosedForm {
        /// What went wrong.
        detail: String,
    },
    /// A configuration value out of range.
    #[error("configuration {field} = {value} is invalid: {reason}")]
    BadConfig {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// Why.
        reason: &'static str,
    },
}

/// Checkerboard corners of several views (`trajx-rs calibrate camera`): image size and, per
/// view, the board-plane corner positions and the detected pixels (the layout of
/// `fixtures/geometry/checkerboard_opencv.json`; other fields are ignored).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CornerFile {
    /// Image width, pixels.
    pub image_width_px: u32,
    /// Image height, pixels.
    pub image_height_px: u32,
    /// The views.
    pub views: Vec<CalibrationView>,
}

/// One view of a planar calibration target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationView {
    /// Corner positions on the board plane (`z = 0`), metres (any unit works; translations come
    /// out in it).
    pub object_points: Vec<[f64; 2]>,
    /// The same corners detected in the image, pixels.
    pub image_points: Vec<[f64; 2]>,
}

/// Settings of the calibration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CalibrationConfig {
    /// Minimum number of views (default 3; with zero skew two views are the theoretical
    /// minimum, three make the closed form well posed).
    pub min_views: usize,
    /// Minimum corners per view (default 8).
    pub min_corners: usize,
    /// Levenberg-Marquardt iteration limit (default 100).
    pub max_iterations: usize,
    /// Estimate the tangential coefficients `p1, p2` (default true, as OpenCV).
    pub estimate_tangential: bool,
    /// Estimate `k3` (default true, as OpenCV; fix it at 0 for narrow lenses).
    pub estimate_k3: bool,
    /// Largest accepted relative standard deviation of `fx` or `fy` after refinement
    /// (dimensionless, default 0.01). Parallel board planes ("coplanar-only motion") leave the
    /// focal length unobservable and exceed it; Zhang's closed form alone cannot tell, because
    /// lens distortion makes off-centre parallel boards look tilted.
    pub max_focal_rel_std: f64,
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        Self {
            min_views: 3,
            min_corners: 8,
            max_iterations: 100,
            estimate_tangential: true,
            estimate_k3: true,
            max_focal_rel_std: 0.01,
        }
    }
}

/// A calibration result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// Intrinsics and distortion.
    pub model: CameraModel,
    /// RMS reprojection error over all corners, pixels.
    pub rms_reprojection_px: f64,
    /// RMS reprojection error per view, pixels.
    pub per_view_rms_px: Vec<f64>,
    /// Pose of the board in each view: `camera_from_board`.
    pub camera_from_board: Vec<Pose3>,
    /// The closed-form intrinsics before refinement (diagnostic).
    pub initial_intrinsics: Intrinsics,
    /// Levenberg-Marquardt iterations run.
    pub iterations: usize,
    /// Relative standard deviations `(fx, fy)` from the refinement's normal equations, scaled
    /// by the residual variance (how well the views determine the focal lengths).
    pub focal_rel_std: [f64; 2],
}

const N_INTR: usize = 9;

/// Projects the corners of one view with the parameters `params` (intrinsics) and `pose`
/// (Rodrigues vector, translation), calling `each(corner index, projected pixel)`.
fn project_view(
    params: &[f64],
    pose: &[f64],
    board: &[[f64; 2]],
    mut each: impl FnMut(usize, [f64; 2]),
) {
    let rot = Rotation3::from_scaled_axis(Vector3::new(pose[0], pose[1], pose[2]));
    let r = rot.matrix();
    let dist = Distortion {
        k1: params[4],
        k2: params[5],
        p1: params[6],
        p2: params[7],
        k3: params[8],
    };
    for (i, b) in board.iter().enumerate() {
        // Board points have z = 0: only the first two rotation columns matter.
        let px = r[(0, 0)] * b[0] + r[(0, 1)] * b[1] + pose[3];
        let py = r[(1, 0)] * b[0] + r[(1, 1)] * b[1] + pose[4];
        let pz = r[(2, 0)] * b[0] + r[(2, 1)] * b[1] + pose[5];
        let d = dist.distort([px / pz, py / pz]);
        each(
            i,
            [params[0] * d[0] + params[2], params[1] * d[1] + params[3]],
        );
    }
}

/// Calibrates a camera from checkerboard views (see the module docs).
///
/// # Errors
/// [`CalibrationError::TooFewViews`], [`CalibrationError::TooFewCorners`],
/// [`CalibrationError::LengthMismatch`], [`CalibrationError::View`],
/// [`CalibrationError::DegenerateMotion`], [`CalibrationError::NoClosedForm`],
/// [`CalibrationError::BadConfig`].
pub fn calibrate(
    views: &[CalibrationView],
    width_px: u32,
    height_px: u32,
    config: &CalibrationConfig,
) -> Result<Calibration, CalibrationError> {
    if width_px == 0 || height_px == 0 {
        return Err(CalibrationError::BadConfig {
            field: "width_px/height_px",
            value: f64::from(width_px.min(height_px)),
            reason: "image size must be positive",
        });
    }
    let need_views = config.min_views.max(2);
    if views.len() < need_views {
        return Err(CalibrationError::TooFewViews {
            got: views.len(),
            need: need_views,
        });
    }
    let need_corners = config.min_corners.max(4);
    for (view, v) in views.iter().enumerate() {
        if v.object_points.len() != v.image_points.len() {
            return Err(CalibrationError::LengthMismatch {
                view,
                object_len: v.object_points.len(),
                image_len: v.image_points.len(),
            });
        }
        if v.object_points.len() < need_corners {
            return Err(CalibrationError::TooFewCorners {
                view,
                got: v.object_points.len(),
                need: need_corners,
            });
        }
    }
    // Conditioning of pixel coordinates for the closed form.
    let s = 2.0 / f64::from(width_px + height_px);
    let (ccx, ccy) = (0.5 * f64::from(width_px), 0.5 * f64::from(height_px));
    let n_cond = Matrix3::new(s, 0.0, -s * ccx, 0.0, s, -s * ccy, 0.0, 0.0, 1.0);

    let mut homs = Vec::with_capacity(views.len());
    for (view, v) in views.iter().enumerate() {
        let fit = fit_homography(
            &v.object_points,
            &v.image_points,
            &HomographyConfig::default(),
        )
        .map_err(|source| CalibrationError::View { view, source })?;
        let m = fit.homography.matrix();
        let h = Matrix3::from_fn(|i, j| m[i][j]);
        homs.push(h);
    }

    // Zhang's closed form; when it fails (noise or distortion overwhelming nearly parallel
    // views), start from a nominal camera and let the refinement and the observability check
    // below decide.
    let k = zhang_closed_form(&homs, &n_cond).unwrap_or_else(|e| {
        tracing::warn!(%e, "closed-form intrinsics failed, starting from a nominal camera");
        nominal_k(width_px, height_px)
    });
    let initial = Intrinsics {
        fx_px: k[(0, 0)],
        fy_px: k[(1, 1)],
        cx_px: k[(0, 2)],
        cy_px: k[(1, 2)],
    };
    let k_inv = k.try_inverse().ok_or(CalibrationError::NoClosedForm {
        detail: "K not invertible".to_owned(),
    })?;

    // Poses from K^-1 H.
    let mut params = vec![
        initial.fx_px,
        initial.fy_px,
        initial.cx_px,
        initial.cy_px,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ];
    for h in &homs {
        let a = k_inv * h;
        let (c1, c2, c3) = (
            a.column(0).into_owned(),
            a.column(1).into_owned(),
            a.column(2).into_owned(),
        );
        let mut lam = 1.0 / c1.norm();
        if c3.z * lam < 0.0 {
            lam = -lam; // board in front of the camera
        }
        let r1 = c1 * lam;
        let r2 = c2 * lam;
        let r3 = r1.cross(&r2);
        let r = Matrix3::from_columns(&[r1, r2, r3]);
        let svd = r.svd(true, true);
        let rot = match (svd.u, svd.v_t) {
            (Some(u), Some(vt)) => {
                let mut m = u * vt;
                if m.determinant() < 0.0 {
                    m = -m;
                }
                m
            }
            _ => Matrix3::identity(),
        };
        let aa = Rotation3::from_matrix_unchecked(rot).scaled_axis();
        let t = c3 * lam;
        params.extend_from_slice(&[aa.x, aa.y, aa.z, t.x, t.y, t.z]);
    }

    let (params, iterations, jtj, cost, n_residuals) = refine(views, params, config);
    let focal_rel_std = focal_rel_std(&jtj, cost, n_residuals, &params, config);
    let worst = focal_rel_std[0].max(focal_rel_std[1]);
    if !(worst <= config.max_focal_rel_std) {
        return Err(CalibrationError::DegenerateMotion {
            focal_rel_std: worst,
            limit: config.max_focal_rel_std,
        });
    }
    let n_views = views.len();
    let mut per_view = Vec::with_capacity(n_views);
    let (mut total, mut count) = (0.0, 0usize);
    for (i, v) in views.iter().enumerate() {
        let pose = &params[N_INTR + 6 * i..N_INTR + 6 * i + 6];
        let mut sum = 0.0;
        project_view(&params, pose, &v.object_points, |k, p| {
            let m = v.image_points[k];
            sum += (p[0] - m[0]).powi(2) + (p[1] - m[1]).powi(2);
        });
        total += sum;
        count += v.object_points.len();
        per_view.push((sum / v.object_points.len() as f64).sqrt());
    }
    let rms = (total / count as f64).sqrt();
    let model = CameraModel::new(
        width_px,
        height_px,
        Intrinsics {
            fx_px: params[0],
            fy_px: params[1],
            cx_px: params[2],
            cy_px: params[3],
        },
        Distortion {
            k1: params[4],
            k2: params[5],
            p1: params[6],
            p2: params[7],
            k3: params[8],
        },
    )
    .map_err(|e| CalibrationError::NoClosedForm {
        detail: format!("refinement diverged: {e}"),
    })?;
    let camera_from_board = (0..n_views)
        .map(|i| {
            let p = &params[N_INTR + 6 * i..N_INTR + 6 * i + 6];
            let r = Rotation3::from_scaled_axis(Vector3::new(p[0], p[1], p[2]));
            let m = r.matrix();
            Pose3::from_rotation_translation(
                [0, 1, 2].map(|i| [0, 1, 2].map(|j| m[(i, j)])),
                [p[3], p[4], p[5]],
            )
            .unwrap_or_default()
        })
        .collect();
    tracing::info!(
        views = n_views,
        corners = count,
        rms_px = rms,
        iterations,
        "camera calibrated"
    );
    Ok(Calibration {
        model,
        rms_reprojection_px: rms,
        per_view_rms_px: per_view,
        camera_from_board,
        initial_intrinsics: initial,
        iterations,
        focal_rel_std,
    })
}

/// Zhang's closed-form `K` (zero skew) from the views' homographies.
fn zhang_closed_form(
    homs: &[Matrix3<f64>],
    n_cond: &Matrix3<f64>,
) -> Result<Matrix3<f64>, CalibrationError> {
    // Zhang's closed form on conditioned homographies N * H.
    let mut vmat = DMatrix::<f64>::zeros(2 * homs.len() + 1, 6);
    let vij = |h: &Matrix3<f64>, i: usize, j: usize| {
        [
            h[(0, i)] * h[(0, j)],
            h[(0, i)] * h[(1, j)] + h[(1, i)] * h[(0, j)],
            h[(1, i)] * h[(1, j)],
            h[(2, i)] * h[(0, j)] + h[(0, i)] * h[(2, j)],
            h[(2, i)] * h[(1, j)] + h[(1, i)] * h[(2, j)],
            h[(2, i)] * h[(2, j)],
        ]
    };
    for (k, h) in homs.iter().enumerate() {
        let hn = n_cond * h;
        let hn = hn / hn.norm();
        let v12 = vij(&hn, 0, 1);
        let v11 = vij(&hn, 0, 0);
        let v22 = vij(&hn, 1, 1);
        for c in 0..6 {
            vmat[(2 * k, c)] = v12[c];
            vmat[(2 * k + 1, c)] = v11[c] - v22[c];
        }
    }
    // Zero skew: B12 = 0, weighted like a typical row.
    let last = 2 * homs.len();
    vmat[(last, 1)] = 1.0;
    let svd = vmat.svd(false, true);
    let vt = svd.v_t.ok_or(CalibrationError::NoClosedForm {
        detail: "SVD failed".to_owned(),
    })?;
    let sv = &svd.singular_values;
    let mut order: Vec<usize> = (0..sv.len()).collect();
    order.sort_by(|a, b| sv[*b].total_cmp(&sv[*a]));
    let ratio = if sv[order[0]] > 0.0 {
        sv[order[4]] / sv[order[0]]
    } else {
        0.0
    };
    if !(ratio > 1e-9) {
        return Err(CalibrationError::NoClosedForm {
            detail: format!("Zhang's V has a null space of dimension > 1 ({ratio:.3e})"),
        });
    }
    let b = vt.row(order[5]);
    let (b11, b12, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    let den = b11 * b22 - b12 * b12;
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    let alpha2 = lambda / b11;
    let beta2 = lambda * b11 / den;
    if !(alpha2 > 0.0 && beta2 > 0.0) {
        return Err(CalibrationError::NoClosedForm {
            detail: format!("alpha^2 = {alpha2:e}, beta^2 = {beta2:e}"),
        });
    }
    let (alpha, beta) = (alpha2.sqrt(), beta2.sqrt());
    let u0 = -b13 * alpha2 / lambda;
    // Undo the conditioning: K = N^-1 K'.
    let kn = Matrix3::new(alpha, 0.0, u0, 0.0, beta, v0, 0.0, 0.0, 1.0);
    let k = n_cond
        .try_inverse()
        .map(|ni| ni * kn)
        .ok_or(CalibrationError::NoClosedForm {
            detail: "conditioning not invertible".to_owned(),
        })?;
    let initial = Intrinsics {
        fx_px: k[(0, 0)],
        fy_px: k[(1, 1)],
        cx_px: k[(0, 2)],
        cy_px: k[(1, 2)],
    };
    if initial.validate().is_err() {
        return Err(CalibrationError::NoClosedForm {
            detail: format!("{initial:?}"),
        });
    }
    Ok(k)
}

/// The nominal camera used when the closed form fails: principal point at the image centre,
/// focal length `(w + h) / 2` pixels (a normal lens).
fn nominal_k(width_px: u32, height_px: u32) -> Matrix3<f64> {
    let f = 0.5 * f64::from(width_px + height_px);
    Matrix3::new(
        f,
        0.0,
        0.5 * f64::from(width_px),
        0.0,
        f,
        0.5 * f64::from(height_px),
        0.0,
        0.0,
        1.0,
    )
}

/// Residual vector of all views.
fn residuals(views: &[CalibrationView], params: &[f64], out: &mut Vec<f64>) {
    out.clear();
    for (i, v) in views.iter().enumerate() {
        let pose = &params[N_INTR + 6 * i..N_INTR + 6 * i + 6];
        project_view(params, pose, &v.object_points, |k, p| {
            let m = v.image_points[k];
            out.push(p[0] - m[0]);
            out.push(p[1] - m[1]);
        });
    }
}

fn free_mask(n: usize, config: &CalibrationConfig) -> Vec<bool> {
    (0..n)
        .map(|j| match j {
            6 | 7 => config.estimate_tangential,
            8 => config.estimate_k3,
            _ => true,
        })
        .collect()
}

/// Relative standard deviations of `fx`, `fy`: `sqrt(s^2 (J^T J)^-1) / f` over the free
/// parameters, `s^2 = cost / (m - n_free)`.
fn focal_rel_std(
    jtj: &DMatrix<f64>,
    cost: f64,
    m: usize,
    params: &[f64],
    config: &CalibrationConfig,
) -> [f64; 2] {
    let free = free_mask(params.len(), config);
    let idx: Vec<usize> = (0..params.len()).filter(|j| free[*j]).collect();
    let k = idx.len();
    let sub = DMatrix::from_fn(k, k, |a, b| jtj[(idx[a], idx[b])]);
    let dof = m.saturating_sub(k).max(1);
    let s2 = cost / dof as f64;
    // Scale to unit diagonal before inverting, for conditioning.
    let d: Vec<f64> = (0..k)
        .map(|a| sub[(a, a)].max(f64::MIN_POSITIVE).sqrt())
        .collect();
    let scaled = DMatrix::from_fn(k, k, |a, b| sub[(a, b)] / (d[a] * d[b]));
    let Some(inv) = scaled.try_inverse() else {
        return [f64::INFINITY; 2];
    };
    [0, 1].map(|j| {
        let var = s2 * inv[(j, j)] / (d[j] * d[j]);
        if var.is_finite() && var >= 0.0 {
            var.sqrt() / params[j].abs()
        } else {
            f64::INFINITY
        }
    })
}

fn refine(
    views: &[CalibrationView],
    mut params: Vec<f64>,
    config: &CalibrationConfig,
) -> (Vec<f64>, usize, DMatrix<f64>, f64, usize) {
    let n = params.len();
    let free = free_mask(n, config);
    // Row ranges of each view in the residual vector.
    let mut offsets = Vec::with_capacity(views.len() + 1);
    let mut acc = 0;
    for v in views {
        offsets.push(acc);
        acc += 2 * v.object_points.len();
    }
    offsets.push(acc);
    let m = acc;
    let mut r = Vec::with_capacity(m);
    residuals(views, &params, &mut r);
    let mut cost: f64 = r.iter().map(|x| x * x).sum();
    let mut lambda = 1e-3;
    let mut it = 0;
    let mut rp = Vec::with_capacity(m);
    let mut rm = Vec::with_capacity(m);
    let mut last_jtj = DMatrix::<f64>::zeros(n, n);
    while it < config.max_iterations {
        it += 1;
        let mut jac = DMatrix::<f64>::zeros(m, n);
        for j in (0..n).filter(|j| free[*j]) {
            let h = 1e-6 * params[j].abs().max(if j < 4 { 1.0 } else { 1e-2 });
            let mut p = params.clone();
            p[j] += h;
            // A pose parameter moves only its own view: compute just those rows.
            if j >= N_INTR {
                let view = (j - N_INTR) / 6;
                let single = std::slice::from_ref(&views[view]);
                let shift = |q: &[f64]| {
                    let mut sub = q[..N_INTR].to_vec();
                    sub.extend_from_slice(&q[N_INTR + 6 * view..N_INTR + 6 * view + 6]);
                    sub
                };
                residuals(single, &shift(&p), &mut rp);
                p[j] -= 2.0 * h;
                residuals(single, &shift(&p), &mut rm);
                for (k, (a, b)) in rp.iter().zip(&rm).enumerate() {
                    jac[(offsets[view] + k, j)] = (a - b) / (2.0 * h);
                }
            } else {
                residuals(views, &p, &mut rp);
                p[j] -= 2.0 * h;
                residuals(views, &p, &mut rm);
                for (k, (a, b)) in rp.iter().zip(&rm).enumerate() {
                    jac[(k, j)] = (a - b) / (2.0 * h);
                }
            }
        }
        let jt = jac.transpose();
        let jtj = &jt * &jac;
        let jtr = &jt * DVector::from_column_slice(&r);
        last_jtj.copy_from(&jtj);
        let mut improved = false;
        for _ in 0..12 {
            let mut a = jtj.clone();
            for k in 0..n {
                if free[k] {
                    a[(k, k)] += lambda * jtj[(k, k)].max(1e-12);
                } else {
                    a[(k, k)] = 1.0;
                }
            }
            let Some(ch) = a.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let step = ch.solve(&(-&jtr));
            let q: Vec<f64> = params
                .iter()
                .zip(step.iter())
                .zip(&free)
                .map(|((p, s), f)| if *f { p + s } else { *p })
                .collect();
            residuals(views, &q, &mut rp);
            let c: f64 = rp.iter().map(|x| x * x).sum();
            if c.is_finite() && c <= cost {
                let rel = (cost - c) / cost.max(f64::MIN_POSITIVE);
                params = q;
                std::mem::swap(&mut r, &mut rp);
                cost = c;
                lambda = (lambda / 10.0).max(1e-15);
                improved = rel > 1e-15;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    (params, it, last_jtj, cost, m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal, Uniform};

    fn truth() -> CameraModel {
        CameraModel::new(
            1280,
            960,
            Intrinsics {
                fx_px: 1100.0,
                fy_px: 1105.0,
                cx_px: 642.0,
                cy_px: 478.0,
            },
            Distortion {
                k1: -0.21,
                k2: 0.05,
                p1: -0.0006,
                p2: 0.0004,
                k3: 0.0,
            },
        )
        .unwrap()
    }

    fn board() -> Vec<[f64; 2]> {
        (0..7)
            .flat_map(|r| (0..10).map(move |c| [f64::from(c) * 0.05, f64::from(r) * 0.05]))
            .collect()
    }

    fn synth(tilted: bool, seed: u64, n_views: usize) -> Vec<CalibrationView> {
        synth_with(tilted, seed, n_views, true)
    }

    fn synth_with(
        tilted: bool,
        seed: u64,
        n_views: usize,
        distorted: bool,
    ) -> Vec<CalibrationView> {
        let mut cam = truth();
        if !distorted {
            cam.distortion = Distortion::default();
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let ang = Uniform::new(-0.6, 0.6);
        let noise = Normal::new(0.0, 0.1).unwrap();
        let mut views = Vec::new();
        while views.len() < n_views {
            let (ax, ay) = if tilted {
                (ang.sample(&mut rng), ang.sample(&mut rng))
            } else {
                (0.0, 0.0)
            };
            let az = if tilted {
                0.5 * ang.sample(&mut rng)
            } else {
                0.0
            };
            let rot = Rotation3::from_scaled_axis(Vector3::new(ax, ay, az));
            let z = Uniform::new(0.8, 1.6).sample(&mut rng);
            let t = Vector3::new(
                Uniform::new(-0.3, 0.3).sample(&mut rng) * z,
                Uniform::new(-0.2, 0.2).sample(&mut rng) * z,
                z,
            ) - rot * Vector3::new(0.225, 0.15, 0.0);
            let mut img = Vec::new();
            let mut ok = true;
            for b in board() {
                let p = rot * Vector3::new(b[0], b[1], 0.0) + t;
                match cam.project_camera([p.x, p.y, p.z]) {
                    Some(q) if q[0] > 5.0 && q[1] > 5.0 && q[0] < 1274.0 && q[1] < 954.0 => {
                        img.push([q[0] + noise.sample(&mut rng), q[1] + noise.sample(&mut rng)]);
                    }
                    _ => ok = false,
                }
            }
            if ok {
                views.push(CalibrationView {
                    object_points: board(),
                    image_points: img,
                });
            }
        }
        views
    }

    #[test]
    fn recovers_synthetic_camera() {
        let views = synth(true, 5, 12);
        let c = calibrate(&views, 1280, 960, &CalibrationConfig::default()).unwrap();
        let t = truth();
        let rel = |a: f64, b: f64| (a - b).abs() / b;
        assert!(
            rel(c.model.intrinsics.fx_px, t.intrinsics.fx_px) < 0.005,
            "{c:?}"
        );
        assert!(
            rel(c.model.intrinsics.fy_px, t.intrinsics.fy_px) < 0.005,
            "{c:?}"
        );
        // 0.1 px per coordinate: the RMS of the residual vector is about 0.1 * sqrt(2).
        assert!(
            c.rms_reprojection_px > 0.1 && c.rms_reprojection_px < 0.16,
            "rms {}",
            c.rms_reprojection_px
        );
        assert!(
            (c.model.distortion.k1 - t.distortion.k1).abs() < 0.01,
            "{c:?}"
        );
        eprintln!(
            "iterations {} rel std {:?} rms {}",
            c.iterations, c.focal_rel_std, c.rms_reprojection_px
        );
        assert!(
            c.focal_rel_std[0] < 0.005 && c.focal_rel_std[1] < 0.005,
            "{c:?}"
        );
    }

    #[test]
    fn degenerate_input_is_named() {
        let views = synth(true, 9, 4);
        assert!(matches!(
            calibrate(&views[..2], 1280, 960, &CalibrationConfig::default()),
            Err(CalibrationError::TooFewViews { got: 2, need: 3 })
        ));
        let mut few = views.clone();
        few[1].object_points.truncate(5);
        few[1].image_points.truncate(5);
        assert!(matches!(
            calibrate(&few, 1280, 960, &CalibrationConfig::default()),
            Err(CalibrationError::TooFewCorners {
                view: 1,
                got: 5,
                ..
            })
        ));
        let mut mismatch = views.clone();
        mismatch[2].image_points.pop();
        assert!(matches!(
            calibrate(&mismatch, 1280, 960, &CalibrationConfig::default()),
            Err(CalibrationError::LengthMismatch { view: 2, .. })
        ));
        // Only translated, never tilted: all board planes parallel.
        let flat = synth(false, 3, 6);
        let e = calibrate(&flat, 1280, 960, &CalibrationConfig::default()).unwrap_err();
        eprintln!("{e}");
        assert!(
            matches!(e, CalibrationError::DegenerateMotion { .. }),
            "{e}"
        );
        // The same with a distortion-free lens (where the closed form itself breaks down).
        let e = calibrate(
            &synth_with(false, 4, 6, false),
            1280,
            960,
            &CalibrationConfig::default(),
        )
        .unwrap_err();
        eprintln!("{e}");
        assert!(
            matches!(e, CalibrationError::DegenerateMotion { .. }),
            "{e}"
        );
        // Collinear corners in a view.
        let mut line = views;
        line[0].object_points = (0..10).map(|i| [f64::from(i), 0.0]).collect();
        line[0].image_points = (0..10).map(|i| [f64::from(i) * 10.0, 5.0]).collect();
        let e = calibrate(&line, 1280, 960, &CalibrationConfig::default()).unwrap_err();
        assert!(matches!(e, CalibrationError::View { view: 0, .. }), "{e}");
    }
}
