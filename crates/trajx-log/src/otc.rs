//! OpenTrafficCam's file formats: OTVision's detections (`.otdet`) and tracks (`.ottrk`), the
//! files OTAnalytics reads.
//!
//! Both are JSON, bz2-compressed as OTVision writes them (`.otdet`, `.ottrk`), or plain (any
//! other extension, e.g. `.json`); [`read_json`] takes either (bz2 is recognised by its magic
//! bytes, not the name).
//!
//! # Layout
//!
//! ```text
//! .otdet  {"metadata": {"otdet_version", "video": {...}, "detection": {"model": {"classes": ...}}},
//!          "data": {"1": {"detections": [{"class", "confidence", "x", "y", "w", "h"}], "occurrence": s}, ...}}
//! .ottrk  {"metadata": {<the .otdet's>, "ottrk_version", "tracking": {"tracker": {...}, ...}},
//!          "data": {"detections": [{<detection>, "frame", "occurrence", "input_file_path",
//!                                   "interpolated-detection", "first", "finished", "track-id"}]}}
//! ```
//!
//! Frames are numbered from 1; `occurrence` is epoch seconds (UTC). The box: up to otdet 1.0,
//! `x, y` is the box centre; from otdet 1.1 on it is the top-left corner (OTVision's detector
//! writes `x - w / 2`, OTAnalytics converts files up to 1.0 only), see [`BoxOrigin`]. The numbers
//! of a detection are kept exactly as read ([`OtcDetection`]), so a file read and written again
//! carries the same values bit for bit.
//!
//! What this module writes follows OTVision's current writers: `.otdet` version
//! [`OTDET_VERSION`] (the metadata fields of its `OtdetBuilder`), `.ottrk` version
//! [`OTTRK_VERSION`] (the input's metadata plus `ottrk_version` and `tracking` with
//! `tracking_run_id` and `frame_group`, detections sorted by frame and track id).

use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use serde_json::{Map, Value, json};
use trajx_core::{BBox, Timestamp};

mod pairs;
pub use pairs::{PointLists, read_point_pairs};

/// The `.otdet` version this module writes (OTVision's `otdet_version()`).
pub const OTDET_VERSION: &str = "1.4";
/// The `.ottrk` version this module writes (OTVision's `ottrack_version()`).
pub const OTTRK_VERSION: &str = "1.1";
/// `otvision_version` written into the metadata: the files are trajx-rs's, in OTVision's format.
pub const WRITER_VERSION: &str = concat!("trajx-rs ", env!("CARGO_PKG_VERSION"));

/// Errors of reading and writing OpenTrafficCam files.
#[derive(Debug, thiserror::Error)]
pub enum OtcError {
    /// The file could not be read or written.
    #[error("I/O on {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not JSON (after bz2 decompression where it was compressed).
    #[error("{path} is not JSON{compressed}: {source}", compressed = if *.bz2 { " (bz2-decompressed)" } else { "" })]
    Json {
        /// The file.
        path: PathBuf,
        /// Whether it was bz2.
        bz2: bool,
        /// The parser's error (with line and column).
        #[source]
        source: serde_json::Error,
    },
    /// A required field is missing or has the wrong type.
    #[error("{path}: {field}: {detail}")]
    Field {
        /// The file.
        path: PathBuf,
        /// JSON path of the field, e.g. `data.12.detections[3].w`.
        field: String,
        /// What is wrong.
        detail: String,
    },
    /// A line of a text file (a CSV of point pairs) is not what it should be.
    #[error("{path}:{line}: {detail}")]
    Line {
        /// The file.
        path: PathBuf,
        /// Line number, from 1.
        line: usize,
        /// What is wrong, with the line's text.
        detail: String,
    },
}

/// Where `x, y` of a detection lie on its box.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoxOrigin {
    /// The box centre (otdet up to 1.0).
    Centre,
    /// The top-left corner (otdet 1.1 and later).
    TopLeft,
}

impl BoxOrigin {
    /// The convention of an `otdet_version` string (`"1.0"` and older: centre; unparsable: the
    /// current convention, top-left).
    #[must_use]
    pub fn of_version(version: &str) -> Self {
        let mut it = version.trim().split('.');
        let major = it.next().and_then(|s| s.parse::<u32>().ok());
        let minor = it.next().and_then(|s| s.parse::<u32>().ok()).unwrap_or(0);
        match major {
            Some(m) if m < 1 || (m == 1 && minor == 0) => Self::Centre,
            _ => Self::TopLeft,
        }
    }
}

