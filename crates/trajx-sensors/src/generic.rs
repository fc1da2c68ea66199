//! A small, versioned, checksummed object-list datagram for radars whose vendor format we do not
//! decode (e.g. a smartmicro bridge built on the vendor SDK): the bridge fills it from the SDK's
//! object list and sends one datagram per cycle.
//!
//! # Wire format, version 1
//!
//! Big-endian, packed, floats IEEE-754 binary32 (about 0.1 mm at 1 km). One datagram =
//! header (24 bytes) + `count` object records (76 bytes each) + CRC (4 bytes), so its size is
//! `28 + 76 * count`; at most [`MAX_OBJECTS`] objects.
//!
//! | offset | size | type | field | meaning |
//! |---:|---:|---|---|---|
//! | 0 | 4 | u32 | `magic` | `0x54584F4C` (`"TXOL"`) |
//! | 4 | 2 | u16 | `version` | 1 |
//! | 6 | 2 | u16 | `flags` | 0 (reserved; receivers ignore it) |
//! | 8 | 8 | i64 | `t_ns` | measurement time of the cycle, ns since the Unix epoch (UTC) |
//! | 16 | 4 | u32 | `sequence` | cycle counter, wraps |
//! | 20 | 2 | u16 | `count` | number of object records |
//! | 22 | 2 | u16 | `reserved` | 0 |
//!
//! Object record (offsets relative to the record):
//!
//! | offset | size | type | field | meaning |
//! |---:|---:|---|---|---|
//! | 0 | 4 | u32 | `object_id` | the radar's track id |
//! | 4 | 8 | 2 x f32 | `x_m`, `y_m` | position of `reference_point` in the radar frame (`x` boresight, `y` left), m |
//! | 12 | 12 | 3 x f32 | `var_x`, `cov_xy`, `var_y` | position covariance, m^2; all 0 = not reported |
//! | 24 | 8 | 2 x f32 | `vx_mps`, `vy_mps` | velocity over ground, m/s |
//! | 32 | 12 | 3 x f32 | `var_vx`, `cov_vxy`, `var_vy` | velocity covariance, (m/s)^2; all 0 = not reported |
//! | 44 | 8 | 2 x f32 | `ax_mps2`, `ay_mps2` | acceleration, m/s^2; NaN = not reported |
//! | 52 | 4 | f32 | `heading_rad` | heading, rad, counter-clockwise from `x`; NaN = not reported |
//! | 56 | 12 | 3 x f32 | `length_m`, `width_m`, `height_m` | size, m; NaN = not reported |
//! | 68 | 1 | u8 | `reference_point` | 0 centre, 1 front centre, 2 front left, 3 front right, 4 rear centre, 5 rear left, 6 rear right, 7 left centre, 8 right centre |
//! | 69 | 1 | u8 | `class` | 0 car, 1 bus, 2 truck, 3 motorcycle, 4 unknown |
//! | 70 | 1 | u8 | `existence_pct` | existence probability, percent 0..=100; 255 = not reported |
//! | 71 | 5 | — | reserved | 0 |
//!
//! Trailer: `crc32` u32, the CRC-32 (IEEE 802.3, as zlib's `crc32`) of every preceding byte.
//!
//! Validation: magic, version 1, size `28 + 76 * count`, `count <= 800`, CRC; positions and
//! velocities finite; covariances symmetric positive semi-definite; optional values finite or
//! NaN; sizes `>= 0`; enums and percentages in range.
//!
//! # Example datagram
//!
//! One car, id 7, at (42, -3.5) m, cov diag(0.04, 0.25), moving at (-20, 0) m/s with cov
//! diag(0.01, 0.04), heading pi, 4.5 x 1.8 m, front centre, existence 97 %, at
//! t = 1 700 000 000.25 s, sequence 1 (104 bytes):
//!
//! ```text
//! 0000: 54 58 4F 4C 00 01 00 00 17 97 9C FE 45 10 B2 80
//! 0010: 00 00 00 01 00 01 00 00 00 00 00 07 42 28 00 00
//! 0020: C0 60 00 00 3D 23 D7 0A 00 00 00 00 3E 80 00 00
//! 0030: C1 A0 00 00 00 00 00 00 3C 23 D7 0A 00 00 00 00
//! 0040: 3D 23 D7 0A 7F C0 00 00 7F C0 00 00 40 49 0F DB
//! 0050: 40 90 00 00 3F E6 66 66 7F C0 00 00 01 00 61 00
//! 0060: 00 00 00 00 69 E2 F0 F1
//! ```
//!
//! ```
//! use trajx_core::{ObjectClass, Timestamp};
//! use trajx_sensors::generic;
//!
//! let hex = "54584F4C0001000017979CFE4510B28000000001000100000000000742280000
//!            C06000003D23D70A000000003E800000C1A00000000000003C23D70A00000000
//!            3D23D70A7FC000007FC0000040490FDB409000003FE666667FC0000001006100
//!            0000000069E2F0F1";
//! let bytes: Vec<u8> = hex
//!     .split_whitespace()
//!     .collect::<String>()
//!     .as_bytes()
//!     .chunks(2)
//!     .map(|p| u8::from_str_radix(std::str::from_utf8(p).unwrap(), 16).unwrap())
//!     .collect();
//! let list = generic::decode(&bytes)?;
//! assert_eq!(list.t, Timestamp::from_nanos(1_700_000_000_250_000_000));
//! assert_eq!(list.objects[0].object_id, 7);
//! assert_eq!(list.objects[0].class, ObjectClass::Car);
//! assert_eq!(generic::encode(&list)?, bytes);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use serde::{Deserialize, Serialize};
use trajx_core::{
    ObjectClass, RadarFrame, RadarObject, ReferencePoint, SensorId, Timestamp, check_cov2,
};

