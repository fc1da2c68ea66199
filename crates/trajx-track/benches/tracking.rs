//! Criterion benchmarks: one camera frame and one radar frame with 10, 50 and 200 tracked
//! vehicles; RTS smoothing (and full finalisation) of a 300-sample track; the IoU baseline over
//! the OTVision test sequence (the detections the Python side-by-side script uses). The frame
//! and smoothing benches are repeated with thread CPU time (groups `*_cpu`), because the
//! machine is shared and wall time includes waiting for a core.

#![expect(
    clippy::unwrap_used,
    missing_docs,
    reason = "bench code: a failed set-up should stop the bench; criterion's macros make undocumented items"
)]

use cpu_time::ThreadTime;
use criterion::measurement::Measurement;
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::{Duration, Instant};
use trajx_benchutil::ThreadCpu;
use trajx_core::{
    BBox, CameraDetection, CameraMeasurement, ObjectClass, RadarMeasurement, RadarObject,
    ReferencePoint, SensorFrame, SensorId, Timestamp,
};
use trajx_track::{
    FinaliseConfig, FinishedTrack, FusionConfig, FusionTracker, IouConfig, finalise, smooth,
    track_iou,
};

const CAM: SensorId = SensorId(1);
const RADAR: SensorId = SensorId(2);

/// Vehicle `i` of `n`: 10 lanes, 10 m apart along the road, 25 m/s towards the mount.
fn vehicle(i: usize, t_secs: f64) -> ([f64; 2], BBox) {
    let lane = (i % 10) as f64;
    let slot = (i / 10) as f64;
    let x = 30.0 + 10.0 * slot - 25.0 * t_secs;
    let y = -2.0 - 3.5 * lane;
    // image boxes on a grid that moves 2 px per camera frame; disjoint between vehicles
    let u = 40.0 + 90.0 * lane + 50.0 * t_secs;
    let v = 40.0 + 60.0 * slot;
    ([x, y], BBox::new(u, v, u + 60.0, v + 40.0).unwrap())
}

fn camera_frame(n: usize, t_secs: f64) -> SensorFrame {
    let t = Timestamp::from_secs_f64(t_secs);
    SensorFrame::Camera {
        t,
        sensor: CAM,
        measurements: (0..n)
            .map(|i| {
                let (p, bbox) = vehicle(i, t_secs);
                CameraMeasurement {
                    detection: CameraDetection {
                        t,
                        sensor: CAM,
                        bbox,
                        class: ObjectClass::Car,
                        score: 0.8,
                    },
                    position_m: p,
                    position_cov: [[0.5, 0.05], [0.05, 0.05]],
                    width_m: Some(1.8),
                }
            })
            .collect(),
    }
}

fn radar_frame(n: usize, t_secs: f64) -> SensorFrame {
    let t = Timestamp::from_secs_f64(t_secs);
    SensorFrame::Radar {
        t,
        sensor: RADAR,
        measurements: (0..n)
            .map(|i| {
                let (p, _) = vehicle(i, t_secs);
                let object = RadarObject {
                    t,
                    sensor: RADAR,
                    object_id: i as u32,
                    position_m: p,
                    position_cov: [[0.05, 0.0], [0.0, 0.3]],
                    velocity_mps: [-25.0, 0.0],
                    velocity_cov: [[0.02, 0.0], [0.0, 0.05]],
                    acceleration_mps2: None,
                    heading_rad: None,
                    length_m: Some(4.5),
                    width_m: Some(1.8),
                    height_m: Some(1.5),
                    reference_point: ReferencePoint::FrontCentre,
                    class: ObjectClass::Car,
                    existence_probability: Some(0.9),
                };
                RadarMeasurement {
                    position_m: p,
                    position_cov: object.position_cov,
                    velocity_mps: object.velocity_mps,
                    velocity_cov: object.velocity_cov,
                    object,
                }
            })
            .collect(),
    }
}

/// A tracker holding `n` confirmed tracks after 0.4 s of camera (25 Hz) and radar (20 Hz).
fn warmed(n: usize) -> (FusionTracker, f64) {
    let mut tr = FusionTracker::new(FusionConfig::default()).unwrap();
    let mut events: Vec<(i64, bool)> = (0..10).map(|k| (k * 40_000_000, true)).collect();
    events.extend((0..8).map(|k| (k * 50_000_000 + 7_000_000, false)));
    events.sort_unstable();
    let mut last = 0.0;
    for (ns, cam) in events {
        last = ns as f64 * 1e-9;
        let f = if cam {
            camera_frame(n, last)
        } else {
            radar_frame(n, last)
        };
        tr.process(&f).unwrap();
    }
    assert_eq!(tr.live_count(), n, "one track per vehicle");
    (tr, last)
}