/// One detection as the file holds it: the class under the file's own name, and the numbers
/// exactly as written.
#[derive(Debug, Clone, PartialEq)]
pub struct OtcDetection {
    /// Class name, as the model calls it (`car`, `person`, `bicyclist`, ...).
    pub class: String,
    /// Detector confidence.
    pub confidence: f64,
    /// `x` of the file (centre or left edge, see [`BoxOrigin`]), pixels.
    pub x_px: f64,
    /// `y` of the file (centre or top edge), pixels.
    pub y_px: f64,
    /// Box width, pixels.
    pub w_px: f64,
    /// Box height, pixels.
    pub h_px: f64,
}

impl OtcDetection {
    /// A detection of `bbox` written with the given origin.
    #[must_use]
    pub fn from_bbox(class: &str, confidence: f64, bbox: &BBox, origin: BoxOrigin) -> Self {
        let (w, h) = (bbox.width_px(), bbox.height_px());
        let (x, y) = match origin {
            BoxOrigin::TopLeft => (bbox.x_min_px, bbox.y_min_px),
            BoxOrigin::Centre => {
                let [cx, cy] = bbox.centre_px();
                (cx, cy)
            }
        };
        Self {
            class: class.to_string(),
            confidence,
            x_px: x,
            y_px: y,
            w_px: w,
            h_px: h,
        }
    }

    /// The box in pixels, reading `x, y` with the given origin.
    ///
    /// # Errors
    /// [`trajx_core::CoreError`] for a non-finite or empty box.
    pub fn bbox(&self, origin: BoxOrigin) -> Result<BBox, trajx_core::CoreError> {
        match origin {
            BoxOrigin::Centre => BBox::from_centre_size(self.x_px, self.y_px, self.w_px, self.h_px),
            BoxOrigin::TopLeft => BBox::new(
                self.x_px,
                self.y_px,
                self.x_px + self.w_px,
                self.y_px + self.h_px,
            ),
        }
    }

    fn to_json(&self) -> Map<String, Value> {
        let mut m = Map::new();
        m.insert("class".into(), json!(self.class));
        m.insert("confidence".into(), json!(self.confidence));
        m.insert("x".into(), json!(self.x_px));
        m.insert("y".into(), json!(self.y_px));
        m.insert("w".into(), json!(self.w_px));
        m.insert("h".into(), json!(self.h_px));
        m
    }
}

/// One frame of detections.
#[derive(Debug, Clone, PartialEq)]
pub struct OtcFrame {
    /// Frame number, from 1.
    pub frame: u64,
    /// Capture time, epoch seconds, as the file gives it (or derived from the recorded start
    /// and the frame rate where the file has none).
    pub occurrence_secs: f64,
    /// The detections, in file order.
    pub detections: Vec<OtcDetection>,
}

impl OtcFrame {
    /// The capture time.
    #[must_use]
    pub fn t(&self) -> Timestamp {
        Timestamp::from_secs_f64(self.occurrence_secs)
    }
}

/// The video a detection file describes.
#[derive(Debug, Clone, PartialEq)]
pub struct VideoInfo {
    /// File name without its extension (OTVision's `filename`).
    pub filename: String,
    /// Extension with its dot, e.g. `.mp4` (`filetype`).
    pub filetype: String,
    /// Frame width, pixels.
    pub width_px: u32,
    /// Frame height, pixels.
    pub height_px: u32,
    /// Frame rate, Hz (`recorded_fps`).
    pub recorded_fps: f64,
    /// Number of frames.
    pub number_of_frames: u64,
    /// Start of the recording (`recorded_start_date`, epoch seconds in the file).
    pub recorded_start: Timestamp,
}

impl VideoInfo {
    /// Duration, seconds (`number_of_frames / recorded_fps`).
    #[must_use]
    pub fn duration_secs(&self) -> f64 {
        #[expect(
            clippy::cast_precision_loss,
            reason = "frame counts are far below 2^52"
        )]
        let n = self.number_of_frames as f64;
        if self.recorded_fps > 0.0 {
            n / self.recorded_fps
        } else {
            0.0
        }
    }
}

/// The detector a detection file was made with.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelInfo {
    /// Model family, e.g. `YOLOv8`, `FastestDet`.
    pub name: String,
    /// Weights file or model name.
    pub weights: String,
    /// NMS IoU threshold.
    pub iou_threshold: f64,
    /// Network input size, pixels (the longer side).
    pub image_size_px: u32,
    /// Confidence threshold (OTVision calls it `max_confidence`).
    pub confidence_threshold: f64,
    /// Class names in class-index order (every class of the model).
    pub classes: Vec<String>,
}

