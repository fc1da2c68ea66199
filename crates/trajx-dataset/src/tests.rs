use std::fs::File;

use arrow_array::cast::AsArray;
use arrow_array::types::{Float64Type, UInt64Type};
use arrow_array::{Array, RecordBatch};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use trajx_core::{
    LaneInfo, ObjectClass, SampleKind, Sensors, Timestamp, TrackId, Trajectory, TrajectoryFrame,
    TrajectoryPoint,
};
use trajx_log::TrajectoryRecord;

use super::*;

/// The scenes' time origin: 2026-06-15 21:00 UTC.
const T0_NS: i64 = 1_781_557_200_000_000_000;

/// A vehicle driving along `+x` at `v` m/s in lane `lane` of road "1" (`s = x`), sampled
/// every 0.05 s for 2 s from [`T0_NS`].
fn straight(id: u64, x0: f64, v: f64, lane: i32, length: f64) -> TrajectoryRecord {
    sampled(id, x0, v, lane, length, (0, 50_000_000, 40))
}

/// As [`straight`] (at `x0` at [`T0_NS`]), sampled at `T0_NS + offset + k * period` for `k` in
/// `0..=last` (`grid`: offset, period in nanoseconds, last `k`).
fn sampled(
    id: u64,
    x0: f64,
    v: f64,
    lane: i32,
    length: f64,
    grid: (i64, i64, i64),
) -> TrajectoryRecord {
    let (offset_ns, period_ns, last) = grid;
    let points = (0..=last)
        .map(|k| {
            let dt_ns = offset_ns + k * period_ns;
            #[expect(
                clippy::cast_precision_loss,
                reason = "test times are a few seconds in nanoseconds"
            )]
            let t_s = dt_ns as f64 * 1e-9;
            let x = x0 + v * t_s;
            TrajectoryPoint {
                t: Timestamp::from_nanos(T0_NS + dt_ns),
                position_m: [x, -1.75],
                velocity_mps: [v, 0.0],
                heading_rad: 0.0,
                covariance: [
                    [0.5, 0.1, 0.0, 0.0],
                    [0.1, 0.2, 0.0, 0.0],
                    [0.0, 0.0, 1.0, 0.3],
                    [0.0, 0.0, 0.3, 2.0],
                ],
                kind: if k % 2 == 0 {
                    SampleKind::Measured
                } else {
                    SampleKind::Predicted
                },
                sensors: Sensors::RADAR,
                lane: Some(LaneInfo {
                    road_id: "1".into(),
                    lane_id: lane,
                    s_m: x,
                    t_m: -1.75,
                    heading_rel_rad: 0.0,
                }),
            }
        })
        .collect();
    TrajectoryRecord::new(Trajectory {
        track_id: TrackId(id),
        class: ObjectClass::Car,
        class_votes: trajx_core::ClassVotes::from_array([3.5, 0.0, 1.25, 0.0, 0.0]),
        length_m: Some(length),
        width_m: Some(2.0),
        height_m: None,
        frame: TrajectoryFrame::Setup,
        points,
    })
}

fn info() -> RecordingInfo {
    RecordingInfo {
        recording_id: "rec-01".into(),
        site_id: "a9-north".into(),
        site_name: "A9 north".into(),
        source_files: vec!["rec-01.mcap".into()],
        source_sha256: "00".repeat(32),
        parameters: vec!["tracker.keep_alive_secs=1.5".into()],
        config_toml: "site = \"A9 north\"\n".into(),
        software_version: "trajx-rs test".into(),
        start_ns: None,
    }
}

fn read(path: &std::path::Path) -> (RecordBatch, Vec<(String, String)>) {
    let b = ParquetRecordBatchReaderBuilder::try_new(File::open(path).unwrap()).unwrap();
    let kv = b
        .metadata()
        .file_metadata()
        .key_value_metadata()
        .cloned()
        .unwrap_or_default()
        .into_iter()
        .map(|k| (k.key, k.value.unwrap_or_default()))
        .collect();
    let batches: Vec<RecordBatch> = b.build().unwrap().map(Result::unwrap).collect();
    assert_eq!(batches.len(), 1, "one batch per file in these tests");
    (batches[0].clone(), kv)
}

/// A column of `batch` by name, as its Arrow type `T`.
fn column<T: arrow_array::types::ArrowPrimitiveType>(
    batch: &RecordBatch,
    name: &str,
) -> arrow_array::PrimitiveArray<T> {
    batch
        .column_by_name(name)
        .unwrap()
        .as_primitive::<T>()
        .clone()
}

