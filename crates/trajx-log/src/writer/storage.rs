//! Where a writer's files go: the file system by default, or a stand-in (a test's disk that
//! fills up and is freed again).

use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::LogError;

/// Buffer in front of a log file on disk, bytes.
const FILE_BUFFER_BYTES: usize = 256 * 1024;

/// An open log file: the stream the MCAP writer writes (buffered as the storage sees fit).
pub trait LogFile: Write + Seek + Send {
    /// Writes out what is buffered and syncs the file to its device (once, when the file is
    /// finished).
    ///
    /// # Errors
    /// The I/O error of writing or syncing.
    fn sync_all(&mut self) -> std::io::Result<()>;

    /// A second handle on the file, with which another thread syncs what was written so far
    /// to the device while writing goes on ([`crate::LogConfig::writeback_bytes`]); `None`
    /// (the default) when the file has none.
    fn sync_handle(&self) -> Option<File> {
        None
    }
}

impl LogFile for BufWriter<File> {
    fn sync_all(&mut self) -> std::io::Result<()> {
        self.flush()?;
        self.get_ref().sync_all()
    }

    fn sync_handle(&self) -> Option<File> {
        self.get_ref().try_clone().ok()
    }
}

/// Creates a writer's files ([`crate::LogConfig::storage`]).
pub trait LogStorage: Send + Sync + std::fmt::Debug {
    /// Creates the file `name` in `dir`, never replacing one; returns its path and stream.
    ///
    /// # Errors
    /// [`LogError::Io`] naming the file when it cannot be created.
    fn create(&self, dir: &Path, name: &str) -> Result<(PathBuf, Box<dyn LogFile>), LogError>;
}

/// Files on disk ([`crate::create_new_log_file`]: a taken name gets a suffix), behind a
/// 256 KiB buffer. The default storage.
#[derive(Debug, Clone, Copy, Default)]
pub struct FileSystem;

impl FileSystem {
    /// The shared default.
    #[must_use]
    pub fn shared() -> Arc<dyn LogStorage> {
        Arc::new(Self)
    }
}

impl LogStorage for FileSystem {
    fn create(&self, dir: &Path, name: &str) -> Result<(PathBuf, Box<dyn LogFile>), LogError> {
        let (path, file) = crate::create_new_log_file(dir, name)?;
        Ok((
            path,
            Box::new(BufWriter::with_capacity(FILE_BUFFER_BYTES, file)),
        ))
    }
}

/// What the writer does after a write error, such as a full disk
/// ([`crate::LogConfig::retry`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RetryPolicy {
    /// Delay before the first new file is tried, seconds (0: on the next record).
    pub initial_secs: f64,
    /// Longest delay between two tries, seconds (the delay doubles up to it).
    pub max_secs: f64,
}

impl Default for RetryPolicy {
    fn default() -> Self {
        Self {
            initial_secs: 1.0,
            max_secs: 60.0,
        }
    }
}

/// One write error of a writer with a [`RetryPolicy`]: the file it stopped, and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WriteFailure {
    /// The file abandoned (kept unfinished when it holds data: its chunks up to the error
    /// are readable, and `trajx-rs recover` finishes it; removed when empty), or the one
    /// that could not be created.
    pub path: PathBuf,
    /// The error, with its root cause in plain words (e.g. "No space left on device (os
    /// error 28)").
    pub error: String,
    /// Whether the cause was a full disk (`ErrorKind::StorageFull`, raw OS error 28).
    pub disk_full: bool,
}

/// A disk that can be made full: files on disk ([`crate::create_new_log_file`]), unbuffered,
/// whose creation and writes fail with the operating system's "No space left on device" (raw
/// OS error 28, `ErrorKind::StorageFull`) while the switch is on. For tests and drills of
/// what a writer does on a full disk, without root and without filling a real one.
#[derive(Debug, Clone, Default)]
pub struct DiskFullSwitch {
    full: Arc<std::sync::atomic::AtomicBool>,
    refused: Arc<std::sync::atomic::AtomicU64>,
}

