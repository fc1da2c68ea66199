//! The Rauch-Tung-Striebel smoother over a finished track's whole mixed camera / radar filter
//! history, with the same model as the forward pass.
//!
//! For step `k` (filtered `x_k, P_k`) and the next step's stored prediction
//! `x_{k+1|k}, P_{k+1|k}` and transition `F_{k+1}`:
//! `J = P_k F^T P_{k+1|k}^-1`, `x^s_k = x_k + J (x^s_{k+1} - x_{k+1|k})`,
//! `P^s_k = P_k + J (P^s_{k+1} - P_{k+1|k}) J^T`. The gain is computed with a Cholesky solve,
//! never an explicit inverse, and every covariance is symmetrised. Mathematically
//! `P^s_k <= P_k`; the property tests check it numerically.

use trajx_core::{SampleKind, Sensors, Timestamp};

use crate::TrackError;
use crate::fusion::{FilterStep, FinishedTrack};
use crate::kalman::{CvModel, Gaussian, StateMat, symmetrise};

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
    let chol = symmetrise(p_pred)
        .cholesky()
        .ok_or_else(|| TrackError::Numerical {
            operation: "RTS gain",
            detail: format!("predicted covariance not positive definite: {p_pred:?}"),
        })?;
    // J = P F^T Pp^-1  <=>  Pp J^T = F P   (P, Pp symmetric)
    Ok(chol.solve(&(f * p_k)).transpose())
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
    let mut out = Vec::with_capacity(n);
    out.push(SmoothedSample {
        t: last.t,
        smoothed: last.filtered,
        filtered: last.filtered,
        kind: last.kind,
        sensors: last.sensors,
    });
    let mut next = last.filtered;
    for k in (0..n - 1).rev() {
        let s = &steps[k];
        let nx = &steps[k + 1];
        let j = gain(&s.filtered.p, &nx.transition, &nx.predicted.p)?;
        let x = s.filtered.x + j * (next.x - nx.predicted.x);
        let p = symmetrise(&(s.filtered.p + j * (next.p - nx.predicted.p) * j.transpose()));
        next = Gaussian { x, p };
        out.push(SmoothedSample {
            t: s.t,
            smoothed: next,
            filtered: s.filtered,
            kind: s.kind,
            sensors: s.sensors,
        });
    }
    out.reverse();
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
