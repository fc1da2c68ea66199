//! Continental ARS548 RDI over UDP: object list (method 329), detection list (336) and sensor
//! status (380), decoded and encoded byte for byte per `../shared/specs/ars548-udp.md`.
//!
//! Everything on the wire is big-endian and packed. The typed structs keep the wire values as
//! they are (`f32`, raw enums and percentages), so `decode(encode(x)) == x` exactly; the
//! conversions to and from [`RadarObject`] are where units and types change.
//!
//! Validation (decisions where the sheet is silent, after S2's assertions):
//! - `ServiceID` must be 0; the datagram size must equal `8 + Length` and be the size of the
//!   method (object list 9401, or 37452 for the 200-slot "fw40" variant whose one unexplained
//!   trailing byte is ignored on decode and sent as 0; detection list 35336; status 84, or 69
//!   for the legacy status of early firmware, told apart by `Length` 76 / 61 as section 6 of the
//!   sheet suggests; the legacy status has no time stamp, software version, voltage,
//!   temperature or blockage bytes, so [`Ars548Status::extension`] is `None` for it).
//! - Counts may not exceed the slots (50 / 200 objects, 800 detections).
//! - Only the first `NumOfObjects` / `NumOfDetections` records are read and checked; unused slots
//!   are neither decoded nor validated. Checked: enums (measurement status 0..=2 or 255, movement
//!   0..=1 or 255, reference point 0..=7 or 255), positions within +-1600 m, standard deviations
//!   and sizes finite and >= 0, angles within +-pi, percentages within 0..=100, every float used
//!   finite, time-stamp nanoseconds below 10^9. Opaque fields (invalid-flag bytes, PPV, status
//!   words) are kept raw and not checked, except that floats among them must not be NaN.

use serde::{Deserialize, Serialize};
use trajx_core::{ObjectClass, RadarFrame, RadarObject, ReferencePoint, SensorId, Timestamp};

use crate::bytes::{PutBe, Reader};
use crate::{DecodeError, EncodeError};

mod detection;
mod status;

pub use detection::{
    Ars548Detection, Ars548DetectionList, Ars548Origin, decode_detection_list,
    encode_detection_list,
};
pub use status::{Ars548Status, Ars548StatusExtension, decode_status, encode_status};

/// Method id of the object list.
pub const METHOD_OBJECT_LIST: u16 = 329;
/// Method id of the detection list.
pub const METHOD_DETECTION_LIST: u16 = 336;
/// Method id of the sensor status.
pub const METHOD_SENSOR_STATUS: u16 = 380;
/// Method id of the filter status (recognised, not decoded).
pub const METHOD_FILTER_STATUS: u16 = 396;
/// Size of the standard (50-slot) object-list datagram, bytes.
pub const OBJECT_LIST_LEN: usize = 9401;
/// Size of the 200-slot object-list variant (S2 only), bytes.
pub const OBJECT_LIST_200_LEN: usize = 37452;
/// Size of the detection-list datagram, bytes.
pub const DETECTION_LIST_LEN: usize = 35336;
/// Size of the sensor-status datagram, bytes.
pub const STATUS_LEN: usize = 84;
/// Size of the legacy sensor-status datagram of early (2023) firmware, bytes: the 84-byte layout
/// without the time stamp and software version (12 bytes at offsets 8..20) and without the
/// voltage, temperature and blockage bytes at the end.
pub const LEGACY_STATUS_LEN: usize = 69;
/// Size of the filter-status datagram, bytes.
pub const FILTER_STATUS_LEN: usize = 330;
/// Object slots of the standard object list.
pub const MAX_OBJECTS: usize = 50;
/// Object slots of the 200-slot variant.
pub const MAX_OBJECTS_200: usize = 200;
/// Detection slots of the detection list.
pub const MAX_DETECTIONS: usize = 800;
/// Bytes of one object record.
pub const OBJECT_RECORD_LEN: usize = 187;
/// Bytes of one detection record.
pub const DETECTION_RECORD_LEN: usize = 44;
/// The sensor's multicast group.
pub const MULTICAST_GROUP: [u8; 4] = [224, 0, 2, 2];
/// The sensor's destination (and source) port.
pub const PORT: u16 = 42102;

const OBJECT_LIST_HEADER_LEN: usize = 51;
const DETECTION_LIST_HEADER_LEN: usize = 101;
const DETECTION_TRAILER_OFFSET: usize =
    DETECTION_LIST_HEADER_LEN + MAX_DETECTIONS * DETECTION_RECORD_LEN;
const POSITION_LIMIT_M: f64 = 1600.0;
const PI32: f64 = std::f32::consts::PI as f64;

/// The SOME/IP request/version block (bytes 8-15 of the object and detection lists).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SomeIpHeader {
    /// SOME/IP client id.
    pub client_id: u16,
    /// SOME/IP session id.
    pub session_id: u16,
    /// Protocol version (1 in the capture).
    pub protocol_version: u8,
    /// Interface version (1 in the capture).
    pub interface_version: u8,
    /// Message type (2 = notification).
    pub message_type: u8,
    /// Return code.
    pub return_code: u8,
}

impl Default for SomeIpHeader {
    /// The values the real sensor sends: 0, 0, 1, 1, 2, 0.
    fn default() -> Self {
        Self {
            client_id: 0,
            session_id: 0,
            protocol_version: 1,
            interface_version: 1,
            message_type: 2,
            return_code: 0,
        }
    }
}