impl DiskFullSwitch {
    /// A disk with space.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Makes the disk full (`true`) or frees it (`false`); open files see it at once.
    pub fn set_full(&self, full: bool) {
        self.full.store(full, std::sync::atomic::Ordering::Relaxed);
    }

    /// Writes and creations refused so far because the disk was full.
    #[must_use]
    pub fn refused(&self) -> u64 {
        self.refused.load(std::sync::atomic::Ordering::Relaxed)
    }

    fn check(&self) -> std::io::Result<()> {
        if self.full.load(std::sync::atomic::Ordering::Relaxed) {
            self.refused
                .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            return Err(std::io::Error::from_raw_os_error(28));
        }
        Ok(())
    }
}

/// A file of a [`DiskFullSwitch`].
struct SwitchedFile {
    file: File,
    disk: DiskFullSwitch,
}

impl Write for SwitchedFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.disk.check()?;
        self.file.write(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

impl Seek for SwitchedFile {
    fn seek(&mut self, to: std::io::SeekFrom) -> std::io::Result<u64> {
        self.file.seek(to)
    }
}

impl LogFile for SwitchedFile {
    fn sync_all(&mut self) -> std::io::Result<()> {
        self.disk.check()?;
        self.file.sync_all()
    }
}

impl LogStorage for DiskFullSwitch {
    fn create(&self, dir: &Path, name: &str) -> Result<(PathBuf, Box<dyn LogFile>), LogError> {
        self.check().map_err(|e| LogError::Io {
            path: dir.join(name),
            source: e,
        })?;
        let (path, file) = crate::create_new_log_file(dir, name)?;
        let disk = self.clone();
        Ok((path, Box::new(SwitchedFile { file, disk })))
    }
}

/// A disk that can stall: files on disk ([`crate::create_new_log_file`]), unbuffered, whose
/// creation and writes block while the switch is on and go on where they were once it is
/// released (a hung network mount, a device retrying for minutes). For tests and drills of
/// what a writer's producers do while the writer thread cannot write.
#[derive(Debug, Clone, Default)]
pub struct DiskStallSwitch {
    stalled: Arc<(std::sync::Mutex<bool>, std::sync::Condvar)>,
    blocked: Arc<std::sync::atomic::AtomicU64>,
}

impl DiskStallSwitch {
    /// A disk that writes.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Stalls the disk (`true`) or releases it (`false`): blocked writes go on at once.
    pub fn set_stalled(&self, stalled: bool) {
        let (lock, cv) = &*self.stalled;
        *lock
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner) = stalled;
        cv.notify_all();
    }

    /// Writes and creations that found the disk stalled and waited, so far.
    #[must_use]
    pub fn blocked(&self) -> u64 {
        self.blocked.load(std::sync::atomic::Ordering::Relaxed)
    }

    fn wait(&self) {
        let (lock, cv) = &*self.stalled;
        let mut stalled = lock
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if *stalled {
            self.blocked
                .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
        while *stalled {
            stalled = cv
                .wait(stalled)
                .unwrap_or_else(std::sync::PoisonError::into_inner);
        }
    }
}

/// A file of a [`DiskStallSwitch`].
struct StallingFile {
    file: File,
    disk: DiskStallSwitch,
}

impl Write for StallingFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.disk.wait();
        self.file.write(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

impl Seek for StallingFile {
    fn seek(&mut self, to: std::io::SeekFrom) -> std::io::Result<u64> {
        self.file.seek(to)
    }
}

impl LogFile for StallingFile {
    fn sync_all(&mut self) -> std::io::Result<()> {
        self.disk.wait();
        self.file.sync_all()
    }
}

impl LogStorage for DiskStallSwitch {
    fn create(&self, dir: &Path, name: &str) -> Result<(PathBuf, Box<dyn LogFile>), LogError> {
        self.wait();
        let (path, file) = crate::create_new_log_file(dir, name)?;
        let disk = self.clone();
        Ok((path, Box::new(StallingFile { file, disk })))
    }
}
