//! The baseline IoU tracker of Bochinski et al. (2017) with OTVision's `t_miss_max` keep-alive.
//!
//! Per frame: detections scoring below `sigma_l` are dropped; then each live track, in turn,
//! takes the remaining detection with the highest IoU against its last box if that IoU is at
//! least `sigma_iou` (greedy, track by track, class ignored); detections nobody took start new
//! tracks. A track that is not matched lives on for up to `t_miss_max` consecutive missed
//! frames, then finishes. A finished track is *kept* if its best score reached `sigma_h` and it
//! has at least `t_min` detections ([`IouConfig::keeps`]).
//!
//! That is Bochinski et al.'s published rule, which the reference files of the crate tests
//! follow. OTVision's current code differs: a track that dies mid-clip is kept when its best
//! score reached `sigma_h` and its *frame span* (`last_frame - first_frame`) is at least
//! `t_min`, and every track still alive at the clip's end is kept unfiltered
//! ([`IouConfig::keeps_as_otvision`]); `trajx-rs track` applies that rule when it writes `.ottrk`.
//!
//! The order in which tracks pick is that of OpenTrafficCam's implementation (verified on its
//! test data, see the crate tests): tracks matched in the previous frame first (in their previous
//! order), then tracks alive but missed, then tracks created in the previous frame (in detection
//! order). Ties in IoU go to the detection that comes first in input order. Gaps are never
//! interpolated.

use serde::{Deserialize, Serialize};
use trajx_core::{CameraDetection, TrackId};

use crate::TrackError;
use crate::error::check_range;

/// Parameters of the IoU tracker. Defaults are OTVision's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IouConfig {
    /// Detections scoring below this are ignored, `[0, 1]` (default 0.27).
    pub sigma_l: f64,
    /// A kept track's best score must reach this, `[0, 1]` (default 0.42).
    pub sigma_h: f64,
    /// Minimum IoU between a track's last box and a detection to match, `[0, 1]` (default 0.38).
    pub sigma_iou: f64,
    /// Minimum number of detections of a kept track (default 5).
    pub t_min: usize,
    /// Consecutive missed frames a track survives; a track missed in more consecutive frames
    /// finishes (default 51).
    pub t_miss_max: usize,
}

impl Default for IouConfig {
    fn default() -> Self {
        Self {
            sigma_l: 0.27,
            sigma_h: 0.42,
            sigma_iou: 0.38,
            t_min: 5,
            t_miss_max: 51,
        }
    }
}

impl IouConfig {
    /// Checks every field.
    ///
    /// # Errors
    /// [`TrackError::InvalidConfig`] naming the first bad field.
    pub fn validate(&self) -> Result<(), TrackError> {
        check_range("sigma_l", self.sigma_l, 0.0, 1.0, "must lie in [0, 1]")?;
        check_range("sigma_h", self.sigma_h, 0.0, 1.0, "must lie in [0, 1]")?;
        check_range("sigma_iou", self.sigma_iou, 0.0, 1.0, "must lie in [0, 1]")?;
        Ok(())
    }

    /// The published keep rule (Bochinski et al. 2017): best score `>= sigma_h` and at least
    /// `t_min` detections.
    #[must_use]
    pub fn keeps(&self, track: &IouTrack) -> bool {
        track.max_score >= self.sigma_h && track.hits.len() >= self.t_min
    }

    /// OTVision's keep rule for a track that ended by misses (its `tracker_plugin_iou.py`):
    /// best score `>= sigma_h` and frame span `last_frame - first_frame >= t_min`. OTVision
    /// keeps the tracks still alive at the end of a clip without this test.
    #[must_use]
    pub fn keeps_as_otvision(&self, track: &IouTrack) -> bool {
        let span_frames = match (track.hits.first(), track.hits.last()) {
            (Some(a), Some(b)) => b.frame.saturating_sub(a.frame),
            _ => 0,
        };
        track.max_score >= self.sigma_h
            && span_frames >= u64::try_from(self.t_min).unwrap_or(u64::MAX)
    }
}

