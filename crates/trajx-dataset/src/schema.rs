//! The columns of the three tables: name (with its unit), type, nullability and meaning. The
//! Arrow schemas, the file metadata and the crate documentation are all made from these lists.

use std::collections::HashMap;
use std::sync::Arc;

use arrow_schema::{DataType, Field, Schema, SchemaRef, TimeUnit};
use serde::Serialize;

/// Version of the dataset layout, written to every file (`trajx.dataset.schema_version`).
/// Raised whenever a column is added, removed or changes meaning.
pub const SCHEMA_VERSION: u32 = 2;

/// The type of a column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ColumnType {
    /// UTF-8 text.
    Utf8,
    /// A list of UTF-8 texts.
    ListUtf8,
    /// Boolean.
    Bool,
    /// 32-bit signed integer.
    I32,
    /// 32-bit unsigned integer.
    U32,
    /// 64-bit signed integer.
    I64,
    /// 64-bit unsigned integer.
    U64,
    /// 64-bit float.
    F64,
    /// A point in time, nanoseconds since the Unix epoch, UTC (Parquet `TIMESTAMP(NANOS,
    /// isAdjustedToUTC)`).
    TimestampUtc,
}

impl ColumnType {
    /// The Arrow type.
    #[must_use]
    pub fn arrow(self) -> DataType {
        match self {
            Self::Utf8 => DataType::Utf8,
            Self::ListUtf8 => DataType::List(Arc::new(Field::new("item", DataType::Utf8, true))),
            Self::Bool => DataType::Boolean,
            Self::I32 => DataType::Int32,
            Self::U32 => DataType::UInt32,
            Self::I64 => DataType::Int64,
            Self::U64 => DataType::UInt64,
            Self::F64 => DataType::Float64,
            Self::TimestampUtc => DataType::Timestamp(TimeUnit::Nanosecond, Some("UTC".into())),
        }
    }
}

/// One column of a table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Column {
    /// Column name, with its unit as a suffix (`_m`, `_mps`, `_secs`, `_ns`, ...).
    pub name: &'static str,
    /// Type.
    #[serde(rename = "type")]
    pub ty: ColumnType,
    /// Whether it can be null (and what null means is in the description).
    pub nullable: bool,
    /// Meaning and unit.
    pub description: &'static str,
}

const fn col(
    name: &'static str,
    ty: ColumnType,
    nullable: bool,
    description: &'static str,
) -> Column {
    Column {
        name,
        ty,
        nullable,
        description,
    }
}

use ColumnType::{Bool, F64, I32, I64, ListUtf8, TimestampUtc, U32, U64, Utf8};

/// The three tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Table {
    /// One row per trajectory.
    Trajectories,
    /// One row per trajectory sample.
    Samples,
    /// One row per input recording.
    Recordings,
}

impl Table {
    /// All tables, in the order they are written (`recordings` last: its file says the
    /// recording is complete).
    pub const ALL: [Self; 3] = [Self::Trajectories, Self::Samples, Self::Recordings];

    /// The table's folder name.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Trajectories => "trajectories",
            Self::Samples => "samples",
            Self::Recordings => "recordings",
        }
    }

    /// The table's columns, in file order.
    #[must_use]
    pub const fn columns(self) -> &'static [Column] {
        match self {
            Self::Trajectories => TRAJECTORY_COLUMNS,
            Self::Samples => SAMPLE_COLUMNS,
            Self::Recordings => RECORDING_COLUMNS,
        }
    }

    /// The Arrow schema (each field carries its description as field metadata
    /// `description`).
    #[must_use]
    pub fn arrow_schema(self) -> SchemaRef {
        let fields: Vec<Field> = self
            .columns()
            .iter()
            .map(|c| {
                Field::new(c.name, c.ty.arrow(), c.nullable).with_metadata(HashMap::from([(
                    "description".to_owned(),
                    c.description.to_owned(),
                )]))
            })
            .collect();
        Arc::new(Schema::new(fields))
    }

    /// The columns as JSON (`[{name, type, nullable, description}]`), as stored in the file
    /// metadata under `trajx.dataset.columns`.
    #[must_use]
    pub fn columns_json(self) -> String {
        serde_json::to_string(self.columns()).unwrap_or_default()
    }
}

/// What the `class_votes_*` columns mean.
const CLASS_VOTES_DESCRIPTION: &str = "votes for car in the decision of class (trajx-track finalisation): the sum of the scores of the track's camera detections of this class plus, for each radar class guess of it, radar_class_weight times its existence probability (1 is worth one camera detection of score 1; dimensionless); 0 when none, and for every class of trajectories from files written before schema version 2";

