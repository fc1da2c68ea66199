//! The offline commands on real third-party data, run as a user runs them.

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use trajx_core::support::shared_data;

fn exe() -> &'static str {
    env!("CARGO_BIN_EXE_trajx-rs")
}

fn run(args: &[&str]) -> Output {
    Command::new(exe())
        .args(["--log", "warn"])
        .args(args)
        .output()
        .unwrap()
}

fn stdout(o: &Output) -> String {
    assert!(
        o.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout.clone()).unwrap()
}

#[test]
fn eval_mot_reproduces_py_motmetrics_on_tud_campus() {
    let gt = shared_data("mot/tud-campus/gt.txt").expect("TUD-Campus ground truth");
    let test = shared_data("mot/tud-campus/test.txt").expect("TUD-Campus results");
    let o = run(&[
        "eval",
        "mot",
        "--json",
        "--gt",
        gt.to_str().unwrap(),
        "--test",
        test.to_str().unwrap(),
    ]);
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    // py-motmetrics' published values for this sequence
    assert!((v["idf1"].as_f64().unwrap() - 0.557659).abs() < 1e-6);
    assert!((v["mota"].as_f64().unwrap() - 0.526462).abs() < 1e-6);
    assert!((v["motp"].as_f64().unwrap() - 0.277201).abs() < 1e-6);
    assert_eq!(v["num_false_positives"], 13);
    assert_eq!(v["num_misses"], 150);
    assert_eq!(v["num_switches"], 7);
}

#[test]
fn transform_reproduces_otvision_utm_coordinates() {
    let dir = tempfile::tempdir().unwrap();
    let pairs = shared_data(
        "mot/otvision-cars-cyclist/Testvideo_Cars-Cyclist_FR20_2020-01-01_00-00-00.otrfpts",
    )
    .expect("OTVision reference points");
    let reference = shared_data("mot/otvision-cars-cyclist/transform/utm-reference.csv")
        .expect("OTVision's transformed detections");
    let text = std::fs::read_to_string(reference).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            [4, 5, 8, 9]
                .iter()
                .map(|&i| c[i].parse().unwrap())
                .collect()
        })
        .collect();
    let input = dir.path().join("px.csv");
    let body: String = rows
        .iter()
        .map(|r| format!("{},{}\n", r[0], r[1]))
        .collect();
    std::fs::write(&input, format!("x_px,y_px\n{body}")).unwrap();
    let out = dir.path().join("utm.csv");
    stdout(&run(&[
        "transform",
        "--pairs",
        pairs.to_str().unwrap(),
        "--input",
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]));
    let got = std::fs::read_to_string(out).unwrap();
    let got: Vec<Vec<f64>> = got
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(got.len(), 475);
    for (g, r) in got.iter().zip(&rows) {
        assert!(
            (g[2] - r[2]).abs() < 0.01 && (g[3] - r[3]).abs() < 0.01,
            "{g:?} vs {r:?}"
        );
    }
}

#[test]
fn track_runs_the_iou_baseline_on_an_otdet_file() {
    let dir = tempfile::tempdir().unwrap();
    let input = shared_data("mot/otvision-cars-cyclist/track/input.detections.json")
        .expect("OTVision detections");
    let out = dir.path().join("res.txt");
    let s = stdout(&run(&[
        "track",
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]));
    assert!(s.contains("tracks kept"), "{s}");
    let lines = std::fs::read_to_string(out).unwrap();
    let ids: std::collections::BTreeSet<&str> = lines
        .lines()
        .map(|l| l.split(',').nth(1).unwrap())
        .collect();
    assert!(ids.len() >= 3, "{} tracks", ids.len());
    // the same as OpenTrafficCam's track file: one `track-id` per kept track
    // (`.json`: the .ottrk layout as plain JSON; `.ottrk` is bz2, see tests/otc.rs)
    let ottrk = dir.path().join("res.json");
    stdout(&run(&[
        "track",
        input.to_str().unwrap(),
        "--out",
        ottrk.to_str().unwrap(),
    ]));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(ottrk).unwrap()).unwrap();
    let dets = v["data"]["detections"].as_array().unwrap();
    assert_eq!(dets.len(), lines.lines().count());
    let ottrk_ids: std::collections::BTreeSet<u64> = dets
        .iter()
        .map(|d| d["track-id"].as_u64().unwrap())
        .collect();
    assert_eq!(ottrk_ids.len(), ids.len());
    assert!(
        v["metadata"]["tracking"]["tracker"]["sigma_iou"]
            .as_f64()
            .is_some()
    );

    // the fusion tracker, camera-only, on the road through OTVision's reference points
    let pairs = shared_data(
        "mot/otvision-cars-cyclist/Testvideo_Cars-Cyclist_FR20_2020-01-01_00-00-00.otrfpts",
    )
    .expect("OTVision reference points");
    let fused = dir.path().join("fused.txt");
    let s = stdout(&run(&[
        "track",
        input.to_str().unwrap(),
        "--tracker",
        "fusion",
        "--pairs",
        pairs.to_str().unwrap(),
        "--out",
        fused.to_str().unwrap(),
    ]));
    let fused_ids: std::collections::BTreeSet<String> = std::fs::read_to_string(fused)
        .unwrap()
        .lines()
        .map(|l| l.split(',').nth(1).unwrap().to_owned())
        .collect();
    // the cars and the cyclist, which OTVision's IoU tracker fragments, come out whole
    assert!(
        !fused_ids.is_empty() && fused_ids.len() <= ids.len(),
        "{s}: {} vs {}",
        fused_ids.len(),
        ids.len()
    );
}

