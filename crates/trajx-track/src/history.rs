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

/// Which measurement a measured step was updated with: its index in its frame, and where
/// the [`FinishedTrack`] keeps it ([`FinishedTrack::observation`] looks it up).
///
/// The measurements live apart from the steps ([`FinishedTrack::camera_measurements`],
/// [`FinishedTrack::radar_measurements`]): a radar measurement is several hundred bytes, and
/// with them inline a step was 504 bytes, most of it unused by the smoother, which reads every
/// step's estimate; the tracker's live history is these same vectors, so finishing a track
/// moves them instead of copying every step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Observation {
    /// A camera measurement.
    Camera {
        /// Its index in its frame.
        index: usize,
        /// Its index in [`FinishedTrack::camera_measurements`].
        slot: usize,
    },
    /// A radar measurement.
    Radar {
        /// Its index in its frame.
        index: usize,
        /// Its index in [`FinishedTrack::radar_measurements`].
        slot: usize,
    },
}

/// A step's measurement, looked up in its track ([`FinishedTrack::observation`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Observed<'a> {
    /// A camera measurement.
    Camera {
        /// Its index in its frame.
        index: usize,
        /// The measurement.
        measurement: &'a CameraMeasurement,
    },
    /// A radar measurement.
    Radar {
        /// Its index in its frame.
        index: usize,
        /// The measurement.
        measurement: &'a RadarMeasurement,
    },
}

/// One step of a track's forward filter: what the RTS smoother needs, and what finalisation
/// aggregates.
///
/// The prediction to a step is not stored: it is the previous step's `filtered` estimate
/// predicted with the track's [`CvModel`] over `dt_secs` ([`Gaussian::predict`]), and the
/// smoother recomputes it that way (bitwise the forward filter's, when the filter predicted
/// with the same call).
#[derive(Debug, Clone, Copy, PartialEq)]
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
    /// The measurement applied, for measured steps (kept in the track, see [`Observation`]).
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
    /// The camera measurements the steps name ([`Observation::Camera`]'s `slot`), in step
    /// order.
    pub camera_measurements: Vec<CameraMeasurement>,
    /// The radar measurements the steps name ([`Observation::Radar`]'s `slot`), in step
    /// order.
    pub radar_measurements: Vec<RadarMeasurement>,
    /// Best measurement score.
    pub max_score: f64,
    /// Number of measured steps.
    pub hits: usize,
}

impl FinishedTrack {
    /// A track of filter steps that name no measurement (a filter run outside the tracker,
    /// for smoothing alone): `hits` counts its measured steps, `max_score` is 1.
    #[must_use]
    pub fn from_steps(track_id: TrackId, model: CvModel, steps: Vec<FilterStep>) -> Self {
        let hits = steps
            .iter()
            .filter(|s| s.kind == SampleKind::Measured)
            .count();
        Self {
            track_id,
            model,
            steps,
            camera_measurements: Vec::new(),
            radar_measurements: Vec::new(),
            max_score: 1.0,
            hits,
        }
    }

    /// The measurement `step` was updated with (`None` for a predicted step, or when its slot
    /// is not in this track's measurements).
    #[must_use]
    pub fn observation(&self, step: &FilterStep) -> Option<Observed<'_>> {
        match step.observation? {
            Observation::Camera { index, slot } => Some(Observed::Camera {
                index,
                measurement: self.camera_measurements.get(slot)?,
            }),
            Observation::Radar { index, slot } => Some(Observed::Radar {
                index,
                measurement: self.radar_measurements.get(slot)?,
            }),
        }
    }
}

/// A track's filter history while it lives: the [`FinishedTrack`]'s vectors, grown step by
/// step, so that finishing the track is a move.
#[derive(Debug, Clone, Default)]
pub(crate) struct History {
    pub steps: Vec<FilterStep>,
    pub camera: Vec<CameraMeasurement>,
    pub radar: Vec<RadarMeasurement>,
    /// The time of the last step, kept apart so that a push does not read the previous step
    /// back from memory.
    last_t: Option<Timestamp>,
}

/// What the tracker updates a step with, before it is stored in a [`History`] (borrowed: the
/// history copies the measurement once, into its own vector; by value, the enum, as large as
/// a radar measurement, was copied on every move).
#[derive(Debug, Clone, Copy)]
pub(crate) enum NewObservation<'a> {
    /// A camera measurement and its index in its frame.
    Camera {
        index: usize,
        measurement: &'a CameraMeasurement,
    },
    /// A radar measurement and its index in its frame.
    Radar {
        index: usize,
        measurement: &'a RadarMeasurement,
    },
}

