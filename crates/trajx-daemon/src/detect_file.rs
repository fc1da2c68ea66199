//! The camera path alone, offline (`trajx-rs detect`, `track --video`): a frame source and the
//! ONNX detector on a video file or an image folder, into OpenTrafficCam's `.otdet` (as OTVision
//! writes it: every class of the model under its own name, frames stamped from the recording's
//! start) and the same detection frames as MCAP. No image leaves the process.

use std::path::{Path, PathBuf};

use trajx_core::{CameraDetection, DetectionFrame, ObjectClass, SensorId, Timestamp};
use trajx_detect::source::{FolderTiming, FrameSource, ImageFolderSource};
use trajx_detect::video::VideoFileSource;
use trajx_detect::{DetectError, Detector, DetectorConfig, OutputFormat, SourceError};
use trajx_log::otc::{BoxOrigin, ModelInfo, OtcDetection, OtcFrame, OtcMetadata, Otdet, VideoInfo};
use trajx_log::{LogConfig, LogError, LogRecord, LogWriter, WriteSummary};

/// Frame rate of an image folder whose name gives none, Hz.
pub const DEFAULT_FOLDER_FPS: f64 = 25.0;

/// Bad frames a run skips before it gives up.
pub const MAX_BAD_FRAMES: u64 = 100;

/// Errors of the offline camera path.
#[derive(Debug, thiserror::Error)]
pub enum DetectFileError {
    /// The detector could not start, or failed on a frame.
    #[error("detector: {source}")]
    Detect {
        /// The detector's error.
        #[from]
        source: DetectError,
    },
    /// The video or image folder could not be opened.
    #[error("{path}: {source}")]
    Source {
        /// The input.
        path: PathBuf,
        /// The source's error.
        #[source]
        source: SourceError,
    },
    /// A video without a frame rate and none given.
    #[error("{path}: no frame rate in the container: give --fps")]
    NoFrameRate {
        /// The video.
        path: PathBuf,
    },
    /// More than [`MAX_BAD_FRAMES`] frames could not be decoded.
    #[error("too many bad frames in {path}: {source}")]
    BadFrames {
        /// The input.
        path: PathBuf,
        /// The last frame's error.
        #[source]
        source: SourceError,
    },
    /// A detection's box is not a box.
    #[error("frame {frame}: {source}")]
    Box {
        /// Frame number.
        frame: u64,
        /// Why.
        #[source]
        source: trajx_core::CoreError,
    },
    /// The MCAP writer failed.
    #[error("MCAP writer: {source}")]
    Log {
        /// The writer's error.
        #[from]
        source: LogError,
    },
    /// The MCAP writer stopped taking records.
    #[error("MCAP writer: {source}")]
    Send {
        /// Why the record was refused.
        #[from]
        source: trajx_log::SendFailure,
    },
}

/// What to detect on.
#[derive(Debug, Clone)]
pub struct DetectOptions<'a> {
    /// ONNX model.
    pub model: &'a Path,
    /// Class names, one per line; `None`: the model's own (`names` metadata).
    pub names: Option<&'a Path>,
    /// Output decoder.
    pub format: OutputFormat,
    /// Classes to keep (names of the model, case-insensitive); `None` keeps every class.
    pub classes: Option<Vec<String>>,
    /// Video file or image folder.
    pub input: &'a Path,
    /// Frame rate, Hz: overrides the container's (videos) and is the rate of an image folder
    /// (default there: the file name's `_FR<fps>`, else [`DEFAULT_FOLDER_FPS`]).
    pub fps: Option<f64>,
    /// Recorded start of the first frame: overrides the file name's
    /// `_YYYY-MM-DD_HH-MM-SS` and the container's creation time.
    pub start: Option<Timestamp>,
    /// Score threshold; `None`: the layout's preset.
    pub score_threshold: Option<f64>,
}

