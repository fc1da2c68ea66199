//! Fuzz properties (issue 22): OpenTrafficCam reference points (`.otrfpts`, OTVision's pixel ->
//! UTM pairs) over arbitrary bytes and byte mutations of OTVision's real file never panic, and
//! what parses is usable: as many pixel as road points, every coordinate finite. Well-formed
//! files of arbitrary points read back exactly, and a point without a coordinate is refused
//! naming it. Bounded case counts; `TRAJX_FUZZ_CASES=N` for a longer run.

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
use trajx_log::otc::read_point_pairs;

fn real() -> Vec<u8> {
    let p = shared_data(
        "mot/otvision-cars-cyclist/Testvideo_Cars-Cyclist_FR20_2020-01-01_00-00-00.otrfpts",
    )
    .expect("OTVision's reference points (see /work/shared/data/README.md)");
    std::fs::read(p).unwrap()
}

/// Reads `bytes` as an `.otrfpts` file: never a panic; what parses is usable.
fn check(path: &Path, bytes: &[u8]) -> Result<(), TestCaseError> {
    std::fs::write(path, bytes).unwrap();
    if let Ok((src, dst)) = read_point_pairs(path) {
        prop_assert_eq!(src.len(), dst.len());
        prop_assert!(
            src.iter().chain(&dst).flatten().all(|v| v.is_finite()),
            "{src:?} {dst:?}"
        );
    }
    Ok(())
}

#[test]
fn otrfpts_never_panics_on_arbitrary_or_mutated_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("site.otrfpts");
    let base = real();
    // the real file reads: OTVision's points
    std::fs::write(&path, &base).unwrap();
    let (src, dst) = read_point_pairs(&path).unwrap();
    assert!(src.len() >= 4 && src.len() == dst.len(), "{src:?}");
    let n = fuzz(
        300,
        proptest::collection::vec(any::<u8>(), 0..2048),
        |bytes| check(&path, &bytes),
    );
    let m = fuzz(600, edits(), |e| check(&path, &mutate(&base, &e)));
    assert!(n + m >= 900);
}

/// One generated point: key, pixel, road (UTM) coordinates, and whether it names them
/// `x_utm` / `y_utm` (newer OTVision) or `lon_utm` / `lat_utm`.
type Point = (u32, [f64; 2], [f64; 2], bool);

fn points() -> impl Strategy<Value = Vec<Point>> {
    let coord = -1e7f64..1e7;
    proptest::collection::vec(
        (
            any::<u32>(),
            [coord.clone(), coord.clone()],
            [coord.clone(), coord],
            any::<bool>(),
        ),
        0..12,
    )
}

fn file_of(points: &[Point], drop_y_of: Option<usize>) -> String {
    let mut obj = serde_json::Map::new();
    for (i, (key, px, road, xy)) in points.iter().enumerate() {
        let (xk, yk) = if *xy {
            ("x_utm", "y_utm")
        } else {
            ("lon_utm", "lat_utm")
        };
        let mut p = serde_json::json!({
            "x_px": px[0], "y_px": px[1], "hemisphere": "N", "zone_utm": 32, xk: road[0],
        });
        if drop_y_of != Some(i) {
            p[yk] = serde_json::json!(road[1]);
        }
        obj.insert(key.to_string(), p);
    }
    serde_json::Value::Object(obj).to_string()
}

#[test]
fn well_formed_points_read_back_and_a_missing_coordinate_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("gen.otrfpts");
    fuzz(300, points(), |mut pts| {
        // one point per key, as in a JSON object
        pts.sort_by_key(|p| p.0);
        pts.dedup_by_key(|p| p.0);
        std::fs::write(&path, file_of(&pts, None)).unwrap();
        let (src, dst) = read_point_pairs(&path).expect("a well-formed file");
        let mut got: Vec<([f64; 2], [f64; 2])> = src.into_iter().zip(dst).collect();
        let mut want: Vec<([f64; 2], [f64; 2])> = pts.iter().map(|p| (p.1, p.2)).collect();
        let order = |a: &([f64; 2], [f64; 2]), b: &([f64; 2], [f64; 2])| {
            a.0[0].total_cmp(&b.0[0]).then(a.0[1].total_cmp(&b.0[1]))
        };
        got.sort_by(order);
        want.sort_by(order);
        prop_assert_eq!(got, want);
        if let Some(k) = pts.len().checked_sub(1) {
            std::fs::write(&path, file_of(&pts, Some(k))).unwrap();
            let e = read_point_pairs(&path)
                .expect_err("a point without y")
                .to_string();
            prop_assert!(
                e.contains(&format!("point {}", pts[k].0)) && e.contains("gen.otrfpts"),
                "{}",
                e
            );
        }
        Ok(())
    });
}
