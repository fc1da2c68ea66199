//! The one validation of a site, shared by `trajx-rs check-config` and the live run: everything
//! [`crate::run`] does before it binds a socket.
//!
//! [`SiteConfig::validate`] (called by every parse and every `--set`) checks each value on its
//! own: its type, and the documented range of every duration, count, rate and size
//! ([`ranges`]). [`prepare`] then does what needs the files: it reads the point pairs and the
//! calibration files, fits each camera's homography (non-finite or degenerate pairs are
//! refused), loads the map, opens the files a detecting camera reads, and checks that the
//! output folder exists or can be created, and is writable. The live run calls [`prepare`] and
//! keeps its pipeline; [`SiteConfig::check`] calls it and keeps the report, so `check-config`
//! passes exactly what `run` accepts up to its sockets.
//!
//! Ranges (every error names the key):
//!
//! | value | range |
//! |---|---|
//! | `pipeline.*_secs`, `output.rotate_secs`, `tracker.box_max_age_secs`, `tracker.time_tolerance_secs`, `footpoint.history_secs`, `output.foxglove_ws_close_grace_secs`, `camera[i].source.live_stall_timeout_secs` | finite, at most [`MAX_DURATION_SECS`] (a day) |
//! | `tracker.keep_alive_secs` | finite, > 0, at most [`MAX_KEEP_ALIVE_SECS`] |
//! | `pipeline.channel_capacity`, `output.foxglove_ws_queue_messages`, `tracker.confirm_hits`, `tracker.t_min` | 1 to [`MAX_CAPACITY`] (`t_min` from 0) |
//! | `output.rotate_bytes` | [`MIN_ROTATE_BYTES`] to [`MAX_ROTATE_BYTES`] |
//! | `output.writer_wait_max_secs` | finite, from 0 to [`MAX_WRITER_WAIT_SECS`] |
//! | `output.finish_wait_max_secs` | finite, > 0, at most [`MAX_FINISH_WAIT_SECS`] |
//! | `pipeline.clock_confirm_frames` | 1 to [`MAX_CLOCK_CONFIRM_FRAMES`] |
//! | `finalise.resample_hz`, `camera[i].source.rate_hz` | finite, from once a day to [`MAX_RATE_HZ`] |
//! | `camera[i].source.score_threshold` | `[0, 1]` |
//! | `camera[i].border_margin_px` | finite, >= 0 |
//! | `camera[i].camera_position_m`, `camera[i].roi`, `camera[i].homography.pairs` | finite |
//!
//! Numbers on the command line take the same ranges ([`cli_duration_secs`], [`cli_speed`]).
//!
//! A value out of range is a [`ConfigError`]; what the files refuse is a [`CheckError`] (the
//! value's [`ConfigError`] and the site's [`SiteError`] inside it), each naming the key, the
//! file and the value.

use std::path::{Path, PathBuf};

use crate::config::{CameraSource, ConfigError, SiteConfig};
pub use crate::config::{
    MAX_CAPACITY, MAX_CLOCK_CONFIRM_FRAMES, MAX_DURATION_SECS, MIN_ROTATE_BYTES,
};
use crate::site::SiteError;

/// Longest `tracker.keep_alive_secs`, seconds (`1e300` meant tracks never ended).
pub const MAX_KEEP_ALIVE_SECS: f64 = 60.0;

/// Longest `output.writer_wait_max_secs`, seconds: a pipeline held longer by its writer
/// would lose sensor input instead of log records.
pub const MAX_WRITER_WAIT_SECS: f64 = 60.0;

/// Longest `output.finish_wait_max_secs`, seconds (an hour): longer than any service
/// manager waits for a stopping daemon.
pub const MAX_FINISH_WAIT_SECS: f64 = 3600.0;

/// Largest `output.rotate_bytes` (1 TiB).
pub const MAX_ROTATE_BYTES: u64 = 1 << 40;

/// Highest rate, Hz (`finalise.resample_hz`, a camera's `rate_hz`).
pub const MAX_RATE_HZ: f64 = 1000.0;

