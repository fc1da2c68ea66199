//! Creating a log file without ever replacing one.

use std::fs::{File, OpenOptions};
use std::io::ErrorKind;
use std::path::{Path, PathBuf};

use crate::LogError;

/// How many suffixed names [`create_new_log_file`] tries after the plain one.
const MAX_SUFFIX: u32 = 999;

/// Creates `dir/name` with `create_new`, never replacing a file: when the name is taken (a
/// writer restarted within the same second as the previous one, after a crash) the name gets a
/// suffix before `.mcap`: `_001`, `_002`, … (which sorts after the taken name, so a
/// recording's files stay in opening order).
///
/// # Errors
/// [`LogError::Io`] when the file cannot be created, or every suffix up to `_999` is taken.
pub fn create_new_log_file(dir: &Path, name: &str) -> Result<(PathBuf, File), LogError> {
    let stem = name.strip_suffix(".mcap").unwrap_or(name);
    let mut path = dir.join(name);
    for k in 0..=MAX_SUFFIX {
        if k > 0 {
            path = dir.join(format!("{stem}_{k:03}.mcap"));
        }
        match OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(f) => {
                if k > 0 {
                    tracing::warn!(taken = name, path = %path.display(),
                        "log file name taken (restart within the same second?); using a suffix");
                }
                return Ok((path, f));
            }
            Err(e) if e.kind() == ErrorKind::AlreadyExists => {}
            Err(e) => return Err(LogError::io(&path, e)),
        }
    }
    Err(LogError::io(
        path,
        std::io::Error::new(
            ErrorKind::AlreadyExists,
            format!("{name} and its suffixes _001 to _{MAX_SUFFIX} all exist"),
        ),
    ))
}
