//! `trajx-rs sim`: the simulator as a tool: write a site configuration for a scenario, and stream
//! a scenario's sensors to a running daemon over UDP (ARS548 datagrams and detection frames);
//! `sim record` is `trajx_daemon::sim_record`.

use std::path::Path;

use anyhow::{Context, Result};
use trajx_sim::Simulation;

use trajx_daemon::Ready;
use trajx_daemon::demo::load_scenario;
use trajx_daemon::sim::{site_config, stream_scene};

/// Writes the site configuration of a scenario (sensors on loopback, port 0).
pub fn write_config(scenario: &Path, out: &Path, mcap_dir: &Path) -> Result<()> {
    let sim = Simulation::new(&load_scenario(scenario)?)
        .with_context(|| format!("cannot simulate {}", scenario.display()))?;
    let cfg = site_config(sim.site(), mcap_dir);
    let text = toml::to_string(&cfg).context("the site configuration as TOML")?;
    std::fs::write(out, text).with_context(|| format!("cannot write {}", out.display()))?;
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
    let ready = Ready::read(ready_file)?;
    let mut sim = Simulation::new(&load_scenario(scenario)?)
        .with_context(|| format!("cannot simulate {}", scenario.display()))?;
    let s = stream_scene(&mut sim, &ready, speed)
        .await
        .with_context(|| format!("streaming {} to the daemon", scenario.display()))?;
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
