//! FastestDet on ONNX Runtime against the upstream Python post-processing (fixture) and the
//! upstream rendering `result.jpg`; typed errors for a missing runtime and for a model whose
//! output does not fit the decoder.

use std::path::PathBuf;

use trajx_core::support::{fixture, shared_data};
use trajx_core::{SensorId, Timestamp};
use trajx_detect::source::{FolderTiming, FrameSource, ImageFolderSource, decode_image_file};
use trajx_detect::{
    DetectError, Detection, Detector, DetectorConfig, NmsMode, OutputFormat, SourceError,
};

fn data(rel: &str) -> PathBuf {
    shared_data(&format!("detector/FastestDet/{rel}")).expect("FastestDet shared data is required")
}

/// The upstream demo's settings: threshold 0.65, class-agnostic NMS 0.45, every class.
fn upstream_config() -> DetectorConfig {
    let mut c = DetectorConfig::fastestdet(&data("FastestDet.onnx"), &data("coco.names"));
    c.keep_classes = None;
    c.nms_mode = NmsMode::ClassAgnostic;
    c.intra_op_threads = 1;
    c
}

fn run_sample() -> (Detector, Vec<Detection>) {
    let mut det = Detector::new(upstream_config()).expect("detector builds");
    let img = decode_image_file(&data("3.jpg")).expect("3.jpg decodes");
    let found = det.detect_image(&img).expect("detection runs");
    (det, found)
}

#[test]
fn fastestdet_output_shape_and_a_confident_box() {
    let (det, found) = run_sample();
    assert_eq!(det.input_size_px(), [352, 352]);
    assert_eq!(det.output_shapes(), vec![vec![1, 85, 22, 22]]);
    assert!(
        found.iter().any(|d| d.score > 0.65),
        "no box above 0.65: {found:?}"
    );
}

#[test]
fn fastestdet_boxes_match_upstream_python_postprocessing() {
    let (det, found) = run_sample();
    let path = fixture("detect/fastestdet_3jpg_reference.json");
    let text = std::fs::read_to_string(&path).expect("reference fixture is present");
    let reference: serde_json::Value = serde_json::from_str(&text).expect("fixture is JSON");
    let boxes = reference["boxes"].as_array().expect("boxes array");
    assert_eq!(
        reference["output_shape"],
        serde_json::json!([1, 85, 22, 22]),
        "fixture made with the same model"
    );
    assert_eq!(found.len(), boxes.len(), "ours: {found:?}");
    let (mut worst_score, mut worst_px) = (0.0f64, 0.0f64);
    for r in boxes {
        let class_id = r["class_id"].as_u64().expect("class id") as usize;
        let score = r["score"].as_f64().expect("score");
        let f: Vec<f64> = r["box_f"]
            .as_array()
            .expect("box_f")
            .iter()
            .map(|v| v.as_f64().expect("number"))
            .collect();
        // Upstream does not clip; we clip to the 500x335 image.
        let want = [
            f[0].clamp(0.0, 500.0),
            f[1].clamp(0.0, 335.0),
            f[2].clamp(0.0, 500.0),
            f[3].clamp(0.0, 335.0),
        ];
        let best = found
            .iter()
            .filter(|d| d.class_id == class_id)
            .min_by(|a, b| (a.score - score).abs().total_cmp(&(b.score - score).abs()))
            .expect("a box of the reference class");
        assert_eq!(
            det.class_names()[class_id],
            r["class"].as_str().expect("name")
        );
        assert!(
            (best.score - score).abs() < 5e-3,
            "score {} vs reference {score}",
            best.score
        );
        let got = [
            best.bbox.x_min_px,
            best.bbox.y_min_px,
            best.bbox.x_max_px,
            best.bbox.y_max_px,
        ];
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1.5, "box {got:?} vs reference {want:?}");
            worst_px = worst_px.max((g - w).abs());
        }
        worst_score = worst_score.max((best.score - score).abs());
    }
    println!("max |score diff| {worst_score:.5}, max |edge diff| {worst_px:.3} px");
}

