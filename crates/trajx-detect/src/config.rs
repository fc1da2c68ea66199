//! Detector configuration: model, pre-processing, decoder, filters and runtime options.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::DetectError;

/// The output layout of the model, which picks the decoder.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OutputFormat {
    /// FastestDet (dog-qiuqiu): one output `[1, 5 + nc, H, W]`; per grid cell
    /// `[objectness, tx, ty, tw, th, nc class scores]`, score `obj^0.6 * cls^0.4`,
    /// `cx = (col + tanh(tx)) / W`, `cy = (row + tanh(ty)) / H`, `w = sigmoid(tw)`,
    /// `h = sigmoid(th)`, all normalised to the model input.
    FastestDet,
    /// Ultralytics YOLOv8 / YOLO11 export: one output `[1, 4 + nc, N]` (the exporter's order) or
    /// `[1, N, 4 + nc]`; rows `cx, cy, w, h` in model-input pixels, then `nc` class scores (no
    /// objectness). When both axes equal `4 + nc` the first order is assumed.
    Yolov8,
    /// Ultralytics YOLOv5 export: one output `[1, N, 5 + nc]` (the exporter's order) or
    /// `[1, 5 + nc, N]`; `cx, cy, w, h` in model-input pixels, objectness, `nc` class scores;
    /// score `obj * cls`. When both axes equal `5 + nc` the first order is assumed.
    Yolov5,
    /// Darknet-style YOLOv3 / YOLOv4 export as written by the widely used `darknet2onnx`
    /// converter (pytorch-YOLOv4): two outputs, boxes `[1, N, 1, 4]` (or `[1, N, 4]`) as
    /// normalised `x1, y1, x2, y2`, and scores `[1, N, nc]` (objectness already multiplied in).
    /// The outputs are told apart by their last axis (4 vs `nc`); when `nc == 4`, boxes come first.
    Darknet,
}

/// How the frame is brought to the model's input size.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "mode")]
pub enum ResizeMode {
    /// Stretch to the input size, ignoring the aspect ratio (FastestDet, darknet exports).
    Stretch,
    /// Scale to fit keeping the aspect ratio, centre, and pad the rest (Ultralytics `letterbox`).
    Letterbox {
        /// Grey value of the padding, 0-255 (Ultralytics: 114).
        pad_value: u8,
    },
}

/// The resampling filter used to resize the frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ResizeFilter {
    /// OpenCV `INTER_AREA` (what FastestDet's upstream demo uses): pixel-area averaging when
    /// neither axis is enlarged, else OpenCV's two-tap emulation of it on both axes.
    Area,
    /// Bilinear with half-pixel centres and 11-bit weights (OpenCV `INTER_LINEAR`, Ultralytics'
    /// choice).
    Bilinear,
}

/// Order of the colour planes in the model input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ColourOrder {
    /// Red, green, blue (Ultralytics, darknet exports).
    Rgb,
    /// Blue, green, red (models trained on OpenCV-loaded images, such as FastestDet).
    Bgr,
}

/// Model-input pre-processing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputSpec {
    /// Model input `[width, height]` in pixels; `None` takes it from the model's static input
    /// shape (an error when the model's shape is dynamic).
    pub size_px: Option<[u32; 2]>,
    /// Stretch or letterbox.
    pub resize: ResizeMode,
    /// Resampling filter.
    pub filter: ResizeFilter,
    /// Colour plane order.
    pub colour: ColourOrder,
    /// Each 0-255 pixel value is mapped to `(value * scale - mean[c]) / std[c]`, with `c` in the
    /// model's colour order. Default `1/255`.
    pub scale: f32,
    /// Per-plane mean subtracted after scaling (default 0).
    pub mean: [f32; 3],
    /// Per-plane divisor applied last (default 1).
    pub std: [f32; 3],
}

impl InputSpec {
    /// FastestDet's pre-processing: BGR, stretched with area averaging, divided by 255.
    #[must_use]
    pub fn fastestdet() -> Self {
        Self {
            size_px: None,
            resize: ResizeMode::Stretch,
            filter: ResizeFilter::Area,
            colour: ColourOrder::Bgr,
            scale: 1.0 / 255.0,
            mean: [0.0; 3],
            std: [1.0; 3],
        }
    }

