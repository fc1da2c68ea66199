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

/// Adds `sigma^2` across the unit ray from `origin` to `p` (the ray turned 90 degrees) to
/// `cov`.
fn add_across_ray(cov: &mut [[f64; 2]; 2], origin: [f64; 2], p: [f64; 2], sigma_m: f64) {
    let (dx, dy) = (p[0] - origin[0], p[1] - origin[1]);
    let n = dx.hypot(dy);
    if n <= 0.0 || sigma_m <= 0.0 {
        return;
    }
    let (ux, uy) = (-dy / n, dx / n);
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

/// Nominal length of a class, metres ([`ObjectClass::nominal_dimensions_m`]: car 4.5 m,
/// truck and bus 12 m, motorcycle 2.1 m).
#[must_use]
pub fn nominal_length_m(class: ObjectClass) -> f64 {
    class.nominal_dimensions_m()[0]
}

/// How the camera footpoint is corrected and how uncertain it is: when a live track's velocity
/// estimate is trusted as the heading of the footpoint correction (paper III-B: "driving
/// direction information from the object's history"), how the heading's uncertainty enters
/// the measurement, and the model error along the line of sight for heavy vehicles.
///
/// # Heading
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
/// * a track gives a heading only when it is confirmed and the heading's standard deviation
///   is at most [`Self::max_heading_std_rad`]; in the [`crate::Pipeline`] the heading is the
///   chord of the track's history over at least [`Self::min_baseline_lengths`] vehicle lengths
///   ([`crate::heading`]: a heading from the filter's own velocity, which the corrected
///   footpoints drive, closes an unstable loop); [`Self::heading_of`] gives the heading from
///   the velocity (faster than [`Self::min_speed_mps`], standard deviation `sqrt(g^T P_v g)`
///   with `g = (-v_y, v_x) / |v|^2`) for callers without a history; among the tracks whose
///   last box overlaps the detection by more than [`Self::min_iou`], the best-overlapping
///   track with a heading is used (a fresh duplicate track with no history yet does not
///   switch the correction off);
/// * the heading's uncertainty is propagated: the correction is evaluated at `heading +- sigma`
///   and the half-difference `d` adds `d d^T` to the measurement covariance;
/// * the correction uses the track's class (its vote over all detections so far), not the
///   detection's, so a single car/truck confusion does not switch the aspect ratio.
///
/// Without such a track the raw bottom-edge centre is used, as the paper does by default, and
/// its error for the unknown heading, `(L / 2) * unknown_heading_std_rad` across the line of
/// sight with `L` the class's nominal length, is added to its covariance. Otherwise the first
/// corrected footpoint of a vehicle driving at an angle (the OpenDRIVE merge road's vehicles
/// come in at about 16 degrees: a 0.6 m correction for a car) jumped sideways by the whole
/// correction against a track the uncorrected ones had built with a 5 cm lateral standard
/// deviation, failed the gate and started a second track.
///
/// # Heavy vehicles
///
/// The lower box edge images the front tyres' contact, one front overhang behind the front
/// centre: 0.8-1.2 m for a car, which [`CameraSite::footpoint_sigma_m`] (1 m) carries along
/// the line of sight, but about 1.4 m for a truck and 2.5-2.9 m for a bus (the simulator uses
/// 1.4 m and 2.7 m), and their taller boxes make the bottom edge noisier in pixels. With the
/// car's 1 m, the camera footpoint of a bus lay 3-8 m beyond the radar's front centre and
/// failed the gate against its fused track (a duplicate camera track beside it, paper
/// experiment seed 1032, bus 131). Trucks and buses (by the track's class when a track lends
/// its heading, else by the detection's) therefore get
/// [`Self::heavy_footpoint_sigma_m`] along the ray instead.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FootpointPolicy {
    /// Slowest track whose velocity means a heading, m/s (default 1 m/s).
    pub min_speed_mps: f64,
    /// Largest standard deviation of a trusted heading, radians (default 0.1 rad, about 6
    /// degrees: a car's footpoint then moves by at most about 0.23 m per standard deviation,
    /// and the first-order propagation of the correction holds to well under 1 %).
    pub max_heading_std_rad: f64,
    /// Smallest IoU of a track's last box with the detection for the track to lend its
    /// heading, `[0, 1]` (default 0.3).
    pub min_iou: f64,
    /// Standard deviation of the footpoint model's error along the line of sight for trucks
    /// and buses, metres (default 2.0 m: between a truck's front overhang of about 1.4 m and
    /// a bus's of about 2.7 m; the paper experiment's fused MOTA was 0.951 with it, 0.949 with
    /// 3 m and 0.935 with the car's 1 m).
    pub heavy_footpoint_sigma_m: f64,
    /// Shortest chord of a track's history for its heading, in nominal vehicle lengths of its
    /// class (default 2: the correction's loop gain is then at most 1/4, see
    /// [`crate::heading`]).
    pub min_baseline_lengths: f64,
    /// Shortest chord in metres, whatever the class (default 5 m).
    pub min_baseline_m: f64,
    /// How long a track's positions are kept for its chord, seconds (default 5 s: two truck
    /// lengths at 5 m/s).
    pub history_secs: f64,
    /// Standard deviation of an unknown heading about facing the camera, radians (default
    /// 0.2 rad, about 11 degrees: vehicles on a ramp or a curve approach at up to 15-20
    /// degrees to the line of sight).
    pub unknown_heading_std_rad: f64,
}

