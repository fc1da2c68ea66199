//! The daemon's live Foxglove WebSocket, seen by a real viewer: the in-process daemon on port-0
//! sockets (`[output] foxglove_ws = "127.0.0.1:0"`), a Python client speaking
//! `foxglove.websocket.v1` (`scripts/foxglove_ws_client.py`, PyPI `websockets`) connected and
//! subscribed, then the simulator's short merge scene streamed in virtual time (the clock is
//! paused once the viewer has subscribed: no wall-clock sleep or deadline).
//!
//! - A viewer that reads gets every trajectory and every tracker step's scene the file gets
//!   (the daemon encodes them for the viewers itself), byte for byte, each valid against
//!   the schema its channel advertised (the file's) and, for the Foxglove scene, against npm's
//!   `@foxglove/schemas`.
//! - A viewer that subscribes to everything and never reads does not hold up the tracker or the
//!   writer: every trajectory is still in the file, nothing else is dropped, and its dropped
//!   messages are counted.
//! - While the recording is stopped (a full disk, `DiskFullSwitch`), the viewer still gets the
//!   tracks, the trajectories and the daemon's `/diagnostics`, which say so (`log.recording`
//!   0), although the file gets none of them then; what the file does get, the viewer gets
//!   once.

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

mod common;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::sync::Arc;
use std::thread::JoinHandle;

use trajx_daemon::{RunSummary, SiteConfig};
use trajx_log::{DiskFullSwitch, FileSystem, LogReader, LogStorage};
use trajx_sim::SimEvent;

#[path = "common/live.rs"]
mod live;

fn client(args: &[&str]) -> (Child, BufReader<ChildStdout>) {
    let py = trajx_core::support::test_python().expect("the test Python (make setup)");
    let mut child = Command::new(py)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/foxglove_ws_client.py"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let stdout = BufReader::new(child.stdout.take().unwrap());
    (child, stdout)
}

/// Waits (on a blocking thread) until the viewer says it has subscribed.
async fn subscribed(mut stdout: BufReader<ChildStdout>) -> BufReader<ChildStdout> {
    tokio::task::spawn_blocking(move || {
        let mut line = String::new();
        while line.trim() != "subscribed" {
            line.clear();
            assert!(
                stdout.read_line(&mut line).unwrap() > 0,
                "the viewer ended before it subscribed"
            );
        }
        stdout
    })
    .await
    .unwrap()
}

/// A live run with a viewer started by `start` (given the WebSocket URL and the recording's
/// folder) and subscribed before the scene is streamed, `edit` applied to every event sent;
/// returns the summary, the recording's folder and the viewer.
async fn run_with_viewer(
    cfg_edit: impl FnOnce(&mut SiteConfig),
    storage: Arc<dyn LogStorage>,
    edit: impl FnMut(&mut SimEvent),
    start: impl FnOnce(&str, &str) -> (Child, BufReader<ChildStdout>),
) -> (RunSummary, tempfile::TempDir, Child, JoinHandle<String>) {
    let mut daemon = live::start(&common::merge_short(), storage, |cfg| {
        cfg.output.foxglove_ws = Some("127.0.0.1:0".parse().unwrap());
        cfg_edit(cfg);
    })
    .await;
    let url = format!("ws://{}", daemon.ready.foxglove_ws.unwrap());
    let mcap_dir = daemon.dir.path().join("live");
    let (child, stdout) = start(&url, mcap_dir.to_str().unwrap());
    let mut stdout = subscribed(stdout).await;
    // what the viewer prints is read as it comes: a viewer blocked on a full pipe would stop
    // reading its socket, and the daemon's shutdown would wait for it
    let output = std::thread::spawn(move || {
        let mut text = String::new();
        std::io::Read::read_to_string(&mut stdout, &mut text).unwrap();
        text
    });
    // virtual time from here: the scene streams as fast as the daemon takes it, and ends
    // once every task is idle (the daemon has taken every datagram)
    tokio::time::pause();
    let streamed = daemon.stream(edit).await;
    assert!(streamed.radar_datagrams > 500 && streamed.camera_frames > 500);
    // real time again for the viewers' close
    tokio::time::resume();
    let (summary, dir, _) = daemon.stop().await;
    (summary, dir, child, output)
}

