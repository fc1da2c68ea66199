//! The sensor models against their own specification.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use trajx_core::{ObjectClass, Timestamp};
use trajx_sim::camera::{CameraModel, SiteCamera};
use trajx_sim::radar::{RadarModel, RadarObjectKind};
use trajx_sim::{CameraConfig, RadarConfig, Scenario, Simulation, VehicleState};

fn car(id: u64, x: f64, y: f64) -> VehicleState {
    VehicleState {
        id,
        class: ObjectClass::Car,
        length_m: 4.5,
        width_m: 1.8,
        height_m: 1.5,
        position_m: [x, y],
        velocity_mps: [-25.0, 0.0],
        heading_rad: std::f64::consts::PI,
        lane: 0,
        test_run: None,
    }
}

fn t(i: usize) -> Timestamp {
    Timestamp::from_nanos(1_700_000_000_000_000_000 + i as i64 * 40_000_000)
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, var.sqrt())
}

fn merge_scene() -> Scenario {
    Scenario::load(&trajx_core::support::fixture("scenarios/merge_short.toml"))
        .expect("fixtures/scenarios/merge_short.toml")
}

#[test]
fn camera_edge_noise_matches_its_configuration() {
    let scenario = merge_scene();
    let mut sim = Simulation::new(&scenario).unwrap().with_labels();
    sim.run_to_end();
    let cfg = &scenario.camera;
    let mut errs: [Vec<f64>; 4] = Default::default();
    // lag-1 pairs of the left-edge error of the same vehicle in consecutive frames
    let mut last: std::collections::HashMap<u64, (usize, f64)> = Default::default();
    let mut pairs = Vec::new();
    for (k, obs) in sim.camera_observations().iter().enumerate() {
        for (d, tr) in obs.frame.detections.iter().zip(&obs.truth) {
            let (Some(c), Some(id)) = (tr.clean_bbox, tr.vehicle_id) else {
                continue;
            };
            let (w, h) = (c.width_px(), c.height_px());
            let e = [
                (d.bbox.x_min_px - c.x_min_px) / w,
                (d.bbox.y_min_px - c.y_min_px) / h,
                (d.bbox.x_max_px - c.x_max_px) / w,
                (d.bbox.y_max_px - c.y_max_px) / h,
            ];
            for (i, v) in e.iter().enumerate() {
                errs[i].push(*v);
            }
            if let Some((kl, el)) = last.get(&id)
                && *kl + 1 == k
            {
                pairs.push((*el, e[0]));
            }
            last.insert(id, (k, e[0]));
        }
    }
    assert!(errs[0].len() > 1000, "{} detections", errs[0].len());
    let (vf, vs) = (
        cfg.edge_noise_frac.powi(2),
        cfg.edge_noise_slow_frac.powi(2),
    );
    let total = (vf + vs).sqrt();
    for e in &errs {
        let (m, sd) = mean_sd(e);
        // the slow part (2 s) makes the mean of ~13 vehicles wander: 3 sigma of its average
        assert!(
            m.abs() < 3.0 * cfg.edge_noise_slow_frac / 13f64.sqrt(),
            "mean {m}"
        );
        assert!(
            (sd / total - 1.0).abs() < 0.15,
            "sd {sd} vs configured {total}"
        );
    }
    let (ma, sa) = mean_sd(&pairs.iter().map(|p| p.0).collect::<Vec<_>>());
    let (mb, sb) = mean_sd(&pairs.iter().map(|p| p.1).collect::<Vec<_>>());
    let cov = pairs.iter().map(|p| (p.0 - ma) * (p.1 - mb)).sum::<f64>() / pairs.len() as f64;
    let rho = cov / (sa * sb);
    let rho_slow = (-1.0 / (cfg.rate_hz * cfg.edge_noise_slow_secs)).exp();
    let want = (cfg.edge_noise_rho * vf + rho_slow * vs) / (vf + vs);
    assert!(
        (rho - want).abs() < 0.08,
        "lag-1 correlation {rho} vs configured {want}"
    );
}

