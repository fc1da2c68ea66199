//! The real OTVision roadside clip (GPL-3.0, read in place) end to end: MP4 / H.264 decoding
//! checked against OpenCV's FFmpeg decoding, then FastestDet on every frame compared with the
//! clip's YOLOv8m detections. Broken video files are typed errors.
#![cfg(feature = "video")]

use std::path::PathBuf;
use std::process::Command;

use trajx_core::support::{shared_data, test_python};
use trajx_core::{BBox, ObjectClass, SensorId, Timestamp};
use trajx_detect::source::FrameSource;
use trajx_detect::video::VideoFileSource;
use trajx_detect::{Detector, DetectorConfig, SourceError};

const CLIP: &str = "mot/otvision-cars-cyclist/Testvideo_Cars-Cyclist_FR20_2020-01-01_00-00-00.mp4";
/// The clip's recorded start (its file name, and `recorded_start_date` of its otdet file).
const START_SECS: f64 = 1_577_836_800.0;

fn clip() -> PathBuf {
    shared_data(CLIP).expect("the OTVision clip is required")
}

fn all_frames() -> Vec<trajx_detect::source::Frame> {
    let mut src =
        VideoFileSource::open(&clip(), Timestamp::from_secs_f64(START_SECS)).expect("clip opens");
    assert_eq!(src.frame_count(), 60);
    // 60 frames over 3 s in the container (the clip's name says FR20 too)
    assert!(
        (src.frame_rate_hz() - 20.0).abs() < 1e-9,
        "{}",
        src.frame_rate_hz()
    );
    let mut frames = Vec::new();
    while let Some(f) = src.next_frame().expect("every frame decodes") {
        frames.push(f);
    }
    frames
}

#[test]
fn clip_decodes_all_60_frames_like_ffmpeg() {
    let frames = all_frames();
    assert_eq!(frames.len(), 60);
    for (i, f) in frames.iter().enumerate() {
        assert_eq!(f.index, i as u64);
        assert_eq!(f.image.dimensions(), (800, 600));
        // 20 fps from the recorded start.
        let want = Timestamp::from_secs_f64(START_SECS).add_nanos(i as i64 * 50_000_000);
        assert_eq!(f.t, want, "frame {i}");
    }
    // Independent decode: OpenCV's FFmpeg backend, per-frame mean colour in display order.
    let py = test_python().expect("test Python is required");
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scripts/video_frame_stats.py");
    let out = Command::new(py)
        .arg(&script)
        .arg(clip())
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let reference: Vec<Vec<Vec<[f64; 3]>>> = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(reference.len(), 60, "OpenCV decodes 60 frames too");
    // Our frames as the same 20x20-block colour thumbnails.
    let thumbs: Vec<Vec<f64>> = frames
        .iter()
        .map(|f| {
            let mut t = vec![0.0; 30 * 40 * 3];
            for (x, y, p) in f.image.to_rgb().enumerate_pixels() {
                let cell = ((y / 20) * 40 + x / 20) as usize * 3;
                for c in 0..3 {
                    t[cell + c] += f64::from(p[c]) / 400.0;
                }
            }
            t
        })
        .collect();
    let flat: Vec<Vec<f64>> = reference
        .iter()
        .map(|r| r.iter().flatten().flatten().copied().collect())
        .collect();
    let mad = |a: &[f64], b: &[f64]| {
        a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f64>() / a.len() as f64
    };
    // Pearson correlation of two thumbnails (insensitive to the constant colour offset the two
    // YUV-to-RGB conversions leave).
    let corr = |a: &[f64], b: &[f64]| {
        let n = a.len() as f64;
        let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
        let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
        for (x, y) in a.iter().zip(b) {
            sab += (x - ma) * (y - mb);
            saa += (x - ma) * (x - ma);
            sbb += (y - mb) * (y - mb);
        }
        sab / (saa * sbb).sqrt()
    };
    let mut worst = 0.0f64;
    for (i, t) in thumbs.iter().enumerate() {
        worst = worst.max(mad(t, &flat[i]));
        // Most like OpenCV's frame of the same index: display order is right. A frame may tie
        // with a neighbour only where OpenCV's two frames are themselves the same picture.
        let best = (0..flat.len())
            .max_by(|&a, &b| corr(t, &flat[a]).total_cmp(&corr(t, &flat[b])))
            .expect("frames");
        assert!(
            best == i || mad(&flat[best], &flat[i]) < 0.05,
            "frame {i} looks like OpenCV's frame {best} (which differs from {i} by {:.3})",
            mad(&flat[best], &flat[i])
        );
    }
    println!(
        "max per-frame mean abs thumbnail difference vs OpenCV/FFmpeg: {worst:.4} grey levels"
    );
    assert!(
        worst < 1.5,
        "decoded colours drift from FFmpeg's by {worst}"
    );
}

