//! The footpoint of a vehicle: its lower front centre on the road, from its image box, with the
//! correction for vehicles seen at an angle (paper III-B), and the measurement the tracker eats.
//!
//! # Geometric model
//!
//! The paper takes "the center of the lower bounding box edge" as the lower front centre and
//! "geometrically compensate" the error when a vehicle drives at an angle to the camera "by
//! using driving direction information from the object's history", without giving the formula.
//! trajx-rs decides as follows (all in the Setup frame, on the road plane, vehicle height
//! ignored):
//!
//! * The vehicle's footprint is a rectangle of length `L` and width `W` with heading `psi`; its
//!   front centre `F` is what we want.
//! * The camera sits at [`FootpointModel::camera_position_setup_m`] (the Setup origin by
//!   default: Setup is fixed to the sensor mount). The line of sight to the raw footpoint `P0`
//!   (the bottom-edge centre mapped through `road_from_image` and `setup_from_road`) has the unit
//!   direction `s`, and `t` is `s` turned 90 degrees counter-clockwise.
//! * The box's lower edge images the footprint point nearest to the camera along `s`, and the
//!   box's horizontal centre images the middle of the footprint's extent along `t`. With `beta`
//!   the angle from `s` to the heading, the footprint corners relative to `F` give
//!
//!   `P0 - F = ( -(W/2) |sin beta| + min(0, -L cos beta) ) s + ( -(L/2) sin beta ) t`.
//!
//!   For a vehicle driving straight towards the camera (`beta = pi`) the offset is zero: the
//!   bottom-edge centre is the front centre. For one driving away, the raw point is near the rear
//!   and the front is `L` further on.
//! * The footprint's extent across the line of sight, measured as the road distance between the
//!   box's two lower corners, is `w_perp = W |cos beta| + L |sin beta|`. With a per-class aspect
//!   ratio `L = k W` ([`FootpointModel::length_to_width`]) this gives
//!   `W = w_perp / (|cos beta| + k |sin beta|)`, reported as `width_m`. Without a heading the
//!   vehicle is assumed to face the camera (`beta = pi`): no correction and `W = w_perp`.
//!
//! # Noise
//!
//! Each box edge is taken to have an independent pixel error with standard deviation
//! `max(floor_px, edge_sigma_fraction * size)`, where `size` is the box width for the left and
//! right edges and the box height for the bottom edge ([`PixelNoise`]). The bottom-edge centre
//! `u = (x_min + x_max) / 2, v = y_max` then has the diagonal covariance
//! `diag(sigma_x^2 / 2, sigma_y^2)`, which is pushed through the homography's Jacobian at that
//! pixel (first order) and rotated into the Setup frame. The correction itself is treated as
//! exact (its uncertainty from the heading and the nominal aspect ratio is not propagated).
//!
//! The boxes must be in the pixel space the homography was fitted in (trajx-rs undistorts frames
//! before detection, as the paper does). A box whose lower edge lies beyond the homography's
//! vanishing line (`w <= 0`, see [`Homography::w_at`]) is refused as off-road: fitted
//! homographies are oriented towards their fit points; orient one built from a plain matrix
//! with [`Homography::oriented_towards`].

use serde::{Deserialize, Serialize};
use trajx_core::{BBox, CameraDetection, CameraMeasurement, ObjectClass};

use crate::frames::Pose2;
use crate::homography::{Homography, sandwich};

/// Errors of the footpoint computation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FootpointError {
    /// The box's lower edge lies on (or beyond) the homography's vanishing line.
    #[error("pixel ({u_px}, {v_px}) does not map onto the road (at or beyond the horizon)")]
    OffRoad {
        /// Pixel u.
        u_px: f64,
        /// Pixel v.
        v_px: f64,
    },
    /// A noise or model parameter out of range.
    #[error("{field} = {value} is invalid: {reason}")]
    BadParameter {
        /// Field.
        field: &'static str,
        /// Value.
        value: f64,
        /// Why.
        reason: &'static str,
    },
    /// The footpoint coincides with the camera position, so the line of sight is undefined.
    #[error("footpoint at the camera position ({x_m}, {y_m}): no line of sight")]
    AtCamera {
        /// x, metres (Setup).
        x_m: f64,
        /// y, metres (Setup).
        y_m: f64,
    },
}

