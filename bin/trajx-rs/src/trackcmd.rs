//! `trajx-rs track`: `trajx_daemon::track_file` on a detection file, or on a video run through
//! the detector first (one command: the `.otdet`, the `.ottrk` and, with point pairs, the road /
//! UTM trajectories).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use trajx_daemon::detect_file::{DetectOptions, video_stem};
use trajx_daemon::track_file::{self, TrackerKind};

/// Where the detections come from.
#[derive(Debug, Clone)]
pub enum TrackInput<'a> {
    /// A detection file.
    File(&'a Path),
    /// A video run through the detector first.
    Video(DetectOptions<'a>),
}

/// Runs the command; `out` is a folder (with a video, or a path without extension) or the
/// results file.
pub fn track(
    input: &TrackInput<'_>,
    fps: Option<f64>,
    cfg: trajx_track::IouConfig,
    tracker: TrackerKind,
    pairs: Option<&Path>,
    out: &Path,
) -> Result<()> {
    let folder = matches!(input, TrackInput::Video(_)) || out.is_dir() || out.extension().is_none();
    if folder {
        std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    }
    let (det, input_path, stem): (_, PathBuf, String) = match input {
        TrackInput::File(path) => {
            let stem = path
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("tracks");
            let stem = stem.trim_end_matches(".detections").to_string();
            (
                track_file::read_detection_file(path, fps)?,
                path.to_path_buf(),
                stem,
            )
        }
        TrackInput::Video(d) => {
            let det = crate::detectcmd::detect_otdet(d)?;
            let stem = video_stem(d.input);
            let path = out.join(format!("{stem}.otdet"));
            det.write(&path)
                .with_context(|| format!("cannot write {}", path.display()))?;
            println!("wrote {}", path.display());
            (det, path, stem)
        }
    };
    let out_file = if folder {
        out.join(format!("{stem}.ottrk"))
    } else {
        out.to_path_buf()
    };
    let csv = if folder {
        out.join(format!("{stem}.trajectories.csv"))
    } else {
        out_file.with_extension("trajectories.csv")
    };
    let s = track_file::track(
        &det,
        &track_file::TrackOptions {
            cfg,
            tracker,
            pairs,
            out_file: &out_file,
            trajectories_csv: &csv,
            input_path: &input_path,
            run_id: &format!("trajx-rs-{stem}"),
        },
    )?;
    println!(
        "{} tracks kept of {}, {} boxes -> {}",
        s.kept,
        s.total,
        s.boxes,
        out_file.display()
    );
    if let Some(csv) = s.trajectories_csv {
        println!("road trajectories -> {}", csv.display());
    }
    Ok(())
}
