//! Writer behaviour: a real SIGKILL mid-run, rotation by size and by duration, drop counting.
#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

mod common;

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use trajx_core::Timestamp;
use trajx_log::{LogConfig, LogReader, LogRecord, LogWriter, RawRecord, SendFailure, topics};

// The SIGKILL test prints its measurement on stderr (`--nocapture` shows it).

const CHILD_ENV: &str = "TRAJX_LOG_SIGKILL_CHILD_DIR";

fn wall_now() -> Timestamp {
    let d = SystemTime::now().duration_since(UNIX_EPOCH).unwrap();
    Timestamp::from_nanos(i64::try_from(d.as_nanos()).unwrap())
}

/// The child: logs the real ARS548 list and OTVision frames at 20 Hz each, stamped with the
/// wall clock, and reports every record it queued on stdout, until it is killed.
fn child(dir: &str) {
    let radar = common::ars548_radar_frame();
    let cams = common::otvision_detection_frames();
    let writer = LogWriter::spawn(LogConfig::new(dir)).unwrap();
    let tx = writer.sender();
    let mut out = std::io::stdout().lock();
    writeln!(out, "ready").unwrap();
    out.flush().unwrap();
    for k in 0.. {
        let t = wall_now();
        let mut cam = cams[k % cams.len()].clone();
        cam.t = t;
        for d in &mut cam.detections {
            d.t = t;
        }
        tx.send(LogRecord::Detections(cam), Some(t)).unwrap();
        tx.send(LogRecord::Radar(common::radar_at(&radar, t)), Some(t))
            .unwrap();
        writeln!(out, "sent {}", t.as_nanos()).unwrap();
        out.flush().unwrap();
        std::thread::sleep(Duration::from_millis(50));
    }
    // Never reached: the parent kills us.
    drop(writer);
}

#[test]
fn sigkilled_writer_loses_at_most_about_one_second() {
    if let Ok(dir) = std::env::var(CHILD_ENV) {
        child(&dir);
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut proc = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "sigkilled_writer_loses_at_most_about_one_second",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, dir.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let stdout = proc.stdout.take().unwrap();
    let (line_tx, line_rx) = std::sync::mpsc::channel::<String>();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            if line_tx.send(line).is_err() {
                break;
            }
        }
    });
    // Let the child log 66 frame pairs (about 3.3 s at its 20 Hz): counted from its output,
    // not timed, so a loaded machine only makes it take longer (the receive timeout is a hang
    // guard).
    let sent_time = |l: &str| {
        l.find("sent ")
            .map(|i| l[i + 5..].trim().parse::<i64>().unwrap())
    };
    let mut sent: Vec<i64> = Vec::new();
    while sent.len() < 66 {
        let line = line_rx
            .recv_timeout(Duration::from_secs(600))
            .expect("the child stopped logging");
        sent.extend(sent_time(&line));
    }
    // SIGKILL (what `Child::kill` sends on Unix): no destructor, no flush, no summary.
    proc.kill().unwrap();
    let status = proc.wait().unwrap();
    assert!(!status.success());
    reader.join().unwrap();
    sent.extend(line_rx.try_iter().filter_map(|l| sent_time(&l)));
    let last_sent = *sent.last().unwrap();

    let files: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    let log = LogReader::open(&files[0]).unwrap();
    let rec = log.recovery().clone();
    assert!(
        !rec.complete,
        "a killed writer cannot have written its footer"
    );
    assert!(rec.stopped_by.is_some());
    let last = rec.last_log_time.expect("something was recovered");
    let lost_secs = Timestamp::from_nanos(last_sent).secs_since(last);
    eprintln!(
        "SIGKILL: sent {} frame pairs over {:.2} s, recovered {} messages ({} payload bytes of a \
         {}-byte file), last log time {:.3} s before the last send",
        sent.len(),
        Timestamp::from_nanos(last_sent).secs_since(Timestamp::from_nanos(sent[0])),
        rec.messages,
        rec.message_bytes,
        rec.file_bytes,
        lost_secs
    );
    // "At most about one second": the flush runs every 0.5 s; 1.25 s leaves room for a loaded
    // CI machine (measured 0.25-0.31 s on a busy 2-core box).
    assert!(lost_secs <= 1.25, "lost {lost_secs} s of messages");
    // What was recovered is intact and complete up to `last`: every sent pair up to then.
    let raw: Vec<RawRecord> = log.raw_measurements().collect::<Result<_, _>>().unwrap();
    let radar = common::ars548_radar_frame();
    let recovered_times: std::collections::BTreeSet<i64> =
        raw.iter().map(|r| r.t().as_nanos()).collect();
    for t in sent.iter().filter(|t| **t <= last.as_nanos()) {
        assert!(recovered_times.contains(t), "sent at {t} but not recovered");
    }
    for r in &raw {
        if let RawRecord::Radar(f) = r {
            assert!(*f == common::radar_at(&radar, f.t));
        }
    }
    // pairs are whole, except that a flush may fall between a pair's camera and radar record
    let (cams, radars) = (
        log.topic(topics::CAMERA_DETECTIONS).count(),
        log.topic(topics::RADAR_OBJECTS).count(),
    );
    assert!(
        cams == radars || cams == radars + 1,
        "{cams} camera, {radars} radar"
    );
}