/// YOLOv8m vehicle boxes per frame. In this otdet file `x, y` is the box's top-left corner
/// (drawn over frame 1, that reading fits the cars; the centre reading is off by half a box).
fn yolov8m_vehicles() -> Vec<Vec<BBox>> {
    let path = shared_data("mot/otvision-cars-cyclist/yolov8m.detections.json")
        .expect("YOLOv8m detections are required");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("read")).expect("JSON");
    let data = v["data"].as_object().expect("data");
    (1..=60)
        .map(|k| {
            data[&k.to_string()]["detections"]
                .as_array()
                .expect("detections")
                .iter()
                .filter(|d| {
                    ObjectClass::from_name(d["class"].as_str().expect("class"))
                        != ObjectClass::Unknown
                })
                .map(|d| {
                    let f = |k: &str| d[k].as_f64().expect("number");
                    BBox::new(f("x"), f("y"), f("x") + f("w"), f("y") + f("h")).expect("box")
                })
                .collect()
        })
        .collect()
}

/// Greedy one-to-one matching by IoU above `min_iou`: the IoUs of the matches.
fn match_ious(ours: &[BBox], theirs: &[BBox], min_iou: f64) -> Vec<f64> {
    match_pairs(ours, theirs, min_iou)
        .into_iter()
        .map(|(_, _, iou)| iou)
        .collect()
}

#[test]
fn fastestdet_on_the_clip_follows_yolov8m() {
    let dir = shared_data("detector/FastestDet").expect("FastestDet shared data is required");
    let mut config =
        DetectorConfig::fastestdet(&dir.join("FastestDet.onnx"), &dir.join("coco.names"));
    config.intra_op_threads = 1;
    let mut det = Detector::new(config).expect("detector builds");
    let reference = yolov8m_vehicles();
    let frames = all_frames();
    assert_eq!(frames.len(), 60);
    let (mut with_vehicles, mut matched, mut ref_total, mut ours_total) = (0, 0, 0, 0);
    let mut iou_sum = 0.0;
    let mut counts = Vec::new();
    for (f, theirs) in frames.iter().zip(&reference) {
        let found = det.detect_frame(f, SensorId(1)).expect("detects");
        assert_eq!(found.t, f.t);
        let ours: Vec<BBox> = found.detections.iter().map(|d| d.bbox).collect();
        assert!(
            found
                .detections
                .iter()
                .all(|d| d.class != ObjectClass::Unknown && d.score > 0.65)
        );
        with_vehicles += usize::from(!ours.is_empty());
        let ious = match_ious(&ours, theirs, 0.5);
        matched += ious.len();
        iou_sum += ious.iter().sum::<f64>();
        ref_total += theirs.len();
        ours_total += ours.len();
        counts.push((ours.len(), theirs.len()));
    }
    let recall = matched as f64 / ref_total as f64;
    let precision = matched as f64 / ours_total.max(1) as f64;
    let mean_iou = iou_sum / matched.max(1) as f64;
    println!(
        "frames with vehicles {with_vehicles}/60; YOLOv8m vehicle boxes {ref_total}, ours \
         {ours_total}, matched at IoU>=0.5 {matched}: recall {recall:.3}, precision \
         {precision:.3}, mean IoU {mean_iou:.3}"
    );
    println!("per-frame counts (ours, yolov8m): {counts:?}");
    assert!(
        with_vehicles >= 55,
        "vehicles on only {with_vehicles} of 60 frames"
    );
    assert!(recall >= 0.9, "recall {recall}");
    assert!(precision >= 0.75, "precision {precision}");
    assert!(mean_iou >= 0.7, "mean IoU {mean_iou}");
}

