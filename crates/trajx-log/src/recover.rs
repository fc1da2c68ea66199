//! `mcap recover` for our files: everything readable of a crashed or damaged file, rewritten as
//! a finished, indexed MCAP file.

use std::collections::{BTreeMap, HashMap};
use std::fs::{File, OpenOptions};
use std::io::{BufReader, BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};

use crate::LogError;
use crate::scan::{Damage, Rec, Scanner};

/// Schema and channel definitions by input id.
#[derive(Default)]
struct Defs {
    schemas: HashMap<u16, (String, String, Vec<u8>)>,
    channels: HashMap<u16, (u16, String, String, BTreeMap<String, String>)>,
}

impl Defs {
    /// Keeps `r` if it is a schema or a channel; the id of a channel kept.
    fn take(&mut self, r: Rec) -> Option<u16> {
        match r {
            Rec::Schema {
                id,
                name,
                encoding,
                data,
            } => {
                self.schemas.insert(id, (name, encoding, data));
                None
            }
            Rec::Channel {
                id,
                schema_id,
                topic,
                message_encoding,
                metadata,
            } => {
                self.channels
                    .insert(id, (schema_id, topic, message_encoding, metadata));
                Some(id)
            }
            _ => None,
        }
    }
}

/// What [`recover`] kept and lost.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecoverSummary {
    /// The damaged or unfinished input.
    pub input: PathBuf,
    /// The finished file written.
    pub output: PathBuf,
    /// Size of the input, bytes.
    pub input_bytes: u64,
    /// Messages written to the output.
    pub messages_kept: u64,
    /// Metadata records and attachments written to the output.
    pub metadata_kept: u64,
    /// True when the input had its footer and nothing was skipped (the output then holds every
    /// message of the input).
    pub input_complete: bool,
    /// Why the input was incomplete (where it ends early), if it was.
    pub truncated: Option<String>,
    /// What of the input was skipped (chunks, records, bytes, messages of lost channels).
    pub damage: Damage,
}

impl RecoverSummary {
    /// What was kept and lost, as lines for a person: messages and metadata kept, chunks,
    /// records, messages and bytes lost, where the input ends early, and each damage reason.
    #[must_use]
    pub fn report(&self) -> Vec<String> {
        let d = &self.damage;
        let mut lines = vec![
            format!(
                "kept {} messages and {} metadata records/attachments from {} ({} bytes) in {}",
                self.messages_kept,
                self.metadata_kept,
                self.input.display(),
                self.input_bytes,
                self.output.display()
            ),
            format!(
                "lost {} chunks, {} records, {} messages on lost channels, {} bytes skipped{}",
                d.chunks_skipped,
                d.records_skipped,
                d.messages_unknown_channel,
                d.bytes_skipped,
                if self.input_complete {
                    " (the input was complete)"
                } else {
                    ""
                }
            ),
        ];
        if let Some(t) = &self.truncated {
            lines.push(format!("input ends early: {t}"));
        }
        lines.extend(d.reasons.iter().map(|r| format!("  {r}")));
        lines
    }
}

/// Reads `input` as [`crate::LogReader`] does (every length checked, damaged chunks skipped,
/// reading resumed at the next intact chunk) and writes what it holds to `output` as a finished
/// MCAP file: zstd chunks, message indexes, summary and footer, so that any MCAP reader opens
/// it. Streams: memory is one chunk. `output` must not exist (it is never replaced).
///
/// # Errors
/// [`LogError::Io`] when `input` cannot be read or `output` cannot be created (it exists
/// already, or its folder is not writable), [`LogError::Mcap`] when writing fails.
pub fn recover(input: &Path, output: &Path) -> Result<RecoverSummary, LogError> {
    // opened before the output is created: a missing input leaves no empty output behind
    let file = File::open(input).map_err(|e| LogError::io(input, e))?;
    let out = OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(output)
        .map_err(|e| LogError::io(output, e))?;
    let (summary, out) =
        recover_opened(input, file, output, BufWriter::with_capacity(1 << 20, out))?;
    let file = out
        .into_inner()
        .map_err(|e| LogError::io(output, e.into_error()))?;
    file.sync_all().map_err(|e| LogError::io(output, e))?;
    Ok(summary)
}

/// [`recover`] into a stream the caller created (`output` names it in errors and the
/// summary), such as a [`crate::LogStorage`]'s file: returns the stream, written to the end
/// of the finished file but neither flushed nor synced (the caller's to do, with its
/// errors).
///
/// # Errors
/// As [`recover`].
pub fn recover_into<W: Write + Seek>(
    input: &Path,
    output: &Path,
    out: W,
) -> Result<(RecoverSummary, W), LogError> {
    let file = File::open(input).map_err(|e| LogError::io(input, e))?;
    recover_opened(input, file, output, out)
}

