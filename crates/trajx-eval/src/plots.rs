//! The paper's figures as PNG and SVG (with `plotters`).
//!
//! * Figs. 5-6, one run: reference (blue) and measurement (green) of `x` and of `y` against the
//!   reference distance on the left axis, their error (red) on the right axis.
//! * Fig. 7, all runs: the mean error (red) against distance with a one-sigma band (light red)
//!   for `x`, `y`, `vx`, `vy` and heading.
//!
//! Text needs a TrueType font. It is loaded once from [`PlotConfig::font_paths`] (by default the
//! DejaVu Sans of Debian's `fonts-dejavu-core` and a few other common locations); without one,
//! [`PlotError::NoFont`] names the paths tried.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};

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
    let panels = root.split_evenly((2, 1));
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
            .map_err(|e| e.to_string())?
            .label("reference (dGPS)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
        chart
            .draw_series(LineSeries::new(meas, GREEN.stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label("measurement")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], GREEN));
        chart
            .draw_secondary_series(LineSeries::new(errs, RED.stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label("error (right axis)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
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
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!(
                    "{}: mean error {} over {} runs, one-sigma band",
                    mode.title(),
                    q.title(),
                    m.runs_associated
                ),
                ("sans-serif", 16),
            )
            .margin(6)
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
        let mut band: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, p.1 + p.2)).collect();
        band.extend(pts.iter().rev().map(|p| (p.0, p.1 - p.2)));
        chart
            .draw_series(std::iter::once(Polygon::new(band, RED.mix(0.2).filled())))
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(LineSeries::new(
                pts.iter().map(|p| (p.0, p.1)),
                RED.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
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
/// [`PlotConfig::run_modes`] (Figs. 5-6) and
/// `mean_<mode>.{png,svg}` for every mode (Fig. 7). Returns the files written.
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
