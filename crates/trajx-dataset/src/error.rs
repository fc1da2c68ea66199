use std::path::PathBuf;

/// Everything that can go wrong while writing the dataset.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// A file or folder could not be created, written, read or renamed.
    #[error("I/O on {path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The Parquet writer refused the data.
    #[error("Parquet, {table} table, {path}: {source}")]
    Parquet {
        /// The table.
        table: &'static str,
        /// The file being written.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: parquet::errors::ParquetError,
    },
    /// The columns did not form a record batch of the table's schema.
    #[error("cannot assemble the {table} table: {source}")]
    Arrow {
        /// The table.
        table: &'static str,
        /// The underlying error.
        #[source]
        source: arrow_schema::ArrowError,
    },
    /// An id that becomes part of a path (partition value or file name) is not usable.
    #[error("{what} `{value}` cannot name a partition or file: {reason}")]
    InvalidId {
        /// Which id (`site_id`, `recording_id`).
        what: &'static str,
        /// The value.
        value: String,
        /// Why.
        reason: &'static str,
    },
    /// A setting is out of range.
    #[error("dataset setting `{field}` = {value}: {reason}")]
    Config {
        /// The field.
        field: &'static str,
        /// Its value.
        value: String,
        /// Why it is refused.
        reason: &'static str,
    },
    /// The highD-style tables behind the neighbour columns could not be built.
    #[error("highD neighbour columns: {source}")]
    HighD {
        /// The underlying error.
        #[source]
        source: trajx_log::LogError,
    },
    /// A trajectory record's side arrays do not match its samples.
    #[error("trajectory record of track {track_id}: {source}")]
    Record {
        /// The track.
        track_id: u64,
        /// The underlying error.
        #[source]
        source: trajx_log::LogError,
    },
}

impl DatasetError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
}