/// A tracker and its parameters, written as `metadata.tracking.tracker`.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackerInfo {
    /// `IOU` for OTVision's IoU tracker, else our tracker's name.
    pub name: String,
    /// Parameters (`sigma_l`, `sigma_h`, `sigma_iou`, `t_min`, `t_miss_max`, ...).
    pub parameters: Map<String, Value>,
}

/// The metadata object of a detection or track file, as read (unknown fields are kept and
/// written back).
#[derive(Debug, Clone, PartialEq)]
pub struct OtcMetadata {
    raw: Map<String, Value>,
}

/// A number from a JSON value that may be a string (OTVision writes some as strings).
fn number(v: &Value) -> Option<f64> {
    match v {
        Value::Number(n) => n.as_f64(),
        Value::String(s) => s.trim().parse().ok(),
        _ => None,
    }
}

impl OtcMetadata {
    /// Metadata of a new `.otdet` in OTVision's layout ([`OTDET_VERSION`]).
    #[must_use]
    pub fn new_otdet(video: &VideoInfo, model: &ModelInfo) -> Self {
        let duration = video.duration_secs();
        #[expect(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "a video's duration in whole seconds (OTVision: int(total_seconds()))"
        )]
        let whole_secs = duration.max(0.0) as u64;
        let classes: Map<String, Value> = model
            .classes
            .iter()
            .enumerate()
            .map(|(i, c)| (i.to_string(), json!(c)))
            .collect();
        let v = json!({
            "otdet_version": OTDET_VERSION,
            "video": {
                "filename": video.filename,
                "filetype": video.filetype,
                "width": video.width_px,
                "height": video.height_px,
                "recorded_fps": video.recorded_fps,
                "actual_fps": video.recorded_fps,
                "number_of_frames": video.number_of_frames,
                "expected_duration": whole_secs,
                "recorded_start_date": video.recorded_start.as_secs_f64(),
                "length": format!("{}:{:02}:{:02}", whole_secs / 3600, whole_secs / 60 % 60, whole_secs % 60),
            },
            "detection": {
                "otvision_version": WRITER_VERSION,
                "model": {
                    "name": model.name,
                    "weights": model.weights,
                    "iou_threshold": model.iou_threshold,
                    "image_size": model.image_size_px,
                    "max_confidence": model.confidence_threshold,
                    "half_precision": false,
                    "classes": classes,
                },
                "chunksize": 1,
                "normalized_bbox": false,
                "detect_start": Value::Null,
                "detect_end": Value::Null,
            },
        });
        let Value::Object(raw) = v else {
            unreachable!("json! of an object literal is an object")
        };
        Self { raw }
    }

    /// The whole metadata object.
    #[must_use]
    pub fn as_json(&self) -> &Map<String, Value> {
        &self.raw
    }

    /// `otdet_version` (empty when missing).
    #[must_use]
    pub fn otdet_version(&self) -> &str {
        self.raw
            .get("otdet_version")
            .and_then(Value::as_str)
            .unwrap_or("")
    }

    /// Where `x, y` lie on the box in this file.
    #[must_use]
    pub fn box_origin(&self) -> BoxOrigin {
        BoxOrigin::of_version(self.otdet_version())
    }

    /// Whether the boxes are normalised to `[0, 1]` (`detection.normalized_bbox`).
    #[must_use]
    pub fn normalized_bbox(&self) -> bool {
        self.raw
            .get("detection")
            .and_then(|d| d.get("normalized_bbox"))
            .and_then(Value::as_bool)
            .unwrap_or(false)
    }

    /// The video, when the file describes it completely enough: `filename`, `recorded_fps`;
    /// the rest default (size 0, frames 0, start at the epoch) when missing.
    #[must_use]
    pub fn video(&self) -> Option<VideoInfo> {
        let v = self.raw.get("video")?;
        let u = |k: &str| {
            v.get(k).and_then(number).map(|x| {
                #[expect(
                    clippy::cast_possible_truncation,
                    clippy::cast_sign_loss,
                    reason = "sizes and counts written as floats by older OTVision"
                )]
                let n = x.max(0.0).round() as u64;
                n
            })
        };
        let start = v.get("recorded_start_date").and_then(|s| match s {
            Value::String(text) => parse_date_time(text)
                .or_else(|| text.trim().parse().ok().map(Timestamp::from_secs_f64)),
            other => number(other).map(Timestamp::from_secs_f64),
        });
        Some(VideoInfo {
            filename: v.get("filename")?.as_str()?.to_string(),
            filetype: v
                .get("filetype")
                .and_then(Value::as_str)
                .unwrap_or("")
                .to_string(),
            width_px: u32::try_from(u("width").unwrap_or(0)).unwrap_or(0),
            height_px: u32::try_from(u("height").unwrap_or(0)).unwrap_or(0),
            recorded_fps: v.get("recorded_fps").and_then(number)?,
            number_of_frames: u("number_of_frames").unwrap_or(0),
            recorded_start: start.unwrap_or(Timestamp::EPOCH),
        })
    }

    /// Class names of the model, by class index (`detection.model.classes`); empty when missing.
    #[must_use]
    pub fn class_names(&self) -> BTreeMap<u64, String> {
        self.raw
            .get("detection")
            .and_then(|d| d.get("model"))
            .and_then(|m| m.get("classes"))
            .and_then(Value::as_object)
            .map(|c| {
                c.iter()
                    .filter_map(|(k, v)| Some((k.parse().ok()?, v.as_str()?.to_string())))
                    .collect()
            })
            .unwrap_or_default()
    }

    /// `tracking.tracker` of a track file.
    #[must_use]
    pub fn tracker(&self) -> Option<&Map<String, Value>> {
        self.raw.get("tracking")?.get("tracker")?.as_object()
    }

    /// The detection part only: without `ottrk_version` and `tracking` (what a detection file
    /// made from a track file carries).
    #[must_use]
    pub fn without_tracking(&self) -> Self {
        let mut raw = self.raw.clone();
        raw.remove("ottrk_version");
        raw.remove("tracking");
        Self { raw }
    }

    /// This metadata with OTVision's tracking entries added: `ottrk_version`, `tracking` with
    /// `otvision_version`, `first_tracked_video_start` (the recorded start),
    /// `last_tracked_video_end` (start plus the video's duration), `tracker`, `tracking_run_id`
    /// and `frame_group`.
    #[must_use]
    pub fn with_tracking(&self, tracker: &TrackerInfo, tracking_run_id: &str) -> Self {
        let mut raw = self.raw.clone();
        let (start, end) = match self.video() {
            Some(v) => (
                v.recorded_start.as_secs_f64(),
                v.recorded_start.as_secs_f64() + v.duration_secs(),
            ),
            None => (0.0, 0.0),
        };
        let mut t = Map::new();
        t.insert("name".into(), json!(tracker.name));
        t.extend(tracker.parameters.clone());
        raw.insert("ottrk_version".into(), json!(OTTRK_VERSION));
        raw.insert(
            "tracking".into(),
            json!({
                "otvision_version": WRITER_VERSION,
                "first_tracked_video_start": start,
                "last_tracked_video_end": end,
                "tracker": t,
                "tracking_run_id": tracking_run_id,
                "frame_group": 0,
            }),
        );
        Self { raw }
    }
}

