//! From a site configuration to a running pipeline: fits each camera's homography and reports
//! its residuals, turns mount sections into radar mounts, loads the map
//! ([`build_pipeline`]), and the MCAP writer settings of a site ([`log_config`]).
//!
//! What the files or the fit refuse is a [`SiteError`] naming the camera's key or the file.

use std::path::PathBuf;

use trajx_core::SensorId;
use trajx_geometry::{
    CameraCalibration, CameraError, CameraModel, HomographyConfig, HomographyError, Pose2,
    RansacConfig, fit_homography,
};
use trajx_pipeline::{CameraSite, PipelineError, PixelNoise, RadarSite, undistort_point};
use trajx_sensors::RadarMount;

use crate::config::{CameraSection, HomographySection, PointPair, RadarSection, SiteConfig};

/// Why a site's cameras, map or pipeline cannot be set up; each names the key or the file.
#[derive(Debug, thiserror::Error)]
pub enum SiteError {
    /// The point pairs file cannot be read.
    #[error("cannot read point pairs {path}: {source}")]
    ReadPairs {
        /// The CSV file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A point pair row with a coordinate that is not finite.
    #[error("{path}:{line}: every coordinate must be finite, got `{text}`")]
    PairNotFinite {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// The row.
        text: String,
    },
    /// A point pair row that is not four numbers.
    #[error("{path}:{line}: expected 4 numbers `u_px,v_px,x_m,y_m`, got `{text}`")]
    PairMalformed {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// The row.
        text: String,
    },
    /// A camera's calibration file cannot be read.
    #[error("at `camera[{index}].calibration`: cannot read {path}: {source}")]
    ReadCalibration {
        /// Index into the `camera` array.
        index: usize,
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A camera's calibration file does not parse or holds a bad model.
    #[error("at `camera[{index}].calibration`: {path}: {source}")]
    Calibration {
        /// Index into the `camera` array.
        index: usize,
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: CameraError,
    },
    /// Fewer than four point pairs.
    #[error("at `camera[{index}].homography`: a homography needs at least 4 pairs, got {pairs}")]
    TooFewPairs {
        /// Index into the `camera` array.
        index: usize,
        /// Pairs given.
        pairs: usize,
    },
    /// A pair's pixel does not undistort with the camera's model.
    #[error("at `camera[{index}].homography`: cannot undistort a pixel: {source}")]
    Undistort {
        /// Index into the `camera` array.
        index: usize,
        /// The pixel `[u, v]`.
        pixel_px: [f64; 2],
        /// Why.
        #[source]
        source: CameraError,
    },
    /// The homography fit failed.
    #[error("at `camera[{index}].homography`: the fit failed: {source}")]
    Fit {
        /// Index into the `camera` array.
        index: usize,
        /// Why.
        #[source]
        source: HomographyError,
    },
    /// The fit's inlier residual is not finite.
    #[error("at `camera[{index}].homography`: the fit is degenerate (inlier residual {rms_m})")]
    Degenerate {
        /// Index into the `camera` array.
        index: usize,
        /// The RMS inlier residual, road metres.
        rms_m: f64,
    },
    /// The map does not load.
    #[error("at `map.file`: cannot load {path}: {source}")]
    Map {
        /// The OpenDRIVE file.
        path: PathBuf,
        /// Why.
        #[source]
        source: trajx_map::MapError,
    },
    /// The pipeline refuses the sites (a sensor id used twice, invalid parameters).
    #[error("cannot set up the pipeline: {source}")]
    Pipeline {
        /// Why.
        #[source]
        source: PipelineError,
    },
    /// The pipeline refuses the footpoint policy.
    #[error("at `footpoint`: {source}")]
    Footpoint {
        /// Why.
        #[source]
        source: PipelineError,
    },
}

/// Reads a homography's point pairs: inline, or from a `u_px,v_px,x_m,y_m` CSV (a header line
/// and `#` comments are skipped).
///
/// # Errors
/// [`SiteError::ReadPairs`], [`SiteError::PairNotFinite`], [`SiteError::PairMalformed`].
pub fn point_pairs(h: &HomographySection) -> Result<Vec<PointPair>, SiteError> {
    let mut pairs = h.pairs.clone();
    if let Some(path) = &h.pairs_csv {
        let text = std::fs::read_to_string(path).map_err(|source| SiteError::ReadPairs {
            path: path.clone(),
            source,
        })?;
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let vals: Vec<&str> = line.split(',').map(str::trim).collect();
            let parsed: Result<Vec<f64>, _> = vals.iter().map(|v| v.parse::<f64>()).collect();
            match parsed {
                Ok(v) if v.len() == 4 && !v.iter().all(|x| x.is_finite()) => {
                    return Err(SiteError::PairNotFinite {
                        path: path.clone(),
                        line: n + 1,
                        text: line.to_owned(),
                    });
                }
                Ok(v) if v.len() == 4 => {
                    pairs.push(PointPair {
                        pixel_px: [v[0], v[1]],
                        road_m: [v[2], v[3]],
                    });
                }
                _ if n == 0 => {} // header
                _ => {
                    return Err(SiteError::PairMalformed {
                        path: path.clone(),
                        line: n + 1,
                        text: line.to_owned(),
                    });
                }
            }
        }
    }
    Ok(pairs)
}

/// The camera model of a camera section (`i`: its index): inline, or from its calibration
/// file.
///
/// # Errors
/// [`SiteError::ReadCalibration`], [`SiteError::Calibration`].
pub fn camera_model(i: usize, c: &CameraSection) -> Result<Option<CameraModel>, SiteError> {
    if let Some(m) = c.model {
        return Ok(Some(m));
    }
    let Some(path) = &c.calibration else {
        return Ok(None);
    };
    let text = std::fs::read_to_string(path).map_err(|source| SiteError::ReadCalibration {
        index: i,
        path: path.clone(),
        source,
    })?;
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    let cal = match ext {
        "json" => CameraCalibration::from_json(&text),
        "yaml" | "yml" => CameraCalibration::from_camera_info_yaml(&text),
        _ => CameraCalibration::from_toml(&text),
    }
    .map_err(|source| SiteError::Calibration {
        index: i,
        path: path.clone(),
        source,
    })?;
    Ok(Some(cal.model))
}

/// Fits `road_from_image` for a camera (on undistorted pixels when the camera has a model),
/// with RANSAC at the configured threshold.
///
/// # Errors
/// The pairs and the model as [`point_pairs`] and [`camera_model`] read them, fewer than four
/// pairs, a pixel that does not undistort, a fit that fails or is degenerate.
pub fn camera_site(i: usize, c: &CameraSection) -> Result<CameraSite, SiteError> {
    camera_site_checked(i, c).map(|(site, _)| site)
}

/// As [`camera_site`], with what the fit found.
///
/// # Errors
/// As [`camera_site`].
pub fn camera_site_checked(
    i: usize,
    c: &CameraSection,
) -> Result<(CameraSite, crate::check::HomographyCheck), SiteError> {
    let pairs = point_pairs(&c.homography)?;
    if pairs.len() < 4 {
        return Err(SiteError::TooFewPairs {
            index: i,
            pairs: pairs.len(),
        });
    }
    let model = camera_model(i, c)?;
    let src: Vec<[f64; 2]> = pairs
        .iter()
        .map(|p| {
            undistort_point(model.as_ref(), p.pixel_px).map_err(|source| SiteError::Undistort {
                index: i,
                pixel_px: p.pixel_px,
                source,
            })
        })
        .collect::<Result<_, _>>()?;
    let dst: Vec<[f64; 2]> = pairs.iter().map(|p| p.road_m).collect();
    let fit = fit_homography(
        &src,
        &dst,
        &HomographyConfig {
            ransac: Some(RansacConfig {
                threshold: c.homography.ransac_threshold_m,
                ..RansacConfig::default()
            }),
            ..HomographyConfig::default()
        },
    )
    .map_err(|source| SiteError::Fit { index: i, source })?;
    let outliers = fit.inliers.iter().filter(|k| !**k).count();
    if !fit.rms_inlier_residual.is_finite() {
        return Err(SiteError::Degenerate {
            index: i,
            rms_m: fit.rms_inlier_residual,
        });
    }
    tracing::info!(
        camera = c.id,
        pairs = pairs.len(),
        outliers,
        rms_m = fit.rms_inlier_residual,
        "homography fitted"
    );
    let m = &c.homography.setup_from_road;
    let site = CameraSite {
        sensor: SensorId(c.id),
        road_from_image: fit.homography,
        setup_from_road: Pose2::new(m.x_m, m.y_m, m.yaw_rad),
        noise: PixelNoise {
            edge_sigma_fraction: c.pixel_noise.edge_sigma_fraction,
            floor_px: c.pixel_noise.floor_px,
        },
        roi: c.roi.clone().map(trajx_geometry::Polygon::new),
        model,
        footpoint_sigma_m: c.footpoint_sigma_m,
        camera_position_m: c.camera_position_m,
        border_margin_px: c.border_margin_px,
    };
    let check = crate::check::HomographyCheck {
        camera: c.id,
        pairs: pairs.len(),
        outliers,
        rms_m: fit.rms_inlier_residual,
    };
    Ok((site, check))
}

/// A radar's mount.
pub fn radar_site(r: &RadarSection) -> RadarSite {
    RadarSite {
        sensor: SensorId(r.id),
        mount: RadarMount {
            x_m: r.mount.x_m,
            y_m: r.mount.y_m,
            height_m: r.mount.z_m,
            yaw_rad: r.mount.yaw_rad,
            ..RadarMount::default()
        },
    }
}

/// The map of a configuration, loaded and indexed.
///
/// # Errors
/// [`SiteError::Map`].
pub fn map_site(cfg: &SiteConfig) -> Result<Option<trajx_pipeline::MapSite>, SiteError> {
    let Some(m) = &cfg.map else { return Ok(None) };
    let map = trajx_map::Map::from_file(&m.file).map_err(|source| SiteError::Map {
        path: m.file.clone(),
        source,
    })?;
    let p = &m.map_from_setup;
    Ok(Some(trajx_pipeline::MapSite {
        map: std::sync::Arc::new(map),
        map_from_setup: Pose2::new(p.x_m, p.y_m, p.yaw_rad),
    }))
}

/// The pipeline of a configuration, in the given tracker mode, with its map (also returned, for
/// the Map / WGS84 coordinates of the logged trajectories).
///
/// # Errors
/// As [`sites`] and [`pipeline_of_sites`].
pub fn build_pipeline(
    cfg: &SiteConfig,
    mode: trajx_track::SensorMode,
) -> Result<(trajx_pipeline::Pipeline, Option<trajx_pipeline::MapSite>), SiteError> {
    let (cameras, radars) = sites(cfg)?;
    pipeline_of_sites(cfg, mode, cameras, radars)
}

/// The pipeline of a configuration's sites (as [`sites`] makes them), with its map.
///
/// # Errors
/// [`SiteError::Pipeline`], [`SiteError::Footpoint`], [`SiteError::Map`].
pub fn pipeline_of_sites(
    cfg: &SiteConfig,
    mode: trajx_track::SensorMode,
    cameras: Vec<CameraSite>,
    radars: Vec<RadarSite>,
) -> Result<(trajx_pipeline::Pipeline, Option<trajx_pipeline::MapSite>), SiteError> {
    let mut tracker = cfg.tracker;
    tracker.mode = mode;
    let mut p = trajx_pipeline::Pipeline::new(
        &trajx_pipeline::PipelineConfig {
            reorder_window_secs: cfg.pipeline.reorder_window_secs,
            tracker,
            finalise: cfg.finalise,
        },
        cameras,
        radars,
    )
    .map_err(|source| SiteError::Pipeline { source })?
    .with_footpoint_policy(cfg.footpoint)
    .map_err(|source| SiteError::Footpoint { source })?;
    let map = map_site(cfg)?;
    if let Some(m) = &map {
        p = p.with_map(m.clone());
    }
    Ok((p, map))
}

/// The MCAP writer settings of a site: its rotation, and the site configuration in the
/// recording's metadata (so `replay` and `eval table` can re-create the pipeline).
pub fn log_config(cfg: &SiteConfig, dir: &std::path::Path, prefix: &str) -> trajx_log::LogConfig {
    let mut log_cfg = trajx_log::LogConfig::new(dir);
    prefix.clone_into(&mut log_cfg.prefix);
    log_cfg.max_file_bytes = cfg.output.rotate_bytes;
    log_cfg.max_file_duration_secs = cfg.output.rotate_secs;
    log_cfg.site = trajx_log::SiteMetadata {
        site_name: cfg.site.clone(),
        software_version: format!("trajx-rs {}", env!("CARGO_PKG_VERSION")),
        entries: std::collections::BTreeMap::from([(
            "config_toml".to_owned(),
            toml::to_string(cfg).unwrap_or_default(),
        )]),
    };
    if let Some(id) = &cfg.site_id {
        log_cfg
            .site
            .entries
            .insert("site_id".to_owned(), id.clone());
    }
    log_cfg.transforms = frame_tree(cfg);
    log_cfg.map_scene = map_scene(cfg);
    log_cfg
}

/// The site's frames for Foxglove's `/tf`: `map` <- `setup` (with a map) and `setup` <- each
/// radar's mount and each camera's position (`camera_position_m`, on the ground).
pub fn frame_tree(cfg: &SiteConfig) -> Vec<trajx_log::foxglove::StaticTransform> {
    use trajx_log::foxglove::SensorMount;
    let mut mounts: Vec<SensorMount> = cfg
        .radar
        .iter()
        .map(|r| SensorMount {
            kind: trajx_core::SensorKind::Radar,
            sensor: SensorId(r.id),
            translation_m: [r.mount.x_m, r.mount.y_m, r.mount.z_m],
            yaw_rad: r.mount.yaw_rad,
        })
        .collect();
    mounts.extend(cfg.camera.iter().map(|c| SensorMount {
        kind: trajx_core::SensorKind::Camera,
        sensor: SensorId(c.id),
        translation_m: [c.camera_position_m[0], c.camera_position_m[1], 0.0],
        yaw_rad: 0.0,
    }));
    let map = cfg.map.as_ref().map(|m| {
        [
            m.map_from_setup.x_m,
            m.map_from_setup.y_m,
            m.map_from_setup.yaw_rad,
        ]
    });
    trajx_log::foxglove::site_transforms(map, &mounts)
}

/// Sampling step of the map's lane lines in Foxglove's `/map` scene, metres.
const MAP_SCENE_STEP_M: f64 = 1.0;

/// The lane borders and centre lines of a map (map frame): each lane's outer border, the
/// inner border of the lanes next to the centre line, and each lane's centre line, sampled
/// every `step_m` along the road.
pub fn map_lines(map: &trajx_map::Map, step_m: f64) -> Vec<trajx_log::foxglove::MapLine> {
    use trajx_log::foxglove::{MapLine, MapLineKind};
    let mut out = Vec::new();
    for lane in trajx_map::render::lane_polygons(map, step_m) {
        // outer boundary forward, then inner boundary backward, as many points each
        let n = lane.points_m.len() / 2;
        let outer = &lane.points_m[..n];
        let inner: Vec<[f64; 2]> = lane.points_m[n..].iter().rev().copied().collect();
        let centre = outer
            .iter()
            .zip(&inner)
            .map(|(a, b)| [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])])
            .collect();
        let line = |kind, points_m| MapLine {
            kind,
            points_m,
            z_m: lane.z_m,
        };
        if lane.lane_id.abs() == 1 {
            out.push(line(MapLineKind::Border, inner));
        }
        out.push(line(MapLineKind::Border, outer.to_vec()));
        out.push(line(MapLineKind::Centre, centre));
    }
    out
}

/// The map's scene for Foxglove's `/map` (none without a map, or when it does not load: the
/// pipeline reports that).
fn map_scene(cfg: &SiteConfig) -> Option<trajx_log::foxglove::SceneUpdate> {
    let m = cfg.map.as_ref()?;
    let map = trajx_map::Map::from_file(&m.file).ok()?;
    Some(trajx_log::foxglove::scene_of_map(
        trajx_core::Timestamp::default(),
        &map_lines(&map, MAP_SCENE_STEP_M),
    ))
}

/// All sites of a configuration.
///
/// # Errors
/// The first camera's error, as [`camera_site`].
pub fn sites(cfg: &SiteConfig) -> Result<(Vec<CameraSite>, Vec<RadarSite>), SiteError> {
    let cams = cfg
        .camera
        .iter()
        .enumerate()
        .map(|(i, c)| camera_site(i, c))
        .collect::<Result<_, _>>()?;
    let radars = cfg.radar.iter().map(radar_site).collect();
    Ok((cams, radars))
}
