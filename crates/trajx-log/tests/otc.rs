//! OpenTrafficCam files on OTVision's and OTAnalytics' own test data (GPL-3.0, read in place
//! from `../shared/data`): every version this reads, bz2 and plain, written back bit for bit.

use std::path::PathBuf;

use trajx_core::support::shared_data;
use trajx_log::otc::{
    BoxOrigin, ModelInfo, OTDET_VERSION, OtcMetadata, Otdet, Ottrk, OutTrack, TrackerInfo,
    VideoInfo, read_json, write_json, write_ottrk,
};

const CLIP: &str = "Testvideo_Cars-Cyclist_FR20_2020-01-01_00-00-00";

fn data(rel: &str) -> PathBuf {
    shared_data(rel).expect("OpenTrafficCam test data in ../shared/data")
}

#[test]
fn otdet_1_0_plain_and_bz2_read_the_same() {
    let plain = data("mot/otvision-cars-cyclist/track/input.detections.json");
    let a = Otdet::read(&plain).unwrap();
    assert_eq!(a.metadata.otdet_version(), "1.0");
    assert_eq!(a.metadata.box_origin(), BoxOrigin::Centre);
    assert_eq!(a.frames.len(), 60);
    assert_eq!(a.frames[0].frame, 1);
    let v = a.metadata.video().unwrap();
    assert_eq!(
        (v.width_px, v.height_px, v.number_of_frames),
        (800, 600, 60)
    );
    assert_eq!(v.recorded_fps, 20.0);
    assert_eq!(a.metadata.class_names().len(), 80);
    // the file's own detections, every class (COCO person, bicycle, car, ...)
    let classes: std::collections::BTreeSet<&str> = a
        .frames
        .iter()
        .flat_map(|f| f.detections.iter().map(|d| d.class.as_str()))
        .collect();
    assert!(
        classes.contains("person") && classes.contains("car"),
        "{classes:?}"
    );

    let dir = tempfile::tempdir().unwrap();
    let bz = dir.path().join(format!("{CLIP}.otdet"));
    write_json(&bz, &read_json(&plain).unwrap()).unwrap();
    assert_eq!(
        &std::fs::read(&bz).unwrap()[..3],
        b"BZh",
        "an .otdet is bz2"
    );
    let b = Otdet::read(&bz).unwrap();
    assert_eq!(a, b);
}

#[test]
fn otdet_1_4_with_frame_times_roundtrips_bit_for_bit() {
    let path = data("mot/otvision-cars-cyclist/yolov8m.detections.json");
    let a = Otdet::read(&path).unwrap();
    assert_eq!(a.metadata.box_origin(), BoxOrigin::TopLeft);
    assert_eq!(a.frames[0].occurrence_secs, 1_577_836_800.0);
    assert_eq!(a.frames[59].occurrence_secs, 1_577_836_802.95);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("again.otdet");
    a.write(&out).unwrap();
    let b = Otdet::read(&out).unwrap();
    assert_eq!(a, b);
}

#[test]
fn otanalytics_ottrk_reads_as_tracks_and_as_detections() {
    let path = data(&format!("clients/otanalytics/{CLIP}.ottrk"));
    let t = Ottrk::read(&path).unwrap();
    assert_eq!(t.detections.len(), 309);
    assert_eq!(t.tracks().len(), 7);
    let p = t.metadata.tracker().unwrap();
    assert_eq!(p["name"], "IOU");
    assert_eq!(p["t_min"], 5);
    // as detections: grouped per frame, track ids dropped, the tracking metadata too
    let d = Otdet::read(&path).unwrap();
    assert_eq!(d.frames.len(), 60);
    assert_eq!(
        d.frames.iter().map(|f| f.detections.len()).sum::<usize>(),
        309
    );
    assert!(d.metadata.tracker().is_none());
    assert_eq!(d.metadata.otdet_version(), "1.2");
}

#[test]
fn written_ottrk_carries_otvision_fields() {
    let video = VideoInfo {
        filename: CLIP.into(),
        filetype: ".mp4".into(),
        width_px: 800,
        height_px: 600,
        recorded_fps: 20.0,
        number_of_frames: 60,
        recorded_start: trajx_core::Timestamp::from_secs_f64(1_577_836_800.0),
    };
    let model = ModelInfo {
        name: "FastestDet".into(),
        weights: "FastestDet.onnx".into(),
        iou_threshold: 0.45,
        image_size_px: 352,
        confidence_threshold: 0.65,
        classes: vec!["person".into(), "bicycle".into(), "car".into()],
    };
    let md = OtcMetadata::new_otdet(&video, &model);
    assert_eq!(md.otdet_version(), OTDET_VERSION);
    let mut params = serde_json::Map::new();
    params.insert("t_min".into(), 5.into());
    let md = md.with_tracking(
        &TrackerInfo {
            name: "IOU".into(),
            parameters: params,
        },
        "run",
    );
    let det = |x: f64| trajx_log::otc::OtcDetection {
        class: "bicycle".into(),
        confidence: 0.5,
        x_px: x,
        y_px: 1.0,
        w_px: 2.0,
        h_px: 3.0,
    };
    let tracks = [
        OutTrack {
            id: 2,
            detections: vec![
                (1, 1_577_836_800.0, det(1.0)),
                (2, 1_577_836_800.05, det(2.0)),
            ],
            finished: true,
        },
        OutTrack {
            id: 1,
            detections: vec![(2, 1_577_836_800.05, det(5.0))],
            finished: false,
        },
    ];
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join(format!("{CLIP}.ottrk"));
    write_ottrk(&out, &md, "in.otdet", &tracks).unwrap();
    let doc = read_json(&out).unwrap();
    let m = &doc["metadata"];
    assert_eq!(m["ottrk_version"], "1.1");
    assert_eq!(m["tracking"]["tracker"]["name"], "IOU");
    assert_eq!(m["tracking"]["first_tracked_video_start"], 1_577_836_800.0);
    assert_eq!(m["tracking"]["last_tracked_video_end"], 1_577_836_803.0);
    assert_eq!(m["video"]["recorded_start_date"], 1_577_836_800.0);
    assert_eq!(m["detection"]["model"]["classes"]["1"], "bicycle");
    let d = doc["data"]["detections"].as_array().unwrap();
    // sorted by frame, then track id
    let order: Vec<(u64, u64)> = d
        .iter()
        .map(|x| {
            (
                x["frame"].as_u64().unwrap(),
                x["track-id"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(order, [(1, 2), (2, 1), (2, 2)]);
    assert_eq!(d[0]["first"], true);
    assert_eq!(d[2]["finished"], true);
    assert_eq!(d[1]["finished"], false);
    assert_eq!(d[0]["input_file_path"], "in.otdet");
    assert_eq!(d[0]["interpolated-detection"], false);
    assert_eq!(d[0]["class"], "bicycle");
    let back = Ottrk::read(&out).unwrap();
    assert_eq!(back.detections.len(), 3);
    assert_eq!(back.tracks()[&2].len(), 2);
}

#[test]
fn errors_name_the_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.json");
    std::fs::write(
        &p,
        br#"{"metadata": {}, "data": {"1": {"detections": [{"class": "car", "x": 1}]}}}"#,
    )
    .unwrap();
    let e = Otdet::read(&p).unwrap_err().to_string();
    assert!(
        e.contains("bad.json") && e.contains("data.1.detections[0].confidence"),
        "{e}"
    );
    std::fs::write(&p, b"BZh9 not really").unwrap();
    let e = Otdet::read(&p).unwrap_err().to_string();
    assert!(e.contains("bad.json"), "{e}");
}
