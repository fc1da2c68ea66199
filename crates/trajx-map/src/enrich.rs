//! Trajectory enrichment: road, lane, `s`, `t` and lane-relative heading for every sample, lane
//! changes as events, samples off the map flagged.
//!
//! Each sample's position is taken into the map frame with `map_from_setup` (a
//! [`trajx_geometry::Pose2`]; pass [`Pose2::IDENTITY`] for a trajectory already in the Map frame)
//! and located with [`Map::locate_with_heading`], so that where roads overlap (junctions) the
//! road the vehicle drives along wins. The vehicle heading used is the sample's `heading_rad`
//! taken into the map frame; `heading_rel_rad` in [`LaneInfo`] is that heading minus the lane's
//! travel direction, wrapped to `(-pi, pi]`.
//!
//! Events: between two consecutive on-map samples,
//! - on the same road, a different lane id is a [`LaneEventKind::LaneChange`] unless the two
//!   lanes are linked across a lane-section border (`<lane><link>`), which is the same lane
//!   renumbered;
//! - on different roads it is a [`LaneEventKind::RoadTransition`].
//!
//! Off-map samples between them do not break the comparison: the last on-map sample before a
//! gap is compared with the first one after it. No hysteresis is applied; the smoothed
//! trajectories the tracker hands over do not dither across lane lines sample by sample, and a
//! caller who wants a minimum dwell can filter the events by time.

use serde::{Deserialize, Serialize};
use trajx_core::{LaneInfo, Timestamp, Trajectory};
use trajx_geometry::Pose2;

use crate::index::{Location, Map};

/// A road and lane.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct LaneKey {
    /// OpenDRIVE road id.
    pub road_id: String,
    /// OpenDRIVE lane id.
    pub lane_id: i32,
}

/// Which way a lane change went, seen in the vehicle's direction of travel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Direction {
    /// To the lane on the vehicle's left.
    Left,
    /// To the lane on the vehicle's right.
    Right,
}

/// What kind of event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum LaneEventKind {
    /// A change to another lane of the same road.
    LaneChange {
        /// Left or right, relative to the vehicle's heading.
        direction: Direction,
    },
    /// A move onto another road (through a link or a junction).
    RoadTransition,
}

/// A lane change or road transition on a trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LaneEvent {
    /// Index of the first sample in the new lane.
    pub index: usize,
    /// Its time.
    pub t: Timestamp,
    /// Lane before.
    pub from: LaneKey,
    /// Lane after.
    pub to: LaneKey,
    /// What happened.
    pub kind: LaneEventKind,
}

/// The outcome of [`enrich`].
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Enrichment {
    /// Lane changes and road transitions in time order.
    pub events: Vec<LaneEvent>,
    /// Indices of the samples that lie on no lane of the map (their `lane` is `None`).
    pub off_map: Vec<usize>,
}

impl Enrichment {
    /// Only the lane changes.
    pub fn lane_changes(&self) -> impl Iterator<Item = &LaneEvent> {
        self.events
            .iter()
            .filter(|e| matches!(e.kind, LaneEventKind::LaneChange { .. }))
    }
}

/// Fills `lane` of every sample of `traj` and returns the lane events and the off-map samples.
/// Samples off the map get `lane = None` (a previous value is overwritten).
pub fn enrich(map: &Map, traj: &mut Trajectory, map_from_setup: &Pose2) -> Enrichment {
    let mut out = Enrichment::default();
    let mut prev: Option<Location> = None;
    for (i, pt) in traj.points.iter_mut().enumerate() {
        let p = map_from_setup.transform_point(pt.position_m);
        let heading = map_from_setup.transform_heading(pt.heading_rad);
        let Some(loc) = map.locate_with_heading(p, Some(heading)) else {
            pt.lane = None;
            out.off_map.push(i);
            continue;
        };
        let road_id = map.road_id(&loc).to_owned();
        pt.lane = Some(LaneInfo {
            road_id: road_id.clone(),
            lane_id: loc.lane_id,
            s_m: loc.s_m,
            t_m: loc.t_m,
            heading_rel_rad: crate::wrap_angle(heading - loc.lane_heading_rad),
        });
        if let Some(pr) = prev {
            let kind = if pr.road != loc.road {
                Some(LaneEventKind::RoadTransition)
            } else if pr.lane_id != loc.lane_id && !renumbered(map, &pr, &loc) {
                Some(LaneEventKind::LaneChange {
                    direction: direction(map, &pr, &loc, heading),
                })
            } else {
                None
            };
            if let Some(kind) = kind {
                out.events.push(LaneEvent {
                    index: i,
                    t: pt.t,
                    from: LaneKey {
                        road_id: map.road_id(&pr).to_owned(),
                        lane_id: pr.lane_id,
                    },
                    to: LaneKey {
                        road_id,
                        lane_id: loc.lane_id,
                    },
                    kind,
                });
            }
        }
        prev = Some(loc);
    }
    out
}

/// Whether `a` and `b` (same road, different sections) are the same lane across a section
/// border: linked by `<lane><link>` in either direction.
fn renumbered(map: &Map, a: &Location, b: &Location) -> bool {
    if a.section == b.section {
        return false;
    }
    let Some(road) = map.roads().get(a.road) else {
        return false;
    };
    let (Some(la), Some(lb)) = (
        road.lane(a.section, a.lane_id),
        road.lane(b.section, b.lane_id),
    ) else {
        return false;
    };
    if a.section < b.section {
        la.successors.contains(&b.lane_id) || lb.predecessors.contains(&a.lane_id)
    } else {
        la.predecessors.contains(&b.lane_id) || lb.successors.contains(&a.lane_id)
    }
}

/// Left or right in the vehicle's heading: the sign of the lateral move (`t` of the new lane's
/// centre minus the old one's) against the vehicle's direction along the reference line.
fn direction(map: &Map, a: &Location, b: &Location, heading_rad: f64) -> Direction {
    let ca = a.t_m - a.offset_from_center_m;
    let cb = b.t_m - b.offset_from_center_m;
    let forward = map.roads().get(b.road).map_or(1.0, |r| {
        let h = r.reference_pose(b.s_m).hdg_rad;
        if crate::wrap_angle(heading_rad - h).abs() <= std::f64::consts::FRAC_PI_2 {
            1.0
        } else {
            -1.0
        }
    });
    if (cb - ca) * forward >= 0.0 {
        Direction::Left
    } else {
        Direction::Right
    }
}