#[test]
fn rotates_by_size_with_predictable_names_and_loses_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = LogConfig::new(dir.path());
    cfg.prefix = "site7".into();
    cfg.max_file_bytes = Some(64 * 1024);
    cfg.chunk_size_bytes = 16 * 1024;
    let writer = LogWriter::spawn(cfg).unwrap();
    let tx = writer.sender();
    let radar = common::ars548_radar_frame();
    let t0 = radar.t;
    let n = 200;
    for k in 0..n {
        tx.send(
            LogRecord::Radar(common::radar_at(&radar, t0.add_nanos(k * 50_000_000))),
            None,
        )
        .unwrap();
    }
    let s = writer.finish().unwrap();
    assert!(s.files.len() >= 3, "{} files", s.files.len());
    let mut total = 0;
    let mut last_end = None;
    for (i, f) in s.files.iter().enumerate() {
        let name = f.path.file_name().unwrap().to_str().unwrap();
        // site7_YYYYMMDDTHHMMSSZ_0000.mcap
        assert!(name.starts_with("site7_"), "{name}");
        assert!(name.ends_with(&format!("_{i:04}.mcap")), "{name}");
        assert_eq!(
            name.len(),
            "site7_".len() + 16 + "_0000.mcap".len(),
            "{name}"
        );
        // Rotated only once the limit is reached, overshooting by at most one chunk (a radar
        // list is one ~20 kB message, so one chunk each here) plus the summary section (the
        // schema again, indexes, statistics).
        let schema = trajx_log::channel_spec(topics::RADAR_OBJECTS)
            .unwrap()
            .schema
            .len() as u64;
        if i + 1 < s.files.len() {
            assert!(f.bytes >= 64 * 1024, "{} bytes", f.bytes);
        }
        assert!(
            f.bytes < 64 * 1024 + 32 * 1024 + schema + 8192,
            "{} bytes",
            f.bytes
        );
        let log = LogReader::open(&f.path).unwrap();
        assert!(log.recovery().complete);
        assert_eq!(log.recovery().messages, f.messages);
        total += f.messages;
        // files follow each other in time
        if let Some(prev) = last_end {
            assert!(f.first_log_time.unwrap() > prev);
        }
        last_end = f.last_log_time;
    }
    assert_eq!(total, u64::try_from(n).unwrap());
    // the recording read as one, in log-time order across its files
    let all = LogReader::open_recording(dir.path(), "site7").unwrap();
    assert_eq!(all.file_recoveries().len(), s.files.len());
    assert!(all.recovery().complete);
    let raw: Vec<RawRecord> = all.raw_measurements().collect::<Result<_, _>>().unwrap();
    assert_eq!(raw.len(), 200);
    for (k, r) in raw.iter().enumerate() {
        assert_eq!(r.t(), t0.add_nanos(i64::try_from(k).unwrap() * 50_000_000));
    }
    let mut names: Vec<_> = s.files.iter().map(|f| f.path.clone()).collect();
    names.sort();
    assert_eq!(
        names,
        s.files.iter().map(|f| f.path.clone()).collect::<Vec<_>>()
    );
}

