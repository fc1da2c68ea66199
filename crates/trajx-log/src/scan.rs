//! Damage-tolerant MCAP scanning: record by record, every length checked against what the file
//! (or the record around it) can hold before anything is allocated or read.
//!
//! A record whose length runs past the end of the file, an unknown opcode, or a chunk whose
//! decompression or CRC fails is skipped and counted in [`Damage`]; scanning then goes on at the
//! next record when the damaged chunk's own fields are consistent, or else at the next byte
//! where a chunk that decompresses and passes its CRC begins (resynchronisation). Messages of
//! intact chunks after a damaged one are therefore still read.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::io::{self, Read, Seek, SeekFrom};

mod open_chunk;

/// The MCAP magic that starts and ends a file.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Largest uncompressed chunk accepted, bytes (1 GiB): a chunk header claiming more is damage.
/// The writer's chunks are [`crate::LogConfig::chunk_size_bytes`] (about a MiB).
pub const MAX_CHUNK_UNCOMPRESSED_BYTES: u64 = 1 << 30;

/// How many damage reasons [`Damage::reasons`] keeps (the count goes on).
pub const MAX_DAMAGE_REASONS: usize = 16;

const OP_HEADER: u8 = 0x01;
const OP_FOOTER: u8 = 0x02;
const OP_SCHEMA: u8 = 0x03;
const OP_CHANNEL: u8 = 0x04;
const OP_MESSAGE: u8 = 0x05;
const OP_CHUNK: u8 = 0x06;
const OP_CHUNK_INDEX: u8 = 0x08;
const OP_ATTACHMENT: u8 = 0x09;
const OP_METADATA: u8 = 0x0C;
const OP_DATA_END: u8 = 0x0F;

/// Footer record plus end magic: opcode, length, summary start, summary offset start, CRC.
const FOOTER_TAIL_BYTES: u64 = 1 + 8 + 20 + 8;

/// What a scan skipped.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Damage {
    /// Chunks read intact.
    pub chunks_read: u64,
    /// Chunks skipped (decompression, CRC or structure failed, or their length ran past the
    /// end of the file).
    pub chunks_skipped: u64,
    /// Records outside chunks skipped (malformed, unknown opcode, length past the end).
    pub records_skipped: u64,
    /// Bytes of the file not read as part of an intact record.
    pub bytes_skipped: u64,
    /// Messages dropped because their channel was never found (defined in a lost chunk).
    pub messages_unknown_channel: u64,
    /// The first [`MAX_DAMAGE_REASONS`] reasons, with their file offsets.
    pub reasons: Vec<String>,
}

impl Damage {
    /// True when nothing was skipped.
    #[must_use]
    pub fn is_clean(&self) -> bool {
        self.chunks_skipped == 0
            && self.records_skipped == 0
            && self.bytes_skipped == 0
            && self.messages_unknown_channel == 0
    }

    pub(crate) fn note(&mut self, reason: String) {
        tracing::debug!(%reason, "damaged log record skipped");
        if self.reasons.len() < MAX_DAMAGE_REASONS {
            self.reasons.push(reason);
        }
    }
}

/// One parsed record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Rec {
    Schema {
        id: u16,
        name: String,
        encoding: String,
        data: Vec<u8>,
    },
    Channel {
        id: u16,
        schema_id: u16,
        topic: String,
        message_encoding: String,
        metadata: BTreeMap<String, String>,
    },
    Message {
        channel_id: u16,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        data: Vec<u8>,
    },
    Metadata {
        name: String,
        metadata: BTreeMap<String, String>,
    },
    Attachment {
        log_time: u64,
        create_time: u64,
        name: String,
        media_type: String,
        data: Vec<u8>,
    },
}

/// What the summary's chunk index says of one chunk.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct ChunkIndex {
    /// File offset of the chunk record.
    pub start: u64,
    /// Length of the chunk record, opcode and length prefix included.
    pub length: u64,
    /// The channels with messages in it (the keys of its message index offsets).
    pub channels: Vec<u16>,
}

