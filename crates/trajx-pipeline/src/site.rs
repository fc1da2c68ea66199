//! Per-sensor conversion of raw records into tracker measurements in the Setup frame.

use trajx_core::{
    BBox, CameraDetection, CameraMeasurement, DetectionFrame, ObjectClass, RadarFrame,
    RadarMeasurement, SensorId, TrackState,
};
use trajx_geometry::{
    CameraModel, FootpointModel, Homography, PixelNoise, Polygon, Pose2, UndistortConfig,
    camera_measurement_with,
};
use trajx_sensors::{RadarMount, radar_measurement};

/// A radar of the site: its id and mount pose.
#[derive(Debug, Clone, PartialEq)]
pub struct RadarSite {
    /// The radar.
    pub sensor: SensorId,
    /// Where it sits in Setup and how its objects become measurements.
    pub mount: RadarMount,
}

impl RadarSite {
    /// The frame's objects as Setup-frame measurements; objects with bad numbers are left out
    /// and counted (the second value).
    #[must_use]
    pub fn measure(&self, frame: &RadarFrame) -> (Vec<RadarMeasurement>, u64) {
        let mut rejected = 0;
        let measurements = frame
            .objects
            .iter()
            .filter_map(|o| match radar_measurement(o, &self.mount) {
                Ok(m) => Some(m),
                Err(e) => {
                    rejected += 1;
                    tracing::debug!(sensor = %self.sensor, object = o.object_id, error = %e, "radar object rejected");
                    None
                }
            })
            .collect();
        (measurements, rejected)
    }
}

/// A camera of the site: its homography, the Road-to-Setup transform, the pixel noise model and
/// the region of interest.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraSite {
    /// The camera.
    pub sensor: SensorId,
    /// Image pixels to road metres.
    pub road_from_image: Homography,
    /// Road frame to Setup frame.
    pub setup_from_road: Pose2,
    /// Pixel noise of the box edges.
    pub noise: PixelNoise,
    /// Region of interest in image pixels (footpoint inside), if any.
    pub roi: Option<Polygon>,
    /// The camera's intrinsics and lens distortion, when it has distortion: boxes are then
    /// undistorted before the homography (which must have been fitted on undistorted pixels, as
    /// [`undistort_point`] does for the survey points).
    pub model: Option<CameraModel>,
    /// Standard deviation of the footpoint model's error along the line of sight, metres
    /// (default 1.0 m). The lower box edge images whatever part of the vehicle is nearest to the
    /// camera on the road: the front tyres' contact behind a bumper overhang of 0.8-1.2 m for a
    /// car, the bumper for a truck with an underrun guard. That error is systematic per vehicle
    /// and lies along the viewing ray, so it is added to the pixel-propagated covariance along
    /// the ray from `camera_position_m`. This is the paper's "high uncertainty in x" for camera
    /// measurements (III-C), derived from geometry instead of fixed; it lets the radar carry the
    /// longitudinal position in fusion. The remaining bias is removed by de-biasing (eval).
    pub footpoint_sigma_m: f64,
    /// Where the camera stands in Setup `[x, y]`, metres (the ray origin for
    /// `footpoint_sigma_m`; default the Setup origin).
    pub camera_position_m: [f64; 2],
    /// Boxes whose lower edge lies within this many pixels of the image's bottom border are
    /// cut off by the border: their lower edge is the border, not the vehicle's footpoint, so
    /// they are dropped (needs the image size from `model`; default 2 px).
    pub border_margin_px: f64,
}

/// Adds `sigma^2` along the unit ray from `origin` to `p` to `cov`.
fn add_along_ray(cov: &mut [[f64; 2]; 2], origin: [f64; 2], p: [f64; 2], sigma_m: f64) {
    let (dx, dy) = (p[0] - origin[0], p[1] - origin[1]);
    let n = dx.hypot(dy);
    if n <= 0.0 || sigma_m <= 0.0 {
        return;
    }
    let (ux, uy) = (dx / n, dy / n);
    let v = sigma_m * sigma_m;
    cov[0][0] += v * ux * ux;
    cov[0][1] += v * ux * uy;
    cov[1][0] += v * ux * uy;
    cov[1][1] += v * uy * uy;
}

/// Undistorts one pixel with `model` (identity without a model).
///
/// # Errors
/// When the iterative undistortion does not converge.
pub fn undistort_point(
    model: Option<&CameraModel>,
    p_px: [f64; 2],
) -> Result<[f64; 2], trajx_geometry::CameraError> {
    match model {
        Some(m) if !m.distortion.is_zero() => m.undistort_pixel(p_px, &UndistortConfig::default()),
        _ => Ok(p_px),
    }
}

