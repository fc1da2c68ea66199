//! `trajx-rs sim record` end to end: one MCAP with the raw channels and the ground truth, read
//! back independently with the PyPI `mcap` package (every message validated against its
//! channel's JSON Schema with `jsonschema`), replayed by `trajx-rs replay` (with `--track`
//! bit for bit the recorded trajectories), the dGPS logs beside it, and the same bytes for the
//! same seed.

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

mod support;

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

fn exe() -> &'static str {
    env!("CARGO_BIN_EXE_trajx-rs")
}

fn run(args: &[&str], paths: &[&Path]) -> String {
    let mut c = Command::new(exe());
    c.args(["--log", "error"]).args(args);
    for p in paths {
        c.arg(p);
    }
    let o = c.output().unwrap();
    assert!(
        o.status.success(),
        "trajx-rs {args:?} {paths:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).unwrap()
}

fn record(scenario: &Path, out: &Path, track: bool) -> PathBuf {
    let mut c = Command::new(exe());
    c.args(["--log", "error", "sim", "record", "--scenario"])
        .arg(scenario)
        .arg("--out")
        .arg(out);
    if track {
        c.arg("--track");
    }
    let o = c.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let name = trajx_sim::Scenario::load(scenario).unwrap().name;
    let mcap = out.join(format!("{name}.mcap"));
    assert!(mcap.exists(), "{} missing", mcap.display());
    mcap
}

/// The independent reading: counts, digests and schema validation per topic, as JSON.
fn python_summary(mcap: &Path) -> Value {
    let script = "
import hashlib, json, sys
import jsonschema
from mcap.reader import make_reader
out = {}
validators = {}
with open(sys.argv[1], 'rb') as f:
    reader = make_reader(f)
    for schema, channel, message in reader.iter_messages(log_time_order=True):
        t = out.setdefault(channel.topic, {'count': 0, 'sha256': hashlib.sha256(), 'invalid': 0,
                                           'encoding': channel.message_encoding,
                                           'schema_encoding': schema.encoding if schema else None,
                                           'first_ns': message.log_time, 'last_ns': 0, 'ids': []})
        t['count'] += 1
        t['sha256'].update(message.data)
        t['last_ns'] = max(t['last_ns'], message.log_time)
        if schema is not None and schema.encoding == 'jsonschema':
            v = validators.get(schema.id)
            if v is None:
                s = json.loads(schema.data)
                v = validators[schema.id] = jsonschema.Draft202012Validator(s)
            doc = json.loads(message.data)
            if not v.is_valid(doc):
                t['invalid'] += 1
            if channel.topic == '/sim/ground_truth':
                t['ids'].append([doc['id'], len(doc['samples']), doc['samples'][-1]['t'] == message.log_time])
    for topic in out.values():
        topic['sha256'] = topic['sha256'].hexdigest()
    meta = [m.name for m in reader.iter_metadata()]
print(json.dumps({'topics': out, 'metadata': meta}))
";
    let out = trajx_core::support::run_test_python(script, [mcap]).expect("python mcap reader");
    serde_json::from_str(&out).unwrap()
}

fn trajectories(files: &[PathBuf]) -> Vec<String> {
    let mut out = Vec::new();
    for f in files {
        let log = trajx_log::LogReader::open(f).unwrap();
        for r in log.trajectories() {
            out.push(serde_json::to_string(&r.unwrap().trajectory).unwrap());
        }
    }
    out
}

#[test]
fn sim_record_writes_a_replayable_mcap_with_ground_truth_and_dgps_logs() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = trajx_core::support::fixture("scenarios/merge_short.toml");
    let s = trajx_sim::Scenario::load(&scenario).unwrap();
    let tracked = record(&scenario, &dir.path().join("tracked"), true);
    let raw_only = record(&scenario, &dir.path().join("raw"), false);

    // read back with the PyPI mcap package
    let a = python_summary(&tracked);
    let b = python_summary(&raw_only);
    let topics =
        |v: &Value| -> Vec<String> { v["topics"].as_object().unwrap().keys().cloned().collect() };
    for t in ["/camera/detections", "/radar/objects", "/sim/ground_truth"] {
        assert!(
            topics(&b).contains(&t.to_owned()),
            "{t} missing: {:?}",
            topics(&b)
        );
    }
    for t in ["/tracks", "/trajectories"] {
        assert!(
            topics(&a).contains(&t.to_owned()),
            "{t} missing with --track"
        );
        assert!(!topics(&b).contains(&t.to_owned()), "{t} without --track");
    }
    for v in [&a, &b] {
        for (topic, t) in v["topics"].as_object().unwrap() {
            assert_eq!(t["invalid"], 0, "{topic}: messages that fail their schema");
            assert_eq!(t["encoding"], "json", "{topic}");
        }
        assert!(
            v["metadata"]
                .as_array()
                .unwrap()
                .iter()
                .any(|m| m == trajx_log::SITE_METADATA),
            "site metadata: {:?}",
            v["metadata"]
        );
    }
    // the sensors at their rates: 25 Hz camera, 60 ms radar cycles
    let count = |v: &Value, t: &str| v["topics"][t]["count"].as_u64().unwrap();
    let cam = count(&b, "/camera/detections");
    let radar = count(&b, "/radar/objects");
    assert!(
        cam.abs_diff((s.duration_secs * s.camera.rate_hz) as u64) <= 1,
        "{cam}"
    );
    assert!(
        radar.abs_diff((s.duration_secs / s.radar.cycle_secs) as u64) <= 2,
        "{radar}"
    );
    // the raw channels are the same records whether or not the tracker ran
    for t in ["/camera/detections", "/radar/objects", "/sim/ground_truth"] {
        assert_eq!(a["topics"][t]["sha256"], b["topics"][t]["sha256"], "{t}");
        assert_eq!(a["topics"][t]["count"], b["topics"][t]["count"], "{t}");
    }
    // the ground truth: one message per vehicle, as in ground_truth.json, at its last sample
    let gt: Vec<trajx_sim::VehicleTruth> = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("raw/ground_truth.json")).unwrap(),
    )
    .unwrap();
    assert!(gt.len() >= 5, "{} vehicles", gt.len());
    let mut ids: Vec<(u64, u64, bool)> =
        serde_json::from_value(b["topics"]["/sim/ground_truth"]["ids"].clone()).unwrap();
    ids.sort_unstable();
    let mut want: Vec<(u64, u64, bool)> = gt
        .iter()
        .map(|v| (v.id, v.samples.len() as u64, true))
        .collect();
    want.sort_unstable();
    assert_eq!(ids, want);

    // the dGPS log beside it, as NMEA and CSV: one fix per 10 ms of the test vehicle's run
    let nmea = std::fs::read_to_string(dir.path().join("raw/dgps_run0.nmea")).unwrap();
    let csv = std::fs::read_to_string(dir.path().join("raw/dgps_run0.csv")).unwrap();
    let fixes = csv.lines().count() - 1;
    assert!(fixes > 1000, "{fixes} fixes");
    assert_eq!(
        nmea.lines()
            .filter(|l| l.starts_with("$GPGGA") || l.starts_with("$GNGGA"))
            .count(),
        fixes
    );
    let log = trajx_eval::gnss::read_nmea(
        dir.path().join("raw/dgps_run0.nmea"),
        &trajx_eval::gnss::NmeaConfig::default(),
    )
    .unwrap();
    assert_eq!(log.epochs.len(), fixes);

    // replay: the recorded raw records through the same pipeline reproduce the recorded
    // trajectories bit for bit
    let recorded = trajectories(std::slice::from_ref(&tracked));
    assert!(
        recorded.len() >= gt.len() / 2,
        "{} trajectories",
        recorded.len()
    );
    let rep = dir.path().join("replay");
    run(&["replay", "--out"], &[&rep, &tracked]);
    assert_eq!(
        trajectories(&support::files_with_extension(&rep, "mcap")),
        recorded
    );
    // and the same from the raw-only recording (the site configuration is in its metadata)
    let rep2 = dir.path().join("replay_raw");
    run(&["replay", "--out"], &[&rep2, &raw_only]);
    assert_eq!(
        trajectories(&support::files_with_extension(&rep2, "mcap")),
        recorded
    );

    // same seed, same messages; another seed, other traffic
    let again = python_summary(&record(&scenario, &dir.path().join("again"), false));
    for t in ["/camera/detections", "/radar/objects", "/sim/ground_truth"] {
        assert_eq!(
            again["topics"][t]["sha256"], b["topics"][t]["sha256"],
            "{t}"
        );
    }
    let other_toml = dir.path().join("other.toml");
    let text = std::fs::read_to_string(&scenario).unwrap();
    std::fs::write(
        &other_toml,
        text.replace(
            &format!("seed = {}", s.seed),
            &format!("seed = {}", s.seed + 1),
        ),
    )
    .unwrap();
    let other = python_summary(&record(&other_toml, &dir.path().join("other"), false));
    assert_ne!(
        other["topics"]["/sim/ground_truth"]["sha256"],
        b["topics"]["/sim/ground_truth"]["sha256"]
    );
}

