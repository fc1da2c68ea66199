//! Reading logs back: every record of a file, complete or cut short, and the raw measurements
//! in log-time order for replay.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use trajx_core::{DetectionFrame, RadarFrame, Timestamp};

use crate::LogError;
use crate::records::{
    Diagnostics, LogAttachment, RawRecord, SITE_METADATA, SiteMetadata, TrackStates,
    TrajectoryRecord,
};
use crate::scan::{Damage, Rec, Scanner};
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
    /// Why the file is not complete: where it ends early (a killed writer's last chunk) or
    /// the first damage found (a chunk that failed its CRC, a length that lied), if any.
    pub stopped_by: Option<String>,
    /// What was skipped: damaged chunks and records (reading went on after each), bytes not
    /// read, messages whose channel was lost.
    pub damage: Damage,
}

impl Recovery {
    fn finish_scan<R: std::io::Read + std::io::Seek>(&mut self, scan: &Scanner<R>) {
        self.damage = scan.damage.clone();
        self.complete = scan.saw_footer() && self.damage.is_clean();
        self.stopped_by = scan
            .truncated
            .clone()
            .or_else(|| self.damage.reasons.first().cloned())
            .or_else(|| {
                (self.damage.messages_unknown_channel > 0).then(|| {
                    format!(
                        "{} messages on channels defined in lost chunks",
                        self.damage.messages_unknown_channel
                    )
                })
            });
    }
}

/// Schemas and channels by id, as a scan meets them (the summary section's as a fallback).
#[derive(Default)]
struct Ids {
    schemas: HashMap<u16, (String, Vec<u8>)>,
    channels: HashMap<u16, ChannelInfo>,
    summary_schemas: HashMap<u16, (String, Vec<u8>)>,
    summary_channels: HashMap<u16, ChannelInfo>,
}

impl Ids {
    fn insert(
        r: Rec,
        schemas: &mut HashMap<u16, (String, Vec<u8>)>,
        channels: &mut HashMap<u16, ChannelInfo>,
    ) {
        match r {
            Rec::Schema { id, name, data, .. } => {
                schemas.insert(id, (name, data));
            }
            Rec::Channel {
                id,
                schema_id,
                topic,
                message_encoding,
                ..
            } => {
                channels.insert(
                    id,
                    ChannelInfo {
                        topic,
                        encoding: message_encoding,
                        schema_id,
                    },
                );
            }
            _ => {}
        }
    }

    fn add(&mut self, r: Rec) {
        Self::insert(r, &mut self.schemas, &mut self.channels);
    }

    fn add_summary(&mut self, r: Rec) {
        Self::insert(r, &mut self.summary_schemas, &mut self.summary_channels);
    }

    /// Makes the channel `id` known when only the summary defines it (its schema with it).
    fn resolve(&mut self, id: u16) {
        if !self.channels.contains_key(&id)
            && let Some(c) = self.summary_channels.remove(&id)
        {
            if !self.schemas.contains_key(&c.schema_id)
                && let Some(s) = self.summary_schemas.get(&c.schema_id)
            {
                self.schemas.insert(c.schema_id, s.clone());
            }
            self.channels.insert(id, c);
        }
    }
}

/// A log file read into memory: messages in file order, metadata, attachments, and what was
/// recovered.
///
/// Reading is linear and never trusts a length: every record and chunk length is checked
/// against what the file holds before anything is read or allocated. A chunk whose CRC or
/// decompression fails (or a half-written last chunk) yields nothing rather than garbage; it is
/// counted in [`Recovery::damage`] and reading goes on with the next intact chunk. The first
/// reason is in [`Recovery::stopped_by`]. Memory is the size of the messages;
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