/// The E2E profile-7 block (bytes 16-35): reserved, all zero in the capture, never validated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct E2eHeader {
    /// CRC (not validated by any source).
    pub crc: u64,
    /// E2E length.
    pub length: u32,
    /// Sequence counter.
    pub sequence_counter: u32,
    /// Data id.
    pub data_id: u32,
}

/// The sensor's time stamp block.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct SensorTime {
    /// Sub-second part, ns (0 ..= 999 999 999).
    pub nanoseconds: u32,
    /// Seconds (Unix epoch when synchronised).
    pub seconds: u32,
    /// 1 = sync OK, 2 = never synchronised, 3 = sync lost.
    pub sync_status: u8,
}

impl SensorTime {
    /// The time as a [`Timestamp`] (sensor clock).
    #[must_use]
    pub fn timestamp(&self) -> Timestamp {
        Timestamp::from_nanos(i64::from(self.seconds) * 1_000_000_000 + i64::from(self.nanoseconds))
    }

    /// The block for `t` with sync status OK (1).
    ///
    /// # Errors
    /// [`EncodeError::OutOfRange`] when `t` is before the epoch or beyond 2106 (u32 seconds).
    pub fn from_timestamp(t: Timestamp) -> Result<Self, EncodeError> {
        let ns = t.as_nanos();
        let seconds =
            u32::try_from(ns.div_euclid(1_000_000_000)).map_err(|_| EncodeError::OutOfRange {
                field: "timestamp",
                index: None,
                value: ns as f64 * 1e-9,
                min: 0.0,
                max: f64::from(u32::MAX),
            })?;
        // rem_euclid of a positive modulus is in 0..1e9, which fits u32.
        let nanoseconds = u32::try_from(ns.rem_euclid(1_000_000_000)).unwrap_or(0);
        Ok(Self {
            nanoseconds,
            seconds,
            sync_status: 1,
        })
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let t = Self {
            nanoseconds: r.u32()?,
            seconds: r.u32()?,
            sync_status: r.u8()?,
        };
        check(
            "timestamp_nanoseconds",
            None,
            f64::from(t.nanoseconds),
            0.0,
            999_999_999.0,
        )?;
        Ok(t)
    }

    fn write(&self, out: &mut Vec<u8>) {
        out.put_u32(self.nanoseconds);
        out.put_u32(self.seconds);
        out.put_u8(self.sync_status);
    }
}

/// One kinematic quantity (velocity or acceleration) with its standard deviations.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Ars548Dynamics {
    /// Validity flags (undocumented bits, kept raw).
    pub invalid_flags: u8,
    /// `x` component (m/s or m/s^2).
    pub x: f32,
    /// Standard deviation of `x`.
    pub x_std: f32,
    /// `y` component.
    pub y: f32,
    /// Standard deviation of `y`.
    pub y_std: f32,
    /// `x`/`y` covariance.
    pub cov_xy: f32,
}

impl Ars548Dynamics {
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            invalid_flags: r.u8()?,
            x: r.f32()?,
            x_std: r.f32()?,
            y: r.f32()?,
            y_std: r.f32()?,
            cov_xy: r.f32()?,
        })
    }

    fn write(&self, out: &mut Vec<u8>) {
        out.put_u8(self.invalid_flags);
        out.put_f32(self.x);
        out.put_f32(self.x_std);
        out.put_f32(self.y);
        out.put_f32(self.y_std);
        out.put_f32(self.cov_xy);
    }

    fn check(&self, names: [&'static str; 5], i: usize) -> Result<(), DecodeError> {
        finite(names[0], Some(i), self.x)?;
        non_negative(names[1], Some(i), self.x_std)?;
        finite(names[2], Some(i), self.y)?;
        non_negative(names[3], Some(i), self.y_std)?;
        finite(names[4], Some(i), self.cov_xy)
    }

    /// The 2x2 covariance; the off-diagonal is clamped to `+-x_std*y_std` so the matrix stays
    /// positive semi-definite (the sensor's rounding can break that by a hair).
    #[must_use]
    pub fn covariance(&self) -> [[f64; 2]; 2] {
        let sx = f64::from(self.x_std);
        let sy = f64::from(self.y_std);
        let bound = sx * sy;
        let c = f64::from(self.cov_xy).clamp(-bound, bound);
        [[sx * sx, c], [c, sy * sy]]
    }
}

/// A shape estimate (length or width of the object box).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Ars548Shape {
    /// Status word (undocumented, kept raw).
    pub status: u32,
    /// Validity flags (undocumented, kept raw).
    pub invalid_flags: u8,
    /// The edge length, metres.
    pub mean_m: f32,
    /// Its standard deviation, metres.
    pub std_m: f32,
}

impl Ars548Shape {
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            status: r.u32()?,
            invalid_flags: r.u8()?,
            mean_m: r.f32()?,
            std_m: r.f32()?,
        })
    }

    fn write(&self, out: &mut Vec<u8>) {
        out.put_u32(self.status);
        out.put_u8(self.invalid_flags);
        out.put_f32(self.mean_m);
        out.put_f32(self.std_m);
    }
}