impl Default for FootpointPolicy {
    fn default() -> Self {
        Self {
            min_speed_mps: 1.0,
            max_heading_std_rad: 0.1,
            min_iou: 0.3,
            heavy_footpoint_sigma_m: 2.0,
            min_baseline_lengths: 2.0,
            min_baseline_m: 5.0,
            history_secs: 5.0,
            unknown_heading_std_rad: 0.2,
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

impl FootpointPolicy {
    /// Checks every field: finite and positive (`min_speed_mps`, `min_baseline_lengths` and
    /// `min_baseline_m` may be 0), `min_iou` within `[0, 1]`.
    ///
    /// # Errors
    /// [`crate::PipelineError::Footpoint`] naming the first bad field and its value.
    pub fn validate(&self) -> Result<(), crate::PipelineError> {
        let bad = |field: &'static str, value: f64, reason: &'static str| {
            Err(crate::PipelineError::Footpoint {
                field,
                value,
                reason,
            })
        };
        for (field, v) in [
            ("min_speed_mps", self.min_speed_mps),
            ("min_baseline_lengths", self.min_baseline_lengths),
            ("min_baseline_m", self.min_baseline_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, v, "must be finite and >= 0");
            }
        }
        for (field, v) in [
            ("max_heading_std_rad", self.max_heading_std_rad),
            ("heavy_footpoint_sigma_m", self.heavy_footpoint_sigma_m),
            ("history_secs", self.history_secs),
            ("unknown_heading_std_rad", self.unknown_heading_std_rad),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, v, "must be finite and > 0");
            }
        }
        if !(0.0..=1.0).contains(&self.min_iou) {
            return bad("min_iou", self.min_iou, "must be within [0, 1]");
        }
        Ok(())
    }

    /// The model error along the line of sight for `class`: `car_sigma_m` (the site's
    /// [`CameraSite::footpoint_sigma_m`]) except for trucks and buses.
    #[must_use]
    pub fn footpoint_sigma_m(&self, class: ObjectClass, car_sigma_m: f64) -> f64 {
        match class {
            ObjectClass::Truck | ObjectClass::Bus => self.heavy_footpoint_sigma_m,
            _ => car_sigma_m,
        }
    }

