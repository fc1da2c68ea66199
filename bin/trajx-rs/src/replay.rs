//! `trajx-rs replay`: the offline run of `trajx_daemon` over a recording, with a progress bar,
//! into a new recording.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use trajx_daemon::SiteConfig;
use trajx_daemon::offline::{RecordingStream, recording_config, run_offline_streaming};
use trajx_log::LogWriter;
use trajx_track::SensorMode;

/// Uncompressed size of the replay's chunks, bytes: four of zstd's 2 MiB jobs (its job size
/// at level 1), so that [`trajx_log::LogConfig::zstd_workers`] compress a chunk on every core
/// at once, and the chunking thread, which waits for a chunk's last job, waits once per 8 MiB
/// (a 1 MiB chunk is one job, on one core). Measured on the 300 s `sim record` recording of
/// `make bench-report` (2 cores, two workers; 14 interleaved runs under `chrt -f 10`, load
/// 3.3): median wall 281 ms with 4 MiB chunks, 266 ms with 8 MiB, 264 ms with 16 MiB; zstd
/// took 170 ms of CPU on the workers against 225 ms streaming 1 MiB chunks on one thread, the
/// file is 0.6 % smaller; peak RSS 40 against 33 MB, at any length of recording.
const REPLAY_CHUNK_BYTES: u64 = 8 << 20;

/// Bytes of the replay's file between two background syncs of its data
/// ([`trajx_log::LogConfig::writeback_bytes`]).
const REPLAY_WRITEBACK_BYTES: u64 = 2 << 20;

/// Most zstd workers the replay starts (one per core it may run on, up to this).
const MAX_ZSTD_WORKERS: u32 = 4;

/// The site configuration of a replay (from `config`, else from the recording) and its log
/// writer's configuration.
fn replay_config(
    inputs: &[PathBuf],
    config: Option<&Path>,
    keep_alive_secs: Option<f64>,
    overrides: &[String],
    out_dir: &Path,
) -> Result<(SiteConfig, trajx_log::LogConfig)> {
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
    let log_cfg = trajx_daemon::site::log_config(&cfg, out_dir, "replay");
    Ok((cfg, log_cfg))
}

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
    // what was re-processed, and how: the dataset export's `recordings` row
    let mut parameters = Vec::new();
    if let Some(k) = keep_alive_secs {
        parameters.push(format!("--keep-alive-secs={k}"));
    }
    if mode != SensorMode::Fused {
        parameters.push(format!("--mode={mode:?}"));
    }
    parameters.extend(overrides.iter().cloned());
    // the inputs' hash (about 9 ms for the 9 MB of the report's 300 s recording) while the
    // configuration is read and checked
    let (provenance, log_cfg) = std::thread::scope(|scope| {
        let hashing = scope.spawn(|| trajx_daemon::export::replay_provenance(inputs, &parameters));
        let log_cfg = replay_config(inputs, config, keep_alive_secs, overrides, out_dir);
        let provenance = hashing
            .join()
            .map_err(|_| anyhow::anyhow!("the thread hashing the inputs panicked"));
        (provenance, log_cfg)
    });
    let (cfg, mut log_cfg) = log_cfg?;
    log_cfg.site.entries.extend(provenance??);
    log_cfg.max_file_bytes = None;
    log_cfg.max_file_duration_secs = None;
    // an offline batch job: compression runs beside serialisation, on the other core
    log_cfg.compress_thread = true;
    // and zstd compresses each chunk's jobs on every core the process may use (on one core
    // the compressing thread does, as workers there only add copies and hand-overs)
    log_cfg.chunk_size_bytes = REPLAY_CHUNK_BYTES;
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
    log_cfg.zstd_workers = if cores > 1 {
        u32::try_from(cores)
            .unwrap_or(u32::MAX)
            .min(MAX_ZSTD_WORKERS)
    } else {
        0
    };
    // the file goes to the disk as it is written, not all in the sync that finishes it
    log_cfg.writeback_bytes = Some(REPLAY_WRITEBACK_BYTES);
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
