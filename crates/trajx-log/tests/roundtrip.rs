//! Round trip: every channel written by `LogWriter`, read back by our reader and,
//! independently, by the PyPI `mcap` package with JSON Schema validation.
#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

mod common;

use std::collections::BTreeMap;
use std::process::Command;

use trajx_core::support::{shared_data, test_python};
use trajx_core::{SensorId, SensorKind, Timestamp, TrackState, Trajectory};
use trajx_log::foxglove::{MapLine, MapLineKind, SensorMount, StaticTransform};
use trajx_log::{
    ClockOffset, Diagnostics, GeoPosition, HealthStatus, LogAttachment, LogConfig, LogReader,
    LogRecord, LogWriter, RawRecord, SensorHealth, SiteMetadata, TrackStates, TrajectoryRecord,
    topics,
};

/// A plausible site origin for the WGS84 side arrays (equirectangular offset, the caller's
/// job in the pipeline; here only to fill the channel).
fn wgs84_of(p: [f64; 2]) -> GeoPosition {
    let (lat0, lon0) = (51.1657_f64, 10.4515_f64);
    let r = 6_378_137.0;
    GeoPosition {
        latitude_deg: lat0 + (p[1] / r).to_degrees(),
        longitude_deg: lon0 + (p[0] / (r * lat0.to_radians().cos())).to_degrees(),
        altitude_m: 120.0,
    }
}

fn track_steps(trajs: &[Trajectory]) -> Vec<TrackStates> {
    let mut by_t: BTreeMap<Timestamp, Vec<TrackState>> = BTreeMap::new();
    for tr in trajs {
        for (i, p) in tr.points.iter().enumerate() {
            by_t.entry(p.t).or_default().push(TrackState {
                track_id: tr.track_id,
                t: p.t,
                position_m: p.position_m,
                velocity_mps: p.velocity_mps,
                covariance: p.covariance,
                bbox: None,
                class: tr.class,
                confirmed: i >= 3,
                sensors: p.sensors,
                length_m: tr.length_m,
                width_m: tr.width_m,
            });
        }
    }
    by_t.into_iter()
        .map(|(t, tracks)| TrackStates { t, tracks })
        .collect()
}

struct Written {
    summary: trajx_log::WriteSummary,
    detections: Vec<trajx_core::DetectionFrame>,
    radar: Vec<trajx_core::RadarFrame>,
    trajectories: Vec<TrajectoryRecord>,
    diagnostics: Vec<Diagnostics>,
    site: SiteMetadata,
    attachment: LogAttachment,
}

