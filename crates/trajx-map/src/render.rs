//! Drawing a map, its lanes filled by type and its road marks, with trajectories on top, to PNG
//! or SVG with `plotters`.
//!
//! The drawing is built in two steps so that the geometry can be checked without pixels:
//! [`lane_polygons`] and [`mark_lines`] turn the map into map-frame polygons and polylines, and
//! [`render_png`] / [`render_svg`] draw them (north up, one scale for both axes).
//!
//! Choices: lanes are sampled every [`RenderOptions::step_m`] along `s`; broken marks are drawn
//! 3 m on, 6 m off (OpenDRIVE leaves the pattern to `<roadMark><type>`, which is not read);
//! double marks (`solid solid`, `solid broken`, ...) are two lines 1.5 mark widths either side of
//! the boundary; marks without a width are 0.12 m wide; `none`, `grass` and unknown types are not
//! drawn. There is no text: the workspace's plotters has no font backend.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use trajx_core::Trajectory;
use trajx_geometry::Pose2;

use crate::error::MapError;
use crate::index::Map;
use crate::model::{LaneType, RoadMarkColor, RoadMarkType};

/// Drawing options.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOptions {
    /// Scale, pixels per metre (default 2). Reduced when the image would exceed
    /// `max_side_px`.
    pub px_per_m: f64,
    /// Largest image side, pixels (default 4096).
    pub max_side_px: u32,
    /// Space around the map, metres (default 10).
    pub margin_m: f64,
    /// Sampling step along `s`, metres (default 0.5).
    pub step_m: f64,
    /// Background colour (default a dark green).
    pub background: [u8; 3],
    /// Draw only this map-frame window `(min [x, y], max [x, y])`, metres (default: the whole
    /// map and every overlay, plus the margin).
    pub window_m: Option<([f64; 2], [f64; 2])>,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            px_per_m: 2.0,
            max_side_px: 4096,
            margin_m: 10.0,
            step_m: 0.5,
            background: [46, 66, 46],
            window_m: None,
        }
    }
}

/// A polyline drawn over the map, in map-frame metres.
#[derive(Debug, Clone, PartialEq)]
pub struct Overlay {
    /// The points, map frame, metres.
    pub points_m: Vec<[f64; 2]>,
    /// Line colour.
    pub color: [u8; 3],
    /// Line width, pixels.
    pub width_px: u32,
}

impl Overlay {
    /// A trajectory's positions taken into the map frame with `map_from_setup`.
    #[must_use]
    pub fn from_trajectory(traj: &Trajectory, map_from_setup: &Pose2, color: [u8; 3]) -> Self {
        Self {
            points_m: traj
                .points
                .iter()
                .map(|p| map_from_setup.transform_point(p.position_m))
                .collect(),
            color,
            width_px: 3,
        }
    }
}

/// One lane of one lane section as a closed polygon.
#[derive(Debug, Clone, PartialEq)]
pub struct LanePolygon {
    /// Index of the road in the map.
    pub road: usize,
    /// Lane id.
    pub lane_id: i32,
    /// Lane type.
    pub lane_type: LaneType,
    /// Elevation of the reference line in the middle of the section, metres.
    pub z_m: f64,
    /// Outer boundary forward, then inner boundary backward; map frame, metres.
    pub points_m: Vec<[f64; 2]>,
}

/// A road mark as a polyline (one per dash for broken marks).
#[derive(Debug, Clone, PartialEq)]
pub struct MarkLine {
    /// Index of the road in the map.
    pub road: usize,
    /// `s` range it covers, metres.
    pub s_range_m: (f64, f64),
    /// Elevation of the reference line in the middle of its lane section, metres (the layer of
    /// the lanes it lies on).
    pub z_m: f64,
    /// The points, map frame, metres.
    pub points_m: Vec<[f64; 2]>,
    /// Colour.
    pub color: RoadMarkColor,
    /// Width, metres.
    pub width_m: f64,
}

/// Length of a dash of a broken mark, metres.
const DASH_ON_M: f64 = 3.0;
/// Gap between dashes of a broken mark, metres.
const DASH_OFF_M: f64 = 6.0;
/// The most samples along one section or mark (longer ones are sampled more coarsely).
const MAX_SAMPLES: f64 = 20_000.0;
/// The most dashes of one broken mark (longer ones are drawn solid).
const MAX_DASHES: f64 = 20_000.0;
/// Width of marks that do not say, metres.
const DEFAULT_MARK_WIDTH_M: f64 = 0.12;

/// The `s` samples of `[a, b]` at most `step` apart, both ends included.
fn samples(a: f64, b: f64, step: f64) -> Vec<f64> {
    if b <= a {
        return vec![a];
    }
    let n = ((b - a) / step).ceil().clamp(1.0, MAX_SAMPLES) as usize;
    (0..=n).map(|i| a + (b - a) * i as f64 / n as f64).collect()
}