/// A detection file: metadata and frames in frame order.
#[derive(Debug, Clone, PartialEq)]
pub struct Otdet {
    /// Its metadata.
    pub metadata: OtcMetadata,
    /// Frames, ascending by number; frames the file lists without detections are kept.
    pub frames: Vec<OtcFrame>,
}

/// One detection of a track file.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackedDetection {
    /// Track id.
    pub track_id: u64,
    /// Frame number, from 1.
    pub frame: u64,
    /// Epoch seconds.
    pub occurrence_secs: f64,
    /// The detection.
    pub detection: OtcDetection,
    /// `first`.
    pub first: bool,
    /// `finished`.
    pub finished: bool,
}

/// A track file.
#[derive(Debug, Clone, PartialEq)]
pub struct Ottrk {
    /// Its metadata (including `tracking`).
    pub metadata: OtcMetadata,
    /// Detections in file order.
    pub detections: Vec<TrackedDetection>,
    /// `input_file_path` of the first detection (empty when there is none).
    pub input_file_path: String,
}

/// A track to write: id and its detections with frame numbers and times, in frame order.
#[derive(Debug, Clone, PartialEq)]
pub struct OutTrack {
    /// Track id.
    pub id: u64,
    /// `(frame, occurrence in epoch seconds, detection)`, ascending by frame.
    pub detections: Vec<(u64, f64, OtcDetection)>,
    /// Whether the track ended (OTVision marks the last detection of every written track
    /// `finished`).
    pub finished: bool,
}

const BZ2_MAGIC: &[u8] = b"BZh";

