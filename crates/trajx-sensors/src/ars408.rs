//! Continental ARS408-21 over CAN: the object list (0x60A status, 0x60B general, 0x60C quality,
//! 0x60D extended) and the radar state (0x201), per `../shared/specs/ars408-can.md` (Continental's
//! DBC where the hand-written drivers disagree); a cycle assembler; and CAN frames carried over
//! UDP in the cannelloni framing.
//!
//! **Cycles.** A list starts with 0x60A. [`Ars408Assembler`] matches 0x60C / 0x60D records to
//! 0x60B by `Obj_ID` and emits the cycle as soon as `Obj_NofObjects` general records (and as many
//! quality / extended records, if the radar sends them) are in, or, failing that, when the next
//! 0x60A arrives. Whether quality and extended records are sent is learnt from 0x201
//! (`SendQualityCfg`, `SendExtInfoCfg`); until a 0x201 is seen both are expected, so a radar that
//! sends neither costs one cycle of latency until its first 0x201. Sensor ids 1..=7 send at
//! base + 0x10 * id; an assembler listens to one sensor id.
//!
//! **Time.** The ARS408 sends no time stamp: a cycle is stamped with the receipt time of its
//! 0x60A.
//!
//! **Mapping to [`RadarObject`]** (documented choices): position `[DistLong, DistLat]`; the
//! velocity is the relative one (`VrelLong`, `VrelLat`), which is over ground for a static
//! roadside radar; standard deviations are the quality tables' values (upper bounds of their
//! classes), and the covariance is all zero (the mount's line-of-sight model then applies) when
//! a quality record is missing or an index is 31 (invalid); heading is the orientation angle,
//! acceleration the relative one, length and width `Some` when positive, all from 0x60D when
//! present; the reference point is the centre (the ARS408 does not say which point it reports);
//! classes 1 car, 2 truck, 4 motorcycle map to ours, the rest to unknown; existence from the
//! `ProbOfExist` table.
//!
//! **Cannelloni** (version 2 over UDP, as used by the open `cannelloni` SocketCAN tunnel;
//! everything big-endian): a 5-byte header `version u8 = 2`, `op_code u8 = 0` (DATA),
//! `seq_no u8`, `count u16`; then `count` frames, each `can_id u32` (Linux `can_id` with the
//! EFF 0x8000_0000 / RTR 0x4000_0000 / ERR 0x2000_0000 flags), `len u8`, and `len` data bytes.
//! A CAN FD frame sets bit 7 of `len` and inserts a flags byte before up to 64 data bytes;
//! remote frames carry no data bytes. FD, remote and error frames are stepped over and dropped
//! (the ARS408 is classical CAN).
//!
//! **SocketCAN**: the `can` module (feature `socketcan`) reads the frames straight from a Linux
//! CAN interface into an [`Ars408Assembler`]. On a host without CAN, `cannelloni` forwards the
//! bus to this crate's UDP path.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use trajx_core::{ObjectClass, RadarFrame, RadarObject, ReferencePoint, SensorId, Timestamp};

use crate::bytes::{PutBe, Reader};
use crate::{DecodeError, EncodeError};

/// Base id of the object-list status.
pub const ID_STATUS: u32 = 0x60A;
/// Base id of the general object information.
pub const ID_GENERAL: u32 = 0x60B;
/// Base id of the object quality information.
pub const ID_QUALITY: u32 = 0x60C;
/// Base id of the extended object information.
pub const ID_EXTENDED: u32 = 0x60D;
/// Base id of the radar state.
pub const ID_RADAR_STATE: u32 = 0x201;

/// The linear quality table (m, m/s, m/s^2) of `*_rms` indices 0..=30 (31 = invalid).
pub const RMS_LINEAR: [f64; 31] = [
    0.005, 0.006, 0.008, 0.011, 0.014, 0.018, 0.023, 0.029, 0.038, 0.049, 0.063, 0.081, 0.105,
    0.135, 0.174, 0.224, 0.288, 0.371, 0.478, 0.616, 0.794, 1.023, 1.317, 1.697, 2.187, 2.817,
    3.630, 4.676, 6.025, 7.762, 10.000,
];
/// The angle quality table (deg) of `Obj_Orientation_rms` indices 0..=30 (DBC values).
pub const RMS_ANGLE_DEG: [f64; 31] = [
    0.005, 0.007, 0.010, 0.014, 0.020, 0.029, 0.041, 0.058, 0.082, 0.116, 0.165, 0.234, 0.332,
    0.471, 0.669, 0.949, 1.346, 1.909, 2.709, 3.843, 5.451, 7.734, 10.971, 15.565, 22.081, 31.325,
    44.439, 63.044, 89.437, 126.881, 180.000,
];
/// `Obj_ProbOfExist` 0..=7 as probabilities.
pub const PROB_OF_EXIST: [f64; 8] = [0.0, 0.25, 0.5, 0.75, 0.9, 0.99, 0.999, 1.0];

/// A classical CAN frame: 11- or 29-bit id and up to 8 data bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct CanFrame {
    /// Identifier (without flags).
    pub id: u32,
    /// Extended (29-bit) identifier.
    pub extended: bool,
    /// Data length, 0..=8.
    pub len: u8,
    /// Data; bytes past `len` are zero.
    pub data: [u8; 8],
}

