//! FastestDet stages timed apart: pre-processing, inference and post-processing, for a
//! 352x352 frame (the model's own size, FastestDet's `3.jpg` resized) and a 1920x1080 frame
//! (a real intersection-camera frame scaled to 1080p), in RGB (as image files decode) and in
//! YUV 4:2:0 (`1920x1080_yuv420`, as video decoders give frames; resized before it is
//! converted to RGB, `Preprocessor::run_yuv420`).
//!
//! Every stage runs twice: group `fastestdet` measures wall time (criterion's default), group
//! `fastestdet_cpu` the CPU time of the benchmarking thread (`trajx_benchutil::ThreadCpu`), which
//! stays meaningful on a machine shared with other jobs. With one intra-op thread ONNX Runtime
//! runs the model on the calling thread, so its CPU time is the inference time.
//!
//! Group `preprocess_1920x1080_cpu` puts the 1080p pre-processing beside its floors: reading
//! every byte of the 6 MB frame once (`floor_sum_bytes`, `psadbw`), copying it (`floor_memcpy`), and the
//! area filter (`area`: the fastest kernel the CPU has, AVX-512 or AVX2; `area_avx2`: the 16-bit
//! AVX2 kernel; `area_portable`: the 128-bit path) against
//! bilinear (which reads two source rows per output row), and the same frame in YUV 4:2:0
//! (`yuv420`; `yuv420_avx2` and `yuv420_portable`: the float plane filter of CPUs without
//! AVX-512, compiled for AVX2 and for the baseline).
//!
//! Group `undistort_1920x1080_cpu` undistorts a 1080p video frame (YUV 4:2:0) for a camera with
//! barrel distortion: plane by plane (`yuv420_planes`, the frame stays YUV) beside converting it
//! to RGB and remapping that (`via_rgb`, what the source did before).
//!
//! ONNX Runtime threads: `$TRAJX_BENCH_THREADS` (default 1, the fairest on a shared 2-core
//! machine). `crates/trajx-detect/scripts/bench_compare.py` runs the same stages through Python
//! `onnxruntime` with the same thread count and prints the ratios against these results.
#![expect(
    clippy::unwrap_used,
    missing_docs,
    reason = "bench code: a failed set-up should stop the bench; criterion's macros make undocumented items"
)]

use std::hint::black_box;

use criterion::measurement::Measurement;
use criterion::{Criterion, criterion_group, criterion_main};
use image::RgbImage;
use image::imageops::{FilterType, resize};
use trajx_benchutil::ThreadCpu;
use trajx_core::support::shared_data;
use trajx_detect::preprocess::{AreaKernel, Preprocessor};
use trajx_detect::source::{FrameImage, decode_image_file};
use trajx_detect::yuv::Yuv420Image;
use trajx_detect::{Detector, DetectorConfig, InputSpec, NmsMode, ResizeFilter};
#[cfg(not(target_arch = "x86_64"))]
use wide::{u8x16, u16x8};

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

fn stages<M: Measurement>(c: &mut Criterion<M>, group: &str) {
    let dir = shared_data("detector/FastestDet").unwrap();
    let mut config =
        DetectorConfig::fastestdet(&dir.join("FastestDet.onnx"), &dir.join("coco.names"));
    config.intra_op_threads = threads();
    config.keep_classes = None;
    config.nms_mode = NmsMode::ClassAgnostic;
    config.warmup_runs = 3;
    let mut det = Detector::new(config).unwrap();
    let mut group = c.benchmark_group(group);
    let mut inputs: Vec<(String, FrameImage)> = frames()
        .into_iter()
        .map(|(name, frame)| (name.to_owned(), frame.into()))
        .collect();
    // The 1080p frame as a video decoder gives it (YUV 4:2:0), resized before conversion.
    let (_, hd) = frames().remove(1);
    inputs.push(("1920x1080_yuv420".into(), Yuv420Image::from_rgb(&hd).into()));
    for (name, frame) in &inputs {
        let pre = |det: &mut Detector| match frame {
            FrameImage::Rgb(image) => det.preprocess(black_box(image)).unwrap(),
            FrameImage::Yuv420(image) => det.preprocess_yuv420(black_box(image)).unwrap(),
        };
        group.bench_function(format!("preprocess/{name}"), |b| {
            b.iter(|| pre(&mut det));
        });
        let transform = pre(&mut det);
        group.bench_function(format!("inference/{name}"), |b| {
            b.iter(|| det.infer().unwrap());
        });
        det.infer().unwrap();
        group.bench_function(format!("postprocess/{name}"), |b| {
            b.iter(|| det.postprocess(black_box(&transform)).unwrap());
        });
    }
    group.finish();
}

/// Every byte of `src` added once (`psadbw`, 16 bytes per instruction, four independent sums):
/// the cost of merely reading the frame, a floor for any filter that touches every byte. On
/// this benchmark's hot 6 MB frame it is the cache bandwidth (the frame stays in a 32 MB L3);
/// an earlier version that widened to u16 lanes and added was itself bound by its
/// instructions, at about 4x this cost, and was mistaken for the memory floor.
#[cfg(target_arch = "x86_64")]
fn sum_bytes(src: &[u8]) -> u64 {
    // SAFETY: SSE2 is part of every x86-64 CPU (the target's baseline); the function touches
    // memory through slices and by-value casts only.
    #[expect(
        unsafe_code,
        reason = "the SSE2 memory-bandwidth floor of the benchmark (SAFETY above)"
    )]
    unsafe {
        sum_bytes_sse2(src)
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "sse2")]
fn sum_bytes_sse2(src: &[u8]) -> u64 {
    use std::arch::x86_64::{__m128i, _mm_add_epi64, _mm_sad_epu8, _mm_setzero_si128};
    let (blocks, rest) = src.as_chunks::<64>();
    let zero = _mm_setzero_si128();
    let mut acc = [zero; 4];
    for b in blocks {
        let v: [__m128i; 4] = bytemuck::cast(*b);
        for (a, v) in acc.iter_mut().zip(v) {
            *a = _mm_add_epi64(*a, _mm_sad_epu8(v, zero));
        }
    }
    let lanes: [u64; 8] = bytemuck::cast(acc);
    lanes.iter().sum::<u64>() + rest.iter().map(|&v| u64::from(v)).sum::<u64>()
}