/// One detection assigned to an IoU track.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IouHit {
    /// The frame number it came from (as passed to [`IouTracker::process`]).
    pub frame: u64,
    /// Its index in that frame's detection slice.
    pub index: usize,
    /// The detection.
    pub detection: CameraDetection,
}

/// A track of the IoU tracker.
#[derive(Debug, Clone, PartialEq)]
pub struct IouTrack {
    /// Id, in creation order from 1.
    pub id: TrackId,
    /// Its detections, in frame order.
    pub hits: Vec<IouHit>,
    /// The best detection score.
    pub max_score: f64,
    /// Consecutive frames missed so far.
    pub missed_frames: usize,
}

/// The streaming IoU tracker.
#[derive(Debug, Clone)]
pub struct IouTracker {
    cfg: IouConfig,
    /// Live tracks in matching order.
    active: Vec<IouTrack>,
    next_id: u64,
}

impl IouTracker {
    /// A tracker with the given parameters.
    ///
    /// # Errors
    /// [`TrackError::InvalidConfig`] from [`IouConfig::validate`].
    pub fn new(cfg: IouConfig) -> Result<Self, TrackError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            active: Vec::new(),
            next_id: 1,
        })
    }

    /// The parameters.
    #[must_use]
    pub fn config(&self) -> &IouConfig {
        &self.cfg
    }

    /// The live tracks, in matching order.
    #[must_use]
    pub fn active(&self) -> &[IouTrack] {
        &self.active
    }

    /// Processes one frame; returns the tracks that finished at it (all of them, before the
    /// `sigma_h` / `t_min` filter: apply [`IouConfig::keeps`] to get the published output).
    /// Detections with a non-finite score are treated as below `sigma_l`.
    pub fn process(&mut self, frame: u64, detections: &[CameraDetection]) -> Vec<IouTrack> {
        let mut dets: Vec<usize> = (0..detections.len())
            .filter(|&i| detections[i].score >= self.cfg.sigma_l)
            .collect();
        let mut updated = Vec::with_capacity(self.active.len());
        let mut saved = Vec::new();
        let mut finished = Vec::new();
        for mut track in std::mem::take(&mut self.active) {
            let mut best: Option<(usize, f64)> = None;
            if let Some(last) = track.hits.last() {
                for (pos, &i) in dets.iter().enumerate() {
                    let iou = last.detection.bbox.iou(&detections[i].bbox);
                    // strictly greater: ties go to the earlier detection
                    if best.is_none_or(|(_, b)| iou > b) {
                        best = Some((pos, iou));
                    }
                }
            }
            match best {
                Some((pos, iou)) if iou >= self.cfg.sigma_iou => {
                    let i = dets.remove(pos);
                    let d = detections[i];
                    track.max_score = track.max_score.max(d.score);
                    track.hits.push(IouHit {
                        frame,
                        index: i,
                        detection: d,
                    });
                    track.missed_frames = 0;
                    updated.push(track);
                }
                _ => {
                    track.missed_frames += 1;
                    if track.missed_frames <= self.cfg.t_miss_max {
                        saved.push(track);
                    } else {
                        finished.push(track);
                    }
                }
            }
        }
        let mut created = Vec::with_capacity(dets.len());
        for i in dets {
            let d = detections[i];
            created.push(IouTrack {
                id: TrackId(self.next_id),
                hits: vec![IouHit {
                    frame,
                    index: i,
                    detection: d,
                }],
                max_score: d.score,
                missed_frames: 0,
            });
            self.next_id += 1;
        }
        updated.append(&mut saved);
        updated.append(&mut created);
        self.active = updated;
        finished
    }

    /// Finishes every live track (end of input), in matching order, unfiltered.
    pub fn finish_all(&mut self) -> Vec<IouTrack> {
        std::mem::take(&mut self.active)
    }
}

