//! What the user takes elsewhere from a recording: its trajectories and stored site
//! configuration, the highD-style CSV export (lane markings from the recording's map), the
//! recording's files of the Parquet dataset (with the provenance a replay writes for it), and
//! the trajectories-on-the-map picture of `plot` and `eval table`.

use std::io::Read as _;
use std::path::{Path, PathBuf};

use trajx_core::{SensorKind, Trajectory};
use trajx_dataset::{DatasetConfig, DatasetError, RecordingInfo};
use trajx_geometry::Pose2;
use trajx_log::{LogError, LogReader, TrajectoryRecord};

use crate::SiteConfig;

/// MCAP's magic, the first eight bytes of every MCAP file.
const MCAP_MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// `site` metadata key of a replay's recording: the file names it re-processed (JSON list).
pub const REPLAY_SOURCE_FILES: &str = "replay_source_files";
/// `site` metadata key of a replay's recording: SHA-256 of those files' bytes, concatenated.
pub const REPLAY_SOURCE_SHA256: &str = "replay_source_sha256";
/// `site` metadata key of a replay's recording: its parameters (JSON list of `--set`
/// overrides, `--keep-alive-secs` and a non-default `--mode` first).
pub const REPLAY_PARAMETERS: &str = "replay_parameters";

/// Range of the radar fields of view drawn on the map picture, metres (the simulator's ARS548
/// default; the site configuration does not say).
pub const RADAR_FOV_RANGE_M: f64 = 250.0;
/// Half opening angle of the radar fields of view drawn, degrees (as above).
pub const RADAR_FOV_HALF_DEG: f64 = 30.0;

/// Errors of reading recordings and writing what is exported from them; each names its file.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// A file that is not an MCAP recording.
    #[error(
        "{path} is not an MCAP recording: it starts with {head:?} ({bytes} bytes read), not MCAP's magic"
    )]
    NotMcap {
        /// The file.
        path: PathBuf,
        /// Its first bytes, as text.
        head: String,
        /// How many bytes were read.
        bytes: usize,
    },
    /// A file that cannot be read.
    #[error("cannot read the recording {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A recording the reader refuses, or an export that cannot be written.
    #[error("{what} {path}: {source}")]
    Log {
        /// What was done (`cannot open the recording`, `cannot export to`, ...).
        what: &'static str,
        /// The file or folder.
        path: PathBuf,
        /// The reader's or writer's error.
        #[source]
        source: Box<LogError>,
    },
    /// The site configuration stored in a recording is refused.
    #[error(transparent)]
    StoredConfig {
        /// The file and why.
        #[from]
        source: StoredConfigError,
    },
    /// The map or a camera the site configuration names.
    #[error("{what}: {source}")]
    Site {
        /// What (`the recording's map`, `camera[0]`).
        what: String,
        /// Why (names the key or the file).
        #[source]
        source: Box<crate::site::SiteError>,
    },
    /// Nothing to export.
    #[error("no trajectories in {names}: nothing to export")]
    NoTrajectories {
        /// The recording's files.
        names: String,
    },
    /// The dataset writer failed.
    #[error("{source}")]
    Dataset {
        /// Its error.
        #[source]
        source: Box<DatasetError>,
    },
    /// A replay's metadata entry that is not what it should be.
    #[error("metadata `{key}` = {value}: {source}")]
    Metadata {
        /// The key.
        key: &'static str,
        /// The value.
        value: String,
        /// Why it does not parse.
        #[source]
        source: serde_json::Error,
    },
    /// The picture could not be written.
    #[error("cannot write the map picture: {source}")]
    Plot {
        /// The plotter's error.
        #[from]
        source: trajx_eval::plots::PlotError,
    },
}

/// A site configuration stored in a recording that is refused.
#[derive(Debug, thiserror::Error)]
#[error("the configuration stored in {path}: {source}")]
pub struct StoredConfigError {
    /// The recording file.
    pub path: PathBuf,
    /// Why (names the key).
    #[source]
    pub source: Box<crate::config::ConfigError>,
}

/// The site configuration stored in a recording's site metadata (its `config_toml` entry),
/// when it holds one: what `replay`, `export` and `eval` read from file `path`.
///
/// # Errors
/// [`StoredConfigError`] naming the file when the stored configuration is refused.
pub fn stored_config(
    path: &Path,
    site: Option<&trajx_log::SiteMetadata>,
) -> Result<Option<SiteConfig>, StoredConfigError> {
    let Some(text) = site.and_then(|s| s.entries.get("config_toml")) else {
        return Ok(None);
    };
    SiteConfig::parse(text)
        .map(Some)
        .map_err(|e| StoredConfigError {
            path: path.to_path_buf(),
            source: Box::new(e),
        })
}

