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
//! Modules: [`scenario`] (TOML scenario files, all tuning constants with units and sources),
//! [`road`] and [`traffic`] (IDM + MOBIL), [`camera`], [`radar`] and [`dgps`] (sensor models),
//! [`site`] (what the pipeline needs to configure itself), [`sim`] (the event stream), [`output`]
//! (ground truth as JSON / CSV, dGPS as NMEA / CSV) and, with the `live` feature, `live`
//! (real-time streaming over UDP and a channel).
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
    CameraConfig, DgpsConfig, IdmParams, MobilParams, ProfilePhase, RadarConfig, RadarOutput,
    RoadConfig, RunKind, Scenario, TestRun, TestVehicleConfig, TrafficConfig,
};
pub use sim::{SimEvent, SimEventKind, Simulation, TruthSample, VehicleTruth};
pub use site::SiteDescription;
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
    /// A network operation of the live stream failed.
    #[error("live stream network error: {detail}")]
    Network {
        /// The OS message.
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
