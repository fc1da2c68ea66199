//! Benchmarks of the trajectory channel and of the writer under the load of 100 vehicles at
//! 30 Hz, on real data (OTVision's UTM tracks, a real ARS548 object list, OTVision's YOLOv8
//! detections; see `tests/common/mod.rs`).
//!
//! Besides criterion's timings it prints two measurements once per run (stderr):
//! bytes per trajectory sample (JSON, and in the zstd-compressed file), and the CPU time of
//! the whole process while it logs 100 vehicles at 30 Hz in real time.
#![expect(
    clippy::unwrap_used,
    missing_docs,
    reason = "bench code: a failed set-up should stop the bench; criterion's macros make undocumented items"
)]

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use trajx_core::{TrackId, TrackState, Trajectory};
use trajx_log::{LogCompression, LogConfig, LogRecord, LogWriter, TrackStates, TrajectoryRecord};

/// The OTVision trajectories with at least 10 samples.
fn real_trajectories() -> Vec<Trajectory> {
    common::otvision_utm_trajectories()
        .into_iter()
        .filter(|t| t.points.len() >= 10)
        .collect()
}

/// `n` vehicles: the real tracks repeated with distinct ids and shifted 4 m per copy.
fn vehicles(n: usize) -> Vec<Trajectory> {
    let base = real_trajectories();
    (0..n)
        .map(|i| {
            let mut t = base[i % base.len()].clone();
            t.track_id = TrackId(i as u64 + 1);
            for p in &mut t.points {
                p.position_m[1] += 4.0 * (i / base.len()) as f64;
            }
            t
        })
        .collect()
}

/// Live states of `vehicles` at step `k` of a 30 Hz tracker (each vehicle's sample `k` modulo
/// its length, stamped with the step time).
fn step(vehicles: &[Trajectory], k: usize, t0: trajx_core::Timestamp) -> TrackStates {
    let t = t0.add_nanos(i64::try_from(k).unwrap() * 33_333_333);
    TrackStates {
        t,
        tracks: vehicles
            .iter()
            .map(|v| {
                let p = &v.points[k % v.points.len()];
                TrackState {
                    track_id: v.track_id,
                    t,
                    position_m: p.position_m,
                    velocity_mps: p.velocity_mps,
                    covariance: p.covariance,
                    bbox: None,
                    class: v.class,
                    confirmed: true,
                    sensors: p.sensors,
                    length_m: v.length_m,
                    width_m: v.width_m,
                }
            })
            .collect(),
    }
}

fn bytes_per_sample() {
    let trajs = real_trajectories();
    let samples: usize = trajs.iter().map(|t| t.points.len()).sum();
    let json: usize = trajs
        .iter()
        .map(|t| {
            serde_json::to_vec(&TrajectoryRecord::new(t.clone()))
                .unwrap()
                .len()
        })
        .sum();
    eprintln!(
        "trajectory channel: {} real trajectories, {} samples; JSON {:.1} bytes/sample",
        trajs.len(),
        samples,
        json as f64 / samples as f64
    );
    for compression in [
        LogCompression::Zstd,
        LogCompression::Lz4,
        LogCompression::None,
    ] {
        let dir = tempfile::tempdir().unwrap();
        let mut cfg = LogConfig::new(dir.path());
        cfg.foxglove = false;
        cfg.compression = compression;
        let w = LogWriter::spawn(cfg).unwrap();
        let tx = w.sender();
        // 50 copies of the real set, so the fixed file overhead (schema, summary) is
        // amortised; each copy shifted by 1.37 m and 3.1 s so that its digits differ
        // (identical copies would compress unrealistically well).
        let mut n = 0;
        for copy in 0..50u64 {
            for t in &trajs {
                let mut t = t.clone();
                t.track_id = TrackId(copy * 1000 + t.track_id.0);
                for p in &mut t.points {
                    p.position_m[0] += 1.37 * copy as f64;
                    p.position_m[1] -= 1.37 * copy as f64;
                    p.t = p.t.add_nanos(i64::try_from(copy).unwrap() * 3_100_000_000);
                }
                tx.send(LogRecord::Trajectory(TrajectoryRecord::new(t)), None)
                    .unwrap();
                n += 1;
            }
        }
        let s = w.finish().unwrap();
        let file_bytes: u64 = s.files.iter().map(|f| f.bytes).sum();
        eprintln!(
            "  {compression:?} MCAP file: {:.1} bytes/sample ({n} messages, {} samples, {file_bytes} bytes)",
            file_bytes as f64 / (50 * samples) as f64,
            50 * samples,
        );
    }
}

