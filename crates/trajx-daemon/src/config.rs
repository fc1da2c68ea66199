//! The site configuration (`site.toml`): sensors, calibration, tracker parameters, outputs.
//!
//! Every table rejects unknown keys; every value is checked after parsing. Errors
//! ([`ConfigError`], [`OverrideError`] for a `--set` that does not apply) name the key's path
//! (`tracker.keep_alive_secs`, `radar[0].listen`), the value and the reason.

use std::collections::HashSet;
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use trajx_track::{FinaliseConfig, FusionConfig, TrackError};

/// Longest duration a configuration may give, seconds (one day).
pub const MAX_DURATION_SECS: f64 = 86_400.0;

/// Shortest health interval, seconds (`1e-300` panicked the health task at start).
pub const MIN_HEALTH_INTERVAL_SECS: f64 = 0.001;
/// Smallest `pipeline.clock_tolerance_secs` and `pipeline.clock_relearn_secs`, seconds.
pub const MIN_CLOCK_TOLERANCE_SECS: f64 = 0.01;

/// Largest `pipeline.clock_confirm_frames`: a sensor's first frames are held until that many
/// agree, so more would hold a 20 Hz radar's first frames for seconds.
pub const MAX_CLOCK_CONFIRM_FRAMES: usize = 16;

/// Largest queue capacity (2^20 records).
pub const MAX_CAPACITY: usize = 1 << 20;

/// Smallest file size for rotation, bytes (1 MiB: `rotate_bytes = 0` wrote 1,850 files in 6 s).
pub const MIN_ROTATE_BYTES: u64 = 1 << 20;

/// Why a site configuration is refused; each names its file, key path and value.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The configuration file cannot be read.
    #[error("cannot read config {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file's text is refused.
    #[error("in config {path}: {source}")]
    File {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: Box<ConfigError>,
    },
    /// The text does not parse into the layout: not TOML, an unknown key, a wrong type.
    #[error("at `{key}`: {message}")]
    Syntax {
        /// The key's path (`radar[0].listen`).
        key: String,
        /// The parser's message (with the line).
        message: String,
    },
    /// A number out of its documented range.
    #[error("at `{key}`: must be {expected}, got {value}")]
    OutOfRange {
        /// The key's path.
        key: String,
        /// Its value.
        value: String,
        /// The range (`finite, > 0 and at most 86400 s`).
        expected: String,
    },
    /// A value (or a combination of values) the site cannot run with.
    #[error("at `{key}`: {reason}")]
    Invalid {
        /// The key's path.
        key: String,
        /// What is wrong, with the value.
        reason: String,
    },
    /// `tracker` or `finalise` refused by the tracker's own check.
    #[error("at `{section}`: {source}")]
    Track {
        /// `tracker` or `finalise`.
        section: &'static str,
        /// The tracker's error (names the field).
        #[source]
        source: TrackError,
    },
    /// `footpoint` refused by the pipeline's own check.
    #[error("at `footpoint`: {source}")]
    Footpoint {
        /// The pipeline's error (names the field and its value).
        #[source]
        source: trajx_pipeline::PipelineError,
    },
    /// A camera's inline model refused by its own check.
    #[error("at `camera[{index}].model`: {source}")]
    CameraModel {
        /// Index into the `camera` array.
        index: usize,
        /// The model's error.
        #[source]
        source: trajx_geometry::CameraError,
    },
    /// Neither a radar nor a camera.
    #[error("no sensor configured: add a [[radar]] or [[camera]] table")]
    NoSensor,
    /// The configuration cannot be written as TOML (for the overrides).
    #[error("cannot serialise the {what}: {source}")]
    Serialise {
        /// `configuration` or `overridden configuration`.
        what: &'static str,
        /// The TOML writer's error.
        #[source]
        source: toml::ser::Error,
    },
    /// A `--set` override that does not apply.
    #[error("in override `{spec}`: {source}")]
    Override {
        /// The override as given (`tracker.keep_alive_secs=0.8`).
        spec: String,
        /// Why.
        #[source]
        source: OverrideError,
    },
    /// The configuration with the overrides applied is refused.
    #[error("after the overrides {overrides:?}: {source}")]
    AfterOverrides {
        /// The overrides as given.
        overrides: Vec<String>,
        /// Why.
        #[source]
        source: Box<ConfigError>,
    },
}

/// Why a `key.path[i].leaf=value` override does not apply to the TOML tree.
#[derive(Debug, thiserror::Error)]
pub enum OverrideError {
    /// No `=`.
    #[error("expected `key=value`")]
    NoValue,
    /// An index that is not `[n]`.
    #[error("bad array index in `{segment}`")]
    BadIndex {
        /// The path segment (`radar[x]`).
        segment: String,
    },
    /// `a..b`, a leading or trailing dot.
    #[error("empty key in `{path}`")]
    EmptyKey {
        /// The key path.
        path: String,
    },
    /// A path through a value that is not a table.
    #[error("`{path}` is not a table")]
    NotTable {
        /// The path walked so far.
        path: String,
    },
    /// An index into a value that is not an array.
    #[error("`{path}` is not an array")]
    NotArray {
        /// The path walked so far.
        path: String,
    },
    /// An index past the array's end.
    #[error("`{path}` has {len} entries, no [{index}]")]
    NoEntry {
        /// The array's path.
        path: String,
        /// Its length.
        len: usize,
        /// The index asked for.
        index: usize,
    },
}

