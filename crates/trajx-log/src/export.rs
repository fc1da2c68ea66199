//! Dataset exports: highD-style CSV and a plain per-sample CSV.
//!
//! # highD-style CSV
//!
//! [`write_highd`] writes the three files of a highD recording, `tracks.csv`, `tracksMeta.csv`
//! and `recordingMeta.csv`, with highD's column names and units (metres, m/s, m/s^2, seconds,
//! frames), so tools written for highD load them. How our data maps onto highD's columns, where
//! highD's definitions need a choice:
//!
//! - **Frames**: every trajectory is resampled ([`trajx_core::Trajectory::interpolate`]) at
//!   `frame_rate_hz` on one clock starting at the earliest sample of all trajectories; frame
//!   numbers start at 1. A vehicle has a row for each frame inside its own time span.
//! - **Ids**: highD ids are `1..=N` in order of first frame (ties by track id); id 0 means "no
//!   vehicle" in the neighbour columns, as in highD. [`HighDExport::ids`] maps them back to
//!   track ids, and the per-sample CSV carries both.
//! - **Frame**: highD's, image-aligned: `x` is the trajectory frame's `x` (Setup: along the
//!   road), `y` points the other way from the trajectory frame's `y` (`y_highD = -y`), so, as in
//!   highD's pictures, the upper carriageway (traffic towards `-x`, right-hand traffic) has the
//!   smaller `y`. Every `y` value (box, `yVelocity`, `yAcceleration`, lane markings) is in it.
//! - **Box**: `x, y` are the minimum corner of the axis-aligned box around the vehicle's
//!   footprint (length x width, rotated by the heading, the track position being the front
//!   centre); `width` is the box extent along `x`, `height` along `y` (highD's convention: for
//!   a vehicle driving along `x`, `width` is its length). Unknown dimensions count as 0.
//! - **Velocity, acceleration**: `xVelocity, yVelocity` are the trajectory's (`y` flipped);
//!   accelerations are central differences of the resampled velocity (one-sided at the ends, 0
//!   for one frame).
//! - **drivingDirection**: as highD: 1 for the upper carriageway (the vehicle's mean
//!   `xVelocity` is negative), 2 for the lower one (positive).
//! - **laneId**: numbered as highD numbers lanes, from 1 at the top (smallest `y`) downwards
//!   over both carriageways: with upper markings `u0 < u1 < ... < um` and lower markings
//!   `l0 < ... < ln`, a vehicle's lane is 1 plus the number of markings above its box centre,
//!   so the upper lanes are `2..=m+1`, the median `m+2`, the lower lanes `m+3..=m+n+2` (a
//!   recording with two lanes per carriageway has lanes 2, 3 and 5, 6, as highD's do). The
//!   markings come from the site's map or configuration ([`HighDConfig`]); highD's roads are
//!   straight along `x`, so a sample on an OpenDRIVE lane (a curved road's lateral position
//!   changes along `x`) is numbered from its lane instead, as a road whose reference line runs
//!   along `+x` would number it: with `L` left
//!   lanes (the most positive lane id seen on the road), left lane `k > 0` (traffic towards
//!   `-s`, upper carriageway) is `L - k + 2` (the outermost lane `L` on top is 2, lane 1 by the
//!   centre line is `L + 1`), the centre line's place is the median `L + 2`, and right lane
//!   `-k` (traffic towards `+s`, lower carriageway) is `L + 2 + k`. 0 when neither is known.
//! - **Lanes and neighbours**: only where a sample has lane information
//!   ([`trajx_core::TrajectoryPoint::lane`]; for a resampled frame the nearest sample's lane,
//!   with `s` and `t` interpolated between the two samples around the frame when both are on
//!   the same road). The search is [`Neighbourhood`]'s, which the Parquet dataset also runs at
//!   every sample's own time.
//!   Vehicles are neighbours only on the same OpenDRIVE road. The driving direction along `s`
//!   is the sign of the vehicle's own progress in `s` (when it moved under 0.5 m: `+s` for
//!   negative lane ids, `-s` for positive ones, i.e. right-hand traffic). Left and right are
//!   relative to the driving direction, skipping the centre lane 0; neighbours driving the
//!   other way are ignored. `precedingId` is the nearest vehicle ahead in the same lane,
//!   `followingId` the nearest behind; in an adjacent lane, `alongside` is a vehicle whose
//!   extent along the lane overlaps the ego's, `preceding`/`following` the nearest entirely
//!   ahead/behind (neighbours are found on the OpenDRIVE lanes; `laneId` is highD's, above).
//! - **dhw, thw, ttc**: `dhw` is the gap along the lane from the ego's front to the preceding
//!   vehicle's rear (its front `s` minus its length; negative if the two overlap through
//!   measurement noise); `thw = dhw / speed`; `ttc = dhw / (speed - preceding speed)` when
//!   closing. All three are 0 without a preceding vehicle (and `thw`/`ttc` when undefined), as
//!   in highD; `tracksMeta` reports their minima over the valid frames, -1 when there is none.
//! - **Sight distances**: distance from the front (`frontSightDistance`) or rear
//!   (`backSightDistance`) of the vehicle to the end of the observed area along `x` in its
//!   driving direction, the observed area being the `x` extent of all exported boxes.
//! - **recordingMeta**: `locationId` and `speedLimit` (m/s, -1 unknown) as configured;
//!   `month` (`MM.YYYY`), `weekDay` (`Mon` ... `Sun`) and `startTime` (`hh:mm`) of the first
//!   frame in UTC unless configured; `duration` in seconds; lane markings (`;`-separated,
//!   metres, highD `y`). highD's reader parses both marking lists, so neither may be empty: a
//!   carriageway without markings gets the one marking of the median (the other carriageway's
//!   innermost, written `y;` so that pandas reads it as text); without any markings the
//!   observed area's `y` extent is one lane (upper `[y_min]`, lower `[y_min, y_max]`), lane 3
//!   of every vehicle without an OpenDRIVE lane (a warning says so).
//!
//! # Per-sample CSV
//!
//! [`write_samples`] writes every trajectory sample as it is (no resampling), with the
//! state, its covariance, sample kind, sensors, dimensions and lane, and the Map and WGS84
//! positions of the record when it has them, in the units of the names.

use std::collections::{BTreeMap, HashMap};
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use trajx_core::{LaneInfo, ObjectClass, SampleKind, Timestamp, TrackId, Trajectory};

use crate::utc::UtcTime;
use crate::{LogError, TrajectoryRecord};

