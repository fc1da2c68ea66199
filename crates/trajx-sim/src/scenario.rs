//! Scenario description: everything a simulation run needs, loadable from TOML.
//!
//! Every field has a default (`#[serde(default)]`), so a scenario file only states what differs.
//! The defaults come from `../shared/design/SENSOR-MODELS.md` (its source tags are quoted in the
//! field docs: D datasheet / code default, M measured, R recalled, E estimate) and from the
//! paper's sections IV-V.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::SimError;

/// A complete simulation scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// Name, for logs and output files.
    pub name: String,
    /// Master seed: every random stream (traffic, camera, radar, dGPS) is derived from it.
    pub seed: u64,
    /// Simulated duration, seconds: finite, positive, at most [`MAX_DURATION_SECS`] (a day).
    pub duration_secs: f64,
    /// Wall-clock time of the simulation start, seconds since the Unix epoch (UTC). Default
    /// 2026-06-15 21:00:00 UTC (an afternoon in California, as in the paper).
    pub start_unix_secs: i64,
    /// Internal integration step of the traffic model, seconds (sensors sample in between by
    /// linear interpolation, and carry their own timestamps). From [`MIN_STEP_SECS`] to 0.1.
    pub step_secs: f64,
    /// Ground-truth recording interval, seconds (a multiple of `step_secs` is sampled).
    pub truth_interval_secs: f64,
    /// Road geometry.
    pub road: RoadConfig,
    /// Background traffic.
    pub traffic: TrafficConfig,
    /// The dGPS-equipped test vehicle and its scripted runs.
    pub test_vehicle: TestVehicleConfig,
    /// Camera on the overpass.
    pub camera: CameraConfig,
    /// Traffic radar beside the camera.
    pub radar: RadarConfig,
    /// dGPS receivers (test vehicle and setup) and the site's geodetic anchor.
    pub dgps: DgpsConfig,
    /// How the homography point pairs of the site description are surveyed.
    pub survey: crate::site::SurveyConfig,
}

/// Longest scenario accepted, seconds (one day): `duration_secs = 1e12` used to run (and grow)
/// until memory ran out.
pub const MAX_DURATION_SECS: f64 = 86_400.0;

/// Shortest simulation step accepted, seconds.
pub const MIN_STEP_SECS: f64 = 1e-4;

impl Default for Scenario {
    fn default() -> Self {
        Self {
            name: "default".into(),
            seed: 1,
            duration_secs: 60.0,
            start_unix_secs: 1_781_557_200,
            step_secs: 0.01,
            truth_interval_secs: 0.01,
            road: RoadConfig::default(),
            traffic: TrafficConfig::default(),
            test_vehicle: TestVehicleConfig::default(),
            camera: CameraConfig::default(),
            radar: RadarConfig::default(),
            dgps: DgpsConfig::default(),
            survey: crate::site::SurveyConfig::default(),
        }
    }
}

impl Scenario {
    /// Parses a scenario from TOML text.
    ///
    /// # Errors
    /// [`SimError::Toml`] for malformed TOML or unknown fields, [`SimError::InvalidScenario`]
    /// when a value is out of range (see [`Scenario::validate`]).
    pub fn from_toml_str(text: &str) -> Result<Self, SimError> {
        let s: Self = toml::from_str(text).map_err(|e| SimError::Toml {
            detail: e.to_string(),
        })?;
        s.validate()?;
        Ok(s)
    }

    /// Loads a scenario file.
    ///
    /// # Errors
    /// [`SimError::Io`] when the file cannot be read, otherwise as [`Scenario::from_toml_str`].
    pub fn load(path: &Path) -> Result<Self, SimError> {
        let text = std::fs::read_to_string(path).map_err(|e| SimError::Io {
            path: path.to_path_buf(),
            detail: e.to_string(),
        })?;
        let mut s = Self::from_toml_str(&text)?;
        if let Some(od) = s.road.opendrive.as_mut()
            && od.path.is_relative()
            && let Some(dir) = path.parent()
        {
            od.path = dir.join(&od.path);
        }
        Ok(s)
    }

    /// The scenario as TOML text.
    ///
    /// # Errors
    /// [`SimError::Toml`] if serialisation fails (it does not for valid values).
    pub fn to_toml_string(&self) -> Result<String, SimError> {
        toml::to_string_pretty(self).map_err(|e| SimError::Toml {
            detail: e.to_string(),
        })
    }

