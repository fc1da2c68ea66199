//! The overpass camera and its object detector.
//!
//! Geometry: trajx-geometry's pinhole camera with Brown-Conrady distortion (OpenCV's `k1, k2,
//! p1, p2, k3` convention, camera axes `x` right, `y` down, `z` forward), at a height above the road with a
//! pitch below the horizon. Each vehicle's outline ([`VehicleState::outline_points`]: the body
//! box from its ground clearance to the roof, and the tyre contact points) is projected point by
//! point, and the tight axis-aligned box of the distorted points is the clean detection. For an
//! oncoming vehicle the box's lower edge is the front tyres' contact with the road, so the
//! pipeline's footpoint (the bottom centre, paper III-B) lands about one front overhang behind
//! the front centre: a systematic camera bias, as in the paper's Table I.
//!
//! Detector model (defaults in [`CameraConfig`], sources in SENSOR-MODELS.md):
//! - Vehicles inside `hidden_region_m` (the on-ramp beyond 140 m by default) are not seen.
//! - Boxes must be at least `min_in_image_fraction` inside the image (they are then clipped) and
//!   at least `min_visible_fraction` unoccluded by nearer vehicles' boxes (estimated on a 12x12
//!   grid of sample points). An occluded vehicle's box is not reported even partially: a
//!   simplification (real detectors report the visible part or nothing).
//! - Recall ramps from 0 at `min_box_height_px` to 1 at `full_recall_box_height_px`; this, not a
//!   hard cut, makes far vehicles fade out (a car is about 55 px tall at 135 m with the default
//!   lens, hence the paper's visible range on the entry lane).
//! - Missed detections come in bursts: each frame a detected vehicle starts a burst with
//!   `miss_start_prob`, of a length uniform in `1..=max_miss_frames`.
//! - Each of the four edges carries its own noise, the sum of a fast AR(1) part
//!   (`edge_noise_rho` per frame, stationary standard deviation `edge_noise_frac`) and a slow
//!   Gauss-Markov part (`edge_noise_slow_frac`, correlation time `edge_noise_slow_secs`), in
//!   units of the box's width (left and right edges) or height (top and bottom edges).
//! - Class confusion with the most similar class; scores from a Beta distribution with the
//!   configured mean and spread; false positives as a Poisson number per frame of boxes of random
//!   size on the road part of the image, with lower scores (Beta around 0.6).

use std::collections::HashMap;

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Beta, Distribution, Poisson, StandardNormal};
use serde::{Deserialize, Serialize};
use trajx_core::{BBox, CameraDetection, DetectionFrame, ObjectClass, SensorId, Timestamp};

use trajx_geometry::camera::{
    CameraModel as GeoCameraModel, Distortion, Intrinsics, PinholeCamera as GeoCamera,
    UndistortConfig,
};
use trajx_geometry::frames::Pose3;

use crate::traffic::VehicleState;
use crate::{CameraConfig, SimError};

/// The simulated camera: trajx-geometry's [`trajx_geometry::PinholeCamera`] (intrinsics,
/// Brown-Conrady distortion, `camera_from_setup`) built from the scenario's mount parameters,
/// which are kept alongside for the site description.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SiteCamera {
    /// The camera model and extrinsics, as trajx-geometry uses them.
    pub geometry: GeoCamera,
    /// Optical centre in Setup `[x, y, z]`, metres.
    pub position_m: [f64; 3],
    /// Yaw from Setup `x`, radians (counter-clockwise).
    pub yaw_rad: f64,
    /// Pitch below the horizon, radians.
    pub pitch_rad: f64,
    /// Roll about the optical axis, radians.
    pub roll_rad: f64,
}

impl SiteCamera {
    /// From the scenario's camera configuration (principal point at the image centre).
    ///
    /// # Errors
    /// [`SimError::InvalidScenario`] when trajx-geometry rejects the intrinsics or distortion.
    pub fn from_config(cfg: &CameraConfig) -> Result<Self, SimError> {
        let [w, h] = cfg.image_size_px;
        let model = GeoCameraModel::new(
            w,
            h,
            Intrinsics {
                fx_px: cfg.focal_px,
                fy_px: cfg.focal_px,
                cx_px: f64::from(w) / 2.0,
                cy_px: f64::from(h) / 2.0,
            },
            Distortion::from_opencv(cfg.distortion),
        )
        .map_err(|e| SimError::InvalidScenario {
            field: "camera",
            value: e.to_string(),
        })?;
        let (yaw, pitch, roll) = (
            cfg.yaw_deg.to_radians(),
            cfg.pitch_deg.to_radians(),
            cfg.roll_deg.to_radians(),
        );
        let position_m = [cfg.position_m[0], cfg.position_m[1], cfg.height_m];
        let mount = Pose3::from_xyz_rpy(
            position_m[0],
            position_m[1],
            position_m[2],
            roll,
            pitch,
            yaw,
        );
        Ok(Self {
            geometry: GeoCamera::from_mount(model, &mount),
            position_m,
            yaw_rad: yaw,
            pitch_rad: pitch,
            roll_rad: roll,
        })
    }