impl ConfigError {
    /// A value out of range at `key`.
    pub(crate) fn range(key: impl Into<String>, value: impl ToString, expected: String) -> Self {
        Self::OutOfRange {
            key: key.into(),
            value: value.to_string(),
            expected,
        }
    }

    /// A bad value at `key`.
    pub(crate) fn invalid(key: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Invalid {
            key: key.into(),
            reason: reason.into(),
        }
    }
}

/// The whole configuration.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SiteConfig {
    /// Site name, written into the recording's metadata.
    #[serde(default = "default_site_name")]
    pub site: String,
    /// Site id: where a fleet's recordings come from (MCAP metadata `site_id`, the dataset's
    /// partition `site=<id>`). Letters, digits, `.`, `_` and `-`, not starting with `.` or `_`
    /// (default: none; the dataset export then takes the site name's letters and digits).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub site_id: Option<String>,
    /// Daemon plumbing.
    #[serde(default)]
    pub pipeline: PipelineSection,
    /// The fusion tracker (paper defaults).
    #[serde(default)]
    pub tracker: FusionConfig,
    /// Track finalisation (class vote, dimensions, resampling).
    #[serde(default)]
    pub finalise: FinaliseConfig,
    /// The camera footpoint's heading correction and model error
    /// (`trajx_pipeline::FootpointPolicy`, documented defaults).
    #[serde(default)]
    pub footpoint: trajx_pipeline::FootpointPolicy,
    /// Where the recording goes.
    pub output: OutputSection,
    /// Radars.
    #[serde(default)]
    pub radar: Vec<RadarSection>,
    /// Cameras.
    #[serde(default)]
    pub camera: Vec<CameraSection>,
    /// The site's OpenDRIVE map (optional): trajectories get road, lane, `s`, `t`, Map and
    /// WGS84 coordinates.
    #[serde(default)]
    pub map: Option<MapSection>,
}

/// The site's map.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MapSection {
    /// OpenDRIVE file (relative to the config file).
    pub file: PathBuf,
    /// Setup frame in the Map frame (`z_m` unused).
    #[serde(default)]
    pub map_from_setup: MountSection,
}

fn default_site_name() -> String {
    "unnamed-site".to_owned()
}

/// Daemon plumbing.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct PipelineSection {
    /// Time-ordering window before the tracker, seconds: frames arriving later than this behind
    /// the newest frame are counted as late and dropped (default 0.15 s, three radar cycles).
    pub reorder_window_secs: f64,
    /// Capacity of each bounded channel (frames); a full channel drops and counts (default 256).
    pub channel_capacity: usize,
    /// Interval of the health line and diagnostics message, seconds (default 5 s).
    pub health_interval_secs: f64,
    /// First restart delay of a failed sensor task, seconds (doubles up to the maximum).
    pub restart_backoff_initial_secs: f64,
    /// Largest restart delay, seconds.
    pub restart_backoff_max_secs: f64,
    /// How far a sensor's time stamp may run ahead of its clock, seconds (default 2 s; from
    /// [`MIN_CLOCK_TOLERANCE_SECS`] to a day): a frame stamped further ahead of the sensor's
    /// newest accepted frame than the time elapsed since (on the receipt clock, or at the
    /// sensor's cycle per frame) plus this is refused, counted (`sensor.N.clock_refused`) and
    /// marks the sensor degraded; it never reaches the ordering window.
    pub clock_tolerance_secs: f64,
    /// After this long of consistently refused frames, seconds, a sensor's new clock offset is
    /// taken over (a re-synced clock is followed again; default 30 s, from
    /// [`MIN_CLOCK_TOLERANCE_SECS`] to a day).
    pub clock_relearn_secs: f64,
    /// Frames that must agree with each other before a sensor's clock is trusted, frames
    /// (default 2, from 1 to [`MAX_CLOCK_CONFIRM_FRAMES`]): a sensor's first frames are held
    /// until this many agree (each within `clock_tolerance_secs` of the one before, on the
    /// receipt clock), then released and the first of them anchors the clock check; the held
    /// frames that disagree are refused and counted (`sensor.N.clock_refused`), so one bad
    /// first frame never becomes the anchor nor reaches the ordering window. The cost: a
    /// sensor's first frame waits `clock_confirm_frames - 1` cycles. 1: the first frame is
    /// trusted (the check before issue 22's first-frame fix).
    pub clock_confirm_frames: usize,
}

impl Default for PipelineSection {
    fn default() -> Self {
        Self {
            reorder_window_secs: 0.15,
            channel_capacity: 256,
            health_interval_secs: 5.0,
            restart_backoff_initial_secs: 0.5,
            restart_backoff_max_secs: 10.0,
            clock_tolerance_secs: 2.0,
            clock_relearn_secs: 30.0,
            clock_confirm_frames: 2,
        }
    }
}