    /// Checks ranges that would make the simulation meaningless or non-terminating.
    ///
    /// # Errors
    /// [`SimError::InvalidScenario`] naming the field and value.
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |field: &'static str, value: f64| {
            Err(SimError::InvalidScenario {
                field,
                value: value.to_string(),
            })
        };
        let pos = |field: &'static str, value: f64| -> Result<(), SimError> {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                bad(field, value)
            }
        };
        pos("duration_secs", self.duration_secs)?;
        // bounded work per scenario: a day at most, steps of at least 0.1 ms
        if self.duration_secs > MAX_DURATION_SECS {
            return bad("duration_secs", self.duration_secs);
        }
        pos("step_secs", self.step_secs)?;
        if !(MIN_STEP_SECS..=0.1).contains(&self.step_secs) {
            return bad("step_secs", self.step_secs);
        }
        pos("truth_interval_secs", self.truth_interval_secs)?;
        pos("road.lane_width_m", self.road.lane_width_m)?;
        match (self.road.source, &self.road.opendrive) {
            (RoadSource::Opendrive, None) => {
                return Err(SimError::InvalidScenario {
                    field: "road.opendrive",
                    value: "missing (required by source = \"opendrive\")".into(),
                });
            }
            (RoadSource::Opendrive, Some(od)) => {
                pos("road.opendrive.sample_step_m", od.sample_step_m)?;
                if od.through_lanes.is_empty() || od.through_lanes.len() > 6 {
                    return bad(
                        "road.opendrive.through_lanes",
                        od.through_lanes.len() as f64,
                    );
                }
                if od.through_lanes.iter().any(Vec::is_empty) || od.accel_lane.is_empty() {
                    return Err(SimError::InvalidScenario {
                        field: "road.opendrive.through_lanes",
                        value: "a lane chain is empty".into(),
                    });
                }
                if let Some(l) = od.accel_lane_length_m {
                    pos("road.opendrive.accel_lane_length_m", l)?;
                }
            }
            (RoadSource::Parametric, _) => {}
        }
        if self.road.main_lanes < 1 || self.road.main_lanes > 6 {
            return bad("road.main_lanes", f64::from(self.road.main_lanes));
        }
        if self.road.accel_lane_start_x_m <= self.road.accel_lane_end_x_m {
            return bad("road.accel_lane_start_x_m", self.road.accel_lane_start_x_m);
        }
        if self.road.start_x_m <= self.road.accel_lane_start_x_m {
            return bad("road.start_x_m", self.road.start_x_m);
        }
        if self.road.end_x_m >= self.road.accel_lane_end_x_m {
            return bad("road.end_x_m", self.road.end_x_m);
        }
        pos("camera.rate_hz", self.camera.rate_hz)?;
        pos("camera.focal_px", self.camera.focal_px)?;
        pos("camera.height_m", self.camera.height_m)?;
        pos("radar.cycle_secs", self.radar.cycle_secs)?;
        pos("radar.max_range_m", self.radar.max_range_m)?;
        pos("dgps.rate_hz", self.dgps.rate_hz)?;
        if self.traffic.main_inflow_veh_per_min < 0.0 || self.traffic.ramp_inflow_veh_per_min < 0.0
        {
            return bad(
                "traffic.main_inflow_veh_per_min",
                self.traffic.main_inflow_veh_per_min,
            );
        }
        let mix = self.traffic.class_mix;
        if mix.iter().any(|p| !p.is_finite() || *p < 0.0) || mix.iter().sum::<f64>() <= 0.0 {
            return bad("traffic.class_mix", mix.iter().sum());
        }
        for p in [
            self.camera.miss_start_prob,
            self.camera.class_confusion_prob,
            self.radar.dropout_start_prob,
            self.radar.split_start_prob,
        ] {
            if !(0.0..=1.0).contains(&p) {
                return bad("probability", p);
            }
        }
        Ok(())
    }
}

