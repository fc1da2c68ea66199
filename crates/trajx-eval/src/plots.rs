//! The paper's figures as PNG and SVG (with `plotters`).
//!
//! * Figs. 5-6, one run: reference (blue) and measurement (green) of `x` and of `y` against the
//!   reference distance on the left axis, their error (red) on the right axis.
//! * Fig. 7, all runs: the mean error (red) against distance with a one-sigma band (light red)
//!   for `x`, `y`, `vx`, `vy` and heading.
//! * The modes side by side (`errors_by_mode`): per quantity one axis with the mean error of
//!   camera (orange), radar (blue) and fused (green) tracks and their one-sigma bands, as the
//!   paper's figures compare them.
//! * Trajectories on the map ([`write_map_picture`]): lane lines, trajectories coloured by
//!   class, the sensors' fields of view, one scale on both axes.
//!
//! Legends sit in a strip of their own above the charts, never over a curve, and every chart
//! keeps a right margin so that the last tick label is not cut.
//!
//! Text needs a TrueType font. It is loaded once from [`PlotConfig::font_paths`] (by default the
//! DejaVu Sans of Debian's `fonts-dejavu-core` and a few other common locations); without one,
//! [`PlotError::NoFont`] names the paths tried.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};

use trajx_core::ObjectClass;

use crate::eval::{EvalReport, Mode, Quantity};

/// Plotting failures.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlotError {
    /// No usable font file.
    #[error(
        "no TrueType font for plot text; tried {tried:?} (install fonts-dejavu-core or set PlotConfig::font_paths)"
    )]
    NoFont {
        /// The paths tried.
        tried: Vec<PathBuf>,
    },
    /// The output folder cannot be created.
    #[error("cannot create plot folder {path}: {detail}")]
    Folder {
        /// The folder.
        path: PathBuf,
        /// The cause.
        detail: String,
    },
    /// Drawing or encoding failed.
    #[error("drawing {path} failed: {detail}")]
    Draw {
        /// The file.
        path: PathBuf,
        /// The cause.
        detail: String,
    },
}

/// Plot settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PlotConfig {
    /// Image size `[width, height]`, pixels. Default 1000 x 800.
    pub size_px: [u32; 2],
    /// Font files tried in order.
    pub font_paths: Vec<PathBuf>,
    /// Modes to plot single runs for (Figs. 5-6). Default fused only.
    pub run_modes: Vec<Mode>,
    /// Runs to plot singly, by name; empty (the default) plots the first run with results.
    pub run_names: Vec<String>,
}

impl Default for PlotConfig {
    fn default() -> Self {
        Self {
            size_px: [1000, 800],
            font_paths: [
                "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
                "/usr/share/fonts/TTF/DejaVuSans.ttf",
                "/usr/share/fonts/dejavu/DejaVuSans.ttf",
                "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
                "/usr/share/fonts/liberation/LiberationSans-Regular.ttf",
                "/Library/Fonts/Arial.ttf",
            ]
            .iter()
            .map(PathBuf::from)
            .collect(),
            run_modes: vec![Mode::Fused],
            run_names: Vec::new(),
        }
    }
}

static FONT: OnceLock<Result<(), Vec<PathBuf>>> = OnceLock::new();

fn ensure_font(cfg: &PlotConfig) -> Result<(), PlotError> {
    FONT.get_or_init(|| {
        for p in &cfg.font_paths {
            if let Ok(bytes) = std::fs::read(p) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    tracing::debug!(font = %p.display(), "plot font registered");
                    return Ok(());
                }
            }
        }
        Err(cfg.font_paths.clone())
    })
    .clone()
    .map_err(|tried| PlotError::NoFont { tried })
}

fn draw_err(path: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError::Draw {
        path: path.to_path_buf(),
        detail: e.to_string(),
    }
}

/// Min and max of the values, widened a little (and to a minimum span).
fn range_of(values: impl Iterator<Item = f64>, min_span: f64) -> std::ops::Range<f64> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return -1.0..1.0;
    }
    let mid = 0.5 * (lo + hi);
    let half = (0.5 * (hi - lo)).max(0.5 * min_span) * 1.1;
    (mid - half)..(mid + half)
}

