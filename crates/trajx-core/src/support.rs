//! Locating the workspace's shared, third-party test data and the test Python.
//!
//! Tests across the workspace read real data from `../shared/data` (next to the checkout) and run
//! independent checks in the Python that `make setup` creates. These functions find both and,
//! when they are missing, return an error that says what is missing and how to get it, so a test
//! fails loudly instead of passing without its data.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};

/// A test resource that is not where it should be.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum MissingResource {
    /// A file or folder of the shared third-party data.
    #[error(
        "shared test data {path} is missing: the tests read real third-party data from \
         ../shared/data beside the checkout (or from $TRAJX_SHARED_DATA); provide it there"
    )]
    SharedData {
        /// Where it was looked for.
        path: PathBuf,
    },
    /// The Python interpreter with the test packages.
    #[error(
        "test Python {path} is missing: run `make setup` (it creates .venv with the packages in \
         scripts/requirements.txt), or point $TRAJX_PYTHON at a Python that has them"
    )]
    Python {
        /// Where it was looked for.
        path: PathBuf,
    },
}

/// The workspace root (the folder of the top-level `Cargo.toml`).
#[must_use]
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .nth(2)
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
}

/// The path of `rel` inside the shared data folder (`$TRAJX_SHARED_DATA`, else
/// `<workspace>/../shared/data`).
///
/// # Errors
/// [`MissingResource::SharedData`] when it does not exist.
pub fn shared_data(rel: &str) -> Result<PathBuf, MissingResource> {
    let base = std::env::var_os("TRAJX_SHARED_DATA")
        .map_or_else(|| workspace_root().join("../shared/data"), PathBuf::from);
    let path = base.join(rel);
    if path.exists() {
        Ok(path)
    } else {
        Err(MissingResource::SharedData { path })
    }
}

/// The path of `rel` inside the workspace's `fixtures/` folder (no existence check needed for
/// files the tests write; use [`Path::exists`] for those they read).
#[must_use]
pub fn fixture(rel: &str) -> PathBuf {
    workspace_root().join("fixtures").join(rel)
}

/// The Python interpreter for independent checks (`$TRAJX_PYTHON`, else `<workspace>/.venv`).
///
/// # Errors
/// [`MissingResource::Python`] when it does not exist.
pub fn test_python() -> Result<PathBuf, MissingResource> {
    let path = std::env::var_os("TRAJX_PYTHON")
        .map_or_else(|| workspace_root().join(".venv/bin/python"), PathBuf::from);
    if path.exists() {
        Ok(path)
    } else {
        Err(MissingResource::Python { path })
    }
}

/// A check run in the test Python that could not give its answer.
#[derive(Debug, thiserror::Error)]
pub enum PythonCheckError {
    /// The interpreter is not there.
    #[error(transparent)]
    Missing(#[from] MissingResource),
    /// It could not be started.
    #[error("cannot start the test Python {path}: {source}")]
    Spawn {
        /// The interpreter.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The script failed (an assertion of the independent reader, an exception).
    #[error("the Python check exited with {status}: {stderr}")]
    Failed {
        /// Its exit status.
        status: std::process::ExitStatus,
        /// Its standard error.
        stderr: String,
    },
}

/// Runs `script` (`python -c script args...`) in the test Python ([`test_python`]) and
/// returns its standard output (lossily decoded): the independent readers' checks of our
/// files (the PyPI `mcap` reader and others) go through here.
///
/// # Errors
/// [`PythonCheckError`]: no interpreter, it cannot start, or the script exits non-zero (its
/// standard error in the error).
pub fn run_test_python<A: AsRef<OsStr>>(
    script: &str,
    args: impl IntoIterator<Item = A>,
) -> Result<String, PythonCheckError> {
    let path = test_python()?;
    let out = std::process::Command::new(&path)
        .arg("-c")
        .arg(script)
        .args(args)
        .output()
        .map_err(|source| PythonCheckError::Spawn {
            path: path.clone(),
            source,
        })?;
    if !out.status.success() {
        return Err(PythonCheckError::Failed {
            status: out.status,
            stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        });
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_data_names_the_path() {
        let e = shared_data("no/such/file.bin").unwrap_err();
        assert!(e.to_string().contains("no/such/file.bin"), "{e}");
    }

    #[test]
    fn a_failing_python_check_carries_its_stderr() {
        let e = run_test_python("import sys; sys.exit('no such reader')", ["x"]).unwrap_err();
        assert!(e.to_string().contains("no such reader"), "{e}");
        let out = run_test_python("import sys; print(sys.argv[1])", ["arg"]).unwrap();
        assert_eq!(out.trim(), "arg");
    }

    #[test]
    fn shared_data_is_present() {
        shared_data("README.md").expect("the shared data must be present for the test suite");
    }
}
