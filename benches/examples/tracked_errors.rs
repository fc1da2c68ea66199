//! Table I against the simulator's perfect ground truth: runs a scenario's raw camera and radar
//! records through trajx-pipeline (homography from the surveyed points, radar mount, fusion
//! tracker, RTS smoothing) in camera-only, radar-only and fused mode, and compares the test
//! vehicle's trajectory with its true front centre.
//!
//! `cargo run -p trajx-benches --release --example tracked_errors -- [scenario.toml]`
//!
//! As the paper: for each reference distance `d` of the evaluation grid (`EvalConfig`: 35..=135 m
//! in 1 m steps by default) and run `i`, the error
//! is reference minus measurement at the time the reference is at `d` (eq. 1); bias and standard
//! deviation over the runs per `d` (eqs. 2, 3); their means over `d` (Table I). The reference
//! here is the simulator's truth (no dGPS noise, no clock offset), so these are the sensor and
//! tracker errors alone; the paper's figures also contain its ground-truth errors. A run whose
//! trajectory does not stay within 3 m of the truth is reported as not associated.
#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use std::path::PathBuf;

use trajx_core::{RawRecord, Trajectory};
use trajx_pipeline::{Output, Pipeline, PipelineConfig};
use trajx_sim::{Scenario, SimEventKind, Simulation};
use trajx_track::SensorMode;

fn main() {
    // the evaluation zone (35-135 m by default)
    let zone = trajx_eval::eval::EvalConfig::default();
    let grid = zone.grid().unwrap();
    let path = std::env::args().nth(1).map_or_else(
        || trajx_core::support::fixture("scenarios/paper_experiment.toml"),
        PathBuf::from,
    );
    let scenario = Scenario::load(&path).unwrap();
    let mut sim = Simulation::new(&scenario).unwrap();
    let mut records = Vec::new();
    for ev in sim.by_ref() {
        match ev.kind {
            SimEventKind::CameraFrame(f) => records.push(RawRecord::Camera(f)),
            SimEventKind::RadarFrame(f) => records.push(RawRecord::Radar(f)),
            _ => {}
        }
    }
    // the site as `trajx-rs demo` configures it
    let (camera, radar) = trajx_benches::sites(sim.site()).unwrap();
    let truths: Vec<Trajectory> = sim
        .ground_truth()
        .iter()
        .filter(|v| v.test_run.is_some())
        .map(trajx_sim::VehicleTruth::to_trajectory)
        .collect();
    println!(
        "scenario {} seed {}: {} runs; errors = truth - track (m), Table I style over {}-{} m",
        scenario.name,
        scenario.seed,
        truths.len(),
        zone.d_min_m,
        zone.d_max_m
    );
    println!("mode        runs  bias_x  sd_x   bias_y  sd_y");
    for (name, mode) in [
        ("camera", SensorMode::CameraOnly),
        ("radar", SensorMode::RadarOnly),
        ("fused", SensorMode::Fused),
    ] {
        let mut pc = PipelineConfig::default();
        pc.tracker.mode = mode;
        let mut p = Pipeline::new(&pc, vec![camera.clone()], vec![radar.clone()]).unwrap();
        let mut trajs = Vec::new();
        let mut take = |outs: Vec<Output>| {
            for o in outs {
                if let Output::Trajectory(t) = o {
                    trajs.push(t);
                }
            }
        };
        for r in &records {
            take(p.push(r.clone()));
        }
        take(p.finish());
        // per run: errors at each reference distance of the zone's grid
        let mut per_d: Vec<Vec<[f64; 2]>> = vec![Vec::new(); grid.len()];
        let mut associated = 0;
        for truth in &truths {
            // the trajectory closest to the truth over the evaluation interval
            let mut best: Option<(f64, &Trajectory)> = None;
            for tr in &trajs {
                let mut sum = 0.0;
                let mut n = 0;
                for q in truth.points.iter().step_by(10) {
                    if !(zone.d_min_m..=zone.d_max_m).contains(&q.position_m[0]) {
                        continue;
                    }
                    if let Some(m) = tr.interpolate(q.t) {
                        sum += (m.position_m[0] - q.position_m[0])
                            .hypot(m.position_m[1] - q.position_m[1]);
                        n += 1;
                    }
                }
                if n >= 20 {
                    let mean = sum / f64::from(n);
                    if mean < 3.0 && best.is_none_or(|b| mean < b.0) {
                        best = Some((mean, tr));
                    }
                }
            }
            let Some((_, tr)) = best else { continue };
            associated += 1;
            for (k, &d) in grid.iter().enumerate() {
                // the time the truth passes x = d (it drives in -x)
                let i = truth.points.partition_point(|q| q.position_m[0] > d);
                if i == 0 || i >= truth.points.len() {
                    continue;
                }
                let (a, b) = (&truth.points[i - 1], &truth.points[i]);
                let w = (a.position_m[0] - d) / (a.position_m[0] - b.position_m[0]);
                let t = a.t.add_secs(w * b.t.secs_since(a.t));
                let (Some(r), Some(m)) = (truth.interpolate(t), tr.interpolate(t)) else {
                    continue;
                };
                per_d[k].push([
                    r.position_m[0] - m.position_m[0],
                    r.position_m[1] - m.position_m[1],
                ]);
            }
        }
        let mut acc = [0.0; 4];
        let mut bins = 0.0;
        for errs in per_d.iter().filter(|e| e.len() >= 2) {
            let n = errs.len() as f64;
            for c in 0..2 {
                let mu = errs.iter().map(|e| e[c]).sum::<f64>() / n;
                let sd = (errs.iter().map(|e| (e[c] - mu).powi(2)).sum::<f64>() / n).sqrt();
                acc[2 * c] += mu;
                acc[2 * c + 1] += sd;
            }
            bins += 1.0;
        }
        let [bx, sx, by, sy] = acc.map(|v| v / f64::max(bins, 1.0));
        println!(
            "{name:<10} {associated:>2}/{:<2} {bx:>7.3} {sx:>6.3} {by:>7.3} {sy:>6.3}",
            truths.len()
        );
    }
    println!(
        "paper Table I: camera x -0.56 (0.50) y 0.04 (0.10); radar x 0.08 (0.29) y -0.11 (0.24); fused x -0.06 (0.29) y -0.06 (0.11)"
    );
}