    /// The heading of `state` and its standard deviation, when the policy trusts it.
    #[must_use]
    pub fn heading_of(&self, state: &TrackState) -> Option<HeadingHint> {
        if !state.confirmed {
            return None;
        }
        let [vx, vy] = state.velocity_mps;
        let speed2 = vx * vx + vy * vy;
        // (a NaN speed lends no heading either)
        if speed2.sqrt().partial_cmp(&self.min_speed_mps) != Some(std::cmp::Ordering::Greater) {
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

    /// The heading for `det`: that of the best-overlapping live track for which `heading`
    /// gives one.
    #[must_use]
    pub fn hint_for(
        &self,
        det: &CameraDetection,
        live: &[TrackState],
        heading: &dyn Fn(&TrackState) -> Option<HeadingHint>,
    ) -> Option<HeadingHint> {
        let mut best: Option<(f64, HeadingHint)> = None;
        for s in live {
            let Some(b) = &s.bbox else { continue };
            let iou = b.iou(&det.bbox);
            if iou > self.min_iou
                && best.is_none_or(|(bi, _)| iou > bi)
                && let Some(h) = heading(s)
            {
                best = Some((iou, h));
            }
        }
        best.map(|(_, h)| h)
    }
}

impl CameraSite {
    /// The frame's detections as Setup-frame measurements, with the default [`FootpointPolicy`]
    /// and the heading from the live tracks' velocities ([`FootpointPolicy::heading_of`]; the
    /// [`crate::Pipeline`] uses the tracks' histories instead, see [`crate::heading`]).
    #[must_use]
    pub fn measure(
        &self,
        frame: &DetectionFrame,
        live: &[TrackState],
    ) -> (Vec<CameraMeasurement>, u64) {
        let policy = FootpointPolicy::default();
        self.measure_with(frame, live, &policy, &|s| policy.heading_of(s))
    }

    /// The frame's detections as Setup-frame measurements. The heading used for the footpoint
    /// correction comes from the best-overlapping live track for which `heading` gives one
    /// (the track's history, paper III-B), with its uncertainty in the covariance; detections outside the region of interest
    /// or that do not map onto the road are left out and counted (the second value).
    #[must_use]
    pub fn measure_with(
        &self,
        frame: &DetectionFrame,
        live: &[TrackState],
        policy: &FootpointPolicy,
        heading: &dyn Fn(&TrackState) -> Option<HeadingHint>,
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
            let hint = policy.hint_for(det, live, heading);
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
            match self.footpoint_measurement(det, hint, policy) {
                Ok(mut m) => {
                    let class = hint.map_or(det.class, |h| h.class);
                    add_along_ray(
                        &mut m.position_cov,
                        self.camera_position_m,
                        m.position_m,
                        policy.footpoint_sigma_m(class, self.footpoint_sigma_m),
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
        policy: &FootpointPolicy,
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
            // the paper's default, the bottom-edge centre, for a heading nobody knows: its
            // error across the line of sight is about (L / 2) sin(beta - pi)
            let mut m = at(None, det.class)?;
            let half_length_m = 0.5 * nominal_length_m(det.class);
            add_across_ray(
                &mut m.position_cov,
                self.camera_position_m,
                m.position_m,
                half_length_m * policy.unknown_heading_std_rad,
            );
            return Ok(m);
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

#[cfg(test)]
mod tests {

    use super::*;
    use trajx_core::{Sensors, Timestamp, TrackId};
    use trajx_geometry::{
        Distortion, HomographyConfig, Intrinsics, PinholeCamera, Pose3, fit_homography,
    };

    /// A 1920x1080 camera 7 m above the Setup origin looking down the road, and its exact
    /// road_from_image (Road = Setup).
    fn site() -> (CameraSite, PinholeCamera) {
        let model = CameraModel::new(
            1920,
            1080,
            Intrinsics {
                fx_px: 5000.0,
                fy_px: 5000.0,
                cx_px: 960.0,
                cy_px: 540.0,
            },
            Distortion::default(),
        )
        .unwrap();
        let cam = PinholeCamera::from_mount(
            model,
            &Pose3::from_xyz_rpy(0.0, 0.0, 7.0, 0.0, 6f64.to_radians(), 0.0),
        );
        let (mut src, mut dst) = (Vec::new(), Vec::new());
        for x in [40.0, 70.0, 100.0, 140.0] {
            for y in [-6.0, 0.0, 6.0] {
                src.push(cam.project_point_setup([x, y, 0.0]).unwrap());
                dst.push([x, y]);
            }
        }
        let h = fit_homography(&src, &dst, &HomographyConfig::default())
            .unwrap()
            .homography;
        let site = CameraSite {
            sensor: SensorId(1),
            road_from_image: h,
            setup_from_road: Pose2::IDENTITY,
            noise: PixelNoise::default(),
            roi: None,
            model: None,
            footpoint_sigma_m: 1.0,
            camera_position_m: [0.0, 0.0],
            border_margin_px: 2.0,
        };
        (site, cam)
    }

    fn det(b: BBox) -> CameraDetection {
        CameraDetection {
            t: Timestamp::from_secs_f64(1.0),
            sensor: SensorId(1),
            bbox: b,
            class: ObjectClass::Car,
            score: 0.9,
        }
    }

    fn state(id: u64, bbox: BBox, v: [f64; 2], v_var: f64, confirmed: bool) -> TrackState {
        let mut covariance = [[0.0; 4]; 4];
        covariance[0][0] = 1.0;
        covariance[1][1] = 0.01;
        covariance[2][2] = v_var;
        covariance[3][3] = v_var;
        TrackState {
            track_id: TrackId(id),
            t: Timestamp::from_secs_f64(0.96),
            position_m: [100.0, 3.0],
            velocity_mps: v,
            covariance,
            bbox: Some(bbox),
            class: ObjectClass::Car,
            confirmed,
            sensors: Sensors::CAMERA,
            length_m: None,
            width_m: None,
        }
    }

    /// The box of a car whose front centre is at `front` (a footprint rectangle, height
    /// ignored), heading `heading_rad`.
    fn car_box(cam: &PinholeCamera, front: [f64; 2], heading_rad: f64) -> BBox {
        let (s, c) = heading_rad.sin_cos();
        let (l, w) = (4.6, 1.85);
        let mut us = Vec::new();
        let mut vs = Vec::new();
        for (a, b) in [(0.0, 0.5), (0.0, -0.5), (-1.0, 0.5), (-1.0, -0.5)] {
            let p = [
                front[0] + a * l * c - b * w * s,
                front[1] + a * l * s + b * w * c,
                0.0,
            ];
            let px = cam.project_point_setup(p).unwrap();
            us.push(px[0]);
            vs.push(px[1]);
        }
        let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
        let max = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        BBox::new(min(&us), min(&vs), max(&us), max(&vs)).unwrap()
    }

    #[test]
    fn heading_std_follows_the_velocity_covariance() {
        let b = BBox::new(900.0, 500.0, 960.0, 540.0).unwrap();
        let p = FootpointPolicy::default();
        // 20 m/s with 1 (m/s)^2 per axis: heading std 1 / 20 rad
        let h = p.heading_of(&state(1, b, [-20.0, 0.0], 1.0, true)).unwrap();
        assert!((h.heading_std_rad - 0.05).abs() < 1e-12);
        assert!((h.heading_rad.abs() - std::f64::consts::PI).abs() < 1e-12);
        // a fresh camera track: unknown velocity (20 m/s std), or not confirmed, or too slow
        assert!(
            p.heading_of(&state(1, b, [-20.0, 0.0], 400.0, true))
                .is_none()
        );
        assert!(
            p.heading_of(&state(1, b, [-20.0, 0.0], 1.0, false))
                .is_none()
        );
        assert!(
            p.heading_of(&state(1, b, [-0.5, 0.0], 1e-4, true))
                .is_none()
        );
    }

    #[test]
    fn an_untrusted_better_overlap_does_not_switch_the_correction_off() {
        let b = BBox::new(900.0, 500.0, 960.0, 540.0).unwrap();
        let near = BBox::new(902.0, 500.0, 962.0, 540.0).unwrap();
        let p = FootpointPolicy::default();
        let trusted = state(1, near, [-20.0, 1.0], 0.25, true);
        let fresh = state(2, b, [0.0, 0.0], 400.0, false);
        let h = p
            .hint_for(&det(b), &[fresh, trusted], &|s| p.heading_of(s))
            .unwrap();
        assert!((h.heading_rad - 1f64.atan2(-20.0)).abs() < 1e-12);
        // a track that does not overlap lends nothing
        let far = state(
            3,
            BBox::new(100.0, 500.0, 160.0, 540.0).unwrap(),
            [-20.0, 1.0],
            0.25,
            true,
        );
        assert!(p.hint_for(&det(b), &[far], &|s| p.heading_of(s)).is_none());
    }

    #[test]
    fn a_trusted_heading_corrects_the_footpoint_and_its_uncertainty_widens_the_covariance() {
        let (site, cam) = site();
        // a car entering at 8 degrees towards the camera's axis, front centre at (100, 5)
        let heading = std::f64::consts::PI - 8f64.to_radians();
        let front = [100.0, 5.0];
        let b = car_box(&cam, front, heading);
        let frame = DetectionFrame {
            t: Timestamp::from_secs_f64(1.0),
            sensor: SensorId(1),
            detections: vec![det(b)],
        };
        let v = [20.0 * heading.cos(), 20.0 * heading.sin()];
        let (raw, _) = site.measure(&frame, &[]);
        let (tight, _) = site.measure(&frame, &[state(1, b, v, 0.01, true)]);
        let (loose, _) = site.measure(&frame, &[state(1, b, v, 1.0, true)]);
        let err =
            |m: &CameraMeasurement| (m.position_m[0] - front[0]).hypot(m.position_m[1] - front[1]);
        // uncorrected, the lower edge images the near corner and the middle of the side
        assert!(err(&raw[0]) > 0.3, "raw error {}", err(&raw[0]));
        assert!(err(&tight[0]) < 0.05, "corrected error {}", err(&tight[0]));
        // the same mean, a wider lateral variance for the less certain heading
        assert!((tight[0].position_m[1] - loose[0].position_m[1]).abs() < 1e-9);
        let var_raw = raw[0].position_cov[1][1];
        let var_tight = tight[0].position_cov[1][1];
        let var_loose = loose[0].position_cov[1][1];
        assert!(
            var_tight < var_loose && var_loose < var_raw,
            "{var_raw} {var_tight} {var_loose}"
        );
        // heading std 0.05 rad: at most (L / 2) * 0.05 = 0.115 m sideways for a car (less, as
        // the width, hence the length, estimated from the box shrinks when the heading turns)
        let extra = (var_loose - var_tight).sqrt();
        assert!(
            (0.06..0.12).contains(&extra),
            "lateral std from the heading {extra}"
        );
        // without a heading: (L / 2) * unknown_heading_std_rad = 0.46 m across the ray
        let unknown = (var_raw - var_tight).sqrt();
        assert!(
            (0.42..0.5).contains(&unknown),
            "lateral std, unknown heading {unknown}"
        );
    }

    #[test]
    fn the_track_class_sets_the_aspect_ratio_and_the_detection_keeps_its_class() {
        let (site, cam) = site();
        let heading = std::f64::consts::PI - 8f64.to_radians();
        let b = car_box(&cam, [100.0, 5.0], heading);
        let v = [20.0 * heading.cos(), 20.0 * heading.sin()];
        let mut truck = det(b);
        truck.class = ObjectClass::Truck;
        let frame = |d| DetectionFrame {
            t: Timestamp::from_secs_f64(1.0),
            sensor: SensorId(1),
            detections: vec![d],
        };
        let live = [state(1, b, v, 0.01, true)];
        let (as_car, _) = site.measure(&frame(det(b)), &live);
        let (confused, _) = site.measure(&frame(truck), &live);
        assert_eq!(as_car[0].position_m, confused[0].position_m);
        assert_eq!(confused[0].detection.class, ObjectClass::Truck);
    }
}
