//! The Rust side of `make bench-report` (`benches/report/run.py`): one workload per call, timed
//! in wall time, on inputs that the Python side builds the same way.
//!
//! `cargo bench -p trajx-benches --bench report -- <workload> <args...>` prints one JSON line
//! per repetition: `{"workload": ..., "secs": ..., ...}`. Without a workload (as in
//! `cargo bench --workspace`) it prints its usage and exits: the comparisons belong to the
//! report, which runs both sides interleaved, pinned to one core.
//!
//! Workloads (`value` is the second figure each prints; the MCAP ones: the file's bytes):
//! - `mcap-trajx N DIR` / `mcap-bare N DIR`: N camera detection frames (one detection each,
//!   about 200 bytes of JSON, [`trajx_benches::report::detection_frame`]) written to a zstd MCAP
//!   file in DIR, through trajx-log's writer (its defaults: zstd level 1, 1 MiB chunks) or
//!   through the `mcap` crate alone (serde_json into one reused buffer, the same chunk size and
//!   zstd level, no compression threads, each frame dropped once written, the file synced as
//!   the writer syncs it). Time: from the writer's creation to the finished, synced file.
//!   `mcap-json I`: the JSON of frame I.
//! - `gen-stream N FRAMES SEED OUT` / `track-fusion N FRAMES SEED [REPEAT]`: the tracker rows' stream
//!   ([`trajx_benches::report::box_stream`]) as CSV for the Python side, and the fusion
//!   tracker (camera only) over it: seconds per frame; value: live tracks at the end.
//!   `track-fusion-digest N FRAMES SEED`: a digest of everything the tracker put out over the
//!   stream (steps, finished tracks, their finalised trajectories), for speed changes.
//! - `encode FORMAT CHANNEL N DIR`: N messages of `tracks` (20 live tracks each) or
//!   `trajectories` (250 samples each) ([`trajx_benches::encoding`]) serialised as `json`
//!   (serde_json, as trajx-log writes them) or `protobuf` (prost) and written to a zstd MCAP
//!   file in DIR through the `mcap` crate with trajx-log's level and chunks (the file synced);
//!   value: the file's bytes; with a fifth argument `keep` the file stays, as
//!   `DIR/FORMAT-CHANNEL.mcap`. `encode-dump CHANNEL I`: message I as JSON, for run.py's check
//!   of the protobuf file.
//! - `detect KIND REPS [FILTER]`: FastestDet (the project's ONNX model, `/work/shared/data`,
//!   one intra-op thread) on a 1920x1080 street frame in `rgb` or `yuv420`: REPS rounds of
//!   pre-processing to 352x352 (`area`, `bilinear`, or `floor`: the frame's bytes read once
//!   instead, its memory floor), inference and post-processing, each
//!   stage timed; secs: the median inference, value: the median pre- plus post-processing.
//! - `rts N REPS`: forward Kalman filter + RTS smoother over N samples; value: the first
//!   filtered sample's smoothed x. `homography REPS`, `undistort REPS`: 1M points (value of `undistort`: the
//!   largest round-trip residual, pixels).
#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use std::collections::BTreeMap;
use std::io::BufWriter;
use std::time::Instant;

use trajx_benches::report::{StreamConfig, box_stream, detection_frame, stream_camera_frame};
use trajx_core::{SampleKind, SensorId, Sensors, Timestamp, TrackId};
use trajx_geometry::{CameraModel, Distortion, Homography, Intrinsics, UndistortConfig};
use trajx_log::{LogCompression, LogConfig, LogRecord, LogWriter};
use trajx_track::{
    CvModel, FilterStep, FinishedTrack, FusionConfig, FusionTracker, Gaussian, PositionFix,
    SensorMode, StateMat, StateVec, filter_positions, smooth,
};

fn usage() {
    eprintln!(
        "report: the Rust side of `make bench-report`; workloads: mcap-trajx N DIR, mcap-bare N DIR \
         (nothing to do without one)"
    );
}

