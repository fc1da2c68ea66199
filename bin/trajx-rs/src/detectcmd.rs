//! `trajx-rs detect`: the camera path alone (frame source + ONNX detector) on a video file or an
//! image folder, writing detection frames to MCAP. No image leaves the process.

use std::path::Path;

use anyhow::{Context, Result};
use trajx_core::{SensorId, Timestamp};
use trajx_daemon::camera::{detector, open_source};
use trajx_detect::OutputFormat;

use trajx_log::{LogConfig, LogRecord, LogWriter};

/// Options of the command.
#[derive(Debug, Clone)]
pub struct DetectOptions<'a> {
    /// ONNX model.
    pub model: &'a Path,
    /// Class names, one per line.
    pub names: &'a Path,
    /// Output decoder.
    pub format: OutputFormat,
    /// Video file or image folder.
    pub input: &'a Path,
    /// Frame rate of an image folder, Hz.
    pub rate_hz: f64,
    /// Score threshold.
    pub score_threshold: f64,
    /// Sensor id written into the detections.
    pub sensor: u16,
    /// Output folder.
    pub out: &'a Path,
}

/// Runs the command.
pub fn detect(o: &DetectOptions<'_>) -> Result<()> {
    let mut detector = detector(o.model, o.names, o.format, o.score_threshold)?;
    let mut source = open_source(o.input, o.rate_hz, Timestamp::EPOCH)?;
    let mut log_cfg = LogConfig::new(o.out);
    log_cfg.prefix = "detect".into();
    let writer = LogWriter::spawn(log_cfg)?;
    let log = writer.sender();
    let (mut frames, mut boxes, mut bad) = (0u64, 0usize, 0u64);
    loop {
        match source.next_frame() {
            Ok(Some(f)) => {
                let d = detector.detect_frame(&f, SensorId(o.sensor))?;
                boxes += d.detections.len();
                frames += 1;
                log.send(LogRecord::Detections(d), None)
                    .map_err(|e| anyhow::anyhow!("{e}"))?;
            }
            Ok(None) => break,
            Err(e) => {
                bad += 1;
                tracing::warn!(source = %source.describe(), error = %e, "frame skipped");
                if bad > 100 {
                    return Err(e).context("too many bad frames");
                }
            }
        }
    }
    let s = writer.finish()?;
    println!("{frames} frames, {boxes} vehicle detections, {bad} bad frames");
    for f in s.files {
        println!("wrote {}", f.path.display());
    }
    Ok(())
}