/// Every lane of every section as a polygon (lanes of zero width all along are left out).
#[must_use]
pub fn lane_polygons(map: &Map, step_m: f64) -> Vec<LanePolygon> {
    let step = if step_m.is_finite() && step_m > 0.0 {
        step_m
    } else {
        0.5
    };
    let mut out = Vec::new();
    for (ri, road) in map.roads().iter().enumerate() {
        for sec in &road.lane_sections {
            let ss = samples(sec.s_m, sec.s_end_m, step);
            for (lanes, sign) in [(&sec.left, 1.0), (&sec.right, -1.0)] {
                // inner boundary t per sample, advanced lane by lane
                let mut inner: Vec<f64> =
                    ss.iter().map(|&s| road.lane_offset_in(sec, s).0).collect();
                for lane in lanes {
                    let outer: Vec<f64> = ss
                        .iter()
                        .zip(&inner)
                        .map(|(&s, &ti)| ti + sign * lane.width_at(s - sec.s_m).0)
                        .collect();
                    let widest = inner
                        .iter()
                        .zip(&outer)
                        .map(|(a, b)| (a - b).abs())
                        .fold(0.0, f64::max);
                    if widest > 1e-3 {
                        let mut pts: Vec<[f64; 2]> = ss
                            .iter()
                            .zip(&outer)
                            .map(|(&s, &t)| road.point_at(s, t))
                            .collect();
                        pts.extend(
                            ss.iter()
                                .zip(&inner)
                                .rev()
                                .map(|(&s, &t)| road.point_at(s, t)),
                        );
                        out.push(LanePolygon {
                            road: ri,
                            lane_id: lane.id,
                            lane_type: lane.lane_type.clone(),
                            z_m: road.elevation_m(0.5 * (sec.s_m + sec.s_end_m)),
                            points_m: pts,
                        });
                    }
                    inner = outer;
                }
            }
        }
    }
    out
}

/// Every drawn road mark as polylines.
#[must_use]
pub fn mark_lines(map: &Map, step_m: f64) -> Vec<MarkLine> {
    let step = if step_m.is_finite() && step_m > 0.0 {
        step_m
    } else {
        0.5
    };
    let mut out = Vec::new();
    for (ri, road) in map.roads().iter().enumerate() {
        for sec in &road.lane_sections {
            let lanes = sec
                .center
                .iter()
                .chain(sec.left.iter())
                .chain(sec.right.iter());
            for lane in lanes {
                for (mi, mark) in lane.road_marks.iter().enumerate() {
                    let a = sec.s_m + mark.s_offset_m;
                    let b = lane
                        .road_marks
                        .get(mi + 1)
                        .map_or(sec.s_end_m, |n| sec.s_m + n.s_offset_m)
                        .min(sec.s_end_m);
                    if b <= a {
                        continue;
                    }
                    let (lines, broken): (&[f64], &[bool]) = match mark.mark_type {
                        RoadMarkType::Solid | RoadMarkType::Curb | RoadMarkType::Edge => {
                            (&[0.0], &[false])
                        }
                        RoadMarkType::Broken | RoadMarkType::BottsDots => (&[0.0], &[true]),
                        RoadMarkType::SolidSolid => (&[-1.5, 1.5], &[false, false]),
                        RoadMarkType::SolidBroken => (&[1.5, -1.5], &[false, true]),
                        RoadMarkType::BrokenSolid => (&[1.5, -1.5], &[true, false]),
                        RoadMarkType::BrokenBroken => (&[-1.5, 1.5], &[true, true]),
                        _ => continue,
                    };
                    let width = mark
                        .width_m
                        .filter(|w| *w > 0.0)
                        .unwrap_or(DEFAULT_MARK_WIDTH_M);
                    for (k, dash) in lines.iter().zip(broken) {
                        let ranges: Vec<(f64, f64)> =
                            if *dash && (b - a) / (DASH_ON_M + DASH_OFF_M) <= MAX_DASHES {
                                let mut v = Vec::new();
                                let mut x = a;
                                while x < b {
                                    v.push((x, (x + DASH_ON_M).min(b)));
                                    x += DASH_ON_M + DASH_OFF_M;
                                }
                                v
                            } else {
                                vec![(a, b)]
                            };
                        for (ra, rb) in ranges {
                            let pts: Vec<[f64; 2]> = samples(ra, rb, step)
                                .into_iter()
                                .map(|s| {
                                    let t = boundary_t(road, sec, lane.id, s, s - sec.s_m);
                                    road.point_at(s, t + k * width)
                                })
                                .collect();
                            if pts.len() >= 2 {
                                out.push(MarkLine {
                                    road: ri,
                                    s_range_m: (ra, rb),
                                    // the section's layer, like its lanes
                                    z_m: road.elevation_m(0.5 * (sec.s_m + sec.s_end_m)),
                                    points_m: pts,
                                    color: mark.color,
                                    width_m: width,
                                });
                            }
                        }
                    }
                }
            }
        }
    }
    out
}

