//! Pre-processing against OpenCV's `cv2.resize` (run through the test Python, see
//! `scripts/resize_reference.py`): the model input, scaled back to 0-255, must be OpenCV's resized
//! image within one grey level per value, on FastestDet's `3.jpg` (500x335, enlarged vertically:
//! OpenCV's two-tap emulation of `INTER_AREA`) and on a real intersection frame at 1920x1080 and
//! 1000x700 (true area averaging, the fixed-point filter), and bilinear for `INTER_LINEAR` (on the
//! 1080p frame every value equal).

use std::path::Path;
use std::process::Command;

use image::RgbImage;
use image::imageops::{FilterType, resize};
use trajx_core::support::{shared_data, test_python};
use trajx_detect::preprocess::Preprocessor;
use trajx_detect::source::decode_image_file;
use trajx_detect::{InputSpec, ResizeFilter};

/// OpenCV's BGR result of resizing `img` to `size` (`mode`: "area" or "linear").
fn opencv_resize(img: &RgbImage, size: [u32; 2], mode: &str, dir: &Path) -> Vec<u8> {
    let png = dir.join("in.png");
    let bin = dir.join("out.bin");
    img.save(&png).expect("PNG written");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/resize_reference.py");
    let out = Command::new(test_python().expect("test Python is required"))
        .arg(script)
        .arg(&png)
        .arg(&bin)
        .arg(size[0].to_string())
        .arg(size[1].to_string())
        .arg(mode)
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "resize_reference.py failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    println!("{}", String::from_utf8_lossy(&out.stdout).trim());
    let bytes = std::fs::read(&bin).expect("OpenCV output");
    assert_eq!(bytes.len(), (size[0] * size[1] * 3) as usize);
    bytes
}

/// Largest difference and fraction of values that differ, ours (planar BGR /255) vs OpenCV's.
fn compare(img: &RgbImage, filter: ResizeFilter, size: [u32; 2]) -> (u8, f64) {
    let dir = tempfile::tempdir().expect("temp dir");
    let mode = match filter {
        ResizeFilter::Area => "area",
        ResizeFilter::Bilinear => "linear",
    };
    let reference = opencv_resize(img, size, mode, dir.path());
    let spec = InputSpec {
        filter,
        ..InputSpec::fastestdet()
    };
    let mut pre = Preprocessor::new(&spec, [size[0] as usize, size[1] as usize]);
    let mut ours = vec![0.0f32; pre.tensor_len()];
    pre.run(img, &mut ours);
    let plane = (size[0] * size[1]) as usize;
    let (mut worst, mut differ) = (0u8, 0usize);
    for (i, px) in reference.chunks_exact(3).enumerate() {
        for (c, &want) in px.iter().enumerate() {
            // FastestDet's input is BGR: plane c is OpenCV's channel c.
            let got = (ours[c * plane + i] * 255.0).round() as u8;
            let d = got.abs_diff(want);
            worst = worst.max(d);
            differ += usize::from(d > 0);
        }
    }
    let frac = differ as f64 / reference.len() as f64;
    println!(
        "{}x{} -> {}x{} {mode}: max diff {worst}, {differ} of {} values ({:.3} %) differ",
        img.width(),
        img.height(),
        size[0],
        size[1],
        reference.len(),
        frac * 100.0
    );
    (worst, frac)
}

fn street() -> RgbImage {
    decode_image_file(&shared_data("imagery/laurier-frame-27.png").expect("Laurier frame"))
        .expect("frame decodes")
}

#[test]
fn area_on_a_1080p_frame_matches_opencv() {
    let frame = resize(&street(), 1920, 1080, FilterType::Triangle);
    let (worst, frac) = compare(&frame, ResizeFilter::Area, [352, 352]);
    assert!(worst <= 1, "max difference {worst}");
    assert!(frac < 0.02, "{:.2} % differ", frac * 100.0);
}

#[test]
fn area_on_an_odd_size_matches_opencv() {
    // Row length 3000 bytes (not a multiple of 16), output width not a multiple of 8.
    let frame = resize(&street(), 1000, 700, FilterType::Triangle);
    for size in [[352, 352], [333, 187]] {
        let (worst, frac) = compare(&frame, ResizeFilter::Area, size);
        assert!(worst <= 1, "{size:?}: max difference {worst}");
        assert!(frac < 0.02, "{size:?}: {:.2} % differ", frac * 100.0);
    }
}

#[test]
fn fastestdet_sample_matches_opencv_within_one_level() {
    let sample = decode_image_file(
        &shared_data("detector/FastestDet/3.jpg").expect("FastestDet shared data"),
    )
    .expect("3.jpg decodes");
    // 335 -> 352 rows is an enlargement: OpenCV's two-tap emulation of INTER_AREA, in its
    // integer arithmetic (src/linear.rs; measured: every value equal with OpenCV 5.1, 0.05 %
    // off by one for INTER_LINEAR).
    let (worst, frac) = compare(&sample, ResizeFilter::Area, [352, 352]);
    assert!(worst <= 1, "max difference {worst}");
    assert!(frac < 0.002, "{:.2} % differ", frac * 100.0);
    let (worst, frac) = compare(&sample, ResizeFilter::Bilinear, [352, 352]);
    assert!(worst <= 1, "bilinear: max difference {worst}");
    assert!(frac < 0.002, "bilinear: {:.2} % differ", frac * 100.0);
}

#[test]
fn bilinear_on_a_1080p_frame_matches_opencv() {
    // OpenCV's integer order and its SIMD kernel's vertical rounding (src/linear.rs).
    let frame = resize(&street(), 1920, 1080, FilterType::Triangle);
    for size in [[352, 352], [333, 187]] {
        let (worst, frac) = compare(&frame, ResizeFilter::Bilinear, size);
        assert!(worst <= 1, "{size:?}: max difference {worst}");
        assert!(frac < 1e-4, "{size:?}: {:.3} % differ", frac * 100.0);
    }
}
