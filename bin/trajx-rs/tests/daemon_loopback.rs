//! The daemon as a user runs it: a real `trajx-rs run` process on loopback UDP, fed by
//! `trajx-rs sim stream` with the simulator's ARS548 datagrams and camera detection frames,
//! stopped with SIGTERM; then the recording is checked and replayed.

#![allow(clippy::unwrap_used)] // test code: a failed step should stop the test

mod support;

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use trajx_core::Trajectory;
use trajx_sim::VehicleTruth;

fn exe() -> &'static str {
    env!("CARGO_BIN_EXE_trajx-rs")
}

fn scenario() -> PathBuf {
    trajx_core::support::fixture("scenarios/merge_short.toml")
}

fn trajectories(files: &[PathBuf]) -> Vec<Trajectory> {
    let mut out = Vec::new();
    for f in files {
        let log = trajx_log::LogReader::open(f).unwrap();
        assert!(
            log.recovery().complete,
            "{} is incomplete: {:?}",
            f.display(),
            log.recovery()
        );
        out.extend(log.trajectories().map(|r| r.unwrap().trajectory));
    }
    out
}

/// Mean distance between a trajectory and the truth over the truth's samples in the zone that
/// the trajectory covers, and the share of those samples it covers.
fn fit(tr: &Trajectory, truth: &VehicleTruth) -> (f64, f64) {
    let zone: Vec<_> = truth
        .samples
        .iter()
        .filter(|s| (35.0..=135.0).contains(&s.position_m[0]))
        .collect();
    let mut sum = 0.0;
    let mut n = 0usize;
    for s in &zone {
        if let Some(p) = tr.interpolate(s.t) {
            sum += (p.position_m[0] - s.position_m[0]).hypot(p.position_m[1] - s.position_m[1]);
            n += 1;
        }
    }
    if n == 0 || zone.is_empty() {
        return (f64::INFINITY, 0.0);
    }
    #[allow(clippy::cast_precision_loss)]
    (sum / n as f64, n as f64 / zone.len() as f64)
}

/// A vehicle id, its matching trajectories `(track id, mean distance m, coverage)`, how many
/// cover over 90 % and over 50 % of it.
type VehicleMatch = (u64, Vec<(u64, f64, f64)>, usize, usize);

struct LiveRun {
    dir: tempfile::TempDir,
    files: Vec<PathBuf>,
    live: Vec<Trajectory>,
    crossed: Vec<VehicleTruth>,
}

