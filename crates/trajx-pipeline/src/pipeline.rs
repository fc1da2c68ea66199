//! The synchronous core shared by the live daemon and replay: raw records in, tracker outputs
//! out.

use std::collections::BTreeMap;

use serde::Serialize;
use trajx_core::{
    DetectionFrame, RadarFrame, RawRecord, SensorFrame, SensorId, Timestamp, TrackState, Trajectory,
};
use trajx_track::{
    FinaliseConfig, FinishedTrack, FusionConfig, FusionTracker, TrackerStats, finalise,
};

use crate::heading::TrackHistory;
use crate::reorder::{ReorderBuffer, ReorderStats, Timed};
use crate::site::{CameraSite, FootpointPolicy, RadarSite};

impl Timed for RawRecord {
    fn t(&self) -> Timestamp {
        RawRecord::t(self)
    }
    fn sensor(&self) -> SensorId {
        RawRecord::sensor(self)
    }
}

/// Errors of the pipeline's set-up.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// A tracker or finalisation parameter is invalid.
    #[error("tracker configuration: {0}")]
    Tracker(#[from] trajx_track::TrackError),
    /// The reorder window is invalid.
    #[error("pipeline configuration: {0}")]
    Reorder(#[from] crate::reorder::ReorderError),
    /// A footpoint policy value is invalid.
    #[error("footpoint policy: {field} = {value}: {reason}")]
    Footpoint {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// Why it is refused.
        reason: &'static str,
    },
    /// Two sensors share an id.
    #[error("sensor id {sensor} is configured twice")]
    DuplicateSensor {
        /// The id.
        sensor: SensorId,
    },
}

/// Parameters of the [`Pipeline`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PipelineConfig {
    /// Time-ordering window, seconds.
    pub reorder_window_secs: f64,
    /// The tracker.
    pub tracker: FusionConfig,
    /// Finalisation of finished tracks.
    pub finalise: FinaliseConfig,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        Self {
            reorder_window_secs: 0.15,
            tracker: FusionConfig::default(),
            finalise: FinaliseConfig::default(),
        }
    }
}

/// What the pipeline produced from the input so far, in order.
#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    /// A raw record released to the tracker: log it (this is what replay re-reads).
    Consumed(RawRecord),
    /// A raw record refused as late (older than something already released): count it.
    Late(RawRecord),
    /// Live track states after a tracker step.
    States {
        /// The step time.
        t: Timestamp,
        /// The tracks updated at this step.
        states: Vec<TrackState>,
    },
    /// A finished, smoothed trajectory.
    Trajectory(Trajectory),
}

/// Counters of the pipeline.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct PipelineStats {
    /// The time-ordering buffer.
    pub reorder: ReorderStats,
    /// Records from sensors the site does not know.
    pub unknown_sensor: u64,
    /// Detections or objects that could not be turned into measurements (bad numbers, outside
    /// the region of interest, off the road plane), per sensor.
    pub rejected_measurements: BTreeMap<u16, u64>,
    /// Frames the tracker refused (time going backwards beyond tolerance).
    pub tracker_errors: u64,
    /// Finished tracks that finalisation refused.
    pub finalise_errors: u64,
    /// Trajectories produced.
    pub trajectories: u64,
    /// Lane changes found on the map.
    pub lane_changes: u64,
    /// Trajectory samples that lie on no lane of the map.
    pub off_map_samples: u64,
    /// The tracker's own counters.
    #[serde(skip)]
    pub tracker: TrackerStats,
}

/// The pipeline. See the [crate docs](crate).
#[derive(Debug, Clone)]
pub struct Pipeline {
    reorder: ReorderBuffer<RawRecord>,
    tracker: FusionTracker,
    finalise: FinaliseConfig,
    cameras: BTreeMap<SensorId, CameraSite>,
    radars: BTreeMap<SensorId, RadarSite>,
    map: Option<MapSite>,
    footpoint: FootpointPolicy,
    history: TrackHistory,
    stats: PipelineStats,
}

/// An OpenDRIVE map of the site and where the Setup frame lies on it.
#[derive(Debug, Clone)]
pub struct MapSite {
    /// The map with its lane index.
    pub map: std::sync::Arc<trajx_map::Map>,
    /// Setup frame to Map frame (`trajx-rs calibrate map`, or surveyed).
    pub map_from_setup: trajx_geometry::Pose2,
}

impl Pipeline {
    /// A pipeline for a site.
    ///
    /// # Errors
    /// Invalid parameters, or a sensor id used twice.
    pub fn new(
        cfg: &PipelineConfig,
        cameras: Vec<CameraSite>,
        radars: Vec<RadarSite>,
    ) -> Result<Self, PipelineError> {
        cfg.finalise.validate()?;
        let mut cam_map = BTreeMap::new();
        let mut radar_map = BTreeMap::new();
        for c in cameras {
            let id = c.sensor;
            if cam_map.insert(id, c).is_some() {
                return Err(PipelineError::DuplicateSensor { sensor: id });
            }
        }
        for r in radars {
            let id = r.sensor;
            if cam_map.contains_key(&id) || radar_map.insert(id, r).is_some() {
                return Err(PipelineError::DuplicateSensor { sensor: id });
            }
        }
        Ok(Self {
            reorder: ReorderBuffer::new(cfg.reorder_window_secs)?,
            tracker: FusionTracker::new(cfg.tracker)?,
            finalise: cfg.finalise,
            cameras: cam_map,
            radars: radar_map,
            map: None,
            footpoint: FootpointPolicy::default(),
            history: TrackHistory::new(),
            stats: PipelineStats::default(),
        })
    }