/// Output files.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSection {
    /// Folder of the MCAP files (created if missing).
    pub dir: PathBuf,
    /// File name prefix.
    #[serde(default = "default_prefix")]
    pub prefix: String,
    /// After a write error (a full disk), seconds until a new file is tried (default 1 s;
    /// from 0, the next record, to a day). Meanwhile tracking goes on and records are dropped
    /// and counted.
    #[serde(default = "default_retry_initial")]
    pub retry_initial_secs: f64,
    /// Longest delay between two tries of a new file, seconds (the delay doubles on every
    /// failure up to it; default 60 s, from 0 to a day).
    #[serde(default = "default_retry_max")]
    pub retry_max_secs: f64,
    /// Longest wall-clock wait of the pipeline for room in the MCAP writer's queue (4096
    /// records) when it is full, seconds (default 1 s; from 0, never wait, to
    /// [`crate::check::MAX_WRITER_WAIT_SECS`]). A healthy writer never fills the queue; a slow
    /// one back-pressures the pipeline instead of losing records. After a wait that found no
    /// room, records are dropped and counted (`log.dropped`) without waiting until the writer
    /// takes one again, so a stalled disk holds the pipeline once, never the sensor
    /// receivers. The default is shorter than the pipeline channel (256 records) takes to fill
    /// at a site's sensor rates, so a wait loses no input.
    #[serde(default = "default_writer_wait_max")]
    pub writer_wait_max_secs: f64,
    /// Longest wall-clock wait at shutdown for the MCAP writer to write what is queued and
    /// finish its file, seconds (default 30 s; more than 0, at most
    /// [`crate::check::MAX_FINISH_WAIT_SECS`], an hour). A disk that stopped answering (a hung mount)
    /// would hold the shutdown for ever: after this long the daemon gives up, logs which file
    /// is left unfinished and how many records were not written
    /// ([`crate::RunSummary::recording_unfinished`]), and still returns its summary. Keep it
    /// below the service manager's stop timeout (systemd's default is 90 s), which kills the
    /// daemon before it prints its summary.
    #[serde(default = "default_finish_wait_max")]
    pub finish_wait_max_secs: f64,
    /// Start a new file after this many bytes (default: never).
    #[serde(default)]
    pub rotate_bytes: Option<u64>,
    /// Start a new file after this many seconds (default: never).
    #[serde(default)]
    pub rotate_secs: Option<f64>,
    /// Also serve the recorded channels live over a Foxglove WebSocket
    /// (`foxglove.websocket.v1`) on this address, e.g. `"127.0.0.1:8765"` (default: off; port
    /// 0: any free port, reported as the ready information's `foxglove_ws`).
    #[serde(default)]
    pub foxglove_ws: Option<SocketAddr>,
    /// Messages queued per Foxglove viewer before new ones are dropped and counted (default
    /// 1000): a slow viewer never stalls tracking.
    #[serde(default = "default_ws_queue_messages")]
    pub foxglove_ws_queue_messages: usize,
    /// Seconds a Foxglove viewer gets at shutdown to take what is queued for it (default 2).
    #[serde(default = "default_ws_close_grace_secs")]
    pub foxglove_ws_close_grace_secs: f64,
}

fn default_ws_queue_messages() -> usize {
    1000
}

fn default_ws_close_grace_secs() -> f64 {
    2.0
}

fn default_retry_initial() -> f64 {
    1.0
}

fn default_retry_max() -> f64 {
    60.0
}

fn default_writer_wait_max() -> f64 {
    1.0
}

fn default_finish_wait_max() -> f64 {
    30.0
}

fn default_prefix() -> String {
    "trajx".to_owned()
}

/// Wire formats a radar can speak.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RadarFormatName {
    /// Continental ARS548 RDI over UDP.
    Ars548,
    /// Continental ARS408 CAN frames over UDP (cannelloni).
    Ars408Cannelloni,
    /// Continental ARS408 straight from a Linux SocketCAN interface (`can_interface`).
    Ars408Socketcan,
    /// The trajx generic object-list datagram.
    Generic,
}

/// One radar.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RadarSection {
    /// Sensor id (unique across all sensors).
    pub id: u16,
    /// Human-readable name.
    #[serde(default)]
    pub name: String,
    /// Wire format.
    pub format: RadarFormatName,
    /// Local address to listen on (every format but `ars408_socketcan`).
    #[serde(default)]
    pub listen: Option<SocketAddr>,
    /// The CAN interface (`can0`, `vcan0`) of an `ars408_socketcan` radar.
    #[serde(default)]
    pub can_interface: Option<String>,
    /// Multicast group to join (ARS548: 224.0.2.2).
    #[serde(default)]
    pub multicast_group: Option<Ipv4Addr>,
    /// Accept datagrams only from these addresses (empty: from anyone).
    #[serde(default)]
    pub allowed_sources: Vec<IpAddr>,
    /// ARS408 only: the radar's CAN sensor id (0..=7).
    #[serde(default)]
    pub can_sensor_id: u8,
    /// Mount pose of the radar in Setup.
    #[serde(default)]
    pub mount: MountSection,
}

/// A sensor's mount pose in the Setup frame.
#[derive(Debug, Clone, Copy, Default, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct MountSection {
    /// Position x, metres.
    pub x_m: f64,
    /// Position y, metres.
    pub y_m: f64,
    /// Height above the road, metres.
    pub z_m: f64,
    /// Yaw from Setup x, radians.
    pub yaw_rad: f64,
}

