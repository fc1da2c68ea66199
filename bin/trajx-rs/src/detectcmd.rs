//! `trajx-rs detect`: the offline camera path of `trajx_daemon::detect_file`, with a progress
//! bar: `<out>/<name>.otdet` and the detection frames as MCAP beside it.

use std::path::Path;

use anyhow::{Context, Result};
use trajx_daemon::detect_file::{self, DetectOptions, Progress};
use trajx_log::otc::Otdet;

/// Detects with a progress bar on standard error.
pub fn detect_otdet(o: &DetectOptions<'_>) -> Result<Otdet> {
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} detect {pos}/{len} frames [{elapsed_precise}] {bar:30} {per_sec} eta {eta}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let det = detect_file::detect_otdet(o, |p| match p {
        Progress::Frames(n) => bar.set_length(n),
        Progress::Done => bar.inc(1),
    })?;
    bar.finish_and_clear();
    Ok(det)
}

/// Runs the command.
pub fn detect(o: &DetectOptions<'_>, sensor: u16, out: &Path) -> Result<()> {
    let det = detect_otdet(o)?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let path = out.join(format!("{}.otdet", detect_file::video_stem(o.input)));
    det.write(&path)
        .with_context(|| format!("cannot write {}", path.display()))?;
    let s = detect_file::write_detections_mcap(&det, trajx_core::SensorId(sensor), out)?;
    let boxes: usize = det.frames.iter().map(|f| f.detections.len()).sum();
    println!("{} frames, {boxes} detections", det.frames.len());
    println!("wrote {}", path.display());
    for f in s.files {
        println!("wrote {}", f.path.display());
    }
    Ok(())
}
