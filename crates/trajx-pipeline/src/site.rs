//! Per-sensor conversion of raw records into tracker measurements in the Setup frame.

use trajx_core::{
    BBox, CameraDetection, CameraMeasurement, DetectionFrame, RadarFrame, RadarMeasurement,
    SensorId, TrackState,
};
use trajx_geometry::{
    CameraModel, Homography, PixelNoise, Polygon, Pose2, UndistortConfig, camera_measurement,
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

impl CameraSite {
    /// The frame's detections as Setup-frame measurements. The heading used for the footpoint
    /// correction comes from the live track whose last box overlaps the detection most (the
    /// track's history, paper III-B); detections outside the region of interest or that do not
    /// map onto the road are left out and counted (the second value).
    #[must_use]
    pub fn measure(
        &self,
        frame: &DetectionFrame,
        live: &[TrackState],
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
            let heading = heading_of_best_overlap(det, live);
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
            match camera_measurement(
                det,
                &self.road_from_image,
                &self.setup_from_road,
                &self.noise,
                heading,
            ) {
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
}

/// The heading of the live track whose last box overlaps `det` most (IoU above 0.3), when it is
/// moving fast enough for its velocity to mean a heading (1 m/s).
fn heading_of_best_overlap(det: &CameraDetection, live: &[TrackState]) -> Option<f64> {
    let mut best: Option<(f64, &TrackState)> = None;
    for s in live {
        if let Some(b) = &s.bbox {
            let iou = b.iou(&det.bbox);
            if iou > 0.3 && best.is_none_or(|(bi, _)| iou > bi) {
                best = Some((iou, s));
            }
        }
    }
    let (_, s) = best?;
    let [vx, vy] = s.velocity_mps;
    (vx.hypot(vy) > 1.0).then(|| vy.atan2(vx))
}
