//! highD-style and per-sample CSV exports of real trajectories, loaded back with pandas.
#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

mod common;

use std::process::Command;

use trajx_core::support::{shared_data, test_python};
use trajx_core::{LaneInfo, TrackId, Trajectory};
use trajx_log::export::{HighDConfig, highd, write_highd, write_samples, write_samples_csv};
use trajx_log::{GeoPosition, TrajectoryRecord};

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
        ..HighDConfig::default()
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

/// highD's own reader (`read_csv.py`, from the shared data) loads the three files, and what it
/// returns equals the trajectories: every frame's box centre, velocity (highD's `y` flipped) and
/// lane number from the markings, the vehicles' driving directions and dimensions, the
/// recording's location, speed limit, date and markings; the per-sample CSV carries each
/// sample's Map and WGS84 position.
#[test]
fn highd_reader_loads_the_export_and_returns_the_trajectories() {
    // without OpenDRIVE lanes: laneId from the markings
    let trajs = common::otvision_utm_trajectories();
    // Lane borders 3.5 m apart around car 15's lane (Setup y of its samples' centre).
    let car15 = trajs.iter().find(|t| t.track_id == TrackId(15)).unwrap();
    let y15: f64 =
        car15.points.iter().map(|p| p.position_m[1]).sum::<f64>() / car15.points.len() as f64;
    let lower: Vec<f64> = (-2..=2).map(|k| -y15 + 3.5 * f64::from(k) - 1.75).collect();
    let cfg = HighDConfig {
        frame_rate_hz: common::CLIP_FPS,
        recording_id: 4,
        location_id: 2,
        speed_limit_mps: Some(120.0 / 3.6),
        upper_lane_markings_m: vec![],
        lower_lane_markings_m: lower.clone(),
        month: Some("04.2026".into()),
        week_day: None,
        start_time: None,
    };
    let dir = tempfile::tempdir().unwrap();
    let out = write_highd(&trajs, &cfg, dir.path()).unwrap();
    let records: Vec<TrajectoryRecord> = trajs
        .iter()
        .map(|tr| TrajectoryRecord {
            trajectory: tr.clone(),
            map_positions_m: Some(
                tr.points
                    .iter()
                    .map(|p| [p.position_m[0] + 500.0, p.position_m[1] + 250.0])
                    .collect(),
            ),
            wgs84: Some(
                tr.points
                    .iter()
                    .map(|p| GeoPosition {
                        latitude_deg: 49.0 + p.position_m[1] * 1e-5,
                        longitude_deg: 8.4 + p.position_m[0] * 1e-5,
                        altitude_m: 110.0,
                    })
                    .collect(),
            ),
        })
        .collect();
    let samples = dir.path().join("samples.csv");
    write_samples(&records, &samples).unwrap();

    let got = highd_reader(dir.path(), 4, &samples);

    // recordingMeta
    let meta = &got["meta"];
    assert_eq!(meta["id"], 4);
    assert_eq!(meta["locationId"], 2);
    assert!((meta["speedLimit"].as_f64().unwrap() - 120.0 / 3.6).abs() < 1e-9);
    // highD's `MM.YYYY`, which pandas reads as a number before the reader makes it text again
    // (as it does with highD's own files)
    assert_eq!(meta["month"], "4.2026");
    let start = trajx_log::utc::UtcTime::from_timestamp(
        trajs.iter().filter_map(Trajectory::start).min().unwrap(),
    );
    let days = ["Mon", "Tue", "Wed", "Thu", "Fri", "Sat", "Sun"];
    assert_eq!(meta["weekDay"], days[start.weekday as usize - 1]);
    assert_eq!(
        meta["startTime"],
        format!("{:02}:{:02}", start.hour, start.minute)
    );
    let lower_got: Vec<f64> = serde_json::from_value(meta["lowerLaneMarkings"].clone()).unwrap();
    assert_eq!(lower_got.len(), lower.len());
    for (a, b) in lower_got.iter().zip(&lower) {
        assert!((a - b).abs() < 1e-12, "{lower_got:?} vs {lower:?}");
    }
    // the upper carriageway without markings gets the median's one
    let upper_got: Vec<f64> = serde_json::from_value(meta["upperLaneMarkings"].clone()).unwrap();
    assert_eq!(upper_got.len(), 1);
    assert!((upper_got[0] - lower[0]).abs() < 1e-12);
    assert_eq!(meta["numVehicles"], trajs.len());

    // tracks: every frame equals the trajectory at that frame's time
    let t0 = trajs.iter().filter_map(Trajectory::start).min().unwrap();
    let track_of: std::collections::BTreeMap<u64, TrackId> =
        out.ids.iter().map(|(id, t)| (u64::from(*id), *t)).collect();
    let mut lanes_seen = std::collections::BTreeSet::new();
    let mut frames = 0;
    for t in got["tracks"].as_array().unwrap() {
        let id = t["id"]
            .as_u64()
            .unwrap_or_else(|| t["id"][0].as_u64().unwrap());
        let tr = trajs.iter().find(|x| x.track_id == track_of[&id]).unwrap();
        let st = &got["static"][id.to_string()];
        let length = tr.length_m.unwrap();
        assert!((st["width"].as_f64().unwrap() - length).abs() < 1e-12);
        let mean_vx = tr.points.iter().map(|p| p.velocity_mps[0]).sum::<f64>();
        let direction = if mean_vx < 0.0 { 1.0 } else { 2.0 };
        assert_eq!(st["drivingDirection"].as_f64().unwrap(), direction, "{id}");
        let n = t["frame"].as_array().unwrap().len();
        assert_eq!(st["numFrames"].as_u64().unwrap(), n as u64);
        for i in 0..n {
            let frame = t["frame"][i].as_u64().unwrap();
            let time = t0.add_secs((frame - 1) as f64 / common::CLIP_FPS);
            let p = tr.interpolate(time).unwrap();
            let bbox: Vec<f64> = serde_json::from_value(t["bbox"][i].clone()).unwrap();
            let (s, c) = p.heading_rad.sin_cos();
            let centre = [
                p.position_m[0] - 0.5 * length * c,
                -(p.position_m[1] - 0.5 * length * s),
            ];
            assert!(
                (bbox[0] + 0.5 * bbox[2] - centre[0]).abs() < 1e-9,
                "{id}@{frame} x"
            );
            assert!(
                (bbox[1] + 0.5 * bbox[3] - centre[1]).abs() < 1e-9,
                "{id}@{frame} y"
            );
            let vx = t["xVelocity"][i].as_f64().unwrap();
            let vy = t["yVelocity"][i].as_f64().unwrap();
            assert!((vx - p.velocity_mps[0]).abs() < 1e-9);
            assert!((vy + p.velocity_mps[1]).abs() < 1e-9);
            let lane = t["laneId"][i].as_i64().unwrap();
            // 1 + the markings above, of both lists as the reader returns them
            let want = 1 + upper_got
                .iter()
                .chain(&lower_got)
                .filter(|m| **m < centre[1])
                .count() as i64;
            assert_eq!(lane, want, "{id}@{frame}: laneId");
            lanes_seen.insert(lane);
            frames += 1;
        }
    }
    assert_eq!(frames, out.track_rows);
    assert!(lanes_seen.len() >= 2, "lanes {lanes_seen:?}");

    // per-sample CSV: Map and WGS84 per sample
    let rows = got["samples"].as_array().unwrap();
    assert_eq!(
        rows.len(),
        trajs.iter().map(|t| t.points.len()).sum::<usize>()
    );
    let mut k = 0;
    for rec in &records {
        for (i, p) in rec.trajectory.points.iter().enumerate() {
            let r = &rows[k];
            assert_eq!(r[0].as_u64().unwrap(), rec.trajectory.track_id.0);
            assert_eq!(r[1].as_i64().unwrap(), p.t.as_nanos());
            let m = rec.map_positions_m.as_ref().unwrap()[i];
            let g = rec.wgs84.as_ref().unwrap()[i];
            let vals: Vec<f64> = (2..7).map(|j| r[j].as_f64().unwrap()).collect();
            assert_eq!(
                vals,
                vec![m[0], m[1], g.latitude_deg, g.longitude_deg, g.altitude_m]
            );
            k += 1;
        }
    }
}

