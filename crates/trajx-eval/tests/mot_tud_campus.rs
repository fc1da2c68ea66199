//! py-motmetrics parity on the TUD-Campus sequence shipped with py-motmetrics 1.4.0.

use trajx_core::support::{shared_data, test_python};
use trajx_eval::mot::{self, Matching, MotChallengeOptions};

fn load(name: &str) -> mot::MotSequence {
    let path = shared_data(&format!("mot/tud-campus/{name}")).expect("TUD-Campus data");
    mot::read_motchallenge(path, &MotChallengeOptions::default()).expect("parse")
}

fn summary() -> mot::MotSummary {
    mot::evaluate(
        &load("gt.txt"),
        &load("test.txt"),
        Matching::Iou { min_iou: 0.5 },
    )
    .expect("evaluate")
}

/// The values py-motmetrics publishes for this sequence (its test suite and README).
#[test]
fn tud_campus_matches_published_motmetrics_values() {
    let s = summary();
    assert!((s.idf1 - 0.557659).abs() < 1e-6, "IDF1 {}", s.idf1);
    assert!((s.mota - 0.526462).abs() < 1e-6, "MOTA {}", s.mota);
    assert!((s.motp - 0.277201).abs() < 1e-6, "MOTP {}", s.motp);
    assert_eq!(s.num_false_positives, 13);
    assert_eq!(s.num_misses, 150);
    assert_eq!(s.num_switches, 7);
}