#[test]
fn bad_config_fails_with_the_key_path() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("site.toml");
    std::fs::write(
        &cfg,
        "[output]\ndir = \"out\"\n[[radar]]\nid = 1\nformat = \"ars548\"\nlisten = \"127.0.0.1:0\"\n[tracker]\nkeep_alive_secs = -2.0\n",
    )
    .unwrap();
    let o = run(&["check-config", "--config", cfg.to_str().unwrap()]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("keep_alive_secs"), "{err}");
    assert_eq!(err.matches("error:").count(), 1, "printed once: {err}");
}

/// `check-config` runs what `run` does short of binding sockets (issue 22, finding 5): a site
/// whose map file is missing passes the value checks but exits 1 naming `map.file`; the same
/// site without the map exits 0. The table of bad sites is `trajx-daemon`'s `check_config.rs`.
#[test]
fn check_config_opens_the_referenced_files() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("site.toml");
    let site = format!(
        "[output]\ndir = {:?}\n[[radar]]\nid = 1\nformat = \"ars548\"\nlisten = \"127.0.0.1:0\"\n",
        dir.path().join("out")
    );
    std::fs::write(&cfg, &site).unwrap();
    let o = run(&["check-config", "--config", cfg.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::write(&cfg, format!("{site}[map]\nfile = \"missing.xodr\"\n")).unwrap();
    let o = run(&["check-config", "--config", cfg.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("map.file") && err.contains("missing.xodr"),
        "{err}"
    );
}

#[test]
fn calibrate_camera_agrees_with_opencv_and_writes_a_usable_file() {
    let dir = tempfile::tempdir().unwrap();
    let corners = trajx_core::support::fixture("geometry/checkerboard_opencv.json");
    let out = dir.path().join("cam.toml");
    stdout(&run(&[
        "calibrate",
        "camera",
        "--corners",
        corners.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]));
    let fixture: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&corners).unwrap()).unwrap();
    let cal = trajx_geometry::CameraCalibration::from_toml(&std::fs::read_to_string(&out).unwrap())
        .unwrap();
    let fx_cv = fixture["opencv"]["fx_px"].as_f64().unwrap();
    assert!(
        (cal.model.intrinsics.fx_px - fx_cv).abs() < 1e-2,
        "{} vs {fx_cv}",
        cal.model.intrinsics.fx_px
    );
    let rms_cv = fixture["opencv"]["rms_px"].as_f64().unwrap();
    assert!((cal.rms_reprojection_px.unwrap() - rms_cv).abs() < 1e-4);
}

