//! Reading logs back: every record of a file, complete or cut short, and the raw measurements
//! in log-time order for replay.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

use mcap::records::{Record, op};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use serde::de::DeserializeOwned;
use trajx_core::{DetectionFrame, RadarFrame, Timestamp};

use crate::LogError;
use crate::records::{
    Diagnostics, LogAttachment, RawRecord, SITE_METADATA, SiteMetadata, TrackStates,
    TrajectoryRecord,
};
use crate::schemas::{MESSAGE_ENCODING, topics};

/// One message as logged.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LoggedMessage {
    /// Its channel's topic.
    pub topic: String,
    /// Its channel's schema name (empty without a schema).
    pub schema_name: String,
    /// Its channel's message encoding.
    pub encoding: String,
    /// Per-channel sequence number.
    pub sequence: u32,
    /// Log time (measurement time), nanoseconds since the epoch.
    pub log_time_ns: u64,
    /// Publish time (receipt time, or the log time), nanoseconds since the epoch.
    pub publish_time_ns: u64,
    /// The encoded message.
    pub data: Vec<u8>,
}

impl LoggedMessage {
    /// Decodes the JSON message into `T`.
    ///
    /// # Errors
    /// [`LogError::NotJson`] for another encoding, [`LogError::Decode`] when the JSON does not
    /// match `T`.
    pub fn decode<T: DeserializeOwned>(&self) -> Result<T, LogError> {
        if self.encoding != MESSAGE_ENCODING {
            return Err(LogError::NotJson {
                topic: self.topic.clone(),
                encoding: self.encoding.clone(),
            });
        }
        serde_json::from_slice(&self.data).map_err(|source| LogError::Decode {
            topic: self.topic.clone(),
            log_time_ns: self.log_time_ns,
            source,
        })
    }

    /// The log time as a timestamp (saturating past year 2262).
    #[must_use]
    pub fn log_time(&self) -> Timestamp {
        Timestamp::from_nanos(i64::try_from(self.log_time_ns).unwrap_or(i64::MAX))
    }
}

/// What was recovered from a file.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Recovery {
    /// The file.
    pub path: PathBuf,
    /// True when the file ended properly (data end, summary, footer and end magic) and was read
    /// without error; false for a file whose writer was killed or that is damaged.
    pub complete: bool,
    /// Size of the file, bytes.
    pub file_bytes: u64,
    /// Messages recovered.
    pub messages: u64,
    /// Payload bytes of the recovered messages.
    pub message_bytes: u64,
    /// Latest log time among the recovered messages.
    pub last_log_time: Option<Timestamp>,
    /// Why reading stopped early (the first error, typically a truncated chunk), if it did.
    pub stopped_by: Option<String>,
}

/// A log file read into memory: messages in file order, metadata, attachments, and what was
/// recovered.
///
/// Reading is linear and tolerant: it keeps every record up to the first one it cannot read
/// (for a killed writer, the chunk that was being written) and records why it stopped in
/// [`Recovery::stopped_by`]. Chunk CRCs are checked before a chunk's messages are used, so a
/// half-written chunk yields nothing rather than garbage. Memory is the size of the messages;
/// rotation ([`crate::LogConfig::max_file_bytes`]) bounds it per file.
#[derive(Debug, Clone, Default)]
pub struct LogReader {
    messages: Vec<LoggedMessage>,
    metadata: Vec<(String, BTreeMap<String, String>)>,
    attachments: Vec<LogAttachment>,
    schemas: BTreeMap<String, (String, Vec<u8>)>,
    recovery: Recovery,
    files: Vec<Recovery>,
}

struct ChannelInfo {
    topic: String,
    encoding: String,
    schema_id: u16,
}

fn ts(ns: u64) -> Timestamp {
    Timestamp::from_nanos(i64::try_from(ns).unwrap_or(i64::MAX))
}