/// Parametric highway segment (all positions in the Setup frame).
///
/// Traffic drives towards the sensor setup, in `-x` (the camera looks down the road at
/// oncoming vehicles, so their front faces the sensors: paper Fig. 3, and the radar sees them
/// first at 200 m and beyond). Travelling in `-x`, the drivers' right is `+y`, so lane 0 is the
/// leftmost (fast) lane at the smallest `y`, and the acceleration lane, index `main_lanes`,
/// joins on the right (largest `y`). Upstream of `accel_lane_start_x_m` the on-ramp runs
/// straight at `ramp_angle_deg` to the main road and meets the acceleration lane there.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RoadConfig {
    /// Number of straight through lanes (the paper's site: two).
    pub main_lanes: u8,
    /// Lane width, metres (US interstate standard 12 ft = 3.66 m).
    pub lane_width_m: f64,
    /// Setup `y` of lane 0's centre line, metres. Default: the camera sits above the line between
    /// the two through lanes.
    pub lane0_centre_y_m: f64,
    /// Where vehicles enter (upstream end), Setup `x`, metres.
    pub start_x_m: f64,
    /// Where vehicles leave (downstream, behind the sensors), Setup `x`, metres.
    pub end_x_m: f64,
    /// Start of the parallel acceleration lane (the ramp's gore), Setup `x`, metres.
    pub accel_lane_start_x_m: f64,
    /// End of the usable acceleration lane, Setup `x`, metres.
    pub accel_lane_end_x_m: f64,
    /// Angle of the on-ramp to the main road upstream of the acceleration lane, degrees.
    pub ramp_angle_deg: f64,
    /// Setup `y` of a guard rail (radar multipath mirror), metres: right of the acceleration
    /// lane by default.
    pub guard_rail_y_m: f64,
    /// Where the lanes come from: the parametric description above (the default) or an
    /// OpenDRIVE map (`source = "opendrive"` with an `[road.opendrive]` table). With a map, the
    /// parametric geometry fields above are not used, except `guard_rail_y_m`.
    #[serde(skip_serializing_if = "RoadSource::is_parametric")]
    pub source: RoadSource,
    /// The OpenDRIVE road, required when `source = "opendrive"`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub opendrive: Option<OpenDriveRoadConfig>,
}

/// Where a scenario's road geometry comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RoadSource {
    /// Straight lanes and a slanted on-ramp from [`RoadConfig`]'s numbers.
    #[default]
    Parametric,
    /// Lane centre lines derived from an OpenDRIVE map ([`OpenDriveRoadConfig`]).
    Opendrive,
}

impl RoadSource {
    /// True for [`RoadSource::Parametric`] (the default, not written out).
    #[must_use]
    pub fn is_parametric(&self) -> bool {
        *self == Self::Parametric
    }
}

/// One lane of an OpenDRIVE road: the road's `id` and the lane's `id` (negative: right of the
/// reference line, driven in the direction of increasing `s`; positive: left, driven against it).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaneRef {
    /// OpenDRIVE road id.
    pub road: String,
    /// OpenDRIVE lane id.
    pub lane: i32,
}

/// A 2-D rigid pose: where the Setup frame lies in the map frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapPose {
    /// Map `x` of the Setup origin (the camera mount projected onto the road), metres.
    pub x_m: f64,
    /// Map `y` of the Setup origin, metres.
    pub y_m: f64,
    /// Direction of Setup `x` (the camera's boresight, looking at oncoming traffic), degrees
    /// counter-clockwise from map `x`.
    pub yaw_deg: f64,
}

/// A road taken from an OpenDRIVE map.
///
/// Each lane of the simulator is a chain of OpenDRIVE lanes in driving order (a road's lane,
/// the junction's connecting lane, the next road's lane). Their centre lines are sampled from
/// the map every `sample_step_m`, moved into the Setup frame with `setup_in_map`, and become
/// the simulator's lane polylines. The first through lane's centre line is the reference line:
/// a vehicle's longitudinal position `s` is the arc length along it of the vehicle's projection,
/// and every lane is described by its signed lateral offset from it (positive to the drivers'
/// right, like Setup `y` on the parametric road). The acceleration lane begins where the
/// ramp's centre line first lies one lane width (within 0.25 m) beside the last through lane's,
/// and ends where its chain ends in the map unless `accel_lane_length_m` says otherwise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpenDriveRoadConfig {
    /// The `.xodr` file. A relative path is taken relative to the scenario file's folder by
    /// [`Scenario::load`] (and relative to the working directory otherwise).
    pub path: std::path::PathBuf,
    /// Where the Setup frame lies in the map frame (`map_from_setup`).
    pub setup_in_map: MapPose,
    /// The through lanes, left to right (each a chain of map lanes in driving order).
    pub through_lanes: Vec<Vec<LaneRef>>,
    /// The on-ramp continued by the acceleration lane, in driving order.
    pub accel_lane: Vec<LaneRef>,
    /// Usable length of the acceleration lane from its start, metres along the reference line
    /// (default: to the end of the `accel_lane` chain in the map). It may reach beyond the
    /// map's end: a lane that runs to the end of the map's last road continues there, as far
    /// as the map says, so its end is a choice; beyond the map the lanes go on straight.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accel_lane_length_m: Option<f64>,
    /// Spacing of the centre-line samples, metres (default 0.5 m: the chord of a 50 m radius
    /// bend, the tightest in `highway_merge.xodr`, then deviates by 0.6 mm from the arc).
    #[serde(default = "default_sample_step")]
    pub sample_step_m: f64,
}

