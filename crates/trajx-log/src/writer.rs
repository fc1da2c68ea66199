//! The log writer: a named thread behind a bounded queue, writing chunked, compressed, indexed
//! MCAP files with a periodic flush and rotation by size and duration.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, SyncSender};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime};

use mcap::records::{MessageHeader, Metadata};
use serde::Serialize;
use trajx_core::{DetectionFrame, RadarFrame, RawRecord, Timestamp};

use crate::foxglove::{self, StaticTransform};
use crate::records::{
    Diagnostics, LogAttachment, SITE_METADATA, SiteMetadata, TrackStates, TrajectoryRecord,
    check_detection_frame, check_diagnostics, check_radar_frame,
};
use crate::schemas::{ChannelSpec, MESSAGE_ENCODING, SCHEMA_ENCODING, channel_spec, topics};
use crate::{LogError, utc};

mod mcap_out;
mod queue;
mod storage;

use mcap_out::McapOut;

pub use storage::{
    DiskFullSwitch, DiskStallSwitch, FileSystem, LogFile, LogStorage, RetryPolicy, WriteFailure,
};

/// Most write failures a [`WriteSummary`] lists (the count goes on).
const MAX_FAILURES_LISTED: usize = 100;

/// Chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LogCompression {
    /// Zstandard (the default: best ratio, and what Foxglove and the `mcap` CLI write).
    #[default]
    Zstd,
    /// LZ4 (faster, larger).
    Lz4,
    /// Uncompressed chunks.
    None,
}

/// Configuration of a [`LogWriter`]. Defaults are chosen for a roadside station; the paper sets
/// none of them.
#[derive(Debug, Clone)]
pub struct LogConfig {
    /// Folder of the log files (created if missing).
    pub dir: PathBuf,
    /// File name prefix: files are named `<prefix>_<YYYYMMDDTHHMMSSZ>_<seq>.mcap`, with the UTC
    /// wall-clock time the file was opened and a 4-digit sequence number counting the files of
    /// this writer from 0.
    pub prefix: String,
    /// Chunk compression (default zstd).
    pub compression: LogCompression,
    /// Zstandard level of the chunks, 1 to 22 (higher: slower; default 1). Measured on the camera
    /// frames of `make bench-report` (1 MiB chunks of ~220-byte JSON messages): level 1
    /// compressed 2.4x faster than zstd's default level 3 and to smaller chunks (4.47:1 against
    /// 3.92:1), and compression was most of the writer's time at level 3.
    pub zstd_level: u32,
    /// Target uncompressed chunk size, bytes (default 1 MiB; a chunk also closes at every
    /// flush).
    pub chunk_size_bytes: u64,
    /// Longest time between two flushes, seconds (default 0.5). A flush closes the open chunk
    /// and hands the bytes to the operating system (no fsync), so a killed process loses at
    /// most this much plus the time to the next message; a crash of the machine itself may lose
    /// what the OS had not yet written.
    pub flush_interval_secs: f64,
    /// Rotate when a file reaches this many bytes (default 1 GiB; `None`: no size limit). The
    /// check runs after every message, so a file overshoots by at most one chunk.
    pub max_file_bytes: Option<u64>,
    /// Rotate when a file has been open this long, seconds of wall-clock time (default 3600;
    /// `None`: no time limit).
    pub max_file_duration_secs: Option<f64>,
    /// Capacity of the queue in front of the writer thread, records (default 4096: over two
    /// minutes of 30 Hz tracks plus camera and radar frames).
    pub queue_capacity: usize,
    /// Also write the Foxglove channels (scene, frame tree, location fixes; default true).
    pub foxglove: bool,
    /// Lifetime of the live-track boxes in Foxglove, seconds (default 0.5): long enough to
    /// bridge a late tracker step, short enough that boxes vanish when tracking stops.
    pub scene_lifetime_secs: f64,
    /// Site configuration, written as metadata to every file.
    pub site: SiteMetadata,
    /// Files attached to every log file (calibrations, homography, map).
    pub attachments: Vec<LogAttachment>,
    /// Frame tree (map <- setup <- sensor mounts) published on `/tf` at the start of every
    /// file; [`LogRecord::Transforms`] replaces it.
    pub transforms: Vec<StaticTransform>,
    /// The map's scene, published on `/map` at the start of every file (default none).
    pub map_scene: Option<foxglove::SceneUpdate>,
    /// Name of the writer thread (default `trajx-log`).
    pub thread_name: String,
    /// Where the files are created (default [`FileSystem`]).
    pub storage: Arc<dyn LogStorage>,
    /// After a write error (a full disk, a failing device): `None` (the default) stops
    /// writing for good and [`LogWriter::finish`] returns the error; with a [`RetryPolicy`]
    /// the file is abandoned (kept unfinished when it holds data, removed when empty),
    /// records are dropped and counted while recording is stopped
    /// ([`LogSender::recording_stopped`]), a new file is tried after the policy's delay
    /// (doubling on each failure), and [`LogWriter::finish`] lists the failures in
    /// [`WriteSummary::failures`] instead of failing.
    pub retry: Option<RetryPolicy>,
    /// Receives a copy of every message written, as written (default none): a live viewer's
    /// server ([`MessageTap`]).
    pub tap: Option<Arc<dyn MessageTap>>,
    /// Chunk and compress on a second thread (`<thread_name>-z`), so that serialising the
    /// next messages and compressing the last ones run on two cores (default false: the
    /// writer thread does both). For offline batch writers such as `trajx-rs replay`: the
    /// files are the same, but a write error shows at the next flush or channel registration
    /// or when the file ends, up to two batches of about 256 KiB of messages after the write
    /// that failed, and size-based rotation lags by as much.
    pub compress_thread: bool,
    /// Zstandard worker threads that compress each chunk (default 0: the thread that writes
    /// the chunk compresses it). With workers, zstd cuts a chunk into jobs of 2 MiB (its job
    /// size at level 1) and compresses them on its own threads, so a chunk of at least two
    /// jobs is compressed on several cores at once; a 1 MiB chunk is one job and gains
    /// nothing. The chunk's bytes differ (one zstd frame of several blocks compressed apart),
    /// its content does not. Ignored without zstd.
    pub zstd_workers: u32,
    /// Sync a file's data to its device in the background each time this many more bytes
    /// were written, bytes (default `None`: only the sync when the file is finished). The
    /// syncs run on a thread of their own (`<thread_name>-sync`) with a second handle on the
    /// file, so the sync that finishes the file only waits for the rest; an error of theirs is
    /// the file's error when it is finished. For batch writers such as `trajx-rs replay`,
    /// whose last step is that sync: 25-30 ms of a 0.33 s replay writing 16 MB.
    pub writeback_bytes: Option<u64>,
}

