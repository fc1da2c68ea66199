//! One validation (issue 22, finding 5): `check-config` ([`SiteConfig::check`], the same
//! [`trajx_daemon::check::prepare`] the live run calls before it binds a socket) refuses every
//! configuration that `run` would refuse or crash on, naming the key or the file. The issue
//! found 18 of 35 bad configurations passing `check-config`: missing map, point-pair and
//! calibration files, NaN in pairs, an unusable output folder, durations of `1e300` and
//! `1e-300`, `channel_capacity = i64::MAX`, `keep_alive_secs = 1e300`, `rotate_bytes = 0`.

#![expect(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "test code: a failed step should stop the test"
)]

use std::path::{Path, PathBuf};

use trajx_daemon::SiteConfig;
use trajx_daemon::config::CameraSource;
use trajx_geometry::CameraCalibration;
use trajx_sim::{Scenario, Simulation};

/// A site's configuration and the files beside it (name, bytes).
type Template = (SiteConfig, Vec<(&'static str, Vec<u8>)>);

/// A good site: the simulated merge on its OpenDRIVE road, with a camera whose point pairs,
/// calibration and map are files beside the configuration (relative paths); the configuration
/// and the files, made once.
fn template() -> &'static Template {
    static T: std::sync::OnceLock<Template> = std::sync::OnceLock::new();
    T.get_or_init(|| {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/scenarios/merge_xodr.toml");
        let sim = Simulation::new(&Scenario::load(&path).unwrap()).unwrap();
        let mut cfg = trajx_daemon::sim::site_config(sim.site(), Path::new("out"));
        let map = cfg.map.as_mut().expect("the xodr scene has a map");
        let mut files = vec![("road.xodr", std::fs::read(&map.file).unwrap())];
        map.file = "road.xodr".into();
        let cam = &mut cfg.camera[0];
        let mut csv = String::from("u_px,v_px,x_m,y_m\n");
        for p in &cam.homography.pairs {
            csv.push_str(&format!(
                "{},{},{},{}\n",
                p.pixel_px[0], p.pixel_px[1], p.road_m[0], p.road_m[1]
            ));
        }
        files.push(("pairs.csv", csv.into_bytes()));
        cam.homography.pairs.clear();
        cam.homography.pairs_csv = Some("pairs.csv".into());
        let cal = CameraCalibration {
            model: cam.model.take().expect("the simulator knows its lens"),
            camera_from_setup: None,
            rms_reprojection_px: None,
        };
        files.push((
            "camera.yaml",
            cal.to_camera_info_yaml("cam").unwrap().into_bytes(),
        ));
        cam.calibration = Some("camera.yaml".into());
        // a detecting camera's files, for the cases that switch the camera to frames
        files.push(("model.onnx", b"not checked beyond opening".to_vec()));
        files.push(("names.txt", b"car\ntruck\n".to_vec()));
        files.push(("clip.mp4", Vec::new()));
        (cfg, files)
    })
}

/// The good site written into `dir` (its output folder `dir/out`, not created).
fn good_site(dir: &Path) -> PathBuf {
    let (cfg, files) = template();
    for (name, bytes) in files {
        std::fs::write(dir.join(name), bytes).unwrap();
    }
    let mut cfg = cfg.clone();
    cfg.output.dir = dir.join("out");
    let site = dir.join("site.toml");
    std::fs::write(&site, toml::to_string(&cfg).unwrap()).unwrap();
    site
}

/// `{dir}` in an override stands for the site's folder.
fn check(
    site: &Path,
    overrides: &[&str],
) -> Result<trajx_daemon::check::CheckReport, trajx_daemon::check::CheckError> {
    let dir = site.parent().unwrap().to_str().unwrap();
    let overrides: Vec<String> = overrides.iter().map(|s| s.replace("{dir}", dir)).collect();
    SiteConfig::load(site)?.with_overrides(&overrides)?.check()
}

#[test]
fn a_good_site_passes_with_what_its_check_found() {
    let dir = tempfile::tempdir().unwrap();
    let site = good_site(dir.path());
    let report = check(&site, &[]).unwrap();
    assert_eq!(report.radars, 1);
    assert_eq!(report.cameras.len(), 1);
    assert!(report.cameras[0].pairs >= 4, "{report:?}");
    assert!(report.cameras[0].rms_m < 0.5, "{report:?}");
    assert!(report.map_roads.is_some_and(|n| n >= 1), "{report:?}");
    // the output folder `out` does not exist yet: the run creates it, the check does not
    assert!(!report.output_dir_exists);
    assert!(!dir.path().join("out").exists());
    assert_eq!(report.output_dir, dir.path().join("out"));
    // and the run's own preparation takes the same site
    let cfg = SiteConfig::load(&site).unwrap();
    let prepared = trajx_daemon::check::prepare(&cfg, cfg.tracker.mode).unwrap();
    assert_eq!(prepared.report, report);
}

/// A bad case: what it changes, and what the error must name.
enum Bad {
    /// `--set` overrides.
    Set(&'static [&'static str]),
    /// A file beside the configuration replaced (or removed: `None`).
    File(&'static str, Option<&'static str>),
}