/// Slowest and fastest `--speed` (simulated seconds per wall-clock second).
pub const SPEED_RANGE: (f64, f64) = (1e-3, 1e6);

/// Why a site does not pass its check; each names its key and file.
#[derive(Debug, thiserror::Error)]
pub enum CheckError {
    /// A value the configuration refuses ([`SiteConfig::validate`]).
    #[error(transparent)]
    Config {
        /// Why.
        #[from]
        source: ConfigError,
    },
    /// A camera's point pairs, calibration or homography fit, the map, or the pipeline.
    #[error(transparent)]
    Site {
        /// Why.
        #[from]
        source: SiteError,
    },
    /// The output folder's nearest existing ancestor is not a folder.
    #[error("at `output.dir`: {dir} cannot be a folder: {ancestor} is not a folder")]
    OutputNotFolder {
        /// The output folder.
        dir: PathBuf,
        /// Its nearest existing ancestor.
        ancestor: PathBuf,
    },
    /// No file can be created in the output folder (or the ancestor it would be created in).
    #[error(
        "at `output.dir`: {dir} is not writable (cannot create a file in {probe_dir}): {source}"
    )]
    OutputNotWritable {
        /// The output folder.
        dir: PathBuf,
        /// Where the probe file was tried.
        probe_dir: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The probe file of the writability check cannot be removed.
    #[error("cannot remove the probe file {path}: {source}")]
    RemoveProbe {
        /// The probe file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A file a detecting camera reads cannot be opened.
    #[error("at `{key}`: cannot {action} {path}: {source}")]
    CameraFile {
        /// The key naming it (`camera[0].source.model`).
        key: String,
        /// `open` or `read`.
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A class names file without a name.
    #[error("at `{key}`: {path} names no class")]
    NoClassNames {
        /// The key (`camera[0].source.names`).
        key: String,
        /// The file.
        path: PathBuf,
    },
}

/// What a check found: the sensors, each camera's homography fit, the map, the output folder.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckReport {
    /// Radars configured.
    pub radars: usize,
    /// Each camera's homography fit.
    pub cameras: Vec<HomographyCheck>,
    /// Roads of the map, when the site has one.
    pub map_roads: Option<usize>,
    /// The output folder.
    pub output_dir: PathBuf,
    /// Whether it exists already (otherwise the run creates it).
    pub output_dir_exists: bool,
}

impl std::fmt::Display for CheckReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for c in &self.cameras {
            write!(
                f,
                "camera {}: homography from {} pairs ({} outliers, RMS {:.3} m); ",
                c.camera, c.pairs, c.outliers, c.rms_m
            )?;
        }
        if let Some(n) = self.map_roads {
            write!(f, "map: {n} roads; ")?;
        }
        write!(
            f,
            "output {} ({})",
            self.output_dir.display(),
            if self.output_dir_exists {
                "writable"
            } else {
                "to be created"
            }
        )
    }
}

/// One camera's homography fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HomographyCheck {
    /// Sensor id.
    pub camera: u16,
    /// Point pairs used.
    pub pairs: usize,
    /// Pairs RANSAC took as outliers.
    pub outliers: usize,
    /// RMS residual of the inliers, road metres.
    pub rms_m: f64,
}

/// A site made ready to run: its pipeline, its map, and what the check found.
#[derive(Debug)]
pub struct Prepared {
    /// The pipeline (tracker in the configuration's mode, or the mode given to [`prepare`]).
    pub pipeline: trajx_pipeline::Pipeline,
    /// The map, for the Map / WGS84 coordinates of the logged trajectories.
    pub map: Option<trajx_pipeline::MapSite>,
    /// What the check found.
    pub report: CheckReport,
}

impl SiteConfig {
    /// Everything [`crate::run`] does before it binds a socket, without starting anything:
    /// see [`prepare`].
    ///
    /// # Errors
    /// As [`prepare`].
    pub fn check(&self) -> Result<CheckReport, CheckError> {
        Ok(prepare(self, self.tracker.mode)?.report)
    }
}

