//! py-motmetrics parity on the TUD-Campus sequence shipped with py-motmetrics 1.4.0.

#![allow(clippy::unwrap_used, clippy::expect_used)]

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

/// Every metric against py-motmetrics 1.4.0 itself, run in the test Python
/// (`crates/trajx-eval/requirements.txt`).
#[test]
fn tud_campus_matches_motmetrics_run_live() {
    let py = test_python().expect("test python");
    let script = env!("CARGO_MANIFEST_DIR").to_string() + "/tests/motmetrics_oracle.py";
    let gt = shared_data("mot/tud-campus/gt.txt").expect("gt");
    let ts = shared_data("mot/tud-campus/test.txt").expect("test");
    let out = std::process::Command::new(py)
        .arg(script)
        .arg(gt)
        .arg(ts)
        .output()
        .expect("run python");
    assert!(
        out.status.success(),
        "motmetrics oracle failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    let s = summary();
    let ours = serde_json::to_value(&s).expect("to json");
    let counts = [
        ("num_objects", "num_objects"),
        ("num_predictions", "num_predictions"),
        ("num_matches", "num_matches"),
        ("num_switches", "num_switches"),
        ("num_false_positives", "num_false_positives"),
        ("num_misses", "num_misses"),
        ("num_fragmentations", "num_fragmentations"),
        ("num_transfer", "num_transfer"),
        ("num_ascend", "num_ascend"),
        ("num_migrate", "num_migrate"),
        ("mostly_tracked", "mostly_tracked"),
        ("partially_tracked", "partially_tracked"),
        ("mostly_lost", "mostly_lost"),
        ("num_unique_objects", "num_unique_objects"),
        ("idtp", "idtp"),
        ("idfp", "idfp"),
        ("idfn", "idfn"),
    ];
    for (py_name, our_name) in counts {
        let want = v[py_name].as_f64().expect(py_name);
        let got = ours[our_name].as_f64().expect(our_name);
        assert_eq!(got, want, "{our_name}");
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
