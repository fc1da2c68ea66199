//! `FusionTracker::explain_camera` reports the camera gate's verdict per live track exactly as
//! `process` then decides, and `StepOutput::associations` names the track each measurement
//! updated or started. A tentative track of a single camera detection (no velocity estimate
//! yet) is continued only while its box is fresh (`FusionConfig::box_max_age_secs`) and
//! finishes once it is not; tracks with two or more updates keep the keep-alive.

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use trajx_core::{
    BBox, CameraDetection, CameraMeasurement, ObjectClass, SensorFrame, SensorId, Timestamp,
};
use trajx_track::{CameraGate, FusionConfig, FusionTracker, SensorMode};

fn t(secs: f64) -> Timestamp {
    Timestamp::from_secs_f64(100.0 + secs)
}

fn cam(x: f64, y: f64, u: f64) -> CameraMeasurement {
    CameraMeasurement {
        detection: CameraDetection {
            t: t(0.0),
            sensor: SensorId(1),
            bbox: BBox::new(u, 500.0, u + 60.0, 540.0).unwrap(),
            class: ObjectClass::Car,
            score: 0.9,
        },
        position_m: [x, y],
        position_cov: [[1.0, 0.0], [0.0, 0.01]],
        width_m: Some(1.8),
    }
}

fn frame(secs: f64, m: Vec<CameraMeasurement>) -> SensorFrame {
    SensorFrame::Camera {
        t: t(secs),
        sensor: SensorId(1),
        measurements: m,
    }
}

fn camera_only() -> FusionTracker {
    FusionTracker::new(FusionConfig {
        mode: SensorMode::CameraOnly,
        ..FusionConfig::default()
    })
    .unwrap()
}

#[test]
fn verdicts_match_what_process_does() {
    let mut tr = camera_only();
    let out = tr
        .process(&frame(0.0, vec![cam(100.0, 2.0, 900.0)]))
        .unwrap();
    assert_eq!(out.associations.len(), 1);
    assert!(out.associations[0].started);
    let id = out.associations[0].track_id;

    // 40 ms later: near and overlapping, admissible; 4 m sideways with a box still overlapping
    // by IoU 0.5, outside the gate (the unknown velocity makes the predicted lateral std
    // about 0.8 m); far off in the image with a fresh box, refused by IoU
    let near = cam(99.5, 2.02, 902.0);
    let aside = cam(99.5, 6.0, 920.0);
    let elsewhere = cam(99.5, 2.02, 1400.0);
    let verdict = |m: &CameraMeasurement| {
        let r = tr.explain_camera(t(0.04), SensorId(1), m);
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].track_id, id);
        assert!((r[0].since_update_secs - 0.04).abs() < 1e-9);
        r[0].gate
    };
    let CameraGate::Admissible { d2, iou, cost } = verdict(&near) else {
        panic!("near is admissible: {:?}", verdict(&near));
    };
    assert!(d2 < 13.8 && iou.unwrap() > 0.9 && cost > 0.0);
    assert!(matches!(verdict(&aside), CameraGate::OutsideGate { d2 } if d2 > 13.8));
    assert!(matches!(verdict(&elsewhere), CameraGate::IouTooLow { iou } if iou < 0.3));

    // process agrees: the near one updates the track, the other two start tracks
    let out = tr
        .process(&frame(0.04, vec![aside, near, elsewhere]))
        .unwrap();
    let by_index: Vec<_> = out
        .associations
        .iter()
        .map(|a| (a.index, a.track_id == id, a.started))
        .collect();
    assert_eq!(
        by_index,
        [(0, false, true), (1, true, false), (2, false, true)]
    );
    // nothing is explained for a measurement below sigma_l
    let mut weak = cam(99.0, 2.0, 902.0);
    weak.detection.score = 0.1;
    assert!(tr.explain_camera(t(0.08), SensorId(1), &weak).is_empty());
}

#[test]
fn a_single_detection_is_continued_while_its_box_is_fresh() {
    let mut tr = camera_only();
    let first = tr
        .process(&frame(0.0, vec![cam(50.0, 2.0, 900.0)]))
        .unwrap();
    let id = first.associations[0].track_id;
    // 90 ms later (the box's age limit is 0.1 s), an empty frame in between: continued
    tr.process(&frame(0.05, vec![])).unwrap();
    assert_eq!(tr.live_count(), 1);
    let out = tr
        .process(&frame(0.09, vec![cam(50.3, 2.0, 903.0)]))
        .unwrap();
    assert_eq!(out.associations.len(), 1);
    assert_eq!(out.associations[0].track_id, id);
    assert!(!out.associations[0].started);
    // with two updates it has a velocity: the keep-alive (0.5 s) holds across a 0.3 s gap
    tr.process(&frame(0.25, vec![])).unwrap();
    let out = tr
        .process(&frame(0.4, vec![cam(51.3, 2.0, 912.0)]))
        .unwrap();
    assert_eq!(out.associations[0].track_id, id);
    assert!(!out.associations[0].started);
    assert_eq!(tr.stats().tracks_discarded, 0);
}

#[test]
fn a_single_detection_finishes_once_its_box_is_stale() {
    let mut tr = camera_only();
    let first = tr
        .process(&frame(0.0, vec![cam(50.0, 2.0, 900.0)]))
        .unwrap();
    let id = first.associations[0].track_id;
    tr.process(&frame(0.08, vec![])).unwrap();
    assert_eq!(tr.live_count(), 1);
    // past the box's age limit, well inside the keep-alive: gone (discarded: tentative), and
    // a detection at the same place starts a new track
    let out = tr
        .process(&frame(0.15, vec![cam(50.0, 2.0, 900.0)]))
        .unwrap();
    assert!(out.finished.is_empty());
    assert_eq!(tr.stats().tracks_discarded, 1);
    assert_eq!(out.associations.len(), 1);
    assert!(out.associations[0].started);
    assert_ne!(out.associations[0].track_id, id);
    assert_eq!(tr.live_count(), 1);
}
