//! `trajx-rs detect`: the camera path alone (frame source + ONNX detector) on a video file or an
//! image folder, writing detection frames to MCAP. No image leaves the process.

use std::path::Path;

use anyhow::{Context, Result};
use trajx_core::{SensorId, Timestamp};
use trajx_detect::source::{FolderTiming, FrameSource, ImageFolderSource};
use trajx_detect::video::VideoFileSource;
use trajx_detect::{Detector, DetectorConfig, OutputFormat};

use trajx_log::{LogConfig, LogRecord, LogWriter};

/// Options of the command.
#[derive(Debug, Clone)]
pub struct DetectOptions<'a> {
    /// ONNX model.
    pub model: &'a Path,
    /// Class names, one per line.
    pub names: &'a Path,
    /// Output decoder.
    pub format: OutputFormat,
    /// Video file or image folder.
    pub input: &'a Path,
    /// Frame rate of an image folder, Hz.
    pub rate_hz: f64,
    /// Score threshold.
    pub score_threshold: f64,
    /// Sensor id written into the detections.
    pub sensor: u16,
    /// Output folder.
    pub out: &'a Path,
}

/// A detector for a model of the given layout (the layout's preset input handling).
pub fn detector(
    model: &Path,
    names: &Path,
    format: OutputFormat,
    score_threshold: f64,
) -> Result<Detector> {
    let mut cfg = match format {
        OutputFormat::FastestDet => DetectorConfig::fastestdet(model, names),
        OutputFormat::Yolov8 => DetectorConfig::yolov8(model, names),
        OutputFormat::Yolov5 => DetectorConfig::yolov5(model, names),
        OutputFormat::Darknet => DetectorConfig::darknet(model, names),
    };
    cfg.score_threshold = score_threshold;
    Detector::new(cfg).context("cannot start the detector")
}

/// A frame source for a video file or an image folder, the first frame stamped `start`.
pub fn open_source(path: &Path, rate_hz: f64, start: Timestamp) -> Result<Box<dyn FrameSource>> {
    Ok(if path.is_dir() {
        Box::new(ImageFolderSource::open(
            path,
            &FolderTiming::Rate { start, rate_hz },
        )?)
    } else {
        Box::new(VideoFileSource::open(path, start)?)
    })
}

/// A live GStreamer source (`--features live`), reporting a stall after `stall_timeout_secs`.
///
/// # Errors
/// When the pipeline does not start, or always in a build without the `live` feature.
#[cfg(feature = "live")]
pub fn open_live(pipeline: &str, stall_timeout_secs: f64) -> Result<Box<dyn FrameSource>> {
    let cfg = trajx_detect::live::LiveConfig {
        stall_timeout_secs,
        ..trajx_detect::live::LiveConfig::default()
    };
    Ok(Box::new(trajx_detect::live::LiveSource::open(
        pipeline, cfg,
    )?))
}

/// A live GStreamer source: not in this build.
///
/// # Errors
/// Always: this build has no live camera support.
#[cfg(not(feature = "live"))]
pub fn open_live(pipeline: &str, _stall_timeout_secs: f64) -> Result<Box<dyn FrameSource>> {
    anyhow::bail!(
        "cannot open the live camera {pipeline:?}: this trajx-rs was built without the `live` \
         feature (GStreamer)"
    )
}

/// Runs the command.
pub fn detect(o: &DetectOptions<'_>) -> Result<()> {
    let mut detector = detector(o.model, o.names, o.format, o.score_threshold)?;
    let mut source = open_source(o.input, o.rate_hz, Timestamp::EPOCH)?;
    let mut log_cfg = LogConfig::new(o.out);
    log_cfg.prefix = "detect".into();
    let writer = LogWriter::spawn(log_cfg)?;
    let log = writer.sender();
    let (mut frames, mut boxes, mut bad) = (0u64, 0usize, 0u64);
    loop {
        match source.next_frame() {
            Ok(Some(f)) => {
                let d = detector.detect_frame(&f, SensorId(o.sensor))?;
                boxes += d.detections.len();
                frames += 1;
                log.send(LogRecord::Detections(d), None)
                    .map_err(|e| anyhow::anyhow!("{e}"))?;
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
    let s = writer.finish()?;
    println!("{frames} frames, {boxes} vehicle detections, {bad} bad frames");
    for f in s.files {
        println!("wrote {}", f.path.display());
    }
    Ok(())
}
