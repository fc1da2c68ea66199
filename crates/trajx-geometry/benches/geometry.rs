//! Criterion benchmarks of trajx-geometry.
#![allow(clippy::unwrap_used, missing_docs)]

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use trajx_geometry::Pose2;

fn pose2(c: &mut Criterion) {
    let t = Pose2::new(3.0, -2.0, 0.7);
    let pts: Vec<[f64; 2]> = (0..1000).map(|i| [f64::from(i), -f64::from(i)]).collect();
    c.bench_function("pose2_transform_1k_points", |b| {
        b.iter(|| pts.iter().map(|p| t.transform_point(*p)[0]).sum::<f64>());
    });
    let _ = black_box(0);
}

criterion_group!(benches, pose2);
criterion_main!(benches);