/// Settings of a highD-style export.
#[derive(Debug, Clone, PartialEq)]
pub struct HighDConfig {
    /// Frame rate of the resampled tracks, Hz (highD: 25).
    pub frame_rate_hz: f64,
    /// Recording id (`recordingMeta.id`).
    pub recording_id: u32,
    /// Location id (`recordingMeta.locationId`).
    pub location_id: u32,
    /// Speed limit, m/s (`None`: written as -1).
    pub speed_limit_mps: Option<f64>,
    /// Lateral positions (highD `y`, i.e. `-y` of the trajectory frame) of the lane markings
    /// of the upper carriageway (traffic towards `-x`), metres.
    pub upper_lane_markings_m: Vec<f64>,
    /// Lateral positions (highD `y`) of the lane markings of the lower carriageway (traffic
    /// towards `+x`), metres.
    pub lower_lane_markings_m: Vec<f64>,
    /// `recordingMeta.month` (`MM.YYYY`; `None`: the first frame's, UTC).
    pub month: Option<String>,
    /// `recordingMeta.weekDay` (`Mon` ... `Sun`; `None`: the first frame's, UTC).
    pub week_day: Option<String>,
    /// `recordingMeta.startTime` (`hh:mm`; `None`: the first frame's, UTC).
    pub start_time: Option<String>,
}

impl Default for HighDConfig {
    fn default() -> Self {
        Self {
            frame_rate_hz: 25.0,
            recording_id: 1,
            location_id: 1,
            speed_limit_mps: None,
            upper_lane_markings_m: Vec::new(),
            lower_lane_markings_m: Vec::new(),
            month: None,
            week_day: None,
            start_time: None,
        }
    }
}

/// One row of `tracks.csv`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct HighDTrackRow {
    /// Frame number (from 1).
    pub frame: u64,
    /// highD id (from 1).
    pub id: u32,
    /// Box minimum corner `x`, metres.
    pub x: f64,
    /// Box minimum corner `y` (highD frame: `-y` of the trajectory frame), metres.
    pub y: f64,
    /// Box extent along `x`, metres.
    pub width: f64,
    /// Box extent along `y`, metres.
    pub height: f64,
    /// m/s.
    pub x_velocity: f64,
    /// m/s.
    pub y_velocity: f64,
    /// m/s^2.
    pub x_acceleration: f64,
    /// m/s^2.
    pub y_acceleration: f64,
    /// Metres.
    pub front_sight_distance: f64,
    /// Metres.
    pub back_sight_distance: f64,
    /// Distance headway, metres (0: none).
    pub dhw: f64,
    /// Time headway, seconds (0: none).
    pub thw: f64,
    /// Time to collision, seconds (0: none).
    pub ttc: f64,
    /// `xVelocity` of the preceding vehicle, m/s (0: none).
    pub preceding_x_velocity: f64,
    /// Neighbour ids (0: none): preceding, following, left preceding, left alongside, left
    /// following, right preceding, right alongside, right following.
    pub neighbours: [u32; 8],
    /// highD lane number (see the module documentation; 0: unknown).
    pub lane_id: i32,
}

/// One row of `tracksMeta.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct HighDTrackMeta {
    /// highD id.
    pub id: u32,
    /// The track it came from.
    pub track_id: TrackId,
    /// Vehicle length (highD `width`), metres.
    pub width: f64,
    /// Vehicle width (highD `height`), metres.
    pub height: f64,
    /// First frame.
    pub initial_frame: u64,
    /// Last frame.
    pub final_frame: u64,
    /// Number of frames.
    pub num_frames: u64,
    /// Class.
    pub class: ObjectClass,
    /// 1: towards `-x`, 2: towards `+x` (highD: upper / lower carriageway).
    pub driving_direction: u8,
    /// Path length over the frames, metres.
    pub traveled_distance: f64,
    /// Smallest `|xVelocity|`, m/s.
    pub min_x_velocity: f64,
    /// Largest `|xVelocity|`, m/s.
    pub max_x_velocity: f64,
    /// Mean `|xVelocity|`, m/s.
    pub mean_x_velocity: f64,
    /// Smallest valid dhw, metres (-1: none).
    pub min_dhw: f64,
    /// Smallest valid thw, seconds (-1: none).
    pub min_thw: f64,
    /// Smallest valid ttc, seconds (-1: none).
    pub min_ttc: f64,
    /// Lane changes (changes of lane id between frames with known lanes).
    pub num_lane_changes: u32,
}

/// `recordingMeta.csv` (one row).
#[derive(Debug, Clone, PartialEq)]
pub struct HighDRecordingMeta {
    /// Recording id.
    pub id: u32,
    /// Hz.
    pub frame_rate: f64,
    /// Location id.
    pub location_id: u32,
    /// m/s, -1 unknown.
    pub speed_limit: f64,
    /// Month of the first frame, `MM.YYYY` (UTC, or as configured).
    pub month: String,
    /// Weekday of the first frame (`Mon` ... `Sun`, UTC, or as configured).
    pub week_day: String,
    /// `hh:mm` of the first frame (UTC).
    pub start_time: String,
    /// Seconds from the first to the last frame plus one frame.
    pub duration: f64,
    /// Sum of the traveled distances, metres.
    pub total_driven_distance: f64,
    /// Sum of the vehicles' times, seconds.
    pub total_driven_time: f64,
    /// Vehicles.
    pub num_vehicles: u32,
    /// Cars.
    pub num_cars: u32,
    /// Trucks and buses (highD has one heavy class).
    pub num_trucks: u32,
    /// Upper lane markings, metres.
    pub upper_lane_markings: Vec<f64>,
    /// Lower lane markings, metres.
    pub lower_lane_markings: Vec<f64>,
}

/// A complete highD-style export in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct HighD {
    /// `tracks.csv`, ordered by id then frame.
    pub tracks: Vec<HighDTrackRow>,
    /// `tracksMeta.csv`, ordered by id.
    pub meta: Vec<HighDTrackMeta>,
    /// `recordingMeta.csv`.
    pub recording: HighDRecordingMeta,
}

/// What [`write_highd`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HighDExport {
    /// The three files.
    pub files: [PathBuf; 3],
    /// Rows of `tracks.csv`.
    pub track_rows: usize,
    /// highD id to track id, in id order.
    pub ids: Vec<(u32, TrackId)>,
}

/// The per-frame state of one vehicle before neighbours are known.
#[derive(Debug, Clone)]
struct Sample {
    vi: usize,
    pos: [f64; 2],
    vel: [f64; 2],
    heading: f64,
    lane: Option<LaneInfo>,
}

const TRACK_COLUMNS: &str = "frame,id,x,y,width,height,xVelocity,yVelocity,xAcceleration,\
yAcceleration,frontSightDistance,backSightDistance,dhw,thw,ttc,precedingXVelocity,precedingId,\
followingId,leftPrecedingId,leftAlongsideId,leftFollowingId,rightPrecedingId,rightAlongsideId,\
rightFollowingId,laneId";

