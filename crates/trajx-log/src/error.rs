use std::path::PathBuf;

/// Everything that can go wrong while logging, reading or exporting.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// A file or folder could not be created, written or read.
    #[error("I/O on {path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The MCAP library refused a write or a read. The message names the root cause (for an
    /// I/O error the operating system's words, e.g. "No space left on device (os error 28)",
    /// not only the library's "I/O error from writing, or reading a compression stream").
    #[error("MCAP {context} in {path}: {}", root_cause(source))]
    Mcap {
        /// The file.
        path: PathBuf,
        /// What was being done (e.g. "write message on /tracks").
        context: String,
        /// The underlying error.
        #[source]
        source: mcap::McapError,
    },
    /// A record could not be encoded to JSON.
    #[error("cannot encode a {topic} message as JSON: {source}")]
    Encode {
        /// The channel.
        topic: &'static str,
        /// The underlying error.
        #[source]
        source: serde_json::Error,
    },
    /// A logged message could not be decoded into its record type.
    #[error("cannot decode the {topic} message logged at {log_time_ns} ns: {source}")]
    Decode {
        /// The channel.
        topic: String,
        /// Its log time, nanoseconds since the epoch.
        log_time_ns: u64,
        /// The underlying error.
        #[source]
        source: serde_json::Error,
    },
    /// MCAP log times are unsigned: a record before the Unix epoch cannot be logged.
    #[error("{topic} record at {t_ns} ns lies before the Unix epoch; MCAP log times are unsigned")]
    NegativeTime {
        /// The channel.
        topic: &'static str,
        /// The offending time, nanoseconds.
        t_ns: i64,
    },
    /// JSON has no NaN or infinity: a raw record with such a value would not replay bit for bit.
    #[error("{topic} record at {t_ns} ns has a non-finite {field} ({value}); JSON cannot carry it")]
    NonFinite {
        /// The channel.
        topic: &'static str,
        /// The record's time, nanoseconds.
        t_ns: i64,
        /// Which field.
        field: &'static str,
        /// The value.
        value: f64,
    },
    /// Per-sample side arrays of a trajectory record do not match its samples.
    #[error("trajectory {track_id}: {what} has {got} entries for {expected} samples")]
    LengthMismatch {
        /// The track.
        track_id: u64,
        /// Which array.
        what: &'static str,
        /// Entries given.
        got: usize,
        /// Samples in the trajectory.
        expected: usize,
    },
    /// A trajectory without samples has no time to be logged at.
    #[error("trajectory {track_id} has no samples")]
    EmptyTrajectory {
        /// The track.
        track_id: u64,
    },
    /// A configuration value is out of range.
    #[error("invalid configuration: {field} = {value}: {reason}")]
    Config {
        /// Which field.
        field: &'static str,
        /// Its value, printed.
        value: String,
        /// Why it is refused.
        reason: &'static str,
    },
    /// An application channel ([`crate::CustomRecord`]) uses the topic or schema name of one
    /// of trajx-log's own channels, or a topic another application channel registered with a
    /// different schema.
    #[error("custom channel {topic}: {reason}")]
    CustomChannel {
        /// The topic.
        topic: &'static str,
        /// Why it is refused.
        reason: &'static str,
    },
    /// The writer thread is gone (finished, or it stopped after an error).
    #[error("the log writer thread has stopped; the record was not logged")]
    WriterGone,
    /// The writer thread panicked (a bug: it never panics on input).
    #[error("the log writer thread panicked")]
    WriterPanicked,
    /// A message's channel is not one of ours or has no JSON encoding.
    #[error("message on {topic} has encoding {encoding:?}, expected json")]
    NotJson {
        /// The channel.
        topic: String,
        /// Its message encoding.
        encoding: String,
    },
}

/// The innermost error of `e`'s source chain, in its own words.
fn root_cause(e: &mcap::McapError) -> String {
    let mut cause: &dyn std::error::Error = e;
    while let Some(next) = cause.source() {
        cause = next;
    }
    if let mcap::McapError::Io(io) = e {
        return io.to_string();
    }
    cause.to_string()
}

impl LogError {
    /// The I/O error at the root of this error, if any (disk full: `ErrorKind::StorageFull`,
    /// raw OS error 28).
    #[must_use]
    pub fn io_cause(&self) -> Option<&std::io::Error> {
        match self {
            Self::Io { source, .. }
            | Self::Mcap {
                source: mcap::McapError::Io(source),
                ..
            } => Some(source),
            _ => None,
        }
    }

    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }

    pub(crate) fn mcap(
        path: impl Into<PathBuf>,
        context: impl Into<String>,
        source: mcap::McapError,
    ) -> Self {
        Self::Mcap {
            path: path.into(),
            context: context.into(),
            source,
        }
    }
}
