//! `trajx-rs demo`: the simulator's highway-merge scene as live sensors on loopback (ARS548
//! datagrams and camera detection frames over UDP), the daemon on it, then an accuracy summary
//! against the simulator's ground truth: MOT metrics over all vehicles and the paper's Table I
//! from the test vehicle's dGPS, with camera-only and radar-only replays of the same recording.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, Result};
use trajx_core::{Timestamp, Trajectory};
use trajx_eval::eval::{ClockSearch, EvalConfig, Mode, ReferenceInput, RunInput};
use trajx_eval::frames::{AntennaOffset, SetupPose};
use trajx_eval::mot::{Matching, MotSequence};
use trajx_sim::dgps::DgpsFix;
use trajx_sim::{Scenario, Simulation, SiteDescription};
use trajx_track::SensorMode;

use trajx_daemon::SiteConfig;
use trajx_daemon::sim::{Streamed, simulate_raw, site_config, stream_scene};
use trajx_daemon::{daemon, shutdown};

use crate::replay;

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

/// The demo without sockets: the raw records of [`simulate_raw`] fed in time order through the
/// same pipeline as the daemon's, recorded to MCAP. Returns the fused trajectories, the raw
/// records, the dGPS fixes and the files.
fn offline(sim: &mut Simulation, cfg: &SiteConfig, mcap_dir: &Path) -> Result<OfflineRun> {
    let (raw, dgps) = simulate_raw(sim)?;
    let writer =
        trajx_log::LogWriter::spawn(trajx_daemon::site::log_config(cfg, mcap_dir, "demo"))?;
    let sender = writer.sender();
    let fused = replay::run_offline(cfg, SensorMode::Fused, raw.clone(), Some(&sender), || {})?;
    let files = writer.finish()?.files.into_iter().map(|f| f.path).collect();
    Ok((fused, raw, dgps, files, None))
}

/// What a demo run produced: fused trajectories, raw records, dGPS fixes, recording files, and
/// for a live run what was streamed and the daemon's summary.
type OfflineRun = (
    Vec<Trajectory>,
    Vec<trajx_core::RawRecord>,
    Vec<DgpsFix>,
    Vec<PathBuf>,
    Option<(Streamed, daemon::RunSummary)>,
);

/// Writes each test-vehicle run's dGPS fixes as `dgps_run<k>.nmea` and `dgps_run<k>.csv` into
/// `dir`; returns the NMEA files by run.
pub fn write_dgps_runs(dir: &Path, fixes: &[DgpsFix]) -> Result<BTreeMap<usize, PathBuf>> {
    let mut by_run: BTreeMap<usize, Vec<DgpsFix>> = BTreeMap::new();
    for f in fixes {
        by_run.entry(f.run).or_default().push(*f);
    }
    let mut out = BTreeMap::new();
    for (k, fixes) in &by_run {
        let path = dir.join(format!("dgps_run{k}.nmea"));
        trajx_sim::output::write_dgps_nmea(&path, fixes, 0.0)?;
        trajx_sim::output::write_dgps_csv(&dir.join(format!("dgps_run{k}.csv")), fixes)?;
        out.insert(*k, path);
    }
    Ok(out)
}

/// The evaluation's Setup pose: the setup's own dGPS antenna fix and where it is mounted.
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

