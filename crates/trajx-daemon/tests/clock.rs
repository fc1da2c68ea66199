//! Sensor time stamps checked against receipt (issue 22, finding 3), in process: the daemon on
//! port-0 loopback sockets under a paused tokio clock, the simulator's scene streamed into it
//! in virtual time with some sensor's time stamps damaged on the way (no wall-clock sleep: the
//! receipt clock hardly moves while the data's time runs, which the check must tolerate).
//!
//! Before the check, one detection frame stamped a year ahead stretched the recording to 31.5
//! million seconds and made every later frame late (and, until the first frames had to agree,
//! still did when it was the sensor's first); a radar 5 s ahead for 10 s pushed the
//! ordering window ahead, so the camera's frames were dropped as late, and the health line
//! said "ok".

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use trajx_core::{Timestamp, Trajectory};
use trajx_daemon::RunSummary;
use trajx_log::{HealthStatus, LogReader};
use trajx_sensors::ars548::{self, Ars548Message};
use trajx_sim::{SimEvent, SimEventKind, Simulation, VehicleTruth};

mod common;
#[path = "common/live.rs"]
mod live;

/// The short merge scene through a live daemon, with `edit` applied to every event sent.
async fn run_edited(
    edit: impl FnMut(&mut SimEvent),
) -> (tempfile::TempDir, RunSummary, Simulation, u64) {
    let mut daemon = live::start(
        &common::merge_short(),
        trajx_log::FileSystem::shared(),
        |_| {},
    )
    .await;
    let streamed = daemon.stream(edit).await;
    let (summary, dir, sim) = daemon.stop().await;
    assert_eq!(
        summary.received.values().sum::<u64>(),
        streamed.radar_datagrams + streamed.camera_frames,
        "every datagram received"
    );
    assert_eq!((summary.channel_drops, summary.log_drops), (0, 0));
    (dir, summary, sim, streamed.radar_datagrams)
}

/// Shifts an ARS548 object list's time stamp by `secs`; `false` for other datagrams.
fn shift_datagram(bytes: &mut Vec<u8>, secs: f64) -> bool {
    let Ok(Ars548Message::ObjectList(mut list)) = ars548::decode(bytes) else {
        return false;
    };
    let t = list.time.timestamp().add_secs(secs);
    list.time = ars548::SensorTime::from_timestamp(t).unwrap();
    *bytes = ars548::encode_object_list(&list).unwrap();
    true
}

/// The vehicles that crossed the view (as the loopback tests define it) after `after`.
fn crossed_after(sim: &Simulation, after: Timestamp) -> Vec<VehicleTruth> {
    sim.ground_truth()
        .iter()
        .filter(|v| {
            let inside: Vec<_> = v
                .samples
                .iter()
                .filter(|s| (40.0..=130.0).contains(&s.position_m[0]))
                .collect();
            v.samples.iter().any(|s| s.position_m[0] > 130.0)
                && v.samples.iter().any(|s| s.position_m[0] < 40.0)
                && inside.first().is_some_and(|s| s.t > after)
        })
        .cloned()
        .collect()
}

/// Share of a vehicle's samples in 40..130 m that a trajectory follows within 2 m.
fn cover(tr: &Trajectory, v: &VehicleTruth) -> f64 {
    let zone: Vec<_> = v
        .samples
        .iter()
        .filter(|s| (40.0..=130.0).contains(&s.position_m[0]))
        .collect();
    let near = zone
        .iter()
        .filter(|s| {
            tr.interpolate(s.t).is_some_and(|p| {
                (p.position_m[0] - s.position_m[0]).hypot(p.position_m[1] - s.position_m[1]) < 2.0
            })
        })
        .count();
    near as f64 / zone.len().max(1) as f64
}

/// Checks a run in which one camera frame of `cameras` was damaged: that frame alone refused,
/// no frame late, the recording spanning the scene, every other camera frame recorded.
/// Returns the recording.
fn assert_one_camera_frame_refused(
    summary: &RunSummary,
    sim: &Simulation,
    cameras: u64,
) -> LogReader {
    let camera = sim.site().camera_sensor_id;
    println!(
        "clock refused {:?}, late {}, trajectories {}",
        summary.clock_refused, summary.stats.reorder.late, summary.stats.trajectories
    );
    assert_eq!(summary.clock_refused.get(&camera), Some(&1));
    assert_eq!(summary.clock_refused.values().sum::<u64>(), 1);
    assert_eq!(
        summary.stats.reorder.late, 0,
        "no later frame dropped as late"
    );
    let log = LogReader::open_all(&summary.files).unwrap();
    let times: Vec<u64> = log.messages().iter().map(|m| m.log_time_ns).collect();
    let span_secs = (times.iter().max().unwrap() - times.iter().min().unwrap()) as f64 * 1e-9;
    println!("recording span {span_secs} s");
    assert!(
        span_secs < 60.0,
        "the 45 s scene's recording spans {span_secs} s"
    );
    // the camera's other frames all reached the recording
    let frames = log
        .raw_measurements()
        .filter(|r| matches!(r, Ok(trajx_core::RawRecord::Camera(_))))
        .count();
    assert_eq!(frames as u64, cameras - 1);
    assert!(summary.stats.trajectories > 5);
    log
}