/// A site with one camera on the OpenTrafficCam clip's view (its footpoints mapped to UTM,
/// shifted near the origin, with OTVision's reference points) and the frame source `source`
/// (TOML keys after `kind = "frames"`), detected with FastestDet. Returns the config path and
/// the recording folder.
fn otvision_camera_site(dir: &Path, source: &str) -> (PathBuf, PathBuf) {
    let refpts = shared_data(
        "mot/otvision-cars-cyclist/Testvideo_Cars-Cyclist_FR20_2020-01-01_00-00-00.otrfpts",
    )
    .expect("OTVision reference points");
    let model = shared_data("detector/FastestDet/FastestDet.onnx").expect("FastestDet");
    let names = shared_data("detector/FastestDet/coco.names").expect("COCO names");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(refpts).unwrap()).unwrap();
    let mut csv = String::from("u_px,v_px,x_m,y_m\n");
    for p in v.as_object().unwrap().values() {
        // UTM shifted near the origin (a local road frame)
        let e = p["lon_utm"].as_f64().unwrap() - 844_000.0;
        let n = p["lat_utm"].as_f64().unwrap() - 5_673_000.0;
        csv.push_str(&format!("{},{},{e},{n}\n", p["x_px"], p["y_px"]));
    }
    std::fs::write(dir.join("pairs.csv"), csv).unwrap();
    let rec = dir.join("rec");
    let cfg = format!(
        "[output]\ndir = {rec:?}\n[[camera]]\nid = 1\nhomography = {{ pairs_csv = \"pairs.csv\", ransac_threshold_m = 1.0 }}\n\
         source = {{ kind = \"frames\", {source}, model = {model:?}, names = {names:?}, score_threshold = 0.4 }}\n"
    );
    let cfg_path = dir.join("site.toml");
    std::fs::write(&cfg_path, cfg).unwrap();
    (cfg_path, rec)
}

/// The one, complete recording file the daemon wrote into `rec`.
fn single_recording(rec: &Path) -> trajx_log::LogReader {
    let files: Vec<_> = std::fs::read_dir(rec)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    let log = trajx_log::LogReader::open(&files[0]).unwrap();
    assert!(log.recovery().complete);
    log
}

/// Vehicle boxes in the camera records of a recording.
fn camera_boxes(records: &[trajx_core::RawRecord]) -> usize {
    records
        .iter()
        .map(|r| match r {
            trajx_core::RawRecord::Camera(f) => f.detections.len(),
            trajx_core::RawRecord::Radar(_) => 0,
        })
        .sum()
}

fn otvision_clip() -> PathBuf {
    shared_data("mot/otvision-cars-cyclist/Testvideo_Cars-Cyclist_FR20_2020-01-01_00-00-00.mp4")
        .expect("the OTVision clip")
}

/// The daemon with a real camera: the OpenTrafficCam clip decoded and detected with FastestDet
/// on ONNX Runtime inside the daemon, its footpoints mapped to UTM with OTVision's reference
/// points, tracked and recorded. The only sensor is a file, so the run ends when the file ends
/// (no `--duration-secs`: however loaded the machine, every frame is recorded).
#[test]
fn daemon_runs_a_video_camera_with_the_onnx_detector() {
    let dir = tempfile::tempdir().unwrap();
    let clip = otvision_clip();
    let (cfg_path, rec) = otvision_camera_site(
        dir.path(),
        &format!("path = {clip:?}, as_fast_as_possible = true"),
    );
    let o = run(&["run", "--config", cfg_path.to_str().unwrap()]);
    let s = stdout(&o);
    assert!(s.contains("trajectories"), "{s}");
    let log = single_recording(&rec);
    let frames: Vec<_> = log.raw_measurements().map(|r| r.unwrap()).collect();
    assert_eq!(
        frames.len(),
        60,
        "every frame of the 3 s clip is detected and recorded"
    );
    let boxes = camera_boxes(&frames);
    assert!(boxes >= 60, "{boxes} vehicle boxes");
    assert!(
        log.trajectories().count() >= 1,
        "the passing cars become trajectories"
    );
}

