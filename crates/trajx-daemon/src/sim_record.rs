//! `trajx-rs sim record`: a scenario run to its end and recorded as the daemon records it,
//! with the simulator's ground truth beside the measurements.

use std::path::{Path, PathBuf};

use trajx_sim::Simulation;

use crate::demo::{DemoError, io, load_scenario, setup_pose, step, write_dgps_runs};
use crate::sim::{simulate_raw, site_config};

/// What [`record`] wrote.
#[derive(Debug)]
pub struct Recorded {
    /// The MCAP file.
    pub mcap: PathBuf,
    /// Raw camera frames and radar object lists in it.
    pub raw_records: usize,
    /// Vehicles on its ground-truth channel.
    pub vehicles: usize,
    /// The dGPS NMEA files, one per test-vehicle run (each with a CSV twin).
    pub dgps_nmea: Vec<PathBuf>,
    /// Trajectories of the tracker run (with `track`).
    pub trajectories: Option<usize>,
}

impl Recorded {
    /// What was written, as lines for a person.
    #[must_use]
    pub fn report(&self) -> Vec<String> {
        let mut lines = vec![format!(
            "wrote {}: {} raw records, ground truth of {} vehicles",
            self.mcap.display(),
            self.raw_records,
            self.vehicles
        )];
        lines.extend(self.trajectories.map(|n| format!("{n} trajectories")));
        let dgps = self.dgps_nmea.iter();
        lines.extend(dgps.map(|p| format!("wrote {} (and .csv)", p.display())));
        lines
    }
}

fn sim_err(what: String) -> impl FnOnce(trajx_sim::SimError) -> DemoError {
    move |source| DemoError::Sim { what, source }
}