#[test]
fn every_bad_configuration_is_refused_naming_its_key_or_file() {
    use Bad::{File, Set};
    const FRAMES: &str = r#"camera[0].source={kind="frames", path="{dir}/clip.mp4", model="{dir}/model.onnx", names="{dir}/names.txt"}"#;
    let cases: &[(&str, Bad, &str)] = &[
        // files
        ("missing map", File("road.xodr", None), "map.file"),
        (
            "map not OpenDRIVE",
            File("road.xodr", Some("<OpenDRIVE")),
            "map.file",
        ),
        ("missing point pairs", File("pairs.csv", None), "pairs.csv"),
        (
            "NaN in pairs",
            File("pairs.csv", Some("1,2,3,4\n5,6,7,8\nNaN,1,2,3\n9,9,9,9\n")),
            "pairs.csv:3",
        ),
        (
            "infinite pair",
            File("pairs.csv", Some("1,2,3,4\n5,6,7,8\n1,9,inf,3\n9,9,9,9\n")),
            "pairs.csv:3",
        ),
        (
            "broken pair row",
            File("pairs.csv", Some("1,2,3,4\n5,6,seven,8\n")),
            "pairs.csv:2",
        ),
        (
            "three pairs",
            File("pairs.csv", Some("1,2,3,4\n5,6,7,8\n9,1,2,3\n")),
            "camera[0].homography",
        ),
        (
            "degenerate pairs (one point four times)",
            File("pairs.csv", Some("1,2,3,4\n1,2,3,4\n1,2,3,4\n1,2,3,4\n")),
            "camera[0].homography",
        ),
        (
            "collinear pairs",
            File(
                "pairs.csv",
                Some("0,0,0,0\n1,1,1,1\n2,2,2,2\n3,3,3,3\n4,4,4,4\n"),
            ),
            "camera[0].homography",
        ),
        (
            "missing calibration",
            File("camera.yaml", None),
            "camera[0].calibration",
        ),
        (
            "calibration not YAML",
            File("camera.yaml", Some("image_width: [")),
            "camera[0].calibration",
        ),
        (
            "output folder is a file",
            Set(&["output.dir={dir}/site.toml"]),
            "output.dir",
        ),
        (
            "output folder under a file",
            Set(&["output.dir={dir}/site.toml/out"]),
            "output.dir",
        ),
        (
            "output folder not writable",
            Set(&["output.dir=/proc/trajx-out"]),
            "output.dir",
        ),
        (
            "detecting camera without its model",
            Set(&[FRAMES, "camera[0].source.model=\"missing.onnx\""]),
            "camera[0].source.model",
        ),
        (
            "detecting camera without its names",
            Set(&[FRAMES, "camera[0].source.names=\"missing.txt\""]),
            "camera[0].source.names",
        ),
        (
            "detecting camera without its video",
            Set(&[FRAMES, "camera[0].source.path=\"missing.mp4\""]),
            "camera[0].source.path",
        ),
        // numbers
        (
            "health interval 1e300",
            Set(&["pipeline.health_interval_secs=1e300"]),
            "pipeline.health_interval_secs",
        ),
        (
            "health interval 1e-300",
            Set(&["pipeline.health_interval_secs=1e-300"]),
            "pipeline.health_interval_secs",
        ),
        (
            "initial back-off 1e300",
            Set(&["pipeline.restart_backoff_initial_secs=1e300"]),
            "pipeline.restart_backoff_initial_secs",
        ),
        (
            "largest back-off 1e300",
            Set(&["pipeline.restart_backoff_max_secs=1e300"]),
            "pipeline.restart_backoff_max_secs",
        ),
        (
            "ordering window NaN",
            Set(&["pipeline.reorder_window_secs=nan"]),
            "pipeline.reorder_window_secs",
        ),
        (
            "channel capacity i64::MAX",
            Set(&["pipeline.channel_capacity=9223372036854775807"]),
            "pipeline.channel_capacity",
        ),
        (
            "keep-alive 1e300",
            Set(&["tracker.keep_alive_secs=1e300"]),
            "tracker.keep_alive_secs",
        ),
        (
            "keep-alive an hour",
            Set(&["tracker.keep_alive_secs=3600"]),
            "tracker.keep_alive_secs",
        ),
        (
            "box age 1e300",
            Set(&["tracker.box_max_age_secs=1e300"]),
            "tracker.box_max_age_secs",
        ),
        (
            "time tolerance 1e300",
            Set(&["tracker.time_tolerance_secs=1e300"]),
            "tracker.time_tolerance_secs",
        ),
        (
            "confirm hits i64::MAX",
            Set(&["tracker.confirm_hits=9223372036854775807"]),
            "tracker.confirm_hits",
        ),
        (
            "t_min i64::MAX",
            Set(&["tracker.t_min=9223372036854775807"]),
            "tracker.t_min",
        ),
        (
            "resampling 1e300 Hz",
            Set(&["finalise.resample_hz=1e300"]),
            "finalise.resample_hz",
        ),
        (
            "resampling 1e-300 Hz",
            Set(&["finalise.resample_hz=1e-300"]),
            "finalise.resample_hz",
        ),
        (
            "footpoint history 1e300",
            Set(&["footpoint.history_secs=1e300"]),
            "footpoint.history_secs",
        ),
        (
            "rotate_bytes 0",
            Set(&["output.rotate_bytes=0"]),
            "output.rotate_bytes",
        ),
        (
            "rotate_bytes i64::MAX",
            Set(&["output.rotate_bytes=9223372036854775807"]),
            "output.rotate_bytes",
        ),
        (
            "rotate_secs 1e300",
            Set(&["output.rotate_secs=1e300"]),
            "output.rotate_secs",
        ),
        (
            "rotate_secs 1e-300 s",
            Set(&["output.rotate_secs=-1e-300"]),
            "output.rotate_secs",
        ),
        (
            "border margin NaN",
            Set(&["camera[0].border_margin_px=nan"]),
            "camera[0].border_margin_px",
        ),
        (
            "camera position NaN",
            Set(&["camera[0].camera_position_m=[nan, 0.0]"]),
            "camera[0].camera_position_m",
        ),
        (
            "inline pair NaN",
            Set(&[
                "camera[0].homography.pairs=[{pixel_px=[1.0,2.0],road_m=[nan,1.0]},{pixel_px=[3.0,2.0],road_m=[1.0,1.0]},{pixel_px=[1.0,5.0],road_m=[2.0,1.0]},{pixel_px=[7.0,2.0],road_m=[1.0,4.0]}]",
            ]),
            "camera[0].homography.pairs[0]",
        ),
        (
            "detecting camera at 1e300 Hz",
            Set(&[FRAMES, "camera[0].source.rate_hz=1e300"]),
            "camera[0].source.rate_hz",
        ),
        (
            "detecting camera at 0 Hz",
            Set(&[FRAMES, "camera[0].source.rate_hz=0"]),
            "camera[0].source.rate_hz",
        ),
        (
            "score threshold 2",
            Set(&[FRAMES, "camera[0].source.score_threshold=2"]),
            "camera[0].source.score_threshold",
        ),
        (
            "stall timeout 1e300",
            Set(&[FRAMES, "camera[0].source.live_stall_timeout_secs=1e300"]),
            "camera[0].source.live_stall_timeout_secs",
        ),
        (
            "radar mount NaN",
            Set(&["radar[0].mount.x_m=nan"]),
            "radar[0].mount.x_m",
        ),
        (
            "viewer queue i64::MAX",
            Set(&["output.foxglove_ws_queue_messages=9223372036854775807"]),
            "output.foxglove_ws_queue_messages",
        ),
        (
            "viewer close grace 1e300",
            Set(&["output.foxglove_ws_close_grace_secs=1e300"]),
            "output.foxglove_ws_close_grace_secs",
        ),
        (
            "writer wait 61 s",
            Set(&["output.writer_wait_max_secs=61"]),
            "output.writer_wait_max_secs",
        ),
        (
            "writer wait NaN",
            Set(&["output.writer_wait_max_secs=nan"]),
            "output.writer_wait_max_secs",
        ),
        (
            "finish wait 3601 s",
            Set(&["output.finish_wait_max_secs=3601"]),
            "output.finish_wait_max_secs",
        ),
        (
            "finish wait 0 s",
            Set(&["output.finish_wait_max_secs=0"]),
            "output.finish_wait_max_secs",
        ),
        (
            "clock confirm 0 frames",
            Set(&["pipeline.clock_confirm_frames=0"]),
            "pipeline.clock_confirm_frames",
        ),
        (
            "clock confirm 17 frames",
            Set(&["pipeline.clock_confirm_frames=17"]),
            "pipeline.clock_confirm_frames",
        ),
    ];
    assert!(cases.len() >= 35, "{} cases", cases.len());
    let mut passed = Vec::new();
    for (what, bad, expect) in cases {
        let dir = tempfile::tempdir().unwrap();
        let site = good_site(dir.path());
        // each case starts from a site that passes
        check(&site, &[]).unwrap_or_else(|e| panic!("{what}: the good site fails: {e:#}"));
        let result = match bad {
            Set(overrides) => check(&site, overrides),
            File(name, content) => {
                let p = dir.path().join(name);
                match content {
                    Some(text) => std::fs::write(&p, text).unwrap(),
                    None => std::fs::remove_file(&p).unwrap(),
                }
                check(&site, &[])
            }
        };
        match result {
            Ok(r) => passed.push(format!("{what}: passed ({r:?})")),
            Err(e) => {
                let e = format!("{e:#}");
                if !e.contains(expect) {
                    passed.push(format!("{what}: refused without naming `{expect}`: {e}"));
                }
            }
        }
    }
    assert!(
        passed.is_empty(),
        "{} of {} bad configurations not refused as they should be:\n{}",
        passed.len(),
        cases.len(),
        passed.join("\n")
    );
}

