//! The run's storage: it notes every file the writer creates (the run's summary names them
//! even when the writer never returns its own, see `finish.rs`) and finishes the files a write
//! error left unfinished (issue 22: a full disk).
//!
//! After a write error (a full disk) the writer abandons its file: the chunks written up to
//! the error are on disk, but the file has no summary, index or footer, so readers that need
//! them (the PyPI `mcap` reader's summary, Foxglove's seeking) see a crashed file. Once a new
//! file can be created (the disk answers again and the writer resumes), each earlier file that
//! was never finished is rewritten by trajx-log's recovery ([`trajx_log::recover_into`]: every
//! intact chunk kept, the torn tail skipped) into a hidden file next to it
//! (`.<name>.salvage`, created through the same storage, so a disk that is full again refuses
//! it), synced, and renamed over it, on a thread of its own: the writer never waits for it.
//! What was kept and lost is logged and listed in the run's summary
//! ([`crate::RunSummary::salvaged`]) and counted in `/diagnostics` (`log.salvaged_files`,
//! `log.salvage_failures`, gauge `log.unfinished_files`). A salvage that fails (the disk full
//! again) removes its hidden file and leaves the original as it was, to be tried again at the
//! next file created and at shutdown, once the writer has finished (the disk answered):
//! [`RunStorage::salvage_pending`], waited for at most `output.finish_wait_max_secs`.
//!
//! A file counts as finished when its storage stream was synced ([`LogFile::sync_all`]), which
//! the writer does only once the file's summary and footer are written; an abandoned file
//! never is (its writes fail from the error on).

use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::time::Duration;

use trajx_log::{LogError, LogFile, LogStorage, RecoverSummary};

/// Where a created file stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    /// Being written, or abandoned and not (yet) salvaged.
    Open,
    /// Its salvage is running.
    Salvaging,
    /// Finished: by the writer, or salvaged.
    Finished,
}

#[derive(Debug)]
struct Created {
    path: PathBuf,
    /// Set by the stream when the writer synced it (the file is finished).
    synced: Arc<AtomicBool>,
    state: State,
}

impl Created {
    /// Abandoned by the writer and not finished since (an empty abandoned file is removed).
    fn unfinished(&self) -> bool {
        self.state == State::Open && !self.synced.load(Ordering::Relaxed) && self.path.exists()
    }
}

#[derive(Debug, Default)]
struct Files {
    created: Vec<Created>,
    /// Salvages running.
    running: usize,
    salvaged: Vec<RecoverSummary>,
    failures: u64,
}

