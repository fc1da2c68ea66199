//! A stalled disk under the live daemon (issue 22: the writer's back-pressure must not make a
//! hung disk hold the sensors): the merge scene streamed over loopback under a paused tokio
//! clock into a daemon whose recording disk stalls 20 s into the scene (every write blocks)
//! until the stream ends. The pipeline waits once for the writer's full queue
//! (`output.writer_wait_max_secs`), then drops and counts records without waiting; every
//! datagram is still received and tracked, and once the disk is released the file is
//! finished. A disk that is never released again holds the shutdown at most
//! `output.finish_wait_max_secs`: the summary names the unfinished file and the records not
//! written.

use std::sync::Arc;

use trajx_log::{DiskStallSwitch, LogReader};
use trajx_sim::SimEvent;

mod common;
#[path = "common/live.rs"]
mod live;

/// An event editor that stalls `disk` once the scene has run 20 s.
fn stall_after_20_s(disk: &DiskStallSwitch) -> impl FnMut(&mut SimEvent) + '_ {
    let mut t0 = None;
    move |ev| {
        let secs = ev.t.secs_since(*t0.get_or_insert(ev.t));
        if secs >= 20.0 {
            disk.set_stalled(true);
        }
    }
}

#[tokio::test(start_paused = true)]
async fn a_stalled_disk_holds_the_pipeline_once_and_never_the_sensors() {
    let mut scenario = common::merge_short();
    // long enough for the stalled writer's queue (4096 records) to fill
    scenario.duration_secs = 90.0;
    let disk = DiskStallSwitch::new();
    let mut daemon = live::start(&scenario, Arc::new(disk.clone()), |cfg| {
        // a short wall-clock wait: the disk stays stalled, so it always ends without room
        cfg.output.writer_wait_max_secs = 0.05;
    })
    .await;
    let start = daemon.sim.start_time();
    let streamed = daemon.stream(stall_after_20_s(&disk)).await;
    let stalled_at = start.add_secs(20.0);
    assert!(disk.blocked() > 0, "the writer met the stalled disk");
    disk.set_stalled(false);
    let (summary, _dir, _) = daemon.stop().await;

    // the sensors and the pipeline lost nothing
    assert_eq!(
        summary.received.values().sum::<u64>(),
        streamed.radar_datagrams + streamed.camera_frames
    );
    assert_eq!(summary.channel_drops, 0);
    // one wait for the whole stall, then records dropped and counted without waiting (a
    // wait per record would make as many waits as drops; the writer catching up at shutdown
    // on a slow machine may add one or two)
    println!(
        "waits {}, timed out {}, dropped {}, backlog peak {}",
        summary.log_waits, summary.log_wait_timeouts, summary.log_drops, summary.log_backlog_peak
    );
    assert_eq!(summary.log_backlog_peak, 4096);
    assert!(summary.log_wait_timeouts >= 1);
    assert!(
        summary.log_waits <= 3 && summary.log_drops > 100,
        "{} waits for {} drops",
        summary.log_waits,
        summary.log_drops
    );
    // tracking went on through the stall
    assert!(summary.stats.trajectories >= 30, "{:?}", summary.stats);
    // released, the writer wrote its backlog and finished the file
    let file = summary.files.last().unwrap();
    let log = LogReader::open(file).unwrap();
    assert!(log.recovery().complete, "{:?}", log.recovery());
    let before = log
        .trajectories()
        .map(|r| r.unwrap().trajectory)
        .filter(|t| t.end().is_some_and(|e| e < stalled_at))
        .count();
    assert!(before >= 1, "{before} trajectories from before the stall");
}

/// Shutdown on a disk that never answers again: the writer cannot finish its file, and the
/// daemon waits for it at most `output.finish_wait_max_secs` (wall-clock time, here 50 ms),
/// then names the unfinished file and the records not written, and returns its summary.
/// Before, `LogWriter::finish` waited for the disk without a limit and the daemon never
/// returned (nor `trajx-rs run` printed its summary or exited).
#[tokio::test(start_paused = true)]
async fn shutdown_on_a_disk_that_never_answers_again_still_returns_the_summary() {
    let disk = DiskStallSwitch::new();
    let mut daemon = live::start(&common::merge_short(), Arc::new(disk.clone()), |cfg| {
        cfg.output.finish_wait_max_secs = 0.05;
    })
    .await;
    let streamed = daemon.stream(stall_after_20_s(&disk)).await;
    assert!(disk.blocked() > 0, "the writer met the stalled disk");
    // never released before the daemon has returned
    let (summary, _dir, _) = daemon.stop().await;
    let unfinished = summary
        .recording_unfinished
        .clone()
        .expect("the recording is reported unfinished");
    println!("{unfinished:?}, files {:?}", summary.files);
    assert!((unfinished.waited_secs - 0.05).abs() < 1e-9);
    // the file it was writing is named, and is the summary's last file
    let path = unfinished.path.expect("the open file is named");
    assert_eq!(summary.files.last(), Some(&path));
    // everything queued after the stall is counted as not written: the scene's last 25 s
    assert!(
        unfinished.unwritten_records > 100,
        "{} records not written",
        unfinished.unwritten_records
    );
    // the rest of the summary is complete: every datagram received and tracked
    assert_eq!(
        summary.received.values().sum::<u64>(),
        streamed.radar_datagrams + streamed.camera_frames
    );
    assert!(summary.stats.trajectories >= 10, "{:?}", summary.stats);
    assert!(path.exists(), "{}", path.display());
    // the disk stays stalled: the abandoned writer thread ends with the test's process
}
