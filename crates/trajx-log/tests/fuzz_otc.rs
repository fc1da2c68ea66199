//! Fuzz properties (issue 22): OpenTrafficCam's detection and track files (`.otdet`,
//! `.ottrk`) over arbitrary bytes, byte mutations of OTAnalytics' real track file (plain JSON
//! and bz2 as OTVision writes it) never panic, and what parses is what the readers promise:
//! frames ascending by number, each detection's box either built or refused with an error.
//! Bounded case counts; `TRAJX_FUZZ_CASES=N` for a longer run.

#![expect(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "test code: a failed step should stop the test"
)]

#[path = "../../trajx-core/tests/common/fuzz.rs"]
mod fuzz_support;

use std::path::Path;

use fuzz_support::{edits, fuzz, mutate};
use proptest::prelude::*;
use trajx_core::support::shared_data;
use trajx_log::otc::{Otdet, Ottrk, read_json};

/// OTAnalytics' example track file (GPL-3.0, read from `../shared` only): its bz2 bytes.
fn real_bz2() -> Vec<u8> {
    let p =
        shared_data("clients/otanalytics/Testvideo_Cars-Cyclist_FR20_2020-01-01_00-00-00.ottrk")
            .expect("OTAnalytics' example .ottrk (see /work/shared/data/README.md)");
    std::fs::read(p).unwrap()
}

/// Reads `bytes` as a detection file and as a track file: never a panic; what parses keeps
/// the readers' promises.
fn check(path: &Path, bytes: &[u8]) -> Result<(), TestCaseError> {
    std::fs::write(path, bytes).unwrap();
    if let Ok(d) = Otdet::read(path) {
        prop_assert!(
            d.frames.windows(2).all(|w| w[0].frame < w[1].frame),
            "frames not ascending"
        );
        let origin = d.metadata.box_origin();
        for f in &d.frames {
            let _ = f.t();
            for det in &f.detections {
                let _ = det.bbox(origin);
            }
        }
    }
    if let Ok(t) = Ottrk::read(path) {
        let origin = t.metadata.box_origin();
        for det in &t.detections {
            let _ = det.detection.bbox(origin);
        }
        let _ = t.tracks();
    }
    Ok(())
}

#[test]
fn otdet_and_ottrk_never_panic_on_arbitrary_or_mutated_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let bz2 = real_bz2();
    let src = dir.path().join("real.ottrk");
    std::fs::write(&src, &bz2).unwrap();
    // the real file reads, both ways; its plain JSON is the base of the text mutations
    let tracks = Ottrk::read(&src).unwrap();
    assert!(!tracks.detections.is_empty());
    assert!(!Otdet::read(&src).unwrap().frames.is_empty());
    let plain = serde_json::to_vec_pretty(&read_json(&src).unwrap()).unwrap();

    let path = dir.path().join("fuzz.json");
    let n = fuzz(
        200,
        proptest::collection::vec(any::<u8>(), 0..2048),
        |bytes| check(&path, &bytes),
    );
    let m = fuzz(400, edits(), |e| check(&path, &mutate(&plain, &e)));
    // bz2 as OTVision writes it: mutations of the compressed bytes (most fail to decompress,
    // some decompress to other JSON)
    let k = fuzz(100, edits(), |e| check(&path, &mutate(&bz2, &e)));
    assert!(n + m + k >= 700);
}
