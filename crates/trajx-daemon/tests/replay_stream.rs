//! The streaming replay (`trajx-rs replay`: `RecordingStream` + `run_offline_streaming`) reads
//! the same records in the same order as the in-memory one (`read_recording` + `run_offline`),
//! across rotated files, and writes the same replay byte for byte.
#![expect(clippy::unwrap_used, reason = "a test stops at its first failure")]

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use trajx_core::RawRecord;
use trajx_daemon::offline::{
    RecordingStream, read_recording, recording_config, run_offline, run_offline_streaming,
};
use trajx_daemon::{SiteConfig, sim};
use trajx_log::{LogReader, LogRecord, LogWriter};
use trajx_sim::Simulation;
use trajx_track::SensorMode;

/// The short merge scene's raw records recorded as the daemon records them, rotated into
/// several files by size.
fn recording(dir: &Path) -> (Vec<PathBuf>, SiteConfig) {
    let mut s = Simulation::new(&common::merge_short()).unwrap();
    let cfg = sim::site_config(s.site(), dir);
    let (mut raw, _) = sim::simulate_raw(&mut s).unwrap();
    raw.sort_by_key(|r| (r.t(), r.sensor()));
    let mut log_cfg = trajx_daemon::site::log_config(&cfg, &dir.join("rec"), "rec");
    log_cfg.max_file_bytes = Some(48 * 1024);
    log_cfg.chunk_size_bytes = 8 * 1024;
    let w = LogWriter::spawn(log_cfg).unwrap();
    let tx = w.sender();
    for r in raw {
        let rec = match r {
            RawRecord::Camera(f) => LogRecord::Detections(f),
            RawRecord::Radar(f) => LogRecord::Radar(f),
        };
        tx.send(rec, None).unwrap();
    }
    drop(tx);
    let files: Vec<PathBuf> = w
        .finish()
        .unwrap()
        .files
        .into_iter()
        .map(|f| f.path)
        .collect();
    assert!(
        files.len() >= 3,
        "{} files: rotation did not split the recording",
        files.len()
    );
    (files, cfg)
}

/// Every message of a replay's files per topic, in file order (the wall-clock site entries of
/// the metadata are not messages).
fn messages(files: &[PathBuf]) -> BTreeMap<String, Vec<Vec<u8>>> {
    let mut out: BTreeMap<String, Vec<Vec<u8>>> = BTreeMap::new();
    for m in LogReader::open_all(files).unwrap().messages() {
        out.entry(m.topic.clone()).or_default().push(m.data.clone());
    }
    out
}

fn writer(cfg: &SiteConfig, dir: &Path) -> LogWriter {
    LogWriter::spawn(trajx_daemon::site::log_config(cfg, dir, "replay")).unwrap()
}

fn paths(w: LogWriter) -> Vec<PathBuf> {
    w.finish()
        .unwrap()
        .files
        .into_iter()
        .map(|f| f.path)
        .collect()
}

#[test]
fn streamed_replay_equals_the_in_memory_one_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let (files, cfg) = recording(dir.path());

    let (in_memory, stored) = read_recording(&files).unwrap();
    let streamed: Vec<RawRecord> = RecordingStream::new(&files, 0.15)
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(streamed.len(), in_memory.len());
    assert!(streamed == in_memory, "the stream's order differs");
    let from_stream = recording_config(&files).unwrap().unwrap();
    assert_eq!(
        toml::to_string(&from_stream).unwrap(),
        toml::to_string(&stored.unwrap()).unwrap()
    );

    let w = writer(&cfg, &dir.path().join("a"));
    let tx = w.sender();
    let a = run_offline(&cfg, SensorMode::Fused, in_memory, Some(&tx), || {}).unwrap();
    drop(tx);
    let a_files = paths(w);
    let w = writer(&cfg, &dir.path().join("b"));
    let tx = w.sender();
    let mut handed = 0;
    let n = run_offline_streaming(
        &cfg,
        SensorMode::Fused,
        RecordingStream::new(&files, 0.15),
        Some(&tx),
        || {},
        |_| handed += 1,
    )
    .unwrap();
    drop(tx);
    let b_files = paths(w);
    assert!(!a.is_empty());
    assert_eq!((n, handed), (a.len(), a.len()));
    // as `trajx-rs replay` runs: the raw records logged as their stored bytes, and the MCAP
    // writer compressing on a thread of its own
    let mut log_cfg = trajx_daemon::site::log_config(&cfg, &dir.path().join("c"), "replay");
    log_cfg.compress_thread = true;
    let w = LogWriter::spawn(log_cfg).unwrap();
    let tx = w.sender();
    let n_stored = run_offline_streaming(
        &cfg,
        SensorMode::Fused,
        RecordingStream::new(&files, 0.15).stored(),
        Some(&tx),
        || {},
        |_| (),
    )
    .unwrap();
    drop(tx);
    let c_files = paths(w);
    assert_eq!(n_stored, a.len());
    let (ma, mb, mc) = (messages(&a_files), messages(&b_files), messages(&c_files));
    assert_eq!(ma.keys().collect::<Vec<_>>(), mb.keys().collect::<Vec<_>>());
    assert_eq!(ma.keys().collect::<Vec<_>>(), mc.keys().collect::<Vec<_>>());
    for (topic, msgs) in &ma {
        assert!(msgs == &mb[topic], "{topic} differs");
        assert!(msgs == &mc[topic], "{topic} differs with stored records");
    }
    // the raw channels hold the recording's bytes
    let recorded = messages(&files);
    for topic in [
        trajx_log::topics::CAMERA_DETECTIONS,
        trajx_log::topics::RADAR_OBJECTS,
    ] {
        assert!(recorded[topic] == mc[topic], "{topic}");
    }
}

#[test]
fn files_out_of_order_end_the_stream_with_an_error_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let (mut files, _) = recording(dir.path());
    files.reverse();
    let err = RecordingStream::new(&files, 0.15)
        .find_map(Result::err)
        .expect("an error");
    let text = format!("{err:#}");
    assert!(text.contains("recording order"), "{text}");
    assert!(
        files[1..]
            .iter()
            .any(|f| text.contains(&f.display().to_string())),
        "{text}"
    );
}
