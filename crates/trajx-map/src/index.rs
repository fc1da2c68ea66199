//! [`Map`]: a parsed OpenDRIVE document with a spatial index, and the inverse lookup from a
//! map-frame point to `(road, lane, s, t, lane heading)`.
//!
//! The index samples every road's reference line into chords (at most
//! [`IndexConfig::segment_max_m`] long and turning at most [`IndexConfig::segment_max_turn_rad`]),
//! gives each chord the lateral band `[t_lo, t_hi]` its road's lanes cover there (plus a margin),
//! and files the chord under every cell of a uniform grid that the band's bounding box touches. A lookup visits the chords of one cell,
//! drops those whose perpendicular band cannot hold the point, projects onto the chord for a first
//! `s`, refines it by Newton's method on the true reference line (the foot of the perpendicular),
//! and asks the road which lane holds the resulting `t`.

use std::path::Path;

use crate::curve::CurvePose;
use crate::error::MapError;
use crate::model::{LaneType, OpenDrive, Road};
use crate::road::LaneHit;

/// Tuning of the spatial index.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IndexConfig {
    /// Grid cell edge, metres (default 4 m).
    pub cell_m: f64,
    /// Longest chord of a reference line, metres (default 2 m).
    pub segment_max_m: f64,
    /// Largest heading change along one chord, radians (default 0.05 rad).
    pub segment_max_turn_rad: f64,
    /// Extra lateral margin around a road's lanes, metres (default 1 m), covering width changes
    /// between the samples the band is taken at and the chord's sagitta.
    pub margin_m: f64,
    /// Where roads overlap, the score [`Map::locate_with_heading`] adds per radian between the
    /// vehicle heading and a lane's travel direction (default 2: a lane whose direction is
    /// 0.5 rad off counts like one whose centre is a half lane width further away).
    pub heading_weight_per_rad: f64,
    /// The score added for a non-drivable lane (shoulder, sidewalk, ...; default 0.5 half
    /// lane widths), so that a drivable lane wins where a shoulder of another road overlaps it.
    pub non_drivable_penalty: f64,
}

impl Default for IndexConfig {
    fn default() -> Self {
        Self {
            cell_m: 4.0,
            segment_max_m: 2.0,
            segment_max_turn_rad: 0.05,
            margin_m: 1.0,
            heading_weight_per_rad: 2.0,
            non_drivable_penalty: 0.5,
        }
    }
}

/// Where a point lies on the map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Location {
    /// Index of the road in [`OpenDrive::roads`].
    pub road: usize,
    /// Index of the lane section in that road's `lane_sections`.
    pub section: usize,
    /// Lane id.
    pub lane_id: i32,
    /// Distance along the reference line, metres.
    pub s_m: f64,
    /// Lateral offset from the reference line, metres, positive left.
    pub t_m: f64,
    /// Heading of the lane's travel direction at `s`, radians (map frame).
    pub lane_heading_rad: f64,
    /// Lateral offset from the lane's centre line, metres, positive left (of the reference
    /// direction).
    pub offset_from_center_m: f64,
    /// Width of the lane at `s`, metres.
    pub lane_width_m: f64,
}

#[derive(Debug, Clone, Copy)]
struct Segment {
    road: u32,
    s0: f64,
    s1: f64,
    p0: [f64; 2],
    dir: [f64; 2],
    len: f64,
    /// Lateral band (signed distance from the chord, positive left) the road's lanes cover.
    t_lo: f64,
    t_hi: f64,
    /// Along-chord slack: on the outside of a bend the perpendicular bands of neighbouring
    /// chords leave a wedge `|t| * turn` wide that neither covers exactly.
    slack: f64,
}

/// A parsed map with its spatial index.
#[derive(Debug, Clone)]
pub struct Map {
    doc: OpenDrive,
    segments: Vec<Segment>,
    origin: [f64; 2],
    cell_m: f64,
    heading_weight_per_rad: f64,
    non_drivable_penalty: f64,
    nx: usize,
    ny: usize,
    /// Chords not in the grid (see [`Map::with_config`]), visited by every lookup.
    wide: Vec<u32>,
    /// CSR layout: the chords of cell `c` are `items[starts[c]..starts[c + 1]]`.
    starts: Vec<u32>,
    items: Vec<u32>,
}

