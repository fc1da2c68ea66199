//! The ONNX Runtime detector: one session for all frames, pre-processing, decoding, NMS,
//! class filter and region of interest.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use image::RgbImage;
use ort::session::Session;
use ort::session::builder::GraphOptimizationLevel;
use ort::value::{TensorElementType, TensorRef, ValueType};
use trajx_core::{BBox, CameraDetection, DetectionFrame, ObjectClass, SensorId, Timestamp};

use crate::config::{DetectorConfig, ExecutionProvider, load_class_names};
use crate::decode::{Candidate, DecodeParams, OutputTensor, decode};
use crate::error::DetectError;
use crate::nms::{Polygon, nms};
use crate::preprocess::{InputTransform, Preprocessor};
use crate::source::FrameImage;
use crate::yuv::Yuv420Image;

/// One detection with the model's own class index, in original-image pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// The box, original-image pixels, clipped to the image.
    pub bbox: BBox,
    /// Index into the model's class list.
    pub class_id: usize,
    /// The trajx class ([`ObjectClass::Unknown`] for non-vehicle classes that were kept).
    pub class: ObjectClass,
    /// Confidence in `[0, 1]`.
    pub score: f64,
}

/// The class names in the model's `names` metadata ([`crate::config::parse_names_metadata`]).
fn model_class_names(session: &Session, model: &Path) -> Result<Vec<String>, DetectError> {
    let err = |detail: String| DetectError::ClassNames {
        path: model.to_path_buf(),
        detail,
    };
    let metadata = session
        .metadata()
        .map_err(|e| err(format!("cannot read the model's metadata: {e}")))?;
    let text = metadata.custom("names").ok_or_else(|| {
        err(
            "the model carries no `names` metadata (Ultralytics exports do): give a class \
             names file"
                .into(),
        )
    })?;
    crate::config::parse_names_metadata(&text)
        .map_err(|e| err(format!("the model's `names` metadata: {e}")))
}

/// The file name ONNX Runtime's shared library has beside an installed executable.
pub const ORT_DYLIB_NAME: &str = "libonnxruntime.so";

/// The ONNX Runtime shared library to load: the config's, else `$ORT_DYLIB_PATH` (which
/// `make` exports for the one `make setup` fetched), else [`ORT_DYLIB_NAME`] beside the running
/// executable. Never a path of the build machine's source tree.
///
/// # Errors
/// [`DetectError::RuntimeMissing`] when the chosen file does not exist.
pub fn resolve_ort_dylib(configured: Option<&Path>) -> Result<PathBuf, DetectError> {
    let path = configured.map(Path::to_path_buf).or_else(|| {
        std::env::var_os("ORT_DYLIB_PATH")
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    });
    let path = path.unwrap_or_else(|| {
        std::env::current_exe()
            .ok()
            .and_then(|exe| exe.parent().map(|dir| dir.join(ORT_DYLIB_NAME)))
            .unwrap_or_else(|| PathBuf::from(ORT_DYLIB_NAME))
    });
    if path.is_file() {
        Ok(path)
    } else {
        Err(DetectError::RuntimeMissing {
            reason: format!("{} does not exist", path.display()),
            path: Some(path),
        })
    }
}

/// The process-wide ONNX Runtime environment (ONNX Runtime allows one per process).
static ENVIRONMENT: Mutex<Option<ort::environment::Environment>> = Mutex::new(None);

/// Loads ONNX Runtime from `path` and returns the process's environment, creating it on first
/// use. The library is loaded once per process: later calls with another path keep the first
/// library. A failed attempt is not remembered, so it can be retried after fixing the set-up.
fn init_runtime(path: &Path) -> Result<ort::environment::Environment, DetectError> {
    let mut guard = ENVIRONMENT
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    if let Some(env) = guard.as_ref() {
        return Ok(env.clone());
    }
    let load_err = |detail: String| DetectError::RuntimeLoad {
        path: path.to_path_buf(),
        detail,
    };
    let env = ort::init_from(path)
        .map_err(|e| load_err(e.to_string()))?
        .with_name("trajx-detect")
        .build()
        .map_err(|e| load_err(e.to_string()))?;
    *guard = Some(env.clone());
    Ok(env)
}

