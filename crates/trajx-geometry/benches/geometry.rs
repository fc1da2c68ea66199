//! Criterion benchmarks of trajx-geometry's hot paths, on inputs that
//! `scripts/bench_vs_opencv.py` rebuilds identically for OpenCV (keep the two in step):
//!
//! * `homography_apply_1m`: 1 M points (a 1000 x 1000 grid over a 1920 x 1080 image) through a
//!   road_from_image homography (`cv2.perspectiveTransform`).
//! * `undistort_1m`: the same points undistorted (`cv2.undistortPoints` with `P = K`).
//! * `remap_rgb_1920x1080`: undistorting a 1920 x 1080 RGB image with a precomputed table
//!   (`cv2.remap` with `cv2.initUndistortRectifyMap` fixed-point maps, bilinear); also on two
//!   threads (`remap_rgb_1920x1080_2threads`, wall time only), against OpenCV's thread pool.
//! * `ransac_100_pairs_30pct`: a RANSAC homography fit of 100 pairs, 30 of them outliers
//!   (`cv2.findHomography(..., cv2.RANSAC, 0.05)`).
//!
//! Every bench runs twice: group `geometry` measures wall time (criterion's default), group
//! `geometry_cpu` the CPU time of the benchmarking thread (`cpu-time`'s `ThreadTime`), which
//! stays meaningful on a machine shared with other jobs; the OpenCV script compares both.
#![expect(
    clippy::unwrap_used,
    missing_docs,
    reason = "bench code: a failed set-up should stop the bench; criterion's macros make undocumented items"
)]

use std::hint::black_box;

use criterion::measurement::Measurement;
use criterion::{Criterion, criterion_group, criterion_main};
use trajx_benchutil::ThreadCpu;
use trajx_geometry::{
    CameraModel, Distortion, Homography, HomographyConfig, Intrinsics, RansacConfig,
    UndistortConfig, fit_homography,
};

const W: usize = 1920;
const H: usize = 1080;

fn homography() -> Homography {
    Homography::from_matrix([
        [0.0123, -0.0021, 3.1],
        [0.0004, -0.0951, 101.0],
        [0.00002, -0.0021, 1.0],
    ])
    .unwrap()
}

fn camera() -> CameraModel {
    CameraModel::new(
        1920,
        1080,
        Intrinsics {
            fx_px: 1400.0,
            fy_px: 1395.0,
            cx_px: 965.0,
            cy_px: 538.0,
        },
        Distortion {
            k1: -0.32,
            k2: 0.12,
            p1: 0.0009,
            p2: -0.0006,
            k3: -0.02,
        },
    )
    .unwrap()
}

fn grid_1m() -> Vec<[f64; 2]> {
    (0..1_000_000usize)
        .map(|i| [(i % 1000) as f64 * 1.92, (i / 1000) as f64 * 1.08])
        .collect()
}

fn image_rgb() -> Vec<u8> {
    let mut img = vec![0u8; W * H * 3];
    for y in 0..H {
        for x in 0..W {
            let i = (y * W + x) * 3;
            img[i] = ((x * 7 + y * 3) % 256) as u8;
            img[i + 1] = ((x ^ y) % 256) as u8;
            img[i + 2] = ((x * y) % 256) as u8;
        }
    }
    img
}

fn ransac_pairs() -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
    let h = homography();
    let (mut src, mut dst) = (Vec::new(), Vec::new());
    for i in 0..100usize {
        let p = [
            ((i * 7919) % 1920) as f64,
            600.0 + ((i * 104_729) % 480) as f64,
        ];
        let q = h.apply(p).unwrap();
        let fi = i as f64;
        let d = if i % 10 < 3 {
            [q[0] + 5.0 + (i % 7) as f64, q[1] - 4.0 - (i % 5) as f64]
        } else {
            [q[0] + 0.005 * fi.sin(), q[1] + 0.005 * (1.3 * fi).cos()]
        };
        src.push(p);
        dst.push(d);
    }
    (src, dst)
}

fn wall(c: &mut Criterion) {
    benches(c, "geometry");
}

fn cpu(c: &mut Criterion<ThreadCpu>) {
    benches(c, "geometry_cpu");
}

fn benches<M: Measurement>(c: &mut Criterion<M>, group: &str) {
    let pts = grid_1m();
    let h = homography();
    let mut out = Vec::with_capacity(pts.len());
    let mut g = c.benchmark_group(group);
    g.sample_size(20);
    g.bench_function("homography_apply_1m", |b| {
        b.iter(|| {
            h.apply_many(black_box(&pts), &mut out);
            black_box(out.len())
        });
    });

    let cam = camera();
    let cfg = UndistortConfig::default();
    g.bench_function("undistort_1m", |b| {
        b.iter(|| black_box(cam.undistort_pixels(black_box(&pts), &cfg, &mut out)));
    });

    let table = cam.undistort_remap();
    let img = image_rgb();
    let mut dst = vec![0u8; img.len()];
    g.bench_function("remap_rgb_1920x1080", |b| {
        b.iter(|| {
            table.remap(black_box(&img), 3, &mut dst).unwrap();
            black_box(dst[12345])
        });
    });
    // The same frame as YUV 4:2:0 (video), plane by plane: the luma with the table, the chroma
    // planes with the half-resolution one (the bytes are the RGB frame's; only sizes matter).
    let chroma = cam.undistort_remap_subsampled([2, 2]);
    let (luma_len, chroma_len) = (1920 * 1080, 960 * 540);
    let mut planes = vec![0u8; luma_len + 2 * chroma_len];
    g.bench_function("remap_yuv420_1920x1080", |b| {
        b.iter(|| {
            let (y, uv) = planes.split_at_mut(luma_len);
            let (u, v) = uv.split_at_mut(chroma_len);
            table.remap(black_box(&img[..luma_len]), 1, y).unwrap();
            chroma.remap(black_box(&img[..chroma_len]), 1, u).unwrap();
            chroma
                .remap(black_box(&img[chroma_len..2 * chroma_len]), 1, v)
                .unwrap();
            black_box(planes[12345])
        });
    });
    if group == "geometry" {
        // Wall time only: the CPU-time clock sees just the calling thread.
        g.bench_function("remap_rgb_1920x1080_2threads", |b| {
            b.iter(|| {
                table
                    .remap_parallel(black_box(&img), 3, &mut dst, 2)
                    .unwrap();
                black_box(dst[12345])
            });
        });
    }

    let (src, dstp) = ransac_pairs();
    let hcfg = HomographyConfig {
        ransac: Some(RansacConfig {
            threshold: 0.05,
            max_iterations: 2000,
            confidence: 0.995,
            seed: 1,
        }),
        ..HomographyConfig::default()
    };
    g.bench_function("ransac_100_pairs_30pct", |b| {
        b.iter(|| black_box(fit_homography(black_box(&src), black_box(&dstp), &hcfg).unwrap()));
    });
    g.finish();
}

criterion_group!(geometry, wall);
criterion_group! {
    name = geometry_cpu;
    config = Criterion::default().with_measurement(ThreadCpu);
    targets = cpu
}
criterion_main!(geometry, geometry_cpu);
