//! The OpenTrafficCam workflow as its users run it, against the real client: our `.ottrk` in
//! OTAnalytics (PyPI `OTAnalytics` 0.7.5, in the venv `make setup-otanalytics` makes), bz2 and
//! plain `.otdet` alike, `detect` on the Cars-Cyclist clip, and the one command from video to
//! tracks and road trajectories. OTVision's and OTAnalytics' files are GPL-3.0: read in place
//! from `../shared/data`.

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;
use trajx_core::support::shared_data;
use trajx_log::otc::{ModelInfo, OtcMetadata, Otdet, Ottrk, read_json, write_json};

const CLIP: &str = "Testvideo_Cars-Cyclist_FR20_2020-01-01_00-00-00";

fn exe() -> &'static str {
    env!("CARGO_BIN_EXE_trajx-rs")
}

fn run(args: &[&str]) -> String {
    let o: Output = Command::new(exe())
        .args(["--log", "warn"])
        .args(args)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "trajx-rs {args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).unwrap()
}

fn data(rel: &str) -> PathBuf {
    shared_data(rel).expect("OpenTrafficCam test data in ../shared/data")
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The Python of OTAnalytics' venv (`make setup-otanalytics`; `$TRAJX_OTANALYTICS_PYTHON`).
fn otanalytics_python() -> PathBuf {
    let p = std::env::var_os("TRAJX_OTANALYTICS_PYTHON").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.venv-otanalytics/bin/python"),
        PathBuf::from,
    );
    assert!(
        p.exists(),
        "OTAnalytics is not installed: {} is missing. Run `make setup-otanalytics` (OTAnalytics \
         0.7.5 needs Python 3.12: without `python3.12` the venv cannot be made)",
        p.display()
    );
    p
}

/// Starts OTAnalytics headless on one track file: events and counts into `save_dir`.
fn start_otanalytics(python: &Path, ottrk: &Path, save_dir: &Path) -> std::process::Child {
    std::fs::create_dir_all(save_dir).unwrap();
    let otflow = data(&format!("clients/otanalytics/{CLIP}.otflow"));
    Command::new(python)
        .args([
            "-m",
            "OTAnalytics",
            "--cli",
            "--ottrks",
            s(ottrk),
            "--otflow",
            s(&otflow),
        ])
        .args(["--save-dir", s(save_dir), "--count-intervals", "1"])
        // its log beside the results, not in `logs/` of the working folder (two runs started in
        // the same second would collide there)
        .args(["--logfile", s(&save_dir.join("otanalytics.log"))])
        .current_dir(save_dir)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("OTAnalytics starts")
}

fn wait(child: std::process::Child, what: &str) {
    let o = child.wait_with_output().unwrap();
    assert!(
        o.status.success(),
        "OTAnalytics on {what} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// The events of an `.otevents` file, grouped by road user and stripped of the road user's id
/// (ids are the tracker's numbering), as sorted JSON texts.
fn events_by_road_user(dir: &Path) -> Vec<Vec<String>> {
    let doc = read_json(&dir.join(format!("{CLIP}.events.otevents"))).unwrap();
    let mut by: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for e in doc["event_list"].as_array().expect("event_list") {
        let mut e = e.clone();
        let id = e["road_user_id"].as_str().unwrap().to_string();
        e.as_object_mut().unwrap().remove("road_user_id");
        by.entry(id).or_default().push(e.to_string());
    }
    let mut groups: Vec<Vec<String>> = by
        .into_values()
        .map(|mut v| {
            v.sort();
            v
        })
        .collect();
    groups.sort();
    groups
}

/// Rows of a CSV without the named column, sorted.
fn csv_rows_without(path: &Path, column: &str) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let skip = header.iter().position(|h| *h == column);
    let mut rows: Vec<String> = lines
        .map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| Some(*i) != skip)
                .map(|(_, v)| v)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect();
    rows.sort();
    rows
}