#[derive(Debug)]
struct Shared {
    inner: Arc<dyn LogStorage>,
    files: Mutex<Files>,
    /// Notified when a salvage ends.
    idle: Condvar,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, Files> {
        // every update is one step: a poisoned lock is consistent
        self.files.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// The daemon's storage for its writer (see the module docs).
#[derive(Debug)]
pub(super) struct RunStorage {
    shared: Arc<Shared>,
}

/// What [`RunStorage`] did with the files left unfinished.
#[derive(Debug, Default)]
pub(super) struct SalvageReport {
    /// Files finished, with what was kept and lost.
    pub(super) salvaged: Vec<RecoverSummary>,
    /// Salvages that failed (each leaves its file unfinished until it is tried again).
    pub(super) failures: u64,
    /// Files still unfinished (abandoned after a write error, not salvaged).
    pub(super) unfinished: Vec<PathBuf>,
}

impl RunStorage {
    pub(super) fn new(inner: Arc<dyn LogStorage>) -> Arc<Self> {
        Arc::new(Self {
            shared: Arc::new(Shared {
                inner,
                files: Mutex::new(Files::default()),
                idle: Condvar::new(),
            }),
        })
    }

    /// The files created so far that still exist (an empty file abandoned after a write error
    /// is removed), in the order created.
    pub(super) fn files(&self) -> Vec<PathBuf> {
        let files = self.shared.lock();
        files
            .created
            .iter()
            .filter(|c| c.path.exists())
            .map(|c| c.path.clone())
            .collect()
    }

    /// Starts the salvage of every file left unfinished, each on a thread of its own.
    pub(super) fn salvage_pending(&self) {
        let due: Vec<PathBuf> = {
            let mut files = self.shared.lock();
            let mut due = Vec::new();
            for c in files.created.iter_mut().filter(|c| c.unfinished()) {
                c.state = State::Salvaging;
                due.push(c.path.clone());
            }
            files.running += due.len();
            due
        };
        for path in due {
            let shared = Arc::clone(&self.shared);
            let spawned = std::thread::Builder::new()
                .name("trajx-log-salvage".into())
                .spawn({
                    let path = path.clone();
                    move || salvage_thread(&shared, &path)
                });
            if let Err(e) = spawned {
                tracing::warn!(path = %path.display(), error = %e, "cannot start a thread to finish an unfinished log file");
                ended(&self.shared, &path, Err(()));
            }
        }
    }

    /// Waits (blocking) until no salvage runs, at most `max_wait`; whether none runs.
    pub(super) fn wait_idle(&self, max_wait: Duration) -> bool {
        let files = self.shared.lock();
        let (files, _) = self
            .shared
            .idle
            .wait_timeout_while(files, max_wait, |f| f.running > 0)
            .unwrap_or_else(PoisonError::into_inner);
        files.running == 0
    }

    /// What was salvaged so far, and what is still unfinished.
    pub(super) fn report(&self) -> SalvageReport {
        let files = self.shared.lock();
        SalvageReport {
            salvaged: files.salvaged.clone(),
            failures: files.failures,
            unfinished: files
                .created
                .iter()
                .filter(|c| c.unfinished_or_salvaging())
                .map(|c| c.path.clone())
                .collect(),
        }
    }

    /// Counts for the health report: files salvaged, salvages failed, files unfinished now
    /// (the one being written excepted).
    pub(super) fn counts(&self) -> (u64, u64, u64) {
        let files = self.shared.lock();
        let n = files.created.len();
        let unfinished = files
            .created
            .iter()
            .take(n.saturating_sub(1))
            .filter(|c| c.unfinished_or_salvaging())
            .count();
        (
            files.salvaged.len() as u64,
            files.failures,
            unfinished as u64,
        )
    }
}

impl Created {
    fn unfinished_or_salvaging(&self) -> bool {
        self.state == State::Salvaging || self.unfinished()
    }
}

impl LogStorage for RunStorage {
    fn create(&self, dir: &Path, name: &str) -> Result<(PathBuf, Box<dyn LogFile>), LogError> {
        let (path, file) = self.shared.inner.create(dir, name)?;
        let synced = Arc::new(AtomicBool::new(false));
        // the disk answers again: the files left unfinished before this one are finished now
        self.salvage_pending();
        self.shared.lock().created.push(Created {
            path: path.clone(),
            synced: Arc::clone(&synced),
            state: State::Open,
        });
        Ok((
            path,
            Box::new(Watched {
                inner: file,
                synced,
            }),
        ))
    }
}

/// A writer's stream that notes when it was synced (its file finished).
struct Watched {
    inner: Box<dyn LogFile>,
    synced: Arc<AtomicBool>,
}

impl Write for Watched {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.inner.write(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

impl Seek for Watched {
    fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
        self.inner.seek(to)
    }
}

impl LogFile for Watched {
    fn sync_all(&mut self) -> std::io::Result<()> {
        self.inner.sync_all()?;
        self.synced.store(true, Ordering::Relaxed);
        Ok(())
    }
}

fn salvage_thread(shared: &Shared, path: &Path) {
    match salvage(&*shared.inner, path) {
        Ok(s) => {
            tracing::warn!(
                path = %path.display(),
                messages_kept = s.messages_kept,
                chunks_lost = s.damage.chunks_skipped,
                records_lost = s.damage.records_skipped,
                bytes_lost = s.damage.bytes_skipped,
                ends_early = s.truncated.as_deref().unwrap_or_default(),
                "finished the log file a write error left unfinished (its intact chunks kept, \
                 with a summary and index; what the writer had not yet written out at the \
                 error never reached the disk)"
            );
            ended(shared, path, Ok(s));
        }
        Err(e) => {
            tracing::warn!(
                path = %path.display(),
                error = %e,
                "cannot finish the log file a write error left unfinished (it stays as it is; \
                 tried again with the next file and at shutdown)"
            );
            ended(shared, path, Err(()));
        }
    }
}

/// Notes the end of `path`'s salvage.
fn ended(shared: &Shared, path: &Path, result: Result<RecoverSummary, ()>) {
    let mut files = shared.lock();
    files.running = files.running.saturating_sub(1);
    let state = match result {
        Ok(s) => {
            files.salvaged.push(s);
            State::Finished
        }
        Err(()) => {
            files.failures += 1;
            State::Open
        }
    };
    if let Some(c) = files.created.iter_mut().find(|c| c.path == path) {
        c.state = state;
    }
    drop(files);
    shared.idle.notify_all();
}

/// Rewrites the unfinished `path` as a finished file: recovered into `.<name>.salvage` next
/// to it (created by `storage`), synced, renamed over it. On an error the hidden file is
/// removed and `path` is as it was.
fn salvage(storage: &dyn LogStorage, path: &Path) -> Result<RecoverSummary, LogError> {
    let dir = path.parent().unwrap_or_else(|| Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let (tmp, file) = storage.create(dir, &format!(".{name}.salvage"))?;
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| LogError::Io { path, source }
    };
    let result = (|| {
        let (mut summary, out) =
            trajx_log::recover_into(path, &tmp, BufWriter::with_capacity(1 << 20, file))?;
        let mut file = out.into_inner().map_err(|e| io(&tmp)(e.into_error()))?;
        file.sync_all().map_err(io(&tmp))?;
        drop(file);
        std::fs::rename(&tmp, path).map_err(io(path))?;
        summary.output = path.to_path_buf();
        Ok(summary)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}
