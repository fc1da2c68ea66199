//! The daemon in process, on loopback UDP: [`trajx_daemon::run`] on port-0 sockets in a tokio
//! test with a paused clock, the simulator's ARS548 datagrams and camera detection frames
//! streamed into the ready addresses in virtual time (no wall-clock sleep or deadline: the
//! clock only moves on when every task is idle), stopped by cancelling its token. Then the
//! recording is replayed offline and compared with the live one byte for byte: both paths
//! write their records through the one mapping `trajx_daemon::log_record`.

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use tokio_util::sync::CancellationToken;
use trajx_core::Trajectory;
use trajx_daemon::sim::{site_config, stream_scene};
use trajx_daemon::{RunSummary, SiteConfig};
use trajx_log::{LogReader, LogWriter};
use trajx_sim::{Simulation, VehicleTruth};
use trajx_track::SensorMode;

/// A live run of the short merge scene: its configuration, recording and summary, and the
/// vehicles that crossed the view.
struct LiveRun {
    dir: tempfile::TempDir,
    cfg: SiteConfig,
    summary: RunSummary,
    crossed: Vec<VehicleTruth>,
}

async fn live_run() -> LiveRun {
    let dir = tempfile::tempdir().unwrap();
    let mut sim = Simulation::new(&common::merge_short()).unwrap();
    let cfg = site_config(sim.site(), &dir.path().join("live"));
    let stop = CancellationToken::new();
    let (ready_tx, ready_rx) = tokio::sync::oneshot::channel();
    let daemon = tokio::spawn(trajx_daemon::run(cfg.clone(), stop.clone(), Some(ready_tx)));
    let ready = ready_rx.await.unwrap();
    let streamed = stream_scene(&mut sim, &ready, 1.0).await.unwrap();
    assert!(streamed.radar_datagrams > 500 && streamed.camera_frames > 500);
    // Virtual time: this sleep ends only once every task is idle, i.e. once the daemon has
    // taken every datagram from its sockets; then stop it as SIGTERM would.
    tokio::time::sleep(Duration::from_secs(1)).await;
    stop.cancel();
    let summary = daemon.await.unwrap().unwrap();
    assert_eq!(
        (summary.channel_drops, summary.log_drops),
        (0, 0),
        "nothing dropped"
    );
    assert_eq!(
        summary.received.values().sum::<u64>(),
        streamed.radar_datagrams + streamed.camera_frames,
        "every datagram received"
    );
    let crossed: Vec<VehicleTruth> = sim
        .ground_truth()
        .iter()
        .filter(|v| {
            let xs: Vec<f64> = v.samples.iter().map(|s| s.position_m[0]).collect();
            xs.iter().any(|&x| x > 130.0) && xs.iter().any(|&x| x < 40.0)
        })
        .cloned()
        .collect();
    assert!(
        crossed.len() >= 5,
        "the scene should have traffic: {} crossed",
        crossed.len()
    );
    LiveRun {
        dir,
        cfg,
        summary,
        crossed,
    }
}

/// Every message of a recording but the health diagnostics (live only), by topic: log time
/// and the encoded bytes, in order.
fn messages(files: &[PathBuf]) -> BTreeMap<String, Vec<(u64, Vec<u8>)>> {
    let log = LogReader::open_all(files).unwrap();
    assert!(log.recovery().complete, "{:?}", log.recovery());
    let mut out: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    for m in log.messages() {
        if m.topic != trajx_log::topics::DIAGNOSTICS {
            out.entry(m.topic.clone())
                .or_default()
                .push((m.log_time_ns, m.data.clone()));
        }
    }
    out
}

fn trajectories(files: &[PathBuf]) -> Vec<Trajectory> {
    let log = LogReader::open_all(files).unwrap();
    log.trajectories().map(|r| r.unwrap().trajectory).collect()
}

/// The offline run of a recording (as `trajx-rs replay`), recorded into `dir`.
fn replay(recording: &[PathBuf], cfg: &SiteConfig, dir: &Path) -> Vec<PathBuf> {
    let (raw, _) = trajx_daemon::offline::read_recording(recording).unwrap();
    let writer = LogWriter::spawn(trajx_daemon::site::log_config(cfg, dir, "replay")).unwrap();
    let sender = writer.sender();
    trajx_daemon::offline::run_offline(cfg, SensorMode::Fused, raw, Some(&sender), || {}).unwrap();
    drop(sender);
    writer
        .finish()
        .unwrap()
        .files
        .into_iter()
        .map(|f| f.path)
        .collect()
}

