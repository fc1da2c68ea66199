//! De-biasing (paper V): the mean error against reference distance, saved as a JSON file and
//! applied to trajectories.
//!
//! The evaluation's error is reference minus measurement, so a measurement is corrected by
//! adding the bias: `p_corrected = p_measured + mu(p_er, d)`. When applying a profile there is
//! no reference, so `d` is the measured point's own range from the Setup origin (it differs from
//! the reference range by the position error, a fraction of a metre against a profile that
//! changes slowly with distance). Between grid distances the bias is interpolated linearly;
//! outside the profile's covered range the point is left as it is unless
//! [`Extrapolation::Clamp`] is chosen. Heading is corrected by its own bias (degrees in the
//! profile).

use std::path::Path;

use serde::{Deserialize, Serialize};
use trajx_core::Trajectory;

use crate::eval::{EvalReport, Mode, Quantity};
use crate::reference::wrap_pi;

/// De-biasing failures.
#[derive(Debug, thiserror::Error)]
pub enum DebiasError {
    /// The file could not be read or written.
    #[error("bias profile file {path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not a bias profile.
    #[error("bias profile file {path} is not valid: {detail}")]
    Format {
        /// The file.
        path: std::path::PathBuf,
        /// The parser's message.
        detail: String,
    },
    /// The report has no results for the mode.
    #[error("the evaluation report has no {mode:?} results")]
    NoSuchMode {
        /// The mode asked for.
        mode: Mode,
    },
}

/// What to do beyond the profile's distances.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Extrapolation {
    /// Leave points outside the covered range unchanged (the bias there is unknown).
    #[default]
    None,
    /// Use the nearest end's bias.
    Clamp,
}

/// The mean error of each quantity against distance for one mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BiasProfile {
    /// The mode it was measured for.
    pub mode: Mode,
    /// Grid distances, metres.
    pub distances_m: Vec<f64>,
    /// Bias per distance of `x` (m), `y` (m), `vx` (m/s), `vy` (m/s), heading (deg), in
    /// [`Quantity::ALL`] order; `None` where no run covered the distance.
    pub bias: Vec<Vec<Option<f64>>>,
    /// Runs it was averaged over.
    pub runs: usize,
    /// Beyond the covered range.
    pub extrapolation: Extrapolation,
}

impl BiasProfile {
    /// The profile of `mode` from an evaluation (eq. 2 per distance).
    ///
    /// # Errors
    /// [`DebiasError::NoSuchMode`] when the report has no such mode.
    pub fn from_report(report: &EvalReport, mode: Mode) -> Result<Self, DebiasError> {
        let m = report
            .modes
            .get(&mode)
            .ok_or(DebiasError::NoSuchMode { mode })?;
        Ok(Self {
            mode,
            distances_m: report.distances_m.clone(),
            bias: m.profiles.iter().map(|p| p.mean.clone()).collect(),
            runs: m.runs_associated,
            extrapolation: Extrapolation::None,
        })
    }

    /// A copy smoothed by a centred moving average over `half_window_m` metres on each side
    /// (distances without data are skipped). The per-distance means of a handful of runs are
    /// noisy; a profile meant to correct other data should be smooth.
    #[must_use]
    pub fn smoothed(&self, half_window_m: f64) -> Self {
        let mut out = self.clone();
        for (col, src) in out.bias.iter_mut().zip(&self.bias) {
            for (k, v) in col.iter_mut().enumerate() {
                if v.is_none() {
                    continue;
                }
                let dk = self.distances_m[k];
                let vals: Vec<f64> = self
                    .distances_m
                    .iter()
                    .zip(src)
                    .filter(|(d, _)| (**d - dk).abs() <= half_window_m)
                    .filter_map(|(_, b)| *b)
                    .collect();
                if !vals.is_empty() {
                    *v = Some(vals.iter().sum::<f64>() / vals.len() as f64);
                }
            }
        }
        out
    }