/// A duration that is not a positive, finite number of seconds is a usage error when the
/// arguments are parsed, before any configuration is read.
#[test]
fn invalid_durations_are_refused_at_parse_time() {
    for bad in ["-1", "0", "NaN", "inf", "soon"] {
        let o = Command::new(exe())
            .args(["run", "--config", "no-such-site.toml"])
            .arg(format!("--duration-secs={bad}"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{bad}: {err}");
        assert!(
            err.contains("--duration-secs") && !err.contains("no-such-site"),
            "{bad}: {err}"
        );
    }
}

/// Without the `live` feature a live camera is refused when the configuration is checked, with
/// the key and how to get the feature.
#[cfg(not(feature = "live"))]
#[test]
fn a_live_camera_needs_the_live_feature() {
    let dir = tempfile::tempdir().unwrap();
    let (cfg_path, _) = otvision_camera_site(dir.path(), "live = \"videotestsrc\"");
    let o = Command::new(exe())
        .args(["check-config", "--config"])
        .arg(&cfg_path)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("camera[0].source.live") && err.contains("--features live"),
        "{err}"
    );
}

/// With `--features live` (GStreamer and its good + libav plugins installed): the clip played
/// through a real-time GStreamer pipeline as a live camera. Each pass ends the stream, which the
/// daemon reports with the frames it has taken so far and reopens after its back-off. The run
/// is ended by events, not by a timer: the test reads the daemon's log until the second pass
/// has ended, then stops it with SIGTERM. A loaded machine drops frames at the appsink (as a
/// live source should: the detector sees recent frames), so the number of frames per pass
/// depends on the machine's speed and is not asserted beyond one; what is asserted holds at
/// any speed: both passes recorded, in capture order, with the back-off between them exactly
/// where the daemon said the first pass ended. (`--duration-secs` is only a hang guard; the
/// clock tolerance is a day because the first frame's latency, with the model warming up on a
/// loaded machine, may exceed the later frames' by more than the default 2 s.)
#[cfg(feature = "live")]
#[test]
fn daemon_runs_a_live_gstreamer_camera_and_reopens_it_when_the_stream_ends() {
    use std::io::BufRead;
    let dir = tempfile::tempdir().unwrap();
    let clip = otvision_clip();
    let pipeline = format!(
        "filesrc location={} ! qtdemux ! avdec_h264 ! identity sync=true",
        clip.display()
    );
    let (cfg_path, rec) = otvision_camera_site(dir.path(), &format!("live = {pipeline:?}"));
    let mut daemon = Command::new(exe())
        .args(["--log", "info", "run", "--config"])
        .arg(&cfg_path)
        .args(["--duration-secs", "600"])
        .args(["--set", "pipeline.restart_backoff_initial_secs=0.5"])
        .args(["--set", "pipeline.clock_tolerance_secs=86400"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut log = std::io::BufReader::new(daemon.stderr.take().unwrap());
    // frames taken by the end of each pass, as the daemon reports them
    let mut ends: Vec<usize> = Vec::new();
    let mut seen = String::new();
    let mut line = String::new();
    while ends.len() < 2 {
        line.clear();
        assert!(
            log.read_line(&mut line).unwrap() > 0,
            "the daemon ended before two passes:\n{seen}"
        );
        seen.push_str(&line);
        assert!(!line.contains("detection failed"), "{line}");
        if let Some((_, rest)) = line.split_once("live stream ended after ") {
            let n: String = rest.chars().take_while(char::is_ascii_digit).collect();
            ends.push(n.parse().unwrap());
        }
    }
    let ok = Command::new("kill")
        .arg("-TERM")
        .arg(daemon.id().to_string())
        .status()
        .unwrap();
    assert!(ok.success());
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut log, &mut rest).unwrap();
    let o = daemon.wait_with_output().unwrap();
    assert!(o.status.success(), "{seen}{rest}");
    let log = single_recording(&rec);
    let frames: Vec<_> = log.raw_measurements().map(|r| r.unwrap()).collect();
    let (first, second) = (ends[0], ends[1]);
    eprintln!(
        "live camera: passes ended after {first} and {second} frames, {} recorded",
        frames.len()
    );
    assert!(
        first >= 1 && second > first && frames.len() >= second,
        "passes ended after {first} and {second} frames; {} recorded",
        frames.len()
    );
    assert!(
        frames.windows(2).all(|w| w[0].t() < w[1].t()),
        "frames are stamped at capture, in order across the reopen"
    );
    // the reopen: at least the 0.5 s back-off between the last frame of the first pass and
    // the first of the second
    let gap_secs = frames[first].t().secs_since(frames[first - 1].t());
    assert!(gap_secs >= 0.45, "{gap_secs} s between the passes");
    let boxes = camera_boxes(&frames);
    assert!(boxes >= 1, "no vehicle box in {} live frames", frames.len());
}

/// SIGTERM stops the daemon cleanly: the signal is taken once the daemon reports that it is
/// running (no timer: the test reads the daemon's log until that line), every open track is
/// finished and the run summary printed. (The daemon's behaviour on its sockets is tested in
/// process, in `crates/trajx-daemon/tests/loopback.rs`.)
#[test]
fn sigterm_stops_the_daemon_cleanly() {
    use std::io::BufRead;
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let cfg = format!(
        "[output]\ndir = {rec:?}\n[[radar]]\nid = 3\nformat = \"ars548\"\nlisten = \"127.0.0.1:0\"\n"
    );
    let cfg_path = dir.path().join("site.toml");
    std::fs::write(&cfg_path, cfg).unwrap();
    let mut daemon = Command::new(exe())
        .args(["--log", "info", "run", "--config"])
        .arg(&cfg_path)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut log = std::io::BufReader::new(daemon.stderr.take().unwrap());
    let mut seen = String::new();
    while !seen.contains("daemon running") {
        seen.clear();
        assert!(
            log.read_line(&mut seen).unwrap() > 0,
            "the daemon ended before it ran"
        );
    }
    let ok = Command::new("kill")
        .arg("-TERM")
        .arg(daemon.id().to_string())
        .status()
        .unwrap();
    assert!(ok.success());
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut log, &mut rest).unwrap();
    let o = daemon.wait_with_output().unwrap();
    assert!(o.status.success(), "{rest}");
    assert!(
        rest.contains("SIGTERM") && rest.contains("daemon stopped"),
        "{rest}"
    );
    let s = String::from_utf8(o.stdout).unwrap();
    assert!(s.contains("0 trajectories"), "{s}");
}

/// A file that is not MCAP: `export`, `replay` and `eval table` fail, naming the file and why.
#[test]
fn export_replay_and_eval_refuse_a_file_that_is_not_mcap() {
    let dir = tempfile::tempdir().unwrap();
    let bogus = dir.path().join("notes.mcap");
    std::fs::write(&bogus, "these are my notes, not a recording\n").unwrap();
    let b = bogus.to_str().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    for args in [
        vec!["export", b, "--out", o],
        vec!["replay", b, "--out", o],
        vec![
            "eval",
            "table",
            "--recording",
            b,
            "--dgps",
            b,
            "--pose",
            b,
            "--antenna",
            "0",
            "0",
            "--out",
            o,
        ],
    ] {
        let r = run(&args);
        assert!(!r.status.success(), "{args:?} succeeded");
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(
            err.contains(b) && err.contains("is not an MCAP recording"),
            "{args:?}: {err}"
        );
    }
}

/// A missing recording: the OS error once, with the file.
#[test]
fn a_missing_file_is_named_with_its_cause_once() {
    let r = run(&[
        "export",
        "no/such/recording.mcap",
        "--out",
        "/tmp/never-written",
    ]);
    assert!(!r.status.success());
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("no/such/recording.mcap"), "{err}");
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
}