fn provider_dispatch(
    p: ExecutionProvider,
) -> Result<ort::ep::ExecutionProviderDispatch, DetectError> {
    match p {
        ExecutionProvider::Cpu => Ok(ort::ep::CPU::default().build()),
        #[cfg(feature = "cuda")]
        ExecutionProvider::Cuda { device_id } => {
            Ok(ort::ep::CUDA::default().with_device_id(device_id).build())
        }
        #[cfg(not(feature = "cuda"))]
        ExecutionProvider::Cuda { .. } => Err(DetectError::ProviderNotCompiled {
            provider: "CUDA",
            feature: "cuda",
        }),
        #[cfg(feature = "tensorrt")]
        ExecutionProvider::TensorRt { device_id, fp16 } => Ok(ort::ep::TensorRT::default()
            .with_device_id(device_id)
            .with_fp16(fp16)
            .build()),
        #[cfg(not(feature = "tensorrt"))]
        ExecutionProvider::TensorRt { .. } => Err(DetectError::ProviderNotCompiled {
            provider: "TensorRT",
            feature: "tensorrt",
        }),
    }
}

/// The model-input `[width, height]`: the config's, else the model's static `[1, 3, H, W]`.
fn input_size(
    config: &DetectorConfig,
    shape: &[i64],
    elem: Option<TensorElementType>,
) -> Result<[usize; 2], DetectError> {
    if elem != Some(TensorElementType::Float32) {
        return Err(DetectError::ModelInput {
            detail: format!("input element type {elem:?}, need float32"),
        });
    }
    let [n, c, h, w] = shape[..] else {
        return Err(DetectError::ModelInput {
            detail: format!("input shape {shape:?}, need [1, 3, H, W]"),
        });
    };
    if !(n == 1 || n < 0) || !(c == 3 || c < 0) {
        return Err(DetectError::ModelInput {
            detail: format!("input shape {shape:?}, need batch 1 and 3 colour planes"),
        });
    }
    if let Some([cw, ch]) = config.input.size_px {
        let fits = |model: i64, ours: u32| model < 0 || model == i64::from(ours);
        if !fits(w, cw) || !fits(h, ch) {
            return Err(DetectError::Config {
                field: "input.size_px",
                detail: format!("{cw}x{ch} does not fit the model's input shape {shape:?}"),
            });
        }
        return Ok([cw as usize, ch as usize]);
    }
    match (usize::try_from(w), usize::try_from(h)) {
        (Ok(w), Ok(h)) if w > 0 && h > 0 => Ok([w, h]),
        _ => Err(DetectError::Config {
            field: "input.size_px",
            detail: format!("the model's input shape {shape:?} is dynamic: set the input size"),
        }),
    }
}

/// A YOLO-family detector on ONNX Runtime. Build once, then call [`Detector::detect`] per frame;
/// the session and all buffers are reused.
pub struct Detector {
    config: DetectorConfig,
    session: Session,
    input_name: String,
    input_size_px: [usize; 2],
    class_names: Vec<String>,
    classes: Vec<ObjectClass>,
    keep_class: Vec<bool>,
    roi: Option<Polygon>,
    pre: Preprocessor,
    input: Vec<f32>,
    outputs: Vec<(Vec<i64>, Vec<f32>)>,
}

impl std::fmt::Debug for Detector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Detector")
            .field("model", &self.config.model_path)
            .field("format", &self.config.format)
            .field("input_size_px", &self.input_size_px)
            .field("classes", &self.class_names.len())
            .finish_non_exhaustive()
    }
}