impl LogReader {
    /// Reads `path`.
    ///
    /// # Errors
    /// [`LogError::Io`] when the file cannot be opened or read. A truncated or damaged file is
    /// not an error: see [`LogReader::recovery`].
    pub fn open(path: impl AsRef<Path>) -> Result<Self, LogError> {
        let path = path.as_ref();
        let mut file = File::open(path).map_err(|e| LogError::io(path, e))?;
        let file_bytes = file.metadata().map_err(|e| LogError::io(path, e))?.len();
        let mut reader = LinearReader::new_with_options(
            LinearReaderOptions::default()
                .with_prevalidate_chunk_crcs(true)
                .with_validate_chunk_crcs(true),
        );
        let mut out = Self {
            recovery: Recovery {
                path: path.to_path_buf(),
                file_bytes,
                ..Recovery::default()
            },
            ..Self::default()
        };
        let mut schemas: HashMap<u16, (String, String, Vec<u8>)> = HashMap::new();
        let mut channels: HashMap<u16, ChannelInfo> = HashMap::new();
        let mut past_data_end = false;
        let mut saw_footer = false;
        let mut stopped_by = None;
        while let Some(event) = reader.next_event() {
            let event = match event {
                Ok(ev) => ev,
                Err(e) => {
                    stopped_by = Some(e.to_string());
                    break;
                }
            };
            match event {
                LinearReadEvent::ReadRequest(need) => {
                    let n = loop {
                        match file.read(reader.insert(need)) {
                            Ok(n) => break n,
                            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                            Err(e) => return Err(LogError::io(path, e)),
                        }
                    };
                    reader.notify_read(n);
                }
                LinearReadEvent::Record { opcode, data } => {
                    if opcode == op::DATA_END {
                        past_data_end = true;
                        continue;
                    }
                    if opcode == op::FOOTER {
                        saw_footer = true;
                        continue;
                    }
                    if past_data_end {
                        continue;
                    }
                    let record = match mcap::parse_record(opcode, data) {
                        Ok(r) => r,
                        Err(e) => {
                            stopped_by = Some(e.to_string());
                            break;
                        }
                    };
                    match record {
                        Record::Schema { header, data } => {
                            schemas.insert(
                                header.id,
                                (header.name, header.encoding, data.into_owned()),
                            );
                        }
                        Record::Channel(c) => {
                            channels.insert(
                                c.id,
                                ChannelInfo {
                                    topic: c.topic,
                                    encoding: c.message_encoding,
                                    schema_id: c.schema_id,
                                },
                            );
                        }
                        Record::Message { header, data } => {
                            let Some(ch) = channels.get(&header.channel_id) else {
                                stopped_by = Some(format!(
                                    "message on unknown channel {}",
                                    header.channel_id
                                ));
                                break;
                            };
                            let schema = schemas.get(&ch.schema_id);
                            let schema_name = schema.map(|s| s.0.clone()).unwrap_or_default();
                            if let Some((name, _enc, text)) = schema {
                                out.schemas
                                    .entry(ch.topic.clone())
                                    .or_insert_with(|| (name.clone(), text.clone()));
                            }
                            out.recovery.messages += 1;
                            out.recovery.message_bytes += data.len() as u64;
                            let lt = ts(header.log_time);
                            out.recovery.last_log_time =
                                Some(out.recovery.last_log_time.map_or(lt, |l| l.max(lt)));
                            out.messages.push(LoggedMessage {
                                topic: ch.topic.clone(),
                                schema_name,
                                encoding: ch.encoding.clone(),
                                sequence: header.sequence,
                                log_time_ns: header.log_time,
                                publish_time_ns: header.publish_time,
                                data: data.into_owned(),
                            });
                        }
                        Record::Metadata(m) => out.metadata.push((m.name, m.metadata)),
                        Record::Attachment { header, data, .. } => {
                            out.attachments.push(LogAttachment {
                                name: header.name,
                                media_type: header.media_type,
                                created: ts(header.create_time),
                                data: data.into_owned(),
                            });
                        }
                        _ => {}
                    }
                }
            }
        }
        out.recovery.complete = stopped_by.is_none() && saw_footer;
        if stopped_by.is_none() && !saw_footer {
            stopped_by = Some("file ends before its footer".into());
        }
        out.recovery.stopped_by = stopped_by;
        out.files = vec![out.recovery.clone()];
        if !out.recovery.complete {
            tracing::warn!(
                path = %path.display(),
                messages = out.recovery.messages,
                reason = out.recovery.stopped_by.as_deref().unwrap_or(""),
                "log file is incomplete; recovered what it holds"
            );
        }
        Ok(out)
    }