/// trajx-log's writer at its defaults (Foxglove channels off): seconds and file bytes.
fn mcap_trajx(n: usize, dir: &str) -> (f64, u64) {
    let frames: Vec<_> = (0..n).map(detection_frame).collect();
    let sub = tempfile::tempdir_in(dir).unwrap();
    let start = Instant::now();
    let mut cfg = LogConfig::new(sub.path());
    cfg.compression = LogCompression::Zstd;
    cfg.foxglove = false;
    let w = LogWriter::spawn(cfg).unwrap();
    let tx = w.sender();
    for f in frames {
        tx.send(LogRecord::Detections(f), None).unwrap();
    }
    let s = w.finish().unwrap();
    let secs = start.elapsed().as_secs_f64();
    assert_eq!(s.messages(), n as u64);
    (secs, s.files.iter().map(|f| f.bytes).sum())
}

/// The `mcap` crate's writer with trajx-log's zstd level and chunk size (`defaults`), no
/// compression threads, into a buffered new file at `path`.
fn bare_writer(
    path: &std::path::Path,
    defaults: &LogConfig,
) -> mcap::Writer<BufWriter<std::fs::File>> {
    let file = std::fs::File::create(path).unwrap();
    mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_level(defaults.zstd_level)
        .compression_threads(0)
        .chunk_size(Some(defaults.chunk_size_bytes))
        .create(BufWriter::with_capacity(256 * 1024, file))
        .unwrap()
}

/// The `mcap` crate alone, doing the work trajx-log's writer does for these messages: serde_json
/// into one reused buffer, the writer's chunk size and zstd level, no compression threads, each
/// frame dropped once written (the writer frees what it is sent) and the finished file synced
/// (the writer fsyncs every file it finishes).
fn mcap_bare(n: usize, dir: &str) -> (f64, u64) {
    let frames: Vec<_> = (0..n).map(detection_frame).collect();
    let sub = tempfile::tempdir_in(dir).unwrap();
    let defaults = LogConfig::new(sub.path());
    let start = Instant::now();
    let mut w = bare_writer(&sub.path().join("bare.mcap"), &defaults);
    let schema = w
        .add_schema(
            "trajx.DetectionFrame",
            "jsonschema",
            trajx_log::channel_spec(trajx_log::topics::CAMERA_DETECTIONS)
                .unwrap()
                .schema
                .as_bytes(),
        )
        .unwrap();
    let channel = w
        .add_channel(schema, "/camera/detections", "json", &BTreeMap::new())
        .unwrap();
    let mut buf = Vec::with_capacity(1024);
    for (i, f) in frames.into_iter().enumerate() {
        buf.clear();
        serde_json::to_writer(&mut buf, &f).unwrap();
        let t = u64::try_from(f.t.as_nanos()).unwrap();
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: channel,
                sequence: u32::try_from(i).unwrap(),
                log_time: t,
                publish_time: t,
            },
            &buf,
        )
        .unwrap();
    }
    w.finish().unwrap();
    let file = w.into_inner().into_inner().unwrap();
    file.sync_all().unwrap();
    let secs = start.elapsed().as_secs_f64();
    (secs, file.metadata().unwrap().len())
}