impl ChunkIndex {
    fn parse(body: &[u8]) -> Result<Self, String> {
        let mut c = Cur::new(body);
        let _start_time = c.u64()?;
        let _end_time = c.u64()?;
        let start = c.u64()?;
        let length = c.u64()?;
        let offsets = c.bytes32()?;
        let mut m = Cur::new(offsets);
        let mut channels = Vec::new();
        while m.rest() > 0 {
            channels.push(m.u16()?);
            let _offset = m.u64()?;
        }
        Ok(Self {
            start,
            length,
            channels,
        })
    }
}

/// A bounds-checked little-endian cursor over a record body.
struct Cur<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Cur<'a> {
    fn new(b: &'a [u8]) -> Self {
        Self { b, at: 0 }
    }

    fn rest(&self) -> usize {
        self.b.len() - self.at
    }

    fn take(&mut self, n: u64) -> Result<&'a [u8], String> {
        let rest = self.rest();
        match usize::try_from(n) {
            Ok(n) if n <= rest => {
                let s = &self.b[self.at..self.at + n];
                self.at += n;
                Ok(s)
            }
            _ => Err(format!(
                "field of {n} bytes at byte {} of a {}-byte record",
                self.at,
                self.b.len()
            )),
        }
    }

    fn arr<const N: usize>(&mut self) -> Result<[u8; N], String> {
        let s = self.take(N as u64)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        Ok(a)
    }

    fn u16(&mut self) -> Result<u16, String> {
        self.arr().map(u16::from_le_bytes)
    }

    fn u32(&mut self) -> Result<u32, String> {
        self.arr().map(u32::from_le_bytes)
    }

    fn u64(&mut self) -> Result<u64, String> {
        self.arr().map(u64::from_le_bytes)
    }

    fn bytes32(&mut self) -> Result<&'a [u8], String> {
        let n = self.u32()?;
        self.take(u64::from(n))
    }

    fn string(&mut self) -> Result<String, String> {
        let b = self.bytes32()?;
        String::from_utf8(b.to_vec()).map_err(|e| format!("string is not UTF-8: {e}"))
    }

    fn map(&mut self) -> Result<BTreeMap<String, String>, String> {
        let body = self.bytes32()?;
        let mut c = Cur::new(body);
        let mut out = BTreeMap::new();
        while c.rest() > 0 {
            let k = c.string()?;
            let v = c.string()?;
            if out.insert(k.clone(), v).is_some() {
                return Err(format!("duplicate key {k:?} in a map"));
            }
        }
        Ok(out)
    }
}

fn opcode_name(op: u8) -> String {
    let name = match op {
        OP_HEADER => "header",
        OP_FOOTER => "footer",
        OP_SCHEMA => "schema",
        OP_CHANNEL => "channel",
        OP_MESSAGE => "message",
        OP_CHUNK => "chunk",
        0x07 => "message index",
        0x08 => "chunk index",
        OP_ATTACHMENT => "attachment",
        0x0A => "attachment index",
        0x0B => "statistics",
        OP_METADATA => "metadata",
        0x0D => "metadata index",
        0x0E => "summary offset",
        OP_DATA_END => "data end",
        _ => return format!("opcode 0x{op:02x}"),
    };
    name.to_owned()
}