/// Starts `trajx-rs run` on the scenario's site, streams the scene into it with
/// `trajx-rs sim stream`, stops it with SIGTERM and reads its recording back.
fn live_run() -> LiveRun {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("site.toml");
    let rec = dir.path().join("rec");
    let ready = dir.path().join("ready.json");
    let truth = dir.path().join("truth.json");
    let ok = Command::new(exe())
        .args(["sim", "config", "--scenario"])
        .arg(scenario())
        .arg("--out")
        .arg(&cfg)
        .arg("--mcap-dir")
        .arg(&rec)
        .status()
        .unwrap();
    assert!(ok.success());

    let mut daemon = Command::new(exe())
        .args(["--log", "warn", "run", "--config"])
        .arg(&cfg)
        .arg("--ready-file")
        .arg(&ready)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while !ready.exists() {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "daemon did not become ready"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let ok = Command::new(exe())
        .args([
            "--log",
            "warn",
            "sim",
            "stream",
            "--speed",
            "10",
            "--scenario",
        ])
        .arg(scenario())
        .arg("--ready")
        .arg(&ready)
        .arg("--truth")
        .arg(&truth)
        .status()
        .unwrap();
    assert!(ok.success());
    std::thread::sleep(Duration::from_millis(300));
    let ok = Command::new("kill")
        .arg("-TERM")
        .arg(daemon.id().to_string())
        .status()
        .unwrap();
    assert!(ok.success());
    let status = daemon.wait().unwrap();
    assert!(status.success(), "daemon exited with {status}");

    // the recording is complete and holds one trajectory per vehicle that crossed the view
    let files = support::files_with_extension(&rec, "mcap");
    assert!(!files.is_empty(), "no recording in {}", rec.display());
    let live = trajectories(&files);
    let truth: Vec<VehicleTruth> =
        serde_json::from_str(&std::fs::read_to_string(&truth).unwrap()).unwrap();
    let crossed: Vec<VehicleTruth> = truth
        .into_iter()
        .filter(|v| {
            let xs: Vec<f64> = v.samples.iter().map(|s| s.position_m[0]).collect();
            xs.iter().any(|&x| x > 130.0) && xs.iter().any(|&x| x < 40.0)
        })
        .collect();
    assert!(
        crossed.len() >= 5,
        "the scene should have traffic: {} crossed",
        crossed.len()
    );
    LiveRun {
        dir,
        files,
        live,
        crossed,
    }
}

/// For each vehicle that crossed the view: the trajectories that follow it (mean distance
/// under 2 m over more than 10 % of its visible part), and how many cover over 90 % and over
/// 50 % of it.
fn matches(run: &LiveRun) -> Vec<VehicleMatch> {
    run.crossed
        .iter()
        .map(|v| {
            let matched: Vec<(u64, f64, f64)> = run
                .live
                .iter()
                .map(|t| {
                    let (d, c) = fit(t, v);
                    (t.track_id.0, d, c)
                })
                .filter(|(_, d, c)| *d < 2.0 && *c > 0.1)
                .collect();
            let covering = matched.iter().filter(|(_, _, c)| *c > 0.9).count();
            let most = matched.iter().filter(|(_, _, c)| *c > 0.5).count();
            (v.id, matched, covering, most)
        })
        .collect()
}

/// The daemon survives a real run: SIGTERM ends it cleanly, the recording is complete, every
/// vehicle that crossed the view is followed by one trajectory over most of its visible path
/// (the strict one-trajectory bar is the next test), and replaying the recording reproduces the
/// live trajectories exactly.
#[test]
fn daemon_on_simulated_loopback_scene_then_replay() {
    let run = live_run();
    let lost: Vec<String> = matches(&run)
        .into_iter()
        .filter(|(_, _, _, most)| *most == 0)
        .map(|(id, m, _, _)| format!("vehicle {id}: {m:?}"))
        .collect();
    assert!(
        lost.is_empty(),
        "vehicles without a covering trajectory:\n{}",
        lost.join("\n")
    );
    let (dir, files, live) = (&run.dir, &run.files, &run.live);
    // replay of the recording gives the same trajectories
    let out = dir.path().join("replay");
    let ok = Command::new(exe())
        .args(["--log", "warn", "replay", "--out"])
        .arg(&out)
        .args(files)
        .status()
        .unwrap();
    assert!(ok.success());
    let replayed = trajectories(&support::files_with_extension(&out, "mcap"));
    assert_eq!(replayed.len(), live.len());
    assert_eq!(&replayed, live, "replay differs from the live run");

    // Any configuration value can be overridden for a replay: resampling the finished
    // trajectories at 10 Hz keeps the tracks and puts every sample on a 0.1 s grid.
    let out = dir.path().join("replay-10hz");
    let ok = Command::new(exe())
        .args([
            "--log",
            "warn",
            "replay",
            "--set",
            "finalise.resample_hz=10",
            "--out",
        ])
        .arg(&out)
        .args(files)
        .status()
        .unwrap();
    assert!(ok.success());
    let resampled = trajectories(&support::files_with_extension(&out, "mcap"));
    assert_eq!(resampled.len(), live.len());
    for tr in &resampled {
        for w in tr.points.windows(2) {
            let dt = w[1].t.secs_since(w[0].t);
            assert!(
                (dt - 0.1).abs() < 1e-6,
                "track {:?}: step {dt} s",
                tr.track_id
            );
        }
    }
    assert_ne!(&resampled, live);
    // A bad override is refused before anything runs, naming the key.
    let bad = Command::new(exe())
        .args([
            "--log",
            "warn",
            "replay",
            "--set",
            "tracker.keep_alive_secs=-2",
            "--out",
        ])
        .arg(dir.path().join("replay-bad"))
        .args(files)
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("keep_alive_secs"), "{err}");
}

/// The bar: every vehicle that crossed the view has exactly one trajectory, and no
/// trajectory is split.
#[test]
fn every_crossing_vehicle_has_exactly_one_trajectory() {
    let run = live_run();
    let failures: Vec<String> = matches(&run)
        .into_iter()
        .filter(|(_, m, covering, _)| m.len() != 1 || *covering != 1)
        .map(|(id, m, _, _)| format!("vehicle {id}: tracks {m:?}"))
        .collect();
    assert!(
        failures.is_empty(),
        "{} of {} vehicles not tracked once:\n{}",
        failures.len(),
        run.crossed.len(),
        failures.join("\n")
    );
}