fn write_every_channel(dir: &std::path::Path) -> Written {
    let detections = common::otvision_detection_frames();
    assert_eq!(detections.len(), 60);
    let radar_real = common::ars548_radar_frame();
    assert_eq!(radar_real.objects.len(), 50);
    // The real radar list, repeated at 20 Hz over the clip (times shifted, values untouched).
    let t0 = detections[0].t;
    let radar: Vec<_> = (0..60)
        .map(|k| common::radar_at(&radar_real, t0.add_nanos(k * 50_000_000 + 7_000_000)))
        .collect();
    let trajs = common::otvision_utm_trajectories();
    let trajectories: Vec<TrajectoryRecord> = trajs
        .iter()
        .map(|tr| TrajectoryRecord {
            trajectory: tr.clone(),
            map_positions_m: Some(
                tr.points
                    .iter()
                    .map(|p| [p.position_m[0] + 1000.0, p.position_m[1] - 500.0])
                    .collect(),
            ),
            wgs84: Some(tr.points.iter().map(|p| wgs84_of(p.position_m)).collect()),
        })
        .collect();
    let steps = track_steps(&trajs);
    let diagnostics: Vec<Diagnostics> = (0..3)
        .map(|k| Diagnostics {
            t: t0.add_secs(f64::from(k)),
            counters: [("tracker.tracks_started".to_string(), 10 * k as u64)].into(),
            gauges: [(
                "pipeline.latency_secs".to_string(),
                0.031 + 0.001 * f64::from(k),
            )]
            .into(),
            sensors: vec![
                SensorHealth {
                    sensor: SensorId(0),
                    kind: SensorKind::Camera,
                    status: HealthStatus::Ok,
                    last_frame: Some(t0.add_secs(f64::from(k))),
                    rate_hz: Some(20.0),
                    detail: String::new(),
                },
                SensorHealth {
                    sensor: SensorId(1),
                    kind: SensorKind::Radar,
                    status: HealthStatus::Degraded,
                    last_frame: None,
                    rate_hz: None,
                    detail: "no cycle yet".into(),
                },
            ],
            clock_offsets: vec![ClockOffset {
                sensor: SensorId(1),
                offset_secs: -0.0123,
            }],
            wall_time: Some(Timestamp::from_secs_f64(1.8e9 + f64::from(k))),
        })
        .collect();
    let calib = shared_data(
        "mot/otvision-cars-cyclist/Testvideo_Cars-Cyclist_FR20_2020-01-01_00-00-00.otrfpts",
    )
    .expect("OTVision reference points must be in the shared data");
    let attachment = LogAttachment {
        name: "camera0.otrfpts".into(),
        media_type: "application/json".into(),
        created: t0,
        data: std::fs::read(calib).unwrap(),
    };
    let site = SiteMetadata {
        site_name: "otvision-test-site".into(),
        software_version: "trajx-rs 0.1.0".into(),
        entries: [(
            "mount_pose.radar1".to_string(),
            r#"{"x_m":0.0,"y_m":0.0,"yaw_rad":0.0}"#.to_string(),
        )]
        .into(),
    };
    let mut config = LogConfig::new(dir);
    config.site = site.clone();
    config.attachments = vec![attachment.clone()];
    let mut mounts = vec![
        SensorMount {
            kind: SensorKind::Camera,
            sensor: SensorId(0),
            translation_m: [0.0, 0.0, 6.0],
            yaw_rad: 0.0,
        },
        SensorMount {
            kind: SensorKind::Radar,
            sensor: SensorId(1),
            translation_m: [0.5, -0.2, 1.0],
            yaw_rad: 0.05,
        },
    ];
    config.transforms = trajx_log::foxglove::site_transforms(Some([1000.0, -500.0, 0.0]), &mounts);
    config
        .transforms
        .push(StaticTransform::new("setup", "road", [0.0; 3], 0.1));
    // A lane border and its centre line along the clip's trajectories, in the map frame.
    config.map_scene = Some(trajx_log::foxglove::scene_of_map(
        t0,
        &[
            MapLine {
                kind: MapLineKind::Border,
                points_m: vec![[990.0, -510.0], [1050.0, -510.0]],
                z_m: 0.0,
            },
            MapLine {
                kind: MapLineKind::Centre,
                points_m: vec![[990.0, -508.25], [1050.0, -508.25]],
                z_m: 0.0,
            },
        ],
    ));
    let writer = LogWriter::spawn(config).unwrap();
    let tx = writer.sender();
    // Interleave in time order, as the pipeline would.
    let mut recs: Vec<(Timestamp, LogRecord)> = Vec::new();
    recs.extend(
        detections
            .iter()
            .map(|f| (f.t, LogRecord::Detections(f.clone()))),
    );
    recs.extend(radar.iter().map(|f| (f.t, LogRecord::Radar(f.clone()))));
    recs.extend(steps.into_iter().map(|s| (s.t, LogRecord::Tracks(s))));
    recs.extend(trajectories.iter().map(|r| {
        (
            r.trajectory.end().unwrap(),
            LogRecord::Trajectory(r.clone()),
        )
    }));
    recs.extend(
        diagnostics
            .iter()
            .map(|d| (d.t, LogRecord::Diagnostics(d.clone()))),
    );
    // The radar is re-mounted half way through: `/tf` says so when it happens.
    mounts[1].yaw_rad = 0.07;
    let mut changed = trajx_log::foxglove::site_transforms(Some([1000.0, -500.0, 0.0]), &mounts);
    changed.push(StaticTransform::new("setup", "road", [0.0; 3], 0.1));
    recs.push((
        t0.add_secs(1.5),
        LogRecord::Transforms {
            t: t0.add_secs(1.5),
            transforms: changed,
        },
    ));
    recs.sort_by_key(|(t, _)| *t);
    for (t, r) in recs {
        tx.send(r, Some(t.add_nanos(1_500_000))).unwrap();
    }
    let summary = writer.finish().unwrap();
    Written {
        summary,
        detections,
        radar,
        trajectories,
        diagnostics,
        site,
        attachment,
    }
}

