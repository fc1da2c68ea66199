//! Radar wire formats for trajx-rs: decoders and encoders for the radars of a roadside site,
//! the mount pose that brings their objects into the Setup frame, and a UDP receiver.
//!
//! - [`ars548`]: Continental ARS548 RDI over UDP (object list 329, detection list 336, sensor
//!   status 380), byte for byte per `../shared/specs/ars548-udp.md`, verified against two real
//!   datagrams and the sheet's test vectors.
//! - [`ars408`]: Continental ARS408-21 CAN object list (0x60A-0x60D, 0x201), a cycle assembler,
//!   and CAN frames over UDP in cannelloni framing.
//! - [`generic`]: a small versioned, CRC-checked object-list datagram for radars whose vendor
//!   format we cannot decode (e.g. a smartmicro bridge), documented there with an example.
//! - [`RadarDecoder`]: one stateful entry point for all three ([`RadarFormat`]), datagrams in,
//!   [`trajx_core::RadarFrame`]s (one per cycle) out.
//! - [`mount`]: [`RadarMount`] and [`radar_measurement`], radar frame -> Setup frame with the
//!   reference point moved to the front centre.
//! - `udp` (feature `udp`): the tokio receiver, unicast and multicast, with counters and a
//!   bounded channel.
//! - `can` (feature `socketcan`): ARS408 cycles straight from a Linux SocketCAN interface, with
//!   the same counters and channel policy.
//!
//! Decoders are IO-free (`&[u8]` in, a typed result or a [`DecodeError`] out) and never panic on
//! any input (property-tested over random bytes); every encoder sits beside its decoder, and
//! `decode(encode(x)) == x` within the format's resolution (binary32 for ARS548 and generic,
//! the DBC signal steps for ARS408).
//!
//! ```
//! use trajx_core::{ObjectClass, RadarObject, ReferencePoint, SensorId, Timestamp};
//! use trajx_sensors::{RadarDecoder, RadarFormat, RadarMount, ars548, radar_measurement};
//!
//! let t = Timestamp::from_secs_f64(1_700_000_000.25);
//! let car = RadarObject {
//!     t,
//!     sensor: SensorId(1),
//!     object_id: 7,
//!     position_m: [42.0, -3.5],
//!     position_cov: [[0.04, 0.0], [0.0, 0.25]],
//!     velocity_mps: [-20.0, 0.0],
//!     velocity_cov: [[0.01, 0.0], [0.0, 0.04]],
//!     acceleration_mps2: None,
//!     heading_rad: None,
//!     length_m: Some(4.5),
//!     width_m: Some(1.8),
//!     height_m: None,
//!     reference_point: ReferencePoint::FrontCentre,
//!     class: ObjectClass::Car,
//!     existence_probability: None,
//! };
//! // The simulator's path: a full 9401-byte ARS548 object-list datagram ...
//! let datagram = ars548::encode_radar_objects(t, &[car])?;
//! assert_eq!(datagram.len(), ars548::OBJECT_LIST_LEN);
//! // ... and the daemon's: back to RadarObjects in the radar's frame.
//! let list = ars548::decode_object_list(&datagram)?;
//! let objects = list.radar_objects(SensorId(1));
//! assert_eq!(objects[0].object_id, 7);
//! assert_eq!(objects[0].position_m, [42.0, -3.5]);
//!
//! // The daemon's entry point, whatever the radar: one RadarFrame per cycle.
//! let mut decoder = RadarDecoder::new(RadarFormat::Ars548, SensorId(1));
//! let frames = decoder.push(&datagram, Timestamp::from_secs_f64(1_700_000_000.3))?;
//! assert_eq!(frames[0].t, t); // the sensor's own time
//!
//! // Into Setup: a radar 2 m left of the Setup origin, boresight along Setup x.
//! let mount = RadarMount { y_m: 2.0, ..RadarMount::default() };
//! let m = radar_measurement(&frames[0].objects[0], &mount)?;
//! assert!((m.position_m[0] - 42.0).abs() < 1e-9 && (m.position_m[1] + 1.5).abs() < 1e-9);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod ars408;
pub mod ars548;
mod bytes;
#[cfg(feature = "socketcan")]
pub mod can;
mod decoder;
mod error;
pub mod generic;
pub mod mount;
#[cfg(feature = "udp")]
pub mod udp;

pub use decoder::{InvalidObjectPolicy, RadarDecoder, RadarFormat};
pub use error::{DecodeError, EncodeError};
pub use mount::{MeasurementConfig, MountError, RadarMount, radar_measurement};