const META_COLUMNS: &str = "id,width,height,initialFrame,finalFrame,numFrames,class,\
drivingDirection,traveledDistance,minXVelocity,maxXVelocity,meanXVelocity,minDHW,minTHW,minTTC,\
numLaneChanges";

const RECORDING_COLUMNS: &str = "id,frameRate,locationId,speedLimit,month,weekDay,startTime,\
duration,totalDrivenDistance,totalDrivenTime,numVehicles,numCars,numTrucks,upperLaneMarkings,\
lowerLaneMarkings";

/// highD's class names.
fn class_name(c: ObjectClass) -> &'static str {
    match c {
        ObjectClass::Car => "Car",
        ObjectClass::Bus => "Bus",
        ObjectClass::Truck => "Truck",
        ObjectClass::Motorcycle => "Motorcycle",
        ObjectClass::Unknown => "Unknown",
    }
}

fn frame_time(t0: Timestamp, k: u64, fps: f64) -> Timestamp {
    let dt_ns = (k as f64 * 1e9 / fps).round() as i64;
    t0.add_nanos(dt_ns)
}

/// First and last frame index (from 0) inside `[start, end]`.
fn frame_span(t0: Timestamp, start: Timestamp, end: Timestamp, fps: f64) -> Option<(u64, u64)> {
    let a = (start.secs_since(t0) * fps - 1e-6).ceil().max(0.0) as u64;
    let b = (end.secs_since(t0) * fps + 1e-6).floor();
    if b < 0.0 {
        return None;
    }
    let b = b as u64;
    // guard the rounding at the edges
    let mut a = a;
    while frame_time(t0, a, fps) < start {
        a += 1;
    }
    let mut b = b;
    while b > a && frame_time(t0, b, fps) > end {
        b -= 1;
    }
    (a <= b && frame_time(t0, b, fps) <= end).then_some((a, b))
}

/// The lane information of `tr` at `t`: the lane (road, lane id, relative heading) of its
/// sample nearest in time, with `s` and `t` interpolated linearly between the two samples
/// around `t` when both are on the same road; `None` when the nearest sample has none.
fn lane_at(tr: &Trajectory, t: Timestamp) -> Option<LaneInfo> {
    let pts = &tr.points;
    let i = pts.partition_point(|p| p.t <= t);
    let before = i.checked_sub(1).map(|j| &pts[j]);
    let after = pts.get(i);
    let (b, a) = match (before, after) {
        (Some(b), Some(a)) if b.t != t => (b, a),
        (Some(b), _) => return b.lane.clone(),
        (None, Some(a)) => return a.lane.clone(),
        (None, None) => return None,
    };
    let nearest = if t.nanos_since(b.t) <= a.t.nanos_since(t) {
        b
    } else {
        a
    };
    let mut lane = nearest.lane.clone()?;
    if let (Some(lb), Some(la)) = (&b.lane, &a.lane)
        && lb.road_id == la.road_id
    {
        let span = a.t.secs_since(b.t);
        let w = if span > 0.0 {
            t.secs_since(b.t) / span
        } else {
            0.0
        };
        lane.s_m = lb.s_m + w * (la.s_m - lb.s_m);
        lane.t_m = lb.t_m + w * (la.t_m - lb.t_m);
    }
    Some(lane)
}

/// Axis-aligned box `(x_min, y_min, extent_x, extent_y)` of a footprint whose front centre is
/// `pos`.
fn footprint_box(pos: [f64; 2], heading: f64, length: f64, width: f64) -> (f64, f64, f64, f64) {
    let (s, c) = heading.sin_cos();
    let ex = (length * c).abs() + (width * s).abs();
    let ey = (length * s).abs() + (width * c).abs();
    let cx = pos[0] - 0.5 * length * c;
    let cy = pos[1] - 0.5 * length * s;
    (cx - 0.5 * ex, cy - 0.5 * ey, ex, ey)
}

/// The lane one step to the left (`side` = +1) or right (`side` = -1) of `lane` for a
/// vehicle driving in direction `dir` along `s`, skipping the centre lane 0.
fn adjacent_lane(lane: i32, dir: f64, side: i32) -> i32 {
    // Moving +s, left is +t, i.e. towards larger lane ids.
    let step = if dir > 0.0 { side } else { -side };
    let next = lane + step;
    if next == 0 { next + step } else { next }
}

/// highD's lane number of a vehicle whose box centre is at `y_m` (highD frame): from its
/// OpenDRIVE lane and the number of left lanes of its road when it has one (see the module
/// documentation), else 1 plus the markings above it (`markings_m` sorted), else 0.
fn highd_lane_id(
    markings_m: &[f64],
    y_m: f64,
    lane: Option<&LaneInfo>,
    left_lanes: &HashMap<&str, i32>,
) -> i32 {
    let Some(l) = lane else {
        if markings_m.is_empty() {
            return 0;
        }
        let above = markings_m.partition_point(|m| *m < y_m);
        return i32::try_from(above).map_or(i32::MAX, |n| n + 1);
    };
    let left = left_lanes.get(l.road_id.as_str()).copied().unwrap_or(0);
    match l.lane_id {
        0 => 0,
        k if k > 0 => left - k + 2,
        k => left + 2 - k,
    }
}

/// highD's neighbours of one vehicle at one time (module documentation: *Lanes and
/// neighbours*, *dhw, thw, ttc*), found by [`Neighbourhood`]. Vehicles are indices into the
/// neighbourhood's trajectories ([`Neighbourhood::trajectory`]); `None` is highD's 0.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Neighbours {
    /// Distance headway: gap along the lane from the front to the preceding vehicle's rear,
    /// metres (negative where the two overlap through measurement noise; `None`: no preceding
    /// vehicle).
    pub dhw_m: Option<f64>,
    /// Time headway `dhw / speed`, seconds (`None`: no preceding vehicle, or a speed of at most
    /// 0.1 m/s).
    pub thw_secs: Option<f64>,
    /// Time to collision `dhw / (speed - preceding speed)`, seconds (`None`: no preceding
    /// vehicle, not closing by more than 1 mm/s, or `dhw <= 0`).
    pub ttc_secs: Option<f64>,
    /// `x` velocity of the preceding vehicle in the trajectory frame, m/s.
    pub preceding_x_velocity_mps: Option<f64>,
    /// Preceding, following, left preceding, left alongside, left following, right
    /// preceding, right alongside, right following (highD's order).
    pub vehicles: [Option<usize>; 8],
}