impl Detector {
    /// Loads ONNX Runtime and the model, checks the model's input and output against the
    /// config, and runs the warm-up.
    ///
    /// # Errors
    /// [`DetectError::RuntimeMissing`] / [`DetectError::RuntimeLoad`] when ONNX Runtime is not
    /// usable, [`DetectError::ModelLoad`], [`DetectError::ClassNames`], [`DetectError::Config`],
    /// [`DetectError::ModelInput`], [`DetectError::ProviderNotCompiled`], and
    /// [`DetectError::OutputShape`] when the warm-up output does not fit the decoder (also when
    /// `warmup_runs` is 0: one run is always made to check it).
    pub fn new(config: DetectorConfig) -> Result<Self, DetectError> {
        config.validate()?;
        let dylib = resolve_ort_dylib(config.ort_dylib_path.as_deref())?;
        let env = init_runtime(&dylib)?;
        if !config.model_path.is_file() {
            return Err(DetectError::ModelLoad {
                path: config.model_path.clone(),
                detail: "no such file".into(),
            });
        }
        let providers = config
            .execution_providers
            .iter()
            .map(|p| provider_dispatch(*p))
            .collect::<Result<Vec<_>, _>>()?;
        let model_err = |detail: String| DetectError::ModelLoad {
            path: config.model_path.clone(),
            detail,
        };
        let mut builder = Session::builder(&env)
            .map_err(|e| model_err(e.to_string()))?
            .with_optimization_level(GraphOptimizationLevel::All)
            .map_err(|e| model_err(e.to_string()))?
            .with_intra_threads(config.intra_op_threads)
            .map_err(|e| model_err(e.to_string()))?;
        if !providers.is_empty() {
            builder = builder
                .with_execution_providers(providers)
                .map_err(|e| model_err(e.to_string()))?;
        }
        let session = builder
            .commit_from_file(&config.model_path)
            .map_err(|e| model_err(e.to_string()))?;
        let [model_input] = session.inputs() else {
            return Err(DetectError::ModelInput {
                detail: format!("the model has {} inputs, need 1", session.inputs().len()),
            });
        };
        let class_names = match &config.class_names_path {
            Some(path) => load_class_names(path)?,
            None => model_class_names(&session, &config.model_path)?,
        };
        let input_name = model_input.name().to_string();
        let (shape, elem) = match model_input.dtype() {
            ValueType::Tensor { ty, shape, .. } => (shape.to_vec(), Some(*ty)),
            other => {
                return Err(DetectError::ModelInput {
                    detail: format!("input is {other:?}, need a tensor"),
                });
            }
        };
        let input_size_px = input_size(&config, &shape, elem)?;
        let classes: Vec<ObjectClass> = class_names
            .iter()
            .map(|n| ObjectClass::from_name(n))
            .collect();
        let keep_class: Vec<bool> = match &config.keep_classes {
            None => vec![true; class_names.len()],
            Some(keep) => class_names
                .iter()
                .map(|n| keep.iter().any(|k| k.trim().eq_ignore_ascii_case(n)))
                .collect(),
        };
        if !keep_class.iter().any(|k| *k) {
            return Err(DetectError::Config {
                field: "keep_classes",
                detail: format!("none of {:?} is a class of the model", config.keep_classes),
            });
        }
        let pre = Preprocessor::new(&config.input, input_size_px);
        let input = vec![0.0; pre.tensor_len()];
        let roi = config.roi_px.clone().map(Polygon::new);
        let mut detector = Self {
            config,
            session,
            input_name,
            input_size_px,
            class_names,
            classes,
            keep_class,
            roi,
            pre,
            input,
            outputs: Vec::new(),
        };
        for _ in 0..detector.config.warmup_runs.max(1) {
            detector.infer()?;
        }
        // Check the output layout once, on the warm-up output.
        detector.decode_outputs(&mut Vec::new())?;
        tracing::info!(
            model = %detector.config.model_path.display(),
            runtime = %dylib.display(),
            input_w = input_size_px[0],
            input_h = input_size_px[1],
            classes = detector.class_names.len(),
            "detector ready"
        );
        Ok(detector)
    }

    /// The configuration it was built with.
    #[must_use]
    pub fn config(&self) -> &DetectorConfig {
        &self.config
    }

    /// The model's class names, in class-index order.
    #[must_use]
    pub fn class_names(&self) -> &[String] {
        &self.class_names
    }

    /// Model input `[width, height]`, pixels.
    #[must_use]
    pub fn input_size_px(&self) -> [usize; 2] {
        self.input_size_px
    }

