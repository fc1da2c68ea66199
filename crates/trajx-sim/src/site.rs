//! The site description the pipeline configures itself from: camera intrinsics, distortion and
//! pose, surveyed homography point pairs, radar mount pose, the geodetic anchor and the setup's
//! own dGPS pose.
//!
//! The surveyed point pairs are made as a user would make them: the ends of lane-marking dashes
//! (on every lane line, every 12.2 m: US dashes repeat every 40 ft) are "surveyed" on the road
//! with a small position error (RTK survey) and "clicked" in a raw, distorted camera frame with a
//! pixel error. The road points are given in the Setup frame (so `setup_from_road` is the
//! identity); the pixels are distorted, as clicked in a raw frame.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use trajx_geometry::{CameraModel, HomographyConfig, HomographyFit, RansacConfig, fit_homography};

use crate::camera::SiteCamera;
use crate::dgps::{DgpsModel, SetupDgpsPose, SiteGeo};
use crate::road::Road;
use crate::{RoadConfig, Scenario, SimError};

/// How the homography points are surveyed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SurveyConfig {
    /// Standard deviation of a clicked pixel, per axis, pixels (E: careful clicking on a
    /// zoomed frame).
    pub pixel_sigma_px: f64,
    /// Standard deviation of a surveyed road point, per axis, metres (D: RTK 1-2 cm).
    pub road_sigma_m: f64,
    /// Nearest and farthest surveyed `x`, metres.
    pub x_range_m: [f64; 2],
    /// Spacing of the surveyed dash ends along the road, metres (40 ft).
    pub spacing_m: f64,
}

impl Default for SurveyConfig {
    fn default() -> Self {
        Self {
            pixel_sigma_px: 0.5,
            road_sigma_m: 0.02,
            x_range_m: [36.0, 140.0],
            spacing_m: 12.192,
        }
    }
}

/// One surveyed point pair.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SurveyPoint {
    /// Where it was clicked in the raw (distorted) image, pixels.
    pub pixel_px: [f64; 2],
    /// Where it was surveyed on the road, Setup `[x, y]`, metres.
    pub road_m: [f64; 2],
}

/// The radar's mount pose in Setup.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RadarMount {
    /// Sensor id.
    pub sensor_id: u16,
    /// Position `[x, y]`, metres.
    pub position_m: [f64; 2],
    /// Yaw from Setup `x`, radians.
    pub yaw_rad: f64,
    /// Height above the road, metres.
    pub height_m: f64,
}

impl RadarMount {
    /// The mount as the radar decoders take it, with the default measurement model.
    #[must_use]
    pub fn to_sensor_mount(&self) -> trajx_sensors::RadarMount {
        trajx_sensors::RadarMount {
            x_m: self.position_m[0],
            y_m: self.position_m[1],
            height_m: self.height_m,
            yaw_rad: self.yaw_rad,
            ..trajx_sensors::RadarMount::default()
        }
    }
}

/// Everything the pipeline and the evaluation need to know about the simulated site.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SiteDescription {
    /// Camera id.
    pub camera_sensor_id: u16,
    /// Camera intrinsics, distortion and pose (the truth; a real site would calibrate it).
    pub camera: SiteCamera,
    /// Surveyed pixel <-> road pairs for the homography.
    pub homography_points: Vec<SurveyPoint>,
    /// Radar mount.
    pub radar: RadarMount,
    /// WGS84 anchor of the Setup frame (the truth).
    pub geo: SiteGeo,
    /// The setup's own dGPS pose as measured.
    pub setup_dgps: SetupDgpsPose,
    /// Test-vehicle antenna offset from the front centre, vehicle frame `[x, y, z]`, metres.
    pub test_vehicle_antenna_offset_m: [f64; 3],
    /// Road geometry.
    pub road: RoadConfig,
    /// For a road from an OpenDRIVE map, `map_from_setup` as `[x_m, y_m, yaw_rad]` (for lane
    /// enrichment with `trajx_map::enrich`); absent on the parametric road.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub map_from_setup: Option<[f64; 3]>,
}

/// RANSAC inlier threshold of the fit on a simulated site's survey, metres on the road: the
/// value `trajx-rs demo` writes as the simulated camera's `homography.ransac_threshold_m`. The
/// survey's errors (2 cm on the road, 0.5 px per click, up to 0.2 m a pixel along the road at
/// 130 m) stay under it; a click that lands far off is refused.
pub const SURVEY_RANSAC_THRESHOLD_M: f64 = 0.5;

