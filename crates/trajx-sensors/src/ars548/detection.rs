//! The detection list (method 336): its records, origin and header, decoded and encoded.

use serde::{Deserialize, Serialize};

use super::{
    DETECTION_LIST_HEADER_LEN, DETECTION_LIST_LEN, DETECTION_TRAILER_OFFSET, E2eHeader,
    MAX_DETECTIONS, METHOD_DETECTION_LIST, PI32, SensorTime, SomeIpHeader, check, expect_method,
    finite, non_negative, read_list_prefix, write_list_prefix,
};
use crate::bytes::{PutBe, Reader};
use crate::{DecodeError, EncodeError};

/// One detection record (44 bytes), wire values as sent.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Ars548Detection {
    /// Azimuth, rad (not alignment-corrected).
    pub azimuth_rad: f32,
    /// Its standard deviation, rad.
    pub azimuth_std_rad: f32,
    /// Validity bits: 0 range, 1 range std, 2 azimuth, 3 azimuth std, 4 elevation, 5 elevation
    /// std, 6 range rate, 7 range-rate std.
    pub invalid_flags: u8,
    /// Elevation, rad.
    pub elevation_rad: f32,
    /// Its standard deviation, rad.
    pub elevation_std_rad: f32,
    /// Radial distance, m.
    pub range_m: f32,
    /// Its standard deviation, m.
    pub range_std_m: f32,
    /// Radial (Doppler) velocity, m/s.
    pub range_rate_mps: f32,
    /// Its standard deviation, m/s.
    pub range_rate_std_mps: f32,
    /// Radar cross section, dBm^2.
    pub rcs_dbm2: i8,
    /// Detection id.
    pub measurement_id: u16,
    /// Existence probability of the detection, percent.
    pub positive_predictive_value_pct: u8,
    /// Detection class (values undocumented).
    pub classification: u8,
    /// Multi-target probability, percent.
    pub multi_target_probability_pct: u8,
    /// Associated object id (0 when none).
    pub object_id: u16,
    /// Probability that the velocity ambiguity was resolved correctly, percent.
    pub ambiguity_flag_pct: u8,
    /// Sort index (undocumented).
    pub sort_index: u16,
}

impl Ars548Detection {
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            azimuth_rad: r.f32()?,
            azimuth_std_rad: r.f32()?,
            invalid_flags: r.u8()?,
            elevation_rad: r.f32()?,
            elevation_std_rad: r.f32()?,
            range_m: r.f32()?,
            range_std_m: r.f32()?,
            range_rate_mps: r.f32()?,
            range_rate_std_mps: r.f32()?,
            rcs_dbm2: r.i8()?,
            measurement_id: r.u16()?,
            positive_predictive_value_pct: r.u8()?,
            classification: r.u8()?,
            multi_target_probability_pct: r.u8()?,
            object_id: r.u16()?,
            ambiguity_flag_pct: r.u8()?,
            sort_index: r.u16()?,
        })
    }

    fn write(&self, out: &mut Vec<u8>) {
        out.put_f32(self.azimuth_rad);
        out.put_f32(self.azimuth_std_rad);
        out.put_u8(self.invalid_flags);
        out.put_f32(self.elevation_rad);
        out.put_f32(self.elevation_std_rad);
        out.put_f32(self.range_m);
        out.put_f32(self.range_std_m);
        out.put_f32(self.range_rate_mps);
        out.put_f32(self.range_rate_std_mps);
        out.put_i8(self.rcs_dbm2);
        out.put_u16(self.measurement_id);
        out.put_u8(self.positive_predictive_value_pct);
        out.put_u8(self.classification);
        out.put_u8(self.multi_target_probability_pct);
        out.put_u16(self.object_id);
        out.put_u8(self.ambiguity_flag_pct);
        out.put_u16(self.sort_index);
    }

    /// Checks the documented ranges; `i` is the detection's index.
    ///
    /// # Errors
    /// [`DecodeError::OutOfRange`] naming the first offending field.
    pub fn validate(&self, i: usize) -> Result<(), DecodeError> {
        let ix = Some(i);
        check("azimuth", ix, f64::from(self.azimuth_rad), -PI32, PI32)?;
        non_negative("azimuth_std", ix, self.azimuth_std_rad)?;
        check("elevation", ix, f64::from(self.elevation_rad), -PI32, PI32)?;
        non_negative("elevation_std", ix, self.elevation_std_rad)?;
        non_negative("range", ix, self.range_m)?;
        non_negative("range_std", ix, self.range_std_m)?;
        finite("range_rate", ix, self.range_rate_mps)?;
        non_negative("range_rate_std", ix, self.range_rate_std_mps)?;
        for (name, p) in [
            (
                "positive_predictive_value",
                self.positive_predictive_value_pct,
            ),
            (
                "multi_target_probability",
                self.multi_target_probability_pct,
            ),
            ("ambiguity_flag", self.ambiguity_flag_pct),
        ] {
            check(name, ix, f64::from(p), 0.0, 100.0)?;
        }
        Ok(())
    }

    /// Cartesian position `[x, y, z]` in the sensor frame, m:
    /// `r cos(el) cos(az), r cos(el) sin(az), r sin(el)`.
    #[must_use]
    pub fn position_m(&self) -> [f64; 3] {
        let r = f64::from(self.range_m);
        let az = f64::from(self.azimuth_rad);
        let el = f64::from(self.elevation_rad);
        [
            r * el.cos() * az.cos(),
            r * el.cos() * az.sin(),
            r * el.sin(),
        ]
    }
}

