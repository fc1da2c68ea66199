//! highD-style and per-sample CSV exports of real trajectories, loaded back with pandas.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::process::Command;

use trajx_core::support::test_python;
use trajx_core::{LaneInfo, TrackId, Trajectory};
use trajx_log::export::{HighDConfig, highd, write_highd, write_samples_csv};

/// Lane information for OTVision's UTM tracks: a straight reference line along the mean
/// direction of the two cars that drive through the scene (tracks 15 and 16), lanes 3.5 m
/// wide centred on car 15 (lane -1), the right-hand side counting -2, -3, ... (a made-up road
/// on real motion, for the export; the real lane lookup is trajx-map's).
fn with_lanes(mut trajs: Vec<Trajectory>) -> Vec<Trajectory> {
    let dir = |id: u64| {
        let t = trajs.iter().find(|t| t.track_id == TrackId(id)).unwrap();
        let (a, b) = (t.points.first().unwrap(), t.points.last().unwrap());
        [
            b.position_m[0] - a.position_m[0],
            b.position_m[1] - a.position_m[1],
        ]
    };
    let (d15, d16) = (dir(15), dir(16));
    let u = [d15[0] + d16[0], d15[1] + d16[1]];
    let n = u[0].hypot(u[1]);
    let u = [u[0] / n, u[1] / n];
    let left = [-u[1], u[0]];
    let car15 = trajs.iter().find(|t| t.track_id == TrackId(15)).unwrap();
    let t_ref = car15
        .points
        .iter()
        .map(|p| p.position_m[0] * left[0] + p.position_m[1] * left[1])
        .sum::<f64>()
        / car15.points.len() as f64;
    let heading_u = u[1].atan2(u[0]);
    for tr in &mut trajs {
        for p in &mut tr.points {
            let s = p.position_m[0] * u[0] + p.position_m[1] * u[1];
            let t = p.position_m[0] * left[0] + p.position_m[1] * left[1];
            let k = ((t_ref + 1.75 - t) / 3.5).floor() as i32;
            let lane_id = if k >= 0 { -(k + 1) } else { -k };
            p.lane = Some(LaneInfo {
                road_id: "otvision-straight".into(),
                lane_id,
                s_m: s,
                t_m: t - t_ref,
                heading_rel_rad: p.heading_rad - heading_u,
            });
        }
    }
    trajs
}

#[test]
fn highd_csvs_load_with_pandas_with_consistent_ids() {
    let trajs = with_lanes(common::otvision_utm_trajectories());
    let cfg = HighDConfig {
        frame_rate_hz: common::CLIP_FPS,
        recording_id: 3,
        location_id: 7,
        speed_limit_mps: Some(50.0 / 3.6),
        upper_lane_markings_m: vec![],
        lower_lane_markings_m: vec![-1.75, 1.75],
    };
    // Car 16 drives ahead of car 15 in the same lane for the whole clip.
    let h = highd(&trajs, &cfg).unwrap();
    let id15 = h
        .meta
        .iter()
        .find(|m| m.track_id == TrackId(15))
        .unwrap()
        .id;
    let id16 = h
        .meta
        .iter()
        .find(|m| m.track_id == TrackId(16))
        .unwrap()
        .id;
    let r = h
        .tracks
        .iter()
        .find(|r| r.id == id15 && r.frame == 1)
        .unwrap();
    assert_eq!(r.neighbours[0], id16, "precedingId of car 15");
    let (p15, p16) = (
        trajs
            .iter()
            .find(|t| t.track_id == TrackId(15))
            .unwrap()
            .points[0]
            .clone(),
        trajs
            .iter()
            .find(|t| t.track_id == TrackId(16))
            .unwrap()
            .points[0]
            .clone(),
    );
    let gap = p16.lane.unwrap().s_m - p15.lane.unwrap().s_m - 4.6;
    assert!((r.dhw - gap).abs() < 1e-9, "dhw {} vs {gap}", r.dhw);
    let r16 = h
        .tracks
        .iter()
        .find(|r| r.id == id16 && r.frame == 1)
        .unwrap();
    assert_eq!(r16.neighbours[1], id15, "followingId of car 16");

    let dir = tempfile::tempdir().unwrap();
    let out = write_highd(&trajs, &cfg, dir.path()).unwrap();
    assert_eq!(out.track_rows, h.tracks.len());
    assert_eq!(out.ids.len(), trajs.len());
    let samples = dir.path().join("samples.csv");
    let n = write_samples_csv(&trajs, &samples).unwrap();
    assert_eq!(n, trajs.iter().map(|t| t.points.len()).sum::<usize>());

    let python = test_python().expect("the test Python (make setup) is required");
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/check_highd.py");
    let o = Command::new(python)
        .arg(&script)
        .arg(dir.path())
        .arg("3")
        .arg(&samples)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "pandas check failed: {stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let rep: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(rep["tracks_rows"].as_u64().unwrap(), h.tracks.len() as u64);
    assert_eq!(rep["vehicles"].as_u64().unwrap(), trajs.len() as u64);
    assert_eq!(rep["samples_rows"].as_u64().unwrap(), n as u64);
    assert!(rep["with_preceding"].as_u64().unwrap() >= 60);
    assert!(rep["with_side_neighbour"].as_u64().unwrap() > 0);
    assert_eq!(rep["frame_rate"].as_f64().unwrap(), 20.0);
}