impl CanFrame {
    /// A standard-id frame with `data` (at most 8 bytes).
    ///
    /// # Errors
    /// [`EncodeError::OutOfRange`] for more than 8 bytes or an id beyond 11 bits.
    pub fn new(id: u32, data: &[u8]) -> Result<Self, EncodeError> {
        if data.len() > 8 || id > 0x7FF {
            return Err(EncodeError::OutOfRange {
                field: if data.len() > 8 {
                    "can data length"
                } else {
                    "can id"
                },
                index: None,
                value: if data.len() > 8 {
                    data.len() as f64
                } else {
                    f64::from(id)
                },
                min: 0.0,
                max: if data.len() > 8 { 8.0 } else { 2047.0 },
            });
        }
        let mut d = [0u8; 8];
        d[..data.len()].copy_from_slice(data);
        Ok(Self {
            id,
            extended: false,
            // at most 8, checked above
            len: u8::try_from(data.len()).unwrap_or(8),
            data: d,
        })
    }

    /// The data bytes.
    #[must_use]
    pub fn payload(&self) -> &[u8] {
        &self.data[..usize::from(self.len.min(8))]
    }
}

/// 0x60A Obj_0_Status: the list header.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ObjectListStatus {
    /// Objects that follow in this cycle.
    pub num_objects: u8,
    /// Cycle counter (wraps).
    pub meas_counter: u16,
    /// Interface version, 0..=15.
    pub interface_version: u8,
}

/// 0x60B Obj_1_General, physical values.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ObjectGeneral {
    /// Track id.
    pub id: u8,
    /// Longitudinal position, m (-500 ..= 1138.2, step 0.2).
    pub dist_long_m: f64,
    /// Lateral position, m, left positive (-204.6 ..= 204.8, step 0.2).
    pub dist_lat_m: f64,
    /// Relative longitudinal velocity, m/s (-128 ..= 127.75, step 0.25).
    pub vrel_long_mps: f64,
    /// Relative lateral velocity, m/s (-64 ..= 63.75, step 0.25).
    pub vrel_lat_mps: f64,
    /// Dynamic property 0..=7: moving, stationary, oncoming, stationary candidate, unknown,
    /// crossing stationary, crossing moving, stopped.
    pub dyn_prop: u8,
    /// Radar cross section, dBm^2 (-64 ..= 63.5, step 0.5).
    pub rcs_dbm2: f64,
}

/// 0x60C Obj_2_Quality: raw table indices (see [`RMS_LINEAR`], [`RMS_ANGLE_DEG`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ObjectQuality {
    /// Track id.
    pub id: u8,
    /// Index of the longitudinal distance std.
    pub dist_long_rms: u8,
    /// Index of the lateral distance std.
    pub dist_lat_rms: u8,
    /// Index of the longitudinal velocity std.
    pub vrel_long_rms: u8,
    /// Index of the lateral velocity std.
    pub vrel_lat_rms: u8,
    /// Index of the longitudinal acceleration std.
    pub arel_long_rms: u8,
    /// Index of the lateral acceleration std.
    pub arel_lat_rms: u8,
    /// Index of the orientation std.
    pub orientation_rms: u8,
    /// Probability of existence 0..=7 ([`PROB_OF_EXIST`]).
    pub prob_of_exist: u8,
    /// Measurement state 0..=7: deleted, new, measured, predicted, deleted for merge, new from
    /// merge.
    pub meas_state: u8,
}

/// 0x60D Obj_3_Extended, physical values.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ObjectExtended {
    /// Track id.
    pub id: u8,
    /// Relative longitudinal acceleration, m/s^2 (-10 ..= 10.47, step 0.01).
    pub arel_long_mps2: f64,
    /// Relative lateral acceleration, m/s^2 (-2.5 ..= 2.61, step 0.01).
    pub arel_lat_mps2: f64,
    /// Class 0..=7: point, car, truck, pedestrian, motorcycle, bicycle, wide, reserved.
    pub class: u8,
    /// Orientation, deg (-180 ..= 229.2, step 0.4).
    pub orientation_deg: f64,
    /// Length, m (0 ..= 51, step 0.2).
    pub length_m: f64,
    /// Width, m (0 ..= 51, step 0.2).
    pub width_m: f64,
}

/// 0x201 RadarState (the fields an object-list consumer needs, and the error bits).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct RadarState {
    /// NVM write status.
    pub nvm_write_status: bool,
    /// NVM read status.
    pub nvm_read_status: bool,
    /// Configured maximum distance, m.
    pub max_distance_m: u16,
    /// Persistent error.
    pub persistent_error: bool,
    /// Interference.
    pub interference: bool,
    /// Temperature error.
    pub temperature_error: bool,
    /// Temporary error.
    pub temporary_error: bool,
    /// Voltage error.
    pub voltage_error: bool,
    /// Tx power 0..=3 (0, -3, -6, -9 dB).
    pub radar_power_cfg: u8,
    /// Sort index: 0 none, 1 range, 2 RCS.
    pub sort_index: u8,
    /// Sensor id 0..=7.
    pub sensor_id: u8,
    /// Motion input state 0..=3.
    pub motion_rx_state: u8,
    /// 0x60D is sent.
    pub send_ext_info: bool,
    /// 0x60C is sent.
    pub send_quality: bool,
    /// 0 none, 1 objects, 2 clusters.
    pub output_type: u8,
    /// Relay control message enabled.
    pub ctrl_relay: bool,
    /// RCS threshold 0 standard, 1 high sensitivity.
    pub rcs_threshold: u8,
}

