use trajx_core::{CoreError, Timestamp, TrackId};

/// Everything that can go wrong in this crate. Each variant carries the evidence.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrackError {
    /// A configuration value outside its valid range.
    #[error("config field `{field}` = {value} is invalid: {reason}")]
    InvalidConfig {
        /// The field, as named in the config struct.
        field: &'static str,
        /// The offending value.
        value: f64,
        /// What the field must satisfy.
        reason: &'static str,
    },
    /// A frame older than the newest frame seen by more than the configured tolerance.
    #[error(
        "frame at {t} is {behind_secs} s older than the newest frame at {latest}, beyond the \
         tolerance of {tolerance_secs} s"
    )]
    TimeWentBackwards {
        /// The frame's time.
        t: Timestamp,
        /// The newest frame time seen so far.
        latest: Timestamp,
        /// How far it is behind, seconds.
        behind_secs: f64,
        /// The configured tolerance, seconds.
        tolerance_secs: f64,
    },
    /// A measurement field that must be finite was NaN or infinite.
    #[error("measurement {index} of the frame at {t}: {field} = {value} is not finite")]
    NonFiniteMeasurement {
        /// Frame time.
        t: Timestamp,
        /// Index of the measurement in its frame.
        index: usize,
        /// Which field.
        field: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A measurement value beyond the physically plausible range (it would overflow the filter).
    #[error("measurement {index} of the frame at {t}: |{field}| = {value} exceeds {limit}")]
    OutOfRange {
        /// Frame time.
        t: Timestamp,
        /// Index of the measurement in its frame.
        index: usize,
        /// Which field.
        field: &'static str,
        /// The offending value.
        value: f64,
        /// The limit.
        limit: f64,
    },
    /// A measurement covariance that is not symmetric positive semi-definite.
    #[error("measurement {index} of the frame at {t}: {source}")]
    BadCovariance {
        /// Frame time.
        t: Timestamp,
        /// Index of the measurement in its frame.
        index: usize,
        /// What the core check found.
        source: CoreError,
    },
    /// A measurement of a late frame (older than the newest frame, within tolerance) that no
    /// track could take without being updated out of order; it is rejected rather than
    /// mis-applied, and it does not start a track (that would duplicate a live one).
    #[error(
        "measurement {index} of the late frame at {t} (newest frame {latest}) matched no track \
         that it could update in time order"
    )]
    StaleMeasurement {
        /// Frame time.
        t: Timestamp,
        /// Index of the measurement in its frame.
        index: usize,
        /// The newest frame time seen so far.
        latest: Timestamp,
    },
    /// A linear-algebra step failed (a matrix that should be positive definite was not).
    #[error("numerical failure in {operation}: {detail}")]
    Numerical {
        /// The operation.
        operation: &'static str,
        /// What went wrong.
        detail: String,
    },
    /// A finished track without any filter step.
    #[error("{track_id} has no filter steps")]
    EmptyTrack {
        /// The track.
        track_id: TrackId,
    },
    /// Filter steps whose times decrease.
    #[error("{track_id}: step {index} at {t} is earlier than the step before it at {previous}")]
    UnorderedSteps {
        /// The track.
        track_id: TrackId,
        /// Index of the offending step.
        index: usize,
        /// Its time.
        t: Timestamp,
        /// The time of the step before it.
        previous: Timestamp,
    },
}

/// Checks `lo <= value <= hi` (and finiteness) for a config field.
pub(crate) fn check_range(
    field: &'static str,
    value: f64,
    lo: f64,
    hi: f64,
    reason: &'static str,
) -> Result<(), TrackError> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(TrackError::InvalidConfig {
            field,
            value,
            reason,
        })
    }
}

/// Checks `value > 0` (and finiteness) for a config field.
pub(crate) fn check_positive(field: &'static str, value: f64) -> Result<(), TrackError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(TrackError::InvalidConfig {
            field,
            value,
            reason: "must be finite and > 0",
        })
    }
}
