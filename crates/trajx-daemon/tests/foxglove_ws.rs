//! The daemon's live Foxglove WebSocket, seen by a real viewer: the in-process daemon on port-0
//! sockets (`[output] foxglove_ws = "127.0.0.1:0"`), a Python client speaking
//! `foxglove.websocket.v1` (`scripts/foxglove_ws_client.py`, PyPI `websockets`) connected and
//! subscribed, then the simulator's short merge scene streamed in virtual time (the clock is
//! paused once the viewer has subscribed: no wall-clock sleep or deadline).
//!
//! - A viewer that reads gets every trajectory the file gets, byte for byte, each valid against
//!   the schema its channel advertised (the file's) and, for the Foxglove scene, against npm's
//!   `@foxglove/schemas`.
//! - A viewer that subscribes to everything and never reads does not hold up the tracker or the
//!   writer: every trajectory is still in the file, nothing else is dropped, and its dropped
//!   messages are counted.

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

mod common;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::Duration;

use tokio_util::sync::CancellationToken;
use trajx_daemon::RunSummary;
use trajx_daemon::sim::{site_config, stream_scene};
use trajx_log::LogReader;
use trajx_sim::Simulation;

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

/// A live run with a viewer started by `start` (given the WebSocket URL) and subscribed
/// before the scene is streamed; returns the summary, the recording and the viewer.
async fn run_with_viewer(
    dir: &Path,
    queue_messages: usize,
    close_grace_secs: f64,
    start: impl FnOnce(&str) -> (Child, BufReader<ChildStdout>),
) -> (RunSummary, Vec<PathBuf>, Child, BufReader<ChildStdout>) {
    let mut sim = Simulation::new(&common::merge_short()).unwrap();
    let mut cfg = site_config(sim.site(), dir);
    cfg.output.foxglove_ws = Some("127.0.0.1:0".parse().unwrap());
    cfg.output.foxglove_ws_queue_messages = queue_messages;
    cfg.output.foxglove_ws_close_grace_secs = close_grace_secs;
    let stop = CancellationToken::new();
    let (ready_tx, ready_rx) = tokio::sync::oneshot::channel();
    let daemon = tokio::spawn(trajx_daemon::run(cfg, stop.clone(), Some(ready_tx)));
    let ready = ready_rx.await.unwrap();
    let url = format!("ws://{}", ready.foxglove_ws.unwrap());
    let (child, stdout) = start(&url);
    let stdout = subscribed(stdout).await;
    // virtual time from here: the scene streams as fast as the daemon takes it
    tokio::time::pause();
    let streamed = stream_scene(&mut sim, &ready, 1.0).await.unwrap();
    assert!(streamed.radar_datagrams > 500 && streamed.camera_frames > 500);
    // ends once every task is idle: the daemon has taken every datagram
    tokio::time::sleep(Duration::from_secs(1)).await;
    // real time again for the viewers' close
    tokio::time::resume();
    stop.cancel();
    let summary = daemon.await.unwrap().unwrap();
    let files = summary.files.clone();
    (summary, files, child, stdout)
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
    let dir = tempfile::tempdir().unwrap();
    let schemas =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tools/foxglove-schemas/jsonschema");
    assert!(
        schemas.join("SceneUpdate.json").exists(),
        "npm's @foxglove/schemas are missing in {}: run `make setup` (needs npm)",
        schemas.display()
    );
    let mcap_dir = dir.path().to_str().unwrap().to_owned();
    let schema_dir = schemas.to_str().unwrap().to_owned();
    // the viewer reads as it comes: it never falls a whole queue behind
    let (summary, files, mut child, mut stdout) = run_with_viewer(dir.path(), 1000, 600.0, |url| {
        client(&[
            "read",
            url,
            &mcap_dir,
            &schema_dir,
            "/trajectories",
            "/foxglove/trajectories",
        ])
    })
    .await;
    let mut report = String::new();
    std::io::Read::read_to_string(&mut stdout, &mut report).unwrap();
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
    let dir = tempfile::tempdir().unwrap();
    // a small queue and no grace: the stalled viewer overflows at once and is not waited for
    let (summary, files, mut child, _stdout) =
        run_with_viewer(dir.path(), 8, 0.0, |url| client(&["stall", url])).await;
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
