//! ARS408 object lists straight from a Linux SocketCAN interface (feature `socketcan`): a raw
//! CAN socket on `can0` / `vcan0` / ..., every classical data frame fed to an
//! [`Ars408Assembler`], each completed cycle handed to a bounded tokio channel.
//!
//! The socket is the `socketcan` crate's (MIT; its `unsafe` stays inside it, so this crate keeps
//! no `unsafe` of its own); it needs a kernel with `AF_CAN` (`can`, `can-raw` modules) and,
//! for tests without hardware, `vcan` (`ip link add dev vcan0 type vcan && ip link set up
//! vcan0`). Where no CAN interface is at hand, `cannelloni` forwards the bus over UDP to the
//! [`crate::udp`] receiver instead.
//!
//! Behaviour, as the UDP receiver's (same [`ReceiverStats`] counters): `received` counts CAN
//! frames read; `rejected` remote, error and extended-id frames (the ARS408 sends classical
//! 11-bit data frames); `malformed` frames of the sensor that fail to decode; `delivered` /
//! `dropped` cycles (the channel is bounded; when it is full the newest cycle is dropped, and the
//! read loop never blocks on a slow consumer). Frames are stamped at receipt (system clock,
//! UTC); the ARS408 sends no time of its own, so a cycle carries the receipt time of its 0x60A.
//!
//! ```no_run
//! # async fn demo() -> Result<(), trajx_sensors::can::SocketCanError> {
//! use trajx_core::SensorId;
//! use trajx_sensors::can::{SocketCanConfig, SocketCanReceiver};
//!
//! let rx = SocketCanReceiver::open(SocketCanConfig::new("can0", 0, SensorId(2)))?;
//! let (tx, mut cycles) = tokio::sync::mpsc::channel(64);
//! tokio::spawn(rx.run(tx, std::future::pending::<()>()));
//! while let Some(c) = cycles.recv().await {
//!     println!("{} objects at {}", c.frame.objects.len(), c.received);
//! }
//! # Ok(()) }
//! ```

use std::future::Future;
use std::sync::Arc;
use std::sync::atomic::Ordering;

use socketcan::EmbeddedFrame;
use trajx_core::{RadarFrame, RawRecord, SensorId, Timestamp};

use crate::ars408::{Ars408Assembler, CanFrame};
use crate::udp::{Deliver, Received, ReceiverStats, now};

/// Configuration of one SocketCAN radar reader.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SocketCanConfig {
    /// Interface name, e.g. `can0` or `vcan0`.
    pub interface: String,
    /// The radar's CAN sensor id, 0..=7 (its messages are at base + 0x10 * id).
    pub can_sensor_id: u8,
    /// The radar's id, stamped on every frame.
    pub sensor: SensorId,
}

impl SocketCanConfig {
    /// A reader of `interface` for the ARS408 with CAN sensor id `can_sensor_id`.
    #[must_use]
    pub fn new(interface: &str, can_sensor_id: u8, sensor: SensorId) -> Self {
        Self {
            interface: interface.to_owned(),
            can_sensor_id,
            sensor,
        }
    }
}

