//! Multi-object-tracking metrics: CLEAR MOT (MOTA, MOTP, FP, FN, ID switches, fragmentations,
//! mostly tracked / partially tracked / mostly lost) and the identity measures IDF1, IDP, IDR.
//!
//! The event logic reproduces py-motmetrics 1.4 (`MOTAccumulator.update`) so that the numbers can
//! be compared with that reference implementation one to one:
//!
//! 1. per frame, a ground-truth object keeps the hypothesis it was last matched to whenever the
//!    pair is still admissible (IoU at least the threshold, or distance at most the threshold);
//! 2. the remaining objects and hypotheses are paired by an optimal assignment
//!    ([`crate::assign::linear_sum_assignment`], our own Hungarian solver) of the distances
//!    (`1 - IoU` for boxes, metres for road points); a pair whose object was last matched to a
//!    different hypothesis is an ID switch (py-motmetrics' `max_switch_time` is infinite);
//! 3. unpaired objects are misses (FN), unpaired hypotheses false positives.
//!
//! MOTP is the mean distance of the matched pairs, so for IoU matching it is `1 - IoU` (as
//! py-motmetrics reports it), for distance matching metres. Ratios whose denominator is zero are
//! NaN, like py-motmetrics' `quiet_divide`.
//!
//! The identity measures use the global min-cost assignment of object ids to hypothesis ids over
//! the whole sequence (Ristani et al. 2016), where a pair scores a true positive in every frame in
//! which both are present and admissible.
//!
//! Frame keys are plain `i64`: MOTChallenge frame numbers, or timestamps in nanoseconds when
//! sequences are built from [`Trajectory`]s.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::Path;

use serde::{Deserialize, Serialize};
use trajx_core::{BBox, Timestamp, Trajectory};

use crate::assign::{CostMatrix, linear_sum_assignment};

/// Errors of the MOT module.
#[derive(Debug, thiserror::Error)]
pub enum MotError {
    /// The file could not be read.
    #[error("cannot read MOTChallenge file {path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A line of a MOTChallenge file is malformed.
    #[error("MOTChallenge line {line}: {reason} (text: {text:?})")]
    Parse {
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        reason: String,
        /// The offending line.
        text: String,
    },
    /// IoU matching was asked for but an entry carries no box.
    #[error("frame {frame}: id {id} has no bounding box, but the matching is by IoU")]
    MissingBox {
        /// Frame key.
        frame: i64,
        /// Object or hypothesis id.
        id: u64,
    },
    /// Distance matching was asked for but an entry carries no road point.
    #[error("frame {frame}: id {id} has no road point, but the matching is by distance")]
    MissingPoint {
        /// Frame key.
        frame: i64,
        /// Object or hypothesis id.
        id: u64,
    },
    /// A matching threshold that is not usable.
    #[error("invalid matching threshold {value}: {reason}")]
    BadThreshold {
        /// The threshold.
        value: f64,
        /// Why it is rejected.
        reason: &'static str,
    },
}

/// One ground-truth object or tracker hypothesis in one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MotObject {
    /// Object or hypothesis id.
    pub id: u64,
    /// Image box, pixels (for IoU matching).
    pub bbox: Option<BBox>,
    /// Road point `[x, y]`, metres (for distance matching).
    pub point_m: Option<[f64; 2]>,
    /// Confidence column of the file (1 when unknown).
    pub confidence: f64,
}

/// A sequence of frames, each with its objects (ground truth) or hypotheses (tracker output).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MotSequence {
    frames: BTreeMap<i64, Vec<MotObject>>,
}

impl MotSequence {
    /// An empty sequence.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds an entry to frame `frame` (frames keep insertion order within themselves).
    pub fn push(&mut self, frame: i64, object: MotObject) {
        self.frames.entry(frame).or_default().push(object);
    }

    /// The frames, in key order.
    #[must_use]
    pub fn frames(&self) -> &BTreeMap<i64, Vec<MotObject>> {
        &self.frames
    }

    /// Total number of entries over all frames.
    #[must_use]
    pub fn num_entries(&self) -> usize {
        self.frames.values().map(Vec::len).sum()
    }

    /// Samples trajectories at the given times into a sequence of road points (frame key = the
    /// time in nanoseconds, id = the track id). A trajectory contributes to a frame when the time
    /// lies within its span ([`Trajectory::interpolate`]). Use the same `times` for ground truth
    /// and tracker output, then [`evaluate`] with [`Matching::Distance`].
    #[must_use]
    pub fn from_trajectories(trajectories: &[Trajectory], times: &[Timestamp]) -> Self {
        let mut seq = Self::new();
        for &t in times {
            for tr in trajectories {
                if let Some(p) = tr.interpolate(t) {
                    seq.push(
                        t.as_nanos(),
                        MotObject {
                            id: tr.track_id.0,
                            bbox: None,
                            point_m: Some(p.position_m),
                            confidence: 1.0,
                        },
                    );
                }
            }
        }
        seq
    }
}

/// How MOTChallenge text is read.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct MotChallengeOptions {
    /// Subtract 1 from `bb_left` and `bb_top` (the files use MATLAB's 1-based pixels;
    /// py-motmetrics' loader does this). Default true.
    pub matlab_shift: bool,
    /// Rows with a confidence below this are dropped (py-motmetrics' `min_confidence`, default
    /// -1, i.e. nothing is dropped; use 1 for MOTChallenge ground truth with ignore flags).
    pub min_confidence: f64,
    /// Read the world coordinates (columns 8 and 9, MOT 3-D layout) as the road point, metres.
    /// Default false (the 2-D layout fills them with -1).
    pub world_points: bool,
}