use crate::bytes::{PutBe, Reader};
use crate::{DecodeError, EncodeError};

/// `"TXOL"`.
pub const MAGIC: u32 = 0x5458_4F4C;
/// The version this crate reads and writes.
pub const VERSION: u16 = 1;
/// Header bytes.
pub const HEADER_LEN: usize = 24;
/// Object record bytes.
pub const RECORD_LEN: usize = 76;
/// Trailer (CRC) bytes.
pub const CRC_LEN: usize = 4;
/// Most objects in one datagram (keeps it below 64 kB).
pub const MAX_OBJECTS: usize = 800;

const REFERENCE_POINTS: [ReferencePoint; 9] = [
    ReferencePoint::Centre,
    ReferencePoint::FrontCentre,
    ReferencePoint::FrontLeft,
    ReferencePoint::FrontRight,
    ReferencePoint::RearCentre,
    ReferencePoint::RearLeft,
    ReferencePoint::RearRight,
    ReferencePoint::LeftCentre,
    ReferencePoint::RightCentre,
];
const CLASSES: [ObjectClass; 5] = [
    ObjectClass::Car,
    ObjectClass::Bus,
    ObjectClass::Truck,
    ObjectClass::Motorcycle,
    ObjectClass::Unknown,
];

/// One decoded generic object list.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GenericObjectList {
    /// Measurement time of the cycle.
    pub t: Timestamp,
    /// Cycle counter.
    pub sequence: u32,
    /// The objects; `t` and `sensor` of each are the list's time and the `sensor` given to
    /// [`decode_with`] (0 for [`decode`]).
    pub objects: Vec<RadarObject>,
}

impl GenericObjectList {
    /// The cycle as a [`RadarFrame`] of `sensor`.
    #[must_use]
    pub fn to_radar_frame(&self, sensor: SensorId) -> RadarFrame {
        RadarFrame {
            t: self.t,
            sensor,
            objects: self
                .objects
                .iter()
                .cloned()
                .map(|mut o| {
                    o.sensor = sensor;
                    o
                })
                .collect(),
        }
    }
}

fn range(field: &'static str, index: usize, v: f64, min: f64, max: f64) -> Result<(), DecodeError> {
    if (min..=max).contains(&v) {
        Ok(())
    } else {
        Err(DecodeError::OutOfRange {
            field,
            index: Some(index),
            value: v,
            min,
            max,
        })
    }
}

fn optional(r: &mut Reader<'_>) -> Result<Option<f64>, DecodeError> {
    let v = r.f32()?;
    Ok((!v.is_nan()).then_some(f64::from(v)))
}

/// Decodes a datagram, objects stamped with sensor 0.
///
/// # Errors
/// As [`decode_with`].
pub fn decode(datagram: &[u8]) -> Result<GenericObjectList, DecodeError> {
    decode_with(datagram, SensorId(0))
}