/// Most [`LogConfig::zstd_workers`]: zstd's own limit on 64-bit targets (`ZSTDMT_NBWORKERS_MAX`).
const MAX_ZSTD_WORKERS: u32 = 256;

/// A copy of every message the writer writes, on every channel (the Foxglove ones it derives
/// included), with the channel's schema, its log time and the exact bytes the file gets: what
/// a live viewer's server (the daemon's Foxglove WebSocket) serves. Called on the writer
/// thread after each message is written, so it must not block: queue or drop, and return.
pub trait MessageTap: Send + Sync + std::fmt::Debug {
    /// One message: its channel, log time (ns) and JSON bytes.
    fn message(&self, channel: &ChannelSpec, log_time_ns: u64, data: &[u8]);
}

impl LogConfig {
    /// The defaults, writing into `dir` with prefix `trajx`.
    #[must_use]
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        Self {
            dir: dir.into(),
            prefix: "trajx".into(),
            compression: LogCompression::Zstd,
            zstd_level: 1,
            chunk_size_bytes: 1 << 20,
            flush_interval_secs: 0.5,
            max_file_bytes: Some(1 << 30),
            max_file_duration_secs: Some(3600.0),
            queue_capacity: 4096,
            foxglove: true,
            scene_lifetime_secs: 0.5,
            site: SiteMetadata::default(),
            attachments: Vec::new(),
            transforms: Vec::new(),
            map_scene: None,
            thread_name: "trajx-log".into(),
            storage: FileSystem::shared(),
            retry: None,
            tap: None,
            compress_thread: false,
            zstd_workers: 0,
            writeback_bytes: None,
        }
    }

    fn validate(&self) -> Result<(), LogError> {
        if !(self.flush_interval_secs.is_finite() && self.flush_interval_secs > 0.0) {
            return Err(LogError::Config {
                field: "flush_interval_secs",
                value: self.flush_interval_secs.to_string(),
                reason: "must be a positive number of seconds",
            });
        }
        if let Some(d) = self.max_file_duration_secs
            && !(d.is_finite() && d > 0.0)
        {
            return Err(LogError::Config {
                field: "max_file_duration_secs",
                value: d.to_string(),
                reason: "must be a positive number of seconds",
            });
        }
        if !(1..=22).contains(&self.zstd_level) {
            return Err(LogError::Config {
                field: "zstd_level",
                value: self.zstd_level.to_string(),
                reason: "zstd levels run from 1 to 22",
            });
        }
        if let Some(r) = self.retry {
            for (field, v) in [
                ("retry.initial_secs", r.initial_secs),
                ("retry.max_secs", r.max_secs),
            ] {
                if !(v.is_finite() && (0.0..=86_400.0).contains(&v)) {
                    return Err(LogError::Config {
                        field,
                        value: v.to_string(),
                        reason: "must be finite, from 0 to 86400 s (a day)",
                    });
                }
            }
        }
        if self.writeback_bytes == Some(0) {
            return Err(LogError::Config {
                field: "writeback_bytes",
                value: "0".into(),
                reason: "a background sync needs at least one byte between syncs (None: none)",
            });
        }
        if self.zstd_workers > MAX_ZSTD_WORKERS {
            return Err(LogError::Config {
                field: "zstd_workers",
                value: self.zstd_workers.to_string(),
                reason: "zstd runs at most 256 worker threads",
            });
        }
        if self.queue_capacity == 0 {
            return Err(LogError::Config {
                field: "queue_capacity",
                value: "0".into(),
                reason: "the queue must hold at least one record",
            });
        }
        if self.prefix.is_empty() || self.prefix.contains(['/', '\\']) {
            return Err(LogError::Config {
                field: "prefix",
                value: self.prefix.clone(),
                reason: "must be a non-empty file name part without path separators",
            });
        }
        Ok(())
    }
}

/// One record to log.
#[derive(Debug, Clone, PartialEq)]
pub enum LogRecord {
    /// A raw camera detection frame (log time: its capture time).
    Detections(DetectionFrame),
    /// A raw radar object list (log time: its measurement time).
    Radar(RadarFrame),
    /// A raw record with the JSON it was stored as in a recording (replay): checked as
    /// [`LogRecord::Detections`] or [`LogRecord::Radar`] and logged on the same channel, but
    /// as the stored bytes instead of serialised again. `json` must be the record's JSON on
    /// that channel (what [`crate::RawStream::next_stored`] hands out with it).
    Stored {
        /// The record.
        record: RawRecord,
        /// Its JSON as stored.
        json: Vec<u8>,
    },
    /// The live tracks after a tracker step (log time: the step time).
    Tracks(TrackStates),
    /// A finished trajectory (log time: its last sample; one without samples is rejected).
    Trajectory(TrajectoryRecord),
    /// Diagnostics (log time: the report time).
    Diagnostics(Diagnostics),
    /// A message on an application's own JSON channel (log time: its `t`).
    Custom(CustomRecord),
    /// A changed frame tree (log time: `t`): published on `/tf` now and at the start of every
    /// later file.
    Transforms {
        /// When it changed.
        t: Timestamp,
        /// The whole tree.
        transforms: Vec<StaticTransform>,
    },
}

/// A message on a JSON channel that an application defines, such as a simulator's ground
/// truth: the channel and its JSON Schema are registered in each file on first use, like
/// trajx-log's own. The topic and schema name must not be trajx-log's (see [`channel_spec`]),
/// and one topic keeps one schema.
#[derive(Debug, Clone, PartialEq)]
pub struct CustomRecord {
    /// Topic, schema name and JSON Schema text of the channel.
    pub channel: ChannelSpec,
    /// Log time.
    pub t: Timestamp,
    /// The message.
    pub message: serde_json::Value,
}

impl LogRecord {
    /// The channel it is logged on.
    #[must_use]
    pub fn topic(&self) -> &'static str {
        match self {
            Self::Detections(_)
            | Self::Stored {
                record: RawRecord::Camera(_),
                ..
            } => topics::CAMERA_DETECTIONS,
            Self::Radar(_)
            | Self::Stored {
                record: RawRecord::Radar(_),
                ..
            } => topics::RADAR_OBJECTS,
            Self::Tracks(_) => topics::TRACKS,
            Self::Trajectory(_) => topics::TRAJECTORIES,
            Self::Diagnostics(_) => topics::DIAGNOSTICS,
            Self::Custom(c) => c.channel.topic,
            Self::Transforms { .. } => topics::FOXGLOVE_TF,
        }
    }

    /// The log time: the measurement time of what it records.
    #[must_use]
    pub fn log_time(&self) -> Timestamp {
        match self {
            Self::Detections(f) => f.t,
            Self::Radar(f) => f.t,
            Self::Stored { record, .. } => record.t(),
            Self::Tracks(s) => s.t,
            Self::Trajectory(r) => r.trajectory.end().unwrap_or_default(),
            Self::Diagnostics(d) => d.t,
            Self::Custom(c) => c.t,
            Self::Transforms { t, .. } => *t,
        }
    }
}

