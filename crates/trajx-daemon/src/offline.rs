//! The offline run behind `replay`, `demo --offline` and `sim record --track`: recorded raw
//! measurements through the same pipeline as the live daemon, as fast as the CPU allows,
//! deterministic, logged through the same [`crate::record::log_record`]. What fails is an
//! [`OfflineError`] naming the file and the record.

use std::collections::{BTreeMap, VecDeque};
use std::path::PathBuf;

use trajx_core::{RawRecord, SensorId, Timestamp, Trajectory};
use trajx_log::{LogError, LogReader, LogRecord, LogSender, RawStream, SendFailure};
use trajx_pipeline::{MapSite, Output};
use trajx_track::SensorMode;

use crate::config::SiteConfig;
use crate::export::{StoredConfigError, stored_config};
use crate::record::{Mapped, log_record};
use crate::site::SiteError;

/// Why a recording cannot be read or replayed; each names its file or record.
#[derive(Debug, thiserror::Error)]
pub enum OfflineError {
    /// A recording file does not open.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The reader's error.
        #[source]
        source: Box<LogError>,
    },
    /// A raw record does not decode.
    #[error("a raw record of {path}: {source}")]
    Record {
        /// The file.
        path: PathBuf,
        /// The reader's error.
        #[source]
        source: Box<LogError>,
    },
    /// The site configuration stored in a recording is refused.
    #[error(transparent)]
    StoredConfig {
        /// The file and why.
        #[from]
        source: StoredConfigError,
    },
    /// Files given out of recording order: a record further back than the ordering window.
    #[error(
        "{path}: a raw record at {t} (sensor {sensor}) follows one at {after_t} (sensor \
         {after_sensor}) by more than the ordering window ({window_secs} s); pass the files in \
         recording order"
    )]
    OutOfOrder {
        /// The file holding the record.
        path: PathBuf,
        /// The record's time.
        t: Timestamp,
        /// Its sensor id.
        sensor: u16,
        /// The time of the record released before it.
        after_t: Timestamp,
        /// That record's sensor id.
        after_sensor: u16,
        /// The ordering window, seconds.
        window_secs: f64,
    },
    /// The pipeline of the site cannot be set up.
    #[error(transparent)]
    Site {
        /// Why.
        #[from]
        source: SiteError,
    },
    /// The pipeline refused a record as late (offline input is sorted, so this is a bug of
    /// the input's order).
    #[error("replay input out of order at {t} (sensor {sensor})")]
    Late {
        /// The record's time.
        t: Timestamp,
        /// Its sensor.
        sensor: SensorId,
    },
    /// The log writer has stopped.
    #[error("log writer: {source}")]
    LogWriter {
        /// Why.
        #[source]
        source: SendFailure,
    },
}

/// Reads every recording file of a run (several after rotation) in order and returns its raw
/// records in log-time order, with the configuration stored in its metadata.
///
/// # Errors
/// [`OfflineError::Read`] when a file cannot be read, [`OfflineError::Record`] when a raw
/// record cannot be decoded, [`OfflineError::StoredConfig`] when the stored configuration is
/// invalid.
pub fn read_recording(
    files: &[PathBuf],
) -> Result<(Vec<RawRecord>, Option<SiteConfig>), OfflineError> {
    let mut raw = Vec::new();
    let mut cfg = None;
    for f in files {
        let log = LogReader::open(f).map_err(|e| OfflineError::Read {
            path: f.clone(),
            source: Box::new(e),
        })?;
        let rec = log.recovery();
        if !rec.complete {
            tracing::warn!(
                file = %f.display(),
                messages = rec.messages,
                stopped_by = rec.stopped_by.as_deref().unwrap_or(""),
                "recording is incomplete; replaying what was recovered"
            );
        }
        if cfg.is_none() {
            cfg = stored_config(f, log.site().as_ref())?;
        }
        for r in log.raw_measurements() {
            raw.push(r.map_err(|e| OfflineError::Record {
                path: f.clone(),
                source: Box::new(e),
            })?);
        }
    }
    raw.sort_by_key(|r| (r.t(), r.sensor()));
    Ok((raw, cfg))
}

/// The site configuration stored in a recording: that of the first of `files` whose metadata
/// holds one. Reads each file only up to its first raw record (trajx-log writes the site
/// metadata before any message), not the whole file.
///
/// # Errors
/// [`OfflineError::Read`] when a file cannot be opened, [`OfflineError::StoredConfig`] when
/// the stored configuration is invalid.
pub fn recording_config(files: &[PathBuf]) -> Result<Option<SiteConfig>, OfflineError> {
    for f in files {
        let mut stream = RawStream::open(f).map_err(|e| OfflineError::Read {
            path: f.clone(),
            source: Box::new(e),
        })?;
        // a record that does not decode is reported by the replay itself
        let _ = stream.next();
        if let Some(cfg) = stored_config(f, stream.site().as_ref())? {
            return Ok(Some(cfg));
        }
    }
    Ok(None)
}