/// Runs the demo.
pub async fn demo(opts: &DemoOptions) -> Result<()> {
    let mut scenario = Scenario::load(&opts.scenario)
        .with_context(|| format!("cannot load scenario {}", opts.scenario.display()))?;
    // the radar goes over the wire as real ARS548 datagrams
    scenario.radar.output = trajx_sim::RadarOutput::Both;
    let mut sim = Simulation::new(&scenario).context("cannot start the simulator")?;
    let site = sim.site().clone();
    let mcap_dir = opts.out.join("mcap");
    if mcap_dir.exists() {
        std::fs::remove_dir_all(&mcap_dir)
            .with_context(|| format!("cannot clear {}", mcap_dir.display()))?;
    }
    std::fs::create_dir_all(&opts.out)?;
    let mut cfg = site_config(&site, &mcap_dir);
    // Streamed faster than real time, the scheduling jitter between the sensor sockets (a few
    // milliseconds of wall time) is `speed` times longer in data time: widen the ordering window
    // to match (0.05 s of data time per unit of speed, at least the default).
    cfg.pipeline.reorder_window_secs = cfg.pipeline.reorder_window_secs.max(0.05 * opts.speed);
    std::fs::write(opts.out.join("site.toml"), toml::to_string(&cfg)?)?;

    let (fused, raw, dgps, files, live) = if opts.offline {
        println!(
            "trajx-rs demo: scenario `{}` ({:.0} s simulated, seed {}), offline",
            scenario.name, scenario.duration_secs, scenario.seed
        );
        offline(&mut sim, &cfg, &mcap_dir)?
    } else {
        println!(
            "trajx-rs demo: scenario `{}` ({:.0} s simulated, seed {}), streamed at {}x real time",
            scenario.name, scenario.duration_secs, scenario.seed, opts.speed
        );
        let stop = tokio_util::sync::CancellationToken::new();
        shutdown::cancel_on_signals(stop.clone());
        let (ready_tx, ready_rx) = tokio::sync::oneshot::channel();
        let daemon = tokio::spawn(daemon::run(cfg.clone(), stop.clone(), Some(ready_tx)));
        let Ok(ready) = ready_rx.await else {
            return Err(daemon
                .await?
                .err()
                .unwrap_or_else(|| anyhow::anyhow!("daemon did not start")));
        };
        let mut streamed = stream_scene(&mut sim, &ready, opts.speed).await?;
        // let the last datagrams land, then stop the daemon as SIGTERM would
        tokio::time::sleep(Duration::from_millis(300)).await;
        stop.cancel();
        let run = daemon.await.context("daemon task")??;
        let (raw, _) = replay::read_recording(&run.files)?;
        let fused = read_trajectories(&run.files)?;
        let dgps = std::mem::take(&mut streamed.dgps);
        let files = run.files.clone();
        (fused, raw, dgps, files, Some((streamed, run)))
    };
    let live: Option<(Streamed, daemon::RunSummary)> = live;
    let camera = replay::run_offline(&cfg, SensorMode::CameraOnly, raw.clone(), None, || {})?;
    let radar = replay::run_offline(&cfg, SensorMode::RadarOnly, raw, None, || {})?;

    // MOT over every vehicle, on road points, in the evaluation zone where camera and radar
    // both see (the evaluation's distance interval, 35-135 m)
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
    let times = grid_times(sim.start_time(), scenario.duration_secs, 10.0);
    let gt_seq = MotSequence::from_trajectories(&truth, &times);
    let matching = Matching::Distance {
        max_distance_m: 2.0,
    };
    let mut mot = BTreeMap::new();
    for (mode, trs) in [
        (Mode::Fused, &fused),
        (Mode::Camera, &camera),
        (Mode::Radar, &radar),
    ] {
        let clipped: Vec<Trajectory> = trs.iter().map(|t| clip(t, &eval_cfg)).collect();
        let seq = MotSequence::from_trajectories(&clipped, &times);
        mot.insert(mode, trajx_eval::mot::evaluate(&gt_seq, &seq, matching)?);
    }

    // the paper's Table I from the test vehicle's dGPS runs
    let pose = setup_pose(&site);
    std::fs::write(
        opts.out.join("setup_pose.json"),
        serde_json::to_string_pretty(&pose)?,
    )?;
    let [fwd, left, _] = site.test_vehicle_antenna_offset_m;
    let antenna = AntennaOffset {
        forward_m: fwd,
        left_m: left,
    };
    let mut runs = Vec::new();
    let mut dgps_paths = Vec::new();
    for (k, path) in write_dgps_runs(&opts.out, &dgps)? {
        dgps_paths.push(path.display().to_string());
        let log = trajx_eval::gnss::read_nmea(&path, &trajx_eval::gnss::NmeaConfig::default())?;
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
        let r = trajx_eval::evaluate(&runs, &eval_cfg)?;
        // table1.md, eval_report.json, a de-bias profile per mode, and the plots
        r.write_outputs(&opts.out)?;
        Some(r)
    };

    println!();
    if let Some((streamed, run)) = &live {
        println!(
            "streamed {:.0} simulated seconds in {:.1} s: {} radar datagrams (ARS548), {} camera frames",
            streamed.sim_secs, streamed.wall_secs, streamed.radar_datagrams, streamed.camera_frames
        );
        let malformed: u64 = run.malformed.values().sum();
        let received: u64 = run.received.values().sum();
        println!(
            "daemon: {received} datagrams received, {} trajectories, {} late, {} malformed, {} channel drops, {} log drops; \
         latency datagram -> track p50 {:.2} ms, p99 {:.2} ms (includes the {} s ordering window)",
            run.stats.trajectories,
            run.stats.reorder.late,
            malformed,
            run.channel_drops,
            run.log_drops,
            run.latency_p50_secs * 1e3,
            run.latency_p99_secs * 1e3,
            cfg.pipeline.reorder_window_secs
        );
    }
    println!("vehicles in view ({zone}): {vehicles_in_view}");
    println!();
    println!(
        "| tracks | trajectories | MOTA | IDF1 | ID switches | fragmentations | mostly tracked |"
    );
    println!("|---|---|---|---|---|---|---|");
    for (mode, trs) in [
        (Mode::Fused, &fused),
        (Mode::Camera, &camera),
        (Mode::Radar, &radar),
    ] {
        let m = &mot[&mode];
        println!(
            "| {} | {} | {:.3} | {:.3} | {} | {} | {}/{} |",
            mode.title(),
            trs.len(),
            m.mota,
            m.idf1,
            m.num_switches,
            m.num_fragmentations,
            m.mostly_tracked,
            m.num_unique_objects
        );
    }
    if let Some(r) = &report {
        println!();
        println!(
            "Accuracy of the test vehicle against its dGPS over {zone} ({} runs):",
            runs.len()
        );
        println!("{}", r.to_markdown());
    }
    println!(
        "recording: {}",
        files
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!("config:    {}", opts.out.join("site.toml").display());
    if report.is_some() {
        println!("table:     {}", opts.out.join("table1.md").display());
        println!(
            "de-bias:   {}",
            opts.out.join("debias_fused.json").display()
        );
        println!("plots:     {}", opts.out.display());
        let files: Vec<String> = files.iter().map(|p| p.display().to_string()).collect();
        println!(
            "again:     trajx-rs eval table --recording {} --dgps {} --pose {} --antenna {fwd} {left} --out {}",
            files.join(" "),
            dgps_paths.join(" "),
            opts.out.join("setup_pose.json").display(),
            opts.out.join("eval").display()
        );
    }
    Ok(())
}

/// Trajectories from the recording's trajectory channel.
pub fn read_trajectories(files: &[PathBuf]) -> Result<Vec<Trajectory>> {
    let mut out = Vec::new();
    for f in files {
        let log = trajx_log::LogReader::open(f)?;
        for r in log.trajectories() {
            out.push(r?.trajectory);
        }
    }
    Ok(out)
}

/// The part of a trajectory inside the evaluation zone, the evaluation's distance interval
/// down the road (35-135 m by default, where the camera and the radar both see, paper IV).
fn clip(t: &Trajectory, eval: &EvalConfig) -> Trajectory {
    let mut c = t.clone();
    c.points
        .retain(|p| (eval.d_min_m..=eval.d_max_m).contains(&p.position_m[0]));
    c
}

fn grid_times(start: Timestamp, duration_secs: f64, rate_hz: f64) -> Vec<Timestamp> {
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let n = (duration_secs * rate_hz).floor() as u64;
    #[allow(clippy::cast_precision_loss)]
    (0..=n)
        .map(|k| start.add_secs(k as f64 / rate_hz))
        .collect()
}