/// A clock for the timed blocks: wall or thread CPU.
#[derive(Clone, Copy)]
enum Clock {
    Wall,
    Cpu,
}

impl Clock {
    fn time(self, f: impl FnOnce()) -> Duration {
        match self {
            Self::Wall => {
                let t = Instant::now();
                f();
                t.elapsed()
            }
            Self::Cpu => {
                let t = ThreadTime::now();
                f();
                t.elapsed()
            }
        }
    }
}

/// Steady-state cost of one frame: a tracker holding `n` tracks is fed a stream of frames of one
/// sensor (25 Hz camera or 20 Hz radar). Blocks of up to 100 frames are generated and a fresh
/// warmed tracker is built before each block (untimed, so that histories stay bounded); only
/// the `process` calls of the block are timed.
fn stream(clock: Clock, n: usize, camera: bool, iters: u64) -> Duration {
    let period = if camera { 0.04 } else { 0.05 };
    let mut total = Duration::ZERO;
    let mut left = iters;
    while left > 0 {
        let block = left.min(100);
        left -= block;
        let (mut tr, last) = warmed(n);
        let frames: Vec<SensorFrame> = (1..=block)
            .map(|k| {
                let t = last + period * k as f64;
                if camera {
                    camera_frame(n, t)
                } else {
                    radar_frame(n, t)
                }
            })
            .collect();
        let mut outs = Vec::with_capacity(frames.len());
        total += clock.time(|| {
            for f in &frames {
                outs.push(tr.process(f).unwrap());
            }
        });
        black_box(outs);
    }
    total
}

fn check_streams(n: usize) {
    // sanity: every measurement of a stream is matched, no new track
    let (mut tr, last) = warmed(n);
    for k in 1..=100 {
        let out = tr
            .process(&camera_frame(n, last + 0.04 * f64::from(k)))
            .unwrap();
        assert_eq!(out.updated.len(), n);
    }
    assert_eq!(tr.live_count(), n);
    let (mut tr, last) = warmed(n);
    for k in 1..=100 {
        tr.process(&radar_frame(n, last + 0.05 * f64::from(k)))
            .unwrap();
    }
    assert_eq!(tr.live_count(), n);
}

fn frames_group<M: Measurement<Value = Duration>>(c: &mut Criterion<M>, name: &str, clock: Clock) {
    let mut g = c.benchmark_group(name);
    for n in [10usize, 50, 200] {
        check_streams(n);
        g.bench_with_input(BenchmarkId::new("camera", n), &n, |b, &n| {
            b.iter_custom(|iters| stream(clock, n, true, iters));
        });
        g.bench_with_input(BenchmarkId::new("radar", n), &n, |b, &n| {
            b.iter_custom(|iters| stream(clock, n, false, iters));
        });
    }
    g.finish();
}

fn bench_frames(c: &mut Criterion) {
    frames_group(c, "fusion_frame", Clock::Wall);
}

fn bench_frames_cpu(c: &mut Criterion<ThreadCpu>) {
    frames_group(c, "fusion_frame_cpu", Clock::Cpu);
}

fn bench_smoothing_cpu(c: &mut Criterion<ThreadCpu>) {
    let track = track_300();
    c.bench_function("rts_smooth_300_cpu", |b| {
        b.iter(|| black_box(smooth(&track).unwrap()));
    });
}

/// A 300-step track: 25 Hz camera and 20 Hz radar interleaved, one vehicle.
pub fn track_300() -> FinishedTrack {
    let mut tr = FusionTracker::new(FusionConfig::default()).unwrap();
    let mut events: Vec<(i64, bool)> = (0..200).map(|k| (k * 40_000_000, true)).collect();
    events.extend((0..160).map(|k| (k * 50_000_000 + 7_000_000, false)));
    events.sort_unstable();
    for (ns, cam) in events.into_iter().take(300) {
        let t = ns as f64 * 1e-9;
        let f = if cam {
            camera_frame(1, t)
        } else {
            radar_frame(1, t)
        };
        tr.process(&f).unwrap();
    }
    let mut done = tr.finish_all();
    assert_eq!(done.len(), 1);
    let track = done.remove(0);
    assert_eq!(track.steps.len(), 300);
    track
}

fn bench_smoothing(c: &mut Criterion) {
    let track = track_300();
    c.bench_function("rts_smooth_300", |b| {
        b.iter(|| black_box(smooth(&track).unwrap()));
    });
    let cfg = FinaliseConfig::default();
    c.bench_function("finalise_300", |b| {
        b.iter(|| black_box(finalise(&track, &cfg).unwrap()));
    });
}

