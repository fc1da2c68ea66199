//! Homography fits on real surveyed points (OTVision) and with synthetic outliers.
#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use trajx_core::{BBox, CameraDetection, ObjectClass, SensorId, Timestamp};
use trajx_geometry::{
    Homography, HomographyConfig, PixelNoise, Pose2, RansacConfig, camera_measurement,
    fit_homography,
};

const OTV: &str = "mot/otvision-cars-cyclist";

/// The 5 surveyed reference points: pixel -> UTM zone 32N `(easting, northing)`.
fn otvision_refpts() -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
    let path = trajx_core::support::shared_data(&format!(
        "{OTV}/Testvideo_Cars-Cyclist_FR20_2020-01-01_00-00-00.otrfpts"
    ))
    .expect("OTVision reference points");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let mut keys: Vec<&String> = json.as_object().unwrap().keys().collect();
    keys.sort();
    let (mut px, mut utm) = (Vec::new(), Vec::new());
    for k in keys {
        let p = &json[k];
        assert_eq!(p["zone_utm"].as_u64(), Some(32));
        assert_eq!(p["hemisphere"].as_str(), Some("N"));
        px.push([p["x_px"].as_f64().unwrap(), p["y_px"].as_f64().unwrap()]);
        utm.push([
            p["lon_utm"].as_f64().unwrap(),
            p["lat_utm"].as_f64().unwrap(),
        ]);
    }
    (px, utm)
}

#[test]
fn otvision_box_centres_map_within_a_centimetre_of_opencv() {
    let (px, utm) = otvision_refpts();
    assert_eq!(px.len(), 5);
    let fit = fit_homography(&px, &utm, &HomographyConfig::default()).unwrap();
    let path = trajx_core::support::shared_data(&format!("{OTV}/transform/utm-reference.csv"))
        .expect("OTVision UTM reference");
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (cx, cy, ce, cn) = (
        col("x_px"),
        col("y_px"),
        col("easting_m"),
        col("northing_m"),
    );
    let mut worst = 0.0f64;
    let mut n = 0;
    for line in lines.filter(|l| !l.trim().is_empty()) {
        let f: Vec<f64> = line
            .split(',')
            .enumerate()
            .map(|(i, v)| {
                if [cx, cy, ce, cn].contains(&i) {
                    v.parse().unwrap()
                } else {
                    0.0
                }
            })
            .collect();
        // OTVision projected the box centre (x_px, y_px are the centre in its format).
        let q = fit.homography.apply([f[cx], f[cy]]).unwrap();
        worst = worst.max((q[0] - f[ce]).hypot(q[1] - f[cn]));
        n += 1;
    }
    assert_eq!(n, 475, "every detection of utm-reference.csv");
    eprintln!(
        "OTVision: {n} box centres, worst distance to OpenCV's UTM {worst:.3e} m, fit rms {:.3} m",
        fit.rms_inlier_residual
    );
    assert!(worst < 0.01, "worst {worst} m");
}

#[test]
fn otvision_detections_become_valid_measurements() {
    // Every real detection of the clip through the footpoint and its covariance (Setup = UTM
    // here): finite, a valid covariance, and far boxes (high in the image) less certain than
    // near ones.
    let (px, utm) = otvision_refpts();
    let h = fit_homography(&px, &utm, &HomographyConfig::default())
        .unwrap()
        .homography;
    let path = trajx_core::support::shared_data(&format!("{OTV}/transform/utm-reference.csv"))
        .expect("OTVision UTM reference");
    let text = std::fs::read_to_string(path).unwrap();
    let mut n = 0;
    let mut worst_gap = 0.0f64;
    let (mut far, mut near) = (Vec::new(), Vec::new());
    for line in text.lines().skip(1).filter(|l| !l.trim().is_empty()) {
        let f: Vec<&str> = line.split(',').collect();
        let num = |i: usize| f[i].parse::<f64>().unwrap();
        let det = CameraDetection {
            t: Timestamp::from_secs_f64(num(0) / 20.0),
            sensor: SensorId(1),
            bbox: BBox::from_centre_size(num(4), num(5), num(6), num(7)).unwrap(),
            class: match f[2] {
                "car" => ObjectClass::Car,
                "truck" => ObjectClass::Truck,
                "motorcycle" => ObjectClass::Motorcycle,
                _ => ObjectClass::Unknown,
            },
            score: num(3),
        };
        let m =
            camera_measurement(&det, &h, &Pose2::IDENTITY, &PixelNoise::default(), None).unwrap();
        trajx_core::check_cov2("position_cov", &m.position_cov).unwrap();
        let (sx, sy) = (m.position_cov[0][0].sqrt(), m.position_cov[1][1].sqrt());
        assert!(
            sx > 0.0 && sy > 0.0 && sx < 3.0 && sy < 3.0,
            "{line}: sigma {sx} {sy}"
        );
        let major = (m.position_cov[0][0] + m.position_cov[1][1]).sqrt();
        let bottom = det.bbox.y_max_px;
        if bottom < 150.0 {
            far.push(major);
        } else if bottom > 300.0 {
            near.push(major);
        }
        let gap = (m.position_m[0] - num(8)).hypot(m.position_m[1] - num(9));
        worst_gap = worst_gap.max(gap);
        assert!(
            m.width_m.is_some_and(|w| w > 0.0 && w < 20.0),
            "{line}: {m:?}"
        );
        n += 1;
    }
    assert_eq!(n, 475);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    eprintln!(
        "OTVision: {n} measurements; bottom-edge vs box-centre ground points up to {worst_gap:.2} m \
         apart; mean position sigma {:.3} m for {} boxes ending above v = 150 px, {:.3} m for {} \
         below v = 300 px",
        mean(&far),
        far.len(),
        mean(&near),
        near.len()
    );
    assert!(far.len() > 20 && near.len() > 20);
    assert!(mean(&far) > mean(&near));
}