impl From<DatasetError> for ExportError {
    fn from(e: DatasetError) -> Self {
        Self::Dataset {
            source: Box::new(e),
        }
    }
}

fn site_err(what: impl Into<String>) -> impl FnOnce(crate::site::SiteError) -> ExportError {
    let what = what.into();
    move |e| ExportError::Site {
        what,
        source: Box::new(e),
    }
}

/// The files of a recording, comma-separated, for messages.
#[must_use]
pub fn names(files: &[PathBuf]) -> String {
    files
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// Refuses files that are not MCAP recordings (missing, unreadable, or not starting with MCAP's
/// magic), naming the file and the reason, before a command reads them.
///
/// # Errors
/// [`ExportError::Read`], [`ExportError::NotMcap`].
pub fn check_recordings(files: &[PathBuf]) -> Result<(), ExportError> {
    for f in files {
        let mut head = [0u8; 8];
        let n = std::fs::File::open(f)
            .and_then(|mut file| file.read(&mut head))
            .map_err(|source| ExportError::Read {
                path: f.clone(),
                source,
            })?;
        if n < MCAP_MAGIC.len() || &head != MCAP_MAGIC {
            return Err(ExportError::NotMcap {
                path: f.clone(),
                head: String::from_utf8_lossy(&head[..n]).into_owned(),
                bytes: n,
            });
        }
    }
    Ok(())
}

/// The trajectory records (with their Map and WGS84 positions) and the stored site
/// configuration of a recording.
///
/// # Errors
/// When a file is not a recording, or its records or configuration do not parse.
pub fn read_records(
    files: &[PathBuf],
) -> Result<(Vec<TrajectoryRecord>, Option<SiteConfig>), ExportError> {
    check_recordings(files)?;
    let mut out = Vec::new();
    let mut cfg = None;
    for f in files {
        let log_err = |what| {
            move |source| ExportError::Log {
                what,
                path: f.clone(),
                source: Box::new(source),
            }
        };
        let log = LogReader::open(f).map_err(log_err("cannot open the recording"))?;
        if cfg.is_none() {
            cfg = stored_config(f, log.site().as_ref())?;
        }
        for r in log.trajectories() {
            out.push(r.map_err(log_err("a trajectory of"))?);
        }
    }
    Ok((out, cfg))
}

/// Trajectories from a recording's trajectory channel.
///
/// # Errors
/// When a file cannot be read.
pub fn read_trajectories(files: &[PathBuf]) -> Result<Vec<Trajectory>, ExportError> {
    let mut out = Vec::new();
    for f in files {
        let log_err = |source| ExportError::Log {
            what: "recording",
            path: f.clone(),
            source: Box::new(source),
        };
        let log = LogReader::open(f).map_err(log_err)?;
        for r in log.trajectories() {
            out.push(r.map_err(log_err)?.trajectory);
        }
    }
    Ok(out)
}

/// What [`export_highd`] wrote.
#[derive(Debug, Clone)]
pub struct HighDSummary {
    /// Trajectories exported.
    pub trajectories: usize,
    /// highD's files.
    pub files: Vec<PathBuf>,
    /// Rows of `samples.csv`.
    pub samples: usize,
}

/// highD's three files and the per-sample CSV `samples.csv` (with Map and WGS84 positions) of
/// a recording's trajectories into `out`; lane markings from `highd`, else where the
/// recording's map's driving lanes cross the middle of the observed area
/// ([`trajx_map::crossing::lanes_across`]).
///
/// # Errors
/// When the recording cannot be read, holds no trajectories, or the files cannot be written.
pub fn export_highd(
    recordings: &[PathBuf],
    out: &Path,
    mut highd: trajx_log::export::HighDConfig,
) -> Result<HighDSummary, ExportError> {
    let (records, cfg) = read_records(recordings)?;
    if records.is_empty() {
        return Err(ExportError::NoTrajectories {
            names: names(recordings),
        });
    }
    if highd.upper_lane_markings_m.is_empty()
        && highd.lower_lane_markings_m.is_empty()
        && let Some(cfg) = &cfg
        && let Some(m) = crate::site::map_site(cfg).map_err(site_err("the recording's map"))?
    {
        let samples: Vec<([f64; 2], f64)> = records
            .iter()
            .flat_map(|r| &r.trajectory.points)
            .map(|p| (p.position_m, p.velocity_mps[0]))
            .collect();
        let mid = 0.5
            * (samples.iter().map(|s| s.0[0]).fold(f64::INFINITY, f64::min)
                + samples
                    .iter()
                    .map(|s| s.0[0])
                    .fold(f64::NEG_INFINITY, f64::max));
        let lanes = trajx_map::crossing::lanes_across(&m.map, &m.map_from_setup, mid, &samples);
        (highd.upper_lane_markings_m, highd.lower_lane_markings_m) =
            trajx_log::export::lane_markings(&lanes);
        tracing::info!(
            upper = ?highd.upper_lane_markings_m,
            lower = ?highd.lower_lane_markings_m,
            "lane markings from the recording's map"
        );
    }
    let trajectories: Vec<Trajectory> = records.iter().map(|r| r.trajectory.clone()).collect();
    let export_err = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ExportError::Log {
            what: "cannot export to",
            path,
            source: Box::new(source),
        }
    };
    let written =
        trajx_log::export::write_highd(&trajectories, &highd, out).map_err(export_err(out))?;
    let samples_csv = out.join("samples.csv");
    let samples = trajx_log::export::write_samples(&records, &samples_csv)
        .map_err(export_err(&samples_csv))?;
    Ok(HighDSummary {
        trajectories: records.len(),
        files: written.files.to_vec(),
        samples,
    })
}