/// The preset of a model layout (input handling, thresholds), with the class names from
/// `names` or, when `None`, from the model's metadata.
fn detector_config(model: &Path, names: Option<&Path>, format: OutputFormat) -> DetectorConfig {
    let placeholder = Path::new("");
    let mut cfg = match format {
        OutputFormat::FastestDet => DetectorConfig::fastestdet(model, placeholder),
        OutputFormat::Yolov8 => DetectorConfig::yolov8(model, placeholder),
        OutputFormat::Yolov5 => DetectorConfig::yolov5(model, placeholder),
        OutputFormat::Darknet => DetectorConfig::darknet(model, placeholder),
    };
    cfg.class_names_path = names.map(Path::to_path_buf);
    cfg
}

/// The recorded start of a video: `start`, else OTVision's file-name convention
/// (`..._FR20_2020-01-01_00-00-00.mp4`), else the container's creation time, else the epoch.
fn recorded_start(
    o: &DetectOptions<'_>,
    container: Option<Timestamp>,
) -> (Timestamp, &'static str) {
    if let Some(t) = o.start {
        return (t, "--start");
    }
    let name = o.input.file_name().and_then(|n| n.to_str()).unwrap_or("");
    if let Some((t, _)) = trajx_log::otc::start_from_file_name(name) {
        return (t, "the file name");
    }
    if let Some(t) = container {
        return (t, "the container's creation time");
    }
    tracing::warn!(
        input = %o.input.display(),
        "no recorded start (no --start, no _YYYY-MM-DD_HH-MM-SS in the name, no creation time): \
         frames are stamped from 1970-01-01"
    );
    (Timestamp::EPOCH, "nothing (1970-01-01)")
}

/// The file name of a video without its extension (what OTVision names its files after).
#[must_use]
pub fn video_stem(input: &Path) -> String {
    input
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("detections")
        .to_string()
}

fn format_name(format: OutputFormat) -> &'static str {
    match format {
        OutputFormat::FastestDet => "FastestDet",
        OutputFormat::Yolov8 => "YOLOv8",
        OutputFormat::Yolov5 => "YOLOv5",
        OutputFormat::Darknet => "Darknet",
    }
}

