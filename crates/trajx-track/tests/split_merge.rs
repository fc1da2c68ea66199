//! A radar split object must not leave a truck with two tracks (issue 22's soak: one vehicle,
//! one trajectory): the track-to-track merge ([`FusionConfig::merge_frames`]).
//!
//! A truck approaches at 25 m/s, seen by the radar (20 Hz) from 0 s. From 0.5 s to 1.0 s the
//! radar also reports a split object 5 m ahead of it, which starts (and confirms) its own
//! track. From 1.0 s the camera (25 Hz) sees the truck, its range 4 m short of the radar's at
//! that distance: its detections are nearer the split-born track (1 m) than the truck's radar
//! track (4 m), join the former and stay there, while the radar keeps the latter. Without the
//! merge both tracks were reported, each fed by one sensor; with it the younger (split-born)
//! one is dropped and one track is reported.

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use trajx_core::{
    BBox, CameraDetection, CameraMeasurement, ObjectClass, RadarMeasurement, RadarObject,
    ReferencePoint, SensorFrame, SensorId, Timestamp, TrackId,
};
use trajx_track::{FusionConfig, FusionTracker};

const CAM: SensorId = SensorId(1);
const RADAR: SensorId = SensorId(2);
const Y_M: f64 = -2.0;
const SPEED_MPS: f64 = -25.0;
const SPLIT_SECS: (f64, f64) = (0.5, 1.0);
const CAMERA_FROM_SECS: f64 = 1.0;

fn truck_x(t: f64) -> f64 {
    250.0 + SPEED_MPS * t
}

fn radar_measurement(t: Timestamp, id: u32, x: f64) -> RadarMeasurement {
    let object = RadarObject {
        t,
        sensor: RADAR,
        object_id: id,
        position_m: [x, Y_M],
        position_cov: [[0.06, 0.0], [0.0, 0.07]],
        velocity_mps: [SPEED_MPS, 0.0],
        velocity_cov: [[0.01, 0.0], [0.0, 0.09]],
        acceleration_mps2: None,
        heading_rad: None,
        length_m: Some(12.0),
        width_m: Some(2.5),
        height_m: Some(3.5),
        reference_point: ReferencePoint::FrontCentre,
        class: ObjectClass::Truck,
        existence_probability: Some(0.99),
    };
    RadarMeasurement {
        position_m: object.position_m,
        position_cov: object.position_cov,
        velocity_mps: object.velocity_mps,
        velocity_cov: object.velocity_cov,
        object,
    }
}

fn radar(t_secs: f64) -> SensorFrame {
    let t = Timestamp::from_secs_f64(t_secs);
    let x = truck_x(t_secs);
    let mut measurements = vec![radar_measurement(t, 3, x)];
    if (SPLIT_SECS.0..SPLIT_SECS.1).contains(&t_secs) {
        measurements.push(radar_measurement(t, 4, x - 5.0));
    }
    SensorFrame::Radar {
        t,
        sensor: RADAR,
        measurements,
    }
}

fn camera(t_secs: f64) -> SensorFrame {
    let t = Timestamp::from_secs_f64(t_secs);
    let x = truck_x(t_secs) - 4.0;
    let h = 9000.0 / x;
    SensorFrame::Camera {
        t,
        sensor: CAM,
        measurements: vec![CameraMeasurement {
            detection: CameraDetection {
                t,
                sensor: CAM,
                bbox: BBox::from_centre_size(900.0, 400.0 + 2000.0 / x, 1.3 * h, h).unwrap(),
                class: ObjectClass::Truck,
                score: 0.9,
            },
            position_m: [x, Y_M],
            position_cov: [[4.0, 0.0], [0.0, 0.01]],
            width_m: Some(2.5),
        }],
    }
}

/// The reported tracks and the number of camera / radar updates of each.
fn run(cfg: FusionConfig) -> Vec<(TrackId, usize, usize)> {
    let mut tracker = FusionTracker::new(cfg).unwrap();
    let mut frames: Vec<(i64, SensorFrame)> = Vec::new();
    for k in 0..=80 {
        let t = f64::from(k) * 0.05;
        frames.push(((t * 1e3).round() as i64, radar(t)));
    }
    for k in 0..75 {
        let t = CAMERA_FROM_SECS + 0.02 + f64::from(k) * 0.04;
        frames.push(((t * 1e3).round() as i64, camera(t)));
    }
    frames.sort_by_key(|(ms, f)| (*ms, matches!(f, SensorFrame::Camera { .. })));
    let mut finished = Vec::new();
    for (_, f) in &frames {
        finished.extend(tracker.process(f).unwrap().finished);
    }
    finished.extend(tracker.finish_all());
    finished
        .iter()
        .map(|f| {
            let cam = f
                .steps
                .iter()
                .filter(|s| s.sensor == CAM && s.observation.is_some())
                .count();
            let rad = f
                .steps
                .iter()
                .filter(|s| s.sensor == RADAR && s.observation.is_some())
                .count();
            (f.track_id, cam, rad)
        })
        .collect()
}

#[test]
fn without_the_merge_the_split_leaves_two_single_sensor_tracks() {
    // the reproduction itself: the case the merge is for arises
    let tracks = run(FusionConfig {
        merge_frames: 0,
        ..FusionConfig::default()
    });
    assert_eq!(tracks.len(), 2, "{tracks:?}");
    assert!(
        tracks.iter().any(|&(_, cam, rad)| cam == 0 && rad > 0),
        "a radar-only track: {tracks:?}"
    );
    assert!(
        tracks.iter().any(|&(_, cam, _)| cam > 0),
        "a camera-fed track: {tracks:?}"
    );
}

#[test]
fn a_radar_split_object_leaves_one_track_of_the_truck() {
    let tracks = run(FusionConfig::default());
    assert_eq!(tracks.len(), 1, "one truck, one reported track: {tracks:?}");
    let (id, _, rad) = tracks[0];
    assert_eq!(
        id,
        TrackId(1),
        "the older (the truck's radar) track is kept"
    );
    assert!(rad >= 80, "it holds the truck's radar cycles: {tracks:?}");
}