/// Pixel noise of detector boxes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PixelNoise {
    /// Standard deviation of an edge as a fraction of the box size along that axis
    /// (dimensionless; default 0.02, i.e. 2 %, in line with an IoU of about 0.9 between
    /// detections and ground truth as the paper reports).
    pub edge_sigma_fraction: f64,
    /// Lower bound of the edge standard deviation, pixels (default 1.0: boxes are quantised to
    /// whole pixels by most detectors).
    pub floor_px: f64,
}

impl Default for PixelNoise {
    fn default() -> Self {
        Self {
            edge_sigma_fraction: 0.02,
            floor_px: 1.0,
        }
    }
}

impl PixelNoise {
    /// `(sigma_x, sigma_y)` of the box's vertical and horizontal edges, pixels.
    #[must_use]
    pub fn edge_sigmas_px(&self, bbox: &BBox) -> (f64, f64) {
        (
            (self.edge_sigma_fraction * bbox.width_px()).max(self.floor_px),
            (self.edge_sigma_fraction * bbox.height_px()).max(self.floor_px),
        )
    }

    fn validate(&self) -> Result<(), FootpointError> {
        for (field, value) in [
            ("edge_sigma_fraction", self.edge_sigma_fraction),
            ("floor_px", self.floor_px),
        ] {
            if !(value >= 0.0 && value.is_finite()) {
                return Err(FootpointError::BadParameter {
                    field,
                    value,
                    reason: "must be finite and non-negative",
                });
            }
        }
        Ok(())
    }
}

/// Parameters of the angle correction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FootpointModel {
    /// Position of the camera on the road plane in the Setup frame, metres (default the Setup
    /// origin).
    pub camera_position_setup_m: [f64; 2],
    /// Length over width of cars and vans (default 4.5 / 1.8,
    /// [`trajx_core::ObjectClass::nominal_dimensions_m`]).
    pub car_length_to_width: f64,
    /// Length over width of trucks and buses (default 12.0 / 2.55, as above).
    pub truck_length_to_width: f64,
    /// Length over width of motorcycles (default 2.1 / 0.8, as above).
    pub two_wheeler_length_to_width: f64,
}

/// Length over width of a class's nominal footprint.
fn aspect(class: ObjectClass) -> f64 {
    let [l, w] = class.nominal_footprint_m();
    l / w
}

impl Default for FootpointModel {
    fn default() -> Self {
        Self {
            camera_position_setup_m: [0.0, 0.0],
            car_length_to_width: aspect(ObjectClass::Car),
            truck_length_to_width: aspect(ObjectClass::Truck),
            two_wheeler_length_to_width: aspect(ObjectClass::Motorcycle),
        }
    }
}

impl FootpointModel {
    /// The aspect ratio `L / W` used for a class (that of cars for unknown classes).
    #[must_use]
    pub fn length_to_width(&self, class: ObjectClass) -> f64 {
        match class {
            ObjectClass::Truck | ObjectClass::Bus => self.truck_length_to_width,
            ObjectClass::Motorcycle => self.two_wheeler_length_to_width,
            _ => self.car_length_to_width,
        }
    }
}

/// A footpoint in the Setup frame with the quantities it was derived from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Footpoint {
    /// Corrected lower front centre, Setup frame, metres.
    pub position_m: [f64; 2],
    /// The uncorrected bottom-edge centre mapped to the Setup frame, metres.
    pub raw_position_m: [f64; 2],
    /// Covariance of `position_m`, m^2.
    pub position_cov: [[f64; 2]; 2],
    /// Estimated vehicle width, metres.
    pub width_m: f64,
    /// Road distance between the box's lower corners (extent across the line of sight), metres.
    pub cross_extent_m: f64,
}

