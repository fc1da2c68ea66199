//! Building the three tables of one recording and writing them atomically.

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::builder::{ListBuilder, StringBuilder};
use arrow_array::{
    ArrayRef, BooleanArray, Float64Array, Int32Array, Int64Array, RecordBatch, StringArray,
    TimestampNanosecondArray, UInt32Array, UInt64Array,
};
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use trajx_core::{ObjectClass, SampleKind, Timestamp, TrackId, Trajectory};
use trajx_log::TrajectoryRecord;
use trajx_log::export::{HighD, HighDConfig, HighDTrackRow, Neighbourhood, Neighbours};
use trajx_log::utc::UtcTime;

use crate::DatasetError;
use crate::schema::{SCHEMA_VERSION, Table};

/// Settings of the dataset writer.
#[derive(Debug, Clone, PartialEq)]
pub struct DatasetConfig {
    /// Frame rate of the highD-style frames behind `highd_id`, `highd_frame` and
    /// `num_lane_changes`, Hz (highD: 25; the neighbour columns are at each sample's own
    /// time).
    pub highd_frame_rate_hz: f64,
    /// zstd compression level of every column, 1-22 (default 3).
    pub zstd_level: i32,
    /// Rows per Parquet row group at most (default 1 Mi: an hour of one site's samples in one
    /// or two groups).
    pub max_row_group_rows: usize,
}

impl Default for DatasetConfig {
    fn default() -> Self {
        Self {
            highd_frame_rate_hz: 25.0,
            zstd_level: 3,
            max_row_group_rows: 1 << 20,
        }
    }
}

/// Where a recording comes from and how its trajectories were made: the `recordings` row and
/// the `trajx.recording` file metadata.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct RecordingInfo {
    /// The recording's id: its (first) source file name without the extension. It names the
    /// dataset files (`<recording_id>.parquet`).
    pub recording_id: String,
    /// The site id, the partition `site=<site_id>`.
    pub site_id: String,
    /// The site's name.
    pub site_name: String,
    /// The source MCAP file names, in order.
    pub source_files: Vec<String>,
    /// SHA-256 of the source files' bytes concatenated in order, lower-case hex
    /// ([`sha256_files`]).
    pub source_sha256: String,
    /// Configuration overrides the trajectories were made with (`key=value`, in order).
    pub parameters: Vec<String>,
    /// The complete configuration (TOML) the trajectories were made with.
    pub config_toml: String,
    /// The software that made them.
    pub software_version: String,
    /// Time of the recording's first message: the date partition when it has no trajectory.
    pub start_ns: Option<i64>,
}

/// The `trajx.recording` metadata of every file of a recording: enough to decide whether a
/// file is up to date without reading its rows.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RecordingStamp {
    /// [`RecordingInfo::recording_id`].
    pub recording_id: String,
    /// [`RecordingInfo::site_id`].
    pub site_id: String,
    /// The partition date, `YYYY-MM-DD`.
    pub date: String,
    /// [`RecordingInfo::source_files`].
    pub source_files: Vec<String>,
    /// [`RecordingInfo::source_sha256`].
    pub source_sha256: String,
    /// [`RecordingInfo::parameters`].
    pub parameters: Vec<String>,
    /// [`RecordingInfo::software_version`].
    pub software_version: String,
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
}

/// The file metadata key holding the [`RecordingStamp`] (JSON).
pub const RECORDING_KEY: &str = "trajx.recording";
/// The file metadata key holding the table's columns (JSON, [`Table::columns_json`]).
pub const COLUMNS_KEY: &str = "trajx.dataset.columns";
/// The file metadata key holding the table name.
pub const TABLE_KEY: &str = "trajx.dataset.table";
/// The file metadata key holding [`SCHEMA_VERSION`].
pub const SCHEMA_VERSION_KEY: &str = "trajx.dataset.schema_version";

/// What [`write_recording`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WrittenRecording {
    /// The partition, relative to each table's folder: `site=<id>/date=<YYYY-MM-DD>`.
    pub partition: PathBuf,
    /// The files of `trajectories`, `samples` and `recordings`, in that order.
    pub files: [PathBuf; 3],
    /// Rows of `trajectories`.
    pub trajectories: usize,
    /// Rows of `samples`.
    pub samples: usize,
    /// The partition date.
    pub date: String,
}