impl Default for MotChallengeOptions {
    fn default() -> Self {
        Self {
            matlab_shift: true,
            min_confidence: -1.0,
            world_points: false,
        }
    }
}

/// Parses MOTChallenge text: `frame, id, bb_left, bb_top, bb_width, bb_height, conf, x, y, z`
/// separated by commas, tabs or spaces (at least the first six fields). Blank lines and lines
/// starting with `#` are skipped; any other malformed line is an error naming it.
///
/// # Errors
/// [`MotError::Parse`] for a malformed line.
pub fn parse_motchallenge(text: &str, opts: &MotChallengeOptions) -> Result<MotSequence, MotError> {
    let mut seq = MotSequence::new();
    for (idx, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let err = |reason: String| MotError::Parse {
            line: idx + 1,
            reason,
            text: raw.to_string(),
        };
        let fields: Vec<&str> = line
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|s| !s.is_empty())
            .collect();
        if fields.len() < 6 {
            return Err(err(format!("{} fields, need at least 6", fields.len())));
        }
        let num = |i: usize| -> Result<f64, MotError> {
            fields
                .get(i)
                .ok_or_else(|| err(format!("field {} missing", i + 1)))?
                .parse::<f64>()
                .map_err(|e| err(format!("field {}: {e}", i + 1)))
        };
        let frame_f = num(0)?;
        let id_f = num(1)?;
        if frame_f.fract() != 0.0 || !frame_f.is_finite() {
            return Err(err(format!("frame {frame_f} is not an integer")));
        }
        if id_f.fract() != 0.0 || id_f < 0.0 || !id_f.is_finite() {
            return Err(err(format!("id {id_f} is not a non-negative integer")));
        }
        let shift = if opts.matlab_shift { 1.0 } else { 0.0 };
        let (x, y, w, h) = (num(2)? - shift, num(3)? - shift, num(4)?, num(5)?);
        let confidence = if fields.len() > 6 { num(6)? } else { 1.0 };
        if confidence < opts.min_confidence {
            continue;
        }
        let bbox = BBox::new(x, y, x + w, y + h).map_err(|e| err(format!("box: {e}")))?;
        let point_m = if opts.world_points && fields.len() > 8 {
            Some([num(7)?, num(8)?])
        } else {
            None
        };
        seq.push(
            frame_f as i64,
            MotObject {
                id: id_f as u64,
                bbox: Some(bbox),
                point_m,
                confidence,
            },
        );
    }
    Ok(seq)
}

/// Reads a MOTChallenge text file; see [`parse_motchallenge`].
///
/// # Errors
/// [`MotError::Io`] when unreadable, [`MotError::Parse`] for a malformed line.
pub fn read_motchallenge(
    path: impl AsRef<Path>,
    opts: &MotChallengeOptions,
) -> Result<MotSequence, MotError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| MotError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_motchallenge(&text, opts)
}

/// How ground truth and hypotheses are paired in a frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Matching {
    /// Image boxes; admissible when `IoU >= min_iou`; distance `1 - IoU`.
    Iou {
        /// Minimum IoU for a pair (MOTChallenge: 0.5).
        min_iou: f64,
    },
    /// Road points; admissible when the Euclidean distance is at most `max_distance_m`;
    /// distance in metres.
    Distance {
        /// Maximum distance for a pair, metres.
        max_distance_m: f64,
    },
}

impl Matching {
    fn validate(self) -> Result<(), MotError> {
        match self {
            Self::Iou { min_iou } if !(0.0..=1.0).contains(&min_iou) => {
                Err(MotError::BadThreshold {
                    value: min_iou,
                    reason: "min_iou must lie in [0, 1]",
                })
            }
            Self::Distance { max_distance_m }
                if max_distance_m.is_nan() || max_distance_m < 0.0 =>
            {
                Err(MotError::BadThreshold {
                    value: max_distance_m,
                    reason: "max_distance_m must be a non-negative number",
                })
            }
            _ => Ok(()),
        }
    }

    /// Distance of a pair, NaN when not admissible.
    fn distance(self, frame: i64, o: &MotObject, h: &MotObject) -> Result<f64, MotError> {
        match self {
            Self::Iou { min_iou } => {
                let a = o.bbox.ok_or(MotError::MissingBox { frame, id: o.id })?;
                let b = h.bbox.ok_or(MotError::MissingBox { frame, id: h.id })?;
                let d = 1.0 - a.iou(&b);
                // py-motmetrics: NaN where 1 - IoU > 1 - min_iou.
                Ok(if d > 1.0 - min_iou { f64::NAN } else { d })
            }
            Self::Distance { max_distance_m } => {
                let a = o
                    .point_m
                    .ok_or(MotError::MissingPoint { frame, id: o.id })?;
                let b = h
                    .point_m
                    .ok_or(MotError::MissingPoint { frame, id: h.id })?;
                let d2 = (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2);
                Ok(if d2 > max_distance_m * max_distance_m {
                    f64::NAN
                } else {
                    d2.sqrt()
                })
            }
        }
    }
}

/// What happened to an object or hypothesis in a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// Object matched to the same hypothesis as before (or for the first time).
    Match,
    /// Object matched to a different hypothesis than before.
    Switch,
    /// Object not matched.
    Miss,
    /// Hypothesis not matched.
    FalsePositive,
}

/// One event of the accumulator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MotEvent {
    /// Frame key.
    pub frame: i64,
    /// What happened.
    pub kind: EventKind,
    /// The object (none for false positives).
    pub object: Option<u64>,
    /// The hypothesis (none for misses).
    pub hypothesis: Option<u64>,
    /// Distance of the pair (NaN unless matched).
    pub distance: f64,
}

