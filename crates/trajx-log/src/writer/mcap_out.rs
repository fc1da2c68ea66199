//! The `mcap` writer of one open file, called on the writer thread itself or, with
//! [`LogConfig::compress_thread`](super::LogConfig::compress_thread), on a thread of its own.
//!
//! The `mcap` crate compresses a chunk inside `write_to_known_channel` as the messages stream
//! in (zstd level 1 runs at about 240 MB/s on the report's core), so a writer that both
//! serialises and compresses keeps one core busy for both. On its own thread the `mcap` writer
//! takes batches of messages already serialised (about 256 KiB each, at most two in flight),
//! so an offline batch writer (`trajx-rs replay`) serialises the next batch on one core while
//! the previous one is compressed on the other. The file's bytes are the same either way.
//! With [`LogConfig::zstd_workers`](super::LogConfig::zstd_workers) this thread only frames
//! the messages into the chunk and zstd's workers compress its 2 MiB jobs, so compression
//! spreads over every core (`trajx-rs replay`: 8 MiB chunks, a worker per core).
//! Schemas and channels are registered by a round trip (a handful per file); a write error of
//! the compressing thread shows at the next registration or flush, or when the file is
//! finished.

use std::sync::mpsc::{self, Receiver, SyncSender};
use std::thread::JoinHandle;

use mcap::McapError;
use mcap::records::MessageHeader;

use super::CountingFile;

/// Serialised bytes of messages a batch collects before it goes to the compressing thread.
const BATCH_BYTES: usize = 256 << 10;
/// Batches in flight to the compressing thread (bounds what is buffered).
const BATCHES_IN_FLIGHT: usize = 2;

/// A failed `mcap` call with what it was doing.
pub(super) type Failed = (String, McapError);

/// The `mcap` writer of a file, direct or on its own thread.
pub(super) enum McapOut {
    /// Called on the writer thread.
    Direct(Box<mcap::Writer<CountingFile>>),
    /// On a compressing thread of its own.
    Threaded(Threaded),
}

/// What the compressing thread is asked to do, in order.
enum Op {
    Messages(Batch),
    Schema {
        name: &'static str,
        encoding: &'static str,
        data: &'static str,
        reply: SyncSender<Result<u16, Failed>>,
    },
    Channel {
        schema_id: u16,
        topic: &'static str,
        encoding: &'static str,
        reply: SyncSender<Result<u16, Failed>>,
    },
    Flush(SyncSender<Result<(), Failed>>),
}

/// Messages serialised one after another into `data`, each with its header and end offset.
#[derive(Default)]
struct Batch {
    data: Vec<u8>,
    messages: Vec<(MessageHeader, &'static str, usize)>,
}

/// The writer side of a compressing thread.
pub(super) struct Threaded {
    tx: Option<SyncSender<Op>>,
    handle: Option<JoinHandle<(mcap::Writer<CountingFile>, Option<Failed>)>>,
    batch: Batch,
    spare: Receiver<Batch>,
}

impl McapOut {
    /// `writer` on a compressing thread named `name`.
    ///
    /// # Errors
    /// The thread cannot be spawned.
    pub(super) fn threaded(
        writer: mcap::Writer<CountingFile>,
        name: String,
    ) -> std::io::Result<Self> {
        let (tx, rx) = mpsc::sync_channel::<Op>(BATCHES_IN_FLIGHT);
        let (spare_tx, spare) = mpsc::sync_channel::<Batch>(BATCHES_IN_FLIGHT + 1);
        let handle = std::thread::Builder::new()
            .name(name)
            .spawn(move || compress(writer, &rx, &spare_tx))?;
        Ok(Self::Threaded(Threaded {
            tx: Some(tx),
            handle: Some(handle),
            batch: Batch::default(),
            spare,
        }))
    }

    pub(super) fn add_schema(
        &mut self,
        name: &'static str,
        encoding: &'static str,
        data: &'static str,
    ) -> Result<u16, Failed> {
        match self {
            Self::Direct(w) => w
                .add_schema(name, encoding, data.as_bytes())
                .map_err(|e| ("add schema".to_owned(), e)),
            Self::Threaded(t) => t.round_trip(|reply| Op::Schema {
                name,
                encoding,
                data,
                reply,
            }),
        }
    }

    pub(super) fn add_channel(
        &mut self,
        schema_id: u16,
        topic: &'static str,
        encoding: &'static str,
    ) -> Result<u16, Failed> {
        match self {
            Self::Direct(w) => w
                .add_channel(
                    schema_id,
                    topic,
                    encoding,
                    &std::collections::BTreeMap::new(),
                )
                .map_err(|e| ("add channel".to_owned(), e)),
            Self::Threaded(t) => t.round_trip(|reply| Op::Channel {
                schema_id,
                topic,
                encoding,
                reply,
            }),
        }
    }

    /// Writes one message (threaded: queues it; a failure shows later).
    pub(super) fn write(
        &mut self,
        header: &MessageHeader,
        topic: &'static str,
        data: &[u8],
    ) -> Result<(), Failed> {
        match self {
            Self::Direct(w) => w
                .write_to_known_channel(header, data)
                .map_err(|e| (format!("write message on {topic}"), e)),
            Self::Threaded(t) => {
                t.batch.data.extend_from_slice(data);
                t.batch.messages.push((*header, topic, t.batch.data.len()));
                if t.batch.data.len() >= BATCH_BYTES {
                    t.send_batch();
                }
                Ok(())
            }
        }
    }