/// Parses one record that the reader uses; `None` for the others (indexes, statistics). With
/// it, how many bytes its fields take, for the records whose fields determine their size
/// (header, schema, channel, metadata, attachment): a longer record length is a lie.
pub(crate) fn parse_record(op: u8, body: &[u8]) -> Result<(Option<Rec>, Option<usize>), String> {
    let mut c = Cur::new(body);
    let rec = match op {
        OP_HEADER => {
            let _profile = c.bytes32()?;
            let _library = c.bytes32()?;
            return Ok((None, Some(c.at)));
        }
        OP_SCHEMA => Rec::Schema {
            id: c.u16()?,
            name: c.string()?,
            encoding: c.string()?,
            data: c.bytes32()?.to_vec(),
        },
        OP_CHANNEL => Rec::Channel {
            id: c.u16()?,
            schema_id: c.u16()?,
            topic: c.string()?,
            message_encoding: c.string()?,
            metadata: c.map()?,
        },
        OP_MESSAGE => {
            let channel_id = c.u16()?;
            let sequence = c.u32()?;
            let log_time = c.u64()?;
            let publish_time = c.u64()?;
            let rest = c.rest() as u64;
            Rec::Message {
                channel_id,
                sequence,
                log_time,
                publish_time,
                data: c.take(rest)?.to_vec(),
            }
        }
        OP_METADATA => Rec::Metadata {
            name: c.string()?,
            metadata: c.map()?,
        },
        OP_ATTACHMENT => {
            let log_time = c.u64()?;
            let create_time = c.u64()?;
            let name = c.string()?;
            let media_type = c.string()?;
            let n = c.u64()?;
            let data = c.take(n)?.to_vec();
            let covered = c.at;
            let crc = c.u32()?;
            if crc != 0 && crc32fast::hash(&body[..covered]) != crc {
                return Err(format!("attachment {name:?} fails its CRC"));
            }
            Rec::Attachment {
                log_time,
                create_time,
                name,
                media_type,
                data,
            }
        }
        _ => return Ok((None, None)),
    };
    let sized = !matches!(rec, Rec::Message { .. });
    Ok((Some(rec), sized.then_some(c.at)))
}

/// Reads at most `limit` bytes of `r` into a vector (no allocation beyond what is produced).
fn read_bounded(mut r: impl Read, limit: u64) -> Result<Vec<u8>, String> {
    let mut out = Vec::with_capacity(usize::try_from(limit.min(1 << 24)).unwrap_or(0));
    r.by_ref()
        .take(limit)
        .read_to_end(&mut out)
        .map_err(|e| format!("decompression failed: {e}"))?;
    Ok(out)
}

/// Fixed part of a chunk body before the compression string: start, end, size, CRC, length.
const CHUNK_FIXED_BYTES: u64 = 8 + 8 + 8 + 4 + 4;

/// Whether `b` (starting at an opcode byte) begins a chunk whose fields agree with each other
/// and with the `avail` bytes left in the file (cheap: no decompression).
fn plausible_chunk(b: &[u8], avail: u64) -> bool {
    let mut c = Cur::new(b);
    let (Ok(op), Ok(len)) = (c.arr::<1>(), c.u64()) else {
        return false;
    };
    if op[0] != OP_CHUNK || len > avail.saturating_sub(9) || len < CHUNK_FIXED_BYTES + 8 {
        return false;
    }
    let (Ok(_), Ok(_), Ok(size), Ok(_), Ok(comp)) =
        (c.u64(), c.u64(), c.u64(), c.u32(), c.bytes32())
    else {
        return false;
    };
    if size > MAX_CHUNK_UNCOMPRESSED_BYTES || !matches!(comp, b"" | b"zstd" | b"lz4") {
        return false;
    }
    c.u64().is_ok_and(|records| {
        Some(records) == len.checked_sub(CHUNK_FIXED_BYTES + comp.len() as u64 + 8)
    })
}

