//! Runs one scenario, writes its outputs (ground truth JSON/CSV, dGPS NMEA/CSV, site JSON) and
//! two plots into an output folder, and prints a summary.
//!
//! `cargo run -p trajx-sim --release --example plot_scene -- [scenario.toml] [out_dir]`
//! (defaults: `fixtures/scenarios/merge_short.toml`, `target/sim-plot`).
//!
//! - `scene_topdown.png`: ground-truth front-centre paths (grey; the test vehicle blue), camera
//!   detections mapped to the road through the true camera (bottom-centre of the box; green),
//!   radar objects in Setup (red; ghosts orange), over the road (lane lines dashed).
//! - `camera_frame.png`: one camera frame, clean boxes (grey) and reported boxes (green).
#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use std::collections::HashMap;
use std::path::PathBuf;

use plotters::prelude::*;
use trajx_sim::radar::{RadarModel, RadarObjectKind};
use trajx_sim::{Scenario, SimEventKind, Simulation};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let scenario_path = args.get(1).map_or_else(
        || trajx_core::support::fixture("scenarios/merge_short.toml"),
        PathBuf::from,
    );
    let out = args
        .get(2)
        .map_or_else(|| PathBuf::from("target/sim-plot"), PathBuf::from);
    std::fs::create_dir_all(&out).unwrap();
    let scenario = Scenario::load(&scenario_path).unwrap();
    let sim = Simulation::new(&scenario).unwrap().with_labels();
    let mut sim = sim;
    let mut counts: HashMap<&'static str, usize> = HashMap::new();
    let mut fixes = Vec::new();
    for ev in sim.by_ref() {
        let k = match ev.kind {
            SimEventKind::CameraFrame(_) => "camera_frames",
            SimEventKind::RadarFrame(_) => "radar_frames",
            SimEventKind::RadarDatagram { .. } => "radar_datagrams",
            SimEventKind::Dgps(f) => {
                fixes.push(f);
                "dgps_fixes"
            }
        };
        *counts.entry(k).or_default() += 1;
    }
    let truth = sim.ground_truth();
    let cam_obs = sim.camera_observations();
    let radar_obs = sim.radar_observations();
    let camera = sim.site().camera.clone();
    let radar_model = RadarModel::new(&scenario.radar, scenario.road.guard_rail_y_m);
    let road = sim.road().clone();

    // ---- summary
    let mut by_class: HashMap<String, usize> = HashMap::new();
    let mut merges = 0;
    let mut lane_changes = 0;
    for v in truth {
        *by_class.entry(v.class.to_string()).or_default() += 1;
        for w in v.samples.windows(2) {
            if w[0].lane != w[1].lane {
                if w[0].lane == road.accel_lane() {
                    merges += 1;
                } else {
                    lane_changes += 1;
                }
            }
        }
    }
    let dets: usize = cam_obs.iter().map(|o| o.frame.detections.len()).sum();
    let fps: usize = cam_obs
        .iter()
        .map(|o| o.truth.iter().filter(|t| t.vehicle_id.is_none()).count())
        .sum();
    let confusions: usize = cam_obs
        .iter()
        .flat_map(|o| o.frame.detections.iter().zip(&o.truth))
        .filter(|(d, t)| t.true_class.is_some_and(|c| c != d.class))
        .count();
    let mean_score = cam_obs
        .iter()
        .flat_map(|o| o.frame.detections.iter().zip(&o.truth))
        .filter(|(_, t)| t.vehicle_id.is_some())
        .map(|(d, _)| d.score)
        .sum::<f64>()
        / (dets - fps).max(1) as f64;
    let mean_iou = cam_obs
        .iter()
        .flat_map(|o| o.frame.detections.iter().zip(&o.truth))
        .filter_map(|(d, t)| t.clean_bbox.map(|c| c.iou(&d.bbox)))
        .sum::<f64>()
        / (dets - fps).max(1) as f64;
    let robj: usize = radar_obs.iter().map(|o| o.frame.objects.len()).sum();
    let ghosts: usize = radar_obs
        .iter()
        .flat_map(|o| &o.truth)
        .filter(|t| t.kind == RadarObjectKind::Ghost)
        .count();
    let splits: usize = radar_obs
        .iter()
        .flat_map(|o| &o.truth)
        .filter(|t| t.kind == RadarObjectKind::Split)
        .count();
    let duration_min = scenario.duration_secs / 60.0;
    println!(
        "scenario {} ({:.0} s, seed {})",
        scenario.name, scenario.duration_secs, scenario.seed
    );
    println!(
        "vehicles {} ({:.1}/min) by class {by_class:?}; merges {merges}; lane changes {lane_changes}",
        truth.len(),
        truth.len() as f64 / duration_min
    );
    println!("events {counts:?}");
    println!(
        "camera: {dets} detections, {fps} false positives, {confusions} class confusions, mean score {mean_score:.3}, mean IoU to clean box {mean_iou:.3}"
    );
    println!("radar: {robj} objects, {ghosts} ghosts, {splits} split objects");

    // ---- outputs
    trajx_sim::output::write_ground_truth_json(&out.join("ground_truth.json"), truth).unwrap();
    trajx_sim::output::write_ground_truth_csv(&out.join("ground_truth.csv"), truth).unwrap();
    trajx_sim::output::write_dgps_nmea(
        &out.join("dgps.nmea"),
        &fixes,
        scenario.dgps.geoid_separation_m,
    )
    .unwrap();
    trajx_sim::output::write_dgps_csv(&out.join("dgps.csv"), &fixes).unwrap();
    trajx_sim::output::write_site_json(&out.join("site.json"), sim.site()).unwrap();

    // ---- top-down plot
    let png = out.join("scene_topdown.png");
    {
        let root = BitMapBackend::new(&png, (1800, 700)).into_drawing_area();
        root.fill(&WHITE).unwrap();
        let (x0, x1) = (-20.0, 260.0);
        // the parametric road's lanes; a map road's extent (its ramp may lie far to the side)
        let (y0, y1) = if road.is_map() {
            let ys = (0..=road.accel_lane())
                .flat_map(|l| road.centre_line(l))
                .filter(|p| p[0] < x1)
                .map(|p| p[1]);
            let (lo, hi) = ys.fold((f64::MAX, f64::MIN), |(a, b), y| (a.min(y), b.max(y)));
            (lo - 4.0, hi + 4.0)
        } else {
            (-6.0, 16.0)
        };
        // No text: the workspace's plotters has no font backend. Grid: a line every 20 m in x
        // (x grows to the left: traffic drives right to left towards the sensors), red lines at
        // the evaluation interval's ends 35 m and 135 m, black at x = 0; y grows downwards.
        let mut chart = ChartBuilder::on(&root)
            .margin(10)
            .build_cartesian_2d(x1..x0, y0..y1)
            .unwrap();
        let mut gx = -20.0;
        while gx <= x1 {
            let style = if gx == 0.0 {
                BLACK.stroke_width(2)
            } else {
                BLACK.mix(0.1).stroke_width(1)
            };
            chart
                .draw_series(LineSeries::new(vec![(gx, y0), (gx, y1)], style))
                .unwrap();
            gx += 20.0;
        }
        for gx in [35.0, 135.0] {
            chart
                .draw_series(LineSeries::new(vec![(gx, y0), (gx, y1)], RED.mix(0.5)))
                .unwrap();
        }
        // lane lines of a map road: both edges of every lane along its centre line
        for l in (0..=road.accel_lane()).filter(|_| road.is_map()) {
            let (sa, sb) = (road.entry_s(l), road.lane_end_s(l));
            for side in [-0.5, 0.5] {
                let pts = (0..=400).map(|i| {
                    let s = sa + (sb - sa) * f64::from(i) / 400.0;
                    let d = road.centre_y(l, s) + side * road.lane_width_m(l, s);
                    let p = road.point(s, d);
                    (p[0], p[1])
                });
                chart
                    .draw_series(LineSeries::new(pts, BLACK.mix(0.4).stroke_width(1)))
                    .unwrap();
            }
        }
        for lane in (-1..=i32::from(road.main_lanes())).filter(|_| !road.is_map()) {
            let y = road.boundary_y(lane);
            let (xa, xb) = if lane == i32::from(road.main_lanes()) {
                (
                    scenario.road.accel_lane_start_x_m,
                    scenario.road.accel_lane_end_x_m,
                )
            } else {
                (x1, x0)
            };
            chart
                .draw_series(LineSeries::new(
                    vec![(xa, y), (xb, y)],
                    BLACK.mix(0.4).stroke_width(1),
                ))
                .unwrap();
        }
        // ramp edge
        let acc = road.accel_lane();
        if !road.is_map() {
            chart
                .draw_series(LineSeries::new(
                    (0..=50).map(|i| {
                        let s = road.accel_start_s() * f64::from(i) / 50.0;
                        (
                            road.x_of_s(s),
                            road.centre_y(acc, s) + scenario.road.lane_width_m / 2.0,
                        )
                    }),
                    BLACK.mix(0.4).stroke_width(1),
                ))
                .unwrap();
        }
        for v in truth {
            let style = if v.test_run.is_some() {
                BLUE.stroke_width(3)
            } else {
                BLACK.mix(0.35).stroke_width(1)
            };
            chart
                .draw_series(LineSeries::new(
                    v.samples.iter().map(|s| (s.position_m[0], s.position_m[1])),
                    style,
                ))
                .unwrap();
        }
        chart
            .draw_series(cam_obs.iter().step_by(2).flat_map(|o| {
                o.frame.detections.iter().filter_map(|d| {
                    camera
                        .pixel_to_road(d.bbox.bottom_centre_px())
                        .map(|p| Circle::new((p[0], p[1]), 2, GREEN.filled()))
                })
            }))
            .unwrap();
        chart
            .draw_series(radar_obs.iter().step_by(2).flat_map(|o| {
                o.frame.objects.iter().zip(&o.truth).map(|(r, t)| {
                    let p = radar_model.to_setup(r.position_m);
                    let c = if t.kind == RadarObjectKind::Ghost {
                        RGBColor(255, 140, 0)
                    } else {
                        RED
                    };
                    Circle::new((p[0], p[1]), 2, c.filled())
                })
            }))
            .unwrap();
        root.present().unwrap();
    }

    // ---- one camera frame: the busiest one
    let cam_png = out.join("camera_frame.png");
    if let Some(obs) = cam_obs.iter().max_by_key(|o| o.frame.detections.len()) {
        let [w, h] = scenario.camera.image_size_px;
        let root = BitMapBackend::new(&cam_png, (w / 2, h / 2)).into_drawing_area();
        root.fill(&RGBColor(40, 40, 40)).unwrap();
        let mut chart = ChartBuilder::on(&root)
            .build_cartesian_2d(0.0..f64::from(w), f64::from(h)..0.0)
            .unwrap();
        // lane lines
        for lane in -1..=i32::from(road.main_lanes()) {
            let pts: Vec<(f64, f64)> = (0..200)
                .filter_map(|i| {
                    let s = road.s_of_x(30.0 + f64::from(i) * 2.0);
                    let [x, y] = road.point(s, road.boundary_offset(lane, s));
                    camera.project([x, y, 0.0])
                })
                .map(|p| (p[0], p[1]))
                .collect();
            chart
                .draw_series(LineSeries::new(pts, WHITE.mix(0.6)))
                .unwrap();
        }
        for (d, t) in obs.frame.detections.iter().zip(&obs.truth) {
            if let Some(c) = t.clean_bbox {
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(c.x_min_px, c.y_min_px), (c.x_max_px, c.y_max_px)],
                        WHITE.mix(0.5).stroke_width(1),
                    )))
                    .unwrap();
            }
            let col = if t.vehicle_id.is_some() { GREEN } else { RED };
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [
                        (d.bbox.x_min_px, d.bbox.y_min_px),
                        (d.bbox.x_max_px, d.bbox.y_max_px),
                    ],
                    col.stroke_width(2),
                )))
                .unwrap();
        }
        root.present().unwrap();
    }
    println!(
        "wrote {} and {} (and the scene files) in {}",
        png.display(),
        cam_png.display(),
        out.display()
    );
}