/// The axis-aligned box around the undistorted corners of `b`. Distortion is smooth over a
/// vehicle's box, so its corners carry the box; the bottom-edge centre, which the footpoint
/// uses, moves with the bottom corners.
fn undistort_box(model: &CameraModel, b: &BBox) -> Option<BBox> {
    let corners = [
        [b.x_min_px, b.y_min_px],
        [b.x_max_px, b.y_min_px],
        [b.x_min_px, b.y_max_px],
        [b.x_max_px, b.y_max_px],
    ];
    let mut u = [[0.0; 2]; 4];
    for (o, c) in u.iter_mut().zip(corners) {
        *o = undistort_point(Some(model), c).ok()?;
    }
    let (xs, ys): (Vec<f64>, Vec<f64>) = u.iter().map(|p| (p[0], p[1])).unzip();
    let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
    let max = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    BBox::new(min(&xs), min(&ys), max(&xs), max(&ys)).ok()
}

/// When a live track's velocity estimate is trusted as the heading of the footpoint correction
/// (paper III-B: "driving direction information from the object's history"), and how its
/// uncertainty enters the measurement.
///
/// The correction moves the footpoint sideways by about `(L / 2) sin(beta)` (`L` the vehicle
/// length, `beta` the angle between heading and line of sight): about 2.3 m per radian of
/// heading for a car, 6 m for a truck. A track's velocity is only a heading once its filter
/// has converged: a camera-only track starts with an unknown velocity (20 m/s standard
/// deviation) and, over its first frames, a heading that can be tens of degrees off. Taken as
/// exact, such a heading moved the lateral footpoint by up to 1 m from frame to frame while the
/// measurement covariance claimed 5 cm, so the next detections of the same vehicle failed the
/// camera gate and started new tracks, whose zero velocity switched the correction off again
/// (the camera-only fragmentation of the paper experiment). Therefore:
///
/// * a track gives a heading only when it is confirmed, moves faster than
///   [`Self::min_speed_mps`], and the heading's standard deviation from its velocity
///   covariance, `sqrt(g^T P_v g)` with `g = (-v_y, v_x) / |v|^2`, is at most
///   [`Self::max_heading_std_rad`]; among the tracks whose last box overlaps the detection by
///   more than [`Self::min_iou`], the best-overlapping such track is used (a fresh duplicate
///   track with no velocity yet does not switch the correction off);
/// * the heading's uncertainty is propagated: the correction is evaluated at `heading +- sigma`
///   and the half-difference `d` adds `d d^T` to the measurement covariance;
/// * the correction uses the track's class (its vote over all detections so far), not the
///   detection's, so a single car/truck confusion does not switch the aspect ratio.
///
/// Without such a track the raw bottom-edge centre is used, as the paper does by default.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingPolicy {
    /// Slowest track whose velocity means a heading, m/s (default 1 m/s).
    pub min_speed_mps: f64,
    /// Largest standard deviation of a trusted heading, radians (default 0.1 rad, about 6
    /// degrees: a car's footpoint then moves by at most about 0.23 m per standard deviation,
    /// and the first-order propagation of the correction holds to well under 1 %).
    pub max_heading_std_rad: f64,
    /// Smallest IoU of a track's last box with the detection for the track to lend its
    /// heading, `[0, 1]` (default 0.3).
    pub min_iou: f64,
}

impl Default for HeadingPolicy {
    fn default() -> Self {
        Self {
            min_speed_mps: 1.0,
            max_heading_std_rad: 0.1,
            min_iou: 0.3,
        }
    }
}

/// A heading lent by a live track for the footpoint correction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingHint {
    /// Heading in Setup, radians (counter-clockwise from `x`).
    pub heading_rad: f64,
    /// Its standard deviation, radians.
    pub heading_std_rad: f64,
    /// The track's class.
    pub class: ObjectClass,
}

impl HeadingPolicy {
    /// The heading of `state` and its standard deviation, when the policy trusts it.
    #[must_use]
    pub fn heading_of(&self, state: &TrackState) -> Option<HeadingHint> {
        if !state.confirmed {
            return None;
        }
        let [vx, vy] = state.velocity_mps;
        let speed2 = vx * vx + vy * vy;
        if !(speed2.sqrt() > self.min_speed_mps) {
            return None;
        }
        let g = [-vy / speed2, vx / speed2];
        let c = &state.covariance;
        let var = g[0] * g[0] * c[2][2] + 2.0 * g[0] * g[1] * c[2][3] + g[1] * g[1] * c[3][3];
        let std = var.max(0.0).sqrt();
        (std.is_finite() && std <= self.max_heading_std_rad).then(|| HeadingHint {
            heading_rad: vy.atan2(vx),
            heading_std_rad: std,
            class: state.class,
        })
    }