/// Decodes a chunk body into its records: all or nothing.
pub(crate) fn decode_chunk(body: &[u8]) -> Result<Vec<Rec>, String> {
    let mut c = Cur::new(body);
    let _start = c.u64()?;
    let _end = c.u64()?;
    let size = c.u64()?;
    let crc = c.u32()?;
    let comp = c.bytes32()?;
    let n = c.u64()?;
    let data = c.take(n)?;
    if size > MAX_CHUNK_UNCOMPRESSED_BYTES {
        return Err(format!(
            "chunk claims {size} uncompressed bytes (limit {MAX_CHUNK_UNCOMPRESSED_BYTES})"
        ));
    }
    let owned;
    let raw: &[u8] = match comp {
        b"" => data,
        b"zstd" => {
            let dec = zstd::stream::read::Decoder::with_buffer(data)
                .map_err(|e| format!("zstd decoder: {e}"))?;
            owned = read_bounded(dec, size + 1)?;
            &owned
        }
        b"lz4" => {
            let dec = lz4::Decoder::new(data).map_err(|e| format!("lz4 decoder: {e}"))?;
            owned = read_bounded(dec, size + 1)?;
            &owned
        }
        other => {
            return Err(format!(
                "unknown chunk compression {:?}",
                String::from_utf8_lossy(other)
            ));
        }
    };
    if raw.len() as u64 != size {
        return Err(format!(
            "chunk holds {} uncompressed bytes, its header says {size}",
            raw.len()
        ));
    }
    if crc != 0 {
        let got = crc32fast::hash(raw);
        if got != crc {
            return Err(format!(
                "chunk CRC mismatch (stored {crc:08x}, computed {got:08x})"
            ));
        }
    }
    let mut out = Vec::new();
    let mut c = Cur::new(raw);
    while c.rest() > 0 {
        let op = c.arr::<1>()?[0];
        let len = c.u64()?;
        let body = c
            .take(len)
            .map_err(|e| format!("{} record inside the chunk: {e}", opcode_name(op)))?;
        if let (Some(r), _) = parse_record(op, body)
            .map_err(|e| format!("{} record inside the chunk: {e}", opcode_name(op)))?
        {
            out.push(r);
        }
    }
    Ok(out)
}

/// Scans an MCAP byte source record by record.
pub(crate) struct Scanner<R> {
    src: R,
    src_pos: u64,
    len: u64,
    pos: u64,
    started: bool,
    done: bool,
    past_data_end: bool,
    saw_footer: bool,
    saw_end_magic: bool,
    /// Start of the last record read whose length nothing could verify: where to look for a
    /// chunk from when the next record turns out to be garbage.
    unverified: Option<u64>,
    pending: VecDeque<Rec>,
    /// Chunks not to decompress, by file offset: the length of their record ([`Self::skip_chunks`]).
    skip: HashMap<u64, u64>,
    /// Chunks passed over unread because they hold nothing wanted ([`Self::skip_chunks`]).
    pub chunks_unwanted: u64,
    /// What was skipped.
    pub damage: Damage,
    /// Why the file ends early (no footer), once scanning has ended.
    pub truncated: Option<String>,
}

impl<R: Read + Seek> Scanner<R> {
    /// A scanner over `src`, which holds `len` bytes.
    pub fn new(src: R, len: u64) -> Self {
        Self {
            src,
            src_pos: 0,
            len,
            pos: 0,
            started: false,
            done: false,
            past_data_end: false,
            saw_footer: false,
            saw_end_magic: false,
            unverified: None,
            pending: VecDeque::new(),
            skip: HashMap::new(),
            chunks_unwanted: 0,
            damage: Damage::default(),
            truncated: None,
        }
    }

    /// True when the file ended with its footer and end magic.
    pub fn saw_footer(&self) -> bool {
        self.saw_footer && self.saw_end_magic
    }

    fn read_at(&mut self, at: u64, n: u64) -> io::Result<Vec<u8>> {
        debug_assert!(
            at + n <= self.len,
            "reads are checked against the file size"
        );
        if self.src_pos != at {
            self.src.seek(SeekFrom::Start(at))?;
            self.src_pos = at;
        }
        let mut buf = Vec::with_capacity(usize::try_from(n).unwrap_or(0));
        let got = self.src.by_ref().take(n).read_to_end(&mut buf)?;
        self.src_pos += got as u64;
        if (got as u64) < n {
            return Err(io::Error::new(
                io::ErrorKind::UnexpectedEof,
                format!("file shrank while being read: {got} of {n} bytes at offset {at}"),
            ));
        }
        Ok(buf)
    }

