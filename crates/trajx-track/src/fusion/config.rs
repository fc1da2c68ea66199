//! The tracker's configuration: which sensors it uses and its tuning constants, with units
//! and the paper's defaults.

use serde::{Deserialize, Serialize};

use super::validate::MAX_ABS_VALUE;
use crate::TrackError;
use crate::error::{check_positive, check_range};
use crate::kalman::CvModel;

/// Which sensors the tracker uses (paper Table I compares the three).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SensorMode {
    /// Camera and radar.
    #[default]
    Fused,
    /// Camera frames only; radar frames only advance time.
    CameraOnly,
    /// Radar frames only; camera frames only advance time.
    RadarOnly,
}

/// Parameters of the [`FusionTracker`](super::FusionTracker), with units; defaults follow the paper where it gives a
/// value and are documented choices where it does not.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FusionConfig {
    /// Which sensors to use.
    pub mode: SensorMode,
    /// The motion model (process noise).
    pub model: CvModel,
    /// A track no measurement updated for longer than this finishes, seconds (paper: 0.5 s).
    pub keep_alive_secs: f64,
    /// Updates before a tentative track is confirmed (default 3).
    pub confirm_hits: usize,
    /// Camera detections scoring below this are ignored, `[0, 1]` (default 0.27, OTVision).
    pub sigma_l: f64,
    /// A reported track's best score must reach this, `[0, 1]` (default 0.42, OTVision).
    pub sigma_h: f64,
    /// A reported track needs at least this many updates (default 5, OTVision).
    pub t_min: usize,
    /// Minimum IoU with a fresh box of the track, `[0, 1]` (default 0.3).
    pub sigma_iou: f64,
    /// A track's last box counts as fresh for the IoU gate up to this age, seconds
    /// (default 0.1 s: two or three camera frames).
    pub box_max_age_secs: f64,
    /// Weight of the IoU term in the camera cost, `[0, 1]` (default 0.5).
    pub iou_weight: f64,
    /// An unmatched camera detection whose box overlaps a matched detection of the same frame
    /// with at least this IoU is a double detection and starts no track, `[0, 1]` (default
    /// 0.7; 1 disables it for all but identical boxes).
    pub duplicate_iou: f64,
    /// Gate on the squared Mahalanobis distance of a camera position innovation (2 degrees of
    /// freedom; default 13.8, the 99.9 % quantile of chi^2(2)).
    pub camera_gate_chi2: f64,
    /// Standard deviation of the registration error between sensors, metres (default 0.5 m):
    /// the disagreement of two sensors about where the same vehicle is that neither
    /// measurement covariance describes (the relative calibration of the camera's homography
    /// and the radar's mount, each sensor's time-correlated errors, the footpoint's and the
    /// radar reference point's offsets from the front centre). It is added isotropically to the
    /// innovation covariance when a camera measurement is gated against a track whose position
    /// is not that camera's alone: a track a radar has updated (a fused track, a track seen
    /// only by radar so far) or whose last box is another camera's. Tracks of this camera
    /// alone are gated as before, so camera-only tracking is unchanged. It is used for the
    /// gate and the cost only, never in the update. 0 disables it. The white-noise measurement models average the sensors'
    /// time-correlated errors down, so a fused track's covariance (lateral std under 0.1 m)
    /// soon claims more than either sensor knows; without this term the simulator's lateral
    /// camera-radar offsets of 0.2-0.5 m failed the 99.9 % gate and each such camera detection
    /// started a duplicate track beside the radar's.
    pub cross_sensor_std_m: f64,
    /// Gate on the squared Mahalanobis distance of a radar position + velocity innovation
    /// (4 degrees of freedom; default 18.5, the 99.9 % quantile of chi^2(4)).
    pub radar_gate_chi2: f64,
    /// Gate of the radar's second association stage, on the squared Mahalanobis distance of
    /// the position innovation alone (2 degrees of freedom; default 13.8, the 99.9 % quantile
    /// of chi^2(2)); 0 disables the stage. Radar measurements left unmatched by the
    /// position + velocity gate are matched (Hungarian again) to *confirmed* tracks no radar
    /// measurement of the cycle updated, by position, with [`Self::cross_sensor_std_m`] added
    /// when a camera has updated the track, before any of them may start a track. A camera's
    /// position-only updates at 25 Hz can pull a fused track's velocity several m/s off
    /// (lateral jumps of a truck's box when its class or heading correction flips), so that
    /// the next radar cycle of the same vehicle fails the velocity part of the gate; the
    /// second stage lets the radar correct the velocity instead of starting a duplicate
    /// track beside it.
    pub radar_position_gate_chi2: f64,
    /// Whether a radar frame's measurements go first to the confirmed tracks the radar
    /// currently feeds (a radar update within [`Self::keep_alive_secs`]), then to the other
    /// confirmed tracks (default; see the module docs of [`super::FusionTracker`], "Confirmed
    /// tracks first"). Off only to show what it guards against.
    pub radar_fed_first: bool,
    /// Standard deviation of the unknown velocity of a track started by a camera, m/s
    /// (default 20 m/s: covers highway speeds around a zero prior).
    pub initial_speed_std_mps: f64,
    /// How far a frame may be older than the newest frame before it is an error, seconds
    /// (default 0.1 s).
    pub time_tolerance_secs: f64,
    /// Added (squared) to the diagonal of every position covariance, metres (default 0.01 m).
    pub min_measurement_std_m: f64,
    /// Added (squared) to the diagonal of every radar velocity covariance, m/s (default 0.01).
    pub min_velocity_std_mps: f64,
    /// Range at which a measurement's weight in the live dimension estimates halves, metres
    /// (default 50 m; the final estimate uses [`crate::FinaliseConfig`]).
    pub range_half_weight_m: f64,
    /// Track-to-track merge (see the module docs of [`super::FusionTracker`]): two confirmed
    /// live tracks, one currently fed by the camera alone and one by the radar alone, whose
    /// positions (predicted to the frame time) stay within [`Self::merge_along_m`] along and
    /// [`Self::merge_across_m`] across the radar-fed track's direction of travel, with speeds
    /// within [`Self::merge_speed_mps`], for this many consecutive frames (camera frames and
    /// radar cycles, not late) are one vehicle: the younger track is dropped, the older one
    /// continues. Default 25 (about 0.55 s at 25 Hz camera + 20 Hz radar); 0 disables it.
    pub merge_frames: usize,
    /// Along-track gate of the merge, metres (default 6 m: the camera's range error of a truck
    /// at 160 m, about 4 m, plus margin; less than the centre distance of two vehicles queued
    /// in one lane, about 7 m, which moreover are both seen by both sensors).
    pub merge_along_m: f64,
    /// Across-track gate of the merge, metres (default 1 m: well under half a lane width).
    pub merge_across_m: f64,
    /// Gate of the merge on the difference of the two tracks' velocity vectors, m/s (default
    /// 5 m/s: a camera-fed track's velocity comes from position updates alone).
    pub merge_speed_mps: f64,
}