enum Command {
    Record {
        record: Box<LogRecord>,
        received: Option<Timestamp>,
    },
    Flush(SyncSender<()>),
    Finish,
}

/// A record the full queue handed back ([`LogSender::try_send_or_return`]): not dropped, not
/// counted; give it to [`LogSender::send_waiting`] or drop it.
pub struct Unqueued(Command);

impl std::fmt::Debug for Unqueued {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let topic = match &self.0 {
            Command::Record { record, .. } => record.topic(),
            _ => "",
        };
        f.debug_struct("Unqueued").field("topic", &topic).finish()
    }
}

/// Why [`LogSender::try_send_or_return`] did not queue a record.
#[derive(Debug)]
pub enum Refused {
    /// The queue was full: the record, handed back.
    Full(Unqueued),
    /// The writer thread has stopped. The record was dropped and counted.
    WriterGone,
}

/// Why a record was not queued.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SendFailure {
    /// The queue was full: the writer is not keeping up. The record was dropped and counted.
    #[error("log queue full: record dropped")]
    QueueFull,
    /// The writer thread has stopped. The record was dropped and counted.
    #[error("log writer stopped: record dropped")]
    WriterGone,
}

#[derive(Debug, Default)]
struct Counters {
    dropped_full: AtomicU64,
    /// Times a producer waited for room ([`LogSender::send_waiting`]).
    waits: AtomicU64,
    /// Waits that ended without room (each dropped its record, counted in `dropped_full`).
    wait_timeouts: AtomicU64,
    /// A wait ended without room and the queue has had none since: producers do not wait
    /// again until a record is queued ([`LogSender::writer_stalled`]).
    stalled: AtomicBool,
    dropped_gone: AtomicU64,
    /// Records dropped while recording was stopped after a write error.
    dropped_stopped: AtomicU64,
    /// Recording is stopped after a write error (a [`RetryPolicy`] retries).
    stopped: AtomicBool,
}

/// A cloneable handle that queues records for the writer thread.
#[derive(Debug, Clone)]
pub struct LogSender {
    tx: queue::Sender<Command>,
    counters: Arc<Counters>,
}

impl LogSender {
    /// Queues a record without blocking; when the queue is full or the writer has stopped, the
    /// record is dropped and counted ([`LogSender::dropped`]).
    ///
    /// # Errors
    /// [`SendFailure`] saying why it was dropped.
    pub fn try_send(&self, record: LogRecord) -> Result<(), SendFailure> {
        self.try_send_received(record, None)
    }

    /// As [`LogSender::try_send`], with the wall-clock time the data was received (the MCAP
    /// publish time; without it the publish time is the log time).
    ///
    /// # Errors
    /// [`SendFailure`] saying why it was dropped.
    pub fn try_send_received(
        &self,
        record: LogRecord,
        received: Option<Timestamp>,
    ) -> Result<(), SendFailure> {
        match self.try_send_or_return(record, received) {
            Ok(()) => Ok(()),
            Err(Refused::Full(_)) => {
                self.counters.dropped_full.fetch_add(1, Ordering::Relaxed);
                Err(SendFailure::QueueFull)
            }
            Err(Refused::WriterGone) => Err(SendFailure::WriterGone),
        }
    }

    /// Queues a record without blocking; when the queue is full the record is handed back,
    /// neither dropped nor counted, for [`LogSender::send_waiting`] (which may block, so a
    /// task of an async runtime calls it on a blocking thread). When the writer has stopped,
    /// the record is dropped and counted.
    ///
    /// # Errors
    /// [`Refused::Full`] with the record, or [`Refused::WriterGone`].
    pub fn try_send_or_return(
        &self,
        record: LogRecord,
        received: Option<Timestamp>,
    ) -> Result<(), Refused> {
        let cmd = Command::Record {
            record: Box::new(record),
            received,
        };
        match self.tx.try_send(cmd) {
            Ok(()) => {
                self.counters.stalled.store(false, Ordering::Relaxed);
                Ok(())
            }
            Err(queue::SendError::Full(cmd)) => Err(Refused::Full(Unqueued(cmd))),
            Err(queue::SendError::Disconnected(_)) => {
                self.counters.dropped_gone.fetch_add(1, Ordering::Relaxed);
                Err(Refused::WriterGone)
            }
        }
    }

    /// Queues a record the full queue handed back, waiting up to `max_wait` (wall-clock
    /// time) for room: the writer back-pressures its producer for a bounded time instead of
    /// dropping at once. When the wait ends without room the record is dropped and counted
    /// ([`LogSender::dropped`], [`LogSender::wait_timeouts`]), and until a record is queued
    /// again ([`LogSender::writer_stalled`]) later records are dropped at once: a stalled disk
    /// costs its producer one wait, not one per record. Blocks the calling thread.
    ///
    /// # Errors
    /// [`SendFailure::QueueFull`] when no room came in time (or the writer was already
    /// stalled), [`SendFailure::WriterGone`] when the writer has stopped; either is counted.
    pub fn send_waiting(&self, record: Unqueued, max_wait: Duration) -> Result<(), SendFailure> {
        if self.writer_stalled() {
            self.counters.dropped_full.fetch_add(1, Ordering::Relaxed);
            return Err(SendFailure::QueueFull);
        }
        self.counters.waits.fetch_add(1, Ordering::Relaxed);
        match self.tx.send_timeout(record.0, max_wait) {
            Ok(()) => Ok(()),
            Err(queue::SendError::Full(_)) => {
                self.counters.stalled.store(true, Ordering::Relaxed);
                self.counters.wait_timeouts.fetch_add(1, Ordering::Relaxed);
                self.counters.dropped_full.fetch_add(1, Ordering::Relaxed);
                tracing::warn!(
                    max_wait_secs = max_wait.as_secs_f64(),
                    backlog = self.backlog(),
                    "the MCAP writer took no record for the longest wait: records are dropped \
                     and counted until it takes one again"
                );
                Err(SendFailure::QueueFull)
            }
            Err(queue::SendError::Disconnected(_)) => {
                self.counters.dropped_gone.fetch_add(1, Ordering::Relaxed);
                Err(SendFailure::WriterGone)
            }
        }
    }

