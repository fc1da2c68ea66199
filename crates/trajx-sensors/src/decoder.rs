//! One entry point for every radar format: datagrams in, [`RadarFrame`]s (one per radar cycle)
//! out, with the per-format state (ARS408 cycle assembly, ARS548 sensor status) inside.

use serde::{Deserialize, Serialize};
use trajx_core::{RadarFrame, SensorId, Timestamp};

use crate::ars408::{self, Ars408Assembler};
use crate::ars548::{self, Ars548Message, Ars548Status};
use crate::{DecodeError, generic};

/// The wire format of a radar's datagrams.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum RadarFormat {
    /// Continental ARS548 RDI over UDP.
    Ars548,
    /// Continental ARS408-21 CAN frames tunnelled over UDP in cannelloni framing.
    Ars408Cannelloni {
        /// The radar's CAN sensor id (0..=7); frames of other ids are ignored.
        can_sensor_id: u8,
    },
    /// The crate's generic object-list datagram ([`crate::generic`]).
    Generic,
}

/// What to do with an object that fails its range checks (ARS548 only: the generic format and
/// the ARS408 signals cannot hold out-of-range values except by corruption, which the CRC or
/// the frame structure catches).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InvalidObjectPolicy {
    /// Reject the whole datagram (the default: nothing questionable reaches the tracker).
    #[default]
    RejectDatagram,
    /// Leave the object out, keep the rest of the cycle, count it
    /// ([`RadarDecoder::skipped_objects`]).
    SkipObject,
}

/// Stateful decoder of one radar's datagrams.
///
/// Time stamps: ARS548 cycles carry the sensor's time when its sync status is OK (1), else the
/// receipt time (a never-synchronised sensor counts from power-up); ARS408 cycles the receipt
/// time of their 0x60A (the protocol has no time); generic lists their own `t_ns`.
#[derive(Debug, Clone)]
pub struct RadarDecoder {
    format: RadarFormat,
    sensor: SensorId,
    assembler: Option<Ars408Assembler>,
    last_status: Option<Ars548Status>,
    last_sensor_time: Option<Timestamp>,
    policy: InvalidObjectPolicy,
    skipped_objects: u64,
}

impl RadarDecoder {
    /// A decoder for `format`, stamping frames with `sensor`.
    #[must_use]
    pub fn new(format: RadarFormat, sensor: SensorId) -> Self {
        let assembler = match format {
            RadarFormat::Ars408Cannelloni { can_sensor_id } => {
                Some(Ars408Assembler::new(can_sensor_id))
            }
            _ => None,
        };
        Self {
            format,
            sensor,
            assembler,
            last_status: None,
            last_sensor_time: None,
            policy: InvalidObjectPolicy::default(),
            skipped_objects: 0,
        }
    }

    /// The same decoder with `policy` for objects that fail their range checks.
    #[must_use]
    pub fn with_policy(mut self, policy: InvalidObjectPolicy) -> Self {
        self.policy = policy;
        self
    }

    /// Objects left out under [`InvalidObjectPolicy::SkipObject`] so far.
    #[must_use]
    pub fn skipped_objects(&self) -> u64 {
        self.skipped_objects
    }

    /// The format.
    #[must_use]
    pub fn format(&self) -> RadarFormat {
        self.format
    }

    /// The last ARS548 sensor status seen.
    #[must_use]
    pub fn last_status(&self) -> Option<&Ars548Status> {
        self.last_status.as_ref()
    }

    /// The sensor's own time stamp of the last datagram that carried one (ARS548 lists and
    /// status, generic lists), whether synchronised or not.
    #[must_use]
    pub fn last_sensor_time(&self) -> Option<Timestamp> {
        self.last_sensor_time
    }

    fn decode_ars548(&mut self, datagram: &[u8]) -> Result<Ars548Message, DecodeError> {
        let is_list = datagram.len() >= 4
            && u16::from_be_bytes([datagram[2], datagram[3]]) == ars548::METHOD_OBJECT_LIST;
        if self.policy == InvalidObjectPolicy::SkipObject && is_list {
            let (list, rejected) = ars548::decode_object_list_lenient(datagram)?;
            for e in &rejected {
                tracing::warn!(sensor = %self.sensor, error = %e, "ARS548 object left out");
            }
            self.skipped_objects += rejected.len() as u64;
            Ok(Ars548Message::ObjectList(list))
        } else {
            ars548::decode(datagram)
        }
    }

    /// Decodes one datagram received at `received`; returns the cycles it completes (ARS548
    /// detection lists and status messages complete none).
    ///
    /// # Errors
    /// The format decoder's [`DecodeError`]. A failed datagram leaves the decoder's state
    /// usable.
    pub fn push(
        &mut self,
        datagram: &[u8],
        received: Timestamp,
    ) -> Result<Vec<RadarFrame>, DecodeError> {
        match self.format {
            RadarFormat::Ars548 => match self.decode_ars548(datagram)? {
                Ars548Message::ObjectList(list) => {
                    let sensor_t = list.time.timestamp();
                    self.last_sensor_time = Some(sensor_t);
                    let mut frame = list.to_radar_frame(self.sensor);
                    if list.time.sync_status != 1 {
                        frame.t = received;
                        for o in &mut frame.objects {
                            o.t = received;
                        }
                    }
                    Ok(vec![frame])
                }
                Ars548Message::Status(s) => {
                    // The legacy 69-byte status carries no sensor time.
                    if let Some(ext) = &s.extension {
                        self.last_sensor_time = Some(ext.time.timestamp());
                    }
                    self.last_status = Some(s);
                    Ok(Vec::new())
                }
                Ars548Message::DetectionList(d) => {
                    self.last_sensor_time = Some(d.time.timestamp());
                    Ok(Vec::new())
                }
                Ars548Message::FilterStatus => Ok(Vec::new()),
            },
            RadarFormat::Ars408Cannelloni { can_sensor_id } => {
                let (_, frames) = ars408::decode_cannelloni(datagram)?;
                let asm = self
                    .assembler
                    .get_or_insert_with(|| Ars408Assembler::new(can_sensor_id));
                let mut out = Vec::new();
                for f in &frames {
                    for cycle in asm.push(f, received)? {
                        out.push(cycle.to_radar_frame(self.sensor));
                    }
                }
                Ok(out)
            }
            RadarFormat::Generic => {
                let list = generic::decode_with(datagram, self.sensor)?;
                self.last_sensor_time = Some(list.t);
                Ok(vec![list.to_radar_frame(self.sensor)])
            }
        }
    }
}