/// SHA-256 of the files' bytes, concatenated in order, as lower-case hex.
///
/// # Errors
/// [`DatasetError::Io`] when a file cannot be read.
pub fn sha256_files<P: AsRef<Path>>(paths: &[P]) -> Result<String, DatasetError> {
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    for p in paths {
        let p = p.as_ref();
        let mut f = File::open(p).map_err(|e| DatasetError::io(p, e))?;
        loop {
            let n = f.read(&mut buf).map_err(|e| DatasetError::io(p, e))?;
            if n == 0 {
                break;
            }
            h.update(&buf[..n]);
        }
    }
    Ok(h.finalize().iter().fold(String::new(), |mut s, b| {
        use std::fmt::Write as _;
        let _ = write!(s, "{b:02x}");
        s
    }))
}

/// Checks that an id can be a Hive partition value or a file name: 1-128 characters from
/// `A-Z a-z 0-9 . _ -`, not starting with `.` or `_` (readers skip such files).
///
/// # Errors
/// [`DatasetError::InvalidId`] saying why.
pub fn check_id(what: &'static str, value: &str) -> Result<(), DatasetError> {
    let bad = |reason| {
        Err(DatasetError::InvalidId {
            what,
            value: value.to_owned(),
            reason,
        })
    };
    if value.is_empty() || value.len() > 128 {
        return bad("must have 1 to 128 characters");
    }
    if !value
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'))
    {
        return bad("only letters, digits, `.`, `_` and `-` are allowed");
    }
    if value.starts_with(['.', '_']) {
        return bad("must not start with `.` or `_` (dataset readers skip such names)");
    }
    Ok(())
}

/// The partition folder of a site and date: `site=<site_id>/date=<date>`.
#[must_use]
pub fn partition(site_id: &str, date: &str) -> PathBuf {
    PathBuf::from(format!("site={site_id}")).join(format!("date={date}"))
}

/// `YYYY-MM-DD` of a time (UTC).
#[must_use]
pub fn utc_date(t: Timestamp) -> String {
    let u = UtcTime::from_timestamp(t);
    format!("{:04}-{:02}-{:02}", u.year, u.month, u.day)
}

/// The columns of one table under construction, in schema order.
struct Columns {
    table: Table,
    names: Vec<&'static str>,
    arrays: Vec<ArrayRef>,
}

impl Columns {
    fn new(table: Table) -> Self {
        Self {
            table,
            names: Vec::new(),
            arrays: Vec::new(),
        }
    }

    fn add(&mut self, name: &'static str, a: ArrayRef) {
        self.names.push(name);
        self.arrays.push(a);
    }

    fn f64(&mut self, name: &'static str, v: Vec<f64>) {
        self.add(name, Arc::new(Float64Array::from(v)));
    }

    fn opt_f64(&mut self, name: &'static str, v: Vec<Option<f64>>) {
        self.add(name, Arc::new(Float64Array::from(v)));
    }

    fn u32(&mut self, name: &'static str, v: Vec<u32>) {
        self.add(name, Arc::new(UInt32Array::from(v)));
    }

    fn opt_u32(&mut self, name: &'static str, v: Vec<Option<u32>>) {
        self.add(name, Arc::new(UInt32Array::from(v)));
    }

    fn u64(&mut self, name: &'static str, v: Vec<u64>) {
        self.add(name, Arc::new(UInt64Array::from(v)));
    }

    fn opt_u64(&mut self, name: &'static str, v: Vec<Option<u64>>) {
        self.add(name, Arc::new(UInt64Array::from(v)));
    }

    fn i64(&mut self, name: &'static str, v: Vec<i64>) {
        self.add(name, Arc::new(Int64Array::from(v)));
    }

    fn opt_i64(&mut self, name: &'static str, v: Vec<Option<i64>>) {
        self.add(name, Arc::new(Int64Array::from(v)));
    }

    fn opt_i32(&mut self, name: &'static str, v: Vec<Option<i32>>) {
        self.add(name, Arc::new(Int32Array::from(v)));
    }

    fn time(&mut self, name: &'static str, v: Vec<i64>) {
        self.add(
            name,
            Arc::new(TimestampNanosecondArray::from(v).with_timezone("UTC")),
        );
    }

    fn bool(&mut self, name: &'static str, v: Vec<bool>) {
        self.add(name, Arc::new(BooleanArray::from(v)));
    }

