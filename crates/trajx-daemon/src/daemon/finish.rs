//! The end of a run's recording: the MCAP writer is finished with a bounded wait, so a disk
//! that stopped answering (a hung network mount, a device retrying for minutes) cannot hold
//! the shutdown for ever (issue 22: "the exit summary is always printed").
//!
//! [`trajx_log::LogWriter::finish`] writes what is queued, the file's summary and footer,
//! syncs it and joins the writer thread: on a hung disk it never returns. It runs on a thread
//! of its own, and the daemon waits for it at most `output.finish_wait_max_secs` of wall-clock
//! time. A plain thread, not the async runtime's blocking pool: a runtime waits for its
//! blocking tasks when it shuts down, so `trajx-rs run` would hang in its last line instead.
//! The wait is wall-clock time (a blocking wait on a channel), so under a paused tokio clock
//! it holds virtual time instead of running out at once.
//!
//! When the wait runs out, the daemon names in its summary ([`UnfinishedRecording`]) and a
//! log line the file left unfinished (its chunks up to the hang are readable, `trajx-rs
//! recover` finishes a copy) and the records still queued, and returns. The abandoned thread
//! goes on where it stopped: should the disk come back before the process ends, it still
//! finishes the file. The files the run created are known without the writer's own summary:
//! the daemon's storage (`salvage.rs`) notes each one as it is created.

use std::path::PathBuf;
use std::time::Duration;

use trajx_log::{LogError, LogWriter, WriteSummary};

/// The recording was not finished at shutdown: the writer did not finish within
/// `output.finish_wait_max_secs` (the disk did not answer).
#[derive(Debug, Clone, PartialEq)]
pub struct UnfinishedRecording {
    /// The file the writer was writing (the last one it created), left unfinished; `None`
    /// when it had created none.
    pub path: Option<PathBuf>,
    /// Records queued for the writer when the daemon gave up: not written.
    pub unwritten_records: u64,
    /// How long the daemon waited, seconds.
    pub waited_secs: f64,
}

/// How the writer's finish ended.
pub(super) enum Finished {
    /// It returned (its summary, or why the file could not be finished).
    Done(Result<WriteSummary, LogError>),
    /// It did not return within the wait.
    TimedOut,
}

/// Finishes `writer` on a thread of its own, waiting at most `max_wait` (wall-clock time).
pub(super) async fn finish_within(writer: LogWriter, max_wait: Duration) -> Finished {
    let (tx, rx) = std::sync::mpsc::sync_channel(1);
    let spawned = std::thread::Builder::new()
        .name("trajx-log-finish".into())
        .spawn(move || {
            let _ = tx.send(writer.finish());
        });
    if let Err(e) = spawned {
        // the writer went with the closure: its thread finishes the file once every sender
        // is gone, unobserved
        tracing::error!(error = %e, "cannot start a thread to finish the MCAP writer");
        return Finished::TimedOut;
    }
    match tokio::task::spawn_blocking(move || rx.recv_timeout(max_wait)).await {
        Ok(Ok(result)) => Finished::Done(result),
        // the finishing thread panicked
        Ok(Err(std::sync::mpsc::RecvTimeoutError::Disconnected)) => {
            Finished::Done(Err(LogError::WriterPanicked))
        }
        Ok(Err(std::sync::mpsc::RecvTimeoutError::Timeout)) | Err(_) => Finished::TimedOut,
    }
}