/// The encoding rows: `n` messages of `channel` in `format` through the bare `mcap` crate
/// (trajx-log's zstd level and chunk size, the file synced): seconds and file bytes.
fn encode(format: &str, channel: &str, n: usize, dir: &str, keep: bool) -> (f64, u64) {
    use trajx_benches::encoding;
    enum Msgs {
        Tracks(Vec<trajx_log::TrackStates>),
        Trajectories(Vec<trajx_log::TrajectoryRecord>),
    }
    let (msgs, topic, pb_name) = match channel {
        "tracks" => (
            Msgs::Tracks((0..n).map(|i| encoding::track_states(i, 20)).collect()),
            trajx_log::topics::TRACKS,
            encoding::TRACK_STATES,
        ),
        "trajectories" => (
            Msgs::Trajectories((0..n).map(|i| encoding::trajectory(i, 250)).collect()),
            trajx_log::topics::TRAJECTORIES,
            encoding::TRAJECTORY,
        ),
        other => panic!("unknown channel {other}"),
    };
    let proto = match format {
        "json" => false,
        "protobuf" => true,
        other => panic!("unknown format {other}"),
    };
    let sub = tempfile::tempdir_in(dir).unwrap();
    let path = if keep {
        std::path::Path::new(dir).join(format!("{format}-{channel}.mcap"))
    } else {
        sub.path().join("enc.mcap")
    };
    let defaults = LogConfig::new(sub.path());
    let start = Instant::now();
    let mut w = bare_writer(&path, &defaults);
    let descriptor;
    let (schema_name, schema_enc, schema) = if proto {
        descriptor = encoding::descriptor_set();
        (pb_name.to_owned(), "protobuf", descriptor.as_slice())
    } else {
        let spec = trajx_log::channel_spec(topic).unwrap();
        (
            spec.schema_name.to_owned(),
            "jsonschema",
            spec.schema.as_bytes(),
        )
    };
    let sid = w.add_schema(&schema_name, schema_enc, schema).unwrap();
    let channel_id = w
        .add_channel(
            sid,
            topic,
            if proto { "protobuf" } else { "json" },
            &BTreeMap::new(),
        )
        .unwrap();
    let mut buf = Vec::with_capacity(64 * 1024);
    let mut put = |i: usize, t: Timestamp, buf: &[u8]| {
        let t = u64::try_from(t.as_nanos()).unwrap();
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id,
                sequence: u32::try_from(i).unwrap(),
                log_time: t,
                publish_time: t,
            },
            buf,
        )
        .unwrap();
    };
    match msgs {
        Msgs::Tracks(v) => {
            for (i, m) in v.into_iter().enumerate() {
                if proto {
                    encoding::encode_into(&encoding::track_states_pb(&m), &mut buf);
                } else {
                    buf.clear();
                    serde_json::to_writer(&mut buf, &m).unwrap();
                }
                put(i, m.t, &buf);
            }
        }
        Msgs::Trajectories(v) => {
            for (i, m) in v.into_iter().enumerate() {
                if proto {
                    encoding::encode_into(&encoding::trajectory_pb(&m), &mut buf);
                } else {
                    buf.clear();
                    serde_json::to_writer(&mut buf, &m).unwrap();
                }
                put(i, m.trajectory.end().unwrap(), &buf);
            }
        }
    }
    w.finish().unwrap();
    let file = w.into_inner().into_inner().unwrap();
    file.sync_all().unwrap();
    let secs = start.elapsed().as_secs_f64();
    (secs, file.metadata().unwrap().len())
}

/// The detector row: `reps` rounds of FastestDet's three stages on a 1920x1080 frame (`rgb`,
/// or `yuv420` as a video decoder gives it), resized with `filter` (`area`, the default, or
/// `bilinear`), each stage timed in wall time: the median inference and the median pre- plus
/// post-processing, seconds.
fn detect(kind: &str, reps: usize, filter: &str) -> (f64, f64) {
    use image::imageops::{FilterType, resize};
    use trajx_core::support::shared_data;
    use trajx_detect::source::{FrameImage, decode_image_file};
    use trajx_detect::{Detector, DetectorConfig, NmsMode};
    let dir = shared_data("detector/FastestDet").unwrap();
    let mut config =
        DetectorConfig::fastestdet(&dir.join("FastestDet.onnx"), &dir.join("coco.names"));
    config.intra_op_threads = 1;
    config.keep_classes = None;
    config.nms_mode = NmsMode::ClassAgnostic;
    config.warmup_runs = 3;
    // `floor`: the frame's bytes read once where pre-processing reads them (after an
    // inference), instead of pre-processing: the memory floor in the same cache state.
    let floor = filter == "floor";
    config.input.filter = match filter {
        "" | "area" | "floor" => trajx_detect::ResizeFilter::Area,
        "bilinear" => trajx_detect::ResizeFilter::Bilinear,
        other => panic!("unknown filter {other}"),
    };
    let mut det = Detector::new(config).unwrap();
    let street = decode_image_file(&shared_data("imagery/laurier-frame-27.png").unwrap()).unwrap();
    let hd = resize(&street, 1920, 1080, FilterType::Triangle);
    let frame: FrameImage = match kind {
        "rgb" => hd.into(),
        "yuv420" => trajx_detect::yuv::Yuv420Image::from_rgb(&hd).into(),
        other => panic!("unknown frame kind {other}"),
    };
    let (mut inf, mut pre_post) = (Vec::with_capacity(reps), Vec::with_capacity(reps));
    let mut pre_only = Vec::with_capacity(reps);
    for _ in 0..reps {
        if floor {
            let start = Instant::now();
            std::hint::black_box(frame_sum(std::hint::black_box(&frame)));
            let read = start.elapsed().as_secs_f64();
            let start = Instant::now();
            det.infer().unwrap();
            inf.push(start.elapsed().as_secs_f64());
            pre_post.push(read);
            pre_only.push(read);
            continue;
        }
        let start = Instant::now();
        let transform = match &frame {
            FrameImage::Rgb(image) => det.preprocess(std::hint::black_box(image)).unwrap(),
            FrameImage::Yuv420(image) => {
                det.preprocess_yuv420(std::hint::black_box(image)).unwrap()
            }
        };
        let pre = start.elapsed().as_secs_f64();
        pre_only.push(pre);
        let start = Instant::now();
        det.infer().unwrap();
        inf.push(start.elapsed().as_secs_f64());
        let start = Instant::now();
        std::hint::black_box(det.postprocess(&transform).unwrap());
        pre_post.push(pre + start.elapsed().as_secs_f64());
    }
    inf.sort_by(f64::total_cmp);
    pre_post.sort_by(f64::total_cmp);
    pre_only.sort_by(f64::total_cmp);
    // the split, for the report's Limits (run.py reads the JSON line only)
    eprintln!(
        "detect {kind}: pre-processing median {:.3} ms of pre+post {:.3} ms",
        pre_only[reps / 2] * 1e3,
        pre_post[reps / 2] * 1e3
    );
    (inf[reps / 2], pre_post[reps / 2])
}