    fn str<S: AsRef<str>>(&mut self, name: &'static str, v: &[S]) {
        self.add(
            name,
            Arc::new(StringArray::from_iter_values(v.iter().map(AsRef::as_ref))),
        );
    }

    fn opt_str(&mut self, name: &'static str, v: Vec<Option<&str>>) {
        self.add(name, Arc::new(StringArray::from(v)));
    }

    fn list_str(&mut self, name: &'static str, rows: &[&[String]]) {
        let mut b = ListBuilder::new(StringBuilder::new());
        for row in rows {
            for s in *row {
                b.values().append_value(s);
            }
            b.append(true);
        }
        self.add(name, Arc::new(b.finish()));
    }

    /// The batch, after checking that the columns came in the schema's order.
    fn finish(self) -> Result<RecordBatch, DatasetError> {
        let table = self.table.name();
        let expected: Vec<&str> = self.table.columns().iter().map(|c| c.name).collect();
        if expected != self.names {
            return Err(DatasetError::Arrow {
                table,
                source: arrow_schema::ArrowError::SchemaError(format!(
                    "columns built {:?}, schema {:?}",
                    self.names, expected
                )),
            });
        }
        RecordBatch::try_new(self.table.arrow_schema(), self.arrays)
            .map_err(|source| DatasetError::Arrow { table, source })
    }
}

fn kind_name(k: SampleKind) -> &'static str {
    match k {
        SampleKind::Measured => "measured",
        SampleKind::Predicted => "predicted",
        SampleKind::Interpolated => "interpolated",
    }
}

/// Accelerations of a trajectory's samples: central differences of the velocities (one-sided
/// at the ends); `None` for a single sample or samples at the same time.
fn accelerations(tr: &Trajectory) -> Vec<Option<[f64; 2]>> {
    let p = &tr.points;
    let n = p.len();
    (0..n)
        .map(|i| {
            if n < 2 {
                return None;
            }
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
            let dt = p[b].t.secs_since(p[a].t);
            (dt > 0.0).then(|| {
                [
                    (p[b].velocity_mps[0] - p[a].velocity_mps[0]) / dt,
                    (p[b].velocity_mps[1] - p[a].velocity_mps[1]) / dt,
                ]
            })
        })
        .collect()
}

/// The highD frames of one vehicle: its highD id and its rows (consecutive frames).
struct HighDVehicle<'a> {
    id: u32,
    rows: &'a [HighDTrackRow],
    meta: &'a trajx_log::export::HighDTrackMeta,
}

/// Index of the highD export by track id.
struct HighDIndex<'a> {
    t0: Timestamp,
    fps: f64,
    vehicles: HashMap<TrackId, HighDVehicle<'a>>,
}

impl<'a> HighDIndex<'a> {
    fn new(h: &'a HighD, trajectories: &[&Trajectory], fps: f64) -> Self {
        let t0 = trajectories
            .iter()
            .filter_map(|t| t.start())
            .min()
            .unwrap_or_default();
        let mut vehicles = HashMap::new();
        let mut rest: &[HighDTrackRow] = &h.tracks;
        for m in &h.meta {
            let n = rest.iter().take_while(|r| r.id == m.id).count();
            let (rows, tail) = rest.split_at(n);
            rest = tail;
            vehicles.insert(
                m.track_id,
                HighDVehicle {
                    id: m.id,
                    rows,
                    meta: m,
                },
            );
        }
        Self { t0, fps, vehicles }
    }

    /// The vehicle's row of the frame nearest `t` within its frames.
    fn row(&self, v: &HighDVehicle<'a>, t: Timestamp) -> Option<&'a HighDTrackRow> {
        let (first, last) = (v.rows.first()?.frame, v.rows.last()?.frame);
        let k = (t.secs_since(self.t0) * self.fps).round();
        #[expect(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "frame numbers of one recording are far below 2^52; clamped to the vehicle's frames"
        )]
        let frame = ((k.max(0.0) as u64) + 1).clamp(first, last);
        let i = v.rows.partition_point(|r| r.frame < frame);
        v.rows.get(i).filter(|r| r.frame == frame)
    }
}

fn first_lane(t: &Trajectory) -> Option<&trajx_core::LaneInfo> {
    t.points.iter().find_map(|p| p.lane.as_ref())
}

