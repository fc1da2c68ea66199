//! The one mapping from the pipeline's output to log records. The live daemon
//! ([`crate::daemon::run`]) and the offline run ([`crate::offline::run_offline`], behind
//! `replay`, `demo --offline` and `sim record --track`) both call [`log_record`], so a replay
//! writes what the live run wrote.

use trajx_core::{RawRecord, Trajectory};
use trajx_log::{GeoPosition, LogRecord, TrackStates, TrajectoryRecord};
use trajx_pipeline::{MapSite, Output};

/// What becomes of one pipeline output.
#[derive(Debug, Clone)]
pub enum Mapped {
    /// Log this record.
    Log(LogRecord),
    /// A raw record the ordering buffer refused as late: it never reached the tracker, so it is
    /// not logged (replay would otherwise see a record the live tracker never did).
    Late(RawRecord),
}

/// The log record of one pipeline output: released raw records on their raw channels (what
/// replay re-reads), track states on `/tracks`, trajectories with their Map (and WGS84, when
/// the map is georeferenced) coordinates.
#[must_use]
pub fn log_record(output: Output, map: Option<&MapSite>) -> Mapped {
    Mapped::Log(match output {
        Output::Consumed(r) => raw_record(r),
        Output::Late(r) => return Mapped::Late(r),
        Output::States { t, states } => LogRecord::Tracks(TrackStates { t, tracks: states }),
        Output::Trajectory(tr) => LogRecord::Trajectory(trajectory_record(tr, map)),
    })
}

/// The log record of a raw record, on `/camera/detections` or `/radar/objects`.
#[must_use]
pub fn raw_record(r: RawRecord) -> LogRecord {
    match r {
        RawRecord::Camera(f) => LogRecord::Detections(f),
        RawRecord::Radar(f) => LogRecord::Radar(f),
    }
}

/// The logged form of a trajectory: with Map coordinates, and WGS84 ones when the map is
/// georeferenced.
#[must_use]
pub fn trajectory_record(tr: Trajectory, map: Option<&MapSite>) -> TrajectoryRecord {
    let mut rec = TrajectoryRecord::new(tr);
    if let Some(m) = map {
        let pts: Vec<[f64; 2]> = rec
            .trajectory
            .points
            .iter()
            .map(|p| m.map_from_setup.transform_point(p.position_m))
            .collect();
        if let Ok(geo) = m.map.geo_reference() {
            let wgs: Option<Vec<GeoPosition>> = pts
                .iter()
                .map(|p| {
                    geo.wgs84_from_map(*p).ok().map(|w| GeoPosition {
                        latitude_deg: w.lat_deg,
                        longitude_deg: w.lon_deg,
                        altitude_m: w.height_m,
                    })
                })
                .collect();
            rec.wgs84 = wgs;
        }
        rec.map_positions_m = Some(pts);
    }
    rec
}