/// One decoded frame of the object-list protocol.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Ars408Message {
    /// 0x60A.
    Status(ObjectListStatus),
    /// 0x60B.
    General(ObjectGeneral),
    /// 0x60C.
    Quality(ObjectQuality),
    /// 0x60D.
    Extended(ObjectExtended),
    /// 0x201.
    RadarState(RadarState),
}

fn expect_dlc(f: &CanFrame, n: usize) -> Result<&[u8], DecodeError> {
    let p = f.payload();
    if p.len() == n {
        Ok(p)
    } else {
        Err(DecodeError::BadDlc {
            can_id: f.id,
            dlc: p.len(),
            expected: n,
        })
    }
}

/// The sensor id (0..=7) and base id of a frame id, for the ids of this protocol.
#[must_use]
pub fn split_id(id: u32) -> Option<(u8, u32)> {
    let base_ok = |b: u32| matches!(b, ID_STATUS | ID_GENERAL | ID_QUALITY | ID_EXTENDED);
    if (0x201..=0x271).contains(&id) && (id - 0x201).is_multiple_of(0x10) {
        let s = u8::try_from((id - 0x201) / 0x10).ok()?;
        return Some((s, ID_RADAR_STATE));
    }
    if (0x60A..=0x67D).contains(&id) {
        let s = (id - 0x600) / 0x10;
        let base = id - 0x10 * s;
        if base_ok(base) {
            return Some((u8::try_from(s).ok()?, base));
        }
    }
    None
}

fn phys(raw: u32, factor: f64, offset: f64) -> f64 {
    f64::from(raw) * factor + offset
}

/// Decodes one frame (any sensor id; see [`split_id`]).
///
/// # Errors
/// [`DecodeError::UnknownMethod`] for an id outside the protocol (or an extended id),
/// [`DecodeError::BadDlc`] for a wrong data length.
pub fn decode_frame(f: &CanFrame) -> Result<Ars408Message, DecodeError> {
    let unknown = || DecodeError::UnknownMethod {
        format: "ARS408 CAN",
        service_id: 0,
        method_id: f.id,
    };
    if f.extended {
        return Err(unknown());
    }
    let (_, base) = split_id(f.id).ok_or_else(unknown)?;
    let b = |p: &[u8], i: usize| u32::from(p[i]);
    Ok(match base {
        ID_STATUS => {
            let p = expect_dlc(f, 4)?;
            Ars408Message::Status(ObjectListStatus {
                num_objects: p[0],
                meas_counter: u16::from_be_bytes([p[1], p[2]]),
                interface_version: p[3] >> 4,
            })
        }
        ID_GENERAL => {
            let p = expect_dlc(f, 8)?;
            Ars408Message::General(ObjectGeneral {
                id: p[0],
                dist_long_m: phys((b(p, 1) << 5) | (b(p, 2) >> 3), 0.2, -500.0),
                dist_lat_m: phys(((b(p, 2) & 0x07) << 8) | b(p, 3), 0.2, -204.6),
                vrel_long_mps: phys((b(p, 4) << 2) | (b(p, 5) >> 6), 0.25, -128.0),
                vrel_lat_mps: phys(((b(p, 5) & 0x3F) << 3) | (b(p, 6) >> 5), 0.25, -64.0),
                dyn_prop: p[6] & 0x07,
                rcs_dbm2: phys(b(p, 7), 0.5, -64.0),
            })
        }
        ID_QUALITY => {
            let p = expect_dlc(f, 7)?;
            Ars408Message::Quality(ObjectQuality {
                id: p[0],
                dist_long_rms: p[1] >> 3,
                dist_lat_rms: ((p[1] & 7) << 2) | (p[2] >> 6),
                vrel_long_rms: (p[2] >> 1) & 0x1F,
                vrel_lat_rms: ((p[2] & 1) << 4) | (p[3] >> 4),
                arel_long_rms: ((p[3] & 0x0F) << 1) | (p[4] >> 7),
                arel_lat_rms: (p[4] >> 2) & 0x1F,
                orientation_rms: ((p[4] & 3) << 3) | (p[5] >> 5),
                prob_of_exist: p[6] >> 5,
                meas_state: (p[6] >> 2) & 7,
            })
        }
        ID_EXTENDED => {
            let p = expect_dlc(f, 8)?;
            Ars408Message::Extended(ObjectExtended {
                id: p[0],
                arel_long_mps2: phys((b(p, 1) << 3) | (b(p, 2) >> 5), 0.01, -10.0),
                arel_lat_mps2: phys(((b(p, 2) & 0x1F) << 4) | (b(p, 3) >> 4), 0.01, -2.5),
                class: p[3] & 7,
                orientation_deg: phys((b(p, 4) << 2) | (b(p, 5) >> 6), 0.4, -180.0),
                length_m: phys(b(p, 6), 0.2, 0.0),
                width_m: phys(b(p, 7), 0.2, 0.0),
            })
        }
        _ => {
            let p = expect_dlc(f, 8)?;
            let bit = |byte: usize, bit: u8| (p[byte] >> bit) & 1 == 1;
            Ars408Message::RadarState(RadarState {
                nvm_write_status: bit(0, 7),
                nvm_read_status: bit(0, 6),
                max_distance_m: ((u16::from(p[1]) << 2) | (u16::from(p[2]) >> 6)) * 2,
                persistent_error: bit(2, 5),
                interference: bit(2, 4),
                temperature_error: bit(2, 3),
                temporary_error: bit(2, 2),
                voltage_error: bit(2, 1),
                radar_power_cfg: ((p[3] & 3) << 1) | (p[4] >> 7),
                sort_index: (p[4] >> 4) & 7,
                sensor_id: p[4] & 7,
                motion_rx_state: p[5] >> 6,
                send_ext_info: bit(5, 5),
                send_quality: bit(5, 4),
                output_type: (p[5] >> 2) & 3,
                ctrl_relay: bit(5, 1),
                rcs_threshold: (p[7] >> 2) & 7,
            })
        }
    })
}

