//! Diagnostic: which camera-only tracks cover each simulated vehicle, and why each one stopped
//! taking that vehicle's detections.
//!
//! Runs a shipped scenario (default `paper_experiment.toml`) through the camera path of the
//! pipeline (`CameraSite::measure_with` with the pipeline's `TrackHistory` headings, then `FusionTracker::process` in camera-only mode, both as
//! configured by `trajx-rs demo`). For every camera detection the simulator labels with a
//! vehicle, it records which track the measurement went to. When a vehicle's detections move
//! from one track to another, the old track's verdict under the camera gate at that frame
//! ([`trajx_track::FusionTracker::explain_camera`]) names the reason: outside the Mahalanobis
//! gate, IoU with its fresh box too low, admissible but lost in the assignment, or the track
//! had already ended (keep-alive). The test vehicle's runs are printed in detail, the other
//! vehicles as a histogram of reasons.
//!
//! ```text
//! cargo run --release -p trajx-pipeline --example camera_coverage -- [scenario.toml] [--fused] [--set key=value]...
//! ```
//! With `CAMERA_COVERAGE_TRACE` set, every detection of the test vehicle is printed with its
//! uncorrected and heading-corrected footpoint; with `CAMERA_COVERAGE_ALL`, every vehicle's
//! track changes are printed (marked `other` for vehicles that are not the test vehicle), with
//! `CAMERA_COVERAGE_VEHICLE=<id>` those of one vehicle. `--fused` runs the fused mode (radar
//! frames through `RadarSite::measure`). `--set` takes the tracker fields `keep_alive_secs`, `box_max_age_secs`, `sigma_iou`,
//! `camera_gate_chi2`, `initial_speed_std_mps`, `confirm_hits`.

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

#[path = "../tests/support/sim_site.rs"]
mod sim_site;

use std::collections::BTreeMap;

use trajx_core::{DetectionFrame, SensorFrame, TrackId};
use trajx_pipeline::{FootpointPolicy, TrackHistory};
use trajx_track::{CameraGate, FusionConfig, FusionTracker, SensorMode};

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Reason {
    /// The old track had ended before this detection (keep-alive, or never confirmed).
    Ended,
    /// Outside the Mahalanobis gate.
    Gate,
    /// IoU with the fresh box below `sigma_iou`.
    Iou,
    /// Admissible but another measurement won the old track in the assignment.
    LostAssignment,
    /// The track was newer than the frame (late frame).
    Newer,
}

struct Segment {
    track: TrackId,
    t0: f64,
    t1: f64,
    x0: f64,
    x1: f64,
    n: usize,
}

fn parse_args() -> (String, FusionConfig) {
    let mut name = "paper_experiment.toml".to_owned();
    let mut cfg = FusionConfig {
        mode: SensorMode::CameraOnly,
        ..FusionConfig::default()
    };
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        if a == "--set" {
            let kv = args.next().expect("--set key=value");
            let (k, v) = kv.split_once('=').expect("key=value");
            let k = k.trim_start_matches("tracker.");
            let f: f64 = v.parse().expect("a number");
            match k {
                "keep_alive_secs" => cfg.keep_alive_secs = f,
                "box_max_age_secs" => cfg.box_max_age_secs = f,
                "sigma_iou" => cfg.sigma_iou = f,
                "camera_gate_chi2" => cfg.camera_gate_chi2 = f,
                "initial_speed_std_mps" => cfg.initial_speed_std_mps = f,
                "confirm_hits" => cfg.confirm_hits = f as usize,
                _ => panic!("unknown key {k}"),
            }
        } else if a == "--fused" {
            cfg.mode = SensorMode::Fused;
        } else {
            name = std::path::Path::new(&a)
                .file_name()
                .map_or(a.clone(), |n| n.to_string_lossy().into_owned());
        }
    }
    (name, cfg)
}