/// Columns of `trajectories`.
pub const TRAJECTORY_COLUMNS: &[Column] = &[
    col(
        "recording_id",
        Utf8,
        false,
        "the recording this row came from (recordings.recording_id)",
    ),
    col(
        "track_id",
        U64,
        false,
        "the tracker's track id, unique within a recording",
    ),
    col(
        "highd_id",
        U32,
        true,
        "id in the recording's highD-style export (1.., in order of first frame); null for a trajectory shorter than one highD frame",
    ),
    col(
        "class",
        Utf8,
        false,
        "vehicle class of the whole trajectory: car, truck, bus, motorcycle, unknown",
    ),
    col("class_votes_car", F64, false, CLASS_VOTES_DESCRIPTION),
    col(
        "class_votes_bus",
        F64,
        false,
        "votes for bus, as class_votes_car",
    ),
    col(
        "class_votes_truck",
        F64,
        false,
        "votes for truck, as class_votes_car",
    ),
    col(
        "class_votes_motorcycle",
        F64,
        false,
        "votes for motorcycle, as class_votes_car",
    ),
    col(
        "class_votes_unknown",
        F64,
        false,
        "votes for unknown, as class_votes_car",
    ),
    col(
        "class_vote_share",
        F64,
        true,
        "the class's votes over all votes, [0, 1] (null: nothing voted)",
    ),
    col(
        "length_m",
        F64,
        true,
        "vehicle length, metres (null: unknown)",
    ),
    col(
        "width_m",
        F64,
        true,
        "vehicle width, metres (null: unknown)",
    ),
    col(
        "height_m",
        F64,
        true,
        "vehicle height, metres (null: unknown)",
    ),
    col(
        "frame",
        Utf8,
        false,
        "frame of the samples' x_m / y_m: setup (the sensor mount's, as in the paper), road or map",
    ),
    col(
        "first_t_ns",
        I64,
        false,
        "time of the first sample, nanoseconds since the Unix epoch (UTC)",
    ),
    col(
        "last_t_ns",
        I64,
        false,
        "time of the last sample, nanoseconds since the Unix epoch (UTC)",
    ),
    col(
        "first_time_utc",
        TimestampUtc,
        false,
        "first_t_ns as a UTC timestamp",
    ),
    col(
        "last_time_utc",
        TimestampUtc,
        false,
        "last_t_ns as a UTC timestamp",
    ),
    col(
        "duration_secs",
        F64,
        false,
        "last minus first sample time, seconds",
    ),
    col("num_samples", U32, false, "samples (rows in samples)"),
    col(
        "num_measured",
        U32,
        false,
        "samples where a measurement was applied",
    ),
    col(
        "num_predicted",
        U32,
        false,
        "samples carried by the motion model without a measurement",
    ),
    col(
        "num_interpolated",
        U32,
        false,
        "samples resampled between filter steps",
    ),
    col(
        "num_camera",
        U32,
        false,
        "samples with a camera measurement",
    ),
    col("num_radar", U32, false, "samples with a radar measurement"),
    col(
        "first_road_id",
        Utf8,
        true,
        "OpenDRIVE road of the first sample on the map (null: no map or never on it)",
    ),
    col(
        "first_lane_id",
        I32,
        true,
        "OpenDRIVE lane of the first sample on the map",
    ),
    col(
        "last_road_id",
        Utf8,
        true,
        "OpenDRIVE road of the last sample on the map",
    ),
    col(
        "last_lane_id",
        I32,
        true,
        "OpenDRIVE lane of the last sample on the map",
    ),
    col(
        "num_lane_changes",
        U32,
        true,
        "lane changes, highD's numLaneChanges (changes of lane id between highD frames with known lanes); null without a highD id",
    ),
    col(
        "traveled_distance_m",
        F64,
        false,
        "path length through the samples' positions, metres",
    ),
    col("min_speed_mps", F64, false, "smallest sample speed, m/s"),
    col(
        "mean_speed_mps",
        F64,
        false,
        "mean of the sample speeds, m/s",
    ),
    col("max_speed_mps", F64, false, "largest sample speed, m/s"),
    col(
        "max_abs_acceleration_mps2",
        F64,
        true,
        "largest magnitude of the samples' acceleration (samples.ax_mps2, ay_mps2), m/s^2; null for a single sample",
    ),
    col(
        "min_dhw_m",
        F64,
        true,
        "highD minDHW: smallest positive samples.dhw_m of the trajectory, metres (null: never a preceding vehicle)",
    ),
    col(
        "min_thw_secs",
        F64,
        true,
        "highD minTHW: smallest positive samples.thw_secs, seconds (null: none)",
    ),
    col(
        "min_ttc_secs",
        F64,
        true,
        "highD minTTC: smallest positive samples.ttc_secs, seconds (null: none)",
    ),
];