fn value_of(s: &crate::reference::ReferenceSample, q: Quantity) -> f64 {
    match q {
        Quantity::X => s.position_m[0],
        Quantity::Y => s.position_m[1],
        Quantity::Vx => s.velocity_mps[0],
        Quantity::Vy => s.velocity_mps[1],
        Quantity::Heading => s.heading_rad.to_degrees(),
    }
}

type DrawResult = Result<(), String>;

fn draw_run_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    report: &EvalReport,
    run: usize,
    mode: Mode,
) -> DrawResult {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let r = &report.runs[run];
    let Some(res) = r.modes.get(&mode) else {
        return Ok(());
    };
    let d = &report.distances_m;
    let (strip, body) = root.split_vertically(LEGEND_STRIP_PX);
    legend_strip(
        &strip,
        &[
            ("reference (dGPS)", BLUE),
            ("measurement", GREEN),
            ("error (right axis)", RED),
        ],
    )?;
    let panels = body.split_evenly((2, 1));
    for (area, q) in panels.iter().zip([Quantity::X, Quantity::Y]) {
        let refs: Vec<(f64, f64)> = d
            .iter()
            .zip(&res.reference)
            .filter_map(|(&d, s)| s.map(|s| (d, value_of(&s, q))))
            .collect();
        let meas: Vec<(f64, f64)> = d
            .iter()
            .zip(&res.measured)
            .filter_map(|(&d, s)| s.map(|s| (d, value_of(&s, q))))
            .collect();
        let errs: Vec<(f64, f64)> = d
            .iter()
            .zip(&res.errors)
            .filter_map(|(&d, e)| e.map(|e| (d, e[q.index()])))
            .collect();
        let xr = range_of(d.iter().copied(), 1.0);
        let yr = range_of(refs.iter().chain(&meas).map(|p| p.1), 1.0);
        let er = range_of(errs.iter().map(|p| p.1), 0.2);
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!("{} {}: {}", r.name, mode.title(), q.title()),
                ("sans-serif", 20),
            )
            .margin(10)
            .margin_right(RIGHT_MARGIN_PX)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .right_y_label_area_size(60)
            .build_cartesian_2d(xr.clone(), yr)
            .map_err(|e| e.to_string())?
            .set_secondary_coord(xr, er);
        chart
            .configure_mesh()
            .x_desc("reference distance [m]")
            .y_desc(format!("{} (reference, measurement)", q.title()))
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| e.to_string())?;
        chart
            .configure_secondary_axes()
            .y_desc(format!("error {}", q.title()))
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(LineSeries::new(refs, BLUE.stroke_width(2)))
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(LineSeries::new(meas, GREEN.stroke_width(2)))
            .map_err(|e| e.to_string())?;
        chart
            .draw_secondary_series(LineSeries::new(errs, RED.stroke_width(2)))
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}

