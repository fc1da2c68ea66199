//! The checks every measurement passes before it reaches the filter (finite values, valid
//! covariances, magnitudes the filter cannot overflow on).

use trajx_core::{CameraMeasurement, RadarMeasurement, Timestamp, check_cov2, cov2_ok};

use crate::TrackError;

/// Largest accepted |coordinate| (m) or |velocity| (m/s) of a measurement.
pub const MAX_ABS_VALUE: f64 = 1e6;
/// Largest accepted variance of a measurement, m^2 or (m/s)^2.
pub const MAX_VARIANCE: f64 = 1e8;

fn check_finite(t: Timestamp, index: usize, field: &'static str, v: f64) -> Result<(), TrackError> {
    if !v.is_finite() {
        return Err(TrackError::NonFiniteMeasurement {
            t,
            index,
            field,
            value: v,
        });
    }
    if v.abs() > MAX_ABS_VALUE {
        return Err(TrackError::OutOfRange {
            t,
            index,
            field,
            value: v,
            limit: MAX_ABS_VALUE,
        });
    }
    Ok(())
}

fn check_cov(
    t: Timestamp,
    index: usize,
    field: &'static str,
    c: &[[f64; 2]; 2],
) -> Result<(), TrackError> {
    check_cov2(field, c).map_err(|source| TrackError::BadCovariance { t, index, source })?;
    for v in [c[0][0], c[1][1]] {
        if v > MAX_VARIANCE {
            return Err(TrackError::OutOfRange {
                t,
                index,
                field,
                value: v,
                limit: MAX_VARIANCE,
            });
        }
    }
    Ok(())
}

/// Whether `v` passes [`check_finite`].
#[inline]
fn finite_ok(v: f64) -> bool {
    v.is_finite() && v.abs() <= MAX_ABS_VALUE
}

/// Whether `c` passes [`check_cov`], without building an error (the checks run on every
/// measurement; the error path, with its text, only for a measurement that fails this).
#[inline]
fn cov_ok(c: &[[f64; 2]; 2]) -> bool {
    cov2_ok(c) & (c[0][0] <= MAX_VARIANCE) & (c[1][1] <= MAX_VARIANCE)
}

pub(super) fn validate_camera(
    t: Timestamp,
    index: usize,
    m: &CameraMeasurement,
) -> Result<(), TrackError> {
    if finite_ok(m.position_m[0])
        & finite_ok(m.position_m[1])
        & m.detection.score.is_finite()
        & cov_ok(&m.position_cov)
    {
        return Ok(());
    }
    check_finite(t, index, "position_m[0]", m.position_m[0])?;
    check_finite(t, index, "position_m[1]", m.position_m[1])?;
    if !m.detection.score.is_finite() {
        return Err(TrackError::NonFiniteMeasurement {
            t,
            index,
            field: "detection.score",
            value: m.detection.score,
        });
    }
    check_cov(t, index, "position_cov", &m.position_cov)
}

pub(super) fn validate_radar(
    t: Timestamp,
    index: usize,
    m: &RadarMeasurement,
) -> Result<(), TrackError> {
    if finite_ok(m.position_m[0])
        & finite_ok(m.position_m[1])
        & finite_ok(m.velocity_mps[0])
        & finite_ok(m.velocity_mps[1])
        & cov_ok(&m.position_cov)
        & cov_ok(&m.velocity_cov)
    {
        return Ok(());
    }
    check_finite(t, index, "position_m[0]", m.position_m[0])?;
    check_finite(t, index, "position_m[1]", m.position_m[1])?;
    check_finite(t, index, "velocity_mps[0]", m.velocity_mps[0])?;
    check_finite(t, index, "velocity_mps[1]", m.velocity_mps[1])?;
    check_cov(t, index, "position_cov", &m.position_cov)?;
    check_cov(t, index, "velocity_cov", &m.velocity_cov)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A value from the edges of what the checks tell apart (exact limits, NaN, infinities,
    /// signs, subnormal and huge magnitudes) or an ordinary one.
    fn value() -> impl Strategy<Value = f64> {
        prop_oneof![
            Just(0.0),
            Just(-0.0),
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
            Just(MAX_ABS_VALUE),
            Just(-MAX_ABS_VALUE),
            Just(MAX_VARIANCE),
            Just(MAX_VARIANCE * (1.0 + f64::EPSILON)),
            Just(f64::MAX),
            Just(1e-310),
            -2.0..2.0f64,
            -2e8..2e8f64,
        ]
    }

    proptest! {
        /// The fast checks accept exactly what the full ones (with their errors) accept.
        #[test]
        fn fast_checks_agree_with_the_full_ones(
            p in [value(), value()],
            c in [value(), value(), value(), value()],
            sym in any::<bool>(),
        ) {
            let t = Timestamp::from_nanos(0);
            let c = [[c[0], c[1]], [if sym { c[1] } else { c[2] }, c[3]]];
            let full = check_finite(t, 0, "x", p[0]).is_ok()
                && check_finite(t, 0, "y", p[1]).is_ok()
                && check_cov(t, 0, "c", &c).is_ok();
            prop_assert_eq!(finite_ok(p[0]) && finite_ok(p[1]) && cov_ok(&c), full);
        }
    }
}
