//! The Rauch-Tung-Striebel smoother over a finished track's whole mixed camera / radar filter
//! history, with the same model as the forward pass.
//!
//! For step `k` (filtered `x_k, P_k`), the prediction from it to the next step,
//! `x_{k+1|k}, P_{k+1|k}` (recomputed here with the track's model over the step's
//! [`FilterStep::dt_secs`]: the same function on the same numbers as the forward filter, so
//! the same prediction), and its transition `F`:
//! `J = P_k F^T P_{k+1|k}^-1`, `x^s_k = x_k + J (x^s_{k+1} - x_{k+1|k})`,
//! `P^s_k = P_k + J (P^s_{k+1} - P_{k+1|k}) J^T`.
//!
//! Every step is written out on the 2x2 blocks of the constant-velocity model
//! (`F = [[I, dt I], [0, I]]`): `P F^T` and `F P F^T + Q` in closed form, the gain from the
//! block inverse of `P_{k+1|k}` (one reciprocal of each 2x2 pivot's determinant, with
//! positive-definiteness checks), and the covariances stored as their ten distinct numbers, so
//! every one is exactly symmetric. The gain does not depend on the recursion, so only the
//! last two products of a step wait on the step after it. Mathematically `P^s_k <= P_k`; the
//! property tests check it numerically.

use trajx_core::{SampleKind, Sensors, Timestamp};

use crate::TrackError;
use crate::history::{FilterStep, FinishedTrack};
use crate::kalman::{CvModel, Gaussian, StateVec, Sym4, predict_cov, update_position_sym};

mod dispatch;

/// One smoothed sample (the forward filter's estimate at the same time is its
/// [`FilterStep`]'s, at the same index of the track's steps).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmoothedSample {
    /// Time.
    pub t: Timestamp,
    /// The smoothed estimate.
    pub smoothed: Gaussian,
    /// Measured, predicted or interpolated.
    pub kind: SampleKind,
    /// Which sensors contributed.
    pub sensors: Sensors,
}

/// A predicted covariance that is not positive definite, as an error (out of line).
#[cold]
#[inline(never)]
fn gain_error(p_pred: &Sym4) -> TrackError {
    TrackError::Numerical {
        operation: "RTS gain",
        detail: format!(
            "predicted covariance not positive definite: {:?}",
            p_pred.matrix()
        ),
    }
}

/// The inverse of a symmetric 2x2 block `[m00, m01, m11]` as `[i00, i01, i11]`: one
/// reciprocal of the determinant; `None` unless positive definite.
#[inline]
fn inv_sym2(m: [f64; 3]) -> Option<[f64; 3]> {
    let det = m[0] * m[2] - m[1] * m[1];
    if !(m[0] > 0.0 && det > 0.0 && det.is_finite()) {
        return None;
    }
    let inv = 1.0 / det;
    Some([m[2] * inv, -m[1] * inv, m[0] * inv])
}

/// A 4x4 matrix by columns (`m[c][r]`): the layout in which the products below run on pairs
/// of rows at once.
type Cols4 = [[f64; 4]; 4];

/// `a * s + b * t` on columns.
#[inline(always)]
fn axpy2(a: &[f64; 4], s: f64, b: &[f64; 4], t: f64) -> [f64; 4] {
    [
        a[0] * s + b[0] * t,
        a[1] * s + b[1] * t,
        a[2] * s + b[2] * t,
        a[3] * s + b[3] * t,
    ]
}

