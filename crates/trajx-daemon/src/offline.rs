//! The offline run behind `replay`, `demo --offline` and `sim record --track`: recorded raw
//! measurements through the same pipeline as the live daemon, as fast as the CPU allows,
//! deterministic, logged through the same [`crate::record::log_record`]. What fails is an
//! [`OfflineError`] naming the file and the record.

use std::collections::BTreeMap;
use std::path::PathBuf;

use trajx_core::{RawRecord, SensorId, Timestamp, Trajectory};
use trajx_log::{LogError, LogReader, LogRecord, LogSender, RawStream, SendFailure};
use trajx_pipeline::{MapSite, Output};
use trajx_track::SensorMode;

use crate::config::{ConfigError, SiteConfig};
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
    #[error("the configuration stored in {path}: {source}")]
    StoredConfig {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: Box<ConfigError>,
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
        if cfg.is_none()
            && let Some(site) = log.site()
            && let Some(text) = site.entries.get("config_toml")
        {
            cfg = Some(SiteConfig::parse(text).map_err(stored_config(f))?);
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

/// [`OfflineError::StoredConfig`] of file `f`.
fn stored_config(f: &std::path::Path) -> impl FnOnce(ConfigError) -> OfflineError + '_ {
    move |e| OfflineError::StoredConfig {
        path: f.to_path_buf(),
        source: Box::new(e),
    }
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
        if let Some(site) = stream.site()
            && let Some(text) = site.entries.get("config_toml")
        {
            return SiteConfig::parse(text).map(Some).map_err(stored_config(f));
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
    files: std::collections::VecDeque<PathBuf>,
    current: Option<(PathBuf, RawStream)>,
    /// Records read but not yet released, by (time, sensor, arrival).
    held: BTreeMap<(Timestamp, SensorId, u64), RawRecord>,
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

    /// The next record in file order, opening the next file when one ends.
    fn pull(&mut self) -> Option<Result<(PathBuf, RawRecord), OfflineError>> {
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
            match stream.next() {
                Some(Ok(r)) => return Some(Ok((path.clone(), r))),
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

impl Iterator for RecordingStream {
    type Item = Result<RawRecord, OfflineError>;

    fn next(&mut self) -> Option<Result<RawRecord, OfflineError>> {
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
                    let key = (r.t(), r.sensor());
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
pub fn run_offline_streaming(
    cfg: &SiteConfig,
    mode: SensorMode,
    raw: impl IntoIterator<Item = Result<RawRecord, OfflineError>>,
    log: Option<&LogSender>,
    mut progress: impl FnMut(),
    mut trajectory: impl FnMut(&Trajectory),
) -> Result<usize, OfflineError> {
    let (mut pipeline, map) = crate::site::build_pipeline(cfg, mode)?;
    let mut count = 0;
    for r in raw {
        let o = pipeline.push(r?);
        count += collect(o, log, map.as_ref(), &mut trajectory)?;
        progress();
    }
    let o = pipeline.finish();
    count += collect(o, log, map.as_ref(), &mut trajectory)?;
    Ok(count)
}

/// Logs `outputs` and hands over their trajectories: how many.
fn collect(
    outputs: Vec<Output>,
    log: Option<&LogSender>,
    map: Option<&MapSite>,
    trajectory: &mut impl FnMut(&Trajectory),
) -> Result<usize, OfflineError> {
    let mut count = 0;
    for o in outputs {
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