/// A scene on an OpenDRIVE road: the recorded site configuration carries the map, so the
/// replayed trajectories come out with their lanes.
#[test]
fn sim_record_on_an_opendrive_road_replays_with_lanes() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = trajx_core::support::fixture("scenarios/merge_xodr.toml");
    let mcap = record(&scenario, &dir.path().join("rec"), false);
    let site = std::fs::read_to_string(dir.path().join("rec/site.toml")).unwrap();
    assert!(
        site.contains("[map]"),
        "no map section in the site configuration"
    );
    assert!(site.contains("highway_merge.xodr"));
    let rep = dir.path().join("replay");
    run(&["replay", "--out"], &[&rep, &mcap]);
    let trs: Vec<trajx_core::Trajectory> =
        trajectories(&support::files_with_extension(&rep, "mcap"))
            .iter()
            .map(|t| serde_json::from_str(t).unwrap())
            .collect();
    assert!(trs.len() >= 5, "{} trajectories", trs.len());
    let (on_lane, points) = trs
        .iter()
        .flat_map(|t| &t.points)
        .fold((0usize, 0usize), |(a, b), p| {
            (a + usize::from(p.lane.is_some()), b + 1)
        });
    assert!(
        on_lane * 10 >= points * 9,
        "{on_lane} of {points} trajectory points on a map lane"
    );
}
