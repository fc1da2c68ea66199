//! Scenario simulator for trajx-rs: highway-merge traffic seen by an overpass camera, a traffic
//! radar and the test vehicle's dGPS, producing the same raw inputs the pipeline consumes
//! (detection frames, radar object lists and ARS548 datagrams, NMEA) plus the ground truth.
//!
//! It reproduces the experiment of the paper's sections IV-V: a highway entry with two through
//! lanes and an acceleration lane, a camera about 7 m above the road looking down it (vehicles
//! visible from about 135 m to 35 m on the entry lane), a radar beside it, about 20 vehicles per
//! minute, and a dGPS-equipped test vehicle doing highway entries and straight drives while
//! accelerating and braking. Every random draw comes from ChaCha8 streams derived from the
//! scenario's seed, so a seed fixes every byte of the output.
//!
//! The road is parametric (straight lanes and a slanted ramp) or taken from an OpenDRIVE map
//! through trajx-map (`[road] source = "opendrive"`: the map's lane centre lines, moved into the
//! Setup frame by a given pose, become the lanes; see [`OpenDriveRoadConfig`] and
//! `fixtures/scenarios/merge_xodr.toml` on esmini's `highway_merge.xodr`).
//!
//! Modules: [`scenario`] (TOML scenario files, all tuning constants with units and sources),
//! [`road`] and [`traffic`] (IDM + MOBIL), [`camera`], [`radar`] and [`dgps`] (sensor models),
//! [`site`] (what the pipeline needs to configure itself), [`sim`] (the event stream), [`output`]
//! (ground truth as JSON / CSV, dGPS as NMEA / CSV) and, with the `live` feature, `live`
//! (real-time streaming over UDP and a channel).
//!
//! # Calibration and assumptions
//!
//! Defaults start from `../shared/design/SENSOR-MODELS.md` and are documented field by field in
//! [`scenario`]. Decisions that were not given there:
//! - The camera's far limit is the detector's smallest box (40 px at 1080p, 13 px at YOLOv3's
//!   608 px input) plus a hidden region on the on-ramp beyond 140 m (the paper's "visible at
//!   just over 135 m" for entering vehicles, while straight traffic is seen farther).
//! - The box's lower edge is the front tyres' contact with the road, not the bumper: the
//!   footpoint lies about one front overhang (0.9 m for a car) behind the front centre, a camera
//!   `x` bias of the same sign as the paper's (-0.56 m).
//! - Box-edge noise is 2.5 % of the box size in total, split into a fast AR(1) part (2 %,
//!   0.7 per frame) and a slow part (1.5 %, 2 s); radar errors wander with a 2 s correlation
//!   time. Measured with the `tracked_errors` example (benches package) through trajx-pipeline's defaults on the
//!   paper experiment against the simulator's truth (so without the paper's dGPS and clock
//!   errors), Table I style: camera x bias -1.10 m sd 0.46 m, y -0.14 / 0.18; radar x -0.04 /
//!   0.21, y 0.02 / 0.22; fused x -0.09 / 0.20, y -0.05 / 0.09 (paper: camera -0.56 (0.50),
//!   0.04 (0.10); radar 0.08 (0.29), -0.11 (0.24); fused -0.06 (0.29), -0.06 (0.11)). Without the
//!   slow parts the tracked standard deviations were half to a third of the paper's, i.e. the
//!   simulator flattered the tracker.
//! - Why the camera `x` bias is larger than the paper's: clean boxes (no edge noise) put the
//!   footpoint 0.87-0.90 m behind the front centre over 35-135 m, the front overhang of the
//!   tyre-contact model; the rest is the slow edge noise of the few runs (the test vehicle's
//!   mean bottom-edge error per 20 m bin over the 10 runs of seed 1032 is -0.3 to -1.6 px,
//!   within 1.5 standard errors of zero if each run gives one independent slow-noise draw per
//!   bin). With the paper
//!   experiment re-seeded 1 to 6 the tracked camera `x` bias came out -0.98, -0.68, -0.98, -1.02,
//!   -0.89, -0.99 m (sd 0.27-0.35 m). The paper gives no figure for where its detector's lower
//!   box edge lies (it takes it for the lower front centre, III-B), so there is no sourced reason
//!   to move the footpoint towards the bumper; the model stays, and the de-biasing the paper
//!   applies removes the offset either way.
//! - The paper's dGPS "about 20 cm" is read as a 95 % radial bound (2DRMS), 0.071 m per axis,
//!   since its camera `y` sd of 0.10 m includes the dGPS error.
//!
//! ```
//! use trajx_sim::{Scenario, SimEventKind, Simulation};
//!
//! let scenario = Scenario { duration_secs: 5.0, seed: 7, ..Scenario::default() };
//! let mut sim = Simulation::new(&scenario).unwrap();
//! let mut camera_frames = 0;
//! let mut last = trajx_core::Timestamp::EPOCH;
//! for event in sim.by_ref() {
//!     assert!(event.t >= last, "events come in time order");
//!     last = event.t;
//!     if let SimEventKind::CameraFrame(_) = event.kind {
//!         camera_frames += 1;
//!     }
//! }
//! assert!((124..=126).contains(&camera_frames)); // 25 Hz for 5 s
//! assert!(!sim.ground_truth().is_empty());
//! ```