/// Every byte of `src` added once with 16-byte SIMD (`wide`: widen to u16, add).
#[cfg(not(target_arch = "x86_64"))]
fn sum_bytes(src: &[u8]) -> u64 {
    let (blocks, rest) = src.as_chunks::<16>();
    let mut total = rest.iter().map(|&v| u64::from(v)).sum::<u64>();
    // u16 lanes, four independent sums: 4 x 32 blocks add at most 2 * 32 * 255 per lane.
    for group in blocks.chunks(128) {
        let mut acc = [u16x8::ZERO; 4];
        let (quads, rest) = group.as_chunks::<4>();
        for q in quads {
            for (a, b) in acc.iter_mut().zip(q) {
                let v = u8x16::new(*b);
                *a += u16x8::from_u8x16_low(v) + u16x8::from_u8x16_high(v);
            }
        }
        for b in rest {
            let v = u8x16::new(*b);
            acc[0] += u16x8::from_u8x16_low(v) + u16x8::from_u8x16_high(v);
        }
        for a in acc {
            total += a.as_array().iter().map(|&x| u64::from(x)).sum::<u64>();
        }
    }
    total
}

fn preprocess_steps(c: &mut Criterion<ThreadCpu>) {
    let (_, hd) = frames().remove(1);
    let src = hd.as_raw();
    let mut group = c.benchmark_group("preprocess_1920x1080_cpu");
    group.bench_function("floor_sum_bytes", |b| b.iter(|| sum_bytes(black_box(src))));
    let mut copy = vec![0u8; src.len()];
    group.bench_function("floor_memcpy", |b| {
        b.iter(|| copy.copy_from_slice(black_box(src)));
    });
    for (name, filter, kernel) in [
        ("area", ResizeFilter::Area, AreaKernel::Auto),
        ("area_avx2", ResizeFilter::Area, AreaKernel::Avx2),
        ("area_portable", ResizeFilter::Area, AreaKernel::Portable),
        ("bilinear", ResizeFilter::Bilinear, AreaKernel::Auto),
    ] {
        let spec = InputSpec {
            filter,
            ..InputSpec::fastestdet()
        };
        let mut pre = Preprocessor::new(&spec, [352, 352]);
        pre.set_area_kernel(kernel);
        let mut out = vec![0.0; pre.tensor_len()];
        group.bench_function(name, |b| {
            b.iter(|| pre.run(black_box(&hd), &mut out));
        });
    }
    // The same frame as YUV 4:2:0: the planes with the AVX-512 kernel where the CPU has it
    // (`yuv420`), and with the float filter that other CPUs run, compiled for AVX2
    // (`yuv420_avx2`) and for the baseline (`yuv420_portable`: SSE2 here, NEON on aarch64).
    let yuv = Yuv420Image::from_rgb(&hd);
    for (name, kernel) in [
        ("yuv420", AreaKernel::Auto),
        ("yuv420_avx2", AreaKernel::Avx2),
        ("yuv420_portable", AreaKernel::Portable),
    ] {
        let mut pre = Preprocessor::new(&InputSpec::fastestdet(), [352, 352]);
        pre.set_area_kernel(kernel);
        let mut out = vec![0.0; pre.tensor_len()];
        group.bench_function(name, |b| {
            b.iter(|| pre.run_yuv420(black_box(&yuv), &mut out));
        });
    }
    group.finish();
}

fn undistort_steps(c: &mut Criterion<ThreadCpu>) {
    use trajx_detect::undistort::{undistort_image, undistort_yuv420};
    use trajx_geometry::{CameraModel, Distortion, Intrinsics};
    let (_, hd) = frames().remove(1);
    let yuv = Yuv420Image::from_rgb(&hd);
    let cam = CameraModel::new(
        1920,
        1080,
        Intrinsics {
            fx_px: 1400.0,
            fy_px: 1400.0,
            cx_px: 960.0,
            cy_px: 540.0,
        },
        Distortion::from_opencv([-0.3, 0.1, 0.0, 0.0, 0.0]),
    )
    .unwrap();
    let (luma, chroma) = (
        cam.undistort_remap(),
        cam.undistort_remap_subsampled([2, 2]),
    );
    let mut group = c.benchmark_group("undistort_1920x1080_cpu");
    group.sample_size(30);
    group.bench_function("yuv420_planes", |b| {
        b.iter(|| undistort_yuv420(&luma, &chroma, black_box(&yuv)).unwrap());
    });
    group.bench_function("via_rgb", |b| {
        b.iter(|| undistort_image(&luma, &black_box(&yuv).to_rgb()).unwrap());
    });
    group.finish();
}

fn wall(c: &mut Criterion) {
    stages(c, "fastestdet");
}

fn cpu(c: &mut Criterion<ThreadCpu>) {
    stages(c, "fastestdet_cpu");
    preprocess_steps(c);
    undistort_steps(c);
}

criterion_group!(detect, wall);
criterion_group! {
    name = detect_cpu;
    config = Criterion::default().with_measurement(ThreadCpu);
    targets = cpu
}
criterion_main!(detect, detect_cpu);
