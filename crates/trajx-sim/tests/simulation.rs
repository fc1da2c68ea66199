//! The simulation as a whole: determinism, traffic, scenario files, dGPS and wire formats.
#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use std::collections::hash_map::DefaultHasher;
use std::hash::{Hash, Hasher};

use trajx_sim::dgps::{SiteGeo, nmea_checksum};
use trajx_sim::road::Road;
use trajx_sim::{RadarOutput, RunKind, Scenario, SimEventKind, Simulation};

fn scene(name: &str) -> Scenario {
    let p = trajx_core::support::fixture(&format!("scenarios/{name}.toml"));
    Scenario::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Every byte of the event stream and the ground truth, hashed.
fn fingerprint(s: &Scenario) -> (u64, usize, Vec<u64>) {
    let mut sim = Simulation::new(s).unwrap();
    let mut h = DefaultHasher::new();
    let mut n = 0;
    for ev in sim.by_ref() {
        serde_json::to_vec(&ev).unwrap().hash(&mut h);
        n += 1;
    }
    serde_json::to_vec(sim.ground_truth()).unwrap().hash(&mut h);
    serde_json::to_vec(sim.site()).unwrap().hash(&mut h);
    let ids = sim.ground_truth().iter().map(|v| v.id).collect();
    (h.finish(), n, ids)
}

#[test]
fn same_seed_same_bytes_different_seed_different_traffic() {
    let mut s = scene("merge_short");
    s.duration_secs = 20.0;
    s.radar.output = RadarOutput::Both;
    let a = fingerprint(&s);
    let b = fingerprint(&s);
    assert_eq!(a, b);
    // a different seed: different traffic, not only different noise
    let mut s2 = s.clone();
    s2.seed += 1;
    let mut sim1 = Simulation::new(&s).unwrap();
    sim1.run_to_end();
    let mut sim2 = Simulation::new(&s2).unwrap();
    sim2.run_to_end();
    let first = |sim: &Simulation| {
        sim.ground_truth()
            .iter()
            .filter(|v| v.test_run.is_none())
            .map(|v| (v.samples[0].t, v.length_m.to_bits()))
            .collect::<Vec<_>>()
    };
    assert_ne!(first(&sim1), first(&sim2));
    assert_ne!(fingerprint(&s2).0, a.0);
}

#[test]
fn changing_camera_noise_leaves_the_traffic_alone() {
    let mut s = scene("merge_short");
    s.duration_secs = 15.0;
    let mut a = Simulation::new(&s).unwrap();
    a.run_to_end();
    s.camera.edge_noise_frac = 0.05;
    let mut b = Simulation::new(&s).unwrap();
    b.run_to_end();
    assert_eq!(a.ground_truth(), b.ground_truth());
}

#[test]
fn radar_datagrams_are_real_ars548_object_lists() {
    let mut s = scene("merge_short");
    s.duration_secs = 10.0;
    s.radar.output = RadarOutput::Both;
    let real = std::fs::read(
        trajx_core::support::shared_data("radar/ars548")
            .expect("shared ARS548 captures")
            .read_dir()
            .unwrap()
            .map(|e| e.unwrap().path())
            .find(|p| {
                std::fs::metadata(p).map(|m| m.len()).unwrap_or(0)
                    == trajx_sensors::ars548::OBJECT_LIST_LEN as u64
            })
            .expect("the real object-list datagram"),
    )
    .unwrap();
    let mut sim = Simulation::new(&s).unwrap();
    let mut pending = None;
    let mut checked = 0;
    for ev in sim.by_ref() {
        match ev.kind {
            SimEventKind::RadarDatagram { bytes, .. } => pending = Some(bytes),
            SimEventKind::RadarFrame(f) => {
                let bytes = pending.take().expect("datagram precedes its frame");
                assert_eq!(bytes.len(), real.len(), "same size as the real capture");
                // same SOME/IP service / method header as the real sensor's
                assert_eq!(bytes[..4], real[..4]);
                let list = trajx_sensors::ars548::decode_object_list(&bytes).unwrap();
                let back = list.to_radar_frame(f.sensor);
                assert_eq!(back.objects.len(), f.objects.len());
                assert_eq!(back.t, f.t);
                for (a, b) in back.objects.iter().zip(&f.objects) {
                    assert_eq!(a.object_id, b.object_id);
                    assert_eq!(a.reference_point, b.reference_point);
                    assert!((a.position_m[0] - b.position_m[0]).abs() < 1e-4);
                    assert!((a.position_m[1] - b.position_m[1]).abs() < 1e-4);
                }
                checked += 1;
            }
            _ => {}
        }
    }
    assert!(checked > 150, "{checked} cycles");
}

#[test]
fn traffic_flows_merges_and_never_collides() {
    let s = scene("traffic_long");
    let mut sim = Simulation::new(&s).unwrap();
    sim.run_to_end();
    let truth = sim.ground_truth();
    let road = Road::new(&s.road);
    // inflow: about 20 vehicles per minute (Poisson: 100 +- 10 expected in 5 min)
    let per_min = truth.len() as f64 / (s.duration_secs / 60.0);
    assert!((15.0..25.0).contains(&per_min), "{per_min} veh/min");
    let mut merges = 0;
    let mut stuck = 0;
    for v in truth {
        let started_on_ramp = v.samples[0].lane == road.accel_lane();
        if started_on_ramp {
            if v.samples.iter().any(|p| p.lane != road.accel_lane()) {
                merges += 1;
            } else if v.samples.last().unwrap().position_m[0] < s.road.accel_lane_end_x_m {
                stuck += 1;
            }
        }
        // speeds stay plausible
        for p in &v.samples {
            let sp = p.velocity_mps[0].hypot(p.velocity_mps[1]);
            assert!(sp < 45.0, "{sp} m/s");
        }
    }
    assert!(merges >= 10, "{merges} merges");
    assert_eq!(
        stuck, 0,
        "vehicles drove past the end of the acceleration lane"
    );
    // no overlaps between vehicles in the same lane (front-to-rear along x)
    let mut by_t: std::collections::BTreeMap<i64, Vec<(u8, f64, f64, f64)>> = Default::default();
    for v in truth {
        for p in v.samples.iter().step_by(10) {
            by_t.entry(p.t.as_nanos()).or_default().push((
                p.lane,
                p.position_m[0],
                p.position_m[1],
                v.length_m,
            ));
        }
    }
    for vs in by_t.values() {
        for (i, a) in vs.iter().enumerate() {
            for b in &vs[i + 1..] {
                let same_lane = (a.2 - b.2).abs() < 1.5;
                if same_lane {
                    let (front, back) = if a.1 < b.1 { (a, b) } else { (b, a) };
                    // back vehicle's front must stay behind the front vehicle's rear
                    assert!(back.1 > front.1 + front.3, "overlap: {front:?} {back:?}");
                }
            }
        }
    }
}

#[test]
fn paper_experiment_has_its_ten_runs_through_the_evaluation_interval() {
    let s = scene("paper_experiment");
    let entries = s
        .test_vehicle
        .runs
        .iter()
        .filter(|r| r.kind == RunKind::HighwayEntry)
        .count();
    assert_eq!((entries, s.test_vehicle.runs.len()), (7, 10));
    let mut sim = Simulation::new(&s).unwrap();
    let mut fixes = [0usize; 10];
    for ev in sim.by_ref() {
        if let SimEventKind::Dgps(f) = ev.kind {
            fixes[f.run] += 1;
        }
    }
    for (run, n_fixes) in fixes.iter().enumerate() {
        let v = sim
            .ground_truth()
            .iter()
            .find(|v| v.test_run == Some(run))
            .unwrap_or_else(|| panic!("run {run} missing"));
        let xs: Vec<f64> = v.samples.iter().map(|p| p.position_m[0]).collect();
        assert!(
            xs[0] > 300.0 && *xs.last().unwrap() < 0.0,
            "run {run} passes the sensors"
        );
        // accelerates and brakes inside 35-135 m
        let acc: Vec<f64> = v
            .samples
            .windows(11)
            .filter(|w| (30.0..140.0).contains(&w[5].position_m[0]))
            .map(|w| {
                let sp = |p: &trajx_sim::TruthSample| p.velocity_mps[0].hypot(p.velocity_mps[1]);
                (sp(&w[10]) - sp(&w[0])) / w[10].t.secs_since(w[0].t)
            })
            .collect();
        let max = acc.iter().copied().fold(f64::MIN, f64::max);
        let min = acc.iter().copied().fold(f64::MAX, f64::min);
        assert!(
            max > 0.5 || min < -0.5,
            "run {run}: accel in view {min}..{max}"
        );
        // dGPS at 100 Hz while on the road
        let secs = v.samples.last().unwrap().t.secs_since(v.samples[0].t);
        assert!((*n_fixes as f64 - 100.0 * secs).abs() < 3.0, "run {run}");
        if s.test_vehicle.runs[run].kind == RunKind::HighwayEntry {
            assert_eq!(v.samples[0].lane, 2);
            assert_ne!(v.samples.last().unwrap().lane, 2, "run {run} merged");
        }
    }
}

#[test]
fn dgps_errors_match_the_configuration_and_clock_offset() {
    let mut s = scene("paper_experiment");
    s.duration_secs = 100.0;
    let geo = SiteGeo::from_config(&s.dgps).unwrap();
    let mut sim = Simulation::new(&s).unwrap();
    let fixes: Vec<_> = sim
        .by_ref()
        .filter_map(|e| match e.kind {
            SimEventKind::Dgps(f) => Some(f),
            _ => None,
        })
        .collect();
    assert!(fixes.len() > 3000);
    let mut errs = Vec::new();
    for f in &fixes {
        assert_eq!(
            f.t.nanos_since(f.t_true),
            (s.dgps.clock_offset_secs * 1e9).round() as i64
        );
        let v = sim
            .ground_truth()
            .iter()
            .find(|v| v.test_run == Some(f.run))
            .unwrap();
        let i = v.samples.partition_point(|p| p.t < f.t_true);
        let p = &v.samples[i.min(v.samples.len() - 1)];
        if p.t != f.t_true {
            continue;
        }
        let a = s.test_vehicle.antenna_offset_m;
        let (sn, cs) = p.heading_rad.sin_cos();
        let ant = [
            p.position_m[0] + cs * a[0] - sn * a[1],
            p.position_m[1] + sn * a[0] + cs * a[1],
        ];
        let m = geo.setup_from_enu(geo.enu_from_geodetic(&f.position));
        errs.push([m[0] - ant[0], m[1] - ant[1]]);
    }
    assert!(errs.len() > 1000, "{}", errs.len());
    // Gauss-Markov errors with 5 s correlation: over ~40 s of runs the sample sd is rough;
    // check the magnitude (0.2 m 2DRMS configured: 0.071 m per axis)
    let rms =
        (errs.iter().map(|e| e[0] * e[0] + e[1] * e[1]).sum::<f64>() / errs.len() as f64 / 2.0)
            .sqrt();
    let sigma = s.dgps.horizontal_2drms_m / (2.0 * std::f64::consts::SQRT_2);
    assert!(
        (0.5 * sigma..1.6 * sigma).contains(&rms),
        "rms per axis {rms} vs {sigma}"
    );
}

#[test]
fn nmea_matches_real_receiver_sentences() {
    // The checksum is validated on a real OxTS capture (gpsd test data), and our sentences carry
    // the same number of fields as the real ones of each type.
    let real = std::fs::read_to_string(
        trajx_core::support::shared_data("gnss/rst39.log").expect("gpsd rst39 capture"),
    )
    .unwrap();
    let mut fields: std::collections::HashMap<String, usize> = Default::default();
    let mut checked = 0;
    for line in real.lines().filter(|l| l.starts_with('$')) {
        let Some((body, cs)) = line[1..].split_once('*') else {
            continue;
        };
        let want = u8::from_str_radix(cs.trim(), 16).unwrap();
        assert_eq!(nmea_checksum(body), want, "{line}");
        checked += 1;
        fields.insert(body[2..5].to_string(), body.split(',').count());
    }
    assert!(checked > 50);
    let mut s = scene("merge_short");
    s.duration_secs = 20.0;
    let dir = tempfile::tempdir().unwrap();
    let files =
        trajx_sim::output::write_scene(Simulation::new(&s).unwrap(), dir.path(), false).unwrap();
    let ours = std::fs::read_to_string(&files.dgps_nmea).unwrap();
    let mut types = std::collections::HashSet::new();
    for line in ours.lines() {
        let (body, cs) = line[1..].split_once('*').unwrap();
        assert_eq!(nmea_checksum(body), u8::from_str_radix(cs, 16).unwrap());
        let ty = &body[2..5];
        types.insert(ty.to_string());
        if let Some(n) = fields.get(ty) {
            assert_eq!(body.split(',').count(), *n, "field count of {ty}: {line}");
        }
    }
    for ty in ["GGA", "RMC", "HDT", "VTG"] {
        assert!(types.contains(ty), "{ty} missing");
    }
    assert!(fields.contains_key("GGA") && fields.contains_key("RMC"));
}

#[test]
fn scenario_files_round_trip_through_toml() {
    for name in ["merge_short", "paper_experiment", "traffic_long"] {
        let s = scene(name);
        let back = Scenario::from_toml_str(&s.to_toml_string().unwrap()).unwrap();
        assert_eq!(s, back, "{name}");
    }
    assert!(Scenario::from_toml_str("seed = 1\nno_such_field = 2").is_err());
    assert!(Scenario::from_toml_str("duration_secs = -1.0").is_err());
}

#[test]
fn file_outputs_pass_an_independent_python_check() {
    let python = trajx_core::support::test_python().expect("test Python (make setup)");
    let mut s = scene("merge_short");
    s.duration_secs = 30.0;
    let dir = tempfile::tempdir().unwrap();
    let files =
        trajx_sim::output::write_scene(Simulation::new(&s).unwrap(), dir.path(), true).unwrap();
    assert!(files.frames_jsonl.as_ref().is_some_and(|p| p.exists()));
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/check_outputs.py");
    let out = std::process::Command::new(python)
        .arg(&script)
        .arg(dir.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(summary["ok"], true);
    assert!(summary["fixes"].as_u64().unwrap() > 1000, "{summary}");
}

#[test]
fn surveyed_points_give_a_homography_that_maps_footpoints_to_the_road() {
    // What the pipeline does with the site description: undistort the clicked pixels with the
    // camera model, fit a homography to the surveyed road points (`survey_homography`, as
    // `trajx-rs demo` fits it), then map pixels of road points it has not seen.
    let s = scene("merge_short");
    let sim = Simulation::new(&s).unwrap();
    let site = sim.site();
    assert!(
        site.homography_points.len() >= 20,
        "{}",
        site.homography_points.len()
    );
    let cfg = trajx_geometry::camera::UndistortConfig::default();
    let model = &site.camera.geometry.model;
    let h = site.survey_homography(Some(model)).unwrap().homography;
    let mut worst: f64 = 0.0;
    for x in [40.0, 70.0, 100.0, 130.0] {
        for y in [-1.83, 1.83, 5.49] {
            let px = site.camera.project([x, y, 0.0]).unwrap();
            let q = h.apply(model.undistort_pixel(px, &cfg).unwrap()).unwrap();
            // error grows with range: survey noise 2 cm, clicks 0.5 px (0.2 m/px along x at 130 m)
            let tol = 0.02 + 0.3 * (x / 130.0_f64).powi(2);
            let e = (q[0] - x).hypot(q[1] - y);
            assert!(e < tol, "({x}, {y}) -> {q:?}: {e} m");
            worst = worst.max(e);
        }
    }
    assert!(worst > 0.0);
}

#[test]
fn camera_sees_entering_vehicles_from_about_135_m_to_35_m() {
    // paper IV: "a vehicle entering the highway becomes visible at a distance of just over
    // 135 m and stops being fully visible at just under 35 m"; straight traffic is seen farther
    let mut s = scene("paper_experiment");
    s.duration_secs = 160.0; // runs 0-3: entry, entry, straight, entry
    let mut sim = Simulation::new(&s).unwrap().with_labels();
    sim.run_to_end();
    for run in 0..4 {
        let v = sim
            .ground_truth()
            .iter()
            .find(|v| v.test_run == Some(run))
            .unwrap();
        let traj = v.to_trajectory();
        let xs: Vec<f64> = sim
            .camera_observations()
            .iter()
            .filter(|o| o.truth.iter().any(|t| t.vehicle_id == Some(v.id)))
            .filter_map(|o| traj.interpolate(o.frame.t).map(|p| p.position_m[0]))
            .collect();
        let far = xs.iter().copied().fold(f64::MIN, f64::max);
        let near = xs.iter().copied().fold(f64::MAX, f64::min);
        if s.test_vehicle.runs[run].kind == RunKind::HighwayEntry {
            assert!(
                (135.0..145.0).contains(&far),
                "run {run}: first seen at {far} m"
            );
        } else {
            assert!(far > 160.0, "run {run}: first seen at {far} m");
        }
        assert!(
            (25.0..36.0).contains(&near),
            "run {run}: last seen at {near} m"
        );
    }
}