pub mod camera;
pub mod dgps;
#[cfg(feature = "live")]
pub mod live;
pub mod output;
pub mod radar;
pub mod road;
pub mod scenario;
pub mod sim;
pub mod site;
pub mod traffic;

pub use scenario::{
    CameraConfig, DgpsConfig, IdmParams, LaneRef, MapPose, MobilParams, OpenDriveRoadConfig,
    ProfilePhase, RadarConfig, RadarOutput, RoadConfig, RoadSource, RunKind, Scenario, TestRun,
    TestVehicleConfig, TrafficConfig,
};
pub use sim::{SimEvent, SimEventKind, Simulation, TruthSample, VehicleTruth};
pub use site::{SURVEY_RANSAC_THRESHOLD_M, SiteDescription, SurveyPairs};
pub use traffic::VehicleState;

use std::path::PathBuf;

/// Errors of the simulator.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A scenario file could not be parsed.
    #[error("scenario TOML: {detail}")]
    Toml {
        /// Parser message.
        detail: String,
    },
    /// A scenario value is out of range.
    #[error("scenario field {field} has an invalid value {value}")]
    InvalidScenario {
        /// Which field.
        field: &'static str,
        /// The value.
        value: String,
    },
    /// Reading or writing a file failed.
    #[error("i/o on {path}: {detail}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS message.
        detail: String,
    },
    /// A geodetic conversion failed (non-finite or out-of-range coordinates).
    #[error("geodesy: {detail}")]
    Geodesy {
        /// trajx-geometry's message.
        detail: String,
    },
    /// An OpenDRIVE road could not be loaded or does not make a highway with an on-ramp.
    #[error("OpenDRIVE road from {path}: {detail}")]
    Map {
        /// The `.xodr` file.
        path: PathBuf,
        /// What is wrong (the map crate's message, or which lane chain fails how).
        detail: String,
    },
    /// A network operation of the live stream failed.
    #[error("live stream network error: {detail}")]
    Network {
        /// The OS message.
        detail: String,
    },
    /// The site's survey does not give a homography (a pixel that does not undistort, or a
    /// failed fit).
    #[error("survey{}: {detail}", point.map(|i| format!(" point {i}")).unwrap_or_default())]
    Survey {
        /// Index into `SiteDescription::homography_points`, when one point is at fault.
        point: Option<usize>,
        /// What failed, with trajx-geometry's message.
        detail: String,
    },
    /// Serialising an output failed.
    #[error("serialising {what}: {detail}")]
    Serialise {
        /// What was being written.
        what: &'static str,
        /// The serialiser's message.
        detail: String,
    },
}