    /// A Setup point in camera coordinates (`x` right, `y` down, `z` forward), metres.
    #[must_use]
    pub fn to_camera(&self, p: [f64; 3]) -> [f64; 3] {
        self.geometry.camera_from_setup.transform_point(p)
    }

    /// Projects a Setup point to distorted pixels; `None` when it is less than 0.5 m in front of
    /// the camera.
    #[must_use]
    pub fn project(&self, p: [f64; 3]) -> Option<[f64; 2]> {
        let c = self.to_camera(p);
        if c[2] < 0.5 {
            return None;
        }
        self.geometry.model.project_camera(c)
    }

    /// Back-projects a distorted pixel onto the road plane `z = 0`: Setup `[x, y]`; `None` for
    /// pixels at or above the horizon or where the undistortion does not converge.
    #[must_use]
    pub fn pixel_to_road(&self, px: [f64; 2]) -> Option<[f64; 2]> {
        self.geometry
            .backproject_to_ground(px, &UndistortConfig::default())
            .ok()
            .flatten()
    }

    /// The tight box of a vehicle's projected outline ([`VehicleState::outline_points`]),
    /// unclipped `[u_min, v_min, u_max, v_max]`; `None` when any point is behind the camera.
    #[must_use]
    pub fn vehicle_box(&self, v: &VehicleState) -> Option<[f64; 4]> {
        let mut b = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for c in v.outline_points() {
            let [u, w] = self.project(c)?;
            b[0] = b[0].min(u);
            b[1] = b[1].min(w);
            b[2] = b[2].max(u);
            b[3] = b[3].max(w);
        }
        Some(b)
    }
}

/// What the simulator knows about one reported detection (for tests and evaluation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DetectionTruth {
    /// The vehicle it shows; `None` for a false positive.
    pub vehicle_id: Option<u64>,
    /// The noise-free (clipped) box of that vehicle.
    pub clean_bbox: Option<BBox>,
    /// Its true class.
    pub true_class: Option<ObjectClass>,
    /// Fraction of the box not covered by nearer vehicles.
    pub visible_fraction: f64,
}

/// One simulated camera frame with its truth labels (same order as the detections).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraObservation {
    /// The raw detector output.
    pub frame: DetectionFrame,
    /// Per detection, what it really is.
    pub truth: Vec<DetectionTruth>,
}

#[derive(Debug, Clone, Copy, Default)]
struct TrackNoise {
    edges: [f64; 4],
    slow: [f64; 4],
    miss_left: u32,
    initialised: bool,
}

/// The camera and detector model, with its per-vehicle noise state.
#[derive(Debug, Clone)]
pub struct CameraModel {
    cfg: CameraConfig,
    camera: SiteCamera,
    state: HashMap<u64, TrackNoise>,
    score: Option<Beta<f64>>,
    fp_score: Option<Beta<f64>>,
}

fn beta_with(mean: f64, sd: f64) -> Option<Beta<f64>> {
    let var = sd * sd;
    if !(0.0..1.0).contains(&mean) || var <= 0.0 || var >= mean * (1.0 - mean) {
        return None;
    }
    let k = mean * (1.0 - mean) / var - 1.0;
    Beta::new(mean * k, (1.0 - mean) * k).ok()
}

/// The class a detector most plausibly confuses `c` with.
#[must_use]
pub fn confusable(c: ObjectClass, rng: &mut ChaCha8Rng) -> ObjectClass {
    match c {
        // pick-ups and vans look like trucks; buses like trucks
        ObjectClass::Car | ObjectClass::Bus => ObjectClass::Truck,
        ObjectClass::Truck => {
            if rng.r#gen::<bool>() {
                ObjectClass::Bus
            } else {
                ObjectClass::Car
            }
        }
        ObjectClass::Motorcycle => ObjectClass::Car,
        ObjectClass::Unknown => ObjectClass::Unknown,
    }
}