#[test]
fn rotates_by_duration() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = LogConfig::new(dir.path());
    cfg.max_file_duration_secs = Some(0.3);
    let writer = LogWriter::spawn(cfg).unwrap();
    let tx = writer.sender();
    let cams = common::otvision_detection_frames();
    let start = Instant::now();
    for f in &cams {
        tx.send(LogRecord::Detections(f.clone()), None).unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    let elapsed = start.elapsed().as_secs_f64();
    let s = writer.finish().unwrap();
    // 60 frames over >= 1.2 s of wall time in 0.3 s files (a file opens at the first record
    // after the previous one expired, so the count lies between these bounds).
    let n = s.files.len() as f64;
    assert!(
        n >= (elapsed / 0.3).floor() - 1.0 && n <= (elapsed / 0.3).ceil() + 1.0 && n >= 3.0,
        "{n} files in {elapsed:.2} s"
    );
    assert_eq!(s.files.iter().map(|f| f.messages).sum::<u64>(), 60);
    for f in &s.files {
        let log = LogReader::open(&f.path).unwrap();
        assert!(log.recovery().complete);
    }
}

#[test]
fn try_send_counts_what_it_drops() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = LogConfig::new(dir.path());
    cfg.queue_capacity = 2;
    let writer = LogWriter::spawn(cfg).unwrap();
    let tx = writer.sender();
    let radar = common::ars548_radar_frame();
    let mut refused = 0;
    let n = 2000;
    for k in 0..n {
        let r = LogRecord::Radar(common::radar_at(&radar, radar.t.add_nanos(k)));
        match tx.try_send(r) {
            Ok(()) => {}
            Err(SendFailure::QueueFull) => refused += 1,
            Err(e) => panic!("{e}"),
        }
    }
    assert!(refused > 0, "a 2-record queue never filled in {n} sends");
    assert_eq!(tx.dropped(), refused);
    let clone = tx.clone();
    let s = writer.finish().unwrap();
    assert_eq!(s.dropped_queue_full, refused);
    assert_eq!(s.messages(), u64::try_from(n).unwrap() - refused);
    // after finish, sends fail and are counted
    assert_eq!(
        clone.try_send(LogRecord::Radar(radar.clone())),
        Err(SendFailure::WriterGone)
    );
    assert_eq!(clone.dropped(), refused + 1);
}

#[test]
fn flushes_on_the_timer_and_on_request_while_open() {
    let dir = tempfile::tempdir().unwrap();
    let writer = LogWriter::spawn(LogConfig::new(dir.path())).unwrap();
    let tx = writer.sender();
    let cams = common::otvision_detection_frames();
    tx.send(LogRecord::Detections(cams[0].clone()), None)
        .unwrap();
    // the 0.5 s flush timer closes the chunk while the file stays open (polled, so a loaded
    // machine does not fail the test; the SIGKILL test bounds the delay)
    let start = Instant::now();
    let path = loop {
        std::thread::sleep(Duration::from_millis(100));
        let path = std::fs::read_dir(dir.path())
            .unwrap()
            .next()
            .map(|e| e.unwrap().path());
        if let Some(path) = path
            && LogReader::open(&path).unwrap().recovery().messages == 1
        {
            break path;
        }
        // a hang guard only: the flush delay itself is bounded by the SIGKILL test
        assert!(start.elapsed() < Duration::from_secs(600), "no timer flush");
    };
    let open = LogReader::open(&path).unwrap();
    assert!(!open.recovery().complete);
    // an explicit flush makes everything queued before it readable
    for f in &cams[1..10] {
        tx.send(LogRecord::Detections(f.clone()), None).unwrap();
    }
    writer.flush().unwrap();
    let open = LogReader::open(&path).unwrap();
    assert_eq!(open.recovery().messages, 10);
    let s = writer.finish().unwrap();
    assert!(s.flushes >= 2, "{} flushes", s.flushes);
    assert!(LogReader::open(&path).unwrap().recovery().complete);
}

