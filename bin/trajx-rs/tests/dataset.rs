//! The Parquet trajectory dataset end to end: `sim record --site-id` on the OpenDRIVE scene,
//! `export --format parquet` and the CSV `export` of the same recording, then pyarrow, polars
//! and DuckDB read the dataset and it is compared, sample by sample, with the MCAP read by the
//! PyPI `mcap` package and with the CSV files, the class votes with the MCAP's, the highD
//! neighbour columns with their definitions recomputed in Python and with tracks.csv
//! (crates/trajx-dataset/scripts/check_dataset.py).
//! A replay with a `--set` override, exported again, names the raw recording, its SHA-256 and
//! the override in its `recordings` row.

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

fn trajx(args: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_trajx-rs"))
        .args(["--log", "error"])
        .args(args)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "trajx-rs {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).unwrap()
}

fn arg(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Runs the independent check; returns its JSON summary after asserting it found no error.
fn check(root: &Path, mcap: &Path, csv: &Path, source: &Path, parameters: &[&str]) -> Value {
    let py = trajx_core::support::test_python().expect("the test venv (make setup)");
    let script = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../crates/trajx-dataset/scripts/check_dataset.py");
    let o = Command::new(py)
        .arg(script)
        .arg(root)
        .arg("--mcap")
        .arg(mcap)
        .arg("--csv")
        .arg(csv)
        .args(["--site-id", "site-a", "--source"])
        .arg(source)
        .arg("--parameters")
        .args(parameters)
        .output()
        .unwrap();
    let summary: Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
        panic!(
            "check_dataset.py printed no JSON ({e}): {}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        )
    });
    assert!(o.status.success(), "check_dataset.py: {summary:#}");
    summary
}

fn only_mcap(dir: &Path) -> PathBuf {
    let files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    files[0].clone()
}

#[test]
fn the_parquet_dataset_equals_the_mcap_and_the_csv_export_in_pyarrow_polars_and_duckdb() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scenario = trajx_core::support::fixture("scenarios/merge_xodr.toml");
    let rec_dir = d.join("rec");
    trajx(&[
        "sim",
        "record",
        "--track",
        "--site-id",
        "site-a",
        "--scenario",
        arg(&scenario),
        "--out",
        arg(&rec_dir),
    ]);
    let mcap = rec_dir.join("merge_xodr.mcap");
    let ds = d.join("dataset");
    let out = trajx(&[
        "export",
        "--format",
        "parquet",
        arg(&mcap),
        "--out",
        arg(&ds),
    ]);
    assert!(out.contains("site=site-a/date=2026-06-15"), "{out}");
    let csv = d.join("csv");
    trajx(&["export", arg(&mcap), "--out", arg(&csv)]);
    let s = check(&ds, &mcap, &csv, &mcap, &[]);
    // the comparison covered the data, not an empty table
    let n = s["samples_compared_with_mcap"].as_u64().unwrap();
    assert!(n > 1000, "{s}");
    assert_eq!(s["samples_compared_with_csv"].as_u64(), Some(n));
    // the neighbour columns of every sample equal highD's definitions recomputed in Python
    // (and tracks.csv at the samples that lie on a frame's time: few here, the sensors' clocks
    // are not the frames'; crates/trajx-dataset's tests compare at frame times)
    assert_eq!(s["neighbours_compared_with_definition"].as_u64(), Some(n));
    let with_preceding = s["samples_with_preceding"].as_u64().unwrap();
    assert!(with_preceding > 30, "{s}");
    assert_eq!(
        s["neighbours_with_preceding_by_definition"].as_u64(),
        Some(with_preceding)
    );
    assert!(s["rows"]["trajectories"].as_u64().unwrap() > 5, "{s}");

    // a replay with an override: the recordings row names the raw recording and the override
    let replay_dir = d.join("replay");
    trajx(&[
        "replay",
        arg(&mcap),
        "--set",
        "finalise.trim_fraction=0.2",
        "--out",
        arg(&replay_dir),
    ]);
    let replayed = only_mcap(&replay_dir);
    let ds2 = d.join("dataset2");
    let csv2 = d.join("csv2");
    trajx(&[
        "export",
        "--format",
        "parquet",
        arg(&replayed),
        "--out",
        arg(&ds2),
    ]);
    trajx(&["export", arg(&replayed), "--out", arg(&csv2)]);
    // the file is named by the raw recording, not by the replay's output
    assert!(
        ds2.join("recordings/site=site-a/date=2026-06-15/merge_xodr.parquet")
            .exists()
    );
    check(
        &ds2,
        &replayed,
        &csv2,
        &mcap,
        &["finalise.trim_fraction=0.2"],
    );
}

#[test]
fn a_bad_site_id_is_refused_before_anything_is_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = trajx_core::support::fixture("scenarios/merge_short.toml");
    let out = dir.path().join("rec");
    let o = Command::new(env!("CARGO_BIN_EXE_trajx-rs"))
        .args([
            "--log",
            "error",
            "sim",
            "record",
            "--site-id",
            "../a",
            "--scenario",
        ])
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("site_id") && err.contains("../a"), "{err}");
    assert!(!out.join("merge_short.mcap").exists());
}