/// The frames camera switch of the table itself is a good configuration (so the cases on it
/// fail for their own value).
#[test]
fn a_detecting_camera_with_its_files_passes() {
    let dir = tempfile::tempdir().unwrap();
    let site = good_site(dir.path());
    let frames = r#"camera[0].source={kind="frames", path="{dir}/clip.mp4", model="{dir}/model.onnx", names="{dir}/names.txt"}"#;
    let frames = frames.replace("{dir}", dir.path().to_str().unwrap());
    let cfg = SiteConfig::load(&site)
        .unwrap()
        .with_overrides(&[frames])
        .unwrap();
    assert!(matches!(cfg.camera[0].source, CameraSource::Frames { .. }));
    cfg.check().unwrap();
}

/// The command line's numbers take the configuration's ranges.
#[test]
fn command_line_numbers_take_the_same_ranges() {
    use trajx_daemon::check::{cli_duration_secs, cli_speed};
    assert_eq!(cli_duration_secs("30"), Ok(30.0));
    for bad in ["NaN", "inf", "-1", "0", "1e300", "86401", "soon"] {
        assert!(cli_duration_secs(bad).is_err(), "--duration-secs {bad}");
    }
    assert_eq!(cli_speed("20"), Ok(20.0));
    for bad in ["NaN", "inf", "0", "-3", "1e-300", "1e300"] {
        assert!(cli_speed(bad).is_err(), "--speed {bad}");
    }
}
