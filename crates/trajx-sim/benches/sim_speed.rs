//! Simulated seconds per wall-clock second for the longer traffic scene, and for the same span
//! on the OpenDRIVE road of `merge_xodr.toml` (lanes from a map instead of the parametric road).
#![expect(
    clippy::unwrap_used,
    missing_docs,
    reason = "bench code: a failed set-up should stop the bench; criterion's macros make undocumented items"
)]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use trajx_sim::{RadarOutput, Scenario, Simulation};

/// Simulated span per iteration, seconds: the whole scene (5 min, including the first ~25 s in
/// which the empty road fills up).
const SPAN_SECS: f64 = 300.0;

fn scene() -> Scenario {
    let path = trajx_core::support::fixture("scenarios/traffic_long.toml");
    let mut s = Scenario::load(&path).expect("fixtures/scenarios/traffic_long.toml");
    s.duration_secs = SPAN_SECS;
    s
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("traffic_long");
    g.sample_size(10);
    // Throughput "elements" = simulated milliseconds, so criterion's elem/s / 1000 is the
    // real-time factor.
    g.throughput(Throughput::Elements((SPAN_SECS * 1000.0) as u64));
    let mut frames = scene();
    frames.radar.output = RadarOutput::Frames;
    g.bench_function("300s_frames_only", |b| {
        b.iter(|| Simulation::new(&frames).unwrap().run_to_end());
    });
    let mut both = scene();
    both.radar.output = RadarOutput::Both;
    g.bench_function("300s_frames_and_ars548_datagrams", |b| {
        b.iter(|| Simulation::new(&both).unwrap().run_to_end());
    });
    g.finish();

    let mut g = c.benchmark_group("merge_xodr");
    g.sample_size(10);
    g.throughput(Throughput::Elements((SPAN_SECS * 1000.0) as u64));
    let path = trajx_core::support::fixture("scenarios/merge_xodr.toml");
    let mut map = Scenario::load(&path).expect("fixtures/scenarios/merge_xodr.toml");
    map.duration_secs = SPAN_SECS;
    map.radar.output = RadarOutput::Both;
    g.bench_function("300s_opendrive_road_frames_and_ars548_datagrams", |b| {
        b.iter(|| Simulation::new(&map).unwrap().run_to_end());
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