/// One camera.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSection {
    /// Sensor id (unique across all sensors).
    pub id: u16,
    /// Human-readable name.
    #[serde(default)]
    pub name: String,
    /// Where the detections come from.
    pub source: CameraSource,
    /// Pixel <-> road point pairs for the homography (`road_from_image`).
    pub homography: HomographySection,
    /// Pixel noise of the box edges, for the measurement covariance.
    #[serde(default)]
    pub pixel_noise: PixelNoiseSection,
    /// Standard deviation of the footpoint model's error along the line of sight, metres
    /// (default 1.0: the lower box edge images the tyre contact or the bumper; see
    /// `trajx_pipeline::CameraSite::footpoint_sigma_m`).
    #[serde(default = "default_footpoint_sigma")]
    pub footpoint_sigma_m: f64,
    /// Where the camera stands in Setup `[x, y]`, metres (default the origin).
    #[serde(default)]
    pub camera_position_m: [f64; 2],
    /// Drop boxes whose lower edge is this close to the image's bottom border, pixels
    /// (default 2; needs the camera model for the image size).
    #[serde(default = "default_border_margin")]
    pub border_margin_px: f64,
    /// Region of interest in image pixels; detections whose footpoint lies outside are dropped.
    #[serde(default)]
    pub roi: Option<Vec<[f64; 2]>>,
    /// Intrinsics and lens distortion inline (`trajx_geometry::CameraModel`); boxes and
    /// homography pixels are undistorted with it.
    #[serde(default)]
    pub model: Option<trajx_geometry::CameraModel>,
    /// Or a calibration file (`trajx-rs calibrate camera` output: TOML or JSON; or an OpenCV /
    /// ROS `camera_info` YAML), relative to the config file.
    #[serde(default)]
    pub calibration: Option<PathBuf>,
}

/// Where a camera's detections come from.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum CameraSource {
    /// Detection frames as JSON datagrams (`trajx_core::DetectionFrame`), from a detector that
    /// runs on another box (or the simulator).
    DetectionsUdp {
        /// Local address to listen on.
        listen: SocketAddr,
        /// Accept datagrams only from these addresses (empty: from anyone); the others are
        /// counted as `rejected`, apart from `malformed` ones.
        #[serde(default)]
        allowed_sources: Vec<IpAddr>,
    },
    /// Frames detected here with an ONNX model (ONNX Runtime from `$ORT_DYLIB_PATH`): from a
    /// video file (MP4/H.264) or an image folder (`path`, paced at the capture times), or from a
    /// live camera (`live`: RTSP, V4L2 or any GStreamer source; needs a `trajx-rs` built with
    /// `--features live`). Give exactly one of `path` and `live`. No image leaves the camera
    /// task. A live stream that ends, errs or stalls for `live_stall_timeout_secs` is reported
    /// and reopened by the daemon's restart back-off.
    Frames {
        /// Video file or image folder.
        #[serde(default)]
        path: Option<PathBuf>,
        /// The source part of a GStreamer pipeline, e.g.
        /// `rtspsrc location=rtsp://10.0.0.5/stream latency=100 ! decodebin` or
        /// `v4l2src device=/dev/video0`; frames are stamped with the wall clock at capture.
        #[serde(default)]
        live: Option<String>,
        /// A live stream without a frame for this long is stalled, seconds (default 5).
        #[serde(default = "default_live_stall")]
        live_stall_timeout_secs: f64,
        /// Frame rate of an image folder, Hz (videos carry their own times).
        #[serde(default = "default_rate")]
        rate_hz: f64,
        /// ONNX model.
        model: PathBuf,
        /// Class names, one per line.
        names: PathBuf,
        /// Output layout: `fastest_det`, `yolov8`, `yolov5` or `darknet`.
        #[serde(default = "default_format")]
        format: trajx_detect::OutputFormat,
        /// Score threshold.
        #[serde(default = "default_score")]
        score_threshold: f64,
        /// Play back as fast as the detector runs instead of at capture pace.
        #[serde(default)]
        as_fast_as_possible: bool,
    },
}

fn default_rate() -> f64 {
    25.0
}

fn default_live_stall() -> f64 {
    5.0
}

fn default_format() -> trajx_detect::OutputFormat {
    trajx_detect::OutputFormat::FastestDet
}

fn default_score() -> f64 {
    0.5
}

/// The homography's point pairs.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct HomographySection {
    /// Pairs inline: pixel `[u, v]` and road `[x, y]` metres.
    #[serde(default)]
    pub pairs: Vec<PointPair>,
    /// Or a CSV file of `u_px,v_px,x_m,y_m` rows (relative to the config file).
    #[serde(default)]
    pub pairs_csv: Option<PathBuf>,
    /// RANSAC inlier threshold in road metres (default 0.5 m).
    #[serde(default = "default_ransac_threshold")]
    pub ransac_threshold_m: f64,
    /// Rigid transform from the Road frame to Setup (default identity).
    #[serde(default)]
    pub setup_from_road: MountSection,
}

fn default_border_margin() -> f64 {
    2.0
}

fn default_footpoint_sigma() -> f64 {
    1.0
}

fn default_ransac_threshold() -> f64 {
    0.5
}