/// The highD neighbour search over one set of trajectories, at any time: [`highd`] runs it at
/// its frame times, the Parquet dataset at every sample's own time
/// ([`Neighbourhood::at_samples`]). A vehicle's state at a time is its trajectory
/// interpolated there ([`Trajectory::interpolate`]; its lane that of its sample nearest in
/// time, `s` and `t` interpolated between the samples around it on the same road), so only
/// vehicles whose trajectories span that time take part: nothing is extrapolated.
#[derive(Debug, Clone)]
pub struct Neighbourhood<'a> {
    trajectories: Vec<&'a Trajectory>,
    lengths_m: Vec<f64>,
    /// Driving direction along `s` per vehicle, from its own progress.
    lane_dir: Vec<f64>,
    /// Vehicle indices by first sample time.
    by_start: Vec<usize>,
}

impl<'a> Neighbourhood<'a> {
    /// The neighbourhood of these trajectories (unknown lengths count as 0).
    #[must_use]
    pub fn new(trajectories: Vec<&'a Trajectory>) -> Self {
        let lengths_m = trajectories
            .iter()
            .map(|t| t.length_m.unwrap_or(0.0))
            .collect();
        let lane_dir = trajectories
            .iter()
            .map(|tr| {
                let lanes: Vec<&LaneInfo> =
                    tr.points.iter().filter_map(|p| p.lane.as_ref()).collect();
                match (lanes.first(), lanes.last()) {
                    (Some(f), Some(l))
                        if f.road_id == l.road_id && (l.s_m - f.s_m).abs() >= 0.5 =>
                    {
                        (l.s_m - f.s_m).signum()
                    }
                    (Some(f), _) => {
                        if f.lane_id < 0 {
                            1.0
                        } else {
                            -1.0
                        }
                    }
                    _ => 1.0,
                }
            })
            .collect();
        let mut by_start: Vec<usize> = (0..trajectories.len()).collect();
        by_start.sort_by_key(|&i| (trajectories[i].start(), i));
        Self {
            trajectories,
            lengths_m,
            lane_dir,
            by_start,
        }
    }

    /// Vehicle `i`'s trajectory.
    #[must_use]
    pub fn trajectory(&self, i: usize) -> Option<&'a Trajectory> {
        self.trajectories.get(i).copied()
    }

    /// Vehicle `vi`'s state at `t` (`None` outside its trajectory's span).
    fn state_at(&self, vi: usize, t: Timestamp) -> Option<Sample> {
        let tr = self.trajectories.get(vi)?;
        let p = tr.interpolate(t)?;
        Some(Sample {
            vi,
            pos: p.position_m,
            vel: p.velocity_mps,
            heading: p.heading_rad,
            lane: lane_at(tr, t),
        })
    }

    /// The neighbours of vehicle `vi` at each of its own samples' times, among the other
    /// vehicles whose trajectories span that time (empty for an unknown vehicle).
    #[must_use]
    pub fn at_samples(&self, vi: usize) -> Vec<Neighbours> {
        let Some(tr) = self.trajectories.get(vi) else {
            return Vec::new();
        };
        let (Some(start), Some(end)) = (tr.start(), tr.end()) else {
            return Vec::new();
        };
        let n = self
            .by_start
            .partition_point(|&j| self.trajectories[j].start() <= Some(end));
        let candidates: Vec<usize> = self.by_start[..n]
            .iter()
            .copied()
            .filter(|&j| j != vi && self.trajectories[j].end() >= Some(start))
            .collect();
        tr.points
            .iter()
            .map(|p| {
                let Some(ego) = self.state_at(vi, p.t) else {
                    return Neighbours::default();
                };
                let others: Vec<Sample> = candidates
                    .iter()
                    .filter_map(|&j| self.state_at(j, p.t))
                    .collect();
                self.find(&ego, &others)
            })
            .collect()
    }

    /// highD's neighbours of `ego` among `others` (the vehicles' states at one time; `ego`
    /// itself among them is skipped).
    fn find(&self, ego: &Sample, others: &[Sample]) -> Neighbours {
        let mut out = Neighbours::default();
        let Some(lane) = &ego.lane else {
            return out;
        };
        let len = self.lengths_m[ego.vi];
        let speed = ego.vel[0].hypot(ego.vel[1]);
        let dir = self.lane_dir[ego.vi];
        let mut prec: Option<(f64, &Sample)> = None;
        let mut foll: Option<(f64, &Sample)> = None;
        // [left, right] x [preceding, alongside, following]: (|d|, vehicle)
        let mut side: [[Option<(f64, usize)>; 3]; 2] = [[None; 3]; 2];
        let left = adjacent_lane(lane.lane_id, dir, 1);
        let right = adjacent_lane(lane.lane_id, dir, -1);
        // same-road, same-direction vehicles; d along the driving direction
        for o in others {
            let Some(ol) = o.lane.as_ref().filter(|l| l.road_id == lane.road_id) else {
                continue;
            };
            if o.vi == ego.vi || self.lane_dir[o.vi] != dir {
                continue;
            }
            let d = dir * (ol.s_m - lane.s_m);
            let olen = self.lengths_m[o.vi];
            if ol.lane_id == lane.lane_id {
                if d > 0.0 && prec.is_none_or(|(pd, _)| d < pd) {
                    prec = Some((d, o));
                }
                if d < 0.0 && foll.is_none_or(|(fd, _)| d > fd) {
                    foll = Some((d, o));
                }
                continue;
            }
            let si = if ol.lane_id == left {
                0
            } else if ol.lane_id == right {
                1
            } else {
                continue;
            };
            let slot = if d - olen >= 0.0 {
                0
            } else if d <= -len {
                2
            } else {
                1
            };
            let key = d.abs();
            if side[si][slot].is_none_or(|(best, _)| key < best) {
                side[si][slot] = Some((key, o.vi));
            }
        }
        if let Some((d, p)) = prec {
            let dhw = d - self.lengths_m[p.vi];
            let pspeed = p.vel[0].hypot(p.vel[1]);
            out.dhw_m = Some(dhw);
            out.thw_secs = (speed > 0.1).then(|| dhw / speed);
            out.ttc_secs = (speed - pspeed > 1e-3 && dhw > 0.0).then(|| dhw / (speed - pspeed));
            out.preceding_x_velocity_mps = Some(p.vel[0]);
            out.vehicles[0] = Some(p.vi);
        }
        out.vehicles[1] = foll.map(|(_, f)| f.vi);
        for (si, slots) in side.iter().enumerate() {
            for (j, s) in slots.iter().enumerate() {
                out.vehicles[2 + 3 * si + j] = s.map(|(_, vi)| vi);
            }
        }
        out
    }
}

