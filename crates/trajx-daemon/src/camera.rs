//! A camera's frame path as the daemon and `trajx-rs detect` open it: the detector of a model
//! layout, and the frame source of a file, folder or live stream.

use std::path::Path;

use anyhow::{Context, Result};
use trajx_core::Timestamp;
use trajx_detect::source::{FolderTiming, FrameSource, ImageFolderSource};
use trajx_detect::video::VideoFileSource;
use trajx_detect::{Detector, DetectorConfig, OutputFormat};

/// A detector for a model of the given layout (the layout's preset input handling).
///
/// # Errors
/// When the model or its class names cannot be loaded, or ONNX Runtime cannot start.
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
///
/// # Errors
/// When the file or folder cannot be opened.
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