/// The boxes' edges lie on the cyan (BGR 255,255,0) rectangles of upstream's `result.jpg`.
#[test]
fn boxes_are_the_rectangles_of_upstream_result_jpg() {
    let (_, found) = run_sample();
    let rendering = decode_image_file(&data("result.jpg")).expect("result.jpg decodes");
    let cyan = |x: i64, y: i64| {
        // The 2-pixel line may sit one pixel off the truncated corner; JPEG blurs colours.
        (-2..=2).any(|dy| {
            (-2..=2).any(|dx| {
                let (px, py) = (x + dx, y + dy);
                if px < 0 || py < 0 || px >= 500 || py >= 335 {
                    return false;
                }
                let p = rendering.get_pixel(px as u32, py as u32);
                p[0] < 120 && p[1] > 170 && p[2] > 170
            })
        })
    };
    for d in &found {
        let (x0, y0) = (d.bbox.x_min_px as i64, d.bbox.y_min_px as i64);
        let (x1, y1) = (d.bbox.x_max_px as i64, d.bbox.y_max_px as i64);
        let mut on = 0;
        let mut total = 0;
        for x in x0..=x1 {
            for y in [y0, y1] {
                total += 1;
                on += i32::from(cyan(x, y));
            }
        }
        for y in y0..=y1 {
            for x in [x0, x1] {
                total += 1;
                on += i32::from(cyan(x, y));
            }
        }
        let frac = f64::from(on) / f64::from(total);
        assert!(
            frac > 0.9,
            "box {:?}: only {frac:.2} of its outline is cyan",
            d.bbox
        );
    }
    assert_eq!(found.len(), 4, "result.jpg shows four people");
}

/// The daemon moves detectors and sources into worker threads.
#[test]
fn detector_and_sources_are_send() {
    fn send<T: Send>() {}
    send::<Detector>();
    send::<ImageFolderSource>();
    send::<Box<dyn FrameSource>>();
}

#[test]
fn detect_stamps_the_frame_time_and_filters_vehicles() {
    let mut det = Detector::new(DetectorConfig::fastestdet(
        &data("FastestDet.onnx"),
        &data("coco.names"),
    ))
    .expect("detector builds");
    let img = decode_image_file(&data("3.jpg")).expect("decodes");
    let t = Timestamp::from_nanos(1_577_836_800_000_000_000);
    let frame = det.detect(&img, t, SensorId(3)).expect("runs");
    assert_eq!(frame.t, t);
    assert_eq!(frame.sensor, SensorId(3));
    let as_frame = trajx_detect::source::Frame {
        t,
        index: 0,
        image: img.clone().into(),
    };
    assert_eq!(
        det.detect_frame(&as_frame, SensorId(3)).expect("runs"),
        frame
    );
    // The sample shows people only: the default vehicle filter leaves nothing.
    assert!(frame.detections.is_empty(), "{:?}", frame.detections);
}

#[test]
fn region_of_interest_keeps_footpoints_inside() {
    let mut c = upstream_config();
    // Left half of the image: keeps the two leftmost people (footpoints x ~ 109 and 207).
    c.roi_px = Some(vec![[0.0, 0.0], [220.0, 0.0], [220.0, 335.0], [0.0, 335.0]]);
    let mut det = Detector::new(c).expect("builds");
    let img = decode_image_file(&data("3.jpg")).expect("decodes");
    let found = det.detect_image(&img).expect("runs");
    assert_eq!(found.len(), 2, "{found:?}");
    assert!(found.iter().all(|d| d.bbox.bottom_centre_px()[0] < 220.0));
}

#[test]
fn missing_runtime_names_the_fix() {
    let mut c = upstream_config();
    c.ort_dylib_path = Some(PathBuf::from("/nonexistent/libonnxruntime.so"));
    let e = Detector::new(c).expect_err("must fail");
    assert!(matches!(e, DetectError::RuntimeMissing { .. }), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("make setup") && msg.contains("ORT_DYLIB_PATH"),
        "{msg}"
    );
}

#[test]
fn output_that_does_not_fit_the_decoder_is_a_typed_error() {
    for format in [
        OutputFormat::Yolov8,
        OutputFormat::Yolov5,
        OutputFormat::Darknet,
    ] {
        let mut c = upstream_config();
        c.format = format;
        let e = Detector::new(c).expect_err("FastestDet output is not a YOLO layout");
        match e {
            DetectError::OutputShape {
                shapes, format: f, ..
            } => {
                assert_eq!(f, format);
                assert_eq!(shapes, vec![vec![1, 85, 22, 22]]);
            }
            other => panic!("{format:?}: {other}"),
        }
    }
    // Right decoder, wrong class list (79 names for an 80-class model).
    let names = tempfile::NamedTempFile::new().expect("temp file");
    let text = std::fs::read_to_string(data("coco.names")).expect("names");
    let fewer: Vec<&str> = text.lines().take(79).collect();
    std::fs::write(names.path(), fewer.join("\n")).expect("write");
    let mut c = upstream_config();
    c.class_names_path = Some(names.path().to_path_buf());
    let e = Detector::new(c).expect_err("79 classes do not fit [1, 85, 22, 22]");
    assert!(matches!(e, DetectError::OutputShape { .. }), "{e}");
}

