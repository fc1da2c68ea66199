//! Criterion benchmarks on the report's generated tracker stream (benches/src/report.rs
//! `box_stream`: N vehicles moving freely, 1.5 px noise, 5 % missed, Poisson(2) false boxes,
//! births and deaths): the fusion tracker, camera only, over 300 frames at N = 10, 50, 200
//! (throughput: frames). `make bench-report` times the same work against ioutrack-rs SORT side
//! by side; this is the in-repository benchmark of it.
#![expect(
    clippy::unwrap_used,
    missing_docs,
    reason = "bench code: a failed set-up should stop the bench; criterion's macros make undocumented items"
)]

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use trajx_benches::report::{StreamConfig, box_stream, stream_camera_frame};
use trajx_track::{FusionConfig, FusionTracker, SensorMode};

fn tracker_stream(c: &mut Criterion) {
    let mut g = c.benchmark_group("tracker_stream");
    g.sample_size(20);
    for n in [10, 50, 200] {
        let cfg = StreamConfig::peers(n, 300, 1);
        let frames: Vec<_> = box_stream(&cfg)
            .iter()
            .map(|f| stream_camera_frame(f, cfg.noise_px))
            .collect();
        let tcfg = FusionConfig {
            mode: SensorMode::CameraOnly,
            ..FusionConfig::default()
        };
        g.throughput(Throughput::Elements(frames.len() as u64));
        g.bench_with_input(
            BenchmarkId::new("fusion_camera_only", n),
            &frames,
            |b, fr| {
                b.iter(|| {
                    let mut t = FusionTracker::new(tcfg).unwrap();
                    for f in fr {
                        std::hint::black_box(t.process(f).unwrap());
                    }
                    t.live_count()
                });
            },
        );
    }
    g.finish();
}

criterion_group!(stream, tracker_stream);
criterion_main!(stream);
