//! The trajx-rs trajectory dataset in Apache Parquet, for the tools of the trade (pandas,
//! polars, DuckDB, Spark): what many sites over many months look like once re-processed.
//!
//! # Layout
//!
//! ```text
//! <root>/trajectories/site=<site_id>/date=<YYYY-MM-DD>/<recording_id>.parquet
//! <root>/samples/site=<site_id>/date=<YYYY-MM-DD>/<recording_id>.parquet
//! <root>/recordings/site=<site_id>/date=<YYYY-MM-DD>/<recording_id>.parquet
//! ```
//!
//! Three tables in Hive-style partitions (`site`, `date`: the UTC date of the recording's
//! first trajectory sample), one file per table and input recording, so a re-run replaces
//! exactly the files it re-made. [`write_recording`] writes each file to a hidden temporary
//! name in its folder (`.<name>.tmp-<pid>`, which readers skip), syncs it and renames it into
//! place, `recordings` last: a killed job leaves the previous file or none, never half a file,
//! and a recording whose `recordings` file exists is complete. The bytes depend on the inputs
//! only, so the same recording re-processed anywhere gives identical files.
//!
//! ```sql
//! -- DuckDB
//! SELECT site, lane_id, count(DISTINCT track_id) AS vehicles
//! FROM read_parquet('root/samples/*/*/*.parquet', hive_partitioning = true)
//! GROUP BY ALL;
//! ```
//!
//! Every file stores, in its key-value metadata: `trajx.dataset.schema_version`
//! ([`SCHEMA_VERSION`]), `trajx.dataset.table`, `trajx.dataset.columns` (the table's columns
//! below as JSON: name, type, nullable, description) and `trajx.recording` (a
//! [`RecordingStamp`]: recording and site ids, source files, their SHA-256 and the
//! parameters, which is how the fleet job decides that a file is up to date). Every Arrow
//! field also carries its description as field metadata `description`.
//!
//! # Conventions
//!
//! Units are in the column names (`_m` metres, `_mps` m/s, `_mps2` m/s², `_rad` radians,
//! `_deg` degrees, `_secs` seconds, `_ns` nanoseconds since the Unix epoch, `_m2` m²,
//! `_m2ps` m²/s, `_m2ps2` m²/s²); `*_time_utc` and `time_utc` are Parquet UTC timestamps
//! (nanoseconds) of the `_ns` column beside them. Positions are the vehicle's front centre.
//! Null means "not known" or "none" (highD writes 0 for "none"; here it is null, so
//! aggregates such as headway percentiles need no filter).
//!
//! The neighbour columns of `samples` are highD's (dhw, thw, ttc, precedingId, followingId
//! and the six side neighbours), computed by the same search as the highD-style CSV export,
//! [`trajx_log::export::Neighbourhood`] (see [`trajx_log::export`] for the definitions), but
//! at each sample's own time instead of at highD's frames: at the time `t` of a sample, every
//! other trajectory of the recording whose first and last samples enclose `t` takes part
//! with its state interpolated to `t` (position and velocity linearly between its two
//! samples around `t`; lane: road, lane id and relative heading of its nearer sample, `s`
//! and `t` interpolated between the two on the same road). The time tolerance is therefore
//! zero: no value is taken from another time, and a vehicle not observed at `t` (before its
//! first or after its last sample) is nobody's neighbour, nothing is extrapolated. Vehicles
//! are neighbours only on the same OpenDRIVE road and in the same driving direction (the sign
//! of the vehicle's progress in `s`); the preceding vehicle is the nearest ahead in the same
//! lane, along the lane (`s`); `dhw_m` is the gap from the ego's front to its rear (its front
//! `s` minus its length), `thw_secs = dhw_m / speed` (speed above 0.1 m/s), `ttc_secs =
//! dhw_m / (speed - preceding speed)` when closing by more than 1 mm/s with a positive gap.
//! Where highD writes 0 (no such vehicle, or thw / ttc undefined) the column is null. At
//! the times of the highD-style export's frames the values equal its `tracks.csv` bit for
//! bit (`highd_frame` names a sample's nearest frame). Neighbour ids are track ids.
//!
//! # `trajectories` (one row per trajectory)
//!
//! | column | type | meaning |
//! |---|---|---|
//! | `recording_id` | string | the recording |
//! | `track_id` | u64 | the tracker's track id, unique within a recording |
//! | `highd_id` | u32? | id in the highD-style export (null: shorter than one frame) |
//! | `class` | string | `car`, `truck`, `bus`, `motorcycle`, `unknown` |
//! | `class_votes_car`, `class_votes_bus`, `class_votes_truck`, `class_votes_motorcycle`, `class_votes_unknown` | f64 | the votes behind `class` ([`trajx_core::ClassVotes`]): camera detection scores plus radar class guesses times `radar_class_weight` times their existence probability, dimensionless (1: one camera detection of score 1) |
//! | `class_vote_share` | f64? | `class`'s votes over all votes, `[0, 1]` (null: nothing voted) |
//! | `length_m`, `width_m`, `height_m` | f64? | dimensions (null: unknown) |
//! | `frame` | string | frame of the samples' `x_m`, `y_m`: `setup`, `road`, `map` |
//! | `first_t_ns`, `last_t_ns` | i64 | first and last sample time |
//! | `first_time_utc`, `last_time_utc` | timestamp | the same as UTC timestamps |
//! | `duration_secs` | f64 | last minus first sample time |
//! | `num_samples`, `num_measured`, `num_predicted`, `num_interpolated` | u32 | samples, by provenance |
//! | `num_camera`, `num_radar` | u32 | samples with a camera / radar measurement |
//! | `first_road_id`, `first_lane_id`, `last_road_id`, `last_lane_id` | string?, i32? | OpenDRIVE road and lane of the first / last sample on the map |
//! | `num_lane_changes` | u32? | highD `numLaneChanges` |
//! | `traveled_distance_m` | f64 | path length through the samples |
//! | `min_speed_mps`, `mean_speed_mps`, `max_speed_mps` | f64 | over the samples |
//! | `max_abs_acceleration_mps2` | f64? | largest acceleration magnitude of the samples |
//! | `min_dhw_m`, `min_thw_secs`, `min_ttc_secs` | f64? | highD `minDHW`, `minTHW`, `minTTC` over the trajectory's samples: smallest positive `dhw_m`, `thw_secs`, `ttc_secs` (null: none) |
//!
//! # `samples` (one row per trajectory sample, as the tracker smoothed it)
//!
//! | column | type | meaning |
//! |---|---|---|
//! | `recording_id`, `track_id` | string, u64 | the trajectory |
//! | `t_ns`, `time_utc` | i64, timestamp | sample time |
//! | `x_m`, `y_m` | f64 | position in the trajectory's frame (Setup: `x` down the road along the boresight, `y` left) |
//! | `map_x_m`, `map_y_m` | f64? | position in the OpenDRIVE map's inertial frame (null: no map) |
//! | `latitude_deg`, `longitude_deg`, `altitude_m` | f64? | WGS84 (null: the map has no geoReference) |
//! | `vx_mps`, `vy_mps`, `speed_mps` | f64 | velocity in the trajectory's frame, its magnitude |
//! | `ax_mps2`, `ay_mps2` | f64? | acceleration: central differences of the samples' velocities, one-sided at the ends (null: one sample) |
//! | `heading_rad` | f64 | heading, counter-clockwise from `x` |
//! | `var_x_m2`, `cov_xy_m2`, `var_y_m2`, `var_vx_m2ps2`, `var_vy_m2ps2` | f64 | covariance of `[x, y, vx, vy]`: position and velocity blocks |
//! | `cov_x_vx_m2ps`, `cov_x_vy_m2ps`, `cov_y_vx_m2ps`, `cov_y_vy_m2ps`, `cov_vx_vy_m2ps2` | f64 | the other entries of that covariance |
//! | `kind` | string | provenance: `measured`, `predicted`, `interpolated` |
//! | `camera`, `radar` | bool | which sensors contributed |
//! | `road_id`, `lane_id`, `s_m`, `t_m`, `heading_rel_rad` | string?, i32?, f64? | OpenDRIVE road, lane, position along and across the reference line, heading relative to the lane (null: no map or off it) |
//! | `highd_frame` | u64? | the frame of the highD-style export nearest the sample, within the trajectory's frames (to join `tracks.csv`) |
//! | `dhw_m`, `thw_secs`, `ttc_secs` | f64? | highD `dhw`, `thw`, `ttc` at the sample's time (null: no preceding vehicle; `thw` also when standing, `ttc` when not closing; `dhw_m` and `thw_secs` are negative where two boxes overlap through measurement noise) |
//! | `preceding_track_id`, `following_track_id` | u64? | highD `precedingId`, `followingId` as track ids |
//! | `left_preceding_track_id`, `left_alongside_track_id`, `left_following_track_id` | u64? | highD's left neighbours |
//! | `right_preceding_track_id`, `right_alongside_track_id`, `right_following_track_id` | u64? | highD's right neighbours |
//!
//! # `recordings` (one row per input recording)
//!
//! | column | type | meaning |
//! |---|---|---|
//! | `recording_id` | string | the source file name without its extension |
//! | `site_id`, `site_name` | string | the site (configuration `site_id`, `site`) |
//! | `date` | string | the partition date, `YYYY-MM-DD` |
//! | `source_files` | list of string | the recording's MCAP file names (for a replay: the raw recording it re-processed) |
//! | `source_sha256` | string | SHA-256 of the source files' bytes, concatenated in order |
//! | `parameters` | list of string | the `--set key=value` overrides the trajectories were made with |
//! | `config_toml` | string | the complete site configuration they were made with |
//! | `software_version` | string | e.g. `trajx-rs 0.1.0` |
//! | `schema_version` | u32 | [`SCHEMA_VERSION`] |
//! | `num_trajectories`, `num_samples` | u64 | rows in the other two tables |
//! | `first_t_ns`, `last_t_ns` | i64? | earliest and latest sample (null: no trajectory) |
//! | `highd_frame_rate_hz` | f64 | frame rate of the highD-style frames of `samples.highd_frame` |
//!
//! The same lists, with one description per column, are [`schema::TRAJECTORY_COLUMNS`],
//! [`schema::SAMPLE_COLUMNS`] and [`schema::RECORDING_COLUMNS`].

mod error;
pub mod schema;
mod write;

pub use error::DatasetError;
pub use schema::{Column, ColumnType, SCHEMA_VERSION, Table};
pub use write::{
    COLUMNS_KEY, DatasetConfig, RECORDING_KEY, RecordingInfo, RecordingStamp, SCHEMA_VERSION_KEY,
    TABLE_KEY, WrittenRecording, check_id, partition, sha256_files, utc_date, write_recording,
};

#[cfg(test)]
mod tests;
