//! The camera path against the simulator's truth: noise-free boxes of simulated vehicles,
//! mapped through the homography fitted on the simulator's surveyed points, land on the true
//! front centre.

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use std::collections::BTreeMap;

use trajx_core::{CameraDetection, DetectionFrame, SensorId};
use trajx_geometry::{PixelNoise, Pose2};
use trajx_pipeline::CameraSite;
use trajx_sim::{Scenario, Simulation};

fn errors(undistort: bool) -> Vec<(f64, [f64; 2])> {
    let scenario = Scenario::load(&trajx_core::support::fixture("scenarios/merge_short.toml"))
        .expect("the shipped scenario");
    let mut sim = Simulation::new(&scenario).unwrap().with_labels();
    sim.run_to_end();
    let site = sim.site().clone();
    let model = undistort.then_some(site.camera.geometry.model);
    let fit = site.survey_homography(model.as_ref()).unwrap();
    let cam = CameraSite {
        sensor: SensorId(site.camera_sensor_id),
        road_from_image: fit.homography,
        setup_from_road: Pose2::IDENTITY,
        noise: PixelNoise::default(),
        roi: None,
        model,
        footpoint_sigma_m: 1.0,
        camera_position_m: [0.0, 0.0],
        border_margin_px: 2.0,
    };
    let truth: BTreeMap<u64, trajx_core::Trajectory> = sim
        .ground_truth()
        .iter()
        .map(|v| (v.id, v.to_trajectory()))
        .collect();
    let mut out = Vec::new();
    for obs in sim.camera_observations() {
        for (det, lab) in obs.frame.detections.iter().zip(&obs.truth) {
            let (Some(id), Some(clean)) = (lab.vehicle_id, lab.clean_bbox) else {
                continue;
            };
            if lab.visible_fraction < 0.99 {
                continue;
            }
            let Some(p) = truth[&id].interpolate(det.t) else {
                continue;
            };
            let frame = DetectionFrame {
                t: det.t,
                sensor: det.sensor,
                detections: vec![CameraDetection {
                    bbox: clean,
                    ..*det
                }],
            };
            let live = [trajx_core::TrackState {
                track_id: trajx_core::TrackId(id),
                t: det.t,
                position_m: p.position_m,
                velocity_mps: p.velocity_mps,
                covariance: [[0.0; 4]; 4],
                bbox: Some(clean),
                class: det.class,
                confirmed: true,
                sensors: trajx_core::Sensors::CAMERA,
                length_m: None,
                width_m: None,
            }];
            let (m, _) = cam.measure(&frame, &live);
            if let Some(m) = m.first() {
                out.push((
                    p.position_m[0],
                    [
                        m.position_m[0] - p.position_m[0],
                        m.position_m[1] - p.position_m[1],
                    ],
                ));
            }
        }
    }
    out
}

/// The simulator images the front tyres' contact as the lower box edge (a front overhang of
/// about 0.9 m for cars, behind the bumper), as a real detector does; the camera footpoint then
/// lies that far beyond the front centre, at every range, and laterally on it. The pipeline
/// carries this as `footpoint_sigma_m` along the ray and the evaluation's de-biasing removes it.
#[test]
fn clean_boxes_map_to_the_front_tyre_contact_at_every_range() {
    for undistort in [false, true] {
        let e = errors(undistort);
        assert!(e.len() > 500, "{} detections", e.len());
        let mut means = Vec::new();
        let zone = trajx_eval::eval::EvalConfig::default();
        let (near, far) = (zone.d_min_m, zone.d_max_m);
        for (lo, hi) in [(near, 60.0), (60.0, 90.0), (90.0, far)] {
            let sel: Vec<&[f64; 2]> = e
                .iter()
                .filter(|(x, _)| (lo..hi).contains(x))
                .map(|(_, d)| d)
                .collect();
            let n = sel.len() as f64;
            let mx = sel.iter().map(|d| d[0]).sum::<f64>() / n;
            let my = sel.iter().map(|d| d[1]).sum::<f64>() / n;
            eprintln!(
                "undistort {undistort}: x in [{lo}, {hi}) m: n {n}, mean error x {mx:.3} m, y {my:.3} m"
            );
            assert!((0.6..1.4).contains(&mx), "x bias {mx} at [{lo}, {hi}) m");
            assert!(my.abs() < 0.1, "y bias {my} at [{lo}, {hi}) m");
            means.push(mx);
        }
        let spread = means.iter().copied().fold(f64::MIN, f64::max)
            - means.iter().copied().fold(f64::MAX, f64::min);
        assert!(
            spread < 0.2,
            "the footpoint bias should not depend on range: {means:?}"
        );
    }
}
