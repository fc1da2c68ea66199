//! `export`, `plot` and the progress spinners of the commands that read recordings
//! (`trajx_daemon::export` does the work).

use std::path::{Path, PathBuf};

use anyhow::Result;
use trajx_daemon::export;

/// A spinner with the elapsed time on standard error, for commands that take more than a
/// second; hidden when standard error is not a terminal (indicatif's default target).
pub fn spinner(message: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new_spinner();
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} {msg} ({elapsed})")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
    );
    bar.set_message(message.to_owned());
    bar.enable_steady_tick(std::time::Duration::from_millis(120));
    bar
}

/// `trajx-rs export --format csv`.
pub fn export_csv(
    recordings: &[PathBuf],
    out: &Path,
    highd: trajx_log::export::HighDConfig,
) -> Result<()> {
    let bar = spinner("export");
    let s = export::export_highd(recordings, out, highd)?;
    bar.finish_and_clear();
    let files: Vec<String> = (s.files.iter())
        .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect();
    println!(
        "{} trajectories -> {} (highD: {}), {} samples -> samples.csv",
        s.trajectories,
        out.display(),
        files.join(", "),
        s.samples
    );
    Ok(())
}

/// `trajx-rs export --format parquet`.
pub fn export_parquet(recordings: &[PathBuf], out: &Path, frame_rate_hz: f64) -> Result<()> {
    export::check_recordings(recordings)?;
    let (info, w) = export::export_parquet(recordings, out, frame_rate_hz)?;
    println!(
        "{}: {} trajectories, {} samples -> {} ({})",
        info.recording_id,
        w.trajectories,
        w.samples,
        out.display(),
        w.partition.display()
    );
    Ok(())
}

/// `trajx-rs plot`: the trajectories-on-the-map picture of any recording, `<out>/map.png` and
/// `.svg`.
pub fn plot(recordings: &[PathBuf], out: &Path) -> Result<()> {
    let bar = spinner("plot");
    let (records, cfg) = export::read_records(recordings)?;
    let title = format!(
        "{}: {} trajectories",
        cfg.as_ref().map_or("recording", |c| c.site.as_str()),
        records.len()
    );
    let pic = export::map_picture(&records, cfg.as_ref(), &title)?;
    let files = trajx_eval::plots::write_map_picture(
        &pic,
        &out.join("map"),
        &trajx_eval::plots::PlotConfig::default(),
    )?;
    bar.finish_and_clear();
    for f in &files {
        println!("wrote {}", f.display());
    }
    Ok(())
}