#[test]
fn every_column_is_documented() {
    let docs = include_str!("lib.rs");
    for t in Table::ALL {
        for c in t.columns() {
            assert!(
                docs.contains(&format!("`{}`", c.name)),
                "{}.{} is not in the crate docs",
                t.name(),
                c.name
            );
        }
    }
}

#[test]
fn writes_three_partitioned_files_with_headways_and_metadata() {
    // a (front 0 m, 30 m/s) follows b (front 50 m, 4 m long, 25 m/s) in lane -1
    let recs = [
        straight(10, 0.0, 30.0, -1, 5.0),
        straight(11, 50.0, 25.0, -1, 4.0),
    ];
    let dir = tempfile::tempdir().unwrap();
    let w = write_recording(dir.path(), &info(), &recs, &DatasetConfig::default()).unwrap();
    assert_eq!(w.date, "2026-06-15");
    assert_eq!(w.partition, partition("a9-north", "2026-06-15"));
    assert_eq!((w.trajectories, w.samples), (2, 82));
    for (f, t) in w.files.iter().zip(Table::ALL) {
        assert_eq!(
            f,
            &dir.path()
                .join(t.name())
                .join("site=a9-north/date=2026-06-15/rec-01.parquet")
        );
    }
    let (s, kv) = read(&w.files[1]);
    assert_eq!(s.num_rows(), 82);
    let get = |k: &str| kv.iter().find(|(key, _)| key == k).map(|(_, v)| v.clone());
    assert_eq!(get(TABLE_KEY).as_deref(), Some("samples"));
    let stamp: RecordingStamp = serde_json::from_str(&get(RECORDING_KEY).unwrap()).unwrap();
    assert_eq!(stamp.parameters, info().parameters);
    assert_eq!(stamp.date, "2026-06-15");
    let cols: serde_json::Value = serde_json::from_str(&get(COLUMNS_KEY).unwrap()).unwrap();
    assert_eq!(cols.as_array().unwrap().len(), schema::SAMPLE_COLUMNS.len());
    let f64col = |name: &str| column::<Float64Type>(&s, name);
    let u64col = |name: &str| column::<UInt64Type>(&s, name);
    let track = u64col("track_id");
    let dhw = f64col("dhw_m");
    let thw = f64col("thw_secs");
    let ttc = f64col("ttc_secs");
    let prec = u64col("preceding_track_id");
    let foll = u64col("following_track_id");
    // first sample of a: 46 m gap, closing at 5 m/s; b has nobody ahead
    assert_eq!(track.value(0), 10);
    assert!((dhw.value(0) - 46.0).abs() < 1e-9, "{}", dhw.value(0));
    assert!((thw.value(0) - 46.0 / 30.0).abs() < 1e-9);
    assert!((ttc.value(0) - 46.0 / 5.0).abs() < 1e-9);
    assert_eq!(prec.value(0), 11);
    assert!(foll.is_null(0));
    assert_eq!(track.value(41), 11);
    assert!(dhw.is_null(41) && thw.is_null(41) && ttc.is_null(41) && prec.is_null(41));
    assert_eq!(foll.value(41), 10);
    // a sample between two 25 Hz frames takes its nearest frame: t = 0.05 s is frame 2 (0.04 s)
    let frame = u64col("highd_frame");
    assert_eq!(
        (frame.value(0), frame.value(1), frame.value(40)),
        (1, 2, 51)
    );
    // covariance entries and constant-velocity accelerations
    assert_eq!(f64col("cov_xy_m2").value(3), 0.1);
    assert_eq!(f64col("cov_vx_vy_m2ps2").value(3), 0.3);
    assert_eq!(f64col("ax_mps2").value(5), 0.0);
    assert!(f64col("map_x_m").is_null(0));
    let kind = s.column_by_name("kind").unwrap().as_string::<i32>().clone();
    assert_eq!((kind.value(0), kind.value(1)), ("measured", "predicted"));

    let (t, _) = read(&w.files[0]);
    assert_eq!(t.num_rows(), 2);
    let min_dhw = t
        .column_by_name("min_dhw_m")
        .unwrap()
        .as_primitive::<Float64Type>()
        .clone();
    assert!(
        (min_dhw.value(0) - 36.0).abs() < 1e-6,
        "{}",
        min_dhw.value(0)
    );
    assert!(min_dhw.is_null(1));
    let dist = t
        .column_by_name("traveled_distance_m")
        .unwrap()
        .as_primitive::<Float64Type>()
        .clone();
    assert!((dist.value(0) - 60.0).abs() < 1e-9);

    let (r, _) = read(&w.files[2]);
    assert_eq!(r.num_rows(), 1);
    let params = r
        .column_by_name("parameters")
        .unwrap()
        .as_list::<i32>()
        .value(0);
    assert_eq!(
        params.as_string::<i32>().value(0),
        "tracker.keep_alive_secs=1.5"
    );
    // nothing else is left in the partition folders (the temporary files were renamed)
    for f in &w.files {
        let n = std::fs::read_dir(f.parent().unwrap()).unwrap().count();
        assert_eq!(n, 1, "{}", f.display());
    }
}