fn draw_mean_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    report: &EvalReport,
    mode: Mode,
) -> DrawResult {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let Some(m) = report.modes.get(&mode) else {
        return Ok(());
    };
    let d = &report.distances_m;
    let panels = root.split_evenly((Quantity::ALL.len(), 1));
    for (area, q) in panels.iter().zip(Quantity::ALL) {
        let prof = &m.profiles[q.index()];
        let pts: Vec<(f64, f64, f64)> = d
            .iter()
            .zip(prof.mean.iter().zip(&prof.std))
            .filter_map(|(&d, (mu, sd))| Some((d, (*mu)?, (*sd)?)))
            .collect();
        let xr = range_of(d.iter().copied(), 1.0);
        let yr = range_of(pts.iter().flat_map(|p| [p.1 - p.2, p.1 + p.2]), 0.2);
        let caption = format!(
            "{}: mean error {} over {} runs, one-sigma band",
            mode.title(),
            q.title(),
            m.runs_associated
        );
        let mut chart = error_chart(area, caption, q, xr, yr)?;
        draw_band(&mut chart, &pts, RED, 0.2)?;
        chart
            .draw_series(LineSeries::new(
                pts.iter().map(|p| (p.0, p.1)),
                RED.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}

/// Height of the legend strip above the charts, pixels.
const LEGEND_STRIP_PX: u32 = 36;
/// Right margin of every chart, pixels: room for half the last x tick label.
const RIGHT_MARGIN_PX: u32 = 36;

/// Line colour of a mode in the comparison figure.
fn mode_color(mode: Mode) -> RGBColor {
    match mode {
        Mode::Camera => RGBColor(230, 120, 20),
        Mode::Radar => RGBColor(30, 100, 220),
        Mode::Fused => RGBColor(20, 150, 60),
    }
}

/// A legend in a strip of its own: a short line and the label of each entry, left to right,
/// in two rows of a smaller font when one row does not fit.
fn legend_strip<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(&str, RGBColor)],
) -> DrawResult {
    let (w, h) = area.dim_in_pixel();
    let (w, h) = (i32::try_from(w).unwrap_or(0), i32::try_from(h).unwrap_or(0));
    let width_of = |style: &TextStyle<'_>| -> Result<i32, String> {
        entries.iter().try_fold(70, |x, (label, _)| {
            let (tw, _) = area
                .estimate_text_size(label, style)
                .map_err(|e| e.to_string())?;
            Ok(x + 34 + i32::try_from(tw).unwrap_or(100) + 30)
        })
    };
    let mut style = ("sans-serif", 16).into_font().color(&BLACK);
    let mut y = h / 2;
    let two_rows = width_of(&style)? > w;
    if two_rows {
        style = ("sans-serif", 13).into_font().color(&BLACK);
        y = h / 4;
    }
    let mut x = 70;
    for (label, color) in entries {
        let (tw, _) = area
            .estimate_text_size(label, &style)
            .map_err(|e| e.to_string())?;
        if two_rows && x + 34 + i32::try_from(tw).unwrap_or(100) > w {
            (x, y) = (70, 3 * h / 4);
        }
        area.draw(&PathElement::new(
            vec![(x, y), (x + 28, y)],
            color.stroke_width(3),
        ))
        .map_err(|e| e.to_string())?;
        area.draw(&Text::new(
            (*label).to_owned(),
            (x + 34, y - 8),
            style.clone(),
        ))
        .map_err(|e| e.to_string())?;
        x += 34 + i32::try_from(tw).unwrap_or(100) + 30;
    }
    Ok(())
}

/// A point of a mean curve with its band: distance, mean, standard deviation.
type BandPoint = (f64, f64, f64);

/// A chart of an error against distance.
type ErrorChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The axes of an error against distance, with the right margin and the mesh drawn.
fn error_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: String,
    q: Quantity,
    xr: std::ops::Range<f64>,
    yr: std::ops::Range<f64>,
) -> Result<ErrorChart<'a, DB>, String> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 16))
        .margin(6)
        .margin_right(RIGHT_MARGIN_PX)
        .x_label_area_size(30)
        .y_label_area_size(60)
        .build_cartesian_2d(xr, yr)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("reference distance [m]")
        .y_desc(q.title())
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(chart)
}

/// The one-sigma band of a mean curve, filled with `color` at `alpha`.
fn draw_band<DB: DrawingBackend>(
    chart: &mut ErrorChart<'_, DB>,
    pts: &[BandPoint],
    color: RGBColor,
    alpha: f64,
) -> DrawResult {
    let mut band: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, p.1 + p.2)).collect();
    band.extend(pts.iter().rev().map(|p| (p.0, p.1 - p.2)));
    chart
        .draw_series(std::iter::once(Polygon::new(
            band,
            color.mix(alpha).filled(),
        )))
        .map_err(|e| e.to_string())?;
    Ok(())
}

