//! Zhang calibration against OpenCV's `calibrateCamera` on the same synthetic corners
//! (`fixtures/geometry/checkerboard_opencv.json`, made by `scripts/make_calibration_fixture.py`).
#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use trajx_geometry::{CalibrationConfig, CalibrationView, calibrate};

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap()
}

#[test]
fn agrees_with_opencv_and_recovers_the_truth() {
    let path = trajx_core::support::fixture("geometry/checkerboard_opencv.json");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("fixture {} missing: {e}", path.display()));
    let j: serde_json::Value = serde_json::from_str(&text).unwrap();
    let pts = |v: &serde_json::Value| -> Vec<[f64; 2]> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|p| [f(&p[0]), f(&p[1])])
            .collect()
    };
    let views: Vec<CalibrationView> = j["views"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| CalibrationView {
            object_points: pts(&v["object_points"]),
            image_points: pts(&v["image_points"]),
        })
        .collect();
    assert_eq!(views.len(), 15);
    let w = u32::try_from(j["image_width_px"].as_u64().unwrap()).unwrap();
    let h = u32::try_from(j["image_height_px"].as_u64().unwrap()).unwrap();
    let c = calibrate(&views, w, h, &CalibrationConfig::default()).unwrap();
    let k = &c.model.intrinsics;
    let d = c.model.distortion.to_opencv();
    let cv = &j["opencv"];
    let truth = &j["truth"];
    eprintln!(
        "trajx: fx {:.4} fy {:.4} cx {:.4} cy {:.4} dist {:?} rms {:.6} ({} iterations)",
        k.fx_px, k.fy_px, k.cx_px, k.cy_px, d, c.rms_reprojection_px, c.iterations
    );
    eprintln!(
        "opencv: fx {:.4} fy {:.4} cx {:.4} cy {:.4} dist {} rms {:.6}",
        f(&cv["fx_px"]),
        f(&cv["fy_px"]),
        f(&cv["cx_px"]),
        f(&cv["cy_px"]),
        cv["dist_k1_k2_p1_p2_k3"],
        f(&cv["rms_px"])
    );
    // Truth: focal lengths within 0.5 %, RMS near the noise level (0.1 px per coordinate, so
    // about 0.14 px for the residual vector).
    for (got, key) in [(k.fx_px, "fx_px"), (k.fy_px, "fy_px")] {
        let t = f(&truth[key]);
        assert!((got - t).abs() / t < 0.005, "{key} {got} vs truth {t}");
    }
    let noise = f(&j["noise_px"]);
    assert!(
        c.rms_reprojection_px > noise && c.rms_reprojection_px < 1.6 * noise,
        "rms {}",
        c.rms_reprojection_px
    );
    // OpenCV: same cost function, same minimum.
    for (got, key, tol) in [
        (k.fx_px, "fx_px", 0.01),
        (k.fy_px, "fy_px", 0.01),
        (k.cx_px, "cx_px", 0.01),
        (k.cy_px, "cy_px", 0.01),
    ] {
        let o = f(&cv[key]);
        assert!((got - o).abs() < tol, "{key} {got} vs OpenCV {o}");
    }
    for (i, got) in d.iter().enumerate() {
        let o = f(&cv["dist_k1_k2_p1_p2_k3"][i]);
        assert!((got - o).abs() < 1e-4, "dist[{i}] {got} vs OpenCV {o}");
    }
    assert!((c.rms_reprojection_px - f(&cv["rms_px"])).abs() < 1e-5);
    // Poses too.
    for (i, pose) in c.camera_from_board.iter().enumerate() {
        let t = pose.translation();
        for a in 0..3 {
            let o = f(&cv["tvecs"][i][a]);
            assert!((t[a] - o).abs() < 1e-4, "view {i} t[{a}] {} vs {o}", t[a]);
        }
    }
}