/// One point pair.
#[derive(Debug, Clone, Copy, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PointPair {
    /// Image pixel `[u, v]`.
    pub pixel_px: [f64; 2],
    /// Road point `[x, y]`, metres.
    pub road_m: [f64; 2],
}

/// Pixel noise model of the box edges (see `trajx_geometry::PixelNoise`).
#[derive(Debug, Clone, Copy, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct PixelNoiseSection {
    /// Edge sigma as a fraction of the box size (default 0.02: an IoU of about 0.9 against the
    /// truth, as the paper reports).
    pub edge_sigma_fraction: f64,
    /// Floor of the edge sigma, pixels (default 1.0 px: boxes are quantised to pixels).
    pub floor_px: f64,
}

impl Default for PixelNoiseSection {
    fn default() -> Self {
        let d = trajx_geometry::PixelNoise::default();
        Self {
            edge_sigma_fraction: d.edge_sigma_fraction,
            floor_px: d.floor_px,
        }
    }
}

impl SiteConfig {
    /// Reads and checks a configuration file.
    ///
    /// # Errors
    /// [`ConfigError::Read`] when the file cannot be read; [`ConfigError::File`] around the
    /// reason when it does not parse (the message names the key path and the line) or a value
    /// is out of range.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let mut cfg = Self::parse(&text).map_err(|e| ConfigError::File {
            path: path.to_path_buf(),
            source: Box::new(e),
        })?;
        let base = path.parent().unwrap_or_else(|| Path::new("."));
        if let Some(m) = &mut cfg.map
            && m.file.is_relative()
        {
            m.file = base.join(&m.file);
        }
        for cam in &mut cfg.camera {
            if let Some(csv) = &cam.homography.pairs_csv
                && csv.is_relative()
            {
                cam.homography.pairs_csv = Some(base.join(csv));
            }
            if let Some(c) = &cam.calibration
                && c.is_relative()
            {
                cam.calibration = Some(base.join(c));
            }
        }
        Ok(cfg)
    }

    /// Parses and checks configuration text.
    ///
    /// # Errors
    /// [`ConfigError::Syntax`] naming the key path, or what [`SiteConfig::validate`] refuses.
    pub fn parse(text: &str) -> Result<Self, ConfigError> {
        let de = toml::Deserializer::new(text);
        let cfg: Self = serde_path_to_error::deserialize(de).map_err(|e| {
            let key = e.path().to_string();
            ConfigError::Syntax {
                key,
                message: e.into_inner().message().trim().to_owned(),
            }
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// This configuration with `key=value` overrides applied (the command line's `--set`), then
    /// checked like a file. A key is a dotted path into the TOML layout, with `[i]` for the
    /// i-th entry of an array: `tracker.keep_alive_secs=0.8`, `finalise.resample_hz=25`,
    /// `radar[0].mount.yaw_rad=0.02`, `pipeline.reorder_window_secs=0`. The value is read as a
    /// TOML value (number, boolean, string in quotes, array, inline table); anything that is
    /// not valid TOML is taken as a bare string (`output.dir=out/x`). Overrides apply in order.
    ///
    /// # Errors
    /// [`ConfigError::Override`] for an override without `=`, a path through a value that is
    /// not a table or array, an array index out of range ([`OverrideError`]);
    /// [`ConfigError::AfterOverrides`] for a result the configuration rejects (unknown key,
    /// wrong type, value out of range): each names the override.
    pub fn with_overrides(&self, overrides: &[String]) -> Result<Self, ConfigError> {
        if overrides.is_empty() {
            return Ok(self.clone());
        }
        let mut root = toml::Value::try_from(self).map_err(|source| ConfigError::Serialise {
            what: "configuration",
            source,
        })?;
        for o in overrides {
            apply_override(&mut root, o).map_err(|source| ConfigError::Override {
                spec: o.clone(),
                source,
            })?;
        }
        let text = toml::to_string(&root).map_err(|source| ConfigError::Serialise {
            what: "overridden configuration",
            source,
        })?;
        Self::parse(&text).map_err(|e| ConfigError::AfterOverrides {
            overrides: overrides.to_vec(),
            source: Box::new(e),
        })
    }

    /// Checks values the types cannot.
    ///
    /// # Errors
    /// The first bad value, with its key path.
    /// Every duration is finite and at most [`MAX_DURATION_SECS`]; `health_interval_secs` at
    /// least [`MIN_HEALTH_INTERVAL_SECS`]; `channel_capacity` from 1 to [`MAX_CAPACITY`];
    /// `output.rotate_bytes` at least [`MIN_ROTATE_BYTES`]; the other ranges in
    /// [`crate::check`]. What needs the files (pairs, calibration, map, output folder) is
    /// [`SiteConfig::check`].
    pub fn validate(&self) -> Result<(), ConfigError> {
        if let Some(id) = &self.site_id
            && (id.is_empty()
                || id.starts_with(['.', '_'])
                || !id
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-')))
        {
            return Err(ConfigError::invalid(
                "site_id",
                format!(
                    "`{id}` must be letters, digits, `.`, `_` or `-`, not starting with `.` or `_`"
                ),
            ));
        }
        let track = |section, source| ConfigError::Track { section, source };
        self.tracker.validate().map_err(|e| track("tracker", e))?;
        self.finalise.validate().map_err(|e| track("finalise", e))?;
        self.footpoint
            .validate()
            .map_err(|source| ConfigError::Footpoint { source })?;
        crate::check::ranges(self)?;
        let p = &self.pipeline;
        let a_day = || format!("finite, from 0 to {MAX_DURATION_SECS} s (a day)");
        for (key, v) in [
            ("pipeline.reorder_window_secs", p.reorder_window_secs),
            ("pipeline.health_interval_secs", p.health_interval_secs),
            (
                "pipeline.restart_backoff_initial_secs",
                p.restart_backoff_initial_secs,
            ),
            (
                "pipeline.restart_backoff_max_secs",
                p.restart_backoff_max_secs,
            ),
            ("pipeline.clock_tolerance_secs", p.clock_tolerance_secs),
            ("pipeline.clock_relearn_secs", p.clock_relearn_secs),
        ] {
            if !v.is_finite() || !(0.0..=MAX_DURATION_SECS).contains(&v) {
                return Err(ConfigError::range(key, v, a_day()));
            }
        }
        if p.health_interval_secs < MIN_HEALTH_INTERVAL_SECS {
            return Err(ConfigError::range(
                "pipeline.health_interval_secs",
                p.health_interval_secs,
                format!("at least {MIN_HEALTH_INTERVAL_SECS} s"),
            ));
        }
        for (key, v) in [
            ("pipeline.clock_tolerance_secs", p.clock_tolerance_secs),
            ("pipeline.clock_relearn_secs", p.clock_relearn_secs),
        ] {
            if v < MIN_CLOCK_TOLERANCE_SECS {
                return Err(ConfigError::range(
                    key,
                    v,
                    format!("at least {MIN_CLOCK_TOLERANCE_SECS} s"),
                ));
            }
        }
        for (key, v) in [
            ("output.retry_initial_secs", self.output.retry_initial_secs),
            ("output.retry_max_secs", self.output.retry_max_secs),
        ] {
            if !v.is_finite() || !(0.0..=MAX_DURATION_SECS).contains(&v) {
                return Err(ConfigError::range(key, v, a_day()));
            }
        }
        if !(1..=MAX_CLOCK_CONFIRM_FRAMES).contains(&p.clock_confirm_frames) {
            return Err(ConfigError::range(
                "pipeline.clock_confirm_frames",
                p.clock_confirm_frames,
                format!("from 1 to {MAX_CLOCK_CONFIRM_FRAMES}"),
            ));
        }
        if !(1..=MAX_CAPACITY).contains(&p.channel_capacity) {
            return Err(ConfigError::range(
                "pipeline.channel_capacity",
                p.channel_capacity,
                format!("from 1 to {MAX_CAPACITY}"),
            ));
        }
        if let Some(s) = self.output.rotate_secs
            && (!s.is_finite() || s <= 0.0 || s > MAX_DURATION_SECS)
        {
            return Err(ConfigError::range(
                "output.rotate_secs",
                s,
                format!("finite, > 0 and at most {MAX_DURATION_SECS} s"),
            ));
        }
        let mut ids = HashSet::new();
        for (i, r) in self.radar.iter().enumerate() {
            if !ids.insert(r.id) {
                return Err(ConfigError::invalid(
                    format!("radar[{i}].id"),
                    format!("sensor id {} is used twice", r.id),
                ));
            }
            check_mount(&format!("radar[{i}].mount"), &r.mount)?;
            let bad = |field: &str, reason: &str| {
                Err(ConfigError::invalid(format!("radar[{i}].{field}"), reason))
            };
            match (r.format, &r.listen, &r.can_interface) {
                (RadarFormatName::Ars408Socketcan, _, Some(name)) if !name.is_empty() => {}
                (RadarFormatName::Ars408Socketcan, _, _) => {
                    return bad(
                        "can_interface",
                        "an ars408_socketcan radar needs its CAN interface",
                    );
                }
                (_, Some(_), None) => {}
                (_, None, _) => return bad("listen", "a UDP radar needs a listen address"),
                (_, Some(_), Some(_)) => {
                    return bad("can_interface", "only for the ars408_socketcan format");
                }
            }
            if r.can_sensor_id > 7 {
                return Err(ConfigError::range(
                    format!("radar[{i}].can_sensor_id"),
                    r.can_sensor_id,
                    "0..=7".to_owned(),
                ));
            }
        }
        for (i, c) in self.camera.iter().enumerate() {
            check_camera(i, c, &mut ids)?;
        }
        if let Some(m) = &self.map {
            check_mount("map.map_from_setup", &m.map_from_setup)?;
        }
        if self.radar.is_empty() && self.camera.is_empty() {
            return Err(ConfigError::NoSensor);
        }
        Ok(())
    }
}

/// The checks of one camera section (`ids`: the sensor ids taken so far).
fn check_camera(i: usize, c: &CameraSection, ids: &mut HashSet<u16>) -> Result<(), ConfigError> {
    let invalid = |field: &str, reason: String| {
        let key = if field.is_empty() {
            format!("camera[{i}]")
        } else {
            format!("camera[{i}].{field}")
        };
        Err(ConfigError::invalid(key, reason))
    };
    if !ids.insert(c.id) {
        return invalid("id", format!("sensor id {} is used twice", c.id));
    }
    if let CameraSource::Frames {
        path,
        live,
        live_stall_timeout_secs,
        ..
    } = &c.source
    {
        match (path, live) {
            (Some(_), None) => {}
            (None, Some(_)) if cfg!(feature = "live") => {}
            (None, Some(_)) => {
                return invalid(
                    "source.live",
                    "this trajx-rs was built without live camera support; rebuild with \
                     `cargo build --release -p trajx-rs --features live` (needs GStreamer, see \
                     the README)"
                        .to_owned(),
                );
            }
            _ => return invalid("source", "give exactly one of `path` and `live`".to_owned()),
        }
        if !(live_stall_timeout_secs.is_finite() && *live_stall_timeout_secs > 0.0) {
            return Err(ConfigError::range(
                format!("camera[{i}].source.live_stall_timeout_secs"),
                live_stall_timeout_secs,
                "> 0".to_owned(),
            ));
        }
    }
    let h = &c.homography;
    if h.pairs.is_empty() && h.pairs_csv.is_none() {
        return invalid("homography", "give `pairs` or `pairs_csv`".to_owned());
    }
    if !h.pairs.is_empty() && h.pairs.len() < 4 {
        return invalid(
            "homography.pairs",
            format!("a homography needs at least 4 pairs, got {}", h.pairs.len()),
        );
    }
    if !(h.ransac_threshold_m.is_finite() && h.ransac_threshold_m > 0.0) {
        return invalid("homography.ransac_threshold_m", "must be > 0".to_owned());
    }
    check_mount(
        &format!("camera[{i}].homography.setup_from_road"),
        &h.setup_from_road,
    )?;
    let n = &c.pixel_noise;
    if !(n.edge_sigma_fraction.is_finite() && n.edge_sigma_fraction >= 0.0) {
        return invalid("pixel_noise.edge_sigma_fraction", "must be >= 0".to_owned());
    }
    if !(n.floor_px.is_finite() && n.floor_px > 0.0) {
        return invalid("pixel_noise.floor_px", "must be > 0".to_owned());
    }
    if !(c.footpoint_sigma_m.is_finite() && c.footpoint_sigma_m >= 0.0) {
        return invalid("footpoint_sigma_m", "must be finite and >= 0".to_owned());
    }
    if c.model.is_some() && c.calibration.is_some() {
        return invalid("", "give `model` or `calibration`, not both".to_owned());
    }
    if let Some(m) = &c.model {
        m.validate()
            .map_err(|source| ConfigError::CameraModel { index: i, source })?;
    }
    if let Some(roi) = &c.roi
        && roi.len() < 3
    {
        return invalid("roi", "a polygon needs at least 3 points".to_owned());
    }
    Ok(())
}

fn check_mount(key: &str, m: &MountSection) -> Result<(), ConfigError> {
    for (field, v) in [
        ("x_m", m.x_m),
        ("y_m", m.y_m),
        ("z_m", m.z_m),
        ("yaw_rad", m.yaw_rad),
    ] {
        if !v.is_finite() {
            return Err(ConfigError::range(
                format!("{key}.{field}"),
                v,
                "finite".to_owned(),
            ));
        }
    }
    Ok(())
}

/// One `key.path[i].leaf=value` override into a TOML tree.
fn apply_override(root: &mut toml::Value, spec: &str) -> Result<(), OverrideError> {
    let Some((path, value)) = spec.split_once('=') else {
        return Err(OverrideError::NoValue);
    };
    let path = path.trim();
    let value = value.trim();
    let value = toml::from_str::<toml::Table>(&format!("v = {value}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(value.to_owned()));
    // Segments: `name` or `name[i]`.
    let mut steps: Vec<(String, Option<usize>)> = Vec::new();
    for seg in path.split('.') {
        let (name, index) = match seg.split_once('[') {
            Some((name, rest)) => {
                let idx = rest
                    .strip_suffix(']')
                    .and_then(|i| i.parse::<usize>().ok())
                    .ok_or_else(|| OverrideError::BadIndex {
                        segment: seg.to_owned(),
                    })?;
                (name, Some(idx))
            }
            None => (seg, None),
        };
        if name.is_empty() {
            return Err(OverrideError::EmptyKey {
                path: path.to_owned(),
            });
        }
        steps.push((name.to_owned(), index));
    }
    let last_step = steps.len() - 1;
    let mut at = root;
    let mut walked = String::new();
    for (k, (name, index)) in steps.iter().enumerate() {
        let is_last = k == last_step;
        let table = at.as_table_mut().ok_or_else(|| OverrideError::NotTable {
            path: walked.clone(),
        })?;
        if !walked.is_empty() {
            walked.push('.');
        }
        walked.push_str(name);
        if is_last && index.is_none() {
            table.insert(name.clone(), value);
            return Ok(());
        }
        let entry = table
            .entry(name.clone())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        at = match index {
            Some(i) => {
                let array = entry
                    .as_array_mut()
                    .ok_or_else(|| OverrideError::NotArray {
                        path: walked.clone(),
                    })?;
                let len = array.len();
                let slot = array.get_mut(*i).ok_or_else(|| OverrideError::NoEntry {
                    path: walked.clone(),
                    len,
                    index: *i,
                })?;
                walked.push_str(&format!("[{i}]"));
                if is_last {
                    *slot = value;
                    return Ok(());
                }
                slot
            }
            None => entry,
        };
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"
        [output]
        dir = "out"

        [[radar]]
        id = 1
        format = "ars548"
        listen = "127.0.0.1:42102"
    "#;

    #[test]
    fn minimal_config_takes_paper_defaults() {
        let cfg = SiteConfig::parse(MINIMAL).unwrap();
        assert!((cfg.tracker.keep_alive_secs - 0.5).abs() < 1e-12);
        assert_eq!(cfg.radar[0].format, RadarFormatName::Ars548);
    }

    #[test]
    fn unknown_keys_name_their_path() {
        let text = MINIMAL.replace("format = \"ars548\"", "format = \"ars548\"\nrange_m = 3");
        let e = SiteConfig::parse(&text).unwrap_err().to_string();
        assert!(e.contains("radar[0]") && e.contains("range_m"), "{e}");
        let text = format!("{MINIMAL}\n[tracker]\nkeep_alive = 1.0\n");
        let e = format!("{:#}", SiteConfig::parse(&text).unwrap_err());
        assert!(e.contains("tracker") && e.contains("keep_alive"), "{e}");
    }

    #[test]
    fn bad_values_name_their_path() {
        let text = format!("{MINIMAL}\n[tracker]\nkeep_alive_secs = -1.0\n");
        let e = format!("{:#}", SiteConfig::parse(&text).unwrap_err());
        assert!(e.contains("keep_alive_secs"), "{e}");
        let text = format!("{MINIMAL}\n[pipeline]\nchannel_capacity = 0\n");
        let e = format!("{:#}", SiteConfig::parse(&text).unwrap_err());
        assert!(e.contains("pipeline.channel_capacity"), "{e}");
        let text = MINIMAL.replace("127.0.0.1:42102", "not-an-address");
        let e = format!("{:#}", SiteConfig::parse(&text).unwrap_err());
        assert!(e.contains("radar[0].listen"), "{e}");
    }

    #[test]
    fn radars_need_their_address_or_interface() {
        let no_listen = MINIMAL.replace("listen = \"127.0.0.1:42102\"", "");
        let e = format!("{:#}", SiteConfig::parse(&no_listen).unwrap_err());
        assert!(e.contains("radar[0].listen"), "{e}");
        let can = no_listen.replace("format = \"ars548\"", "format = \"ars408_socketcan\"");
        let e = format!("{:#}", SiteConfig::parse(&can).unwrap_err());
        assert!(e.contains("radar[0].can_interface"), "{e}");
        let can = can.replace(
            "id = 1",
            "id = 1\ncan_interface = \"can0\"\ncan_sensor_id = 2",
        );
        let cfg = SiteConfig::parse(&can).unwrap();
        assert_eq!(cfg.radar[0].can_interface.as_deref(), Some("can0"));
        let both = MINIMAL.replace("id = 1", "id = 1\ncan_interface = \"can0\"");
        let e = format!("{:#}", SiteConfig::parse(&both).unwrap_err());
        assert!(e.contains("radar[0].can_interface"), "{e}");
    }

    #[test]
    fn overrides_reach_any_key_and_are_checked() {
        let cfg = SiteConfig::parse(MINIMAL).unwrap();
        let o = cfg
            .with_overrides(&[
                "tracker.keep_alive_secs=0.8".to_owned(),
                "radar[0].mount.yaw_rad = 0.02".to_owned(),
                "pipeline.reorder_window_secs=0".to_owned(),
                "output.dir=out/elsewhere".to_owned(),
                "site=\"bridge 7\"".to_owned(),
                "footpoint.unknown_heading_std_rad=0.15".to_owned(),
            ])
            .unwrap();
        assert!((o.footpoint.unknown_heading_std_rad - 0.15).abs() < 1e-12);
        assert!((o.tracker.keep_alive_secs - 0.8).abs() < 1e-12);
        assert!((o.radar[0].mount.yaw_rad - 0.02).abs() < 1e-12);
        assert!(o.pipeline.reorder_window_secs.abs() < 1e-12);
        assert_eq!(o.output.dir, PathBuf::from("out/elsewhere"));
        assert_eq!(o.site, "bridge 7");
        // Everything else is untouched.
        assert_eq!(o.radar[0].listen, cfg.radar[0].listen);
        assert!((o.tracker.cross_sensor_std_m - cfg.tracker.cross_sensor_std_m).abs() < 1e-12);
        for (bad, expect) in [
            ("tracker.keep_alive_secs", "key=value"),
            ("tracker.keep_alive=1", "keep_alive"),
            ("tracker.keep_alive_secs=-1", "keep_alive_secs"),
            ("tracker.keep_alive_secs=soon", "keep_alive_secs"),
            ("radar[3].id=2", "no [3]"),
            ("radar[x].id=2", "bad array index"),
            ("site.name=1", "not a table"),
            ("footpoint.min_iou=2", "min_iou"),
            ("footpoint.heading=1", "heading"),
        ] {
            let e = format!("{:#}", cfg.with_overrides(&[bad.to_owned()]).unwrap_err());
            assert!(e.contains(bad) && e.contains(expect), "{bad}: {e}");
        }
    }
}