/// The capacity a history's vectors grow to when they outgrow their first reservation: a
/// track that outlived that (about half a second) is most likely a vehicle that stays for
/// seconds (256 steps: 8.5 s of a 30 Hz camera), so its first steps are copied once instead of
/// through three doublings; past it, [`SECOND_STEPS`].
const GROWN_STEPS: usize = 256;

/// The length from which a history vector that is full grows to [`GROWN_STEPS`] (below it,
/// as a new track's reservation or doubling from empty).
const FIRST_STEPS: usize = 32;

/// The largest buffer a history vector grows to in one step past [`GROWN_STEPS`], bytes:
/// glibc's default `M_MMAP_THRESHOLD` (128 KiB) less room for its chunk header. Up to it
/// glibc serves a buffer from its heap, where the memory of finished tracks is reused; past
/// it each buffer is a mapping of its own, mapped and faulted in anew for every track
/// (growing straight to 1024 steps, 213 KB of steps, was 8 % slower on the report stream).
const HEAP_BUFFER_MAX_BYTES: usize = 128 * 1024 - 64;

/// The capacity a history's vectors grow to once they outgrow [`GROWN_STEPS`]: the filter
/// steps that fit in [`HEAP_BUFFER_MAX_BYTES`] (629 of 208 bytes, 21 s of a 30 Hz camera: a vehicle's
/// passage is copied at most twice), for each vector no more elements than fit there.
const SECOND_STEPS: usize = HEAP_BUFFER_MAX_BYTES / size_of::<FilterStep>();

/// Makes room for one more element of a history vector: from [`FIRST_STEPS`] to
/// [`GROWN_STEPS`], then once to [`SECOND_STEPS`], then doubling as usual.
#[inline]
fn reserve_one<T>(v: &mut Vec<T>) {
    let len = v.len();
    if len != v.capacity() {
        return;
    }
    if (FIRST_STEPS..GROWN_STEPS).contains(&len) {
        v.reserve_exact(GROWN_STEPS - len);
    } else if len == GROWN_STEPS {
        let most = SECOND_STEPS.min(HEAP_BUFFER_MAX_BYTES / size_of::<T>().max(1));
        if most > len {
            v.reserve_exact(most - len);
        }
    }
}

impl History {
    /// An empty history with room for `steps` steps.
    pub fn with_capacity(steps: usize) -> Self {
        Self {
            steps: Vec::with_capacity(steps),
            camera: Vec::with_capacity(steps),
            radar: Vec::new(),
            last_t: None,
        }
    }

    /// The steps there is room for without growing (the smallest of the vectors that a new
    /// track reserves).
    pub fn capacity(&self) -> usize {
        self.steps.capacity().min(self.camera.capacity())
    }

    /// Empties the history, keeping its memory.
    pub fn clear(&mut self) {
        self.steps.clear();
        self.camera.clear();
        self.radar.clear();
        self.last_t = None;
    }

    /// Appends a step at `t` (its `dt_secs` from the previous step's time, as the smoother
    /// expects), its measurement stored apart.
    pub fn push(
        &mut self,
        t: Timestamp,
        sensor: SensorId,
        kind: SampleKind,
        sensors: Sensors,
        filtered: Gaussian,
        obs: Option<NewObservation<'_>>,
    ) {
        let dt_secs = self.last_t.map_or(0.0, |prev| t.secs_since(prev));
        self.last_t = Some(t);
        let observation = obs.map(|o| match o {
            NewObservation::Camera { index, measurement } => {
                reserve_one(&mut self.camera);
                self.camera.push(*measurement);
                Observation::Camera {
                    index,
                    slot: self.camera.len() - 1,
                }
            }
            NewObservation::Radar { index, measurement } => {
                reserve_one(&mut self.radar);
                self.radar.push(measurement.clone());
                Observation::Radar {
                    index,
                    slot: self.radar.len() - 1,
                }
            }
        });
        reserve_one(&mut self.steps);
        self.steps.push(FilterStep {
            t,
            dt_secs,
            sensor,
            filtered,
            kind,
            sensors,
            observation,
        });
    }

    /// The finished track: the trailing predicted steps dropped (they name no measurement),
    /// the vectors moved.
    pub fn finish(
        mut self,
        track_id: TrackId,
        model: CvModel,
        max_score: f64,
        hits: usize,
    ) -> FinishedTrack {
        while self
            .steps
            .last()
            .is_some_and(|s| s.kind != SampleKind::Measured)
        {
            self.steps.pop();
        }
        FinishedTrack {
            track_id,
            model,
            steps: self.steps,
            camera_measurements: self.camera,
            radar_measurements: self.radar,
            max_score,
            hits,
        }
    }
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
