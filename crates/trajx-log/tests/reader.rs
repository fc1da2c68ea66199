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

#[test]
fn chunks_without_raw_records_are_passed_over() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = trajx_log::LogConfig::new(dir.path());
    cfg.chunk_size_bytes = 8 * 1024;
    let w = trajx_log::LogWriter::spawn(cfg).unwrap();
    let tx = w.sender();
    let radar = common::ars548_radar_frame();
    let frames = common::otvision_detection_frames();
    for f in &frames {
        tx.send(trajx_log::LogRecord::Detections(f.clone()), None)
            .unwrap();
        tx.send(
            trajx_log::LogRecord::Radar(common::radar_at(&radar, f.t)),
            None,
        )
        .unwrap();
    }
    // then a simulator's ground truth: an application channel, in chunks of its own
    let channel = trajx_log::ChannelSpec {
        topic: "/sim/truth_test",
        schema_name: "test.Truth",
        schema: r#"{"type":"object"}"#,
    };
    let t_end = frames.last().unwrap().t;
    for k in 0..20 {
        let message = serde_json::json!({ "vehicle": k, "samples": vec![1.5_f64; 2000] });
        tx.send(
            trajx_log::LogRecord::Custom(trajx_log::CustomRecord {
                channel,
                t: t_end,
                message,
            }),
            None,
        )
        .unwrap();
    }
    let path = w.finish().unwrap().files[0].path.clone();
    let full = LogReader::open(&path).unwrap();
    assert_eq!(
        full.messages()
            .iter()
            .filter(|m| m.topic == channel.topic)
            .count(),
        20
    );
    let mut stream = RawStream::open(&path).unwrap();
    let streamed: Vec<RawRecord> = stream.by_ref().map(Result::unwrap).collect();
    let in_memory: Vec<RawRecord> = full.raw_measurements().map(Result::unwrap).collect();
    assert_eq!(streamed.len(), 2 * frames.len());
    assert!(streamed == in_memory);
    assert!(stream.stopped_by().is_none());
    // each truth message is about 8 kB, so most have a chunk of their own
    assert!(
        stream.chunks_passed_over() >= 10,
        "{} chunks passed over",
        stream.chunks_passed_over()
    );
}

/// The messages of a recording: (topic, log time, bytes).
fn raw_messages(path: &std::path::Path) -> Vec<(String, u64, Vec<u8>)> {
    let log = LogReader::open(path).unwrap();
    assert!(log.recovery().complete, "{}", path.display());
    log.messages()
        .iter()
        .map(|m| (m.topic.clone(), m.log_time_ns, m.data.clone()))
        .collect()
}

#[test]
fn stored_raw_records_are_written_as_their_bytes() {
    let src = tempfile::tempdir().unwrap();
    let path = common::small_chunk_log(src.path());
    let mut stream = RawStream::open(&path).unwrap();
    let mut stored = Vec::new();
    while let Some(r) = stream.next_stored() {
        stored.push(r.unwrap());
    }
    assert_eq!(stored.len(), 90);
    let dir = tempfile::tempdir().unwrap();
    let w = trajx_log::LogWriter::spawn(trajx_log::LogConfig::new(dir.path())).unwrap();
    let tx = w.sender();
    for (record, mut json) in stored.iter().cloned() {
        // a space more: proof that the stored bytes are written, not the record serialised
        json.push(b' ');
        tx.send(trajx_log::LogRecord::Stored { record, json }, None)
            .unwrap();
    }
    // a stored record is checked like the record itself
    let (mut bad, json) = stored[0].clone();
    if let RawRecord::Camera(f) = &mut bad {
        f.t = trajx_core::Timestamp::from_nanos(-1);
    }
    tx.send(trajx_log::LogRecord::Stored { record: bad, json }, None)
        .unwrap();
    let s = w.finish().unwrap();
    assert_eq!(s.rejected, 1);
    let written = raw_messages(&s.files[0].path);
    let original = raw_messages(&path);
    assert_eq!(written.len(), 90);
    for (w, o) in written.iter().zip(&original) {
        assert_eq!((&w.0, w.1), (&o.0, o.1));
        assert_eq!(&w.2[..w.2.len() - 1], &o.2[..]);
    }
}