/// utime + stime of this process, seconds (Linux /proc).
fn process_cpu_secs() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let after = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = after.split(' ').collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    // USER_HZ is 100 on Linux.
    Some(ticks / 100.0)
}

/// 100 vehicles at 30 Hz (tracks + Foxglove scene), a camera frame at 30 Hz and a radar list
/// at 20 Hz, paced in real time for `secs`; reports CPU use and drops.
fn realtime_load(secs: f64) {
    let vs = vehicles(100);
    let cams = common::otvision_detection_frames();
    let radar = common::ars548_radar_frame();
    let dir = tempfile::tempdir().unwrap();
    let w = LogWriter::spawn(LogConfig::new(dir.path())).unwrap();
    let tx = w.sender();
    let t0 = cams[0].t;
    let cpu0 = process_cpu_secs();
    let start = Instant::now();
    let steps = (secs * 30.0) as usize;
    for k in 0..steps {
        let states = step(&vs, k, t0);
        let t = states.t;
        let _ = tx.try_send(LogRecord::Tracks(states));
        let mut cam = cams[k % cams.len()].clone();
        cam.t = t;
        let _ = tx.try_send(LogRecord::Detections(cam));
        if k % 3 != 2 {
            let _ = tx.try_send(LogRecord::Radar(common::radar_at(&radar, t)));
        }
        let due = start + Duration::from_nanos((k as u64 + 1) * 1_000_000_000 / 30);
        std::thread::sleep(due.saturating_duration_since(Instant::now()));
    }
    let wall = start.elapsed().as_secs_f64();
    let dropped = tx.dropped();
    let s = w.finish().unwrap();
    let cpu = process_cpu_secs().zip(cpu0).map(|(a, b)| a - b);
    let bytes: u64 = s.files.iter().map(|f| f.bytes).sum();
    eprintln!(
        "100 vehicles at 30 Hz + camera 30 Hz + radar 20 Hz, {wall:.1} s real time: \
         process CPU {:.2} s = {:.1} % of one core; {} messages, {} dropped, {:.2} MB/s on disk",
        cpu.unwrap_or(f64::NAN),
        100.0 * cpu.unwrap_or(f64::NAN) / wall,
        s.messages(),
        dropped,
        bytes as f64 / wall / 1e6
    );
}

fn benches(c: &mut Criterion) {
    bytes_per_sample();
    realtime_load(10.0);

    let trajs = real_trajectories();
    let samples: usize = trajs.iter().map(|t| t.points.len()).sum();
    let recs: Vec<TrajectoryRecord> = trajs.iter().cloned().map(TrajectoryRecord::new).collect();

    let mut g = c.benchmark_group("trajectory_channel");
    g.throughput(Throughput::Elements(samples as u64));
    g.bench_function("encode_json_samples", |b| {
        b.iter(|| {
            recs.iter()
                .map(|r| serde_json::to_vec(r).unwrap().len())
                .sum::<usize>()
        });
    });
    // Messages per second through the whole writer (queue, JSON, Foxglove scene, zstd chunks,
    // file), 20 copies of the real set per iteration.
    let copies = 20;
    g.throughput(Throughput::Elements((copies * recs.len()) as u64));
    g.sample_size(20);
    g.bench_function("writer_messages", |b| {
        b.iter_with_setup(
            || tempfile::tempdir().unwrap(),
            |dir| {
                let w = LogWriter::spawn(LogConfig::new(dir.path())).unwrap();
                let tx = w.sender();
                for _ in 0..copies {
                    for r in &recs {
                        tx.send(LogRecord::Trajectory(r.clone()), None).unwrap();
                    }
                }
                w.finish().unwrap()
            },
        );
    });
    g.finish();

    // One second of 100 vehicles at 30 Hz (30 track-state messages of 100 tracks, plus their
    // Foxglove scenes), as fast as the writer goes.
    let vs = vehicles(100);
    let t0 = trajs[0].points[0].t;
    let second: Vec<TrackStates> = (0..30).map(|k| step(&vs, k, t0)).collect();
    let mut g = c.benchmark_group("tracks_100_vehicles");
    g.throughput(Throughput::Elements(30));
    g.sample_size(20);
    g.bench_function("one_second_at_30hz", |b| {
        b.iter_with_setup(
            || tempfile::tempdir().unwrap(),
            |dir| {
                let w = LogWriter::spawn(LogConfig::new(dir.path())).unwrap();
                let tx = w.sender();
                for s in &second {
                    tx.send(LogRecord::Tracks(s.clone()), None).unwrap();
                }
                w.finish().unwrap()
            },
        );
    });
    g.finish();
}

criterion_group!(log_benches, benches);
criterion_main!(log_benches);