    /// Places every finished trajectory on `map`: each sample gets its road, lane, `s`, `t` and
    /// lane-relative heading (`TrajectoryPoint::lane`); lane changes and off-map samples are
    /// counted.
    #[must_use]
    pub fn with_map(mut self, map: MapSite) -> Self {
        self.map = Some(map);
        self
    }

    /// Replaces the [`FootpointPolicy`] of the camera footpoint (heading correction, model
    /// error; default [`FootpointPolicy::default`]).
    ///
    /// # Errors
    /// [`PipelineError::Footpoint`] when a value is invalid ([`FootpointPolicy::validate`]).
    pub fn with_footpoint_policy(mut self, policy: FootpointPolicy) -> Result<Self, PipelineError> {
        policy.validate()?;
        self.footpoint = policy;
        Ok(self)
    }

    /// Offers one raw record; returns what it set free, in order.
    pub fn push(&mut self, record: RawRecord) -> Vec<Output> {
        let mut out = Vec::new();
        match self.reorder.push(record) {
            Ok(due) => {
                for r in due {
                    self.consume(r, &mut out);
                }
            }
            Err(late) => {
                tracing::warn!(t = %late.t(), sensor = %late.sensor(), "late record dropped");
                out.push(Output::Late(late));
            }
        }
        self.stats.reorder = self.reorder.stats();
        out
    }

    /// Ends the input: releases everything held, finishes every open track and smooths it.
    pub fn finish(&mut self) -> Vec<Output> {
        let mut out = Vec::new();
        for r in self.reorder.drain() {
            self.consume(r, &mut out);
        }
        self.stats.reorder = self.reorder.stats();
        let finished = self.tracker.finish_all();
        self.finalise_all(&finished, &mut out);
        self.stats.tracker = *self.tracker.stats();
        out
    }

    /// The counters.
    #[must_use]
    pub fn stats(&self) -> &PipelineStats {
        &self.stats
    }

    /// Number of live tracks.
    #[must_use]
    pub fn live_tracks(&self) -> usize {
        self.tracker.live_count()
    }

    fn consume(&mut self, record: RawRecord, out: &mut Vec<Output>) {
        let frame = match &record {
            RawRecord::Camera(f) => self.camera_frame(f),
            RawRecord::Radar(f) => self.radar_frame(f),
        };
        out.push(Output::Consumed(record));
        let Some(frame) = frame else { return };
        match self.tracker.process(&frame) {
            Ok(step) => {
                self.history
                    .record(&step.updated, self.footpoint.history_secs);
                if !step.updated.is_empty() {
                    out.push(Output::States {
                        t: step.t,
                        states: step.updated,
                    });
                }
                self.finalise_all(&step.finished, out);
            }
            Err(e) => {
                self.stats.tracker_errors += 1;
                tracing::warn!(error = %e, "tracker refused a frame");
            }
        }
        self.stats.tracker = *self.tracker.stats();
    }

    fn finalise_all(&mut self, finished: &[FinishedTrack], out: &mut Vec<Output>) {
        for track in finished {
            match finalise(track, &self.finalise) {
                Ok(mut t) => {
                    if let Some(m) = &self.map {
                        let e = trajx_map::enrich(&m.map, &mut t, &m.map_from_setup);
                        self.stats.lane_changes += e.lane_changes().count() as u64;
                        self.stats.off_map_samples += e.off_map.len() as u64;
                    }
                    self.stats.trajectories += 1;
                    out.push(Output::Trajectory(t));
                }
                Err(e) => {
                    self.stats.finalise_errors += 1;
                    tracing::warn!(error = %e, "finalisation refused a track");
                }
            }
        }
    }

    fn camera_frame(&mut self, f: &DetectionFrame) -> Option<SensorFrame> {
        let Some(site) = self.cameras.get(&f.sensor) else {
            self.stats.unknown_sensor += 1;
            return None;
        };
        let live = self.tracker.live_states();
        self.history.retain_live(&live);
        let (history, policy) = (&self.history, &self.footpoint);
        let (measurements, rejected) =
            site.measure_with(f, &live, policy, &|s| history.heading_of(s, policy));
        if rejected > 0 {
            *self
                .stats
                .rejected_measurements
                .entry(f.sensor.0)
                .or_default() += rejected;
        }
        Some(SensorFrame::Camera {
            t: f.t,
            sensor: f.sensor,
            measurements,
        })
    }

    fn radar_frame(&mut self, f: &RadarFrame) -> Option<SensorFrame> {
        let Some(site) = self.radars.get(&f.sensor) else {
            self.stats.unknown_sensor += 1;
            return None;
        };
        let (measurements, rejected) = site.measure(f);
        if rejected > 0 {
            *self
                .stats
                .rejected_measurements
                .entry(f.sensor.0)
                .or_default() += rejected;
        }
        Some(SensorFrame::Radar {
            t: f.t,
            sensor: f.sensor,
            measurements,
        })
    }
}