/// Colour only on a terminal: piped output carries no ANSI codes unless asked.
#[test]
fn colour_only_when_asked_or_on_a_terminal() {
    let dir = tempfile::tempdir().unwrap();
    let bogus = dir.path().join("x.mcap");
    // MCAP's magic and nothing else: the reader warns (a log line) before export gives up
    std::fs::write(&bogus, b"\x89MCAP0\r\n").unwrap();
    let b = bogus.to_str().unwrap();
    let o = dir.path().join("out");
    for (color, ansi) in [("auto", false), ("never", false), ("always", true)] {
        let r = run(&["--color", color, "export", b, "--out", o.to_str().unwrap()]);
        assert!(!r.status.success());
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(err.contains("WARN"), "{color}: no log line in {err}");
        assert_eq!(err.contains('\u{1b}'), ansi, "--color {color}: {err:?}");
        assert!(err.contains("no trajectories in"), "{err}");
    }
}

/// `demo`'s default scenario does not depend on the folder it is started from.
#[test]
fn demo_default_scenario_is_found_from_any_folder() {
    let dir = tempfile::tempdir().unwrap();
    let o = Command::new(exe())
        .current_dir(dir.path())
        .args(["demo", "--help"])
        .output()
        .unwrap();
    let help = stdout(&o);
    let default = help
        .split("[default: ")
        .skip(1)
        .find(|s| {
            s.split(']')
                .next()
                .is_some_and(|d| d.ends_with("paper_experiment.toml"))
        })
        .and_then(|s| s.split(']').next())
        .unwrap_or_else(|| panic!("no default scenario in {help}"));
    let path = Path::new(default);
    assert!(path.is_absolute(), "{default}");
    assert!(path.exists(), "{default}");
    // and the scenario loads from there
    trajx_sim::Scenario::load(path).unwrap();
}