fn file_names(files: &[PathBuf]) -> Vec<String> {
    files
        .iter()
        .map(|f| {
            f.file_name().map_or_else(
                || f.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            )
        })
        .collect()
}

/// The metadata entries a replay adds to its recording: which files it re-processed
/// ([`REPLAY_SOURCE_FILES`], [`REPLAY_SOURCE_SHA256`]) and with which parameters
/// ([`REPLAY_PARAMETERS`]).
///
/// # Errors
/// When an input cannot be hashed.
pub fn replay_provenance(
    inputs: &[PathBuf],
    parameters: &[String],
) -> Result<Vec<(String, String)>, ExportError> {
    let sha = trajx_dataset::sha256_files(inputs)?;
    let json = |v: &[String]| serde_json::Value::from(v).to_string();
    Ok(vec![
        (REPLAY_SOURCE_FILES.to_owned(), json(&file_names(inputs))),
        (REPLAY_SOURCE_SHA256.to_owned(), sha),
        (REPLAY_PARAMETERS.to_owned(), json(parameters)),
    ])
}

/// A partition value from a site name: letters, digits, `.`, `_`, `-` kept, anything else
/// `-`, leading `.`/`_` dropped (`unknown` when nothing is left).
#[must_use]
pub fn site_id_from_name(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') {
                c
            } else {
                '-'
            }
        })
        .collect();
    let s = s
        .trim_start_matches(['.', '_'])
        .chars()
        .take(128)
        .collect::<String>();
    if s.is_empty() {
        "unknown".to_owned()
    } else {
        s
    }
}

/// The trajectories of one recording (its files, in order, when it was rotated) into the
/// Parquet dataset under `out`, one file per table in the partition
/// `site=<site_id>/date=<YYYY-MM-DD>`. The site id is the recording's `site_id` metadata (else
/// the site name); a replay's recording names the raw recording it re-processed, its SHA-256
/// and the parameters, which become the `recordings` row.
///
/// # Errors
/// When the recording cannot be read or the dataset refuses or cannot write it.
pub fn export_parquet(
    recordings: &[PathBuf],
    out: &Path,
    frame_rate_hz: f64,
) -> Result<(RecordingInfo, trajx_dataset::WrittenRecording), ExportError> {
    let path = recordings.first().cloned().unwrap_or_default();
    let log_err = |source| ExportError::Log {
        what: "cannot read",
        path: PathBuf::from(names(recordings)),
        source: Box::new(source),
    };
    let log = LogReader::open_all(recordings).map_err(log_err)?;
    let site = log.site().unwrap_or_default();
    let records: Vec<TrajectoryRecord> =
        log.trajectories()
            .collect::<Result<_, _>>()
            .map_err(|source| ExportError::Log {
                what: "a trajectory of",
                path,
                source: Box::new(source),
            })?;
    let entry = |k: &str| site.entries.get(k);
    let list = |key: &'static str, value: &String| {
        serde_json::from_str::<Vec<String>>(value).map_err(|source| ExportError::Metadata {
            key,
            value: value.clone(),
            source,
        })
    };
    let (source_files, source_sha256, parameters) = match (
        entry(REPLAY_SOURCE_FILES),
        entry(REPLAY_SOURCE_SHA256),
        entry(REPLAY_PARAMETERS),
    ) {
        (Some(files), Some(sha), Some(params)) => (
            list(REPLAY_SOURCE_FILES, files)?,
            sha.clone(),
            list(REPLAY_PARAMETERS, params)?,
        ),
        _ => (
            file_names(recordings),
            trajx_dataset::sha256_files(recordings)?,
            Vec::new(),
        ),
    };
    let recording_id = source_files
        .first()
        .map(|f| {
            Path::new(f)
                .file_stem()
                .map_or_else(|| f.clone(), |s| s.to_string_lossy().into_owned())
        })
        .unwrap_or_default();
    let info = RecordingInfo {
        recording_id,
        site_id: entry("site_id")
            .cloned()
            .unwrap_or_else(|| site_id_from_name(&site.site_name)),
        site_name: site.site_name.clone(),
        source_files,
        source_sha256,
        parameters,
        config_toml: entry("config_toml").cloned().unwrap_or_default(),
        software_version: site.software_version.clone(),
        start_ns: log.messages().iter().map(|m| m.log_time().as_nanos()).min(),
    };
    let written = trajx_dataset::write_recording(
        out,
        &info,
        &records,
        &DatasetConfig {
            highd_frame_rate_hz: frame_rate_hz,
            ..DatasetConfig::default()
        },
    )?;
    Ok((info, written))
}