/// Checks a site and builds its pipeline: the values ([`SiteConfig::validate`]), the output
/// folder (exists and is a writable folder, or can be created under a writable one; nothing is
/// created here), each camera's point pairs and calibration (read, finite, fitted), the files
/// of a detecting camera (opened), the map (loaded).
///
/// # Errors
/// The first problem, naming its key or file: [`CheckError::Config`] for a value,
/// [`CheckError::Site`] for the pairs, calibration, fit, map or pipeline, the other variants
/// for the output folder and a detecting camera's files.
pub fn prepare(cfg: &SiteConfig, mode: trajx_track::SensorMode) -> Result<Prepared, CheckError> {
    cfg.validate()?;
    let output_dir_exists = check_output_dir(&cfg.output.dir)?;
    for (i, c) in cfg.camera.iter().enumerate() {
        if let CameraSource::Frames {
            path, model, names, ..
        } = &c.source
        {
            let file_err = |field: &str, action, path: &Path| {
                let key = format!("camera[{i}].source.{field}");
                let path = path.to_path_buf();
                move |source| CheckError::CameraFile {
                    key,
                    action,
                    path,
                    source,
                }
            };
            if let Some(p) = path {
                std::fs::metadata(p).map_err(file_err("path", "open", p))?;
            }
            std::fs::File::open(model).map_err(file_err("model", "open", model))?;
            let text = std::fs::read_to_string(names).map_err(file_err("names", "read", names))?;
            if text.trim().is_empty() {
                return Err(CheckError::NoClassNames {
                    key: format!("camera[{i}].source.names"),
                    path: names.clone(),
                });
            }
        }
    }
    let mut cameras = Vec::with_capacity(cfg.camera.len());
    let mut sites = Vec::with_capacity(cfg.camera.len());
    for (i, c) in cfg.camera.iter().enumerate() {
        let (site, fit) = crate::site::camera_site_checked(i, c)?;
        sites.push(site);
        cameras.push(fit);
    }
    let radars = cfg.radar.iter().map(crate::site::radar_site).collect();
    let (pipeline, map) = crate::site::pipeline_of_sites(cfg, mode, sites, radars)?;
    Ok(Prepared {
        pipeline,
        report: CheckReport {
            radars: cfg.radar.len(),
            cameras,
            map_roads: map.as_ref().map(|m| m.map.roads().len()),
            output_dir: cfg.output.dir.clone(),
            output_dir_exists,
        },
        map,
    })
}

/// The output folder exists and takes a new file, or its nearest existing ancestor is a folder
/// that does (then the run creates it). Returns whether it exists.
fn check_output_dir(dir: &Path) -> Result<bool, CheckError> {
    let mut probe_in = dir;
    let exists = dir.exists();
    if !exists {
        // the nearest existing ancestor must be a writable folder
        probe_in = dir
            .ancestors()
            .skip(1)
            .find(|a| a.as_os_str().is_empty() || a.exists())
            .unwrap_or_else(|| Path::new("."));
        if probe_in.as_os_str().is_empty() {
            probe_in = Path::new(".");
        }
    }
    if !probe_in.is_dir() {
        return Err(CheckError::OutputNotFolder {
            dir: dir.to_path_buf(),
            ancestor: probe_in.to_path_buf(),
        });
    }
    let probe = probe_in.join(format!(".trajx-check-{}", std::process::id()));
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
        .map_err(|source| CheckError::OutputNotWritable {
            dir: dir.to_path_buf(),
            probe_dir: probe_in.to_path_buf(),
            source,
        })?;
    std::fs::remove_file(&probe).map_err(|source| CheckError::RemoveProbe {
        path: probe.clone(),
        source,
    })?;
    Ok(exists)
}