fn recover_opened<W: Write + Seek>(
    input: &Path,
    file: File,
    output: &Path,
    out: W,
) -> Result<(RecoverSummary, W), LogError> {
    let input_bytes = file.metadata().map_err(|e| LogError::io(input, e))?.len();
    let mut scan = Scanner::new(BufReader::with_capacity(1 << 20, file), input_bytes);
    let summary_ids = scan
        .summary_channels()
        .map_err(|e| LogError::io(input, e))?;
    let mcap_err = |what: &str, e| LogError::mcap(output, what, e);
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .profile("")
        .library(concat!("trajx-log/", env!("CARGO_PKG_VERSION"), " recover"))
        .create(out)
        .map_err(|e| mcap_err("create", e))?;

    // Input ids to output ids; the input's summary section as a fallback for definitions in
    // lost chunks.
    let mut defs = Defs::default();
    let mut fallback = Defs::default();
    for r in summary_ids {
        fallback.take(r);
    }
    let mut schema_out: HashMap<u16, u16> = HashMap::new();
    let mut channel_out: HashMap<u16, u16> = HashMap::new();
    let mut messages_kept = 0u64;
    let mut metadata_kept = 0u64;
    while let Some(r) = scan.next_record().map_err(|e| LogError::io(input, e))? {
        match r {
            r @ Rec::Schema { .. } => {
                defs.take(r);
            }
            r @ Rec::Channel { .. } => {
                if let Some(id) = defs.take(r) {
                    channel_out.remove(&id);
                }
            }
            Rec::Message {
                channel_id,
                sequence,
                log_time,
                publish_time,
                data,
            } => {
                let out_id = if let Some(&o) = channel_out.get(&channel_id) {
                    o
                } else {
                    let def = defs
                        .channels
                        .get(&channel_id)
                        .or_else(|| fallback.channels.get(&channel_id))
                        .cloned();
                    let Some((schema_id, topic, enc, meta)) = def else {
                        scan.damage.messages_unknown_channel += 1;
                        continue;
                    };
                    let out_schema = if schema_id == 0 {
                        0
                    } else if let Some(&s) = schema_out.get(&schema_id) {
                        s
                    } else {
                        let Some((name, senc, sdata)) = defs
                            .schemas
                            .get(&schema_id)
                            .or_else(|| fallback.schemas.get(&schema_id))
                        else {
                            scan.damage.messages_unknown_channel += 1;
                            continue;
                        };
                        let s = w
                            .add_schema(name, senc, sdata)
                            .map_err(|e| mcap_err("add schema", e))?;
                        schema_out.insert(schema_id, s);
                        s
                    };
                    let o = w
                        .add_channel(out_schema, &topic, &enc, &meta)
                        .map_err(|e| mcap_err("add channel", e))?;
                    channel_out.insert(channel_id, o);
                    o
                };
                w.write_to_known_channel(
                    &MessageHeader {
                        channel_id: out_id,
                        sequence,
                        log_time,
                        publish_time,
                    },
                    &data,
                )
                .map_err(|e| mcap_err("write message", e))?;
                messages_kept += 1;
            }
            Rec::Metadata { name, metadata } => {
                w.write_metadata(&Metadata { name, metadata })
                    .map_err(|e| mcap_err("write metadata", e))?;
                metadata_kept += 1;
            }
            Rec::Attachment {
                log_time,
                create_time,
                name,
                media_type,
                data,
            } => {
                w.attach(&mcap::Attachment {
                    log_time,
                    create_time,
                    name,
                    media_type,
                    data: std::borrow::Cow::Owned(data),
                })
                .map_err(|e| mcap_err("write attachment", e))?;
                metadata_kept += 1;
            }
        }
    }
    w.finish().map_err(|e| mcap_err("finish", e))?;
    let out = w.into_inner();
    let summary = RecoverSummary {
        input: input.to_path_buf(),
        output: output.to_path_buf(),
        input_bytes,
        messages_kept,
        metadata_kept,
        input_complete: scan.saw_footer() && scan.damage.is_clean(),
        truncated: scan.truncated.clone(),
        damage: scan.damage.clone(),
    };
    tracing::info!(
        input = %input.display(),
        output = %output.display(),
        messages_kept,
        chunks_skipped = summary.damage.chunks_skipped,
        bytes_skipped = summary.damage.bytes_skipped,
        "recovered"
    );
    Ok((summary, out))
}
