//! `trajx-rs detect`: the camera path alone (frame source + ONNX detector) on a video file or an
//! image folder, writing OpenTrafficCam's `.otdet` (as OTVision writes it: bz2 JSON, every class
//! of the model under its own name, frames stamped from the recording's start) and the same
//! detection frames as MCAP. No image leaves the process.

use std::path::Path;

use anyhow::{Context, Result};
use trajx_core::{CameraDetection, DetectionFrame, ObjectClass, SensorId, Timestamp};
use trajx_detect::source::{FolderTiming, FrameSource, ImageFolderSource};
use trajx_detect::video::VideoFileSource;
use trajx_detect::{Detector, DetectorConfig, OutputFormat};
use trajx_log::otc::{BoxOrigin, ModelInfo, OtcDetection, OtcFrame, OtcMetadata, Otdet, VideoInfo};
use trajx_log::{LogConfig, LogRecord, LogWriter};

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

/// Options of the command.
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
    /// (default there: the file name's `_FR<fps>`, else 25 Hz).
    pub fps: Option<f64>,
    /// Recorded start of the first frame: overrides the file name's
    /// `_YYYY-MM-DD_HH-MM-SS` and the container's creation time.
    pub start: Option<Timestamp>,
    /// Score threshold; `None`: the layout's preset.
    pub score_threshold: Option<f64>,
    /// Sensor id written into the MCAP detections.
    pub sensor: u16,
    /// Output folder.
    pub out: &'a Path,
}

/// The recorded start of a video: `--start`, else OTVision's file-name convention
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
/// from 1 and stamped from the recorded start. With `progress`, a progress bar on stderr.
///
/// # Errors
/// When the model, the names or the input cannot be opened, or too many frames are bad.
pub fn detect_otdet(o: &DetectOptions<'_>, progress: bool) -> Result<Otdet> {
    let mut cfg = detector_config(o.model, o.names, o.format);
    if let Some(t) = o.score_threshold {
        cfg.score_threshold = t;
    }
    cfg.keep_classes.clone_from(&o.classes);
    let mut detector = Detector::new(cfg).context("cannot start the detector")?;
    let name = o.input.file_name().and_then(|n| n.to_str()).unwrap_or("");
    let name_fps = trajx_log::otc::start_from_file_name(name).and_then(|(_, f)| f);
    let (mut source, frame_count, fps, start): (Box<dyn FrameSource>, u64, f64, Timestamp) =
        if o.input.is_dir() {
            let fps = o.fps.or(name_fps).unwrap_or(25.0);
            let (start, _) = recorded_start(o, None);
            let src = ImageFolderSource::open(
                o.input,
                &FolderTiming::Rate {
                    start,
                    rate_hz: fps,
                },
            )?;
            (Box::new(src), 0, fps, start)
        } else {
            // opened once for the container's facts, then read from the recorded start
            let probe = VideoFileSource::open(o.input, Timestamp::EPOCH)?;
            let (start, from) = recorded_start(o, probe.creation_time());
            let container_fps = probe.frame_rate_hz();
            let fps = o
                .fps
                .or((container_fps > 0.0).then_some(container_fps))
                .or(name_fps)
                .context("no frame rate in the container: give --fps")?;
            tracing::info!(start = start.as_secs_f64(), from, fps, "frame times");
            let frames = u64::from(probe.frame_count());
            drop(probe);
            (
                Box::new(VideoFileSource::open(o.input, start)?),
                frames,
                fps,
                start,
            )
        };
    let bar = if progress {
        let bar = indicatif::ProgressBar::new(frame_count);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{spinner} detect {pos}/{len} frames [{elapsed_precise}] {bar:30} {per_sec} eta {eta}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    } else {
        indicatif::ProgressBar::hidden()
    };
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
                bar.inc(1);
            }
            Ok(None) => break,
            Err(e) => {
                bad += 1;
                tracing::warn!(source = %source.describe(), error = %e, "frame skipped");
                if bad > 100 {
                    return Err(e).context("too many bad frames");
                }
            }
        }
    }
    bar.finish_and_clear();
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

/// Runs the command: `<out>/<video name>.otdet` (bz2, OTVision's layout) and the detection
/// frames as MCAP beside it.
pub fn detect(o: &DetectOptions<'_>) -> Result<()> {
    let det = detect_otdet(o, true)?;
    std::fs::create_dir_all(o.out).with_context(|| format!("cannot create {}", o.out.display()))?;
    let path = o.out.join(format!("{}.otdet", video_stem(o.input)));
    det.write(&path)
        .with_context(|| format!("cannot write {}", path.display()))?;
    // the same detections as trajx records, for replay and Foxglove
    let mut log_cfg = LogConfig::new(o.out);
    log_cfg.prefix = "detect".into();
    let writer = LogWriter::spawn(log_cfg)?;
    let log = writer.sender();
    let origin = det.metadata.box_origin();
    let boxes: usize = det.frames.iter().map(|f| f.detections.len()).sum();
    for f in &det.frames {
        let t = f.t();
        let detections = f
            .detections
            .iter()
            .map(|d| {
                Ok(CameraDetection {
                    t,
                    sensor: SensorId(o.sensor),
                    bbox: d.bbox(origin)?,
                    class: ObjectClass::from_name(&d.class),
                    score: d.confidence,
                })
            })
            .collect::<Result<Vec<_>, trajx_core::CoreError>>()?;
        log.send(
            LogRecord::Detections(DetectionFrame {
                t,
                sensor: SensorId(o.sensor),
                detections,
            }),
            None,
        )
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    let s = writer.finish()?;
    println!("{} frames, {boxes} detections", det.frames.len());
    println!("wrote {}", path.display());
    for f in s.files {
        println!("wrote {}", f.path.display());
    }
    Ok(())
}