/// The class probabilities of an object, percent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Ars548Classes {
    /// Car.
    pub car: u8,
    /// Truck.
    pub truck: u8,
    /// Motorcycle.
    pub motorcycle: u8,
    /// Bicycle.
    pub bicycle: u8,
    /// Pedestrian.
    pub pedestrian: u8,
    /// Animal.
    pub animal: u8,
    /// Hazard.
    pub hazard: u8,
    /// Unknown.
    pub unknown: u8,
    /// Over-drivable indicator (semantics undocumented, kept raw, not checked).
    pub overdrivable: u8,
    /// Under-drivable indicator (semantics undocumented, kept raw, not checked).
    pub underdrivable: u8,
}

impl Ars548Classes {
    /// Our class: the most probable of the eight classes (ties go to the earlier one in the
    /// order car, truck, motorcycle, bicycle, pedestrian, animal, hazard, unknown); car, truck
    /// and motorcycle map to ours, everything else (and an all-zero vector) to
    /// [`ObjectClass::Unknown`]. The ARS548 has no bus class.
    #[must_use]
    pub fn best(&self) -> ObjectClass {
        let probs = [
            (self.car, ObjectClass::Car),
            (self.truck, ObjectClass::Truck),
            (self.motorcycle, ObjectClass::Motorcycle),
            (self.bicycle, ObjectClass::Unknown),
            (self.pedestrian, ObjectClass::Unknown),
            (self.animal, ObjectClass::Unknown),
            (self.hazard, ObjectClass::Unknown),
            (self.unknown, ObjectClass::Unknown),
        ];
        let mut best = (0u8, ObjectClass::Unknown);
        for (p, c) in probs {
            if p > best.0 {
                best = (p, c);
            }
        }
        best.1
    }

    /// A probability vector that is 100 % `class` (bus is sent as truck; unknown as unknown).
    #[must_use]
    pub fn certain(class: ObjectClass) -> Self {
        let mut c = Self::default();
        match class {
            ObjectClass::Car => c.car = 100,
            ObjectClass::Bus | ObjectClass::Truck => c.truck = 100,
            ObjectClass::Motorcycle => c.motorcycle = 100,
            ObjectClass::Unknown => c.unknown = 100,
        }
        c
    }

    fn eight(&self) -> [(&'static str, u8); 8] {
        [
            ("classification_car", self.car),
            ("classification_truck", self.truck),
            ("classification_motorcycle", self.motorcycle),
            ("classification_bicycle", self.bicycle),
            ("classification_pedestrian", self.pedestrian),
            ("classification_animal", self.animal),
            ("classification_hazard", self.hazard),
            ("classification_unknown", self.unknown),
        ]
    }
}

/// One object record (187 bytes), wire values as sent.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Ars548Object {
    /// Per-object sensor status word (undocumented).
    pub status_sensor: u16,
    /// Track id, stable across cycles.
    pub id: u32,
    /// Track age (cycles, assumed).
    pub age: u16,
    /// 0 measured, 1 predicted, 2 new, 255 invalid.
    pub status_measurement: u8,
    /// 0 dynamic, 1 static, 255 invalid.
    pub status_movement: u8,
    /// Position validity flags (undocumented).
    pub position_invalid_flags: u16,
    /// Reference point of the position, 0..=7 (see [`reference_point_from_wire`]) or 255.
    pub position_reference: u8,
    /// `x` of the reference point, m.
    pub x_m: f32,
    /// Standard deviation of `x`, m.
    pub x_std_m: f32,
    /// `y` of the reference point, m (left positive).
    pub y_m: f32,
    /// Standard deviation of `y`, m.
    pub y_std_m: f32,
    /// `z` of the reference point, m.
    pub z_m: f32,
    /// Standard deviation of `z`, m.
    pub z_std_m: f32,
    /// `x`/`y` position covariance, m^2.
    pub position_cov_xy_m2: f32,
    /// Orientation (heading), rad, in `[-pi, pi]`.
    pub orientation_rad: f32,
    /// Standard deviation of the orientation, rad.
    pub orientation_std_rad: f32,
    /// Existence validity flags (undocumented).
    pub existence_invalid_flags: u8,
    /// Existence probability, percent.
    pub existence_probability_pct: f32,
    /// "PPV" (semantics undocumented; not a probability).
    pub existence_ppv: f32,
    /// Class probabilities.
    pub classes: Ars548Classes,
    /// Absolute (over ground) velocity, m/s.
    pub abs_velocity: Ars548Dynamics,
    /// Velocity relative to the sensor, m/s.
    pub rel_velocity: Ars548Dynamics,
    /// Absolute acceleration, m/s^2.
    pub abs_acceleration: Ars548Dynamics,
    /// Relative acceleration, m/s^2.
    pub rel_acceleration: Ars548Dynamics,
    /// Orientation-rate validity flags (undocumented).
    pub orientation_rate_invalid_flags: u8,
    /// Orientation (yaw) rate, rad/s.
    pub orientation_rate_radps: f32,
    /// Its standard deviation, rad/s.
    pub orientation_rate_std_radps: f32,
    /// Length estimate.
    pub length: Ars548Shape,
    /// Width estimate.
    pub width: Ars548Shape,
}