    /// Reads the files of one recording (e.g. a writer's rotated files) as one log: messages
    /// concatenated in the order of `paths`, metadata of every file, attachments once per name
    /// (every file repeats them). [`LogReader::raw_measurements`] then orders across files.
    ///
    /// # Errors
    /// As [`LogReader::open`], for the first file that cannot be read.
    pub fn open_all<P: AsRef<Path>>(paths: &[P]) -> Result<Self, LogError> {
        let mut out = Self::default();
        for path in paths {
            let one = Self::open(path)?;
            out.messages.extend(one.messages);
            out.metadata.extend(one.metadata);
            for a in one.attachments {
                if !out.attachments.iter().any(|b| b.name == a.name) {
                    out.attachments.push(a);
                }
            }
            for (k, v) in one.schemas {
                out.schemas.entry(k).or_insert(v);
            }
            out.files.push(one.recovery);
        }
        let r = &mut out.recovery;
        r.path = out
            .files
            .first()
            .map(|f| f.path.clone())
            .unwrap_or_default();
        r.complete = out.files.iter().all(|f| f.complete);
        r.file_bytes = out.files.iter().map(|f| f.file_bytes).sum();
        r.messages = out.files.iter().map(|f| f.messages).sum();
        r.message_bytes = out.files.iter().map(|f| f.message_bytes).sum();
        r.last_log_time = out.files.iter().filter_map(|f| f.last_log_time).max();
        r.stopped_by = out.files.iter().find_map(|f| {
            f.stopped_by
                .as_ref()
                .map(|s| format!("{}: {s}", f.path.display()))
        });
        Ok(out)
    }

    /// Reads every file of `dir` whose name is a log file of a writer with `prefix`
    /// ([`crate::is_log_file`]), in name order (opening time, then sequence number).
    ///
    /// # Errors
    /// [`LogError::Io`] when the folder or a file cannot be read.
    pub fn open_recording(dir: impl AsRef<Path>, prefix: &str) -> Result<Self, LogError> {
        let dir = dir.as_ref();
        let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(|e| LogError::io(dir, e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| crate::is_log_file(p, prefix))
            .collect();
        paths.sort();
        Self::open_all(&paths)
    }

    /// What was recovered (summed over the files for [`LogReader::open_all`]: complete only if
    /// every file is).
    #[must_use]
    pub fn recovery(&self) -> &Recovery {
        &self.recovery
    }

    /// What was recovered from each file, in reading order.
    #[must_use]
    pub fn file_recoveries(&self) -> &[Recovery] {
        &self.files
    }

    /// Every message, in file order.
    #[must_use]
    pub fn messages(&self) -> &[LoggedMessage] {
        &self.messages
    }

    /// The messages of `topic`, in file order.
    pub fn topic<'a>(&'a self, topic: &'a str) -> impl Iterator<Item = &'a LoggedMessage> + 'a {
        self.messages.iter().filter(move |m| m.topic == topic)
    }

    /// Messages per topic.
    #[must_use]
    pub fn counts(&self) -> BTreeMap<String, u64> {
        let mut c = BTreeMap::new();
        for m in &self.messages {
            *c.entry(m.topic.clone()).or_insert(0) += 1;
        }
        c
    }

    /// The schema name and text of `topic`'s channel, if it had messages.
    #[must_use]
    pub fn schema(&self, topic: &str) -> Option<(&str, &[u8])> {
        self.schemas
            .get(topic)
            .map(|(n, t)| (n.as_str(), t.as_slice()))
    }

    /// The metadata records, `(name, map)`, in file order.
    #[must_use]
    pub fn metadata(&self) -> &[(String, BTreeMap<String, String>)] {
        &self.metadata
    }

    /// The site configuration (the first metadata record named [`SITE_METADATA`]).
    #[must_use]
    pub fn site(&self) -> Option<SiteMetadata> {
        self.metadata
            .iter()
            .find(|(n, _)| n == SITE_METADATA)
            .map(|(_, m)| SiteMetadata::from_map(m))
    }

    /// The attachments, in file order.
    #[must_use]
    pub fn attachments(&self) -> &[LogAttachment] {
        &self.attachments
    }