/// Why a SocketCAN reader could not start or had to stop.
#[derive(Debug, thiserror::Error)]
pub enum SocketCanError {
    /// The CAN sensor id is outside 0..=7.
    #[error("CAN sensor id {can_sensor_id} is outside 0..=7")]
    SensorId {
        /// The id given.
        can_sensor_id: u8,
    },
    /// Opening the socket failed (no such interface, or a kernel without `AF_CAN`).
    #[error("cannot open CAN interface {interface:?}: {source}")]
    Open {
        /// The interface name.
        interface: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// Reading from the socket failed (e.g. the interface went down).
    #[error("CAN interface {interface:?}: read failed: {source}")]
    Receive {
        /// The interface name.
        interface: String,
        /// The OS error.
        source: std::io::Error,
    },
}

/// One ARS408 cycle as received from the bus.
#[derive(Debug, Clone, PartialEq)]
pub struct CanReceivedFrame {
    /// The cycle, stamped with the receipt time of its 0x60A.
    pub frame: RadarFrame,
    /// When the frame completing it arrived (system clock, UTC).
    pub received: Timestamp,
}

impl Received for CanReceivedFrame {
    fn into_record(self) -> (RawRecord, Timestamp) {
        (RawRecord::Radar(self.frame), self.received)
    }
}

/// The classical data frame inside a SocketCAN frame; `None` for remote and error frames.
#[must_use]
pub fn from_socketcan(frame: &socketcan::CanFrame) -> Option<CanFrame> {
    let socketcan::CanFrame::Data(d) = frame else {
        return None;
    };
    let (id, extended) = match d.id() {
        socketcan::Id::Standard(s) => (u32::from(s.as_raw()), false),
        socketcan::Id::Extended(e) => (e.as_raw(), true),
    };
    let payload = d.data();
    let mut data = [0u8; 8];
    let n = payload.len().min(8);
    data[..n].copy_from_slice(&payload[..n]);
    Some(CanFrame {
        id,
        extended,
        len: u8::try_from(n).unwrap_or(8),
        data,
    })
}

/// An open SocketCAN reader, ready to [`SocketCanReceiver::run`].
#[derive(Debug)]
pub struct SocketCanReceiver {
    socket: socketcan::tokio::CanSocket,
    config: SocketCanConfig,
    stats: Arc<ReceiverStats>,
}

impl SocketCanReceiver {
    /// Opens a raw CAN socket on the configured interface. Must be called inside a tokio
    /// runtime (the socket registers with its reactor).
    ///
    /// # Errors
    /// [`SocketCanError::SensorId`] for a CAN sensor id above 7, [`SocketCanError::Open`] when
    /// the interface does not exist or the kernel has no CAN support.
    pub fn open(config: SocketCanConfig) -> Result<Self, SocketCanError> {
        if config.can_sensor_id > 7 {
            return Err(SocketCanError::SensorId {
                can_sensor_id: config.can_sensor_id,
            });
        }
        let socket = socketcan::tokio::CanSocket::open(&config.interface).map_err(|source| {
            SocketCanError::Open {
                interface: config.interface.clone(),
                source,
            }
        })?;
        tracing::info!(interface = %config.interface, sensor = %config.sensor, "SocketCAN radar open");
        Ok(Self {
            socket,
            config,
            stats: Arc::new(ReceiverStats::default()),
        })
    }

    /// The counters, readable while the reader runs.
    #[must_use]
    pub fn stats(&self) -> Arc<ReceiverStats> {
        Arc::clone(&self.stats)
    }