/// Computes the footpoint of `bbox` (see the module docs).
///
/// # Errors
/// [`FootpointError::OffRoad`] when the box's lower edge does not map onto the road,
/// [`FootpointError::BadParameter`] for invalid noise, model or heading values,
/// [`FootpointError::AtCamera`] when the footpoint is at the camera position.
pub fn footpoint(
    bbox: &BBox,
    class: ObjectClass,
    road_from_image: &Homography,
    setup_from_road: &Pose2,
    noise: &PixelNoise,
    heading_rad: Option<f64>,
    model: &FootpointModel,
) -> Result<Footpoint, FootpointError> {
    noise.validate()?;
    if let Some(h) = heading_rad
        && !h.is_finite()
    {
        return Err(FootpointError::BadParameter {
            field: "heading_rad",
            value: h,
            reason: "must be finite",
        });
    }
    let k = model.length_to_width(class);
    if !(k > 0.0 && k.is_finite()) {
        return Err(FootpointError::BadParameter {
            field: "length_to_width",
            value: k,
            reason: "must be finite and positive",
        });
    }
    let bottom = bbox.bottom_centre_px();
    let to_setup = |p: [f64; 2]| -> Result<[f64; 2], FootpointError> {
        let off = FootpointError::OffRoad {
            u_px: p[0],
            v_px: p[1],
        };
        // Beyond the vanishing line the homography maps "behind the camera".
        if !(road_from_image.w_at(p) > 0.0) {
            return Err(off);
        }
        let road = road_from_image.apply(p).ok_or(off)?;
        Ok(setup_from_road.transform_point(road))
    };
    let raw = to_setup(bottom)?;
    let left = to_setup([bbox.x_min_px, bbox.y_max_px])?;
    let right = to_setup([bbox.x_max_px, bbox.y_max_px])?;
    let cross_extent_m = (right[0] - left[0]).hypot(right[1] - left[1]);

    // Covariance of the bottom-edge centre, through the homography, into Setup.
    let (sx, sy) = noise.edge_sigmas_px(bbox);
    let pixel_cov = [[0.5 * sx * sx, 0.0], [0.0, sy * sy]];
    let j = road_from_image
        .jacobian_at(bottom)
        .ok_or(FootpointError::OffRoad {
            u_px: bottom[0],
            v_px: bottom[1],
        })?;
    let position_cov = setup_from_road.transform_cov(&sandwich(&j, &pixel_cov));

    let Some(heading) = heading_rad else {
        return Ok(Footpoint {
            position_m: raw,
            raw_position_m: raw,
            position_cov,
            width_m: cross_extent_m,
            cross_extent_m,
        });
    };
    let c = model.camera_position_setup_m;
    let (dx, dy) = (raw[0] - c[0], raw[1] - c[1]);
    let range = dx.hypot(dy);
    if !(range > 1e-9) {
        return Err(FootpointError::AtCamera {
            x_m: raw[0],
            y_m: raw[1],
        });
    }
    let s = [dx / range, dy / range];
    let t = [-s[1], s[0]];
    let beta = heading - dy.atan2(dx);
    let (sb, cb) = beta.sin_cos();
    let width_m = cross_extent_m / (cb.abs() + k * sb.abs());
    let length_m = k * width_m;
    let off_s = -0.5 * width_m * sb.abs() + (-length_m * cb).min(0.0);
    let off_t = -0.5 * length_m * sb;
    let offset = [off_s * s[0] + off_t * t[0], off_s * s[1] + off_t * t[1]];
    Ok(Footpoint {
        position_m: [raw[0] - offset[0], raw[1] - offset[1]],
        raw_position_m: raw,
        position_cov,
        width_m,
        cross_extent_m,
    })
}

/// The tracker's measurement from a detection, with the default [`FootpointModel`].
///
/// # Errors
/// As [`footpoint`].
pub fn camera_measurement(
    det: &CameraDetection,
    road_from_image: &Homography,
    setup_from_road: &Pose2,
    noise: &PixelNoise,
    heading_rad: Option<f64>,
) -> Result<CameraMeasurement, FootpointError> {
    camera_measurement_with(
        det,
        road_from_image,
        setup_from_road,
        noise,
        heading_rad,
        &FootpointModel::default(),
    )
}