/// The modes side by side: per quantity one axis with each mode's mean error and one-sigma
/// band against distance.
fn draw_compare_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    report: &EvalReport,
) -> DrawResult {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let d = &report.distances_m;
    let (strip, body) = root.split_vertically(LEGEND_STRIP_PX);
    let labels: Vec<(String, RGBColor)> = report
        .modes
        .iter()
        .map(|(mode, m)| {
            (
                format!("{} ({} runs)", mode.title(), m.runs_associated),
                mode_color(*mode),
            )
        })
        .collect();
    let entries: Vec<(&str, RGBColor)> = labels.iter().map(|(l, c)| (l.as_str(), *c)).collect();
    legend_strip(&strip, &entries)?;
    let panels = body.split_evenly((Quantity::ALL.len(), 1));
    for (area, q) in panels.iter().zip(Quantity::ALL) {
        let curves: Vec<(Mode, Vec<BandPoint>)> = report
            .modes
            .iter()
            .map(|(mode, m)| {
                let prof = &m.profiles[q.index()];
                let pts = d
                    .iter()
                    .zip(prof.mean.iter().zip(&prof.std))
                    .filter_map(|(&d, (mu, sd))| Some((d, (*mu)?, (*sd)?)))
                    .collect();
                (*mode, pts)
            })
            .collect();
        let xr = range_of(d.iter().copied(), 1.0);
        let yr = range_of(
            curves
                .iter()
                .flat_map(|(_, p)| p.iter().flat_map(|p| [p.1 - p.2, p.1 + p.2])),
            0.2,
        );
        let caption = format!("mean error {} against distance, one-sigma bands", q.title());
        let mut chart = error_chart(area, caption, q, xr, yr)?;
        for (mode, pts) in &curves {
            draw_band(&mut chart, pts, mode_color(*mode), 0.12)?;
        }
        for (mode, pts) in &curves {
            chart
                .draw_series(LineSeries::new(
                    pts.iter().map(|p| (p.0, p.1)),
                    mode_color(*mode).stroke_width(2),
                ))
                .map_err(|e| e.to_string())?;
        }
    }
    root.present().map_err(|e| e.to_string())
}

/// A trajectories-on-the-map picture: everything in one planar frame (the map's, metres).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MapPicture {
    /// Title above the picture.
    pub title: String,
    /// Lane borders (solid grey).
    pub lane_lines_m: Vec<Vec<[f64; 2]>>,
    /// Lane centre lines (thin, light).
    pub centre_lines_m: Vec<Vec<[f64; 2]>>,
    /// Trajectories with their class.
    pub trajectories: Vec<(ObjectClass, Vec<[f64; 2]>)>,
    /// Sensors' fields of view as closed polygons, with their legend labels (`radar 1 field of
    /// view`).
    pub fields_of_view: Vec<(String, Vec<[f64; 2]>)>,
    /// Space around the trajectories and fields of view, metres.
    pub margin_m: f64,
}

/// Display colour of a class on the map picture.
fn class_color(c: ObjectClass) -> RGBColor {
    match c {
        ObjectClass::Car => RGBColor(30, 100, 220),
        ObjectClass::Truck => RGBColor(20, 150, 60),
        ObjectClass::Bus => RGBColor(230, 120, 20),
        ObjectClass::Motorcycle => RGBColor(190, 30, 170),
        ObjectClass::Unknown => RGBColor(110, 110, 110),
    }
}

/// Colours of the fields of view, in turn.
const FOV_COLORS: [RGBColor; 4] = [
    RGBColor(220, 40, 40),
    RGBColor(140, 60, 200),
    RGBColor(0, 150, 160),
    RGBColor(160, 120, 0),
];