fn check_secs(key: &str, v: f64, lo_exclusive: bool, max: f64) -> Result<(), ConfigError> {
    let low_ok = if lo_exclusive { v > 0.0 } else { v >= 0.0 };
    if !(v.is_finite() && low_ok && v <= max) {
        let lo = if lo_exclusive { "> 0" } else { ">= 0" };
        return Err(ConfigError::range(
            key,
            v,
            format!("finite, {lo} and at most {max} s"),
        ));
    }
    Ok(())
}

fn check_rate(key: &str, hz: f64) -> Result<(), ConfigError> {
    let min = 1.0 / MAX_DURATION_SECS;
    if !(hz.is_finite() && (min..=MAX_RATE_HZ).contains(&hz)) {
        return Err(ConfigError::range(
            key,
            hz,
            format!("finite, from {min} (once a day) to {MAX_RATE_HZ} Hz"),
        ));
    }
    Ok(())
}

fn check_count(key: &str, n: usize, min: usize) -> Result<(), ConfigError> {
    if !(min..=MAX_CAPACITY).contains(&n) {
        return Err(ConfigError::range(
            key,
            n,
            format!("from {min} to {MAX_CAPACITY}"),
        ));
    }
    Ok(())
}

fn check_points(key: &str, points: impl IntoIterator<Item = [f64; 2]>) -> Result<(), ConfigError> {
    for (k, p) in points.into_iter().enumerate() {
        if !p.iter().all(|v| v.is_finite()) {
            return Err(ConfigError::invalid(
                format!("{key}[{k}]"),
                format!("every coordinate must be finite, got {p:?}"),
            ));
        }
    }
    Ok(())
}