/// Builds the highD-style tables from trajectories (empty trajectories are skipped).
///
/// # Errors
/// [`LogError::Config`] for a non-positive or non-finite frame rate.
pub fn highd(trajectories: &[Trajectory], config: &HighDConfig) -> Result<HighD, LogError> {
    let fps = config.frame_rate_hz;
    if !(fps.is_finite() && fps > 0.0) {
        return Err(LogError::Config {
            field: "frame_rate_hz",
            value: fps.to_string(),
            reason: "must be a positive number of frames per second",
        });
    }
    let mut order: Vec<&Trajectory> = trajectories
        .iter()
        .filter(|t| !t.points.is_empty())
        .collect();
    order.sort_by_key(|t| (t.start(), t.track_id));
    let t0 = order
        .iter()
        .filter_map(|t| t.start())
        .min()
        .unwrap_or_default();
    // Per vehicle: frame span and resampled states.
    let mut spans = Vec::new();
    let mut kept: Vec<&Trajectory> = Vec::new();
    for tr in &order {
        let (Some(start), Some(end)) = (tr.start(), tr.end()) else {
            continue;
        };
        let Some(span) = frame_span(t0, start, end, fps) else {
            continue;
        };
        kept.push(tr);
        spans.push(span);
    }
    let hood = Neighbourhood::new(kept.clone());
    let mut by_frame: BTreeMap<u64, Vec<Sample>> = BTreeMap::new();
    for (vi, &(a, b)) in spans.iter().enumerate() {
        for k in a..=b {
            if let Some(s) = hood.state_at(vi, frame_time(t0, k, fps)) {
                by_frame.entry(k).or_default().push(s);
            }
        }
    }
    let upper_markings = complete_markings(
        &config.upper_lane_markings_m,
        config
            .lower_lane_markings_m
            .iter()
            .copied()
            .reduce(f64::min),
    );
    let lower_markings = complete_markings(
        &config.lower_lane_markings_m,
        config
            .upper_lane_markings_m
            .iter()
            .copied()
            .reduce(f64::max),
    );
    let mut markings: Vec<f64> = upper_markings
        .iter()
        .chain(&lower_markings)
        .copied()
        .collect();
    markings.sort_by(f64::total_cmp);
    let mut left_lanes: HashMap<&str, i32> = HashMap::new();
    for p in kept.iter().flat_map(|t| &t.points) {
        if let Some(l) = &p.lane {
            let e = left_lanes.entry(l.road_id.as_str()).or_insert(0);
            *e = (*e).max(l.lane_id);
        }
    }
    let dims: Vec<(f64, f64)> = kept
        .iter()
        .map(|t| (t.length_m.unwrap_or(0.0), t.width_m.unwrap_or(0.0)))
        .collect();
    let x_dir: Vec<f64> = kept
        .iter()
        .map(|tr| {
            let m: f64 = tr.points.iter().map(|p| p.velocity_mps[0]).sum();
            if m < 0.0 { -1.0 } else { 1.0 }
        })
        .collect();
    // Observed area along x.
    let mut area = (f64::INFINITY, f64::NEG_INFINITY);
    for s in by_frame.values().flatten() {
        let (x, _, ex, _) = footprint_box(s.pos, s.heading, dims[s.vi].0, dims[s.vi].1);
        area.0 = area.0.min(x);
        area.1 = area.1.max(x + ex);
    }
    let ids: Vec<u32> = (1..=u32::try_from(kept.len()).unwrap_or(u32::MAX)).collect();
    let mut rows_by_vehicle: Vec<Vec<HighDTrackRow>> = vec![Vec::new(); kept.len()];
    for (&k, samples) in &by_frame {
        for ego in samples {
            let (len, wid) = dims[ego.vi];
            let (x, y, ex, ey) = footprint_box(ego.pos, ego.heading, len, wid);
            let (front, back) = if x_dir[ego.vi] > 0.0 {
                (area.1 - (x + ex), x - area.0)
            } else {
                (x - area.0, area.1 - (x + ex))
            };
            // highD's y points the other way
            let y_highd = -(y + ey);
            let nb = hood.find(ego, samples);
            let row = HighDTrackRow {
                frame: k + 1,
                id: ids[ego.vi],
                x,
                y: y_highd,
                width: ex,
                height: ey,
                x_velocity: ego.vel[0],
                y_velocity: -ego.vel[1],
                lane_id: highd_lane_id(
                    &markings,
                    y_highd + 0.5 * ey,
                    ego.lane.as_ref(),
                    &left_lanes,
                ),
                front_sight_distance: front,
                back_sight_distance: back,
                dhw: nb.dhw_m.unwrap_or(0.0),
                thw: nb.thw_secs.unwrap_or(0.0),
                ttc: nb.ttc_secs.unwrap_or(0.0),
                preceding_x_velocity: nb.preceding_x_velocity_mps.unwrap_or(0.0),
                neighbours: nb.vehicles.map(|v| v.map_or(0, |vi| ids[vi])),
                ..HighDTrackRow::default()
            };
            rows_by_vehicle[ego.vi].push(row);
        }
    }
    // Accelerations from the resampled velocities.
    for rows in &mut rows_by_vehicle {
        let n = rows.len();
        for i in 0..n {
            if n < 2 {
                break;
            }
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
            let dt = (rows[b].frame - rows[a].frame) as f64 / fps;
            if dt > 0.0 {
                rows[i].x_acceleration = (rows[b].x_velocity - rows[a].x_velocity) / dt;
                rows[i].y_acceleration = (rows[b].y_velocity - rows[a].y_velocity) / dt;
            }
        }
    }
    let mut meta = Vec::new();
    let (mut cars, mut trucks) = (0, 0);
    let mut total_dist = 0.0;
    let mut total_time = 0.0;
    for (vi, rows) in rows_by_vehicle.iter().enumerate() {
        let tr = kept[vi];
        match tr.class {
            ObjectClass::Car => cars += 1,
            ObjectClass::Truck | ObjectClass::Bus => trucks += 1,
            _ => {}
        }
        let traveled: f64 = rows
            .windows(2)
            .map(|w| (w[1].x - w[0].x).hypot(w[1].y - w[0].y))
            .sum();
        let vx: Vec<f64> = rows.iter().map(|r| r.x_velocity.abs()).collect();
        let min_pos = |f: fn(&HighDTrackRow) -> f64| {
            rows.iter()
                .filter(|r| r.neighbours[0] != 0)
                .map(f)
                .filter(|v| *v > 0.0)
                .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.min(v))))
                .unwrap_or(-1.0)
        };
        let lane_changes = rows
            .iter()
            .filter(|r| r.lane_id != 0)
            .collect::<Vec<_>>()
            .windows(2)
            .filter(|w| w[0].lane_id != w[1].lane_id)
            .count();
        let (a, b) = spans[vi];
        let n = vx.len().max(1) as f64;
        total_dist += traveled;
        {
            total_time += rows.len() as f64 / fps;
        }
        meta.push(HighDTrackMeta {
            id: ids[vi],
            track_id: tr.track_id,
            width: dims[vi].0,
            height: dims[vi].1,
            initial_frame: a + 1,
            final_frame: b + 1,
            num_frames: rows.len() as u64,
            class: tr.class,
            driving_direction: if x_dir[vi] < 0.0 { 1 } else { 2 },
            traveled_distance: traveled,
            min_x_velocity: vx.iter().copied().reduce(f64::min).unwrap_or(0.0),
            max_x_velocity: vx.iter().copied().fold(0.0, f64::max),
            mean_x_velocity: vx.iter().sum::<f64>() / n,
            min_dhw: min_pos(|r| r.dhw),
            min_thw: min_pos(|r| r.thw),
            min_ttc: min_pos(|r| r.ttc),
            num_lane_changes: u32::try_from(lane_changes).unwrap_or(u32::MAX),
        });
    }
    // Without any markings, one lane over the observed area (highD's reader needs both lists).
    let (upper_markings, lower_markings) = if markings.is_empty() {
        let (lo, hi) = rows_by_vehicle
            .iter()
            .flatten()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), r| {
                (lo.min(r.y), hi.max(r.y + r.height))
            });
        if lo.is_finite() {
            tracing::warn!(
                "no lane markings (site map or configuration): highD's markings are the \
                 observed area's edges, one lane"
            );
            // the one lane between them, for vehicles without an OpenDRIVE lane
            for r in rows_by_vehicle.iter_mut().flatten() {
                if r.lane_id == 0 {
                    r.lane_id = 3;
                }
            }
            (vec![lo], vec![lo, hi])
        } else {
            (vec![0.0], vec![0.0, 0.0])
        }
    } else {
        (upper_markings, lower_markings)
    };
    let last_frame = spans.iter().map(|s| s.1).max().unwrap_or(0);
    let start = UtcTime::from_timestamp(t0);
    let week_day = config.week_day.clone().unwrap_or_else(|| {
        ["Mon", "Tue", "Wed", "Thu", "Fri", "Sat", "Sun"]
            [usize::try_from(start.weekday.clamp(1, 7) - 1).unwrap_or(0)]
        .to_owned()
    });
    let duration = if kept.is_empty() {
        0.0
    } else {
        (last_frame + 1) as f64 / fps
    };
    let recording = HighDRecordingMeta {
        id: config.recording_id,
        frame_rate: fps,
        location_id: config.location_id,
        speed_limit: config.speed_limit_mps.unwrap_or(-1.0),
        month: config
            .month
            .clone()
            .unwrap_or_else(|| format!("{:02}.{}", start.month, start.year)),
        week_day,
        start_time: config
            .start_time
            .clone()
            .unwrap_or_else(|| format!("{:02}:{:02}", start.hour, start.minute)),
        duration,
        total_driven_distance: total_dist,
        total_driven_time: total_time,
        num_vehicles: u32::try_from(kept.len()).unwrap_or(u32::MAX),
        num_cars: cars,
        num_trucks: trucks,
        upper_lane_markings: upper_markings,
        lower_lane_markings: lower_markings,
    };
    Ok(HighD {
        tracks: rows_by_vehicle.into_iter().flatten().collect(),
        meta,
        recording,
    })
}

