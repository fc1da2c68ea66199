//! Bad input never panics: NaN / infinite / negative covariances are counted and skipped, time
//! going backwards beyond the tolerance is an error, an empty frame is fine, bad configs name
//! their field.

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use proptest::prelude::*;
use trajx_core::{
    BBox, CameraDetection, CameraMeasurement, ObjectClass, RadarMeasurement, RadarObject,
    ReferencePoint, SensorFrame, SensorId, Timestamp,
};
use trajx_track::{FinaliseConfig, FusionConfig, FusionTracker, SensorMode, TrackError, finalise};

fn t(secs: f64) -> Timestamp {
    Timestamp::from_secs_f64(1000.0 + secs)
}

fn radar(t: Timestamp, x: f64, pos_cov: [[f64; 2]; 2]) -> RadarMeasurement {
    let object = RadarObject {
        t,
        sensor: SensorId(2),
        object_id: 1,
        position_m: [x, 1.0],
        position_cov: pos_cov,
        velocity_mps: [-20.0, 0.0],
        velocity_cov: [[0.01, 0.0], [0.0, 0.01]],
        acceleration_mps2: None,
        heading_rad: None,
        length_m: Some(4.5),
        width_m: Some(1.8),
        height_m: Some(1.5),
        reference_point: ReferencePoint::FrontCentre,
        class: ObjectClass::Car,
        existence_probability: Some(0.9),
    };
    RadarMeasurement {
        position_m: object.position_m,
        position_cov: object.position_cov,
        velocity_mps: object.velocity_mps,
        velocity_cov: object.velocity_cov,
        object,
    }
}

fn camera(t: Timestamp, x: f64, cov: [[f64; 2]; 2]) -> CameraMeasurement {
    CameraMeasurement {
        detection: CameraDetection {
            t,
            sensor: SensorId(1),
            bbox: BBox::new(100.0, 100.0, 150.0, 140.0).unwrap(),
            class: ObjectClass::Car,
            score: 0.8,
        },
        position_m: [x, 1.0],
        position_cov: cov,
        width_m: Some(1.8),
    }
}

fn rframe(t: Timestamp, m: Vec<RadarMeasurement>) -> SensorFrame {
    SensorFrame::Radar {
        t,
        sensor: SensorId(2),
        measurements: m,
    }
}

const GOOD: [[f64; 2]; 2] = [[0.1, 0.0], [0.0, 0.3]];

#[test]
fn nan_infinite_and_negative_covariances_are_skipped_and_counted() {
    let mut tr = FusionTracker::new(FusionConfig::default()).unwrap();
    let mut nan = radar(t(0.0), 50.0, GOOD);
    nan.position_m[0] = f64::NAN;
    let mut inf_v = radar(t(0.0), 60.0, GOOD);
    inf_v.velocity_mps[1] = f64::INFINITY;
    let neg = radar(t(0.0), 70.0, [[-1.0, 0.0], [0.0, 1.0]]);
    let inf_cov = radar(t(0.0), 80.0, [[f64::INFINITY, 0.0], [0.0, 1.0]]);
    let good = radar(t(0.0), 90.0, GOOD);
    let out = tr
        .process(&rframe(t(0.0), vec![nan, inf_v, neg, inf_cov, good]))
        .unwrap();
    assert_eq!(out.skipped.len(), 4);
    assert!(matches!(
        out.skipped[0].error,
        TrackError::NonFiniteMeasurement {
            index: 0,
            field: "position_m[0]",
            ..
        }
    ));
    assert!(matches!(
        out.skipped[1].error,
        TrackError::NonFiniteMeasurement {
            field: "velocity_mps[1]",
            ..
        }
    ));
    assert!(matches!(
        out.skipped[2].error,
        TrackError::BadCovariance { index: 2, .. }
    ));
    assert!(matches!(
        out.skipped[3].error,
        TrackError::BadCovariance { index: 3, .. }
    ));
    assert_eq!(out.updated.len(), 1, "the good one starts a track");
    assert_eq!(tr.stats().invalid_measurements, 4);

    let mut cam_nan = camera(t(0.04), 90.0, GOOD);
    cam_nan.detection.score = f64::NAN;
    let cam_neg = camera(t(0.04), 90.0, [[0.1, 0.0], [0.0, -0.3]]);
    let out = tr
        .process(&SensorFrame::Camera {
            t: t(0.04),
            sensor: SensorId(1),
            measurements: vec![cam_nan, cam_neg],
        })
        .unwrap();
    assert_eq!(out.skipped.len(), 2);
    assert!(out.updated.is_empty());
    assert_eq!(tr.stats().invalid_measurements, 6);
}