fn last_lane(t: &Trajectory) -> Option<&trajx_core::LaneInfo> {
    t.points.iter().rev().find_map(|p| p.lane.as_ref())
}

/// One row of `samples`: a trajectory record's sample with its acceleration, highD frame and
/// neighbours at its time.
struct SampleRow<'a> {
    rec: &'a TrajectoryRecord,
    i: usize,
    accel: Option<[f64; 2]>,
    highd: Option<&'a HighDTrackRow>,
    nb: Neighbours,
}

impl<'a> SampleRow<'a> {
    fn point(&self) -> &'a trajx_core::TrajectoryPoint {
        &self.rec.trajectory.points[self.i]
    }
}

/// Per trajectory (in `records` order), the highD neighbours at each of its samples.
fn neighbours(records: &[&TrajectoryRecord]) -> Vec<Vec<Neighbours>> {
    let hood = Neighbourhood::new(records.iter().map(|r| &r.trajectory).collect());
    (0..records.len()).map(|vi| hood.at_samples(vi)).collect()
}

/// The smallest positive value of one neighbour column over a trajectory's samples.
fn min_positive(nbs: &[Neighbours], f: fn(&Neighbours) -> Option<f64>) -> Option<f64> {
    nbs.iter()
        .filter_map(f)
        .filter(|v| *v > 0.0)
        .reduce(f64::min)
}

