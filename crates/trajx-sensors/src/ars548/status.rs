//! The sensor status (method 380), current 84-byte and legacy 69-byte layouts.

use serde::{Deserialize, Serialize};

use super::{LEGACY_STATUS_LEN, METHOD_SENSOR_STATUS, STATUS_LEN, SensorTime, expect_method};
use crate::bytes::{PutBe, Reader};
use crate::{DecodeError, EncodeError};

/// The fields of the current (84-byte) sensor status that the legacy 69-byte status lacks.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Ars548StatusExtension {
    /// Sensor time.
    pub time: SensorTime,
    /// Firmware `[major, minor, patch]`.
    pub sw_version: [u8; 3],
    /// Voltage bits: 0x01 under now, 0x02 under before, 0x04 over now, 0x08 over before.
    pub voltage_status: u8,
    /// Temperature bits, same pattern.
    pub temperature_status: u8,
    /// Low nibble blockage (0 blind .. 4 none), high nibble self-test (0 failed, 1 passed,
    /// 2 ongoing).
    pub blockage_status: u8,
}

/// A decoded sensor status (method 380): 84 bytes, or 69 for the legacy firmware.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Ars548Status {
    /// Time stamp, software version, voltage, temperature and blockage: `Some` for the current
    /// 84-byte status, `None` for the legacy 69-byte one, which has none of them.
    pub extension: Option<Ars548StatusExtension>,
    /// Mounting position x (vehicle frame), m.
    pub longitudinal_m: f32,
    /// Mounting y, m.
    pub lateral_m: f32,
    /// Mounting z, m.
    pub vertical_m: f32,
    /// Mounting yaw, rad.
    pub yaw_rad: f32,
    /// Mounting pitch, rad.
    pub pitch_rad: f32,
    /// 0 right, 1 left.
    pub plug_orientation: u8,
    /// Vehicle length, m.
    pub vehicle_length_m: f32,
    /// Vehicle width, m.
    pub vehicle_width_m: f32,
    /// Vehicle height, m.
    pub vehicle_height_m: f32,
    /// Vehicle wheelbase, m.
    pub wheelbase_m: f32,
    /// Maximum distance, m.
    pub maximum_distance_m: u16,
    /// 0 low (76.23 GHz), 1 mid (76.48 GHz), 2 high (76.73 GHz).
    pub frequency_slot: u8,
    /// Cycle time, ms.
    pub cycle_time_ms: u8,
    /// Cycle offset, ms.
    pub time_slot_ms: u8,
    /// Country code: 1 worldwide, 2 Japan.
    pub hcc: u8,
    /// Power save at standstill: 0 off, 1 on.
    pub powersave_standstill: u8,
    /// Sensor IP address.
    pub sensor_ip_address: [u8; 4],
    /// Second IP address (reserved).
    pub sensor_ip_address_2: [u8; 4],
    /// Increments when a configuration is accepted.
    pub configuration_counter: u8,
    /// Vehicle-dynamics input states (0 OK, 1 not OK): longitudinal velocity, longitudinal
    /// acceleration, lateral acceleration, yaw rate, steering angle, driving direction,
    /// characteristic speed.
    pub vdy_status: [u8; 7],
    /// 0 init, 1 OK, 2 invalid.
    pub radar_status: u8,
}

