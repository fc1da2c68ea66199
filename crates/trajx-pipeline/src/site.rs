//! Per-sensor conversion of raw records into tracker measurements in the Setup frame.

use trajx_core::{
    CameraDetection, CameraMeasurement, DetectionFrame, RadarFrame, RadarMeasurement, SensorId,
    TrackState,
};
use trajx_geometry::{Homography, PixelNoise, Pose2, camera_measurement};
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
    pub roi: Option<Vec<[f64; 2]>>,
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
                && !point_in_polygon(det.bbox.bottom_centre_px(), roi)
            {
                rejected += 1;
                continue;
            }
            let heading = heading_of_best_overlap(det, live);
            match camera_measurement(
                det,
                &self.road_from_image,
                &self.setup_from_road,
                &self.noise,
                heading,
            ) {
                Ok(m) => out.push(m),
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

/// Even-odd point-in-polygon test (the polygon's vertices in order, closed implicitly).
#[must_use]
pub fn point_in_polygon(p: [f64; 2], polygon: &[[f64; 2]]) -> bool {
    let mut inside = false;
    let n = polygon.len();
    let mut j = n.wrapping_sub(1);
    for i in 0..n {
        let (a, b) = (polygon[i], polygon[j]);
        if (a[1] > p[1]) != (b[1] > p[1])
            && p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0]
        {
            inside = !inside;
        }
        j = i;
    }
    inside
}
