//! A camera's frame path as the daemon and `trajx-rs detect` open it: the detector of a model
//! layout, and the frame source of a file, folder or live stream. What cannot be opened is a
//! [`FramesError`] naming the model, file or pipeline.

use std::path::{Path, PathBuf};

use trajx_core::Timestamp;
use trajx_detect::source::{FolderTiming, FrameSource, ImageFolderSource};
use trajx_detect::video::VideoFileSource;
use trajx_detect::{DetectError, Detector, DetectorConfig, OutputFormat, SourceError};

/// Why a camera's detector or frame source does not open.
#[derive(Debug, thiserror::Error)]
pub enum FramesError {
    /// The detector does not start (the model, its class names, ONNX Runtime).
    #[error("cannot start the detector: {source}")]
    Detector {
        /// The ONNX model.
        model: PathBuf,
        /// Why (names the file or the library).
        #[source]
        source: DetectError,
    },
    /// A video file or image folder does not open.
    #[error("{source}")]
    Open {
        /// The file or folder.
        path: PathBuf,
        /// Why (names the file).
        #[source]
        source: SourceError,
    },
    /// A live GStreamer pipeline does not start.
    #[error("{source}")]
    Live {
        /// The pipeline's source part.
        pipeline: String,
        /// Why.
        #[source]
        source: SourceError,
    },
    /// A live camera in a build without the `live` feature.
    #[error(
        "cannot open the live camera {pipeline:?}: this trajx-rs was built without the `live` \
         feature (GStreamer)"
    )]
    NoLive {
        /// The pipeline's source part.
        pipeline: String,
    },
}

/// A detector for a model of the given layout (the layout's preset input handling).
///
/// # Errors
/// [`FramesError::Detector`] when the model or its class names cannot be loaded, or ONNX
/// Runtime cannot start.
pub fn detector(
    model: &Path,
    names: &Path,
    format: OutputFormat,
    score_threshold: f64,
) -> Result<Detector, FramesError> {
    let mut cfg = match format {
        OutputFormat::FastestDet => DetectorConfig::fastestdet(model, names),
        OutputFormat::Yolov8 => DetectorConfig::yolov8(model, names),
        OutputFormat::Yolov5 => DetectorConfig::yolov5(model, names),
        OutputFormat::Darknet => DetectorConfig::darknet(model, names),
    };
    cfg.score_threshold = score_threshold;
    Detector::new(cfg).map_err(|source| FramesError::Detector {
        model: model.to_path_buf(),
        source,
    })
}

/// A frame source for a video file or an image folder, the first frame stamped `start`.
///
/// # Errors
/// [`FramesError::Open`] when the file or folder cannot be opened.
pub fn open_source(
    path: &Path,
    rate_hz: f64,
    start: Timestamp,
) -> Result<Box<dyn FrameSource>, FramesError> {
    let opened: Result<Box<dyn FrameSource>, SourceError> = if path.is_dir() {
        ImageFolderSource::open(path, &FolderTiming::Rate { start, rate_hz })
            .map(|s| Box::new(s) as Box<dyn FrameSource>)
    } else {
        VideoFileSource::open(path, start).map(|s| Box::new(s) as Box<dyn FrameSource>)
    };
    opened.map_err(|source| FramesError::Open {
        path: path.to_path_buf(),
        source,
    })
}

/// A live GStreamer source (`--features live`), reporting a stall after `stall_timeout_secs`.
///
/// # Errors
/// [`FramesError::Live`] when the pipeline does not start ([`FramesError::NoLive`] always in a
/// build without the `live` feature).
#[cfg(feature = "live")]
pub fn open_live(
    pipeline: &str,
    stall_timeout_secs: f64,
) -> Result<Box<dyn FrameSource>, FramesError> {
    let cfg = trajx_detect::live::LiveConfig {
        stall_timeout_secs,
        ..trajx_detect::live::LiveConfig::default()
    };
    match trajx_detect::live::LiveSource::open(pipeline, cfg) {
        Ok(s) => Ok(Box::new(s)),
        Err(source) => Err(FramesError::Live {
            pipeline: pipeline.to_owned(),
            source,
        }),
    }
}

/// A live GStreamer source: not in this build.
///
/// # Errors
/// Always [`FramesError::NoLive`]: this build has no live camera support.
#[cfg(not(feature = "live"))]
pub fn open_live(
    pipeline: &str,
    _stall_timeout_secs: f64,
) -> Result<Box<dyn FrameSource>, FramesError> {
    Err(FramesError::NoLive {
        pipeline: pipeline.to_owned(),
    })
}