/// Maps the wire reference point (0 front-left, 1 front centre, 2 front-right, 3 right centre,
/// 4 rear-right, 5 rear centre, 6 rear-left, 7 left centre) to ours; anything else (255 =
/// invalid) is the box centre, S2's own fallback.
#[must_use]
pub fn reference_point_from_wire(v: u8) -> ReferencePoint {
    match v {
        0 => ReferencePoint::FrontLeft,
        1 => ReferencePoint::FrontCentre,
        2 => ReferencePoint::FrontRight,
        3 => ReferencePoint::RightCentre,
        4 => ReferencePoint::RearRight,
        5 => ReferencePoint::RearCentre,
        6 => ReferencePoint::RearLeft,
        7 => ReferencePoint::LeftCentre,
        _ => ReferencePoint::Centre,
    }
}

/// The inverse of [`reference_point_from_wire`]; the centre, which the sensor cannot express, is
/// sent as 255.
#[must_use]
pub fn reference_point_to_wire(p: ReferencePoint) -> u8 {
    match p {
        ReferencePoint::FrontLeft => 0,
        ReferencePoint::FrontCentre => 1,
        ReferencePoint::FrontRight => 2,
        ReferencePoint::RightCentre => 3,
        ReferencePoint::RearRight => 4,
        ReferencePoint::RearCentre => 5,
        ReferencePoint::RearLeft => 6,
        ReferencePoint::LeftCentre => 7,
        ReferencePoint::Centre => 255,
    }
}

fn check(
    field: &'static str,
    index: Option<usize>,
    value: f64,
    min: f64,
    max: f64,
) -> Result<(), DecodeError> {
    // `contains` is false for NaN.
    if (min..=max).contains(&value) {
        Ok(())
    } else {
        Err(DecodeError::OutOfRange {
            field,
            index,
            value,
            min,
            max,
        })
    }
}

fn finite(field: &'static str, index: Option<usize>, v: f32) -> Result<(), DecodeError> {
    check(field, index, f64::from(v), f64::MIN, f64::MAX)
}

fn non_negative(field: &'static str, index: Option<usize>, v: f32) -> Result<(), DecodeError> {
    check(field, index, f64::from(v), 0.0, f64::MAX)
}

fn not_nan(field: &'static str, index: Option<usize>, v: f32) -> Result<(), DecodeError> {
    check(field, index, f64::from(v), f64::NEG_INFINITY, f64::INFINITY)
}

fn enum_check(field: &'static str, index: usize, v: u8, max_valid: u8) -> Result<(), DecodeError> {
    if v <= max_valid || v == 255 {
        Ok(())
    } else {
        Err(DecodeError::OutOfRange {
            field,
            index: Some(index),
            value: f64::from(v),
            min: 0.0,
            max: f64::from(max_valid),
        })
    }
}