/// Decodes a sensor status (method 380): the current 84-byte layout, or the legacy 69-byte one
/// (told apart by the size, which the header's `Length` must match).
///
/// # Errors
/// [`DecodeError::WrongLength`] unless 84 or 69 bytes, header errors as in [`decode`](super::decode),
/// [`DecodeError::OutOfRange`] for time-stamp nanoseconds of 10^9 or more.
pub fn decode_status(datagram: &[u8]) -> Result<Ars548Status, DecodeError> {
    let legacy = match datagram.len() {
        STATUS_LEN => false,
        LEGACY_STATUS_LEN => true,
        actual => {
            return Err(DecodeError::WrongLength {
                format: "ARS548 sensor status",
                expected: format!("{STATUS_LEN} or {LEGACY_STATUS_LEN} (legacy)"),
                actual,
            });
        }
    };
    expect_method(datagram, METHOD_SENSOR_STATUS)?;
    let mut r = Reader::at(datagram, 8, "ARS548 sensor status");
    let head = if legacy {
        None
    } else {
        Some((SensorTime::read(&mut r)?, [r.u8()?, r.u8()?, r.u8()?]))
    };
    let mut s = Ars548Status {
        extension: None,
        longitudinal_m: r.f32()?,
        lateral_m: r.f32()?,
        vertical_m: r.f32()?,
        yaw_rad: r.f32()?,
        pitch_rad: r.f32()?,
        plug_orientation: r.u8()?,
        vehicle_length_m: r.f32()?,
        vehicle_width_m: r.f32()?,
        vehicle_height_m: r.f32()?,
        wheelbase_m: r.f32()?,
        maximum_distance_m: r.u16()?,
        frequency_slot: r.u8()?,
        cycle_time_ms: r.u8()?,
        time_slot_ms: r.u8()?,
        hcc: r.u8()?,
        powersave_standstill: r.u8()?,
        sensor_ip_address: [r.u8()?, r.u8()?, r.u8()?, r.u8()?],
        sensor_ip_address_2: [r.u8()?, r.u8()?, r.u8()?, r.u8()?],
        configuration_counter: r.u8()?,
        vdy_status: [
            r.u8()?,
            r.u8()?,
            r.u8()?,
            r.u8()?,
            r.u8()?,
            r.u8()?,
            r.u8()?,
        ],
        radar_status: r.u8()?,
    };
    if let Some((time, sw_version)) = head {
        s.extension = Some(Ars548StatusExtension {
            time,
            sw_version,
            voltage_status: r.u8()?,
            temperature_status: r.u8()?,
            blockage_status: r.u8()?,
        });
    }
    Ok(s)
}

/// Encodes a sensor status into its 84-byte datagram, or the legacy 69-byte one when
/// [`Ars548Status::extension`] is `None`.
///
/// # Errors
/// [`EncodeError::OutOfRange`] for time-stamp nanoseconds of 10^9 or more.
pub fn encode_status(s: &Ars548Status) -> Result<Vec<u8>, EncodeError> {
    if let Some(e) = &s.extension
        && e.time.nanoseconds > 999_999_999
    {
        return Err(EncodeError::OutOfRange {
            field: "timestamp_nanoseconds",
            index: None,
            value: f64::from(e.time.nanoseconds),
            min: 0.0,
            max: 999_999_999.0,
        });
    }
    let len = if s.extension.is_some() {
        STATUS_LEN
    } else {
        LEGACY_STATUS_LEN
    };
    let mut out = Vec::with_capacity(len);
    out.put_u16(0);
    out.put_u16(METHOD_SENSOR_STATUS);
    out.put_u32(u32::try_from(len - 8).unwrap_or(0));
    if let Some(e) = &s.extension {
        e.time.write(&mut out);
        out.extend_from_slice(&e.sw_version);
    }
    for v in [
        s.longitudinal_m,
        s.lateral_m,
        s.vertical_m,
        s.yaw_rad,
        s.pitch_rad,
    ] {
        out.put_f32(v);
    }
    out.put_u8(s.plug_orientation);
    for v in [
        s.vehicle_length_m,
        s.vehicle_width_m,
        s.vehicle_height_m,
        s.wheelbase_m,
    ] {
        out.put_f32(v);
    }
    out.put_u16(s.maximum_distance_m);
    for v in [
        s.frequency_slot,
        s.cycle_time_ms,
        s.time_slot_ms,
        s.hcc,
        s.powersave_standstill,
    ] {
        out.put_u8(v);
    }
    out.extend_from_slice(&s.sensor_ip_address);
    out.extend_from_slice(&s.sensor_ip_address_2);
    out.put_u8(s.configuration_counter);
    out.extend_from_slice(&s.vdy_status);
    out.put_u8(s.radar_status);
    if let Some(e) = &s.extension {
        out.extend_from_slice(&[e.voltage_status, e.temperature_status, e.blockage_status]);
    }
    Ok(out)
}