/// Every byte of the frame's pixels added once, eight at a time.
fn frame_sum(frame: &trajx_detect::source::FrameImage) -> u64 {
    use trajx_detect::source::FrameImage;
    let planes = match frame {
        FrameImage::Rgb(image) => vec![image.as_raw().as_slice()],
        FrameImage::Yuv420(image) => vec![image.y(), image.u(), image.v()],
    };
    planes
        .iter()
        .flat_map(|p| p.chunks_exact(8))
        .map(|c| u64::from_le_bytes(c.try_into().unwrap()))
        .fold(0, u64::wrapping_add)
}

/// Writes the tracker stream as CSV (`frame,t_ns,x1,y1,x2,y2,score`) for the Python side.
fn gen_stream(n: usize, frames: usize, seed: u64, out: &str) {
    use std::io::Write;
    let c = StreamConfig::peers(n, frames, seed);
    let mut w = BufWriter::new(std::fs::File::create(out).unwrap());
    writeln!(w, "frame,t_ns,x1,y1,x2,y2,score").unwrap();
    for (k, f) in box_stream(&c).iter().enumerate() {
        for ([x1, y1, x2, y2], s) in &f.boxes {
            // `{:?}` prints the shortest text that reads back to the same f64
            writeln!(
                w,
                "{k},{},{x1:?},{y1:?},{x2:?},{y2:?},{s:?}",
                f.t.as_nanos()
            )
            .unwrap();
        }
    }
}

/// The fusion tracker, camera only, over the stream: seconds per frame (whole stream, the
/// conversion to camera frames done before the clock starts) and the live tracks at the end.
/// With `repeat` > 1 (for profiles, where building the stream would otherwise dominate), a
/// fresh tracker runs over the stream `repeat` times and the median pass counts.
fn track_fusion(n: usize, frames: usize, seed: u64, repeat: usize) -> (f64, usize) {
    let c = StreamConfig::peers(n, frames, seed);
    let input: Vec<_> = box_stream(&c)
        .iter()
        .map(|f| stream_camera_frame(f, c.noise_px))
        .collect();
    let cfg = FusionConfig {
        mode: SensorMode::CameraOnly,
        ..FusionConfig::default()
    };
    let mut passes = Vec::with_capacity(repeat);
    let mut live = 0;
    for _ in 0..repeat.max(1) {
        let mut tracker = FusionTracker::new(cfg).unwrap();
        let start = Instant::now();
        for f in &input {
            std::hint::black_box(tracker.process(f).unwrap());
        }
        passes.push(start.elapsed().as_secs_f64() / frames as f64);
        live = tracker.live_count();
    }
    passes.sort_by(f64::total_cmp);
    (passes[passes.len() / 2], live)
}