/// Decodes a datagram; objects carry `sensor`.
///
/// # Errors
/// [`DecodeError::Truncated`] below the header size, [`DecodeError::BadMagic`],
/// [`DecodeError::UnsupportedVersion`], [`DecodeError::BadCount`] beyond 800 objects,
/// [`DecodeError::WrongLength`] when the size is not `28 + 76 * count`,
/// [`DecodeError::BadChecksum`], [`DecodeError::OutOfRange`] for invalid values.
pub fn decode_with(datagram: &[u8], sensor: SensorId) -> Result<GenericObjectList, DecodeError> {
    let mut r = Reader::at(datagram, 0, "generic object-list header");
    let magic = r.u32()?;
    if magic != MAGIC {
        return Err(DecodeError::BadMagic {
            format: "generic object list",
            found: magic,
            expected: MAGIC,
        });
    }
    let version = r.u16()?;
    if version != VERSION {
        return Err(DecodeError::UnsupportedVersion {
            format: "generic object list",
            version: u32::from(version),
        });
    }
    let _flags = r.u16()?;
    let t = Timestamp::from_nanos(i64::from_be_bytes(
        r.take(8)?.try_into().unwrap_or([0u8; 8]),
    ));
    let sequence = r.u32()?;
    let count = usize::from(r.u16()?);
    let _reserved = r.u16()?;
    if count > MAX_OBJECTS {
        return Err(DecodeError::BadCount {
            what: "generic object count",
            count,
            max: MAX_OBJECTS,
        });
    }
    let expected = HEADER_LEN + RECORD_LEN * count + CRC_LEN;
    if datagram.len() != expected {
        return Err(DecodeError::WrongLength {
            format: "generic object list",
            expected: expected.to_string(),
            actual: datagram.len(),
        });
    }
    let body = &datagram[..expected - CRC_LEN];
    let mut c = Reader::at(datagram, expected - CRC_LEN, "generic object-list CRC");
    let found = c.u32()?;
    let computed = crc32fast::hash(body);
    if found != computed {
        return Err(DecodeError::BadChecksum {
            format: "generic object list",
            found,
            computed,
        });
    }
    let mut objects = Vec::with_capacity(count);
    let mut r = Reader::at(datagram, HEADER_LEN, "generic object record");
    for i in 0..count {
        let object_id = r.u32()?;
        let mut f = || r.f32().map(f64::from);
        let position_m = [f()?, f()?];
        let (pxx, pxy, pyy) = (f()?, f()?, f()?);
        let velocity_mps = [f()?, f()?];
        let (vxx, vxy, vyy) = (f()?, f()?, f()?);
        for (name, v) in [
            ("x_m", position_m[0]),
            ("y_m", position_m[1]),
            ("vx_mps", velocity_mps[0]),
            ("vy_mps", velocity_mps[1]),
        ] {
            range(name, i, v, f64::MIN, f64::MAX)?;
        }
        let position_cov = [[pxx, pxy], [pxy, pyy]];
        let velocity_cov = [[vxx, vxy], [vxy, vyy]];
        for (name, c) in [
            ("position covariance", &position_cov),
            ("velocity covariance", &velocity_cov),
        ] {
            if check_cov2(name, c).is_err() {
                return Err(DecodeError::OutOfRange {
                    field: name,
                    index: Some(i),
                    value: c[0][0]
                        .min(c[1][1])
                        .min(c[0][0] * c[1][1] - c[0][1] * c[1][0]),
                    min: 0.0,
                    max: f64::MAX,
                });
            }
        }
        let ax = optional(&mut r)?;
        let ay = optional(&mut r)?;
        let heading_rad = optional(&mut r)?;
        let length_m = optional(&mut r)?;
        let width_m = optional(&mut r)?;
        let height_m = optional(&mut r)?;
        for (name, v) in [
            ("ax_mps2", ax),
            ("ay_mps2", ay),
            ("heading_rad", heading_rad),
        ] {
            if let Some(v) = v {
                range(name, i, v, f64::MIN, f64::MAX)?;
            }
        }
        for (name, v) in [
            ("length_m", length_m),
            ("width_m", width_m),
            ("height_m", height_m),
        ] {
            if let Some(v) = v {
                range(name, i, v, 0.0, f64::MAX)?;
            }
        }
        let rp = r.u8()?;
        let class = r.u8()?;
        let ex = r.u8()?;
        let _reserved = r.take(5)?;
        let reference_point =
            *REFERENCE_POINTS
                .get(usize::from(rp))
                .ok_or(DecodeError::OutOfRange {
                    field: "reference_point",
                    index: Some(i),
                    value: f64::from(rp),
                    min: 0.0,
                    max: 8.0,
                })?;
        let class = *CLASSES
            .get(usize::from(class))
            .ok_or(DecodeError::OutOfRange {
                field: "class",
                index: Some(i),
                value: f64::from(class),
                min: 0.0,
                max: 4.0,
            })?;
        let existence_probability = match ex {
            255 => None,
            0..=100 => Some(f64::from(ex) / 100.0),
            _ => {
                return Err(DecodeError::OutOfRange {
                    field: "existence_pct",
                    index: Some(i),
                    value: f64::from(ex),
                    min: 0.0,
                    max: 100.0,
                });
            }
        };
        objects.push(RadarObject {
            t,
            sensor,
            object_id,
            position_m,
            position_cov,
            velocity_mps,
            velocity_cov,
            acceleration_mps2: match (ax, ay) {
                (Some(x), Some(y)) => Some([x, y]),
                _ => None,
            },
            heading_rad,
            length_m,
            width_m,
            height_m,
            reference_point,
            class,
            existence_probability,
        });
    }
    Ok(GenericObjectList {
        t,
        sequence,
        objects,
    })
}