#[test]
fn dropping_the_writer_only_warns_and_the_thread_still_finishes_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let writer = LogWriter::spawn(LogConfig::new(dir.path())).unwrap();
    let tx = writer.sender();
    tx.send(LogRecord::Radar(common::ars548_radar_frame()), None)
        .unwrap();
    drop(writer);
    // the thread finishes once the last sender is gone
    drop(tx);
    // polled; the deadline is a hang guard only
    let deadline = Instant::now() + Duration::from_secs(600);
    loop {
        let files: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        if let Some(f) = files.first()
            && LogReader::open(f).unwrap().recovery().complete
        {
            assert_eq!(LogReader::open(f).unwrap().recovery().messages, 1);
            break;
        }
        assert!(Instant::now() < deadline, "file never finished");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// An application's own JSON channel is registered with its schema in the file, read back by
/// topic, and may not impersonate one of ours or change its schema; refused records are
/// counted, the rest still arrive.
#[test]
fn custom_channels_carry_their_schema_and_refuse_impostors() {
    use trajx_log::{ChannelSpec, CustomRecord};
    const TRUTH: ChannelSpec = ChannelSpec {
        topic: "/sim/ground_truth",
        schema_name: "example.Truth",
        schema: r#"{"type":"object","required":["id"],"properties":{"id":{"type":"integer"}}}"#,
    };
    let dir = tempfile::tempdir().unwrap();
    let writer = LogWriter::spawn(LogConfig::new(dir.path())).unwrap();
    let tx = writer.sender();
    let radar = common::ars548_radar_frame();
    let custom = |channel: ChannelSpec, id: u32| {
        LogRecord::Custom(CustomRecord {
            channel,
            t: radar.t.add_nanos(i64::from(id)),
            message: serde_json::json!({ "id": id }),
        })
    };
    tx.send(LogRecord::Radar(radar.clone()), None).unwrap();
    for id in 0..3 {
        tx.send(custom(TRUTH, id), None).unwrap();
    }
    let impostor = ChannelSpec {
        topic: topics::RADAR_OBJECTS,
        ..TRUTH
    };
    let other_schema = ChannelSpec {
        schema: r#"{"type":"object"}"#,
        ..TRUTH
    };
    let ours = ChannelSpec {
        topic: "/sim/other",
        schema_name: "trajx.Truth",
        ..TRUTH
    };
    for bad in [impostor, other_schema, ours] {
        tx.send(custom(bad, 9), None).unwrap();
    }
    let s = writer.finish().unwrap();
    assert_eq!(s.rejected, 3);
    let log = LogReader::open(&s.files[0].path).unwrap();
    let ids: Vec<u64> = log
        .topic(TRUTH.topic)
        .map(|m| {
            m.decode::<serde_json::Value>().unwrap()["id"]
                .as_u64()
                .unwrap()
        })
        .collect();
    assert_eq!(ids, [0, 1, 2]);
    let (name, schema) = log.schema(TRUTH.topic).unwrap();
    assert_eq!((name, schema), (TRUTH.schema_name, TRUTH.schema.as_bytes()));
    assert_eq!(
        log.raw_measurements().count(),
        1,
        "our channels are unaffected"
    );
}

/// A message as written: topic, log time, publish time, bytes.
type Message = (String, u64, u64, Vec<u8>);

/// The messages of a recording as written.
fn messages_of(path: &std::path::Path) -> Vec<Message> {
    let log = LogReader::open(path).unwrap();
    assert!(log.recovery().complete, "{}", path.display());
    log.messages()
        .iter()
        .map(|m| {
            (
                m.topic.clone(),
                m.log_time_ns,
                m.publish_time_ns,
                m.data.clone(),
            )
        })
        .collect()
}

/// Writes the same records (raw frames, live tracks with their Foxglove scene, trajectories)
/// with `compress_thread` off and on, in small chunks and files rotated by size.
fn write_both_ways() -> Vec<Vec<Vec<Message>>> {
    let radar = common::ars548_radar_frame();
    let cams = common::otvision_detection_frames();
    let trajectories = common::otvision_utm_trajectories();
    [false, true]
        .into_iter()
        .map(|threaded| {
            let dir = tempfile::tempdir().unwrap();
            let mut cfg = LogConfig::new(dir.path());
            cfg.chunk_size_bytes = 16 * 1024;
            cfg.max_file_bytes = Some(256 * 1024);
            cfg.compress_thread = threaded;
            let w = LogWriter::spawn(cfg).unwrap();
            let tx = w.sender();
            for (k, f) in cams.iter().enumerate() {
                tx.send(LogRecord::Detections(f.clone()), Some(f.t))
                    .unwrap();
                tx.send(LogRecord::Radar(common::radar_at(&radar, f.t)), None)
                    .unwrap();
                if let Some(tr) = trajectories.get(k) {
                    tx.send(
                        LogRecord::Trajectory(trajx_log::TrajectoryRecord::new(tr.clone())),
                        None,
                    )
                    .unwrap();
                }
            }
            let s = w.finish().unwrap();
            assert!(s.files.len() >= 2, "{} files", s.files.len());
            s.files.iter().map(|f| messages_of(&f.path)).collect()
        })
        .collect()
}

#[test]
fn a_compressing_thread_writes_the_same_messages() {
    let both = write_both_ways();
    let total: usize = both[0].iter().map(Vec::len).sum();
    assert!(total > 100, "{total} messages");
    // the same messages in the same files (rotation by size may lag by a batch, so compare
    // the concatenation, in order)
    let flat = |files: &Vec<Vec<_>>| files.iter().flatten().cloned().collect::<Vec<_>>();
    assert!(flat(&both[0]) == flat(&both[1]));
}

/// Writes the real radar list and camera frames, stamped `rounds` times over, with zstd
/// workers `workers` and 4 MiB chunks (two of zstd's 2 MiB jobs at level 1): the file.
fn write_with_zstd_workers(dir: &std::path::Path, workers: u32, rounds: i64) -> std::path::PathBuf {
    let radar = common::ars548_radar_frame();
    let cams = common::otvision_detection_frames();
    let mut cfg = LogConfig::new(dir);
    cfg.chunk_size_bytes = 4 << 20;
    cfg.zstd_workers = workers;
    cfg.compress_thread = true;
    let w = LogWriter::spawn(cfg).unwrap();
    let tx = w.sender();
    let span_ns = cams.last().unwrap().t.as_nanos() - cams[0].t.as_nanos() + 1;
    for round in 0..rounds {
        for f in &cams {
            let mut f = f.clone();
            f.t = Timestamp::from_nanos(f.t.as_nanos() + round * span_ns);
            tx.send(LogRecord::Radar(common::radar_at(&radar, f.t)), None)
                .unwrap();
            tx.send(LogRecord::Detections(f), None).unwrap();
        }
    }
    let s = w.finish().unwrap();
    assert_eq!(s.files.len(), 1);
    s.files[0].path.clone()
}

#[test]
fn zstd_workers_write_the_same_messages_and_python_mcap_reads_them() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    // enough rounds for two full 4 MiB chunks
    let (one, two) = (
        write_with_zstd_workers(a.path(), 0, 24),
        write_with_zstd_workers(b.path(), 2, 24),
    );
    let ours = messages_of(&one);
    let bytes: usize = ours.iter().map(|m| m.3.len()).sum();
    assert!(
        bytes > 12 << 20,
        "{bytes} bytes: too few for several chunks"
    );
    assert!(ours == messages_of(&two), "our reader reads other messages");
    // the workers compressed the chunks apart (other zstd frames), not the writing thread
    assert!(std::fs::read(&one).unwrap() != std::fs::read(&two).unwrap());
    // the PyPI reader: every message of both files, the same (topic, times, crc32 of the data)
    let script = r#"
import sys, zlib
from mcap.reader import make_reader
for path in sys.argv[1:]:
    with open(path, "rb") as f:
        reader = make_reader(f)
        chunks = len(reader.get_summary().chunk_indexes)
        rows = [(c.topic, m.log_time, m.publish_time, zlib.crc32(m.data))
                for _, c, m in reader.iter_messages(log_time_order=False)]
    print(chunks, len(rows), hash(tuple(rows)) & 0xFFFFFFFF, sum(r[3] for r in rows))
"#;
    let out = trajx_core::support::run_test_python(script, [&one, &two]).unwrap();
    let lines: Vec<Vec<usize>> = out
        .lines()
        .map(|l| l.split(' ').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(lines.len(), 2, "{out}");
    assert!(lines[0][0] >= 3, "{out}: chunks");
    assert_eq!(lines[0][1], ours.len(), "{out}");
    let crc_sum: usize = ours.iter().map(|m| crc32fast::hash(&m.3) as usize).sum();
    assert_eq!(lines[0][3], crc_sum, "{out}");
    assert_eq!(lines[0][1..], lines[1][1..], "{out}");
}

#[test]
fn zstd_workers_and_writeback_out_of_range_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = LogConfig::new(dir.path());
    cfg.zstd_workers = 257;
    let e = LogWriter::spawn(cfg).err().unwrap().to_string();
    assert!(e.contains("zstd_workers") && e.contains("257"), "{e}");
    let mut cfg = LogConfig::new(dir.path());
    cfg.writeback_bytes = Some(0);
    let e = LogWriter::spawn(cfg).err().unwrap().to_string();
    assert!(e.contains("writeback_bytes"), "{e}");
    let mut cfg = LogConfig::new(dir.path());
    (cfg.zstd_workers, cfg.writeback_bytes) = (256, Some(1));
    LogWriter::spawn(cfg).unwrap().finish().unwrap();
}