    /// Whether the last wait for room ended without it and no record has been queued since
    /// ([`LogSender::send_waiting`] then drops at once).
    #[must_use]
    pub fn writer_stalled(&self) -> bool {
        self.counters.stalled.load(Ordering::Relaxed)
    }

    /// Records queued for the writer now (those of the batch it is writing included): its
    /// backlog, at most [`LogConfig::queue_capacity`].
    #[must_use]
    pub fn backlog(&self) -> usize {
        self.tx.backlog().0
    }

    /// The largest backlog so far ([`LogSender::backlog`]).
    #[must_use]
    pub fn backlog_peak(&self) -> usize {
        self.tx.backlog().1
    }

    /// Times a producer waited for room in the queue ([`LogSender::send_waiting`]).
    #[must_use]
    pub fn waits(&self) -> u64 {
        self.counters.waits.load(Ordering::Relaxed)
    }

    /// Waits for room that ended without it, each dropping its record.
    #[must_use]
    pub fn wait_timeouts(&self) -> u64 {
        self.counters.wait_timeouts.load(Ordering::Relaxed)
    }

    /// Queues a record, waiting while the queue is full (for offline use such as replay, where
    /// nothing may be dropped). Once the writer has stopped writing after an I/O error, queued
    /// records are discarded and counted ([`LogSender::dropped`]), and
    /// [`LogWriter::finish`] returns the error.
    ///
    /// # Errors
    /// [`SendFailure::WriterGone`] when the writer has stopped (counted as dropped).
    pub fn send(&self, record: LogRecord, received: Option<Timestamp>) -> Result<(), SendFailure> {
        let cmd = Command::Record {
            record: Box::new(record),
            received,
        };
        self.tx.send(cmd).map_err(|_| {
            self.counters.dropped_gone.fetch_add(1, Ordering::Relaxed);
            SendFailure::WriterGone
        })
    }

    /// Records dropped so far by all handles of this writer (queue full or writer gone).
    #[must_use]
    pub fn dropped(&self) -> u64 {
        self.counters.dropped_full.load(Ordering::Relaxed)
            + self.counters.dropped_gone.load(Ordering::Relaxed)
    }

    /// Whether recording is stopped after a write error, until a new file can be written
    /// ([`LogConfig::retry`]).
    #[must_use]
    pub fn recording_stopped(&self) -> bool {
        self.counters.stopped.load(Ordering::Relaxed)
    }

    /// Records dropped so far because recording was stopped after a write error.
    #[must_use]
    pub fn dropped_while_stopped(&self) -> u64 {
        self.counters.dropped_stopped.load(Ordering::Relaxed)
    }
}

/// One finished log file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileSummary {
    /// Its path.
    pub path: PathBuf,
    /// Messages in it (all channels).
    pub messages: u64,
    /// Its size, bytes.
    pub bytes: u64,
    /// Earliest log time in it.
    pub first_log_time: Option<Timestamp>,
    /// Latest log time in it.
    pub last_log_time: Option<Timestamp>,
}

/// What a writer wrote, returned by [`LogWriter::finish`].
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct WriteSummary {
    /// The files, in the order written.
    pub files: Vec<FileSummary>,
    /// Messages written per topic (Foxglove channels included).
    pub messages_by_topic: BTreeMap<String, u64>,
    /// Records dropped because the queue was full.
    pub dropped_queue_full: u64,
    /// Records dropped because the writer had stopped.
    pub dropped_writer_gone: u64,
    /// Records refused as invalid (negative time, non-finite raw values, mismatched arrays);
    /// each is logged as a warning.
    pub rejected: u64,
    /// Flushes (chunk closes) done on the flush timer or on request.
    pub flushes: u64,
    /// Write errors survived with a [`RetryPolicy`] (the first
    /// 100 of them; `write_errors` counts all).
    pub failures: Vec<WriteFailure>,
    /// Write errors survived with a [`RetryPolicy`].
    pub write_errors: u64,
    /// Records dropped while recording was stopped after a write error.
    pub dropped_recording_stopped: u64,
}

impl WriteSummary {
    /// Messages written on all channels.
    #[must_use]
    pub fn messages(&self) -> u64 {
        self.messages_by_topic.values().sum()
    }
}

/// The log writer: owns the writer thread. Stop it with [`LogWriter::finish`]; dropping it
/// instead only warns (the thread then finishes the file when the last [`LogSender`] is gone).
#[derive(Debug)]
pub struct LogWriter {
    sender: LogSender,
    handle: Option<JoinHandle<Result<WriteSummary, LogError>>>,
}

impl LogWriter {
    /// Starts the writer thread. No file is created before the first record arrives.
    ///
    /// # Errors
    /// [`LogError::Config`] for invalid settings, [`LogError::Io`] when the folder cannot be
    /// created or the thread cannot be spawned.
    pub fn spawn(config: LogConfig) -> Result<Self, LogError> {
        config.validate()?;
        std::fs::create_dir_all(&config.dir).map_err(|e| LogError::io(&config.dir, e))?;
        let (tx, rx) = queue::bounded(config.queue_capacity);
        let counters = Arc::new(Counters::default());
        let thread_counters = Arc::clone(&counters);
        let name = config.thread_name.clone();
        let handle = std::thread::Builder::new()
            .name(name)
            .spawn(move || WriterThread::new(config, thread_counters).run(&rx))
            .map_err(|e| LogError::io("<writer thread>", e))?;
        Ok(Self {
            sender: LogSender { tx, counters },
            handle: Some(handle),
        })
    }

    /// A handle to queue records from any thread.
    #[must_use]
    pub fn sender(&self) -> LogSender {
        self.sender.clone()
    }

    /// Closes the open chunk and writes it out now, waiting until it is done (records queued
    /// before the call are in the file afterwards).
    ///
    /// # Errors
    /// [`LogError::WriterGone`] when the writer thread has stopped.
    pub fn flush(&self) -> Result<(), LogError> {
        let (ack_tx, ack_rx) = mpsc::sync_channel(1);
        self.sender
            .tx
            .send(Command::Flush(ack_tx))
            .map_err(|_| LogError::WriterGone)?;
        ack_rx.recv().map_err(|_| LogError::WriterGone)
    }