#[test]
fn neighbour_columns_are_at_each_samples_own_time() {
    // a: lane -2, front at 30 t, 5 m long, every 50 ms for 2 s. b: 4 m long, ahead of a in
    // lane -2 at 50 + 25 t, observed every 40 ms from 10 ms to 1.01 s only. c: lane -1 (a's
    // left, driving +s), alongside a at 30 t + 1, every 50 ms. d: lane -2, 30 m behind a,
    // observed for 1 s, going the other way along the road (s decreasing): never a neighbour.
    let recs = [
        straight(1, 0.0, 30.0, -2, 5.0),
        sampled(2, 50.0, 25.0, -2, 4.0, (10_000_000, 40_000_000, 25)),
        straight(3, 1.0, 30.0, -1, 4.5),
        sampled(4, -30.0, -30.0, -2, 4.5, (0, 50_000_000, 20)),
    ];
    let dir = tempfile::tempdir().unwrap();
    let w = write_recording(dir.path(), &info(), &recs, &DatasetConfig::default()).unwrap();
    let (s, _) = read(&w.files[1]);
    let f64col = |name: &str| column::<Float64Type>(&s, name);
    let u64col = |name: &str| column::<UInt64Type>(&s, name);
    let (track, t) = (
        u64col("track_id"),
        column::<arrow_array::types::Int64Type>(&s, "t_ns"),
    );
    let (dhw, thw, ttc) = (f64col("dhw_m"), f64col("thw_secs"), f64col("ttc_secs"));
    let (prec, foll) = (u64col("preceding_track_id"), u64col("following_track_id"));
    let left_along = u64col("left_alongside_track_id");
    let row = |id: u64, dt_ns: i64| {
        (0..s.num_rows())
            .find(|&i| track.value(i) == id && t.value(i) == T0_NS + dt_ns)
            .unwrap()
    };
    // a's samples at 50 ms (one of b's) and at 100, 150, 1000 ms (between two of b's: b
    // interpolated there): gap = 50 + 25 t - 4 - 30 t
    for dt_ms in [50_i64, 100, 150, 1000] {
        let i = row(1, dt_ms * 1_000_000);
        let ts = dt_ms as f64 * 1e-3;
        let gap = 46.0 - 5.0 * ts;
        assert_eq!(prec.value(i), 2, "{dt_ms} ms");
        assert!(
            (dhw.value(i) - gap).abs() < 1e-9,
            "{dt_ms} ms: {}",
            dhw.value(i)
        );
        assert!((thw.value(i) - gap / 30.0).abs() < 1e-9);
        assert!((ttc.value(i) - gap / 5.0).abs() < 1e-9);
        assert_eq!(left_along.value(i), 3);
        assert!(foll.is_null(i), "d drives the other way");
    }
    // before b's first and after its last sample nobody precedes a: nothing is extrapolated
    for dt_ms in [0_i64, 1050, 2000] {
        let i = row(1, dt_ms * 1_000_000);
        assert!(prec.is_null(i) && dhw.is_null(i) && thw.is_null(i) && ttc.is_null(i));
        assert_eq!(left_along.value(i), 3);
    }
    // b at its own times (between a's samples): a follows it, nobody precedes it
    let i = row(2, 130_000_000);
    assert_eq!(foll.value(i), 1);
    assert!(prec.is_null(i) && dhw.is_null(i));
    // at a highD frame's time the values are tracks.csv's: frame 6 is at 0.2 s, a sample of a
    let trs: Vec<Trajectory> = recs.iter().map(|r| r.trajectory.clone()).collect();
    let h = trajx_log::export::highd(&trs, &trajx_log::export::HighDConfig::default()).unwrap();
    let a_id = h.meta.iter().find(|m| m.track_id == TrackId(1)).unwrap().id;
    let frame = h
        .tracks
        .iter()
        .find(|r| r.id == a_id && r.frame == 6)
        .unwrap();
    let i = row(1, 200_000_000);
    assert_eq!(dhw.value(i).to_bits(), frame.dhw.to_bits());
    assert_eq!(thw.value(i).to_bits(), frame.thw.to_bits());
    assert_eq!(ttc.value(i).to_bits(), frame.ttc.to_bits());

    // the trajectories table: minima over the samples, votes
    let (tt, _) = read(&w.files[0]);
    let col = |name: &str| column::<Float64Type>(&tt, name);
    // a's smallest gap: at its last sample with b observed, 1.0 s
    assert!((col("min_dhw_m").value(0) - 41.0).abs() < 1e-9);
    assert!(col("min_dhw_m").is_null(1));
    assert_eq!(col("class_votes_car").value(0), 3.5);
    assert_eq!(col("class_votes_truck").value(0), 1.25);
    assert_eq!(col("class_votes_bus").value(0), 0.0);
    assert!((col("class_vote_share").value(0) - 3.5 / 4.75).abs() < 1e-12);
}