impl CameraModel {
    /// A model for the configuration.
    ///
    /// # Errors
    /// As [`SiteCamera::from_config`].
    pub fn new(cfg: &CameraConfig) -> Result<Self, SimError> {
        Ok(Self {
            cfg: cfg.clone(),
            camera: SiteCamera::from_config(cfg)?,
            state: HashMap::new(),
            score: beta_with(cfg.score_mean, cfg.score_sigma),
            fp_score: beta_with(0.6, 0.12),
        })
    }

    /// The camera geometry.
    #[must_use]
    pub fn camera(&self) -> &SiteCamera {
        &self.camera
    }

    /// Forgets the noise state of vehicles that left the road.
    pub fn forget(&mut self, ids: &[u64]) {
        for id in ids {
            self.state.remove(id);
        }
    }

    /// Simulates the detector on one frame at `t` of the vehicles in `states`.
    pub fn observe(
        &mut self,
        t: Timestamp,
        states: &[VehicleState],
        rng: &mut ChaCha8Rng,
    ) -> CameraObservation {
        let cfg = &self.cfg;
        let sensor = SensorId(cfg.sensor_id);
        let [w_img, h_img] = cfg.image_size_px.map(f64::from);
        // Project everything, nearest first.
        let mut boxes: Vec<(f64, usize, [f64; 4])> = states
            .iter()
            .enumerate()
            .filter_map(|(i, v)| {
                if let Some([x0, x1, y0, y1]) = cfg.hidden_region_m {
                    let [x, y] = v.position_m;
                    if (x0..=x1).contains(&x) && (y0..=y1).contains(&y) {
                        return None;
                    }
                }
                let b = self.camera.vehicle_box(v)?;
                let c = self
                    .camera
                    .to_camera([v.position_m[0], v.position_m[1], 0.0]);
                Some((c[2], i, b))
            })
            .collect();
        boxes.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut dets: Vec<(CameraDetection, DetectionTruth)> = Vec::new();
        let rho = cfg.edge_noise_rho.clamp(0.0, 0.999);
        let innov = (1.0 - rho * rho).sqrt();
        let rho_slow = (-1.0 / (cfg.rate_hz * cfg.edge_noise_slow_secs.max(1e-6)))
            .exp()
            .clamp(0.0, 0.9999);
        let innov_slow = (1.0 - rho_slow * rho_slow).sqrt();
        for (k, &(_, i, b)) in boxes.iter().enumerate() {
            let v = &states[i];
            let area = (b[2] - b[0]) * (b[3] - b[1]);
            let clip = [
                b[0].max(0.0),
                b[1].max(0.0),
                b[2].min(w_img),
                b[3].min(h_img),
            ];
            let cw = clip[2] - clip[0];
            let ch = clip[3] - clip[1];
            if cw <= 0.0 || ch <= 0.0 || area <= 0.0 || cw * ch / area < cfg.min_in_image_fraction {
                continue;
            }
            // Noise state evolves for every vehicle in the image, detected or not.
            let st = self.state.entry(v.id).or_default();
            for (e, slow) in st.edges.iter_mut().zip(&mut st.slow) {
                let n: f64 = rng.sample(StandardNormal);
                let m: f64 = rng.sample(StandardNormal);
                if st.initialised {
                    *e = rho * *e + innov * n;
                    *slow = rho_slow * *slow + innov_slow * m;
                } else {
                    *e = n;
                    *slow = m;
                }
            }
            st.initialised = true;
            // Occlusion by nearer boxes.
            let nearer = &boxes[..k];
            let visible = visible_fraction(&clip, nearer.iter().map(|x| &x.2));
            if visible < cfg.min_visible_fraction {
                continue;
            }
            // Size-dependent recall.
            let recall = ((ch - cfg.min_box_height_px)
                / (cfg.full_recall_box_height_px - cfg.min_box_height_px).max(1e-9))
            .clamp(0.0, 1.0);
            if recall <= 0.0 || (recall < 1.0 && rng.r#gen::<f64>() >= recall) {
                continue;
            }
            // Bursty misses.
            if st.miss_left > 0 {
                st.miss_left -= 1;
                continue;
            }
            if cfg.max_miss_frames > 0 && rng.r#gen::<f64>() < cfg.miss_start_prob {
                st.miss_left = rng.gen_range(1..=cfg.max_miss_frames) - 1;
                continue;
            }
            let e: [f64; 4] = std::array::from_fn(|k| {
                cfg.edge_noise_frac * st.edges[k] + cfg.edge_noise_slow_frac * st.slow[k]
            });
            let noisy = BBox::new(
                clip[0] + cw * e[0],
                clip[1] + ch * e[1],
                clip[2] + cw * e[2],
                clip[3] + ch * e[3],
            );
            let Ok(bbox) = noisy else { continue };
            let class = if rng.r#gen::<f64>() < cfg.class_confusion_prob {
                confusable(v.class, rng)
            } else {
                v.class
            };
            let score = self
                .score
                .map_or(cfg.score_mean, |d| d.sample(rng))
                .clamp(0.0, 1.0);
            dets.push((
                CameraDetection {
                    t,
                    sensor,
                    bbox,
                    class,
                    score,
                },
                DetectionTruth {
                    vehicle_id: Some(v.id),
                    clean_bbox: BBox::new(clip[0], clip[1], clip[2], clip[3]).ok(),
                    true_class: Some(v.class),
                    visible_fraction: visible,
                },
            ));
        }
        // False positives on the road part of the image (below the horizon).
        let n_fp = Poisson::new(cfg.false_positives_per_frame)
            .map_or(0.0, |d: Poisson<f64>| d.sample(rng));
        for _ in 0..(n_fp as u32) {
            let h = 30.0 + 120.0 * rng.r#gen::<f64>();
            let w = h * (1.0 + 0.6 * rng.r#gen::<f64>());
            let cx = w / 2.0 + (w_img - w).max(1.0) * rng.r#gen::<f64>();
            let cy = h_img / 3.0 + (2.0 * h_img / 3.0 - h / 2.0).max(1.0) * rng.r#gen::<f64>();
            let Ok(bbox) = BBox::from_centre_size(cx, cy.min(h_img - h / 2.0), w, h) else {
                continue;
            };
            let class = if rng.r#gen::<f64>() < 0.8 {
                ObjectClass::Car
            } else {
                ObjectClass::Truck
            };
            let score = self.fp_score.map_or(0.6, |d| d.sample(rng));
            dets.push((
                CameraDetection {
                    t,
                    sensor,
                    bbox,
                    class,
                    score,
                },
                DetectionTruth {
                    vehicle_id: None,
                    clean_bbox: None,
                    true_class: None,
                    visible_fraction: 1.0,
                },
            ));
        }
        // Detector order: by descending score (as after NMS).
        dets.sort_by(|a, b| b.0.score.total_cmp(&a.0.score));
        let (detections, truth) = dets.into_iter().unzip();
        CameraObservation {
            frame: DetectionFrame {
                t,
                sensor,
                detections,
            },
            truth,
        }
    }
}