/// Detects on every frame of a video or image folder and returns the `.otdet` content: every
/// class the model reports (or those of `classes`) under the model's own names, frames numbered
/// from 1 and stamped from the recorded start. `progress` is called once with the frame count
/// of a video (0 when unknown), then after each frame.
///
/// # Errors
/// When the model, the names or the input cannot be opened, or more than [`MAX_BAD_FRAMES`]
/// frames are bad.
pub fn detect_otdet(
    o: &DetectOptions<'_>,
    mut progress: impl FnMut(Progress),
) -> Result<Otdet, DetectFileError> {
    let mut cfg = detector_config(o.model, o.names, o.format);
    if let Some(t) = o.score_threshold {
        cfg.score_threshold = t;
    }
    cfg.keep_classes.clone_from(&o.classes);
    let mut detector = Detector::new(cfg)?;
    let source_err = |source| DetectFileError::Source {
        path: o.input.to_path_buf(),
        source,
    };
    let name = o.input.file_name().and_then(|n| n.to_str()).unwrap_or("");
    let name_fps = trajx_log::otc::start_from_file_name(name).and_then(|(_, f)| f);
    let (mut source, frame_count, fps, start): (Box<dyn FrameSource>, u64, f64, Timestamp) =
        if o.input.is_dir() {
            let fps = o.fps.or(name_fps).unwrap_or(DEFAULT_FOLDER_FPS);
            let (start, _) = recorded_start(o, None);
            let src = ImageFolderSource::open(
                o.input,
                &FolderTiming::Rate {
                    start,
                    rate_hz: fps,
                },
            )
            .map_err(source_err)?;
            (Box::new(src), 0, fps, start)
        } else {
            // opened once for the container's facts, then read from the recorded start
            let probe = VideoFileSource::open(o.input, Timestamp::EPOCH).map_err(source_err)?;
            let (start, from) = recorded_start(o, probe.creation_time());
            let container_fps = probe.frame_rate_hz();
            let fps = o
                .fps
                .or((container_fps > 0.0).then_some(container_fps))
                .or(name_fps)
                .ok_or_else(|| DetectFileError::NoFrameRate {
                    path: o.input.to_path_buf(),
                })?;
            tracing::info!(start = start.as_secs_f64(), from, fps, "frame times");
            let frames = u64::from(probe.frame_count());
            drop(probe);
            let src = VideoFileSource::open(o.input, start).map_err(source_err)?;
            (Box::new(src), frames, fps, start)
        };
    progress(Progress::Frames(frame_count));
    let origin = BoxOrigin::TopLeft; // otdet 1.4
    let names = detector.class_names().to_vec();
    let mut frames = Vec::new();
    let (mut size, mut bad) = ([0u32, 0u32], 0u64);
    loop {
        match source.next_frame() {
            Ok(Some(f)) => {
                let dets = detector.detect_frame_detections(&f)?;
                let (w, h) = f.image.dimensions();
                size = [w, h];
                let n = frames.len() as u64 + 1;
                // the container's time, or the --fps grid
                #[expect(
                    clippy::cast_precision_loss,
                    reason = "frame numbers are far below 2^52"
                )]
                let secs = if o.fps.is_some() {
                    start.as_secs_f64() + (n - 1) as f64 / fps
                } else {
                    f.t.as_secs_f64()
                };
                frames.push(OtcFrame {
                    frame: n,
                    occurrence_secs: secs,
                    detections: dets
                        .iter()
                        .map(|d| {
                            let class = names.get(d.class_id).map_or("", String::as_str);
                            OtcDetection::from_bbox(class, d.score, &d.bbox, origin)
                        })
                        .collect(),
                });
                progress(Progress::Done);
            }
            Ok(None) => break,
            Err(e) => {
                bad += 1;
                tracing::warn!(source = %source.describe(), error = %e, "frame skipped");
                if bad > MAX_BAD_FRAMES {
                    return Err(DetectFileError::BadFrames {
                        path: o.input.to_path_buf(),
                        source: e,
                    });
                }
            }
        }
    }
    let video = VideoInfo {
        filename: video_stem(o.input),
        filetype: o
            .input
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| format!(".{e}"))
            .unwrap_or_default(),
        width_px: size[0],
        height_px: size[1],
        recorded_fps: fps,
        number_of_frames: frames.len() as u64,
        recorded_start: start,
    };
    let model = ModelInfo {
        name: format_name(o.format).into(),
        weights: o
            .model
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("")
            .to_string(),
        iou_threshold: detector.config().nms_iou_threshold,
        image_size_px: u32::try_from(detector.input_size_px().into_iter().max().unwrap_or(0))
            .unwrap_or(0),
        confidence_threshold: detector.config().score_threshold,
        classes: names,
    };
    Ok(Otdet {
        metadata: OtcMetadata::new_otdet(&video, &model),
        frames,
    })
}

/// What [`detect_otdet`] reports as it goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// The input's frame count (0 when unknown), once before the first frame.
    Frames(u64),
    /// A frame is done.
    Done,
}

/// The detections of an `.otdet` as trajx-rs camera detection frames in MCAP (prefix `detect`,
/// under `out`), for replay and Foxglove; classes mapped to ours.
///
/// # Errors
/// When a box is not a box or the writer fails.
pub fn write_detections_mcap(
    det: &Otdet,
    sensor: SensorId,
    out: &Path,
) -> Result<WriteSummary, DetectFileError> {
    let mut log_cfg = LogConfig::new(out);
    log_cfg.prefix = "detect".into();
    let writer = LogWriter::spawn(log_cfg)?;
    let log = writer.sender();
    let origin = det.metadata.box_origin();
    for f in &det.frames {
        let t = f.t();
        let detections = f
            .detections
            .iter()
            .map(|d| {
                Ok(CameraDetection {
                    t,
                    sensor,
                    bbox: d.bbox(origin)?,
                    class: ObjectClass::from_name(&d.class),
                    score: d.confidence,
                })
            })
            .collect::<Result<Vec<_>, trajx_core::CoreError>>()
            .map_err(|source| DetectFileError::Box {
                frame: f.frame,
                source,
            })?;
        log.send(
            LogRecord::Detections(DetectionFrame {
                t,
                sensor,
                detections,
            }),
            None,
        )?;
    }
    drop(log);
    Ok(writer.finish()?)
}
