//! The fused camera + radar tracker of the paper (III-C), in the Setup frame.
//!
//! Each [`SensorFrame`] is associated globally at its own time: every live track is predicted
//! to the frame time with the constant-velocity model, admissible (track, measurement) pairs are
//! found by gates, and the assignment with the most pairs and the lowest total cost is solved
//! with the Hungarian method (separately per connected group of gated pairs, which gives the
//! same optimum and keeps the cost near linear in the number of vehicles).
//!
//! * **Camera**: a pair is admissible when the squared Mahalanobis distance of the position
//!   innovation is within [`FusionConfig::camera_gate_chi2`] and, if the track holds a box from
//!   the same camera no older than [`FusionConfig::box_max_age_secs`], the IoU with that box is
//!   at least [`FusionConfig::sigma_iou`]. An older box says little about where the vehicle is in
//!   the image now (after missed detections), so then the Kalman gate alone decides, and a
//!   track that has only been seen by radar so far is matched by the gate alone. Against a
//!   track a radar (or another camera) has updated, the gate's innovation covariance also
//!   holds the registration error between the sensors ([`FusionConfig::cross_sensor_std_m`]):
//!   the measurement covariances say how well each sensor repeats itself, not how well two
//!   sensors agree, and without it the first camera detection of a vehicle the radar already
//!   tracks failed the gate and started a duplicate track. Cost:
//!   `(1 - iou_weight) * d^2 / gate + iou_weight * (1 - IoU)` (IoU 0 without a box).
//!   Camera measurements below [`FusionConfig::sigma_l`] are ignored, as in the baseline.
//! * **Radar**: the squared Mahalanobis distance of the position + velocity innovation
//!   (4 degrees of freedom) within [`FusionConfig::radar_gate_chi2`]; cost `d^2`. Measurements
//!   left over then get a second stage against the confirmed tracks no radar measurement of
//!   the cycle updated, by position alone ([`FusionConfig::radar_position_gate_chi2`]), so
//!   that a fused track whose velocity the camera pulled off is corrected, not duplicated.
//! * **Confirmed tracks first.** Each frame's assignment is solved over the confirmed tracks
//!   first (for the radar both stages above), and only the measurements none of them took
//!   are assigned among the tentative tracks. The cost is a squared Mahalanobis distance,
//!   which is smallest for the most uncertain track: a tentative track started by a camera
//!   false positive beside a fused vehicle (its velocity unknown, 0 ± 20 m/s) gates that
//!   vehicle's radar measurement loosely, and when all tracks were solved at once it took the
//!   measurement whenever the fused track's own distance was larger (after a radar gap in
//!   which the camera's position-only updates left its velocity behind), before the
//!   position-only stage could give it back; confirmed by the radar's next cycles, it was
//!   reported as a second, shorter trajectory of the same vehicle beside the full one (11 of
//!   the 13 vehicles of the soak's first simulated hour that did not come out exactly once,
//!   issue 22). The paper (III-C) starts a track only for a detection that no existing track
//!   can take; a track is established here once confirmed, so an established track keeps
//!   what it can gate and a tentative one takes only the rest. For the radar, a track is
//!   established by the radar's own cycles: its measurements go first to the confirmed tracks
//!   the radar currently feeds (a radar update within [`FusionConfig::keep_alive_secs`]; both
//!   stages), then to the other confirmed tracks ([`FusionConfig::radar_fed_first`]). The
//!   radar reports the object list of its own filtering and clustering (paper III-C), so the vehicle behind a
//!   radar measurement is the one whose track that radar has been feeding, when its gate
//!   holds the measurement. Otherwise a confirmed track fed by the camera alone took the
//!   radar of a vehicle whose own radar-fed track was beside it: in the soak (chunk 22, a
//!   truck at 79,975 s of the day) a radar split object's track took the camera's first
//!   detections of the truck (see "Track-to-track merge" below), the camera's position-only
//!   updates dragged it from the truck's rear to its front and its velocity 8.7 m/s off
//!   (which kept the merge's speed gate shut for 1.2 s), and about 22 frames into the merge's 25,
//!   with its velocity back, its diffuse estimate (0.7 m, 1.3 m/s) had the smaller squared
//!   distance to the truck's radar measurement than the truck's radar track (0.05 m, whose
//!   lateral estimate lagged a 0.35 m step of the radar's error): it took the radar, became
//!   fused and so left the merge, and the truck's radar track, starved, was reported as a
//!   second trajectory beside the full one (cover 0.30).
//! * **Track-to-track merge.** The paper (III-C) gives each object one track and assigns all
//!   detections of an object to it; its birth rule (a track for a detection no existing track
//!   can take) cannot undo a track born from a radar *split object* (the radar reports a
//!   second object a few metres ahead of a truck for a moment): when the camera first sees
//!   the truck at long range, its range error (about 4 m at 160 m) puts its detections nearer
//!   the split-born track than the truck's radar track, they join it and stay there, and the
//!   truck ends as two confirmed tracks, one fed by the camera, one by the radar (about one
//!   vehicle per simulated hour of the soak, issue 22). So a confirmed track that only the
//!   camera currently updates (no radar update within [`FusionConfig::keep_alive_secs`]) and a
//!   confirmed track that only the radar currently updates, whose positions predicted to the
//!   frame time stay within [`FusionConfig::merge_along_m`] along and
//!   [`FusionConfig::merge_across_m`] across the radar track's direction of travel, with
//!   velocities within [`FusionConfig::merge_speed_mps`], for [`FusionConfig::merge_frames`]
//!   consecutive frames, are one vehicle: the younger track is dropped (not reported, counted
//!   in [`TrackerStats::tracks_merged`]) and the older one continues; the camera's next
//!   detections then gate against it. Measurements the dropped track took are not moved over
//!   (the older track's filter history is already past them). This is the general form of the
//!   fix (any two single-sensor tracks of one vehicle, however born), rather than a rule on
//!   which radar-born track a camera detection may join. Two distinct vehicles are both seen
//!   by both sensors, and within 6 m along one lane for half a second only in a queue, where
//!   they also keep their own camera and radar measurements.
//! * Measurements nobody took start tentative tracks, except camera detections that overlap a
//!   matched detection of the same frame by [`FusionConfig::duplicate_iou`] (double detections); a track is confirmed after
//!   [`FusionConfig::confirm_hits`] updates; it finishes when no measurement updated it for more
//!   than [`FusionConfig::keep_alive_secs`] (checked at each frame's time; a tentative track
//!   of a single camera detection, which has no velocity estimate, already when its box is
//!   older than [`FusionConfig::box_max_age_secs`]: only the IoU with a fresh box continues
//!   it, as in the IoU tracker), and it is reported
//!   as finished only if it was confirmed, its best score reached `sigma_h` (a radar
//!   measurement scores its existence probability, 1 when not reported) and it has at least
//!   `t_min` updates; otherwise it is counted in [`TrackerStats::tracks_discarded`].
//!
//! **Time policy.** Frames are expected in time order (the daemon orders them upstream). A frame
//! older than the newest one by more than [`FusionConfig::time_tolerance_secs`] is an error
//! ([`TrackError::TimeWentBackwards`]) and changes nothing. A frame within the tolerance is
//! associated only with tracks whose state is not newer than it; its measurements that find no
//! such track are rejected ([`TrackError::StaleMeasurement`], counted) instead of starting
//! duplicate tracks. Nothing is ever applied out of order.
//!
//! **Bad input.** Measurements with NaN / infinite values, invalid covariances, or values beyond
//! [`MAX_ABS_VALUE`] / [`MAX_VARIANCE`] (which would overflow the filter) are skipped,
//! reported in [`StepOutput::skipped`] and counted; an empty frame is valid (it only advances
//! time). A measurement covariance gets `min_measurement_std_m^2` (and
//! `min_velocity_std_mps^2`) added to its diagonal so that an exactly-zero covariance cannot
//! make the filter singular.
//!
//! **Predicted samples.** When a track misses a frame of the sensor that updated it last, the
//! prediction to that frame is recorded as a [`SampleKind::Predicted`] step (keep-alive gaps);
//! trailing predicted steps are dropped when the track finishes.

