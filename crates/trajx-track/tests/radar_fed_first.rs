//! A camera-fed track beside a vehicle's radar-fed track must not take that vehicle's radar
//! measurements: radar measurements go first to the confirmed tracks the radar feeds
//! ([`FusionConfig::radar_fed_first`]; issue 22's soak, chunk 22: one truck, two
//! trajectories).
//!
//! A truck approaches at 22 m/s, seen by the radar (a cycle every 60 ms, as the simulated
//! ARS548) from 0 s: track 1. Its lateral error is 0.6 m until 4.7 s, then 0 (a step of the
//! radar's slowly varying error), and its reports jitter a little from cycle to cycle. From 1.0
//! s to 2.4 s the radar also reports a split object at the truck's rear half, 8.7 m behind its
//! front: track 2. From 2.78 s, while track 2 still coasts, the camera (25 Hz; 2.4 m along its
//! line of sight, 0.06 m across) sees the truck: its first two detections, 5.5 m beyond the
//! front, are nearer track 2, which takes them and, through the box's IoU, the camera's later
//! detections at the front. These position-only updates drag track 2 over the 8.7 m and its
//! velocity some 8 m/s off, so the track-to-track merge's speed gate
//! ([`FusionConfig::merge_speed_mps`]) keeps it apart from track 1 for more than a second. As
//! its velocity comes back, its diffuse estimate (0.7 m, 1.3 m/s) is nearer, in squared
//! Mahalanobis distance, to the radar's measurement after the error's step than track 1 (0.05
//! m, whose lateral estimate lags the step). When every confirmed track competed alike, track
//! 2 took the radar before the merge's 25 frames were reached, became fused, so the merge no
//! longer applied, and track 1, starved, ended: both were reported, one camera-fed, one fed by
//! the radar alone. With the radar's own tracks first, track 1 keeps the radar, the merge
//! drops track 2, and one track is reported.

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

mod support;

use support::{
    TRUCK, assert_two_with_one_radar_only, camera_frame, camera_measurement, radar_frame,
    radar_measurement, run, updates_by_sensor, vehicle_box,
};
use trajx_core::{ObjectClass, SensorFrame, Timestamp, TrackId};
use trajx_track::{FusionConfig, FusionTracker};

const Y_M: f64 = 1.83;
const SPEED_MPS: f64 = -22.0;
const RADAR_CYCLE_SECS: f64 = 0.06;
/// The radar's lateral error, metres, until `ERROR_STEP_SECS`, then 0.
const RADAR_ERROR_Y_M: f64 = 0.6;
const ERROR_STEP_SECS: f64 = 4.7;
/// The radar's split object (its id, the interval, how far behind the front), seconds, metres.
const SPLIT_ID: u32 = 4;
const SPLIT_SECS: (f64, f64) = (1.0, 2.4);
const SPLIT_BEHIND_M: f64 = 8.7;
const CAMERA_FROM_SECS: f64 = 2.78;
/// The camera's first detections lie this far beyond the truck's front, metres.
const CAMERA_FIRST_BEYOND_M: f64 = 5.5;
const CAMERA_STD_M: (f64, f64) = (2.4, 0.06);

fn truck_x(t: f64) -> f64 {
    250.0 + SPEED_MPS * t
}

fn radar(k: u32) -> (f64, SensorFrame) {
    let t_secs = f64::from(k) * RADAR_CYCLE_SECS;
    let t = Timestamp::from_secs_f64(t_secs);
    let x = truck_x(t_secs);
    let kf = f64::from(k);
    // a deterministic jitter of the reports from cycle to cycle
    let error_y = if t_secs < ERROR_STEP_SECS {
        RADAR_ERROR_Y_M
    } else {
        0.0
    } + 0.3 * (kf * 2.1).sin();
    let mut measurements = vec![radar_measurement(
        t,
        3,
        [x + 0.1 * (kf * 0.7).sin(), Y_M + error_y],
        [SPEED_MPS, 0.3 * (kf * 1.3).sin()],
        TRUCK,
    )];
    if (SPLIT_SECS.0..SPLIT_SECS.1).contains(&t_secs) {
        measurements.push(radar_measurement(
            t,
            SPLIT_ID,
            [x + SPLIT_BEHIND_M, Y_M - 0.4],
            [SPEED_MPS, 0.0],
            TRUCK,
        ));
    }
    (t_secs, radar_frame(t_secs, measurements))
}

fn camera(k: u32) -> (f64, SensorFrame) {
    let t_secs = CAMERA_FROM_SECS + f64::from(k) * 0.04;
    let t = Timestamp::from_secs_f64(t_secs);
    let x = truck_x(t_secs) + if k < 2 { CAMERA_FIRST_BEYOND_M } else { 0.0 };
    let (sx, sy) = CAMERA_STD_M;
    let m = camera_measurement(
        t,
        vehicle_box(900.0, truck_x(t_secs), 9000.0),
        ObjectClass::Truck,
        0.9,
        [x, Y_M],
        [[sx * sx, 0.0], [0.0, sy * sy]],
        2.5,
    );
    (t_secs, camera_frame(t_secs, vec![m]))
}

/// The reported tracks with their camera / radar updates, and the tracks the truck's front
/// (radar object 3) updated, with the time.
#[expect(
    clippy::type_complexity,
    reason = "two plain lists of a test's results"
)]
fn scene(cfg: FusionConfig) -> (Vec<(TrackId, usize, usize)>, Vec<(f64, TrackId)>) {
    let mut tracker = FusionTracker::new(cfg).unwrap();
    let mut frames: Vec<(f64, SensorFrame)> = (0..100).map(radar).collect();
    frames.extend((0..75).map(camera));
    let mut front = Vec::new();
    let finished = run(&mut tracker, frames, |t, f, out| {
        if let SensorFrame::Radar { measurements, .. } = f {
            for a in &out.associations {
                if measurements[a.index].object.object_id == 3 {
                    front.push((t, a.track_id));
                }
            }
        }
    });
    (updates_by_sensor(&finished), front)
}

#[test]
fn without_radar_fed_first_the_camera_fed_track_takes_the_radar_and_two_tracks_remain() {
    // the reproduction itself: the case the rule is for arises
    let (tracks, front) = scene(FusionConfig {
        radar_fed_first: false,
        ..FusionConfig::default()
    });
    assert_two_with_one_radar_only(&tracks);
    assert!(
        front.iter().any(|&(_, id)| id == TrackId(2)),
        "the split-born, camera-fed track took the truck's radar: {front:?}"
    );
}

#[test]
fn the_truck_keeps_its_radar_track_and_comes_out_once() {
    let (tracks, front) = scene(FusionConfig::default());
    assert!(
        front.iter().all(|&(_, id)| id == TrackId(1)),
        "every radar report of the truck's front on its radar track: {front:?}"
    );
    assert_eq!(tracks.len(), 1, "one truck, one reported track: {tracks:?}");
    let (id, cam, rad) = tracks[0];
    assert_eq!(
        id,
        TrackId(1),
        "the older (the truck's radar) track is kept"
    );
    assert_eq!(rad, 100, "it holds every radar cycle of the front");
    assert!(cam > 0, "the camera joins it after the merge: {tracks:?}");
}
