//! A full disk (issue 22, finding 4): with a [`RetryPolicy`] the writer names the cause in
//! plain words, drops and counts records while the disk is full, resumes in a new file once
//! writing succeeds again, and `finish` reports instead of failing. Before, the only error
//! said "I/O error from writing, or reading a compression stream", the recording never grew
//! again after space was freed, and the daemon exited without its summary.

mod common;

use trajx_core::support::test_python;
use trajx_log::{DiskFullSwitch, LogConfig, LogReader, LogRecord, LogWriter, RetryPolicy};

#[test]
fn a_full_disk_stops_recording_and_a_new_file_follows_once_it_has_space() {
    let dir = tempfile::tempdir().unwrap();
    let disk = DiskFullSwitch::new();
    let mut cfg = LogConfig::new(dir.path());
    cfg.storage = std::sync::Arc::new(disk.clone());
    // small chunks: every few records reach the disk
    cfg.chunk_size_bytes = 4 * 1024;
    cfg.retry = Some(RetryPolicy {
        initial_secs: 0.0,
        max_secs: 0.0,
    });
    let w = LogWriter::spawn(cfg).unwrap();
    let tx = w.sender();
    let frames = common::otvision_detection_frames();
    let (before, rest) = frames.split_at(20);
    let (during, after) = rest.split_at(20);
    for f in before {
        tx.send(LogRecord::Detections(f.clone()), None).unwrap();
    }
    w.flush().unwrap();
    disk.set_full(true);
    for f in during {
        tx.send(LogRecord::Detections(f.clone()), None).unwrap();
    }
    w.flush().unwrap();
    assert!(tx.recording_stopped());
    disk.set_full(false);
    for f in after {
        tx.send(LogRecord::Detections(f.clone()), None).unwrap();
    }
    w.flush().unwrap();
    assert!(!tx.recording_stopped());
    let summary = w.finish().unwrap();

    // the cause in plain words, with the file's name
    assert!(summary.write_errors >= 1);
    let first = &summary.failures[0];
    assert!(first.disk_full, "{first:?}");
    assert!(
        first
            .error
            .contains("No space left on device (os error 28)")
    );
    assert!(
        first.error.contains(
            &first
                .path
                .file_name()
                .unwrap()
                .to_string_lossy()
                .to_string()
        ),
        "{}",
        first.error
    );
    assert!(summary.dropped_recording_stopped > 0);
    // the abandoned file is kept (it holds the first records), the new one is finished
    let resumed = &summary.files.last().unwrap().path;
    assert!(summary.files.iter().all(|f| f.path != first.path));
    assert!(first.path.exists(), "the abandoned file with data is kept");
    let log = LogReader::open(resumed).unwrap();
    assert!(log.recovery().complete, "{:?}", log.recovery());
    let t_after: Vec<_> = after.iter().map(|f| f.t.as_nanos()).collect();
    let got: Vec<_> = log
        .raw_measurements()
        .map(|r| r.unwrap().t().as_nanos())
        .collect();
    assert_eq!(
        got, t_after,
        "the new file holds every record after the disk was freed"
    );
    let old = LogReader::open(&first.path).unwrap();
    assert!(old.raw_measurements().count() >= 1);
    // no empty files of failed retries left behind
    let files: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(files.len(), 2, "{files:?}");

    // the PyPI reader opens the new file
    let python = test_python().expect("the test Python (make setup) is required");
    let o = std::process::Command::new(python)
        .arg("-c")
        .arg(
            "import sys\nfrom mcap.reader import make_reader\n\
             r = make_reader(open(sys.argv[1], 'rb'))\n\
             print(sum(1 for _ in r.iter_messages()))",
        )
        .arg(resumed)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let n: usize = String::from_utf8(o.stdout).unwrap().trim().parse().unwrap();
    assert_eq!(n, log.messages().len());
}

#[test]
fn without_a_retry_policy_the_error_names_the_cause() {
    // with the writer thread compressing, and with a compressing thread of its own
    for compress_thread in [false, true] {
        let dir = tempfile::tempdir().unwrap();
        let disk = DiskFullSwitch::new();
        let mut cfg = LogConfig::new(dir.path());
        cfg.storage = std::sync::Arc::new(disk.clone());
        cfg.compress_thread = compress_thread;
        let w = LogWriter::spawn(cfg).unwrap();
        let tx = w.sender();
        for f in common::otvision_detection_frames() {
            tx.send(LogRecord::Detections(f), None).unwrap();
        }
        disk.set_full(true);
        let e = w.finish().unwrap_err().to_string();
        assert!(
            e.contains("No space left on device"),
            "{compress_thread}: {e}"
        );
        assert!(
            !e.contains("I/O error from writing"),
            "{compress_thread}: {e}"
        );
    }
}