fn oracle(args: &[&str]) -> serde_json::Value {
    let py = test_python().expect("test python");
    let script = env!("CARGO_MANIFEST_DIR").to_string() + "/tests/motmetrics_oracle.py";
    let gt = shared_data("mot/tud-campus/gt.txt").expect("gt");
    let ts = shared_data("mot/tud-campus/test.txt").expect("test");
    let out = std::process::Command::new(py)
        .arg(script)
        .arg(gt)
        .arg(ts)
        .args(args)
        .output()
        .expect("run python");
    assert!(
        out.status.success(),
        "motmetrics oracle failed (pip install -r crates/trajx-eval/requirements.txt): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("json")
}

fn compare_all(s: &mot::MotSummary, v: &serde_json::Value) {
    let ours = serde_json::to_value(s).expect("to json");
    for name in [
        "num_objects",
        "num_predictions",
        "num_matches",
        "num_switches",
        "num_false_positives",
        "num_misses",
        "num_fragmentations",
        "num_transfer",
        "num_ascend",
        "num_migrate",
        "mostly_tracked",
        "partially_tracked",
        "mostly_lost",
        "num_unique_objects",
        "idtp",
        "idfp",
        "idfn",
    ] {
        let want = v[name].as_f64().expect(name);
        let got = ours[name].as_f64().expect(name);
        assert_eq!(got, want, "{name}");
    }
    for name in ["mota", "motp", "idf1", "idp", "idr", "recall", "precision"] {
        let want = v[name].as_f64().expect(name);
        let got = ours[name].as_f64().expect(name);
        assert!(
            (got - want).abs() < 1e-12,
            "{name}: ours {got} motmetrics {want}"
        );
    }
}

/// Every metric against py-motmetrics 1.4.0 itself, run in the test Python
/// (`crates/trajx-eval/requirements.txt`).
#[test]
fn tud_campus_matches_motmetrics_run_live() {
    compare_all(&summary(), &oracle(&["iou"]));
}

/// Distance matching against py-motmetrics' Euclidean matching, on the boxes' top-left corners
/// taken as points, at several gates.
#[test]
fn tud_campus_distance_matching_matches_motmetrics() {
    let as_points = |seq: mot::MotSequence| {
        let mut out = mot::MotSequence::new();
        for (&f, objs) in seq.frames() {
            for o in objs {
                let b = o.bbox.expect("box");
                out.push(
                    f,
                    mot::MotObject {
                        id: o.id,
                        bbox: None,
                        point_m: Some([b.x_min_px, b.y_min_px]),
                        confidence: o.confidence,
                    },
                );
            }
        }
        out
    };
    let (gt, ts) = (as_points(load("gt.txt")), as_points(load("test.txt")));
    for gate in [10.0, 25.0, 60.0] {
        let s = mot::evaluate(
            &gt,
            &ts,
            Matching::Distance {
                max_distance_m: gate,
            },
        )
        .expect("evaluate");
        compare_all(&s, &oracle(&["euc", &gate.to_string()]));
    }
}

/// HOTA against TrackEval 1.3.0: the values it gives for this pair (box IoU), hard-coded, and
/// every per-threshold field from a live run of it.
#[test]
fn tud_campus_hota_matches_trackeval() {
    let h = mot::hota(
        &load("gt.txt"),
        &load("test.txt"),
        Matching::Iou { min_iou: 0.5 },
    )
    .expect("hota");
    // TrackEval 1.3.0, HOTA().eval_sequence on this pair, means over the 19 thresholds.
    assert!(
        (h.hota_mean - 0.391_397_437_845_113_9).abs() < 1e-9,
        "HOTA {}",
        h.hota_mean
    );
    assert!(
        (h.det_a_mean - 0.418_047_030_142_763).abs() < 1e-9,
        "DetA {}",
        h.det_a_mean
    );
    assert!(
        (h.ass_a_mean - 0.369_120_681_208_328_36).abs() < 1e-9,
        "AssA {}",
        h.ass_a_mean
    );
    assert!(
        (h.loc_a_mean - 0.770_052_227_022_172_1).abs() < 1e-9,
        "LocA {}",
        h.loc_a_mean
    );

    compare_hota(&h, &hota_oracle(&[]));
}

fn hota_oracle(args: &[&str]) -> serde_json::Value {
    let py = test_python().expect("test python");
    let script = env!("CARGO_MANIFEST_DIR").to_string() + "/tests/hota_oracle.py";
    let out = std::process::Command::new(py)
        .arg(script)
        .arg(shared_data("mot/tud-campus/gt.txt").expect("gt"))
        .arg(shared_data("mot/tud-campus/test.txt").expect("test"))
        .args(args)
        .output()
        .expect("run python");
    assert!(
        out.status.success(),
        "TrackEval oracle failed (pip install -r crates/trajx-eval/requirements.txt): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("json")
}

fn compare_hota(h: &mot::HotaSummary, v: &serde_json::Value) {
    let fields: [(&str, &Vec<f64>); 8] = [
        ("HOTA", &h.hota),
        ("DetA", &h.det_a),
        ("AssA", &h.ass_a),
        ("DetRe", &h.det_re),
        ("DetPr", &h.det_pr),
        ("AssRe", &h.ass_re),
        ("AssPr", &h.ass_pr),
        ("LocA", &h.loc_a),
    ];
    for (name, ours) in fields {
        let want: Vec<f64> = v[name]
            .as_array()
            .expect(name)
            .iter()
            .map(|x| x.as_f64().expect("number"))
            .collect();
        assert_eq!(want.len(), ours.len(), "{name}");
        for (a, (w, o)) in want.iter().zip(ours).enumerate() {
            assert!(
                (w - o).abs() < 1e-12,
                "{name}[{a}]: TrackEval {w}, ours {o}"
            );
        }
    }
    for (name, ours) in [("HOTA_TP", &h.tp), ("HOTA_FN", &h.fn_), ("HOTA_FP", &h.fp)] {
        let want: Vec<f64> = v[name]
            .as_array()
            .expect(name)
            .iter()
            .map(|x| x.as_f64().expect("number"))
            .collect();
        let ours: Vec<f64> = ours.iter().map(|&c| c as f64).collect();
        assert_eq!(want, ours, "{name}");
    }
}

/// HOTA with distance similarity `max(0, 1 - d / gate)` against TrackEval fed the same
/// similarities (top-left corners as points).
#[test]
fn tud_campus_hota_distance_matches_trackeval() {
    let as_points = |seq: mot::MotSequence| {
        let mut out = mot::MotSequence::new();
        for (&f, objs) in seq.frames() {
            for o in objs {
                let b = o.bbox.expect("box");
                out.push(
                    f,
                    mot::MotObject {
                        id: o.id,
                        bbox: None,
                        point_m: Some([b.x_min_px, b.y_min_px]),
                        confidence: o.confidence,
                    },
                );
            }
        }
        out
    };
    let (gt, ts) = (as_points(load("gt.txt")), as_points(load("test.txt")));
    let h = mot::hota(
        &gt,
        &ts,
        Matching::Distance {
            max_distance_m: 40.0,
        },
    )
    .expect("hota");
    compare_hota(&h, &hota_oracle(&["euc", "40"]));
}