/// Frame-by-frame event generation (py-motmetrics' `MOTAccumulator`).
#[derive(Debug, Clone, Default)]
pub struct MotAccumulator {
    events: Vec<MotEvent>,
    /// Admissible (object, hypothesis) pairs per frame, for the identity measures.
    raw_pairs: HashMap<(u64, u64), usize>,
    /// Frames each object / hypothesis appears in.
    object_frames: HashMap<u64, HashSet<i64>>,
    hypothesis_frames: HashMap<u64, HashSet<i64>>,
    last_hyp: HashMap<u64, u64>,
    last_obj_of_hyp: HashMap<u64, u64>,
    matched_objects: HashSet<u64>,
    matched_hyps: HashSet<u64>,
    num_transfer: usize,
    num_ascend: usize,
    num_migrate: usize,
}

impl MotAccumulator {
    /// An empty accumulator.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// The events so far.
    #[must_use]
    pub fn events(&self) -> &[MotEvent] {
        &self.events
    }

    /// Adds one frame: object ids, hypothesis ids and the `objects x hypotheses` distances
    /// (NaN = not admissible). Frames must come in increasing key order.
    pub fn update(&mut self, frame: i64, objects: &[u64], hyps: &[u64], dists: &CostMatrix) {
        let (no, nh) = (objects.len(), hyps.len());
        for &o in objects {
            self.object_frames.entry(o).or_default().insert(frame);
        }
        for &h in hyps {
            self.hypothesis_frames.entry(h).or_default().insert(frame);
        }
        for (i, &o) in objects.iter().enumerate() {
            for (j, &h) in hyps.iter().enumerate() {
                if dists.get(i, j).is_finite() {
                    *self.raw_pairs.entry((o, h)).or_default() += 1;
                }
            }
        }
        let mut o_done = vec![false; no];
        let mut h_done = vec![false; nh];
        if no > 0 && nh > 0 {
            // 1. Keep established pairs.
            for (i, &o) in objects.iter().enumerate() {
                let Some(&hprev) = self.last_hyp.get(&o) else {
                    continue;
                };
                let Some(j) = (0..nh).find(|&j| !h_done[j] && hyps[j] == hprev) else {
                    continue;
                };
                let d = dists.get(i, j);
                if d.is_finite() {
                    o_done[i] = true;
                    h_done[j] = true;
                    self.events.push(MotEvent {
                        frame,
                        kind: EventKind::Match,
                        object: Some(o),
                        hypothesis: Some(hyps[j]),
                        distance: d,
                    });
                    self.matched_objects.insert(o);
                    self.matched_hyps.insert(hyps[j]);
                }
            }
            // 2. Optimal assignment of the rest.
            let mut rest = dists.clone();
            for (i, &od) in o_done.iter().enumerate() {
                for (j, &hd) in h_done.iter().enumerate() {
                    if od || hd {
                        rest.set(i, j, f64::NAN);
                    }
                }
            }
            for (i, j) in linear_sum_assignment(&rest) {
                let (o, h) = (objects[i], hyps[j]);
                let d = rest.get(i, j);
                let is_switch = self.last_hyp.get(&o).is_some_and(|&prev| prev != h);
                if is_switch && !self.matched_hyps.contains(&h) {
                    self.num_ascend += 1;
                }
                if self.last_obj_of_hyp.get(&h).is_some_and(|&prev| prev != o) {
                    if !self.matched_objects.contains(&o) {
                        self.num_migrate += 1;
                    }
                    self.num_transfer += 1;
                }
                self.events.push(MotEvent {
                    frame,
                    kind: if is_switch {
                        EventKind::Switch
                    } else {
                        EventKind::Match
                    },
                    object: Some(o),
                    hypothesis: Some(h),
                    distance: d,
                });
                self.matched_objects.insert(o);
                self.matched_hyps.insert(h);
                o_done[i] = true;
                h_done[j] = true;
                self.last_hyp.insert(o, h);
                self.last_obj_of_hyp.insert(h, o);
            }
        }
        // 3. Misses, 4. false positives.
        for (i, &o) in objects.iter().enumerate() {
            if !o_done[i] {
                self.events.push(MotEvent {
                    frame,
                    kind: EventKind::Miss,
                    object: Some(o),
                    hypothesis: None,
                    distance: f64::NAN,
                });
            }
        }
        for (j, &h) in hyps.iter().enumerate() {
            if !h_done[j] {
                self.events.push(MotEvent {
                    frame,
                    kind: EventKind::FalsePositive,
                    object: None,
                    hypothesis: Some(h),
                    distance: f64::NAN,
                });
            }
        }
    }