fn default_sample_step() -> f64 {
    0.5
}

impl Default for RoadConfig {
    fn default() -> Self {
        Self {
            main_lanes: 2,
            lane_width_m: 3.66,
            lane0_centre_y_m: -1.83,
            start_x_m: 380.0,
            end_x_m: -120.0,
            accel_lane_start_x_m: 150.0,
            accel_lane_end_x_m: -60.0,
            ramp_angle_deg: 4.0,
            guard_rail_y_m: 7.8,
            source: RoadSource::Parametric,
            opendrive: None,
        }
    }
}

/// IDM parameters (Treiber's intelligent driver model).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IdmParams {
    /// Desired speed mean, m/s (D, movsim: 30 m/s).
    pub v0_mps: f64,
    /// Desired speed spread (standard deviation across drivers), m/s (E).
    pub v0_sigma_mps: f64,
    /// Safe time headway, seconds (D, movsim: 1.4 s).
    pub time_headway_secs: f64,
    /// Minimum gap, metres (D: 2 m).
    pub min_gap_m: f64,
    /// Maximum acceleration, m/s^2 (D: 0.3-1.0; 1.0 from Treiber & Kesting's highway set).
    pub accel_mps2: f64,
    /// Comfortable deceleration, m/s^2 (D: 1.5-3).
    pub decel_mps2: f64,
    /// Acceleration exponent (D: 4).
    pub delta: f64,
}

impl Default for IdmParams {
    fn default() -> Self {
        Self {
            v0_mps: 30.0,
            v0_sigma_mps: 2.5,
            time_headway_secs: 1.4,
            min_gap_m: 2.0,
            accel_mps2: 1.0,
            decel_mps2: 2.0,
            delta: 4.0,
        }
    }
}

/// MOBIL lane-change and gap-acceptance parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MobilParams {
    /// Politeness factor (D, movsim: 0.1).
    pub politeness: f64,
    /// Incentive threshold, m/s^2 (D, movsim: 0.4).
    pub threshold_mps2: f64,
    /// Maximum safe deceleration imposed on the new follower, m/s^2 (D: 4).
    pub safe_decel_mps2: f64,
    /// Bias towards the right lane, m/s^2 (D, movsim: 0.05 cars; trucks use 4x).
    pub right_bias_mps2: f64,
    /// Duration of a lane change, seconds (D, movsim: 4 s).
    pub lane_change_secs: f64,
    /// How often a driver reconsiders its lane, seconds (E).
    pub decision_interval_secs: f64,
    /// Minimum accepted lag gap for a merge, seconds of the new follower's speed (E; merging
    /// studies report that large gaps are often rejected, small ones rarely accepted).
    pub merge_lag_gap_secs: f64,
    /// Minimum accepted lead gap for a merge, seconds of own speed (E).
    pub merge_lead_gap_secs: f64,
    /// Earliest merge point, fraction of the acceleration lane (M: merges happen mostly in the
    /// middle of the acceleration lane). Each driver draws a preferred point uniformly in
    /// `[merge_fraction_min, merge_fraction_max]`.
    pub merge_fraction_min: f64,
    /// Latest preferred merge point, fraction of the acceleration lane.
    pub merge_fraction_max: f64,
}

impl Default for MobilParams {
    fn default() -> Self {
        Self {
            politeness: 0.1,
            threshold_mps2: 0.4,
            safe_decel_mps2: 4.0,
            right_bias_mps2: 0.05,
            lane_change_secs: 4.0,
            decision_interval_secs: 1.0,
            merge_lag_gap_secs: 0.8,
            merge_lead_gap_secs: 0.5,
            merge_fraction_min: 0.15,
            merge_fraction_max: 0.65,
        }
    }
}