/// The most grid cells an index holds (16 MB of cell starts).
const MAX_CELLS: f64 = 4_000_000.0;
/// The most grid cells one chord is filed under.
const MAX_CELLS_PER_CHORD: usize = 4096;
/// The most (cell, chord) entries of an index (256 MB).
const MAX_ENTRIES: usize = 64_000_000;
/// The most chords one geometry is cut into.
const MAX_CHORDS_PER_GEOMETRY: f64 = 100_000.0;
/// Newton iterations for the foot of the perpendicular.
const NEWTON_ITERS: usize = 20;
/// Along-track residual below which the foot has converged, metres.
const NEWTON_TOL_M: f64 = 1e-10;
/// Along-track residual a foot clamped to a road end may keep and still count as on the road,
/// metres.
const END_TOL_M: f64 = 1e-3;
/// Along-track residual an interior foot may keep, metres: where two geometries meet with a
/// slight kink (rounding in the file) the outside of the kink has no exact perpendicular foot.
const KINK_TOL_M: f64 = 0.05;

impl Map {
    /// Reads and indexes an OpenDRIVE file with the default [`IndexConfig`].
    ///
    /// # Errors
    /// [`MapError::Io`] when it cannot be read, and whatever [`crate::parse_str`] reports.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, MapError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| MapError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(Self::new(crate::parse_str(&text)?))
    }

    /// Indexes a parsed document with the default [`IndexConfig`].
    #[must_use]
    pub fn new(doc: OpenDrive) -> Self {
        Self::with_config(doc, IndexConfig::default())
    }

    /// Indexes a parsed document. Non-positive or non-finite config values fall back to the
    /// defaults.
    #[must_use]
    pub fn with_config(doc: OpenDrive, cfg: IndexConfig) -> Self {
        let def = IndexConfig::default();
        let pick = |v: f64, d: f64| if v.is_finite() && v > 0.0 { v } else { d };
        let cell_m = pick(cfg.cell_m, def.cell_m);
        let seg_max = pick(cfg.segment_max_m, def.segment_max_m);
        let turn_max = pick(cfg.segment_max_turn_rad, def.segment_max_turn_rad);
        let margin = if cfg.margin_m.is_finite() && cfg.margin_m >= 0.0 {
            cfg.margin_m
        } else {
            def.margin_m
        };
        let mut segments = Vec::new();
        for (ri, road) in doc.roads.iter().enumerate() {
            let Ok(ri) = u32::try_from(ri) else { break };
            let mut cuts = Vec::new();
            for (gi, g) in road.plan_view.iter().enumerate() {
                let end = road
                    .plan_view
                    .get(gi + 1)
                    .map_or(road.length_m, |n| n.s_m)
                    .min(road.length_m);
                let (a, b) = (g.s_m.max(0.0), end);
                if b <= a {
                    continue;
                }
                // the largest |curvature| along the piece, from its ends and middle
                let kmax = [0.0, 0.5, 1.0]
                    .iter()
                    .map(|f| g.eval(f * (b - a)).curvature.abs())
                    .fold(0.0, f64::max);
                let step = if kmax > 0.0 {
                    seg_max.min(turn_max / kmax)
                } else {
                    seg_max
                };
                let n = ((b - a) / step).ceil().clamp(1.0, MAX_CHORDS_PER_GEOMETRY) as usize;
                for i in 0..n {
                    cuts.push(a + (b - a) * i as f64 / n as f64);
                }
            }
            cuts.push(road.length_m);
            for w in cuts.windows(2) {
                let (s0, s1) = (w[0], w[1]);
                let p0 = road.reference_pose(s0);
                let p1 = road.reference_pose(s1);
                let d = [p1.x_m - p0.x_m, p1.y_m - p0.y_m];
                let len = d[0].hypot(d[1]);
                let dir = if len > 1e-12 {
                    [d[0] / len, d[1] / len]
                } else {
                    let (s, c) = p0.hdg_rad.sin_cos();
                    [c, s]
                };
                let (mut t_lo, mut t_hi) = (f64::INFINITY, f64::NEG_INFINITY);
                for sm in [s0, 0.5 * (s0 + s1), s1] {
                    let off = road.lane_offset(sm).0;
                    t_hi = t_hi.max(off + road.side_width(sm, crate::Side::Left));
                    t_lo = t_lo.min(off - road.side_width(sm, crate::Side::Right));
                }
                let (t_lo, t_hi) = (t_lo - margin, t_hi + margin);
                let turn = crate::wrap_angle(p1.hdg_rad - p0.hdg_rad).abs();
                let finite = [p0.x_m, p0.y_m, dir[0], dir[1], len, t_lo, t_hi, turn]
                    .iter()
                    .all(|v| v.is_finite());
                if !finite {
                    tracing::warn!(road = %road.id, s0, "skipping a chord with non-finite geometry");
                    continue;
                }
                segments.push(Segment {
                    road: ri,
                    s0,
                    s1,
                    p0: [p0.x_m, p0.y_m],
                    dir,
                    len,
                    t_lo,
                    t_hi,
                    slack: t_lo.abs().max(t_hi.abs()) * turn + 0.05 * len + 1e-6,
                });
            }
        }
        // grid extent
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        let boxes: Vec<([f64; 2], [f64; 2])> = segments
            .iter()
            .map(|g| {
                // the band's corners, with the along-chord slack
                let (a, b) = (-g.slack, g.len + g.slack);
                let n = [-g.dir[1], g.dir[0]];
                let (mut bl, mut bh) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
                for u in [a, b] {
                    for t in [g.t_lo, g.t_hi] {
                        for k in 0..2 {
                            let c = g.p0[k] + g.dir[k] * u + n[k] * t;
                            bl[k] = bl[k].min(c);
                            bh[k] = bh[k].max(c);
                        }
                    }
                }
                for k in 0..2 {
                    lo[k] = lo[k].min(bl[k]);
                    hi[k] = hi[k].max(bh[k]);
                }
                (bl, bh)
            })
            .collect();
        if boxes.is_empty() {
            lo = [0.0, 0.0];
            hi = [0.0, 0.0];
        }
        // at most MAX_CELLS cells: a map spread far and wide gets coarser cells
        let area = (hi[0] - lo[0]).max(0.0) * (hi[1] - lo[1]).max(0.0);
        let cell_m = cell_m.max((area / MAX_CELLS).sqrt());
        let dims = |k: usize| {
            (((hi[k] - lo[k]) / cell_m).floor() as usize)
                .saturating_add(1)
                .min(1 << 14)
        };
        let (nx, ny) = (dims(0), dims(1));
        let mut counts = vec![0u32; nx * ny + 1];
        let cell_range = |bl: [f64; 2], bh: [f64; 2]| {
            let c = |v: f64, o: f64, n: usize| {
                (((v - o) / cell_m).floor().max(0.0) as usize).min(n - 1)
            };
            (
                c(bl[0], lo[0], nx),
                c(bh[0], lo[0], nx),
                c(bl[1], lo[1], ny),
                c(bh[1], lo[1], ny),
            )
        };
        // Chords whose band covers more than MAX_CELLS_PER_CHORD cells (absurd widths), and all
        // chords once MAX_ENTRIES is spent, go to a list every lookup visits instead.
        let mut wide = Vec::new();
        let mut gridded = vec![false; boxes.len()];
        let mut budget = MAX_ENTRIES;
        for (si, (bl, bh)) in boxes.iter().enumerate() {
            let (x0, x1, y0, y1) = cell_range(*bl, *bh);
            let cells = (x1.saturating_sub(x0) + 1).saturating_mul(y1.saturating_sub(y0) + 1);
            if cells > MAX_CELLS_PER_CHORD || cells > budget {
                if let Ok(si) = u32::try_from(si) {
                    wide.push(si);
                }
                continue;
            }
            budget -= cells;
            gridded[si] = true;
            for y in y0..=y1 {
                for x in x0..=x1 {
                    counts[y * nx + x + 1] += 1;
                }
            }
        }
        for i in 1..counts.len() {
            counts[i] += counts[i - 1];
        }
        let starts = counts;
        let total = starts.last().copied().unwrap_or(0) as usize;
        let mut fill = starts.clone();
        let mut items = vec![0u32; total];
        for (si, (bl, bh)) in boxes.iter().enumerate() {
            if !gridded[si] {
                continue;
            }
            let Ok(si) = u32::try_from(si) else { break };
            let (x0, x1, y0, y1) = cell_range(*bl, *bh);
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let c = y * nx + x;
                    items[fill[c] as usize] = si;
                    fill[c] += 1;
                }
            }
        }
        if !wide.is_empty() {
            tracing::warn!(
                chords = wide.len(),
                "map index: chords with very wide lane bands are checked on every lookup"
            );
        }
        tracing::debug!(
            roads = doc.roads.len(),
            segments = segments.len(),
            cells = nx * ny,
            entries = items.len(),
            "map index built"
        );
        Self {
            doc,
            segments,
            origin: lo,
            cell_m,
            heading_weight_per_rad: if cfg.heading_weight_per_rad.is_finite()
                && cfg.heading_weight_per_rad >= 0.0
            {
                cfg.heading_weight_per_rad
            } else {
                def.heading_weight_per_rad
            },
            non_drivable_penalty: if cfg.non_drivable_penalty.is_finite() {
                cfg.non_drivable_penalty
            } else {
                def.non_drivable_penalty
            },
            wide,
            nx,
            ny,
            starts,
            items,
        }
    }

    /// The parsed document.
    #[must_use]
    pub fn doc(&self) -> &OpenDrive {
        &self.doc
    }

    /// The roads.
    #[must_use]
    pub fn roads(&self) -> &[Road] {
        &self.doc.roads
    }

    /// The map's geo-reference (projection and header offset).
    ///
    /// # Errors
    /// [`MapError::GeoReference`] when the header has none or it is not supported.
    pub fn geo_reference(&self) -> Result<crate::GeoReference, MapError> {
        crate::GeoReference::from_header(&self.doc.header)
    }

    /// Number of reference-line chords in the index.
    #[must_use]
    pub fn segment_count(&self) -> usize {
        self.segments.len()
    }

    fn cell_items(&self, p: [f64; 2]) -> &[u32] {
        let fx = (p[0] - self.origin[0]) / self.cell_m;
        let fy = (p[1] - self.origin[1]) / self.cell_m;
        if fx.is_nan() || fy.is_nan() || fx < 0.0 || fy < 0.0 {
            return &[];
        }
        let (x, y) = (fx as usize, fy as usize);
        if x >= self.nx || y >= self.ny {
            return &[];
        }
        let c = y * self.nx + x;
        &self.items[self.starts[c] as usize..self.starts[c + 1] as usize]
    }

    /// Every road lane that holds the map-frame point `p` (one entry per road; roads overlap in
    /// junctions). Clears `out` first.
    pub fn locate_all(&self, p: [f64; 2], out: &mut Vec<Location>) {
        out.clear();
        self.visit(p, |loc| out.push(loc));
    }

    /// Calls `f` with the location on every road that holds `p`, once per road (without
    /// allocating: the roads already reported are kept in a small array; past 16 of them a
    /// road may be reported twice, which only costs time).
    fn visit(&self, p: [f64; 2], mut f: impl FnMut(Location)) {
        let mut seen = [u32::MAX; 16];
        let mut n_seen = 0;
        for &si in self.cell_items(p).iter().chain(&self.wide) {
            let seg = &self.segments[si as usize];
            let d = [p[0] - seg.p0[0], p[1] - seg.p0[1]];
            let u = d[0] * seg.dir[0] + d[1] * seg.dir[1];
            if u < -seg.slack || u > seg.len + seg.slack {
                continue;
            }
            let perp = seg.dir[0] * d[1] - seg.dir[1] * d[0];
            if perp < seg.t_lo || perp > seg.t_hi {
                continue;
            }
            if seen[..n_seen].contains(&seg.road) {
                continue;
            }
            let road_idx = seg.road as usize;
            let road = &self.doc.roads[road_idx];
            let s_init = if seg.len > 0.0 {
                seg.s0 + (u / seg.len).clamp(0.0, 1.0) * (seg.s1 - seg.s0)
            } else {
                seg.s0
            };
            let Some((s, t, pose)) = foot(road, p, s_init) else {
                continue;
            };
            if let Some(hit) = road.lane_at(s, t) {
                if n_seen < seen.len() {
                    seen[n_seen] = seg.road;
                    n_seen += 1;
                }
                f(make_location(road_idx, road, s, t, &pose, &hit));
            }
        }
    }

    /// The best lane for the map-frame point `p`: among the roads that hold it, the one whose
    /// lane centre is nearest in half lane widths, preferring drivable lanes (by
    /// [`IndexConfig::non_drivable_penalty`]). `None` off the map. Elevation is not used: on a
    /// bridge over another road both are candidates, and [`Map::locate_with_heading`] tells
    /// them apart where they cross at an angle.
    #[must_use]
    pub fn locate(&self, p: [f64; 2]) -> Option<Location> {
        self.locate_with_heading(p, None)
    }

    /// Like [`Map::locate`], and when `heading_rad` is given, a lane whose travel direction
    /// differs from it by `x` radians is also penalised by
    /// `x *` [`IndexConfig::heading_weight_per_rad`] (so a vehicle in a junction is given the
    /// connecting road it is driving along).
    #[must_use]
    pub fn locate_with_heading(&self, p: [f64; 2], heading_rad: Option<f64>) -> Option<Location> {
        let mut best: Option<(f64, Location)> = None;
        self.visit(p, |loc| {
            let score = self.score(&loc, heading_rad);
            if best.as_ref().is_none_or(|(b, _)| score < *b) {
                best = Some((score, loc));
            }
        });
        best.map(|(_, l)| l)
    }

    fn score(&self, loc: &Location, heading_rad: Option<f64>) -> f64 {
        let half = 0.5 * loc.lane_width_m.max(1e-6);
        let mut score = loc.offset_from_center_m.abs() / half;
        let drivable = self
            .doc
            .roads
            .get(loc.road)
            .and_then(|r| r.lane(loc.section, loc.lane_id))
            .is_some_and(|l| l.lane_type.is_drivable());
        if !drivable {
            score += self.non_drivable_penalty;
        }
        if let Some(h) = heading_rad {
            score +=
                self.heading_weight_per_rad * crate::wrap_angle(h - loc.lane_heading_rad).abs();
        }
        score
    }

    /// The type of the lane at `loc`.
    #[must_use]
    pub fn lane_type(&self, loc: &Location) -> Option<&LaneType> {
        self.doc
            .roads
            .get(loc.road)?
            .lane(loc.section, loc.lane_id)
            .map(|l| &l.lane_type)
    }

    /// The OpenDRIVE id of the road at `loc`.
    #[must_use]
    pub fn road_id(&self, loc: &Location) -> &str {
        self.doc.roads.get(loc.road).map_or("", |r| r.id.as_str())
    }
}