fn raw(
    field: &'static str,
    index: Option<usize>,
    v: f64,
    factor: f64,
    offset: f64,
    max_raw: u32,
) -> Result<u32, EncodeError> {
    let r = ((v - offset) / factor).round();
    if r.is_finite() && r >= 0.0 && r <= f64::from(max_raw) {
        // in 0..=max_raw, checked above
        Ok(r as u32)
    } else {
        Err(EncodeError::OutOfRange {
            field,
            index,
            value: v,
            min: offset,
            max: f64::from(max_raw) * factor + offset,
        })
    }
}

fn small(field: &'static str, v: u8, max: u8) -> Result<u8, EncodeError> {
    if v <= max {
        Ok(v)
    } else {
        Err(EncodeError::OutOfRange {
            field,
            index: None,
            value: f64::from(v),
            min: 0.0,
            max: f64::from(max),
        })
    }
}

fn bytes_of(words: &[u32]) -> Vec<u8> {
    words.iter().map(|&w| (w & 0xFF) as u8).collect()
}

/// Encodes one message as the frame of sensor `sensor_id` (0..=7).
///
/// # Errors
/// [`EncodeError::OutOfRange`] for a value outside its signal's range or a sensor id above 7.
pub fn encode_frame(msg: &Ars408Message, sensor_id: u8) -> Result<CanFrame, EncodeError> {
    let s = u32::from(small("sensor_id", sensor_id, 7)?);
    let (base, data): (u32, Vec<u8>) = match msg {
        Ars408Message::Status(m) => {
            let c = m.meas_counter.to_be_bytes();
            let v = small("interface_version", m.interface_version, 15)?;
            (ID_STATUS, vec![m.num_objects, c[0], c[1], v << 4])
        }
        Ars408Message::General(m) => {
            let ix = Some(usize::from(m.id));
            let dl = raw("dist_long", ix, m.dist_long_m, 0.2, -500.0, 0x1FFF)?;
            let dt = raw("dist_lat", ix, m.dist_lat_m, 0.2, -204.6, 0x7FF)?;
            let vl = raw("vrel_long", ix, m.vrel_long_mps, 0.25, -128.0, 0x3FF)?;
            let vt = raw("vrel_lat", ix, m.vrel_lat_mps, 0.25, -64.0, 0x1FF)?;
            let dp = u32::from(small("dyn_prop", m.dyn_prop, 7)?);
            let rcs = raw("rcs", ix, m.rcs_dbm2, 0.5, -64.0, 0xFF)?;
            (
                ID_GENERAL,
                bytes_of(&[
                    u32::from(m.id),
                    dl >> 5,
                    ((dl & 0x1F) << 3) | (dt >> 8),
                    dt,
                    vl >> 2,
                    ((vl & 3) << 6) | (vt >> 3),
                    ((vt & 7) << 5) | dp,
                    rcs,
                ]),
            )
        }
        Ars408Message::Quality(m) => {
            let q = |name, v| small(name, v, 31).map(u32::from);
            let dl = q("dist_long_rms", m.dist_long_rms)?;
            let dt = q("dist_lat_rms", m.dist_lat_rms)?;
            let vl = q("vrel_long_rms", m.vrel_long_rms)?;
            let vt = q("vrel_lat_rms", m.vrel_lat_rms)?;
            let al = q("arel_long_rms", m.arel_long_rms)?;
            let at = q("arel_lat_rms", m.arel_lat_rms)?;
            let or = q("orientation_rms", m.orientation_rms)?;
            let pe = u32::from(small("prob_of_exist", m.prob_of_exist, 7)?);
            let ms = u32::from(small("meas_state", m.meas_state, 7)?);
            (
                ID_QUALITY,
                bytes_of(&[
                    u32::from(m.id),
                    (dl << 3) | (dt >> 2),
                    ((dt & 3) << 6) | (vl << 1) | (vt >> 4),
                    ((vt & 0x0F) << 4) | (al >> 1),
                    ((al & 1) << 7) | (at << 2) | (or >> 3),
                    (or & 7) << 5,
                    (pe << 5) | (ms << 2),
                ]),
            )
        }
        Ars408Message::Extended(m) => {
            let ix = Some(usize::from(m.id));
            let al = raw("arel_long", ix, m.arel_long_mps2, 0.01, -10.0, 0x7FF)?;
            let at = raw("arel_lat", ix, m.arel_lat_mps2, 0.01, -2.5, 0x1FF)?;
            let cl = u32::from(small("class", m.class, 7)?);
            let or = raw("orientation", ix, m.orientation_deg, 0.4, -180.0, 0x3FF)?;
            let len = raw("length", ix, m.length_m, 0.2, 0.0, 0xFF)?;
            let wid = raw("width", ix, m.width_m, 0.2, 0.0, 0xFF)?;
            (
                ID_EXTENDED,
                bytes_of(&[
                    u32::from(m.id),
                    al >> 3,
                    ((al & 7) << 5) | (at >> 4),
                    ((at & 0x0F) << 4) | cl,
                    or >> 2,
                    (or & 3) << 6,
                    len,
                    wid,
                ]),
            )
        }
        Ars408Message::RadarState(m) => {
            let md = u32::from(m.max_distance_m / 2);
            if md > 0x3FF || !m.max_distance_m.is_multiple_of(2) {
                return Err(EncodeError::OutOfRange {
                    field: "max_distance",
                    index: None,
                    value: f64::from(m.max_distance_m),
                    min: 0.0,
                    max: 2046.0,
                });
            }
            let b = u32::from;
            let pw = u32::from(small("radar_power_cfg", m.radar_power_cfg, 7)?);
            (
                ID_RADAR_STATE,
                bytes_of(&[
                    (b(m.nvm_write_status) << 7) | (b(m.nvm_read_status) << 6),
                    md >> 2,
                    ((md & 3) << 6)
                        | (b(m.persistent_error) << 5)
                        | (b(m.interference) << 4)
                        | (b(m.temperature_error) << 3)
                        | (b(m.temporary_error) << 2)
                        | (b(m.voltage_error) << 1),
                    pw >> 1,
                    ((pw & 1) << 7)
                        | (u32::from(small("sort_index", m.sort_index, 7)?) << 4)
                        | u32::from(small("sensor_id", m.sensor_id, 7)?),
                    (u32::from(small("motion_rx_state", m.motion_rx_state, 3)?) << 6)
                        | (b(m.send_ext_info) << 5)
                        | (b(m.send_quality) << 4)
                        | (u32::from(small("output_type", m.output_type, 3)?) << 2)
                        | (b(m.ctrl_relay) << 1),
                    0,
                    u32::from(small("rcs_threshold", m.rcs_threshold, 7)?) << 2,
                ]),
            )
        }
    };
    CanFrame::new(base + 0x10 * s, &data)
}