fn trajectories_table(
    info: &RecordingInfo,
    records: &[&TrajectoryRecord],
    idx: &HighDIndex<'_>,
    accel: &[Vec<Option<[f64; 2]>>],
    nbs: &[Vec<Neighbours>],
) -> Result<RecordBatch, DatasetError> {
    let trs: Vec<&Trajectory> = records.iter().map(|r| &r.trajectory).collect();
    let n = trs.len();
    let highd: Vec<Option<&HighDVehicle<'_>>> =
        trs.iter().map(|t| idx.vehicles.get(&t.track_id)).collect();
    let count = |f: &dyn Fn(&trajx_core::TrajectoryPoint) -> bool| -> Vec<u32> {
        trs.iter()
            .map(|t| u32::try_from(t.points.iter().filter(|p| f(p)).count()).unwrap_or(u32::MAX))
            .collect()
    };
    let speeds: Vec<Vec<f64>> = trs
        .iter()
        .map(|t| {
            t.points
                .iter()
                .map(|p| p.velocity_mps[0].hypot(p.velocity_mps[1]))
                .collect()
        })
        .collect();
    let first_t: Vec<i64> = trs
        .iter()
        .map(|t| t.start().unwrap_or_default().as_nanos())
        .collect();
    let last_t: Vec<i64> = trs
        .iter()
        .map(|t| t.end().unwrap_or_default().as_nanos())
        .collect();
    let mut c = Columns::new(Table::Trajectories);
    c.str("recording_id", &vec![info.recording_id.as_str(); n]);
    c.u64("track_id", trs.iter().map(|t| t.track_id.0).collect());
    c.opt_u32("highd_id", highd.iter().map(|h| h.map(|h| h.id)).collect());
    c.str(
        "class",
        &trs.iter().map(|t| t.class.name()).collect::<Vec<_>>(),
    );
    for (class, name) in [
        (ObjectClass::Car, "class_votes_car"),
        (ObjectClass::Bus, "class_votes_bus"),
        (ObjectClass::Truck, "class_votes_truck"),
        (ObjectClass::Motorcycle, "class_votes_motorcycle"),
        (ObjectClass::Unknown, "class_votes_unknown"),
    ] {
        c.f64(name, trs.iter().map(|t| t.class_votes.get(class)).collect());
    }
    c.opt_f64(
        "class_vote_share",
        trs.iter().map(|t| t.class_votes.share(t.class)).collect(),
    );
    c.opt_f64("length_m", trs.iter().map(|t| t.length_m).collect());
    c.opt_f64("width_m", trs.iter().map(|t| t.width_m).collect());
    c.opt_f64("height_m", trs.iter().map(|t| t.height_m).collect());
    c.str(
        "frame",
        &trs.iter()
            .map(|t| trajx_log::foxglove::frame_id(t.frame))
            .collect::<Vec<_>>(),
    );
    c.i64("first_t_ns", first_t.clone());
    c.i64("last_t_ns", last_t.clone());
    c.time("first_time_utc", first_t.clone());
    c.time("last_time_utc", last_t.clone());
    c.f64(
        "duration_secs",
        first_t
            .iter()
            .zip(&last_t)
            .map(|(a, b)| Timestamp::from_nanos(*b).secs_since(Timestamp::from_nanos(*a)))
            .collect(),
    );
    c.u32("num_samples", count(&|_| true));
    c.u32("num_measured", count(&|p| p.kind == SampleKind::Measured));
    c.u32("num_predicted", count(&|p| p.kind == SampleKind::Predicted));
    c.u32(
        "num_interpolated",
        count(&|p| p.kind == SampleKind::Interpolated),
    );
    c.u32("num_camera", count(&|p| p.sensors.camera));
    c.u32("num_radar", count(&|p| p.sensors.radar));
    c.opt_str(
        "first_road_id",
        trs.iter()
            .map(|t| first_lane(t).map(|l| l.road_id.as_str()))
            .collect(),
    );
    c.opt_i32(
        "first_lane_id",
        trs.iter()
            .map(|t| first_lane(t).map(|l| l.lane_id))
            .collect(),
    );
    c.opt_str(
        "last_road_id",
        trs.iter()
            .map(|t| last_lane(t).map(|l| l.road_id.as_str()))
            .collect(),
    );
    c.opt_i32(
        "last_lane_id",
        trs.iter()
            .map(|t| last_lane(t).map(|l| l.lane_id))
            .collect(),
    );
    c.opt_u32(
        "num_lane_changes",
        highd
            .iter()
            .map(|h| h.map(|h| h.meta.num_lane_changes))
            .collect(),
    );
    c.f64(
        "traveled_distance_m",
        trs.iter()
            .map(|t| {
                t.points
                    .windows(2)
                    .map(|w| {
                        (w[1].position_m[0] - w[0].position_m[0])
                            .hypot(w[1].position_m[1] - w[0].position_m[1])
                    })
                    .sum()
            })
            .collect(),
    );
    c.f64(
        "min_speed_mps",
        speeds
            .iter()
            .map(|s| s.iter().copied().reduce(f64::min).unwrap_or(0.0))
            .collect(),
    );
    #[expect(
        clippy::cast_precision_loss,
        reason = "sample counts are far below 2^52"
    )]
    c.f64(
        "mean_speed_mps",
        speeds
            .iter()
            .map(|s| s.iter().sum::<f64>() / s.len().max(1) as f64)
            .collect(),
    );
    c.f64(
        "max_speed_mps",
        speeds
            .iter()
            .map(|s| s.iter().copied().fold(0.0, f64::max))
            .collect(),
    );
    c.opt_f64(
        "max_abs_acceleration_mps2",
        accel
            .iter()
            .map(|a| {
                a.iter()
                    .flatten()
                    .map(|a| a[0].hypot(a[1]))
                    .reduce(f64::max)
            })
            .collect(),
    );
    let min = |f: fn(&Neighbours) -> Option<f64>| -> Vec<Option<f64>> {
        nbs.iter().map(|n| min_positive(n, f)).collect()
    };
    c.opt_f64("min_dhw_m", min(|n| n.dhw_m));
    c.opt_f64("min_thw_secs", min(|n| n.thw_secs));
    c.opt_f64("min_ttc_secs", min(|n| n.ttc_secs));
    c.finish()
}

