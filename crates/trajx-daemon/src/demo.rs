//! The demo (`trajx-rs demo`) and the paper's evaluation of a recording (`trajx-rs eval table`).
//!
//! The demo runs the simulator's highway-merge scene as live sensors on loopback (ARS548
//! datagrams and camera detection frames over UDP) into the daemon, or without sockets through
//! the same pipeline ([`DemoOptions::offline`]), then measures the result against the
//! simulator's ground truth: MOT metrics over all vehicles in the evaluation zone, and the
//! paper's Table I from the test vehicle's dGPS, with camera-only and radar-only replays of the
//! same recording.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use trajx_core::{Timestamp, Trajectory};
use trajx_eval::eval::{ClockSearch, EvalConfig, EvalReport, Mode, ReferenceInput, RunInput};
use trajx_eval::frames::{AntennaOffset, SetupPose};
use trajx_eval::mot::{Matching, MotSequence, MotSummary};
use trajx_sim::dgps::DgpsFix;
use trajx_sim::{Scenario, SimError, Simulation, SiteDescription};
use trajx_track::SensorMode;

use crate::SiteConfig;
use crate::daemon::RunSummary;
use crate::export::{ExportError, read_records, read_trajectories};
use crate::offline::{read_recording, run_offline};
use crate::sim::{Streamed, simulate_raw, site_config, stream_scene};

/// Distance within which a track's road point matches a vehicle's in the demo's MOT metrics,
/// metres.
pub const MOT_MATCH_DISTANCE_M: f64 = 2.0;
/// Rate of the time grid on which the demo's MOT metrics compare tracks and vehicles, Hz.
pub const MOT_GRID_HZ: f64 = 10.0;
/// Data time the streamed demo waits after the last datagram before it stops the daemon, so
/// the last datagrams land (wall-clock milliseconds).
pub const DRAIN_MILLIS: u64 = 300;