/// One object of a cycle: the general record and whatever quality / extended record matched.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Ars408Object {
    /// 0x60B.
    pub general: ObjectGeneral,
    /// 0x60C, when sent.
    pub quality: Option<ObjectQuality>,
    /// 0x60D, when sent.
    pub extended: Option<ObjectExtended>,
}

fn rms(table: &[f64; 31], ix: u8) -> Option<f64> {
    table.get(usize::from(ix)).copied()
}

/// The smallest table index whose value is at least `sigma` (the table values are upper
/// bounds); 30 beyond the table.
fn rms_index(table: &[f64; 31], sigma: f64) -> u8 {
    let i = table.partition_point(|&v| v < sigma - 1e-12).min(30);
    u8::try_from(i).unwrap_or(30)
}

impl Ars408Object {
    /// As a [`RadarObject`] (see the module docs for the mapping).
    #[must_use]
    pub fn to_radar_object(&self, t: Timestamp, sensor: SensorId) -> RadarObject {
        let g = &self.general;
        let q = self.quality.as_ref();
        let pair = |a: Option<f64>, b: Option<f64>| match (a, b) {
            (Some(a), Some(b)) => [[a * a, 0.0], [0.0, b * b]],
            _ => [[0.0; 2]; 2],
        };
        let position_cov = q.map_or([[0.0; 2]; 2], |q| {
            pair(
                rms(&RMS_LINEAR, q.dist_long_rms),
                rms(&RMS_LINEAR, q.dist_lat_rms),
            )
        });
        let velocity_cov = q.map_or([[0.0; 2]; 2], |q| {
            pair(
                rms(&RMS_LINEAR, q.vrel_long_rms),
                rms(&RMS_LINEAR, q.vrel_lat_rms),
            )
        });
        let e = self.extended.as_ref();
        let positive = |v: f64| (v > 0.0).then_some(v);
        RadarObject {
            t,
            sensor,
            object_id: u32::from(g.id),
            position_m: [g.dist_long_m, g.dist_lat_m],
            position_cov,
            velocity_mps: [g.vrel_long_mps, g.vrel_lat_mps],
            velocity_cov,
            acceleration_mps2: e.map(|e| [e.arel_long_mps2, e.arel_lat_mps2]),
            heading_rad: e.map(|e| e.orientation_deg.to_radians()),
            length_m: e.and_then(|e| positive(e.length_m)),
            width_m: e.and_then(|e| positive(e.width_m)),
            height_m: None,
            reference_point: ReferencePoint::Centre,
            class: e.map_or(ObjectClass::Unknown, |e| match e.class {
                1 => ObjectClass::Car,
                2 => ObjectClass::Truck,
                4 => ObjectClass::Motorcycle,
                _ => ObjectClass::Unknown,
            }),
            existence_probability: q
                .and_then(|q| PROB_OF_EXIST.get(usize::from(q.prob_of_exist)).copied()),
        }
    }

