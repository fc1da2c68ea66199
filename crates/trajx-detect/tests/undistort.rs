//! Undistortion before detection: FastestDet's sample is put through a strong barrel
//! distortion (the recorded frame of a wide-angle camera), then undistorted with
//! `trajx-geometry`'s remap table by the source wrapper. The undistorted frame must give back
//! the boxes of the undistorted original much better than the distorted frame does. Video
//! frames (YUV 4:2:0) are undistorted plane by plane and must agree with undistorting their
//! RGB conversion.

use std::path::PathBuf;

use image::RgbImage;
use trajx_core::BBox;
use trajx_core::support::shared_data;
use trajx_detect::source::{
    FolderTiming, Frame, FrameImage, FrameSource, ImageFolderSource, decode_image_file,
};
use trajx_detect::undistort::{RemapTable, Undistorting, undistort_image, undistort_yuv420};
use trajx_detect::yuv::Yuv420Image;
use trajx_detect::{Detector, DetectorConfig, NmsMode};
use trajx_geometry::{CameraModel, Distortion, Intrinsics, UndistortConfig};

fn data(rel: &str) -> PathBuf {
    shared_data(&format!("detector/FastestDet/{rel}")).expect("FastestDet shared data is required")
}

fn camera() -> CameraModel {
    CameraModel::new(
        500,
        335,
        Intrinsics {
            fx_px: 420.0,
            fy_px: 420.0,
            cx_px: 250.0,
            cy_px: 167.5,
        },
        Distortion::from_opencv([-0.3, 0.08, 0.0, 0.0, 0.0]),
    )
    .expect("valid camera")
}

/// What this camera would have recorded of the ideal image `ideal`.
fn distort(ideal: &RgbImage, cam: &CameraModel) -> RgbImage {
    let cfg = UndistortConfig::default();
    let table = RemapTable::from_fn(500, 335, 500, 335, |p| cam.undistort_pixel(p, &cfg).ok());
    undistort_image(&table, ideal).expect("sizes match")
}

fn mean_abs_diff(a: &RgbImage, b: &RgbImage, margin: u32) -> f64 {
    let (mut sum, mut n) = (0.0, 0.0);
    for y in margin..a.height() - margin {
        for x in margin..a.width() - margin {
            for c in 0..3 {
                sum += (f64::from(a.get_pixel(x, y)[c]) - f64::from(b.get_pixel(x, y)[c])).abs();
                n += 1.0;
            }
        }
    }
    sum / n
}

/// FastestDet on every class, one thread.
fn detector() -> Detector {
    let mut c = DetectorConfig::fastestdet(&data("FastestDet.onnx"), &data("coco.names"));
    c.keep_classes = None;
    c.nms_mode = NmsMode::ClassAgnostic;
    c.intra_op_threads = 1;
    Detector::new(c).expect("detector builds")
}

fn boxes(det: &mut Detector, img: &RgbImage) -> Vec<BBox> {
    det.detect_image(img)
        .expect("detects")
        .into_iter()
        .map(|d| d.bbox)
        .collect()
}

/// Mean over `reference` of the best IoU with any of `found`.
fn mean_best_iou(found: &[BBox], reference: &[BBox]) -> f64 {
    reference
        .iter()
        .map(|r| found.iter().map(|f| f.iou(r)).fold(0.0, f64::max))
        .sum::<f64>()
        / reference.len() as f64
}

#[test]
fn undistorting_source_restores_the_detections() {
    let cam = camera();
    let ideal = decode_image_file(&data("3.jpg")).expect("decodes");
    let recorded = distort(&ideal, &cam);
    // The recorded frame goes through a real folder source wrapped for the camera.
    let dir = tempfile::tempdir().expect("temp dir");
    recorded
        .save(dir.path().join("frame.png"))
        .expect("write PNG");
    let timing = FolderTiming::Rate {
        start: trajx_core::Timestamp::EPOCH,
        rate_hz: 1.0,
    };
    let mut src = Undistorting::for_camera(
        ImageFolderSource::open(dir.path(), &timing).expect("opens"),
        &cam,
    );
    assert!(src.is_active());
    let restored = src
        .next_frame()
        .expect("ok")
        .expect("frame")
        .image
        .to_rgb()
        .into_owned();
    assert!(src.next_frame().expect("end").is_none());

    let before = mean_abs_diff(&recorded, &ideal, 40);
    let after = mean_abs_diff(&restored, &ideal, 40);
    println!(
        "mean abs difference to the ideal image: recorded {before:.2}, undistorted {after:.2}"
    );
    assert!(
        after < before / 3.0,
        "recorded {before}, undistorted {after}"
    );

    let mut det = detector();
    let reference = boxes(&mut det, &ideal);
    assert_eq!(reference.len(), 4);
    let on_recorded = mean_best_iou(&boxes(&mut det, &recorded), &reference);
    let on_restored = mean_best_iou(&boxes(&mut det, &restored), &reference);
    println!(
        "mean best IoU with the ideal image's boxes: recorded {on_recorded:.3}, undistorted {on_restored:.3}"
    );
    assert!(on_restored > 0.85, "undistorted frame: {on_restored}");
    assert!(
        on_restored > on_recorded + 0.05,
        "{on_restored} vs {on_recorded}"
    );
}

