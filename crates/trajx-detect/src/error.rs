//! The errors of the detector and of the frame sources.

use std::path::PathBuf;

use crate::config::OutputFormat;

/// What can go wrong when building or running a [`crate::Detector`].
#[derive(Debug, thiserror::Error)]
pub enum DetectError {
    /// The ONNX Runtime shared library could not be found.
    #[error(
        "ONNX Runtime library not found ({reason}): run `make setup`, which puts \
         libonnxruntime.so.1.31.1 in .cache/onnxruntime/, and point ORT_DYLIB_PATH (or \
         DetectorConfig::ort_dylib_path) at it"
    )]
    RuntimeMissing {
        /// Where it was looked for, if anywhere.
        path: Option<PathBuf>,
        /// Why it was not usable.
        reason: String,
    },
    /// The ONNX Runtime library exists but could not be loaded (wrong file, too old a version).
    #[error(
        "ONNX Runtime at {path} could not be loaded: {detail} (trajx-detect needs ONNX Runtime \
         >= 1.31; `make setup` fetches the right one)"
    )]
    RuntimeLoad {
        /// The library file.
        path: PathBuf,
        /// The loader's message.
        detail: String,
    },
    /// The model file could not be read or ONNX Runtime refused it.
    #[error("model {path} could not be loaded: {detail}")]
    ModelLoad {
        /// The model file.
        path: PathBuf,
        /// ONNX Runtime's message.
        detail: String,
    },
    /// The class-name file could not be read or is empty.
    #[error("class names {path}: {detail}")]
    ClassNames {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
    /// A configuration value is out of range or inconsistent.
    #[error("invalid detector config field `{field}`: {detail}")]
    Config {
        /// The field.
        field: &'static str,
        /// What is wrong.
        detail: String,
    },
    /// The model's input is not a single float image tensor this crate can feed.
    #[error("model input not supported: {detail}")]
    ModelInput {
        /// What is wrong (names the shape and type found).
        detail: String,
    },
    /// An execution provider was asked for that this build does not contain.
    #[error(
        "execution provider {provider} is not compiled in: build trajx-detect with the \
         `{feature}` feature"
    )]
    ProviderNotCompiled {
        /// The provider.
        provider: &'static str,
        /// The cargo feature that enables it.
        feature: &'static str,
    },
    /// The model's outputs do not have the layout the configured decoder reads.
    #[error(
        "model output shapes {shapes:?} do not fit the {format:?} decoder: expected {expected}"
    )]
    OutputShape {
        /// The configured decoder.
        format: OutputFormat,
        /// The shapes of all model outputs, in output order.
        shapes: Vec<Vec<i64>>,
        /// What the decoder expects.
        expected: String,
    },
    /// ONNX Runtime failed while running the model.
    #[error("inference failed: {detail}")]
    Inference {
        /// ONNX Runtime's message.
        detail: String,
    },
    /// The frame cannot be fed to the model (empty image).
    #[error("frame of {width_px}x{height_px} pixels cannot be detected on")]
    EmptyFrame {
        /// Width, pixels.
        width_px: u32,
        /// Height, pixels.
        height_px: u32,
    },
}

/// What can go wrong when reading frames from a [`crate::source::FrameSource`].
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// A file or folder could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// An image file does not decode.
    #[error("image {path} does not decode: {detail}")]
    ImageDecode {
        /// The file.
        path: PathBuf,
        /// The decoder's message.
        detail: String,
    },
    /// A timestamp sidecar file is malformed or does not match the images.
    #[error("timestamps {path}, line {line}: {detail}")]
    Timestamps {
        /// The sidecar file.
        path: PathBuf,
        /// 1-based line number (0 for whole-file problems).
        line: usize,
        /// What is wrong.
        detail: String,
    },
    /// An image folder holds no image.
    #[error("no image files (.png, .jpg, .jpeg) in {path}")]
    EmptyFolder {
        /// The folder.
        path: PathBuf,
    },
    /// A video container that cannot be parsed (not MP4, truncated index, no H.264 track).
    #[error("video {path}: {detail}")]
    VideoContainer {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
    /// A video sample that is missing or does not decode (for example a file cut short).
    #[error("video {path}, frame {frame_index}: {detail}")]
    VideoFrame {
        /// The file.
        path: PathBuf,
        /// 0-based index of the frame.
        frame_index: u64,
        /// What is wrong.
        detail: String,
    },
    /// A YUV 4:2:0 frame whose plane does not have the size its dimensions give.
    #[error(
        "YUV 4:2:0 frame {width}x{height}: the {plane} plane has {got} bytes, {expected} expected"
    )]
    Yuv420Plane {
        /// Frame width, pixels.
        width: u32,
        /// Frame height, pixels.
        height: u32,
        /// `"Y"`, `"U"` or `"V"`.
        plane: &'static str,
        /// Bytes given.
        got: usize,
        /// Bytes the dimensions need (rows times the row length, strides included).
        expected: usize,
    },
    /// A source was configured with invalid parameters.
    #[error("invalid source config `{field}`: {detail}")]
    Config {
        /// The field.
        field: &'static str,
        /// What is wrong.
        detail: String,
    },
    /// A live stream failed: GStreamer could not start it, or posted an error.
    #[error("stream {stream}: {detail}")]
    Stream {
        /// The pipeline's source description.
        stream: String,
        /// GStreamer's message.
        detail: String,
    },
    /// A live stream delivered no frame within its timeout.
    #[error("stream {stream} stalled: no frame for {waited_secs} s")]
    Stalled {
        /// The pipeline's source description.
        stream: String,
        /// How long it waited, seconds.
        waited_secs: f64,
    },
    /// A frame could not be undistorted.
    #[error("undistortion failed: {detail}")]
    Undistort {
        /// What is wrong.
        detail: String,
    },
}