/// The raw records of a recording's files (several after rotation, given in recording order),
/// streamed in (log time, sensor) order, ties in file order: the order [`read_recording`]
/// sorts into, without holding the recording in memory (one chunk of the file being read, plus
/// the records inside the ordering window).
///
/// A recording holds its raw records in that order already (they are logged as the pipeline's
/// ordering buffer releases them, and `sim record` sorts them); records up to
/// `order_window_secs` out of order are put back in order, and one further out ends the stream
/// with an error that names the file ([`OfflineError::OutOfOrder`]; as do a file that cannot
/// be read and a record that does not decode). A truncated or damaged file is replayed as far as it is intact, with a warning
/// ([`RawStream`]).
pub struct RecordingStream {
    files: VecDeque<PathBuf>,
    current: Option<(PathBuf, RawStream)>,
    /// Records read but not yet released, by (time, sensor, arrival).
    held: BTreeMap<(Timestamp, SensorId, u64), StoredRecord>,
    arrivals: u64,
    window_ns: i64,
    newest_ns: Option<i64>,
    released: Option<(Timestamp, SensorId)>,
    input_done: bool,
    failed: bool,
}

impl std::fmt::Debug for RecordingStream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordingStream")
            .field("current", &self.current.as_ref().map(|c| &c.0))
            .field("held", &self.held.len())
            .finish_non_exhaustive()
    }
}

impl RecordingStream {
    /// Streams `files` in this order, putting records back in order within
    /// `order_window_secs` (the pipeline's `reorder_window_secs` is the natural choice).
    #[must_use]
    pub fn new(files: &[PathBuf], order_window_secs: f64) -> Self {
        #[expect(
            clippy::cast_possible_truncation,
            reason = "a window of seconds, far inside i64 nanoseconds (saturating)"
        )]
        let window_ns = (order_window_secs.max(0.0) * 1e9) as i64;
        Self {
            files: files.iter().cloned().collect(),
            current: None,
            held: BTreeMap::new(),
            arrivals: 0,
            window_ns,
            newest_ns: None,
            released: None,
            input_done: false,
            failed: false,
        }
    }

    /// The records with the JSON each was stored as ([`StoredRecord`]), which
    /// [`run_offline_streaming`] logs again unchanged instead of serialising the record anew.
    #[must_use]
    pub fn stored(self) -> StoredRecords {
        StoredRecords(self)
    }

    /// The next record in file order, opening the next file when one ends.
    fn pull(&mut self) -> Option<Result<(PathBuf, StoredRecord), OfflineError>> {
        loop {
            if self.current.is_none() {
                let f = self.files.pop_front()?;
                match RawStream::open(&f) {
                    Ok(s) => self.current = Some((f, s)),
                    Err(e) => {
                        return Some(Err(OfflineError::Read {
                            path: f,
                            source: Box::new(e),
                        }));
                    }
                }
            }
            let (path, stream) = self.current.as_mut()?;
            match stream.next_stored() {
                Some(Ok((record, json))) => {
                    return Some(Ok((path.clone(), StoredRecord { record, json })));
                }
                Some(Err(e)) => {
                    return Some(Err(OfflineError::Record {
                        path: path.clone(),
                        source: Box::new(e),
                    }));
                }
                None => self.current = None,
            }
        }
    }
}

/// A raw record of a recording with the JSON it was stored as.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredRecord {
    /// The record.
    pub record: RawRecord,
    /// Its message's bytes in the recording.
    pub json: Vec<u8>,
}

/// What [`run_offline_streaming`] replays: a raw record, with the JSON it was stored as when
/// it comes from a recording ([`RecordingStream::stored`]).
pub trait ReplayInput {
    /// The record and its stored JSON, if known.
    fn into_parts(self) -> (RawRecord, Option<Vec<u8>>);
}

impl ReplayInput for RawRecord {
    fn into_parts(self) -> (RawRecord, Option<Vec<u8>>) {
        (self, None)
    }
}

impl ReplayInput for StoredRecord {
    fn into_parts(self) -> (RawRecord, Option<Vec<u8>>) {
        (self.record, Some(self.json))
    }
}

/// [`RecordingStream`]'s records with their stored JSON ([`RecordingStream::stored`]).
#[derive(Debug)]
pub struct StoredRecords(RecordingStream);

impl Iterator for StoredRecords {
    type Item = Result<StoredRecord, OfflineError>;

    fn next(&mut self) -> Option<Self::Item> {
        self.0.next_stored()
    }
}

impl Iterator for RecordingStream {
    type Item = Result<RawRecord, OfflineError>;

    fn next(&mut self) -> Option<Result<RawRecord, OfflineError>> {
        self.next_stored().map(|r| r.map(|s| s.record))
    }
}