    /// Ultralytics' pre-processing: RGB, letterboxed with grey 114, bilinear, divided by 255.
    #[must_use]
    pub fn ultralytics() -> Self {
        Self {
            size_px: None,
            resize: ResizeMode::Letterbox { pad_value: 114 },
            filter: ResizeFilter::Bilinear,
            colour: ColourOrder::Rgb,
            scale: 1.0 / 255.0,
            mean: [0.0; 3],
            std: [1.0; 3],
        }
    }

    /// Darknet-export pre-processing: RGB, stretched bilinearly, divided by 255.
    #[must_use]
    pub fn darknet() -> Self {
        Self {
            resize: ResizeMode::Stretch,
            filter: ResizeFilter::Bilinear,
            ..Self::ultralytics()
        }
    }
}

/// Non-maximum suppression mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NmsMode {
    /// A box only suppresses boxes of its own class (default).
    ClassAware,
    /// Any box suppresses any other (FastestDet's upstream demo).
    ClassAgnostic,
}

/// An ONNX Runtime execution provider. Providers are tried in the order given; ONNX Runtime
/// falls back to CPU (with a warning in the log) when a provider is compiled in but the runtime
/// library or the machine lacks it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum ExecutionProvider {
    /// The default CPU provider.
    Cpu,
    /// NVIDIA CUDA (cargo feature `cuda`; needs a CUDA build of ONNX Runtime).
    Cuda {
        /// GPU index.
        device_id: i32,
    },
    /// NVIDIA TensorRT (cargo feature `tensorrt`; how it runs in real time on a Jetson).
    TensorRt {
        /// GPU index.
        device_id: i32,
        /// Allow FP16 kernels.
        fp16: bool,
    },
}

/// Everything a [`crate::Detector`] needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DetectorConfig {
    /// The ONNX model file.
    pub model_path: PathBuf,
    /// Output layout of the model.
    pub format: OutputFormat,
    /// Class names, one a line, in the model's class order (blank lines at the end ignored).
    /// `None`: the names the model carries in its metadata (`names`, as Ultralytics exports
    /// write it, see [`parse_names_metadata`]); a file given here overrides them.
    #[serde(default)]
    pub class_names_path: Option<PathBuf>,
    /// Pre-processing.
    pub input: InputSpec,
    /// Detections scoring at or below this are dropped (strictly greater is kept, as upstream
    /// FastestDet and Ultralytics do). FastestDet's sample threshold: 0.65.
    pub score_threshold: f64,
    /// IoU above which NMS suppresses the lower-scoring box (FastestDet, Ultralytics: 0.45).
    pub nms_iou_threshold: f64,
    /// Class-aware or class-agnostic NMS.
    pub nms_mode: NmsMode,
    /// Class names to keep (matched case-insensitively against the model's names), applied
    /// before NMS; `None` keeps every class. Default: the COCO vehicles `car`, `bus`, `truck`,
    /// `motorcycle` (and `motorbike`, the Darknet spelling), paper III-B.
    pub keep_classes: Option<Vec<String>>,
    /// Region of interest in original-image pixels `[u, v]` (at least 3 vertices, closed
    /// implicitly). A detection is kept when its footpoint, the centre of the box's lower edge,
    /// lies inside (even-odd rule; a footpoint exactly on an edge may fall either side). Applied
    /// after NMS, so the best box of an object decides. `None`: whole image.
    pub roi_px: Option<Vec<[f64; 2]>>,
    /// Most candidates passed to NMS (highest scores first); Ultralytics: 30 000.
    pub max_candidates: usize,
    /// Most detections returned per frame (Ultralytics: 300).
    pub max_detections: usize,
    /// Intra-op threads of ONNX Runtime; 0 lets ONNX Runtime choose (one per core).
    pub intra_op_threads: usize,
    /// Execution providers in order of preference; empty means CPU.
    pub execution_providers: Vec<ExecutionProvider>,
    /// Inference runs on a blank frame when the detector is built, so the first real frame does
    /// not pay for allocations and kernel selection.
    pub warmup_runs: usize,
    /// The ONNX Runtime shared library; `None` reads `$ORT_DYLIB_PATH`, else
    /// `libonnxruntime.so` beside the executable ([`crate::resolve_ort_dylib`]).
    pub ort_dylib_path: Option<PathBuf>,
}