/// Mean distance between a trajectory and the truth over the truth's samples in the zone that
/// the trajectory covers, and the share of those samples it covers.
fn fit(tr: &Trajectory, truth: &VehicleTruth) -> (f64, f64) {
    // the evaluation zone, where camera and radar both see
    let zone = trajx_eval::eval::EvalConfig::default();
    let zone: Vec<_> = truth
        .samples
        .iter()
        .filter(|s| (zone.d_min_m..=zone.d_max_m).contains(&s.position_m[0]))
        .collect();
    let mut sum = 0.0;
    let mut n = 0usize;
    for s in &zone {
        if let Some(p) = tr.interpolate(s.t) {
            sum += (p.position_m[0] - s.position_m[0]).hypot(p.position_m[1] - s.position_m[1]);
            n += 1;
        }
    }
    if n == 0 {
        return (f64::INFINITY, 0.0);
    }
    (sum / n as f64, n as f64 / zone.len().max(1) as f64)
}

/// A trajectory that follows a vehicle: track id, mean distance (m), share of the vehicle's
/// visible path it covers.
type Followed = (u64, f64, f64);

/// For each vehicle that crossed the view: the trajectories that follow it (mean distance
/// under 2 m over more than 10 % of its visible part) with their distance and cover.
fn matches(run: &LiveRun) -> Vec<(u64, Vec<Followed>)> {
    let live = trajectories(&run.summary.files);
    run.crossed
        .iter()
        .map(|v| {
            let matched = live
                .iter()
                .map(|t| {
                    let (d, c) = fit(t, v);
                    (t.track_id.0, d, c)
                })
                .filter(|(_, d, c)| *d < 2.0 && *c > 0.1)
                .collect();
            (v.id, matched)
        })
        .collect()
}

/// The promise replay rests on: the same scene live over loopback and through replay writes
/// the same records, byte for byte (raw measurements, track states, trajectories), and every
/// crossing vehicle is followed over most of its visible path.
#[tokio::test(start_paused = true)]
async fn live_and_replay_write_the_same_records_byte_for_byte() {
    let run = live_run().await;
    let live = messages(&run.summary.files);
    for topic in [
        trajx_log::topics::CAMERA_DETECTIONS,
        trajx_log::topics::RADAR_OBJECTS,
        trajx_log::topics::TRACKS,
        trajx_log::topics::TRAJECTORIES,
    ] {
        assert!(
            live.get(topic).is_some_and(|m| m.len() >= 5),
            "{topic}: {:?} messages",
            live.get(topic).map(Vec::len)
        );
    }
    // replay takes the site from the recording, as `trajx-rs replay` without `--config` does
    let (_, stored) = trajx_daemon::offline::read_recording(&run.summary.files).unwrap();
    let stored = stored.expect("the recording holds its site configuration");
    assert_eq!(
        toml::to_string(&stored).unwrap(),
        toml::to_string(&run.cfg).unwrap()
    );
    let replayed = messages(&replay(
        &run.summary.files,
        &stored,
        &run.dir.path().join("replay"),
    ));
    assert_eq!(
        live.keys().collect::<Vec<_>>(),
        replayed.keys().collect::<Vec<_>>()
    );
    for (topic, l) in &live {
        let r = &replayed[topic];
        assert_eq!(l.len(), r.len(), "{topic}: message count");
        if let Some(k) = l.iter().zip(r).position(|(a, b)| a != b) {
            panic!(
                "{topic}: message {k} differs\nlive:   {}\nreplay: {}",
                String::from_utf8_lossy(&l[k].1),
                String::from_utf8_lossy(&r[k].1)
            );
        }
    }
    let lost: Vec<String> = matches(&run)
        .into_iter()
        .filter(|(_, m)| !m.iter().any(|(_, _, c)| *c > 0.5))
        .map(|(id, m)| format!("vehicle {id}: {m:?}"))
        .collect();
    assert!(
        lost.is_empty(),
        "vehicles without a covering trajectory:\n{}",
        lost.join("\n")
    );
}

