//! Bounded work per input through the CLI (issue 22, finding 6): one number in a file never
//! turns into an unbounded allocation; it is refused, naming the file.

use std::process::Command;

fn exe() -> &'static str {
    env!("CARGO_BIN_EXE_trajx-rs")
}

#[test]
fn track_refuses_a_frame_number_of_4294967295() {
    let dir = tempfile::tempdir().unwrap();
    let det = dir.path().join("det.txt");
    // MOTChallenge det.txt: frame, id, left, top, width, height, confidence, x, y, z
    std::fs::write(
        &det,
        "1,1,100,100,50,40,0.9,-1,-1,-1\n4294967295,1,100,100,50,40,0.9,-1,-1,-1\n",
    )
    .unwrap();
    let out = dir.path().join("res.txt");
    let o = Command::new(exe())
        .args(["--log", "error", "track"])
        .arg(&det)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("span more than 10000000 frames"), "{err}");
    assert!(err.contains("det.txt"), "{err}");
}

#[test]
fn sim_record_refuses_a_duration_of_1e12_secs() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("long.toml");
    std::fs::write(&scenario, "name = \"long\"\nduration_secs = 1e12\n").unwrap();
    let o = Command::new(exe())
        .args(["--log", "error", "sim", "record", "--scenario"])
        .arg(&scenario)
        .arg("--out")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("duration_secs"), "{err}");
}