    /// The raw measurements (camera detection frames and radar object lists) in log-time
    /// order, ties in file order: what replay feeds to the tracker.
    pub fn raw_measurements(&self) -> impl Iterator<Item = Result<RawRecord, LogError>> + '_ {
        let mut idx: Vec<usize> = self
            .messages
            .iter()
            .enumerate()
            .filter(|(_, m)| {
                m.topic == topics::CAMERA_DETECTIONS || m.topic == topics::RADAR_OBJECTS
            })
            .map(|(i, _)| i)
            .collect();
        idx.sort_by_key(|&i| self.messages[i].log_time_ns);
        idx.into_iter().map(move |i| {
            let m = &self.messages[i];
            if m.topic == topics::CAMERA_DETECTIONS {
                m.decode::<DetectionFrame>().map(RawRecord::Camera)
            } else {
                m.decode::<RadarFrame>().map(RawRecord::Radar)
            }
        })
    }

    /// The finished trajectories, in file order.
    pub fn trajectories(&self) -> impl Iterator<Item = Result<TrajectoryRecord, LogError>> + '_ {
        self.topic(topics::TRAJECTORIES).map(LoggedMessage::decode)
    }

    /// The live track states, in file order.
    pub fn track_states(&self) -> impl Iterator<Item = Result<TrackStates, LogError>> + '_ {
        self.topic(topics::TRACKS).map(LoggedMessage::decode)
    }

    /// The diagnostics, in file order.
    pub fn diagnostics(&self) -> impl Iterator<Item = Result<Diagnostics, LogError>> + '_ {
        self.topic(topics::DIAGNOSTICS).map(LoggedMessage::decode)
    }
}

/// Streams the raw measurements of a file in file order without holding the file in memory
/// (memory is one chunk): for replaying long recordings. File order is the order the writer
/// received the records, which for the pipeline is time order up to its jitter window; use
/// [`LogReader::raw_measurements`] for strict log-time order of a file that fits in memory.
///
/// A truncated or damaged file ends the stream at the last complete chunk (chunk CRCs are
/// checked first); [`RawStream::stopped_by`] then says why. Messages of other channels are
/// skipped.
pub struct RawStream {
    inner: mcap::io::MessageReader<std::io::BufReader<File>>,
    path: PathBuf,
    stopped_by: Option<String>,
    done: bool,
}

impl std::fmt::Debug for RawStream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RawStream")
            .field("path", &self.path)
            .field("stopped_by", &self.stopped_by)
            .finish_non_exhaustive()
    }
}

impl RawStream {
    /// Opens `path`.
    ///
    /// # Errors
    /// [`LogError::Io`] when it cannot be opened.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, LogError> {
        let path = path.as_ref();
        let file = File::open(path).map_err(|e| LogError::io(path, e))?;
        Ok(Self {
            inner: mcap::io::MessageReader::new_with_options(
                std::io::BufReader::with_capacity(1 << 20, file),
                LinearReaderOptions::default().with_prevalidate_chunk_crcs(true),
            ),
            path: path.to_path_buf(),
            stopped_by: None,
            done: false,
        })
    }

    /// Why the stream ended early (a truncated or damaged file), once it has ended.
    #[must_use]
    pub fn stopped_by(&self) -> Option<&str> {
        self.stopped_by.as_deref()
    }
}

impl Iterator for RawStream {
    type Item = Result<RawRecord, LogError>;

    fn next(&mut self) -> Option<Self::Item> {
        while !self.done {
            match self.inner.next() {
                None => self.done = true,
                Some(Err(e)) => {
                    tracing::warn!(path = %self.path.display(), error = %e, "log stream ended early");
                    self.stopped_by = Some(e.to_string());
                    self.done = true;
                }
                Some(Ok(m)) => {
                    let topic = m.channel.topic.as_str();
                    if topic != topics::CAMERA_DETECTIONS && topic != topics::RADAR_OBJECTS {
                        continue;
                    }
                    let decode = |e: serde_json::Error| LogError::Decode {
                        topic: topic.to_owned(),
                        log_time_ns: m.log_time,
                        source: e,
                    };
                    return Some(if topic == topics::CAMERA_DETECTIONS {
                        serde_json::from_slice::<DetectionFrame>(&m.data)
                            .map(RawRecord::Camera)
                            .map_err(decode)
                    } else {
                        serde_json::from_slice::<RadarFrame>(&m.data)
                            .map(RawRecord::Radar)
                            .map_err(decode)
                    });
                }
            }
        }
        None
    }
}