impl Ars548Object {
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            status_sensor: r.u16()?,
            id: r.u32()?,
            age: r.u16()?,
            status_measurement: r.u8()?,
            status_movement: r.u8()?,
            position_invalid_flags: r.u16()?,
            position_reference: r.u8()?,
            x_m: r.f32()?,
            x_std_m: r.f32()?,
            y_m: r.f32()?,
            y_std_m: r.f32()?,
            z_m: r.f32()?,
            z_std_m: r.f32()?,
            position_cov_xy_m2: r.f32()?,
            orientation_rad: r.f32()?,
            orientation_std_rad: r.f32()?,
            existence_invalid_flags: r.u8()?,
            existence_probability_pct: r.f32()?,
            existence_ppv: r.f32()?,
            classes: Ars548Classes {
                car: r.u8()?,
                truck: r.u8()?,
                motorcycle: r.u8()?,
                bicycle: r.u8()?,
                pedestrian: r.u8()?,
                animal: r.u8()?,
                hazard: r.u8()?,
                unknown: r.u8()?,
                overdrivable: r.u8()?,
                underdrivable: r.u8()?,
            },
            abs_velocity: Ars548Dynamics::read(r)?,
            rel_velocity: Ars548Dynamics::read(r)?,
            abs_acceleration: Ars548Dynamics::read(r)?,
            rel_acceleration: Ars548Dynamics::read(r)?,
            orientation_rate_invalid_flags: r.u8()?,
            orientation_rate_radps: r.f32()?,
            orientation_rate_std_radps: r.f32()?,
            length: Ars548Shape::read(r)?,
            width: Ars548Shape::read(r)?,
        })
    }

    fn write(&self, out: &mut Vec<u8>) {
        out.put_u16(self.status_sensor);
        out.put_u32(self.id);
        out.put_u16(self.age);
        out.put_u8(self.status_measurement);
        out.put_u8(self.status_movement);
        out.put_u16(self.position_invalid_flags);
        out.put_u8(self.position_reference);
        for v in [
            self.x_m,
            self.x_std_m,
            self.y_m,
            self.y_std_m,
            self.z_m,
            self.z_std_m,
            self.position_cov_xy_m2,
            self.orientation_rad,
            self.orientation_std_rad,
        ] {
            out.put_f32(v);
        }
        out.put_u8(self.existence_invalid_flags);
        out.put_f32(self.existence_probability_pct);
        out.put_f32(self.existence_ppv);
        let c = &self.classes;
        for v in [
            c.car,
            c.truck,
            c.motorcycle,
            c.bicycle,
            c.pedestrian,
            c.animal,
            c.hazard,
            c.unknown,
            c.overdrivable,
            c.underdrivable,
        ] {
            out.put_u8(v);
        }
        self.abs_velocity.write(out);
        self.rel_velocity.write(out);
        self.abs_acceleration.write(out);
        self.rel_acceleration.write(out);
        out.put_u8(self.orientation_rate_invalid_flags);
        out.put_f32(self.orientation_rate_radps);
        out.put_f32(self.orientation_rate_std_radps);
        self.length.write(out);
        self.width.write(out);
    }

    /// Checks every documented range (see the module docs); `i` is the object's index.
    ///
    /// # Errors
    /// [`DecodeError::OutOfRange`] naming the first offending field.
    pub fn validate(&self, i: usize) -> Result<(), DecodeError> {
        let ix = Some(i);
        enum_check("status_measurement", i, self.status_measurement, 2)?;
        enum_check("status_movement", i, self.status_movement, 1)?;
        enum_check("position_reference", i, self.position_reference, 7)?;
        let lim = POSITION_LIMIT_M;
        check("position_x", ix, f64::from(self.x_m), -lim, lim)?;
        check("position_y", ix, f64::from(self.y_m), -lim, lim)?;
        check("position_z", ix, f64::from(self.z_m), -lim, lim)?;
        non_negative("position_x_std", ix, self.x_std_m)?;
        non_negative("position_y_std", ix, self.y_std_m)?;
        non_negative("position_z_std", ix, self.z_std_m)?;
        finite("position_covariance_xy", ix, self.position_cov_xy_m2)?;
        check(
            "orientation",
            ix,
            f64::from(self.orientation_rad),
            -PI32,
            PI32,
        )?;
        non_negative("orientation_std", ix, self.orientation_std_rad)?;
        check(
            "existence_probability",
            ix,
            f64::from(self.existence_probability_pct),
            0.0,
            100.0,
        )?;
        not_nan("existence_ppv", ix, self.existence_ppv)?;
        for (name, p) in self.classes.eight() {
            check(name, ix, f64::from(p), 0.0, 100.0)?;
        }
        self.abs_velocity.check(
            [
                "absolute_velocity_x",
                "absolute_velocity_x_std",
                "absolute_velocity_y",
                "absolute_velocity_y_std",
                "absolute_velocity_covariance_xy",
            ],
            i,
        )?;
        self.rel_velocity.check(
            [
                "relative_velocity_x",
                "relative_velocity_x_std",
                "relative_velocity_y",
                "relative_velocity_y_std",
                "relative_velocity_covariance_xy",
            ],
            i,
        )?;
        self.abs_acceleration.check(
            [
                "absolute_acceleration_x",
                "absolute_acceleration_x_std",
                "absolute_acceleration_y",
                "absolute_acceleration_y_std",
                "absolute_acceleration_covariance_xy",
            ],
            i,
        )?;
        self.rel_acceleration.check(
            [
                "relative_acceleration_x",
                "relative_acceleration_x_std",
                "relative_acceleration_y",
                "relative_acceleration_y_std",
                "relative_acceleration_covariance_xy",
            ],
            i,
        )?;
        finite("orientation_rate", ix, self.orientation_rate_radps)?;
        non_negative("orientation_rate_std", ix, self.orientation_rate_std_radps)?;
        non_negative("length", ix, self.length.mean_m)?;
        non_negative("length_std", ix, self.length.std_m)?;
        non_negative("width", ix, self.width.mean_m)?;
        non_negative("width_std", ix, self.width.std_m)
    }

    /// This object as a [`RadarObject`] in the radar's frame, measured at `t`.
    ///
    /// Position and its covariance from `x/y`, their standard deviations and `cov_xy` (clamped to
    /// stay positive semi-definite); velocity and acceleration are the absolute (over ground)
    /// ones; heading is the orientation; length and width are `Some` when positive; the
    /// existence probability is the percentage / 100; the class is [`Ars548Classes::best`].
    /// Height is not sent by the ARS548.
    #[must_use]
    pub fn to_radar_object(&self, t: Timestamp, sensor: SensorId) -> RadarObject {
        let sx = f64::from(self.x_std_m);
        let sy = f64::from(self.y_std_m);
        let bound = sx * sy;
        let c = f64::from(self.position_cov_xy_m2).clamp(-bound, bound);
        let positive = |v: f32| (v > 0.0).then_some(f64::from(v));
        RadarObject {
            t,
            sensor,
            object_id: self.id,
            position_m: [f64::from(self.x_m), f64::from(self.y_m)],
            position_cov: [[sx * sx, c], [c, sy * sy]],
            velocity_mps: [
                f64::from(self.abs_velocity.x),
                f64::from(self.abs_velocity.y),
            ],
            velocity_cov: self.abs_velocity.covariance(),
            acceleration_mps2: Some([
                f64::from(self.abs_acceleration.x),
                f64::from(self.abs_acceleration.y),
            ]),
            heading_rad: Some(f64::from(self.orientation_rad)),
            length_m: positive(self.length.mean_m),
            width_m: positive(self.width.mean_m),
            height_m: None,
            reference_point: reference_point_from_wire(self.position_reference),
            class: self.classes.best(),
            existence_probability: Some(
                (f64::from(self.existence_probability_pct) / 100.0).clamp(0.0, 1.0),
            ),
        }
    }

    /// The record a sensor would send for `o` (the simulator's encoder path).
    ///
    /// Standard deviations are the square roots of the covariance diagonals; the orientation is
    /// `o.heading_rad`, else the direction of the velocity, else 0, wrapped into `[-pi, pi]`; the
    /// class becomes a 100 % vector ([`Ars548Classes::certain`]); existence defaults to 100 %;
    /// relative velocity and acceleration are left 0 (the sensor's ego motion is unknown here);
    /// the movement status is dynamic when the speed exceeds 0.1 m/s. Values are rounded to
    /// binary32, the format's resolution.
    #[must_use]
    pub fn from_radar_object(o: &RadarObject) -> Self {
        let f = |v: f64| v as f32;
        let sqrt0 = |v: f64| f(v.max(0.0).sqrt());
        let speed = o.velocity_mps[0].hypot(o.velocity_mps[1]);
        let heading = o.heading_rad.unwrap_or_else(|| {
            if speed > 0.0 {
                o.velocity_mps[1].atan2(o.velocity_mps[0])
            } else {
                0.0
            }
        });
        let heading = wrap_pi(heading);
        let acc = o.acceleration_mps2.unwrap_or([0.0, 0.0]);
        Self {
            status_sensor: 0,
            id: o.object_id,
            age: 0,
            status_measurement: 0,
            status_movement: u8::from(speed <= 0.1),
            position_invalid_flags: 0,
            position_reference: reference_point_to_wire(o.reference_point),
            x_m: f(o.position_m[0]),
            x_std_m: sqrt0(o.position_cov[0][0]),
            y_m: f(o.position_m[1]),
            y_std_m: sqrt0(o.position_cov[1][1]),
            z_m: 0.0,
            z_std_m: 0.0,
            position_cov_xy_m2: f(o.position_cov[0][1]),
            orientation_rad: f(heading).clamp(-std::f32::consts::PI, std::f32::consts::PI),
            orientation_std_rad: 0.0,
            existence_invalid_flags: 0,
            existence_probability_pct: f(
                (o.existence_probability.unwrap_or(1.0) * 100.0).clamp(0.0, 100.0)
            ),
            existence_ppv: 0.0,
            classes: Ars548Classes::certain(o.class),
            abs_velocity: Ars548Dynamics {
                invalid_flags: 0,
                x: f(o.velocity_mps[0]),
                x_std: sqrt0(o.velocity_cov[0][0]),
                y: f(o.velocity_mps[1]),
                y_std: sqrt0(o.velocity_cov[1][1]),
                cov_xy: f(o.velocity_cov[0][1]),
            },
            rel_velocity: Ars548Dynamics::default(),
            abs_acceleration: Ars548Dynamics {
                x: f(acc[0]),
                y: f(acc[1]),
                ..Ars548Dynamics::default()
            },
            rel_acceleration: Ars548Dynamics::default(),
            orientation_rate_invalid_flags: 0,
            orientation_rate_radps: 0.0,
            orientation_rate_std_radps: 0.0,
            length: Ars548Shape {
                mean_m: f(o.length_m.unwrap_or(0.0).max(0.0)),
                ..Ars548Shape::default()
            },
            width: Ars548Shape {
                mean_m: f(o.width_m.unwrap_or(0.0).max(0.0)),
                ..Ars548Shape::default()
            },
        }
    }
}

