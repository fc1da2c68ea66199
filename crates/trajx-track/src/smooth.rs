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
use crate::kalman::{CvModel, Gaussian, StateVec, Sym4, predict_cov};

/// One smoothed sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmoothedSample {
    /// Time.
    pub t: Timestamp,
    /// The smoothed estimate.
    pub smoothed: Gaussian,
    /// The forward filter's estimate at the same time.
    pub filtered: Gaussian,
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

/// The RTS gain `J = P F^T P_pred^-1` (4x4, row-major) for the constant-velocity transition
/// over `dt`: `P F^T = [[A + dt B, B], [B^T + dt D, D]] = [M1 M2]`, and with the block inverse
/// of `P_pred = [[Ap, Bp], [Bp^T, Dp]]` (`X = Ap^-1 Bp`, Schur complement
/// `S = Dp - Bp^T X`): `U = M1 X - M2`, `V = U S^-1`, `J = [M1 Ap^-1 + V X^T, -V]`.
#[inline]
fn rts_gain(p: &Sym4, p_pred: &Sym4, dt: f64) -> Result<[[f64; 4]; 4], TrackError> {
    let (a, b, d) = (&p.a, &p.b, &p.d);
    let sym = |m: &[f64; 3], i: usize, j: usize| m[i + j];
    // M = P F^T, rows
    let mut m = [[0.0; 4]; 4];
    for i in 0..2 {
        for j in 0..2 {
            m[i][j] = sym(a, i, j) + dt * b[i][j];
            m[i][2 + j] = b[i][j];
            m[2 + i][j] = b[j][i] + dt * sym(d, i, j);
            m[2 + i][2 + j] = sym(d, i, j);
        }
    }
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
    let mut j = [[0.0; 4]; 4];
    for (row, mr) in j.iter_mut().zip(&m) {
        let u = [
            mr[0] * x[0][0] + mr[1] * x[1][0] - mr[2],
            mr[0] * x[0][1] + mr[1] * x[1][1] - mr[3],
        ];
        let v = [u[0] * si[0] + u[1] * si[1], u[0] * si[1] + u[1] * si[2]];
        row[0] = (mr[0] * ai[0] + mr[1] * ai[1]) + (v[0] * x[0][0] + v[1] * x[0][1]);
        row[1] = (mr[0] * ai[1] + mr[1] * ai[2]) + (v[0] * x[1][0] + v[1] * x[1][1]);
        row[2] = -v[0];
        row[3] = -v[1];
    }
    Ok(j)
}

/// One RTS step: the smoothed estimate at a step with filtered `(x, p)` from the smoothed
/// estimate `(xs, ps)` of the step `dt` seconds after it.
#[inline]
fn rts_step(
    model: &CvModel,
    x: &[f64; 4],
    p: &Sym4,
    dt: f64,
    xs: &[f64; 4],
    ps: &Sym4,
) -> Result<([f64; 4], Sym4), TrackError> {
    let p_pred = predict_cov(p, model, dt);
    let j = rts_gain(p, &p_pred, dt)?;
    let x_pred = [x[0] + dt * x[2], x[1] + dt * x[3], x[2], x[3]];
    let dx = [
        xs[0] - x_pred[0],
        xs[1] - x_pred[1],
        xs[2] - x_pred[2],
        xs[3] - x_pred[3],
    ];
    let mut xo = *x;
    for (o, jr) in xo.iter_mut().zip(&j) {
        *o += (jr[0] * dx[0] + jr[1] * dx[1]) + (jr[2] * dx[2] + jr[3] * dx[3]);
    }
    // P^s = P + J (P^s_next - P_pred) J^T, upper triangle
    let dp = ps.sub(&p_pred);
    let dm = dp.matrix();
    let mut t = [[0.0; 4]; 4];
    for (tr, jr) in t.iter_mut().zip(&j) {
        for (c, v) in tr.iter_mut().enumerate() {
            *v = (jr[0] * dm[(0, c)] + jr[1] * dm[(1, c)])
                + (jr[2] * dm[(2, c)] + jr[3] * dm[(3, c)]);
        }
    }
    let e = |r: usize, c: usize| {
        let (tr, jc) = (&t[r], &j[c]);
        p.at(r, c) + ((tr[0] * jc[0] + tr[1] * jc[1]) + (tr[2] * jc[2] + tr[3] * jc[3]))
    };
    let po = Sym4 {
        a: [e(0, 0), e(0, 1), e(1, 1)],
        b: [[e(0, 2), e(0, 3)], [e(1, 2), e(1, 3)]],
        d: [e(2, 2), e(2, 3), e(3, 3)],
    };
    Ok((xo, po))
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
    let end = SmoothedSample {
        t: last.t,
        smoothed: last.filtered,
        filtered: last.filtered,
        kind: last.kind,
        sensors: last.sensors,
    };
    // filled back to front
    let mut out = vec![end; n];
    let model = &track.model;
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
        *o = SmoothedSample {
            t: s.t,
            smoothed: Gaussian {
                x: StateVec::from(xs),
                p: ps.matrix(),
            },
            filtered: s.filtered,
            kind: s.kind,
            sensors: s.sensors,
        };
    }
    Ok(out)
}

#[inline]
fn vec4(v: &StateVec) -> [f64; 4] {
    [v[0], v[1], v[2], v[3]]
}

/// The smoothed estimate at a time `t` between two smoothed samples `a` and `b`
/// (`a.t <= t <= b.t`), exactly as if `t` had been a prediction-only step of the forward pass:
/// predict `a`'s filtered estimate to `t`, then run the RTS step against `b`'s smoothed estimate.
///
/// # Errors
/// [`TrackError::Numerical`] when a covariance is not positive definite.
pub fn interpolate(
    model: &CvModel,
    a: &SmoothedSample,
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
            FinishedTrack {
                track_id: TrackId(1),
                model,
                steps,
                max_score: 1.0,
                hits: 5,
            }
        };
        let plain = smooth(&build(false)).unwrap();
        let with_mid = smooth(&build(true)).unwrap();
        let g = interpolate(&model, &plain[2], &plain[3], Timestamp::from_secs_f64(0.25)).unwrap();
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