/// A carriageway's markings, sorted; without any, the median's (`other_innermost`), since
/// highD's reader parses every list.
fn complete_markings(own: &[f64], other_innermost: Option<f64>) -> Vec<f64> {
    let mut v: Vec<f64> = own.iter().copied().filter(|m| m.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        v.extend(other_innermost);
    }
    v
}

/// The lane markings of a site in highD's form, from its lanes: each lane as the sign of its
/// traffic's direction along `x` and the `y` of its two borders (trajectory frame, across the
/// observed area, e.g. where the map's lane borders cross its middle). Lanes with traffic
/// towards `-x` are the upper carriageway. Returns `(upper, lower)` in highD `y` (`-y`),
/// sorted, borders closer than 5 cm merged.
#[must_use]
pub fn lane_markings(lanes: &[(f64, [f64; 2])]) -> (Vec<f64>, Vec<f64>) {
    let side = |upper: bool| {
        let mut v: Vec<f64> = lanes
            .iter()
            .filter(|(dir, _)| (*dir < 0.0) == upper)
            .flat_map(|(_, b)| b.iter().map(|y| -y))
            .filter(|y| y.is_finite())
            .collect();
        v.sort_by(f64::total_cmp);
        v.dedup_by(|a, b| (*a - *b).abs() < 0.05);
        v
    };
    (side(true), side(false))
}

/// Markings `;`-separated; a single one is followed by `;`, so pandas keeps it text, as
/// highD's reader needs (a lone number would be read as one and refused by `np.fromstring`).
fn join(v: &[f64]) -> String {
    let mut s = v.iter().map(f64::to_string).collect::<Vec<_>>().join(";");
    if v.len() == 1 {
        s.push(';');
    }
    s
}

/// A CSV field, quoted when it holds a comma, quote or line break.
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_owned()
    }
}

fn write_file(path: &Path, text: &str) -> Result<(), LogError> {
    let mut f = BufWriter::new(File::create(path).map_err(|e| LogError::io(path, e))?);
    f.write_all(text.as_bytes())
        .and_then(|()| f.flush())
        .map_err(|e| LogError::io(path, e))
}