/// HOTA beside CLEAR MOT and IDF1, TrackEval's value on TUD-Campus.
#[test]
fn eval_mot_reports_hota_beside_clear_mot() {
    let gt = shared_data("mot/tud-campus/gt.txt").expect("TUD-Campus ground truth");
    let test = shared_data("mot/tud-campus/test.txt").expect("TUD-Campus results");
    let (g, t) = (gt.to_str().unwrap(), test.to_str().unwrap());
    let v: serde_json::Value = serde_json::from_str(&stdout(&run(&[
        "eval", "mot", "--json", "--gt", g, "--test", t,
    ])))
    .unwrap();
    assert!(
        (v["hota"].as_f64().unwrap() - 0.391_397_437_845_113_9).abs() < 1e-9,
        "{v}"
    );
    assert!((v["idf1"].as_f64().unwrap() - 0.557659).abs() < 1e-6);
    let table = stdout(&run(&["eval", "mot", "--gt", g, "--test", t]));
    assert!(
        table.starts_with("| HOTA | DetA | AssA | IDF1 |"),
        "{table}"
    );
    assert!(table.contains("| 0.391397 |"), "{table}");
}

/// `plot` draws any recording on its map, and `export` takes the lane markings from that map:
/// highD's reader loads them, the lower carriageway's lanes between them.
#[test]
fn plot_and_export_a_recording_on_its_map() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let scenario = trajx_core::support::fixture("scenarios/merge_xodr.toml");
    let o = Command::new(exe())
        .args(["--log", "error", "sim", "record", "--track", "--scenario"])
        .arg(&scenario)
        .arg("--out")
        .arg(&rec)
        .output()
        .unwrap();
    stdout(&o);
    let mcap = rec.join("merge_xodr.mcap");
    let plots = dir.path().join("plots");
    let o = Command::new(exe())
        .arg("plot")
        .arg(&mcap)
        .arg("--out")
        .arg(&plots)
        .output()
        .unwrap();
    stdout(&o);
    let svg = std::fs::read_to_string(plots.join("map.svg")).unwrap();
    assert!(
        svg.contains("car (") && svg.contains("radar 2 field of view"),
        "legend"
    );
    assert!(std::fs::metadata(plots.join("map.png")).unwrap().len() > 20_000);
    if let Ok(keep) = std::env::var("TRAJX_KEEP_PLOTS") {
        std::fs::create_dir_all(&keep).unwrap();
        std::fs::copy(plots.join("map.png"), Path::new(&keep).join("plot_map.png")).unwrap();
    }
    let exp = dir.path().join("export");
    let o = Command::new(exe())
        .arg("export")
        .arg(&mcap)
        .args(["--out"])
        .arg(&exp)
        .args(["--location-id", "4", "--speed-limit-mps", "33.3"])
        .output()
        .unwrap();
    stdout(&o);
    let py = trajx_core::support::test_python().expect("the test Python (make setup)");
    let reader = shared_data("clients/highd/read_csv.py").expect("highD's reader");
    let script = "
import json, sys
sys.path.insert(0, sys.argv[1])
import read_csv
p = sys.argv[2] + '/01_'
a = {'input_path': p + 'tracks.csv', 'input_static_path': p + 'tracksMeta.csv',
     'input_meta_path': p + 'recordingMeta.csv'}
m = read_csv.read_meta_info(a)
t = read_csv.read_track_csv(a)
print(json.dumps({'upper': m['upperLaneMarkings'].tolist(), 'lower': m['lowerLaneMarkings'].tolist(),
                  'location': m['locationId'], 'speed': m['speedLimit'],
                  'lanes': [int(l) for tr in t for l in tr['laneId']]}))
";
    let o = Command::new(py)
        .arg("-c")
        .arg(script)
        .arg(reader.parent().unwrap())
        .arg(&exp)
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["location"], 4);
    assert!((v["speed"].as_f64().unwrap() - 33.3).abs() < 1e-12);
    // the map's lanes: one carriageway (the scene drives one way), more than the fallback's
    // one lane; the samples on the map's lanes numbered from them
    let (upper, lower) = (
        v["upper"].as_array().unwrap(),
        v["lower"].as_array().unwrap(),
    );
    assert!(upper.len().max(lower.len()) >= 3, "{v}");
    let lanes: Vec<i64> = v["lanes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l.as_i64().unwrap())
        .collect();
    let inside = lanes.iter().filter(|l| **l >= 2).count();
    assert!(
        inside * 10 >= lanes.len() * 9,
        "{inside} of {} frames on a lane: {v}",
        lanes.len()
    );
}