/// The first metadata record named [`SITE_METADATA`], as a site configuration.
fn site_of(metadata: &[(String, BTreeMap<String, String>)]) -> Option<SiteMetadata> {
    metadata
        .iter()
        .find(|(n, _)| n == SITE_METADATA)
        .map(|(_, m)| SiteMetadata::from_map(m))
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
        let file = File::open(path).map_err(|e| LogError::io(path, e))?;
        let file_bytes = file.metadata().map_err(|e| LogError::io(path, e))?.len();
        let mut scan = Scanner::new(BufReader::with_capacity(1 << 20, file), file_bytes);
        let mut out = Self {
            recovery: Recovery {
                path: path.to_path_buf(),
                file_bytes,
                ..Recovery::default()
            },
            ..Self::default()
        };
        let mut ids = Ids::default();
        for r in scan.summary_channels().map_err(|e| LogError::io(path, e))? {
            ids.add_summary(r);
        }
        while let Some(record) = scan.next_record().map_err(|e| LogError::io(path, e))? {
            match record {
                Rec::Message {
                    channel_id,
                    sequence,
                    log_time,
                    publish_time,
                    data,
                } => {
                    ids.resolve(channel_id);
                    let Some(ch) = ids.channels.get(&channel_id) else {
                        scan.damage.messages_unknown_channel += 1;
                        continue;
                    };
                    let schema = ids.schemas.get(&ch.schema_id);
                    let schema_name = schema.map(|s| s.0.clone()).unwrap_or_default();
                    if let Some((name, text)) = schema {
                        out.schemas
                            .entry(ch.topic.clone())
                            .or_insert_with(|| (name.clone(), text.clone()));
                    }
                    out.recovery.messages += 1;
                    out.recovery.message_bytes += data.len() as u64;
                    let lt = ts(log_time);
                    out.recovery.last_log_time =
                        Some(out.recovery.last_log_time.map_or(lt, |l| l.max(lt)));
                    out.messages.push(LoggedMessage {
                        topic: ch.topic.clone(),
                        schema_name,
                        encoding: ch.encoding.clone(),
                        sequence,
                        log_time_ns: log_time,
                        publish_time_ns: publish_time,
                        data,
                    });
                }
                Rec::Metadata { name, metadata } => out.metadata.push((name, metadata)),
                Rec::Attachment {
                    create_time,
                    name,
                    media_type,
                    data,
                    ..
                } => out.attachments.push(LogAttachment {
                    name,
                    media_type,
                    created: ts(create_time),
                    data,
                }),
                other => ids.add(other),
            }
        }
        out.recovery.finish_scan(&scan);
        out.files = vec![out.recovery.clone()];
        if !out.recovery.complete {
            tracing::warn!(
                path = %path.display(),
                messages = out.recovery.messages,
                chunks_skipped = out.recovery.damage.chunks_skipped,
                reason = out.recovery.stopped_by.as_deref().unwrap_or(""),
                "log file is incomplete or damaged; recovered what it holds"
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
        site_of(&self.metadata)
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
/// Damage is skipped as by [`LogReader::open`]: a chunk that fails its CRC or decompression is
/// passed over and the stream goes on with the next intact chunk; a truncated file ends the
/// stream at its last complete chunk. [`RawStream::stopped_by`] then says why, and
/// [`RawStream::damage`] what was skipped. Messages of other channels are skipped; metadata
/// records are kept ([`RawStream::site`]: the writer puts the site's first in every file).
pub struct RawStream {
    scan: Scanner<BufReader<File>>,
    ids: Ids,
    metadata: Vec<(String, BTreeMap<String, String>)>,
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
        let len = file.metadata().map_err(|e| LogError::io(path, e))?.len();
        let mut scan = Scanner::new(BufReader::with_capacity(1 << 20, file), len);
        let mut ids = Ids::default();
        let mut raw_channels = Vec::new();
        for r in scan.summary_channels().map_err(|e| LogError::io(path, e))? {
            if let Rec::Channel { id, topic, .. } = &r
                && (topic == topics::CAMERA_DETECTIONS || topic == topics::RADAR_OBJECTS)
            {
                raw_channels.push(*id);
            }
            ids.add_summary(r);
        }
        // chunks whose index lists messages of other channels only (a simulator's ground
        // truth, written after the raw records) are not decompressed
        let chunks = scan.summary_chunks().map_err(|e| LogError::io(path, e))?;
        scan.skip_chunks(chunks.into_iter().filter(|c| {
            !c.channels.is_empty() && !c.channels.iter().any(|id| raw_channels.contains(id))
        }));
        Ok(Self {
            scan,
            ids,
            metadata: Vec::new(),
            path: path.to_path_buf(),
            stopped_by: None,
            done: false,
        })
    }

    /// Why the stream ended early or what damage it passed over (a truncated or damaged
    /// file), once it has ended.
    #[must_use]
    pub fn stopped_by(&self) -> Option<&str> {
        self.stopped_by.as_deref()
    }

    /// What the stream skipped so far.
    #[must_use]
    pub fn damage(&self) -> &Damage {
        &self.scan.damage
    }

    /// Chunks passed over without decompressing them so far: those whose entry in the
    /// summary's chunk index lists no raw channel (a simulator's ground truth, say).
    #[must_use]
    pub fn chunks_passed_over(&self) -> u64 {
        self.scan.chunks_unwanted
    }

    /// The site configuration among the metadata records read so far (the first named
    /// [`SITE_METADATA`]; trajx-log writes it before any message, so it is known once the
    /// first record has been read).
    #[must_use]
    pub fn site(&self) -> Option<SiteMetadata> {
        site_of(&self.metadata)
    }

    fn end(&mut self) {
        self.done = true;
        let mut r = Recovery::default();
        r.finish_scan(&self.scan);
        if let Some(why) = &r.stopped_by {
            tracing::warn!(path = %self.path.display(), reason = %why,
                chunks_skipped = r.damage.chunks_skipped, "log stream incomplete or damaged");
        }
        self.stopped_by = r.stopped_by;
    }
}

impl RawStream {
    /// The next raw record with the JSON it is stored as (its message's bytes, which
    /// [`crate::LogRecord::Stored`] writes again unchanged); as [`Iterator::next`] otherwise.
    pub fn next_stored(&mut self) -> Option<Result<(RawRecord, Vec<u8>), LogError>> {
        while !self.done {
            let record = match self.scan.next_record() {
                Ok(Some(r)) => r,
                Ok(None) => {
                    self.end();
                    return None;
                }
                Err(e) => {
                    self.end();
                    return Some(Err(LogError::io(&self.path, e)));
                }
            };
            let Rec::Message {
                channel_id,
                log_time,
                data,
                ..
            } = record
            else {
                match record {
                    Rec::Metadata { name, metadata } => self.metadata.push((name, metadata)),
                    other => self.ids.add(other),
                }
                continue;
            };
            self.ids.resolve(channel_id);
            let Some(ch) = self.ids.channels.get(&channel_id) else {
                self.scan.damage.messages_unknown_channel += 1;
                continue;
            };
            let topic = ch.topic.as_str();
            if topic != topics::CAMERA_DETECTIONS && topic != topics::RADAR_OBJECTS {
                continue;
            }
            let decode = |e: serde_json::Error| LogError::Decode {
                topic: topic.to_owned(),
                log_time_ns: log_time,
                source: e,
            };
            let record = if topic == topics::CAMERA_DETECTIONS {
                serde_json::from_slice::<DetectionFrame>(&data)
                    .map(RawRecord::Camera)
                    .map_err(decode)
            } else {
                serde_json::from_slice::<RadarFrame>(&data)
                    .map(RawRecord::Radar)
                    .map_err(decode)
            };
            return Some(record.map(|r| (r, data)));
        }
        None
    }
}

impl Iterator for RawStream {
    type Item = Result<RawRecord, LogError>;

    fn next(&mut self) -> Option<Self::Item> {
        self.next_stored().map(|r| r.map(|(record, _)| record))
    }
}
