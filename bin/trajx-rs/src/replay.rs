//! Offline replay: the recorded raw measurements through the same pipeline, as fast as the CPU
//! allows, deterministic.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use trajx_core::{RawRecord, Trajectory};
use trajx_log::{LogReader, LogRecord, LogWriter, TrackStates};
use trajx_pipeline::Output;
use trajx_track::SensorMode;

use crate::config::SiteConfig;

/// Reads every recording file of a run (several after rotation) in order and returns its raw
/// records in log-time order, with the configuration stored in its metadata.
pub fn read_recording(files: &[PathBuf]) -> Result<(Vec<RawRecord>, Option<SiteConfig>)> {
    let mut raw = Vec::new();
    let mut cfg = None;
    for f in files {
        let log = LogReader::open(f).with_context(|| format!("cannot read {}", f.display()))?;
        let rec = log.recovery();
        if !rec.complete {
            tracing::warn!(
                file = %f.display(),
                messages = rec.messages,
                stopped_by = rec.stopped_by.as_deref().unwrap_or(""),
                "recording is incomplete; replaying what was recovered"
            );
        }
        if cfg.is_none()
            && let Some(site) = log.site()
            && let Some(text) = site.entries.get("config_toml")
        {
            cfg = Some(
                SiteConfig::parse(text)
                    .with_context(|| format!("the configuration stored in {}", f.display()))?,
            );
        }
        for r in log.raw_measurements() {
            raw.push(r.with_context(|| format!("a raw record of {}", f.display()))?);
        }
    }
    raw.sort_by_key(|r| (r.t(), r.sensor()));
    Ok((raw, cfg))
}

/// Runs the pipeline over `raw` with `cfg` (tracker mode as given), optionally logging into an
/// MCAP writer, and returns the trajectories.
pub fn run_offline(
    cfg: &SiteConfig,
    mode: SensorMode,
    raw: impl IntoIterator<Item = RawRecord>,
    log: Option<&trajx_log::LogSender>,
    mut progress: impl FnMut(),
) -> Result<Vec<Trajectory>> {
    let (mut pipeline, map) = crate::site::pipeline(cfg, mode)?;
    let mut out = Vec::new();
    for r in raw {
        let o = pipeline.push(r);
        collect(o, log, map.as_ref(), &mut out)?;
        progress();
    }
    let o = pipeline.finish();
    collect(o, log, map.as_ref(), &mut out)?;
    Ok(out)
}

fn collect(
    outputs: Vec<Output>,
    log: Option<&trajx_log::LogSender>,
    map: Option<&trajx_pipeline::MapSite>,
    trajectories: &mut Vec<Trajectory>,
) -> Result<()> {
    for o in outputs {
        let record = match o {
            Output::Consumed(RawRecord::Camera(f)) => LogRecord::Detections(f),
            Output::Consumed(RawRecord::Radar(f)) => LogRecord::Radar(f),
            Output::Late(r) => bail!(
                "replay input out of order at {} (sensor {})",
                r.t(),
                r.sensor()
            ),
            Output::States { t, states } => LogRecord::Tracks(TrackStates { t, tracks: states }),
            Output::Trajectory(tr) => {
                trajectories.push(tr.clone());
                LogRecord::Trajectory(crate::site::trajectory_record(tr, map))
            }
        };
        if let Some(log) = log {
            // Offline there is no real-time constraint: wait for room instead of dropping.
            log.send(record, None)
                .map_err(|e| anyhow::anyhow!("log writer: {e}"))?;
        }
    }
    Ok(())
}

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
    let mut log_cfg = crate::site::log_config(&cfg, out_dir, "replay");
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
