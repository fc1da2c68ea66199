//! The recordings a user opens in Foxglove, as they come out of the binary: a live daemon fed by
//! `sim stream` (diagnostics included), its `replay`, a `sim record` and a `demo`, all on the
//! OpenDRIVE scene. For each file, with the PyPI `mcap` reader
//! (`crates/trajx-log/scripts/check_foxglove.py`): every message on every Foxglove channel
//! validates against npm's `@foxglove/schemas` (pinned, installed by `make setup`), the file's
//! time span equals its data's within 1 s, and every `frame_id` resolves through `/tf`, whose
//! root is the map.

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

mod support;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use serde_json::Value;

fn exe() -> &'static str {
    env!("CARGO_BIN_EXE_trajx-rs")
}

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scenario() -> PathBuf {
    trajx_core::support::fixture("scenarios/merge_xodr.toml")
}

fn run(args: &[&str], paths: &[&Path]) {
    let mut c = Command::new(exe());
    c.args(["--log", "error"]).args(args).args(paths);
    let o = c.output().unwrap();
    assert!(
        o.status.success(),
        "trajx-rs {args:?} {paths:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Runs the Foxglove check on `files`; returns its per-file reports.
fn check(files: &[PathBuf]) -> Vec<Value> {
    assert!(!files.is_empty(), "no recording");
    let schemas = workspace().join("tools/foxglove-schemas/jsonschema");
    assert!(
        schemas.join("SceneUpdate.json").exists(),
        "npm's @foxglove/schemas are missing in {}: run `make setup` (needs npm)",
        schemas.display()
    );
    let py = trajx_core::support::test_python().expect("the test Python (make setup)");
    let o = Command::new(py)
        .arg(workspace().join("crates/trajx-log/scripts/check_foxglove.py"))
        .arg(&schemas)
        .args(files)
        .output()
        .unwrap();
    let report: Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|_| {
        panic!(
            "the Foxglove check failed: {}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        )
    });
    let files = report["files"].as_array().unwrap().clone();
    for f in &files {
        assert_eq!(f["errors"], serde_json::json!([]), "{}", f["path"]);
        assert_eq!(f["roots"], serde_json::json!(["map"]), "{}", f["path"]);
        for topic in ["/tf", "/map", "/foxglove/trajectories"] {
            assert!(
                f["counts"][topic].as_u64().unwrap_or(0) > 0,
                "no {topic} in {}",
                f["path"]
            );
        }
    }
    assert!(o.status.success());
    files
}

/// `trajx-rs run` on the scenario's site (health reports every 0.2 s) with its Foxglove
/// WebSocket on port 0 and a viewer (`crates/trajx-daemon/scripts/foxglove_ws_client.py`,
/// PyPI `websockets`) subscribed to the scene, frame tree and map, `sim stream` into it,
/// SIGTERM; returns the recording's files and the viewer's report.
fn live(dir: &Path) -> (Vec<PathBuf>, Value) {
    let cfg = dir.join("site.toml");
    let rec = dir.join("live");
    let ready = dir.join("ready.json");
    let ok = Command::new(exe())
        .args(["--log", "error", "sim", "config", "--scenario"])
        .arg(scenario())
        .arg("--out")
        .arg(&cfg)
        .arg("--mcap-dir")
        .arg(&rec)
        .status()
        .unwrap();
    assert!(ok.success());
    let mut daemon = Command::new(exe())
        .args([
            "--log",
            "error",
            "run",
            "--set",
            "pipeline.health_interval_secs=0.2",
            "--set",
            "output.foxglove_ws=127.0.0.1:0",
            // the viewer must get every message the file gets however slowly it reads on a
            // loaded machine: a queue that never fills, and a close grace that is only a hang
            // guard (the daemon closes once the viewer has taken its queue)
            "--set",
            "output.foxglove_ws_queue_messages=1048576",
            "--set",
            "output.foxglove_ws_close_grace_secs=600",
        ])
        .arg("--config")
        .arg(&cfg)
        .arg("--ready-file")
        .arg(&ready)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    // until the sockets are bound (or the daemon gave up)
    while !ready.exists() {
        assert!(
            daemon.try_wait().unwrap().is_none(),
            "the daemon exited before it was ready"
        );
        std::thread::yield_now();
    }
    // (written in one piece: retried only while a write is under way)
    let ws = loop {
        let text = std::fs::read_to_string(&ready).unwrap();
        if let Ok(v) = serde_json::from_str::<Value>(&text) {
            break v["foxglove_ws"].as_str().unwrap().to_owned();
        }
    };
    let py = trajx_core::support::test_python().expect("the test Python (make setup)");
    let mut viewer = Command::new(py)
        .arg(workspace().join("crates/trajx-daemon/scripts/foxglove_ws_client.py"))
        .arg("read")
        .arg(format!("ws://{ws}"))
        .arg(&rec)
        .arg(workspace().join("tools/foxglove-schemas/jsonschema"))
        .args(["/foxglove/trajectories", "/tf", "/map"])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = std::io::BufReader::new(viewer.stdout.take().unwrap());
    let mut line = String::new();
    while line.trim() != "subscribed" {
        line.clear();
        assert!(
            std::io::BufRead::read_line(&mut out, &mut line).unwrap() > 0,
            "the viewer ended before it subscribed"
        );
    }
    let ok = Command::new(exe())
        .args([
            "--log",
            "error",
            "sim",
            "stream",
            "--speed",
            "15",
            "--scenario",
        ])
        .arg(scenario())
        .arg("--ready")
        .arg(&ready)
        .status()
        .unwrap();
    assert!(ok.success());
    let ok = Command::new("kill")
        .arg("-TERM")
        .arg(daemon.id().to_string())
        .status()
        .unwrap();
    assert!(ok.success());
    assert!(daemon.wait().unwrap().success());
    let mut report = String::new();
    std::io::Read::read_to_string(&mut out, &mut report).unwrap();
    let status = viewer.wait().unwrap();
    let report: Value = serde_json::from_str(&report)
        .unwrap_or_else(|e| panic!("the viewer's report is not JSON ({e}): {report}"));
    assert!(status.success(), "{report}");
    (support::files_with_extension(&rec, "mcap"), report)
}

#[test]
fn live_replay_sim_record_and_demo_open_in_foxglove() {
    let dir = tempfile::tempdir().unwrap();

    // live: the diagnostics are on the data's clock, the wall clock in a field
    let (live_files, viewer) = live(dir.path());
    let reports = check(&live_files);
    // the live viewer got the file's scene, frame tree and map, byte for byte, each message
    // valid against npm's @foxglove/schemas
    assert_eq!(viewer["errors"], serde_json::json!([]), "{viewer}");
    for topic in ["/foxglove/trajectories", "/tf", "/map"] {
        assert!(
            viewer["received"][topic].as_u64().unwrap_or(0) > 0,
            "the viewer got no {topic}: {viewer}"
        );
    }
    assert!(
        reports
            .iter()
            .any(|f| f["counts"]["/diagnostics"].as_u64().unwrap_or(0) > 0),
        "no diagnostics in the live recording"
    );
    for frame in ["setup", "radar/2", "camera/1"] {
        assert!(
            reports[0]["frames"]
                .as_array()
                .unwrap()
                .iter()
                .any(|f| f == frame),
            "{frame} not in /tf: {}",
            reports[0]["frames"]
        );
    }
    let log = trajx_log::LogReader::open(&live_files[0]).unwrap();
    let d = log.diagnostics().next().unwrap().unwrap();
    let wall = d.wall_time.expect("wall-clock time in the diagnostics");
    assert!(
        wall.secs_since(d.t).abs() > 86_400.0,
        "the scenario's clock lies far from the wall clock, {} s",
        wall.secs_since(d.t)
    );

    // replay of the live recording
    let rep = dir.path().join("replay");
    let mut args = vec![rep.as_path()];
    args.extend(live_files.iter().map(PathBuf::as_path));
    run(&["replay", "--out"], &args);
    check(&support::files_with_extension(&rep, "mcap"));

    // sim record, tracked
    let rec = dir.path().join("record");
    run(
        &["sim", "record", "--track", "--out"],
        &[&rec, Path::new("--scenario"), &scenario()],
    );
    check(&support::files_with_extension(&rec, "mcap"));

    // demo (offline: the same pipeline, deterministic)
    let demo = dir.path().join("demo");
    run(
        &["demo", "--offline", "--out"],
        &[&demo, Path::new("--scenario"), &scenario()],
    );
    check(&support::files_with_extension(&demo.join("mcap"), "mcap"));
}
