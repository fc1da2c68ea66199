//! Point-to-lane lookups per second on CARLA's Town04 (242 roads, 27 junctions).
//!
//! Two clocks: criterion's wall time, and this thread's CPU time (`town04_locate_cpu`), which
//! is what "per second on one core" means on a machine whose cores are shared with other jobs
//! (wall time then includes the time the thread waited for a core).
#![expect(missing_docs, reason = "criterion's macros make undocumented items")]

use criterion::{BenchmarkId, Criterion, Throughput, black_box, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use trajx_benchutil::ThreadCpu;
use trajx_core::support::shared_data;
use trajx_map::{Map, Side};

fn town04() -> Map {
    let p =
        shared_data("opendrive/Town04.xodr").expect("the shared OpenDRIVE maps must be present");
    Map::from_file(p).expect("Town04 parses")
}

/// Points on lanes: a random road (weighted by length), random s, random t across its lanes.
fn on_road_points(map: &Map, n: usize, rng: &mut ChaCha8Rng) -> Vec<[f64; 2]> {
    let roads = map.roads();
    let total: f64 = roads.iter().map(|r| r.length_m).sum();
    (0..n)
        .map(|_| {
            let mut x = rng.gen_range(0.0..total);
            let road = roads
                .iter()
                .find(|r| {
                    x -= r.length_m;
                    x <= 0.0
                })
                .unwrap_or(&roads[0]);
            let s = rng.gen_range(0.0..road.length_m);
            let off = road.lane_offset(s).0;
            let lo = off - road.side_width(s, Side::Right);
            let hi = off + road.side_width(s, Side::Left);
            let t = if hi > lo { rng.gen_range(lo..hi) } else { off };
            road.point_at(s, t)
        })
        .collect()
}

/// Points uniform over the map's bounding box (mostly off the roads).
fn box_points(map: &Map, n: usize, rng: &mut ChaCha8Rng) -> Vec<[f64; 2]> {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for r in map.roads() {
        for i in 0..=10 {
            let p = r.point_at(r.length_m * f64::from(i) / 10.0, 0.0);
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
    }
    (0..n)
        .map(|_| [rng.gen_range(lo[0]..hi[0]), rng.gen_range(lo[1]..hi[1])])
        .collect()
}

fn cpu_bench(c: &mut Criterion<ThreadCpu>) {
    let map = town04();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let n = 10_000;
    let pts = on_road_points(&map, n, &mut rng);
    let mut g = c.benchmark_group("town04_locate_cpu");
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("locate/on_lanes", |b| {
        b.iter(|| {
            let mut found = 0usize;
            for p in &pts {
                if map.locate(black_box(*p)).is_some() {
                    found += 1;
                }
            }
            black_box(found)
        });
    });
    g.finish();
}

fn bench(c: &mut Criterion) {
    let map = town04();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let n = 10_000;
    let sets = [
        ("on_lanes", on_road_points(&map, n, &mut rng)),
        ("bounding_box", box_points(&map, n, &mut rng)),
    ];
    let mut g = c.benchmark_group("town04_locate");
    g.throughput(Throughput::Elements(n as u64));
    for (name, pts) in &sets {
        g.bench_with_input(BenchmarkId::new("locate", name), pts, |b, pts| {
            b.iter(|| {
                let mut found = 0usize;
                for p in pts {
                    if map.locate(black_box(*p)).is_some() {
                        found += 1;
                    }
                }
                black_box(found)
            });
        });
        g.bench_with_input(
            BenchmarkId::new("locate_with_heading", name),
            pts,
            |b, pts| {
                b.iter(|| {
                    let mut found = 0usize;
                    for p in pts {
                        if map.locate_with_heading(black_box(*p), Some(0.3)).is_some() {
                            found += 1;
                        }
                    }
                    black_box(found)
                });
            },
        );
    }
    g.finish();
    c.bench_function("town04_parse_and_index", |b| {
        let p = shared_data("opendrive/Town04.xodr").expect("present");
        let text = std::fs::read_to_string(p).expect("read");
        b.iter(|| Map::new(trajx_map::parse_str(black_box(&text)).expect("parses")));
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_group! {
    name = cpu_benches;
    config = Criterion::default().with_measurement(ThreadCpu).sample_size(20);
    targets = cpu_bench
}
criterion_main!(benches, cpu_benches);