impl RecordingStream {
    fn next_stored(&mut self) -> Option<Result<StoredRecord, OfflineError>> {
        while !self.failed {
            if let Some(entry) = self.held.first_entry() {
                let (t, sensor, _) = *entry.key();
                let due = self.input_done
                    || self
                        .newest_ns
                        .is_some_and(|n| t.as_nanos() < n.saturating_sub(self.window_ns));
                if due {
                    self.released = Some((t, sensor));
                    return Some(Ok(entry.remove()));
                }
            } else if self.input_done {
                return None;
            }
            match self.pull() {
                None => self.input_done = true,
                Some(Err(e)) => {
                    self.failed = true;
                    return Some(Err(e));
                }
                Some(Ok((path, r))) => {
                    let key = (r.record.t(), r.record.sensor());
                    if let Some((t, sensor)) = self.released
                        && key < (t, sensor)
                    {
                        self.failed = true;
                        return Some(Err(OfflineError::OutOfOrder {
                            path,
                            t: key.0,
                            sensor: key.1.0,
                            after_t: t,
                            after_sensor: sensor.0,
                            window_secs: self.window_ns as f64 * 1e-9,
                        }));
                    }
                    let t_ns = key.0.as_nanos();
                    self.newest_ns = Some(self.newest_ns.map_or(t_ns, |n| n.max(t_ns)));
                    self.held.insert((key.0, key.1, self.arrivals), r);
                    self.arrivals += 1;
                }
            }
        }
        None
    }
}

/// Runs the pipeline over `raw` with `cfg` (tracker mode as given), optionally logging into an
/// MCAP writer, and returns the trajectories.
///
/// # Errors
/// [`OfflineError::Site`] when the pipeline cannot be set up, [`OfflineError::Late`] when a
/// record arrives out of order (offline input is sorted, so the ordering buffer never refuses
/// one), [`OfflineError::LogWriter`] when the log writer has stopped.
pub fn run_offline(
    cfg: &SiteConfig,
    mode: SensorMode,
    raw: impl IntoIterator<Item = RawRecord>,
    log: Option<&LogSender>,
    progress: impl FnMut(),
) -> Result<Vec<Trajectory>, OfflineError> {
    let mut out = Vec::new();
    run_offline_streaming(cfg, mode, raw.into_iter().map(Ok), log, progress, |t| {
        out.push(t.clone());
    })?;
    Ok(out)
}

/// As [`run_offline`], over fallible input such as a [`RecordingStream`], handing each
/// trajectory to `trajectory` as it is finished instead of collecting them, so memory does not
/// grow with the recording: returns how many there were.
///
/// # Errors
/// As [`run_offline`], and the first error of `raw`.
pub fn run_offline_streaming<R: ReplayInput>(
    cfg: &SiteConfig,
    mode: SensorMode,
    raw: impl IntoIterator<Item = Result<R, OfflineError>>,
    log: Option<&LogSender>,
    mut progress: impl FnMut(),
    mut trajectory: impl FnMut(&Trajectory),
) -> Result<usize, OfflineError> {
    let (mut pipeline, map) = crate::site::build_pipeline(cfg, mode)?;
    let mut stored = StoredJson::default();
    let mut count = 0;
    for r in raw {
        let (record, json) = r?.into_parts();
        if let (Some(json), Some(_)) = (json, log) {
            stored.held.push_back((record.t(), record.sensor(), json));
        }
        let o = pipeline.push(record);
        count += collect(o, log, map.as_ref(), &mut stored, &mut trajectory)?;
        progress();
    }
    let o = pipeline.finish();
    count += collect(o, log, map.as_ref(), &mut stored, &mut trajectory)?;
    Ok(count)
}

/// The stored JSON of the records pushed into the pipeline and not yet released by it, in
/// push order (the ordering window's worth).
#[derive(Default)]
struct StoredJson {
    held: VecDeque<(Timestamp, SensorId, Vec<u8>)>,
}

impl StoredJson {
    /// The stored JSON of a released record, if it came with one.
    fn take(&mut self, r: &RawRecord) -> Option<Vec<u8>> {
        let key = (r.t(), r.sensor());
        let at = self.held.iter().position(|(t, s, _)| (*t, *s) == key)?;
        self.held.remove(at).map(|(_, _, json)| json)
    }
}

/// Logs `outputs` and hands over their trajectories: how many. A released raw record that
/// came with its stored JSON is logged as those bytes ([`LogRecord::Stored`]).
fn collect(
    outputs: Vec<Output>,
    log: Option<&LogSender>,
    map: Option<&MapSite>,
    stored: &mut StoredJson,
    trajectory: &mut impl FnMut(&Trajectory),
) -> Result<usize, OfflineError> {
    let mut count = 0;
    for o in outputs {
        let o = match o {
            Output::Consumed(record) => match stored.take(&record) {
                Some(json) => {
                    if let Some(log) = log {
                        log.send(LogRecord::Stored { record, json }, None)
                            .map_err(|source| OfflineError::LogWriter { source })?;
                    }
                    continue;
                }
                None => Output::Consumed(record),
            },
            o => o,
        };
        let record = match log_record(o, map) {
            Mapped::Log(record) => record,
            Mapped::Late(r) => {
                return Err(OfflineError::Late {
                    t: r.t(),
                    sensor: r.sensor(),
                });
            }
        };
        if let LogRecord::Trajectory(rec) = &record {
            trajectory(&rec.trajectory);
            count += 1;
        }
        if let Some(log) = log {
            // Offline there is no real-time constraint: wait for room instead of dropping.
            log.send(record, None)
                .map_err(|source| OfflineError::LogWriter { source })?;
        }
    }
    Ok(count)
}
