//! The camera path of trajx-rs (paper III-B): frames in, vehicle boxes out.
//!
//! - [`Detector`]: a YOLO-family object detector on ONNX Runtime (`ort`, loaded dynamically
//!   with [`ort::init_from`], so a missing runtime is a [`DetectError::RuntimeMissing`] that
//!   names the fix). One session serves all frames; threads and execution providers are
//!   configurable (CPU by default, CUDA / TensorRT behind the `cuda` / `tensorrt` features); a
//!   warm-up run at start-up also checks that the model's output fits the chosen decoder.
//! - Pre-processing ([`preprocess`]): stretch or letterbox, area or bilinear resampling, RGB or
//!   BGR planes, scaling, into a `[1, 3, H, W]` float tensor.
//! - Decoders ([`decode`]) for FastestDet, Ultralytics YOLOv5 / YOLOv8 / YOLO11 and darknet2onnx
//!   YOLOv3 / v4 exports, chosen by [`OutputFormat`]; class-aware (or agnostic) NMS
//!   ([`nms`]), a score threshold, a class filter (default COCO car, bus, truck, motorcycle)
//!   and a region-of-interest polygon tested on each box's footpoint.
//! - Frame sources ([`source`]): image folders, MP4 / H.264 files (feature `video`, on by
//!   default; OpenH264 is compiled from the crate's bundled source, so only a C/C++ compiler is
//!   needed), live GStreamer streams (feature `live`, off by default), and a restart wrapper
//!   for streams that die or stall. They live here rather than in `trajx-sensors` (see the
//!   module docs).
//! - Undistortion ([`undistort`]): a remap table applied to each frame before detection when the
//!   camera has lens distortion (video frames plane by plane, staying YUV 4:2:0).
//!
//! Boxes come back in the original image's pixels as [`trajx_core::CameraDetection`]s stamped
//! with the frame's capture time, collected in a [`trajx_core::DetectionFrame`].
//!
//! ```no_run
//! use std::path::Path;
//! use trajx_core::{SensorId, Timestamp};
//! use trajx_detect::source::{FolderTiming, FrameSource, ImageFolderSource};
//! use trajx_detect::{Detector, DetectorConfig};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let dir = Path::new("../shared/data/detector/FastestDet");
//! let config = DetectorConfig::fastestdet(&dir.join("FastestDet.onnx"), &dir.join("coco.names"));
//! let mut detector = Detector::new(config)?;
//! let timing = FolderTiming::Rate { start: Timestamp::from_secs_f64(0.0), rate_hz: 20.0 };
//! let mut frames = ImageFolderSource::open(dir, &timing)?;
//! while let Some(frame) = frames.next_frame()? {
//!     let found = detector.detect_frame(&frame, SensorId(1))?;
//!     for d in &found.detections {
//!         println!("{} {:.2} at {:?}", d.class, d.score, d.bbox);
//!     }
//! }
//! # Ok(())
//! # }
//! ```
//!
//! The pure parts run without ONNX Runtime:
//!
//! ```
//! use trajx_detect::nms::Polygon;
//! let roi = Polygon::new(vec![[0.0, 300.0], [800.0, 300.0], [800.0, 600.0], [0.0, 600.0]]);
//! assert!(roi.contains([400.0, 450.0]));
//! assert!(!roi.contains([400.0, 100.0]));
//! ```

mod area;
pub mod config;
pub mod decode;
mod detector;
mod error;
mod linear;
#[cfg(feature = "live")]
pub mod live;
pub mod nms;
pub mod preprocess;
pub mod source;
pub mod undistort;
#[cfg(feature = "video")]
pub mod video;
pub mod yuv;

pub use config::{
    ColourOrder, DetectorConfig, ExecutionProvider, InputSpec, NmsMode, OutputFormat, ResizeFilter,
    ResizeMode, load_class_names, parse_names_metadata,
};
pub use detector::{Detection, Detector, ORT_DYLIB_NAME, resolve_ort_dylib};
pub use error::{DetectError, SourceError};