    /// The records a radar would send for `o` (the simulator's path). Standard deviations
    /// become the smallest table class that covers them (zero variances become index 31,
    /// invalid, so they decode as "not sent"); the heading is `o.heading_rad`, else the velocity
    /// direction, else 0; class car 1, truck and bus 2, motorcycle 4, unknown 0 (point); the
    /// existence the smallest table entry at least `o.existence_probability` (default 100 %);
    /// measurement state 2 (measured); dynamic property 0 (moving) above 0.1 m/s, else 1.
    ///
    /// # Errors
    /// [`EncodeError::OutOfRange`] for an object id above 255 or a value outside a signal's
    /// range.
    pub fn from_radar_object(o: &RadarObject) -> Result<Self, EncodeError> {
        let id = u8::try_from(o.object_id).map_err(|_| EncodeError::OutOfRange {
            field: "object_id",
            index: None,
            value: f64::from(o.object_id),
            min: 0.0,
            max: 255.0,
        })?;
        let speed = o.velocity_mps[0].hypot(o.velocity_mps[1]);
        let sig = |var: f64| {
            if var > 0.0 {
                rms_index(&RMS_LINEAR, var.sqrt())
            } else {
                31
            }
        };
        let heading = o.heading_rad.unwrap_or_else(|| {
            if speed > 0.0 {
                o.velocity_mps[1].atan2(o.velocity_mps[0])
            } else {
                0.0
            }
        });
        let mut orientation_deg = heading.to_degrees();
        if orientation_deg.is_finite() {
            orientation_deg = (orientation_deg + 180.0).rem_euclid(360.0) - 180.0;
        }
        let p = o.existence_probability.unwrap_or(1.0);
        let prob = PROB_OF_EXIST.partition_point(|&v| v < p - 1e-12).min(7);
        let acc = o.acceleration_mps2.unwrap_or([0.0, 0.0]);
        let obj = Self {
            general: ObjectGeneral {
                id,
                dist_long_m: o.position_m[0],
                dist_lat_m: o.position_m[1],
                vrel_long_mps: o.velocity_mps[0],
                vrel_lat_mps: o.velocity_mps[1],
                dyn_prop: u8::from(speed <= 0.1),
                rcs_dbm2: 10.0,
            },
            quality: Some(ObjectQuality {
                id,
                dist_long_rms: sig(o.position_cov[0][0]),
                dist_lat_rms: sig(o.position_cov[1][1]),
                vrel_long_rms: sig(o.velocity_cov[0][0]),
                vrel_lat_rms: sig(o.velocity_cov[1][1]),
                arel_long_rms: 31,
                arel_lat_rms: 31,
                orientation_rms: 31,
                prob_of_exist: u8::try_from(prob).unwrap_or(7),
                meas_state: 2,
            }),
            extended: Some(ObjectExtended {
                id,
                arel_long_mps2: acc[0].clamp(-10.0, 10.47),
                arel_lat_mps2: acc[1].clamp(-2.5, 2.61),
                class: match o.class {
                    ObjectClass::Car => 1,
                    ObjectClass::Bus | ObjectClass::Truck => 2,
                    ObjectClass::Motorcycle => 4,
                    ObjectClass::Unknown => 0,
                },
                orientation_deg,
                length_m: o.length_m.unwrap_or(0.0).clamp(0.0, 51.0),
                width_m: o.width_m.unwrap_or(0.0).clamp(0.0, 51.0),
            }),
        };
        // Fail early for values the frames cannot carry.
        encode_frame(&Ars408Message::General(obj.general), 0)?;
        if let Some(e) = obj.extended {
            encode_frame(&Ars408Message::Extended(e), 0)?;
        }
        Ok(obj)
    }
}

/// One object-list cycle.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Ars408Cycle {
    /// Receipt time of the 0x60A.
    pub t: Timestamp,
    /// The list header.
    pub status: ObjectListStatus,
    /// The objects in 0x60B order.
    pub objects: Vec<Ars408Object>,
}

impl Ars408Cycle {
    /// The cycle as a [`RadarFrame`].
    #[must_use]
    pub fn to_radar_frame(&self, sensor: SensorId) -> RadarFrame {
        RadarFrame {
            t: self.t,
            sensor,
            objects: self
                .objects
                .iter()
                .map(|o| o.to_radar_object(self.t, sensor))
                .collect(),
        }
    }