#[test]
fn camera_boxes_reproject_to_the_truth() {
    // The clean box's bottom centre maps back onto the road at the vehicle's lower front
    // centre; the noisy box's within the propagated noise.
    let cfg = CameraConfig {
        miss_start_prob: 0.0,
        false_positives_per_frame: 0.0,
        // white-ish noise so that 20 frames per position give a fair sample
        edge_noise_slow_frac: 0.0,
        ..CameraConfig::default()
    };
    let cam = SiteCamera::from_config(&cfg).unwrap();
    let mut model = CameraModel::new(&cfg).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut normalised = Vec::new();
    for (i, x) in (40..=130).step_by(5).enumerate() {
        for (j, y) in [-1.83, 1.83, 5.49].into_iter().enumerate() {
            let v = car((i * 3 + j) as u64, f64::from(x), y);
            for k in 0..20 {
                let obs = model.observe(t(k), &[v], &mut rng);
                let Some(d) = obs.frame.detections.first() else {
                    continue;
                };
                let clean = obs.truth[0].clean_bbox.unwrap();
                let p0 = cam.pixel_to_road(clean.bottom_centre_px()).unwrap();
                // the lower edge is the front tyres' contact line, one overhang behind the front
                let oh = trajx_sim::traffic::front_overhang_m(v.class);
                assert!(
                    (p0[0] - (v.position_m[0] + oh)).abs() < 0.05,
                    "{p0:?} vs {v:?}"
                );
                assert!((p0[1] - v.position_m[1]).abs() < 0.25, "{p0:?} vs {v:?}");
                // noisy: the bottom edge moved by e * h pixels; its ground error over the
                // ground error of one configured sigma must be ~N(0, 1)
                let p = cam.pixel_to_road(d.bbox.bottom_centre_px()).unwrap();
                let mut sig_px = clean.bottom_centre_px();
                sig_px[1] += cfg.edge_noise_frac * clean.height_px();
                let ps = cam.pixel_to_road(sig_px).unwrap();
                normalised.push((p[0] - p0[0]) / (ps[0] - p0[0]));
            }
        }
    }
    let (m, sd) = mean_sd(&normalised);
    assert!(normalised.len() > 900);
    assert!(m.abs() < 0.2, "mean {m}");
    // the x error comes from the bottom edge alone: sd 1 (the noise of the bottom edge)
    assert!((sd - 1.0).abs() < 0.15, "sd {sd}");
}

#[test]
fn camera_sees_nothing_outside_its_field_of_view() {
    let cfg = CameraConfig {
        false_positives_per_frame: 0.0,
        miss_start_prob: 0.0,
        ..CameraConfig::default()
    };
    let mut model = CameraModel::new(&cfg).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    // behind the camera, under it, too far, off to the side, on the hidden ramp
    let outside = [
        car(1, -20.0, 0.0),
        car(2, 10.0, 0.0),
        car(3, 400.0, 0.0),
        car(4, 60.0, 40.0),
        car(5, 200.0, 10.0),
    ];
    for k in 0..200 {
        let obs = model.observe(t(k), &outside, &mut rng);
        assert!(obs.frame.detections.is_empty(), "{:?}", obs.truth);
    }
    // and everything inside is seen
    let inside = [
        car(6, 60.0, -1.83),
        car(7, 100.0, 1.83),
        car(8, 130.0, 5.49),
    ];
    let obs = model.observe(t(300), &inside, &mut rng);
    assert_eq!(obs.frame.detections.len(), 3, "{:?}", obs.truth);
}

#[test]
fn occluded_vehicles_are_not_detected() {
    let cfg = CameraConfig {
        false_positives_per_frame: 0.0,
        miss_start_prob: 0.0,
        ..CameraConfig::default()
    };
    let mut model = CameraModel::new(&cfg).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    // a truck right in front of a car in the same lane, seen from behind the truck's front
    let mut truck = car(1, 70.0, 1.83);
    truck.class = ObjectClass::Truck;
    truck.length_m = 16.5;
    truck.width_m = 2.55;
    truck.height_m = 4.0;
    let hidden = car(2, 90.0, 1.83);
    for k in 0..100 {
        let obs = model.observe(t(k), &[hidden, truck], &mut rng);
        assert!(
            obs.truth.iter().all(|d| d.vehicle_id != Some(2)),
            "occluded car detected: {:?}",
            obs.truth
        );
        assert!(obs.truth.iter().any(|d| d.vehicle_id == Some(1)));
    }
    // in the next lane it is visible again
    let beside = car(3, 90.0, -1.83);
    let obs = model.observe(t(200), &[beside, truck], &mut rng);
    assert!(
        obs.truth.iter().any(|d| d.vehicle_id == Some(3)),
        "{:?}",
        obs.truth
    );
}