/// Background traffic.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrafficConfig {
    /// Poisson inflow on the through lanes, vehicles per minute (paper: about 20 per minute in
    /// total in the field of view).
    pub main_inflow_veh_per_min: f64,
    /// Poisson inflow on the on-ramp, vehicles per minute (movsim's ramp default: 900 veh/h; a
    /// California entry ramp in the afternoon: a few per minute, E).
    pub ramp_inflow_veh_per_min: f64,
    /// Share of the through-lane inflow per lane, left to right (normalised).
    pub lane_share: Vec<f64>,
    /// Class shares `[car, bus, truck, motorcycle]` (normalised; E: about 10 % trucks).
    pub class_mix: [f64; 4],
    /// On-ramp entry speed range, m/s (E: 60-90 km/h).
    pub ramp_entry_speed_mps: [f64; 2],
    /// Minimum time headway between spawns in one lane, seconds (a new vehicle waits at the
    /// entry until it has this headway and a safe gap).
    pub min_spawn_headway_secs: f64,
    /// Car-following parameters of cars (other classes are scaled, see `truck_*`).
    pub idm: IdmParams,
    /// Lane changes and merges.
    pub mobil: MobilParams,
    /// Truck and bus desired-speed factor (D, movsim: 0.7, capped at 80 km/h = 22.2 m/s).
    pub truck_v0_factor: f64,
    /// Truck and bus acceleration factor (D: 0.8).
    pub truck_accel_factor: f64,
    /// Truck and bus headway factor (D: 1.2).
    pub truck_headway_factor: f64,
}

impl Default for TrafficConfig {
    fn default() -> Self {
        Self {
            main_inflow_veh_per_min: 16.0,
            ramp_inflow_veh_per_min: 4.0,
            lane_share: vec![0.45, 0.55],
            class_mix: [0.86, 0.01, 0.10, 0.03],
            ramp_entry_speed_mps: [16.7, 25.0],
            min_spawn_headway_secs: 1.0,
            idm: IdmParams::default(),
            mobil: MobilParams::default(),
            truck_v0_factor: 0.7,
            truck_accel_factor: 0.8,
            truck_headway_factor: 1.2,
        }
    }
}

/// What a test-vehicle run does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunKind {
    /// Enter the highway from the on-ramp and merge.
    HighwayEntry,
    /// Drive straight through in one through lane.
    Straight,
}

/// One phase of a scripted speed profile.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProfilePhase {
    /// Duration, seconds.
    pub duration_secs: f64,
    /// Commanded acceleration, m/s^2 (negative: braking).
    pub accel_mps2: f64,
}

/// One scripted run of the test vehicle (paper V: 7 highway entries, 3 straight drives,
/// accelerating and braking on purpose).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TestRun {
    /// Simulation time the vehicle enters the road, seconds after the start.
    pub start_secs: f64,
    /// Entry or straight drive.
    pub kind: RunKind,
    /// Through lane for straight runs (0 = leftmost); ignored for entries.
    #[serde(default)]
    pub lane: u8,
    /// Speed at entry, m/s.
    pub initial_speed_mps: f64,
    /// Setup `x` at which an entry run starts its merge (if the gap is safe; otherwise at the
    /// next safe gap), metres.
    #[serde(default = "default_merge_x")]
    pub merge_at_x_m: f64,
    /// Scripted acceleration phases. The commanded acceleration is capped by IDM towards the
    /// vehicle ahead (and the end of the acceleration lane), so the script never causes a
    /// collision; after the last phase the driver follows IDM with the speed reached (at least
    /// 22 m/s) as its desired speed.
    pub profile: Vec<ProfilePhase>,
}

fn default_merge_x() -> f64 {
    80.0
}

/// The dGPS-equipped test vehicle (the paper's BMW 7 Series).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TestVehicleConfig {
    /// Length, metres (BMW 7 Series G11: 5.098 m).
    pub length_m: f64,
    /// Width, metres (G11: 1.902 m).
    pub width_m: f64,
    /// Height, metres (G11: 1.467 m).
    pub height_m: f64,
    /// dGPS antenna position relative to the front centre, vehicle frame `[x forward, y left,
    /// z up]`, metres (E: roof antenna 2.3 m behind the front, on the centre line).
    pub antenna_offset_m: [f64; 3],
    /// The runs.
    pub runs: Vec<TestRun>,
}

impl Default for TestVehicleConfig {
    fn default() -> Self {
        Self {
            length_m: 5.098,
            width_m: 1.902,
            height_m: 1.467,
            antenna_offset_m: [-2.3, 0.0, 1.45],
            runs: Vec::new(),
        }
    }
}