/// Encodes a list (each object's own `t` and `sensor` are not sent: the list's `t` is).
/// Values are rounded to binary32; the existence probability to whole percent.
///
/// # Errors
/// [`EncodeError::TooMany`] beyond 800 objects, [`EncodeError::Invalid`] for an object the
/// decoder would reject.
pub fn encode(list: &GenericObjectList) -> Result<Vec<u8>, EncodeError> {
    let count = list.objects.len();
    if count > MAX_OBJECTS {
        return Err(EncodeError::TooMany {
            what: "generic object list",
            count,
            max: MAX_OBJECTS,
        });
    }
    let mut out = Vec::with_capacity(HEADER_LEN + RECORD_LEN * count + CRC_LEN);
    out.put_u32(MAGIC);
    out.put_u16(VERSION);
    out.put_u16(0);
    out.extend_from_slice(&list.t.as_nanos().to_be_bytes());
    out.put_u32(list.sequence);
    out.put_u16(u16::try_from(count).unwrap_or(u16::MAX));
    out.put_u16(0);
    for o in &list.objects {
        let f = |v: f64| v as f32;
        let opt = |v: Option<f64>| v.map_or(f32::NAN, |v| v as f32);
        out.put_u32(o.object_id);
        for v in [
            o.position_m[0],
            o.position_m[1],
            o.position_cov[0][0],
            o.position_cov[0][1],
            o.position_cov[1][1],
            o.velocity_mps[0],
            o.velocity_mps[1],
            o.velocity_cov[0][0],
            o.velocity_cov[0][1],
            o.velocity_cov[1][1],
        ] {
            out.put_f32(f(v));
        }
        let [ax, ay] = o
            .acceleration_mps2
            .map_or([None, None], |a| [Some(a[0]), Some(a[1])]);
        for v in [ax, ay, o.heading_rad, o.length_m, o.width_m, o.height_m] {
            out.put_f32(opt(v));
        }
        out.put_u8(
            REFERENCE_POINTS
                .iter()
                .position(|&p| p == o.reference_point)
                .and_then(|i| u8::try_from(i).ok())
                .unwrap_or(0),
        );
        out.put_u8(u8::try_from(o.class.index()).unwrap_or(4));
        out.put_u8(
            o.existence_probability
                .map_or(255, |p| (p * 100.0).round().clamp(0.0, 100.0) as u8),
        );
        out.extend_from_slice(&[0; 5]);
    }
    let crc = crc32fast::hash(&out);
    out.put_u32(crc);
    // Refuse what the decoder would refuse (non-finite values, bad covariances after
    // rounding).
    decode(&out).map_err(|reason| EncodeError::Invalid { reason })?;
    Ok(out)
}