fn clean_radar() -> RadarConfig {
    RadarConfig {
        dropout_start_prob: 0.0,
        ghosts_per_cycle: 0.0,
        split_start_prob: 0.0,
        ..RadarConfig::default()
    }
}

#[test]
fn radar_error_statistics_match_the_configuration() {
    let cfg = clean_radar();
    let mut model = RadarModel::new(&cfg, 100.0);
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let vehicles: Vec<VehicleState> = (0..100)
        .map(|i| car(i, 40.0 + 2.0 * i as f64, -4.0 + 0.1 * i as f64))
        .collect();
    let (mut dr, mut daz, mut drr, mut nees) = (vec![], vec![], vec![], vec![]);
    let (mut lat_near, mut lat_far) = (vec![], vec![]);
    for k in 0..300 {
        let obs = model.observe(t(k), &vehicles, &mut rng);
        assert_eq!(obs.frame.objects.len(), 50, "capacity: nearest 50");
        for (o, tr) in obs.frame.objects.iter().zip(&obs.truth) {
            assert_eq!(tr.kind, RadarObjectKind::Real);
            let r = o.position_m[0].hypot(o.position_m[1]);
            let az = o.position_m[1].atan2(o.position_m[0]);
            dr.push(r - tr.range_m);
            daz.push(az - tr.azimuth_rad);
            let ur = [tr.azimuth_rad.cos(), tr.azimuth_rad.sin()];
            let rr = o.velocity_mps[0] * ur[0] + o.velocity_mps[1] * ur[1];
            let rr_true = tr.velocity_mps[0] * ur[0] + tr.velocity_mps[1] * ur[1];
            drr.push(rr - rr_true);
            let e = [
                o.position_m[0] - tr.position_m[0],
                o.position_m[1] - tr.position_m[1],
            ];
            let c = o.position_cov;
            let det = c[0][0] * c[1][1] - c[0][1] * c[1][0];
            nees.push(
                (c[1][1] * e[0] * e[0] - 2.0 * c[0][1] * e[0] * e[1] + c[0][0] * e[1] * e[1]) / det,
            );
            let lat = -ur[1] * e[0] + ur[0] * e[1];
            if tr.range_m < 80.0 {
                lat_near.push(lat);
            } else if tr.range_m > 110.0 {
                lat_far.push(lat);
            }
        }
    }
    let (m, sd) = mean_sd(&dr);
    assert!(
        m.abs() < 0.03 && (sd / cfg.range_sigma_m - 1.0).abs() < 0.08,
        "range {m} {sd}"
    );
    let (m, sd) = mean_sd(&daz);
    let s_az = cfg.azimuth_sigma_deg.to_radians();
    assert!(
        m.abs() < 0.1 * s_az && (sd / s_az - 1.0).abs() < 0.08,
        "azimuth {m} {sd}"
    );
    let (m, sd) = mean_sd(&drr);
    assert!(
        m.abs() < 0.02 && (sd / cfg.range_rate_sigma_mps - 1.0).abs() < 0.08,
        "range rate {m} {sd}"
    );
    // the reported covariance describes the error: mean NEES of a 2-D Gaussian is 2
    let (m, _) = mean_sd(&nees);
    assert!((m - 2.0).abs() < 0.2, "NEES {m}");
    // lateral error grows with range
    let (_, s_near) = mean_sd(&lat_near);
    let (_, s_far) = mean_sd(&lat_far);
    assert!(s_far > 1.5 * s_near, "lateral sd near {s_near} far {s_far}");
}