/// The overpass camera and its detector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraConfig {
    /// Sensor id of the camera.
    pub sensor_id: u16,
    /// Frame rate, Hz (suggested default: 25).
    pub rate_hz: f64,
    /// Image size `[width, height]`, pixels (1920x1080).
    pub image_size_px: [u32; 2],
    /// Focal length, pixels (suggested 4300-5400; 5000 gives HFOV 21.7 deg and a car about 65 px
    /// wide at 135 m).
    pub focal_px: f64,
    /// Brown-Conrady distortion `[k1, k2, p1, p2, k3]` (E: mild barrel of a long lens).
    pub distortion: [f64; 5],
    /// Camera position in Setup `[x, y]`, metres (the Setup origin is the mount projected onto
    /// the road, so `[0, 0]` by definition).
    pub position_m: [f64; 2],
    /// Height of the optical centre above the road, metres (suggested: about 7 m).
    pub height_m: f64,
    /// Pitch below the horizon, degrees (suggested: about 7 deg; 6 deg puts the lower image edge
    /// on the road at 33 m).
    pub pitch_deg: f64,
    /// Yaw from Setup `x`, degrees (counter-clockwise).
    pub yaw_deg: f64,
    /// Roll, degrees.
    pub roll_deg: f64,
    /// Fast part of the box-edge noise: stationary standard deviation as a fraction of the box
    /// dimension, AR(1) with `edge_noise_rho` per frame. Together with the slow part the total
    /// is `sqrt(0.020^2 + 0.015^2) = 2.5 %` of the box size (suggested 2-3 %, which reproduces
    /// the paper's mean IoU of 0.89).
    pub edge_noise_frac: f64,
    /// AR(1) correlation of the fast edge noise from frame to frame (suggested 0.7).
    pub edge_noise_rho: f64,
    /// Slow part of the box-edge noise, fraction of the box dimension (E): a detector's box for
    /// one vehicle is biased in a way that changes only as its appearance does (aspect, shadow,
    /// occluding edges), over seconds. Without it, a smoothing tracker averages the camera's
    /// error away far below the paper's camera column (Table I: x sd 0.50 m); with 1.5 % and
    /// 2 s the camera-only tracked x sd over 35-135 m came out at 0.46 m against the
    /// simulator's truth (example `tracked_errors`, paper experiment, trajx-pipeline defaults).
    pub edge_noise_slow_frac: f64,
    /// Correlation time of the slow edge noise (first-order Gauss-Markov), seconds (E).
    pub edge_noise_slow_secs: f64,
    /// Probability per frame that a visible vehicle starts a run of missed detections (E).
    pub miss_start_prob: f64,
    /// Longest run of missed frames (paper V: never more than 0.3 s, i.e. 7 frames at 25 Hz).
    pub max_miss_frames: u32,
    /// Box height below which nothing is detected, pixels (E: the paper's YOLOv3 sees a 1080p
    /// frame scaled to its 608 px input, where a 40 px box is 13 px, about the smallest it
    /// finds). A car's box is about 64 px tall at 135 m and 46 px at 180 m with the default lens.
    pub min_box_height_px: f64,
    /// Box height from which recall is full, pixels (E; SENSOR-MODELS suggests recall 0.90-0.98
    /// for boxes over 50 px, the bursty misses provide that); recall ramps linearly in between.
    pub full_recall_box_height_px: f64,
    /// A region of the road hidden from the camera, Setup `[x_min, x_max, y_min, y_max]`,
    /// metres: a vehicle whose front centre lies inside is not seen. Default: the on-ramp
    /// upstream of 140 m, because at the paper's site "a vehicle entering the highway becomes
    /// visible at a distance of just over 135 m" (paper IV) while straight-through traffic is
    /// seen farther (its Fig. 6 goes to 180 m); what hides the ramp (embankment, vegetation) is
    /// not stated, so a box is the simplest model of it.
    pub hidden_region_m: Option<[f64; 4]>,
    /// Fraction of a box that must be unoccluded by nearer vehicles for it to be detected.
    pub min_visible_fraction: f64,
    /// Fraction of a box that must lie inside the image for it to be detected (the box is then
    /// clipped to the image, as a detector reports it).
    pub min_in_image_fraction: f64,
    /// Mean false positives per frame (E: 0.01-0.1).
    pub false_positives_per_frame: f64,
    /// Probability per detection of reporting a confusable class instead of the true one (E).
    pub class_confusion_prob: f64,
    /// Mean detection score (paper V: 0.91).
    pub score_mean: f64,
    /// Standard deviation of the score (E).
    pub score_sigma: f64,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            sensor_id: 1,
            rate_hz: 25.0,
            image_size_px: [1920, 1080],
            focal_px: 5000.0,
            distortion: [-0.06, 0.02, 0.0, 0.0, 0.0],
            position_m: [0.0, 0.0],
            height_m: 7.0,
            pitch_deg: 6.0,
            yaw_deg: 0.0,
            roll_deg: 0.0,
            edge_noise_frac: 0.020,
            edge_noise_rho: 0.7,
            edge_noise_slow_frac: 0.015,
            edge_noise_slow_secs: 2.0,
            miss_start_prob: 0.015,
            max_miss_frames: 7,
            min_box_height_px: 40.0,
            full_recall_box_height_px: 60.0,
            hidden_region_m: Some([140.0, 10_000.0, 4.3, 1_000.0]),
            min_visible_fraction: 0.5,
            min_in_image_fraction: 0.6,
            false_positives_per_frame: 0.05,
            class_confusion_prob: 0.02,
            score_mean: 0.91,
            score_sigma: 0.05,
        }
    }
}