/// Errors of the demo and the evaluation; each says which step failed.
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    /// The scenario or the simulator.
    #[error("{what}: {source}")]
    Sim {
        /// Which step.
        what: String,
        /// The simulator's error.
        #[source]
        source: SimError,
    },
    /// A step of the daemon, the stream or the offline run.
    #[error("{what}: {source}")]
    Step {
        /// Which step.
        what: &'static str,
        /// Why.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A file could not be read or written.
    #[error("cannot {action} {path}: {source}")]
    Io {
        /// `read`, `write`, `clear`, `create`.
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A file that does not parse.
    #[error("{path} is not {what}: {source}")]
    Parse {
        /// What it should be.
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// Why it does not parse.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// Reading a recording, or its map picture.
    #[error(transparent)]
    Export(Box<ExportError>),
    /// The evaluation.
    #[error("{what}: {source}")]
    Eval {
        /// Which step.
        what: String,
        /// The evaluation's error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

impl From<ExportError> for DemoError {
    fn from(e: ExportError) -> Self {
        Self::Export(Box::new(e))
    }
}

pub(crate) fn step<E: Into<Box<dyn std::error::Error + Send + Sync>>>(
    what: &'static str,
) -> impl FnOnce(E) -> DemoError {
    move |e| DemoError::Step {
        what,
        source: e.into(),
    }
}

fn eval_err<E: Into<Box<dyn std::error::Error + Send + Sync>>>(
    what: impl Into<String>,
) -> impl FnOnce(E) -> DemoError {
    let what = what.into();
    move |e| DemoError::Eval {
        what,
        source: e.into(),
    }
}

pub(crate) fn io<'a>(
    action: &'static str,
    path: &'a Path,
) -> impl FnOnce(std::io::Error) -> DemoError + 'a {
    move |source| DemoError::Io {
        action,
        path: path.to_path_buf(),
        source,
    }
}

fn write(path: &Path, text: &str) -> Result<(), DemoError> {
    std::fs::write(path, text).map_err(io("write", path))
}

/// Options of the demo.
#[derive(Debug, Clone)]
pub struct DemoOptions {
    /// Scenario file.
    pub scenario: PathBuf,
    /// Simulated seconds per wall-clock second.
    pub speed: f64,
    /// Output folder.
    pub out: PathBuf,
    /// Feed the pipeline in process instead of through the daemon and loopback UDP
    /// (deterministic; the datagrams are still encoded and decoded).
    pub offline: bool,
}

/// What a demo run measured and wrote.
#[derive(Debug)]
pub struct DemoOutcome {
    /// The scenario.
    pub scenario: Scenario,
    /// The site configuration the daemon ran (written to `<out>/site.toml`).
    pub config: SiteConfig,
    /// For a live run: what was streamed and the daemon's summary.
    pub live: Option<(Streamed, RunSummary)>,
    /// The evaluation zone, e.g. `35-135 m`.
    pub zone: String,
    /// Vehicles with ground truth inside the zone.
    pub vehicles_in_view: usize,
    /// Per tracker mode: its trajectories and MOT metrics in the zone.
    pub mot: Vec<(Mode, usize, MotSummary)>,
    /// Table I from the test vehicle's dGPS runs (none when the scenario has no test vehicle).
    pub report: Option<EvalReport>,
    /// Number of test-vehicle runs.
    pub runs: usize,
    /// The dGPS files (NMEA), one per run.
    pub dgps_paths: Vec<PathBuf>,
    /// The recording's files.
    pub files: Vec<PathBuf>,
    /// The test vehicle's antenna relative to its front centre: forward, left, metres.
    pub antenna_m: [f64; 2],
}

/// Writes each test-vehicle run's dGPS fixes as `dgps_run<k>.nmea` and `dgps_run<k>.csv` into
/// `dir`; returns the NMEA files by run.
///
/// # Errors
/// When a file cannot be written.
pub fn write_dgps_runs(
    dir: &Path,
    fixes: &[DgpsFix],
) -> Result<BTreeMap<usize, PathBuf>, DemoError> {
    let mut by_run: BTreeMap<usize, Vec<DgpsFix>> = BTreeMap::new();
    for f in fixes {
        by_run.entry(f.run).or_default().push(*f);
    }
    let mut out = BTreeMap::new();
    for (k, fixes) in &by_run {
        let sim_err = |path: &Path| {
            let what = format!("cannot write {}", path.display());
            move |source| DemoError::Sim { what, source }
        };
        let path = dir.join(format!("dgps_run{k}.nmea"));
        trajx_sim::output::write_dgps_nmea(&path, fixes, 0.0).map_err(sim_err(&path))?;
        let csv = dir.join(format!("dgps_run{k}.csv"));
        trajx_sim::output::write_dgps_csv(&csv, fixes).map_err(sim_err(&csv))?;
        out.insert(*k, path);
    }
    Ok(out)
}

/// The evaluation's Setup pose: the setup's own dGPS antenna fix and where it is mounted.
#[must_use]
pub fn setup_pose(site: &SiteDescription) -> SetupPose {
    let d = &site.setup_dgps;
    SetupPose {
        lat_deg: d.antenna.lat_deg,
        lon_deg: d.antenna.lon_deg,
        height_m: d.antenna.height_m,
        boresight_heading_deg: d.setup_azimuth_deg,
        antenna_in_setup_m: d.antenna_in_setup_m,
    }
}

/// Loads a scenario with its radar going over the wire as real ARS548 datagrams.
///
/// # Errors
/// When the scenario cannot be read or is invalid.
pub fn load_scenario(path: &Path) -> Result<Scenario, DemoError> {
    let mut s = Scenario::load(path).map_err(|source| DemoError::Sim {
        what: format!("cannot load scenario {}", path.display()),
        source,
    })?;
    s.radar.output = trajx_sim::RadarOutput::Both;
    Ok(s)
}

/// What a demo's run produced: fused trajectories, raw records, dGPS fixes, recording files,
/// and for a live run what was streamed and the daemon's summary.
type Run = (
    Vec<Trajectory>,
    Vec<trajx_core::RawRecord>,
    Vec<DgpsFix>,
    Vec<PathBuf>,
    Option<(Streamed, RunSummary)>,
);

/// The demo without sockets: the raw records of [`simulate_raw`] fed in time order through the
/// same pipeline as the daemon's, recorded to MCAP.
fn run_in_process(
    sim: &mut Simulation,
    cfg: &SiteConfig,
    mcap_dir: &Path,
) -> Result<Run, DemoError> {
    let (raw, dgps) = simulate_raw(sim).map_err(step("simulating"))?;
    let writer = trajx_log::LogWriter::spawn(crate::site::log_config(cfg, mcap_dir, "demo"))
        .map_err(step("cannot start the MCAP writer"))?;
    let sender = writer.sender();
    let fused = run_offline(cfg, SensorMode::Fused, raw.clone(), Some(&sender), || {})
        .map_err(step("the fused offline run"))?;
    let files = writer
        .finish()
        .map_err(step("cannot finish the MCAP file"))?
        .files
        .into_iter()
        .map(|f| f.path)
        .collect();
    Ok((fused, raw, dgps, files, None))
}

/// The demo through the daemon: the daemon on loopback ports, the scene streamed into them at
/// `speed` times real time, the daemon stopped (as SIGTERM would, or by `stop`) once it ends.
async fn run_live(
    sim: &mut Simulation,
    cfg: &SiteConfig,
    speed: f64,
    stop: tokio_util::sync::CancellationToken,
) -> Result<Run, DemoError> {
    let (ready_tx, ready_rx) = tokio::sync::oneshot::channel();
    let daemon = tokio::spawn(crate::daemon::run(
        cfg.clone(),
        stop.clone(),
        Some(ready_tx),
    ));
    let Ok(ready) = ready_rx.await else {
        return Err(match daemon.await {
            Ok(Err(e)) => step("the daemon")(e),
            Ok(Ok(_)) => step("the daemon")("daemon did not start"),
            Err(e) => step("the daemon")(e),
        });
    };
    let mut streamed = stream_scene(sim, &ready, speed)
        .await
        .map_err(step("streaming the scene"))?;
    // let the last datagrams land, then stop the daemon as SIGTERM would
    tokio::time::sleep(Duration::from_millis(DRAIN_MILLIS)).await;
    stop.cancel();
    let run = daemon
        .await
        .map_err(step("daemon task"))?
        .map_err(step("the daemon"))?;
    let (raw, _) = read_recording(&run.files).map_err(step("reading the recording"))?;
    let fused = read_trajectories(&run.files)?;
    let dgps = std::mem::take(&mut streamed.dgps);
    let files = run.files.clone();
    Ok((fused, raw, dgps, files, Some((streamed, run))))
}

/// Runs the demo: writes `<out>/site.toml`, the recording under `<out>/mcap`, the dGPS runs,
/// `setup_pose.json` and the evaluation's outputs (`table1.md`, de-bias profiles, plots) into
/// `<out>`, and returns what it measured. `stop` ends a live run early (a signal).
///
/// # Errors
/// When the scenario cannot be loaded, the daemon or the stream fails, or an output cannot be
/// written.
pub async fn demo(
    opts: &DemoOptions,
    stop: tokio_util::sync::CancellationToken,
) -> Result<DemoOutcome, DemoError> {
    let scenario = load_scenario(&opts.scenario)?;
    let mut sim = Simulation::new(&scenario).map_err(|source| DemoError::Sim {
        what: "cannot start the simulator".into(),
        source,
    })?;
    let site = sim.site().clone();
    let mcap_dir = opts.out.join("mcap");
    if mcap_dir.exists() {
        std::fs::remove_dir_all(&mcap_dir).map_err(io("clear", &mcap_dir))?;
    }
    std::fs::create_dir_all(&opts.out).map_err(io("create", &opts.out))?;
    let mut cfg = site_config(&site, &mcap_dir);
    // Streamed faster than real time, the scheduling jitter between the sensor sockets (a few
    // milliseconds of wall time) is `speed` times longer in data time: widen the ordering window
    // to match (0.05 s of data time per unit of speed, at least the default).
    cfg.pipeline.reorder_window_secs = cfg.pipeline.reorder_window_secs.max(0.05 * opts.speed);
    let toml = toml::to_string(&cfg).map_err(step("the site configuration as TOML"))?;
    write(&opts.out.join("site.toml"), &toml)?;

    let (fused, raw, dgps, files, live) = if opts.offline {
        run_in_process(&mut sim, &cfg, &mcap_dir)?
    } else {
        run_live(&mut sim, &cfg, opts.speed, stop).await?
    };
    let camera = run_offline(&cfg, SensorMode::CameraOnly, raw.clone(), None, || {})
        .map_err(step("the camera-only replay"))?;
    let radar = run_offline(&cfg, SensorMode::RadarOnly, raw, None, || {})
        .map_err(step("the radar-only replay"))?;

    // MOT over every vehicle, on road points, in the evaluation zone where camera and radar
    // both see (the evaluation's distance interval)
    let eval_cfg = EvalConfig {
        clock_search: Some(ClockSearch::default()),
        ..EvalConfig::default()
    };
    let zone = format!("{:.0}-{:.0} m", eval_cfg.d_min_m, eval_cfg.d_max_m);
    let truth: Vec<Trajectory> = sim
        .ground_truth()
        .iter()
        .map(|v| clip(&v.to_trajectory(), &eval_cfg))
        .collect();
    let vehicles_in_view = truth.iter().filter(|t| !t.points.is_empty()).count();
    let times = grid_times(sim.start_time(), scenario.duration_secs, MOT_GRID_HZ);
    let gt_seq = MotSequence::from_trajectories(&truth, &times);
    let matching = Matching::Distance {
        max_distance_m: MOT_MATCH_DISTANCE_M,
    };
    let mut mot = Vec::new();
    for (mode, trs) in [
        (Mode::Fused, &fused),
        (Mode::Camera, &camera),
        (Mode::Radar, &radar),
    ] {
        let clipped: Vec<Trajectory> = trs.iter().map(|t| clip(t, &eval_cfg)).collect();
        let seq = MotSequence::from_trajectories(&clipped, &times);
        let m = trajx_eval::mot::evaluate(&gt_seq, &seq, matching).map_err(eval_err(format!(
            "MOT metrics of the {} tracks",
            mode.title()
        )))?;
        mot.push((mode, trs.len(), m));
    }

    // the paper's Table I from the test vehicle's dGPS runs
    let pose = setup_pose(&site);
    let pose_json = serde_json::to_string_pretty(&pose).map_err(step("the Setup pose as JSON"))?;
    write(&opts.out.join("setup_pose.json"), &pose_json)?;
    let [fwd, left, _] = site.test_vehicle_antenna_offset_m;
    let antenna = AntennaOffset {
        forward_m: fwd,
        left_m: left,
    };
    let mut runs = Vec::new();
    let mut dgps_paths = Vec::new();
    for (k, path) in write_dgps_runs(&opts.out, &dgps)? {
        let log = trajx_eval::gnss::read_nmea(&path, &trajx_eval::gnss::NmeaConfig::default())
            .map_err(eval_err(format!("dGPS log {}", path.display())))?;
        dgps_paths.push(path);
        runs.push(RunInput {
            name: format!("run{k}"),
            reference: ReferenceInput::Gnss { log, pose, antenna },
            tracks: BTreeMap::from([
                (Mode::Fused, fused.clone()),
                (Mode::Camera, camera.clone()),
                (Mode::Radar, radar.clone()),
            ]),
        });
    }
    let report = if runs.is_empty() {
        None
    } else {
        let r = trajx_eval::evaluate(&runs, &eval_cfg).map_err(eval_err("Table I"))?;
        // table1.md, eval_report.json, a de-bias profile per mode, and the plots
        r.write_outputs(&opts.out).map_err(eval_err(format!(
            "cannot write into {}",
            opts.out.display()
        )))?;
        Some(r)
    };
    Ok(DemoOutcome {
        scenario,
        config: cfg,
        live,
        zone,
        vehicles_in_view,
        mot,
        report,
        runs: runs.len(),
        dgps_paths,
        files,
        antenna_m: [fwd, left],
    })
}

/// The part of a trajectory inside the evaluation zone, the evaluation's distance interval
/// down the road (`EvalConfig::d_min_m..=d_max_m`, where the camera and the radar both see,
/// paper IV).
fn clip(t: &Trajectory, eval: &EvalConfig) -> Trajectory {
    let mut c = t.clone();
    c.points
        .retain(|p| (eval.d_min_m..=eval.d_max_m).contains(&p.position_m[0]));
    c
}

fn grid_times(start: Timestamp, duration_secs: f64, rate_hz: f64) -> Vec<Timestamp> {
    #[expect(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "a scenario's duration is validated finite and bounded"
    )]
    let n = (duration_secs * rate_hz).floor() as u64;
    #[expect(
        clippy::cast_precision_loss,
        reason = "grid indices are far below 2^52"
    )]
    (0..=n)
        .map(|k| start.add_secs(k as f64 / rate_hz))
        .collect()
}