fn make_location(
    road_idx: usize,
    road: &Road,
    s: f64,
    t: f64,
    pose: &CurvePose,
    hit: &LaneHit,
) -> Location {
    Location {
        road: road_idx,
        section: hit.section,
        lane_id: hit.lane_id,
        s_m: s,
        t_m: t,
        lane_heading_rad: road.lane_heading_at(pose, hit),
        offset_from_center_m: t - hit.center_t_m(),
        lane_width_m: hit.width_m(),
    }
}

/// The foot of the perpendicular from `p` onto `road`'s reference line near `s_init`: `(s, t,
/// pose at s)`. `None` when the foot would lie beyond either end of the road.
#[inline]
fn foot(road: &Road, p: [f64; 2], s_init: f64) -> Option<(f64, f64, CurvePose)> {
    let mut s = s_init;
    let mut pose = road.reference_pose(s);
    let (mut along, mut lat);
    let mut iters = 0;
    loop {
        let (sh, ch) = pose.hdg_rad.sin_cos();
        let d = [p[0] - pose.x_m, p[1] - pose.y_m];
        along = d[0] * ch + d[1] * sh;
        lat = -d[0] * sh + d[1] * ch;
        if along.abs() < NEWTON_TOL_M || iters == NEWTON_ITERS {
            break;
        }
        iters += 1;
        let denom = 1.0 - pose.curvature * lat;
        let step = if denom > 0.1 { along / denom } else { along };
        let next = (s + step).clamp(0.0, road.length_m);
        if next == s {
            // clamped at an end: the foot lies beyond it
            break;
        }
        s = next;
        pose = road.reference_pose(s);
    }
    let at_end = s <= 0.0 || s >= road.length_m;
    if along.abs() > if at_end { END_TOL_M } else { KINK_TOL_M } {
        return None;
    }
    Some((s, lat, pose))
}
