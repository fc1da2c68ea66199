//! The reader on files cut at any byte: never an error or a panic, and what it recovers is a
//! prefix of the complete file's messages, growing with the length kept.
#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

mod common;

use proptest::prelude::*;
use trajx_log::{LogReader, RawRecord, RawStream};

fn full_log(dir: &std::path::Path) -> (Vec<u8>, LogReader) {
    let path = common::small_chunk_log(dir);
    (
        std::fs::read(&path).unwrap(),
        LogReader::open(&path).unwrap(),
    )
}

#[test]
fn truncated_files_yield_prefixes() {
    let dir = tempfile::tempdir().unwrap();
    let (bytes, full) = full_log(dir.path());
    assert!(full.recovery().complete);
    let n_full = full.messages().len();
    assert_eq!(n_full, 90);
    let cut_path = dir.path().join("cut.mcap");
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig::with_cases(48));
    runner
        .run(&(0..bytes.len(), 0..bytes.len()), |(a, b)| {
            let (short, long) = (a.min(b), a.max(b));
            let mut got = Vec::new();
            for len in [short, long] {
                std::fs::write(&cut_path, &bytes[..len]).unwrap();
                let r = LogReader::open(&cut_path).unwrap();
                prop_assert!(!r.recovery().complete);
                prop_assert!(r.recovery().stopped_by.is_some());
                prop_assert_eq!(r.recovery().file_bytes, len as u64);
                let m = r.messages();
                prop_assert!(m.len() <= n_full);
                prop_assert!(m == &full.messages()[..m.len()], "not a prefix at {}", len);
                // the streaming reader recovers the same raw records
                let streamed: Vec<RawRecord> = RawStream::open(&cut_path)
                    .unwrap()
                    .map(Result::unwrap)
                    .collect();
                prop_assert_eq!(streamed.len(), r.raw_measurements().count());
                got.push(m.len());
            }
            prop_assert!(got[0] <= got[1]);
            Ok(())
        })
        .unwrap();
    // cutting only the footer and end magic keeps every message
    std::fs::write(&cut_path, &bytes[..bytes.len() - 8]).unwrap();
    let r = LogReader::open(&cut_path).unwrap();
    assert_eq!(r.messages().len(), n_full);
    assert!(!r.recovery().complete);
}

#[test]
fn streamed_raw_records_equal_the_in_memory_ones() {
    let dir = tempfile::tempdir().unwrap();
    let (_, full) = full_log(dir.path());
    let path = std::fs::read_dir(dir.path())
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let mut stream = RawStream::open(&path).unwrap();
    let streamed: Vec<RawRecord> = stream.by_ref().map(Result::unwrap).collect();
    assert!(stream.stopped_by().is_none());
    let in_memory: Vec<RawRecord> = full.raw_measurements().map(Result::unwrap).collect();
    assert_eq!(streamed.len(), 90);
    // written in time order, so file order is log-time order here
    assert!(streamed == in_memory);
}
