use serde::{Deserialize, Serialize};

use crate::{ClassVotes, Cov4, ObjectClass, Timestamp, TrackId};

/// How a trajectory sample came about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SampleKind {
    /// A measurement was applied at this time.
    #[default]
    Measured,
    /// No measurement: the motion model carried the state (keep-alive gaps).
    Predicted,
    /// Resampled between measured or predicted samples.
    Interpolated,
}

/// Which sensor modalities contributed to a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct Sensors {
    /// A camera measurement.
    pub camera: bool,
    /// A radar measurement.
    pub radar: bool,
}

impl Sensors {
    /// Only a camera.
    pub const CAMERA: Self = Self {
        camera: true,
        radar: false,
    };
    /// Only a radar.
    pub const RADAR: Self = Self {
        camera: false,
        radar: true,
    };
    /// No sensor (predicted or interpolated samples).
    pub const NONE: Self = Self {
        camera: false,
        radar: false,
    };

    /// Both sets together.
    #[must_use]
    pub const fn union(self, other: Self) -> Self {
        Self {
            camera: self.camera || other.camera,
            radar: self.radar || other.radar,
        }
    }
}

/// Where a sample lies on an OpenDRIVE map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LaneInfo {
    /// OpenDRIVE road id.
    pub road_id: String,
    /// OpenDRIVE lane id (negative: right of the reference line).
    pub lane_id: i32,
    /// Distance along the road's reference line, metres.
    pub s_m: f64,
    /// Lateral offset from the reference line, metres, positive left.
    pub t_m: f64,
    /// Heading relative to the lane direction, radians.
    pub heading_rel_rad: f64,
}

/// The frame a trajectory's positions are expressed in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrajectoryFrame {
    /// The sensor mount's frame (paper Fig. 3): `x` down the road along the boresight, `y` left.
    #[default]
    Setup,
    /// The road plane of the homography.
    Road,
    /// The OpenDRIVE map's inertial frame.
    Map,
}

/// One sample of a trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryPoint {
    /// Sample time.
    pub t: Timestamp,
    /// Position `[x, y]` of the track reference point (front centre), metres.
    pub position_m: [f64; 2],
    /// Velocity `[vx, vy]`, m/s.
    pub velocity_mps: [f64; 2],
    /// Heading, radians, counter-clockwise from `x`.
    pub heading_rad: f64,
    /// Covariance of `[x, y, vx, vy]`.
    pub covariance: Cov4,
    /// Measured, predicted or interpolated.
    pub kind: SampleKind,
    /// Which sensors contributed.
    pub sensors: Sensors,
    /// Lane information, when a map is loaded and the sample is on it.
    pub lane: Option<LaneInfo>,
}

/// A finished, smoothed track: one vehicle's path with one class and one set of dimensions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// The track it came from.
    pub track_id: TrackId,
    /// One class for the whole track.
    pub class: ObjectClass,
    /// The votes that decided `class` (absent in files written before it existed: all zero).
    #[serde(default)]
    pub class_votes: ClassVotes,
    /// Vehicle length, metres, when known.
    pub length_m: Option<f64>,
    /// Vehicle width, metres, when known.
    pub width_m: Option<f64>,
    /// Vehicle height, metres, when known.
    pub height_m: Option<f64>,
    /// Frame of `points`.
    pub frame: TrajectoryFrame,
    /// Samples in time order.
    pub points: Vec<TrajectoryPoint>,
}

impl Trajectory {
    /// Time of the first sample.
    #[must_use]
    pub fn start(&self) -> Option<Timestamp> {
        self.points.first().map(|p| p.t)
    }

    /// Time of the last sample.
    #[must_use]
    pub fn end(&self) -> Option<Timestamp> {
        self.points.last().map(|p| p.t)
    }

    /// The state linearly interpolated to time `t` (position, velocity, heading on the shorter
    /// arc); `None` outside `[start, end]` or for an empty trajectory.
    #[must_use]
    pub fn interpolate(&self, t: Timestamp) -> Option<TrajectoryPoint> {
        let pts = &self.points;
        let first = pts.first()?;
        let last = pts.last()?;
        if t < first.t || t > last.t {
            return None;
        }
        let i = pts.partition_point(|p| p.t <= t);
        if i == 0 {
            return Some(first.clone());
        }
        let a = &pts[i - 1];
        if a.t == t || i == pts.len() {
            return Some(a.clone());
        }
        let b = &pts[i];
        let span = b.t.secs_since(a.t);
        let w = if span > 0.0 {
            t.secs_since(a.t) / span
        } else {
            0.0
        };
        let lerp = |x: f64, y: f64| x + w * (y - x);
        let mut cov = a.covariance;
        for (r, row) in cov.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = lerp(a.covariance[r][c], b.covariance[r][c]);
            }
        }
        Some(TrajectoryPoint {
            t,
            position_m: crate::lerp2(a.position_m, b.position_m, w),
            velocity_mps: crate::lerp2(a.velocity_mps, b.velocity_mps, w),
            heading_rad: crate::lerp_heading_rad(a.heading_rad, b.heading_rad, w),
            covariance: cov,
            kind: SampleKind::Interpolated,
            sensors: Sensors::NONE,
            lane: None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pt(t_s: f64, x: f64, h: f64) -> TrajectoryPoint {
        TrajectoryPoint {
            t: Timestamp::from_secs_f64(t_s),
            position_m: [x, 0.0],
            velocity_mps: [1.0, 0.0],
            heading_rad: h,
            covariance: [[0.0; 4]; 4],
            kind: SampleKind::Measured,
            sensors: Sensors::RADAR,
            lane: None,
        }
    }

    #[test]
    fn interpolates_inside_and_refuses_outside() {
        let pi = std::f64::consts::PI;
        let tr = Trajectory {
            track_id: TrackId(1),
            class: ObjectClass::Car,
            class_votes: ClassVotes::default(),
            length_m: None,
            width_m: None,
            height_m: None,
            frame: TrajectoryFrame::Setup,
            points: vec![pt(0.0, 0.0, pi - 0.1), pt(1.0, 10.0, -pi + 0.1)],
        };
        let m = tr.interpolate(Timestamp::from_secs_f64(0.5)).unwrap();
        assert!((m.position_m[0] - 5.0).abs() < 1e-9);
        // heading crosses +-pi along the short arc
        assert!((m.heading_rad.abs() - pi).abs() < 1e-9, "{}", m.heading_rad);
        assert_eq!(m.kind, SampleKind::Interpolated);
        assert!(tr.interpolate(Timestamp::from_secs_f64(1.5)).is_none());
        assert_eq!(
            tr.interpolate(Timestamp::from_secs_f64(1.0))
                .unwrap()
                .position_m[0],
            10.0
        );
    }
}
