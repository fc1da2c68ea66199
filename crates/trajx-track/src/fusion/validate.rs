//! The checks every measurement passes before it reaches the filter (finite values, valid
//! covariances, magnitudes the filter cannot overflow on).

use trajx_core::{CameraMeasurement, RadarMeasurement, Timestamp, check_cov2};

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

pub(super) fn validate_camera(
    t: Timestamp,
    index: usize,
    m: &CameraMeasurement,
) -> Result<(), TrackError> {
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
    check_finite(t, index, "position_m[0]", m.position_m[0])?;
    check_finite(t, index, "position_m[1]", m.position_m[1])?;
    check_finite(t, index, "velocity_mps[0]", m.velocity_mps[0])?;
    check_finite(t, index, "velocity_mps[1]", m.velocity_mps[1])?;
    check_cov(t, index, "position_cov", &m.position_cov)?;
    check_cov(t, index, "velocity_cov", &m.velocity_cov)
}