#[test]
fn every_channel_round_trips_through_our_reader_and_python_mcap() {
    let dir = tempfile::tempdir().unwrap();
    let w = write_every_channel(dir.path());
    assert_eq!(w.summary.files.len(), 1);
    assert_eq!(w.summary.rejected, 0);
    assert_eq!(
        w.summary.dropped_queue_full + w.summary.dropped_writer_gone,
        0
    );
    let path = &w.summary.files[0].path;
    let name = path.file_name().unwrap().to_str().unwrap();
    assert!(trajx_log::is_log_file(path, "trajx"), "{name}");

    // --- our reader
    let log = LogReader::open(path).unwrap();
    let rec = log.recovery();
    assert!(rec.complete, "{rec:?}");
    assert_eq!(rec.messages, w.summary.messages());
    let counts = log.counts();
    let expected: BTreeMap<String, u64> = w.summary.messages_by_topic.clone();
    assert_eq!(counts, expected);
    for topic in topics::ALL {
        assert!(
            counts.get(topic).copied().unwrap_or(0) > 0,
            "no message on {topic}"
        );
    }
    // raw records, bit for bit, in log-time order
    let raw: Vec<RawRecord> = log.raw_measurements().collect::<Result<_, _>>().unwrap();
    let mut want: Vec<RawRecord> = w
        .detections
        .iter()
        .cloned()
        .map(RawRecord::Camera)
        .chain(w.radar.iter().cloned().map(RawRecord::Radar))
        .collect();
    want.sort_by_key(RawRecord::t);
    assert_eq!(raw.len(), want.len());
    for (a, b) in raw.iter().zip(&want) {
        assert!(a == b, "raw record at {} differs", a.t());
        // bit-for-bit on the floats, not just ==
        if let (RawRecord::Radar(a), RawRecord::Radar(b)) = (a, b) {
            for (x, y) in a.objects.iter().zip(&b.objects) {
                assert_eq!(x.position_m[0].to_bits(), y.position_m[0].to_bits());
                assert_eq!(
                    x.velocity_cov[0][1].to_bits(),
                    y.velocity_cov[0][1].to_bits()
                );
            }
        }
        if let (RawRecord::Camera(a), RawRecord::Camera(b)) = (a, b) {
            for (x, y) in a.detections.iter().zip(&b.detections) {
                assert_eq!(x.score.to_bits(), y.score.to_bits());
                assert_eq!(x.bbox.x_min_px.to_bits(), y.bbox.x_min_px.to_bits());
            }
        }
    }
    assert!(raw.windows(2).all(|p| p[0].t() <= p[1].t()));
    let mut trajs: Vec<TrajectoryRecord> = log.trajectories().collect::<Result<_, _>>().unwrap();
    trajs.sort_by_key(|r| r.trajectory.track_id);
    let mut want_trajs = w.trajectories.clone();
    want_trajs.sort_by_key(|r| r.trajectory.track_id);
    assert_eq!(trajs.len(), want_trajs.len());
    assert!(
        trajs == want_trajs,
        "trajectories differ after the round trip"
    );
    let diags: Vec<Diagnostics> = log.diagnostics().collect::<Result<_, _>>().unwrap();
    assert_eq!(diags, w.diagnostics);
    assert_eq!(log.site().unwrap(), w.site);
    assert_eq!(log.attachments(), std::slice::from_ref(&w.attachment));
    // publish time is the receipt time we gave
    let m = log.topic(topics::CAMERA_DETECTIONS).next().unwrap();
    assert_eq!(m.publish_time_ns, m.log_time_ns + 1_500_000);

    // --- the PyPI mcap package, with JSON Schema validation
    let python = test_python().expect("the test Python (make setup) is required");
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/check_mcap.py");
    let jsonl = dir.path().join("python.jsonl");
    let out = Command::new(python)
        .arg(&script)
        .arg(path)
        .arg(&jsonl)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "python check failed: {stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(report["errors"], serde_json::json!([]));
    let py_counts: BTreeMap<String, u64> =
        serde_json::from_value(report["counts"].clone()).unwrap();
    assert_eq!(py_counts, expected);
    assert_eq!(
        report["metadata"]["site"]["site_name"],
        "otvision-test-site"
    );
    assert_eq!(report["attachments"][0]["name"], "camera0.otrfpts");
    assert_eq!(
        report["attachments"][0]["bytes"].as_u64().unwrap(),
        w.attachment.data.len() as u64
    );
    // same messages: every (topic, sequence) decoded by Python equals ours
    let mut ours: BTreeMap<(String, u32), (u64, u64, serde_json::Value)> = BTreeMap::new();
    for m in log.messages() {
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        ours.insert(
            (m.topic.clone(), m.sequence),
            (m.log_time_ns, m.publish_time_ns, v),
        );
    }
    let text = std::fs::read_to_string(&jsonl).unwrap();
    let mut seen = 0;
    for line in text.lines() {
        let p: serde_json::Value = serde_json::from_str(line).unwrap();
        let key = (
            p["topic"].as_str().unwrap().to_string(),
            u32::try_from(p["sequence"].as_u64().unwrap()).unwrap(),
        );
        let (lt, pt, v) = ours.get(&key).unwrap_or_else(|| panic!("{key:?} not ours"));
        assert_eq!(p["log_time"].as_u64().unwrap(), *lt, "{key:?}");
        assert_eq!(p["publish_time"].as_u64().unwrap(), *pt, "{key:?}");
        assert_eq!(&p["message"], v, "{key:?}");
        seen += 1;
    }
    assert_eq!(seen, ours.len());
}

