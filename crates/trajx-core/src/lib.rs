//! The shared vocabulary of trajx-rs.
//!
//! Every crate of the workspace speaks in these plain types: [`Timestamp`] (i64 nanoseconds since
//! the Unix epoch, UTC), sensor and track ids, [`ObjectClass`], raw sensor outputs
//! ([`CameraDetection`], [`RadarObject`]), the measurements the tracker consumes
//! ([`CameraMeasurement`], [`RadarMeasurement`], [`Measurement`]) and the finished
//! [`Trajectory`] made of [`TrajectoryPoint`]s. The types hold data only; algorithms live in the
//! crates that own them (geometry, tracking, evaluation, ...). Everything that is logged derives
//! `serde`.
//!
//! Conventions (see `ARCHITECTURE.md`): positions are metres, velocities metres per second,
//! angles radians, counter-clockwise from the frame's x axis; 2-D points are `[x, y]`; covariance
//! matrices are row-major `[[f64; N]; N]`. Each field name carries its unit (`length_m`,
//! `score`, `t`).
//!
//! ```
//! use trajx_core::{BBox, ObjectClass, Timestamp};
//!
//! let t = Timestamp::from_secs_f64(1.5);
//! assert_eq!(t.as_nanos(), 1_500_000_000);
//! assert!((t.add_secs(0.25).secs_since(t) - 0.25).abs() < 1e-12);
//!
//! let a = BBox::new(0.0, 0.0, 10.0, 10.0).unwrap();
//! let b = BBox::new(5.0, 0.0, 15.0, 10.0).unwrap();
//! assert!((a.iou(&b) - 1.0 / 3.0).abs() < 1e-12);
//! assert_eq!(ObjectClass::from_coco_id(2), ObjectClass::Car);
//! ```

mod angle;
mod bbox;
pub mod civil;
mod class;
mod frame;
mod ids;
mod measurement;
#[cfg(any(test, feature = "test-support"))]
pub mod support;
mod time;
mod trajectory;

pub use angle::{lerp_heading_rad, lerp2, wrap_angle};
pub use bbox::BBox;
pub use class::{ClassVotes, ObjectClass};
pub use frame::{DetectionFrame, RadarFrame, RawRecord, SensorFrame, TrackState};
pub use ids::{SensorId, SensorKind, TrackId};
pub use measurement::{
    CameraDetection, CameraMeasurement, Measurement, RadarMeasurement, RadarObject, ReferencePoint,
};
pub use time::{MAX_DURATION_SECS, Timestamp, secs_duration};
pub use trajectory::{LaneInfo, SampleKind, Sensors, Trajectory, TrajectoryFrame, TrajectoryPoint};

/// A 2-D covariance matrix, row-major, in square units of the quantity it describes.
pub type Cov2 = [[f64; 2]; 2];
/// A 4-D covariance matrix of the state `[x_m, y_m, vx_mps, vy_mps]`, row-major.
pub type Cov4 = [[f64; 4]; 4];

/// Errors raised when a core value is built from invalid numbers.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CoreError {
    /// A value that must be finite was NaN or infinite.
    #[error("{field} must be finite, got {value}")]
    NotFinite {
        /// Which field.
        field: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A bounding box whose max corner is not strictly beyond its min corner.
    #[error("degenerate box: min ({x_min}, {y_min}) max ({x_max}, {y_max})")]
    DegenerateBox {
        /// Left edge, pixels.
        x_min: f64,
        /// Top edge, pixels.
        y_min: f64,
        /// Right edge, pixels.
        x_max: f64,
        /// Bottom edge, pixels.
        y_max: f64,
    },
    /// A covariance matrix that is not symmetric positive semi-definite.
    #[error("{field} is not a valid covariance (symmetric, non-negative diagonal, PSD): {detail}")]
    BadCovariance {
        /// Which field.
        field: &'static str,
        /// What is wrong.
        detail: String,
    },
}

/// Relative asymmetry a 2x2 covariance may have ([`check_cov2`]).
const COV2_SYMMETRY_REL: f64 = 1e-9;
/// How negative a 2x2 covariance's determinant may be, relative to its larger variance
/// squared (rounding of a PSD matrix; [`check_cov2`]).
const COV2_DET_REL: f64 = 1e-12;

/// Whether `c` passes [`check_cov2`], without building its error: branch-free, for checks
/// on every measurement (the error, naming what is wrong, only for one that fails this).
#[inline]
#[must_use]
pub fn cov2_ok(c: &Cov2) -> bool {
    let finite =
        c[0][0].is_finite() & c[0][1].is_finite() & c[1][0].is_finite() & c[1][1].is_finite();
    if !finite {
        return false;
    }
    let scale = c[0][0].abs().max(c[1][1].abs()).max(1e-300);
    let det = c[0][0] * c[1][1] - c[0][1] * c[1][0];
    ((c[0][1] - c[1][0]).abs() <= COV2_SYMMETRY_REL * scale)
        & (c[0][0] >= 0.0)
        & (c[1][1] >= 0.0)
        & (det >= -COV2_DET_REL * scale * scale)
}

/// Checks that a 2x2 covariance is finite, symmetric (to 1e-9 relative) and positive
/// semi-definite. Used by every constructor that takes a covariance from outside.
///
/// # Errors
/// [`CoreError::BadCovariance`] naming `field` and what is wrong.
pub fn check_cov2(field: &'static str, c: &Cov2) -> Result<(), CoreError> {
    if cov2_ok(c) {
        return Ok(());
    }
    // which condition of `cov2_ok` fails, in words
    let bad = |detail: String| Err(CoreError::BadCovariance { field, detail });
    if c.iter().flatten().any(|v| !v.is_finite()) {
        return bad(format!("non-finite entry in {c:?}"));
    }
    let scale = c[0][0].abs().max(c[1][1].abs()).max(1e-300);
    if (c[0][1] - c[1][0]).abs() > COV2_SYMMETRY_REL * scale {
        return bad(format!("asymmetric: {} vs {}", c[0][1], c[1][0]));
    }
    if c[0][0] < 0.0 || c[1][1] < 0.0 {
        return bad(format!("negative variance on the diagonal: {c:?}"));
    }
    let det = c[0][0] * c[1][1] - c[0][1] * c[1][0];
    bad(format!("negative determinant {det}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cov2_checks_name_the_problem() {
        assert!(check_cov2("p", &[[1.0, 0.1], [0.1, 2.0]]).is_ok());
        let e = check_cov2("p", &[[1.0, 0.5], [0.1, 2.0]]).unwrap_err();
        assert!(e.to_string().contains("asymmetric"), "{e}");
        let e = check_cov2("p", &[[-1.0, 0.0], [0.0, 2.0]]).unwrap_err();
        assert!(e.to_string().contains("negative variance"), "{e}");
        let e = check_cov2("p", &[[1.0, 2.0], [2.0, 1.0]]).unwrap_err();
        assert!(e.to_string().contains("determinant"), "{e}");
        let e = check_cov2("p", &[[f64::NAN, 0.0], [0.0, 1.0]]).unwrap_err();
        assert!(e.to_string().contains("non-finite"), "{e}");
    }
}