/// The RTS gain `J = P F^T P_pred^-1` by columns, for the constant-velocity transition over
/// `dt`: `P F^T = [[A + dt B, B], [B^T + dt D, D]] = [M1 M2]`, and with the block inverse of
/// `P_pred = [[Ap, Bp], [Bp^T, Dp]]` (`X = Ap^-1 Bp`, Schur complement `S = Dp - Bp^T X`):
/// `U = M1 X - M2`, `V = U S^-1`, `J = [M1 Ap^-1 + V X^T, -V]`.
#[inline(always)]
fn rts_gain(p: &Cols4, p_pred: &Sym4, dt: f64) -> Result<Cols4, TrackError> {
    // M = P F^T by columns: M[:, j] = P[:, j] + dt P[:, 2 + j], M[:, 2 + j] = P[:, 2 + j]
    let m0 = axpy2(&p[0], 1.0, &p[2], dt);
    let m1 = axpy2(&p[1], 1.0, &p[3], dt);
    let ai = inv_sym2(p_pred.a).ok_or_else(|| gain_error(p_pred))?;
    let bp = &p_pred.b;
    let x = [
        [
            ai[0] * bp[0][0] + ai[1] * bp[1][0],
            ai[0] * bp[0][1] + ai[1] * bp[1][1],
        ],
        [
            ai[1] * bp[0][0] + ai[2] * bp[1][0],
            ai[1] * bp[0][1] + ai[2] * bp[1][1],
        ],
    ];
    let btx = |i: usize, j: usize| bp[0][i] * x[0][j] + bp[1][i] * x[1][j];
    let dp = &p_pred.d;
    let si = inv_sym2([dp[0] - btx(0, 0), dp[1] - btx(0, 1), dp[2] - btx(1, 1)])
        .ok_or_else(|| gain_error(p_pred))?;
    let sub = |a: [f64; 4], b: &[f64; 4]| [a[0] - b[0], a[1] - b[1], a[2] - b[2], a[3] - b[3]];
    let u0 = sub(axpy2(&m0, x[0][0], &m1, x[1][0]), &p[2]);
    let u1 = sub(axpy2(&m0, x[0][1], &m1, x[1][1]), &p[3]);
    let v0 = axpy2(&u0, si[0], &u1, si[1]);
    let v1 = axpy2(&u0, si[1], &u1, si[2]);
    let add = |a: [f64; 4], b: [f64; 4]| [a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3]];
    let neg = |a: [f64; 4]| a.map(|v| -v);
    Ok([
        add(
            axpy2(&m0, ai[0], &m1, ai[1]),
            axpy2(&v0, x[0][0], &v1, x[0][1]),
        ),
        add(
            axpy2(&m0, ai[1], &m1, ai[2]),
            axpy2(&v0, x[1][0], &v1, x[1][1]),
        ),
        neg(v0),
        neg(v1),
    ])
}

/// `sum_k a[k] * s[k]` on columns.
#[inline(always)]
fn comb4(a: &Cols4, s: [f64; 4]) -> [f64; 4] {
    let l = axpy2(&a[0], s[0], &a[1], s[1]);
    let r = axpy2(&a[2], s[2], &a[3], s[3]);
    [l[0] + r[0], l[1] + r[1], l[2] + r[2], l[3] + r[3]]
}