fn main() {
    let (name, cfg) = parse_args();
    let scene = sim_site::scene(&name);
    let (camera, radar) = sim_site::sites(&scene.site);
    let mut tracker = FusionTracker::new(cfg).unwrap();
    let test_runs: BTreeMap<u64, usize> = scene
        .truth
        .iter()
        .filter_map(|v| v.test_run.map(|r| (v.id, r)))
        .collect();
    let t_of = |t: trajx_core::Timestamp| t.secs_since(scene.start);
    // per vehicle: segments of consecutive detections on one track
    let mut segments: BTreeMap<u64, Vec<Segment>> = BTreeMap::new();
    let mut reasons: BTreeMap<Reason, usize> = BTreeMap::new();
    let mut rejected_by_site: BTreeMap<u64, usize> = BTreeMap::new();
    let mut big_corrections: BTreeMap<u64, (usize, f64)> = BTreeMap::new();
    let mut cam_iter = scene.camera.iter();
    // the pipeline's heading source for the footpoint correction
    let policy = FootpointPolicy::default();
    let mut history = TrackHistory::new();
    let trace = std::env::var_os("CAMERA_COVERAGE_TRACE").is_some();
    let all = std::env::var_os("CAMERA_COVERAGE_ALL").is_some();
    let only: Option<u64> = std::env::var("CAMERA_COVERAGE_VEHICLE")
        .ok()
        .and_then(|v| v.parse().ok());
    for rec in &scene.raw {
        let frame = match rec {
            trajx_core::RawRecord::Camera(frame) => frame,
            trajx_core::RawRecord::Radar(f) => {
                let (measurements, _) = radar.measure(f);
                let step = tracker
                    .process(&SensorFrame::Radar {
                        t: f.t,
                        sensor: f.sensor,
                        measurements,
                    })
                    .unwrap();
                history.record(&step.updated, policy.history_secs);
                continue;
            }
        };
        let obs = cam_iter.next().expect("a label per camera frame");
        assert_eq!(obs.frame.t, frame.t);
        let live = tracker.live_states();
        history.retain_live(&live);
        // each detection on its own (measure is per detection), to keep the label mapping
        let mut measurements = Vec::new();
        let mut labels = Vec::new();
        for (det, lab) in frame.detections.iter().zip(&obs.truth) {
            let one = DetectionFrame {
                t: frame.t,
                sensor: frame.sensor,
                detections: vec![*det],
            };
            let (m, _) =
                camera.measure_with(&one, &live, &policy, &|s| history.heading_of(s, &policy));
            let Some(m) = m.into_iter().next() else {
                if let Some(id) = lab.vehicle_id {
                    *rejected_by_site.entry(id).or_default() += 1;
                }
                continue;
            };
            // the heading correction: the same detection without any track's heading
            let (raw, _) = camera.measure(&one, &[]); // (no track lends a heading)
            if let (Some(id), Some(r)) = (lab.vehicle_id, raw.first()) {
                if trace && (test_runs.contains_key(&id) || only == Some(id)) {
                    println!(
                        "  trace vehicle {id} t {:.2}: class {:?} (true {:?}) raw ({:.2}, {:.2}) corrected ({:.2}, {:.2}) width {:?}",
                        t_of(frame.t),
                        det.class,
                        lab.true_class,
                        r.position_m[0],
                        r.position_m[1],
                        m.position_m[0],
                        m.position_m[1],
                        m.width_m
                    );
                }
                let d =
                    (m.position_m[0] - r.position_m[0]).hypot(m.position_m[1] - r.position_m[1]);
                if d > 0.5 {
                    let e = big_corrections.entry(id).or_default();
                    e.0 += 1;
                    e.1 = e.1.max(d);
                }
            }
            labels.push(lab.vehicle_id);
            measurements.push(m);
        }
        // verdicts before the step
        let verdicts: Vec<Vec<trajx_track::GateReport>> = measurements
            .iter()
            .map(|m| tracker.explain_camera(frame.t, frame.sensor, m))
            .collect();
        let step = tracker
            .process(&SensorFrame::Camera {
                t: frame.t,
                sensor: frame.sensor,
                measurements: measurements.clone(),
            })
            .unwrap();
        history.record(&step.updated, policy.history_secs);
        let t = t_of(frame.t);
        for a in &step.associations {
            let Some(id) = labels[a.index] else { continue };
            let x = measurements[a.index].position_m[0];
            let segs = segments.entry(id).or_default();
            match segs.last_mut() {
                Some(s) if s.track == a.track_id => {
                    s.t1 = t;
                    s.x1 = x;
                    s.n += 1;
                    continue;
                }
                _ => {}
            }
            if let Some(prev) = segs.last() {
                let v = verdicts[a.index].iter().find(|g| g.track_id == prev.track);
                let reason = match v.map(|g| g.gate) {
                    None => {
                        if live.iter().any(|s| s.track_id == prev.track) {
                            Reason::Newer
                        } else {
                            Reason::Ended
                        }
                    }
                    Some(CameraGate::OutsideGate { .. } | CameraGate::Singular) => Reason::Gate,
                    Some(CameraGate::IouTooLow { .. }) => Reason::Iou,
                    Some(CameraGate::Admissible { .. }) => Reason::LostAssignment,
                };
                *reasons.entry(reason).or_default() += 1;
                let label = test_runs
                    .get(&id)
                    .map(|r| format!("run {r}"))
                    .or_else(|| (all || only == Some(id)).then(|| "other".to_owned()));
                if let Some(label) = label {
                    let m = &measurements[a.index];
                    println!(
                        "{label} vehicle {id}: t {t:.2} s x {x:.1} m: track {} -> {} ({}) after {} detections; {reason:?}: {}",
                        prev.track,
                        a.track_id,
                        if a.started { "new" } else { "existing" },
                        prev.n,
                        v.map_or_else(
                            || format!("{:.2} s since its last detection", t - prev.t1),
                            |g| format!(
                                "{:?}, predicted ({:.1}, {:.2}) vs measured ({:.1}, {:.2}), cov diag ({:.2}, {:.3}), {:.2} s since update, hits {}",
                                g.gate,
                                g.predicted_m[0],
                                g.predicted_m[1],
                                m.position_m[0],
                                m.position_m[1],
                                m.position_cov[0][0],
                                m.position_cov[1][1],
                                g.since_update_secs,
                                g.hits
                            )
                        )
                    );
                }
            }
            segs.push(Segment {
                track: a.track_id,
                t0: t,
                t1: t,
                x0: x,
                x1: x,
                n: 1,
            });
        }
    }
    println!();
    for (id, run) in &test_runs {
        let segs = segments.get(id).map_or(&[][..], Vec::as_slice);
        println!(
            "run {run} (vehicle {id}): {} segments, {} detections rejected by the site, heading corrections > 0.5 m: {:?}",
            segs.len(),
            rejected_by_site.get(id).copied().unwrap_or(0),
            big_corrections.get(id)
        );
        for s in segs {
            println!(
                "  track {}: t {:.2}-{:.2} s, x {:.1} -> {:.1} m, {} detections",
                s.track, s.t0, s.t1, s.x0, s.x1, s.n
            );
        }
    }
    let vehicles = segments.len();
    let breaks: usize = segments.values().map(|s| s.len().saturating_sub(1)).sum();
    let with_corr = big_corrections.len();
    println!();
    println!(
        "all vehicles: {vehicles} detected, {breaks} track changes; reasons {reasons:?}; {with_corr} vehicles with heading corrections > 0.5 m ({} detections)",
        big_corrections.values().map(|c| c.0).sum::<usize>()
    );
    println!("tracker stats: {:?}", tracker.stats());
}