#[test]
fn radar_sees_nothing_outside_its_field_of_view() {
    let cfg = RadarConfig::default();
    let mut model = RadarModel::new(&cfg, 7.8);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let outside = [
        car(1, 260.0, 0.0), // beyond 250 m
        car(2, -30.0, 0.0), // behind
        car(3, 20.0, 30.0), // outside +-30 deg
        car(4, 5.0, 0.0),   // closer than the minimum range
    ];
    for k in 0..500 {
        let obs = model.observe(t(k), &outside, &mut rng);
        assert!(obs.frame.objects.is_empty(), "{:?}", obs.truth);
    }
    let inside = [car(5, 240.0, 0.0), car(6, 50.0, 5.5)];
    let mut seen = [0, 0];
    for k in 0..500 {
        let obs = model.observe(t(k), &inside, &mut rng);
        for tr in &obs.truth {
            if tr.kind == RadarObjectKind::Real {
                seen[usize::try_from(tr.vehicle_id - 5).unwrap()] += 1;
            }
        }
    }
    // drop-outs are rare
    assert!(seen.iter().all(|s| *s > 450), "{seen:?}");
}

#[test]
fn radar_reports_ghosts_splits_and_dropouts_at_their_rates() {
    let cfg = RadarConfig {
        ghosts_per_cycle: 0.05,
        split_start_prob: 0.05,
        dropout_start_prob: 0.02,
        ..RadarConfig::default()
    };
    let mut model = RadarModel::new(&cfg, 7.8);
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let mut truck = car(1, 80.0, 1.83);
    truck.length_m = 16.0;
    let cars = [truck, car(2, 120.0, -1.83)];
    let (mut ghosts, mut splits, mut real) = (0, 0, 0);
    let cycles = 4000;
    for k in 0..cycles {
        let obs = model.observe(t(k), &cars, &mut rng);
        for tr in &obs.truth {
            match tr.kind {
                RadarObjectKind::Ghost => {
                    ghosts += 1;
                    // mirrored across the guard rail
                    assert!(model.to_setup(tr.position_m)[1] > 7.8);
                }
                RadarObjectKind::Split => splits += 1,
                RadarObjectKind::Real => real += 1,
            }
        }
    }
    // ghosts: 0.05 births per cycle x 5 cycles mean life = 0.25 per cycle
    let g = f64::from(ghosts) / cycles as f64;
    assert!((0.15..0.35).contains(&g), "ghosts per cycle {g}");
    assert!(splits > 500, "splits {splits}");
    // drop-outs: 2 % starts x mean 3 cycles ~ 6 % of cycles missing
    let miss = 1.0 - f64::from(real) / (2.0 * cycles as f64);
    assert!((0.02..0.10).contains(&miss), "drop-out fraction {miss}");
}

mod laws {
    use proptest::prelude::*;
    use trajx_sim::camera::SiteCamera;
    use trajx_sim::dgps::SiteGeo;
    use trajx_sim::{CameraConfig, DgpsConfig};

    proptest! {
        #[test]
        fn camera_projection_and_ground_back_projection_are_inverse(
            x in 30.0..300.0f64, y in -12.0..12.0f64, pitch in 3.0..10.0f64, k1 in -0.1..0.05f64,
        ) {
            let cfg = CameraConfig { pitch_deg: pitch, distortion: [k1, 0.0, 0.0, 0.0, 0.0], ..CameraConfig::default() };
            let cam = SiteCamera::from_config(&cfg).unwrap();
            if let Some(px) = cam.project([x, y, 0.0]) {
                let q = cam.pixel_to_road(px).unwrap();
                prop_assert!((q[0] - x).abs() < 1e-6 * x && (q[1] - y).abs() < 1e-6 * x, "{:?}", q);
            }
        }

        #[test]
        fn setup_wgs84_round_trip(x in -500.0..500.0f64, y in -500.0..500.0f64, z in -5.0..20.0f64, az in 0.0..360.0f64) {
            let geo = SiteGeo::from_config(&DgpsConfig { setup_azimuth_deg: az, ..DgpsConfig::default() }).unwrap();
            let g = geo.geodetic_from_setup([x, y, z]).unwrap();
            let back = geo.setup_from_geodetic(&g);
            prop_assert!((back[0] - x).abs() < 1e-6 && (back[1] - y).abs() < 1e-6 && (back[2] - z).abs() < 1e-6);
        }
    }
}