/// The sensor origin block of the detection list: the sensor's pose w.r.t. the rear axle.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Ars548Origin {
    /// Validity flags (unused).
    pub invalid_flags: u16,
    /// `x`, m.
    pub x_m: f32,
    /// Std of `x`, m.
    pub x_std_m: f32,
    /// `y`, m.
    pub y_m: f32,
    /// Std of `y`, m.
    pub y_std_m: f32,
    /// `z`, m.
    pub z_m: f32,
    /// Std of `z`, m.
    pub z_std_m: f32,
    /// Roll, rad.
    pub roll_rad: f32,
    /// Std of roll, rad.
    pub roll_std_rad: f32,
    /// Pitch (with alignment correction), rad.
    pub pitch_rad: f32,
    /// Std of pitch, rad.
    pub pitch_std_rad: f32,
    /// Yaw (with alignment correction), rad.
    pub yaw_rad: f32,
    /// Std of yaw, rad.
    pub yaw_std_rad: f32,
}

/// A decoded detection list (method 336).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Ars548DetectionList {
    /// SOME/IP block.
    pub someip: SomeIpHeader,
    /// E2E block.
    pub e2e: E2eHeader,
    /// Sensor time of the cycle.
    pub time: SensorTime,
    /// "Unused" qualifier (2 in the capture).
    pub event_data_qualifier: u32,
    /// "Unused" qualifier (3 in the capture).
    pub extended_qualifier: u8,
    /// The sensor's pose.
    pub origin: Ars548Origin,
    /// List validity flags (unused).
    pub list_invalid_flags: u8,
    /// The valid detections (`NumOfDetections` of them).
    pub detections: Vec<Ars548Detection>,
    /// Lower end of the ambiguity-free Doppler interval, m/s.
    pub rad_vel_domain_min_mps: f32,
    /// Upper end, m/s.
    pub rad_vel_domain_max_mps: f32,
    /// Azimuth alignment correction, rad.
    pub alignment_azimuth_correction_rad: f32,
    /// Elevation alignment correction, rad.
    pub alignment_elevation_correction_rad: f32,
    /// Alignment status (values undocumented).
    pub alignment_status: u8,
}

