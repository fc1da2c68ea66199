//! Geometry of one road: the reference line at `s`, lane boundaries at `(s, side)`, points at
//! `(s, t)` and the lane at `(s, t)`.
//!
//! Conventions (ASAM OpenDRIVE): `s` runs along the reference line from the road start, `t` is
//! the lateral offset, positive to the left. The centre lane (id 0) lies at `t = laneOffset(s)`;
//! left lanes (ids 1, 2, ...) stack outwards to the left of it, right lanes (ids -1, -2, ...) to
//! the right, each as wide as its `<width>` cubic at `s - section start`. Lateral profile
//! (superelevation) and lane heights are not modelled: points lie in the plane of the plan view.

use crate::curve::CurvePose;
use crate::model::{Lane, LaneSection, Road, TrafficRule, eval_records};

/// A side of the reference line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    /// Positive `t`, positive lane ids.
    Left,
    /// Negative `t`, negative lane ids.
    Right,
}

/// The lane found at some `(s, t)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaneHit {
    /// Index of the lane section in [`Road::lane_sections`].
    pub section: usize,
    /// Lane id.
    pub lane_id: i32,
    /// `t` of the lane's inner boundary (towards the centre lane), metres.
    pub inner_t_m: f64,
    /// `t` of the lane's outer boundary, metres.
    pub outer_t_m: f64,
    /// `d t_centre / d s` of the lane's centre line.
    pub center_slope: f64,
}

impl LaneHit {
    /// `t` of the lane's centre line, metres.
    #[must_use]
    pub fn center_t_m(&self) -> f64 {
        0.5 * (self.inner_t_m + self.outer_t_m)
    }

    /// Width of the lane, metres.
    #[must_use]
    pub fn width_m(&self) -> f64 {
        (self.outer_t_m - self.inner_t_m).abs()
    }
}

impl Road {
    /// The reference-line pose at `s_m` (clamped to `[0, length]`): position, heading and
    /// curvature. Continuous across geometries as far as the file's geometries join up.
    #[must_use]
    #[inline]
    pub fn reference_pose(&self, s_m: f64) -> CurvePose {
        let s = s_m.clamp(0.0, self.length_m.max(0.0));
        let i = self.plan_view.partition_point(|g| g.s_m <= s).max(1) - 1;
        match self.plan_view.get(i) {
            Some(g) => g.eval(s - g.s_m),
            None => CurvePose::default(),
        }
    }

    /// Elevation of the reference line at `s_m`, metres (0 without an elevation profile).
    #[must_use]
    pub fn elevation_m(&self, s_m: f64) -> f64 {
        eval_records(&self.elevation, s_m).0
    }

    /// The lane offset (`t` of the centre lane) and its slope at `s_m`.
    #[must_use]
    #[inline]
    pub fn lane_offset(&self, s_m: f64) -> (f64, f64) {
        eval_records(&self.lane_offsets, s_m)
    }

    /// The lane offset and its slope at `s_m` as seen from lane section `section`: at the
    /// section's end the offset record in force before it (the limit from the left), so that a
    /// section is drawn with its own offset up to its end even where the next section starts
    /// with a jump (RoadRunner writes such jumps together with renumbered lanes).
    #[must_use]
    pub fn lane_offset_in(&self, section: &LaneSection, s_m: f64) -> (f64, f64) {
        if s_m >= section.s_end_m && s_m > section.s_m {
            crate::model::eval_records_left(&self.lane_offsets, s_m)
        } else {
            self.lane_offset(s_m)
        }
    }

    /// Index of the lane section that holds `s_m` (the last one starting at or before it; the
    /// first one before the road start). `None` for a road without lane sections.
    #[must_use]
    #[inline]
    pub fn section_index(&self, s_m: f64) -> Option<usize> {
        if self.lane_sections.is_empty() {
            return None;
        }
        Some(self.lane_sections.partition_point(|l| l.s_m <= s_m).max(1) - 1)
    }

    /// The point at `(s_m, t_m)` in the map frame.
    #[must_use]
    #[inline]
    pub fn point_at(&self, s_m: f64, t_m: f64) -> [f64; 2] {
        let p = self.reference_pose(s_m);
        let (sh, ch) = p.hdg_rad.sin_cos();
        [p.x_m - sh * t_m, p.y_m + ch * t_m]
    }

    /// The lanes of `side` at `s_m`, from the centre out, each with its outer boundary `t`.
    /// The centre lane's `t` is [`Road::lane_offset`].
    #[must_use]
    pub fn lane_boundaries(&self, s_m: f64, side: Side) -> Vec<(i32, f64)> {
        let Some(si) = self.section_index(s_m) else {
            return Vec::new();
        };
        let sec = &self.lane_sections[si];
        let ds = s_m - sec.s_m;
        let mut t = self.lane_offset(s_m).0;
        let (lanes, sign) = side_lanes(sec, side);
        lanes
            .iter()
            .map(|l| {
                t += sign * l.width_at(ds).0;
                (l.id, t)
            })
            .collect()
    }