/// The inputs of [`eval_table`].
#[derive(Debug, Clone)]
pub struct EvalTableOptions<'a> {
    /// Recording file(s) of the run.
    pub recordings: &'a [PathBuf],
    /// One dGPS log per test run (NMEA, or CSV).
    pub dgps: &'a [PathBuf],
    /// The setup's dGPS pose (JSON [`SetupPose`]).
    pub pose: &'a Path,
    /// The test vehicle's antenna relative to its front centre: forward, left, metres.
    pub antenna_m: [f64; 2],
    /// A de-bias profile to apply to its mode's trajectories.
    pub debias: Option<&'a Path>,
    /// Clock offset of the dGPS against the infrastructure, seconds (default: estimated).
    pub clock_offset_secs: Option<f64>,
    /// Output folder.
    pub out: &'a Path,
}

/// The paper's Table I, plots and de-bias profiles from a recording and the test vehicle's
/// dGPS logs (one per run). The camera-only and radar-only columns come from replaying the
/// recording's raw measurements in those modes. Returns the report and the files written.
///
/// # Errors
/// When an input cannot be read or the evaluation fails.
pub fn eval_table(o: &EvalTableOptions<'_>) -> Result<(EvalReport, Vec<PathBuf>), DemoError> {
    crate::export::check_recordings(o.recordings)?;
    let text = std::fs::read_to_string(o.pose).map_err(io("read", o.pose))?;
    let pose: SetupPose = serde_json::from_str(&text).map_err(|e| DemoError::Parse {
        what: "a Setup pose (JSON)",
        path: o.pose.to_path_buf(),
        source: e.into(),
    })?;
    let antenna = AntennaOffset {
        forward_m: o.antenna_m[0],
        left_m: o.antenna_m[1],
    };
    let (raw, cfg) = read_recording(o.recordings).map_err(step("reading the recording"))?;
    let cfg = cfg.ok_or_else(|| {
        step("the site configuration")("the recording holds no site configuration")
    })?;
    let (records, _) = read_records(o.recordings)?;
    let fused = read_trajectories(o.recordings)?;
    let camera = run_offline(&cfg, SensorMode::CameraOnly, raw.clone(), None, || {})
        .map_err(step("the camera-only replay"))?;
    let radar = run_offline(&cfg, SensorMode::RadarOnly, raw, None, || {})
        .map_err(step("the radar-only replay"))?;
    let mut tracks = BTreeMap::from([
        (Mode::Fused, fused),
        (Mode::Camera, camera),
        (Mode::Radar, radar),
    ]);
    if let Some(path) = o.debias {
        // a profile made for one mode corrects that mode's trajectories
        let profile = trajx_eval::debias::BiasProfile::load(path)
            .map_err(eval_err(format!("de-bias profile {}", path.display())))?;
        if let Some(trs) = tracks.get_mut(&profile.mode) {
            *trs = trs.iter().map(|t| profile.apply(t)).collect();
        }
    }
    let runs = o
        .dgps
        .iter()
        .enumerate()
        .map(|(k, p)| {
            RunInput::from_gnss_file(format!("run{k}"), p, pose, antenna, tracks.clone())
                .map_err(eval_err(format!("dGPS log {}", p.display())))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let eval_cfg = match o.clock_offset_secs {
        Some(c) => EvalConfig {
            clock_offset_secs: c,
            ..EvalConfig::default()
        },
        None => EvalConfig {
            clock_search: Some(ClockSearch::default()),
            ..EvalConfig::default()
        },
    };
    let names = crate::export::names(o.recordings);
    let report = trajx_eval::evaluate(&runs, &eval_cfg).map_err(eval_err(format!(
        "evaluating {names} against the dGPS logs"
    )))?;
    let mut written = report.write_outputs(o.out).map_err(eval_err(format!(
        "cannot write the evaluation into {}",
        o.out.display()
    )))?;
    let pic = crate::export::map_picture(&records, Some(&cfg), "fused trajectories on the map")?;
    written.extend(
        trajx_eval::plots::write_map_picture(
            &pic,
            &o.out.join("plots/map"),
            &trajx_eval::plots::PlotConfig::default(),
        )
        .map_err(eval_err(format!(
            "cannot write the map picture into {}",
            o.out.display()
        )))?,
    );
    Ok((report, written))
}