/// The documented range of every duration, count, rate and size that the sections' own checks
/// leave open (see the [module docs](self)); called by [`SiteConfig::validate`].
///
/// # Errors
/// The first value out of range, naming its key ([`ConfigError::OutOfRange`],
/// [`ConfigError::Invalid`]).
pub fn ranges(cfg: &SiteConfig) -> Result<(), ConfigError> {
    let t = &cfg.tracker;
    check_secs(
        "tracker.keep_alive_secs",
        t.keep_alive_secs,
        true,
        MAX_KEEP_ALIVE_SECS,
    )?;
    check_secs(
        "tracker.box_max_age_secs",
        t.box_max_age_secs,
        false,
        MAX_DURATION_SECS,
    )?;
    check_secs(
        "tracker.time_tolerance_secs",
        t.time_tolerance_secs,
        false,
        MAX_DURATION_SECS,
    )?;
    check_count("tracker.confirm_hits", t.confirm_hits, 1)?;
    check_count("tracker.t_min", t.t_min, 0)?;
    if let Some(hz) = cfg.finalise.resample_hz {
        check_rate("finalise.resample_hz", hz)?;
    }
    check_secs(
        "footpoint.history_secs",
        cfg.footpoint.history_secs,
        false,
        MAX_DURATION_SECS,
    )?;
    if let Some(b) = cfg.output.rotate_bytes
        && !(MIN_ROTATE_BYTES..=MAX_ROTATE_BYTES).contains(&b)
    {
        return Err(ConfigError::range(
            "output.rotate_bytes",
            b,
            format!("from {MIN_ROTATE_BYTES} (1 MiB) to {MAX_ROTATE_BYTES} (1 TiB)"),
        ));
    }
    check_count(
        "output.foxglove_ws_queue_messages",
        cfg.output.foxglove_ws_queue_messages,
        1,
    )?;
    check_secs(
        "output.foxglove_ws_close_grace_secs",
        cfg.output.foxglove_ws_close_grace_secs,
        false,
        MAX_DURATION_SECS,
    )?;
    check_secs(
        "output.writer_wait_max_secs",
        cfg.output.writer_wait_max_secs,
        false,
        MAX_WRITER_WAIT_SECS,
    )?;
    check_secs(
        "output.finish_wait_max_secs",
        cfg.output.finish_wait_max_secs,
        true,
        MAX_FINISH_WAIT_SECS,
    )?;
    for (i, c) in cfg.camera.iter().enumerate() {
        if let CameraSource::Frames {
            live_stall_timeout_secs,
            rate_hz,
            score_threshold,
            ..
        } = &c.source
        {
            check_secs(
                &format!("camera[{i}].source.live_stall_timeout_secs"),
                *live_stall_timeout_secs,
                true,
                MAX_DURATION_SECS,
            )?;
            check_rate(&format!("camera[{i}].source.rate_hz"), *rate_hz)?;
            if !(0.0..=1.0).contains(score_threshold) {
                return Err(ConfigError::invalid(
                    format!("camera[{i}].source.score_threshold"),
                    format!("must lie in [0, 1], got {score_threshold}"),
                ));
            }
        }
        if !(c.border_margin_px.is_finite() && c.border_margin_px >= 0.0) {
            return Err(ConfigError::range(
                format!("camera[{i}].border_margin_px"),
                c.border_margin_px,
                "finite and >= 0".to_owned(),
            ));
        }
        check_points(
            &format!("camera[{i}].camera_position_m"),
            [c.camera_position_m],
        )?;
        if let Some(roi) = &c.roi {
            check_points(&format!("camera[{i}].roi"), roi.iter().copied())?;
        }
        for (k, p) in c.homography.pairs.iter().enumerate() {
            if !p.pixel_px.iter().chain(&p.road_m).all(|v| v.is_finite()) {
                return Err(ConfigError::invalid(
                    format!("camera[{i}].homography.pairs[{k}]"),
                    format!(
                        "every coordinate must be finite, got pixel {:?} road {:?}",
                        p.pixel_px, p.road_m
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Why a command line's number is refused (clap prints it after the argument's name).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CliNumberError {
    /// Not a number.
    #[error("`{text}`: {source}")]
    NotANumber {
        /// The text given.
        text: String,
        /// The parser's error.
        #[source]
        source: std::num::ParseFloatError,
    },
    /// A duration out of range.
    #[error("{secs} is not a finite number of seconds > 0 and at most {max_secs} (a day)")]
    Duration {
        /// The number given.
        secs: f64,
        /// The longest duration, seconds ([`MAX_DURATION_SECS`]).
        max_secs: f64,
    },
    /// A speed-up out of range.
    #[error("{speed} is not a speed-up from {min} to {max}")]
    Speed {
        /// The number given.
        speed: f64,
        /// The slowest ([`SPEED_RANGE`]).
        min: f64,
        /// The fastest.
        max: f64,
    },
}

/// A command line's duration in seconds (`--duration-secs`): finite, > 0, at most
/// [`MAX_DURATION_SECS`], as a configuration's durations.
///
/// # Errors
/// Text that is not such a number ([`CliNumberError::NotANumber`],
/// [`CliNumberError::Duration`]).
pub fn cli_duration_secs(text: &str) -> Result<f64, CliNumberError> {
    match text.parse::<f64>() {
        Ok(secs) if secs.is_finite() && secs > 0.0 && secs <= MAX_DURATION_SECS => Ok(secs),
        Ok(secs) => Err(CliNumberError::Duration {
            secs,
            max_secs: MAX_DURATION_SECS,
        }),
        Err(source) => Err(CliNumberError::NotANumber {
            text: text.to_owned(),
            source,
        }),
    }
}

/// A command line's `--speed` (simulated seconds per wall-clock second): finite, within
/// [`SPEED_RANGE`].
///
/// # Errors
/// Text that is not such a number ([`CliNumberError::NotANumber`],
/// [`CliNumberError::Speed`]).
pub fn cli_speed(text: &str) -> Result<f64, CliNumberError> {
    let (lo, hi) = SPEED_RANGE;
    match text.parse::<f64>() {
        Ok(s) if s.is_finite() && (lo..=hi).contains(&s) => Ok(s),
        Ok(s) => Err(CliNumberError::Speed {
            speed: s,
            min: lo,
            max: hi,
        }),
        Err(source) => Err(CliNumberError::NotANumber {
            text: text.to_owned(),
            source,
        }),
    }
}