    /// Shapes of the model outputs of the last inference.
    #[must_use]
    pub fn output_shapes(&self) -> Vec<Vec<i64>> {
        self.outputs.iter().map(|(s, _)| s.clone()).collect()
    }

    /// Detects on one frame and wraps the vehicles as the camera record of the frame.
    ///
    /// # Errors
    /// As [`Detector::detect_image`].
    pub fn detect(
        &mut self,
        image: &RgbImage,
        t: Timestamp,
        sensor: SensorId,
    ) -> Result<DetectionFrame, DetectError> {
        let detections = self.detect_image(image)?;
        Ok(Self::record(detections, t, sensor))
    }

    /// [`Detector::detect`] for a YUV 4:2:0 frame ([`Detector::detect_yuv420_image`]).
    ///
    /// # Errors
    /// As [`Detector::detect_image`].
    pub fn detect_yuv420(
        &mut self,
        image: &Yuv420Image,
        t: Timestamp,
        sensor: SensorId,
    ) -> Result<DetectionFrame, DetectError> {
        let detections = self.detect_yuv420_image(image)?;
        Ok(Self::record(detections, t, sensor))
    }

    /// The vehicles of one frame as its camera record.
    fn record(detections: Vec<Detection>, t: Timestamp, sensor: SensorId) -> DetectionFrame {
        let detections = detections
            .into_iter()
            .map(|d| CameraDetection {
                t,
                sensor,
                bbox: d.bbox,
                class: d.class,
                score: d.score,
            })
            .collect();
        DetectionFrame {
            t,
            sensor,
            detections,
        }
    }

    /// Detects on a frame of a [`crate::source::FrameSource`], stamped with its capture time.
    ///
    /// # Errors
    /// As [`Detector::detect_image`].
    pub fn detect_frame(
        &mut self,
        frame: &crate::source::Frame,
        sensor: SensorId,
    ) -> Result<DetectionFrame, DetectError> {
        match &frame.image {
            FrameImage::Rgb(image) => self.detect(image, frame.t, sensor),
            FrameImage::Yuv420(image) => self.detect_yuv420(image, frame.t, sensor),
        }
    }

    /// [`Detector::detect_frame`] with each detection's class index into
    /// [`Detector::class_names`] (what a file that names every class of the model needs).
    ///
    /// # Errors
    /// As [`Detector::detect_image`].
    pub fn detect_frame_detections(
        &mut self,
        frame: &crate::source::Frame,
    ) -> Result<Vec<Detection>, DetectError> {
        match &frame.image {
            FrameImage::Rgb(image) => self.detect_image(image),
            FrameImage::Yuv420(image) => self.detect_yuv420_image(image),
        }
    }

    /// Detects on one frame: pre-processing, inference, post-processing. Boxes are in the
    /// image's pixels, best first.
    ///
    /// # Errors
    /// [`DetectError::EmptyFrame`], [`DetectError::Inference`], [`DetectError::OutputShape`].
    pub fn detect_image(&mut self, image: &RgbImage) -> Result<Vec<Detection>, DetectError> {
        let transform = self.preprocess(image)?;
        self.infer()?;
        self.postprocess(&transform)
    }

    /// [`Detector::detect_image`] for a YUV 4:2:0 frame: its planes are resized before they
    /// are converted to RGB ([`Preprocessor::run_yuv420`]).
    ///
    /// # Errors
    /// As [`Detector::detect_image`].
    pub fn detect_yuv420_image(
        &mut self,
        image: &Yuv420Image,
    ) -> Result<Vec<Detection>, DetectError> {
        let transform = self.preprocess_yuv420(image)?;
        self.infer()?;
        self.postprocess(&transform)
    }

    /// Stage 1 for a YUV 4:2:0 frame ([`Preprocessor::run_yuv420`]).
    ///
    /// # Errors
    /// [`DetectError::EmptyFrame`] for a frame without pixels.
    pub fn preprocess_yuv420(
        &mut self,
        image: &Yuv420Image,
    ) -> Result<InputTransform, DetectError> {
        if image.width() == 0 || image.height() == 0 {
            return Err(DetectError::EmptyFrame {
                width_px: image.width(),
                height_px: image.height(),
            });
        }
        Ok(self.pre.run_yuv420(image, &mut self.input))
    }

