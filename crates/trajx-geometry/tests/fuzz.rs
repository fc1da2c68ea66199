//! Fuzz properties (issue 22, finding 4): camera calibration files (ROS `camera_info` YAML,
//! TOML, JSON) over arbitrary and mutated text never panic, and a calibration that parses
//! holds a usable model (projecting a point does not panic). Bounded case counts;
//! `TRAJX_FUZZ_CASES=N` for a longer run.
#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

#[path = "../../trajx-core/tests/common/fuzz.rs"]
mod fuzz_support;

use fuzz_support::{edits, fuzz, mutate};
use proptest::prelude::*;
use trajx_geometry::{CameraCalibration, CameraModel, Distortion, Intrinsics};

fn calibration() -> CameraCalibration {
    CameraCalibration {
        model: CameraModel::new(
            1920,
            1080,
            Intrinsics {
                fx_px: 1400.0,
                fy_px: 1395.0,
                cx_px: 965.0,
                cy_px: 538.0,
            },
            Distortion {
                k1: -0.32,
                k2: 0.12,
                p1: 0.0009,
                p2: -0.0006,
                k3: -0.02,
            },
        )
        .unwrap(),
        camera_from_setup: None,
        rms_reprojection_px: Some(0.21),
    }
}

fn check(bytes: &[u8]) -> Result<(), TestCaseError> {
    let text = String::from_utf8_lossy(bytes);
    for c in [
        CameraCalibration::from_camera_info_yaml(&text),
        CameraCalibration::from_toml(&text),
        CameraCalibration::from_json(&text),
    ]
    .into_iter()
    .flatten()
    {
        let _ = c
            .model
            .undistort_pixel([500.0, 400.0], &trajx_geometry::UndistortConfig::default());
        let _ = c.model.distort_pixel([500.0, 400.0]);
    }
    Ok(())
}

#[test]
fn calibration_files_never_panic_on_arbitrary_or_mutated_text() {
    let c = calibration();
    let yaml = c.to_camera_info_yaml("cam").unwrap();
    let toml = c.to_toml().unwrap();
    let json = c.to_json().unwrap();
    fuzz(128, proptest::collection::vec(any::<u8>(), 0..512), |b| {
        check(&b)
    });
    for base in [yaml, toml, json] {
        assert!(check(base.as_bytes()).is_ok());
        fuzz(128, edits(), |e| check(&mutate(base.as_bytes(), &e)));
    }
}
