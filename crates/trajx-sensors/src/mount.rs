//! The radar's mount pose in the Setup frame, and the step from a [`RadarObject`] (radar frame,
//! some reference point of the outline) to a [`RadarMeasurement`] (Setup frame, front centre).
//!
//! Decisions (the paper says only that the radar reports in Setup after its own calibration,
//! with "low uncertainty in x and medium uncertainty in y"):
//! - **Transform**: `p_setup = R(yaw) p_radar + [x, y]`, `v_setup = R(yaw) v_radar` (the mount
//!   is static), `C_setup = R C R^T`. The pose is a plain SE(2) here, so the crate does not
//!   depend on an unfinished geometry crate; `yaw_rad` is the boresight's angle from Setup `x`,
//!   counter-clockwise.
//! - **Heading** used to move the reference point, in this order: the radar's reported
//!   heading (`heading_rad`); else the direction of the velocity when the speed is at least
//!   [`MeasurementConfig::min_speed_for_heading_mps`]; else the radar's boresight (a vehicle
//!   standing in front of a roadside radar most likely points along the road). See
//!   [`resolve_heading`].
//! - **Size**: the reported length and width; where the radar sends none (or zero), the
//!   class-typical size of [`ClassSizes`].
//! - **Reference point**: the offset from the reported point to the front centre, in the
//!   vehicle's frame, is `((0.5 - fx) L, (0 - fy) W)` with `(fx, fy)` =
//!   [`trajx_core::ReferencePoint::offset_fraction`]; it is rotated by the heading. The shift
//!   is treated as exact (no source gives a length or heading uncertainty worth propagating:
//!   the ARS548 capture sends length std 0), so the covariance is that of the reported point.
//! - **No standard deviations** (an all-zero covariance, as from radars that send none): a
//!   line-of-sight model, `range_sigma_m` along the line of sight and `range * azimuth_sigma`
//!   across it, rotated into Setup; with a mount height the ground-range sigma grows by
//!   slant/ground range. Velocities likewise with a radial (Doppler) and a tangential sigma.

use serde::{Deserialize, Serialize};
use trajx_core::{Cov2, ObjectClass, RadarMeasurement, RadarObject, check_cov2};

/// Why an object could not be brought into Setup.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MountError {
    /// A number that must be finite was not.
    #[error("{field} must be finite, got {value}")]
    NotFinite {
        /// Which field.
        field: &'static str,
        /// The value.
        value: f64,
    },
    /// A covariance from the radar that is not one.
    #[error(transparent)]
    BadCovariance(#[from] trajx_core::CoreError),
}

/// Typical vehicle sizes `[length_m, width_m]` per class, used where the radar sends none.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ClassSizes {
    /// Car, default 4.5 x 1.8 m. Every default is [`ObjectClass::nominal_footprint_m`].
    pub car_m: [f64; 2],
    /// Bus, default 12.0 x 2.55 m.
    pub bus_m: [f64; 2],
    /// Truck, default 12.0 x 2.55 m (between a rigid truck and a semi-trailer).
    pub truck_m: [f64; 2],
    /// Motorcycle, default 2.1 x 0.8 m.
    pub motorcycle_m: [f64; 2],
    /// Unknown, default as a car.
    pub unknown_m: [f64; 2],
}

impl Default for ClassSizes {
    fn default() -> Self {
        Self {
            car_m: ObjectClass::Car.nominal_footprint_m(),
            bus_m: ObjectClass::Bus.nominal_footprint_m(),
            truck_m: ObjectClass::Truck.nominal_footprint_m(),
            motorcycle_m: ObjectClass::Motorcycle.nominal_footprint_m(),
            unknown_m: ObjectClass::Unknown.nominal_footprint_m(),
        }
    }
}