#[test]
fn otanalytics_counts_our_tracks_as_its_own() {
    let python = otanalytics_python();
    let dir = tempfile::tempdir().unwrap();
    let theirs = data(&format!("clients/otanalytics/{CLIP}.ottrk"));
    // the file's own detections, track ids removed, as an .otdet
    let reference = Ottrk::read(&theirs).unwrap();
    let detections = Otdet::read(&theirs).unwrap();
    assert!(detections.metadata.tracker().is_none());
    let otdet = dir.path().join(format!("{CLIP}.otdet"));
    detections.write(&otdet).unwrap();
    // tracked by us with the parameters in its metadata
    let p = reference.metadata.tracker().unwrap();
    let arg = |k: &str| p[k].to_string();
    let ours = dir.path().join("ours").join(format!("{CLIP}.ottrk"));
    std::fs::create_dir_all(ours.parent().unwrap()).unwrap();
    run(&[
        "track",
        s(&otdet),
        "--sigma-l",
        &arg("sigma_l"),
        "--sigma-h",
        &arg("sigma_h"),
        "--sigma-iou",
        &arg("sigma_iou"),
        "--t-min",
        &arg("t_min"),
        "--t-miss-max",
        &arg("t_miss_max"),
        "--out",
        s(&ours),
    ]);
    // the same detections under the metadata our `detect` writes (otdet 1.4)
    let reference_md = &detections.metadata;
    let fresh = Otdet {
        metadata: OtcMetadata::new_otdet(
            &reference_md.video().unwrap(),
            &ModelInfo {
                name: "YOLOv8".into(),
                weights: "unknown.onnx".into(),
                iou_threshold: 0.45,
                image_size_px: 640,
                confidence_threshold: 0.25,
                classes: reference_md.class_names().into_values().collect(),
            },
        ),
        frames: detections.frames.clone(),
    };
    let fresh_otdet = dir.path().join("fresh").join(format!("{CLIP}.otdet"));
    std::fs::create_dir_all(fresh_otdet.parent().unwrap()).unwrap();
    fresh.write(&fresh_otdet).unwrap();
    let fresh_ottrk = fresh_otdet.with_extension("ottrk");
    run(&["track", s(&fresh_otdet), "--out", s(&fresh_ottrk)]);
    let ours_doc = Ottrk::read(&ours).unwrap();
    assert_eq!(ours_doc.metadata.as_json()["ottrk_version"], "1.1");
    assert_eq!(ours_doc.detections.len(), reference.detections.len());

    // OTAnalytics on both, side by side
    let (d_theirs, d_ours) = (dir.path().join("theirs-out"), dir.path().join("ours-out"));
    let a = start_otanalytics(&python, &theirs, &d_theirs);
    let b = start_otanalytics(&python, &ours, &d_ours);
    let d_fresh = dir.path().join("fresh-out");
    let c = start_otanalytics(&python, &fresh_ottrk, &d_fresh);
    wait(a, "its own .ottrk");
    wait(b, "our .ottrk");
    wait(c, "our .ottrk with our own metadata");
    assert_eq!(
        events_by_road_user(&d_fresh),
        events_by_road_user(&d_theirs),
        "events differ with our metadata"
    );

    let (ev_theirs, ev_ours) = (events_by_road_user(&d_theirs), events_by_road_user(&d_ours));
    assert!(
        ev_theirs.len() >= 5,
        "{} road users with events",
        ev_theirs.len()
    );
    assert_eq!(ev_ours, ev_theirs, "events differ");
    let counts = format!("{CLIP}.counts_1min.csv");
    let (c_theirs, c_ours) = (
        std::fs::read_to_string(d_theirs.join(&counts)).unwrap(),
        std::fs::read_to_string(d_ours.join(&counts)).unwrap(),
    );
    assert!(
        c_theirs
            .lines()
            .any(|l| !l.ends_with(",0") && !l.starts_with("start")),
        "the reference counts something:\n{c_theirs}"
    );
    assert_eq!(c_ours, c_theirs, "counts differ");
    let c_fresh = std::fs::read_to_string(d_fresh.join(&counts)).unwrap();
    assert_eq!(c_fresh, c_theirs, "counts differ with our metadata");
    let assignments = format!("{CLIP}.road_user_assignments.csv");
    assert_eq!(
        csv_rows_without(&d_ours.join(&assignments), "road_user_id"),
        csv_rows_without(&d_theirs.join(&assignments), "road_user_id"),
        "road user assignments differ"
    );
}

/// The detections of a track file as `(frame, track id, x, y, w, h, class)` texts, sorted.
fn track_rows(path: &Path) -> Vec<String> {
    let t = Ottrk::read(path).unwrap();
    let mut rows: Vec<String> = t
        .detections
        .iter()
        .map(|d| {
            let x = &d.detection;
            format!(
                "{} {} {} {} {} {} {} {} {} {}",
                d.frame,
                d.track_id,
                d.occurrence_secs,
                x.x_px,
                x.y_px,
                x.w_px,
                x.h_px,
                x.class,
                d.first,
                d.finished
            )
        })
        .collect();
    rows.sort();
    rows
}