#[test]
fn truncated_and_corrupt_videos_are_typed_errors() {
    let bytes = std::fs::read(clip()).expect("read clip");
    let dir = tempfile::tempdir().expect("temp dir");
    // Cut short at several points: the index (moov) sits at the end of this file, so a cut file
    // has none; never a panic, never 60 frames.
    for frac in [0.0, 0.1, 0.5, 0.9, 0.999] {
        let n = (bytes.len() as f64 * frac) as usize;
        let path = dir.path().join(format!("cut{n}.mp4"));
        std::fs::write(&path, &bytes[..n]).expect("write");
        match VideoFileSource::open(&path, Timestamp::EPOCH) {
            Err(SourceError::VideoContainer { path: p, .. }) => assert_eq!(p, path),
            Err(other) => panic!("cut at {frac}: unexpected {other}"),
            Ok(mut src) => {
                let mut good = 0;
                let mut errors = 0;
                for _ in 0..200 {
                    match src.next_frame() {
                        Ok(Some(_)) => good += 1,
                        Ok(None) => break,
                        Err(e) => {
                            assert!(matches!(e, SourceError::VideoFrame { .. }), "{e}");
                            errors += 1;
                        }
                    }
                }
                assert!(
                    good < 60 && errors > 0,
                    "cut at {frac}: {good} frames, {errors} errors"
                );
            }
        }
    }
    // Media data cut out of the middle with the index intact: the samples past the cut point
    // at the wrong bytes or past the end of the file.
    let moov = bytes
        .windows(4)
        .position(|w| w == b"moov")
        .expect("moov box")
        - 4;
    let mut holed = bytes[..moov / 2].to_vec();
    holed.extend_from_slice(&bytes[moov..]);
    let path = dir.path().join("holed.mp4");
    std::fs::write(&path, &holed).expect("write");
    let mut errors = Vec::new();
    let mut good = 0;
    match VideoFileSource::open(&path, Timestamp::EPOCH) {
        Err(e) => errors.push(e),
        Ok(mut src) => {
            for _ in 0..200 {
                match src.next_frame() {
                    Ok(Some(_)) => good += 1,
                    Ok(None) => break,
                    Err(e) => errors.push(e),
                }
            }
        }
    }
    assert!(
        !errors.is_empty() && good < 60,
        "{good} frames from a holed file"
    );
    for e in &errors {
        assert!(
            matches!(
                e,
                SourceError::VideoFrame { .. } | SourceError::VideoContainer { .. }
            ),
            "{e}"
        );
    }
    // Not a video at all.
    let path = dir.path().join("text.mp4");
    std::fs::write(&path, b"hello").expect("write");
    assert!(matches!(
        VideoFileSource::open(&path, Timestamp::EPOCH),
        Err(SourceError::VideoContainer { .. })
    ));
}

#[test]
fn container_creation_time_when_set() {
    // the clip's mvhd creation time is 0 (unset); a copy with it set to 2020-01-01 00:00:00 UTC
    let src = VideoFileSource::open(&clip(), Timestamp::EPOCH).expect("clip opens");
    assert_eq!(src.creation_time(), None);
    let mut bytes = std::fs::read(clip()).expect("clip");
    let at = bytes
        .windows(4)
        .position(|w| w == b"mvhd")
        .expect("an mvhd box");
    assert_eq!(bytes[at + 4], 0, "version 0: 32-bit times");
    // seconds since 1904-01-01
    let secs: u32 = 1_577_836_800 + 2_082_844_800;
    bytes[at + 8..at + 12].copy_from_slice(&secs.to_be_bytes());
    let dir = tempfile::tempdir().expect("temp dir");
    let copy = dir.path().join("clip.mp4");
    std::fs::write(&copy, bytes).expect("write copy");
    let src = VideoFileSource::open(&copy, Timestamp::EPOCH).expect("copy opens");
    assert_eq!(
        src.creation_time().map(Timestamp::as_nanos),
        Some(1_577_836_800_000_000_000)
    );
}

