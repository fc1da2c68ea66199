//! `trajx-rs sim`: the simulator as a tool: write a site configuration for a scenario, stream a
//! scenario's sensors to a running daemon over UDP (ARS548 datagrams and detection frames), and
//! record a scenario to files (`sim record`: one MCAP as the daemon records it plus the ground
//! truth, the dGPS logs as NMEA and CSV).

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::Path;

use anyhow::{Context, Result};
use trajx_core::SensorId;
use trajx_sim::{Scenario, Simulation};

use trajx_daemon::sim::{simulate_raw, site_config, stream_scene};

use crate::demo::{setup_pose, write_dgps_runs};
use trajx_daemon::Ready;

fn load(scenario: &Path) -> Result<Scenario> {
    let mut s = Scenario::load(scenario)
        .with_context(|| format!("cannot load scenario {}", scenario.display()))?;
    s.radar.output = trajx_sim::RadarOutput::Both;
    Ok(s)
}

/// Writes the site configuration of a scenario (sensors on loopback, port 0).
pub fn write_config(scenario: &Path, out: &Path, mcap_dir: &Path) -> Result<()> {
    let sim = Simulation::new(&load(scenario)?)?;
    let cfg = site_config(sim.site(), mcap_dir);
    std::fs::write(out, toml::to_string(&cfg)?)
        .with_context(|| format!("cannot write {}", out.display()))?;
    println!("wrote {}", out.display());
    Ok(())
}