/// The viewer settings of a run: a viewer's queue and its close grace.
fn viewer_queue(queue_messages: usize, close_grace_secs: f64) -> impl FnOnce(&mut SiteConfig) {
    move |cfg| {
        cfg.output.foxglove_ws_queue_messages = queue_messages;
        cfg.output.foxglove_ws_close_grace_secs = close_grace_secs;
    }
}

fn file_trajectories(files: &[PathBuf]) -> u64 {
    let log = LogReader::open_all(files).unwrap();
    assert!(log.recovery().complete, "{:?}", log.recovery());
    let mut n = 0;
    for r in log.trajectories() {
        r.unwrap();
        n += 1;
    }
    n
}

#[tokio::test]
async fn a_viewer_gets_every_trajectory_the_file_gets() {
    let schemas =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tools/foxglove-schemas/jsonschema");
    assert!(
        schemas.join("SceneUpdate.json").exists(),
        "npm's @foxglove/schemas are missing in {}: run `make setup` (needs npm)",
        schemas.display()
    );
    let schema_dir = schemas.to_str().unwrap().to_owned();
    // the viewer reads as it comes: it never falls a whole queue behind
    let (summary, _dir, mut child, output) = run_with_viewer(
        viewer_queue(1000, 600.0),
        FileSystem::shared(),
        |_| {},
        |url, mcap_dir| {
            client(&[
                "read",
                url,
                mcap_dir,
                &schema_dir,
                "/trajectories",
                "/foxglove/trajectories",
                "/foxglove/tracks",
            ])
        },
    )
    .await;
    let files = summary.files.clone();
    let report = output.join().unwrap();
    let status = child.wait().unwrap();
    let report: serde_json::Value = serde_json::from_str(&report)
        .unwrap_or_else(|e| panic!("the viewer's report is not JSON ({e}): {report}"));
    assert_eq!(report["errors"], serde_json::json!([]), "{report}");
    assert!(status.success(), "{report}");
    let n = file_trajectories(&files);
    assert!(n >= 5, "the scene should have traffic: {n} trajectories");
    assert_eq!(n, summary.stats.trajectories);
    assert_eq!(report["received"]["/trajectories"], n, "{report}");
    assert_eq!(report["received"]["/foxglove/trajectories"], n, "{report}");
    assert_eq!(summary.foxglove_ws_drops, 0);
}

#[tokio::test]
async fn a_viewer_that_never_reads_does_not_hold_up_tracking() {
    // a small queue and no grace: the stalled viewer overflows at once and is not waited for
    let (summary, _dir, mut child, _output) = run_with_viewer(
        viewer_queue(8, 0.0),
        FileSystem::shared(),
        |_| {},
        |url, _| client(&["stall", url]),
    )
    .await;
    let files = summary.files.clone();
    drop(child.stdin.take());
    assert!(child.wait().unwrap().success());
    assert!(
        summary.foxglove_ws_drops > 0,
        "the stalled viewer's drops are counted"
    );
    assert_eq!(
        (summary.channel_drops, summary.log_drops),
        (0, 0),
        "the tracker and the writer lost nothing"
    );
    let n = file_trajectories(&files);
    assert!(n >= 5, "the scene should have traffic: {n} trajectories");
    assert_eq!(
        n, summary.stats.trajectories,
        "every trajectory is in the file"
    );
}

