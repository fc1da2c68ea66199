//! Shared by the simulator-driven tests and examples of trajx-pipeline: the site the daemon's
//! demo builds for a simulated scene (the same homography fit on the surveyed points, region of
//! interest, camera footpoint parameters and radar mount as `trajx-rs demo`), the scene's raw
//! records in emission order with the camera's truth labels, and a pipeline run per mode.

#![expect(
    dead_code,
    clippy::unwrap_used,
    reason = "a module shared by several test binaries: each uses part of it"
)]

use trajx_core::{RawRecord, Trajectory};
use trajx_pipeline::{CameraSite, Output, Pipeline, PipelineConfig, RadarSite};
use trajx_sim::camera::CameraObservation;
use trajx_sim::{Scenario, Simulation, SiteDescription, VehicleTruth};
use trajx_track::{FusionConfig, SensorMode};

/// A simulated scene, run to its end.
pub struct Scene {
    /// The site.
    pub site: SiteDescription,
    /// Raw records in the simulator's emission (time) order.
    pub raw: Vec<RawRecord>,
    /// Every camera frame with its truth labels, in order.
    pub camera: Vec<CameraObservation>,
    /// Ground truth of every vehicle.
    pub truth: Vec<VehicleTruth>,
    /// Simulation start.
    pub start: trajx_core::Timestamp,
    /// Duration, seconds.
    pub duration_secs: f64,
}

/// Runs the shipped scenario `fixtures/scenarios/<name>`.
pub fn scene(name: &str) -> Scene {
    let path = trajx_core::support::fixture(&format!("scenarios/{name}"));
    let scenario = Scenario::load(&path).expect("the shipped scenario");
    let mut sim = Simulation::new(&scenario).unwrap().with_labels();
    let mut raw = Vec::new();
    for ev in sim.by_ref() {
        match ev.kind {
            trajx_sim::SimEventKind::CameraFrame(f) => raw.push(RawRecord::Camera(f)),
            trajx_sim::SimEventKind::RadarFrame(f) => raw.push(RawRecord::Radar(f)),
            _ => {}
        }
    }
    Scene {
        site: sim.site().clone(),
        raw,
        camera: sim.camera_observations().to_vec(),
        truth: sim.ground_truth().to_vec(),
        start: sim.start_time(),
        duration_secs: scenario.duration_secs,
    }
}

/// The camera and radar of the site as `trajx-rs demo` configures them
/// ([`trajx_benches::sites`]).
pub fn sites(site: &SiteDescription) -> (CameraSite, RadarSite) {
    trajx_benches::sites(site).unwrap()
}

/// The trajectories of the scene through the pipeline in `mode`, with the tracker `tracker`
/// (its mode is overridden).
pub fn run(scene: &Scene, mode: SensorMode, tracker: FusionConfig) -> Vec<Trajectory> {
    run_with(scene, mode, tracker, |p| p)
}

/// As [`run`], with the pipeline adjusted by `adjust` before the first record.
pub fn run_with(
    scene: &Scene,
    mode: SensorMode,
    tracker: FusionConfig,
    adjust: impl FnOnce(Pipeline) -> Pipeline,
) -> Vec<Trajectory> {
    let (camera, radar) = sites(&scene.site);
    let cfg = PipelineConfig {
        tracker: FusionConfig { mode, ..tracker },
        ..PipelineConfig::default()
    };
    let mut p = adjust(Pipeline::new(&cfg, vec![camera], vec![radar]).unwrap());
    let mut out = Vec::new();
    for r in &scene.raw {
        out.extend(p.push(r.clone()));
    }
    out.extend(p.finish());
    out.into_iter()
        .filter_map(|o| match o {
            Output::Trajectory(t) => Some(t),
            _ => None,
        })
        .collect()
}

/// The evaluation zone, metres down the road (`EvalConfig::d_min_m..=d_max_m`, 35-135 m).
pub fn zone() -> std::ops::RangeInclusive<f64> {
    let e = trajx_eval::eval::EvalConfig::default();
    e.d_min_m..=e.d_max_m
}

/// `t` with only its samples inside the evaluation zone.
pub fn clip(t: &Trajectory) -> Trajectory {
    let mut c = t.clone();
    c.points.retain(|p| zone().contains(&p.position_m[0]));
    c
}