/// Streams a scenario to the addresses in a daemon's ready file; writes the ground truth.
pub async fn stream(
    scenario: &Path,
    ready_file: &Path,
    speed: f64,
    truth: Option<&Path>,
) -> Result<()> {
    let text = std::fs::read_to_string(ready_file)
        .with_context(|| format!("cannot read the ready file {}", ready_file.display()))?;
    let name = ready_file.display();
    let v: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("the ready file {name} is not JSON"))?;
    let parse = |key: &str| -> Result<Vec<(SensorId, SocketAddr)>> {
        let map: BTreeMap<String, String> = serde_json::from_value(v[key].clone())
            .with_context(|| format!("ready file {name}: `{key}`"))?;
        map.into_iter()
            .map(|(id, a)| {
                let sensor = id.parse().with_context(|| {
                    format!("ready file {name}: `{key}`: `{id}` is not a sensor id")
                })?;
                let addr = a.parse().with_context(|| {
                    format!("ready file {name}: `{key}`.`{id}`: `{a}` is not a socket address")
                })?;
                Ok((SensorId(sensor), addr))
            })
            .collect()
    };
    let ready = Ready {
        radars: parse("radars")?,
        cameras: parse("cameras")?,
        foxglove_ws: None,
    };
    let mut sim = Simulation::new(&load(scenario)?)?;
    let s = stream_scene(&mut sim, &ready, speed).await?;
    println!(
        "streamed {:.1} simulated seconds in {:.1} s: {} radar datagrams, {} camera frames",
        s.sim_secs, s.wall_secs, s.radar_datagrams, s.camera_frames
    );
    if let Some(path) = truth {
        trajx_sim::output::write_ground_truth_json(path, sim.ground_truth())?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

/// What `sim record` wrote.
#[derive(Debug)]
pub struct Recorded {
    /// The MCAP file.
    pub mcap: std::path::PathBuf,
    /// Raw camera frames and radar object lists in it.
    pub raw_records: usize,
    /// Vehicles on its ground-truth channel.
    pub vehicles: usize,
    /// The dGPS NMEA files, one per test-vehicle run (each with a CSV twin).
    pub dgps_nmea: Vec<std::path::PathBuf>,
    /// Trajectories of the tracker run (with `--track`).
    pub trajectories: Option<usize>,
}

/// `trajx-rs sim record`: runs a scenario to its end and writes into `out` (with `site_id`
/// in the configuration and the recording's metadata when given):
///
/// - `<name>.mcap` (the scenario's name): the raw measurement channels (`/camera/detections`, `/radar/objects` as
///   decoded from the simulated ARS548 datagrams, as `demo --offline` feeds them), the site
///   configuration in the metadata (so `trajx-rs replay` runs on it without `--config`), the
///   Foxglove channels trajx-log writes, and the ground truth of every vehicle on
///   [`trajx_sim::output::GROUND_TRUTH_TOPIC`]. With `track`, also the tracker's `/tracks` and
///   `/trajectories` from the same pipeline the daemon runs, so the file is what the daemon
///   would have recorded.
/// - `dgps_run<k>.nmea` / `.csv` per test-vehicle run, `ground_truth.json` / `.csv`,
///   `site.toml` (the site configuration), `site.json` (the simulator's site description) and
///   `setup_pose.json` (for `trajx-rs eval table --pose`).
pub fn record(
    scenario: &Path,
    out: &Path,
    track: bool,
    site_id: Option<String>,
) -> Result<Recorded> {
    let scenario = load(scenario)?;
    let mut sim = Simulation::new(&scenario).context("cannot start the simulator")?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let partial = out.join(".partial");
    if partial.exists() {
        std::fs::remove_dir_all(&partial)
            .with_context(|| format!("cannot clear {}", partial.display()))?;
    }
    let site = sim.site().clone();
    let mut cfg = site_config(&site, out);
    cfg.site_id = site_id;
    cfg.validate()?;
    let (mut raw, dgps) = simulate_raw(&mut sim)?;
    raw.sort_by_key(|r| (r.t(), r.sensor()));
    let raw_records = raw.len();

    let mut log_cfg = trajx_daemon::site::log_config(&cfg, &partial, "sim");
    log_cfg.max_file_bytes = None;
    log_cfg.max_file_duration_secs = None;
    let writer = trajx_log::LogWriter::spawn(log_cfg).context("cannot start the MCAP writer")?;
    let sender = writer.sender();
    let trajectories = if track {
        let t = crate::replay::run_offline(
            &cfg,
            trajx_track::SensorMode::Fused,
            raw,
            Some(&sender),
            || {},
        )?;
        Some(t.len())
    } else {
        for r in raw {
            let rec = match r {
                trajx_core::RawRecord::Camera(f) => trajx_log::LogRecord::Detections(f),
                trajx_core::RawRecord::Radar(f) => trajx_log::LogRecord::Radar(f),
            };
            // offline: wait for room instead of dropping
            sender
                .send(rec, None)
                .map_err(|e| anyhow::anyhow!("log writer: {e}"))?;
        }
        None
    };
    // The ground truth after the measurements: each vehicle's record is stamped at its last
    // sample, and the file's first record sets the time of its frame tree and map.
    for v in sim.ground_truth() {
        if let Some(last) = v.samples.last() {
            let message = serde_json::to_value(v)?;
            sender
                .send(
                    trajx_log::LogRecord::Custom(trajx_log::CustomRecord {
                        channel: ground_truth_channel(),
                        t: last.t,
                        message,
                    }),
                    None,
                )
                .map_err(|e| anyhow::anyhow!("log writer: {e}"))?;
        }
    }
    drop(sender);
    let summary = writer.finish().context("cannot finish the MCAP file")?;
    let [file] = summary.files.as_slice() else {
        anyhow::bail!(
            "the writer produced {} files, expected one (rotation is off)",
            summary.files.len()
        );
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
    std::fs::rename(&file.path, &mcap)
        .with_context(|| format!("cannot move the recording to {}", mcap.display()))?;
    std::fs::remove_dir_all(&partial)
        .with_context(|| format!("cannot remove {}", partial.display()))?;

    let dgps_nmea = write_dgps_runs(out, &dgps)?.into_values().collect();
    trajx_sim::output::write_ground_truth_json(&out.join("ground_truth.json"), sim.ground_truth())?;
    trajx_sim::output::write_ground_truth_csv(&out.join("ground_truth.csv"), sim.ground_truth())?;
    trajx_sim::output::write_site_json(&out.join("site.json"), &site)?;
    std::fs::write(out.join("site.toml"), toml::to_string(&cfg)?)
        .with_context(|| format!("cannot write {}", out.join("site.toml").display()))?;
    std::fs::write(
        out.join("setup_pose.json"),
        serde_json::to_string_pretty(&setup_pose(&site))?,
    )?;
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