    /// Width of lane `lane_id` at `s_m`, metres; `None` when the lane does not exist there.
    #[must_use]
    pub fn lane_width(&self, s_m: f64, lane_id: i32) -> Option<f64> {
        let sec = &self.lane_sections[self.section_index(s_m)?];
        let ds = s_m - sec.s_m;
        let lanes = if lane_id > 0 { &sec.left } else { &sec.right };
        lanes
            .iter()
            .find(|l| l.id == lane_id)
            .map(|l| l.width_at(ds).0)
    }

    /// Total width of the lanes on `side` at `s_m` (not counting the lane offset), metres.
    #[must_use]
    pub fn side_width(&self, s_m: f64, side: Side) -> f64 {
        let Some(si) = self.section_index(s_m) else {
            return 0.0;
        };
        let sec = &self.lane_sections[si];
        let ds = s_m - sec.s_m;
        side_lanes(sec, side)
            .0
            .iter()
            .map(|l| l.width_at(ds).0)
            .sum()
    }

    /// `t` of the centre line of lane `lane_id` at `s_m`; `None` when it does not exist there.
    #[must_use]
    pub fn lane_center_t(&self, s_m: f64, lane_id: i32) -> Option<f64> {
        let side = if lane_id > 0 { Side::Left } else { Side::Right };
        let b = self.lane_boundaries(s_m, side);
        let i = b.iter().position(|(id, _)| *id == lane_id)?;
        let inner = if i == 0 {
            self.lane_offset(s_m).0
        } else {
            b[i - 1].1
        };
        Some(0.5 * (inner + b[i].1))
    }

    /// The lane at `(s_m, t_m)`: the one whose boundaries enclose `t_m` (a point on a shared
    /// boundary goes to the inner lane). Lanes of zero width never match. `None` off the road
    /// (beyond the outermost lane, or outside `[0, length]`).
    #[must_use]
    #[inline]
    pub fn lane_at(&self, s_m: f64, t_m: f64) -> Option<LaneHit> {
        if s_m < 0.0 || s_m > self.length_m {
            return None;
        }
        let section = self.section_index(s_m)?;
        let sec = &self.lane_sections[section];
        let ds = s_m - sec.s_m;
        let (off, off_slope) = self.lane_offset(s_m);
        let (side, sign) = if t_m >= off {
            (&sec.left, 1.0)
        } else {
            (&sec.right, -1.0)
        };
        let (mut inner, mut inner_slope) = (off, off_slope);
        for l in side {
            let (w, dw) = l.width_at(ds);
            let outer = inner + sign * w;
            let outer_slope = inner_slope + sign * dw;
            if w > 0.0 && (t_m - inner) * sign >= 0.0 && (outer - t_m) * sign >= 0.0 {
                return Some(LaneHit {
                    section,
                    lane_id: l.id,
                    inner_t_m: inner,
                    outer_t_m: outer,
                    center_slope: 0.5 * (inner_slope + outer_slope),
                });
            }
            inner = outer;
            inner_slope = outer_slope;
        }
        None
    }

    /// The lane record of `hit`.
    #[must_use]
    pub fn lane(&self, section: usize, lane_id: i32) -> Option<&Lane> {
        let sec = self.lane_sections.get(section)?;
        match lane_id.signum() {
            1 => sec.left.iter().find(|l| l.id == lane_id),
            -1 => sec.right.iter().find(|l| l.id == lane_id),
            _ => sec.center.as_ref(),
        }
    }

    /// Heading of the travel direction of the lane in `hit` at `s_m`, radians: the tangent of the
    /// lane's centre line (which differs from the reference heading where widths or the lane
    /// offset change), reversed for lanes against the reference direction (left lanes under
    /// right-hand traffic, right lanes under left-hand traffic).
    #[must_use]
    #[inline]
    pub fn lane_heading(&self, s_m: f64, hit: &LaneHit) -> f64 {
        self.lane_heading_at(&self.reference_pose(s_m), hit)
    }

    /// [`Road::lane_heading`] with the reference pose at `s` already evaluated.
    #[must_use]
    #[inline]
    pub fn lane_heading_at(&self, pose: &CurvePose, hit: &LaneHit) -> f64 {
        let tc = hit.center_t_m();
        let along = 1.0 - pose.curvature * tc;
        let mut h = pose.hdg_rad + hit.center_slope.atan2(along);
        let forward = match self.rule {
            TrafficRule::RightHand => hit.lane_id < 0,
            TrafficRule::LeftHand => hit.lane_id > 0,
        };
        if !forward {
            h += std::f64::consts::PI;
        }
        crate::wrap_angle(h)
    }

    /// The largest `|t|` any lane boundary reaches at `s_m` (the road's lateral reach).
    #[must_use]
    pub fn reach_m(&self, s_m: f64) -> f64 {
        let off = self.lane_offset(s_m).0;
        let l = off + self.side_width(s_m, Side::Left);
        let r = off - self.side_width(s_m, Side::Right);
        l.abs().max(r.abs()).max(off.abs())
    }
}

fn side_lanes(sec: &LaneSection, side: Side) -> (&[Lane], f64) {
    match side {
        Side::Left => (&sec.left, 1.0),
        Side::Right => (&sec.right, -1.0),
    }
}
