//! File outputs: ground truth (JSON and CSV), the test vehicle's dGPS log (NMEA and CSV), the
//! site description (JSON) and, optionally, the sensor frames as JSON lines. MCAP is written by
//! `trajx-log`, not here (`trajx-rs sim record` adds the ground truth to it on
//! [`GROUND_TRUTH_TOPIC`] with [`vehicle_truth_json_schema`]).

use std::fmt::Write as _;
use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use crate::SimError;
use crate::dgps::{DGPS_CSV_HEADER, DgpsFix, dgps_csv_row, nmea_sentences};
use crate::sim::{SimEventKind, Simulation, VehicleTruth};
use crate::site::SiteDescription;

fn io_err(path: &Path, e: &std::io::Error) -> SimError {
    SimError::Io {
        path: path.to_path_buf(),
        detail: e.to_string(),
    }
}

fn write(path: &Path, text: &[u8]) -> Result<(), SimError> {
    fs::write(path, text).map_err(|e| io_err(path, &e))
}

fn json<T: serde::Serialize>(what: &'static str, v: &T) -> Result<String, SimError> {
    serde_json::to_string_pretty(v).map_err(|e| SimError::Serialise {
        what,
        detail: e.to_string(),
    })
}

/// MCAP topic of the ground truth: one message per vehicle, its whole [`VehicleTruth`] as JSON,
/// logged at its last sample's time (as `/trajectories` logs a finished trajectory).
pub const GROUND_TRUTH_TOPIC: &str = "/sim/ground_truth";

/// Schema name of [`GROUND_TRUTH_TOPIC`].
pub const GROUND_TRUTH_SCHEMA_NAME: &str = "trajx_sim.VehicleTruth";

/// JSON Schema (draft 2020-12) of a [`VehicleTruth`] as serde writes it: every field required,
/// no other field allowed (the style of trajx-log's own schemas).
#[must_use]
pub fn vehicle_truth_json_schema() -> serde_json::Value {
    let num = serde_json::json!({ "type": "number" });
    let vec2 = serde_json::json!({ "type": "array", "items": num, "minItems": 2, "maxItems": 2 });
    serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": GROUND_TRUTH_SCHEMA_NAME,
        "description": "trajx-sim ground truth of one vehicle: front centre, velocity and heading in the Setup frame",
        "type": "object",
        "additionalProperties": false,
        "required": ["id", "class", "length_m", "width_m", "height_m", "test_run", "samples"],
        "properties": {
            "id": { "type": "integer", "minimum": 0 },
            "class": { "enum": ["car", "bus", "truck", "motorcycle", "unknown"] },
            "length_m": num,
            "width_m": num,
            "height_m": num,
            "test_run": { "type": ["integer", "null"], "minimum": 0 },
            "samples": {
                "type": "array",
                "items": {
                    "type": "object",
                    "additionalProperties": false,
                    "required": ["t", "position_m", "velocity_mps", "heading_rad", "lane"],
                    "properties": {
                        "t": { "type": "integer", "description": "nanoseconds since the Unix epoch, UTC" },
                        "position_m": vec2,
                        "velocity_mps": vec2,
                        "heading_rad": num,
                        "lane": { "type": "integer", "minimum": 0, "maximum": 255 }
                    }
                }
            }
        }
    })
}

/// Ground truth as CSV, one row per vehicle and sample.
#[must_use]
pub fn ground_truth_csv(truth: &[VehicleTruth]) -> String {
    let mut s = String::from(
        "vehicle_id,class,length_m,width_m,height_m,test_run,t_ns,x_m,y_m,vx_mps,vy_mps,heading_rad,lane\n",
    );
    for v in truth {
        let run = v.test_run.map(|r| r.to_string()).unwrap_or_default();
        for p in &v.samples {
            let _ = writeln!(
                s,
                "{},{},{:.3},{:.3},{:.3},{},{},{:.4},{:.4},{:.4},{:.4},{:.6},{}",
                v.id,
                v.class,
                v.length_m,
                v.width_m,
                v.height_m,
                run,
                p.t.as_nanos(),
                p.position_m[0],
                p.position_m[1],
                p.velocity_mps[0],
                p.velocity_mps[1],
                p.heading_rad,
                p.lane
            );
        }
    }
    s
}

/// Writes the ground truth as pretty JSON.
///
/// # Errors
/// [`SimError::Io`] / [`SimError::Serialise`].
pub fn write_ground_truth_json(path: &Path, truth: &[VehicleTruth]) -> Result<(), SimError> {
    write(path, json("ground truth", &truth)?.as_bytes())
}

