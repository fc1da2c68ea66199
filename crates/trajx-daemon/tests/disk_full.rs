//! A full disk under the live daemon (issue 22, finding 4), in process: the short merge scene
//! streamed over loopback under a paused tokio clock into a daemon whose recording goes to a
//! disk that fills up 15 s into the scene and is freed again after 25 s (once a write has
//! failed). Before, the only error said "I/O error from writing, or reading a compression
//! stream", the recording never grew again, and the daemon ended with an error instead of its
//! summary. The file the disk filled up under is finished once writing succeeds again: every
//! file of the run has its summary and index for the PyPI `mcap` reader (before, it was left
//! without them, for `trajx-rs recover` by hand).

use std::sync::Arc;

use std::path::PathBuf;

use trajx_core::support::run_test_python;
use trajx_log::{DiskFullSwitch, LogReader};

mod common;
#[path = "common/live.rs"]
mod live;

#[tokio::test(start_paused = true)]
async fn a_full_disk_keeps_tracking_and_recording_resumes_in_a_new_file() {
    let disk = DiskFullSwitch::new();
    let mut daemon = live::start(&common::merge_short(), Arc::new(disk.clone()), |cfg| {
        // retry on the next record: the test does not depend on how fast the host runs
        cfg.output.retry_initial_secs = 0.0;
        cfg.output.retry_max_secs = 0.0;
    })
    .await;
    let (mut t0, mut freed_at) = (None, None);
    let switch = disk.clone();
    daemon
        .stream(|ev| {
            let secs = ev.t.secs_since(*t0.get_or_insert(ev.t));
            if secs >= 15.0 && freed_at.is_none() {
                switch.set_full(true);
            }
            if secs >= 25.0 && freed_at.is_none() && switch.refused() > 0 {
                switch.set_full(false);
                freed_at = Some(ev.t);
            }
        })
        .await;
    // the summary comes out although the recording failed
    let (summary, dir, _) = daemon.stop().await;
    let freed_at = freed_at.expect("a write failed while the disk was full, and it was freed");

    // the cause in plain words, naming the file
    let first = summary.recording_failures.first().expect("a write failure");
    let (cause, disk_full) = (&first.error, first.disk_full);
    assert!(
        disk_full && cause.contains("No space left on device (os error 28)"),
        "{cause}"
    );
    let name = first
        .path
        .file_name()
        .unwrap()
        .to_string_lossy()
        .to_string();
    assert!(first.error.contains(&name), "{}", first.error);
    assert!(summary.log_stopped_drops > 0);
    // tracking went on, and the trajectories that ended after the disk was freed are in the
    // new, finished file (the PyPI reader's check of such a file is in trajx-log's
    // tests/disk_full.rs)
    let resumed = summary.files.last().unwrap();
    assert_ne!(resumed, &first.path);
    let log = LogReader::open(resumed).unwrap();
    assert!(log.recovery().complete, "{:?}", log.recovery());
    let later = log
        .trajectories()
        .map(|r| r.unwrap().trajectory)
        .filter(|t| t.end().is_some_and(|e| e > freed_at))
        .count();
    assert!(later >= 3, "{later} trajectories in the resumed file");
    assert!(summary.stats.trajectories >= 10);

    // the file abandoned when the disk filled was finished once writing succeeded again: it
    // kept what reached the disk and is listed with the run's files
    assert_eq!(summary.salvaged.len(), 1, "{:?}", summary.salvaged);
    let salvaged = &summary.salvaged[0];
    println!("salvaged: {}", salvaged.report().join("; "));
    assert_eq!(salvaged.output, first.path);
    // it kept the closed chunks and what of the open one had reached the disk (the writer
    // streams a chunk's compressed blocks out as it fills it): the scene's first 15 s are
    // over a MiB of JSON, so whole blocks of it, however fast the host
    assert!(salvaged.messages_kept > 0, "{:?}", salvaged.report());
    assert!(summary.files.contains(&first.path), "{:?}", summary.files);
    assert!(summary.unfinished_files.is_empty() && summary.salvage_failures == 0);
    // every file in the run's folder is a finished MCAP file for the PyPI reader (summary,
    // statistics, chunk indexes, every indexed message readable), and no hidden salvage
    // file is left
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir.path().join("live"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert_eq!(files, summary.files);
    let script = r#"
import sys
from mcap.reader import make_reader
for path in sys.argv[1:]:
    with open(path, "rb") as f:
        r = make_reader(f)
        summary = r.get_summary()
        assert summary is not None, f"{path}: no summary"
        indexed = sum(summary.statistics.channel_message_counts.values())
        assert summary.chunk_indexes or indexed == 0, f"{path}: no chunk index"
        n = sum(1 for _ in r.iter_messages())
        assert n == indexed, f"{path}: {n} messages, {indexed} indexed"
        print(n)
"#;
    let counts: Vec<u64> = run_test_python(script, &files)
        .expect("the PyPI mcap reader reads every file")
        .split_whitespace()
        .map(|n| n.parse().unwrap())
        .collect();
    println!("messages per file (PyPI mcap): {counts:?}");
    assert_eq!(counts.len(), files.len());
    let at = files.iter().position(|f| f == &first.path).unwrap();
    assert_eq!(counts[at], salvaged.messages_kept);
}
