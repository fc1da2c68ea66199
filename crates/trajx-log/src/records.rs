//! The record types logged on our own channels, beyond the trajx-core types themselves.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use trajx_core::{
    DetectionFrame, RadarFrame, SensorId, SensorKind, Timestamp, TrackState, Trajectory,
};

use crate::LogError;

mod direct;

pub(crate) use direct::write_track_states;

/// All live track states after one tracker step: one message on [`crate::topics::TRACKS`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackStates {
    /// Time of the step (the log time of the message).
    pub t: Timestamp,
    /// Every live track, tentative ones included.
    pub tracks: Vec<TrackState>,
}

/// A WGS84 position.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GeoPosition {
    /// Latitude, degrees north.
    pub latitude_deg: f64,
    /// Longitude, degrees east.
    pub longitude_deg: f64,
    /// Height above the WGS84 ellipsoid, metres.
    pub altitude_m: f64,
}

/// A finished trajectory with its optional positions in other frames: one message on
/// [`crate::topics::TRAJECTORIES`].
///
/// The trajectory itself stays in its own frame (Setup, as in the paper). When the site has a
/// map, the caller (which owns the transforms) adds the per-sample positions in the Map frame
/// and in WGS84; both arrays, when present, have one entry per sample of
/// `trajectory.points`, in the same order. Lane information travels in the samples
/// themselves ([`trajx_core::TrajectoryPoint::lane`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryRecord {
    /// The trajectory.
    pub trajectory: Trajectory,
    /// Per-sample position `[x, y]` in the map's inertial frame, metres.
    pub map_positions_m: Option<Vec<[f64; 2]>>,
    /// Per-sample WGS84 position.
    pub wgs84: Option<Vec<GeoPosition>>,
}

impl TrajectoryRecord {
    /// A record with the trajectory alone.
    #[must_use]
    pub fn new(trajectory: Trajectory) -> Self {
        Self {
            trajectory,
            map_positions_m: None,
            wgs84: None,
        }
    }

    /// Checks that the trajectory has samples and the side arrays one entry per sample.
    ///
    /// # Errors
    /// [`LogError::EmptyTrajectory`], or [`LogError::LengthMismatch`] naming the array.
    pub fn check(&self) -> Result<(), LogError> {
        let expected = self.trajectory.points.len();
        let track_id = self.trajectory.track_id.0;
        if expected == 0 {
            return Err(LogError::EmptyTrajectory { track_id });
        }
        if let Some(m) = &self.map_positions_m
            && m.len() != expected
        {
            return Err(LogError::LengthMismatch {
                track_id,
                what: "map_positions_m",
                got: m.len(),
                expected,
            });
        }
        if let Some(g) = &self.wgs84
            && g.len() != expected
        {
            return Err(LogError::LengthMismatch {
                track_id,
                what: "wgs84",
                got: g.len(),
                expected,
            });
        }
        Ok(())
    }
}

/// How a sensor is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HealthStatus {
    /// Delivering at its nominal rate.
    Ok,
    /// Delivering, but late, slow or with errors.
    Degraded,
    /// Nothing received for longer than its timeout.
    Lost,
}

/// The health of one sensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensorHealth {
    /// The sensor.
    pub sensor: SensorId,
    /// Camera or radar.
    pub kind: SensorKind,
    /// Its status.
    pub status: HealthStatus,
    /// Time of its last frame, if any arrived.
    pub last_frame: Option<Timestamp>,
    /// Frame rate over the last reporting period, Hz.
    pub rate_hz: Option<f64>,
    /// Free text (the reason for a degraded status, say).
    pub detail: String,
}

/// The estimated offset of a sensor's clock against the host clock.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClockOffset {
    /// The sensor.
    pub sensor: SensorId,
    /// Sensor time minus host receipt time, seconds (positive: the sensor clock is ahead, or
    /// includes less latency).
    pub offset_secs: f64,
}

/// Diagnostics of the running system: one message on [`crate::topics::DIAGNOSTICS`].
///
/// Its time `t` (the log time) is in the data's time base, like every other channel: the
/// newest sensor time live, the recording's time in replay, simulated time in simulation, so a
/// file's span is its data's; the host's wall clock goes into `wall_time`.
///
/// Counters and gauges are free-form maps so every component can report without a schema
/// change; the keys are dotted names (`tracker.tracks_confirmed`, `log.dropped`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Diagnostics {
    /// Time of the report, in the data's time base (see above).
    pub t: Timestamp,
    /// Monotonic event counts.
    pub counters: BTreeMap<String, u64>,
    /// Instantaneous values (queue depths, rates, latencies); units in the key
    /// (`pipeline.latency_secs`).
    pub gauges: BTreeMap<String, f64>,
    /// Per-sensor health.
    pub sensors: Vec<SensorHealth>,
    /// Per-sensor clock offsets.
    pub clock_offsets: Vec<ClockOffset>,
    /// The host's wall-clock time of the report (UTC), when the reporter has one.
    #[serde(default)]
    pub wall_time: Option<Timestamp>,
}

