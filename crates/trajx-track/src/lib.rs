//! Tracking for trajx-rs (paper III-C and III-D): the baseline IoU tracker, the fused camera +
//! radar Kalman tracker, the RTS smoother and the finalisation of tracks into trajectories.
//!
//! * [`IouTracker`] / [`track_iou`]: Bochinski et al.'s IoU tracker with OTVision's
//!   `t_miss_max` keep-alive, reproducing OpenTrafficCam's output (the baseline to beat).
//! * [`FusionTracker`]: one constant-velocity Kalman filter per object in the Setup frame; each
//!   camera frame and radar cycle ([`trajx_core::SensorFrame`]) is associated globally at its own
//!   time (Hungarian over gated pairs: IoU + Mahalanobis for the camera, Mahalanobis for the
//!   radar), with time-based keep-alive; [`SensorMode`] restricts it to one sensor.
//! * [`smooth()`]: RTS smoothing of a [`FinishedTrack`]'s whole mixed sequence;
//!   [`finalise()`]: class vote, dimensions, heading, optional resampling, into a
//!   [`trajx_core::Trajectory`].
//!
//! Typical use (the daemon, replay): feed every time-ordered [`trajx_core::SensorFrame`] to
//! [`FusionTracker::process`], log [`StepOutput::updated`], pass each
//! [`StepOutput::finished`] track (and, at shutdown, [`FusionTracker::finish_all`]'s) to
//! [`finalise()`]. For diagnostics, [`StepOutput::associations`] names the track each
//! measurement went to and [`FusionTracker::explain_camera`] gives the camera gate's verdict
//! ([`CameraGate`]) on a measurement against every live track (the example
//! `camera_coverage` of the benches package uses both).
//!
//! Choices where the paper and the issue leave room (each documented at its item):
//! the camera IoU gate only applies against a *fresh* box of the same camera
//! ([`FusionConfig::box_max_age_secs`]), otherwise the Kalman gate alone decides; a camera
//! measurement is gated against a track a radar has updated with the sensors' registration
//! error added ([`FusionConfig::cross_sensor_std_m`], gate only, never the update); the radar
//! gate uses position and velocity (4 degrees of freedom), then a second, position-only stage
//! against confirmed tracks the cycle left unmatched
//! ([`FusionConfig::radar_position_gate_chi2`]); a radar measurement's score for `sigma_h`
//! is its existence probability (1 if unreported); `t_min` counts updates of either sensor;
//! late frames within [`FusionConfig::time_tolerance_secs`] update only tracks not newer than
//! them and never start tracks; double camera detections of a matched object start no track
//! ([`FusionConfig::duplicate_iou`]); predicted samples are recorded only when the sensor that
//! updated a track last misses it; dimension weights are `1 / (1 + (range / 50 m)^2)`.
//!
//! ```
//! use trajx_core::{
//!     ObjectClass, RadarMeasurement, RadarObject, ReferencePoint, SensorFrame, SensorId,
//!     Timestamp,
//! };
//! use trajx_track::{FinaliseConfig, FusionConfig, FusionTracker, finalise};
//!
//! let mut tracker = FusionTracker::new(FusionConfig::default())?;
//! // one vehicle approaching at 25 m/s, seen by a 20 Hz radar for 2 s
//! for k in 0..40 {
//!     let t = Timestamp::from_secs_f64(f64::from(k) * 0.05);
//!     let x = 150.0 - 25.0 * f64::from(k) * 0.05;
//!     let object = RadarObject {
//!         t,
//!         sensor: SensorId(1),
//!         object_id: 7,
//!         position_m: [x, 3.5],
//!         position_cov: [[0.04, 0.0], [0.0, 0.25]],
//!         velocity_mps: [-25.0, 0.0],
//!         velocity_cov: [[0.01, 0.0], [0.0, 0.04]],
//!         acceleration_mps2: None,
//!         heading_rad: None,
//!         length_m: Some(4.6),
//!         width_m: Some(1.9),
//!         height_m: Some(1.5),
//!         reference_point: ReferencePoint::FrontCentre,
//!         class: ObjectClass::Car,
//!         existence_probability: Some(0.99),
//!     };
//!     let m = RadarMeasurement {
//!         position_m: object.position_m,
//!         position_cov: object.position_cov,
//!         velocity_mps: object.velocity_mps,
//!         velocity_cov: object.velocity_cov,
//!         object,
//!     };
//!     let out = tracker.process(&SensorFrame::Radar { t, sensor: SensorId(1), measurements: vec![m] })?;
//!     assert_eq!(out.updated.len(), 1);
//! }
//! let finished = tracker.finish_all();
//! assert_eq!(finished.len(), 1);
//! let traj = finalise(&finished[0], &FinaliseConfig::default())?;
//! assert_eq!(traj.points.len(), 40);
//! assert_eq!(traj.class, ObjectClass::Car);
//! assert!((traj.length_m.unwrap() - 4.6).abs() < 1e-9);
//! assert!((traj.points[20].velocity_mps[0] + 25.0).abs() < 0.1);
//! # Ok::<(), trajx_track::TrackError>(())
//! ```

pub mod assign;
mod error;
pub mod finalise;
pub mod fusion;
pub mod history;
pub mod iou;
pub mod kalman;
pub mod smooth;

pub use error::TrackError;
pub use finalise::{FinaliseConfig, RangeWeight, finalise, trimmed_weighted_mean};
pub use fusion::{
    Association, CameraGate, FusionConfig, FusionTracker, GateReport, SensorMode,
    SkippedMeasurement, StepOutput, TrackerStats,
};
pub use history::{FilterStep, FinishedTrack, Observation, Observed};
pub use iou::{IouConfig, IouHit, IouTrack, IouTracker, track_iou};
pub use kalman::{CvModel, Gaussian, StateMat, StateVec};
pub use smooth::{PositionFix, SmoothedSample, filter_positions, smooth};