/// Reads a JSON file, bz2-compressed or plain.
///
/// # Errors
/// [`OtcError::Io`], [`OtcError::Json`].
pub fn read_json(path: &Path) -> Result<Value, OtcError> {
    let io = |source| OtcError::Io {
        path: path.to_path_buf(),
        source,
    };
    let bytes = std::fs::read(path).map_err(io)?;
    let bz2 = bytes.starts_with(BZ2_MAGIC);
    let text = if bz2 {
        let mut out = Vec::with_capacity(bytes.len() * 8);
        bzip2::read::MultiBzDecoder::new(bytes.as_slice())
            .read_to_end(&mut out)
            .map_err(io)?;
        out
    } else {
        bytes
    };
    serde_json::from_slice(&text).map_err(|source| OtcError::Json {
        path: path.to_path_buf(),
        bz2,
        source,
    })
}

/// Whether a path is written bz2-compressed: `.otdet` and `.ottrk` are (as OTVision writes them),
/// anything else (e.g. `.json`) is plain JSON.
#[must_use]
pub fn is_compressed_name(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("otdet") || e.eq_ignore_ascii_case("ottrk"))
}

/// Writes JSON, bz2-compressed when [`is_compressed_name`].
///
/// # Errors
/// [`OtcError::Io`].
pub fn write_json(path: &Path, value: &Value) -> Result<(), OtcError> {
    let io = |source| OtcError::Io {
        path: path.to_path_buf(),
        source,
    };
    let text = serde_json::to_vec(value).map_err(|e| io(std::io::Error::other(e)))?;
    let file = std::fs::File::create(path).map_err(io)?;
    let mut w = std::io::BufWriter::new(file);
    if is_compressed_name(path) {
        let mut enc = bzip2::write::BzEncoder::new(w, bzip2::Compression::default());
        enc.write_all(&text).map_err(io)?;
        w = enc.finish().map_err(io)?;
    } else {
        w.write_all(&text).map_err(io)?;
    }
    w.flush().map_err(io)
}

fn field_err(path: &Path, field: String, detail: impl Into<String>) -> OtcError {
    OtcError::Field {
        path: path.to_path_buf(),
        field,
        detail: detail.into(),
    }
}

fn parse_detection(
    path: &Path,
    at: &str,
    d: &Value,
    scale: [f64; 2],
) -> Result<OtcDetection, OtcError> {
    let num = |k: &str| {
        d.get(k)
            .and_then(number)
            .ok_or_else(|| field_err(path, format!("{at}.{k}"), "missing or not a number"))
    };
    let class = match d.get("class") {
        Some(Value::String(s)) => s.clone(),
        Some(Value::Number(n)) => n.to_string(),
        _ => return Err(field_err(path, format!("{at}.class"), "missing")),
    };
    Ok(OtcDetection {
        class,
        confidence: num("confidence")?,
        x_px: num("x")? * scale[0],
        y_px: num("y")? * scale[1],
        w_px: num("w")? * scale[0],
        h_px: num("h")? * scale[1],
    })
}

fn metadata_of(path: &Path, doc: &Value) -> Result<OtcMetadata, OtcError> {
    let raw = doc
        .get("metadata")
        .and_then(Value::as_object)
        .cloned()
        .ok_or_else(|| field_err(path, "metadata".into(), "missing or not an object"))?;
    Ok(OtcMetadata { raw })
}

/// A recording's start as given on a command line: [`parse_date_time`]'s forms, or epoch
/// seconds (finite).
///
/// # Errors
/// A message naming the text when it is neither.
pub fn parse_start(text: &str) -> Result<Timestamp, String> {
    parse_date_time(text)
        .or_else(|| {
            let secs = text.trim().parse::<f64>().ok()?;
            secs.is_finite().then(|| Timestamp::from_secs_f64(secs))
        })
        .ok_or_else(|| {
            format!("`{text}` is neither `YYYY-MM-DD HH:MM:SS[.fff]` (UTC) nor epoch seconds")
        })
}