    /// Writes everything queued before the call, finishes the file (summary, indexes, footer,
    /// fsync) and stops the thread. Records sent afterwards through other handles are dropped
    /// and counted.
    ///
    /// # Errors
    /// The first write error of the thread, or [`LogError::WriterPanicked`].
    pub fn finish(mut self) -> Result<WriteSummary, LogError> {
        // A send error means the thread already stopped; join tells why.
        let _ = self.sender.tx.send(Command::Finish);
        let handle = self.handle.take().ok_or(LogError::WriterGone)?;
        let mut summary = handle.join().map_err(|_| LogError::WriterPanicked)??;
        summary.dropped_queue_full = self.sender.counters.dropped_full.load(Ordering::Relaxed);
        summary.dropped_writer_gone = self.sender.counters.dropped_gone.load(Ordering::Relaxed);
        summary.dropped_recording_stopped =
            self.sender.counters.dropped_stopped.load(Ordering::Relaxed);
        Ok(summary)
    }
}

impl Drop for LogWriter {
    fn drop(&mut self) {
        if self.handle.is_some() {
            tracing::warn!(
                "LogWriter dropped without finish(): the file is finished only when every \
                 LogSender is gone, and its errors are lost"
            );
        }
    }
}

/// The storage's stream ([`LogFile`]) that tracks its position and the highest byte written, and publishes the
/// size through `probe`, so the writer thread knows the file size while the MCAP writer owns
/// the stream, without asking the file system.
struct CountingFile {
    inner: Box<dyn LogFile>,
    pos: u64,
    size: u64,
    probe: Arc<AtomicU64>,
    /// Set when the file is abandoned after a write error: every later write fails, so
    /// the MCAP writer's drop cannot append a summary after the damage.
    abandoned: Arc<AtomicBool>,
    /// The background syncs ([`LogConfig::writeback_bytes`]).
    writeback: Option<Writeback>,
}

/// The thread that syncs a file's data to its device as it grows
/// ([`LogConfig::writeback_bytes`]).
struct Writeback {
    every_bytes: u64,
    next_at: u64,
    tx: Option<SyncSender<()>>,
    /// Returns the first error of a sync (after which it syncs no more).
    handle: Option<JoinHandle<Option<std::io::Error>>>,
}

impl Writeback {
    fn spawn(file: std::fs::File, every_bytes: u64, name: String) -> std::io::Result<Self> {
        // one request waits at most: a request while one waits is the same request
        let (tx, rx) = mpsc::sync_channel::<()>(1);
        let handle = std::thread::Builder::new().name(name).spawn(move || {
            while rx.recv().is_ok() {
                if let Err(e) = file.sync_data() {
                    // the file description's error, reported to this handle only: kept for
                    // the finish
                    return Some(e);
                }
            }
            None
        })?;
        Ok(Self {
            every_bytes: every_bytes.max(1),
            next_at: every_bytes.max(1),
            tx: Some(tx),
            handle: Some(handle),
        })
    }

    /// The file has `size` bytes: asks for a sync each `every_bytes`.
    fn grew(&mut self, size: u64) {
        if size >= self.next_at {
            self.next_at = size.saturating_add(self.every_bytes);
            if let Some(tx) = &self.tx {
                // full: a sync is already asked for; gone: it failed, told at the finish
                let _ = tx.try_send(());
            }
        }
    }

    /// Stops the thread once its sync is done: that sync's error, if any.
    fn stop(&mut self) -> Option<std::io::Error> {
        self.tx = None;
        match self.handle.take()?.join() {
            Ok(failed) => failed,
            Err(_) => Some(std::io::Error::other("the sync thread panicked")),
        }
    }
}

impl Drop for Writeback {
    fn drop(&mut self) {
        let _ = self.stop();
    }
}

impl CountingFile {
    fn check(&self) -> std::io::Result<()> {
        if self.abandoned.load(Ordering::Relaxed) {
            return Err(std::io::Error::other(
                "log file abandoned after a write error",
            ));
        }
        Ok(())
    }
}

impl Write for CountingFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.check()?;
        let n = self.inner.write(buf)?;
        self.pos += n as u64;
        self.size = self.size.max(self.pos);
        self.probe.store(self.size, Ordering::Relaxed);
        if let Some(w) = &mut self.writeback {
            w.grew(self.size);
        }
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.check()?;
        self.inner.flush()
    }
}

impl Seek for CountingFile {
    fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
        self.check()?;
        self.pos = self.inner.seek(to)?;
        Ok(self.pos)
    }
}

struct OpenFile {
    path: PathBuf,
    writer: McapOut,
    /// Channel id per topic slot ([`WriterThread::topics`]), once registered in this file.
    channels: Vec<Option<u16>>,
    schema_ids: HashMap<&'static str, u16>,
    opened: Instant,
    messages: u64,
    first: Option<u64>,
    last: Option<u64>,
    dirty: bool,
}

impl OpenFile {
    /// Registers `topic`'s schema and channel on its first message in this file, so a file
    /// carries only the schemas it uses.
    fn register(
        &mut self,
        topic: &'static str,
        custom: Option<&ChannelSpec>,
    ) -> Result<u16, LogError> {
        let Some(spec) = channel_spec(topic).or_else(|| custom.copied()) else {
            return Err(LogError::Config {
                field: "topic",
                value: topic.to_owned(),
                reason: "not a trajx-log channel",
            });
        };
        let failed = |(what, e)| LogError::mcap(&self.path, what, e);
        let schema_id = match self.schema_ids.get(spec.schema_name) {
            Some(id) => *id,
            None => {
                let id = self
                    .writer
                    .add_schema(spec.schema_name, SCHEMA_ENCODING, spec.schema)
                    .map_err(failed)?;
                self.schema_ids.insert(spec.schema_name, id);
                id
            }
        };
        self.writer
            .add_channel(schema_id, topic, MESSAGE_ENCODING)
            .map_err(failed)
    }
}

struct TopicSlot {
    topic: &'static str,
    sequence: u32,
    messages: u64,
}

struct WriterThread {
    config: LogConfig,
    counters: Arc<Counters>,
    file: Option<OpenFile>,
    seq_file: u32,
    /// Per topic: sequence number and message count (a handful of topics, found by a linear
    /// scan that compares the `&'static str` pointers first).
    topics: Vec<TopicSlot>,
    /// The JSON of the message being written (reused).
    buf: Vec<u8>,
    /// The clock, read once per batch of records.
    now: Instant,
    /// Application channels seen so far, by topic.
    custom: HashMap<&'static str, ChannelSpec>,
    summary: WriteSummary,
    size_probe: Arc<AtomicU64>,
    /// The open file's abandon flag ([`CountingFile::abandoned`]).
    abandon_flag: Arc<AtomicBool>,
    error: Option<LogError>,
    /// Recording stopped after a write error, with a [`RetryPolicy`]: when to try a new file,
    /// and the delay that led there.
    stopped: Option<(Instant, Duration)>,
}