fn wrap_pi(a: f64) -> f64 {
    if a.is_finite() {
        trajx_core::wrap_angle(a)
    } else {
        0.0
    }
}

/// The number of object slots of an object-list datagram.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ObjectListVariant {
    /// 50 slots, 9401 bytes (every source, and the capture).
    #[default]
    Slots50,
    /// 200 slots, 37452 bytes (S2's "fw40" corner-radar firmware; unconfirmed elsewhere).
    Slots200,
}

impl ObjectListVariant {
    /// Object slots.
    #[must_use]
    pub const fn slots(self) -> usize {
        match self {
            Self::Slots50 => MAX_OBJECTS,
            Self::Slots200 => MAX_OBJECTS_200,
        }
    }

    /// Datagram size, bytes.
    #[must_use]
    pub const fn datagram_len(self) -> usize {
        match self {
            Self::Slots50 => OBJECT_LIST_LEN,
            Self::Slots200 => OBJECT_LIST_200_LEN,
        }
    }
}

/// A decoded object list (method 329): header blocks and the valid objects only.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Ars548ObjectList {
    /// SOME/IP block.
    pub someip: SomeIpHeader,
    /// E2E block.
    pub e2e: E2eHeader,
    /// Sensor time of the cycle.
    pub time: SensorTime,
    /// "Unused" qualifier (1 in the capture).
    pub event_data_qualifier: u32,
    /// "Unused" qualifier (2 in the capture).
    pub extended_qualifier: u8,
    /// Slot count of the datagram.
    pub variant: ObjectListVariant,
    /// The valid objects (`NumOfObjects` of them), in wire order.
    pub objects: Vec<Ars548Object>,
}

impl Ars548ObjectList {
    /// A 50-slot list of `objects` at sensor time `t`, converted with
    /// [`Ars548Object::from_radar_object`], headers as the real sensor sends them.
    ///
    /// # Errors
    /// [`EncodeError::TooMany`] beyond 50 objects, [`EncodeError::OutOfRange`] for a time before
    /// the epoch.
    pub fn from_radar_objects(t: Timestamp, objects: &[RadarObject]) -> Result<Self, EncodeError> {
        if objects.len() > MAX_OBJECTS {
            return Err(EncodeError::TooMany {
                what: "ARS548 object list",
                count: objects.len(),
                max: MAX_OBJECTS,
            });
        }
        Ok(Self {
            someip: SomeIpHeader::default(),
            e2e: E2eHeader::default(),
            time: SensorTime::from_timestamp(t)?,
            event_data_qualifier: 1,
            extended_qualifier: 2,
            variant: ObjectListVariant::Slots50,
            objects: objects
                .iter()
                .map(Ars548Object::from_radar_object)
                .collect(),
        })
    }

