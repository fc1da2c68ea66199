//! A camera false positive beside a tracked vehicle must not take that vehicle's radar
//! measurements: confirmed tracks are assigned first (issue 22's soak: one vehicle, one
//! trajectory).
//!
//! A car drives down the road at 20 m/s, seen by the radar (20 Hz) and the camera (25 Hz): one
//! fused, confirmed track. At 1.02 s the camera also reports a false positive 1 m beside the
//! car (its box elsewhere in the image, so it is no double detection); it starts a tentative
//! track with the camera's unknown velocity (0 ± 20 m/s). The radar then misses the car for
//! 0.3 s while it brakes hard, and the camera's position-only updates leave the fused track's
//! velocity behind: the radar's next cycles fail the fused track's position + velocity gate
//! (they pass its position-only second stage) but fall well inside the diffuse tentative
//! track's gate. When the assignment solved every track at once, that tentative track took the
//! radar measurement in the first stage, before the second stage could give it back to the
//! fused track; it was confirmed by the radar's next cycles and both tracks were reported: the
//! car's full trajectory and a second, shorter one following it (in the soak, 11 of the 13
//! vehicles of the first simulated hour that did not come out exactly once). With confirmed
//! tracks first, the fused track keeps the radar and the false positive's track dies tentative.

mod support;

use support::{
    CAR, camera_frame, camera_measurement, radar_frame, radar_measurement, run, vehicle_box,
};
use trajx_core::{CameraMeasurement, ObjectClass, SensorFrame, Timestamp, TrackId};
use trajx_track::{FusionConfig, FusionTracker};

const Y_M: f64 = 2.0;
/// The car brakes at this rate from `BRAKE_SECS` to `BRAKE_END_SECS`, m/s^2 (its speed falls
/// from 20 to 12.8 m/s).
const BRAKE_MPS2: f64 = 12.0;
const BRAKE_SECS: f64 = 1.0;
const BRAKE_END_SECS: f64 = 1.6;
/// The radar sees nothing in this interval, seconds.
const RADAR_GAP_SECS: (f64, f64) = (1.02, 1.28);
/// The camera's false positive, at this frame time.
const FALSE_POSITIVE_SECS: f64 = 1.02;

/// Position x and velocity x of the car at `t`.
fn truth(t: f64) -> (f64, f64) {
    let v0 = -20.0;
    if t <= BRAKE_SECS {
        return (200.0 + v0 * t, v0);
    }
    let tb = t.min(BRAKE_END_SECS) - BRAKE_SECS;
    let x_b = 200.0 + v0 * BRAKE_SECS + v0 * tb + 0.5 * BRAKE_MPS2 * tb * tb;
    let v_b = v0 + BRAKE_MPS2 * tb;
    (x_b + v_b * (t - BRAKE_SECS - tb), v_b)
}

fn radar(t_secs: f64) -> SensorFrame {
    let t = Timestamp::from_secs_f64(t_secs);
    let (x, vx) = truth(t_secs);
    radar_frame(
        t_secs,
        vec![radar_measurement(t, 3, [x, Y_M], [vx, 0.0], CAR)],
    )
}

/// A camera measurement at `(x, y)` whose box is centred at column `u_px`, with the
/// covariance the pipeline gives (1 m footpoint std along the line of sight, pixel noise
/// laterally).
fn detection(t: Timestamp, x: f64, y: f64, u_px: f64, score: f64) -> CameraMeasurement {
    camera_measurement(
        t,
        vehicle_box(u_px, x, 6000.0),
        ObjectClass::Car,
        score,
        [x, y],
        [[1.0, 0.0], [0.0, 0.01]],
        1.8,
    )
}

fn camera(t_secs: f64) -> SensorFrame {
    let t = Timestamp::from_secs_f64(t_secs);
    let (x, _) = truth(t_secs);
    let mut measurements = vec![detection(t, x, Y_M, 900.0, 0.9)];
    if (t_secs - FALSE_POSITIVE_SECS).abs() < 1e-9 {
        // beside the car on the road, its box 300 px to the side (IoU 0 with the car's)
        measurements.push(detection(t, x, Y_M - 1.0, 600.0, 0.6));
    }
    camera_frame(t_secs, measurements)
}

#[test]
fn a_false_positive_beside_a_fused_track_does_not_take_its_radar() {
    let mut tracker = FusionTracker::new(FusionConfig::default()).unwrap();
    // radar at 0, 50, 100 ms ..., camera at 20, 60, 100 ms ... (25 Hz), up to 3 s
    let mut frames: Vec<(f64, SensorFrame)> = Vec::new();
    for k in 0..=60 {
        let t = f64::from(k) * 0.05;
        if !(RADAR_GAP_SECS.0..=RADAR_GAP_SECS.1).contains(&t) {
            frames.push((t, radar(t)));
        }
    }
    for k in 0..75 {
        let t = 0.02 + f64::from(k) * 0.04;
        frames.push((t, camera(t)));
    }

    let mut radar_tracks: Vec<(f64, TrackId)> = Vec::new();
    let mut false_positive_track = None;
    let finished = run(&mut tracker, frames, |t, f, out| match f {
        SensorFrame::Radar { .. } => {
            radar_tracks.extend(out.associations.iter().map(|a| (t, a.track_id)));
        }
        SensorFrame::Camera { .. } if (t - FALSE_POSITIVE_SECS).abs() < 1e-9 => {
            let a = out.associations.iter().find(|a| a.index == 1).unwrap();
            assert!(a.started, "the false positive starts a track: {a:?}");
            false_positive_track = Some(a.track_id);
        }
        SensorFrame::Camera { .. } => {}
    });

    let fp = false_positive_track.unwrap();
    let stolen: Vec<f64> = radar_tracks
        .iter()
        .filter(|(_, id)| *id == fp)
        .map(|(t, _)| *t)
        .collect();
    assert!(
        stolen.is_empty(),
        "the false positive's track took the car's radar measurements at {stolen:?} s"
    );
    let ids: Vec<TrackId> = finished.iter().map(|f| f.track_id).collect();
    assert_eq!(
        ids.len(),
        1,
        "one car, one reported track; got {ids:?} (false positive's track {fp:?})"
    );
    assert!(
        radar_tracks.iter().all(|(_, id)| *id == ids[0]),
        "every radar measurement on the car's track: {radar_tracks:?}"
    );
}