#[test]
fn highd_export_without_lane_markings_has_one_lane_over_the_observed_area() {
    let trajs = common::otvision_utm_trajectories();
    let cfg = HighDConfig {
        frame_rate_hz: common::CLIP_FPS,
        ..HighDConfig::default()
    };
    let h = highd(&trajs, &cfg).unwrap();
    let (upper, lower) = (
        &h.recording.upper_lane_markings,
        &h.recording.lower_lane_markings,
    );
    assert_eq!((upper.len(), lower.len()), (1, 2));
    assert!(h.tracks.iter().all(|r| r.lane_id == 3));
    assert!(
        h.tracks
            .iter()
            .all(|r| r.y >= lower[0] - 1e-9 && r.y + r.height <= lower[1] + 1e-9)
    );
    // and highD's reader loads it
    let dir = tempfile::tempdir().unwrap();
    write_highd(&trajs, &cfg, dir.path()).unwrap();
    let samples = dir.path().join("samples.csv");
    write_samples_csv(&trajs, &samples).unwrap();
    let got = highd_reader(dir.path(), 1, &samples);
    assert_eq!(
        got["meta"]["upperLaneMarkings"].as_array().unwrap().len(),
        1
    );
}

/// What highD's own reader (`read_csv.py`, from the shared data) returns for recording `id` in
/// `dir`, with the per-sample CSV's Map and WGS84 columns (`scripts/read_highd.py`).
fn highd_reader(dir: &std::path::Path, id: u32, samples: &std::path::Path) -> serde_json::Value {
    let reader = shared_data("clients/highd/read_csv.py")
        .expect("highD's reader must be in the shared data (clients/highd)");
    let python = test_python().expect("the test Python (make setup) is required");
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/read_highd.py");
    let o = Command::new(python)
        .arg(&script)
        .arg(reader.parent().unwrap())
        .arg(dir)
        .arg(id.to_string())
        .arg(samples)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "highD's reader failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}
