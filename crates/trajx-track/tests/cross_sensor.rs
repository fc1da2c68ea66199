//! Camera and radar disagreeing about where the same vehicle is: one vehicle, one track.
//!
//! A car drives down the road at 20 m/s; the radar (20 Hz) sees it from 200 m, the camera
//! (25 Hz) from 150 m. The camera's position lies 1.2 m beyond the radar's along x (footpoint
//! bias, inside its large x variance) and 0.4 m beside it (registration error, far outside the
//! camera's small lateral variance), as on the simulated highway scene. Without
//! [`FusionConfig::cross_sensor_std_m`] the first camera detection fails the gate against the
//! radar's track and starts a duplicate; with it the camera joins the radar's track. In the
//! second scene the camera's position jumps 0.8 m sideways and stays there (a class or heading
//! correction flip) while the radar drops out for 0.3 s: the camera's updates pull the fused
//! track's lateral velocity about 4 m/s off, so that the radar's next cycle fails the
//! position + velocity gate. The radar's second, position-only stage
//! ([`FusionConfig::radar_position_gate_chi2`]) keeps it on the track; without it the radar
//! starts a second track.

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

mod support;

use support::{
    CAM, CAR, RADAR, camera_frame, camera_measurement, radar_frame, radar_measurement, vehicle_box,
};
use trajx_core::{ObjectClass, SensorFrame, Timestamp};
use trajx_track::{FinishedTrack, FusionConfig, FusionTracker};

const SPEED_MPS: f64 = -20.0;
const Y_M: f64 = 2.0;
const JUMP_M: f64 = 0.8;

fn x_at(t_secs: f64) -> f64 {
    200.0 + SPEED_MPS * t_secs
}

fn radar(t_secs: f64) -> SensorFrame {
    let t = Timestamp::from_secs_f64(t_secs);
    radar_frame(
        t_secs,
        vec![radar_measurement(
            t,
            3,
            [x_at(t_secs), Y_M],
            [SPEED_MPS, 0.0],
            CAR,
        )],
    )
}

/// The camera's measurement: `dy_m` beside the truth, 1.2 m beyond it, with the covariance the
/// pipeline gives (1 m footpoint std along the line of sight, pixel noise laterally).
fn camera(t_secs: f64, dy_m: f64) -> SensorFrame {
    let t = Timestamp::from_secs_f64(t_secs);
    let x = x_at(t_secs);
    camera_frame(
        t_secs,
        vec![camera_measurement(
            t,
            vehicle_box(900.0 + 2.0 * dy_m, x, 6000.0),
            ObjectClass::Car,
            0.9,
            [x + 1.2, Y_M + dy_m],
            [[1.0 + 0.003 * x, 0.0], [0.0, 0.003]],
            1.8,
        )],
    )
}

/// Runs the two sensors over the car's drive; `dy_m(t)` is the camera's lateral offset; the
/// radar drops out over `radar_gap_secs`.
fn run(
    cfg: FusionConfig,
    dy_m: impl Fn(f64) -> f64,
    radar_gap_secs: std::ops::Range<f64>,
) -> Vec<FinishedTrack> {
    let mut tracker = FusionTracker::new(cfg).unwrap();
    let mut frames: Vec<(f64, SensorFrame)> = Vec::new();
    for k in 0..160 {
        let ts = f64::from(k) * 0.05 + 0.013;
        if !radar_gap_secs.contains(&ts) {
            frames.push((ts, radar(ts)));
        }
    }
    for k in 0..200 {
        let ts = f64::from(k) * 0.04;
        if x_at(ts) <= 150.0 {
            // (as counted by `camera_frames`)
            frames.push((ts, camera(ts, dy_m(ts))));
        }
    }
    support::run(&mut tracker, frames, |_, _, _| {})
}

/// Camera frames of the drive (the camera sees the car from 150 m).
fn camera_frames() -> usize {
    (0..200)
        .filter(|&k| x_at(f64::from(k) * 0.04) <= 150.0)
        .count()
}

fn sensors_of(track: &FinishedTrack) -> (usize, usize) {
    let cam = track.steps.iter().filter(|s| s.sensor == CAM).count();
    let radar = track.steps.iter().filter(|s| s.sensor == RADAR).count();
    (cam, radar)
}

#[test]
fn camera_joins_the_radar_track_despite_the_registration_offset() {
    let offset = |_t: f64| 0.4;
    let fused = run(FusionConfig::default(), offset, 0.0..0.0);
    assert_eq!(fused.len(), 1, "one car, one track: {:?}", fused.len());
    let (cam, radar) = sensors_of(&fused[0]);
    assert_eq!(
        cam,
        camera_frames(),
        "every camera frame updates the radar's track"
    );
    assert_eq!(radar, 160);

    // the measurement covariances alone: the camera starts a track of its own
    let strict = run(
        FusionConfig {
            cross_sensor_std_m: 0.0,
            ..FusionConfig::default()
        },
        offset,
        0.0..0.0,
    );
    assert_eq!(strict.len(), 2, "the failure this guards against");
}

#[test]
fn radar_corrects_a_velocity_the_camera_pulled_off() {
    // the camera agrees with the radar until it jumps 0.8 m sideways at 4.0 s, while the
    // radar drops out from 3.9 s to 4.2 s
    let jump = |t: f64| if t >= 4.0 { JUMP_M } else { 0.0 };
    let gap = 3.9..4.2;
    let fused = run(FusionConfig::default(), jump, gap.clone());
    assert_eq!(fused.len(), 1, "one car, one track");
    let (cam, radar) = sensors_of(&fused[0]);
    assert_eq!((cam, radar), (camera_frames(), 154));

    let first_stage_only = run(
        FusionConfig {
            radar_position_gate_chi2: 0.0,
            ..FusionConfig::default()
        },
        jump,
        gap,
    );
    // the failure this guards against: the radar's first cycles after the gap fail the fused
    // track's gate and start a track of their own, which the fused track misses (with confirmed
    // tracks assigned first, that track dies tentative once the fused track's widened gate takes
    // the radar again; before, it kept the radar and was reported as a second track)
    let (cam, radar) = first_stage_only.iter().map(sensors_of).max().unwrap();
    assert_eq!(cam, camera_frames());
    assert!(
        radar < 154,
        "without the second stage the fused track keeps every radar cycle ({radar}): the \
         failure this guards against does not show"
    );
}