/// Writes `tracks.csv`, `tracksMeta.csv` and `recordingMeta.csv` into `dir` (created if
/// missing), named as highD names them, with the two-digit recording id in front:
/// `<id:02>_tracks.csv`, `<id:02>_tracksMeta.csv`, `<id:02>_recordingMeta.csv`.
///
/// # Errors
/// [`LogError::Config`] for a bad frame rate, [`LogError::Io`] when a file cannot be written.
pub fn write_highd(
    trajectories: &[Trajectory],
    config: &HighDConfig,
    dir: &Path,
) -> Result<HighDExport, LogError> {
    let h = highd(trajectories, config)?;
    std::fs::create_dir_all(dir).map_err(|e| LogError::io(dir, e))?;
    let prefix = format!("{:02}_", config.recording_id);
    let paths = [
        dir.join(format!("{prefix}tracks.csv")),
        dir.join(format!("{prefix}tracksMeta.csv")),
        dir.join(format!("{prefix}recordingMeta.csv")),
    ];
    let mut t = String::with_capacity(h.tracks.len() * 160);
    t.push_str(TRACK_COLUMNS);
    t.push('\n');
    for r in &h.tracks {
        let n = r.neighbours;
        let _ = writeln!(
            t,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.frame,
            r.id,
            r.x,
            r.y,
            r.width,
            r.height,
            r.x_velocity,
            r.y_velocity,
            r.x_acceleration,
            r.y_acceleration,
            r.front_sight_distance,
            r.back_sight_distance,
            r.dhw,
            r.thw,
            r.ttc,
            r.preceding_x_velocity,
            n[0],
            n[1],
            n[2],
            n[3],
            n[4],
            n[5],
            n[6],
            n[7],
            r.lane_id
        );
    }
    write_file(&paths[0], &t)?;
    let mut m = String::from(META_COLUMNS);
    m.push('\n');
    for v in &h.meta {
        let _ = writeln!(
            m,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            v.id,
            v.width,
            v.height,
            v.initial_frame,
            v.final_frame,
            v.num_frames,
            class_name(v.class),
            v.driving_direction,
            v.traveled_distance,
            v.min_x_velocity,
            v.max_x_velocity,
            v.mean_x_velocity,
            v.min_dhw,
            v.min_thw,
            v.min_ttc,
            v.num_lane_changes
        );
    }
    write_file(&paths[1], &m)?;
    let r = &h.recording;
    let mut rec = String::from(RECORDING_COLUMNS);
    rec.push('\n');
    let _ = writeln!(
        rec,
        "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
        r.id,
        r.frame_rate,
        r.location_id,
        r.speed_limit,
        r.month,
        r.week_day,
        r.start_time,
        r.duration,
        r.total_driven_distance,
        r.total_driven_time,
        r.num_vehicles,
        r.num_cars,
        r.num_trucks,
        field(&join(&r.upper_lane_markings)),
        field(&join(&r.lower_lane_markings))
    );
    write_file(&paths[2], &rec)?;
    Ok(HighDExport {
        files: paths,
        track_rows: h.tracks.len(),
        ids: h.meta.iter().map(|m| (m.id, m.track_id)).collect(),
    })
}

/// Columns of the per-sample CSV.
pub const SAMPLE_COLUMNS: &str = "track_id,t_ns,t_secs,x_m,y_m,vx_mps,vy_mps,heading_rad,\
var_x_m2,cov_xy_m2,var_y_m2,var_vx_m2ps2,var_vy_m2ps2,kind,camera,radar,class,length_m,width_m,\
height_m,frame,road_id,lane_id,s_m,t_m,heading_rel_rad,map_x_m,map_y_m,latitude_deg,longitude_deg,\
altitude_m";

/// [`write_samples`] of bare trajectories (no Map or WGS84 positions).
///
/// # Errors
/// [`LogError::Io`] when the file cannot be written.
pub fn write_samples_csv(trajectories: &[Trajectory], path: &Path) -> Result<usize, LogError> {
    let records: Vec<TrajectoryRecord> = trajectories
        .iter()
        .cloned()
        .map(TrajectoryRecord::new)
        .collect();
    write_samples(&records, path)
}