/// Each of `vehicles` has one trajectory in `log` that follows it over most of its way.
fn assert_each_followed_once(log: &LogReader, vehicles: &[VehicleTruth]) {
    let trajectories: Vec<Trajectory> = log.trajectories().map(|r| r.unwrap().trajectory).collect();
    for v in vehicles {
        let covering: Vec<f64> = trajectories
            .iter()
            .map(|tr| cover(tr, v))
            .filter(|c| *c > 0.1)
            .collect();
        assert!(
            covering.len() == 1 && covering[0] > 0.9,
            "vehicle {}: covers {covering:?}",
            v.id
        );
    }
}

#[tokio::test(start_paused = true)]
async fn a_detection_frame_a_year_ahead_is_refused_and_stretches_nothing() {
    let mut cameras = 0;
    let (_dir, summary, sim, _) = run_edited(|ev| {
        if let SimEventKind::CameraFrame(f) = &mut ev.kind {
            cameras += 1;
            if cameras == 300 {
                f.t = f.t.add_secs(365.0 * 86_400.0);
            }
        }
    })
    .await;
    assert_one_camera_frame_refused(&summary, &sim, cameras);
}

/// A sensor whose very first frame is a year ahead. Before, the first frame set the clock
/// check's anchor: accepted, it moved the ordering window a year ahead, every later frame was
/// older than the anchor (accepted, then dropped as late), and the recording spanned a year.
/// Now the first frames wait until two agree, and the year-ahead one, agreeing with none, is
/// refused and counted.
#[tokio::test(start_paused = true)]
async fn a_first_frame_a_year_ahead_is_refused_and_the_rest_of_the_run_is_intact() {
    let mut cameras = 0;
    let (_dir, summary, sim, _) = run_edited(|ev| {
        if let SimEventKind::CameraFrame(f) = &mut ev.kind {
            cameras += 1;
            if cameras == 1 {
                f.t = f.t.add_secs(365.0 * 86_400.0);
            } else if cameras % 10 == 0 {
                // as if it had travelled 40 ms longer than its neighbours: in time for the
                // ordering window (0.15 s), late for a window the bad frame had moved
                f.t = f.t.add_secs(-0.04);
            }
        }
    })
    .await;
    let log = assert_one_camera_frame_refused(&summary, &sim, cameras);
    // every vehicle that crossed the view has one trajectory following it
    let crossed = crossed_after(&sim, sim.start_time());
    assert!(crossed.len() >= 5, "{} vehicles crossed", crossed.len());
    assert_each_followed_once(&log, &crossed);
}

#[tokio::test(start_paused = true)]
async fn a_radar_five_seconds_ahead_for_ten_seconds_is_refused_and_reported_degraded() {
    let mut t0 = None;
    let mut shifted = 0u64;
    let (_dir, summary, sim, _) = run_edited(|ev| {
        let start = *t0.get_or_insert(ev.t);
        let secs = ev.t.secs_since(start);
        if let SimEventKind::RadarDatagram { bytes, .. } = &mut ev.kind
            && (10.0..20.0).contains(&secs)
            && shift_datagram(bytes, 5.0)
        {
            shifted += 1;
        }
    })
    .await;
    let radar = sim.site().radar.sensor_id;
    let t0 = t0.unwrap();
    assert!(shifted > 100, "{shifted} radar datagrams shifted");
    assert_eq!(summary.clock_refused.get(&radar), Some(&shifted));
    assert_eq!(
        summary.stats.reorder.late, 0,
        "the camera's frames not late"
    );
    let log = LogReader::open_all(&summary.files).unwrap();
    // the health reports during the step say the radar is degraded, those before it ok
    let statuses: Vec<(f64, HealthStatus)> = log
        .diagnostics()
        .map(|d| d.unwrap())
        .flat_map(|d| {
            let t = d.t.secs_since(t0);
            d.sensors
                .into_iter()
                .filter(|s| s.sensor.0 == radar)
                .map(move |s| (t, s.status))
        })
        .collect();
    assert!(
        statuses
            .iter()
            .any(|(t, s)| (10.0..25.0).contains(t) && *s == HealthStatus::Degraded),
        "{statuses:?}"
    );
    assert!(
        statuses
            .iter()
            // the last report, at shutdown after the scene, finds the sensors silent
            .filter(|(t, _)| *t < 9.0 || (26.0..44.0).contains(t))
            .all(|(_, s)| *s == HealthStatus::Ok),
        "{statuses:?}"
    );
    // trajectories afterwards fine: every vehicle entering the view after the step has one
    // trajectory that follows it over most of its way
    let later = crossed_after(&sim, t0.add_secs(21.0));
    assert!(later.len() >= 3, "{} vehicles after the step", later.len());
    assert_each_followed_once(&log, &later);
}