/// The bar: every vehicle that crossed the view has exactly one trajectory, and no
/// trajectory is split.
#[tokio::test(start_paused = true)]
async fn every_crossing_vehicle_has_exactly_one_trajectory() {
    let run = live_run().await;
    let failures: Vec<String> = matches(&run)
        .into_iter()
        .filter(|(_, m)| m.len() != 1 || m.iter().filter(|(_, _, c)| *c > 0.9).count() != 1)
        .map(|(id, m)| format!("vehicle {id}: tracks {m:?}"))
        .collect();
    assert!(
        failures.is_empty(),
        "{} of {} vehicles not tracked once:\n{}",
        failures.len(),
        run.crossed.len(),
        failures.join("\n")
    );
    // Any configuration value can be overridden for a replay: resampling the finished
    // trajectories at 10 Hz keeps the tracks and puts every sample on a 0.1 s grid.
    let cfg = run
        .cfg
        .with_overrides(&["finalise.resample_hz=10".to_owned()])
        .unwrap();
    let resampled = trajectories(&replay(
        &run.summary.files,
        &cfg,
        &run.dir.path().join("replay-10hz"),
    ));
    assert_eq!(resampled.len(), trajectories(&run.summary.files).len());
    for tr in &resampled {
        for w in tr.points.windows(2) {
            let dt = w[1].t.secs_since(w[0].t);
            assert!(
                (dt - 0.1).abs() < 1e-6,
                "track {:?}: step {dt} s",
                tr.track_id
            );
        }
    }
}

/// A radar on a SocketCAN interface that cannot be opened (this build machine's kernel has no
/// AF_CAN at all; elsewhere the interface does not exist) is retried with back-off while the
/// daemon keeps running, and stops cleanly: after 2 s of (virtual) time with a 0.2 s initial
/// back-off doubling, it has failed at 0, 0.2, 0.6 and 1.4 s.
#[tokio::test(start_paused = true)]
async fn a_socketcan_radar_that_cannot_open_is_retried_with_back_off() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = SiteConfig::parse(&format!(
        "[output]\ndir = {:?}\n[pipeline]\nrestart_backoff_initial_secs = 0.2\n\
         [[radar]]\nid = 4\nformat = \"ars408_socketcan\"\ncan_interface = \"trajxcan9\"\n",
        dir.path().join("rec")
    ))
    .unwrap();
    let stop = CancellationToken::new();
    let daemon = tokio::spawn(trajx_daemon::run(cfg, stop.clone(), None));
    tokio::time::sleep(Duration::from_secs(2)).await;
    stop.cancel();
    let summary = daemon.await.unwrap().unwrap();
    assert_eq!(summary.restarts.get(&4), Some(&4), "{:?}", summary.restarts);
    assert_eq!(summary.received.get(&4), Some(&0));
}

/// A camera's `allowed_sources` works like a radar's: with only a foreign address allowed,
/// every camera datagram is counted as rejected (not malformed), none reaches the tracker, and
/// the radar's data still does.
#[tokio::test(start_paused = true)]
async fn a_camera_allow_list_rejects_other_sources_and_counts_them_apart() {
    let dir = tempfile::tempdir().unwrap();
    let mut sim = Simulation::new(&common::merge_short()).unwrap();
    let mut cfg = site_config(sim.site(), &dir.path().join("live"));
    let camera_id = cfg.camera[0].id;
    match &mut cfg.camera[0].source {
        trajx_daemon::config::CameraSource::DetectionsUdp {
            allowed_sources, ..
        } => *allowed_sources = vec![std::net::IpAddr::from([192, 0, 2, 1])],
        other => panic!("the simulated camera sends detection datagrams, got {other:?}"),
    }
    let stop = CancellationToken::new();
    let (ready_tx, ready_rx) = tokio::sync::oneshot::channel();
    let daemon = tokio::spawn(trajx_daemon::run(cfg, stop.clone(), Some(ready_tx)));
    let ready = ready_rx.await.unwrap();
    let streamed = stream_scene(&mut sim, &ready, 1.0).await.unwrap();
    tokio::time::sleep(Duration::from_secs(1)).await;
    stop.cancel();
    let summary = daemon.await.unwrap().unwrap();
    assert_eq!(
        summary.rejected.get(&camera_id).copied(),
        Some(streamed.camera_frames)
    );
    assert_eq!(summary.malformed.get(&camera_id).copied(), Some(0));
    assert!(summary.stats.trajectories > 0, "the radar still tracks");
}
