//! The chunk a writer was filling when it stopped (a crash, a full disk): the `mcap` crate
//! writes a chunk's record as it goes, behind a placeholder header (record length,
//! uncompressed size and compressed size all `u64::MAX`) that it patches when the chunk
//! closes. Such a chunk at the end of a file holds the compressed blocks written out before
//! the stop: they are decompressed as far as they go, and the records that came out whole are
//! kept (the torn last one is not).

use std::io::Read;

use super::{Cur, MAX_CHUNK_UNCOMPRESSED_BYTES, Rec, parse_record};

/// The records of an open chunk, from `body` (the bytes after the chunk's opcode and length
/// to the end of the file); `None` when `body` does not start with the writer's placeholder
/// header (it is some other damage).
pub(super) fn open_chunk_records(body: &[u8]) -> Option<Vec<Rec>> {
    let mut c = Cur::new(body);
    let (_start, _end) = (c.u64().ok()?, c.u64().ok()?);
    let (size, _crc) = (c.u64().ok()?, c.u32().ok()?);
    let comp = c.bytes32().ok()?;
    let compressed = c.u64().ok()?;
    if size != u64::MAX || compressed != u64::MAX {
        return None;
    }
    let data = c.take(c.rest() as u64).ok()?;
    let mut raw = Vec::new();
    // a torn stream ends in an error: what was decoded before it is kept
    let _ = match comp {
        b"" => {
            raw.extend_from_slice(data);
            Ok(0)
        }
        b"zstd" => zstd::stream::read::Decoder::with_buffer(data)
            .and_then(|d| d.take(MAX_CHUNK_UNCOMPRESSED_BYTES).read_to_end(&mut raw)),
        b"lz4" => lz4::Decoder::new(data)
            .and_then(|d| d.take(MAX_CHUNK_UNCOMPRESSED_BYTES).read_to_end(&mut raw)),
        _ => return None,
    };
    let mut out = Vec::new();
    let mut c = Cur::new(&raw);
    while c.rest() >= 9 {
        let (Ok(op), Ok(len)) = (c.arr::<1>(), c.u64()) else {
            break;
        };
        let Ok(body) = c.take(len) else { break };
        match parse_record(op[0], body) {
            Ok((Some(r), _)) => out.push(r),
            Ok((None, _)) => {}
            Err(_) => break,
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use trajx_core::Timestamp;

    use crate::{Diagnostics, DiskFullSwitch, LogConfig, LogReader, LogRecord, LogWriter};

    /// A disk that fills up while the writer's first chunk is open: the file has no closed
    /// chunk, yet the blocks of the open one that reached the disk are read.
    #[test]
    fn the_open_chunk_of_a_file_cut_short_is_read_as_far_as_it_reached_the_disk() {
        let dir = tempfile::tempdir().unwrap();
        let disk = DiskFullSwitch::new();
        let mut cfg = LogConfig::new(dir.path());
        cfg.storage = std::sync::Arc::new(disk.clone());
        cfg.foxglove = false;
        // no flush, no chunk closed (however far the writer lags): only the open chunk's
        // blocks go out
        cfg.flush_interval_secs = 3600.0;
        cfg.chunk_size_bytes = 1 << 30;
        let w = LogWriter::spawn(cfg).unwrap();
        let tx = w.sender();
        let record = |k: i64| {
            let counters: BTreeMap<String, u64> = (0..8)
                .map(|i| (format!("counter.{i}"), k as u64 * i))
                .collect();
            LogRecord::Diagnostics(Diagnostics {
                t: Timestamp::from_nanos(1_000_000_000 + k * 1_000_000),
                counters,
                ..Diagnostics::default()
            })
        };
        // until the writer has streamed out some of the chunk (no wall-clock wait: it is
        // writing)
        let size = |d: &std::path::Path| -> u64 {
            std::fs::read_dir(d)
                .unwrap()
                .map(|e| e.unwrap().metadata().unwrap().len())
                .sum()
        };
        let mut k = 0;
        while size(dir.path()) < 64 * 1024 {
            tx.send(record(k), None).unwrap();
            k += 1;
            assert!(k < 2_000_000, "the writer never wrote a block out");
        }
        disk.set_full(true);
        assert!(w.finish().is_err(), "the chunk could not be closed");
        let file = std::fs::read_dir(dir.path())
            .unwrap()
            .next()
            .unwrap()
            .unwrap()
            .path();
        let log = LogReader::open(&file).unwrap();
        let rec = log.recovery();
        assert!(!rec.complete);
        assert_eq!(rec.damage.chunks_read, 0, "{rec:?}");
        let n = log.diagnostics().count();
        println!("{k} sent, {n} read back from the open chunk: {rec:?}");
        assert!(n > 100, "{n} messages read back");
        // in order, each whole
        for (i, d) in log.diagnostics().enumerate() {
            assert_eq!(LogRecord::Diagnostics(d.unwrap()), record(i as i64));
        }
    }
}