/// A time written as OTVision's `DATE_FORMAT` (`%Y-%m-%d %H:%M:%S.%f`, UTC) or as its file-name
/// form (`%Y-%m-%d_%H-%M-%S`).
#[must_use]
pub fn parse_date_time(text: &str) -> Option<Timestamp> {
    let t = text.trim();
    let b = t.as_bytes();
    if b.len() < 19 {
        return None;
    }
    let digits = |r: std::ops::Range<usize>| -> Option<i64> {
        let s = t.get(r)?;
        s.bytes()
            .all(|c| c.is_ascii_digit())
            .then(|| s.parse().ok())
            .flatten()
    };
    let sep_ok = b[4] == b'-' && b[7] == b'-' && matches!(b[10], b' ' | b'_' | b'T');
    let time_sep = b[13];
    if !sep_ok || !matches!(time_sep, b':' | b'-') || b[16] != time_sep {
        return None;
    }
    let (y, mo, d) = (digits(0..4)?, digits(5..7)?, digits(8..10)?);
    let (h, mi, s) = (digits(11..13)?, digits(14..16)?, digits(17..19)?);
    if !(1..=12).contains(&mo) || !(1..=31).contains(&d) || h > 23 || mi > 59 || s > 60 {
        return None;
    }
    let mut nanos = 0i64;
    if b.len() > 19 {
        if b[19] != b'.' {
            return None;
        }
        let frac = t.get(20..)?;
        if frac.is_empty() || frac.len() > 9 || !frac.bytes().all(|c| c.is_ascii_digit()) {
            return None;
        }
        let exp = u32::try_from(9 - frac.len()).ok()?;
        nanos = frac.parse::<i64>().ok()? * 10i64.pow(exp);
    }
    let days = trajx_core::civil::days_from_civil(y, mo, d);
    let secs = days * 86_400 + h * 3600 + mi * 60 + s;
    Some(Timestamp::from_nanos(secs * 1_000_000_000 + nanos))
}

/// The recorded start and frame rate in OTVision's file-name convention
/// (`<hostname>_FR<fps>_<YYYY-MM-DD_HH-MM-SS>`, e.g. `Testvideo_FR20_2020-01-01_00-00-00.mp4`):
/// `(start, fps)`; `fps` is `None` when the `_FR` part is missing or empty.
#[must_use]
pub fn start_from_file_name(name: &str) -> Option<(Timestamp, Option<f64>)> {
    let stem = Path::new(name).file_stem()?.to_str()?;
    // the date is the last 19 characters after an underscore
    let n = stem.len();
    if n < 20 || stem.as_bytes()[n - 20] != b'_' {
        return None;
    }
    let start = parse_date_time(stem.get(n - 19..)?)?;
    let head = stem.get(..n - 20)?;
    let fps = head
        .rfind("_FR")
        .and_then(|i| head.get(i + 3..)?.parse::<f64>().ok());
    Some((start, fps))
}

impl Otdet {
    /// Reads a detection file (bz2 or plain). A track file is read as its detections (track ids
    /// dropped, grouped by frame in file order).
    ///
    /// # Errors
    /// [`OtcError`] naming the file and the field.
    pub fn read(path: &Path) -> Result<Self, OtcError> {
        let doc = read_json(path)?;
        Self::from_json(path, &doc)
    }

    /// [`Otdet::read`] of an already parsed document; `path` names it in errors.
    ///
    /// # Errors
    /// As [`Otdet::read`].
    pub fn from_json(path: &Path, doc: &Value) -> Result<Self, OtcError> {
        let metadata = metadata_of(path, doc)?;
        let video = metadata.video();
        let scale = match (&video, metadata.normalized_bbox()) {
            (Some(v), true) => [f64::from(v.width_px), f64::from(v.height_px)],
            _ => [1.0, 1.0],
        };
        let occurrence_of = |frame: u64| -> f64 {
            #[expect(
                clippy::cast_precision_loss,
                reason = "frame numbers are far below 2^52"
            )]
            let k = frame.saturating_sub(1) as f64;
            match &video {
                Some(v) if v.recorded_fps > 0.0 => {
                    v.recorded_start.as_secs_f64() + k / v.recorded_fps
                }
                Some(v) => v.recorded_start.as_secs_f64(),
                None => 0.0,
            }
        };
        let data = doc
            .get("data")
            .ok_or_else(|| field_err(path, "data".into(), "missing"))?;
        let mut frames: BTreeMap<u64, OtcFrame> = BTreeMap::new();
        if let Some(list) = data.get("detections").and_then(Value::as_array) {
            // a track file
            let metadata = metadata.without_tracking();
            for (i, d) in list.iter().enumerate() {
                let at = format!("data.detections[{i}]");
                let frame = d
                    .get("frame")
                    .and_then(number)
                    .ok_or_else(|| field_err(path, format!("{at}.frame"), "missing"))?;
                #[expect(
                    clippy::cast_possible_truncation,
                    clippy::cast_sign_loss,
                    reason = "frame numbers"
                )]
                let frame = frame.max(0.0) as u64;
                let occ =
                    occurrence_secs(d.get("occurrence")).unwrap_or_else(|| occurrence_of(frame));
                let det = parse_detection(path, &at, d, scale)?;
                frames
                    .entry(frame)
                    .or_insert_with(|| OtcFrame {
                        frame,
                        occurrence_secs: occ,
                        detections: Vec::new(),
                    })
                    .detections
                    .push(det);
            }
            return Ok(Self {
                metadata,
                frames: frames.into_values().collect(),
            });
        }
        let obj = data
            .as_object()
            .ok_or_else(|| field_err(path, "data".into(), "not an object of frames"))?;
        for (k, f) in obj {
            let frame: u64 = k
                .trim()
                .parse()
                .map_err(|_| field_err(path, format!("data.{k}"), "frame key is not a number"))?;
            let dets = f
                .get("detections")
                .or_else(|| f.get("classified"))
                .and_then(Value::as_array);
            let mut list = Vec::new();
            for (i, d) in dets.into_iter().flatten().enumerate() {
                list.push(parse_detection(
                    path,
                    &format!("data.{k}.detections[{i}]"),
                    d,
                    scale,
                )?);
            }
            let occ = occurrence_secs(f.get("occurrence")).unwrap_or_else(|| occurrence_of(frame));
            frames.insert(
                frame,
                OtcFrame {
                    frame,
                    occurrence_secs: occ,
                    detections: list,
                },
            );
        }
        Ok(Self {
            metadata,
            frames: frames.into_values().collect(),
        })
    }

    /// Writes the file as OTVision does: `data` keyed by frame number, each frame with its
    /// `detections` and `occurrence`; bz2 for `.otdet`.
    ///
    /// # Errors
    /// [`OtcError::Io`].
    pub fn write(&self, path: &Path) -> Result<(), OtcError> {
        let mut data = Map::new();
        for f in &self.frames {
            data.insert(
                f.frame.to_string(),
                json!({
                    "detections": f.detections.iter().map(|d| Value::Object(d.to_json())).collect::<Vec<_>>(),
                    "occurrence": f.occurrence_secs,
                }),
            );
        }
        let doc = json!({ "metadata": self.metadata.raw, "data": data });
        write_json(path, &doc)
    }
}