use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};
use trajx_core::{
    BBox, CameraMeasurement, ObjectClass, RadarMeasurement, SampleKind, SensorFrame, SensorId,
    Sensors, Timestamp, TrackId, TrackState,
};

use crate::assign;
use crate::history::best_class;
pub use crate::history::{FilterStep, FinishedTrack, Observation};
use crate::history::{History, NewObservation};
use crate::kalman::{CvModel, Gaussian, StateMat, StateVec, cov4_from};
use crate::{TrackError, finalise::RangeWeight};

mod config;
mod grid;
mod validate;

pub use config::{FusionConfig, SensorMode};
use grid::{GateBox, GateGrid};
pub use validate::{MAX_ABS_VALUE, MAX_VARIANCE};
use validate::{validate_camera, validate_radar};

/// A measurement that was not applied, with the reason.
#[derive(Debug, Clone, PartialEq)]
pub struct SkippedMeasurement {
    /// Its index in the frame.
    pub index: usize,
    /// Why.
    pub error: TrackError,
}

/// What one [`FusionTracker::process`] call changed.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StepOutput {
    /// The frame time.
    pub t: Timestamp,
    /// States of the tracks updated or created at this frame, in track-id order.
    pub updated: Vec<TrackState>,
    /// Tracks that finished at this frame's time (keep-alive expired), passing the report rules.
    pub finished: Vec<FinishedTrack>,
    /// Measurements of this frame that were not applied.
    pub skipped: Vec<SkippedMeasurement>,
    /// Which track each applied measurement updated or started, in measurement order.
    pub associations: Vec<Association>,
}

/// The camera gate's verdict on one (track, camera measurement) pair
/// ([`FusionTracker::explain_camera`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CameraGate {
    /// The pair may be assigned.
    Admissible {
        /// Squared Mahalanobis distance of the position innovation.
        d2: f64,
        /// IoU with the track's last box of this camera, if it has one (fresh or not).
        iou: Option<f64>,
        /// The assignment cost.
        cost: f64,
    },
    /// The track's fresh box overlaps the detection by less than `sigma_iou`.
    IouTooLow {
        /// The IoU.
        iou: f64,
    },
    /// The squared Mahalanobis distance exceeds `camera_gate_chi2`.
    OutsideGate {
        /// The distance (infinite when a per-axis pre-test refused the pair).
        d2: f64,
    },
    /// The innovation covariance is not positive definite.
    Singular,
}

/// One live track's gate verdict for a camera measurement ([`FusionTracker::explain_camera`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GateReport {
    /// The track.
    pub track_id: TrackId,
    /// Whether it is confirmed.
    pub confirmed: bool,
    /// Its measured updates so far.
    pub hits: usize,
    /// Time since a measurement last updated it, seconds.
    pub since_update_secs: f64,
    /// Its predicted position at the measurement's time, Setup, metres.
    pub predicted_m: [f64; 2],
    /// The verdict.
    pub gate: CameraGate,
}

/// Which track a measurement of a frame went to ([`StepOutput::associations`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Association {
    /// Index of the measurement in its frame.
    pub index: usize,
    /// The track it updated or started.
    pub track_id: TrackId,
    /// True when it started the track.
    pub started: bool,
}

/// Running counters of the tracker.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct TrackerStats {
    /// Frames processed (including those the mode filters out).
    pub frames: u64,
    /// Frames of a sensor the mode does not use.
    pub frames_filtered: u64,
    /// Frames older than the newest frame (within tolerance).
    pub late_frames: u64,
    /// Frames rejected as too old.
    pub rejected_frames: u64,
    /// Measurements applied to tracks.
    pub measurements_applied: u64,
    /// Camera measurements below `sigma_l`.
    pub below_sigma_l: u64,
    /// Measurements skipped as invalid (NaN, infinite, bad covariance).
    pub invalid_measurements: u64,
    /// Measurements of late frames rejected.
    pub stale_measurements: u64,
    /// Unmatched camera detections dropped as double detections of a matched object.
    pub duplicate_detections: u64,
    /// Radar measurements matched by the second, position-only stage
    /// ([`FusionConfig::radar_position_gate_chi2`]).
    #[serde(default)]
    pub radar_position_matches: u64,
    /// Updates that failed numerically (skipped).
    pub numerical_failures: u64,
    /// Tracks started.
    pub tracks_created: u64,
    /// Tracks finished and reported.
    pub tracks_finished: u64,
    /// Tracks finished but not reported (tentative, below `sigma_h` or `t_min`).
    pub tracks_discarded: u64,
    /// Tracks dropped by the track-to-track merge ([`FusionConfig::merge_frames`]).
    pub tracks_merged: u64,
}

#[derive(Debug, Clone, Copy, Default)]
struct WeightedMean {
    sum_w: f64,
    sum_wx: f64,
}

impl WeightedMean {
    fn add(&mut self, x: f64, w: f64) {
        if x.is_finite() && x > 0.0 && w > 0.0 {
            self.sum_w += w;
            self.sum_wx += w * x;
        }
    }
    fn get(&self) -> Option<f64> {
        (self.sum_w > 0.0).then(|| self.sum_wx / self.sum_w)
    }
}

#[derive(Debug, Clone)]
struct Track {
    id: TrackId,
    est: Gaussian,
    /// Time of `est`.
    t: Timestamp,
    last_update_t: Timestamp,
    last_sensor: SensorId,
    hits: usize,
    /// Updates by a radar (of `hits`).
    radar_hits: usize,
    /// Time of the last camera and of the last radar update.
    last_camera_t: Option<Timestamp>,
    last_radar_t: Option<Timestamp>,
    confirmed: bool,
    last_box: Option<(SensorId, BBox, Timestamp)>,
    max_score: f64,
    camera_votes: [f64; 5],
    radar_votes: [f64; 5],
    camera_width: WeightedMean,
    radar_width: WeightedMean,
    radar_length: WeightedMean,
    /// The filter history: the [`FinishedTrack`]'s steps and measurements, moved into it when
    /// the track finishes.
    history: History,
}

impl Track {
    /// A tentative track of one camera detection and nothing else: it has no velocity
    /// estimate (its prediction spreads with `initial_speed_std_mps`, metres within a few
    /// frames), so, as in the IoU tracker the paper builds on, only a detection overlapping
    /// its box while that box is fresh ([`FusionConfig::box_max_age_secs`]) continues it.
    fn single_camera_detection(&self) -> bool {
        self.hits == 1 && self.radar_hits == 0 && !self.confirmed && self.last_box.is_some()
    }

    /// Whether the track finishes at `t`: no measurement updated it for more than
    /// `keep_alive_secs`, or it is a [`Self::single_camera_detection`] whose box is no longer
    /// fresh (nothing can continue it; without this, the tracks of false detections, with
    /// gates tens of metres wide by the end of the keep-alive, met every measurement of the
    /// scene).
    fn expired(&self, t: Timestamp, cfg: &FusionConfig) -> bool {
        let since = t.secs_since(self.last_update_t);
        since > cfg.keep_alive_secs
            || (since > cfg.box_max_age_secs && self.single_camera_detection())
    }