    /// The metrics of everything accumulated.
    #[must_use]
    pub fn summary(&self) -> MotSummary {
        let mut s = MotSummary::default();
        let mut obj_freq: BTreeMap<u64, usize> = BTreeMap::new();
        let mut obj_tracked: BTreeMap<u64, usize> = BTreeMap::new();
        let mut per_object: BTreeMap<u64, Vec<bool>> = BTreeMap::new(); // true = tracked
        let mut dist_sum = 0.0;
        let mut frames = HashSet::new();
        let mut unique_hyps = HashSet::new();
        for e in &self.events {
            frames.insert(e.frame);
            if let Some(h) = e.hypothesis {
                unique_hyps.insert(h);
            }
            match e.kind {
                EventKind::Match | EventKind::Switch => {
                    if e.kind == EventKind::Match {
                        s.num_matches += 1;
                    } else {
                        s.num_switches += 1;
                    }
                    dist_sum += e.distance;
                    if let Some(o) = e.object {
                        *obj_freq.entry(o).or_default() += 1;
                        *obj_tracked.entry(o).or_default() += 1;
                        per_object.entry(o).or_default().push(true);
                    }
                }
                EventKind::Miss => {
                    s.num_misses += 1;
                    if let Some(o) = e.object {
                        *obj_freq.entry(o).or_default() += 1;
                        per_object.entry(o).or_default().push(false);
                    }
                }
                EventKind::FalsePositive => s.num_false_positives += 1,
            }
        }
        s.num_frames = frames.len();
        s.num_unique_objects = obj_freq.len();
        s.num_unique_hypotheses = unique_hyps.len();
        s.num_detections = s.num_matches + s.num_switches;
        s.num_objects = s.num_detections + s.num_misses;
        s.num_predictions = s.num_detections + s.num_false_positives;
        s.num_transfer = self.num_transfer;
        s.num_ascend = self.num_ascend;
        s.num_migrate = self.num_migrate;
        for (o, &f) in &obj_freq {
            let ratio = obj_tracked.get(o).copied().unwrap_or(0) as f64 / f as f64;
            if ratio >= 0.8 {
                s.mostly_tracked += 1;
            } else if ratio >= 0.2 {
                s.partially_tracked += 1;
            } else {
                s.mostly_lost += 1;
            }
        }
        for states in per_object.values() {
            let (Some(first), Some(last)) = (
                states.iter().position(|&t| t),
                states.iter().rposition(|&t| t),
            ) else {
                continue;
            };
            s.num_fragmentations += states[first..=last]
                .windows(2)
                .filter(|w| w[0] && !w[1])
                .count();
        }
        let (idfp, idfn) = self.identity_errors();
        s.idfp = idfp;
        s.idfn = idfn;
        s.idtp = s.num_objects.saturating_sub(idfn);
        let div = |a: f64, b: f64| if b == 0.0 { f64::NAN } else { a / b };
        {
            let f = |v: usize| v as f64;
            s.motp = div(dist_sum, f(s.num_detections));
            s.mota = 1.0
                - div(
                    f(s.num_misses + s.num_switches + s.num_false_positives),
                    f(s.num_objects),
                );
            s.recall = div(f(s.num_detections), f(s.num_objects));
            s.precision = div(
                f(s.num_detections),
                f(s.num_detections + s.num_false_positives),
            );
            s.idp = div(f(s.idtp), f(s.idtp + s.idfp));
            s.idr = div(f(s.idtp), f(s.idtp + s.idfn));
            s.idf1 = div(2.0 * f(s.idtp), f(s.num_objects + s.num_predictions));
        }
        s
    }

    /// `(IDFP, IDFN)` of the global id assignment (py-motmetrics' `id_global_assignment`).
    fn identity_errors(&self) -> (usize, usize) {
        let oids: Vec<u64> = {
            let mut v: Vec<u64> = self.object_frames.keys().copied().collect();
            v.sort_unstable();
            v
        };
        let hids: Vec<u64> = {
            let mut v: Vec<u64> = self.hypothesis_frames.keys().copied().collect();
            v.sort_unstable();
            v
        };
        let (no, nh) = (oids.len(), hids.len());
        let n = no + nh;
        if n == 0 {
            return (0, 0);
        }
        let oc: Vec<f64> = oids
            .iter()
            .map(|o| self.object_frames.get(o).map_or(0, HashSet::len) as f64)
            .collect();
        let hc: Vec<f64> = hids
            .iter()
            .map(|h| self.hypothesis_frames.get(h).map_or(0, HashSet::len) as f64)
            .collect();
        let mut fp = CostMatrix::from_row_major(n, n, vec![0.0; n * n])
            .unwrap_or_else(|| CostMatrix::forbidden(n, n));
        let mut fnm = fp.clone();
        for r in no..n {
            for c in 0..nh {
                fp.set(r, c, f64::NAN);
            }
        }
        for r in 0..no {
            for c in nh..n {
                fnm.set(r, c, f64::NAN);
            }
        }
        for (r, &count) in oc.iter().enumerate() {
            for c in 0..nh {
                fnm.set(r, c, count);
            }
            fnm.set(r, nh + r, count);
        }
        for (c, &count) in hc.iter().enumerate() {
            for r in 0..no {
                fp.set(r, c, count);
            }
            fp.set(c + no, c, count);
        }
        let oidx: HashMap<u64, usize> = oids.iter().enumerate().map(|(i, &o)| (o, i)).collect();
        let hidx: HashMap<u64, usize> = hids.iter().enumerate().map(|(i, &h)| (h, i)).collect();
        for (&(o, h), &ex) in &self.raw_pairs {
            if let (Some(&r), Some(&c)) = (oidx.get(&o), hidx.get(&h)) {
                let ex = ex as f64;
                fp.set(r, c, fp.get(r, c) - ex);
                fnm.set(r, c, fnm.get(r, c) - ex);
            }
        }
        let mut costs = CostMatrix::forbidden(n, n);
        for r in 0..n {
            for c in 0..n {
                costs.set(r, c, fp.get(r, c) + fnm.get(r, c));
            }
        }
        let (mut sum_fp, mut sum_fn) = (0.0, 0.0);
        for (r, c) in linear_sum_assignment(&costs) {
            sum_fp += fp.get(r, c);
            sum_fn += fnm.get(r, c);
        }
        (
            sum_fp.round().max(0.0) as usize,
            sum_fn.round().max(0.0) as usize,
        )
    }
}