#[test]
fn bz2_otdet_tracks_as_the_plain_file() {
    let dir = tempfile::tempdir().unwrap();
    let plain = data("mot/otvision-cars-cyclist/track/input.detections.json");
    let bz = dir.path().join(format!("{CLIP}.otdet"));
    write_json(&bz, &read_json(&plain).unwrap()).unwrap();
    assert_eq!(&std::fs::read(&bz).unwrap()[..3], b"BZh");
    let (a, b) = (dir.path().join("plain.ottrk"), dir.path().join("bz2.ottrk"));
    run(&["track", s(&plain), "--out", s(&a)]);
    run(&["track", s(&bz), "--out", s(&b)]);
    let rows = track_rows(&a);
    assert!(rows.len() > 100, "{} tracked detections", rows.len());
    assert_eq!(rows, track_rows(&b));
    // every class of the input comes through under its own name
    let classes: std::collections::BTreeSet<String> = Ottrk::read(&a)
        .unwrap()
        .detections
        .iter()
        .map(|d| d.detection.class.clone())
        .collect();
    assert!(
        classes.contains("person") && classes.contains("car"),
        "{classes:?}"
    );
}

/// Column `name` of a CSV as numbers.
fn column(text: &str, name: &str) -> Vec<f64> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let i = header.iter().position(|h| *h == name).unwrap();
    lines
        .map(|l| l.split(',').nth(i).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn detect_then_track_is_the_one_command() {
    let dir = tempfile::tempdir().unwrap();
    let clip = data(&format!("mot/otvision-cars-cyclist/{CLIP}.mp4"));
    let model = data("detector/FastestDet/FastestDet.onnx");
    let names = data("detector/FastestDet/coco.names");
    let pairs = data(&format!("mot/otvision-cars-cyclist/{CLIP}.otrfpts"));

    // detect: an .otdet that track reads, every class, times from the file name's start
    let d1 = dir.path().join("detect");
    run(&[
        "detect",
        s(&clip),
        "--model",
        s(&model),
        "--names",
        s(&names),
        "--out",
        s(&d1),
    ]);
    let otdet = d1.join(format!("{CLIP}.otdet"));
    assert_eq!(&std::fs::read(&otdet).unwrap()[..3], b"BZh");
    let det = Otdet::read(&otdet).unwrap();
    assert_eq!(det.metadata.otdet_version(), "1.4");
    assert_eq!(det.frames.len(), 60);
    assert_eq!(det.frames[0].occurrence_secs, 1_577_836_800.0);
    assert!((det.frames[59].occurrence_secs - 1_577_836_802.95).abs() < 1e-6);
    let video = det.metadata.video().unwrap();
    assert_eq!(
        (video.width_px, video.height_px, video.recorded_fps),
        (800, 600, 20.0)
    );
    assert_eq!(
        det.metadata.class_names().len(),
        80,
        "every class of the model"
    );
    let classes: std::collections::BTreeSet<&str> = det
        .frames
        .iter()
        .flat_map(|f| f.detections.iter().map(|d| d.class.as_str()))
        .collect();
    assert!(
        classes
            .iter()
            .any(|c| !["car", "bus", "truck", "motorcycle"].contains(c)),
        "classes beyond the vehicles come through: {classes:?}"
    );
    let tracked = d1.join(format!("{CLIP}.ottrk"));
    run(&["track", s(&otdet), "--out", s(&tracked)]);
    // detect's MCAP beside it tracks the same (classes there are ours: person is `unknown`)
    let mcap = std::fs::read_dir(&d1)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "mcap"))
        .expect("detect writes an MCAP too");
    let from_mcap = dir.path().join("mcap.ottrk");
    run(&["track", s(&mcap), "--out", s(&from_mcap)]);
    let frame_and_id = |p: &Path| -> Vec<(u64, u64)> {
        let mut v: Vec<(u64, u64)> = Ottrk::read(p)
            .unwrap()
            .detections
            .iter()
            .map(|d| (d.frame, d.track_id))
            .collect();
        v.sort_unstable();
        v
    };
    assert_eq!(frame_and_id(&from_mcap), frame_and_id(&tracked));

    // the one command: the same .ottrk, and road trajectories
    let d2 = dir.path().join("one");
    let out = run(&[
        "track",
        "--video",
        s(&clip),
        "--model",
        s(&model),
        "--names",
        s(&names),
        "--pairs",
        s(&pairs),
        "--out",
        s(&d2),
    ]);
    assert!(out.contains("tracks kept"), "{out}");
    let one = d2.join(format!("{CLIP}.ottrk"));
    assert!(track_rows(&one).len() > 50);
    assert_eq!(track_rows(&one), track_rows(&tracked));
    assert_eq!(
        Otdet::read(&d2.join(format!("{CLIP}.otdet"))).unwrap(),
        det,
        "the one command's .otdet is detect's"
    );
    let meta: Value = read_json(&one).unwrap()["metadata"].clone();
    assert_eq!(meta["tracking"]["tracker"]["name"], "IOU");
    assert_eq!(meta["video"]["recorded_start_date"], 1_577_836_800.0);

    // its trajectories are what `transform` gives on the same pairs
    let traj = d2.join(format!("{CLIP}.trajectories.csv"));
    let t = dir.path().join("transformed.csv");
    run(&[
        "transform",
        "--pairs",
        s(&pairs),
        "--input",
        s(&traj),
        "--out",
        s(&t),
    ]);
    let (ours, theirs) = (
        std::fs::read_to_string(&traj).unwrap(),
        std::fs::read_to_string(&t).unwrap(),
    );
    let (x, y) = (column(&ours, "x"), column(&ours, "y"));
    let (xo, yo) = (column(&theirs, "x_out"), column(&theirs, "y_out"));
    assert_eq!(x.len(), track_rows(&one).len());
    assert_eq!((x, y), (xo, yo));
    // UTM zone 32N around the site
    assert!(
        column(&ours, "x")
            .iter()
            .all(|e| (843_000.0..846_000.0).contains(e))
    );

    // the fusion tracker through the same command
    let d3 = dir.path().join("fusion");
    run(&[
        "track",
        s(&otdet),
        "--tracker",
        "fusion",
        "--pairs",
        s(&pairs),
        "--out",
        s(&d3),
    ]);
    let fused = Ottrk::read(&d3.join(format!("{CLIP}.ottrk"))).unwrap();
    assert!(!fused.tracks().is_empty());
    assert_eq!(
        fused.metadata.tracker().unwrap()["name"],
        "trajx-rs fusion (camera only)"
    );
}