#[test]
fn missing_model_and_names_are_typed_errors() {
    let mut c = upstream_config();
    c.model_path = PathBuf::from("/nonexistent/model.onnx");
    assert!(matches!(
        Detector::new(c),
        Err(DetectError::ModelLoad { .. })
    ));
    let mut c = upstream_config();
    c.class_names_path = Some(PathBuf::from("/nonexistent/names"));
    assert!(matches!(
        Detector::new(c),
        Err(DetectError::ClassNames { .. })
    ));
    // Not an ONNX file.
    let mut c = upstream_config();
    c.model_path = data("coco.names");
    assert!(matches!(
        Detector::new(c),
        Err(DetectError::ModelLoad { .. })
    ));
}

#[test]
fn undecodable_images_are_typed_errors() {
    let dir = tempfile::tempdir().expect("temp dir");
    let garbage = dir.path().join("garbage.jpg");
    std::fs::write(&garbage, b"this is not a JPEG").expect("write");
    let e = decode_image_file(&garbage).expect_err("garbage must not decode");
    assert!(matches!(e, SourceError::ImageDecode { .. }), "{e}");
    assert!(e.to_string().contains("garbage.jpg"), "{e}");
    // A real JPEG cut after its headers.
    let bytes = std::fs::read(data("3.jpg")).expect("read");
    let cut = dir.path().join("cut.jpg");
    std::fs::write(&cut, &bytes[..600]).expect("write");
    assert!(matches!(
        decode_image_file(&cut),
        Err(SourceError::ImageDecode { .. })
    ));
    // In a folder source the bad frame is an error and the next frame still comes.
    std::fs::copy(data("3.jpg"), dir.path().join("b_good.jpg")).expect("copy");
    let timing = FolderTiming::Rate {
        start: Timestamp::from_secs_f64(10.0),
        rate_hz: 4.0,
    };
    let mut src = ImageFolderSource::open(dir.path(), &timing).expect("opens");
    assert_eq!(src.len(), 3);
    let first = src.next_frame().expect("b_good decodes").expect("a frame");
    assert_eq!(first.t, Timestamp::from_secs_f64(10.0));
    assert!(src.next_frame().is_err(), "cut.jpg");
    assert!(src.next_frame().is_err(), "garbage.jpg");
    assert!(src.next_frame().expect("end").is_none());
}

#[test]
fn folder_sidecar_timestamps() {
    let dir = tempfile::tempdir().expect("temp dir");
    for n in ["a.jpg", "b.jpg"] {
        std::fs::copy(data("3.jpg"), dir.path().join(n)).expect("copy");
    }
    let csv = dir.path().join("times.csv");
    std::fs::write(&csv, "file,t_ns\nb.jpg,1000\na.jpg,2500\n").expect("write");
    let timing = FolderTiming::Sidecar { path: csv.clone() };
    let mut src = ImageFolderSource::open(dir.path(), &timing).expect("opens");
    let f0 = src.next_frame().expect("ok").expect("frame");
    let f1 = src.next_frame().expect("ok").expect("frame");
    assert_eq!((f0.t.as_nanos(), f0.index), (1000, 0));
    assert_eq!((f1.t.as_nanos(), f1.index), (2500, 1));
    assert_eq!(f0.image.dimensions(), (500, 335));
    assert!(src.next_frame().expect("end").is_none());
    // Seconds, and the errors of a bad sidecar.
    std::fs::write(&csv, "file,t_secs\na.jpg,1.5\n").expect("write");
    let mut src = ImageFolderSource::open(dir.path(), &timing).expect("opens");
    assert_eq!(
        src.next_frame().expect("ok").expect("frame").t.as_nanos(),
        1_500_000_000
    );
    for (text, line) in [
        ("file,t_ns\na.jpg,2\nb.jpg,1\n", 3),
        ("file,t_ns\nmissing.jpg,2\n", 2),
        ("name,time\n", 1),
        ("file,t_ns\na.jpg,soon\n", 2),
    ] {
        std::fs::write(&csv, text).expect("write");
        match ImageFolderSource::open(dir.path(), &timing) {
            Err(SourceError::Timestamps { line: l, .. }) => assert_eq!(l, line, "{text:?}"),
            other => panic!("{text:?}: {other:?}"),
        }
    }
}

#[cfg(not(feature = "cuda"))]
#[test]
fn provider_not_compiled_in_is_a_typed_error() {
    let mut c = upstream_config();
    c.execution_providers = vec![trajx_detect::ExecutionProvider::Cuda { device_id: 0 }];
    match Detector::new(c) {
        Err(DetectError::ProviderNotCompiled { feature, .. }) => assert_eq!(feature, "cuda"),
        other => panic!("{other:?}"),
    }
}
