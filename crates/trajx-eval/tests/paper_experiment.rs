//! The paper's experiment on synthetic runs (10 runs, 7 highway entries and 3 straight drives,
//! dGPS logs as NMEA at 100 Hz): Table I for camera, radar and fused tracks, the figures, a
//! de-bias file, and de-biasing drives the mean bias towards zero.

use trajx_eval::debias::BiasProfile;
use trajx_eval::eval::{ClockMethod, ClockSearch, EvalConfig, Mode, Quantity, RunInput};
use trajx_eval::synth::{SynthConfig, synthetic_runs};

fn setup() -> (SynthConfig, Vec<RunInput>) {
    let cfg = SynthConfig::default();
    let runs = synthetic_runs(10, 2021, &cfg)
        .into_iter()
        .map(|r| r.input)
        .collect();
    (cfg, runs)
}

/// As the paper: the clocks are taken as synchronised to the known offset (NTP there).
fn eval_cfg(synth: &SynthConfig) -> EvalConfig {
    EvalConfig {
        clock_offset_secs: synth.clock_offset_secs,
        ..EvalConfig::default()
    }
}

/// The clock-offset estimate on the noisy experiment (white measurement noise of 0.1-0.5 m at
/// 20-25 Hz, speeds varying by a few m/s within a run) is good to a few milliseconds with the
/// default regression estimator; minimising the wiggly objective directly is several times
/// worse (the hand-made test checks both exactly on noise-free data).
#[test]
fn clock_offset_estimate_on_the_noisy_experiment() {
    let (synth, runs) = setup();
    let cfg = EvalConfig {
        clock_search: Some(ClockSearch::default()),
        ..EvalConfig::default()
    };
    let report = trajx_eval::evaluate(&runs, &cfg).unwrap();
    let est = report.clock_estimate.as_ref().unwrap();
    println!(
        "clock estimate {est:?} (true {} s)",
        synth.clock_offset_secs
    );
    assert!(
        (est.offset_secs - synth.clock_offset_secs).abs() < 0.01,
        "{est:?}"
    );
    let spread = EvalConfig {
        clock_search: Some(ClockSearch {
            method: ClockMethod::MinimiseSpread,
            ..ClockSearch::default()
        }),
        ..EvalConfig::default()
    };
    let by_spread = trajx_eval::evaluate(&runs, &spread)
        .unwrap()
        .clock_offset_secs;
    println!("minimise-spread estimate {by_spread:.5} s");
    // The reported standard error is of the size the spread over seeds shows (a few ms).
    let se = est.std_error_secs.unwrap();
    assert!(se > 5e-4 && se < 0.01, "{se}");
    assert!((by_spread - synth.clock_offset_secs).abs() < 0.05);
    assert!(est.objective_m2 <= est.objective_at_zero_m2);
    // Without noise the estimate is within a millisecond (the distance-dependent biases,
    // correlated with speed in accelerating runs, pull it by about 0.6 ms).
    let mut quiet = synth.clone();
    for m in quiet.modes.values_mut() {
        m.noise_std_at_100m = [0.0; 4];
    }
    let runs: Vec<RunInput> = synthetic_runs(10, 2021, &quiet)
        .into_iter()
        .map(|r| r.input)
        .collect();
    let report = trajx_eval::evaluate(&runs, &cfg).unwrap();
    println!(
        "noise-free clock estimate {:.6} s",
        report.clock_offset_secs
    );
    assert!((report.clock_offset_secs - synth.clock_offset_secs).abs() < 1e-3);
}

