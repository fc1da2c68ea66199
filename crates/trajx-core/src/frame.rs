use serde::{Deserialize, Serialize};

use crate::{
    BBox, CameraDetection, CameraMeasurement, Cov4, ObjectClass, RadarMeasurement, RadarObject,
    SensorId, Sensors, Timestamp, TrackId,
};

/// Everything the detector found in one camera frame (possibly nothing): the raw camera record
/// that is logged and replayed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DetectionFrame {
    /// Capture time of the frame.
    pub t: Timestamp,
    /// The camera.
    pub sensor: SensorId,
    /// The detections, in detector order.
    pub detections: Vec<CameraDetection>,
}

/// One radar cycle's object list (possibly empty): the raw radar record that is logged and
/// replayed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RadarFrame {
    /// Measurement time of the cycle.
    pub t: Timestamp,
    /// The radar.
    pub sensor: SensorId,
    /// The objects, in the radar's own frame.
    pub objects: Vec<RadarObject>,
}

/// One sensor frame's measurements in the tracker frame: the unit of association (each sensor
/// frame is assigned to the tracks globally, at its own time).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SensorFrame {
    /// A camera frame.
    Camera {
        /// Capture time.
        t: Timestamp,
        /// The camera.
        sensor: SensorId,
        /// Its measurements.
        measurements: Vec<CameraMeasurement>,
    },
    /// A radar cycle.
    Radar {
        /// Measurement time.
        t: Timestamp,
        /// The radar.
        sensor: SensorId,
        /// Its measurements.
        measurements: Vec<RadarMeasurement>,
    },
}

impl SensorFrame {
    /// The frame's own time.
    #[must_use]
    pub fn t(&self) -> Timestamp {
        match self {
            Self::Camera { t, .. } | Self::Radar { t, .. } => *t,
        }
    }

    /// The sensor it came from.
    #[must_use]
    pub fn sensor(&self) -> SensorId {
        match self {
            Self::Camera { sensor, .. } | Self::Radar { sensor, .. } => *sensor,
        }
    }

    /// Number of measurements.
    #[must_use]
    pub fn len(&self) -> usize {
        match self {
            Self::Camera { measurements, .. } => measurements.len(),
            Self::Radar { measurements, .. } => measurements.len(),
        }
    }

    /// True when the frame holds no measurement.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The live state of one track after a tracker step (logged on the track-state channel).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackState {
    /// The track.
    pub track_id: TrackId,
    /// Time of the state.
    pub t: Timestamp,
    /// Position `[x, y]` of the front centre in the tracker frame, metres.
    pub position_m: [f64; 2],
    /// Velocity `[vx, vy]`, m/s.
    pub velocity_mps: [f64; 2],
    /// Covariance of `[x, y, vx, vy]`.
    pub covariance: Cov4,
    /// The last image box, when a camera has seen the track.
    pub bbox: Option<BBox>,
    /// The current best class.
    pub class: ObjectClass,
    /// Confirmed (enough hits) or still tentative.
    pub confirmed: bool,
    /// Which sensors updated it at this step.
    pub sensors: Sensors,
    /// Length estimate so far, metres.
    pub length_m: Option<f64>,
    /// Width estimate so far, metres.
    pub width_m: Option<f64>,
}

/// A raw sensor record as received, logged and replayed: one camera frame's detections or one
/// radar cycle's object list.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum RawRecord {
    /// A camera detection frame.
    Camera(DetectionFrame),
    /// A radar object list.
    Radar(RadarFrame),
}

impl RawRecord {
    /// The measurement time.
    #[must_use]
    pub fn t(&self) -> Timestamp {
        match self {
            Self::Camera(f) => f.t,
            Self::Radar(f) => f.t,
        }
    }

    /// The sensor it came from.
    #[must_use]
    pub fn sensor(&self) -> SensorId {
        match self {
            Self::Camera(f) => f.sensor,
            Self::Radar(f) => f.sensor,
        }
    }
}