    /// A cycle for `objects` (see [`Ars408Object::from_radar_object`]).
    ///
    /// # Errors
    /// [`EncodeError::TooMany`] beyond 255 objects, and those of
    /// [`Ars408Object::from_radar_object`].
    pub fn from_radar_objects(
        t: Timestamp,
        meas_counter: u16,
        objects: &[RadarObject],
    ) -> Result<Self, EncodeError> {
        let num_objects = u8::try_from(objects.len()).map_err(|_| EncodeError::TooMany {
            what: "ARS408 object list",
            count: objects.len(),
            max: 255,
        })?;
        Ok(Self {
            t,
            status: ObjectListStatus {
                num_objects,
                meas_counter,
                interface_version: 1,
            },
            objects: objects
                .iter()
                .map(Ars408Object::from_radar_object)
                .collect::<Result<_, _>>()?,
        })
    }
}

/// Encodes a cycle as the radar sends it: 0x60A, every 0x60B, every 0x60C, every 0x60D (the
/// last two for the objects that have them). `status.num_objects` is set from the object count.
///
/// # Errors
/// [`EncodeError::TooMany`] beyond 255 objects, and those of [`encode_frame`].
pub fn encode_cycle(cycle: &Ars408Cycle, sensor_id: u8) -> Result<Vec<CanFrame>, EncodeError> {
    let mut status = cycle.status;
    status.num_objects = u8::try_from(cycle.objects.len()).map_err(|_| EncodeError::TooMany {
        what: "ARS408 object list",
        count: cycle.objects.len(),
        max: 255,
    })?;
    let mut frames = Vec::with_capacity(1 + 3 * cycle.objects.len());
    frames.push(encode_frame(&Ars408Message::Status(status), sensor_id)?);
    for o in &cycle.objects {
        frames.push(encode_frame(&Ars408Message::General(o.general), sensor_id)?);
    }
    for q in cycle.objects.iter().filter_map(|o| o.quality) {
        frames.push(encode_frame(&Ars408Message::Quality(q), sensor_id)?);
    }
    for e in cycle.objects.iter().filter_map(|o| o.extended) {
        frames.push(encode_frame(&Ars408Message::Extended(e), sensor_id)?);
    }
    Ok(frames)
}

#[derive(Debug, Clone)]
struct Pending {
    t: Timestamp,
    status: ObjectListStatus,
    general: Vec<ObjectGeneral>,
    quality: BTreeMap<u8, ObjectQuality>,
    extended: BTreeMap<u8, ObjectExtended>,
}

/// Assembles one [`Ars408Cycle`] per object-list cycle from the frame sequence of one sensor id
/// (see the module docs for when a cycle is complete).
#[derive(Debug, Clone)]
pub struct Ars408Assembler {
    sensor_id: u8,
    expect_quality: bool,
    expect_extended: bool,
    pending: Option<Pending>,
    orphans: u64,
}

impl Ars408Assembler {
    /// An assembler for the radar with CAN sensor id `sensor_id` (0..=7; frames of other ids
    /// are ignored).
    #[must_use]
    pub fn new(sensor_id: u8) -> Self {
        Self {
            sensor_id,
            expect_quality: true,
            expect_extended: true,
            pending: None,
            orphans: 0,
        }
    }

    /// Object records that arrived outside a cycle (before any 0x60A) or beyond its count,
    /// and were dropped.
    #[must_use]
    pub fn orphans(&self) -> u64 {
        self.orphans
    }

    fn complete(&self, p: &Pending) -> bool {
        let n = usize::from(p.status.num_objects);
        p.general.len() >= n
            && (!self.expect_quality || p.quality.len() >= n)
            && (!self.expect_extended || p.extended.len() >= n)
    }

    fn finish(p: Pending) -> Ars408Cycle {
        let mut quality = p.quality;
        let mut extended = p.extended;
        Ars408Cycle {
            t: p.t,
            status: p.status,
            objects: p
                .general
                .into_iter()
                .map(|g| Ars408Object {
                    general: g,
                    quality: quality.remove(&g.id),
                    extended: extended.remove(&g.id),
                })
                .collect(),
        }
    }

    /// Feeds one frame received at `received`; returns the cycles it completes (none, one, or
    /// two when a 0x60A closes an incomplete cycle and opens an empty one).
    ///
    /// # Errors
    /// [`DecodeError::BadDlc`] for a frame of this protocol with a wrong length. Frames of
    /// other ids or sensor ids are ignored (`Ok` with no cycle).
    pub fn push(
        &mut self,
        frame: &CanFrame,
        received: Timestamp,
    ) -> Result<Vec<Ars408Cycle>, DecodeError> {
        let mut out = Vec::new();
        match split_id(frame.id) {
            Some((s, _)) if s == self.sensor_id && !frame.extended => {}
            _ => return Ok(out),
        }
        let msg = decode_frame(frame)?;
        match msg {
            Ars408Message::RadarState(s) => {
                self.expect_quality = s.send_quality;
                self.expect_extended = s.send_ext_info;
            }
            Ars408Message::Status(status) => {
                if let Some(p) = self.pending.take() {
                    tracing::debug!(
                        expected = p.status.num_objects,
                        got = p.general.len(),
                        "ARS408 cycle closed by the next 0x60A"
                    );
                    out.push(Self::finish(p));
                }
                self.pending = Some(Pending {
                    t: received,
                    status,
                    general: Vec::with_capacity(usize::from(status.num_objects)),
                    quality: BTreeMap::new(),
                    extended: BTreeMap::new(),
                });
            }
            Ars408Message::General(g) => match self.pending.as_mut() {
                Some(p) if p.general.len() < usize::from(p.status.num_objects) => {
                    p.general.push(g);
                }
                _ => self.orphans += 1,
            },
            Ars408Message::Quality(q) => match self.pending.as_mut() {
                Some(p) if p.quality.len() < usize::from(p.status.num_objects) => {
                    p.quality.insert(q.id, q);
                }
                _ => self.orphans += 1,
            },
            Ars408Message::Extended(e) => match self.pending.as_mut() {
                Some(p) if p.extended.len() < usize::from(p.status.num_objects) => {
                    p.extended.insert(e.id, e);
                }
                _ => self.orphans += 1,
            },
        }
        if let Some(p) = self.pending.as_ref()
            && self.complete(p)
            && let Some(p) = self.pending.take()
        {
            out.push(Self::finish(p));
        }
        Ok(out)
    }
}