/// How the simulator emits radar cycles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum RadarOutput {
    /// Typed [`trajx_core::RadarFrame`]s only (a little faster when no one needs the bytes).
    Frames,
    /// Typed frames and the ARS548 object-list datagram of each cycle (the default).
    #[default]
    Both,
}

/// The traffic radar (ARS548-like object lists).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RadarConfig {
    /// Sensor id of the radar.
    pub sensor_id: u16,
    /// Cycle time, seconds (D: ARS548 50-100 ms configurable; 60 ms = 16.7 Hz).
    pub cycle_secs: f64,
    /// Cycle-time jitter (standard deviation), seconds (E).
    pub cycle_jitter_secs: f64,
    /// Mount position in Setup `[x, y]`, metres (beside the camera).
    pub position_m: [f64; 2],
    /// Mount yaw from Setup `x`, degrees.
    pub yaw_deg: f64,
    /// Mount height above the road, metres (on the overpass beside the camera; the object list
    /// is on the road plane, so the model does not use it: it is exported for the pipeline).
    pub height_m: f64,
    /// Maximum range, metres (issue: up to 250 m).
    pub max_range_m: f64,
    /// Minimum range, metres (the radar looks down the road from the overpass).
    pub min_range_m: f64,
    /// Half azimuth field of view, degrees (ARS408 far ±9 deg, near ±60 deg; ARS548 ±60 deg).
    pub half_fov_deg: f64,
    /// Range standard deviation, metres (suggested 0.25 m).
    pub range_sigma_m: f64,
    /// Azimuth standard deviation, degrees (suggested 0.1-0.15 deg).
    pub azimuth_sigma_deg: f64,
    /// Range-rate standard deviation, m/s (suggested 0.1 m/s).
    pub range_rate_sigma_mps: f64,
    /// Tangential velocity standard deviation, m/s (E: derived by the radar's tracker from
    /// azimuth changes, so much worse than the range rate).
    pub tangential_velocity_sigma_mps: f64,
    /// Correlation time of all object errors (first-order Gauss-Markov, so the per-cycle
    /// correlation is `exp(-cycle_secs / error_correlation_secs)`), seconds (E: an object list is
    /// the output of the radar's own tracker, whose position follows the dominant scatterer of
    /// the body as the aspect changes, so errors wander over seconds rather than jitter; with
    /// 2 s the radar-only tracked x sd over 35-135 m came out at 0.21 m against the simulator's
    /// truth, paper 0.29 m including its dGPS and clock errors; with a correlation of 0.8 per
    /// cycle (0.27 s) it was 0.09 m).
    pub error_correlation_secs: f64,
    /// Length estimate standard deviation, metres (suggested 0.5 m).
    pub length_sigma_m: f64,
    /// Width estimate standard deviation, metres (E).
    pub width_sigma_m: f64,
    /// Report a height estimate (the paper's radar does; ARS548 does not).
    pub report_height: bool,
    /// Height estimate standard deviation, metres (E).
    pub height_sigma_m: f64,
    /// Heading standard deviation, degrees (E).
    pub heading_sigma_deg: f64,
    /// Probability per cycle that an object starts a drop-out (E).
    pub dropout_start_prob: f64,
    /// Longest drop-out, cycles (E).
    pub max_dropout_cycles: u32,
    /// Mean new multipath ghosts per cycle (a real object mirrored at the guard rail, E).
    pub ghosts_per_cycle: f64,
    /// Mean ghost lifetime, cycles (E).
    pub ghost_mean_cycles: f64,
    /// Probability per cycle that a long vehicle (over `split_min_length_m`) splits in two (E).
    pub split_start_prob: f64,
    /// Minimum length of a vehicle that can split, metres.
    pub split_min_length_m: f64,
    /// Mean split lifetime, cycles (E).
    pub split_mean_cycles: f64,
    /// Typed frames only, or frames and datagrams.
    pub output: RadarOutput,
}

