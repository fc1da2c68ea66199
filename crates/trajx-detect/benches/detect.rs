//! FastestDet stages timed apart: pre-processing, inference and post-processing, for a
//! 352x352 frame (the model's own size, FastestDet's `3.jpg` resized) and a 1920x1080 frame
//! (a real intersection-camera frame scaled to 1080p).
//!
//! ONNX Runtime threads: `$TRAJX_BENCH_THREADS` (default 1, the fairest on a shared 2-core
//! machine). `crates/trajx-detect/scripts/bench_compare.py` runs the same stages through Python
//! `onnxruntime` with the same thread count and prints the ratios against these results.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use image::RgbImage;
use image::imageops::{FilterType, resize};
use trajx_core::support::shared_data;
use trajx_detect::preprocess::Preprocessor;
use trajx_detect::source::decode_image_file;
use trajx_detect::{Detector, DetectorConfig, InputSpec, NmsMode, ResizeFilter};

fn threads() -> usize {
    std::env::var("TRAJX_BENCH_THREADS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1)
}

fn frames() -> Vec<(&'static str, RgbImage)> {
    let sample = decode_image_file(&shared_data("detector/FastestDet/3.jpg").unwrap()).unwrap();
    let street = decode_image_file(&shared_data("imagery/laurier-frame-27.png").unwrap()).unwrap();
    vec![
        ("352x352", resize(&sample, 352, 352, FilterType::Triangle)),
        (
            "1920x1080",
            resize(&street, 1920, 1080, FilterType::Triangle),
        ),
    ]
}

fn bench(c: &mut Criterion) {
    let dir = shared_data("detector/FastestDet").unwrap();
    let mut config =
        DetectorConfig::fastestdet(&dir.join("FastestDet.onnx"), &dir.join("coco.names"));
    config.intra_op_threads = threads();
    config.keep_classes = None;
    config.nms_mode = NmsMode::ClassAgnostic;
    config.warmup_runs = 3;
    let mut det = Detector::new(config).unwrap();
    let mut group = c.benchmark_group("fastestdet");
    for (name, frame) in frames() {
        group.bench_function(format!("preprocess/{name}"), |b| {
            b.iter(|| det.preprocess(std::hint::black_box(&frame)).unwrap());
        });
        let transform = det.preprocess(&frame).unwrap();
        group.bench_function(format!("inference/{name}"), |b| {
            b.iter(|| det.infer().unwrap());
        });
        det.infer().unwrap();
        group.bench_function(format!("postprocess/{name}"), |b| {
            b.iter(|| det.postprocess(std::hint::black_box(&transform)).unwrap());
        });
    }
    group.finish();

    // The resampling filter decides the cost of a 1080p frame: area averaging reads every source
    // pixel, bilinear only two source rows per output row.
    let (_, hd) = frames().remove(1);
    let mut group = c.benchmark_group("resize_filter_1920x1080");
    for (name, filter) in [
        ("area", ResizeFilter::Area),
        ("bilinear", ResizeFilter::Bilinear),
    ] {
        let spec = InputSpec {
            filter,
            ..InputSpec::fastestdet()
        };
        let mut pre = Preprocessor::new(&spec, [352, 352]);
        let mut out = vec![0.0; pre.tensor_len()];
        group.bench_function(name, |b| {
            b.iter(|| pre.run(std::hint::black_box(&hd), &mut out));
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