    /// The objects as [`RadarObject`]s stamped with the sensor time.
    #[must_use]
    pub fn radar_objects(&self, sensor: SensorId) -> Vec<RadarObject> {
        let t = self.time.timestamp();
        self.objects
            .iter()
            .map(|o| o.to_radar_object(t, sensor))
            .collect()
    }

    /// The cycle as a [`RadarFrame`] stamped with the sensor time.
    #[must_use]
    pub fn to_radar_frame(&self, sensor: SensorId) -> RadarFrame {
        RadarFrame {
            t: self.time.timestamp(),
            sensor,
            objects: self.radar_objects(sensor),
        }
    }
}

/// Any ARS548 message this crate reads.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Ars548Message {
    /// Method 329.
    ObjectList(Ars548ObjectList),
    /// Method 336.
    DetectionList(Box<Ars548DetectionList>),
    /// Method 380.
    Status(Ars548Status),
    /// Method 396, the filter status: recognised (size checked) but not decoded.
    FilterStatus,
}

struct Header {
    service_id: u16,
    method_id: u16,
}

fn read_header(datagram: &[u8]) -> Result<Header, DecodeError> {
    let mut r = Reader::at(datagram, 0, "ARS548 message header");
    let service_id = r.u16()?;
    let method_id = r.u16()?;
    let length = r.u32()?;
    if service_id != 0 {
        return Err(DecodeError::UnknownMethod {
            format: "ARS548",
            service_id: u32::from(service_id),
            method_id: u32::from(method_id),
        });
    }
    if u64::from(length) + 8 != datagram.len() as u64 {
        return Err(DecodeError::LengthFieldMismatch {
            format: "ARS548",
            length_field: u64::from(length),
            actual: datagram.len(),
        });
    }
    Ok(Header {
        service_id,
        method_id,
    })
}

fn expect_method(datagram: &[u8], method: u16) -> Result<(), DecodeError> {
    let h = read_header(datagram)?;
    if h.method_id == method {
        Ok(())
    } else {
        Err(DecodeError::UnknownMethod {
            format: "ARS548",
            service_id: u32::from(h.service_id),
            method_id: u32::from(h.method_id),
        })
    }
}

/// Decodes any ARS548 datagram, dispatching on the method id.
///
/// # Errors
/// [`DecodeError::UnknownMethod`] for a service id other than 0 or an unknown method, and the
/// errors of the method's own decoder.
pub fn decode(datagram: &[u8]) -> Result<Ars548Message, DecodeError> {
    let h = read_header(datagram)?;
    match h.method_id {
        METHOD_OBJECT_LIST => decode_object_list(datagram).map(Ars548Message::ObjectList),
        METHOD_DETECTION_LIST => {
            decode_detection_list(datagram).map(|d| Ars548Message::DetectionList(Box::new(d)))
        }
        METHOD_SENSOR_STATUS => decode_status(datagram).map(Ars548Message::Status),
        METHOD_FILTER_STATUS => {
            if datagram.len() == FILTER_STATUS_LEN {
                Ok(Ars548Message::FilterStatus)
            } else {
                Err(DecodeError::WrongLength {
                    format: "ARS548 filter status",
                    expected: FILTER_STATUS_LEN.to_string(),
                    actual: datagram.len(),
                })
            }
        }
        other => Err(DecodeError::UnknownMethod {
            format: "ARS548",
            service_id: u32::from(h.service_id),
            method_id: u32::from(other),
        }),
    }
}

fn read_list_prefix(
    r: &mut Reader<'_>,
) -> Result<(SomeIpHeader, E2eHeader, SensorTime, u32, u8), DecodeError> {
    let someip = SomeIpHeader {
        client_id: r.u16()?,
        session_id: r.u16()?,
        protocol_version: r.u8()?,
        interface_version: r.u8()?,
        message_type: r.u8()?,
        return_code: r.u8()?,
    };
    let e2e = E2eHeader {
        crc: r.u64()?,
        length: r.u32()?,
        sequence_counter: r.u32()?,
        data_id: r.u32()?,
    };
    let time = SensorTime::read(r)?;
    let edq = r.u32()?;
    let extq = r.u8()?;
    Ok((someip, e2e, time, edq, extq))
}

#[expect(
    clippy::too_many_arguments,
    reason = "a private helper mirroring the wire layout"
)]
fn write_list_prefix(
    out: &mut Vec<u8>,
    method: u16,
    total_len: usize,
    someip: &SomeIpHeader,
    e2e: &E2eHeader,
    time: &SensorTime,
    edq: u32,
    extq: u8,
) {
    out.put_u16(0);
    out.put_u16(method);
    out.put_u32(u32::try_from(total_len - 8).unwrap_or(u32::MAX));
    out.put_u16(someip.client_id);
    out.put_u16(someip.session_id);
    out.put_u8(someip.protocol_version);
    out.put_u8(someip.interface_version);
    out.put_u8(someip.message_type);
    out.put_u8(someip.return_code);
    out.put_u64(e2e.crc);
    out.put_u32(e2e.length);
    out.put_u32(e2e.sequence_counter);
    out.put_u32(e2e.data_id);
    time.write(out);
    out.put_u32(edq);
    out.put_u8(extq);
}