    /// The heading for `det`: that of the best-overlapping live track the policy trusts.
    #[must_use]
    pub fn hint_for(&self, det: &CameraDetection, live: &[TrackState]) -> Option<HeadingHint> {
        let mut best: Option<(f64, HeadingHint)> = None;
        for s in live {
            let Some(b) = &s.bbox else { continue };
            let iou = b.iou(&det.bbox);
            if iou > self.min_iou
                && best.is_none_or(|(bi, _)| iou > bi)
                && let Some(h) = self.heading_of(s)
            {
                best = Some((iou, h));
            }
        }
        best.map(|(_, h)| h)
    }
}

impl CameraSite {
    /// The frame's detections as Setup-frame measurements, with the default [`HeadingPolicy`]
    /// (see [`Self::measure_with`]).
    #[must_use]
    pub fn measure(
        &self,
        frame: &DetectionFrame,
        live: &[TrackState],
    ) -> (Vec<CameraMeasurement>, u64) {
        self.measure_with(frame, live, &HeadingPolicy::default())
    }

    /// The frame's detections as Setup-frame measurements. The heading used for the footpoint
    /// correction comes from the live tracks (the track's history, paper III-B) as `policy`
    /// says, with its uncertainty in the covariance; detections outside the region of interest
    /// or that do not map onto the road are left out and counted (the second value).
    #[must_use]
    pub fn measure_with(
        &self,
        frame: &DetectionFrame,
        live: &[TrackState],
        policy: &HeadingPolicy,
    ) -> (Vec<CameraMeasurement>, u64) {
        let mut rejected = 0;
        let mut out = Vec::with_capacity(frame.detections.len());
        for det in &frame.detections {
            if let Some(roi) = &self.roi
                && !roi.contains(det.bbox.bottom_centre_px())
            {
                rejected += 1;
                continue;
            }
            if let Some(m) = &self.model
                && det.bbox.y_max_px >= f64::from(m.height_px) - self.border_margin_px
            {
                rejected += 1;
                continue;
            }
            let hint = policy.hint_for(det, live);
            let undistorted;
            let det = match &self.model {
                Some(m) if !m.distortion.is_zero() => {
                    let Some(b) = undistort_box(m, &det.bbox) else {
                        rejected += 1;
                        continue;
                    };
                    undistorted = CameraDetection { bbox: b, ..*det };
                    &undistorted
                }
                _ => det,
            };
            match self.footpoint_measurement(det, hint) {
                Ok(mut m) => {
                    add_along_ray(
                        &mut m.position_cov,
                        self.camera_position_m,
                        m.position_m,
                        self.footpoint_sigma_m,
                    );
                    out.push(m);
                }
                Err(e) => {
                    rejected += 1;
                    tracing::debug!(sensor = %self.sensor, error = %e, "camera detection rejected");
                }
            }
        }
        (out, rejected)
    }

    /// The measurement of one (undistorted) detection, corrected with `hint` when there is
    /// one (its class for the aspect ratio, its heading's uncertainty in the covariance).
    fn footpoint_measurement(
        &self,
        det: &CameraDetection,
        hint: Option<HeadingHint>,
    ) -> Result<CameraMeasurement, trajx_geometry::FootpointError> {
        let model = FootpointModel {
            camera_position_setup_m: self.camera_position_m,
            ..FootpointModel::default()
        };
        let at = |heading: Option<f64>, class: ObjectClass| {
            camera_measurement_with(
                &CameraDetection { class, ..*det },
                &self.road_from_image,
                &self.setup_from_road,
                &self.noise,
                heading,
                &model,
            )
        };
        let Some(h) = hint else {
            return at(None, det.class);
        };
        let class = if h.class == ObjectClass::Unknown {
            det.class
        } else {
            h.class
        };
        let mut m = at(Some(h.heading_rad), class)?;
        if h.heading_std_rad > 0.0 {
            let hi = at(Some(h.heading_rad + h.heading_std_rad), class)?;
            let lo = at(Some(h.heading_rad - h.heading_std_rad), class)?;
            let d = [
                0.5 * (hi.position_m[0] - lo.position_m[0]),
                0.5 * (hi.position_m[1] - lo.position_m[1]),
            ];
            m.position_cov[0][0] += d[0] * d[0];
            m.position_cov[0][1] += d[0] * d[1];
            m.position_cov[1][0] += d[0] * d[1];
            m.position_cov[1][1] += d[1] * d[1];
        }
        // the measurement carries what the detector said
        m.detection.class = det.class;
        Ok(m)
    }
}