#[test]
fn f64_survives_json_bit_for_bit() {
    use proptest::prelude::*;
    for x in [
        -0.0,
        f64::MIN_POSITIVE,
        5e-324,
        -f64::MAX,
        f64::MAX,
        0.1 + 0.2,
        1.0 / 3.0,
        f64::EPSILON,
    ] {
        let y: f64 = serde_json::from_str(&serde_json::to_string(&x).unwrap()).unwrap();
        assert_eq!(x.to_bits(), y.to_bits(), "{x:e}");
    }
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig::with_cases(20_000));
    runner
        .run(&any::<f64>(), |x| {
            prop_assume!(x.is_finite());
            let s = serde_json::to_string(&x).unwrap();
            let y: f64 = serde_json::from_str(&s).unwrap();
            prop_assert_eq!(x.to_bits(), y.to_bits(), "{} -> {}", x, s);
            Ok(())
        })
        .unwrap();
}

#[test]
fn invalid_records_are_rejected_not_written() {
    let dir = tempfile::tempdir().unwrap();
    let writer = LogWriter::spawn(LogConfig::new(dir.path())).unwrap();
    let tx = writer.sender();
    let mut f = common::ars548_radar_frame();
    f.objects[3].velocity_mps[1] = f64::NAN;
    tx.send(LogRecord::Radar(f), None).unwrap();
    let mut early = common::otvision_detection_frames().remove(0);
    early.t = Timestamp::from_nanos(-1);
    tx.send(LogRecord::Detections(early), None).unwrap();
    let mut tr = TrajectoryRecord::new(common::otvision_utm_trajectories().remove(0));
    tr.wgs84 = Some(vec![]);
    tx.send(LogRecord::Trajectory(tr), None).unwrap();
    let mut empty = TrajectoryRecord::new(common::otvision_utm_trajectories().remove(1));
    empty.trajectory.points.clear();
    tx.send(LogRecord::Trajectory(empty), None).unwrap();
    tx.send(
        LogRecord::Detections(common::otvision_detection_frames().remove(1)),
        None,
    )
    .unwrap();
    let s = writer.finish().unwrap();
    assert_eq!(s.rejected, 4);
    assert_eq!(s.messages(), 1);
}

/// The JSON Schemas of npm's `@foxglove/schemas` (the version `tools/foxglove-schemas`'s
/// package-lock.json pins), written by `make setup` (`npm ci` and `dump.js`).
fn foxglove_schema_dir() -> std::path::PathBuf {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tools/foxglove-schemas/jsonschema");
    assert!(
        dir.join("SceneUpdate.json").exists(),
        "npm's @foxglove/schemas are missing in {}: run `make setup` (needs npm)",
        dir.display()
    );
    dir
}

/// Every Foxglove message validates against npm's `@foxglove/schemas`, the file spans its data
/// (diagnostics carry the wall clock in a field, not as their log time), and every `frame_id`
/// resolves through `/tf`, which also carries the re-mounted radar.
#[test]
fn foxglove_channels_validate_against_npm_schemas_and_resolve_through_tf() {
    let dir = tempfile::tempdir().unwrap();
    let w = write_every_channel(dir.path());
    let path = &w.summary.files[0].path;
    let python = test_python().expect("the test Python (make setup) is required");
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/check_foxglove.py");
    let out = Command::new(python)
        .arg(&script)
        .arg(foxglove_schema_dir())
        .arg(path)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "Foxglove check failed: {stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let file = &report["files"][0];
    assert_eq!(file["roots"], serde_json::json!(["map"]));
    assert_eq!(file["counts"]["/tf"], 2, "{file}");
    assert_eq!(file["counts"]["/map"], 1, "{file}");
    for frame in ["setup", "camera/0", "radar/1"] {
        assert!(
            file["frames"]
                .as_array()
                .unwrap()
                .iter()
                .any(|f| f == frame),
            "{file}"
        );
    }
    // the re-mount is in the second /tf message
    let log = LogReader::open(path).unwrap();
    let tfs: Vec<serde_json::Value> = log
        .topic(topics::FOXGLOVE_TF)
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .collect();
    let radar_yaw = |tf: &serde_json::Value| {
        let t = tf["transforms"]
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["child_frame_id"] == "radar/1")
            .unwrap();
        2.0 * t["rotation"]["z"]
            .as_f64()
            .unwrap()
            .atan2(t["rotation"]["w"].as_f64().unwrap())
    };
    assert!((radar_yaw(&tfs[0]) - 0.05).abs() < 1e-12);
    assert!((radar_yaw(&tfs[1]) - 0.07).abs() < 1e-12);
}
