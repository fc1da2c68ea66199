//! Fuzz properties (issue 22, finding 4): detection-frame and radar-frame JSON (what cameras
//! send the daemon as datagrams, what recordings hold) over arbitrary and mutated bytes: decoding
//! never panics, and a decoded frame's boxes and times can be used without panicking. Bounded
//! case counts; `TRAJX_FUZZ_CASES=N` for a longer run.
#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

mod common;

use common::fuzz::{edits, fuzz, mutate};
use proptest::prelude::*;
use trajx_core::{
    BBox, CameraDetection, DetectionFrame, ObjectClass, RadarFrame, SensorId, Timestamp,
};

fn sample_frame() -> Vec<u8> {
    let d = CameraDetection {
        t: Timestamp::from_secs_f64(1_700_000_000.25),
        sensor: SensorId(3),
        bbox: BBox::new(100.0, 200.0, 180.0, 260.0).unwrap(),
        class: ObjectClass::Car,
        score: 0.875,
    };
    serde_json::to_vec(&DetectionFrame {
        t: d.t,
        sensor: d.sensor,
        detections: vec![d, d],
    })
    .unwrap()
}

fn check(bytes: &[u8]) -> Result<(), TestCaseError> {
    if let Ok(f) = serde_json::from_slice::<DetectionFrame>(bytes) {
        // what the receiver does with a frame's time: its offset to the receive clock
        let _ = Timestamp::now().secs_since(f.t);
        for d in &f.detections {
            let _ = d.bbox.area_px2();
            let _ = d.bbox.iou(&d.bbox);
        }
    }
    let _ = serde_json::from_slice::<RadarFrame>(bytes);
    Ok(())
}

#[test]
fn detection_frame_json_never_panics_on_arbitrary_or_mutated_bytes() {
    let base = sample_frame();
    assert!(serde_json::from_slice::<DetectionFrame>(&base).is_ok());
    fuzz(256, proptest::collection::vec(any::<u8>(), 0..512), |b| {
        check(&b)
    });
    fuzz(512, edits(), |e| check(&mutate(&base, &e)));
}