#[test]
fn empty_frames_advance_time_and_expire_tracks() {
    let mut tr = FusionTracker::new(FusionConfig {
        t_min: 1,
        confirm_hits: 1,
        ..FusionConfig::default()
    })
    .unwrap();
    tr.process(&rframe(t(0.0), vec![radar(t(0.0), 50.0, GOOD)]))
        .unwrap();
    let out = tr.process(&rframe(t(0.3), vec![])).unwrap();
    assert!(out.updated.is_empty() && out.finished.is_empty());
    assert_eq!(tr.live_count(), 1);
    // keep-alive 0.5 s: expired at 0.6 s
    let out = tr.process(&rframe(t(0.6), vec![])).unwrap();
    assert_eq!(out.finished.len(), 1);
    assert_eq!(tr.live_count(), 0);
}

#[test]
fn time_going_backwards_is_an_error_or_a_counted_rejection() {
    let mut tr = FusionTracker::new(FusionConfig::default()).unwrap();
    tr.process(&rframe(t(1.0), vec![radar(t(1.0), 50.0, GOOD)]))
        .unwrap();
    let e = tr
        .process(&rframe(t(0.5), vec![radar(t(0.5), 60.0, GOOD)]))
        .unwrap_err();
    assert!(
        matches!(e, TrackError::TimeWentBackwards { behind_secs, .. } if (behind_secs - 0.5).abs() < 1e-9),
        "{e}"
    );
    assert_eq!(tr.live_count(), 1, "nothing changed");
    // within tolerance (0.1 s): the track is newer, so the measurement is rejected, not applied
    let out = tr
        .process(&rframe(t(0.95), vec![radar(t(0.95), 51.0, GOOD)]))
        .unwrap();
    assert!(out.updated.is_empty());
    assert!(matches!(
        out.skipped[0].error,
        TrackError::StaleMeasurement { index: 0, .. }
    ));
    assert_eq!(tr.stats().stale_measurements, 1);
    assert_eq!(tr.live_count(), 1, "no duplicate track");
    // a later frame still updates normally
    let out = tr
        .process(&rframe(t(1.05), vec![radar(t(1.05), 49.0, GOOD)]))
        .unwrap();
    assert_eq!(out.updated.len(), 1);
}

#[test]
fn bad_configs_name_their_field() {
    let cases: Vec<(FusionConfig, &str)> = vec![
        (
            FusionConfig {
                keep_alive_secs: -1.0,
                ..FusionConfig::default()
            },
            "keep_alive_secs",
        ),
        (
            FusionConfig {
                sigma_iou: f64::NAN,
                ..FusionConfig::default()
            },
            "sigma_iou",
        ),
        (
            FusionConfig {
                camera_gate_chi2: 0.0,
                ..FusionConfig::default()
            },
            "camera_gate_chi2",
        ),
        (
            FusionConfig {
                confirm_hits: 0,
                ..FusionConfig::default()
            },
            "confirm_hits",
        ),
        (
            FusionConfig {
                model: trajx_track::CvModel {
                    accel_psd_m2ps3: -2.0,
                },
                ..FusionConfig::default()
            },
            "accel_psd_m2ps3",
        ),
    ];
    for (cfg, name) in cases {
        match FusionTracker::new(cfg) {
            Err(TrackError::InvalidConfig { field, .. }) => assert_eq!(field, name),
            other => panic!("{name}: {other:?}"),
        }
    }
    let e = FinaliseConfig {
        trim_fraction: 0.5,
        ..FinaliseConfig::default()
    }
    .validate()
    .unwrap_err();
    assert!(matches!(
        e,
        TrackError::InvalidConfig {
            field: "trim_fraction",
            ..
        }
    ));
}

