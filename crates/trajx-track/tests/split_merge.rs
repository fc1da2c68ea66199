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

mod support;

use support::{
    TRUCK, assert_two_with_one_radar_only, camera_frame, camera_measurement, radar_frame,
    radar_measurement, run, updates_by_sensor, vehicle_box,
};
use trajx_core::{ObjectClass, SensorFrame, Timestamp, TrackId};
use trajx_track::{FusionConfig, FusionTracker};

const Y_M: f64 = -2.0;
const SPEED_MPS: f64 = -25.0;
const SPLIT_SECS: (f64, f64) = (0.5, 1.0);
const CAMERA_FROM_SECS: f64 = 1.0;

fn truck_x(t: f64) -> f64 {
    250.0 + SPEED_MPS * t
}

fn radar(t_secs: f64) -> SensorFrame {
    let t = Timestamp::from_secs_f64(t_secs);
    let x = truck_x(t_secs);
    let mut measurements = vec![radar_measurement(t, 3, [x, Y_M], [SPEED_MPS, 0.0], TRUCK)];
    if (SPLIT_SECS.0..SPLIT_SECS.1).contains(&t_secs) {
        measurements.push(radar_measurement(
            t,
            4,
            [x - 5.0, Y_M],
            [SPEED_MPS, 0.0],
            TRUCK,
        ));
    }
    radar_frame(t_secs, measurements)
}

fn camera(t_secs: f64) -> SensorFrame {
    let t = Timestamp::from_secs_f64(t_secs);
    let x = truck_x(t_secs) - 4.0;
    camera_frame(
        t_secs,
        vec![camera_measurement(
            t,
            vehicle_box(900.0, x, 9000.0),
            ObjectClass::Truck,
            0.9,
            [x, Y_M],
            [[4.0, 0.0], [0.0, 0.01]],
            2.5,
        )],
    )
}

/// The reported tracks and the number of camera / radar updates of each.
fn scene(cfg: FusionConfig) -> Vec<(TrackId, usize, usize)> {
    let mut tracker = FusionTracker::new(cfg).unwrap();
    let mut frames: Vec<(f64, SensorFrame)> = Vec::new();
    for k in 0..=80 {
        let t = f64::from(k) * 0.05;
        frames.push((t, radar(t)));
    }
    for k in 0..75 {
        let t = CAMERA_FROM_SECS + 0.02 + f64::from(k) * 0.04;
        frames.push((t, camera(t)));
    }
    updates_by_sensor(&run(&mut tracker, frames, |_, _, _| {}))
}

#[test]
fn without_the_merge_the_split_leaves_two_single_sensor_tracks() {
    // the reproduction itself: the case the merge is for arises
    let tracks = scene(FusionConfig {
        merge_frames: 0,
        ..FusionConfig::default()
    });
    assert_two_with_one_radar_only(&tracks);
    assert!(
        tracks.iter().any(|&(_, cam, _)| cam > 0),
        "a camera-fed track: {tracks:?}"
    );
}

#[test]
fn a_radar_split_object_leaves_one_track_of_the_truck() {
    let tracks = scene(FusionConfig::default());
    assert_eq!(tracks.len(), 1, "one truck, one reported track: {tracks:?}");
    let (id, _, rad) = tracks[0];
    assert_eq!(
        id,
        TrackId(1),
        "the older (the truck's radar) track is kept"
    );
    assert!(rad >= 80, "it holds the truck's radar cycles: {tracks:?}");
}