    /// The schemas and channels of the summary section, when the file ends with a footer that
    /// points at one: what lets messages be read whose channel was defined in a lost chunk.
    /// Leaves the scan position unchanged.
    pub fn summary_channels(&mut self) -> io::Result<Vec<Rec>> {
        let mut out = Vec::new();
        for (op, body) in self.summary_records(|op| matches!(op, OP_SCHEMA | OP_CHANNEL))? {
            if let Ok((Some(r), _)) = parse_record(op, &body) {
                out.push(r);
            }
        }
        Ok(out)
    }

    /// The chunk indexes of the summary section (as [`Self::summary_channels`]); a chunk index
    /// that does not parse is left out.
    pub fn summary_chunks(&mut self) -> io::Result<Vec<ChunkIndex>> {
        let recs = self.summary_records(|op| op == OP_CHUNK_INDEX)?;
        Ok(recs
            .iter()
            .filter_map(|(_, body)| ChunkIndex::parse(body).ok())
            .collect())
    }

    /// Chunks the scan passes over without reading them: those at the offsets of `chunks`
    /// (their index's `chunk_start_offset`) whose record there has the index's length. Any
    /// other chunk, and one whose record does not match, is read as before.
    pub fn skip_chunks(&mut self, chunks: impl IntoIterator<Item = ChunkIndex>) {
        self.skip
            .extend(chunks.into_iter().map(|c| (c.start, c.length)));
    }

    /// The bodies of the summary section's records whose opcode `want` accepts.
    fn summary_records(&mut self, want: impl Fn(u8) -> bool) -> io::Result<Vec<(u8, Vec<u8>)>> {
        let mut out = Vec::new();
        if self.len < 8 + FOOTER_TAIL_BYTES {
            return Ok(out);
        }
        let tail = self.read_at(self.len - FOOTER_TAIL_BYTES, FOOTER_TAIL_BYTES)?;
        if tail[0] != OP_FOOTER || tail[1..9] != 20u64.to_le_bytes() || &tail[29..] != MAGIC {
            return Ok(out);
        }
        let mut c = Cur::new(&tail[9..29]);
        let Ok(start) = c.u64() else { return Ok(out) };
        let end = self.len - FOOTER_TAIL_BYTES;
        if start == 0 || start < 8 || start > end {
            return Ok(out);
        }
        let mut at = start;
        while at + 9 <= end {
            let h = self.read_at(at, 9)?;
            let op = h[0];
            let mut hc = Cur::new(&h[1..]);
            let Ok(n) = hc.u64() else { break };
            if n > end - at - 9 {
                break;
            }
            if want(op) {
                out.push((op, self.read_at(at + 9, n)?));
            } else if !matches!(op, OP_SCHEMA | OP_CHANNEL | 0x07..=0x0E) {
                break;
            }
            at += 9 + n;
        }
        Ok(out)
    }

    /// The next record the reader uses, in file order; `None` at the end.
    ///
    /// # Errors
    /// Only input/output errors of the source; damage is counted in [`Scanner::damage`].
    pub fn next_record(&mut self) -> io::Result<Option<Rec>> {
        loop {
            if let Some(r) = self.pending.pop_front() {
                return Ok(Some(r));
            }
            if self.done {
                return Ok(None);
            }
            if let Some(r) = self.step()? {
                return Ok(Some(r));
            }
        }
    }

    fn end(&mut self, reason: Option<String>) {
        self.done = true;
        if !self.saw_footer && self.truncated.is_none() {
            self.truncated = Some(reason.unwrap_or_else(|| "file ends before its footer".into()));
        }
    }