fn weird() -> impl Strategy<Value = f64> {
    prop_oneof![
        -1e6..1e6f64,
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        Just(-1.0),
        Just(1e300),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    /// Arbitrary garbage never panics; every finished track can be finalised or gives an error.
    #[test]
    fn garbage_never_panics(
        frames in prop::collection::vec(
            (any::<bool>(), -2.0..2.0f64, prop::collection::vec(
                (weird(), weird(), weird(), weird(), 0.0..1.0f64), 0..4)),
            0..40),
        mode in prop_oneof![Just(SensorMode::Fused), Just(SensorMode::CameraOnly), Just(SensorMode::RadarOnly)],
    ) {
        let mut tr = FusionTracker::new(FusionConfig { mode, t_min: 1, confirm_hits: 1, ..FusionConfig::default() }).unwrap();
        let mut clock = 0.0;
        let mut finished = Vec::new();
        for (is_cam, dt, ms) in frames {
            clock += dt * 0.1;
            let ts = t(clock);
            let frame = if is_cam {
                SensorFrame::Camera { t: ts, sensor: SensorId(1), measurements: ms.iter().map(|&(x, y, a, b, s)| {
                    let mut m = camera(ts, x, [[a, 0.0], [0.0, b]]);
                    m.position_m[1] = y;
                    m.detection.score = s;
                    m
                }).collect() }
            } else {
                rframe(ts, ms.iter().map(|&(x, y, a, b, _)| {
                    let mut m = radar(ts, x, [[a, b.min(a.abs())], [b.min(a.abs()), a]]);
                    m.velocity_mps[0] = y;
                    m
                }).collect())
            };
            if let Ok(out) = tr.process(&frame) {
                for st in &out.updated {
                    prop_assert!(st.position_m.iter().chain(&st.velocity_mps).all(|v| v.is_finite()), "{:?}", st);
                    prop_assert!(st.covariance.iter().flatten().all(|v| v.is_finite()), "{:?}", st);
                }
                finished.extend(out.finished);
            }
        }
        finished.extend(tr.finish_all());
        for f in &finished {
            let _ = finalise(f, &FinaliseConfig { resample_hz: Some(10.0), ..FinaliseConfig::default() });
        }
    }
}

/// The assignment is global: greedy nearest-neighbour would give the first measurement to the
/// nearer track B and leave the second without a track (starting a duplicate); the optimal
/// assignment updates both tracks.
#[test]
fn association_is_solved_globally() {
    let mut tr = FusionTracker::new(FusionConfig::default()).unwrap();
    let cov = [[0.16, 0.0], [0.0, 0.16]];
    let mk = |t: Timestamp, x: f64| {
        let mut m = radar(t, x, cov);
        m.velocity_mps = [0.0, 0.0];
        m.object.velocity_mps = [0.0, 0.0];
        m
    };
    for k in 0..10 {
        let ts = t(f64::from(k) * 0.05);
        tr.process(&rframe(ts, vec![mk(ts, 50.0), mk(ts, 52.0)]))
            .unwrap();
    }
    assert_eq!(tr.live_count(), 2);
    let ts = t(0.5);
    let out = tr
        .process(&rframe(ts, vec![mk(ts, 51.2), mk(ts, 53.5)]))
        .unwrap();
    assert_eq!(
        tr.live_count(),
        2,
        "no new track: both measurements assigned"
    );
    assert_eq!(out.updated.len(), 2);
    let a = out.updated.iter().find(|s| s.track_id.0 == 1).unwrap();
    let b = out.updated.iter().find(|s| s.track_id.0 == 2).unwrap();
    assert!(a.position_m[0] > 50.05, "A took 51.2: {:?}", a.position_m);
    assert!(b.position_m[0] > 52.05, "B took 53.5: {:?}", b.position_m);
}

/// An IoU gate on a fresh box: a camera detection whose box does not overlap the track's box
/// from the previous frame starts a new track even inside the Kalman gate; once the box is
/// stale (missed detections), the Kalman gate alone decides.
#[test]
fn fresh_boxes_gate_by_iou_stale_boxes_do_not() {
    let cfg = FusionConfig::default();
    let mut tr = FusionTracker::new(cfg).unwrap();
    let cam = |ts: Timestamp, x0: f64| {
        let mut m = camera(ts, 40.0, GOOD);
        m.detection.bbox = BBox::new(x0, 100.0, x0 + 50.0, 140.0).unwrap();
        SensorFrame::Camera {
            t: ts,
            sensor: SensorId(1),
            measurements: vec![m],
        }
    };
    for k in 0..5 {
        tr.process(&cam(t(f64::from(k) * 0.04), 100.0)).unwrap();
    }
    assert_eq!(tr.live_count(), 1);
    // same place on the road, box jumped by 200 px: fresh box, IoU 0 -> new track
    tr.process(&cam(t(0.2), 300.0)).unwrap();
    assert_eq!(tr.live_count(), 2);
    // a new tracker, then a 0.2 s gap: the box is stale, the Kalman gate alone matches
    let mut tr = FusionTracker::new(cfg).unwrap();
    for k in 0..5 {
        tr.process(&cam(t(f64::from(k) * 0.04), 100.0)).unwrap();
    }
    tr.process(&cam(t(0.36), 300.0)).unwrap();
    assert_eq!(tr.live_count(), 1);
}
