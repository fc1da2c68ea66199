//! `trajx-rs replay`: the offline run of `trajx_daemon` over a recording, with a progress bar,
//! into a new recording.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use trajx_core::Trajectory;
use trajx_daemon::SiteConfig;
pub use trajx_daemon::offline::{read_recording, run_offline};
use trajx_log::LogWriter;
use trajx_track::SensorMode;

/// `trajx-rs replay`: re-runs tracking and smoothing from a recording, writing a new MCAP.
pub fn replay(
    inputs: &[PathBuf],
    config: Option<&Path>,
    mode: SensorMode,
    keep_alive_secs: Option<f64>,
    overrides: &[String],
    out_dir: &Path,
) -> Result<Vec<Trajectory>> {
    let (raw, stored) = read_recording(inputs)?;
    let mut cfg = match config {
        Some(p) => SiteConfig::load(p)?,
        None => stored.context(
            "the recording holds no site configuration; pass --config with the site's TOML",
        )?,
    };
    if let Some(k) = keep_alive_secs {
        cfg.tracker.keep_alive_secs = k;
    }
    let cfg = cfg.with_overrides(overrides)?;
    let mut log_cfg = trajx_daemon::site::log_config(&cfg, out_dir, "replay");
    // what was re-processed, and how: the dataset export's `recordings` row
    let mut parameters = Vec::new();
    if let Some(k) = keep_alive_secs {
        parameters.push(format!("--keep-alive-secs={k}"));
    }
    if mode != SensorMode::Fused {
        parameters.push(format!("--mode={mode:?}"));
    }
    parameters.extend(overrides.iter().cloned());
    log_cfg
        .site
        .entries
        .extend(trajx_daemon::export::replay_provenance(
            inputs,
            &parameters,
        )?);
    log_cfg.max_file_bytes = None;
    log_cfg.max_file_duration_secs = None;
    let writer = LogWriter::spawn(log_cfg).context("cannot start the MCAP writer")?;
    let sender = writer.sender();
    let bar = indicatif::ProgressBar::new(raw.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} replay [{bar:40}] {pos}/{len} records ({per_sec}, eta {eta})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let trajectories = run_offline(&cfg, mode, raw, Some(&sender), || bar.inc(1))?;
    bar.finish_and_clear();
    let summary = writer.finish().context("cannot finish the MCAP file")?;
    for f in &summary.files {
        println!("wrote {}", f.path.display());
    }
    println!("{} trajectories", trajectories.len());
    Ok(trajectories)
}
