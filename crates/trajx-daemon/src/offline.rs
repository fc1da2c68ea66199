//! The offline run behind `replay`, `demo --offline` and `sim record --track`: recorded raw
//! measurements through the same pipeline as the live daemon, as fast as the CPU allows,
//! deterministic, logged through the same [`crate::record::log_record`].

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use trajx_core::{RawRecord, Trajectory};
use trajx_log::{LogReader, LogRecord, LogSender};
use trajx_pipeline::{MapSite, Output};
use trajx_track::SensorMode;

use crate::config::SiteConfig;
use crate::record::{Mapped, log_record};

/// Reads every recording file of a run (several after rotation) in order and returns its raw
/// records in log-time order, with the configuration stored in its metadata.
///
/// # Errors
/// When a file cannot be read, a raw record cannot be decoded, or the stored configuration is
/// invalid.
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
///
/// # Errors
/// When the pipeline cannot be set up, a record arrives out of order (offline input is sorted,
/// so the ordering buffer never refuses one), or the log writer has stopped.
pub fn run_offline(
    cfg: &SiteConfig,
    mode: SensorMode,
    raw: impl IntoIterator<Item = RawRecord>,
    log: Option<&LogSender>,
    mut progress: impl FnMut(),
) -> Result<Vec<Trajectory>> {
    let (mut pipeline, map) = crate::site::build_pipeline(cfg, mode)?;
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
    log: Option<&LogSender>,
    map: Option<&MapSite>,
    trajectories: &mut Vec<Trajectory>,
) -> Result<()> {
    for o in outputs {
        let record = match log_record(o, map) {
            Mapped::Log(record) => record,
            Mapped::Late(r) => bail!(
                "replay input out of order at {} (sensor {})",
                r.t(),
                r.sensor()
            ),
        };
        if let LogRecord::Trajectory(rec) = &record {
            trajectories.push(rec.trajectory.clone());
        }
        if let Some(log) = log {
            // Offline there is no real-time constraint: wait for room instead of dropping.
            log.send(record, None)
                .map_err(|e| anyhow::anyhow!("log writer: {e}"))?;
        }
    }
    Ok(())
}
