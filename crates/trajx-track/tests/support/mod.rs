//! The set-up the fused tracker's scene tests share (`confirmed_first.rs`, `split_merge.rs`,
//! `cross_sensor.rs`, `radar_cost.rs`): one camera and one radar, their measurements with the
//! covariances the pipeline gives, and a run of time-ordered frames through a
//! [`FusionTracker`].

#![expect(
    dead_code,
    clippy::unwrap_used,
    reason = "a module shared by several test binaries: each uses part of it"
)]

use trajx_core::{
    BBox, CameraDetection, CameraMeasurement, ObjectClass, RadarMeasurement, RadarObject,
    ReferencePoint, SensorFrame, SensorId, Timestamp, TrackId,
};
use trajx_track::{FinishedTrack, FusionTracker, StepOutput};

/// The camera.
pub const CAM: SensorId = SensorId(1);
/// The radar.
pub const RADAR: SensorId = SensorId(2);

/// What a radar object of the scene is: its size and class (the ARS548's report).
#[derive(Debug, Clone, Copy)]
pub struct RadarBody {
    pub length_m: f64,
    pub width_m: f64,
    pub height_m: f64,
    pub class: ObjectClass,
}

/// A car, as the radar reports it.
pub const CAR: RadarBody = RadarBody {
    length_m: 4.6,
    width_m: 1.9,
    height_m: 1.5,
    class: ObjectClass::Car,
};

/// A truck, as the radar reports it.
pub const TRUCK: RadarBody = RadarBody {
    length_m: 12.0,
    width_m: 2.5,
    height_m: 3.5,
    class: ObjectClass::Truck,
};

/// A radar measurement of object `object_id` (its front centre at `position_m`, moving at
/// `velocity_mps`), with the ARS548's covariances at mid range.
pub fn radar_measurement(
    t: Timestamp,
    object_id: u32,
    position_m: [f64; 2],
    velocity_mps: [f64; 2],
    body: RadarBody,
) -> RadarMeasurement {
    let object = RadarObject {
        t,
        sensor: RADAR,
        object_id,
        position_m,
        position_cov: [[0.06, 0.0], [0.0, 0.07]],
        velocity_mps,
        velocity_cov: [[0.01, 0.0], [0.0, 0.09]],
        acceleration_mps2: None,
        heading_rad: None,
        length_m: Some(body.length_m),
        width_m: Some(body.width_m),
        height_m: Some(body.height_m),
        reference_point: ReferencePoint::FrontCentre,
        class: body.class,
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

/// A radar frame at `t_secs`.
pub fn radar_frame(t_secs: f64, measurements: Vec<RadarMeasurement>) -> SensorFrame {
    SensorFrame::Radar {
        t: Timestamp::from_secs_f64(t_secs),
        sensor: RADAR,
        measurements,
    }
}

/// The box of a vehicle at range `x_m` whose box is centred at column `u_px`: it grows as the
/// vehicle approaches (`size_px_m` pixels of height at 1 m), so consecutive boxes overlap well.
pub fn vehicle_box(u_px: f64, x_m: f64, size_px_m: f64) -> BBox {
    let h = size_px_m / x_m;
    BBox::from_centre_size(u_px, 400.0 + 2000.0 / x_m, 1.3 * h, h).unwrap()
}

/// A camera detection's measurement.
pub fn camera_measurement(
    t: Timestamp,
    bbox: BBox,
    class: ObjectClass,
    score: f64,
    position_m: [f64; 2],
    position_cov: [[f64; 2]; 2],
    width_m: f64,
) -> CameraMeasurement {
    CameraMeasurement {
        detection: CameraDetection {
            t,
            sensor: CAM,
            bbox,
            class,
            score,
        },
        position_m,
        position_cov,
        width_m: Some(width_m),
    }
}

/// A camera frame at `t_secs`.
pub fn camera_frame(t_secs: f64, measurements: Vec<CameraMeasurement>) -> SensorFrame {
    SensorFrame::Camera {
        t: Timestamp::from_secs_f64(t_secs),
        sensor: CAM,
        measurements,
    }
}

/// Runs `frames` (time in seconds, frame) through `tracker` in time order, radar before camera
/// at the same millisecond; `each` sees every frame's time, the frame and its step output.
/// Returns every reported track (finished on the way, then at the end).
pub fn run(
    tracker: &mut FusionTracker,
    mut frames: Vec<(f64, SensorFrame)>,
    mut each: impl FnMut(f64, &SensorFrame, &StepOutput),
) -> Vec<FinishedTrack> {
    let ms = |t: f64| (t * 1e3).round() as i64;
    frames.sort_by_key(|(t, f)| (ms(*t), matches!(f, SensorFrame::Camera { .. })));
    let mut finished = Vec::new();
    for (t, f) in &frames {
        let out = tracker.process(f).unwrap();
        each(*t, f, &out);
        finished.extend(out.finished);
    }
    finished.extend(tracker.finish_all());
    finished
}

/// The reported tracks with their measured updates by each sensor: (id, camera, radar).
pub fn updates_by_sensor(finished: &[FinishedTrack]) -> Vec<(TrackId, usize, usize)> {
    finished
        .iter()
        .map(|track| {
            let count = |s: SensorId| {
                track
                    .steps
                    .iter()
                    .filter(|st| st.sensor == s && st.observation.is_some())
                    .count()
            };
            (track.track_id, count(CAM), count(RADAR))
        })
        .collect()
}

/// Asserts that two tracks were reported, one of them fed by the radar alone (the failure a
/// scene shows without the rule it tests).
pub fn assert_two_with_one_radar_only(tracks: &[(TrackId, usize, usize)]) {
    assert_eq!(tracks.len(), 2, "{tracks:?}");
    assert!(
        tracks.iter().any(|&(_, cam, rad)| cam == 0 && rad > 0),
        "a radar-only track: {tracks:?}"
    );
}