#[test]
fn table_one_plots_and_debias_file() {
    let (synth, runs) = setup();
    let report = trajx_eval::evaluate(&runs, &eval_cfg(&synth)).unwrap();
    // Three columns, five rows, every run associated to the test vehicle, no ambiguity.
    let md = report.to_markdown();
    println!("{md}");
    assert!(md.contains("| | Camera | Radar | Fused |"), "{md}");
    for mode in Mode::ALL {
        let m = &report.modes[&mode];
        assert_eq!(m.runs_associated, 10, "{mode:?}");
        for run in &report.runs {
            let a = &run.modes[&mode].association;
            assert_eq!(
                a.chosen.as_ref().unwrap().track_id.0 % 100,
                a.chosen.as_ref().unwrap().track_id.0 - 100
            );
            assert!(!a.ambiguous);
        }
        // The measured interval biases are the model's (mean over d of bias(d), d mean 85 m).
        let model = synth.modes[&mode];
        for q in [Quantity::X, Quantity::Y, Quantity::Vx, Quantity::Vy] {
            let j = q.index();
            let want = model.bias_at_0[j] + model.bias_per_100m[j] * 0.85;
            let c = report.cell(mode, q).unwrap();
            assert!(
                (c.mean_bias - want).abs() < 0.05,
                "{mode:?} {q:?}: {} vs {want}",
                c.mean_bias
            );
            assert!(c.mean_std > 0.0 && c.mean_std < 1.0);
            assert_eq!(c.distances_used, 101);
        }
        assert!(report.cell(mode, Quantity::Heading).is_some());
    }
    // The fusion is as good as the camera in y and as the radar in x (the model says so, and
    // the evaluation must see it).
    let std = |m, q| report.cell(m, q).unwrap().mean_std;
    assert!(std(Mode::Fused, Quantity::Y) < std(Mode::Radar, Quantity::Y));
    assert!(std(Mode::Fused, Quantity::X) < std(Mode::Camera, Quantity::X));

    let json: serde_json::Value = serde_json::from_str(&report.to_json()).unwrap();
    assert_eq!(json["runs"].as_array().unwrap().len(), 10);
    assert_eq!(json["distances_m"].as_array().unwrap().len(), 101);

    let dir = tempfile::tempdir().unwrap();
    let files = report.write_plots(dir.path()).unwrap();
    // one run, the three modes' means, the modes side by side
    assert_eq!(files.len(), 2 + 2 * 3 + 2, "{files:?}");
    let svg = std::fs::read_to_string(dir.path().join("errors_by_mode.svg")).unwrap();
    for label in [
        "Camera (10 runs)",
        "Radar (10 runs)",
        "Fused (10 runs)",
        "heading [deg]",
    ] {
        assert!(svg.contains(label), "{label} missing in errors_by_mode.svg");
    }
    for f in &files {
        let len = std::fs::metadata(f).unwrap().len();
        assert!(len > 10_000, "{} is only {len} bytes", f.display());
    }
    if let Ok(keep) = std::env::var("TRAJX_EVAL_KEEP_PLOTS") {
        for f in &files {
            std::fs::create_dir_all(&keep).unwrap();
            std::fs::copy(f, std::path::Path::new(&keep).join(f.file_name().unwrap())).unwrap();
        }
        std::fs::write(std::path::Path::new(&keep).join("table1.md"), &md).unwrap();
    }

    // The de-bias file round-trips.
    let profile = BiasProfile::from_report(&report, Mode::Camera).unwrap();
    let path = dir.path().join("debias_camera.json");
    profile.save(&path).unwrap();
    let back = BiasProfile::load(&path).unwrap();
    assert_eq!(back.distances_m, profile.distances_m);
    assert_eq!(back.mode, profile.mode);
    for (a, b) in back
        .bias
        .iter()
        .flatten()
        .zip(profile.bias.iter().flatten())
    {
        let (a, b) = (a.unwrap(), b.unwrap());
        assert!((a - b).abs() < 1e-12, "{a} vs {b}");
    }
}

#[test]
fn debiasing_drives_the_mean_bias_towards_zero() {
    let (synth, runs) = setup();
    let cfg = eval_cfg(&synth);
    let before = trajx_eval::evaluate(&runs, &cfg).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut corrected = runs.clone();
    for mode in Mode::ALL {
        let path = dir.path().join(format!("debias_{mode:?}.json"));
        BiasProfile::from_report(&before, mode)
            .unwrap()
            .save(&path)
            .unwrap();
        let profile = BiasProfile::load(&path).unwrap().smoothed(5.0);
        for run in &mut corrected {
            for t in run.tracks.get_mut(&mode).unwrap().iter_mut() {
                *t = profile.apply(t);
            }
        }
    }
    let after = trajx_eval::evaluate(&corrected, &cfg).unwrap();
    for mode in Mode::ALL {
        for q in Quantity::ALL {
            let (b, a) = (
                before.cell(mode, q).unwrap().mean_bias,
                after.cell(mode, q).unwrap().mean_bias,
            );
            println!("{mode:?} {q:?}: interval mean bias {b:+.4} -> {a:+.4}");
            assert!(
                a.abs() < 0.2 * b.abs() + 0.005,
                "{mode:?} {q:?}: {b} -> {a}"
            );
            // The spread is not what de-biasing changes.
            let sd = |r: &trajx_eval::EvalReport| r.cell(mode, q).unwrap().mean_std;
            assert!((sd(&after) - sd(&before)).abs() < 0.2 * sd(&before) + 1e-3);
        }
    }
}