    fn class(&self) -> ObjectClass {
        let votes = if self.camera_votes.iter().any(|&v| v > 0.0) {
            &self.camera_votes
        } else {
            &self.radar_votes
        };
        best_class(votes)
    }

    #[inline]
    fn state(&self, sensors: Sensors) -> TrackState {
        TrackState {
            track_id: self.id,
            t: self.t,
            position_m: [self.est.x[0], self.est.x[1]],
            velocity_mps: [self.est.x[2], self.est.x[3]],
            covariance: cov4_from(&self.est.p),
            bbox: self.last_box.map(|(_, b, _)| b),
            class: self.class(),
            confirmed: self.confirmed,
            sensors,
            length_m: self.radar_length.get(),
            width_m: self.camera_width.get().or_else(|| self.radar_width.get()),
        }
    }

    fn into_finished(self, model: CvModel) -> FinishedTrack {
        self.history
            .finish(self.id, model, self.max_score, self.hits)
    }
}

/// A live candidate: a track predicted to the frame time.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    track: usize,
    pred: Gaussian,
}

/// What the gates' cheap per-axis test reads of a candidate, packed in candidate order (the
/// test runs over many pairs; reading it from the candidates and their tracks missed the
/// cache).
#[derive(Debug, Clone, Copy)]
struct GateKey {
    x_m: f64,
    y_m: f64,
    pxx_m2: f64,
    pyy_m2: f64,
    /// A radar has updated the track.
    radar: bool,
    /// The camera of the track's last box, if any.
    box_sensor: Option<SensorId>,
}

impl GateKey {
    /// The per-axis test of the gates: false when the pair is refused (a necessary condition
    /// of `d^2 <= gate` for the position innovation, `d^2 >= dx^2 / S_xx`).
    #[inline]
    fn passes(&self, z: &Vector2<f64>, r: &Matrix2<f64>, gate: f64) -> bool {
        let dx = z[0] - self.x_m;
        let dy = z[1] - self.y_m;
        // both axes without a branch between them (`|`, not `||`): which one refuses a pair
        // is unpredictable
        !((dx * dx > gate * (self.pxx_m2 + r[(0, 0)]))
            | (dy * dy > gate * (self.pyy_m2 + r[(1, 1)])))
    }
}

/// The fused camera + radar tracker. See the module docs for the rules.
#[derive(Debug, Clone)]
pub struct FusionTracker {
    cfg: FusionConfig,
    tracks: Vec<Track>,
    next_id: u64,
    latest: Option<Timestamp>,
    stats: TrackerStats,
    /// (older id, younger id, consecutive frames) of the track pairs within the merge gate.
    merge_streaks: Vec<(TrackId, TrackId, usize)>,
    /// Scratch of the merge: the next frame's streaks, the confirmed camera-only and
    /// radar-only tracks (indices), the tracks dropped.
    merge_next: Vec<(TrackId, TrackId, usize)>,
    merge_cams: Vec<usize>,
    merge_rads: Vec<usize>,
    merge_dropped: Vec<TrackId>,
    // scratch buffers, reused across frames
    cands: Vec<Candidate>,
    /// The candidates' gate keys, in candidate order.
    keys: Vec<GateKey>,
    /// The candidates' gate boxes for the current stage, and their index.
    boxes: Vec<GateBox>,
    grid: GateGrid,
    edges: Vec<(usize, usize, f64)>,
    /// Every edge of the frame while [`Self::assign_by_tier`] solves a tier in `edges`, the
    /// candidates' tiers, and a tier's (or the second stage's) assignment.
    all_edges: Vec<(usize, usize, f64)>,
    tiers: Vec<u8>,
    part: Vec<Option<usize>>,
    /// Candidates the radar's first stage matched (second stage).
    cand_taken: Vec<bool>,
    /// (track index, sensor) of the tracks a frame updated or started, and the same per
    /// track index.
    touched: Vec<(usize, Sensors)>,
    touched_mark: Vec<Option<Sensors>>,
    /// Edges per measurement and per candidate (measurements first).
    degree: Vec<u32>,
    /// The assignment's result, and per frame: valid measurements, matched candidates,
    /// measurements that updated or started a track.
    assigned: Vec<Option<usize>>,
    valid: Vec<usize>,
    matched: Vec<bool>,
    taken: Vec<bool>,
    parent: Vec<usize>,
    /// (component root, edge), and a component's rows, columns and dense costs.
    by_root: Vec<(usize, usize)>,
    rows: Vec<usize>,
    cols: Vec<usize>,
    cost: Vec<Option<f64>>,
    /// The emptied histories of discarded tracks (at most [`POOLED_HISTORIES`], each of
    /// [`STEPS_RESERVED`] steps): new tracks take theirs from here. They are the tracker's
    /// own memory (a discarded track is never handed out), so a false detection's track,
    /// which lives a few frames, costs no allocation and writes into memory still in cache.
    pool: Vec<History>,
}

fn floored_cov2(c: &[[f64; 2]; 2], floor_std: f64) -> Matrix2<f64> {
    let f2 = floor_std * floor_std;
    Matrix2::new(c[0][0] + f2, c[0][1], c[1][0], c[1][1] + f2)
}