impl ClassSizes {
    /// `[length_m, width_m]` of `class`.
    #[must_use]
    pub fn of(&self, class: ObjectClass) -> [f64; 2] {
        match class {
            ObjectClass::Car => self.car_m,
            ObjectClass::Bus => self.bus_m,
            ObjectClass::Truck => self.truck_m,
            ObjectClass::Motorcycle => self.motorcycle_m,
            ObjectClass::Unknown => self.unknown_m,
        }
    }
}

/// Tuning of the object-to-measurement step. The paper gives no numbers; the defaults are
/// typical of 77 GHz traffic radars.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct MeasurementConfig {
    /// Line-of-sight range sigma when the radar sends no position std, m (default 0.25).
    pub range_sigma_m: f64,
    /// Azimuth sigma when the radar sends no position std, rad (default 0.005, ~0.3 deg:
    /// 0.5 m across the line of sight at 100 m).
    pub azimuth_sigma_rad: f64,
    /// Radial (Doppler) velocity sigma when the radar sends no velocity std, m/s
    /// (default 0.1).
    pub radial_velocity_sigma_mps: f64,
    /// Tangential velocity sigma when the radar sends no velocity std, m/s (default 1.0).
    pub tangential_velocity_sigma_mps: f64,
    /// Below this speed the velocity gives no heading, m/s (default 1.0).
    pub min_speed_for_heading_mps: f64,
    /// Sizes used when the radar sends none.
    pub class_sizes: ClassSizes,
}

impl Default for MeasurementConfig {
    fn default() -> Self {
        Self {
            range_sigma_m: 0.25,
            azimuth_sigma_rad: 0.005,
            radial_velocity_sigma_mps: 0.1,
            tangential_velocity_sigma_mps: 1.0,
            min_speed_for_heading_mps: 1.0,
            class_sizes: ClassSizes::default(),
        }
    }
}

/// Where a radar sits in the Setup frame, and how its objects become measurements.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct RadarMount {
    /// Radar position `x` in Setup, m.
    pub x_m: f64,
    /// Radar position `y` in Setup, m.
    pub y_m: f64,
    /// Height of the radar above the road, m (used by the line-of-sight model only: the
    /// radar's object lists are already on the road plane).
    pub height_m: f64,
    /// Angle of the boresight from Setup `x`, counter-clockwise, rad.
    pub yaw_rad: f64,
    /// The measurement model.
    pub config: MeasurementConfig,
}

/// Where the heading used for the reference-point shift came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum HeadingSource {
    /// The radar reported it.
    Reported,
    /// From the direction of the velocity.
    Velocity,
    /// The radar's boresight (object slow or standing, no heading reported).
    Boresight,
}

/// The heading of `o` in the radar frame, rad, and where it came from (see the module docs).
#[must_use]
pub fn resolve_heading(o: &RadarObject, config: &MeasurementConfig) -> (f64, HeadingSource) {
    if let Some(h) = o.heading_rad.filter(|h| h.is_finite()) {
        return (h, HeadingSource::Reported);
    }
    let [vx, vy] = o.velocity_mps;
    if vx.hypot(vy) >= config.min_speed_for_heading_mps {
        return (vy.atan2(vx), HeadingSource::Velocity);
    }
    (0.0, HeadingSource::Boresight)
}

fn rot(a: f64, p: [f64; 2]) -> [f64; 2] {
    let (s, c) = a.sin_cos();
    [c * p[0] - s * p[1], s * p[0] + c * p[1]]
}

fn rot_cov(a: f64, m: &Cov2) -> Cov2 {
    let (s, c) = a.sin_cos();
    let r = [[c, -s], [s, c]];
    let mut rm = [[0.0; 2]; 2];
    for i in 0..2 {
        for j in 0..2 {
            rm[i][j] = r[i][0] * m[0][j] + r[i][1] * m[1][j];
        }
    }
    let mut out = [[0.0; 2]; 2];
    for i in 0..2 {
        for j in 0..2 {
            out[i][j] = rm[i][0] * r[j][0] + rm[i][1] * r[j][1];
        }
    }
    // Exact symmetry against rounding.
    let off = 0.5 * (out[0][1] + out[1][0]);
    out[0][1] = off;
    out[1][0] = off;
    out
}