/// The window of a map picture: the trajectories' and fields of view's extent plus the
/// margin, widened to the image's aspect ratio (one scale on both axes).
fn map_window(pic: &MapPicture, w_px: u32, h_px: u32) -> ([f64; 2], [f64; 2]) {
    let pts = pic
        .trajectories
        .iter()
        .flat_map(|(_, p)| p)
        .chain(pic.fields_of_view.iter().flat_map(|(_, p)| p))
        .chain(
            if pic.trajectories.is_empty() && pic.fields_of_view.is_empty() {
                Some(pic.lane_lines_m.iter().flatten())
            } else {
                None
            }
            .into_iter()
            .flatten(),
        )
        .filter(|p| p[0].is_finite() && p[1].is_finite());
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in pts {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    if !lo[0].is_finite() {
        return ([-50.0, -50.0], [50.0, 50.0]);
    }
    let m = pic.margin_m.max(0.0);
    let (mut dx, mut dy) = (hi[0] - lo[0] + 2.0 * m, hi[1] - lo[1] + 2.0 * m);
    let c = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
    let aspect = f64::from(w_px) / f64::from(h_px.max(1));
    if dx / dy > aspect {
        dy = dx / aspect;
    } else {
        dx = dy * aspect;
    }
    (
        [c[0] - 0.5 * dx, c[1] - 0.5 * dy],
        [c[0] + 0.5 * dx, c[1] + 0.5 * dy],
    )
}

fn draw_map_picture<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    pic: &MapPicture,
) -> DrawResult {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (strip, body) = root.split_vertically(LEGEND_STRIP_PX);
    let mut classes: Vec<ObjectClass> = pic.trajectories.iter().map(|(c, _)| *c).collect();
    classes.sort_by_key(|c| format!("{c}"));
    classes.dedup();
    let mut labels: Vec<(String, RGBColor)> = classes
        .iter()
        .map(|c| {
            let n = pic.trajectories.iter().filter(|(k, _)| k == c).count();
            (format!("{c} ({n})"), class_color(*c))
        })
        .collect();
    labels.extend(
        pic.fields_of_view
            .iter()
            .zip(FOV_COLORS.iter().cycle())
            .map(|((name, _), c)| (name.clone(), *c)),
    );
    if !pic.lane_lines_m.is_empty() {
        labels.push(("lane lines".to_owned(), RGBColor(90, 90, 90)));
    }
    let entries: Vec<(&str, RGBColor)> = labels.iter().map(|(l, c)| (l.as_str(), *c)).collect();
    legend_strip(&strip, &entries)?;
    // the plotting area's size in pixels, for one scale on both axes
    let (w, h) = body.dim_in_pixel();
    let (plot_w, plot_h) = (w.saturating_sub(70 + RIGHT_MARGIN_PX), h.saturating_sub(90));
    let (lo, hi) = map_window(pic, plot_w.max(1), plot_h.max(1));
    let mut chart = ChartBuilder::on(&body)
        .caption(pic.title.clone(), ("sans-serif", 18))
        .margin(10)
        .margin_right(RIGHT_MARGIN_PX)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(lo[0]..hi[0], lo[1]..hi[1])
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("map x [m]")
        .y_desc("map y [m]")
        .light_line_style(WHITE)
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(|e| e.to_string())?;
    for (k, (_, poly)) in pic.fields_of_view.iter().enumerate() {
        let c = FOV_COLORS[k % FOV_COLORS.len()];
        chart
            .draw_series(std::iter::once(Polygon::new(
                poly.iter().map(|p| (p[0], p[1])).collect::<Vec<_>>(),
                c.mix(0.08).filled(),
            )))
            .map_err(|e| e.to_string())?;
        let mut ring: Vec<(f64, f64)> = poly.iter().map(|p| (p[0], p[1])).collect();
        ring.extend(ring.first().copied());
        chart
            .draw_series(LineSeries::new(ring, c.mix(0.7).stroke_width(1)))
            .map_err(|e| e.to_string())?;
    }
    for l in &pic.centre_lines_m {
        chart
            .draw_series(LineSeries::new(
                l.iter().map(|p| (p[0], p[1])),
                RGBColor(200, 200, 200).stroke_width(1),
            ))
            .map_err(|e| e.to_string())?;
    }
    for l in &pic.lane_lines_m {
        chart
            .draw_series(LineSeries::new(
                l.iter().map(|p| (p[0], p[1])),
                RGBColor(90, 90, 90).stroke_width(1),
            ))
            .map_err(|e| e.to_string())?;
    }
    for (class, t) in &pic.trajectories {
        chart
            .draw_series(LineSeries::new(
                t.iter().map(|p| (p[0], p[1])),
                class_color(*class).mix(0.8).stroke_width(2),
            ))
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}

/// Writes the trajectories-on-the-map picture as `<stem>.png` and `<stem>.svg` (the folder is
/// created if needed). Returns the files written.
///
/// # Errors
/// [`PlotError`] when the folder cannot be made, no font is found, or drawing fails.
pub fn write_map_picture(
    pic: &MapPicture,
    stem: &Path,
    cfg: &PlotConfig,
) -> Result<Vec<PathBuf>, PlotError> {
    if let Some(dir) = stem.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| PlotError::Folder {
            path: dir.to_path_buf(),
            detail: e.to_string(),
        })?;
    }
    ensure_font(cfg)?;
    let size = (cfg.size_px[0].max(1200), cfg.size_px[1].max(800));
    let png = stem.with_extension("png");
    draw_map_picture(&BitMapBackend::new(&png, size).into_drawing_area(), pic)
        .map_err(|e| draw_err(&png, e))?;
    let svg = stem.with_extension("svg");
    draw_map_picture(&SVGBackend::new(&svg, size).into_drawing_area(), pic)
        .map_err(|e| draw_err(&svg, e))?;
    Ok(vec![png, svg])
}