#[tokio::test]
async fn while_the_disk_is_full_the_viewer_gets_tracks_trajectories_and_diagnostics() {
    let disk = DiskFullSwitch::new();
    let switch = disk.clone();
    // full from 15 s into the scene to the end: recording stops, and every new file tried
    // (the next record, with no delay) fails too
    let mut t0 = None;
    let (summary, dir, mut child, output) = run_with_viewer(
        |cfg| {
            cfg.output.retry_initial_secs = 0.0;
            cfg.output.retry_max_secs = 0.0;
            // room for every message: a viewer slower than the virtual-time stream (a loaded
            // host) must not miss any
            viewer_queue(1 << 16, 600.0)(cfg);
        },
        Arc::new(disk.clone()),
        |ev| {
            if ev.t.secs_since(*t0.get_or_insert(ev.t)) >= 15.0 {
                switch.set_full(true);
            }
        },
        |url, _| {
            let topics = ["/diagnostics", "/tracks", "/trajectories"];
            client(&[&["print", url][..], &topics].concat())
        },
    )
    .await;
    let viewer: Vec<serde_json::Value> = output
        .join()
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert!(child.wait().unwrap().success(), "each message valid");
    assert!(disk.refused() > 0 && summary.log_stopped_drops > 0);
    assert_eq!(summary.foxglove_ws_drops, 0);
    // the disk is still full at shutdown: the file it filled up under cannot be finished, and
    // says so
    assert_eq!(summary.unfinished_files.len(), 1, "{summary:?}");
    assert!(summary.salvaged.is_empty() && summary.salvage_failures >= 1);
    // the file's messages on `topic` and the viewer's: log times (the file the disk filled
    // up under is unfinished, and not in the summary's files)
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir.path().join("live"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    // (the failed salvage removed its hidden file)
    assert_eq!(files, summary.unfinished_files);
    let log = LogReader::open_all(&files).unwrap();
    let in_file = |topic: &str| -> Vec<u64> { log.topic(topic).map(|m| m.log_time_ns).collect() };
    let seen = |topic: &str| -> Vec<u64> {
        viewer
            .iter()
            .filter(|m| m["topic"] == topic)
            .map(|m| m["log_time_ns"].as_u64().unwrap())
            .collect()
    };

    // the tracks: every step the file got, once each, and the steps after it stopped
    let (file_tracks, seen_tracks) = (in_file("/tracks"), seen("/tracks"));
    // (the file's last step, not its last message: `/diagnostics` is stamped with the newest
    // sensor time, ahead of the ordering window that releases the steps)
    let last_step = file_tracks.last().copied().unwrap_or(0);
    let (before, after): (Vec<u64>, Vec<u64>) = seen_tracks.iter().partition(|&&t| t <= last_step);
    assert_eq!(before, file_tracks, "each step the file got, sent once");
    let stopped_secs = after
        .first()
        .zip(after.last())
        .map_or(0.0, |(a, b)| (b - a) as f64 * 1e-9);
    println!(
        "/tracks: file {}, viewer {} ({} after the file's last step, over {stopped_secs:.1} s)",
        file_tracks.len(),
        seen_tracks.len(),
        after.len()
    );
    assert!(
        after.len() >= 100 && stopped_secs >= 10.0,
        "{} track steps over {stopped_secs} s reached the viewer while recording was stopped",
        after.len()
    );
    // the trajectories: every one the tracker finished, the file only those before the disk
    // filled
    let (file_traj, seen_traj) = (in_file("/trajectories"), seen("/trajectories"));
    println!(
        "/trajectories: file {}, viewer {}",
        file_traj.len(),
        seen_traj.len()
    );
    assert_eq!(seen_traj.len() as u64, summary.stats.trajectories);
    assert!(file_traj.len() < seen_traj.len());
    assert!(seen_traj.starts_with(&file_traj));

    // the diagnostics: (log time, gauge log.recording: 1 recording, 0 stopped)
    let file: Vec<(u64, f64)> = log
        .diagnostics()
        .map(|d| {
            let d = d.unwrap();
            (
                u64::try_from(d.t.as_nanos()).unwrap(),
                d.gauges["log.recording"],
            )
        })
        .collect();
    let seen: Vec<(u64, f64)> = viewer
        .iter()
        .filter(|m| m["topic"] == "/diagnostics")
        .map(|m| {
            let gauge = m["message"]["gauges"]["log.recording"].as_f64();
            (m["log_time_ns"].as_u64().unwrap(), gauge.unwrap())
        })
        .collect();
    println!("viewer {seen:?}\nfile {file:?}");
    // while it was stopped the viewer heard so, and the file could not
    let stopped = seen.iter().filter(|(_, g)| *g == 0.0).count();
    assert!(stopped >= 3, "{stopped} reports said recording stopped");
    assert!(file.iter().all(|(_, g)| *g == 1.0), "{file:?}");
    // and the viewer got every report the file got, once
    for report in &file {
        let n = seen.iter().filter(|r| *r == report).count();
        assert_eq!(n, 1, "{report:?} sent to the viewer {n} times");
    }
}