/// The metrics of one evaluation. Counts are exact; ratios NaN when undefined.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MotSummary {
    /// Frames seen (in ground truth or output).
    pub num_frames: usize,
    /// Distinct ground-truth ids.
    pub num_unique_objects: usize,
    /// Distinct hypothesis ids.
    pub num_unique_hypotheses: usize,
    /// Ground-truth entries over all frames.
    pub num_objects: usize,
    /// Hypothesis entries over all frames.
    pub num_predictions: usize,
    /// Matches that kept their id.
    pub num_matches: usize,
    /// Matches and switches.
    pub num_detections: usize,
    /// Identity switches.
    pub num_switches: usize,
    /// Unmatched hypotheses (FP).
    pub num_false_positives: usize,
    /// Unmatched objects (FN).
    pub num_misses: usize,
    /// Interruptions of an object's tracking (tracked -> missed within its tracked span).
    pub num_fragmentations: usize,
    /// Switches to a hypothesis that was matched to another object before (py-motmetrics).
    pub num_transfer: usize,
    /// Switches to a hypothesis never matched before (py-motmetrics).
    pub num_ascend: usize,
    /// Transfers to an object never matched before (py-motmetrics).
    pub num_migrate: usize,
    /// Objects tracked for at least 80 % of their frames.
    pub mostly_tracked: usize,
    /// Objects tracked for 20 % up to 80 % of their frames.
    pub partially_tracked: usize,
    /// Objects tracked for less than 20 % of their frames.
    pub mostly_lost: usize,
    /// `1 - (FN + IDSW + FP) / objects`.
    pub mota: f64,
    /// Mean distance of matched pairs: `1 - IoU` for boxes, metres for road points.
    pub motp: f64,
    /// `detections / objects`.
    pub recall: f64,
    /// `detections / (detections + FP)`.
    pub precision: f64,
    /// Identity true positives.
    pub idtp: usize,
    /// Identity false positives.
    pub idfp: usize,
    /// Identity false negatives.
    pub idfn: usize,
    /// Identity precision.
    pub idp: f64,
    /// Identity recall.
    pub idr: f64,
    /// Identity F1.
    pub idf1: f64,
}

/// Evaluates a tracker output against ground truth over every frame present in either.
///
/// # Errors
/// [`MotError::BadThreshold`] for an unusable threshold, [`MotError::MissingBox`] /
/// [`MotError::MissingPoint`] when an entry lacks what the matching needs.
pub fn evaluate(
    gt: &MotSequence,
    test: &MotSequence,
    matching: Matching,
) -> Result<MotSummary, MotError> {
    Ok(accumulate(gt, test, matching)?.summary())
}

/// Like [`evaluate`] but returns the accumulator, for the events.
///
/// # Errors
/// As [`evaluate`].
pub fn accumulate(
    gt: &MotSequence,
    test: &MotSequence,
    matching: Matching,
) -> Result<MotAccumulator, MotError> {
    matching.validate()?;
    let mut acc = MotAccumulator::new();
    let keys: std::collections::BTreeSet<i64> = gt
        .frames
        .keys()
        .chain(test.frames.keys())
        .copied()
        .collect();
    let empty = Vec::new();
    for frame in keys {
        let objs = gt.frames.get(&frame).unwrap_or(&empty);
        let hyps = test.frames.get(&frame).unwrap_or(&empty);
        let mut d = CostMatrix::forbidden(objs.len(), hyps.len());
        for (i, o) in objs.iter().enumerate() {
            for (j, h) in hyps.iter().enumerate() {
                d.set(i, j, matching.distance(frame, o, h)?);
            }
        }
        let oids: Vec<u64> = objs.iter().map(|o| o.id).collect();
        let hids: Vec<u64> = hyps.iter().map(|h| h.id).collect();
        acc.update(frame, &oids, &hids, &d);
    }
    Ok(acc)
}

/// HOTA (Luiten et al., IJCV 2021) for one sequence, as TrackEval computes it.
///
/// Per localisation threshold `alpha` in `0.05, 0.10, ..., 0.95`: detections are matched per
/// frame by an optimal assignment maximising `similarity x global alignment` (our
/// [`linear_sum_assignment`]); pairs with similarity at least `alpha` count. The similarity is
/// the IoU for [`Matching::Iou`] (its `min_iou` is not used: HOTA integrates over thresholds)
/// and `max(0, 1 - distance / max_distance_m)` for [`Matching::Distance`].
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct HotaSummary {
    /// The thresholds `alpha`.
    pub alphas: Vec<f64>,
    /// HOTA per threshold.
    pub hota: Vec<f64>,
    /// Detection accuracy per threshold.
    pub det_a: Vec<f64>,
    /// Association accuracy per threshold.
    pub ass_a: Vec<f64>,
    /// Detection recall per threshold.
    pub det_re: Vec<f64>,
    /// Detection precision per threshold.
    pub det_pr: Vec<f64>,
    /// Association recall per threshold.
    pub ass_re: Vec<f64>,
    /// Association precision per threshold.
    pub ass_pr: Vec<f64>,
    /// Localisation accuracy per threshold.
    pub loc_a: Vec<f64>,
    /// True positives per threshold.
    pub tp: Vec<usize>,
    /// False negatives per threshold.
    pub fn_: Vec<usize>,
    /// False positives per threshold.
    pub fp: Vec<usize>,
    /// Mean of HOTA over the thresholds (the headline number).
    pub hota_mean: f64,
    /// Mean of DetA over the thresholds.
    pub det_a_mean: f64,
    /// Mean of AssA over the thresholds.
    pub ass_a_mean: f64,
    /// Mean of LocA over the thresholds.
    pub loc_a_mean: f64,
}

