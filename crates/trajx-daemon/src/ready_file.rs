//! The ready file (`trajx-rs run --ready-file`): the daemon's bound addresses as JSON, for
//! tools and tests that start it on port 0 (`trajx-rs sim stream --ready` reads it).
//!
//! ```text
//! {"radars": {"<id>": "<ip:port>", ...}, "cameras": {...}, "foxglove_ws": "<ip:port>" | null}
//! ```

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use trajx_core::SensorId;

use crate::Ready;

/// Errors of reading and writing a ready file; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum ReadyFileError {
    /// The file could not be read or written.
    #[error("cannot {action} the ready file {path}: {source}")]
    Io {
        /// `read` or `write`.
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not JSON.
    #[error("the ready file {path} is not JSON: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The parser's error.
        #[source]
        source: serde_json::Error,
    },
    /// An entry that is not what it should be.
    #[error("ready file {path}: `{key}`: {detail}")]
    Entry {
        /// The file.
        path: PathBuf,
        /// The key (`radars`, `cameras.<id>`, ...).
        key: String,
        /// What is wrong.
        detail: String,
    },
}

impl Ready {
    /// The ready file's JSON.
    #[must_use]
    pub fn to_json(&self) -> String {
        let addrs = |v: &[(SensorId, SocketAddr)]| -> BTreeMap<String, String> {
            v.iter()
                .map(|(id, a)| (id.0.to_string(), a.to_string()))
                .collect()
        };
        serde_json::json!({
            "radars": addrs(&self.radars),
            "cameras": addrs(&self.cameras),
            "foxglove_ws": self.foxglove_ws.map(|a| a.to_string()),
        })
        .to_string()
    }

    /// Writes the ready file.
    ///
    /// # Errors
    /// [`ReadyFileError::Io`].
    pub fn write(&self, path: &Path) -> Result<(), ReadyFileError> {
        std::fs::write(path, self.to_json()).map_err(|source| ReadyFileError::Io {
            action: "write",
            path: path.to_path_buf(),
            source,
        })
    }

    /// Reads a ready file.
    ///
    /// # Errors
    /// When it cannot be read, is not JSON, or an entry is not a sensor id with a socket
    /// address; the error names the file and the entry.
    pub fn read(path: &Path) -> Result<Self, ReadyFileError> {
        let text = std::fs::read_to_string(path).map_err(|source| ReadyFileError::Io {
            action: "read",
            path: path.to_path_buf(),
            source,
        })?;
        let v: serde_json::Value =
            serde_json::from_str(&text).map_err(|source| ReadyFileError::Json {
                path: path.to_path_buf(),
                source,
            })?;
        let bad = |key: String, detail: String| ReadyFileError::Entry {
            path: path.to_path_buf(),
            key,
            detail,
        };
        let parse = |key: &str| -> Result<Vec<(SensorId, SocketAddr)>, ReadyFileError> {
            let map: BTreeMap<String, String> = serde_json::from_value(v[key].clone())
                .map_err(|e| bad(key.to_owned(), e.to_string()))?;
            map.into_iter()
                .map(|(id, a)| {
                    let sensor = id
                        .parse()
                        .map_err(|_| bad(key.to_owned(), format!("`{id}` is not a sensor id")))?;
                    let addr = a.parse().map_err(|_| {
                        bad(
                            format!("{key}.{id}"),
                            format!("`{a}` is not a socket address"),
                        )
                    })?;
                    Ok((SensorId(sensor), addr))
                })
                .collect()
        };
        let foxglove_ws = match v.get("foxglove_ws").and_then(serde_json::Value::as_str) {
            Some(a) => Some(a.parse().map_err(|_| {
                bad(
                    "foxglove_ws".into(),
                    format!("`{a}` is not a socket address"),
                )
            })?),
            None => None,
        };
        Ok(Self {
            radars: parse("radars")?,
            cameras: parse("cameras")?,
            foxglove_ws,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ready_file_reads_back() {
        let dir = tempfile::tempdir().expect("temporary folder");
        let path = dir.path().join("ready.json");
        let ready = Ready {
            radars: vec![(SensorId(2), "127.0.0.1:4000".parse().expect("address"))],
            cameras: vec![(SensorId(1), "127.0.0.1:4001".parse().expect("address"))],
            foxglove_ws: None,
        };
        ready.write(&path).expect("write");
        let back = Ready::read(&path).expect("read");
        assert_eq!(back.radars, ready.radars);
        assert_eq!(back.cameras, ready.cameras);
        assert_eq!(back.foxglove_ws, None);
    }
}