/// A source of one YUV 4:2:0 frame, as the video source gives them.
struct OneYuvFrame(Option<Yuv420Image>);

impl FrameSource for OneYuvFrame {
    fn next_frame(&mut self) -> Result<Option<Frame>, trajx_detect::SourceError> {
        Ok(self.0.take().map(|image| Frame {
            t: trajx_core::Timestamp::EPOCH,
            index: 0,
            image: image.into(),
        }))
    }

    fn describe(&self) -> String {
        "one YUV 4:2:0 frame".into()
    }
}

#[test]
fn yuv_frames_are_undistorted_plane_by_plane() {
    let cam = camera();
    let ideal = decode_image_file(&data("3.jpg")).expect("decodes");
    // 500x335: the chroma planes are 250x168, the last chroma row covering one luma row.
    let recorded = Yuv420Image::from_rgb(&distort(&ideal, &cam));
    let mut src = Undistorting::for_camera(OneYuvFrame(Some(recorded.clone())), &cam);
    let frame = src.next_frame().expect("ok").expect("frame");
    let FrameImage::Yuv420(restored) = &frame.image else {
        panic!("the frame stays YUV 4:2:0");
    };
    assert_eq!((restored.width(), restored.height()), (500, 335));

    // Against undistorting the RGB conversion of the same frame: bilinear on the planes, then
    // converted, against converted, then bilinear; chroma interpolated at half resolution.
    let via_rgb = undistort_image(&cam.undistort_remap(), &recorded.to_rgb()).expect("sizes");
    let planes = restored.to_rgb();
    let diff = mean_abs_diff(&planes, &via_rgb, 40);
    let ideal_diff = mean_abs_diff(&planes, &ideal, 40);
    println!(
        "plane by plane against via RGB: mean abs difference {diff:.2} levels; to the ideal \
         image {ideal_diff:.2} (via RGB {:.2})",
        mean_abs_diff(&via_rgb, &ideal, 40)
    );
    assert!(diff < 2.0, "{diff}");
    assert!(ideal_diff < mean_abs_diff(&recorded.to_rgb(), &ideal, 40) / 2.0);

    // The detector takes the undistorted planes directly and finds the ideal image's boxes.
    let mut det = detector();
    let reference = boxes(&mut det, &ideal);
    let found: Vec<BBox> = det
        .detect_yuv420_image(restored)
        .expect("detects")
        .into_iter()
        .map(|d| d.bbox)
        .collect();
    let iou = mean_best_iou(&found, &reference);
    println!("mean best IoU with the ideal image's boxes: {iou:.3}");
    assert!(iou > 0.85, "{iou}");
}

#[test]
fn yuv_plane_of_the_wrong_size_is_a_typed_error() {
    let cam = camera();
    let (luma, chroma) = (
        cam.undistort_remap(),
        cam.undistort_remap_subsampled([2, 2]),
    );
    let small = Yuv420Image::from_rgb(&RgbImage::new(64, 48));
    let e = undistort_yuv420(&luma, &chroma, &small).expect_err("size mismatch");
    assert!(
        matches!(&e, trajx_detect::SourceError::Undistort { detail } if detail.contains("Y plane")),
        "{e}"
    );
    // Tables that do not belong together (the luma table for the chroma planes).
    let frame = Yuv420Image::from_rgb(&RgbImage::new(500, 335));
    let e = undistort_yuv420(&luma, &luma, &frame).expect_err("wrong chroma table");
    assert!(
        matches!(e, trajx_detect::SourceError::Undistort { .. }),
        "{e}"
    );
}

#[test]
fn camera_without_distortion_passes_frames_through() {
    let mut cam = camera();
    cam.distortion = Distortion::from_opencv([0.0; 5]);
    let timing = FolderTiming::Rate {
        start: trajx_core::Timestamp::EPOCH,
        rate_hz: 1.0,
    };
    let dir = data("");
    let inner = ImageFolderSource::open(&dir, &timing).expect("opens");
    let mut src = Undistorting::for_camera(inner, &cam);
    assert!(!src.is_active());
    let f = src.next_frame().expect("ok").expect("frame");
    assert_eq!(
        f.image,
        decode_image_file(&data("3.jpg")).expect("decodes").into()
    );
}

#[test]
fn wrong_frame_size_is_a_typed_error() {
    let table = camera().undistort_remap();
    let e = undistort_image(&table, &RgbImage::new(64, 48)).expect_err("size mismatch");
    assert!(
        matches!(e, trajx_detect::SourceError::Undistort { .. }),
        "{e}"
    );
}