    fn step(&mut self) -> io::Result<Option<Rec>> {
        if !self.started {
            self.started = true;
            if self.len >= 8 && self.read_at(0, 8)? == MAGIC {
                self.pos = 8;
            } else {
                self.damage
                    .note("no MCAP magic at the start of the file".into());
                self.resync(0)?;
            }
            return Ok(None);
        }
        let remaining = self.len - self.pos;
        if self.saw_footer {
            if remaining == 8 && self.read_at(self.pos, 8)? == MAGIC {
                self.saw_end_magic = true;
            } else {
                self.damage.bytes_skipped += remaining;
                self.truncated = Some(format!(
                    "the {remaining} bytes after the footer at offset {} are not the end magic",
                    self.pos
                ));
            }
            self.done = true;
            return Ok(None);
        }
        if remaining == 0 {
            self.end(None);
            return Ok(None);
        }
        if remaining < 9 {
            self.damage.bytes_skipped += remaining;
            self.end(Some(format!(
                "file ends inside a record header at offset {}",
                self.pos
            )));
            return Ok(None);
        }
        let at = self.pos;
        let h = self.read_at(at, 9)?;
        let op = h[0];
        let mut hc = Cur::new(&h[1..]);
        let len = hc.u64().unwrap_or(u64::MAX);
        if !(OP_HEADER..=OP_DATA_END).contains(&op) {
            self.damage.records_skipped += 1;
            self.damage.note(format!(
                "unknown opcode 0x{op:02x} at offset {at}; looking for the next chunk"
            ));
            self.resync(self.resync_origin(at))?;
            return Ok(None);
        }
        // The record after the magic is the header (MCAP spec), and a footer is the last record
        // before the end magic: another opcode there, or a footer elsewhere, is a damaged
        // opcode (a flipped bit can make a header a footer or a message), not a record.
        let misplaced = if at == 8 && op != OP_HEADER {
            Some("the first record is not a header")
        } else if op == OP_FOOTER && len.checked_add(at + 9 + 8) != Some(self.len) {
            Some("a footer must end 8 bytes before the end of the file")
        } else {
            None
        };
        if let Some(why) = misplaced {
            self.damage.records_skipped += 1;
            self.damage.note(format!(
                "{} record at offset {at}: {why}; looking for the next chunk",
                opcode_name(op)
            ));
            self.resync(self.resync_origin(at))?;
            return Ok(None);
        }
        if len > remaining - 9 {
            let what = format!(
                "{} record at offset {at} claims {len} bytes, the file holds {} more",
                opcode_name(op),
                remaining - 9
            );
            if op == OP_CHUNK {
                self.damage.chunks_skipped += 1;
                // the chunk its writer was filling when it stopped: what came out whole
                let tail =
                    self.read_at(at + 9, (remaining - 9).min(MAX_CHUNK_UNCOMPRESSED_BYTES))?;
                if let Some(recs) = open_chunk::open_chunk_records(&tail) {
                    self.damage.note(format!(
                        "chunk at offset {at} was never closed: {} records of it read",
                        recs.len()
                    ));
                    self.pending.extend(recs);
                }
            } else {
                self.damage.records_skipped += 1;
            }
            self.damage
                .note(format!("{what}; looking for the next chunk"));
            self.resync(self.resync_origin(at))?;
            if self.done {
                self.truncated = Some(what);
            }
            return Ok(None);
        }
        let next = at + 9 + len;
        if op == OP_CHUNK && self.skip.get(&at) == Some(&(9 + len)) {
            self.chunks_unwanted += 1;
            self.unverified = None;
            self.pos = next;
            return Ok(None);
        }
        let body = self.read_at(at + 9, len)?;
        let earlier = self.unverified;
        self.unverified = (op != OP_CHUNK).then_some(at);
        match op {
            OP_CHUNK => match decode_chunk(&body) {
                Ok(recs) => {
                    self.damage.chunks_read += 1;
                    self.pending.extend(recs);
                    self.pos = next;
                }
                Err(e) => {
                    self.damage.chunks_skipped += 1;
                    let mut head = h.clone();
                    head.extend_from_slice(&body[..body.len().min(64)]);
                    let consistent = plausible_chunk(&head, len + 9);
                    if consistent {
                        self.damage
                            .note(format!("chunk at offset {at}: {e}; skipped"));
                        self.damage.bytes_skipped += 9 + len;
                        self.pos = next;
                    } else {
                        self.damage.note(format!(
                            "chunk at offset {at}: {e}; looking for the next chunk"
                        ));
                        self.resync(at + 1)?;
                    }
                }
            },
            OP_DATA_END => {
                self.past_data_end = true;
                self.pos = next;
            }
            OP_FOOTER => {
                self.saw_footer = true;
                self.pos = next;
            }
            _ if self.past_data_end => self.pos = next,
            _ => {
                self.pos = next;
                match parse_record(op, &body) {
                    Ok((r, Some(used))) if (used as u64) < len => {
                        // the fields end before the record: its length lies; go on after them
                        self.damage.bytes_skipped += len - used as u64;
                        self.damage.note(format!(
                            "{} record at offset {at} claims {len} bytes, its fields take {used}",
                            opcode_name(op)
                        ));
                        self.pos = at + 9 + used as u64;
                        return Ok(r);
                    }
                    Ok((r, _)) => return Ok(r),
                    Err(e) => {
                        // garbage proves nothing of the length of the record before it: a
                        // later resync starts after the earlier unverified record
                        self.unverified = Some(earlier.map_or(at, |q| q.min(at)));
                        self.damage.records_skipped += 1;
                        self.damage.bytes_skipped += 9 + len;
                        self.damage
                            .note(format!("{} record at offset {at}: {e}", opcode_name(op)));
                    }
                }
            }
        }
        Ok(None)
    }