#[expect(
    clippy::too_many_lines,
    reason = "one column after another, in schema order"
)]
fn samples_table(
    info: &RecordingInfo,
    records: &[&TrajectoryRecord],
    idx: &HighDIndex<'_>,
    accel: &[Vec<Option<[f64; 2]>>],
    nbs: &[Vec<Neighbours>],
) -> Result<RecordBatch, DatasetError> {
    let mut rows: Vec<SampleRow<'_>> = Vec::new();
    for ((rec, acc), nb) in records.iter().zip(accel).zip(nbs) {
        let tr = &rec.trajectory;
        let v = idx.vehicles.get(&tr.track_id);
        for (i, p) in tr.points.iter().enumerate() {
            rows.push(SampleRow {
                rec,
                i,
                accel: acc[i],
                highd: v.and_then(|v| idx.row(v, p.t)),
                nb: nb.get(i).copied().unwrap_or_default(),
            });
        }
    }
    let n = rows.len();
    let f = |g: &dyn Fn(&SampleRow<'_>) -> f64| rows.iter().map(g).collect::<Vec<f64>>();
    let of = |g: &dyn Fn(&SampleRow<'_>) -> Option<f64>| rows.iter().map(g).collect::<Vec<_>>();
    let cov = |r: usize, k: usize| f(&|s| s.point().covariance[r][k]);
    let mut c = Columns::new(Table::Samples);
    c.str("recording_id", &vec![info.recording_id.as_str(); n]);
    c.u64(
        "track_id",
        rows.iter().map(|s| s.rec.trajectory.track_id.0).collect(),
    );
    let t: Vec<i64> = rows.iter().map(|s| s.point().t.as_nanos()).collect();
    c.i64("t_ns", t.clone());
    c.time("time_utc", t);
    c.f64("x_m", f(&|s| s.point().position_m[0]));
    c.f64("y_m", f(&|s| s.point().position_m[1]));
    let map = |k: usize| {
        of(&|s| {
            s.rec
                .map_positions_m
                .as_ref()
                .and_then(|m| m.get(s.i))
                .map(|p| p[k])
        })
    };
    c.opt_f64("map_x_m", map(0));
    c.opt_f64("map_y_m", map(1));
    let geo = |g: fn(&trajx_log::GeoPosition) -> f64| {
        of(&|s| s.rec.wgs84.as_ref().and_then(|w| w.get(s.i)).map(g))
    };
    c.opt_f64("latitude_deg", geo(|g| g.latitude_deg));
    c.opt_f64("longitude_deg", geo(|g| g.longitude_deg));
    c.opt_f64("altitude_m", geo(|g| g.altitude_m));
    c.f64("vx_mps", f(&|s| s.point().velocity_mps[0]));
    c.f64("vy_mps", f(&|s| s.point().velocity_mps[1]));
    c.f64(
        "speed_mps",
        f(&|s| s.point().velocity_mps[0].hypot(s.point().velocity_mps[1])),
    );
    c.opt_f64("ax_mps2", of(&|s| s.accel.map(|a| a[0])));
    c.opt_f64("ay_mps2", of(&|s| s.accel.map(|a| a[1])));
    c.f64("heading_rad", f(&|s| s.point().heading_rad));
    c.f64("var_x_m2", cov(0, 0));
    c.f64("cov_xy_m2", cov(0, 1));
    c.f64("var_y_m2", cov(1, 1));
    c.f64("var_vx_m2ps2", cov(2, 2));
    c.f64("var_vy_m2ps2", cov(3, 3));
    c.f64("cov_x_vx_m2ps", cov(0, 2));
    c.f64("cov_x_vy_m2ps", cov(0, 3));
    c.f64("cov_y_vx_m2ps", cov(1, 2));
    c.f64("cov_y_vy_m2ps", cov(1, 3));
    c.f64("cov_vx_vy_m2ps2", cov(2, 3));
    c.str(
        "kind",
        &rows
            .iter()
            .map(|s| kind_name(s.point().kind))
            .collect::<Vec<_>>(),
    );
    c.bool(
        "camera",
        rows.iter().map(|s| s.point().sensors.camera).collect(),
    );
    c.bool(
        "radar",
        rows.iter().map(|s| s.point().sensors.radar).collect(),
    );
    c.opt_str(
        "road_id",
        rows.iter()
            .map(|s| s.point().lane.as_ref().map(|l| l.road_id.as_str()))
            .collect(),
    );
    c.opt_i32(
        "lane_id",
        rows.iter()
            .map(|s| s.point().lane.as_ref().map(|l| l.lane_id))
            .collect(),
    );
    c.opt_f64("s_m", of(&|s| s.point().lane.as_ref().map(|l| l.s_m)));
    c.opt_f64("t_m", of(&|s| s.point().lane.as_ref().map(|l| l.t_m)));
    c.opt_f64(
        "heading_rel_rad",
        of(&|s| s.point().lane.as_ref().map(|l| l.heading_rel_rad)),
    );
    c.opt_u64(
        "highd_frame",
        rows.iter().map(|s| s.highd.map(|r| r.frame)).collect(),
    );
    // highD writes 0 where there is no preceding vehicle and where thw / ttc are undefined
    // (standing, not closing): null here. thw is negative where the two boxes overlap through
    // measurement noise, as dhw is
    c.opt_f64("dhw_m", of(&|s| s.nb.dhw_m));
    c.opt_f64("thw_secs", of(&|s| s.nb.thw_secs));
    c.opt_f64("ttc_secs", of(&|s| s.nb.ttc_secs));
    let names = [
        "preceding_track_id",
        "following_track_id",
        "left_preceding_track_id",
        "left_alongside_track_id",
        "left_following_track_id",
        "right_preceding_track_id",
        "right_alongside_track_id",
        "right_following_track_id",
    ];
    for (k, name) in names.into_iter().enumerate() {
        c.opt_u64(
            name,
            rows.iter()
                .map(|s| {
                    s.nb.vehicles[k]
                        .and_then(|vi| records.get(vi))
                        .map(|r| r.trajectory.track_id.0)
                })
                .collect(),
        );
    }
    c.finish()
}

fn recordings_table(
    info: &RecordingInfo,
    date: &str,
    counts: (usize, usize),
    span: Option<(i64, i64)>,
    cfg: &DatasetConfig,
) -> Result<RecordBatch, DatasetError> {
    let mut c = Columns::new(Table::Recordings);
    c.str("recording_id", &[&info.recording_id]);
    c.str("site_id", &[&info.site_id]);
    c.str("site_name", &[&info.site_name]);
    c.str("date", &[date]);
    c.list_str("source_files", &[&info.source_files]);
    c.str("source_sha256", &[&info.source_sha256]);
    c.list_str("parameters", &[&info.parameters]);
    c.str("config_toml", &[&info.config_toml]);
    c.str("software_version", &[&info.software_version]);
    c.u32("schema_version", vec![SCHEMA_VERSION]);
    c.u64("num_trajectories", vec![counts.0 as u64]);
    c.u64("num_samples", vec![counts.1 as u64]);
    c.opt_i64("first_t_ns", vec![span.map(|s| s.0)]);
    c.opt_i64("last_t_ns", vec![span.map(|s| s.1)]);
    c.f64("highd_frame_rate_hz", vec![cfg.highd_frame_rate_hz]);
    c.finish()
}

/// Writes one table's file: to a hidden temporary name in the same folder, synced, then
/// renamed over `<dir>/<file_name>` (a killed writer leaves the old file or none, never half
/// a file).
fn write_file(
    dir: &Path,
    file_name: &str,
    table: Table,
    batch: &RecordBatch,
    stamp: &str,
    cfg: &DatasetConfig,
) -> Result<PathBuf, DatasetError> {
    let name = table.name();
    std::fs::create_dir_all(dir).map_err(|e| DatasetError::io(dir, e))?;
    let path = dir.join(file_name);
    let tmp = dir.join(format!(".{file_name}.tmp-{}", std::process::id()));
    let level = ZstdLevel::try_new(cfg.zstd_level).map_err(|_| DatasetError::Config {
        field: "zstd_level",
        value: cfg.zstd_level.to_string(),
        reason: "zstd levels are 1 to 22",
    })?;
    let props = WriterProperties::builder()
        .set_compression(Compression::ZSTD(level))
        .set_max_row_group_row_count(Some(cfg.max_row_group_rows.max(1)))
        .set_key_value_metadata(Some(vec![
            KeyValue::new(SCHEMA_VERSION_KEY.to_owned(), SCHEMA_VERSION.to_string()),
            KeyValue::new(TABLE_KEY.to_owned(), name.to_owned()),
            KeyValue::new(COLUMNS_KEY.to_owned(), table.columns_json()),
            KeyValue::new(RECORDING_KEY.to_owned(), stamp.to_owned()),
        ]))
        .build();
    let pq = |source| DatasetError::Parquet {
        table: name,
        path: path.clone(),
        source,
    };
    let file = File::create(&tmp).map_err(|e| DatasetError::io(&tmp, e))?;
    let mut w =
        ArrowWriter::try_new(BufWriter::new(file), batch.schema(), Some(props)).map_err(pq)?;
    w.write(batch).map_err(pq)?;
    let mut out = w.into_inner().map_err(pq)?;
    out.flush().map_err(|e| DatasetError::io(&tmp, e))?;
    let file = out
        .into_inner()
        .map_err(|e| DatasetError::io(&tmp, e.into_error()))?;
    file.sync_all().map_err(|e| DatasetError::io(&tmp, e))?;
    drop(file);
    std::fs::rename(&tmp, &path).map_err(|e| DatasetError::io(&path, e))?;
    // make the rename itself durable
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(path)
}

/// Writes one recording's rows of the three tables under `root`:
/// `root/<table>/site=<site_id>/date=<YYYY-MM-DD>/<recording_id>.parquet`, replacing what an
/// earlier run wrote for the same recording. The `recordings` file is written last, so a
/// recording whose `recordings` file exists is complete.
///
/// The date is the UTC date of the earliest trajectory sample (else of
/// [`RecordingInfo::start_ns`], else 1970-01-01). Empty trajectories are skipped. The bytes
/// depend on the inputs only (no wall-clock time, no path): the same recording gives the same
/// files.
///
/// # Errors
/// [`DatasetError::InvalidId`] for a site or recording id that cannot name a path,
/// [`DatasetError::Record`] for a record whose side arrays do not match its samples,
/// [`DatasetError::HighD`] / [`DatasetError::Config`] for a bad frame rate,
/// [`DatasetError::Io`] / [`DatasetError::Parquet`] when a file cannot be written.
pub fn write_recording(
    root: &Path,
    info: &RecordingInfo,
    records: &[TrajectoryRecord],
    cfg: &DatasetConfig,
) -> Result<WrittenRecording, DatasetError> {
    check_id("site_id", &info.site_id)?;
    check_id("recording_id", &info.recording_id)?;
    let records: Vec<&TrajectoryRecord> = records
        .iter()
        .filter(|r| !r.trajectory.points.is_empty())
        .collect();
    for r in &records {
        r.check().map_err(|source| DatasetError::Record {
            track_id: r.trajectory.track_id.0,
            source,
        })?;
    }
    let trs: Vec<&Trajectory> = records.iter().map(|r| &r.trajectory).collect();
    let owned: Vec<Trajectory> = trs.iter().map(|t| (*t).clone()).collect();
    let highd = trajx_log::export::highd(
        &owned,
        &HighDConfig {
            frame_rate_hz: cfg.highd_frame_rate_hz,
            ..HighDConfig::default()
        },
    )
    .map_err(|source| DatasetError::HighD { source })?;
    let idx = HighDIndex::new(&highd, &trs, cfg.highd_frame_rate_hz);
    let accel: Vec<Vec<Option<[f64; 2]>>> = trs.iter().map(|t| accelerations(t)).collect();
    let first = trs.iter().filter_map(|t| t.start()).min();
    let last = trs.iter().filter_map(|t| t.end()).max();
    let span = first.zip(last).map(|(a, b)| (a.as_nanos(), b.as_nanos()));
    let date = utc_date(
        first
            .or(info.start_ns.map(Timestamp::from_nanos))
            .unwrap_or_default(),
    );
    let stamp = RecordingStamp {
        recording_id: info.recording_id.clone(),
        site_id: info.site_id.clone(),
        date: date.clone(),
        source_files: info.source_files.clone(),
        source_sha256: info.source_sha256.clone(),
        parameters: info.parameters.clone(),
        software_version: info.software_version.clone(),
        schema_version: SCHEMA_VERSION,
    };
    let stamp = serde_json::to_string(&stamp).unwrap_or_default();
    let part = partition(&info.site_id, &date);
    let file_name = format!("{}.parquet", info.recording_id);
    let nbs = neighbours(&records);
    let traj = trajectories_table(info, &records, &idx, &accel, &nbs)?;
    let samples = samples_table(info, &records, &idx, &accel, &nbs)?;
    let counts = (traj.num_rows(), samples.num_rows());
    let rec = recordings_table(info, &date, counts, span, cfg)?;
    let write = |table: Table, batch: &RecordBatch| {
        let dir = root.join(table.name()).join(&part);
        write_file(&dir, &file_name, table, batch, &stamp, cfg)
    };
    let files = [
        write(Table::Trajectories, &traj)?,
        write(Table::Samples, &samples)?,
        write(Table::Recordings, &rec)?,
    ];
    tracing::info!(
        recording = %info.recording_id,
        site = %info.site_id,
        %date,
        trajectories = counts.0,
        samples = counts.1,
        "dataset files written"
    );
    Ok(WrittenRecording {
        partition: part,
        files,
        trajectories: counts.0,
        samples: counts.1,
        date,
    })
}
