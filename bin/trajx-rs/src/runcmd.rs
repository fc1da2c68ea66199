//! `trajx-rs run`: the daemon of `trajx_daemon` until SIGINT / SIGTERM (or `--duration-secs`),
//! with the ready file for tools and tests that start it on port 0.

use std::path::PathBuf;

use anyhow::{Context, Result};
use tokio_util::sync::CancellationToken;
use trajx_daemon::{Ready, SiteConfig};

/// Runs the daemon until a signal (or `duration_secs`), writing the bound addresses to
/// `ready_file` once the sensors listen, then prints the files and the latency.
pub async fn run_until_signal(
    cfg: SiteConfig,
    duration_secs: Option<f64>,
    ready_file: Option<PathBuf>,
) -> Result<()> {
    let reorder_window_secs = cfg.pipeline.reorder_window_secs;
    let shutdown = CancellationToken::new();
    trajx_daemon::shutdown::cancel_on_signals(shutdown.clone());
    if let Some(secs) = duration_secs {
        let t = shutdown.clone();
        tokio::spawn(async move {
            tokio::time::sleep(trajx_core::secs_duration(secs)).await;
            t.cancel();
        });
    }
    let (ready_tx, ready_rx) = tokio::sync::oneshot::channel::<Ready>();
    let daemon = tokio::spawn(trajx_daemon::run(cfg, shutdown, Some(ready_tx)));
    if let Ok(ready) = ready_rx.await
        && let Some(path) = ready_file
    {
        ready.write(&path)?;
    }
    let s = daemon.await.context("daemon task")??;
    for f in &s.files {
        println!("wrote {}", f.display());
    }
    println!(
        "{} trajectories; datagram -> track latency p50 {:.3} ms, p99 {:.3} ms (ordering window {} s)",
        s.stats.trajectories,
        s.latency_p50_secs * 1e3,
        s.latency_p99_secs * 1e3,
        reorder_window_secs
    );
    let by_kind: Vec<String> = s
        .latency_p99_by_kind_secs
        .iter()
        .map(|(kind, secs)| format!("{kind:?} {:.3} ms", secs * 1e3))
        .collect();
    println!("latency p99 by sensor kind: {}", by_kind.join(", "));
    // The files a full disk cut off and the daemon finished afterwards, and those it could not
    for r in &s.salvaged {
        println!(
            "recording: finished {} after its write error:",
            r.output.display()
        );
        for line in r.report() {
            println!("  {line}");
        }
    }
    if s.salvage_failures > 0 {
        println!(
            "recording: {} attempt(s) to finish a cut-off file failed",
            s.salvage_failures
        );
    }
    for path in &s.unfinished_files {
        println!(
            "recording: {} is left unfinished (`trajx-rs recover` finishes a copy)",
            path.display()
        );
    }
    // A recording with write errors (a full disk) went on in new files; the run still
    // fails (exit 1) after its summary, so a supervisor sees that data are missing.
    if let Some(u) = &s.recording_unfinished {
        let path = u
            .path
            .as_ref()
            .map_or("(no file)".into(), |p| p.display().to_string());
        println!(
            "recording: not finished within {} s (the disk does not answer): {path} is left \
             unfinished (`trajx-rs recover` finishes a copy), {} queued records not written",
            u.waited_secs, u.unwritten_records
        );
        anyhow::bail!("the recording was not finished: {path}");
    }
    if let Some(first) = s.recording_failures.first() {
        println!(
            "recording: {} write error(s), {} records not recorded while it was stopped",
            s.recording_write_errors, s.log_stopped_drops
        );
        for f in &s.recording_failures {
            println!("  {}: {}", f.path.display(), f.error);
        }
        anyhow::bail!(
            "the recording had {} write error(s), first: {}",
            s.recording_write_errors,
            first.error
        );
    }
    Ok(())
}