/// One RTS step: the smoothed estimate at a step with filtered `(x, p)` from the smoothed
/// estimate `(xs, ps)` of the step `dt` seconds after it.
#[inline(always)]
fn rts_step(
    model: &CvModel,
    x: &[f64; 4],
    p: &Sym4,
    dt: f64,
    xs: &[f64; 4],
    ps: &Sym4,
) -> Result<([f64; 4], Sym4), TrackError> {
    let p_pred = predict_cov(p, model, dt);
    let pc = p.cols();
    let j = rts_gain(&pc, &p_pred, dt)?;
    let x_pred = [x[0] + dt * x[2], x[1] + dt * x[3], x[2], x[3]];
    let dx = [
        xs[0] - x_pred[0],
        xs[1] - x_pred[1],
        xs[2] - x_pred[2],
        xs[3] - x_pred[3],
    ];
    let jx = comb4(&j, dx);
    let xo = [x[0] + jx[0], x[1] + jx[1], x[2] + jx[2], x[3] + jx[3]];
    // P^s = P + J (P^s_next - P_pred) J^T: T = J dP by columns, then W = T J^T by columns
    // (W[:, c] = sum_m T[:, m] J[c, m]), its upper triangle
    let dp = ps.sub(&p_pred).cols();
    let t = [
        comb4(&j, dp[0]),
        comb4(&j, dp[1]),
        comb4(&j, dp[2]),
        comb4(&j, dp[3]),
    ];
    // W[:, c] = sum_m T[:, m] J[c, m], only the rows of the upper triangle
    let half = |h: usize, c: usize| {
        let (t0, t1, t2, t3) = (&t[0], &t[1], &t[2], &t[3]);
        let jc = [j[0][c], j[1][c], j[2][c], j[3][c]];
        [
            (t0[h] * jc[0] + t1[h] * jc[1]) + (t2[h] * jc[2] + t3[h] * jc[3]),
            (t0[h + 1] * jc[0] + t1[h + 1] * jc[1]) + (t2[h + 1] * jc[2] + t3[h + 1] * jc[3]),
        ]
    };
    let (w0, w1) = (half(0, 0), half(0, 1));
    let (w2, w2b) = (half(0, 2), half(2, 2));
    let (w3, w3b) = (half(0, 3), half(2, 3));
    let (a, b, d) = (&p.a, &p.b, &p.d);
    let po = Sym4 {
        a: [a[0] + w0[0], a[1] + w1[0], a[2] + w1[1]],
        b: [
            [b[0][0] + w2[0], b[0][1] + w3[0]],
            [b[1][0] + w2[1], b[1][1] + w3[1]],
        ],
        d: [d[0] + w2b[0], d[1] + w3b[0], d[2] + w3b[1]],
    };
    Ok((xo, po))
}

/// A position measurement for [`filter_positions`] (a camera's, or a radar's without its
/// velocity).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionFix {
    /// Measurement time.
    pub t: Timestamp,
    /// Position `[x, y]`, metres.
    pub position_m: [f64; 2],
    /// Its covariance (row-major, symmetric; the upper triangle is read), m^2.
    pub position_cov: [[f64; 2]; 2],
}

/// The forward Kalman filter over a sequence of position measurements, for smoothing a
/// track filtered outside [`crate::FusionTracker`] (filterpy's `batch_filter`): `prior` is
/// the first step as it is; each fix is predicted to from the step before with `model` over
/// the time between them ([`Gaussian::predict`]) and applied as [`Gaussian::update_position`]
/// (the same arithmetic on the same numbers), a measured step with `prior`'s sensor and
/// sensors and no observation. Feed the result to [`FinishedTrack::from_steps`] and
/// [`smooth`]. Compiled for the CPU it runs on, as the smoother (`dispatch`).
///
/// # Errors
/// [`TrackError::TimeWentBackwards`] when a fix is older than the step before it,
/// [`TrackError::Numerical`] when an innovation covariance is not positive definite.
pub fn filter_positions(
    model: &CvModel,
    prior: &FilterStep,
    fixes: &[PositionFix],
) -> Result<Vec<FilterStep>, TrackError> {
    let mut steps = Vec::with_capacity(fixes.len() + 1);
    dispatch::forward(model, prior, fixes, &mut steps)?;
    Ok(steps)
}

