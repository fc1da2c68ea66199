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

use trajx_core::{
    BBox, CameraDetection, CameraMeasurement, ObjectClass, RadarMeasurement, RadarObject,
    ReferencePoint, SensorFrame, SensorId, Timestamp,
};
use trajx_track::{FinishedTrack, FusionConfig, FusionTracker};

const CAM: SensorId = SensorId(1);
const RADAR: SensorId = SensorId(2);
const SPEED_MPS: f64 = -20.0;
const Y_M: f64 = 2.0;
const JUMP_M: f64 = 0.8;

fn x_at(t_secs: f64) -> f64 {
    200.0 + SPEED_MPS * t_secs
}

fn radar(t_secs: f64) -> SensorFrame {
    let t = Timestamp::from_secs_f64(t_secs);
    let object = RadarObject {
        t,
        sensor: RADAR,
        object_id: 3,
        position_m: [x_at(t_secs), Y_M],
        position_cov: [[0.06, 0.0], [0.0, 0.07]],
        velocity_mps: [SPEED_MPS, 0.0],
        velocity_cov: [[0.01, 0.0], [0.0, 0.09]],
        acceleration_mps2: None,
        heading_rad: None,
        length_m: Some(4.6),
        width_m: Some(1.9),
        height_m: Some(1.5),
        reference_point: ReferencePoint::FrontCentre,
        class: ObjectClass::Car,
        existence_probability: Some(0.99),
    };
    SensorFrame::Radar {
        t,
        sensor: RADAR,
        measurements: vec![RadarMeasurement {
            position_m: object.position_m,
            position_cov: object.position_cov,
            velocity_mps: object.velocity_mps,
            velocity_cov: object.velocity_cov,
            object,
        }],
    }
}

/// The camera's measurement: `dy_m` beside the truth, 1.2 m beyond it, with the covariance the
/// pipeline gives (1 m footpoint std along the line of sight, pixel noise laterally).
fn camera(t_secs: f64, dy_m: f64) -> SensorFrame {
    let t = Timestamp::from_secs_f64(t_secs);
    let x = x_at(t_secs);
    // a box growing as the car approaches (consecutive boxes overlap well)
    let h = 6000.0 / x;
    let bbox = BBox::from_centre_size(900.0 + 2.0 * dy_m, 400.0 + 2000.0 / x, 1.3 * h, h).unwrap();
    SensorFrame::Camera {
        t,
        sensor: CAM,
        measurements: vec![CameraMeasurement {
            detection: CameraDetection {
                t,
                sensor: CAM,
                bbox,
                class: ObjectClass::Car,
                score: 0.9,
            },
            position_m: [x + 1.2, Y_M + dy_m],
            position_cov: [[1.0 + 0.003 * x, 0.0], [0.0, 0.003]],
            width_m: Some(1.8),
        }],
    }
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
    frames.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut finished = Vec::new();
    for (_, f) in &frames {
        finished.extend(tracker.process(f).unwrap().finished);
    }
    finished.extend(tracker.finish_all());
    finished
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