/// The COCO vehicle classes kept by default (paper III-B), with the Darknet spelling of
/// motorcycle.
pub const DEFAULT_VEHICLE_CLASSES: [&str; 5] = ["car", "bus", "truck", "motorcycle", "motorbike"];

impl DetectorConfig {
    fn base(model_path: &Path, class_names_path: &Path, format: OutputFormat) -> Self {
        Self {
            model_path: model_path.to_path_buf(),
            format,
            class_names_path: Some(class_names_path.to_path_buf()),
            input: InputSpec::ultralytics(),
            score_threshold: 0.25,
            nms_iou_threshold: 0.45,
            nms_mode: NmsMode::ClassAware,
            keep_classes: Some(
                DEFAULT_VEHICLE_CLASSES
                    .iter()
                    .map(|s| (*s).to_string())
                    .collect(),
            ),
            roi_px: None,
            max_candidates: 30_000,
            max_detections: 300,
            intra_op_threads: 0,
            execution_providers: vec![ExecutionProvider::Cpu],
            warmup_runs: 1,
            ort_dylib_path: None,
        }
    }

    /// FastestDet with its upstream settings: BGR stretch with area averaging, threshold 0.65,
    /// NMS 0.45 (class-aware here; upstream is class-agnostic), vehicle classes.
    #[must_use]
    pub fn fastestdet(model_path: &Path, class_names_path: &Path) -> Self {
        Self {
            input: InputSpec::fastestdet(),
            score_threshold: 0.65,
            ..Self::base(model_path, class_names_path, OutputFormat::FastestDet)
        }
    }

    /// An Ultralytics YOLOv8 / YOLO11 export with Ultralytics' defaults (letterbox 114, RGB,
    /// confidence 0.25, NMS 0.45), vehicle classes.
    #[must_use]
    pub fn yolov8(model_path: &Path, class_names_path: &Path) -> Self {
        Self::base(model_path, class_names_path, OutputFormat::Yolov8)
    }

    /// An Ultralytics YOLOv5 export with its defaults (as [`DetectorConfig::yolov8`]).
    #[must_use]
    pub fn yolov5(model_path: &Path, class_names_path: &Path) -> Self {
        Self::base(model_path, class_names_path, OutputFormat::Yolov5)
    }

    /// A darknet2onnx YOLOv3 / YOLOv4 export: RGB stretch, bilinear, threshold 0.4, NMS 0.6
    /// (the converter's demo values).
    #[must_use]
    pub fn darknet(model_path: &Path, class_names_path: &Path) -> Self {
        Self {
            input: InputSpec::darknet(),
            score_threshold: 0.4,
            nms_iou_threshold: 0.6,
            ..Self::base(model_path, class_names_path, OutputFormat::Darknet)
        }
    }

    /// Checks value ranges.
    ///
    /// # Errors
    /// [`DetectError::Config`] naming the first bad field.
    pub fn validate(&self) -> Result<(), DetectError> {
        let bad = |field: &'static str, detail: String| Err(DetectError::Config { field, detail });
        if !(0.0..=1.0).contains(&self.score_threshold) {
            return bad(
                "score_threshold",
                format!("{} is not in [0, 1]", self.score_threshold),
            );
        }
        if !(0.0..=1.0).contains(&self.nms_iou_threshold) {
            return bad(
                "nms_iou_threshold",
                format!("{} is not in [0, 1]", self.nms_iou_threshold),
            );
        }
        if self.max_detections == 0 || self.max_candidates == 0 {
            return bad(
                "max_detections",
                "max_detections and max_candidates must be at least 1".into(),
            );
        }
        if let Some([w, h]) = self.input.size_px
            && (w == 0 || h == 0 || w > 8192 || h > 8192)
        {
            return bad("input.size_px", format!("{w}x{h} is not in 1..=8192"));
        }
        if !self.input.scale.is_finite()
            || self.input.mean.iter().any(|m| !m.is_finite())
            || self.input.std.iter().any(|s| !s.is_finite() || *s == 0.0)
        {
            return bad(
                "input.scale",
                "scale, mean and std must be finite and std non-zero".into(),
            );
        }
        if let Some(roi) = &self.roi_px {
            if roi.len() < 3 {
                return bad(
                    "roi_px",
                    format!("a polygon needs 3 vertices, got {}", roi.len()),
                );
            }
            if roi.iter().flatten().any(|v| !v.is_finite()) {
                return bad("roi_px", "vertices must be finite".into());
            }
        }
        Ok(())
    }
}