fn similarity(
    matching: Matching,
    frame: i64,
    o: &MotObject,
    h: &MotObject,
) -> Result<f64, MotError> {
    match matching {
        Matching::Iou { .. } => {
            let a = o.bbox.ok_or(MotError::MissingBox { frame, id: o.id })?;
            let b = h.bbox.ok_or(MotError::MissingBox { frame, id: h.id })?;
            Ok(a.iou(&b))
        }
        Matching::Distance { max_distance_m } => {
            let a = o
                .point_m
                .ok_or(MotError::MissingPoint { frame, id: o.id })?;
            let b = h
                .point_m
                .ok_or(MotError::MissingPoint { frame, id: h.id })?;
            let d = (a[0] - b[0]).hypot(a[1] - b[1]);
            Ok(if max_distance_m > 0.0 {
                (1.0 - d / max_distance_m).max(0.0)
            } else {
                f64::from(u8::from(d == 0.0))
            })
        }
    }
}

/// HOTA of a tracker output against ground truth; see [`HotaSummary`].
///
/// # Errors
/// As [`evaluate`].
pub fn hota(
    gt: &MotSequence,
    test: &MotSequence,
    matching: Matching,
) -> Result<HotaSummary, MotError> {
    matching.validate()?;
    let alphas: Vec<f64> = (1..=19).map(|k| f64::from(k) * 0.05).collect();
    let na = alphas.len();
    let index = |seq: &MotSequence| {
        let mut ids: Vec<u64> = seq.frames.values().flatten().map(|o| o.id).collect();
        ids.sort_unstable();
        ids.dedup();
        ids.into_iter()
            .enumerate()
            .map(|(i, id)| (id, i))
            .collect::<HashMap<u64, usize>>()
    };
    let (gidx, tidx) = (index(gt), index(test));
    let (ng, nt) = (gidx.len(), tidx.len());
    let mut out = HotaSummary {
        alphas: alphas.clone(),
        ..HotaSummary::default()
    };
    let keys: std::collections::BTreeSet<i64> = gt
        .frames
        .keys()
        .chain(test.frames.keys())
        .copied()
        .collect();
    let empty = Vec::new();
    // Per frame: gt indices, tracker indices, similarity matrix.
    let mut frames = Vec::with_capacity(keys.len());
    for f in keys {
        let objs = gt.frames.get(&f).unwrap_or(&empty);
        let hyps = test.frames.get(&f).unwrap_or(&empty);
        let mut sim = CostMatrix::forbidden(objs.len(), hyps.len());
        for (i, o) in objs.iter().enumerate() {
            for (j, h) in hyps.iter().enumerate() {
                sim.set(i, j, similarity(matching, f, o, h)?);
            }
        }
        let gi: Vec<usize> = objs
            .iter()
            .filter_map(|o| gidx.get(&o.id).copied())
            .collect();
        let ti: Vec<usize> = hyps
            .iter()
            .filter_map(|h| tidx.get(&h.id).copied())
            .collect();
        frames.push((gi, ti, sim));
    }
    let total_gt: usize = frames.iter().map(|f| f.0.len()).sum();
    let total_tr: usize = frames.iter().map(|f| f.1.len()).sum();
    let mut tp = vec![0usize; na];
    let mut fnc = vec![0usize; na];
    let mut fpc = vec![0usize; na];
    let mut loc = vec![0.0f64; na];
    let mut matches = vec![vec![0.0f64; ng * nt]; na];
    let mut gcount = vec![0.0f64; ng];
    let mut tcount = vec![0.0f64; nt];
    if total_tr > 0 && total_gt > 0 {
        let mut potential = vec![0.0f64; ng * nt];
        for (gi, ti, sim) in &frames {
            let rows: Vec<f64> = (0..gi.len())
                .map(|i| (0..ti.len()).map(|j| sim.get(i, j)).sum())
                .collect();
            let cols: Vec<f64> = (0..ti.len())
                .map(|j| (0..gi.len()).map(|i| sim.get(i, j)).sum())
                .collect();
            for (i, &g) in gi.iter().enumerate() {
                for (j, &t) in ti.iter().enumerate() {
                    let s = sim.get(i, j);
                    let denom = cols[j] + rows[i] - s;
                    if denom > f64::EPSILON {
                        potential[g * nt + t] += s / denom;
                    }
                }
            }
            for &g in gi {
                gcount[g] += 1.0;
            }
            for &t in ti {
                tcount[t] += 1.0;
            }
        }
        let align: Vec<f64> = (0..ng * nt)
            .map(|k| {
                let (g, t) = (k / nt, k % nt);
                potential[k] / (gcount[g] + tcount[t] - potential[k])
            })
            .collect();
        for (gi, ti, sim) in &frames {
            if gi.is_empty() || ti.is_empty() {
                for a in 0..na {
                    fpc[a] += ti.len();
                    fnc[a] += gi.len();
                }
                continue;
            }
            let mut score = CostMatrix::forbidden(gi.len(), ti.len());
            for (i, &g) in gi.iter().enumerate() {
                for (j, &t) in ti.iter().enumerate() {
                    score.set(i, j, -(align[g * nt + t] * sim.get(i, j)));
                }
            }
            let pairs = linear_sum_assignment(&score);
            for (a, &alpha) in alphas.iter().enumerate() {
                let ok: Vec<(usize, usize)> = pairs
                    .iter()
                    .copied()
                    .filter(|&(i, j)| sim.get(i, j) >= alpha - f64::EPSILON)
                    .collect();
                tp[a] += ok.len();
                fnc[a] += gi.len() - ok.len();
                fpc[a] += ti.len() - ok.len();
                for &(i, j) in &ok {
                    loc[a] += sim.get(i, j);
                    matches[a][gi[i] * nt + ti[j]] += 1.0;
                }
            }
        }
    } else {
        fnc = vec![total_gt; na];
        fpc = vec![total_tr; na];
    }
    let f = |v: usize| v as f64;
    for a in 0..na {
        let m = &matches[a];
        let (mut ass_a, mut ass_re, mut ass_pr) = (0.0, 0.0, 0.0);
        for (k, &mk) in m.iter().enumerate() {
            if mk == 0.0 {
                continue;
            }
            let (g, t) = (k / nt, k % nt);
            ass_a += mk * mk / (gcount[g] + tcount[t] - mk).max(1.0);
            ass_re += mk * mk / gcount[g].max(1.0);
            ass_pr += mk * mk / tcount[t].max(1.0);
        }
        let tpf = f(tp[a]).max(1.0);
        let (ass_a, ass_re, ass_pr) = (ass_a / tpf, ass_re / tpf, ass_pr / tpf);
        let det_a = f(tp[a]) / f(tp[a] + fnc[a] + fpc[a]).max(1.0);
        out.det_re.push(f(tp[a]) / f(tp[a] + fnc[a]).max(1.0));
        out.det_pr.push(f(tp[a]) / f(tp[a] + fpc[a]).max(1.0));
        out.hota.push((det_a * ass_a).sqrt());
        out.det_a.push(det_a);
        out.ass_a.push(ass_a);
        out.ass_re.push(ass_re);
        out.ass_pr.push(ass_pr);
        out.loc_a.push(if total_tr == 0 || total_gt == 0 {
            1.0
        } else {
            loc[a].max(1e-10) / f(tp[a]).max(1e-10)
        });
    }
    out.tp = tp;
    out.fn_ = fnc;
    out.fp = fpc;
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    out.hota_mean = mean(&out.hota);
    out.det_a_mean = mean(&out.det_a);
    out.ass_a_mean = mean(&out.ass_a);
    out.loc_a_mean = mean(&out.loc_a);
    Ok(out)
}