/// Runs a scenario to its end and writes into `out` (with `site_id` in the configuration and
/// the recording's metadata when given):
///
/// - `<name>.mcap` (the scenario's name): the raw measurement channels (`/camera/detections`,
///   `/radar/objects` as decoded from the simulated ARS548 datagrams, as `demo --offline` feeds
///   them), the site configuration in the metadata (so `trajx-rs replay` runs on it without
///   `--config`), the Foxglove channels trajx-log writes, and the ground truth of every vehicle
///   on [`trajx_sim::output::GROUND_TRUTH_TOPIC`]. With `track`, also the tracker's `/tracks`
///   and `/trajectories` from the same pipeline the daemon runs, so the file is what the daemon
///   would have recorded.
/// - `dgps_run<k>.nmea` / `.csv` per test-vehicle run, `ground_truth.json` / `.csv`,
///   `site.toml` (the site configuration), `site.json` (the simulator's site description) and
///   `setup_pose.json` (for `trajx-rs eval table --pose`).
///
/// # Errors
/// When the scenario is invalid, or a file cannot be written.
pub fn record(
    scenario: &Path,
    out: &Path,
    track: bool,
    site_id: Option<String>,
) -> Result<Recorded, DemoError> {
    let scenario = load_scenario(scenario)?;
    let mut sim =
        Simulation::new(&scenario).map_err(sim_err("cannot start the simulator".into()))?;
    std::fs::create_dir_all(out).map_err(io("create", out))?;
    let partial = out.join(".partial");
    if partial.exists() {
        std::fs::remove_dir_all(&partial).map_err(io("clear", &partial))?;
    }
    let site = sim.site().clone();
    let mut cfg = site_config(&site, out);
    cfg.site_id = site_id;
    cfg.validate().map_err(step("the site configuration"))?;
    let (mut raw, dgps) = simulate_raw(&mut sim).map_err(step("simulating"))?;
    raw.sort_by_key(|r| (r.t(), r.sensor()));
    let raw_records = raw.len();

    let mut log_cfg = crate::site::log_config(&cfg, &partial, "sim");
    log_cfg.max_file_bytes = None;
    log_cfg.max_file_duration_secs = None;
    let writer =
        trajx_log::LogWriter::spawn(log_cfg).map_err(step("cannot start the MCAP writer"))?;
    let sender = writer.sender();
    let trajectories = if track {
        let t = crate::offline::run_offline(
            &cfg,
            trajx_track::SensorMode::Fused,
            raw,
            Some(&sender),
            || {},
        )
        .map_err(step("the tracker run"))?;
        Some(t.len())
    } else {
        for r in raw {
            let rec = match r {
                trajx_core::RawRecord::Camera(f) => trajx_log::LogRecord::Detections(f),
                trajx_core::RawRecord::Radar(f) => trajx_log::LogRecord::Radar(f),
            };
            // offline: wait for room instead of dropping
            sender.send(rec, None).map_err(step("log writer"))?;
        }
        None
    };
    // The ground truth after the measurements: each vehicle's record is stamped at its last
    // sample, and the file's first record sets the time of its frame tree and map.
    for v in sim.ground_truth() {
        if let Some(last) = v.samples.last() {
            let message = serde_json::to_value(v).map_err(step("the ground truth as JSON"))?;
            let rec = trajx_log::LogRecord::Custom(trajx_log::CustomRecord {
                channel: ground_truth_channel(),
                t: last.t,
                message,
            });
            sender.send(rec, None).map_err(step("log writer"))?;
        }
    }
    drop(sender);
    let summary = writer
        .finish()
        .map_err(step("cannot finish the MCAP file"))?;
    let [file] = summary.files.as_slice() else {
        return Err(step("the MCAP writer")(format!(
            "the writer produced {} files, expected one (rotation is off)",
            summary.files.len()
        )));
    };
    // the scenario's name as a file name (anything but letters, digits, `-` and `_` becomes `_`)
    let stem: String = scenario
        .name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    let mcap = out.join(format!("{stem}.mcap"));
    std::fs::rename(&file.path, &mcap).map_err(io("move the recording to", &mcap))?;
    std::fs::remove_dir_all(&partial).map_err(io("remove", &partial))?;

    let dgps_nmea = write_dgps_runs(out, &dgps)?.into_values().collect();
    let truth = sim.ground_truth();
    let path = out.join("ground_truth.json");
    trajx_sim::output::write_ground_truth_json(&path, truth)
        .map_err(sim_err(path.display().to_string()))?;
    let path = out.join("ground_truth.csv");
    trajx_sim::output::write_ground_truth_csv(&path, truth)
        .map_err(sim_err(path.display().to_string()))?;
    let path = out.join("site.json");
    trajx_sim::output::write_site_json(&path, &site)
        .map_err(sim_err(path.display().to_string()))?;
    let path = out.join("site.toml");
    let toml = toml::to_string(&cfg).map_err(step("the site configuration as TOML"))?;
    std::fs::write(&path, toml).map_err(io("write", &path))?;
    let path = out.join("setup_pose.json");
    let pose = serde_json::to_string_pretty(&setup_pose(&site)).map_err(step("the Setup pose"))?;
    std::fs::write(&path, pose).map_err(io("write", &path))?;
    Ok(Recorded {
        mcap,
        raw_records,
        vehicles: sim.ground_truth().len(),
        dgps_nmea,
        trajectories,
    })
}

/// The simulator's ground-truth channel: [`trajx_sim::output::GROUND_TRUTH_TOPIC`], one
/// message per vehicle (logged at its last sample) with the simulator's JSON Schema.
fn ground_truth_channel() -> trajx_log::ChannelSpec {
    static SCHEMA: std::sync::LazyLock<String> =
        std::sync::LazyLock::new(|| trajx_sim::output::vehicle_truth_json_schema().to_string());
    trajx_log::ChannelSpec {
        topic: trajx_sim::output::GROUND_TRUTH_TOPIC,
        schema_name: trajx_sim::output::GROUND_TRUTH_SCHEMA_NAME,
        schema: SCHEMA.as_str(),
    }
}