fn occurrence_secs(v: Option<&Value>) -> Option<f64> {
    match v? {
        Value::String(s) => parse_date_time(s)
            .map(Timestamp::as_secs_f64)
            .or_else(|| s.trim().parse().ok()),
        other => number(other),
    }
}

impl Ottrk {
    /// Reads a track file (bz2 or plain).
    ///
    /// # Errors
    /// [`OtcError`] naming the file and the field.
    pub fn read(path: &Path) -> Result<Self, OtcError> {
        let doc = read_json(path)?;
        let metadata = metadata_of(path, &doc)?;
        let list = doc
            .get("data")
            .and_then(|d| d.get("detections"))
            .and_then(Value::as_array)
            .ok_or_else(|| field_err(path, "data.detections".into(), "missing or not a list"))?;
        let mut detections = Vec::with_capacity(list.len());
        let mut input_file_path = String::new();
        for (i, d) in list.iter().enumerate() {
            let at = format!("data.detections[{i}]");
            let int = |k: &str| {
                d.get(k)
                    .and_then(number)
                    .map(|x| {
                        #[expect(
                            clippy::cast_possible_truncation,
                            clippy::cast_sign_loss,
                            reason = "ids and frame numbers"
                        )]
                        let n = x.max(0.0) as u64;
                        n
                    })
                    .ok_or_else(|| field_err(path, format!("{at}.{k}"), "missing or not a number"))
            };
            if i == 0 {
                input_file_path = d
                    .get("input_file_path")
                    .and_then(Value::as_str)
                    .unwrap_or("")
                    .to_string();
            }
            detections.push(TrackedDetection {
                track_id: int("track-id")?,
                frame: int("frame")?,
                occurrence_secs: occurrence_secs(d.get("occurrence"))
                    .ok_or_else(|| field_err(path, format!("{at}.occurrence"), "missing"))?,
                detection: parse_detection(path, &at, d, [1.0, 1.0])?,
                first: d.get("first").and_then(Value::as_bool).unwrap_or(false),
                finished: d.get("finished").and_then(Value::as_bool).unwrap_or(false),
            });
        }
        Ok(Self {
            metadata,
            detections,
            input_file_path,
        })
    }

    /// The detections grouped by track id, each in frame order.
    #[must_use]
    pub fn tracks(&self) -> BTreeMap<u64, Vec<&TrackedDetection>> {
        let mut m: BTreeMap<u64, Vec<&TrackedDetection>> = BTreeMap::new();
        for d in &self.detections {
            m.entry(d.track_id).or_default().push(d);
        }
        for v in m.values_mut() {
            v.sort_by_key(|d| d.frame);
        }
        m
    }
}