fn is_zero(c: &Cov2) -> bool {
    c.iter().flatten().all(|&v| v == 0.0)
}

fn finite(field: &'static str, value: f64) -> Result<(), MountError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(MountError::NotFinite { field, value })
    }
}

impl RadarMount {
    /// Line-of-sight position covariance at `p` (radar frame), m^2.
    #[must_use]
    pub fn line_of_sight_position_cov(&self, p: [f64; 2]) -> Cov2 {
        let c = &self.config;
        let ground = p[0].hypot(p[1]).max(1.0);
        let slant = ground.hypot(self.height_m);
        let sr = c.range_sigma_m * slant / ground;
        let sa = slant * c.azimuth_sigma_rad;
        rot_cov(p[1].atan2(p[0]), &[[sr * sr, 0.0], [0.0, sa * sa]])
    }

    /// Line-of-sight velocity covariance at `p` (radar frame), (m/s)^2.
    #[must_use]
    pub fn line_of_sight_velocity_cov(&self, p: [f64; 2]) -> Cov2 {
        let c = &self.config;
        let sr = c.radial_velocity_sigma_mps;
        let st = c.tangential_velocity_sigma_mps;
        rot_cov(p[1].atan2(p[0]), &[[sr * sr, 0.0], [0.0, st * st]])
    }

    /// A point of the radar frame in Setup, m.
    #[must_use]
    pub fn setup_from_radar(&self, p: [f64; 2]) -> [f64; 2] {
        let q = rot(self.yaw_rad, p);
        [q[0] + self.x_m, q[1] + self.y_m]
    }
}

