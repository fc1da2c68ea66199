//! `trajx-rs replay`: the offline run of `trajx_daemon` over a recording, with a progress bar,
//! into a new recording.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use trajx_daemon::SiteConfig;
use trajx_daemon::offline::{RecordingStream, recording_config, run_offline_streaming};
use trajx_log::LogWriter;
use trajx_track::SensorMode;

/// `trajx-rs replay`: re-runs tracking and smoothing from a recording, writing a new MCAP,
/// streaming (memory does not grow with the recording): returns the number of trajectories.
pub fn replay(
    inputs: &[PathBuf],
    config: Option<&Path>,
    mode: SensorMode,
    keep_alive_secs: Option<f64>,
    overrides: &[String],
    out_dir: &Path,
) -> Result<usize> {
    let mut cfg = match config {
        Some(p) => SiteConfig::load(p)?,
        None => recording_config(inputs)?.context(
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
    // an offline batch job: compression runs beside serialisation, on the other core
    log_cfg.compress_thread = true;
    let writer = LogWriter::spawn(log_cfg).context("cannot start the MCAP writer")?;
    let sender = writer.sender();
    let bar = indicatif::ProgressBar::new_spinner();
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} replay {pos} records ({per_sec})")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
    );
    // the raw channels are logged again as their stored bytes, not serialised anew
    let raw = RecordingStream::new(inputs, cfg.pipeline.reorder_window_secs).stored();
    let trajectories =
        run_offline_streaming(&cfg, mode, raw, Some(&sender), || bar.inc(1), |_| ())?;
    bar.finish_and_clear();
    let summary = writer.finish().context("cannot finish the MCAP file")?;
    for f in &summary.files {
        println!("wrote {}", f.path.display());
    }
    println!("{trajectories} trajectories");
    Ok(trajectories)
}