/// Greedy one-to-one matching by IoU at or above `min_iou`: the matched index pairs.
fn match_pairs(ours: &[BBox], theirs: &[BBox], min_iou: f64) -> Vec<(usize, usize, f64)> {
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (i, a) in ours.iter().enumerate() {
        for (j, b) in theirs.iter().enumerate() {
            let iou = a.iou(b);
            if iou >= min_iou {
                pairs.push((iou, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
    let (mut used_a, mut used_b) = (vec![false; ours.len()], vec![false; theirs.len()]);
    let mut out = Vec::new();
    for (iou, i, j) in pairs {
        if !used_a[i] && !used_b[j] {
            used_a[i] = true;
            used_b[j] = true;
            out.push((i, j, iou));
        }
    }
    out
}

/// Bilinear resizing (`ResizeFilter::Bilinear`: OpenCV's `INTER_LINEAR`, what FastestDet trains
/// and evaluates with) against area averaging (the default, FastestDet's ONNX demo): on the
/// clip's decoded frames (YUV 4:2:0, every second) and the Laurier street frame at 1920x1080
/// (RGB, and as YUV), at the preset's threshold 0.65, both find the same vehicles (boxes matched one to one at IoU >= 0.5, their IoU and
/// scores), and both follow YOLOv8m's boxes of the clip equally well.
#[test]
fn bilinear_and_area_resizing_find_the_same_vehicles() {
    use image::imageops::{FilterType, resize};
    use trajx_detect::ResizeFilter;
    use trajx_detect::source::decode_image_file;
    use trajx_detect::yuv::Yuv420Image;
    let dir = shared_data("detector/FastestDet").expect("FastestDet shared data is required");
    let detector = |filter: ResizeFilter| {
        let mut config =
            DetectorConfig::fastestdet(&dir.join("FastestDet.onnx"), &dir.join("coco.names"));
        config.intra_op_threads = 1;
        config.input.filter = filter;
        Detector::new(config).expect("detector builds")
    };
    let (mut area, mut bilinear) = (
        detector(ResizeFilter::Area),
        detector(ResizeFilter::Bilinear),
    );
    let street = decode_image_file(
        &shared_data("imagery/laurier-frame-27.png").expect("the Laurier frame is required"),
    )
    .expect("frame decodes");
    let street = resize(&street, 1920, 1080, FilterType::Triangle);
    let street_yuv = Yuv420Image::from_rgb(&street);
    // (area, bilinear) boxes with scores, per frame; the clip's first.
    let mut found: Vec<[Vec<(BBox, f64)>; 2]> = Vec::new();
    let boxes = |d: &[trajx_detect::Detection]| -> Vec<(BBox, f64)> {
        d.iter().map(|d| (d.bbox, d.score)).collect()
    };
    // Every second frame of the clip (the test's time goes into the debug build's resizing).
    let frames: Vec<_> = all_frames().into_iter().step_by(2).collect();
    for f in &frames {
        let mut pair = [&mut area, &mut bilinear].map(|det| {
            let d = det.detect_frame(f, SensorId(1)).expect("detects");
            d.detections
                .iter()
                .map(|d| (d.bbox, d.score))
                .collect::<Vec<_>>()
        });
        found.push([std::mem::take(&mut pair[0]), std::mem::take(&mut pair[1])]);
    }
    found.push([
        boxes(&area.detect_image(&street).expect("detects")),
        boxes(&bilinear.detect_image(&street).expect("detects")),
    ]);
    found.push([
        boxes(&area.detect_yuv420_image(&street_yuv).expect("detects")),
        boxes(&bilinear.detect_yuv420_image(&street_yuv).expect("detects")),
    ]);
    let (mut n, mut matched, mut ious, mut score_diffs) = ([0usize; 2], 0, Vec::new(), Vec::new());
    for [a, b] in &found {
        n[0] += a.len();
        n[1] += b.len();
        let only = |v: &[(BBox, f64)]| v.iter().map(|x| x.0).collect::<Vec<_>>();
        for (i, j, iou) in match_pairs(&only(a), &only(b), 0.5) {
            matched += 1;
            ious.push(iou);
            score_diffs.push(b[j].1 - a[i].1);
        }
    }
    ious.sort_by(f64::total_cmp);
    let median_iou = ious[ious.len() / 2];
    let mean_abs_score = score_diffs.iter().map(|d| d.abs()).sum::<f64>() / matched as f64;
    let mean_score = score_diffs.iter().sum::<f64>() / matched as f64;
    println!(
        "{} frames: area {} boxes, bilinear {}, matched at IoU >= 0.5: {matched}; IoU median \
         {median_iou:.3}, 10 % {:.3}; score bilinear - area mean {mean_score:+.4}, mean |d| \
         {mean_abs_score:.4}",
        found.len(),
        n[0],
        n[1],
        ious[ious.len() / 10]
    );
    // Each against YOLOv8m on the clip.
    let reference = yolov8m_vehicles();
    let mut follow = [(0.0, 0.0); 2];
    for (k, name) in ["area", "bilinear"].into_iter().enumerate() {
        let (mut tp, mut ours, mut theirs_n) = (0, 0, 0);
        for (pair, theirs) in found.iter().zip(reference.iter().step_by(2)) {
            let b: Vec<BBox> = pair[k].iter().map(|x| x.0).collect();
            tp += match_pairs(&b, theirs, 0.5).len();
            ours += b.len();
            theirs_n += theirs.len();
        }
        follow[k] = (tp as f64 / theirs_n as f64, tp as f64 / ours as f64);
        println!(
            "{name}: vs YOLOv8m {tp} of {theirs_n} matched (recall {:.3}), precision {:.3}",
            follow[k].0, follow[k].1
        );
    }
    // Measured (issue 23): 65 of 71 / 67 boxes matched, IoU median 0.969, scores 0.011 apart;
    // against YOLOv8m recall 0.967 (area) and 0.917 (bilinear: 3 of its 60 boxes fewer,
    // scores near the threshold), precision 0.841 and 0.846. Equivalent within a few boxes:
    // neither filter is the more accurate here.
    assert!(
        matched * 100 >= 85 * n[0].max(n[1]),
        "{matched} of {n:?} boxes matched"
    );
    assert!(median_iou >= 0.9, "median IoU {median_iou}");
    assert!(mean_abs_score <= 0.03, "scores differ by {mean_abs_score}");
    assert!(
        (follow[0].0 - follow[1].0).abs() <= 0.07 && (follow[0].1 - follow[1].1).abs() <= 0.07,
        "recall, precision vs YOLOv8m: area {:?}, bilinear {:?}",
        follow[0],
        follow[1]
    );
}
