//! A full disk under the live daemon (issue 22, finding 4), in process: the short merge scene
//! streamed over loopback under a paused tokio clock into a daemon whose recording goes to a
//! disk that fills up 15 s into the scene and is freed again after 25 s (once a write has
//! failed). Before, the only error said "I/O error from writing, or reading a compression
//! stream", the recording never grew again, and the daemon ended with an error instead of its
//! summary.

use std::sync::Arc;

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
    let (summary, _dir, _) = daemon.stop().await;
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
}