/// `t` of the outer boundary of lane `lane_id` of `sec` at `s` (`ds` into the section); the
/// centre lane's is the lane offset.
fn boundary_t(
    road: &crate::model::Road,
    sec: &crate::model::LaneSection,
    lane_id: i32,
    s: f64,
    ds: f64,
) -> f64 {
    let mut t = road.lane_offset_in(sec, s).0;
    let (lanes, sign) = if lane_id > 0 {
        (&sec.left, 1.0)
    } else {
        (&sec.right, -1.0)
    };
    if lane_id == 0 {
        return t;
    }
    for l in lanes {
        t += sign * l.width_at(ds).0;
        if l.id == lane_id {
            break;
        }
    }
    t
}

/// Fill colour of a lane type.
#[must_use]
pub fn lane_color(t: &LaneType) -> [u8; 3] {
    match t {
        LaneType::Driving | LaneType::Bidirectional => [88, 88, 92],
        LaneType::Entry
        | LaneType::Exit
        | LaneType::OnRamp
        | LaneType::OffRamp
        | LaneType::ConnectingRamp => [82, 86, 110],
        LaneType::Shoulder => [128, 124, 110],
        LaneType::Border | LaneType::Curb => [150, 140, 120],
        LaneType::Sidewalk | LaneType::Walking => [176, 168, 156],
        LaneType::Biking => [150, 82, 82],
        LaneType::Parking => [96, 96, 136],
        LaneType::Stop | LaneType::Restricted => [120, 70, 70],
        LaneType::Median => [70, 110, 60],
        LaneType::Tram | LaneType::Rail => [110, 90, 70],
        LaneType::None | LaneType::Other(_) => [72, 84, 72],
    }
}

fn mark_rgb(c: RoadMarkColor) -> RGBColor {
    match c {
        RoadMarkColor::Standard | RoadMarkColor::White => RGBColor(245, 245, 245),
        RoadMarkColor::Yellow => RGBColor(240, 200, 40),
        RoadMarkColor::Blue => RGBColor(60, 110, 230),
        RoadMarkColor::Green => RGBColor(60, 180, 60),
        RoadMarkColor::Red => RGBColor(220, 50, 50),
        RoadMarkColor::Orange => RGBColor(240, 140, 30),
    }
}

struct Scene {
    lanes: Vec<LanePolygon>,
    marks: Vec<MarkLine>,
    x: (f64, f64),
    y: (f64, f64),
    size: (u32, u32),
    px_per_m: f64,
}

/// Drawing order: lower roads first (bridges over what they cross, in 2 m layers), and within
/// a layer the non-drivable lanes (shoulders, sidewalks, ...) before the drivable ones, so that
/// a junction's shoulders do not paint over the lanes that cross it.
fn draw_key(l: &LanePolygon) -> (i64, bool) {
    (layer(l.z_m), l.lane_type.is_drivable())
}

/// The 2 m elevation layer of `z_m`. Marks are drawn right after the lanes of their layer.
fn layer(z_m: f64) -> i64 {
    (z_m / 2.0).floor().clamp(-1e6, 1e6) as i64
}

