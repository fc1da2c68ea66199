//! Real third-party data turned into trajx-core records for the log tests and benches.
//!
//! - Camera: OTVision's YOLOv8m detections of its 3 s, 20 fps roadside clip (GPL-3.0, read from
//!   the shared data only).
//! - Radar: a real Continental ARS548 object list decoded by tier4/nebula (Apache-2.0).
//! - Trajectories: the tracks OTVision produced for that clip, transformed to UTM by its
//!   reference points (`transform/utm-reference.csv`), in a local metric frame.
#![expect(
    dead_code,
    clippy::unwrap_used,
    reason = "a module shared by several test binaries: each uses part of it"
)]

use std::collections::BTreeMap;

use trajx_core::support::shared_data;
use trajx_core::{
    BBox, CameraDetection, DetectionFrame, ObjectClass, RadarFrame, RadarObject, ReferencePoint,
    SampleKind, SensorId, Sensors, Timestamp, TrackId, Trajectory, TrajectoryFrame,
    TrajectoryPoint,
};

/// Frame rate of the OTVision clip, Hz.
pub const CLIP_FPS: f64 = 20.0;

pub fn otvision_detection_frames() -> Vec<DetectionFrame> {
    let path = shared_data("mot/otvision-cars-cyclist/yolov8m.detections.json")
        .expect("OTVision detections must be in the shared data");
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    let video = &v["metadata"]["video"];
    let start = Timestamp::from_secs_f64(video["recorded_start_date"].as_f64().unwrap());
    let fps = video["recorded_fps"].as_f64().unwrap();
    let mut frames: Vec<(u64, &serde_json::Value)> = v["data"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(k, d)| (k.parse::<u64>().unwrap(), d))
        .collect();
    frames.sort_by_key(|(k, _)| *k);
    frames
        .into_iter()
        .map(|(k, d)| {
            let t = start.add_secs((k - 1) as f64 / fps);
            let detections = d["detections"]
                .as_array()
                .unwrap()
                .iter()
                .filter_map(|det| {
                    let f = |n: &str| det[n].as_f64().unwrap();
                    let bbox = BBox::from_centre_size(f("x"), f("y"), f("w"), f("h")).ok()?;
                    Some(CameraDetection {
                        t,
                        sensor: SensorId(0),
                        bbox,
                        class: ObjectClass::from_name(det["class"].as_str().unwrap()),
                        score: f("confidence"),
                    })
                })
                .collect();
            DetectionFrame {
                t,
                sensor: SensorId(0),
                detections,
            }
        })
        .collect()
}

pub fn ars548_radar_frame() -> RadarFrame {
    let path = shared_data("radar/ars548/1708578204_199326753_object.yaml")
        .expect("ARS548 object list must be in the shared data");
    let v: serde_yaml::Value = serde_yaml::from_slice(&std::fs::read(path).unwrap()).unwrap();
    let stamp = &v["header"]["stamp"];
    let t = Timestamp::from_nanos(
        stamp["sec"].as_i64().unwrap() * 1_000_000_000 + stamp["nanosec"].as_i64().unwrap(),
    );
    let objects = v["objects"]
        .as_sequence()
        .unwrap()
        .iter()
        .map(|o| {
            let g = |a: &str, b: &str| o[a][b].as_f64().unwrap();
            let s = |a: &str| o[a].as_f64().unwrap();
            let cov = |std: &str, xy: &str| {
                let (sx, sy) = (g(std, "x"), g(std, "y"));
                [[sx * sx, s(xy)], [s(xy), sy * sy]]
            };
            let classes = [
                ("raw_classification_car", ObjectClass::Car),
                ("raw_classification_truck", ObjectClass::Truck),
                ("raw_classification_motorcycle", ObjectClass::Motorcycle),
            ];
            let class = classes
                .iter()
                .filter(|(k, _)| s(k) > 50.0)
                .map(|(_, c)| *c)
                .next()
                .unwrap_or(ObjectClass::Unknown);
            RadarObject {
                t,
                sensor: SensorId(1),
                object_id: u32::try_from(o["object_id"].as_u64().unwrap()).unwrap(),
                position_m: [g("position", "x"), g("position", "y")],
                position_cov: cov("position_std", "position_covariance_xy"),
                velocity_mps: [g("absolute_velocity", "x"), g("absolute_velocity", "y")],
                velocity_cov: cov("absolute_velocity_std", "absolute_velocity_covariance_xy"),
                acceleration_mps2: Some([
                    g("absolute_acceleration", "x"),
                    g("absolute_acceleration", "y"),
                ]),
                heading_rad: Some(s("orientation")),
                length_m: Some(s("shape_length_edge_mean")),
                width_m: Some(s("shape_width_edge_mean")),
                height_m: None,
                reference_point: ReferencePoint::Centre,
                class,
                existence_probability: Some(s("raw_existence_probability") / 100.0),
            }
        })
        .collect();
    RadarFrame {
        t,
        sensor: SensorId(1),
        objects,
    }
}