fn find(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

/// Assignment tiers ([`FusionTracker::assign_by_tier`]); the last holds the tentative tracks.
const TIERS: u8 = 3;
const TENTATIVE: u8 = TIERS - 1;

/// Emptied histories [`FusionTracker`] keeps for new tracks (about the tentative tracks of
/// false detections alive at once, a few per frame, times their lives of a few frames).
const POOLED_HISTORIES: usize = 64;

/// Filter steps a new track reserves room for (about half a second of a camera and a radar):
/// most tracks of false detections end before they outgrow it, real ones double it a few times.
const STEPS_RESERVED: usize = 32;

/// True when unmatched camera measurement `valid[vi]` overlaps, with IoU `>= duplicate_iou`, a
/// measurement of the same frame that updated a track or already started one (a double
/// detection of one object, e.g. "car" and "truck" boxes on the same vehicle; the first in
/// detection order wins).
fn is_duplicate(
    meas: &[CameraMeasurement],
    valid: &[usize],
    taken: &[bool],
    vi: usize,
    duplicate_iou: f64,
) -> bool {
    let b = &meas[valid[vi]].detection.bbox;
    valid
        .iter()
        .zip(taken)
        .enumerate()
        .any(|(vj, (&j, &tk))| tk && vj != vi && meas[j].detection.bbox.iou(b) >= duplicate_iou)
}

/// `*dst = *src` in two parts: the estimate (160 bytes) copied whole is a call into `memcpy`
/// (the compiler inlines copies up to 128 bytes on the baseline target), made for every
/// update.
#[inline]
fn set_estimate(dst: &mut Gaussian, src: &Gaussian) {
    dst.p.copy_from(&src.p);
    dst.x.copy_from(&src.x);
}

fn range_of(p: [f64; 2]) -> f64 {
    // not `hypot`: its overflow care is not needed for validated positions and it was 4 % of
    // a camera frame
    (p[0] * p[0] + p[1] * p[1]).sqrt()
}

impl FusionTracker {
    /// A tracker with the given parameters.
    ///
    /// # Errors
    /// [`TrackError::InvalidConfig`] from [`FusionConfig::validate`].
    pub fn new(cfg: FusionConfig) -> Result<Self, TrackError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            tracks: Vec::new(),
            next_id: 1,
            latest: None,
            stats: TrackerStats::default(),
            merge_streaks: Vec::new(),
            merge_next: Vec::new(),
            merge_cams: Vec::new(),
            merge_rads: Vec::new(),
            merge_dropped: Vec::new(),
            cands: Vec::new(),
            keys: Vec::new(),
            boxes: Vec::new(),
            grid: GateGrid::default(),
            edges: Vec::new(),
            all_edges: Vec::new(),
            tiers: Vec::new(),
            part: Vec::new(),
            cand_taken: Vec::new(),
            touched: Vec::new(),
            touched_mark: Vec::new(),
            degree: Vec::new(),
            assigned: Vec::new(),
            valid: Vec::new(),
            matched: Vec::new(),
            taken: Vec::new(),
            parent: Vec::new(),
            by_root: Vec::new(),
            rows: Vec::new(),
            cols: Vec::new(),
            cost: Vec::new(),
            pool: Vec::new(),
        })
    }

    /// The parameters.
    #[must_use]
    pub fn config(&self) -> &FusionConfig {
        &self.cfg
    }

    /// The running counters.
    #[must_use]
    pub fn stats(&self) -> &TrackerStats {
        &self.stats
    }

    /// Number of live tracks (tentative and confirmed).
    #[must_use]
    pub fn live_count(&self) -> usize {
        self.tracks.len()
    }

    /// The current state of every live track, in id order (each at the time of its last step).
    #[must_use]
    pub fn live_states(&self) -> Vec<TrackState> {
        self.tracks.iter().map(|t| t.state(Sensors::NONE)).collect()
    }

    /// Processes one sensor frame at its own time. See the module docs for the rules.
    ///
    /// # Errors
    /// [`TrackError::TimeWentBackwards`] for a frame older than the newest by more than the
    /// tolerance (the tracker is unchanged). Bad measurements are not errors: they are listed
    /// in [`StepOutput::skipped`].
    pub fn process(&mut self, frame: &SensorFrame) -> Result<StepOutput, TrackError> {
        let t = frame.t();
        let late = match self.latest {
            Some(latest) if t < latest => {
                let behind_secs = latest.secs_since(t);
                if behind_secs > self.cfg.time_tolerance_secs {
                    self.stats.rejected_frames += 1;
                    return Err(TrackError::TimeWentBackwards {
                        t,
                        latest,
                        behind_secs,
                        tolerance_secs: self.cfg.time_tolerance_secs,
                    });
                }
                self.stats.late_frames += 1;
                true
            }
            _ => false,
        };
        self.stats.frames += 1;
        let mut out = StepOutput {
            t,
            ..StepOutput::default()
        };
        if !late {
            self.latest = Some(t);
            self.expire(t, &mut out.finished);
        }
        match (self.cfg.mode, frame) {
            (
                SensorMode::Fused | SensorMode::CameraOnly,
                SensorFrame::Camera {
                    sensor,
                    measurements,
                    ..
                },
            ) => self.camera_frame(t, *sensor, measurements, late, &mut out),
            (
                SensorMode::Fused | SensorMode::RadarOnly,
                SensorFrame::Radar {
                    sensor,
                    measurements,
                    ..
                },
            ) => self.radar_frame(t, *sensor, measurements, late, &mut out),
            _ => self.stats.frames_filtered += 1,
        }
        // tracks are kept in id order, and each is updated at most once per frame: the states
        // in track order are the states in id order (marked per track rather than sorted)
        if !self.touched.is_empty() {
            self.touched_mark.clear();
            self.touched_mark.resize(self.tracks.len(), None);
            for &(i, s) in &self.touched {
                self.touched_mark[i] = Some(s);
            }
            out.updated.reserve(self.touched.len());
            self.touched.clear();
            for (tr, mark) in self.tracks.iter().zip(&self.touched_mark) {
                if let Some(s) = *mark {
                    out.updated.push(tr.state(s));
                }
            }
        }
        if !late {
            // after the states above: it removes tracks (their indices are then stale)
            self.merge_split_tracks(t);
        }
        Ok(out)
    }

    /// Finishes every live track (shutdown); returns those passing the report rules, in id
    /// order.
    pub fn finish_all(&mut self) -> Vec<FinishedTrack> {
        let mut out = Vec::new();
        for track in std::mem::take(&mut self.tracks) {
            self.retire(track, &mut out);
        }
        out
    }

    fn retire(&mut self, track: Track, out: &mut Vec<FinishedTrack>) {
        if self.cfg.keeps(&track) {
            self.stats.tracks_finished += 1;
            out.push(track.into_finished(self.cfg.model));
        } else {
            self.stats.tracks_discarded += 1;
            tracing::debug!(track = %track.id, hits = track.hits, "track discarded");
            let mut history = track.history;
            if self.pool.len() < POOLED_HISTORIES && history.capacity() == STEPS_RESERVED {
                history.clear();
                self.pool.push(history);
            }
        }
    }

    fn expire(&mut self, t: Timestamp, out: &mut Vec<FinishedTrack>) {
        let cfg = self.cfg;
        // one scan (`extract_if` moves nothing until a track expires)
        let mut tracks = std::mem::take(&mut self.tracks);
        for track in tracks.extract_if(.., |tr| tr.expired(t, &cfg)) {
            self.retire(track, out);
        }
        self.tracks = tracks;
    }

    /// The track-to-track merge (module docs): counts, per pair of a confirmed camera-fed-only
    /// and a confirmed radar-fed-only track, the consecutive frames they stay within the merge
    /// gate, and drops the younger of a pair that reached [`FusionConfig::merge_frames`].
    fn merge_split_tracks(&mut self, t: Timestamp) {
        let cfg = self.cfg;
        if cfg.merge_frames == 0 || cfg.mode != SensorMode::Fused {
            return;
        }
        let fed =
            |last: Option<Timestamp>| last.is_some_and(|l| t.secs_since(l) <= cfg.keep_alive_secs);
        let at = |tr: &Track| {
            let dt = t.secs_since(tr.t);
            Vector2::new(
                tr.est.x[0] + tr.est.x[2] * dt,
                tr.est.x[1] + tr.est.x[3] * dt,
            )
        };
        // the single-sensor tracks (in track order, so pairs come in the order of the
        // quadratic loop over all tracks)
        let (mut cams, mut rads) = (
            std::mem::take(&mut self.merge_cams),
            std::mem::take(&mut self.merge_rads),
        );
        cams.clear();
        rads.clear();
        for (i, tr) in self.tracks.iter().enumerate() {
            if !tr.confirmed {
                continue;
            }
            match (fed(tr.last_camera_t), fed(tr.last_radar_t)) {
                (true, false) => cams.push(i),
                (false, true) => rads.push(i),
                _ => {}
            }
        }
        let mut next = std::mem::take(&mut self.merge_next);
        next.clear();
        for &ci in &cams {
            let cam = &self.tracks[ci];
            let p_cam = at(cam);
            for &ri in &rads {
                let rad = &self.tracks[ri];
                let v_rad = Vector2::new(rad.est.x[2], rad.est.x[3]);
                let v_cam = Vector2::new(cam.est.x[2], cam.est.x[3]);
                if (v_rad - v_cam).norm() > cfg.merge_speed_mps {
                    continue;
                }
                let speed = v_rad.norm();
                let u = if speed > 0.5 {
                    v_rad / speed
                } else {
                    Vector2::new(1.0, 0.0)
                };
                let d = p_cam - at(rad);
                let along = d.dot(&u);
                let across = d[0] * u[1] - d[1] * u[0];
                if along.abs() > cfg.merge_along_m || across.abs() > cfg.merge_across_m {
                    continue;
                }
                let key = if cam.id.0 < rad.id.0 {
                    (cam.id, rad.id)
                } else {
                    (rad.id, cam.id)
                };
                let n = self
                    .merge_streaks
                    .iter()
                    .find(|s| (s.0, s.1) == key)
                    .map_or(0, |s| s.2);
                next.push((key.0, key.1, n + 1));
            }
        }
        (self.merge_cams, self.merge_rads) = (cams, rads);
        std::mem::swap(&mut self.merge_streaks, &mut next);
        self.merge_next = next;
        if !self.merge_streaks.iter().any(|s| s.2 >= cfg.merge_frames) {
            return;
        }
        let mut dropped = std::mem::take(&mut self.merge_dropped);
        dropped.clear();
        for &(older, younger, n) in &self.merge_streaks {
            if n >= cfg.merge_frames && !dropped.contains(&older) && !dropped.contains(&younger) {
                tracing::debug!(%older, %younger, "split track merged into the older one");
                dropped.push(younger);
            }
        }
        self.merge_streaks
            .retain(|s| !dropped.contains(&s.0) && !dropped.contains(&s.1));
        self.stats.tracks_merged += dropped.len() as u64;
        self.tracks.retain(|tr| !dropped.contains(&tr.id));
        self.merge_dropped = dropped;
    }

    /// Each candidate's assignment tier for a frame at `t` (module docs, "Confirmed tracks
    /// first"): for a radar frame (`radar`) the confirmed tracks the radar currently feeds
    /// (with [`FusionConfig::radar_fed_first`]), then the other confirmed tracks; for a camera
    /// frame all confirmed tracks; then the tentative ones.
    fn set_tiers(&mut self, t: Timestamp, radar: bool) {
        let cfg = self.cfg;
        let radar_fed_first = radar && cfg.radar_fed_first;
        self.tiers.clear();
        let tracks = &self.tracks;
        self.tiers.extend(self.cands.iter().map(|c| {
            let tr = &tracks[c.track];
            if !tr.confirmed {
                TENTATIVE
            } else if !radar_fed_first
                || tr
                    .last_radar_t
                    .is_some_and(|l| t.secs_since(l) <= cfg.keep_alive_secs)
            {
                0
            } else {
                1
            }
        }));
    }

    /// Predicts every track whose state is not newer than `t`.
    fn predict_candidates(&mut self, t: Timestamp) {
        self.cands.clear();
        self.keys.clear();
        for (i, tr) in self.tracks.iter().enumerate() {
            if tr.t <= t {
                let (pred, _) = tr.est.predict(&self.cfg.model, t.secs_since(tr.t));
                self.cands.push(Candidate { track: i, pred });
                self.keys.push(GateKey {
                    x_m: pred.x[0],
                    y_m: pred.x[1],
                    pxx_m2: pred.p[(0, 0)],
                    pyy_m2: pred.p[(1, 1)],
                    radar: tr.radar_hits > 0,
                    box_sensor: tr.last_box.map(|(s, _, _)| s),
                });
            }
        }
    }

    /// Indexes the candidates for a gate `gate` on the position innovation with measurement
    /// variances up to `r_xx_m2`, `r_yy_m2` ([`grid`]): afterwards `self.grid.near(x, y)`
    /// lists every candidate a measurement at `(x, y)` may pass the gate with.
    fn index_gates(&mut self, gate: f64, r_xx_m2: f64, r_yy_m2: f64) {
        // a margin over the exact bound, for the rounding of the boxes' corners
        let widen = |h: f64, x: f64| h * (1.0 + 1e-9) + x.abs() * 1e-12;
        self.boxes.clear();
        self.boxes.extend(self.keys.iter().map(|k| GateBox {
            x_m: k.x_m,
            y_m: k.y_m,
            half_x_m: widen((gate * (k.pxx_m2 + r_xx_m2)).sqrt(), k.x_m),
            half_y_m: widen((gate * (k.pyy_m2 + r_yy_m2)).sqrt(), k.y_m),
        }));
        self.grid.build(&self.boxes);
    }

    /// The assignment over `self.edges` tier by tier (module docs, "Confirmed tracks
    /// first"): `self.tiers` holds each candidate's tier (`0..TIERS`, the tentative ones in
    /// [`TENTATIVE`]); the edges to tier 0 are solved, then `between(self, 0, ..)` may match
    /// more measurements (the radar's position-only stage), then the measurements still
    /// unmatched are solved against tier 1, and so on. Returns, per measurement, the candidate
    /// index; its buffer is [`Self::assigned`]'s (give it back when done). `self.edges` holds
    /// every edge again afterwards.
    fn assign_by_tier(
        &mut self,
        n_meas: usize,
        mut between: impl FnMut(&mut Self, u8, &mut [Option<usize>]),
    ) -> Vec<Option<usize>> {
        std::mem::swap(&mut self.edges, &mut self.all_edges);
        let mut assignment = std::mem::take(&mut self.assigned);
        assignment.clear();
        assignment.resize(n_meas, None);
        let mut part = std::mem::take(&mut self.part);
        for tier in 0..TIERS {
            if !self.tiers.contains(&tier) {
                continue;
            }
            self.edges.clear();
            let (all, tiers) = (&self.all_edges, &self.tiers);
            self.edges.extend(
                all.iter()
                    .copied()
                    .filter(|&(vi, ci, _)| tiers[ci] == tier && assignment[vi].is_none()),
            );
            if !self.edges.is_empty() {
                self.assign(n_meas, &mut part);
                for (a, t) in assignment.iter_mut().zip(&part) {
                    if a.is_none() {
                        *a = *t;
                    }
                }
            }
            if tier != TENTATIVE {
                self.part = part;
                between(self, tier, &mut assignment);
                part = std::mem::take(&mut self.part);
            }
        }
        self.part = part;
        std::mem::swap(&mut self.edges, &mut self.all_edges);
        assignment
    }

    /// Solves the assignment over `self.edges` (measurement, candidate, cost) into `result`:
    /// per measurement, the candidate index.
    fn assign(&mut self, n_meas: usize, result: &mut Vec<Option<usize>>) {
        let n_cand = self.cands.len();
        result.clear();
        result.resize(n_meas, None);
        if self.edges.is_empty() {
            return;
        }
        let n = n_meas + n_cand;
        // a pair whose measurement and candidate have no other edge is its own component
        // (most pairs): assigned at once, left out of the grouping below
        self.degree.clear();
        self.degree.resize(n, 0);
        for &(m, c, _) in &self.edges {
            self.degree[m] += 1;
            self.degree[n_meas + c] += 1;
        }
        let degree = &self.degree;
        let alone = |m: usize, c: usize| degree[m] == 1 && degree[n_meas + c] == 1;
        let mut shared = false;
        for &(m, c, _) in &self.edges {
            if alone(m, c) {
                result[m] = Some(c);
            } else {
                shared = true;
            }
        }
        if !shared {
            return;
        }
        self.parent.clear();
        self.parent.extend(0..n);
        for &(m, c, _) in &self.edges {
            if alone(m, c) {
                continue;
            }
            let a = find(&mut self.parent, m);
            let b = find(&mut self.parent, n_meas + c);
            if a != b {
                self.parent[a.max(b)] = a.min(b);
            }
        }
        // group edges by component root (stable: edges are generated in measurement order)
        let mut by_root = std::mem::take(&mut self.by_root);
        by_root.clear();
        for (e, &(m, c, _)) in self.edges.iter().enumerate() {
            if !alone(m, c) {
                by_root.push((find(&mut self.parent, m), e));
            }
        }
        by_root.sort_unstable();
        let (mut rows, mut cols, mut cost) = (
            std::mem::take(&mut self.rows),
            std::mem::take(&mut self.cols),
            std::mem::take(&mut self.cost),
        );
        let mut start = 0;
        while start < by_root.len() {
            let root = by_root[start].0;
            let mut end = start;
            while end < by_root.len() && by_root[end].0 == root {
                end += 1;
            }
            let group = &by_root[start..end];
            if group.len() == 1 {
                let (m, c, _) = self.edges[group[0].1];
                result[m] = Some(c);
            } else {
                rows.clear();
                rows.extend(group.iter().map(|&(_, e)| self.edges[e].0));
                rows.sort_unstable();
                rows.dedup();
                cols.clear();
                cols.extend(group.iter().map(|&(_, e)| self.edges[e].1));
                cols.sort_unstable();
                cols.dedup();
                cost.clear();
                cost.resize(rows.len() * cols.len(), None);
                for &(_, e) in group {
                    let (m, c, w) = self.edges[e];
                    let (Ok(r), Ok(k)) = (rows.binary_search(&m), cols.binary_search(&c)) else {
                        continue;
                    };
                    cost[r * cols.len() + k] = Some(w);
                }
                for (r, k) in assign::solve(rows.len(), cols.len(), &cost)
                    .into_iter()
                    .enumerate()
                {
                    if let Some(k) = k {
                        result[rows[r]] = Some(cols[k]);
                    }
                }
            }
            start = end;
        }
        (self.by_root, self.rows, self.cols, self.cost) = (by_root, rows, cols, cost);
    }

    fn camera_frame(
        &mut self,
        t: Timestamp,
        sensor: SensorId,
        meas: &[CameraMeasurement],
        late: bool,
        out: &mut StepOutput,
    ) {
        // validate and filter
        let mut valid = std::mem::take(&mut self.valid);
        valid.clear();
        for (i, m) in meas.iter().enumerate() {
            match validate_camera(t, i, m) {
                Err(error) => {
                    tracing::warn!(%error, "camera measurement skipped");
                    self.stats.invalid_measurements += 1;
                    out.skipped.push(SkippedMeasurement { index: i, error });
                }
                Ok(()) if m.detection.score < self.cfg.sigma_l => self.stats.below_sigma_l += 1,
                Ok(()) => valid.push(i),
            }
        }
        self.predict_candidates(t);
        out.associations.reserve(valid.len());
        let cfg = self.cfg;
        let gate = cfg.camera_gate_chi2;
        let floor = cfg.min_measurement_std_m;
        let cross2 = cfg.cross_sensor_std_m * cfg.cross_sensor_std_m;
        self.edges.clear();
        // the gate boxes hold the widest measurement of the frame (with the registration
        // error, which only widens them)
        let (mut r_xx, mut r_yy) = (0.0_f64, 0.0_f64);
        for &i in &valid {
            let r = floored_cov2(&meas[i].position_cov, floor);
            r_xx = r_xx.max(r[(0, 0)] + cross2);
            r_yy = r_yy.max(r[(1, 1)] + cross2);
        }
        self.index_gates(gate, r_xx, r_yy);
        for (vi, &i) in valid.iter().enumerate() {
            let m = &meas[i];
            let z = Vector2::new(m.position_m[0], m.position_m[1]);
            let r = floored_cov2(&m.position_cov, floor);
            // the same with the registration error between sensors (for tracks whose
            // position comes from another sensor)
            let r_cross = r + Matrix2::identity() * cross2;
            for ci in self.grid.near(z[0], z[1]) {
                let key = &self.keys[ci];
                // the track's position is another sensor's (in part): see `camera_pair`
                let other = key.radar || key.box_sensor != Some(sensor);
                if !key.passes(&z, if other { &r_cross } else { &r }, gate) {
                    continue;
                }
                if let CameraGate::Admissible { cost, .. } =
                    self.camera_pair(&self.cands[ci], t, sensor, m, &r, &r_cross, false)
                {
                    self.edges.push((vi, ci, cost));
                }
            }
        }
        self.set_tiers(t, false);
        let assignment = self.assign_by_tier(valid.len(), |_, _, _| {});
        let mut matched = std::mem::take(&mut self.matched);
        matched.clear();
        matched.resize(self.cands.len(), false);
        // measurements that updated or started a track (for double-detection suppression)
        let mut taken = std::mem::take(&mut self.taken);
        taken.clear();
        taken.extend(assignment.iter().map(Option::is_some));
        for (vi, a) in assignment.iter().enumerate() {
            let i = valid[vi];
            let m = &meas[i];
            let z = Vector2::new(m.position_m[0], m.position_m[1]);
            let r = floored_cov2(&m.position_cov, floor);
            match a {
                Some(ci) => {
                    matched[*ci] = true;
                    let c = self.cands[*ci];
                    match c.pred.update_position(&z, &r) {
                        Ok((post, _)) => {
                            let w = RangeWeight::new(cfg.range_half_weight_m)
                                .weight(range_of(m.position_m));
                            let tr = &mut self.tracks[c.track];
                            tr.push_measured(
                                t,
                                sensor,
                                post,
                                Sensors::CAMERA,
                                NewObservation::Camera {
                                    index: i,
                                    measurement: m,
                                },
                                m.detection.score,
                                cfg.confirm_hits,
                            );
                            tr.last_box = Some((sensor, m.detection.bbox, t));
                            tr.camera_votes[m.detection.class.index()] += m.detection.score;
                            if let Some(wm) = m.width_m {
                                tr.camera_width.add(wm, w);
                            }
                            self.stats.measurements_applied += 1;
                            out.associations.push(Association {
                                index: i,
                                track_id: tr.id,
                                started: false,
                            });
                            self.touched.push((c.track, Sensors::CAMERA));
                        }
                        Err(error) => {
                            self.stats.numerical_failures += 1;
                            out.skipped.push(SkippedMeasurement { index: i, error });
                        }
                    }
                }
                None if late => self.reject_stale(t, i, out),
                None if is_duplicate(meas, &valid, &taken, vi, cfg.duplicate_iou) => {
                    self.stats.duplicate_detections += 1;
                    tracing::debug!(index = i, "duplicate camera detection dropped");
                }
                None => {
                    taken[vi] = true;
                    let mut p = StateMat::zeros();
                    p.fixed_view_mut::<2, 2>(0, 0).copy_from(&r);
                    let v2 = cfg.initial_speed_std_mps * cfg.initial_speed_std_mps;
                    p[(2, 2)] = v2;
                    p[(3, 3)] = v2;
                    let est = Gaussian {
                        x: StateVec::new(z[0], z[1], 0.0, 0.0),
                        p,
                    };
                    let id = self.new_track(
                        t,
                        sensor,
                        est,
                        Sensors::CAMERA,
                        NewObservation::Camera {
                            index: i,
                            measurement: m,
                        },
                        m.detection.score,
                    );
                    let w =
                        RangeWeight::new(cfg.range_half_weight_m).weight(range_of(m.position_m));
                    let tr = &mut self.tracks[id];
                    tr.last_box = Some((sensor, m.detection.bbox, t));
                    tr.camera_votes[m.detection.class.index()] += m.detection.score;
                    if let Some(wm) = m.width_m {
                        tr.camera_width.add(wm, w);
                    }
                    out.associations.push(Association {
                        index: i,
                        track_id: tr.id,
                        started: true,
                    });
                    self.touched.push((id, Sensors::CAMERA));
                }
            }
        }
        self.record_misses(t, sensor, &matched, late);
        (self.valid, self.matched, self.taken, self.assigned) = (valid, matched, taken, assignment);
    }

    /// The camera gate and cost of one (candidate, measurement) pair (module docs). With
    /// `prefilter`, pairs whose per-axis innovation already exceeds the gate are refused
    /// before the Mahalanobis distance is computed (their `d2` is then reported as infinite).
    #[expect(
        clippy::too_many_arguments,
        reason = "the arguments are the named quantities of one formula"
    )]
    fn camera_pair(
        &self,
        c: &Candidate,
        t: Timestamp,
        sensor: SensorId,
        m: &CameraMeasurement,
        r: &Matrix2<f64>,
        r_cross: &Matrix2<f64>,
        prefilter: bool,
    ) -> CameraGate {
        let cfg = &self.cfg;
        let gate = cfg.camera_gate_chi2;
        let tr = &self.tracks[c.track];
        let z = Vector2::new(m.position_m[0], m.position_m[1]);
        // the track's position is another sensor's (in part) once a radar or another
        // camera has updated it
        let same_camera = matches!(tr.last_box, Some((s, _, _)) if s == sensor);
        let other = tr.radar_hits > 0 || !same_camera;
        let rg = if other { r_cross } else { r };
        // the per-axis test first: it refuses most pairs, and costs less than the IoU
        if prefilter {
            let dx = z[0] - c.pred.x[0];
            let dy = z[1] - c.pred.x[1];
            if dx * dx > gate * (c.pred.p[(0, 0)] + rg[(0, 0)])
                || dy * dy > gate * (c.pred.p[(1, 1)] + rg[(1, 1)])
            {
                return CameraGate::OutsideGate { d2: f64::INFINITY };
            }
        }
        // (IoU with the track's box, whether that box is fresh)
        let overlap = match tr.last_box {
            Some((s, b, bt)) if s == sensor => Some((
                b.iou(&m.detection.bbox),
                t.secs_since(bt) <= cfg.box_max_age_secs,
            )),
            _ => None,
        };
        if let Some((iou, true)) = overlap
            && iou < cfg.sigma_iou
        {
            return CameraGate::IouTooLow { iou };
        }
        let Some(d2) = c.pred.position_nis(&z, rg) else {
            return CameraGate::Singular;
        };
        if d2 > gate {
            return CameraGate::OutsideGate { d2 };
        }
        let iou = overlap.map(|(iou, _)| iou);
        let cost = (1.0 - cfg.iou_weight) * d2 / gate + cfg.iou_weight * (1.0 - iou.unwrap_or(0.0));
        CameraGate::Admissible { d2, iou, cost }
    }

    /// How the camera gate judges `m`, a measurement of camera `sensor` at `t`, against every
    /// live track not newer than `t`, without changing anything: the same test
    /// [`Self::process`] applies before the assignment (for diagnostics: why a detection did
    /// not continue a track). Invalid measurements and those below `sigma_l` get an empty list.
    #[must_use]
    pub fn explain_camera(
        &self,
        t: Timestamp,
        sensor: SensorId,
        m: &CameraMeasurement,
    ) -> Vec<GateReport> {
        if validate_camera(t, 0, m).is_err() || m.detection.score < self.cfg.sigma_l {
            return Vec::new();
        }
        let r = floored_cov2(&m.position_cov, self.cfg.min_measurement_std_m);
        let cross2 = self.cfg.cross_sensor_std_m * self.cfg.cross_sensor_std_m;
        let r_cross = r + Matrix2::identity() * cross2;
        self.tracks
            .iter()
            .enumerate()
            .filter(|(_, tr)| tr.t <= t)
            .map(|(i, tr)| {
                let (pred, _) = tr.est.predict(&self.cfg.model, t.secs_since(tr.t));
                let c = Candidate { track: i, pred };
                GateReport {
                    track_id: tr.id,
                    confirmed: tr.confirmed,
                    hits: tr.hits,
                    since_update_secs: t.secs_since(tr.last_update_t),
                    predicted_m: [pred.x[0], pred.x[1]],
                    gate: self.camera_pair(&c, t, sensor, m, &r, &r_cross, false),
                }
            })
            .collect()
    }

    fn radar_frame(
        &mut self,
        t: Timestamp,
        sensor: SensorId,
        meas: &[RadarMeasurement],
        late: bool,
        out: &mut StepOutput,
    ) {
        let mut valid = std::mem::take(&mut self.valid);
        valid.clear();
        for (i, m) in meas.iter().enumerate() {
            match validate_radar(t, i, m) {
                Err(error) => {
                    tracing::warn!(%error, "radar measurement skipped");
                    self.stats.invalid_measurements += 1;
                    out.skipped.push(SkippedMeasurement { index: i, error });
                }
                Ok(()) => valid.push(i),
            }
        }
        self.predict_candidates(t);
        let cfg = self.cfg;
        let gate = cfg.radar_gate_chi2;
        let zr = |m: &RadarMeasurement| {
            let z = StateVec::new(
                m.position_m[0],
                m.position_m[1],
                m.velocity_mps[0],
                m.velocity_mps[1],
            );
            let mut r = StateMat::zeros();
            r.fixed_view_mut::<2, 2>(0, 0)
                .copy_from(&floored_cov2(&m.position_cov, cfg.min_measurement_std_m));
            r.fixed_view_mut::<2, 2>(2, 2)
                .copy_from(&floored_cov2(&m.velocity_cov, cfg.min_velocity_std_mps));
            (z, r)
        };
        self.edges.clear();
        let (mut r_xx, mut r_yy) = (0.0_f64, 0.0_f64);
        for &i in &valid {
            let r = floored_cov2(&meas[i].position_cov, cfg.min_measurement_std_m);
            r_xx = r_xx.max(r[(0, 0)]);
            r_yy = r_yy.max(r[(1, 1)]);
        }
        self.index_gates(gate, r_xx, r_yy);
        for (vi, &i) in valid.iter().enumerate() {
            let (z, r) = zr(&meas[i]);
            let zp = Vector2::new(z[0], z[1]);
            let rp = r.fixed_view::<2, 2>(0, 0).into_owned();
            for ci in self.grid.near(z[0], z[1]) {
                let key = &self.keys[ci];
                if !key.passes(&zp, &rp, gate) {
                    continue;
                }
                match self.cands[ci].pred.full_nis(&z, &r) {
                    Some(d2) if d2 <= gate => self.edges.push((vi, ci, d2)),
                    _ => {}
                }
            }
        }
        self.set_tiers(t, true);
        let assignment = self.assign_by_tier(valid.len(), |s, tier, assignment| {
            if !late && cfg.radar_position_gate_chi2 > 0.0 {
                s.radar_second_stage(tier, &valid, meas, assignment);
            }
        });
        let mut matched = std::mem::take(&mut self.matched);
        matched.clear();
        matched.resize(self.cands.len(), false);
        for (vi, a) in assignment.iter().enumerate() {
            let i = valid[vi];
            let m = &meas[i];
            let (z, r) = zr(m);
            let score = m
                .object
                .existence_probability
                .filter(|p| p.is_finite())
                .unwrap_or(1.0);
            let w = RangeWeight::new(cfg.range_half_weight_m).weight(range_of(m.position_m));
            let obs = NewObservation::Radar {
                index: i,
                measurement: m,
            };
            let (idx, started) = match a {
                Some(ci) => {
                    matched[*ci] = true;
                    let c = self.cands[*ci];
                    match c.pred.update_full(&z, &r) {
                        Ok((post, _)) => {
                            self.tracks[c.track].push_measured(
                                t,
                                sensor,
                                post,
                                Sensors::RADAR,
                                obs,
                                score,
                                cfg.confirm_hits,
                            );
                            self.stats.measurements_applied += 1;
                            (c.track, false)
                        }
                        Err(error) => {
                            self.stats.numerical_failures += 1;
                            out.skipped.push(SkippedMeasurement { index: i, error });
                            continue;
                        }
                    }
                }
                None if late => {
                    self.reject_stale(t, i, out);
                    continue;
                }
                None => (
                    self.new_track(
                        t,
                        sensor,
                        Gaussian { x: z, p: r },
                        Sensors::RADAR,
                        obs,
                        score,
                    ),
                    true,
                ),
            };
            let tr = &mut self.tracks[idx];
            out.associations.push(Association {
                index: i,
                track_id: tr.id,
                started,
            });
            tr.radar_votes[m.object.class.index()] += score;
            if let Some(l) = m.object.length_m {
                tr.radar_length.add(l, w);
            }
            if let Some(wd) = m.object.width_m {
                tr.radar_width.add(wd, w);
            }
            self.touched.push((idx, Sensors::RADAR));
        }
        self.record_misses(t, sensor, &matched, late);
        (self.valid, self.matched, self.assigned) = (valid, matched, assignment);
    }

    /// The radar's second association stage (see [`FusionConfig::radar_position_gate_chi2`]):
    /// fills `assignment` for measurements the first stage left unmatched, with confirmed
    /// candidates it left unmatched, by position alone.
    fn radar_second_stage(
        &mut self,
        tier: u8,
        valid: &[usize],
        meas: &[RadarMeasurement],
        assignment: &mut [Option<usize>],
    ) {
        let cfg = self.cfg;
        let gate = cfg.radar_position_gate_chi2;
        let cross2 = cfg.cross_sensor_std_m * cfg.cross_sensor_std_m;
        let mut taken = std::mem::take(&mut self.cand_taken);
        taken.clear();
        taken.resize(self.cands.len(), false);
        for ci in assignment.iter().flatten() {
            taken[*ci] = true;
        }
        self.edges.clear();
        let (mut r_xx, mut r_yy) = (0.0_f64, 0.0_f64);
        for (vi, &i) in valid.iter().enumerate() {
            if assignment[vi].is_none() {
                let r = floored_cov2(&meas[i].position_cov, cfg.min_measurement_std_m);
                r_xx = r_xx.max(r[(0, 0)] + cross2);
                r_yy = r_yy.max(r[(1, 1)] + cross2);
            }
        }
        self.index_gates(gate, r_xx, r_yy);
        for (vi, &i) in valid.iter().enumerate() {
            if assignment[vi].is_some() {
                continue;
            }
            let m = &meas[i];
            let z = Vector2::new(m.position_m[0], m.position_m[1]);
            let r = floored_cov2(&m.position_cov, cfg.min_measurement_std_m);
            let r_cross = r + Matrix2::identity() * cross2;
            for ci in self.grid.near(z[0], z[1]) {
                let c = &self.cands[ci];
                let tr = &self.tracks[c.track];
                if taken[ci] || self.tiers[ci] != tier {
                    continue;
                }
                // a camera's updates make the track's position partly the camera's
                let rg = if tr.hits > tr.radar_hits {
                    &r_cross
                } else {
                    &r
                };
                match c.pred.position_nis(&z, rg) {
                    Some(d2) if d2 <= gate => self.edges.push((vi, ci, d2)),
                    _ => {}
                }
            }
        }
        self.cand_taken = taken;
        if self.edges.is_empty() {
            return;
        }
        let mut part = std::mem::take(&mut self.part);
        self.assign(valid.len(), &mut part);
        for (vi, &a) in part.iter().enumerate() {
            if let Some(ci) = a
                && assignment[vi].is_none()
            {
                tracing::debug!(
                    track = %self.tracks[self.cands[ci].track].id,
                    index = valid[vi],
                    "radar measurement matched by position alone"
                );
                self.stats.radar_position_matches += 1;
                assignment[vi] = Some(ci);
            }
        }
        self.part = part;
    }

    fn reject_stale(&mut self, t: Timestamp, index: usize, out: &mut StepOutput) {
        self.stats.stale_measurements += 1;
        let error = TrackError::StaleMeasurement {
            t,
            index,
            latest: self.latest.unwrap_or(t),
        };
        tracing::warn!(%error, "late measurement rejected");
        out.skipped.push(SkippedMeasurement { index, error });
    }

    /// Records a predicted step for candidates missed by the sensor that updated them last.
    fn record_misses(&mut self, t: Timestamp, sensor: SensorId, matched: &[bool], late: bool) {
        if late {
            return;
        }
        for (c, &hit) in self.cands.iter().zip(matched) {
            let tr = &mut self.tracks[c.track];
            if hit || tr.last_sensor != sensor || tr.t >= t {
                continue;
            }
            tr.history.push(
                t,
                sensor,
                SampleKind::Predicted,
                Sensors::NONE,
                c.pred,
                None,
            );
            set_estimate(&mut tr.est, &c.pred);
            tr.t = t;
        }
    }

    fn new_track(
        &mut self,
        t: Timestamp,
        sensor: SensorId,
        est: Gaussian,
        sensors: Sensors,
        obs: NewObservation<'_>,
        score: f64,
    ) -> usize {
        let id = TrackId(self.next_id);
        self.next_id += 1;
        self.stats.tracks_created += 1;
        self.stats.measurements_applied += 1;
        let mut history = self
            .pool
            .pop()
            .unwrap_or_else(|| History::with_capacity(STEPS_RESERVED));
        history.push(t, sensor, SampleKind::Measured, sensors, est, Some(obs));
        self.tracks.push(Track {
            id,
            est,
            t,
            last_update_t: t,
            last_sensor: sensor,
            hits: 1,
            radar_hits: usize::from(sensors == Sensors::RADAR),
            last_camera_t: (sensors != Sensors::RADAR).then_some(t),
            last_radar_t: (sensors == Sensors::RADAR).then_some(t),
            confirmed: self.cfg.confirm_hits <= 1,
            last_box: None,
            max_score: score,
            camera_votes: [0.0; 5],
            radar_votes: [0.0; 5],
            camera_width: WeightedMean::default(),
            radar_width: WeightedMean::default(),
            radar_length: WeightedMean::default(),
            history,
        });
        self.tracks.len() - 1
    }
}

impl FusionConfig {
    /// Whether a finished track is kept: confirmed, its best detection score at least
    /// `sigma_h` and at least `t_min` hits (the IOU tracker's criteria).
    fn keeps(&self, t: &Track) -> bool {
        t.confirmed && t.max_score >= self.sigma_h && t.hits >= self.t_min
    }
}

impl Track {
    #[expect(
        clippy::too_many_arguments,
        reason = "the arguments are the named quantities of one formula"
    )]
    fn push_measured(
        &mut self,
        t: Timestamp,
        sensor: SensorId,
        post: Gaussian,
        sensors: Sensors,
        obs: NewObservation<'_>,
        score: f64,
        confirm_hits: usize,
    ) {
        self.history
            .push(t, sensor, SampleKind::Measured, sensors, post, Some(obs));
        set_estimate(&mut self.est, &post);
        self.t = t;
        self.last_update_t = t;
        self.last_sensor = sensor;
        self.hits += 1;
        if sensors == Sensors::RADAR {
            self.radar_hits += 1;
            self.last_radar_t = Some(t);
        } else {
            self.last_camera_t = Some(t);
        }
        self.confirmed |= self.hits >= confirm_hits;
        if score > self.max_score {
            self.max_score = score;
        }
    }
}