/// Writes a track file as OTVision does: `metadata` (already carrying `tracking`, see
/// [`OtcMetadata::with_tracking`]) and every detection of every track with `frame`,
/// `occurrence`, `input_file_path`, `interpolated-detection` (always false: gaps are not
/// filled), `first` (the track's first detection), `finished` (its last, when the track ended)
/// and `track-id`, sorted by frame, then track id. bz2 for `.ottrk`.
///
/// # Errors
/// [`OtcError::Io`].
pub fn write_ottrk(
    path: &Path,
    metadata: &OtcMetadata,
    input_file_path: &str,
    tracks: &[OutTrack],
) -> Result<(), OtcError> {
    let mut rows: Vec<(u64, u64, Value)> = Vec::new();
    for t in tracks {
        let n = t.detections.len();
        for (k, (frame, occ, d)) in t.detections.iter().enumerate() {
            let mut m = d.to_json();
            m.insert("frame".into(), json!(frame));
            m.insert("occurrence".into(), json!(occ));
            m.insert("input_file_path".into(), json!(input_file_path));
            m.insert("interpolated-detection".into(), json!(false));
            m.insert("first".into(), json!(k == 0));
            m.insert("finished".into(), json!(t.finished && k + 1 == n));
            m.insert("track-id".into(), json!(t.id));
            rows.push((*frame, t.id, Value::Object(m)));
        }
    }
    rows.sort_by_key(|r| (r.0, r.1));
    let doc = json!({
        "metadata": metadata.raw,
        "data": { "detections": rows.into_iter().map(|r| r.2).collect::<Vec<_>>() },
    });
    write_json(path, &doc)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_in_both_otvision_forms() {
        let t = parse_date_time("2020-01-01 00:00:00.000000").expect("date format");
        assert_eq!(t.as_nanos(), 1_577_836_800_000_000_000);
        let t = parse_date_time("2020-01-01_00-00-02").expect("file-name form");
        assert_eq!(t.as_nanos(), 1_577_836_802_000_000_000);
        assert_eq!(
            parse_date_time("2000-02-29 12:34:56.5").map(Timestamp::as_nanos),
            Some(951_827_696_500_000_000)
        );
        for bad in [
            "2020-13-01 00:00:00",
            "2020-01-01 00:00",
            "2020/01/01 00:00:00",
            "2020-01-01 00:00:00x",
        ] {
            assert_eq!(parse_date_time(bad), None, "{bad}");
        }
    }

    #[test]
    fn file_name_convention() {
        let (t, fps) = start_from_file_name("Testvideo_Cars-Cyclist_FR20_2020-01-01_00-00-00.mp4")
            .expect("OTVision name");
        assert_eq!(t.as_nanos(), 1_577_836_800_000_000_000);
        assert_eq!(fps, Some(20.0));
        let (_, fps) = start_from_file_name("cam_2021-06-30_23-59-59.mp4").expect("no _FR");
        assert_eq!(fps, None);
        assert_eq!(start_from_file_name("clip.mp4"), None);
        assert_eq!(start_from_file_name("x_FR20_2020-01-01_00-00.mp4"), None);
    }

    #[test]
    fn box_origin_by_version() {
        assert_eq!(BoxOrigin::of_version("1.0"), BoxOrigin::Centre);
        assert_eq!(BoxOrigin::of_version("0.9"), BoxOrigin::Centre);
        assert_eq!(BoxOrigin::of_version("1.1"), BoxOrigin::TopLeft);
        assert_eq!(BoxOrigin::of_version("1.4"), BoxOrigin::TopLeft);
        assert_eq!(BoxOrigin::of_version("2.0"), BoxOrigin::TopLeft);
        let d = OtcDetection {
            class: "car".into(),
            confidence: 0.9,
            x_px: 10.0,
            y_px: 20.0,
            w_px: 4.0,
            h_px: 2.0,
        };
        let c = d.bbox(BoxOrigin::Centre).expect("box");
        assert_eq!(
            (c.x_min_px, c.y_min_px, c.x_max_px, c.y_max_px),
            (8.0, 19.0, 12.0, 21.0)
        );
        let t = d.bbox(BoxOrigin::TopLeft).expect("box");
        assert_eq!(
            (t.x_min_px, t.y_min_px, t.x_max_px, t.y_max_px),
            (10.0, 20.0, 14.0, 22.0)
        );
        assert_eq!(
            OtcDetection::from_bbox("car", 0.9, &t, BoxOrigin::TopLeft),
            d
        );
    }
}