/// The fusion tracker's outputs over the stream, for checking that a speed change left them
/// alone: a 64-bit FNV-1a digest of every `StepOutput`'s and finished track's `Debug` text
/// (every f64 printed to the bit) and of every finished track's finalised `Trajectory` as
/// JSON, the tracks at the end included (`finish_all`); value: finished tracks.
fn track_fusion_digest(n: usize, frames: usize, seed: u64) -> (u64, usize) {
    let c = StreamConfig::peers(n, frames, seed);
    let cfg = FusionConfig {
        mode: SensorMode::CameraOnly,
        ..FusionConfig::default()
    };
    let mut tracker = FusionTracker::new(cfg).unwrap();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |text: &str| {
        for b in text.bytes() {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    };
    let fin = trajx_track::FinaliseConfig::default();
    let mut finished = 0;
    let mut on_finished = |eat: &mut dyn FnMut(&str), tracks: &[FinishedTrack]| {
        for tr in tracks {
            finished += 1;
            let traj = trajx_track::finalise(tr, &fin).unwrap();
            eat(&serde_json::to_string(&traj).unwrap());
        }
    };
    for f in box_stream(&c) {
        let out = tracker
            .process(&stream_camera_frame(&f, c.noise_px))
            .unwrap();
        eat(&format!("{out:?}"));
        on_finished(&mut eat, &out.finished);
    }
    let rest = tracker.finish_all();
    eat(&format!("{rest:?}"));
    on_finished(&mut eat, &rest);
    (h, finished)
}

/// Measurement `k` of the RTS row (30 Hz, a vehicle at 25 m/s with a weave; the Python side
/// uses the same formula).
fn rts_measurement(k: usize) -> [f64; 2] {
    let kf = k as f64;
    [
        10.0 + 25.0 * kf / 30.0 + 0.5 * (1.7 * kf).sin(),
        3.0 + 0.3 * (2.3 * kf).cos(),
    ]
}

/// Forward Kalman filter (constant velocity, q = 2 m^2/s^3, R = diag(0.25, 0.04) m^2) over `n`
/// measurements at 30 Hz (`trajx_track::filter_positions`, as filterpy's `batch_filter`; the
/// measurements built before the clock, as on the Python side), then the RTS smoother: seconds
/// per pass (median of `reps` passes) and the smoothed x of the second sample (the first
/// filtered one; the report prints filterpy's).
fn rts(n: usize, reps: usize) -> (f64, f64) {
    let z: Vec<[f64; 2]> = (0..n).map(rts_measurement).collect();
    let model = CvModel::default();
    let fixes: Vec<PositionFix> = z
        .iter()
        .enumerate()
        .skip(1)
        .map(|(k, zk)| PositionFix {
            t: Timestamp::from_nanos(i64::try_from(k).unwrap() * 33_333_333),
            position_m: *zk,
            position_cov: [[0.25, 0.0], [0.0, 0.04]],
        })
        .collect();
    let mut times = Vec::with_capacity(reps);
    let mut first = f64::NAN;
    for _ in 0..reps {
        let start = Instant::now();
        let prior = FilterStep {
            t: Timestamp::EPOCH,
            dt_secs: 0.0,
            sensor: SensorId(1),
            filtered: Gaussian {
                x: StateVec::new(z[0][0], z[0][1], 0.0, 0.0),
                p: StateMat::from_diagonal(&StateVec::new(0.25, 0.04, 400.0, 400.0)),
            },
            kind: SampleKind::Measured,
            sensors: Sensors::CAMERA,
            observation: None,
        };
        let steps = filter_positions(&model, &prior, &fixes).unwrap();
        let track = FinishedTrack::from_steps(TrackId(1), model, steps);
        let smoothed = smooth(&track).unwrap();
        times.push(start.elapsed().as_secs_f64());
        first = std::hint::black_box(smoothed)[1].smoothed.x[0];
    }
    times.sort_by(f64::total_cmp);
    (times[times.len() / 2], first)
}

/// The geometry rows' inputs (those of crates/trajx-geometry/benches/geometry.rs and its
/// OpenCV script): a road_from_image homography, a 1920x1080 camera with k1-k3, p1, p2, and
/// a 1000 x 1000 grid of pixels.
fn geometry_inputs() -> (Homography, CameraModel, Vec<[f64; 2]>) {
    let h = Homography::from_matrix([
        [0.0123, -0.0021, 3.1],
        [0.0004, -0.0951, 101.0],
        [0.00002, -0.0021, 1.0],
    ])
    .unwrap();
    let cam = CameraModel::new(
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
    .unwrap();
    let pts = (0..1_000_000usize)
        .map(|i| [(i % 1000) as f64 * 1.92, (i / 1000) as f64 * 1.08])
        .collect();
    (h, cam, pts)
}

/// Median seconds of `reps` calls of `f`.
fn median_secs(reps: usize, mut f: impl FnMut()) -> f64 {
    let mut times: Vec<f64> = (0..reps)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(workload) = args.first().filter(|a| !a.starts_with('-')) else {
        usage();
        return;
    };
    let arg = |i: usize| args.get(i).map(String::as_str).unwrap_or_default();
    let reps: usize = std::env::var("REPORT_REPS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(1);
    for _ in 0..reps {
        let (secs, items): (f64, f64) = match workload.as_str() {
            "mcap-trajx" => {
                let (secs, bytes) = mcap_trajx(arg(1).parse().unwrap(), arg(2));
                (secs, bytes as f64)
            }
            "mcap-bare" => {
                let (secs, bytes) = mcap_bare(arg(1).parse().unwrap(), arg(2));
                (secs, bytes as f64)
            }
            "mcap-json" => {
                // the JSON of camera frame I, for the Python side's same-bytes check
                let f = detection_frame(arg(1).parse().unwrap());
                println!("{}", serde_json::to_string(&f).unwrap());
                return;
            }
            "encode" => {
                let (secs, bytes) = encode(
                    arg(1),
                    arg(2),
                    arg(3).parse().unwrap(),
                    arg(4),
                    arg(5) == "keep",
                );
                (secs, bytes as f64)
            }
            "encode-dump" => {
                let i: usize = arg(2).parse().unwrap();
                let json = match arg(1) {
                    "tracks" => {
                        serde_json::to_string(&trajx_benches::encoding::track_states(i, 20))
                    }
                    _ => serde_json::to_string(&trajx_benches::encoding::trajectory(i, 250)),
                };
                println!("{}", json.unwrap());
                return;
            }
            "detect" => detect(arg(1), arg(2).parse().unwrap(), arg(3)),
            "gen-stream" => {
                gen_stream(
                    arg(1).parse().unwrap(),
                    arg(2).parse().unwrap(),
                    arg(3).parse().unwrap(),
                    arg(4),
                );
                return;
            }
            "track-fusion" => {
                let (secs, live) = track_fusion(
                    arg(1).parse().unwrap(),
                    arg(2).parse().unwrap(),
                    arg(3).parse().unwrap(),
                    args.get(4).map_or(1, |r| r.parse().unwrap()),
                );
                (secs, live as f64)
            }
            "track-fusion-digest" => {
                let (digest, finished) = track_fusion_digest(
                    arg(1).parse().unwrap(),
                    arg(2).parse().unwrap(),
                    arg(3).parse().unwrap(),
                );
                println!("{{\"digest\": \"{digest:016x}\", \"finished\": {finished}}}");
                return;
            }
            "rts" => rts(arg(1).parse().unwrap(), arg(2).parse().unwrap()),
            "homography" => {
                let (h, _, pts) = geometry_inputs();
                let mut out = Vec::with_capacity(pts.len());
                let secs = median_secs(arg(1).parse().unwrap(), || {
                    h.apply_many(std::hint::black_box(&pts), &mut out);
                });
                (secs, out[123_456][0])
            }
            "undistort" => {
                // the round-trip residual (re-distorted output against the input) as the
                // second figure, pixels (max over the points)
                let (_, cam, pts) = geometry_inputs();
                let cfg = UndistortConfig::default();
                let mut out = Vec::with_capacity(pts.len());
                let secs = median_secs(arg(1).parse().unwrap(), || {
                    std::hint::black_box(cam.undistort_pixels(&pts, &cfg, &mut out));
                });
                let residual = pts
                    .iter()
                    .zip(&out)
                    .map(|(p, q)| {
                        let d = cam.distort_pixel(*q);
                        (d[0] - p[0]).hypot(d[1] - p[1])
                    })
                    .filter(|r| r.is_finite())
                    .fold(0.0, f64::max);
                (secs, residual)
            }
            other => {
                usage();
                panic!("unknown workload {other}");
            }
        };
        println!(r#"{{"workload": "{workload}", "secs": {secs}, "value": {items}}}"#);
    }
}
