//! Finalisation rules: heading held while stopped, dimensions weighted towards the sensor and
//! trimmed, class vote, resampling flags.

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use trajx_core::{
    BBox, CameraDetection, CameraMeasurement, ObjectClass, RadarMeasurement, RadarObject,
    ReferencePoint, SampleKind, SensorFrame, SensorId, Timestamp,
};
use trajx_track::{FinaliseConfig, FusionConfig, FusionTracker, finalise};

fn radar(t: Timestamp, x: f64, vx: f64, length_m: f64) -> RadarMeasurement {
    let object = RadarObject {
        t,
        sensor: SensorId(2),
        object_id: 1,
        position_m: [x, -3.0],
        position_cov: [[0.04, 0.0], [0.0, 0.09]],
        velocity_mps: [vx, 0.0],
        velocity_cov: [[0.0004, 0.0], [0.0, 0.0004]],
        acceleration_mps2: None,
        heading_rad: None,
        length_m: Some(length_m),
        width_m: Some(2.5),
        height_m: Some(1.4),
        reference_point: ReferencePoint::FrontCentre,
        class: ObjectClass::Truck,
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

fn camera(t: Timestamp, x: f64, width_m: f64) -> CameraMeasurement {
    CameraMeasurement {
        detection: CameraDetection {
            t,
            sensor: SensorId(1),
            bbox: BBox::new(100.0, 100.0, 160.0, 140.0).unwrap(),
            class: ObjectClass::Car,
            score: 0.9,
        },
        position_m: [x, -3.0],
        position_cov: [[0.25, 0.0], [0.0, 0.01]],
        width_m: Some(width_m),
    }
}

#[test]
fn stopping_vehicle_keeps_its_heading_and_dimensions_favour_near_measurements() {
    let mut tr = FusionTracker::new(FusionConfig::default()).unwrap();
    // decelerates from 6 m/s towards the mount (-x) to a stop at 2 s, then stands for 2 s
    let x_at = |t: f64| {
        if t < 2.0 {
            40.0 - 6.0 * t + 1.5 * t * t
        } else {
            34.0
        }
    };
    let v_at = |t: f64| if t < 2.0 { -6.0 + 3.0 * t } else { 0.0 };
    let mut finished = Vec::new();
    for k in 0..80 {
        let ts = f64::from(k) * 0.05;
        let t = Timestamp::from_secs_f64(ts);
        // length reports: an outlier early on (trimmed), otherwise 4.5 m
        let len = if k == 3 { 30.0 } else { 4.5 };
        let out = tr
            .process(&SensorFrame::Radar {
                t,
                sensor: SensorId(2),
                measurements: vec![radar(t, x_at(ts), v_at(ts), len)],
            })
            .unwrap();
        finished.extend(out.finished);
        let tc = Timestamp::from_secs_f64(ts + 0.02);
        // camera misses every 5th frame; the camera says "car" with more weight than the radar
        if k % 5 != 4 {
            let out = tr
                .process(&SensorFrame::Camera {
                    t: tc,
                    sensor: SensorId(1),
                    measurements: vec![camera(tc, x_at(ts + 0.02), 1.9)],
                })
                .unwrap();
            finished.extend(out.finished);
        }
    }
    finished.extend(tr.finish_all());
    assert_eq!(finished.len(), 1);
    let track = &finished[0];
    // the camera misses follow radar updates, so no predicted step is recorded (a predicted
    // step is only made when the sensor that updated the track last misses it)
    assert!(track.steps.iter().all(|s| s.kind == SampleKind::Measured));
    let traj = finalise(track, &FinaliseConfig::default()).unwrap();
    assert_eq!(traj.class, ObjectClass::Car);
    // the votes travel with it: 64 camera detections of score 0.9 for car, 80 radar guesses of
    // truck at radar_class_weight 0.25 times existence probability 0.9
    let v = traj.class_votes;
    assert!((v.car - 64.0 * 0.9).abs() < 1e-9, "{v:?}");
    assert!((v.truck - 80.0 * 0.25 * 0.9).abs() < 1e-9, "{v:?}");
    assert_eq!((v.bus, v.motorcycle, v.unknown), (0.0, 0.0, 0.0));
    assert!((v.share(ObjectClass::Car).unwrap() - 57.6 / 75.6).abs() < 1e-12);
    assert!(
        (traj.length_m.unwrap() - 4.5).abs() < 1e-9,
        "{:?}",
        traj.length_m
    );
    assert!(
        (traj.width_m.unwrap() - 1.9).abs() < 1e-9,
        "camera width wins"
    );
    assert!((traj.height_m.unwrap() - 1.4).abs() < 1e-9);
    for p in &traj.points {
        let d = (p.heading_rad.abs() - std::f64::consts::PI).abs();
        assert!(d < 0.05, "heading {} at {}", p.heading_rad, p.t);
    }
    // standing part: speed near zero, heading still pi (held)
    let last = traj.points.last().unwrap();
    assert!(last.velocity_mps[0].abs() < 0.3, "{:?}", last.velocity_mps);
    // samples are unique in time, sorted
    assert!(traj.points.windows(2).all(|w| w[0].t < w[1].t));

    // resampled at 8 Hz: on a 125 ms grid from the first sample, mostly interpolated
    let r = finalise(
        track,
        &FinaliseConfig {
            resample_hz: Some(8.0),
            ..FinaliseConfig::default()
        },
    )
    .unwrap();
    assert!(
        r.points
            .windows(2)
            .all(|w| w[1].t.nanos_since(w[0].t) == 125_000_000)
    );
    assert!(r.points.iter().any(|p| p.kind == SampleKind::Interpolated));
    assert_eq!(r.points[0].kind, SampleKind::Measured);
    for p in &r.points {
        let s = p.t.secs_since(Timestamp::EPOCH);
        assert!(
            (p.position_m[0] - x_at(s)).abs() < 0.3,
            "{} vs {}",
            p.position_m[0],
            x_at(s)
        );
    }
}