/// Columns of `samples`.
pub const SAMPLE_COLUMNS: &[Column] = &[
    col(
        "recording_id",
        Utf8,
        false,
        "the recording (recordings.recording_id)",
    ),
    col(
        "track_id",
        U64,
        false,
        "the trajectory (trajectories.track_id)",
    ),
    col(
        "t_ns",
        I64,
        false,
        "sample time, nanoseconds since the Unix epoch (UTC)",
    ),
    col("time_utc", TimestampUtc, false, "t_ns as a UTC timestamp"),
    col(
        "x_m",
        F64,
        false,
        "position x of the vehicle's front centre in the trajectory's frame (trajectories.frame; Setup: along the boresight down the road), metres",
    ),
    col(
        "y_m",
        F64,
        false,
        "position y in the trajectory's frame (Setup: left), metres",
    ),
    col(
        "map_x_m",
        F64,
        true,
        "position x in the OpenDRIVE map's inertial frame, metres (null: the site has no map)",
    ),
    col(
        "map_y_m",
        F64,
        true,
        "position y in the map's inertial frame, metres",
    ),
    col(
        "latitude_deg",
        F64,
        true,
        "WGS84 latitude, degrees north (null: the map has no geoReference)",
    ),
    col("longitude_deg", F64, true, "WGS84 longitude, degrees east"),
    col(
        "altitude_m",
        F64,
        true,
        "height above the WGS84 ellipsoid, metres",
    ),
    col(
        "vx_mps",
        F64,
        false,
        "velocity x in the trajectory's frame, m/s",
    ),
    col(
        "vy_mps",
        F64,
        false,
        "velocity y in the trajectory's frame, m/s",
    ),
    col("speed_mps", F64, false, "hypot(vx_mps, vy_mps), m/s"),
    col(
        "ax_mps2",
        F64,
        true,
        "acceleration x, m/s^2: central difference of the samples' velocities (one-sided at the ends); null for a single sample",
    ),
    col("ay_mps2", F64, true, "acceleration y, m/s^2, as ax_mps2"),
    col(
        "heading_rad",
        F64,
        false,
        "heading, radians, counter-clockwise from x",
    ),
    col(
        "var_x_m2",
        F64,
        false,
        "variance of x, m^2 (state covariance of [x, y, vx, vy])",
    ),
    col("cov_xy_m2", F64, false, "covariance of x and y, m^2"),
    col("var_y_m2", F64, false, "variance of y, m^2"),
    col("var_vx_m2ps2", F64, false, "variance of vx, m^2/s^2"),
    col("var_vy_m2ps2", F64, false, "variance of vy, m^2/s^2"),
    col("cov_x_vx_m2ps", F64, false, "covariance of x and vx, m^2/s"),
    col("cov_x_vy_m2ps", F64, false, "covariance of x and vy, m^2/s"),
    col("cov_y_vx_m2ps", F64, false, "covariance of y and vx, m^2/s"),
    col("cov_y_vy_m2ps", F64, false, "covariance of y and vy, m^2/s"),
    col(
        "cov_vx_vy_m2ps2",
        F64,
        false,
        "covariance of vx and vy, m^2/s^2",
    ),
    col(
        "kind",
        Utf8,
        false,
        "provenance: measured, predicted (motion model, no measurement) or interpolated (resampled)",
    ),
    col("camera", Bool, false, "a camera measurement contributed"),
    col("radar", Bool, false, "a radar measurement contributed"),
    col(
        "road_id",
        Utf8,
        true,
        "OpenDRIVE road (null: no map, or off it)",
    ),
    col(
        "lane_id",
        I32,
        true,
        "OpenDRIVE lane id (negative: right of the reference line)",
    ),
    col(
        "s_m",
        F64,
        true,
        "distance along the road's reference line, metres",
    ),
    col(
        "t_m",
        F64,
        true,
        "lateral offset from the reference line, metres, positive left",
    ),
    col(
        "heading_rel_rad",
        F64,
        true,
        "heading relative to the lane direction, radians",
    ),
    col(
        "highd_frame",
        U64,
        true,
        "the frame of the recording's highD-style export nearest the sample within the trajectory's frames, to join tracks.csv (frame times: recordings.highd_frame_rate_hz from the earliest sample); null: the trajectory has no highD frame",
    ),
    col(
        "dhw_m",
        F64,
        true,
        "highD dhw at the sample's time: gap along the lane (s) from the front to the rear of the preceding vehicle (nearest ahead in the same lane, same road and driving direction, its state interpolated to this time; vehicles not observed at this time do not count), metres; negative where the two overlap through measurement noise (null: no preceding vehicle; highD writes 0)",
    ),
    col(
        "thw_secs",
        F64,
        true,
        "highD thw: dhw_m / speed, seconds, negative where dhw_m is (null: no preceding vehicle, or a speed of at most 0.1 m/s)",
    ),
    col(
        "ttc_secs",
        F64,
        true,
        "highD ttc: dhw_m / (speed - preceding speed), seconds (null: no preceding vehicle, not closing by more than 1 mm/s, or dhw_m <= 0)",
    ),
    col(
        "preceding_track_id",
        U64,
        true,
        "highD precedingId as a track id: nearest vehicle ahead in the same lane at the sample's time, as dhw_m (null: none; highD writes 0)",
    ),
    col(
        "following_track_id",
        U64,
        true,
        "highD followingId as a track id: nearest vehicle behind in the same lane at the sample's time (null: none)",
    ),
    col(
        "left_preceding_track_id",
        U64,
        true,
        "highD leftPrecedingId: nearest vehicle entirely ahead in the lane to the left",
    ),
    col(
        "left_alongside_track_id",
        U64,
        true,
        "highD leftAlongsideId: a vehicle overlapping along the lane to the left",
    ),
    col(
        "left_following_track_id",
        U64,
        true,
        "highD leftFollowingId: nearest vehicle entirely behind in the lane to the left",
    ),
    col(
        "right_preceding_track_id",
        U64,
        true,
        "highD rightPrecedingId",
    ),
    col(
        "right_alongside_track_id",
        U64,
        true,
        "highD rightAlongsideId",
    ),
    col(
        "right_following_track_id",
        U64,
        true,
        "highD rightFollowingId",
    ),
];

