//! Whole-pipeline benchmarks on simulated traffic (one core):
//!
//! * `latency/radar_frame_20_vehicles`: one radar object list (decoded ARS548 datagram) through
//!   the pipeline (ordering buffer with a zero window, measurement building, fusion tracker step)
//!   with about 20 vehicles in view: the processing part of datagram-to-track latency.
//! * `replay/traffic_long`: the 300 s long traffic scene's raw records through the pipeline, as
//!   `trajx-rs replay` does; report recorded seconds per wall-clock second.
#![expect(
    clippy::unwrap_used,
    missing_docs,
    reason = "bench code: a failed set-up should stop the bench; criterion's macros make undocumented items"
)]

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use trajx_core::RawRecord;

fn latency(c: &mut Criterion) {
    // dense traffic (4x the paper's 20 vehicles per minute) so that 20 vehicles are in view
    let (mut pipeline, raw) = trajx_benches::scene_with("scenarios/traffic_long.toml", 0.0, |s| {
        s.duration_secs = 120.0;
        s.traffic.main_inflow_veh_per_min *= 4.0;
        s.traffic.ramp_inflow_veh_per_min *= 4.0;
    })
    .unwrap();
    // warm the tracker up until 20 vehicles are tracked, then time the next radar frame there
    let mut i = 0;
    for (k, r) in raw.iter().enumerate() {
        pipeline.push(r.clone());
        i = k;
        if pipeline.live_tracks() >= 20 {
            break;
        }
    }
    assert!(
        pipeline.live_tracks() >= 20,
        "only {} live tracks",
        pipeline.live_tracks()
    );
    eprintln!(
        "live tracks at the timed frame: {} (record {i})",
        pipeline.live_tracks()
    );
    let next_radar = raw[i + 1..]
        .iter()
        .find(|r| matches!(r, RawRecord::Radar(_)))
        .unwrap()
        .clone();
    let mut g = c.benchmark_group("latency");
    g.bench_function("radar_frame_20_vehicles", |b| {
        // each iteration: a copy of the warmed-up pipeline (not timed) takes the next frame
        b.iter_batched_ref(
            || (pipeline.clone(), Some(next_radar.clone())),
            |(p, r)| r.take().map(|r| p.push(r)),
            BatchSize::SmallInput,
        );
    });
    g.finish();
}

fn replay(c: &mut Criterion) {
    let (_, raw) = trajx_benches::scene("scenarios/traffic_long.toml", 0.15).unwrap();
    let span_secs = raw.last().unwrap().t().secs_since(raw[0].t());
    eprintln!(
        "traffic_long: {} raw records over {span_secs:.0} s",
        raw.len()
    );
    let mut g = c.benchmark_group("replay");
    g.sample_size(10);
    g.throughput(Throughput::Elements(raw.len() as u64));
    g.bench_function("traffic_long", |b| {
        b.iter_batched(
            || {
                trajx_benches::scene("scenarios/merge_short.toml", 0.15)
                    .unwrap()
                    .0
            },
            |mut p| {
                let mut n = 0usize;
                for r in &raw {
                    n += p.push(r.clone()).len();
                }
                n + p.finish().len()
            },
            BatchSize::LargeInput,
        );
    });
    g.finish();
}

criterion_group!(benches, latency, replay);
criterion_main!(benches);