#[test]
fn detect_takes_classes_start_and_rate() {
    // an image folder named in OTVision's convention, two frames of FastestDet's sample (people)
    let dir = tempfile::tempdir().unwrap();
    let folder = dir.path().join("cam_FR10_2022-03-04_05-06-07");
    std::fs::create_dir_all(&folder).unwrap();
    for n in ["0001.jpg", "0002.jpg"] {
        std::fs::copy(data("detector/FastestDet/3.jpg"), folder.join(n)).unwrap();
    }
    let model = data("detector/FastestDet/FastestDet.onnx");
    let names = data("detector/FastestDet/coco.names");
    let detect = |out: &str, extra: &[&str]| -> Otdet {
        let out = dir.path().join(out);
        let mut args = vec![
            "detect",
            s(&folder),
            "--model",
            s(&model),
            "--names",
            s(&names),
        ];
        args.extend_from_slice(extra);
        args.extend_from_slice(&["--out", s(&out)]);
        run(&args);
        Otdet::read(&out.join("cam_FR10_2022-03-04_05-06-07.otdet")).unwrap()
    };
    let all = detect("all", &[]);
    // start and rate from the folder's name
    assert_eq!(all.frames[0].occurrence_secs, 1_646_370_367.0);
    assert!((all.frames[1].occurrence_secs - 1_646_370_367.1).abs() < 1e-6);
    assert!(all.frames[0].detections.iter().all(|d| d.class == "person"));
    assert!(!all.frames[0].detections.is_empty());
    // --classes filters, --start and --fps override
    let cars = detect(
        "cars",
        &[
            "--classes",
            "car,bus",
            "--start",
            "2020-01-01 00:00:00",
            "--fps",
            "4",
        ],
    );
    assert!(
        cars.frames.iter().all(|f| f.detections.is_empty()),
        "no car in the sample"
    );
    assert_eq!(cars.frames[0].occurrence_secs, 1_577_836_800.0);
    assert_eq!(cars.frames[1].occurrence_secs, 1_577_836_800.25);
    let people = detect("people", &["--classes", "Person"]);
    assert_eq!(people.frames[0].detections, all.frames[0].detections);
}