/// Fraction of box `b` not covered by any of `nearer` (12x12 sample grid).
fn visible_fraction<'a>(b: &[f64; 4], nearer: impl Iterator<Item = &'a [f64; 4]> + Clone) -> f64 {
    const N: usize = 12;
    let mut free = 0usize;
    let overlapping: Vec<&[f64; 4]> = nearer
        .filter(|o| o[0] < b[2] && o[2] > b[0] && o[1] < b[3] && o[3] > b[1])
        .collect();
    if overlapping.is_empty() {
        return 1.0;
    }
    for i in 0..N {
        let u = b[0] + (b[2] - b[0]) * (i as f64 + 0.5) / N as f64;
        for j in 0..N {
            let v = b[1] + (b[3] - b[1]) * (j as f64 + 0.5) / N as f64;
            if !overlapping
                .iter()
                .any(|o| u >= o[0] && u <= o[2] && v >= o[1] && v <= o[3])
            {
                free += 1;
            }
        }
    }
    free as f64 / (N * N) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn project_and_back_project_agree() {
        let cam = SiteCamera::from_config(&CameraConfig::default()).unwrap();
        for p in [[35.0, 2.0], [80.0, -1.8], [135.0, 5.5]] {
            let px = cam.project([p[0], p[1], 0.0]).unwrap();
            let q = cam.pixel_to_road(px).unwrap();
            assert!(
                (q[0] - p[0]).abs() < 1e-6 && (q[1] - p[1]).abs() < 1e-6,
                "{p:?} {q:?}"
            );
        }
        // Lower image edge meets the road at about 33 m with the default 6 deg pitch.
        let q = cam.pixel_to_road([960.0, 1080.0]).unwrap();
        assert!((q[0] - 33.0).abs() < 2.0, "{q:?}");
        // y left in Setup is u smaller (left in the image)
        let l = cam.project([50.0, 3.0, 0.0]).unwrap();
        let r = cam.project([50.0, -3.0, 0.0]).unwrap();
        assert!(l[0] < r[0]);
    }
}
