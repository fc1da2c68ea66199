//! The Rust side of `make bench-report` (`benches/report/run.py`): one workload per call, timed
//! in wall time, on inputs that the Python side builds the same way.
//!
//! `cargo bench -p trajx-benches --bench report -- <workload> <args...>` prints one JSON line
//! per repetition: `{"workload": ..., "secs": ..., ...}`. Without a workload (as in
//! `cargo bench --workspace`) it prints its usage and exits: the comparisons belong to the
//! report, which runs both sides interleaved, pinned to one core.
//!
//! Workloads:
//! - `mcap-trajx N DIR` / `mcap-bare N DIR`: N camera detection frames (one detection each,
//!   about 200 bytes of JSON, [`trajx_benches::report::detection_frame`]) written to a zstd MCAP
//!   file in DIR, through trajx-log's writer or through the `mcap` crate alone (serde_json into
//!   one reused buffer, same chunk size and compression, no compression threads). Time: from
//!   the writer's creation to the finished file.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use std::collections::BTreeMap;
use std::io::BufWriter;
use std::time::Instant;

use trajx_benches::report::{StreamConfig, box_stream, detection_frame, stream_camera_frame};
use trajx_log::{LogCompression, LogConfig, LogRecord, LogWriter};
use trajx_track::{FusionConfig, FusionTracker, SensorMode};

fn usage() {
    eprintln!(
        "report: the Rust side of `make bench-report`; workloads: mcap-trajx N DIR, mcap-bare N DIR \
         (nothing to do without one)"
    );
}

fn mcap_trajx(n: usize, dir: &str) -> f64 {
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
    secs
}

fn mcap_bare(n: usize, dir: &str) -> f64 {
    let frames: Vec<_> = (0..n).map(detection_frame).collect();
    let sub = tempfile::tempdir_in(dir).unwrap();
    let start = Instant::now();
    let file = std::fs::File::create(sub.path().join("bare.mcap")).unwrap();
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_threads(0)
        .chunk_size(Some(1 << 20))
        .create(BufWriter::with_capacity(256 * 1024, file))
        .unwrap();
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
    for (i, f) in frames.iter().enumerate() {
        buf.clear();
        serde_json::to_writer(&mut buf, f).unwrap();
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
    drop(w);
    start.elapsed().as_secs_f64()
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
fn track_fusion(n: usize, frames: usize, seed: u64) -> (f64, usize) {
    let c = StreamConfig::peers(n, frames, seed);
    let input: Vec<_> = box_stream(&c)
        .iter()
        .map(|f| stream_camera_frame(f, c.noise_px))
        .collect();
    let cfg = FusionConfig {
        mode: SensorMode::CameraOnly,
        ..FusionConfig::default()
    };
    let mut tracker = FusionTracker::new(cfg).unwrap();
    let start = Instant::now();
    for f in &input {
        std::hint::black_box(tracker.process(f).unwrap());
    }
    let secs = start.elapsed().as_secs_f64();
    (secs / frames as f64, tracker.live_count())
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
        let (secs, items) = match workload.as_str() {
            "mcap-trajx" => {
                let n = arg(1).parse().unwrap();
                (mcap_trajx(n, arg(2)), n)
            }
            "mcap-bare" => {
                let n = arg(1).parse().unwrap();
                (mcap_bare(n, arg(2)), n)
            }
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
                );
                (secs, live)
            }
            other => {
                usage();
                panic!("unknown workload {other}");
            }
        };
        println!(r#"{{"workload": "{workload}", "secs": {secs}, "items": {items}}}"#);
    }
}