/// Class names from the `names` metadata entry of an Ultralytics ONNX export: a Python dict
/// literal of class index to name, `{0: 'person', 1: 'bicycle', ...}` (double quotes and JSON,
/// `{"0": "person"}`, are read too). Names come back in index order.
///
/// # Errors
/// A description of what does not parse: an entry that is not `index: 'name'`, a repeated or
/// missing index (every index from 0 to the largest must be named, or later classes would
/// shift).
pub fn parse_names_metadata(text: &str) -> Result<Vec<String>, String> {
    let body = text.trim();
    let body = body
        .strip_prefix('{')
        .and_then(|b| b.strip_suffix('}'))
        .ok_or_else(|| format!("not a dict literal: {:.60}", body))?;
    let mut by_index = std::collections::BTreeMap::new();
    let mut rest = body.trim_start();
    while !rest.is_empty() {
        // index, optionally quoted
        let (key, after) = if let Some(q) = rest.chars().next().filter(|c| *c == '\'' || *c == '"')
        {
            let end = rest[1..]
                .find(q)
                .ok_or_else(|| format!("unterminated key at `{:.30}`", rest))?;
            (&rest[1..=end], &rest[end + 2..])
        } else {
            let end = rest
                .find(':')
                .ok_or_else(|| format!("no `:` after `{:.30}`", rest))?;
            (&rest[..end], &rest[end..])
        };
        let index: usize = key
            .trim()
            .parse()
            .map_err(|_| format!("class index `{}` is not a number", key.trim()))?;
        let after = after
            .trim_start()
            .strip_prefix(':')
            .ok_or_else(|| format!("no `:` after index {index}"))?
            .trim_start();
        let q = after
            .chars()
            .next()
            .filter(|c| *c == '\'' || *c == '"')
            .ok_or_else(|| format!("the name of class {index} is not quoted"))?;
        let end = after[1..]
            .find(q)
            .ok_or_else(|| format!("unterminated name of class {index}"))?;
        let name = after[1..=end].to_string();
        if by_index.insert(index, name).is_some() {
            return Err(format!("class index {index} appears twice"));
        }
        rest = after[end + 2..].trim_start();
        rest = rest.strip_prefix(',').unwrap_or(rest).trim_start();
    }
    if by_index.is_empty() {
        return Err("no classes".into());
    }
    if let Some((i, _)) = by_index.iter().enumerate().find(|(i, (k, _))| *i != **k) {
        return Err(format!("class index {i} is missing"));
    }
    Ok(by_index.into_values().collect())
}

/// Reads a class-name file: one name a line, trimmed; trailing blank lines are dropped.
///
/// # Errors
/// [`DetectError::ClassNames`] when the file cannot be read, is empty, or has a blank line
/// between names (which would shift every later class index).
pub fn load_class_names(path: &Path) -> Result<Vec<String>, DetectError> {
    let text = std::fs::read_to_string(path).map_err(|e| DetectError::ClassNames {
        path: path.to_path_buf(),
        detail: e.to_string(),
    })?;
    let mut names: Vec<String> = text.lines().map(|l| l.trim().to_string()).collect();
    while names.last().is_some_and(String::is_empty) {
        names.pop();
    }
    if names.is_empty() {
        return Err(DetectError::ClassNames {
            path: path.to_path_buf(),
            detail: "no class names in the file".into(),
        });
    }
    if let Some(i) = names.iter().position(String::is_empty) {
        return Err(DetectError::ClassNames {
            path: path.to_path_buf(),
            detail: format!("line {} is blank between names", i + 1),
        });
    }
    Ok(names)
}
