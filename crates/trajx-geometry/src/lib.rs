//! Geometry of trajx-rs: everything between a pixel, metres on the road and the globe.
//!
//! * [`frames`]: SE(2) [`Pose2`], SE(3) [`Pose3`], [`Similarity2`], point and vector types kept
//!   apart, covariance rotation, and Umeyama fits ([`fit_rigid2`], [`fit_similarity2`]) for
//!   `map_from_setup`.
//! * [`geodesy`]: WGS84 <-> ECEF <-> local ENU ([`LocalEnu`]), WGS84 <-> UTM ([`Utm`],
//!   Krueger series), for dGPS ground truth and georeferenced maps.
//! * [`homography`]: [`Homography`] (`road_from_image`), normalised DLT, RANSAC and
//!   Levenberg-Marquardt fits ([`fit_homography`]), Jacobian and covariance propagation.
//! * [`camera`]: pinhole + Brown-Conrady [`CameraModel`], undistortion with a convergence check,
//!   [`RemapTable`] for whole `u8` images, extrinsics and projection ([`PinholeCamera`]),
//!   calibration files ([`CameraCalibration`]: TOML, JSON, ROS `camera_info` YAML).
//! * [`calibration`]: Zhang's method ([`calibrate`]) with joint Levenberg-Marquardt refinement.
//! * [`footpoint`](mod@footpoint): the lower front centre of a vehicle from its box with the paper's angle
//!   correction, and [`camera_measurement`] (Setup position, covariance, width).
//!
//! Transforms are named `b_from_a` and applied as `p_b = b_from_a * p_a` (see
//! `ARCHITECTURE.md`).
//!
//! ```
//! use trajx_geometry::{Point2, Pose2, fit_rigid2};
//!
//! // The Setup frame sits at (100, 50) in the Map frame, turned by 30 degrees.
//! let map_from_setup = Pose2::new(100.0, 50.0, 30f64.to_radians());
//! let p_map = map_from_setup * Point2::new(10.0, 0.0);
//! assert!((p_map.x - (100.0 + 10.0 * 30f64.to_radians().cos())).abs() < 1e-12);
//!
//! // Recover the pose from three correspondences.
//! let setup = [[0.0, 0.0], [10.0, 0.0], [0.0, 5.0]];
//! let map: Vec<[f64; 2]> = setup.iter().map(|p| map_from_setup.transform_point(*p)).collect();
//! let fitted = fit_rigid2(&setup, &map).unwrap();
//! assert!((fitted.yaw_rad - map_from_setup.yaw_rad).abs() < 1e-12);
//! ```
//!
//! From a detector box to the tracker's measurement: fit `road_from_image` on surveyed points,
//! then map a detection's footpoint into the Setup frame with its covariance.
//!
//! ```
//! use trajx_core::{BBox, CameraDetection, ObjectClass, SensorId, Timestamp};
//! use trajx_geometry::{HomographyConfig, PixelNoise, Pose2, camera_measurement, fit_homography};
//!
//! // Pixel -> road metres of five surveyed marks (a camera looking down a road).
//! let px = [[412.0, 1010.0], [1530.0, 1002.0], [1088.0, 612.0], [801.0, 615.0], [960.0, 760.0]];
//! let road = [[20.0, 4.0], [20.0, -4.0], [80.0, -4.0], [80.0, 4.0], [45.0, 0.0]];
//! let fit = fit_homography(&px, &road, &HomographyConfig::default()).unwrap();
//! let road_from_image = fit.homography;
//! // The Setup frame is the Road frame turned by 2 degrees.
//! let setup_from_road = Pose2::new(0.0, 0.0, 2f64.to_radians());
//! let det = CameraDetection {
//!     t: Timestamp::from_secs_f64(12.5),
//!     sensor: SensorId(1),
//!     bbox: BBox::new(900.0, 700.0, 1010.0, 790.0).unwrap(),
//!     class: ObjectClass::Car,
//!     score: 0.9,
//! };
//! let m = camera_measurement(&det, &road_from_image, &setup_from_road, &PixelNoise::default(), None)
//!     .unwrap();
//! assert!(m.position_m[0] > 20.0 && m.position_m[0] < 80.0);
//! // Range is less certain than the lateral position.
//! assert!(m.position_cov[0][0] > m.position_cov[1][1]);
//! ```

#![expect(
    clippy::neg_cmp_op_on_partial_ord,
    reason = "`!(x > 0.0)` is the NaN-rejecting comparison this crate uses on purpose"
)]

pub mod calibration;
pub mod camera;
pub mod footpoint;
pub mod frames;
pub mod geodesy;
pub mod homography;
pub mod polygon;

pub use calibration::{
    Calibration, CalibrationConfig, CalibrationError, CalibrationView, CornerFile, calibrate,
};
pub use camera::{
    CameraCalibration, CameraError, CameraModel, Distortion, Intrinsics, PinholeCamera, RemapTable,
    UndistortConfig,
};
pub use footpoint::{
    Footpoint, FootpointError, FootpointModel, PixelNoise, camera_measurement,
    camera_measurement_with, footpoint,
};
pub use frames::{
    FrameError, Point2, Pose2, Pose3, Pose3Params, Similarity2, Vector2, fit_rigid2,
    fit_similarity2, rms_residual_m, rotate_cov2, wrap_angle,
};
pub use geodesy::{
    GeodesyError, Hemisphere, LocalEnu, Utm, Wgs84, ecef_to_geodetic, geodetic_to_ecef,
    utm_to_wgs84, utm_zone, wgs84_to_utm, wgs84_to_utm_in_zone,
};
pub use homography::{
    Conditioner, HoldoutReport, Homography, HomographyConfig, HomographyError, HomographyFit,
    RansacConfig, fit_dlt, fit_homography, fit_homography_with_holdout,
};
pub use polygon::Polygon;