    /// Reads until `shutdown` completes or the consumer closes `tx`.
    ///
    /// # Errors
    /// [`SocketCanError::Receive`] when reading the socket fails.
    pub async fn run(
        self,
        mut tx: impl Deliver<CanReceivedFrame>,
        shutdown: impl Future,
    ) -> Result<(), SocketCanError> {
        let Self {
            socket,
            config,
            stats,
        } = self;
        let mut assembler = Ars408Assembler::new(config.can_sensor_id);
        tokio::pin!(shutdown);
        loop {
            let raw = tokio::select! {
                () = async { (&mut shutdown).await; } => break,
                r = socket.read_frame() => r.map_err(|source| SocketCanError::Receive {
                    interface: config.interface.clone(),
                    source,
                })?,
            };
            let received = now();
            stats.received.fetch_add(1, Ordering::Relaxed);
            let Some(frame) = from_socketcan(&raw).filter(|f| !f.extended) else {
                stats.rejected.fetch_add(1, Ordering::Relaxed);
                continue;
            };
            let cycles = match assembler.push(&frame, received) {
                Ok(c) => c,
                Err(e) => {
                    stats.malformed.fetch_add(1, Ordering::Relaxed);
                    tracing::debug!(interface = %config.interface, id = frame.id, error = %e, "malformed ARS408 frame");
                    continue;
                }
            };
            for cycle in cycles {
                let frame = cycle.to_radar_frame(config.sensor);
                stats.record_offset(received.nanos_since(frame.t));
                if !tx.deliver(CanReceivedFrame { frame, received }, &stats, config.sensor) {
                    return Ok(());
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use socketcan::{ExtendedId, StandardId};

    use super::*;

    #[test]
    fn data_frames_convert_and_others_do_not() {
        let id = StandardId::new(0x60B).unwrap();
        let f = socketcan::CanFrame::new(id, &[1, 2, 3, 4, 5, 6, 7, 8]).unwrap();
        let c = from_socketcan(&f).unwrap();
        assert_eq!(
            (c.id, c.extended, c.payload()),
            (0x60B, false, &[1u8, 2, 3, 4, 5, 6, 7, 8][..])
        );
        let short = socketcan::CanFrame::new(id, &[9, 8]).unwrap();
        let c = from_socketcan(&short).unwrap();
        assert_eq!((c.len, c.data), (2, [9, 8, 0, 0, 0, 0, 0, 0]));
        let ext = socketcan::CanFrame::new(ExtendedId::new(0x18FF_0001).unwrap(), &[0]).unwrap();
        assert_eq!(
            from_socketcan(&ext).map(|c| (c.id, c.extended)),
            Some((0x18FF_0001, true))
        );
        let remote = socketcan::CanFrame::new_remote(id, 8).unwrap();
        assert_eq!(from_socketcan(&remote), None);
    }

    /// Frames of the crate's own ARS408 encoder, passed through the SocketCAN frame type and
    /// back, assemble into the same cycle as the originals.
    #[test]
    fn an_encoded_cycle_survives_the_socketcan_frame_type() {
        let objects = [trajx_core::RadarObject {
            sensor: SensorId(2),
            t: Timestamp::from_nanos(5),
            object_id: 7,
            position_m: [42.0, -3.5],
            position_cov: [[0.01, 0.0], [0.0, 0.04]],
            velocity_mps: [-20.0, 0.25],
            velocity_cov: [[0.01, 0.0], [0.0, 0.01]],
            acceleration_mps2: None,
            heading_rad: Some(std::f64::consts::PI),
            length_m: Some(4.6),
            width_m: Some(1.8),
            height_m: None,
            class: trajx_core::ObjectClass::Car,
            existence_probability: Some(0.99),
            reference_point: trajx_core::ReferencePoint::Centre,
        }];
        let cycle =
            crate::ars408::Ars408Cycle::from_radar_objects(Timestamp::from_nanos(5), 3, &objects)
                .unwrap();
        let frames = crate::ars408::encode_cycle(&cycle, 1).unwrap();
        let mut direct = Ars408Assembler::new(1);
        let mut via = Ars408Assembler::new(1);
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for f in &frames {
            a.extend(direct.push(f, Timestamp::from_nanos(9)).unwrap());
            let sc = socketcan::CanFrame::new(
                StandardId::new(u16::try_from(f.id).unwrap()).unwrap(),
                f.payload(),
            )
            .unwrap();
            b.extend(
                via.push(&from_socketcan(&sc).unwrap(), Timestamp::from_nanos(9))
                    .unwrap(),
            );
        }
        assert_eq!(a.len(), 1);
        assert_eq!(a, b);
    }

    /// Opening fails with an error naming the interface, whether the kernel lacks `AF_CAN`
    /// (this build machine) or the interface does not exist; a bad sensor id is refused first.
    #[tokio::test]
    async fn open_errors_name_the_interface() {
        let e = SocketCanReceiver::open(SocketCanConfig::new("trajxnocan9", 0, SensorId(1)))
            .unwrap_err();
        assert!(matches!(e, SocketCanError::Open { .. }), "{e}");
        assert!(e.to_string().contains("\"trajxnocan9\""), "{e}");
        let e = SocketCanReceiver::open(SocketCanConfig::new("vcan0", 8, SensorId(1))).unwrap_err();
        assert!(
            matches!(e, SocketCanError::SensorId { can_sensor_id: 8 }),
            "{e}"
        );
    }
}
