//! The Rauch-Tung-Striebel smoother over a finished track's whole mixed camera / radar filter
//! history, with the same model as the forward pass.
//!
//! For step `k` (filtered `x_k, P_k`) and the next step's stored prediction
//! `x_{k+1|k}, P_{k+1|k}` and transition `F_{k+1}`:
//! `J = P_k F^T P_{k+1|k}^-1`, `x^s_k = x_k + J (x^s_{k+1} - x_{k+1|k})`,
//! `P^s_k = P_k + J (P^s_{k+1} - P_{k+1|k}) J^T`. The gain uses the inverse of the predicted
//! covariance by 2x2 blocks ([`crate::kalman::spd4_inverse`], with positive-definiteness
//! checks; chosen over a Cholesky solve for speed, see there), and every covariance is exactly
//! symmetric. Mathematically
//! `P^s_k <= P_k`; the property tests check it numerically.

use trajx_core::{SampleKind, Sensors, Timestamp};

use crate::TrackError;
use crate::history::{FilterStep, FinishedTrack};
use crate::kalman::{
    CvModel, Gaussian, StateMat, add_congruence, mul4, mul4_vec, spd4_inverse, symmetrise,
    transition_times,
};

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

fn gain(p_k: &StateMat, f: &StateMat, p_pred: &StateMat) -> Result<StateMat, TrackError> {
    let inv = spd4_inverse(p_pred).ok_or_else(|| TrackError::Numerical {
        operation: "RTS gain",
        detail: format!("predicted covariance not positive definite: {p_pred:?}"),
    })?;
    // J = P F^T Pp^-1 = (Pp^-1 F P)^T   (P, Pp symmetric)
    Ok(mul4(&inv, &transition_times(f, p_k)).transpose())
}

/// Smooths a finished track.
///
/// # Errors
/// [`TrackError::EmptyTrack`], [`TrackError::UnorderedSteps`], or [`TrackError::Numerical`]
/// when a stored predicted covariance is not positive definite.
pub fn smooth(track: &FinishedTrack) -> Result<Vec<SmoothedSample>, TrackError> {
    smooth_steps(track, &track.steps)
}

/// Smooths a sequence of filter steps (used by [`smooth`]; exposed for tests and benches).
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
    let mut next = last.filtered;
    for k in (0..n - 1).rev() {
        let s = &steps[k];
        let nx = &steps[k + 1];
        let j = gain(&s.filtered.p, &nx.transition, &nx.predicted.p)?;
        let x = s.filtered.x + mul4_vec(&j, &(next.x - nx.predicted.x));
        let p = add_congruence(&s.filtered.p, &j, &(next.p - nx.predicted.p));
        next = Gaussian { x, p };
        out[k] = SmoothedSample {
            t: s.t,
            smoothed: next,
            filtered: s.filtered,
            kind: s.kind,
            sensors: s.sensors,
        };
    }
    Ok(out)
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
    let (bt, f) = at.predict(model, b.t.secs_since(t));
    let j = gain(&at.p, &f, &bt.p)?;
    let x = at.x + j * (b.smoothed.x - bt.x);
    let p = symmetrise(&(at.p + j * (b.smoothed.p - bt.p) * j.transpose()));
    Ok(Gaussian { x, p })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kalman::StateVec;
    use nalgebra::{Matrix2, Vector2};
    use trajx_core::{SensorId, TrackId};

    fn step(
        t_secs: f64,
        est: &mut Gaussian,
        model: &CvModel,
        dt: f64,
        z: Option<[f64; 2]>,
    ) -> FilterStep {
        let (pred, f) = est.predict(model, dt);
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
            sensor: SensorId(0),
            transition: f,
            predicted: pred,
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
                sensor: SensorId(0),
                transition: StateMat::identity(),
                predicted: start,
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