/// Decodes a detection list (method 336).
///
/// # Errors
/// [`DecodeError::WrongLength`] unless 35336 bytes, header errors as in [`decode`](super::decode),
/// [`DecodeError::BadCount`] beyond 800 detections, [`DecodeError::OutOfRange`] for a valid
/// detection or header value outside its range.
pub fn decode_detection_list(datagram: &[u8]) -> Result<Ars548DetectionList, DecodeError> {
    if datagram.len() != DETECTION_LIST_LEN {
        return Err(DecodeError::WrongLength {
            format: "ARS548 detection list",
            expected: DETECTION_LIST_LEN.to_string(),
            actual: datagram.len(),
        });
    }
    expect_method(datagram, METHOD_DETECTION_LIST)?;
    let mut r = Reader::at(datagram, 8, "ARS548 detection-list header");
    let (someip, e2e, time, event_data_qualifier, extended_qualifier) = read_list_prefix(&mut r)?;
    let origin = Ars548Origin {
        invalid_flags: r.u16()?,
        x_m: r.f32()?,
        x_std_m: r.f32()?,
        y_m: r.f32()?,
        y_std_m: r.f32()?,
        z_m: r.f32()?,
        z_std_m: r.f32()?,
        roll_rad: r.f32()?,
        roll_std_rad: r.f32()?,
        pitch_rad: r.f32()?,
        pitch_std_rad: r.f32()?,
        yaw_rad: r.f32()?,
        yaw_std_rad: r.f32()?,
    };
    for (name, v) in [
        ("origin_x", origin.x_m),
        ("origin_x_std", origin.x_std_m),
        ("origin_y", origin.y_m),
        ("origin_y_std", origin.y_std_m),
        ("origin_z", origin.z_m),
        ("origin_z_std", origin.z_std_m),
        ("origin_roll", origin.roll_rad),
        ("origin_roll_std", origin.roll_std_rad),
        ("origin_pitch", origin.pitch_rad),
        ("origin_pitch_std", origin.pitch_std_rad),
        ("origin_yaw", origin.yaw_rad),
        ("origin_yaw_std", origin.yaw_std_rad),
    ] {
        finite(name, None, v)?;
    }
    let list_invalid_flags = r.u8()?;
    let mut t = Reader::at(
        datagram,
        DETECTION_TRAILER_OFFSET,
        "ARS548 detection trailer",
    );
    let rad_vel_domain_min_mps = t.f32()?;
    let rad_vel_domain_max_mps = t.f32()?;
    let count = t.u32()?;
    let alignment_azimuth_correction_rad = t.f32()?;
    let alignment_elevation_correction_rad = t.f32()?;
    let alignment_status = t.u8()?;
    for (name, v) in [
        ("rad_vel_domain_min", rad_vel_domain_min_mps),
        ("rad_vel_domain_max", rad_vel_domain_max_mps),
        (
            "alignment_azimuth_correction",
            alignment_azimuth_correction_rad,
        ),
        (
            "alignment_elevation_correction",
            alignment_elevation_correction_rad,
        ),
    ] {
        finite(name, None, v)?;
    }
    let count = usize::try_from(count).unwrap_or(usize::MAX);
    if count > MAX_DETECTIONS {
        return Err(DecodeError::BadCount {
            what: "ARS548 NumOfDetections",
            count,
            max: MAX_DETECTIONS,
        });
    }
    let mut detections = Vec::with_capacity(count);
    let mut r = Reader::at(
        datagram,
        DETECTION_LIST_HEADER_LEN,
        "ARS548 detection record",
    );
    for i in 0..count {
        let d = Ars548Detection::read(&mut r)?;
        d.validate(i)?;
        detections.push(d);
    }
    Ok(Ars548DetectionList {
        someip,
        e2e,
        time,
        event_data_qualifier,
        extended_qualifier,
        origin,
        list_invalid_flags,
        detections,
        rad_vel_domain_min_mps,
        rad_vel_domain_max_mps,
        alignment_azimuth_correction_rad,
        alignment_elevation_correction_rad,
        alignment_status,
    })
}

/// Encodes a detection list into its 35336-byte datagram (unused slots and the 14 reserved
/// bytes zero).
///
/// # Errors
/// [`EncodeError::TooMany`] beyond 800 detections, [`EncodeError::OutOfRange`] for a value the
/// decoder would reject.
pub fn encode_detection_list(list: &Ars548DetectionList) -> Result<Vec<u8>, EncodeError> {
    if list.detections.len() > MAX_DETECTIONS {
        return Err(EncodeError::TooMany {
            what: "ARS548 detection list",
            count: list.detections.len(),
            max: MAX_DETECTIONS,
        });
    }
    for (i, d) in list.detections.iter().enumerate() {
        d.validate(i)
            .map_err(|reason| EncodeError::Invalid { reason })?;
    }
    let mut out = Vec::with_capacity(DETECTION_LIST_LEN);
    write_list_prefix(
        &mut out,
        METHOD_DETECTION_LIST,
        DETECTION_LIST_LEN,
        &list.someip,
        &list.e2e,
        &list.time,
        list.event_data_qualifier,
        list.extended_qualifier,
    );
    let o = &list.origin;
    out.put_u16(o.invalid_flags);
    for v in [
        o.x_m,
        o.x_std_m,
        o.y_m,
        o.y_std_m,
        o.z_m,
        o.z_std_m,
        o.roll_rad,
        o.roll_std_rad,
        o.pitch_rad,
        o.pitch_std_rad,
        o.yaw_rad,
        o.yaw_std_rad,
    ] {
        out.put_f32(v);
    }
    out.put_u8(list.list_invalid_flags);
    for d in &list.detections {
        d.write(&mut out);
    }
    out.resize(DETECTION_TRAILER_OFFSET, 0);
    out.put_f32(list.rad_vel_domain_min_mps);
    out.put_f32(list.rad_vel_domain_max_mps);
    out.put_u32(u32::try_from(list.detections.len()).unwrap_or(u32::MAX));
    out.put_f32(list.alignment_azimuth_correction_rad);
    out.put_f32(list.alignment_elevation_correction_rad);
    out.put_u8(list.alignment_status);
    out.resize(DETECTION_LIST_LEN, 0);
    Ok(out)
}