/// `o` as a measurement in Setup with its position moved to the front centre (see the module
/// docs for every choice).
///
/// # Errors
/// [`MountError::NotFinite`] for a non-finite position, velocity or mount value,
/// [`MountError::BadCovariance`] for a covariance that is not symmetric PSD.
pub fn radar_measurement(
    o: &RadarObject,
    mount: &RadarMount,
) -> Result<RadarMeasurement, MountError> {
    finite("mount.x_m", mount.x_m)?;
    finite("mount.y_m", mount.y_m)?;
    finite("mount.yaw_rad", mount.yaw_rad)?;
    finite("mount.height_m", mount.height_m)?;
    finite("position_m[0]", o.position_m[0])?;
    finite("position_m[1]", o.position_m[1])?;
    finite("velocity_mps[0]", o.velocity_mps[0])?;
    finite("velocity_mps[1]", o.velocity_mps[1])?;
    check_cov2("position_cov", &o.position_cov)?;
    check_cov2("velocity_cov", &o.velocity_cov)?;
    let config = &mount.config;
    let (heading, _) = resolve_heading(o, config);
    let [typical_len, typical_wid] = config.class_sizes.of(o.class);
    let positive = |v: Option<f64>| v.filter(|x| x.is_finite() && *x > 0.0);
    let length = positive(o.length_m).unwrap_or(typical_len);
    let width = positive(o.width_m).unwrap_or(typical_wid);
    let [fx, fy] = o.reference_point.offset_fraction();
    let shift = rot(heading, [(0.5 - fx) * length, -fy * width]);
    let front_radar = [o.position_m[0] + shift[0], o.position_m[1] + shift[1]];
    let position_cov_radar = if is_zero(&o.position_cov) {
        mount.line_of_sight_position_cov(o.position_m)
    } else {
        o.position_cov
    };
    let velocity_cov_radar = if is_zero(&o.velocity_cov) {
        mount.line_of_sight_velocity_cov(o.position_m)
    } else {
        o.velocity_cov
    };
    Ok(RadarMeasurement {
        object: o.clone(),
        position_m: mount.setup_from_radar(front_radar),
        position_cov: rot_cov(mount.yaw_rad, &position_cov_radar),
        velocity_mps: rot(mount.yaw_rad, o.velocity_mps),
        velocity_cov: rot_cov(mount.yaw_rad, &velocity_cov_radar),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::FRAC_PI_2;
    use trajx_core::{ReferencePoint, SensorId, Timestamp};

    fn obj() -> RadarObject {
        RadarObject {
            t: Timestamp::from_nanos(0),
            sensor: SensorId(0),
            object_id: 1,
            position_m: [50.0, 2.0],
            position_cov: [[0.04, 0.0], [0.0, 0.25]],
            velocity_mps: [-20.0, 0.0],
            velocity_cov: [[0.01, 0.0], [0.0, 0.04]],
            acceleration_mps2: None,
            heading_rad: None,
            length_m: Some(4.0),
            width_m: Some(2.0),
            height_m: None,
            reference_point: ReferencePoint::RearCentre,
            class: ObjectClass::Car,
            existence_probability: None,
        }
    }

    fn near(a: [f64; 2], b: [f64; 2]) -> bool {
        (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9
    }

    #[test]
    fn oncoming_car_rear_centre_moves_towards_the_radar() {
        // Driving towards the radar (heading pi from velocity): its front is nearer.
        let m = radar_measurement(&obj(), &RadarMount::default()).unwrap();
        assert!(near(m.position_m, [46.0, 2.0]), "{:?}", m.position_m);
        assert_eq!(m.position_cov, [[0.04, 0.0], [0.0, 0.25]]);
    }

    #[test]
    fn reported_heading_wins_and_corners_shift_both_ways() {
        let mut o = obj();
        o.heading_rad = Some(0.0);
        o.reference_point = ReferencePoint::RearRight;
        let m = radar_measurement(&o, &RadarMount::default()).unwrap();
        assert!(near(m.position_m, [54.0, 3.0]), "{:?}", m.position_m);
        assert_eq!(
            resolve_heading(&o, &MeasurementConfig::default()).1,
            HeadingSource::Reported
        );
    }

    #[test]
    fn standing_object_uses_boresight_and_class_length() {
        let mut o = obj();
        o.velocity_mps = [0.2, 0.0];
        o.length_m = None;
        o.class = ObjectClass::Truck;
        let (h, src) = resolve_heading(&o, &MeasurementConfig::default());
        assert_eq!((h, src), (0.0, HeadingSource::Boresight));
        let m = radar_measurement(&o, &RadarMount::default()).unwrap();
        assert!(near(m.position_m, [62.0, 2.0]), "{:?}", m.position_m);
    }

    #[test]
    fn mount_pose_rotates_and_translates() {
        let mount = RadarMount {
            x_m: 1.0,
            y_m: -2.0,
            yaw_rad: FRAC_PI_2,
            ..RadarMount::default()
        };
        let mut o = obj();
        o.reference_point = ReferencePoint::FrontCentre;
        let m = radar_measurement(&o, &mount).unwrap();
        // Radar x becomes Setup y.
        assert!(
            near(m.position_m, [1.0 - 2.0, -2.0 + 50.0]),
            "{:?}",
            m.position_m
        );
        assert!(near(m.velocity_mps, [0.0, -20.0]), "{:?}", m.velocity_mps);
        assert!((m.position_cov[0][0] - 0.25).abs() < 1e-12);
        assert!((m.position_cov[1][1] - 0.04).abs() < 1e-12);
    }

    #[test]
    fn missing_std_devs_use_line_of_sight() {
        let mut o = obj();
        o.position_m = [0.0, 100.0]; // straight left of the radar
        o.position_cov = [[0.0; 2]; 2];
        o.velocity_cov = [[0.0; 2]; 2];
        o.reference_point = ReferencePoint::FrontCentre;
        let m = radar_measurement(&o, &RadarMount::default()).unwrap();
        // along the line of sight (Setup y) 0.25 m; across (Setup x) 100 * 0.005 = 0.5 m.
        assert!(
            (m.position_cov[1][1] - 0.0625).abs() < 1e-12,
            "{:?}",
            m.position_cov
        );
        assert!(
            (m.position_cov[0][0] - 0.25).abs() < 1e-12,
            "{:?}",
            m.position_cov
        );
        assert!((m.velocity_cov[1][1] - 0.01).abs() < 1e-12);
        assert!((m.velocity_cov[0][0] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn configs_deserialise_with_defaults() {
        let m: RadarMount = serde_json::from_str(r#"{"x_m": 1.5, "yaw_rad": 0.1}"#).unwrap();
        assert_eq!((m.x_m, m.y_m, m.yaw_rad), (1.5, 0.0, 0.1));
        assert_eq!(m.config, MeasurementConfig::default());
        let c: MeasurementConfig =
            serde_json::from_str(r#"{"range_sigma_m": 0.5, "class_sizes": {"car_m": [4.0, 1.7]}}"#)
                .unwrap();
        assert_eq!(c.range_sigma_m, 0.5);
        assert_eq!(c.class_sizes.car_m, [4.0, 1.7]);
        assert_eq!(c.class_sizes.bus_m, ClassSizes::default().bus_m);
    }

    #[test]
    fn bad_input_is_an_error() {
        let mut o = obj();
        o.position_m[0] = f64::NAN;
        assert!(matches!(
            radar_measurement(&o, &RadarMount::default()),
            Err(MountError::NotFinite { .. })
        ));
        let mut o = obj();
        o.position_cov = [[1.0, 2.0], [2.0, 1.0]];
        assert!(matches!(
            radar_measurement(&o, &RadarMount::default()),
            Err(MountError::BadCovariance(_))
        ));
    }

    proptest! {
        #[test]
        fn transform_preserves_distances_and_covariance_invariants(
            x in -200.0..200.0f64, y in -50.0..50.0f64, yaw in -3.0..3.0f64,
            mx in -10.0..10.0f64, my in -10.0..10.0f64, sx in 0.01..2.0f64,
            sy in 0.01..2.0f64, rho in -0.9..0.9f64, h in -3.0..3.0f64,
        ) {
            let mut o = obj();
            o.position_m = [x, y];
            o.heading_rad = Some(h);
            o.position_cov = [[sx * sx, rho * sx * sy], [rho * sx * sy, sy * sy]];
            let mount = RadarMount { x_m: mx, y_m: my, yaw_rad: yaw, ..RadarMount::default() };
            let m = radar_measurement(&o, &mount).unwrap();
            // The front centre lies half a length ahead of the rear centre: its distance from
            // the mount equals the radar-frame distance of the shifted point.
            let fc = [x + 4.0 * h.cos(), y + 4.0 * h.sin()];
            let d_radar = fc[0].hypot(fc[1]);
            let d_setup = (m.position_m[0] - mx).hypot(m.position_m[1] - my);
            prop_assert!((d_radar - d_setup).abs() < 1e-9);
            // trace and determinant are rotation invariant; the result stays a covariance.
            let c = m.position_cov;
            let tr = c[0][0] + c[1][1];
            let det = c[0][0] * c[1][1] - c[0][1] * c[1][0];
            let det0 = sx * sx * sy * sy * (1.0 - rho * rho);
            prop_assert!((tr - (sx * sx + sy * sy)).abs() < 1e-9);
            prop_assert!((det - det0).abs() < 1e-9);
            prop_assert!(check_cov2("p", &c).is_ok());
            let speed = m.velocity_mps[0].hypot(m.velocity_mps[1]);
            prop_assert!((speed - 20.0).abs() < 1e-9);
        }
    }
}