fn sanitize(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Writes the figures into `dir` (created if needed): `run_<name>_<mode>.{png,svg}` for the
/// runs of [`PlotConfig::run_names`] (default: the first run with results) in each mode of
/// [`PlotConfig::run_modes`] (Figs. 5-6),
/// `mean_<mode>.{png,svg}` for every mode (Fig. 7) and `errors_by_mode.{png,svg}` (the modes on
/// one axis per quantity). Returns the files written.
///
/// # Errors
/// [`PlotError`] when the folder cannot be made, no font is found, or drawing fails.
pub fn write_plots(
    report: &EvalReport,
    dir: impl AsRef<Path>,
    cfg: &PlotConfig,
) -> Result<Vec<PathBuf>, PlotError> {
    let dir = dir.as_ref();
    std::fs::create_dir_all(dir).map_err(|e| PlotError::Folder {
        path: dir.to_path_buf(),
        detail: e.to_string(),
    })?;
    ensure_font(cfg)?;
    let (w, h) = (cfg.size_px[0], cfg.size_px[1]);
    let mut written = Vec::new();
    for &mode in &cfg.run_modes {
        let has = |r: &crate::eval::RunReport| {
            r.modes
                .get(&mode)
                .is_some_and(|m| m.errors.iter().any(Option::is_some))
        };
        let chosen: Vec<usize> = if cfg.run_names.is_empty() {
            report.runs.iter().position(has).into_iter().collect()
        } else {
            report
                .runs
                .iter()
                .enumerate()
                .filter(|(_, r)| cfg.run_names.contains(&r.name) && has(r))
                .map(|(i, _)| i)
                .collect()
        };
        for run in chosen {
            let stem = format!(
                "run_{}_{}",
                sanitize(&report.runs[run].name),
                mode.title().to_lowercase()
            );
            let png = dir.join(format!("{stem}.png"));
            draw_run_panels(
                &BitMapBackend::new(&png, (w, h)).into_drawing_area(),
                report,
                run,
                mode,
            )
            .map_err(|e| draw_err(&png, e))?;
            let svg = dir.join(format!("{stem}.svg"));
            draw_run_panels(
                &SVGBackend::new(&svg, (w, h)).into_drawing_area(),
                report,
                run,
                mode,
            )
            .map_err(|e| draw_err(&svg, e))?;
            written.extend([png, svg]);
        }
    }
    for &mode in report.modes.keys() {
        let stem = format!("mean_{}", mode.title().to_lowercase());
        let tall = (w, h.max(1100));
        let png = dir.join(format!("{stem}.png"));
        draw_mean_panels(
            &BitMapBackend::new(&png, tall).into_drawing_area(),
            report,
            mode,
        )
        .map_err(|e| draw_err(&png, e))?;
        let svg = dir.join(format!("{stem}.svg"));
        draw_mean_panels(
            &SVGBackend::new(&svg, tall).into_drawing_area(),
            report,
            mode,
        )
        .map_err(|e| draw_err(&svg, e))?;
        written.extend([png, svg]);
    }
    if !report.modes.is_empty() {
        let tall = (w, h.max(1100));
        let png = dir.join("errors_by_mode.png");
        draw_compare_panels(&BitMapBackend::new(&png, tall).into_drawing_area(), report)
            .map_err(|e| draw_err(&png, e))?;
        let svg = dir.join("errors_by_mode.svg");
        draw_compare_panels(&SVGBackend::new(&svg, tall).into_drawing_area(), report)
            .map_err(|e| draw_err(&svg, e))?;
        written.extend([png, svg]);
    }
    Ok(written)
}

impl EvalReport {
    /// Writes the figures with the default [`PlotConfig`]; see [`write_plots`].
    ///
    /// # Errors
    /// As [`write_plots`].
    pub fn write_plots(&self, dir: impl AsRef<Path>) -> Result<Vec<PathBuf>, PlotError> {
        write_plots(self, dir, &PlotConfig::default())
    }
}