/// The survey as homography fit input ([`SiteDescription::survey_pairs`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SurveyPairs {
    /// The clicked pixels, undistorted or as clicked, image pixels.
    pub image_px: Vec<[f64; 2]>,
    /// The surveyed road points, Setup frame, metres (same order).
    pub road_m: Vec<[f64; 2]>,
}

impl SiteDescription {
    /// The survey as fit input: the clicked pixels undistorted with `model` (as clicked, still
    /// distorted, with `None`), beside the surveyed road points. A model without distortion
    /// leaves the pixels as they are, as the pipeline's `undistort_point` does for detections.
    ///
    /// # Errors
    /// [`SimError::Survey`] naming the point whose pixel does not undistort.
    pub fn survey_pairs(&self, model: Option<&CameraModel>) -> Result<SurveyPairs, SimError> {
        let undistort = |i: usize, p_px: [f64; 2]| match model {
            Some(m) if !m.distortion.is_zero() => m
                .undistort_pixel(p_px, &trajx_geometry::camera::UndistortConfig::default())
                .map_err(|e| SimError::Survey {
                    point: Some(i),
                    detail: format!("pixel {p_px:?} does not undistort: {e}"),
                }),
            _ => Ok(p_px),
        };
        let image_px = self
            .homography_points
            .iter()
            .enumerate()
            .map(|(i, p)| undistort(i, p.pixel_px))
            .collect::<Result<_, _>>()?;
        let road_m = self.homography_points.iter().map(|p| p.road_m).collect();
        Ok(SurveyPairs { image_px, road_m })
    }

    /// `road_from_image` fitted to the survey as `trajx-rs demo` fits a simulated site: the
    /// pixels undistorted with `model` (see [`SiteDescription::survey_pairs`]; the site's own
    /// lens is `self.camera.geometry.model`), RANSAC at [`SURVEY_RANSAC_THRESHOLD_M`], then
    /// Levenberg-Marquardt refinement on the inliers.
    ///
    /// # Errors
    /// As [`SiteDescription::survey_pairs`]; [`SimError::Survey`] when the fit fails.
    pub fn survey_homography(
        &self,
        model: Option<&CameraModel>,
    ) -> Result<HomographyFit, SimError> {
        let SurveyPairs { image_px, road_m } = self.survey_pairs(model)?;
        let config = HomographyConfig {
            ransac: Some(RansacConfig {
                threshold: SURVEY_RANSAC_THRESHOLD_M,
                ..RansacConfig::default()
            }),
            ..HomographyConfig::default()
        };
        fit_homography(&image_px, &road_m, &config).map_err(|e| SimError::Survey {
            point: None,
            detail: format!("the fit on {} pairs failed: {e}", image_px.len()),
        })
    }

    /// The region of interest of the simulated camera in image pixels: the road from 30 m to
    /// 160 m in front of the mount, over every lane and the ramp (paper III-B: detections
    /// outside a predefined area are dropped; beyond about 160 m a 7 m high camera sees the road
    /// at under 2.5 degrees and a pixel spans metres). Laterally it spans Setup `y` from -8 m to
    /// 22 m on the parametric road, and on a map road the lane centre lines' extent in that range
    /// widened by 4 m (a lane and a half) on either side. `None` when a corner does not project
    /// into the image plane.
    #[must_use]
    pub fn camera_roi_px(&self) -> Option<Vec<[f64; 2]>> {
        let map_extent = || -> Option<(f64, f64)> {
            self.road.opendrive.as_ref()?;
            let road = Road::from_config(&self.road).ok()?;
            let ys = (0..=road.accel_lane())
                .flat_map(|l| road.centre_line(l))
                .filter(|p| (30.0..=160.0).contains(&p[0]))
                .map(|p| p[1]);
            let (lo, hi) = ys.fold((f64::MAX, f64::MIN), |(a, b), y| (a.min(y), b.max(y)));
            (lo <= hi).then_some((lo - 4.0, hi + 4.0))
        };
        let (y_lo, y_hi) = map_extent().unwrap_or((-8.0, 22.0));
        [[30.0, y_lo], [160.0, y_lo], [160.0, y_hi], [30.0, y_hi]]
            .iter()
            .map(|&[x, y]| self.camera.geometry.project_point_setup([x, y, 0.0]))
            .collect()
    }

    /// Builds the description of a scenario's site (noise drawn from `rng`).
    ///
    /// # Errors
    /// As [`SiteCamera::from_config`] and [`Road::from_config`].
    pub fn build(scenario: &Scenario, rng: &mut ChaCha8Rng) -> Result<Self, SimError> {
        let road = Road::from_config(&scenario.road)?;
        Self::build_on(scenario, &road, rng)
    }

