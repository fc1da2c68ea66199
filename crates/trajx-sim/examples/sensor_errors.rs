//! Per-measurement position errors of the simulated camera and radar against the ground truth,
//! by distance, for the test vehicle's runs of a scenario (default: the paper experiment).
//!
//! `cargo run -p trajx-sim --release --example sensor_errors -- [scenario.toml]`
//!
//! Camera: the bottom centre of each reported box, mapped onto the road through the true camera
//! (what a perfect homography would give). Radar: the reported point moved from its reference
//! point to the front centre with the reported length, width and heading, then into Setup.
//! Both are compared with the test vehicle's true front centre at the measurement time. These are
//! raw single measurements, before any tracking: a tracker averages the white part of the noise
//! but not the AR(1)-correlated part, nor the biases.
#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use std::path::PathBuf;

use trajx_sim::radar::{RadarModel, RadarObjectKind};
use trajx_sim::{Scenario, Simulation};

fn stats(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt();
    (m, sd)
}

fn main() {
    let path = std::env::args().nth(1).map_or_else(
        || trajx_core::support::fixture("scenarios/paper_experiment.toml"),
        PathBuf::from,
    );
    let scenario = Scenario::load(&path).unwrap();
    let mut sim = Simulation::new(&scenario).unwrap().with_labels();
    sim.run_to_end();
    let cam = sim.site().camera.clone();
    let radar = RadarModel::new(&scenario.radar, scenario.road.guard_rail_y_m);
    let tests: Vec<_> = sim
        .ground_truth()
        .iter()
        .filter(|v| v.test_run.is_some())
        .map(|v| (v.id, v.to_trajectory()))
        .collect();
    let traj = |id: u64| tests.iter().find(|(i, _)| *i == id).map(|(_, t)| t);
    const BINS: usize = 5; // 35-135 m in 20 m bins
    let bin = |x: f64| -> Option<usize> {
        (35.0..135.0)
            .contains(&x)
            .then(|| ((x - 35.0) / 20.0) as usize)
    };
    let mut cam_err: Vec<[Vec<f64>; 2]> = (0..BINS).map(|_| Default::default()).collect();
    let mut rad_err: Vec<[Vec<f64>; 2]> = (0..BINS).map(|_| Default::default()).collect();
    for obs in sim.camera_observations() {
        for (d, t) in obs.frame.detections.iter().zip(&obs.truth) {
            let Some(tr) = t.vehicle_id.and_then(traj) else {
                continue;
            };
            let Some(p) = tr.interpolate(d.t) else {
                continue;
            };
            let Some(b) = bin(p.position_m[0]) else {
                continue;
            };
            let Some(m) = cam.pixel_to_road(d.bbox.bottom_centre_px()) else {
                continue;
            };
            cam_err[b][0].push(m[0] - p.position_m[0]);
            cam_err[b][1].push(m[1] - p.position_m[1]);
        }
    }
    for obs in sim.radar_observations() {
        for (o, t) in obs.frame.objects.iter().zip(&obs.truth) {
            if t.kind != RadarObjectKind::Real {
                continue;
            }
            let Some(tr) = traj(t.vehicle_id) else {
                continue;
            };
            let Some(p) = tr.interpolate(o.t) else {
                continue;
            };
            let Some(b) = bin(p.position_m[0]) else {
                continue;
            };
            let (l, w, h) = (
                o.length_m.unwrap_or(4.5),
                o.width_m.unwrap_or(1.8),
                o.heading_rad.unwrap_or(std::f64::consts::PI),
            );
            let [fx, fy] = o.reference_point.offset_fraction();
            // from the reference point to the front centre, in the vehicle frame
            let (dx, dy) = ((0.5 - fx) * l, -fy * w);
            let (s, c) = h.sin_cos();
            let front_r = [
                o.position_m[0] + c * dx - s * dy,
                o.position_m[1] + s * dx + c * dy,
            ];
            let m = radar.to_setup(front_r);
            rad_err[b][0].push(m[0] - p.position_m[0]);
            rad_err[b][1].push(m[1] - p.position_m[1]);
        }
    }
    println!(
        "scenario {} seed {}: per-measurement errors of the test vehicle (metres)",
        scenario.name, scenario.seed
    );
    println!(
        "distance   n_cam  cam mu_x  sd_x   mu_y   sd_y  |  n_rad  rad mu_x  sd_x   mu_y   sd_y"
    );
    let mut agg = [[0.0; 4]; 2];
    for b in 0..BINS {
        let (cmx, csx) = stats(&cam_err[b][0]);
        let (cmy, csy) = stats(&cam_err[b][1]);
        let (rmx, rsx) = stats(&rad_err[b][0]);
        let (rmy, rsy) = stats(&rad_err[b][1]);
        for (k, v) in [cmx, csx, cmy, csy].into_iter().enumerate() {
            agg[0][k] += v / BINS as f64;
        }
        for (k, v) in [rmx, rsx, rmy, rsy].into_iter().enumerate() {
            agg[1][k] += v / BINS as f64;
        }
        println!(
            "{:>3}-{:>3} m  {:>5}  {:>7.3} {:>6.3} {:>6.3} {:>6.3}  |  {:>5}  {:>7.3} {:>6.3} {:>6.3} {:>6.3}",
            35 + 20 * b,
            55 + 20 * b,
            cam_err[b][0].len(),
            cmx,
            csx,
            cmy,
            csy,
            rad_err[b][0].len(),
            rmx,
            rsx,
            rmy,
            rsy
        );
    }
    println!(
        "mean over bins: camera bias x {:.3} sd x {:.3} bias y {:.3} sd y {:.3}; radar bias x {:.3} sd x {:.3} bias y {:.3} sd y {:.3}",
        agg[0][0], agg[0][1], agg[0][2], agg[0][3], agg[1][0], agg[1][1], agg[1][2], agg[1][3]
    );
    println!(
        "paper Table I (tracked): camera bias x -0.56 sd 0.50, y 0.04 sd 0.10; radar x 0.08 sd 0.29, y -0.11 sd 0.24"
    );
}