impl WriterThread {
    fn new(config: LogConfig, counters: Arc<Counters>) -> Self {
        Self {
            config,
            counters,
            file: None,
            seq_file: 0,
            topics: Vec::new(),
            buf: Vec::with_capacity(4096),
            now: Instant::now(),
            custom: HashMap::new(),
            summary: WriteSummary::default(),
            size_probe: Arc::new(AtomicU64::new(0)),
            abandon_flag: Arc::new(AtomicBool::new(false)),
            error: None,
            stopped: None,
        }
    }

    fn run(mut self, rx: &queue::Receiver<Command>) -> Result<WriteSummary, LogError> {
        let flush_every = trajx_core::secs_duration(self.config.flush_interval_secs);
        let mut next_flush = Instant::now() + flush_every;
        let mut batch = VecDeque::new();
        'run: loop {
            let wait = next_flush.saturating_duration_since(Instant::now());
            if let Err(queue::RecvError::Disconnected) = rx.recv_batch(&mut batch, wait) {
                break;
            }
            // one clock reading per batch (at most half the queue: milliseconds of work)
            self.now = Instant::now();
            while let Some(cmd) = batch.pop_front() {
                match cmd {
                    Command::Record { record, received } => {
                        if self.error.is_some() {
                            self.counters.dropped_gone.fetch_add(1, Ordering::Relaxed);
                            continue;
                        }
                        if self
                            .stopped
                            .is_some_and(|(retry_at, _)| self.now < retry_at)
                        {
                            self.counters
                                .dropped_stopped
                                .fetch_add(1, Ordering::Relaxed);
                            continue;
                        }
                        match self.handle(&record, received) {
                            Ok(()) => self.resumed(),
                            // A record serde cannot encode is refused; the file is intact.
                            Err(e @ LogError::Encode { .. }) => {
                                tracing::warn!(error = %e, "log record rejected");
                                self.summary.rejected += 1;
                            }
                            Err(e) => self.fail(e),
                        }
                    }
                    Command::Flush(ack) => {
                        if self.error.is_none()
                            && let Err(e) = self.flush()
                        {
                            self.fail(e);
                        }
                        next_flush = Instant::now() + flush_every;
                        let _ = ack.send(());
                    }
                    // Records queued after the finish request are dropped with the batch.
                    Command::Finish => break 'run,
                }
            }
            if Instant::now() >= next_flush && self.error.is_none() {
                if let Err(e) = self.flush() {
                    self.fail(e);
                }
                next_flush = Instant::now() + flush_every;
            }
        }
        if let Err(e) = self.close() {
            self.fail(e);
        }
        for slot in &self.topics {
            if slot.messages > 0 {
                self.summary
                    .messages_by_topic
                    .insert(slot.topic.to_owned(), slot.messages);
            }
        }
        match self.error {
            Some(e) => Err(e),
            None => Ok(self.summary),
        }
    }

    fn fail(&mut self, e: LogError) {
        if let Some(policy) = self.config.retry {
            self.abandon(e, policy);
            return;
        }
        tracing::error!(error = %e, "log writer stopped writing");
        if self.error.is_none() {
            self.error = Some(e);
        }
    }

    /// A write error with a [`RetryPolicy`]: the open file is abandoned (kept when it holds
    /// data, removed when empty), recording stops, and a new file is tried after the delay.
    fn abandon(&mut self, e: LogError, policy: RetryPolicy) {
        let path = match self.file.take() {
            Some(f) => {
                // the writer's drop must not write after the damage
                self.abandon_flag.store(true, Ordering::Relaxed);
                drop(f.writer);
                remove_if_empty(&f.path);
                f.path
            }
            None => match &e {
                LogError::Io { path, .. } | LogError::Mcap { path, .. } => path.clone(),
                _ => self.config.dir.clone(),
            },
        };
        let delay = match self.stopped {
            None => trajx_core::secs_duration(policy.initial_secs),
            Some((_, d)) => (d * 2)
                .max(Duration::from_millis(1))
                .min(trajx_core::secs_duration(policy.max_secs)),
        };
        let delay = delay.min(trajx_core::secs_duration(policy.max_secs));
        tracing::error!(
            path = %path.display(),
            error = %e,
            retry_in_secs = delay.as_secs_f64(),
            "recording stopped: a write failed; records are dropped and counted until a new \
             file can be written"
        );
        self.summary.write_errors += 1;
        if self.summary.failures.len() < MAX_FAILURES_LISTED {
            let disk_full = e.io_cause().is_some_and(|io| {
                io.kind() == std::io::ErrorKind::StorageFull || io.raw_os_error() == Some(28)
            });
            self.summary.failures.push(WriteFailure {
                path,
                error: e.to_string(),
                disk_full,
            });
        }
        self.stopped = Some((Instant::now() + delay, delay));
        self.counters.stopped.store(true, Ordering::Relaxed);
    }

    /// A record was written: a stopped recording has resumed.
    fn resumed(&mut self) {
        if self.stopped.take().is_some() {
            self.counters.stopped.store(false, Ordering::Relaxed);
            let path = self.file.as_ref().map(|f| f.path.display().to_string());
            tracing::warn!(
                path = path.as_deref().unwrap_or_default(),
                dropped = self.counters.dropped_stopped.load(Ordering::Relaxed),
                "recording resumed in a new file"
            );
        }
    }

    fn handle(&mut self, record: &LogRecord, received: Option<Timestamp>) -> Result<(), LogError> {
        let topic = record.topic();
        let t = record.log_time();
        let valid = if t.as_nanos() < 0 {
            Err(LogError::NegativeTime {
                topic,
                t_ns: t.as_nanos(),
            })
        } else {
            match record {
                LogRecord::Detections(f) => check_detection_frame(f),
                LogRecord::Radar(f) => check_radar_frame(f),
                LogRecord::Stored { record, .. } => match record {
                    RawRecord::Camera(f) => check_detection_frame(f),
                    RawRecord::Radar(f) => check_radar_frame(f),
                },
                LogRecord::Diagnostics(d) => check_diagnostics(d),
                LogRecord::Trajectory(r) => r.check(),
                LogRecord::Tracks(_) | LogRecord::Transforms { .. } => Ok(()),
                LogRecord::Custom(c) => self.check_custom(&c.channel),
            }
        };
        if let Err(e) = valid {
            tracing::warn!(error = %e, "log record rejected");
            self.summary.rejected += 1;
            return Ok(());
        }
        self.rotate_if_due()?;
        let publish = received.filter(|r| r.as_nanos() >= 0).unwrap_or(t);
        match record {
            LogRecord::Detections(f) => self.write_json(topic, t, publish, f)?,
            LogRecord::Radar(f) => self.write_json(topic, t, publish, f)?,
            LogRecord::Stored { json, .. } => self.write_slice(topic, t, publish, json)?,
            LogRecord::Diagnostics(d) => self.write_json(topic, t, publish, d)?,
            LogRecord::Custom(c) => self.write_json(topic, t, publish, &c.message)?,
            LogRecord::Transforms { transforms, .. } => {
                transforms.clone_into(&mut self.config.transforms);
                if self.config.foxglove {
                    let tf = foxglove::frame_transforms(t, transforms);
                    self.write_json(topic, t, publish, &tf)?;
                }
            }
            LogRecord::Tracks(s) => {
                // the bytes serde_json writes, written straight into the buffer
                self.buf.clear();
                crate::records::write_track_states(s, &mut self.buf);
                self.write_buf(topic, t, publish)?;
                if self.config.foxglove {
                    // the bytes of `scene_of_tracks`, written straight into the buffer
                    self.buf.clear();
                    foxglove::write_scene_of_tracks(
                        s,
                        self.config.scene_lifetime_secs,
                        &mut self.buf,
                    );
                    self.write_buf(topics::FOXGLOVE_TRACKS, t, publish)?;
                }
            }
            LogRecord::Trajectory(r) => {
                self.write_json(topic, t, publish, r)?;
                if self.config.foxglove {
                    let scene = foxglove::scene_of_trajectory(r);
                    self.write_json(topics::FOXGLOVE_TRAJECTORIES, t, publish, &scene)?;
                    for (ts, fix) in foxglove::location_fixes(r) {
                        if ts.as_nanos() >= 0 {
                            self.write_json(topics::FOXGLOVE_LOCATION, ts, publish, &fix)?;
                        }
                    }
                }
            }
        }
        let size = self.size_probe.load(Ordering::Relaxed);
        if let Some(max) = self.config.max_file_bytes
            && size >= max
        {
            self.close()?;
        }
        Ok(())
    }

    /// An application channel may not take the name of one of ours, and keeps its schema.
    fn check_custom(&mut self, spec: &ChannelSpec) -> Result<(), LogError> {
        let refuse = |reason| {
            Err(LogError::CustomChannel {
                topic: spec.topic,
                reason,
            })
        };
        if channel_spec(spec.topic).is_some() {
            return refuse("the topic is one of trajx-log's own channels");
        }
        if spec.schema_name.starts_with("trajx.") || spec.schema_name.starts_with("foxglove.") {
            return refuse("schema names `trajx.*` and `foxglove.*` are trajx-log's");
        }
        match self.custom.get(spec.topic) {
            Some(known) if known != spec => refuse("the topic was registered with another schema"),
            Some(_) => Ok(()),
            None => {
                self.custom.insert(spec.topic, *spec);
                Ok(())
            }
        }
    }

    fn rotate_if_due(&mut self) -> Result<(), LogError> {
        let due = match (&self.file, self.config.max_file_duration_secs) {
            (Some(f), Some(d)) => self.now.duration_since(f.opened).as_secs_f64() >= d,
            _ => false,
        };
        if due {
            self.close()?;
        }
        Ok(())
    }

    /// The slot of `topic` in [`Self::topics`], added on first use.
    fn slot(&mut self, topic: &'static str) -> usize {
        let found = self
            .topics
            .iter()
            .position(|s| std::ptr::eq(s.topic, topic))
            .or_else(|| self.topics.iter().position(|s| s.topic == topic));
        found.unwrap_or_else(|| {
            self.topics.push(TopicSlot {
                topic,
                sequence: 0,
                messages: 0,
            });
            self.topics.len() - 1
        })
    }

    fn write_json<T: Serialize>(
        &mut self,
        topic: &'static str,
        log_time: Timestamp,
        publish_time: Timestamp,
        value: &T,
    ) -> Result<(), LogError> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, value)
            .map_err(|source| LogError::Encode { topic, source })?;
        self.write_buf(topic, log_time, publish_time)
    }

    /// Writes the message in [`Self::buf`] on `topic`.
    fn write_buf(
        &mut self,
        topic: &'static str,
        log_time: Timestamp,
        publish_time: Timestamp,
    ) -> Result<(), LogError> {
        // opening a file writes its first messages (frame tree, map) through `buf`
        let data = std::mem::take(&mut self.buf);
        let written = self.write_slice(topic, log_time, publish_time, &data);
        self.buf = data;
        written
    }

    /// Writes the message `data` on `topic`.
    fn write_slice(
        &mut self,
        topic: &'static str,
        log_time: Timestamp,
        publish_time: Timestamp,
        data: &[u8],
    ) -> Result<(), LogError> {
        let log_ns = u64::try_from(log_time.as_nanos()).unwrap_or(0);
        let pub_ns = u64::try_from(publish_time.as_nanos()).unwrap_or(log_ns);
        if self.file.is_none() {
            self.open(log_time)?;
        }
        let slot = self.slot(topic);
        let sequence = {
            let s = &mut self.topics[slot].sequence;
            *s = s.wrapping_add(1);
            *s
        };
        let Some(file) = self.file.as_mut() else {
            return Err(LogError::WriterGone);
        };
        let channel_id = match file.channels.get(slot).copied().flatten() {
            Some(id) => id,
            None => {
                let id = file.register(topic, self.custom.get(topic))?;
                if file.channels.len() <= slot {
                    file.channels.resize(slot + 1, None);
                }
                file.channels[slot] = Some(id);
                id
            }
        };
        let header = MessageHeader {
            channel_id,
            sequence,
            log_time: log_ns,
            publish_time: pub_ns,
        };
        file.writer
            .write(&header, topic, data)
            .map_err(|(what, e)| LogError::mcap(&file.path, what, e))?;
        file.messages += 1;
        file.dirty = true;
        file.first = Some(file.first.map_or(log_ns, |f| f.min(log_ns)));
        file.last = Some(file.last.map_or(log_ns, |l| l.max(log_ns)));
        self.topics[slot].messages += 1;
        if let Some(tap) = &self.config.tap
            && let Some(spec) = channel_spec(topic).or_else(|| self.custom.get(topic).copied())
        {
            tap.message(&spec, log_ns, data);
        }
        Ok(())
    }

    fn open(&mut self, first_log_time: Timestamp) -> Result<(), LogError> {
        let name = log_file_name(&self.config.prefix, SystemTime::now(), self.seq_file);
        self.seq_file += 1;
        let (path, file) = self.config.storage.create(&self.config.dir, &name)?;
        let probe = Arc::clone(&self.size_probe);
        probe.store(0, Ordering::Relaxed);
        self.abandon_flag = Arc::new(AtomicBool::new(false));
        let writeback = self.config.writeback_bytes.and_then(|every| {
            let handle = file.sync_handle()?;
            let name = format!("{}-sync", self.config.thread_name);
            Writeback::spawn(handle, every, name)
                .inspect_err(|e| tracing::warn!(error = %e, "no background sync of the log file"))
                .ok()
        });
        let sink = CountingFile {
            inner: file,
            pos: 0,
            size: 0,
            probe,
            abandoned: Arc::clone(&self.abandon_flag),
            writeback,
        };
        // a file that fails while it is set up is abandoned, and removed while empty
        let cleanup = {
            let (flag, path) = (Arc::clone(&self.abandon_flag), path.clone());
            move |e: LogError| {
                flag.store(true, Ordering::Relaxed);
                remove_if_empty(&path);
                e
            }
        };
        let (compression, level) = match self.config.compression {
            LogCompression::Zstd => (Some(mcap::Compression::Zstd), self.config.zstd_level),
            // 0: lz4's default
            LogCompression::Lz4 => (Some(mcap::Compression::Lz4), 0),
            LogCompression::None => (None, 0),
        };
        let mut writer = mcap::WriteOptions::new()
            .compression(compression)
            .compression_level(level)
            .compression_threads(self.config.zstd_workers)
            .chunk_size(Some(self.config.chunk_size_bytes))
            .profile("")
            .library(concat!("trajx-log/", env!("CARGO_PKG_VERSION")))
            .create(sink)
            .map_err(|e| cleanup(LogError::mcap(&path, "create", e)))?;
        writer
            .write_metadata(&Metadata {
                name: SITE_METADATA.into(),
                metadata: self.config.site.to_map(),
            })
            .map_err(|e| cleanup(LogError::mcap(&path, "write site metadata", e)))?;
        let log_ns = u64::try_from(first_log_time.as_nanos()).unwrap_or(0);
        for a in &self.config.attachments {
            writer
                .attach(&mcap::Attachment {
                    log_time: log_ns,
                    create_time: u64::try_from(a.created.as_nanos()).unwrap_or(0),
                    name: a.name.clone(),
                    media_type: a.media_type.clone(),
                    data: std::borrow::Cow::Borrowed(&a.data),
                })
                .map_err(|e| cleanup(LogError::mcap(&path, format!("attach {}", a.name), e)))?;
        }
        let writer = if self.config.compress_thread {
            McapOut::threaded(writer, format!("{}-z", self.config.thread_name))
                .map_err(|e| cleanup(LogError::io(&path, e)))?
        } else {
            McapOut::Direct(Box::new(writer))
        };
        tracing::info!(path = %path.display(), "log file opened");
        self.file = Some(OpenFile {
            path,
            writer,
            channels: Vec::new(),
            schema_ids: HashMap::new(),
            opened: Instant::now(),
            messages: 0,
            first: None,
            last: None,
            dirty: false,
        });
        if self.config.foxglove && !self.config.transforms.is_empty() {
            let tf = foxglove::frame_transforms(first_log_time, &self.config.transforms);
            self.write_json(topics::FOXGLOVE_TF, first_log_time, first_log_time, &tf)?;
        }
        if let (true, Some(mut scene)) = (self.config.foxglove, self.config.map_scene.take()) {
            // stamped at the file's start, where /tf is
            for e in &mut scene.entities {
                e.timestamp = foxglove::Time::from_timestamp(first_log_time);
            }
            let result =
                self.write_json(topics::FOXGLOVE_MAP, first_log_time, first_log_time, &scene);
            self.config.map_scene = Some(scene);
            result?;
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<(), LogError> {
        if let Some(f) = self.file.as_mut()
            && f.dirty
        {
            f.writer
                .flush()
                .map_err(|(what, e)| LogError::mcap(&f.path, what, e))?;
            f.dirty = false;
            self.summary.flushes += 1;
        }
        Ok(())
    }

    fn close(&mut self) -> Result<(), LogError> {
        let Some(f) = self.file.take() else {
            return Ok(());
        };
        let damaged = |flag: &AtomicBool| {
            // the writer's drop must not try again after the damage
            flag.store(true, Ordering::Relaxed);
        };
        let mut writer = f.writer.into_writer().map_err(|(what, e)| {
            damaged(&self.abandon_flag);
            LogError::mcap(&f.path, what, e)
        })?;
        writer.finish().map_err(|e| {
            damaged(&self.abandon_flag);
            LogError::mcap(&f.path, "finish", e)
        })?;
        let mut sink = writer.into_inner();
        sink.flush().map_err(|e| LogError::io(&f.path, e))?;
        let bytes = sink.size;
        if let Some(e) = sink.writeback.as_mut().and_then(Writeback::stop) {
            return Err(LogError::io(&f.path, e));
        }
        sink.inner
            .sync_all()
            .map_err(|e| LogError::io(&f.path, e))?;
        tracing::info!(path = %f.path.display(), messages = f.messages, bytes, "log file finished");
        self.summary.files.push(FileSummary {
            path: f.path,
            messages: f.messages,
            bytes,
            first_log_time: f
                .first
                .and_then(|v| i64::try_from(v).ok())
                .map(Timestamp::from_nanos),
            last_log_time: f
                .last
                .and_then(|v| i64::try_from(v).ok())
                .map(Timestamp::from_nanos),
        });
        Ok(())
    }
}

/// Removes an abandoned log file that holds nothing (a retry that failed at once), so a long
/// disk-full spell leaves no trail of empty files.
fn remove_if_empty(path: &Path) {
    if std::fs::metadata(path).is_ok_and(|m| m.len() == 0) {
        let _ = std::fs::remove_file(path);
    }
}

/// The predictable file names of a writer: `<prefix>_<YYYYMMDDTHHMMSSZ>_<seq>.mcap`.
#[must_use]
pub fn log_file_name(prefix: &str, opened: SystemTime, seq: u32) -> String {
    format!("{prefix}_{}_{seq:04}.mcap", utc::compact_stamp(opened))
}

/// Whether `path` looks like a file of a writer with `prefix` (used to list a recording's
/// files in order: their names sort by opening time, then sequence number).
#[must_use]
pub fn is_log_file(path: &Path, prefix: &str) -> bool {
    path.file_name().and_then(|n| n.to_str()).is_some_and(|n| {
        n.starts_with(&format!("{prefix}_")) && n.ends_with(".mcap") && n.len() > prefix.len() + 23
    })
}