impl Default for FusionConfig {
    fn default() -> Self {
        Self {
            mode: SensorMode::Fused,
            model: CvModel::default(),
            keep_alive_secs: 0.5,
            confirm_hits: 3,
            sigma_l: 0.27,
            sigma_h: 0.42,
            t_min: 5,
            sigma_iou: 0.3,
            box_max_age_secs: 0.1,
            iou_weight: 0.5,
            duplicate_iou: 0.7,
            camera_gate_chi2: 13.8,
            radar_gate_chi2: 18.5,
            radar_position_gate_chi2: 13.8,
            radar_fed_first: true,
            cross_sensor_std_m: 0.5,
            initial_speed_std_mps: 20.0,
            time_tolerance_secs: 0.1,
            min_measurement_std_m: 0.01,
            min_velocity_std_mps: 0.01,
            range_half_weight_m: 50.0,
            merge_frames: 25,
            merge_along_m: 6.0,
            merge_across_m: 1.0,
            merge_speed_mps: 5.0,
        }
    }
}

impl FusionConfig {
    /// Checks every field.
    ///
    /// # Errors
    /// [`TrackError::InvalidConfig`] naming the first bad field.
    pub fn validate(&self) -> Result<(), TrackError> {
        self.model.validate()?;
        check_positive("keep_alive_secs", self.keep_alive_secs)?;
        if self.confirm_hits == 0 {
            return Err(TrackError::InvalidConfig {
                field: "confirm_hits",
                value: 0.0,
                reason: "must be at least 1",
            });
        }
        check_range("sigma_l", self.sigma_l, 0.0, 1.0, "must lie in [0, 1]")?;
        check_range("sigma_h", self.sigma_h, 0.0, 1.0, "must lie in [0, 1]")?;
        check_range("sigma_iou", self.sigma_iou, 0.0, 1.0, "must lie in [0, 1]")?;
        check_range(
            "box_max_age_secs",
            self.box_max_age_secs,
            0.0,
            f64::MAX,
            "must be finite and >= 0",
        )?;
        check_range(
            "iou_weight",
            self.iou_weight,
            0.0,
            1.0,
            "must lie in [0, 1]",
        )?;
        check_positive("camera_gate_chi2", self.camera_gate_chi2)?;
        check_positive("radar_gate_chi2", self.radar_gate_chi2)?;
        check_range(
            "radar_position_gate_chi2",
            self.radar_position_gate_chi2,
            0.0,
            f64::MAX,
            "must be finite and >= 0",
        )?;
        check_range(
            "cross_sensor_std_m",
            self.cross_sensor_std_m,
            0.0,
            MAX_ABS_VALUE,
            "must be finite and >= 0",
        )?;
        check_positive("initial_speed_std_mps", self.initial_speed_std_mps)?;
        check_range(
            "time_tolerance_secs",
            self.time_tolerance_secs,
            0.0,
            f64::MAX,
            "must be finite and >= 0",
        )?;
        check_positive("min_measurement_std_m", self.min_measurement_std_m)?;
        check_positive("min_velocity_std_mps", self.min_velocity_std_mps)?;
        check_positive("range_half_weight_m", self.range_half_weight_m)?;
        check_positive("merge_along_m", self.merge_along_m)?;
        check_positive("merge_across_m", self.merge_across_m)?;
        check_positive("merge_speed_mps", self.merge_speed_mps)?;
        Ok(())
    }
}