/// Writes every sample of every trajectory, unresampled, one row each (`t_secs` is seconds
/// since the earliest sample; the Map position and WGS84 position of the record's side
/// arrays; optional values are empty when absent). Returns the number of rows.
///
/// # Errors
/// [`LogError::Io`] when the file cannot be written.
pub fn write_samples(records: &[TrajectoryRecord], path: &Path) -> Result<usize, LogError> {
    let t0 = records
        .iter()
        .filter_map(|r| r.trajectory.start())
        .min()
        .unwrap_or_default();
    let opt = |v: Option<f64>| v.map(|v| v.to_string()).unwrap_or_default();
    let mut s = String::from(SAMPLE_COLUMNS);
    s.push('\n');
    let mut rows = 0;
    let mut frames: HashMap<TrackId, &'static str> = HashMap::new();
    for rec in records {
        let tr = &rec.trajectory;
        frames.insert(tr.track_id, crate::foxglove::frame_id(tr.frame));
        for (i, p) in tr.points.iter().enumerate() {
            let map = rec.map_positions_m.as_ref().and_then(|m| m.get(i));
            let geo = rec.wgs84.as_ref().and_then(|g| g.get(i));
            let c = p.covariance;
            let kind = match p.kind {
                SampleKind::Measured => "measured",
                SampleKind::Predicted => "predicted",
                SampleKind::Interpolated => "interpolated",
            };
            let (road, lane, sm, tm, hr) = match &p.lane {
                Some(l) => (
                    field(&l.road_id),
                    l.lane_id.to_string(),
                    l.s_m.to_string(),
                    l.t_m.to_string(),
                    l.heading_rel_rad.to_string(),
                ),
                None => Default::default(),
            };
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},\
                 {},{},{},{},{}",
                tr.track_id.0,
                p.t.as_nanos(),
                p.t.secs_since(t0),
                p.position_m[0],
                p.position_m[1],
                p.velocity_mps[0],
                p.velocity_mps[1],
                p.heading_rad,
                c[0][0],
                c[0][1],
                c[1][1],
                c[2][2],
                c[3][3],
                kind,
                u8::from(p.sensors.camera),
                u8::from(p.sensors.radar),
                tr.class,
                opt(tr.length_m),
                opt(tr.width_m),
                opt(tr.height_m),
                frames.get(&tr.track_id).copied().unwrap_or("setup"),
                road,
                lane,
                sm,
                tm,
                hr,
                opt(map.map(|m| m[0])),
                opt(map.map(|m| m[1])),
                opt(geo.map(|g| g.latitude_deg)),
                opt(geo.map(|g| g.longitude_deg)),
                opt(geo.map(|g| g.altitude_m)),
            );
            rows += 1;
        }
    }
    write_file(path, &s)?;
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;
    use trajx_core::{Sensors, TrajectoryFrame, TrajectoryPoint};

    /// A vehicle driving along `+x` at constant speed in lane `lane` of road "1", with
    /// `s = x` and the lane centre at `y`.
    fn straight(id: u64, x0: f64, y: f64, v: f64, lane: i32, length: f64) -> Trajectory {
        let points = (0..=20)
            .map(|k| {
                let t_s = f64::from(k) * 0.1;
                let x = x0 + v * t_s;
                TrajectoryPoint {
                    t: Timestamp::from_secs_f64(100.0 + t_s),
                    position_m: [x, y],
                    velocity_mps: [v, 0.0],
                    heading_rad: 0.0,
                    covariance: [[0.0; 4]; 4],
                    kind: SampleKind::Measured,
                    sensors: Sensors::RADAR,
                    lane: Some(LaneInfo {
                        road_id: "1".into(),
                        lane_id: lane,
                        s_m: x,
                        t_m: y,
                        heading_rel_rad: 0.0,
                    }),
                }
            })
            .collect();
        Trajectory {
            track_id: TrackId(id),
            class: ObjectClass::Car,
            class_votes: trajx_core::ClassVotes::default(),
            length_m: Some(length),
            width_m: Some(2.0),
            height_m: None,
            frame: TrajectoryFrame::Setup,
            points,
        }
    }

    #[test]
    fn headways_and_neighbours_of_a_platoon() {
        // lane -1: a (front at 0 m, 30 m/s) follows b (front at 50 m, 4 m long, 25 m/s)
        // lane -2 (right of -1 when driving +s): c alongside a, d ahead of a
        let a = straight(10, 0.0, -1.75, 30.0, -1, 5.0);
        let b = straight(11, 50.0, -1.75, 25.0, -1, 4.0);
        let c = straight(12, 1.0, -5.25, 30.0, -2, 5.0);
        let d = straight(13, 80.0, -5.25, 30.0, -2, 5.0);
        let cfg = HighDConfig {
            frame_rate_hz: 10.0,
            ..HighDConfig::default()
        };
        let h = highd(&[a, b, c, d], &cfg).unwrap();
        assert_eq!(h.meta.len(), 4);
        // ids 1..=4 in start order, ties by track id
        let id_of = |t: u64| h.meta.iter().find(|m| m.track_id == TrackId(t)).unwrap().id;
        assert_eq!([id_of(10), id_of(11), id_of(12), id_of(13)], [1, 2, 3, 4]);
        let row = h.tracks.iter().find(|r| r.id == 1 && r.frame == 1).unwrap();
        assert_eq!(row.neighbours[0], 2, "preceding");
        assert!((row.dhw - (50.0 - 4.0)).abs() < 1e-9, "{}", row.dhw);
        assert!((row.thw - 46.0 / 30.0).abs() < 1e-9);
        assert!((row.ttc - 46.0 / 5.0).abs() < 1e-9);
        assert!((row.preceding_x_velocity - 25.0).abs() < 1e-12);
        assert_eq!(row.neighbours[1], 0, "nobody behind a");
        // right lane: c alongside (front 1 m ahead, overlaps), d preceding
        assert_eq!(&row.neighbours[5..8], &[4, 3, 0]);
        assert_eq!(
            &row.neighbours[2..5],
            &[0, 0, 0],
            "no lane left of -1 this way"
        );
        // OpenDRIVE lane -1 without left lanes or markings: highD lane 3 (lane 2 would be the
        // upper carriageway's outermost)
        assert_eq!(row.lane_id, 3);
        // b has a as follower and no preceding: headways 0
        let rb = h.tracks.iter().find(|r| r.id == 2 && r.frame == 1).unwrap();
        assert_eq!((rb.neighbours[0], rb.neighbours[1]), (0, 1));
        assert_eq!((rb.dhw, rb.thw, rb.ttc), (0.0, 0.0, 0.0));
        // the gap closes at 5 m/s over 2 s
        let last = h.tracks.iter().rfind(|r| r.id == 1).unwrap();
        assert_eq!(last.frame, 21);
        assert!((last.dhw - 36.0).abs() < 1e-6, "{}", last.dhw);
        let ma = &h.meta[0];
        assert!((ma.min_dhw - 36.0).abs() < 1e-6);
        assert_eq!(h.meta[1].min_dhw, -1.0);
        assert_eq!(ma.num_frames, 21);
        assert!((ma.traveled_distance - 60.0).abs() < 1e-6);
        // box: front centre at x, heading 0 -> x_min = x - length
        assert!((row.x - (-5.0)).abs() < 1e-12 && (row.width - 5.0).abs() < 1e-12);
        // highD y points the other way: the box [-2.75, -0.75] in y is [0.75, 2.75]
        assert!((row.y - 0.75).abs() < 1e-12 && (row.height - 2.0).abs() < 1e-12);
        assert_eq!(h.recording.num_vehicles, 4);
        assert_eq!(h.recording.num_cars, 4);
        assert!((h.recording.duration - 2.1).abs() < 1e-9);
    }

    #[test]
    fn highd_lane_numbers_from_markings_and_from_opendrive() {
        let lane = |id: i32| LaneInfo {
            road_id: "r".into(),
            lane_id: id,
            s_m: 0.0,
            t_m: 0.0,
            heading_rel_rad: 0.0,
        };
        // two lanes per carriageway: upper 2, 3; lower 5, 6 (highD's numbers)
        let m = [8.5, 12.5, 16.5, 21.0, 25.0, 29.0];
        let none = HashMap::new();
        let got: Vec<i32> = [10.0, 14.0, 18.0, 23.0, 27.0]
            .iter()
            .map(|y| highd_lane_id(&m, *y, None, &none))
            .collect();
        assert_eq!(got, [2, 3, 4, 5, 6]);
        // OpenDRIVE, two left and two right lanes: 2 left lanes on road r
        let left = HashMap::from([("r", 2)]);
        let got: Vec<i32> = [2, 1, -1, -2]
            .iter()
            .map(|k| highd_lane_id(&[], 0.0, Some(&lane(*k)), &left))
            .collect();
        assert_eq!(got, [2, 3, 5, 6]);
        assert_eq!(highd_lane_id(&[], 0.0, None, &left), 0);
    }

    #[test]
    fn lane_markings_split_by_traffic_direction() {
        // lower carriageway (+x) at y in [-7, 0], upper (-x) at y in [0.5, 7.5], Setup y
        let lanes = [
            (1.0, [0.0, -3.5]),
            (1.0, [-3.5, -7.0]),
            (-1.0, [0.5, 4.0]),
            (-1.0, [4.0 + 0.01, 7.5]),
        ];
        let (upper, lower) = lane_markings(&lanes);
        assert_eq!(upper, [-7.5, -4.01, -0.5]);
        assert_eq!(lower, [0.0, 3.5, 7.0]);
        assert_eq!(complete_markings(&[], Some(0.0)), [0.0]);
    }

    #[test]
    fn adjacent_lanes_skip_the_centre_lane() {
        assert_eq!(adjacent_lane(-1, 1.0, 1), 1);
        assert_eq!(adjacent_lane(-1, 1.0, -1), -2);
        assert_eq!(adjacent_lane(2, -1.0, 1), 1);
        assert_eq!(adjacent_lane(1, -1.0, 1), -1);
        assert_eq!(adjacent_lane(1, -1.0, -1), 2);
    }

    #[test]
    fn rejects_bad_frame_rate() {
        let cfg = HighDConfig {
            frame_rate_hz: 0.0,
            ..HighDConfig::default()
        };
        assert!(matches!(highd(&[], &cfg), Err(LogError::Config { .. })));
    }
}