/// [`filter_positions`]' loop, into `steps` (for [`dispatch`] to compile twice).
#[inline(always)]
fn forward_pass(
    model: &CvModel,
    prior: &FilterStep,
    fixes: &[PositionFix],
    steps: &mut Vec<FilterStep>,
) -> Result<(), TrackError> {
    steps.push(*prior);
    let mut x = vec4(&prior.filtered.x);
    let mut p = Sym4::upper(&prior.filtered.p);
    let mut t = prior.t;
    for f in fixes {
        if f.t < t {
            return Err(TrackError::TimeWentBackwards {
                t: f.t,
                latest: t,
                behind_secs: t.secs_since(f.t),
                tolerance_secs: 0.0,
            });
        }
        let dt = f.t.secs_since(t);
        let xp = [x[0] + dt * x[2], x[1] + dt * x[3], x[2], x[3]];
        let pp = predict_cov(&p, model, dt);
        let r = &f.position_cov;
        (x, p, _) = update_position_sym(&xp, &pp, f.position_m, [r[0][0], r[0][1], r[1][1]])?;
        t = f.t;
        steps.push(FilterStep {
            t,
            dt_secs: dt,
            sensor: prior.sensor,
            filtered: Gaussian {
                x: StateVec::from(x),
                p: p.matrix(),
            },
            kind: SampleKind::Measured,
            sensors: prior.sensors,
            observation: None,
        });
    }
    Ok(())
}

/// Smooths a finished track.
///
/// # Errors
/// [`TrackError::EmptyTrack`], [`TrackError::UnorderedSteps`], or [`TrackError::Numerical`]
/// when a predicted covariance is not positive definite.
pub fn smooth(track: &FinishedTrack) -> Result<Vec<SmoothedSample>, TrackError> {
    smooth_steps(track, &track.steps)
}

/// Smooths a sequence of filter steps (used by [`smooth`]; exposed for tests and benches),
/// with `track`'s model.
///
/// # Errors
/// As [`smooth`].
pub fn smooth_steps(
    track: &FinishedTrack,
    steps: &[FilterStep],
) -> Result<Vec<SmoothedSample>, TrackError> {
    let Some(last) = steps.last() else {
        return Err(TrackError::EmptyTrack {
            track_id: track.track_id,
        });
    };
    for (i, w) in steps.windows(2).enumerate() {
        if w[1].t < w[0].t {
            return Err(TrackError::UnorderedSteps {
                track_id: track.track_id,
                index: i + 1,
                t: w[1].t,
                previous: w[0].t,
            });
        }
    }
    let n = steps.len();
    // filled back to front (one allocation: a second buffer for the recursion made the
    // allocator return and re-fault pages between calls)
    let end = SmoothedSample {
        t: last.t,
        smoothed: last.filtered,
        kind: last.kind,
        sensors: last.sensors,
    };
    let mut out = vec![end; n];
    dispatch::backward(&track.model, steps, &mut out)?;
    Ok(out)
}

/// The backward recursion over `steps` into `out` (as long, its last sample already the last
/// step's filtered estimate); [`dispatch::backward`] calls it compiled for the CPU it runs on.
#[inline(always)]
fn backward_pass(
    model: &CvModel,
    steps: &[FilterStep],
    out: &mut [SmoothedSample],
) -> Result<(), TrackError> {
    let n = steps.len().min(out.len());
    let Some(last) = steps[..n].last() else {
        return Ok(());
    };
    let mut xs = vec4(&last.filtered.x);
    let mut ps = Sym4::upper(&last.filtered.p);
    let mut dt = last.dt_secs;
    for (s, o) in steps[..n - 1].iter().zip(&mut out[..n - 1]).rev() {
        (xs, ps) = rts_step(
            model,
            &vec4(&s.filtered.x),
            &Sym4::upper(&s.filtered.p),
            dt,
            &xs,
            &ps,
        )?;
        dt = s.dt_secs;
        o.t = s.t;
        o.smoothed = Gaussian {
            x: StateVec::from(xs),
            p: ps.matrix(),
        };
        o.kind = s.kind;
        o.sensors = s.sensors;
    }
    Ok(())
}

#[inline]
fn vec4(v: &StateVec) -> [f64; 4] {
    [v[0], v[1], v[2], v[3]]
}