fn otvision_frames() -> Vec<(u64, Vec<CameraDetection>)> {
    let path =
        trajx_core::support::shared_data("mot/otvision-cars-cyclist/track/input.detections.json")
            .expect("OTVision detections");
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let mut frames: Vec<(u64, Vec<CameraDetection>)> = doc["data"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(k, f)| {
            let n: u64 = k.parse().unwrap();
            let dets = f["detections"]
                .as_array()
                .unwrap()
                .iter()
                .map(|d| {
                    let g = |key: &str| d[key].as_f64().unwrap();
                    CameraDetection {
                        t: Timestamp::from_nanos(n as i64 * 50_000_000),
                        sensor: CAM,
                        bbox: BBox::from_centre_size(g("x"), g("y"), g("w"), g("h")).unwrap(),
                        class: ObjectClass::Unknown,
                        score: g("confidence"),
                    }
                })
                .collect();
            (n, dets)
        })
        .collect();
    frames.sort_by_key(|(n, _)| *n);
    frames
}

fn iou_bench<M: Measurement + 'static>(c: &mut Criterion<M>, name: &str) {
    let frames = otvision_frames();
    c.bench_function(name, |b| {
        b.iter(|| {
            black_box(
                track_iou(
                    IouConfig::default(),
                    frames.iter().map(|(n, d)| (*n, d.as_slice())),
                )
                .unwrap(),
            )
        });
    });
}

/// OTVision's detections with OTVision's own UTM positions (`transform/utm-reference.csv`), as
/// camera frames for the fused tracker (isotropic 0.5 m standard deviation assumed).
fn otvision_utm_frames() -> Vec<SensorFrame> {
    let path =
        trajx_core::support::shared_data("mot/otvision-cars-cyclist/transform/utm-reference.csv")
            .expect("OTVision UTM reference");
    let text = std::fs::read_to_string(path).unwrap();
    let mut by_frame: std::collections::BTreeMap<u64, Vec<CameraMeasurement>> =
        std::collections::BTreeMap::new();
    let mut origin = None;
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let num = |i: usize| f[i].parse::<f64>().unwrap();
        let frame: u64 = f[0].parse().unwrap();
        let (e0, n0) = *origin.get_or_insert((num(8), num(9)));
        let t = Timestamp::from_nanos(frame as i64 * 50_000_000);
        by_frame.entry(frame).or_default().push(CameraMeasurement {
            detection: CameraDetection {
                t,
                sensor: CAM,
                bbox: BBox::from_centre_size(num(4), num(5), num(6), num(7)).unwrap(),
                class: ObjectClass::from_name(f[2]),
                score: num(3),
            },
            position_m: [num(8) - e0, num(9) - n0],
            position_cov: [[0.25, 0.0], [0.0, 0.25]],
            width_m: None,
        });
    }
    by_frame
        .into_iter()
        .map(|(frame, measurements)| SensorFrame::Camera {
            t: Timestamp::from_nanos(frame as i64 * 50_000_000),
            sensor: CAM,
            measurements,
        })
        .collect()
}

fn fused_otvision_bench<M: Measurement + 'static>(c: &mut Criterion<M>, name: &str) {
    let frames = otvision_utm_frames();
    let cfg = FusionConfig {
        mode: trajx_track::SensorMode::CameraOnly,
        ..FusionConfig::default()
    };
    c.bench_function(name, |b| {
        b.iter(|| {
            let mut tr = FusionTracker::new(cfg).unwrap();
            for f in &frames {
                black_box(tr.process(f).unwrap());
            }
            black_box(tr.finish_all())
        });
    });
}

fn bench_fused_otvision_cpu(c: &mut Criterion<ThreadCpu>) {
    fused_otvision_bench(c, "fused_otvision_60_frames_cpu");
}

fn bench_iou_otvision(c: &mut Criterion) {
    iou_bench(c, "iou_otvision_60_frames");
}

fn bench_iou_otvision_cpu(c: &mut Criterion<ThreadCpu>) {
    iou_bench(c, "iou_otvision_60_frames_cpu");
}

criterion_group!(benches, bench_frames, bench_smoothing, bench_iou_otvision);
criterion_group! {
    name = cpu_benches;
    config = Criterion::default().with_measurement(ThreadCpu);
    targets = bench_frames_cpu, bench_smoothing_cpu, bench_iou_otvision_cpu, bench_fused_otvision_cpu
}
criterion_main!(benches, cpu_benches);
