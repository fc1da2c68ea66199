//! A recording never replaces an existing file (issue 22, finding 2): a writer restarted within
//! the same second as the previous one used to truncate the crashed run's file.

use std::time::{Duration, SystemTime};

use trajx_core::{DetectionFrame, SensorId, Timestamp};
use trajx_log::{LogConfig, LogReader, LogRecord, LogWriter, create_new_log_file, log_file_name};

#[test]
fn a_restart_in_the_same_second_keeps_the_previous_file() {
    let dir = tempfile::tempdir().unwrap();
    // the previous run's files, under every name the writer could pick in the next minute
    let now = SystemTime::now();
    let sentinel = b"the crashed run's data";
    for s in 0..60 {
        let name = log_file_name("site", now + Duration::from_secs(s), 0);
        std::fs::write(dir.path().join(name), sentinel).unwrap();
    }
    let mut cfg = LogConfig::new(dir.path());
    cfg.prefix = "site".into();
    let w = LogWriter::spawn(cfg).unwrap();
    let frame = DetectionFrame {
        t: Timestamp::from_secs_f64(1.0),
        sensor: SensorId(0),
        detections: vec![],
    };
    w.sender().send(LogRecord::Detections(frame), None).unwrap();
    let s = w.finish().unwrap();
    let written = &s.files[0].path;
    let name = written.file_name().unwrap().to_str().unwrap();
    assert!(name.ends_with("_0000_001.mcap"), "{name}");
    assert!(trajx_log::is_log_file(written, "site"));
    assert!(LogReader::open(written).unwrap().recovery().complete);
    let mut untouched = 0;
    for e in std::fs::read_dir(dir.path()).unwrap() {
        let p = e.unwrap().path();
        if &p != written {
            assert_eq!(std::fs::read(&p).unwrap(), sentinel, "{}", p.display());
            untouched += 1;
        }
    }
    assert_eq!(untouched, 60);
}

#[test]
fn suffixed_names_sort_after_the_taken_one() {
    let dir = tempfile::tempdir().unwrap();
    let name = "site_20260101T000000Z_0000.mcap";
    let mut paths: Vec<_> = (0..12)
        .map(|_| create_new_log_file(dir.path(), name).unwrap().0)
        .collect();
    let made = paths.clone();
    paths.sort();
    assert_eq!(paths, made, "creation order is name order");
    assert!(made[11].ends_with("site_20260101T000000Z_0000_011.mcap"));
}