/// Writes the ground truth as CSV ([`ground_truth_csv`]).
///
/// # Errors
/// [`SimError::Io`].
pub fn write_ground_truth_csv(path: &Path, truth: &[VehicleTruth]) -> Result<(), SimError> {
    write(path, ground_truth_csv(truth).as_bytes())
}

/// Writes dGPS fixes as NMEA 0183 (GGA, RMC, HDT, VTG per fix).
///
/// # Errors
/// [`SimError::Io`].
pub fn write_dgps_nmea(path: &Path, fixes: &[DgpsFix], geoid_sep_m: f64) -> Result<(), SimError> {
    let mut s = String::new();
    for f in fixes {
        s.push_str(&nmea_sentences(f, geoid_sep_m));
    }
    write(path, s.as_bytes())
}

/// Writes dGPS fixes as CSV.
///
/// # Errors
/// [`SimError::Io`].
pub fn write_dgps_csv(path: &Path, fixes: &[DgpsFix]) -> Result<(), SimError> {
    let mut s = String::from(DGPS_CSV_HEADER);
    for f in fixes {
        s.push_str(&dgps_csv_row(f));
    }
    write(path, s.as_bytes())
}

/// Writes the site description as pretty JSON.
///
/// # Errors
/// [`SimError::Io`] / [`SimError::Serialise`].
pub fn write_site_json(path: &Path, site: &SiteDescription) -> Result<(), SimError> {
    write(path, json("site description", site)?.as_bytes())
}

/// The files [`write_scene`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneFiles {
    /// `ground_truth.json`.
    pub ground_truth_json: PathBuf,
    /// `ground_truth.csv`.
    pub ground_truth_csv: PathBuf,
    /// `dgps.nmea`.
    pub dgps_nmea: PathBuf,
    /// `dgps.csv`.
    pub dgps_csv: PathBuf,
    /// `site.json`.
    pub site_json: PathBuf,
    /// `frames.jsonl` (camera and radar frames, one JSON event per line), when asked for.
    pub frames_jsonl: Option<PathBuf>,
    /// Number of events produced.
    pub events: usize,
}

/// Runs `sim` to its end and writes its outputs into `dir` (created if missing).
///
/// # Errors
/// [`SimError::Io`] / [`SimError::Serialise`].
pub fn write_scene(
    mut sim: Simulation,
    dir: &Path,
    with_frames: bool,
) -> Result<SceneFiles, SimError> {
    fs::create_dir_all(dir).map_err(|e| io_err(dir, &e))?;
    let frames_path = dir.join("frames.jsonl");
    let mut frames = if with_frames {
        Some(std::io::BufWriter::new(
            fs::File::create(&frames_path).map_err(|e| io_err(&frames_path, &e))?,
        ))
    } else {
        None
    };
    let mut fixes = Vec::new();
    let mut events = 0;
    for ev in sim.by_ref() {
        events += 1;
        match &ev.kind {
            SimEventKind::Dgps(f) => fixes.push(*f),
            SimEventKind::RadarDatagram { .. } => {}
            SimEventKind::CameraFrame(_) | SimEventKind::RadarFrame(_) => {
                if let Some(w) = frames.as_mut() {
                    let line = serde_json::to_string(&ev).map_err(|e| SimError::Serialise {
                        what: "event",
                        detail: e.to_string(),
                    })?;
                    writeln!(w, "{line}").map_err(|e| io_err(&frames_path, &e))?;
                }
            }
        }
    }
    if let Some(mut w) = frames {
        w.flush().map_err(|e| io_err(&frames_path, &e))?;
    }
    let files = SceneFiles {
        ground_truth_json: dir.join("ground_truth.json"),
        ground_truth_csv: dir.join("ground_truth.csv"),
        dgps_nmea: dir.join("dgps.nmea"),
        dgps_csv: dir.join("dgps.csv"),
        site_json: dir.join("site.json"),
        frames_jsonl: with_frames.then_some(frames_path),
        events,
    };
    write_ground_truth_json(&files.ground_truth_json, sim.ground_truth())?;
    write_ground_truth_csv(&files.ground_truth_csv, sim.ground_truth())?;
    write_dgps_nmea(
        &files.dgps_nmea,
        &fixes,
        sim.scenario().dgps.geoid_separation_m,
    )?;
    write_dgps_csv(&files.dgps_csv, &fixes)?;
    write_site_json(&files.site_json, sim.site())?;
    Ok(files)
}