/// A file attached to every log file (calibration, homography, map, site configuration).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogAttachment {
    /// File name (e.g. `camera0.calib.yaml`).
    pub name: String,
    /// Media type (e.g. `application/yaml`, `application/json`, `application/xml`).
    pub media_type: String,
    /// Time the file was made or loaded.
    pub created: Timestamp,
    /// The bytes.
    pub data: Vec<u8>,
}

/// The site's configuration, written as the MCAP metadata record named [`SITE_METADATA`] to every
/// log file. Metadata values are strings: structured parts (mount poses, homography) are JSON
/// text under their own keys.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct SiteMetadata {
    /// The site's name.
    pub site_name: String,
    /// The software that wrote the log (e.g. `trajx-rs 0.1.0`).
    pub software_version: String,
    /// Everything else, key to value.
    pub entries: BTreeMap<String, String>,
}

/// The name of the MCAP metadata record holding the [`SiteMetadata`].
pub const SITE_METADATA: &str = "site";

impl SiteMetadata {
    /// The metadata record's key-value map (`site_name`, `software_version` and the entries).
    #[must_use]
    pub fn to_map(&self) -> BTreeMap<String, String> {
        let mut m = self.entries.clone();
        m.insert("site_name".into(), self.site_name.clone());
        m.insert("software_version".into(), self.software_version.clone());
        m
    }

    /// The inverse of [`SiteMetadata::to_map`].
    #[must_use]
    pub fn from_map(map: &BTreeMap<String, String>) -> Self {
        let mut entries = map.clone();
        let site_name = entries.remove("site_name").unwrap_or_default();
        let software_version = entries.remove("software_version").unwrap_or_default();
        Self {
            site_name,
            software_version,
            entries,
        }
    }
}

/// A raw measurement record, as read back for replay (the workspace's one type for it).
pub use trajx_core::RawRecord;

fn finite(topic: &'static str, t: Timestamp, field: &'static str, v: f64) -> Result<(), LogError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(LogError::NonFinite {
            topic,
            t_ns: t.as_nanos(),
            field,
            value: v,
        })
    }
}

fn finite_all<const N: usize>(
    topic: &'static str,
    t: Timestamp,
    field: &'static str,
    v: &[f64; N],
) -> Result<(), LogError> {
    v.iter().try_for_each(|x| finite(topic, t, field, *x))
}

/// Checks that every float of a detection frame is finite (JSON has no NaN, and raw records
/// must replay bit for bit).
pub(crate) fn check_detection_frame(f: &DetectionFrame) -> Result<(), LogError> {
    const T: &str = crate::topics::CAMERA_DETECTIONS;
    for d in &f.detections {
        let b = &d.bbox;
        finite_all(
            T,
            f.t,
            "bbox",
            &[b.x_min_px, b.y_min_px, b.x_max_px, b.y_max_px],
        )?;
        finite(T, f.t, "score", d.score)?;
    }
    Ok(())
}

/// Checks that every float of a radar frame is finite.
pub(crate) fn check_radar_frame(f: &RadarFrame) -> Result<(), LogError> {
    const T: &str = crate::topics::RADAR_OBJECTS;
    for o in &f.objects {
        finite_all(T, f.t, "position_m", &o.position_m)?;
        finite_all(T, f.t, "velocity_mps", &o.velocity_mps)?;
        for row in o.position_cov {
            finite_all(T, f.t, "position_cov", &row)?;
        }
        for row in o.velocity_cov {
            finite_all(T, f.t, "velocity_cov", &row)?;
        }
        if let Some(a) = &o.acceleration_mps2 {
            finite_all(T, f.t, "acceleration_mps2", a)?;
        }
        for (field, v) in [
            ("heading_rad", o.heading_rad),
            ("length_m", o.length_m),
            ("width_m", o.width_m),
            ("height_m", o.height_m),
            ("existence_probability", o.existence_probability),
        ] {
            if let Some(v) = v {
                finite(T, f.t, field, v)?;
            }
        }
    }
    Ok(())
}

/// Checks the floats of a diagnostics record.
pub(crate) fn check_diagnostics(d: &Diagnostics) -> Result<(), LogError> {
    const T: &str = crate::topics::DIAGNOSTICS;
    for v in d.gauges.values() {
        finite(T, d.t, "gauges", *v)?;
    }
    for s in &d.sensors {
        if let Some(r) = s.rate_hz {
            finite(T, d.t, "rate_hz", r)?;
        }
    }
    for c in &d.clock_offsets {
        finite(T, d.t, "offset_secs", c.offset_secs)?;
    }
    Ok(())
}
