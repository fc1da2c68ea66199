//! A stalled disk under the live daemon (issue 22: the writer's back-pressure must not make a
//! hung disk hold the sensors): the merge scene streamed over loopback under a paused tokio
//! clock into a daemon whose recording disk stalls 20 s into the scene (every write blocks)
//! until the stream ends. The pipeline waits once for the writer's full queue
//! (`output.writer_wait_max_secs`), then drops and counts records without waiting; every
//! datagram is still received and tracked, and once the disk is released the file is
//! finished.

use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use tokio_util::sync::CancellationToken;
use trajx_daemon::sim::{site_config, stream_scene_with};
use trajx_log::{DiskStallSwitch, LogReader};
use trajx_sim::{RadarOutput, Scenario, Simulation};

#[tokio::test(start_paused = true)]
async fn a_stalled_disk_holds_the_pipeline_once_and_never_the_sensors() {
    let dir = tempfile::tempdir().unwrap();
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/scenarios/merge_short.toml");
    let mut scenario = Scenario::load(&path).unwrap();
    scenario.radar.output = RadarOutput::Both;
    // long enough for the stalled writer's queue (4096 records) to fill
    scenario.duration_secs = 90.0;
    let mut sim = Simulation::new(&scenario).unwrap();
    let mut cfg = site_config(sim.site(), &dir.path().join("live"));
    // a short wall-clock wait: the disk stays stalled, so it always ends without room
    cfg.output.writer_wait_max_secs = 0.05;
    let disk = DiskStallSwitch::new();
    let stop = CancellationToken::new();
    let (ready_tx, ready_rx) = tokio::sync::oneshot::channel();
    let daemon = tokio::spawn(trajx_daemon::daemon::run_with_storage(
        cfg,
        stop.clone(),
        Some(ready_tx),
        Arc::new(disk.clone()),
    ));
    let ready = ready_rx.await.unwrap();
    let (mut t0, mut stalled_at) = (None, None);
    let switch = disk.clone();
    let streamed = stream_scene_with(&mut sim, &ready, 1.0, |ev| {
        let secs = ev.t.secs_since(*t0.get_or_insert(ev.t));
        if secs >= 20.0 && stalled_at.is_none() {
            switch.set_stalled(true);
            stalled_at = Some(ev.t);
        }
    })
    .await
    .unwrap();
    tokio::time::sleep(Duration::from_secs(1)).await;
    assert!(disk.blocked() > 0, "the writer met the stalled disk");
    disk.set_stalled(false);
    stop.cancel();
    let summary = daemon.await.unwrap().unwrap();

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
    let stalled_at = stalled_at.unwrap();
    let before = log
        .trajectories()
        .map(|r| r.unwrap().trajectory)
        .filter(|t| t.end().is_some_and(|e| e < stalled_at))
        .count();
    assert!(before >= 1, "{before} trajectories from before the stall");
}