/// The smoothed estimate at a time `t` between the filter step `a` and the smoothed sample `b`
/// of the step after it (`a.t <= t <= b.t`), exactly as if `t` had been a prediction-only step
/// of the forward pass: predict `a`'s filtered estimate to `t`, then run the RTS step against
/// `b`'s smoothed estimate.
///
/// # Errors
/// [`TrackError::Numerical`] when a covariance is not positive definite.
pub fn interpolate(
    model: &CvModel,
    a: &FilterStep,
    b: &SmoothedSample,
    t: Timestamp,
) -> Result<Gaussian, TrackError> {
    let (at, _) = a.filtered.predict(model, t.secs_since(a.t));
    let (x, p) = rts_step(
        model,
        &vec4(&at.x),
        &Sym4::upper(&at.p),
        b.t.secs_since(t),
        &vec4(&b.smoothed.x),
        &Sym4::upper(&b.smoothed.p),
    )?;
    Ok(Gaussian {
        x: StateVec::from(x),
        p: p.matrix(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kalman::StateMat;
    use nalgebra::{Matrix2, Vector2};
    use trajx_core::{SensorId, TrackId};

    fn step(
        t_secs: f64,
        est: &mut Gaussian,
        model: &CvModel,
        dt: f64,
        z: Option<[f64; 2]>,
    ) -> FilterStep {
        let (pred, _) = est.predict(model, dt);
        let post = match z {
            Some(z) => {
                pred.update_position(&Vector2::from(z), &Matrix2::new(0.5, 0.1, 0.1, 0.2))
                    .unwrap()
                    .0
            }
            None => pred,
        };
        *est = post;
        FilterStep {
            t: Timestamp::from_secs_f64(t_secs),
            dt_secs: dt,
            sensor: SensorId(0),
            filtered: post,
            kind: if z.is_some() {
                SampleKind::Measured
            } else {
                SampleKind::Predicted
            },
            sensors: Sensors::NONE,
            observation: None,
        }
    }

    #[test]
    fn interpolation_equals_a_prediction_only_step() {
        let model = CvModel::default();
        let start = Gaussian {
            x: StateVec::new(0.0, 0.0, 10.0, 1.0),
            p: StateMat::from_diagonal(&StateVec::new(1.0, 1.0, 4.0, 4.0)),
        };
        let zs = [[1.1, 0.0], [2.0, 0.3], [3.2, 0.2], [3.9, 0.5]];
        // without and with a prediction-only step at 0.25 s, between 0.2 s and 0.3 s
        let build = |with_mid: bool| {
            let mut est = start;
            let mut steps = vec![FilterStep {
                t: Timestamp::from_secs_f64(0.0),
                dt_secs: 0.0,
                sensor: SensorId(0),
                filtered: start,
                kind: SampleKind::Measured,
                sensors: Sensors::NONE,
                observation: None,
            }];
            let mut t = 0.0;
            for (k, z) in zs.iter().enumerate() {
                let tk = 0.1 * (k + 1) as f64;
                if with_mid && k == 2 {
                    steps.push(step(0.25, &mut est, &model, 0.25 - t, None));
                    t = 0.25;
                }
                steps.push(step(tk, &mut est, &model, tk - t, Some(*z)));
                t = tk;
            }
            FinishedTrack::from_steps(TrackId(1), model, steps)
        };
        let plain = smooth(&build(false)).unwrap();
        let with_mid = smooth(&build(true)).unwrap();
        let g = interpolate(
            &model,
            &build(false).steps[2],
            &plain[3],
            Timestamp::from_secs_f64(0.25),
        )
        .unwrap();
        let m = &with_mid[3];
        assert!(
            (g.x - m.smoothed.x).abs().max() < 1e-9,
            "{} vs {}",
            g.x,
            m.smoothed.x
        );
        assert!((g.p - m.smoothed.p).abs().max() < 1e-9);
        // and the other samples are unaffected by the extra step
        assert!((plain[4].smoothed.x - with_mid[5].smoothed.x).abs().max() < 1e-9);
        assert!((plain[1].smoothed.x - with_mid[1].smoothed.x).abs().max() < 1e-9);
    }
}
