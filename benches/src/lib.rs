//! Whole-pipeline benchmarks of trajx-rs (the per-crate benches live in each crate's
//! `benches/`). This library builds the inputs: a simulated scene's raw records and the
//! pipeline configured for its site, as the daemon configures itself.
//!
//! ```no_run
//! let (pipeline, raw) = trajx_benches::scene("scenarios/merge_short.toml", 0.0).unwrap();
//! assert!(!raw.is_empty());
//! # drop(pipeline);
//! ```

pub mod encoding;
pub mod report;

use trajx_core::{RawRecord, SensorId};
use trajx_geometry::{PixelNoise, Polygon, Pose2};
use trajx_pipeline::{CameraSite, Pipeline, PipelineConfig, RadarSite};
use trajx_sim::{Scenario, SimEventKind, Simulation, SiteDescription};

/// Errors building a benchmark scene.
pub type Error = Box<dyn std::error::Error + Send + Sync>;

/// The camera and radar of a simulated site as `trajx-rs demo` configures them: the
/// homography fitted on the undistorted survey ([`SiteDescription::survey_homography`], RANSAC
/// at 0.5 m), the region of interest 30-160 m ([`SiteDescription::camera_roi_px`]), the lens
/// model, 1 m footpoint sigma along the line of sight and a 2 px border margin.
///
/// # Errors
/// When the survey does not give a homography.
pub fn sites(site: &SiteDescription) -> Result<(CameraSite, RadarSite), Error> {
    let model = site.camera.geometry.model;
    let fit = site.survey_homography(Some(&model))?;
    let camera = CameraSite {
        sensor: SensorId(site.camera_sensor_id),
        road_from_image: fit.homography,
        setup_from_road: Pose2::IDENTITY,
        noise: PixelNoise::default(),
        roi: site.camera_roi_px().map(Polygon::new),
        model: Some(model),
        footpoint_sigma_m: 1.0,
        camera_position_m: [site.camera.position_m[0], site.camera.position_m[1]],
        border_margin_px: 2.0,
    };
    let radar = RadarSite {
        sensor: SensorId(site.radar.sensor_id),
        mount: site.radar.to_sensor_mount(),
    };
    Ok((camera, radar))
}

/// A pipeline for the simulated site of `scenario` (a path under `fixtures/`) with the given
/// ordering window, and the scene's raw records (camera frames and radar object lists, decoded
/// from the simulator's ARS548 datagrams) in time order.
///
/// # Errors
/// When the scenario cannot be loaded, or the site's homography cannot be fitted.
pub fn scene(
    scenario: &str,
    reorder_window_secs: f64,
) -> Result<(Pipeline, Vec<RawRecord>), Error> {
    scene_with(scenario, reorder_window_secs, |_| {})
}

/// As [`scene`], with the scenario adjusted by `edit` first (denser traffic, say).
///
/// # Errors
/// As [`scene`].
pub fn scene_with(
    scenario: &str,
    reorder_window_secs: f64,
    edit: impl FnOnce(&mut Scenario),
) -> Result<(Pipeline, Vec<RawRecord>), Error> {
    let mut s = Scenario::load(&trajx_core::support::fixture(scenario))?;
    edit(&mut s);
    s.radar.output = trajx_sim::RadarOutput::Both;
    let sim = Simulation::new(&s)?;
    let (camera, radar) = sites(sim.site())?;
    let pipeline = Pipeline::new(
        &PipelineConfig {
            reorder_window_secs,
            ..PipelineConfig::default()
        },
        vec![camera],
        vec![radar],
    )?;
    let mut raw = Vec::new();
    for ev in sim {
        match ev.kind {
            SimEventKind::CameraFrame(f) => raw.push(RawRecord::Camera(f)),
            SimEventKind::RadarDatagram { sensor, bytes } => {
                let list = trajx_sensors::ars548::decode_object_list(&bytes)?;
                raw.push(RawRecord::Radar(list.to_radar_frame(sensor)));
            }
            SimEventKind::RadarFrame(_) | SimEventKind::Dgps(_) => {}
        }
    }
    Ok((pipeline, raw))
}