    /// Where to look for the next chunk from when the record at `at` is garbage: just after
    /// the start of the previous record when nothing verified that record's length (it may
    /// have been the lie, and the chunk after it lie before `at`), else just after `at`.
    fn resync_origin(&self, at: u64) -> u64 {
        self.unverified.map_or(at, |q| q.min(at)) + 1
    }

    /// Moves to the next intact chunk at or after `from` (its records queued), or to the end of
    /// the file when there is none; the bytes passed over are counted as skipped.
    fn resync(&mut self, from: u64) -> io::Result<()> {
        const WINDOW: u64 = 1 << 20;
        const HEADER_PEEK: u64 = 64;
        let mut base = from;
        while base < self.len {
            let n = (WINDOW + HEADER_PEEK).min(self.len - base);
            let buf = self.read_at(base, n)?;
            let scan_to = usize::try_from(WINDOW.min(n)).unwrap_or(buf.len());
            for i in 0..scan_to {
                if buf[i] != OP_CHUNK {
                    continue;
                }
                let cand = base + i as u64;
                if !plausible_chunk(&buf[i..], self.len - cand) {
                    continue;
                }
                let len = u64::from_le_bytes(buf[i + 1..i + 9].try_into().unwrap_or_default());
                let body = self.read_at(cand + 9, len)?;
                if let Ok(recs) = decode_chunk(&body) {
                    self.damage.bytes_skipped += cand.saturating_sub(from.max(self.pos));
                    self.unverified = None;
                    self.damage.chunks_read += 1;
                    self.pending.extend(recs);
                    self.pos = cand + 9 + len;
                    tracing::debug!(from, to = cand, "resynchronised on a chunk");
                    return Ok(());
                }
            }
            base += WINDOW;
        }
        self.damage.bytes_skipped += self.len - from.max(self.pos).min(self.len);
        self.pos = self.len;
        self.end(None);
        Ok(())
    }
}