/// Columns of `recordings`.
pub const RECORDING_COLUMNS: &[Column] = &[
    col(
        "recording_id",
        Utf8,
        false,
        "the recording: its source file name without the extension (the dataset file's name)",
    ),
    col(
        "site_id",
        Utf8,
        false,
        "site id (configuration `site_id`; also the partition `site=`)",
    ),
    col(
        "site_name",
        Utf8,
        false,
        "the site's name in its configuration",
    ),
    col(
        "date",
        Utf8,
        false,
        "UTC date of the first trajectory sample, YYYY-MM-DD (the partition `date=`)",
    ),
    col(
        "source_files",
        ListUtf8,
        false,
        "the recording's MCAP file names, in order (the raw recording a replay re-processed, when the trajectories come from one)",
    ),
    col(
        "source_sha256",
        Utf8,
        false,
        "SHA-256 of the source files' bytes, concatenated in order, lower-case hex",
    ),
    col(
        "parameters",
        ListUtf8,
        false,
        "the configuration overrides the trajectories were made with (`--set key=value`, in order; empty: the stored configuration)",
    ),
    col(
        "config_toml",
        Utf8,
        false,
        "the complete site configuration the trajectories were made with (TOML)",
    ),
    col(
        "software_version",
        Utf8,
        false,
        "the software that made the trajectories (e.g. `trajx-rs 0.1.0`)",
    ),
    col(
        "schema_version",
        U32,
        false,
        "version of this dataset layout",
    ),
    col("num_trajectories", U64, false, "rows of trajectories"),
    col("num_samples", U64, false, "rows of samples"),
    col(
        "first_t_ns",
        I64,
        true,
        "earliest sample time, nanoseconds since the Unix epoch (null: no trajectory)",
    ),
    col(
        "last_t_ns",
        I64,
        true,
        "latest sample time, nanoseconds since the Unix epoch",
    ),
    col(
        "highd_frame_rate_hz",
        F64,
        false,
        "frame rate of the highD-style frames of samples.highd_frame, Hz",
    ),
];