fn scene(map: &Map, overlays: &[Overlay], opts: &RenderOptions) -> Scene {
    let mut lanes = lane_polygons(map, opts.step_m);
    lanes.sort_by_key(draw_key);
    let mut marks = mark_lines(map, opts.step_m);
    marks.sort_by_key(|m| layer(m.z_m));
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    let pts = lanes
        .iter()
        .flat_map(|l| l.points_m.iter())
        .chain(overlays.iter().flat_map(|o| o.points_m.iter()));
    for p in pts {
        if p[0].is_finite() && p[1].is_finite() {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
    }
    if lo[0] > hi[0] {
        lo = [0.0, 0.0];
        hi = [1.0, 1.0];
    }
    if let Some((wl, wh)) = opts.window_m
        && wl[0] < wh[0]
        && wl[1] < wh[1]
    {
        lo = wl;
        hi = wh;
    }
    let m = opts.margin_m.max(0.0);
    let x = (lo[0] - m, hi[0] + m);
    let y = (lo[1] - m, hi[1] + m);
    let (w_m, h_m) = ((x.1 - x.0).max(1.0), (y.1 - y.0).max(1.0));
    let mut px = if opts.px_per_m.is_finite() && opts.px_per_m > 0.0 {
        opts.px_per_m
    } else {
        2.0
    };
    let max_side = f64::from(opts.max_side_px.max(16));
    px = px.min(max_side / w_m).min(max_side / h_m);
    let size = (
        (w_m * px).round().max(1.0) as u32,
        (h_m * px).round().max(1.0) as u32,
    );
    Scene {
        lanes,
        marks,
        x,
        y,
        size,
        px_per_m: px,
    }
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    sc: &Scene,
    overlays: &[Overlay],
    opts: &RenderOptions,
) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| format!("{e:?}");
    let [r, g, b] = opts.background;
    root.fill(&RGBColor(r, g, b)).map_err(e)?;
    let mut chart = ChartBuilder::on(root)
        .build_cartesian_2d(sc.x.0..sc.x.1, sc.y.0..sc.y.1)
        .map_err(e)?;
    let tup = |p: &[f64; 2]| (p[0], p[1]);
    // plotters draws 1-px polylines dotted, so marks get 2 px from 2 px/m on; coarser
    // overviews keep 1 px so that the marks do not swamp the lanes
    let min_mark_px = if sc.px_per_m >= 2.0 { 2.0 } else { 1.0 };
    // layer by layer: that layer's lanes, then its marks
    let (mut li, mut mi) = (0, 0);
    while li < sc.lanes.len() || mi < sc.marks.len() {
        let next = match (sc.lanes.get(li), sc.marks.get(mi)) {
            (Some(l), Some(m)) => layer(l.z_m).min(layer(m.z_m)),
            (Some(l), None) => layer(l.z_m),
            (None, Some(m)) => layer(m.z_m),
            (None, None) => break,
        };
        let l_end = li + sc.lanes[li..].partition_point(|l| layer(l.z_m) <= next);
        let m_end = mi + sc.marks[mi..].partition_point(|m| layer(m.z_m) <= next);
        chart
            .draw_series(sc.lanes[li..l_end].iter().map(|l| {
                let [r, g, b] = lane_color(&l.lane_type);
                Polygon::new(
                    l.points_m.iter().map(tup).collect::<Vec<_>>(),
                    RGBColor(r, g, b).filled(),
                )
            }))
            .map_err(e)?;
        chart
            .draw_series(sc.marks[mi..m_end].iter().map(|m| {
                let w = (m.width_m * sc.px_per_m).round().max(min_mark_px) as u32;
                PathElement::new(
                    m.points_m.iter().map(tup).collect::<Vec<_>>(),
                    mark_rgb(m.color).stroke_width(w),
                )
            }))
            .map_err(e)?;
        li = l_end;
        mi = m_end;
    }
    for o in overlays {
        let [r, g, b] = o.color;
        let c = RGBColor(r, g, b);
        chart
            .draw_series(std::iter::once(PathElement::new(
                o.points_m.iter().map(tup).collect::<Vec<_>>(),
                c.stroke_width(o.width_px.max(1)),
            )))
            .map_err(e)?;
        if let Some(first) = o.points_m.first() {
            chart
                .draw_series(std::iter::once(Circle::new(
                    tup(first),
                    o.width_px.max(1) * 2,
                    c.filled(),
                )))
                .map_err(e)?;
        }
    }
    root.present().map_err(e)?;
    Ok(())
}

/// Draws `map` with `overlays` on top to a PNG file. Returns the image size in pixels.
///
/// # Errors
/// [`MapError::Render`] when the backend fails (e.g. the file cannot be written).
pub fn render_png(
    map: &Map,
    overlays: &[Overlay],
    opts: &RenderOptions,
    path: impl AsRef<Path>,
) -> Result<(u32, u32), MapError> {
    let path = path.as_ref();
    let sc = scene(map, overlays, opts);
    let root = BitMapBackend::new(path, sc.size).into_drawing_area();
    draw(&root, &sc, overlays, opts).map_err(|detail| MapError::Render {
        path: path.to_path_buf(),
        detail,
    })?;
    Ok(sc.size)
}

/// Draws `map` with `overlays` on top to an SVG file. Returns the image size in pixels.
///
/// # Errors
/// [`MapError::Render`] when the backend fails (e.g. the file cannot be written).
pub fn render_svg(
    map: &Map,
    overlays: &[Overlay],
    opts: &RenderOptions,
    path: impl AsRef<Path>,
) -> Result<(u32, u32), MapError> {
    let path = path.as_ref();
    let sc = scene(map, overlays, opts);
    let root = SVGBackend::new(path, sc.size).into_drawing_area();
    draw(&root, &sc, overlays, opts).map_err(|detail| MapError::Render {
        path: path.to_path_buf(),
        detail,
    })?;
    Ok(sc.size)
}