/// The MOTChallenge devkit's row of a result: HOTA, DetA, AssA beside CLEAR MOT and the
/// identity metrics, as a Markdown table (header, rule, one row; rates to six decimals).
#[must_use]
pub fn summary_markdown(s: &MotSummary, h: &HotaSummary) -> String {
    format!(
        "| HOTA | DetA | AssA | IDF1 | IDP | IDR | Rcll | Prcn | GT | MT | PT | ML | FP | FN | IDs | FM | MOTA | MOTP |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n\
         | {:.6} | {:.6} | {:.6} | {:.6} | {:.6} | {:.6} | {:.6} | {:.6} | {} | {} | {} | {} | {} | {} | {} | {} | {:.6} | {:.6} |",
        h.hota_mean,
        h.det_a_mean,
        h.ass_a_mean,
        s.idf1,
        s.idp,
        s.idr,
        s.recall,
        s.precision,
        s.num_unique_objects,
        s.mostly_tracked,
        s.partially_tracked,
        s.mostly_lost,
        s.num_false_positives,
        s.num_misses,
        s.num_switches,
        s.num_fragmentations,
        s.mota,
        s.motp
    )
}

/// CLEAR MOT and identity metrics as JSON (the fields of [`MotSummary`]) with HOTA's means
/// beside them (`hota`, `det_a`, `ass_a`, `loc_a`).
#[must_use]
pub fn summary_json(s: &MotSummary, h: &HotaSummary) -> serde_json::Value {
    let mut v = serde_json::to_value(s).unwrap_or_default();
    if let Some(m) = v.as_object_mut() {
        m.insert("hota".into(), h.hota_mean.into());
        m.insert("det_a".into(), h.det_a_mean.into());
        m.insert("ass_a".into(), h.ass_a_mean.into());
        m.insert("loc_a".into(), h.loc_a_mean.into());
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obj(id: u64, x: f64) -> MotObject {
        MotObject {
            id,
            bbox: None,
            point_m: Some([x, 0.0]),
            confidence: 1.0,
        }
    }

    /// The classic py-motmetrics unit case: a switch, a miss and a false positive.
    #[test]
    fn switch_miss_and_false_positive() {
        let mut gt = MotSequence::new();
        let mut ts = MotSequence::new();
        // frame 0: a<->1 and b<->2 ; frame 1: a<->2 (switch), b missed, 1 false positive.
        gt.push(0, obj(1, 0.0));
        gt.push(0, obj(2, 10.0));
        ts.push(0, obj(11, 0.1));
        ts.push(0, obj(12, 10.1));
        gt.push(1, obj(1, 0.0));
        gt.push(1, obj(2, 10.0));
        ts.push(1, obj(12, 0.2));
        ts.push(1, obj(11, 30.0));
        let s = evaluate(
            &gt,
            &ts,
            Matching::Distance {
                max_distance_m: 1.0,
            },
        )
        .unwrap();
        assert_eq!(s.num_switches, 1);
        assert_eq!(s.num_misses, 1);
        assert_eq!(s.num_false_positives, 1);
        assert_eq!(s.num_objects, 4);
        assert!((s.mota - (1.0 - 3.0 / 4.0)).abs() < 1e-12);
        assert!((s.motp - (0.1 + 0.1 + 0.2) / 3.0).abs() < 1e-12);
    }

    /// Random sequences of well separated points (at least 10 m apart within a frame).
    fn arb_seq() -> impl proptest::strategy::Strategy<Value = MotSequence> {
        use proptest::prelude::*;
        proptest::collection::vec(proptest::collection::btree_set(0u64..6, 0..5), 1..12).prop_map(
            |frames| {
                let mut seq = MotSequence::new();
                for (f, ids) in frames.iter().enumerate() {
                    for &id in ids {
                        seq.push(f as i64, obj(id, id as f64 * 10.0));
                    }
                }
                seq
            },
        )
    }

    proptest::proptest! {
        /// Law: a tracker that reproduces the ground truth is perfect.
        #[test]
        fn ground_truth_against_itself_is_perfect(gt in arb_seq()) {
            let m = Matching::Distance { max_distance_m: 1.0 };
            let s = evaluate(&gt, &gt, m).unwrap();
            proptest::prop_assert_eq!(s.num_misses + s.num_false_positives + s.num_switches, 0);
            proptest::prop_assert_eq!(s.idfn + s.idfp, 0);
            if s.num_objects > 0 {
                proptest::prop_assert!((s.mota - 1.0).abs() < 1e-12);
                proptest::prop_assert!((s.idf1 - 1.0).abs() < 1e-12);
                proptest::prop_assert!(s.motp.abs() < 1e-12);
            }
        }

        /// Law: renaming hypothesis ids (injectively) changes no metric.
        #[test]
        fn hypothesis_ids_are_only_names(gt in arb_seq(), test in arb_seq(), k in 1u64..1000) {
            let m = Matching::Distance { max_distance_m: 1.0 };
            let mut renamed = MotSequence::new();
            for (&f, hs) in test.frames() {
                for h in hs {
                    renamed.push(f, MotObject { id: h.id * 7 + k, ..h.clone() });
                }
            }
            let a = evaluate(&gt, &test, m).unwrap();
            let b = evaluate(&gt, &renamed, m).unwrap();
            // NaN ratios (no entries) compare equal through JSON's null.
            proptest::prop_assert_eq!(serde_json::to_string(&a).unwrap(), serde_json::to_string(&b).unwrap());
        }
    }

    fn line(id: u64, y_m: f64, t0_s: f64, t1_s: f64) -> Trajectory {
        use trajx_core::{
            ObjectClass, SampleKind, Sensors, TrackId, TrajectoryFrame, TrajectoryPoint,
        };
        let pt = |t: f64| TrajectoryPoint {
            t: Timestamp::from_secs_f64(t),
            position_m: [100.0 - 20.0 * t, y_m],
            velocity_mps: [-20.0, 0.0],
            heading_rad: std::f64::consts::PI,
            covariance: [[0.0; 4]; 4],
            kind: SampleKind::Measured,
            sensors: Sensors::RADAR,
            lane: None,
        };
        Trajectory {
            track_id: TrackId(id),
            class: ObjectClass::Car,
            class_votes: trajx_core::ClassVotes::default(),
            length_m: None,
            width_m: None,
            height_m: None,
            frame: TrajectoryFrame::Setup,
            points: vec![pt(t0_s), pt(t1_s)],
        }
    }

    #[test]
    fn trajectories_sampled_on_a_common_grid() {
        // Two cars in two lanes; the tracker follows the first with one track and breaks the
        // second into two tracks at t = 2 s (one switch), and misses nothing.
        let truth = [line(1, 0.0, 0.0, 4.0), line(2, 3.5, 0.0, 4.0)];
        let tracks = [
            line(10, 0.1, 0.0, 4.0),
            line(20, 3.4, 0.0, 1.95),
            line(21, 3.4, 2.0, 4.0),
        ];
        let times: Vec<Timestamp> = (0..=40)
            .map(|k| Timestamp::from_secs_f64(f64::from(k) * 0.1))
            .collect();
        let gt = MotSequence::from_trajectories(&truth, &times);
        let ts = MotSequence::from_trajectories(&tracks, &times);
        assert_eq!(gt.num_entries(), 82);
        assert_eq!(ts.num_entries(), 82);
        let s = evaluate(
            &gt,
            &ts,
            Matching::Distance {
                max_distance_m: 1.0,
            },
        )
        .unwrap();
        assert_eq!(s.num_switches, 1);
        assert_eq!(s.num_misses + s.num_false_positives, 0);
        assert_eq!(s.num_fragmentations, 0);
        assert!((s.motp - 0.1).abs() < 1e-9, "{}", s.motp);
        // IDF1: car 2's 41 samples split 20 / 21 over two ids.
        assert_eq!(s.idtp, 41 + 21);
    }

    #[test]
    fn rejects_bad_threshold_and_missing_boxes() {
        let mut gt = MotSequence::new();
        gt.push(0, obj(1, 0.0));
        assert!(matches!(
            evaluate(&gt, &gt, Matching::Iou { min_iou: 1.5 }),
            Err(MotError::BadThreshold { .. })
        ));
        assert!(matches!(
            evaluate(&gt, &gt, Matching::Iou { min_iou: 0.5 }),
            Err(MotError::MissingBox { frame: 0, id: 1 })
        ));
    }

    #[test]
    fn malformed_line_is_named() {
        let e = parse_motchallenge(
            "1,1,2,3,4,5\n1,x,2,3,4,5\n",
            &MotChallengeOptions::default(),
        )
        .unwrap_err();
        assert!(matches!(e, MotError::Parse { line: 2, .. }), "{e}");
    }
}