/// Decodes an object list (method 329).
///
/// # Errors
/// [`DecodeError::WrongLength`] unless 9401 or 37452 bytes, header errors as in [`decode`],
/// [`DecodeError::BadCount`] when `NumOfObjects` exceeds the slots, [`DecodeError::OutOfRange`]
/// for a valid object with a value outside its range.
pub fn decode_object_list(datagram: &[u8]) -> Result<Ars548ObjectList, DecodeError> {
    let (list, rejected) = decode_objects(datagram, false)?;
    match rejected.into_iter().next() {
        Some(e) => Err(e),
        None => Ok(list),
    }
}

/// Decodes an object list, leaving out the objects that fail validation instead of rejecting
/// the datagram: returns the list of the good objects and the error of each object left out
/// (the ARS548's validity-flag bytes are undocumented, so a real sensor may well send an
/// object with, say, a NaN standard deviation next to 49 good ones).
///
/// # Errors
/// As [`decode_object_list`] for everything but the per-object range checks.
pub fn decode_object_list_lenient(
    datagram: &[u8],
) -> Result<(Ars548ObjectList, Vec<DecodeError>), DecodeError> {
    decode_objects(datagram, true)
}

fn decode_objects(
    datagram: &[u8],
    lenient: bool,
) -> Result<(Ars548ObjectList, Vec<DecodeError>), DecodeError> {
    let variant = match datagram.len() {
        OBJECT_LIST_LEN => ObjectListVariant::Slots50,
        OBJECT_LIST_200_LEN => ObjectListVariant::Slots200,
        n => {
            return Err(DecodeError::WrongLength {
                format: "ARS548 object list",
                expected: format!("{OBJECT_LIST_LEN} or {OBJECT_LIST_200_LEN}"),
                actual: n,
            });
        }
    };
    expect_method(datagram, METHOD_OBJECT_LIST)?;
    let mut r = Reader::at(datagram, 8, "ARS548 object-list header");
    let (someip, e2e, time, event_data_qualifier, extended_qualifier) = read_list_prefix(&mut r)?;
    let count = usize::from(r.u8()?);
    if count > variant.slots() {
        return Err(DecodeError::BadCount {
            what: "ARS548 NumOfObjects",
            count,
            max: variant.slots(),
        });
    }
    let mut objects = Vec::with_capacity(count);
    let mut rejected = Vec::new();
    let mut r = Reader::at(datagram, OBJECT_LIST_HEADER_LEN, "ARS548 object record");
    for i in 0..count {
        let o = Ars548Object::read(&mut r)?;
        match o.validate(i) {
            Ok(()) => objects.push(o),
            Err(e) => {
                rejected.push(e);
                if !lenient {
                    break;
                }
            }
        }
    }
    Ok((
        Ars548ObjectList {
            someip,
            e2e,
            time,
            event_data_qualifier,
            extended_qualifier,
            variant,
            objects,
        },
        rejected,
    ))
}

/// Encodes an object list into a full datagram (9401 bytes, or 37452 for the 200-slot
/// variant); unused slots are zero.
///
/// # Errors
/// [`EncodeError::TooMany`] when there are more objects than slots, [`EncodeError::OutOfRange`]
/// for a value the decoder would reject (so every encoded datagram decodes).
pub fn encode_object_list(list: &Ars548ObjectList) -> Result<Vec<u8>, EncodeError> {
    let slots = list.variant.slots();
    if list.objects.len() > slots {
        return Err(EncodeError::TooMany {
            what: "ARS548 object list",
            count: list.objects.len(),
            max: slots,
        });
    }
    for (i, o) in list.objects.iter().enumerate() {
        o.validate(i)
            .map_err(|reason| EncodeError::Invalid { reason })?;
    }
    if list.time.nanoseconds > 999_999_999 {
        return Err(EncodeError::OutOfRange {
            field: "timestamp_nanoseconds",
            index: None,
            value: f64::from(list.time.nanoseconds),
            min: 0.0,
            max: 999_999_999.0,
        });
    }
    let len = list.variant.datagram_len();
    let mut out = Vec::with_capacity(len);
    write_list_prefix(
        &mut out,
        METHOD_OBJECT_LIST,
        len,
        &list.someip,
        &list.e2e,
        &list.time,
        list.event_data_qualifier,
        list.extended_qualifier,
    );
    // Checked above: at most 200 objects.
    out.put_u8(u8::try_from(list.objects.len()).unwrap_or(u8::MAX));
    for o in &list.objects {
        o.write(&mut out);
    }
    out.resize(len, 0);
    Ok(out)
}

/// Convenience for the simulator: the full object-list datagram for `objects` at sensor time
/// `t` ([`Ars548ObjectList::from_radar_objects`] then [`encode_object_list`]).
///
/// # Errors
/// As those two.
pub fn encode_radar_objects(t: Timestamp, objects: &[RadarObject]) -> Result<Vec<u8>, EncodeError> {
    encode_object_list(&Ars548ObjectList::from_radar_objects(t, objects)?)
}