#[test]
fn plots_for_a_named_run_in_every_mode() {
    let (synth, runs) = setup();
    let report = trajx_eval::evaluate(&runs, &eval_cfg(&synth)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let cfg = trajx_eval::plots::PlotConfig {
        run_modes: Mode::ALL.to_vec(),
        run_names: vec!["run08-straight".into()],
        ..Default::default()
    };
    let files = trajx_eval::plots::write_plots(&report, dir.path(), &cfg).unwrap();
    let names: Vec<String> = files
        .iter()
        .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(files.len(), 14, "{names:?}");
    assert!(
        names.contains(&"run_run08-straight_radar.svg".to_string()),
        "{names:?}"
    );
    let svg = std::fs::read_to_string(dir.path().join("run_run08-straight_camera.svg")).unwrap();
    assert!(svg.contains("reference distance [m]") && svg.contains("run08-straight Camera"));
    if let Ok(keep) = std::env::var("TRAJX_EVAL_KEEP_PLOTS") {
        std::fs::create_dir_all(&keep).unwrap();
        for f in &files {
            std::fs::copy(f, std::path::Path::new(&keep).join(f.file_name().unwrap())).unwrap();
        }
    }
}

#[test]
fn all_outputs_and_a_run_from_a_log_file() {
    let synth = SynthConfig::default();
    let runs = synthetic_runs(3, 5, &synth);
    let dir = tempfile::tempdir().unwrap();
    // The same runs, their references read back from NMEA files.
    let from_files: Vec<RunInput> = runs
        .iter()
        .map(|r| {
            let path = dir.path().join(format!("{}.nmea", r.input.name));
            std::fs::write(&path, &r.nmea).unwrap();
            RunInput::from_gnss_file(
                &r.input.name,
                &path,
                synth.pose,
                synth.antenna,
                r.input.tracks.clone(),
            )
            .unwrap()
        })
        .collect();
    let a = trajx_eval::evaluate(&from_files, &eval_cfg(&synth)).unwrap();
    let b = trajx_eval::evaluate(
        &runs.into_iter().map(|r| r.input).collect::<Vec<_>>(),
        &eval_cfg(&synth),
    )
    .unwrap();
    assert_eq!(a.to_json(), b.to_json());
    let files = a.write_outputs(dir.path().join("out")).unwrap();
    let names: Vec<String> = files
        .iter()
        .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    for want in [
        "table1.md",
        "eval_report.json",
        "debias_camera.json",
        "debias_radar.json",
        "debias_fused.json",
        "mean_fused.png",
        "run_run01-entry_fused.svg",
    ] {
        assert!(
            names.iter().any(|n| n == want),
            "{want} missing from {names:?}"
        );
    }
}

#[test]
fn configuration_reads_from_partial_json() {
    let cfg: EvalConfig =
        serde_json::from_str(r#"{"d_max_m": 180.0, "clock_search": {"mode": "radar"}}"#).unwrap();
    assert_eq!(cfg.d_min_m, 35.0);
    assert_eq!(cfg.d_max_m, 180.0);
    let search = cfg.clock_search.unwrap();
    assert_eq!(search.mode, Mode::Radar);
    assert_eq!(search.max_abs_secs, 0.5);
    assert_eq!("Fused".parse::<Mode>().unwrap(), Mode::Fused);
    assert!("lidar".parse::<Mode>().is_err());
}

/// The trajectories-on-the-map picture: lanes, trajectories by class, fields of view, with a
/// legend that names each class with its count.
#[test]
fn map_picture_shows_classes_and_fields_of_view() {
    use trajx_core::ObjectClass;
    use trajx_eval::plots::{MapPicture, PlotConfig, write_map_picture};
    // three lanes of a straight road along x, 3.5 m wide
    let lanes: Vec<Vec<[f64; 2]>> = (0..4)
        .map(|k| vec![[0.0, -3.5 * f64::from(k)], [200.0, -3.5 * f64::from(k)]])
        .collect();
    let centres: Vec<Vec<[f64; 2]>> = (0..3)
        .map(|k| {
            vec![
                [0.0, -1.75 - 3.5 * f64::from(k)],
                [200.0, -1.75 - 3.5 * f64::from(k)],
            ]
        })
        .collect();
    let traj = |y: f64, x0: f64| (0..40).map(|i| [x0 + 4.0 * f64::from(i), y]).collect();
    let pic = MapPicture {
        title: "test road".into(),
        lane_lines_m: lanes,
        centre_lines_m: centres,
        trajectories: vec![
            (ObjectClass::Car, traj(-1.75, 10.0)),
            (ObjectClass::Car, traj(-5.25, 20.0)),
            (ObjectClass::Truck, traj(-8.75, 5.0)),
        ],
        fields_of_view: vec![(
            "radar 1 field of view".into(),
            vec![[0.0, 0.0], [180.0, -100.0], [180.0, 100.0]],
        )],
        margin_m: 10.0,
    };
    let dir = tempfile::tempdir().unwrap();
    let files = write_map_picture(&pic, &dir.path().join("map"), &PlotConfig::default()).unwrap();
    assert_eq!(files.len(), 2);
    assert!(std::fs::metadata(&files[0]).unwrap().len() > 10_000);
    let svg = std::fs::read_to_string(&files[1]).unwrap();
    for label in ["car (2)", "truck (1)", "radar 1 field of view", "map x [m]"] {
        assert!(svg.contains(label), "{label} missing");
    }
    if let Ok(keep) = std::env::var("TRAJX_EVAL_KEEP_PLOTS") {
        std::fs::create_dir_all(&keep).unwrap();
        for f in &files {
            std::fs::copy(f, std::path::Path::new(&keep).join(f.file_name().unwrap())).unwrap();
        }
    }
}
