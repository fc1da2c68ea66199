//! `trajx-rs export --format parquet`: a recording's trajectories into the Parquet dataset of
//! `trajx-dataset`, and the provenance a replay writes into its recording for it.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use trajx_dataset::{DatasetConfig, RecordingInfo};
use trajx_log::{LogReader, TrajectoryRecord};

/// `site` metadata key of a replay's recording: the file names it re-processed (JSON list).
pub const REPLAY_SOURCE_FILES: &str = "replay_source_files";
/// `site` metadata key of a replay's recording: SHA-256 of those files' bytes, concatenated.
pub const REPLAY_SOURCE_SHA256: &str = "replay_source_sha256";
/// `site` metadata key of a replay's recording: its parameters (JSON list of `--set`
/// overrides, `--keep-alive-secs` and a non-default `--mode` first).
pub const REPLAY_PARAMETERS: &str = "replay_parameters";

fn file_names(files: &[PathBuf]) -> Vec<String> {
    files
        .iter()
        .map(|f| {
            f.file_name().map_or_else(
                || f.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            )
        })
        .collect()
}

/// The metadata entries a replay adds: which files it re-processed and with which parameters.
pub fn replay_provenance(
    inputs: &[PathBuf],
    parameters: &[String],
) -> Result<Vec<(String, String)>> {
    let sha = trajx_dataset::sha256_files(inputs).context("cannot hash the replayed recording")?;
    Ok(vec![
        (
            REPLAY_SOURCE_FILES.to_owned(),
            serde_json::to_string(&file_names(inputs))?,
        ),
        (REPLAY_SOURCE_SHA256.to_owned(), sha),
        (
            REPLAY_PARAMETERS.to_owned(),
            serde_json::to_string(parameters)?,
        ),
    ])
}

/// A partition value from a site name: letters, digits, `.`, `_`, `-` kept, anything else
/// `-`, leading `.`/`_` dropped (`unknown` when nothing is left).
fn site_id_from_name(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') {
                c
            } else {
                '-'
            }
        })
        .collect();
    let s = s
        .trim_start_matches(['.', '_'])
        .chars()
        .take(128)
        .collect::<String>();
    if s.is_empty() {
        "unknown".to_owned()
    } else {
        s
    }
}

/// `trajx-rs export --format parquet`: the trajectories of one recording (its files, in order,
/// when it was rotated) into the dataset under `out`, one file per table in the partition
/// `site=<site_id>/date=<YYYY-MM-DD>`. The site id is the recording's `site_id` metadata (else
/// the site name); a replay's recording names the raw recording it re-processed, its SHA-256
/// and the parameters, which become the `recordings` row.
pub fn export_parquet(recordings: &[PathBuf], out: &Path, frame_rate_hz: f64) -> Result<()> {
    let log = LogReader::open_all(recordings).with_context(|| {
        format!(
            "cannot read {}",
            recordings
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )
    })?;
    let site = log.site().unwrap_or_default();
    let records: Vec<TrajectoryRecord> = log
        .trajectories()
        .collect::<Result<_, _>>()
        .context("a trajectory of the recording")?;
    let entry = |k: &str| site.entries.get(k);
    let (source_files, source_sha256, parameters) = match (
        entry(REPLAY_SOURCE_FILES),
        entry(REPLAY_SOURCE_SHA256),
        entry(REPLAY_PARAMETERS),
    ) {
        (Some(files), Some(sha), Some(params)) => (
            serde_json::from_str::<Vec<String>>(files)
                .with_context(|| format!("metadata `{REPLAY_SOURCE_FILES}` = {files}"))?,
            sha.clone(),
            serde_json::from_str::<Vec<String>>(params)
                .with_context(|| format!("metadata `{REPLAY_PARAMETERS}` = {params}"))?,
        ),
        _ => (
            file_names(recordings),
            trajx_dataset::sha256_files(recordings)?,
            Vec::new(),
        ),
    };
    let recording_id = source_files
        .first()
        .map(|f| {
            Path::new(f)
                .file_stem()
                .map_or_else(|| f.clone(), |s| s.to_string_lossy().into_owned())
        })
        .unwrap_or_default();
    let info = RecordingInfo {
        recording_id,
        site_id: entry("site_id")
            .cloned()
            .unwrap_or_else(|| site_id_from_name(&site.site_name)),
        site_name: site.site_name.clone(),
        source_files,
        source_sha256,
        parameters,
        config_toml: entry("config_toml").cloned().unwrap_or_default(),
        software_version: site.software_version.clone(),
        start_ns: log.messages().iter().map(|m| m.log_time().as_nanos()).min(),
    };
    let w = trajx_dataset::write_recording(
        out,
        &info,
        &records,
        &DatasetConfig {
            highd_frame_rate_hz: frame_rate_hz,
            ..DatasetConfig::default()
        },
    )?;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn site_ids_from_names_are_partition_values() {
        assert_eq!(
            site_id_from_name("simulated-overpass"),
            "simulated-overpass"
        );
        assert_eq!(site_id_from_name("A9 north / km 12"), "A9-north---km-12");
        assert_eq!(site_id_from_name("_x"), "x");
        assert_eq!(site_id_from_name(""), "unknown");
        for n in ["A9 north / km 12", "über", "..", "x"] {
            trajx_dataset::check_id("site_id", &site_id_from_name(n)).unwrap();
        }
    }
}