impl Default for RadarConfig {
    fn default() -> Self {
        Self {
            sensor_id: 2,
            cycle_secs: 0.06,
            cycle_jitter_secs: 0.0005,
            position_m: [0.0, -0.8],
            yaw_deg: 0.0,
            height_m: 6.8,
            max_range_m: 250.0,
            min_range_m: 10.0,
            half_fov_deg: 30.0,
            range_sigma_m: 0.25,
            azimuth_sigma_deg: 0.15,
            range_rate_sigma_mps: 0.1,
            tangential_velocity_sigma_mps: 0.3,
            error_correlation_secs: 2.0,
            length_sigma_m: 0.5,
            width_sigma_m: 0.2,
            report_height: true,
            height_sigma_m: 0.3,
            heading_sigma_deg: 1.0,
            dropout_start_prob: 0.01,
            max_dropout_cycles: 5,
            ghosts_per_cycle: 0.02,
            ghost_mean_cycles: 5.0,
            split_start_prob: 0.01,
            split_min_length_m: 8.0,
            split_mean_cycles: 10.0,
            output: RadarOutput::Both,
        }
    }
}

/// dGPS receivers and the site's geodetic anchor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DgpsConfig {
    /// Output rate of the test vehicle's receiver, Hz (paper: 100 Hz).
    pub rate_hz: f64,
    /// Horizontal accuracy as 2DRMS (twice the RMS radial error, about the 95 % radius),
    /// metres; the per-axis standard deviation is `horizontal_2drms_m / (2 sqrt 2)`. Default
    /// 0.2 m: the paper says "a localization accuracy of about 20 cm" and "the radial inaccuracy
    /// should be below 20 cm", and its camera `y` standard deviation of 0.10 m (Table I, which
    /// includes the dGPS error) leaves no room for 0.2 m per axis, so 20 cm is read as a 95 %
    /// radial bound (0.071 m per axis).
    pub horizontal_2drms_m: f64,
    /// Vertical standard deviation, metres (E: about twice the per-axis horizontal one).
    pub vertical_sigma_m: f64,
    /// Correlation time of the position error (first-order Gauss-Markov), seconds (E: DGPS
    /// errors wander over seconds; they are not white at 100 Hz).
    pub error_correlation_secs: f64,
    /// Heading standard deviation, degrees (D, OxTS: 0.1 deg).
    pub heading_sigma_deg: f64,
    /// Speed standard deviation, m/s (D, RT3000: 0.05 km/h).
    pub speed_sigma_mps: f64,
    /// Constant clock offset of the vehicle's clock against the setup's, seconds (NTP; paper:
    /// about 10 ms).
    pub clock_offset_secs: f64,
    /// Clock drift, seconds per second (E: 0 with NTP discipline).
    pub clock_drift: f64,
    /// Latitude of the Setup origin, degrees (a highway entry in California).
    pub origin_lat_deg: f64,
    /// Longitude of the Setup origin, degrees.
    pub origin_lon_deg: f64,
    /// Ellipsoidal height of the Setup origin (road surface), metres.
    pub origin_height_m: f64,
    /// Azimuth of Setup `x`, degrees clockwise from true north.
    pub setup_azimuth_deg: f64,
    /// Geoid separation reported in GGA, metres (E: about -32 m in the Bay Area).
    pub geoid_separation_m: f64,
    /// Setup's own dGPS antenna position in Setup `[x, y, z]`, metres.
    pub setup_antenna_m: [f64; 3],
    /// Standard deviation of the setup's surveyed (averaged) position, metres per axis.
    pub setup_position_sigma_m: f64,
    /// Standard deviation of the setup's surveyed heading, degrees.
    pub setup_heading_sigma_deg: f64,
}

impl Default for DgpsConfig {
    fn default() -> Self {
        Self {
            rate_hz: 100.0,
            horizontal_2drms_m: 0.2,
            vertical_sigma_m: 0.15,
            error_correlation_secs: 5.0,
            heading_sigma_deg: 0.1,
            speed_sigma_mps: 0.014,
            clock_offset_secs: 0.010,
            clock_drift: 0.0,
            origin_lat_deg: 37.4419,
            origin_lon_deg: -122.1430,
            origin_height_m: 0.0,
            setup_azimuth_deg: 135.0,
            geoid_separation_m: -32.0,
            setup_antenna_m: [0.0, 0.5, 7.5],
            setup_position_sigma_m: 0.02,
            setup_heading_sigma_deg: 0.05,
        }
    }
}