    /// Stage 1: fills the input tensor from `image` (exposed so benchmarks can time it apart).
    ///
    /// # Errors
    /// [`DetectError::EmptyFrame`] for an image without pixels.
    pub fn preprocess(&mut self, image: &RgbImage) -> Result<InputTransform, DetectError> {
        if image.width() == 0 || image.height() == 0 {
            return Err(DetectError::EmptyFrame {
                width_px: image.width(),
                height_px: image.height(),
            });
        }
        Ok(self.pre.run(image, &mut self.input))
    }

    /// Stage 2: runs the model on the current input tensor and keeps a copy of its outputs.
    ///
    /// # Errors
    /// [`DetectError::Inference`] when ONNX Runtime fails or an output is not float32.
    pub fn infer(&mut self) -> Result<(), DetectError> {
        let err = |e: ort::Error| DetectError::Inference {
            detail: e.to_string(),
        };
        let [w, h] = self.input_size_px;
        let tensor =
            TensorRef::from_array_view(([1usize, 3, h, w], self.input.as_slice())).map_err(err)?;
        let results = self
            .session
            .run(ort::inputs![self.input_name.as_str() => tensor])
            .map_err(err)?;
        self.outputs.resize_with(results.len(), Default::default);
        for ((_, value), (shape_buf, data_buf)) in results.iter().zip(self.outputs.iter_mut()) {
            let (shape, data) = value.try_extract_tensor::<f32>().map_err(err)?;
            shape_buf.clear();
            shape_buf.extend_from_slice(shape);
            data_buf.clear();
            data_buf.extend_from_slice(data);
        }
        Ok(())
    }

    fn decode_outputs(&self, out: &mut Vec<Candidate>) -> Result<(), DetectError> {
        let views: Vec<OutputTensor<'_>> = self
            .outputs
            .iter()
            .map(|(s, d)| OutputTensor { shape: s, data: d })
            .collect();
        let params = DecodeParams {
            num_classes: self.class_names.len(),
            input_size_px: self.input_size_px,
            score_threshold: self.config.score_threshold,
            keep_class: &self.keep_class,
        };
        decode(self.config.format, &views, &params, out)
    }

    /// Stage 3: decodes the last outputs, applies NMS, maps boxes back through `transform`,
    /// clips them to the image and applies the region of interest.
    ///
    /// # Errors
    /// [`DetectError::OutputShape`] when the outputs do not fit the decoder.
    pub fn postprocess(&self, transform: &InputTransform) -> Result<Vec<Detection>, DetectError> {
        let mut candidates = Vec::new();
        self.decode_outputs(&mut candidates)?;
        let kept = nms(
            candidates,
            self.config.nms_iou_threshold,
            self.config.nms_mode,
            self.config.max_candidates,
            self.config.max_detections,
        );
        let w = f64::from(transform.original_width_px);
        let h = f64::from(transform.original_height_px);
        let mut out = Vec::with_capacity(kept.len());
        for c in kept {
            let [x0, y0] = transform.to_original(c.box_px[0], c.box_px[1]);
            let [x1, y1] = transform.to_original(c.box_px[2], c.box_px[3]);
            let Ok(bbox) = BBox::new(
                x0.clamp(0.0, w),
                y0.clamp(0.0, h),
                x1.clamp(0.0, w),
                y1.clamp(0.0, h),
            ) else {
                // NaN from the model, or a box entirely outside the image after clipping.
                tracing::debug!(?c, "dropping degenerate box");
                continue;
            };
            if let Some(roi) = &self.roi
                && !roi.contains(bbox.bottom_centre_px())
            {
                continue;
            }
            out.push(Detection {
                bbox,
                class_id: c.class_id,
                class: self.classes[c.class_id],
                score: c.score,
            });
        }
        Ok(out)
    }
}