/// Runs the tracker over a whole sequence of frames `(frame number, detections)`; returns every
/// track (unfiltered), ordered by id.
///
/// # Errors
/// [`TrackError::InvalidConfig`] from [`IouConfig::validate`].
pub fn track_iou<'a, I>(cfg: IouConfig, frames: I) -> Result<Vec<IouTrack>, TrackError>
where
    I: IntoIterator<Item = (u64, &'a [CameraDetection])>,
{
    let mut tracker = IouTracker::new(cfg)?;
    let mut all = Vec::new();
    for (frame, dets) in frames {
        all.extend(tracker.process(frame, dets));
    }
    all.extend(tracker.finish_all());
    all.sort_by_key(|t| t.id);
    Ok(all)
}

#[cfg(test)]
mod tests {
    use super::*;
    use trajx_core::{BBox, ObjectClass, SensorId, Timestamp};

    fn det(x: f64, score: f64) -> CameraDetection {
        CameraDetection {
            t: Timestamp::EPOCH,
            sensor: SensorId(0),
            bbox: BBox::new(x, 0.0, x + 10.0, 10.0).unwrap(),
            class: ObjectClass::Car,
            score,
        }
    }

    #[test]
    fn keep_alive_bridges_exactly_t_miss_max_frames() {
        let cfg = IouConfig {
            t_miss_max: 2,
            t_min: 1,
            ..IouConfig::default()
        };
        let mut tr = IouTracker::new(cfg).unwrap();
        assert!(tr.process(0, &[det(0.0, 0.9)]).is_empty());
        assert!(tr.process(1, &[]).is_empty());
        assert!(tr.process(2, &[]).is_empty());
        assert!(tr.process(3, &[det(1.0, 0.9)]).is_empty());
        assert_eq!(tr.active().len(), 1);
        assert_eq!(tr.active()[0].hits.len(), 2);
        tr.process(4, &[]);
        tr.process(5, &[]);
        let done = tr.process(6, &[]);
        assert_eq!(done.len(), 1);
        assert!(cfg.keeps(&done[0]));
    }

    #[test]
    fn otvision_keeps_by_frame_span_where_the_paper_counts_detections() {
        let cfg = IouConfig {
            t_miss_max: 2,
            t_min: 3,
            ..IouConfig::default()
        };
        let mut tr = IouTracker::new(cfg).unwrap();
        // two detections three frames apart: span 3 >= t_min, but only 2 hits < t_min
        tr.process(0, &[det(0.0, 0.9)]);
        tr.process(1, &[]);
        tr.process(2, &[]);
        tr.process(3, &[det(1.0, 0.9)]);
        let done = tr.finish_all();
        assert_eq!(done.len(), 1);
        assert!(cfg.keeps_as_otvision(&done[0]));
        assert!(!cfg.keeps(&done[0]));
        // a low best score fails both
        let weak = IouTrack {
            max_score: 0.0,
            ..done[0].clone()
        };
        assert!(!cfg.keeps_as_otvision(&weak));
    }

    #[test]
    fn low_scores_are_ignored_and_ties_go_to_the_first() {
        let mut tr = IouTracker::new(IouConfig::default()).unwrap();
        tr.process(0, &[det(0.0, 0.9), det(100.0, 0.1)]);
        assert_eq!(tr.active().len(), 1);
        // two identical boxes: the first one wins, the second starts a track
        tr.process(1, &[det(0.0, 0.5), det(0.0, 0.6)]);
        assert_eq!(tr.active()[0].hits[1].index, 0);
        assert_eq!(tr.active()[1].hits[0].index, 1);
    }

    #[test]
    fn bad_config_names_the_field() {
        let e = IouTracker::new(IouConfig {
            sigma_iou: 1.5,
            ..IouConfig::default()
        })
        .unwrap_err();
        assert!(matches!(
            e,
            TrackError::InvalidConfig {
                field: "sigma_iou",
                ..
            }
        ));
    }
}