/// A road_from_image of a 1920x1080 camera (metres).
fn truth() -> Homography {
    Homography::from_matrix([
        [0.0123, -0.0021, 3.1],
        [0.0004, -0.0951, 101.0],
        [0.00002, -0.0021, 1.0],
    ])
    .unwrap()
}

#[test]
fn ransac_with_30_percent_outliers_recovers_the_truth() {
    let h = truth();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let noise = Normal::new(0.0, 0.01).unwrap(); // 1 cm on the road
    let (mut src, mut dst, mut is_outlier) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..100 {
        let p = [rng.gen_range(0.0..1920.0), rng.gen_range(600.0..1080.0)];
        let q = h.apply(p).unwrap();
        src.push(p);
        if i % 10 < 3 {
            // Outlier: somewhere else on the road, metres away.
            dst.push([
                q[0] + rng.gen_range(3.0..20.0),
                q[1] - rng.gen_range(3.0..20.0),
            ]);
            is_outlier.push(true);
        } else {
            dst.push([q[0] + noise.sample(&mut rng), q[1] + noise.sample(&mut rng)]);
            is_outlier.push(false);
        }
    }
    let cfg = HomographyConfig {
        ransac: Some(RansacConfig {
            threshold: 0.05,
            seed: 42,
            ..RansacConfig::default()
        }),
        ..HomographyConfig::default()
    };
    let fit = fit_homography(&src, &dst, &cfg).unwrap();
    for (k, (inl, out)) in fit.inliers.iter().zip(&is_outlier).enumerate() {
        assert_eq!(*inl, !out, "pair {k}");
    }
    // Compare with the truth on a grid over the road part of the image.
    let mut worst = 0.0f64;
    for u in (0..=1920).step_by(160) {
        for v in (620..=1080).step_by(40) {
            let p = [f64::from(u), f64::from(v)];
            let a = fit.homography.apply(p).unwrap();
            let b = h.apply(p).unwrap();
            worst = worst.max((a[0] - b[0]).hypot(a[1] - b[1]));
        }
    }
    eprintln!(
        "RANSAC: {} samples, {} refine iterations, inlier rms {:.4} m, worst grid error {worst:.4} m",
        fit.ransac_iterations, fit.refine_iterations, fit.rms_inlier_residual
    );
    assert!(worst < 0.02, "worst grid error {worst} m");
    assert!(fit.rms_inlier_residual < 0.02);
    // Deterministic: the same seed gives the same result, bit for bit.
    let again = fit_homography(&src, &dst, &cfg).unwrap();
    assert_eq!(again, fit);
    // Without RANSAC the outliers ruin the fit: the test is not vacuous.
    let plain = fit_homography(&src, &dst, &HomographyConfig::default()).unwrap();
    let a = plain.homography.apply([960.0, 800.0]).unwrap();
    let b = h.apply([960.0, 800.0]).unwrap();
    assert!((a[0] - b[0]).hypot(a[1] - b[1]) > 0.1);
}