/// As [`camera_measurement`] with an explicit [`FootpointModel`].
///
/// # Errors
/// As [`footpoint`].
pub fn camera_measurement_with(
    det: &CameraDetection,
    road_from_image: &Homography,
    setup_from_road: &Pose2,
    noise: &PixelNoise,
    heading_rad: Option<f64>,
    model: &FootpointModel,
) -> Result<CameraMeasurement, FootpointError> {
    let f = footpoint(
        &det.bbox,
        det.class,
        road_from_image,
        setup_from_road,
        noise,
        heading_rad,
        model,
    )?;
    Ok(CameraMeasurement {
        detection: *det,
        position_m: f.position_m,
        position_cov: f.position_cov,
        width_m: f.width_m.is_finite().then_some(f.width_m),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{CameraModel, Distortion, Intrinsics, PinholeCamera};
    use crate::frames::Pose3;
    use crate::homography::{HomographyConfig, fit_homography};
    use trajx_core::{SensorId, Timestamp};

    /// A distortion-free camera 10 m above the Setup origin, pitched 15 degrees down, and the
    /// exact road_from_image of it (Road = Setup here).
    fn rig() -> (PinholeCamera, Homography) {
        let model = CameraModel::new(
            1920,
            1080,
            Intrinsics {
                fx_px: 1800.0,
                fy_px: 1800.0,
                cx_px: 960.0,
                cy_px: 540.0,
            },
            Distortion::default(),
        )
        .unwrap();
        let cam = PinholeCamera::from_mount(
            model,
            &Pose3::from_xyz_rpy(0.0, 0.0, 10.0, 0.0, 15f64.to_radians(), 0.0),
        );
        let mut src = Vec::new();
        let mut dst = Vec::new();
        for x in [25.0, 40.0, 60.0, 90.0] {
            for y in [-8.0, 0.0, 8.0] {
                src.push(cam.project_point_setup([x, y, 0.0]).unwrap());
                dst.push([x, y]);
            }
        }
        let h = fit_homography(&src, &dst, &HomographyConfig::default())
            .unwrap()
            .homography;
        (cam, h)
    }

    /// The image box of a footprint (flat, height ignored as in the model): bounding box of the
    /// projected corners.
    fn box_of(cam: &PinholeCamera, front: [f64; 2], heading: f64, l: f64, w: f64) -> BBox {
        let (s, c) = heading.sin_cos();
        let f = [c, s];
        let lat = [-s, c];
        let mut pts = Vec::new();
        for (a, b) in [(0.0, 0.5), (0.0, -0.5), (-1.0, 0.5), (-1.0, -0.5)] {
            let p = [
                front[0] + a * l * f[0] + b * w * lat[0],
                front[1] + a * l * f[1] + b * w * lat[1],
                0.0,
            ];
            pts.push(cam.project_point_setup(p).unwrap());
        }
        let xs = pts.iter().map(|p| p[0]);
        let ys = pts.iter().map(|p| p[1]);
        BBox::new(
            xs.clone().fold(f64::INFINITY, f64::min),
            ys.clone().fold(f64::INFINITY, f64::min),
            xs.fold(f64::NEG_INFINITY, f64::max),
            ys.fold(f64::NEG_INFINITY, f64::max),
        )
        .unwrap()
    }

    #[test]
    fn approaching_car_straight_on_needs_no_correction() {
        let (cam, h) = rig();
        // Driving towards the camera along -x, front centre at (50, 0).
        let b = box_of(&cam, [50.0, 0.0], std::f64::consts::PI, 4.6, 1.85);
        let f = footpoint(
            &b,
            ObjectClass::Car,
            &h,
            &Pose2::IDENTITY,
            &PixelNoise::default(),
            Some(std::f64::consts::PI),
            &FootpointModel::default(),
        )
        .unwrap();
        assert!(
            (f.position_m[0] - 50.0).abs() < 1e-6 && f.position_m[1].abs() < 1e-6,
            "{f:?}"
        );
        assert!((f.width_m - 1.85).abs() < 1e-6, "{f:?}");
    }

    #[test]
    fn angled_car_is_corrected() {
        let (cam, h) = rig();
        // Changing lanes towards the camera at 20 degrees, off to the side of the line of sight.
        let heading = std::f64::consts::PI - 20f64.to_radians();
        let front = [45.0, 4.0];
        let b = box_of(&cam, front, heading, 4.6, 1.85);
        let run = |hd: Option<f64>| {
            footpoint(
                &b,
                ObjectClass::Car,
                &h,
                &Pose2::IDENTITY,
                &PixelNoise::default(),
                hd,
                &FootpointModel::default(),
            )
            .unwrap()
        };
        let raw = run(None);
        let fixed = run(Some(heading));
        let err = |p: [f64; 2]| (p[0] - front[0]).hypot(p[1] - front[1]);
        // Without the correction the error is tens of centimetres or more...
        assert!(
            err(raw.position_m) > 0.3,
            "raw error {}",
            err(raw.position_m)
        );
        // ...with it, the flat-footprint model is exact up to the perspective of the lower edge.
        assert!(
            err(fixed.position_m) < 0.05,
            "corrected error {}",
            err(fixed.position_m)
        );
        // The width comes from the lower corners, which perspective puts at slightly different
        // ranges: within 10 %.
        assert!((fixed.width_m - 1.85).abs() < 0.185, "{fixed:?}");
        assert!(
            (raw.width_m - 1.85).abs() > 1.0,
            "uncorrected, the width is the cross extent"
        );
    }

    #[test]
    fn measurement_covariance_grows_with_range_along_the_line_of_sight() {
        let (cam, h) = rig();
        let det = |front: [f64; 2]| CameraDetection {
            t: Timestamp::from_nanos(1),
            sensor: SensorId(3),
            bbox: box_of(&cam, front, std::f64::consts::PI, 4.6, 1.85),
            class: ObjectClass::Car,
            score: 0.9,
        };
        let near = camera_measurement(
            &det([30.0, 0.0]),
            &h,
            &Pose2::IDENTITY,
            &PixelNoise::default(),
            None,
        )
        .unwrap();
        let far = camera_measurement(
            &det([80.0, 0.0]),
            &h,
            &Pose2::IDENTITY,
            &PixelNoise::default(),
            None,
        )
        .unwrap();
        trajx_core::check_cov2("near", &near.position_cov).unwrap();
        // Range (x) is far less certain than lateral position (y), as the paper assumes.
        assert!(
            near.position_cov[0][0] > 4.0 * near.position_cov[1][1],
            "{:?}",
            near.position_cov
        );
        assert!(far.position_cov[0][0] > near.position_cov[0][0]);
        assert!((far.width_m.unwrap() - 1.85).abs() < 1e-3);
        // The covariance follows the Setup rotation.
        let rotated = camera_measurement(
            &det([30.0, 0.0]),
            &h,
            &Pose2::new(0.0, 0.0, std::f64::consts::FRAC_PI_2),
            &PixelNoise::default(),
            None,
        )
        .unwrap();
        assert!((rotated.position_cov[1][1] - near.position_cov[0][0]).abs() < 1e-12);
        assert!((rotated.position_m[1] - 30.0).abs() < 1e-6);
    }

    #[test]
    fn typed_errors() {
        let (_, h) = rig();
        // A box whose lower edge is above the horizon.
        // The horizon is at v = 540 - 1800 tan(15 deg) = 57.7 px.
        let b = BBox::new(900.0, 5.0, 1000.0, 40.0).unwrap();
        let e = footpoint(
            &b,
            ObjectClass::Car,
            &h,
            &Pose2::IDENTITY,
            &PixelNoise::default(),
            None,
            &FootpointModel::default(),
        );
        assert!(matches!(e, Err(FootpointError::OffRoad { .. })), "{e:?}");
        let bad = PixelNoise {
            edge_sigma_fraction: -1.0,
            floor_px: 1.0,
        };
        let b = BBox::new(900.0, 700.0, 1000.0, 760.0).unwrap();
        assert!(matches!(
            footpoint(
                &b,
                ObjectClass::Car,
                &h,
                &Pose2::IDENTITY,
                &bad,
                None,
                &FootpointModel::default()
            ),
            Err(FootpointError::BadParameter {
                field: "edge_sigma_fraction",
                ..
            })
        ));
        assert!(matches!(
            footpoint(
                &b,
                ObjectClass::Car,
                &h,
                &Pose2::IDENTITY,
                &PixelNoise::default(),
                Some(f64::NAN),
                &FootpointModel::default()
            ),
            Err(FootpointError::BadParameter {
                field: "heading_rad",
                ..
            })
        ));
    }
}
