//! A track's filter history as the tracker hands it over: the types a finished track is made
//! of ([`FinishedTrack`], its [`FilterStep`]s and their [`Observation`]s), and the class vote.
//! They live apart from the tracker ([`crate::fusion`]) so that the smoother and finalisation,
//! which read them, do not depend on the tracker, and the tracker (which uses finalisation's
//! range weight) does not depend back on them.

use trajx_core::{
    CameraMeasurement, ObjectClass, RadarMeasurement, SampleKind, SensorId, Sensors, Timestamp,
    TrackId,
};

use crate::kalman::{CvModel, Gaussian};

/// What a measured step was updated with.
#[derive(Debug, Clone, PartialEq)]
pub enum Observation {
    /// A camera measurement.
    Camera {
        /// Its index in its frame.
        index: usize,
        /// The measurement.
        measurement: CameraMeasurement,
    },
    /// A radar measurement.
    Radar {
        /// Its index in its frame.
        index: usize,
        /// The measurement.
        measurement: RadarMeasurement,
    },
}

/// One step of a track's forward filter: what the RTS smoother needs, and what finalisation
/// aggregates.
///
/// The prediction to a step is not stored: it is the previous step's `filtered` estimate
/// predicted with the track's [`CvModel`] over `dt_secs` ([`Gaussian::predict`]), and the
/// smoother recomputes it that way (bitwise the forward filter's, when the filter predicted
/// with the same call).
#[derive(Debug, Clone, PartialEq)]
pub struct FilterStep {
    /// Time of the step.
    pub t: Timestamp,
    /// The interval the forward filter predicted over from the previous step to this one, in
    /// seconds (0 for the first step). [`crate::fusion::FusionTracker`] uses the timestamps'
    /// difference, `t.secs_since(previous.t)`.
    pub dt_secs: f64,
    /// The sensor whose frame made this step.
    pub sensor: SensorId,
    /// The estimate after the update (the prediction itself for predicted steps; for the
    /// first step, the prior built from its measurement).
    pub filtered: Gaussian,
    /// Measured or predicted.
    pub kind: SampleKind,
    /// Which sensors contributed.
    pub sensors: Sensors,
    /// The measurement applied, for measured steps.
    pub observation: Option<Observation>,
}

/// A finished track: its whole filter history, ready for [`crate::smooth()`] and
/// [`crate::finalise()`].
#[derive(Debug, Clone, PartialEq)]
pub struct FinishedTrack {
    /// The track.
    pub track_id: TrackId,
    /// The motion model its filter used.
    pub model: CvModel,
    /// Filter steps in time order, ending with a measured step.
    pub steps: Vec<FilterStep>,
    /// Best measurement score.
    pub max_score: f64,
    /// Number of measured steps.
    pub hits: usize,
}

/// The class with the most votes (first in [`ObjectClass::ALL`] order on ties; `Unknown` when
/// nothing voted). Votes for `Unknown` only count when no other class has any.
pub(crate) fn best_class(votes: &[f64; 5]) -> ObjectClass {
    let mut best = ObjectClass::Unknown;
    let mut best_v = 0.0;
    for c in ObjectClass::ALL {
        if c != ObjectClass::Unknown && votes[c.index()] > best_v {
            best_v = votes[c.index()];
            best = c;
        }
    }
    best
}