/// Cannelloni protocol version read and written.
pub const CANNELLONI_VERSION: u8 = 2;
const CAN_EFF_FLAG: u32 = 0x8000_0000;
const CAN_RTR_FLAG: u32 = 0x4000_0000;
const CAN_ERR_FLAG: u32 = 0x2000_0000;

/// The classical data frames of a cannelloni datagram (FD, remote and error frames are stepped
/// over) and its sequence number.
///
/// # Errors
/// [`DecodeError::UnsupportedVersion`] for a version other than 2,
/// [`DecodeError::UnknownMethod`] for an op code other than DATA (0), [`DecodeError::Truncated`]
/// when the frames run past the datagram, [`DecodeError::BadDlc`] for a classical frame longer
/// than 8 bytes or an FD frame longer than 64, [`DecodeError::WrongLength`] for trailing bytes.
pub fn decode_cannelloni(datagram: &[u8]) -> Result<(u8, Vec<CanFrame>), DecodeError> {
    let mut r = Reader::at(datagram, 0, "cannelloni header");
    let version = r.u8()?;
    let op = r.u8()?;
    let seq = r.u8()?;
    let count = r.u16()?;
    if version != CANNELLONI_VERSION {
        return Err(DecodeError::UnsupportedVersion {
            format: "cannelloni",
            version: u32::from(version),
        });
    }
    if op != 0 {
        return Err(DecodeError::UnknownMethod {
            format: "cannelloni",
            service_id: 0,
            method_id: u32::from(op),
        });
    }
    let mut frames = Vec::with_capacity(usize::from(count).min(datagram.len() / 5));
    let mut r = Reader::at(datagram, 5, "cannelloni CAN frame");
    for _ in 0..count {
        let raw_id = r.u32()?;
        let len_byte = r.u8()?;
        let fd = len_byte & 0x80 != 0;
        let len = usize::from(len_byte & 0x7F);
        if fd {
            let _flags = r.u8()?;
        }
        let max = if fd { 64 } else { 8 };
        if len > max {
            return Err(DecodeError::BadDlc {
                can_id: raw_id & 0x1FFF_FFFF,
                dlc: len,
                expected: max,
            });
        }
        let rtr = raw_id & CAN_RTR_FLAG != 0;
        let data = if rtr { &[][..] } else { r.take(len)? };
        if fd || rtr || raw_id & CAN_ERR_FLAG != 0 {
            continue;
        }
        let extended = raw_id & CAN_EFF_FLAG != 0;
        let mut d = [0u8; 8];
        d[..data.len()].copy_from_slice(data);
        frames.push(CanFrame {
            id: raw_id & if extended { 0x1FFF_FFFF } else { 0x7FF },
            extended,
            len: u8::try_from(len).unwrap_or(8),
            data: d,
        });
    }
    let end = 5 + frames_bytes(&r);
    if end != datagram.len() {
        return Err(DecodeError::WrongLength {
            format: "cannelloni",
            expected: end.to_string(),
            actual: datagram.len(),
        });
    }
    Ok((seq, frames))
}

fn frames_bytes(r: &Reader<'_>) -> usize {
    r.offset() - 5
}

/// Encodes classical frames into one cannelloni datagram with sequence number `seq`.
///
/// # Errors
/// [`EncodeError::TooMany`] beyond 65535 frames.
pub fn encode_cannelloni(seq: u8, frames: &[CanFrame]) -> Result<Vec<u8>, EncodeError> {
    let count = u16::try_from(frames.len()).map_err(|_| EncodeError::TooMany {
        what: "cannelloni frames",
        count: frames.len(),
        max: usize::from(u16::MAX),
    })?;
    let mut out = Vec::with_capacity(5 + frames.len() * 13);
    out.put_u8(CANNELLONI_VERSION);
    out.put_u8(0);
    out.put_u8(seq);
    out.put_u16(count);
    for f in frames {
        let id = if f.extended {
            (f.id & 0x1FFF_FFFF) | CAN_EFF_FLAG
        } else {
            f.id & 0x7FF
        };
        out.put_u32(id);
        let p = f.payload();
        out.put_u8(u8::try_from(p.len()).unwrap_or(8));
        out.extend_from_slice(p);
    }
    Ok(out)
}