/// The trajectories-on-the-map picture of a recording: the map's lane borders and centre lines
/// (when the site has a map), trajectories coloured by class, each radar's field of view (a
/// wedge of [`RADAR_FOV_RANGE_M`] and [`RADAR_FOV_HALF_DEG`]) and each camera's surveyed ground
/// area (the hull of its homography's road points), all in the map frame (Setup without a map).
///
/// # Errors
/// When the site's map or cameras cannot be set up.
pub fn map_picture(
    records: &[TrajectoryRecord],
    cfg: Option<&SiteConfig>,
    title: &str,
) -> Result<trajx_eval::plots::MapPicture, ExportError> {
    use trajx_log::foxglove::MapLineKind;
    let mut pic = trajx_eval::plots::MapPicture {
        title: title.to_owned(),
        margin_m: 15.0,
        ..Default::default()
    };
    let map = match cfg {
        Some(c) => crate::site::map_site(c).map_err(site_err("the site's map"))?,
        None => None,
    };
    let map_from_setup = map
        .as_ref()
        .map_or(Pose2::new(0.0, 0.0, 0.0), |m| m.map_from_setup);
    if let Some(m) = &map {
        for l in crate::site::map_lines(&m.map, 1.0) {
            match l.kind {
                MapLineKind::Border => pic.lane_lines_m.push(l.points_m),
                MapLineKind::Centre => pic.centre_lines_m.push(l.points_m),
            }
        }
    }
    for r in records {
        let pts = r
            .trajectory
            .points
            .iter()
            .map(|p| map_from_setup.transform_point(p.position_m))
            .collect();
        pic.trajectories.push((r.trajectory.class, pts));
    }
    let Some(c) = cfg else { return Ok(pic) };
    for r in &c.radar {
        let mount = Pose2::new(r.mount.x_m, r.mount.y_m, r.mount.yaw_rad);
        let half = RADAR_FOV_HALF_DEG.to_radians();
        let mut poly = vec![map_from_setup.transform_point(mount.transform_point([0.0, 0.0]))];
        for k in 0..=16 {
            let a = -half + 2.0 * half * f64::from(k) / 16.0;
            let p = [RADAR_FOV_RANGE_M * a.cos(), RADAR_FOV_RANGE_M * a.sin()];
            poly.push(map_from_setup.transform_point(mount.transform_point(p)));
        }
        let frame =
            trajx_log::foxglove::sensor_frame(SensorKind::Radar, trajx_core::SensorId(r.id));
        pic.fields_of_view
            .push((format!("{} field of view", frame.replace('/', " ")), poly));
    }
    for (i, cam) in c.camera.iter().enumerate() {
        let what = format!("camera[{i}]");
        let site = crate::site::camera_site(i, cam).map_err(site_err(what.clone()))?;
        let pts: Vec<[f64; 2]> = crate::site::point_pairs(&cam.homography)
            .map_err(site_err(what))?
            .iter()
            .map(|p| map_from_setup.transform_point(site.setup_from_road.transform_point(p.road_m)))
            .collect();
        pic.fields_of_view.push((
            format!("camera {} surveyed area", cam.id),
            convex_hull(&pts),
        ));
    }
    Ok(pic)
}

/// The convex hull of points (Andrew's monotone chain), counter-clockwise.
fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p: Vec<[f64; 2]> = points.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn site_ids_from_names_are_partition_values() {
        assert_eq!(
            site_id_from_name("simulated-overpass"),
            "simulated-overpass"
        );
        assert_eq!(site_id_from_name("A9 north / km 12"), "A9-north---km-12");
        assert_eq!(site_id_from_name("_x"), "x");
        assert_eq!(site_id_from_name(""), "unknown");
        for n in ["A9 north / km 12", "über", "..", "x"] {
            assert!(
                trajx_dataset::check_id("site_id", &site_id_from_name(n)).is_ok(),
                "{n}"
            );
        }
    }

    #[test]
    fn hull_of_a_square_and_its_centre() {
        let h = convex_hull(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.5, 0.5]]);
        assert_eq!(h, vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]);
    }
}