    /// The bias of `q` at range `d_m`, linearly interpolated between the covered distances.
    #[must_use]
    pub fn bias_at(&self, q: Quantity, d_m: f64) -> Option<f64> {
        let col = self.bias.get(q.index())?;
        let pts: Vec<(f64, f64)> = self
            .distances_m
            .iter()
            .zip(col)
            .filter_map(|(&d, b)| b.map(|b| (d, b)))
            .collect();
        let (first, last) = (pts.first()?, pts.last()?);
        if d_m <= first.0 {
            return (d_m == first.0 || self.extrapolation == Extrapolation::Clamp)
                .then_some(first.1);
        }
        if d_m >= last.0 {
            return (d_m == last.0 || self.extrapolation == Extrapolation::Clamp).then_some(last.1);
        }
        let i = pts.partition_point(|p| p.0 <= d_m);
        let (a, b) = (pts[i - 1], pts[i]);
        Some(a.1 + (b.1 - a.1) * (d_m - a.0) / (b.0 - a.0))
    }

    /// A copy of `traj` with every sample corrected by the bias at its range (module docs).
    #[must_use]
    pub fn apply(&self, traj: &Trajectory) -> Trajectory {
        let mut out = traj.clone();
        for p in &mut out.points {
            let d = p.position_m[0].hypot(p.position_m[1]);
            if let Some(b) = self.bias_at(Quantity::X, d) {
                p.position_m[0] += b;
            }
            if let Some(b) = self.bias_at(Quantity::Y, d) {
                p.position_m[1] += b;
            }
            if let Some(b) = self.bias_at(Quantity::Vx, d) {
                p.velocity_mps[0] += b;
            }
            if let Some(b) = self.bias_at(Quantity::Vy, d) {
                p.velocity_mps[1] += b;
            }
            if let Some(b) = self.bias_at(Quantity::Heading, d) {
                p.heading_rad = wrap_pi(p.heading_rad + b.to_radians());
            }
        }
        out
    }

    /// The profile as pretty JSON.
    #[must_use]
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"))
    }

    /// Writes the profile as JSON.
    ///
    /// # Errors
    /// [`DebiasError::Io`] when the file cannot be written.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), DebiasError> {
        let path = path.as_ref();
        std::fs::write(path, self.to_json()).map_err(|source| DebiasError::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Reads a profile written by [`BiasProfile::save`].
    ///
    /// # Errors
    /// [`DebiasError::Io`] when unreadable, [`DebiasError::Format`] when not a profile.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, DebiasError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| DebiasError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let p: Self = serde_json::from_str(&text).map_err(|e| DebiasError::Format {
            path: path.to_path_buf(),
            detail: e.to_string(),
        })?;
        if p.bias.len() != Quantity::ALL.len()
            || p.bias.iter().any(|c| c.len() != p.distances_m.len())
        {
            return Err(DebiasError::Format {
                path: path.to_path_buf(),
                detail: format!(
                    "expected {} bias columns of {} values",
                    Quantity::ALL.len(),
                    p.distances_m.len()
                ),
            });
        }
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_and_respects_extrapolation() {
        let mut p = BiasProfile {
            mode: Mode::Fused,
            distances_m: vec![35.0, 36.0, 37.0],
            bias: vec![vec![Some(0.0), Some(1.0), None]; 5],
            runs: 1,
            extrapolation: Extrapolation::None,
        };
        assert_eq!(p.bias_at(Quantity::X, 35.5), Some(0.5));
        assert_eq!(p.bias_at(Quantity::X, 36.0), Some(1.0));
        assert_eq!(p.bias_at(Quantity::X, 36.5), None);
        assert_eq!(p.bias_at(Quantity::X, 10.0), None);
        p.extrapolation = Extrapolation::Clamp;
        assert_eq!(p.bias_at(Quantity::X, 99.0), Some(1.0));
    }
}