/// The radar frame shifted to `t` (every object with it).
pub fn radar_at(frame: &RadarFrame, t: Timestamp) -> RadarFrame {
    let mut f = frame.clone();
    f.t = t;
    for o in &mut f.objects {
        o.t = t;
    }
    f
}

/// OTVision's tracks in UTM, as trajectories in a local frame (origin at the mean position),
/// velocities by central differences, heading along the velocity.
pub fn otvision_utm_trajectories() -> Vec<Trajectory> {
    let path = shared_data("mot/otvision-cars-cyclist/transform/utm-reference.csv")
        .expect("OTVision UTM reference must be in the shared data");
    let text = std::fs::read_to_string(path).unwrap();
    let start = Timestamp::from_secs_f64(1_577_836_800.0);
    let mut rows: BTreeMap<u64, Vec<(u64, ObjectClass, f64, f64)>> = BTreeMap::new();
    let (mut se, mut sn, mut n) = (0.0, 0.0, 0.0);
    for line in text.lines().skip(1) {
        let c: Vec<&str> = line.split(',').collect();
        let e: f64 = c[8].parse().unwrap();
        let no: f64 = c[9].parse().unwrap();
        se += e;
        sn += no;
        n += 1.0;
        rows.entry(c[1].parse().unwrap()).or_default().push((
            c[0].parse().unwrap(),
            ObjectClass::from_name(c[2]),
            e,
            no,
        ));
    }
    let (oe, on) = (se / n, sn / n);
    rows.into_iter()
        .map(|(id, mut r)| {
            r.sort_by_key(|x| x.0);
            let pos: Vec<[f64; 2]> = r.iter().map(|x| [x.2 - oe, x.3 - on]).collect();
            let times: Vec<Timestamp> = r
                .iter()
                .map(|x| start.add_secs((x.0 - 1) as f64 / CLIP_FPS))
                .collect();
            let points = (0..r.len())
                .map(|i| {
                    let (a, b) = (i.saturating_sub(1), (i + 1).min(r.len() - 1));
                    let dt = times[b].secs_since(times[a]);
                    let v = if dt > 0.0 {
                        [(pos[b][0] - pos[a][0]) / dt, (pos[b][1] - pos[a][1]) / dt]
                    } else {
                        [0.0, 0.0]
                    };
                    TrajectoryPoint {
                        t: times[i],
                        position_m: pos[i],
                        velocity_mps: v,
                        heading_rad: v[1].atan2(v[0]),
                        covariance: [
                            [0.25, 0.01, 0.0, 0.0],
                            [0.01, 0.25, 0.0, 0.0],
                            [0.0, 0.0, 1.0, 0.0],
                            [0.0, 0.0, 0.0, 1.0],
                        ],
                        kind: SampleKind::Measured,
                        sensors: Sensors::CAMERA,
                        lane: None,
                    }
                })
                .collect();
            let class = r[0].1;
            Trajectory {
                track_id: TrackId(id),
                class,
                class_votes: trajx_core::ClassVotes {
                    car: 0.5,
                    truck: 2.25,
                    ..trajx_core::ClassVotes::default()
                },
                length_m: Some(if class == ObjectClass::Truck {
                    12.0
                } else {
                    4.6
                }),
                width_m: Some(if class == ObjectClass::Truck {
                    2.5
                } else {
                    1.8
                }),
                height_m: None,
                frame: TrajectoryFrame::Setup,
                points,
            }
        })
        .collect()
}

/// A finished recording of the clip's 60 detection frames and 30 radar frames (90 messages)
/// in many small chunks, written into `dir`: its path.
pub fn small_chunk_log(dir: &std::path::Path) -> std::path::PathBuf {
    let mut cfg = trajx_log::LogConfig::new(dir);
    // small chunks, so a cut or a flipped bit falls between many complete chunks
    cfg.chunk_size_bytes = 8 * 1024;
    let w = trajx_log::LogWriter::spawn(cfg).unwrap();
    let tx = w.sender();
    let radar = ars548_radar_frame();
    for (k, f) in otvision_detection_frames().into_iter().enumerate() {
        let t = f.t;
        tx.send(trajx_log::LogRecord::Detections(f), None).unwrap();
        if k % 2 == 0 {
            tx.send(trajx_log::LogRecord::Radar(radar_at(&radar, t)), None)
                .unwrap();
        }
    }
    w.finish().unwrap().files[0].path.clone()
}