/// A file on disk whose background syncs go to a handle that cannot sync (`/dev/null`:
/// `fdatasync` refuses a character device), as a device that fails them would.
struct FailingSyncFile(std::io::BufWriter<std::fs::File>);

impl Write for FailingSyncFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.write(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush()
    }
}

impl std::io::Seek for FailingSyncFile {
    fn seek(&mut self, to: std::io::SeekFrom) -> std::io::Result<u64> {
        self.0.seek(to)
    }
}

impl trajx_log::LogFile for FailingSyncFile {
    fn sync_all(&mut self) -> std::io::Result<()> {
        trajx_log::LogFile::sync_all(&mut self.0)
    }

    fn sync_handle(&self) -> Option<std::fs::File> {
        std::fs::File::open("/dev/null").ok()
    }
}

#[derive(Debug)]
struct FailingSyncStorage;

impl trajx_log::LogStorage for FailingSyncStorage {
    fn create(
        &self,
        dir: &std::path::Path,
        name: &str,
    ) -> Result<(std::path::PathBuf, Box<dyn trajx_log::LogFile>), trajx_log::LogError> {
        let (path, file) = trajx_log::create_new_log_file(dir, name)?;
        Ok((
            path,
            Box::new(FailingSyncFile(std::io::BufWriter::new(file))),
        ))
    }
}

