//! Calibration files: the TOML / JSON form of a camera model and ROS's `camera_info` YAML.

use serde::{Deserialize, Serialize};

use super::{CameraError, CameraModel, Distortion, Intrinsics};
use crate::frames::Pose3;

/// A camera calibration as stored in TOML or JSON files.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraCalibration {
    /// Intrinsics, distortion, image size.
    pub model: CameraModel,
    /// Extrinsics, when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_from_setup: Option<Pose3>,
    /// RMS reprojection error of the calibration that produced it, pixels, when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rms_reprojection_px: Option<f64>,
}

impl CameraCalibration {
    /// Parses TOML.
    ///
    /// # Errors
    /// [`CameraError::Parse`], or a validation error of the values.
    pub fn from_toml(text: &str) -> Result<Self, CameraError> {
        let c: Self = toml::from_str(text).map_err(|e| CameraError::Parse {
            format: "toml",
            detail: e.to_string(),
        })?;
        c.model.validate()?;
        Ok(c)
    }

    /// Writes TOML.
    ///
    /// # Errors
    /// [`CameraError::Serialize`].
    pub fn to_toml(&self) -> Result<String, CameraError> {
        toml::to_string_pretty(self).map_err(|e| CameraError::Serialize {
            format: "toml",
            detail: e.to_string(),
        })
    }

    /// Parses JSON.
    ///
    /// # Errors
    /// [`CameraError::Parse`], or a validation error of the values.
    pub fn from_json(text: &str) -> Result<Self, CameraError> {
        let c: Self = serde_json::from_str(text).map_err(|e| CameraError::Parse {
            format: "json",
            detail: e.to_string(),
        })?;
        c.model.validate()?;
        Ok(c)
    }

    /// Writes JSON (pretty).
    ///
    /// # Errors
    /// [`CameraError::Serialize`].
    pub fn to_json(&self) -> Result<String, CameraError> {
        serde_json::to_string_pretty(self).map_err(|e| CameraError::Serialize {
            format: "json",
            detail: e.to_string(),
        })
    }

    /// Imports the ROS `camera_info` YAML layout (as written by `camera_calibration` and read by
    /// `camera_calibration_parsers`): `image_width`, `image_height`, `camera_matrix.data` (3x3
    /// row-major), `distortion_model` (`plumb_bob`, or `rational_polynomial` with
    /// `k4 = k5 = k6 = 0`), `distortion_coefficients.data` (`k1 k2 p1 p2 k3`).
    ///
    /// # Errors
    /// [`CameraError::Parse`] for malformed YAML or matrices of the wrong size,
    /// [`CameraError::Unsupported`] for skew or other distortion models.
    pub fn from_camera_info_yaml(text: &str) -> Result<Self, CameraError> {
        let info: CameraInfoYaml = serde_yaml::from_str(text).map_err(|e| CameraError::Parse {
            format: "camera_info yaml",
            detail: e.to_string(),
        })?;
        let k = &info.camera_matrix.data;
        if k.len() != 9 {
            return Err(CameraError::Parse {
                format: "camera_info yaml",
                detail: format!("camera_matrix has {} entries, expected 9", k.len()),
            });
        }
        if k[1] != 0.0 {
            return Err(CameraError::Unsupported {
                detail: format!("skew {} in camera_matrix", k[1]),
            });
        }
        let d = &info.distortion_coefficients.data;
        let model = info.distortion_model.as_deref().unwrap_or("plumb_bob");
        let coeffs = match model {
            "plumb_bob" | "rational_polynomial" => {
                if d.len() > 5 && d[5..].iter().any(|c| *c != 0.0) {
                    return Err(CameraError::Unsupported {
                        detail: format!(
                            "{model} coefficients beyond k3 are non-zero: {:?}",
                            &d[5..]
                        ),
                    });
                }
                let mut c = [0.0; 5];
                for (dst, src) in c.iter_mut().zip(d) {
                    *dst = *src;
                }
                c
            }
            other => {
                return Err(CameraError::Unsupported {
                    detail: format!("distortion_model {other}"),
                });
            }
        };
        let m = CameraModel::new(
            info.image_width,
            info.image_height,
            Intrinsics {
                fx_px: k[0],
                fy_px: k[4],
                cx_px: k[2],
                cy_px: k[5],
            },
            Distortion::from_opencv(coeffs),
        )?;
        Ok(Self {
            model: m,
            camera_from_setup: None,
            rms_reprojection_px: None,
        })
    }

    /// Writes the ROS `camera_info` YAML layout (identity rectification, projection `[K | 0]`).
    ///
    /// # Errors
    /// [`CameraError::Serialize`].
    pub fn to_camera_info_yaml(&self, camera_name: &str) -> Result<String, CameraError> {
        let k = &self.model.intrinsics;
        let info = CameraInfoYaml {
            image_width: self.model.width_px,
            image_height: self.model.height_px,
            camera_name: Some(camera_name.to_owned()),
            camera_matrix: YamlMatrix {
                rows: 3,
                cols: 3,
                data: vec![k.fx_px, 0.0, k.cx_px, 0.0, k.fy_px, k.cy_px, 0.0, 0.0, 1.0],
            },
            distortion_model: Some("plumb_bob".to_owned()),
            distortion_coefficients: YamlMatrix {
                rows: 1,
                cols: 5,
                data: self.model.distortion.to_opencv().to_vec(),
            },
            rectification_matrix: Some(YamlMatrix {
                rows: 3,
                cols: 3,
                data: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            }),
            projection_matrix: Some(YamlMatrix {
                rows: 3,
                cols: 4,
                data: vec![
                    k.fx_px, 0.0, k.cx_px, 0.0, 0.0, k.fy_px, k.cy_px, 0.0, 0.0, 0.0, 1.0, 0.0,
                ],
            }),
        };
        serde_yaml::to_string(&info).map_err(|e| CameraError::Serialize {
            format: "camera_info yaml",
            detail: e.to_string(),
        })
    }
}

#[derive(Debug, Serialize, Deserialize)]
struct YamlMatrix {
    rows: u32,
    cols: u32,
    data: Vec<f64>,
}

#[derive(Debug, Serialize, Deserialize)]
struct CameraInfoYaml {
    image_width: u32,
    image_height: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    camera_name: Option<String>,
    camera_matrix: YamlMatrix,
    #[serde(default)]
    distortion_model: Option<String>,
    distortion_coefficients: YamlMatrix,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    rectification_matrix: Option<YamlMatrix>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    projection_matrix: Option<YamlMatrix>,
}