    /// As [`SiteDescription::build`] with the scenario's road already built.
    ///
    /// # Errors
    /// As [`SiteCamera::from_config`].
    pub fn build_on(
        scenario: &Scenario,
        road: &Road,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self, SimError> {
        let camera = SiteCamera::from_config(&scenario.camera)?;
        let sv = &scenario.survey;
        let mut points = Vec::new();
        let [w, h] = scenario.camera.image_size_px.map(f64::from);
        if road.is_map() {
            survey_map_road(road, &camera, sv, [w, h], rng, &mut points);
        }
        for lane_line in -1..=i32::from(road.main_lanes()) {
            if road.is_map() {
                break;
            }
            let y = road.boundary_y(lane_line);
            let mut x = sv.x_range_m[0];
            while x <= sv.x_range_m[1] {
                let s = road.s_of_x(x);
                // the acceleration lane's outer line exists only along the acceleration lane
                let exists = lane_line < i32::from(road.main_lanes()) - 1
                    || (s >= road.accel_start_s() && s <= road.accel_end_s());
                if exists && let Some(px) = camera.project([x, y, 0.0]) {
                    points.extend(surveyed(px, [x, y], sv, [w, h], rng));
                }
                x += sv.spacing_m;
            }
        }
        let dgps = DgpsModel::new(&scenario.dgps)?;
        Ok(Self {
            camera_sensor_id: scenario.camera.sensor_id,
            camera,
            homography_points: points,
            radar: RadarMount {
                sensor_id: scenario.radar.sensor_id,
                position_m: scenario.radar.position_m,
                yaw_rad: scenario.radar.yaw_deg.to_radians(),
                height_m: scenario.radar.height_m,
            },
            geo: dgps.geo().clone(),
            test_vehicle_antenna_offset_m: scenario.test_vehicle.antenna_offset_m,
            setup_dgps: dgps.setup_pose(rng)?,
            road: scenario.road.clone(),
            map_from_setup: road.map_from_setup().map(|p| [p.x_m, p.y_m, p.yaw_rad]),
        })
    }
}

/// The survey on a map road: dash ends every `spacing_m` of `s` on every lane line, kept where
/// Setup `x` lies in the survey range.
/// A survey point at the road point `road_m` that projects to `px`: the click with pixel noise,
/// dropped when it falls outside the `[w, h]` image, and the surveyed position with road noise
/// (drawn in that order).
fn surveyed(
    px: [f64; 2],
    road_m: [f64; 2],
    sv: &SurveyConfig,
    [w, h]: [f64; 2],
    rng: &mut ChaCha8Rng,
) -> Option<SurveyPoint> {
    let mut n = || -> f64 { rng.sample(StandardNormal) };
    let pixel = [
        px[0] + sv.pixel_sigma_px * n(),
        px[1] + sv.pixel_sigma_px * n(),
    ];
    ((0.0..w).contains(&pixel[0]) && (0.0..h).contains(&pixel[1])).then(|| SurveyPoint {
        pixel_px: pixel,
        road_m: [
            road_m[0] + sv.road_sigma_m * n(),
            road_m[1] + sv.road_sigma_m * n(),
        ],
    })
}

fn survey_map_road(
    road: &Road,
    camera: &SiteCamera,
    sv: &SurveyConfig,
    [w, h]: [f64; 2],
    rng: &mut ChaCha8Rng,
    points: &mut Vec<SurveyPoint>,
) {
    let s_lo = road
        .s_of_x(sv.x_range_m[1])
        .min(road.s_of_x(sv.x_range_m[0]));
    let s_hi = road
        .s_of_x(sv.x_range_m[1])
        .max(road.s_of_x(sv.x_range_m[0]));
    for lane_line in -1..=i32::from(road.main_lanes()) {
        let mut s = s_lo;
        while s <= s_hi {
            let exists = if lane_line < i32::from(road.main_lanes()) - 1 {
                let l = u8::try_from(lane_line.max(0)).unwrap_or(0);
                s >= road.entry_s(l) && s <= road.lane_end_s(l)
            } else {
                s >= road.accel_start_s() && s <= road.accel_end_s()
            };
            let [x, y] = road.point(s, road.boundary_offset(lane_line, s));
            if exists
                && (sv.x_range_m[0]..=sv.x_range_m[1]).contains(&x)
                && let Some(px) = camera.project([x, y, 0.0])
            {
                points.extend(surveyed(px, [x, y], sv, [w, h], rng));
            }
            s += sv.spacing_m;
        }
    }
}