/// Camera and radar frames written with background syncs every `writeback` bytes.
fn write_with_writeback(
    dir: &std::path::Path,
    writeback: Option<u64>,
    storage: Option<std::sync::Arc<dyn trajx_log::LogStorage>>,
) -> Result<trajx_log::WriteSummary, trajx_log::LogError> {
    let radar = common::ars548_radar_frame();
    let mut cfg = LogConfig::new(dir);
    cfg.chunk_size_bytes = 16 * 1024;
    cfg.writeback_bytes = writeback;
    if let Some(s) = storage {
        cfg.storage = s;
    }
    let w = LogWriter::spawn(cfg).unwrap();
    let tx = w.sender();
    for f in common::otvision_detection_frames() {
        tx.send(LogRecord::Radar(common::radar_at(&radar, f.t)), None)
            .unwrap();
        tx.send(LogRecord::Detections(f), None).unwrap();
    }
    w.finish()
}

#[test]
fn background_syncs_write_the_same_file_and_their_error_is_the_finish_error() {
    let (a, b, c) = (
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
    );
    let plain = write_with_writeback(a.path(), None, None).unwrap();
    let synced = write_with_writeback(b.path(), Some(32 * 1024), None).unwrap();
    assert!(plain.files[0].bytes > 4 * 32 * 1024, "{:?}", plain.files);
    let ours = messages_of(&plain.files[0].path);
    assert!(!ours.is_empty());
    assert!(ours == messages_of(&synced.files[0].path));
    // a sync that fails in the background fails the file when it is finished (the error is
    // reported to the syncing handle only, so it must not be lost)
    let e = write_with_writeback(
        c.path(),
        Some(32 * 1024),
        Some(std::sync::Arc::new(FailingSyncStorage)),
    )
    .unwrap_err();
    assert!(e.to_string().contains("Invalid argument"), "{e}");
    // without background syncs the same storage finishes its file
    let d = tempfile::tempdir().unwrap();
    write_with_writeback(
        d.path(),
        None,
        Some(std::sync::Arc::new(FailingSyncStorage)),
    )
    .unwrap();
}
