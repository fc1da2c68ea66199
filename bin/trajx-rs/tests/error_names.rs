//! Errors name the file they come from (issue 22, finding 8): `calibrate homography`,
//! `sim stream --ready` and `track` on a broken input say which file (and where there is one,
//! which line) holds the bad value.

#![expect(clippy::unwrap_used, reason = "test set-up")]

use std::path::Path;
use std::process::{Command, Output};

fn run(args: &[&str], files: &[&Path]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_trajx-rs"));
    c.args(["--log", "error", "--color", "never"]).args(args);
    for f in files {
        c.arg(f);
    }
    c.output().unwrap()
}

fn refused(o: &Output) -> String {
    assert!(!o.status.success(), "expected a failure, got {o:?}");
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn calibrate_homography_names_the_file_and_line_of_a_nan_pair() {
    let dir = tempfile::tempdir().unwrap();
    let pairs = dir.path().join("pairs.csv");
    std::fs::write(
        &pairs,
        "u_px,v_px,x,y\n0,0,0,0\n100,0,10,0\n100,100,10,10\nNaN,100,0,10\n50,50,5,5\n",
    )
    .unwrap();
    let out = dir.path().join("h.json");
    let o = run(
        &["calibrate", "homography", "--out"],
        &[&out, Path::new("--pairs"), &pairs],
    );
    let err = refused(&o);
    assert!(err.contains("pairs.csv:5"), "{err}");
    assert!(err.contains("finite"), "{err}");
    assert!(!out.exists());
}

#[test]
fn calibrate_homography_names_a_broken_otrfpts_file() {
    let dir = tempfile::tempdir().unwrap();
    let pairs = dir.path().join("site.otrfpts");
    std::fs::write(&pairs, "{\"1\": {\"x_px\": 1.0,").unwrap();
    let o = run(
        &["calibrate", "homography", "--out"],
        &[&dir.path().join("h.json"), Path::new("--pairs"), &pairs],
    );
    let err = refused(&o);
    assert!(err.contains("site.otrfpts is not JSON"), "{err}");

    std::fs::write(
        &pairs,
        "{\"1\": {\"x_px\": 1.0, \"y_px\": 2.0, \"x_utm\": 3.0}}",
    )
    .unwrap();
    let o = run(
        &["calibrate", "homography", "--out"],
        &[&dir.path().join("h.json"), Path::new("--pairs"), &pairs],
    );
    let err = refused(&o);
    assert!(
        err.contains("site.otrfpts: point 1: missing y_utm"),
        "{err}"
    );
}

#[test]
fn sim_stream_names_a_broken_ready_file() {
    let dir = tempfile::tempdir().unwrap();
    let scenario =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/scenarios/merge_short.toml");
    let ready = dir.path().join("ready.json");
    std::fs::write(&ready, "not json").unwrap();
    let o = run(
        &["sim", "stream", "--scenario"],
        &[&scenario, Path::new("--ready"), &ready],
    );
    let err = refused(&o);
    assert!(err.contains("ready.json is not JSON"), "{err}");

    std::fs::write(&ready, r#"{"radars": {"1": "localhost"}, "cameras": {}}"#).unwrap();
    let o = run(
        &["sim", "stream", "--scenario"],
        &[&scenario, Path::new("--ready"), &ready],
    );
    let err = refused(&o);
    assert!(err.contains("ready.json"), "{err}");
    assert!(err.contains("`localhost` is not a socket address"), "{err}");
}

#[test]
fn track_names_the_file_of_a_nan_box() {
    let dir = tempfile::tempdir().unwrap();
    let det = dir.path().join("det.txt");
    std::fs::write(
        &det,
        "1,-1,100,100,50,40,0.9,-1,-1,-1\n2,-1,NaN,100,50,40,0.9,-1,-1,-1\n",
    )
    .unwrap();
    let o = run(
        &["track"],
        &[&det, Path::new("--out"), &dir.path().join("res.txt")],
    );
    let err = refused(&o);
    assert!(err.contains("det.txt"), "{err}");
}