#[test]
fn the_same_input_gives_the_same_bytes_and_a_rerun_replaces_the_files() {
    let recs = [
        straight(1, 0.0, 30.0, -1, 5.0),
        straight(2, 40.0, 28.0, -1, 4.5),
    ];
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let wa = write_recording(a.path(), &info(), &recs, &DatasetConfig::default()).unwrap();
    let wb = write_recording(b.path(), &info(), &recs, &DatasetConfig::default()).unwrap();
    for (fa, fb) in wa.files.iter().zip(&wb.files) {
        assert_eq!(std::fs::read(fa).unwrap(), std::fs::read(fb).unwrap());
    }
    let mut changed = info();
    changed.parameters = vec!["tracker.keep_alive_secs=2".into()];
    let wc = write_recording(a.path(), &changed, &recs[..1], &DatasetConfig::default()).unwrap();
    assert_eq!(wc.files, wa.files);
    let (r, kv) = read(&wc.files[2]);
    let n = r
        .column_by_name("num_trajectories")
        .unwrap()
        .as_primitive::<UInt64Type>()
        .value(0);
    assert_eq!(n, 1);
    assert!(
        kv.iter()
            .any(|(k, v)| k == RECORDING_KEY && v.contains("keep_alive_secs=2"))
    );
}

#[test]
fn an_empty_recording_still_gets_its_three_files_dated_by_its_start() {
    let dir = tempfile::tempdir().unwrap();
    let mut i = info();
    i.start_ns = Some(86_400 * 1_000_000_000 + 5);
    let w = write_recording(dir.path(), &i, &[], &DatasetConfig::default()).unwrap();
    assert_eq!(w.date, "1970-01-02");
    assert_eq!((w.trajectories, w.samples), (0, 0));
    assert!(w.files.iter().all(|f| f.exists()));
}

#[test]
fn ids_that_cannot_name_a_path_are_refused() {
    for bad in ["", "../x", "a/b", ".hidden", "_tmp", "sp ace", "ü"] {
        assert!(
            matches!(
                check_id("site_id", bad),
                Err(DatasetError::InvalidId { .. })
            ),
            "{bad:?}"
        );
    }
    check_id("site_id", "A9-north_2.v1").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut i = info();
    i.site_id = "a/b".into();
    let e = write_recording(dir.path(), &i, &[], &DatasetConfig::default()).unwrap_err();
    assert!(e.to_string().contains("a/b"), "{e}");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn a_record_with_side_arrays_of_the_wrong_length_is_refused() {
    let mut r = straight(1, 0.0, 30.0, -1, 5.0);
    r.map_positions_m = Some(vec![[0.0, 0.0]; 3]);
    let dir = tempfile::tempdir().unwrap();
    let e = write_recording(dir.path(), &info(), &[r], &DatasetConfig::default()).unwrap_err();
    assert!(matches!(e, DatasetError::Record { track_id: 1, .. }), "{e}");
}

#[test]
fn sha256_of_concatenated_files() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    std::fs::write(&a, b"ab").unwrap();
    std::fs::write(&b, b"c").unwrap();
    // SHA-256("abc"), FIPS 180-2 appendix B.1
    assert_eq!(
        sha256_files(&[&a, &b]).unwrap(),
        "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
    );
    assert!(matches!(
        sha256_files(&[dir.path().join("missing")]),
        Err(DatasetError::Io { .. })
    ));
}

#[test]
fn schemas_match_the_column_lists() {
    for t in Table::ALL {
        let s = t.arrow_schema();
        assert_eq!(s.fields().len(), t.columns().len());
        for (f, c) in s.fields().iter().zip(t.columns()) {
            assert_eq!(f.name(), c.name);
            assert_eq!(f.is_nullable(), c.nullable);
            assert_eq!(
                f.metadata().get("description").map(String::as_str),
                Some(c.description)
            );
        }
    }
}