    /// Closes the open chunk and hands the bytes to the file (threaded: waits until done).
    pub(super) fn flush(&mut self) -> Result<(), Failed> {
        match self {
            Self::Direct(w) => w.flush().map_err(|e| ("flush".to_owned(), e)),
            Self::Threaded(t) => t.round_trip(Op::Flush),
        }
    }

    /// The `mcap` writer back, everything queued written: to finish the file.
    pub(super) fn into_writer(self) -> Result<mcap::Writer<CountingFile>, Failed> {
        match self {
            Self::Direct(w) => Ok(*w),
            Self::Threaded(mut t) => t.join(),
        }
    }
}

impl Threaded {
    fn send_batch(&mut self) {
        if self.batch.messages.is_empty() {
            return;
        }
        let next = self.spare.try_recv().unwrap_or_default();
        let batch = std::mem::replace(&mut self.batch, next);
        if let Some(tx) = &self.tx {
            // a gone thread reports its error when joined
            let _ = tx.send(Op::Messages(batch));
        }
    }

    fn round_trip<T>(
        &mut self,
        op: impl FnOnce(SyncSender<Result<T, Failed>>) -> Op,
    ) -> Result<T, Failed> {
        self.send_batch();
        let (reply, answer) = mpsc::sync_channel(1);
        let sent = self
            .tx
            .as_ref()
            .is_some_and(|tx| tx.send(op(reply)).is_ok());
        match answer.recv() {
            Ok(r) if sent => r,
            _ => match self.join() {
                Err(failed) => Err(failed),
                Ok(_) => Err((
                    "the compressing thread stopped".to_owned(),
                    McapError::Io(std::io::Error::other("compressing thread gone")),
                )),
            },
        }
    }

    fn join(&mut self) -> Result<mcap::Writer<CountingFile>, Failed> {
        self.send_batch();
        self.tx = None;
        let Some(handle) = self.handle.take() else {
            return Err((
                "the compressing thread was joined before".to_owned(),
                McapError::Io(std::io::Error::other("compressing thread gone")),
            ));
        };
        match handle.join() {
            Ok((_, Some(failed))) => Err(failed),
            Ok((writer, None)) => Ok(writer),
            Err(_) => Err((
                "the compressing thread panicked".to_owned(),
                McapError::Io(std::io::Error::other("compressing thread panicked")),
            )),
        }
    }
}

impl Drop for Threaded {
    fn drop(&mut self) {
        // an abandoned file: stop the thread (its writer's drop then fails on the abandoned file)
        self.tx = None;
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// The compressing thread: writes what comes until the sender is gone. After the first
/// failure it writes nothing more; the failure is the answer to the next round trip (and any
/// later one), and what the thread returns.
fn compress(
    mut w: mcap::Writer<CountingFile>,
    rx: &Receiver<Op>,
    spare: &SyncSender<Batch>,
) -> (mcap::Writer<CountingFile>, Option<Failed>) {
    let mut failed: Option<Failed> = None;
    let mut broken = false;
    while let Ok(op) = rx.recv() {
        match op {
            Op::Messages(mut batch) => {
                if !broken {
                    let mut start = 0;
                    for (header, topic, end) in &batch.messages {
                        if let Err(e) = w.write_to_known_channel(header, &batch.data[start..*end]) {
                            failed = Some((format!("write message on {topic}"), e));
                            broken = true;
                            break;
                        }
                        start = *end;
                    }
                }
                batch.data.clear();
                batch.messages.clear();
                let _ = spare.try_send(batch);
            }
            Op::Schema {
                name,
                encoding,
                data,
                reply,
            } => {
                let r = answer(&mut broken, &mut failed, || {
                    w.add_schema(name, encoding, data.as_bytes())
                        .map_err(|e| ("add schema".to_owned(), e))
                });
                let _ = reply.send(r);
            }
            Op::Channel {
                schema_id,
                topic,
                encoding,
                reply,
            } => {
                let r = answer(&mut broken, &mut failed, || {
                    w.add_channel(
                        schema_id,
                        topic,
                        encoding,
                        &std::collections::BTreeMap::new(),
                    )
                    .map_err(|e| ("add channel".to_owned(), e))
                });
                let _ = reply.send(r);
            }
            Op::Flush(reply) => {
                let r = answer(&mut broken, &mut failed, || {
                    w.flush().map_err(|e| ("flush".to_owned(), e))
                });
                let _ = reply.send(r);
            }
        }
    }
    let failed = broken.then(|| failed.unwrap_or_else(earlier));
    (w, failed)
}

/// The answer to a round trip: `op`'s, or once the thread is broken, the failure.
fn answer<T>(
    broken: &mut bool,
    failed: &mut Option<Failed>,
    op: impl FnOnce() -> Result<T, Failed>,
) -> Result<T, Failed> {
    let r = if *broken {
        Err(failed.take().unwrap_or_else(earlier))
    } else {
        op()
    };
    *broken |= r.is_err();
    r
}

/// What later round trips of a broken compressing thread answer.
fn earlier() -> Failed {
    (
        "an earlier write failed".to_owned(),
        McapError::Io(std::io::Error::other("an earlier write failed")),
    )
}
