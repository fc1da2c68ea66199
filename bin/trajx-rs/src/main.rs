//! `trajx-rs`: the daemon and its subcommands. It composes the trajx libraries and holds no
//! algorithm of its own.

mod demo;
mod detectcmd;
mod outputs;
mod replay;
mod runcmd;
mod simcmd;
mod tools;
mod trackcmd;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

/// Naturalistic vehicle trajectories from roadside camera and radar.
#[derive(Debug, Parser)]
#[command(name = "trajx-rs", version, about, long_about = None)]
struct Cli {
    /// Log filter (tracing `EnvFilter` syntax), e.g. `info`, `trajx_track=debug`.
    #[arg(long, global = true, default_value = "info", env = "TRAJX_LOG")]
    log: String,
    /// Colour in the log lines: `auto` (only when standard error is a terminal), `always`,
    /// `never`.
    #[arg(long, global = true, value_enum, default_value_t = ColorChoice::Auto)]
    color: ColorChoice,
    #[command(subcommand)]
    command: Command,
}

/// When the log lines are coloured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum ColorChoice {
    /// Only on a terminal.
    Auto,
    /// Always (ANSI codes even into pipes and files).
    Always,
    /// Never.
    Never,
}

/// The demo's default scene: the paper's experiment, found from the checkout the binary was
/// built in, so `demo` runs from any folder.
const DEFAULT_SCENARIO: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../fixtures/scenarios/paper_experiment.toml"
);

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the daemon on a site: sensors, tracker, MCAP recording, until SIGINT / SIGTERM.
    ///
    /// Exit status: 0; 1 when the site cannot be set up, or, after the summary, when the
    /// recording had write errors (a full disk: the run went on and recorded into new files).
    Run {
        /// The site configuration (TOML).
        #[arg(long)]
        config: PathBuf,
        /// Stop by itself after this many seconds (default: run until a signal, or until every
        /// sensor's file has ended).
        #[arg(long, value_parser = trajx_daemon::check::cli_duration_secs)]
        duration_secs: Option<f64>,
        /// Once the sensors are bound, write their addresses here as JSON (for tools and tests
        /// that start the daemon with port 0).
        #[arg(long)]
        ready_file: Option<PathBuf>,
        /// Override any configuration value, `key=value` with a dotted key path (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
    },
    /// Run the simulator's highway-merge scene as live sensors on loopback through the daemon,
    /// then print vehicles, trajectories and accuracy against the simulator's ground truth.
    Demo {
        /// Scenario file (TOML; default: the paper's experiment in the checkout's
        /// `fixtures/scenarios/paper_experiment.toml`).
        #[arg(long, default_value = DEFAULT_SCENARIO)]
        scenario: PathBuf,
        /// Simulated seconds per wall-clock second.
        #[arg(long, default_value_t = 20.0, value_parser = trajx_daemon::check::cli_speed)]
        speed: f64,
        /// Output folder (recording, configuration, table, plots).
        #[arg(long, default_value = "out/demo")]
        out: PathBuf,
        /// Feed the pipeline in process, without the daemon and sockets (deterministic).
        #[arg(long)]
        offline: bool,
    },
    /// Re-run tracking and smoothing offline from a recording's raw measurements.
    Replay {
        /// Recording file(s), in order.
        #[arg(required = true)]
        recordings: Vec<PathBuf>,
        /// Site configuration (default: the one stored in the recording).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Tracker sensor mode.
        #[arg(long, value_enum, default_value_t = ModeArg::Fused)]
        mode: ModeArg,
        /// Override the keep-alive time, seconds.
        #[arg(long)]
        keep_alive_secs: Option<f64>,
        /// Override any configuration value, `key=value` with a dotted key path (repeatable):
        /// `--set tracker.cross_sensor_std_m=0.3 --set finalise.resample_hz=25`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
        /// Output folder of the new recording.
        #[arg(long, default_value = "out/replay")]
        out: PathBuf,
    },
    /// The simulator as a tool: site configurations and live streams of simulated scenes.
    Sim {
        #[command(subcommand)]
        command: SimCommand,
    },
    /// Evaluation: MOT metrics of MOTChallenge files.
    Eval {
        #[command(subcommand)]
        command: EvalCommand,
    },
    /// Rewrite a crashed or damaged recording as a finished, indexed MCAP file: every intact
    /// chunk kept (damaged ones skipped, reading resumed after them); prints what was kept and
    /// lost. The output must not exist.
    Recover {
        /// The crashed or damaged recording.
        input: PathBuf,
        /// The file to write (refused if it exists).
        output: PathBuf,
    },
    /// highD-style `tracks.csv`, `tracksMeta.csv`, `recordingMeta.csv` and a per-sample CSV from
    /// a recording's trajectories.
    Export {
        /// Recording file(s).
        #[arg(required = true)]
        recordings: Vec<PathBuf>,
        /// Output folder (with `--format parquet`: the dataset's root).
        #[arg(long)]
        out: PathBuf,
        /// Frame rate of the highD frames, Hz.
        #[arg(long, default_value_t = 25.0)]
        frame_rate_hz: f64,
        /// highD `locationId` (default 1).
        #[arg(long)]
        location_id: Option<u32>,
        /// highD `speedLimit`, m/s (default: -1, unknown).
        #[arg(long)]
        speed_limit_mps: Option<f64>,
        /// highD `upperLaneMarkings` (highD `y`, metres, `;`-separated; default: from the
        /// recording's map).
        #[arg(long, value_delimiter = ';', allow_hyphen_values = true)]
        upper_lane_markings: Vec<f64>,
        /// highD `lowerLaneMarkings` (as above).
        #[arg(long, value_delimiter = ';', allow_hyphen_values = true)]
        lower_lane_markings: Vec<f64>,
        /// highD `month`, `MM.YYYY` (default: the first frame's, UTC).
        #[arg(long)]
        month: Option<String>,
        /// highD `weekDay`, `Mon` ... `Sun` (default: the first frame's, UTC).
        #[arg(long)]
        week_day: Option<String>,
        /// highD `startTime`, `hh:mm` (default: the first frame's, UTC).
        #[arg(long)]
        start_time: Option<String>,
        /// `csv`: highD-style and per-sample CSV; `parquet`: the recording's files of the
        /// trajectory dataset (tables trajectories, samples, recordings under
        /// `<table>/site=<id>/date=<YYYY-MM-DD>/`, see trajx-dataset).
        #[arg(long, value_enum, default_value_t = ExportFormat::Csv)]
        format: ExportFormat,
    },
    /// Draw a recording's trajectories on its map (lane lines from the OpenDRIVE map,
    /// trajectories coloured by class, the sensors' fields of view): `<out>/map.png` and `.svg`.
    Plot {
        /// Recording file(s).
        #[arg(required = true)]
        recordings: Vec<PathBuf>,
        /// Output folder.
        #[arg(long, default_value = "out/plot")]
        out: PathBuf,
    },
    /// Apply a homography to a CSV of points (pixels to road / UTM, or back with --reverse).
    Transform {
        /// A homography file written by `calibrate homography`.
        #[arg(long)]
        homography: Option<PathBuf>,
        /// Or fit one on the spot from point pairs (OTVision `.otrfpts`, or CSV `u,v,x,y`).
        #[arg(long)]
        pairs: Option<PathBuf>,
        /// Input CSV (`x,y` first).
        #[arg(long)]
        input: PathBuf,
        /// Output CSV.
        #[arg(long)]
        out: PathBuf,
        /// Map road to pixels instead.
        #[arg(long)]
        reverse: bool,
    },
    /// Calibration from point correspondences.
    Calibrate {
        #[command(subcommand)]
        command: CalibrateCommand,
    },
    /// Tracking, OpenTrafficCam style: a detection file (`.otdet` bz2 or plain JSON, `.ottrk`,
    /// MOTChallenge `det.txt`) or, with `--video`, a video run through the detector first; writes
    /// an `.ottrk` (OTAnalytics reads it) or MOTChallenge text, and with `--pairs` the road / UTM
    /// trajectories.
    Track {
        /// Detection file.
        #[arg(required_unless_present = "video")]
        input: Option<PathBuf>,
        /// Detect first, on this video (MP4/H.264) or image folder (needs `--model`): writes
        /// `<out>/<name>.otdet`, `<out>/<name>.ottrk` and, with `--pairs`,
        /// `<out>/<name>.trajectories.csv`.
        #[arg(long, conflicts_with = "input")]
        video: Option<PathBuf>,
        #[command(flatten)]
        detector: DetectorArgs,
        /// Minimum detection score.
        #[arg(long, default_value_t = 0.27)]
        sigma_l: f64,
        /// A kept track's best score must reach this.
        #[arg(long, default_value_t = 0.42)]
        sigma_h: f64,
        /// Minimum IoU to match.
        #[arg(long, default_value_t = 0.38)]
        sigma_iou: f64,
        /// A track that ends by misses is kept when its frame span (last - first frame) reaches
        /// this, as OTVision does; tracks alive at the end are all kept.
        #[arg(long, default_value_t = 5)]
        t_min: usize,
        /// Consecutive missed frames a track survives.
        #[arg(long, default_value_t = 51)]
        t_miss_max: usize,
        /// `iou`: OTVision's IoU tracker; `fusion`: our camera-only Kalman tracker on the road
        /// (needs `--pairs`).
        #[arg(long, value_enum, default_value_t = TrackerArg::Iou)]
        tracker: TrackerArg,
        /// Point pairs pixel -> road / UTM (OTVision `.otrfpts` or CSV `u,v,x,y`): the fusion
        /// tracker's homography and the trajectories written beside the tracks.
        #[arg(long)]
        pairs: Option<PathBuf>,
        /// A folder (with `--video`, or a path without extension), or the results file:
        /// `.ottrk` (bz2), `.json` (plain JSON ottrk), anything else MOTChallenge text.
        #[arg(long)]
        out: PathBuf,
    },
    /// The camera path alone: detect road users in a video file or image folder with an ONNX
    /// model; writes `<out>/<name>.otdet` (OpenTrafficCam, every class of the model) and the
    /// detection frames as MCAP (no image is stored).
    Detect {
        /// Video file (MP4/H.264) or image folder.
        input: PathBuf,
        #[command(flatten)]
        detector: DetectorArgs,
        /// Sensor id written into the MCAP detections.
        #[arg(long, default_value_t = 1)]
        sensor: u16,
        /// Output folder.
        #[arg(long, default_value = "out/detect")]
        out: PathBuf,
    },
    /// Validate a site configuration without starting anything.
    CheckConfig {
        /// The site configuration (TOML).
        #[arg(long)]
        config: PathBuf,
        /// Check with these overrides applied, `key=value` (repeatable, as `run --set`).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
    },
}

#[derive(Debug, Subcommand)]
enum SimCommand {
    /// Write the site configuration of a scenario (sensors on loopback, ephemeral ports).
    Config {
        /// Scenario file (TOML).
        #[arg(long)]
        scenario: PathBuf,
        /// Where to write the configuration.
        #[arg(long)]
        out: PathBuf,
        /// Recording folder the configuration points the daemon to.
        #[arg(long, default_value = "out/run")]
        mcap_dir: PathBuf,
    },
    /// Stream a scenario's radar datagrams and camera detections to a running daemon.
    Stream {
        /// Scenario file (TOML).
        #[arg(long)]
        scenario: PathBuf,
        /// The daemon's ready file (`trajx-rs run --ready-file`).
        #[arg(long)]
        ready: PathBuf,
        /// Simulated seconds per wall-clock second.
        #[arg(long, default_value_t = 1.0, value_parser = trajx_daemon::check::cli_speed)]
        speed: f64,
        /// Write the ground truth (JSON) here.
        #[arg(long)]
        truth: Option<PathBuf>,
    },
    /// Run a scenario and record it: one MCAP with the raw measurement channels as the daemon
    /// records them (replayable with `trajx-rs replay`) and the ground truth of every vehicle
    /// on `/sim/ground_truth`, plus the dGPS logs (NMEA and CSV), ground truth JSON/CSV and the
    /// site configuration beside it.
    Record {
        /// Scenario file (TOML).
        #[arg(long)]
        scenario: PathBuf,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Also run the tracker (fused) and record its tracks and trajectories, as the daemon
        /// would.
        #[arg(long)]
        track: bool,
        /// The site id written into the configuration and the recording's metadata
        /// (`site_id`: where a fleet's recordings come from).
        #[arg(long)]
        site_id: Option<String>,
    },
}

#[derive(Debug, Subcommand)]
enum EvalCommand {
    /// The paper's Table I (camera-only, radar-only, fused), plots and de-bias profiles from a
    /// recording and the test vehicle's dGPS logs.
    Table {
        /// Recording file(s) of the run.
        #[arg(long, required = true, num_args = 1..)]
        recording: Vec<PathBuf>,
        /// One dGPS log per test run (NMEA, or CSV `time,lat,lon,alt,heading,speed`).
        #[arg(long, required = true, num_args = 1..)]
        dgps: Vec<PathBuf>,
        /// The setup's dGPS pose (JSON `trajx_eval::frames::SetupPose`).
        #[arg(long)]
        pose: PathBuf,
        /// The test vehicle's antenna relative to its front centre: forward, left, metres.
        #[arg(long, num_args = 2, value_names = ["FORWARD_M", "LEFT_M"], allow_negative_numbers = true)]
        antenna: Vec<f64>,
        /// Apply this de-bias profile (written by an earlier run) to its mode's trajectories.
        #[arg(long)]
        debias: Option<PathBuf>,
        /// Clock offset of the dGPS against the infrastructure, seconds
        /// (`t_infra = t_ref + offset`; default: estimated from the data).
        #[arg(long, allow_negative_numbers = true)]
        clock_offset_secs: Option<f64>,
        /// Output folder.
        #[arg(long, default_value = "out/eval")]
        out: PathBuf,
    },
    /// CLEAR MOT and IDF1 of MOTChallenge ground truth and results files.
    Mot {
        /// Ground truth (`gt.txt`).
        #[arg(long)]
        gt: PathBuf,
        /// Tracker results.
        #[arg(long)]
        test: PathBuf,
        /// Match road points (MOT 3-D columns) within this distance, metres, instead of boxes.
        #[arg(long)]
        distance_m: Option<f64>,
        /// Minimum IoU of a box match.
        #[arg(long, default_value_t = 0.5)]
        min_iou: f64,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Debug, Subcommand)]
enum CalibrateCommand {
    /// Camera intrinsics and distortion by Zhang's method from checkerboard corners (JSON:
    /// `image_width_px`, `image_height_px`, `views[].object_points`, `views[].image_points`).
    Camera {
        /// Corner file.
        #[arg(long)]
        corners: PathBuf,
        /// Calibration file to write (TOML).
        #[arg(long)]
        out: PathBuf,
    },
    /// `map_from_setup` from point pairs (CSV `x_setup,y_setup,x_map,y_map`).
    Map {
        /// Point pairs.
        #[arg(long)]
        pairs: PathBuf,
        /// Fit a scale too (similarity instead of rigid).
        #[arg(long)]
        similarity: bool,
        /// Pose file to write (JSON).
        #[arg(long)]
        out: PathBuf,
    },
    /// `road_from_image` from pixel / road point pairs, with residuals and hold-out errors.
    Homography {
        /// Point pairs (OTVision `.otrfpts`, or CSV `u_px,v_px,x,y`).
        #[arg(long)]
        pairs: PathBuf,
        /// Hold-out pairs, not used in the fit, to report calibration quality.
        #[arg(long)]
        holdout: Option<PathBuf>,
        /// RANSAC inlier threshold in road units (default: no RANSAC).
        #[arg(long)]
        ransac_threshold: Option<f64>,
        /// Output file (JSON).
        #[arg(long)]
        out: PathBuf,
    },
}

/// The tracker of `track`.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum TrackerArg {
    /// OTVision's IoU tracker.
    Iou,
    /// The camera-only fusion tracker (IoU + Kalman gate on the road).
    Fusion,
}

/// The detector of `detect` and `track --video`.
#[derive(Debug, Clone, clap::Args)]
struct DetectorArgs {
    /// ONNX model.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Class names, one per line; default: the model's own (`names` metadata, as Ultralytics
    /// exports carry it).
    #[arg(long)]
    names: Option<PathBuf>,
    /// Output layout of the model.
    #[arg(long, value_enum, default_value_t = FormatArg::Fastestdet)]
    format: FormatArg,
    /// Keep only these classes (the model's names, comma-separated); default: every class.
    #[arg(long, value_delimiter = ',')]
    classes: Option<Vec<String>>,
    /// Score threshold; default: the layout's (FastestDet 0.65, Ultralytics 0.25, Darknet 0.4).
    #[arg(long)]
    score_threshold: Option<f64>,
    /// Frame rate, Hz: of an image folder, or instead of the video container's (and of a
    /// MOTChallenge file for `track`; default 20).
    #[arg(long)]
    fps: Option<f64>,
    /// Recorded start of the first frame, UTC (`2020-01-01 00:00:00[.fff]`,
    /// `2020-01-01_00-00-00` or epoch seconds); default: from the file name
    /// (`..._FR20_2020-01-01_00-00-00.mp4`), else the container's creation time.
    #[arg(long, value_parser = trajx_log::otc::parse_start)]
    start: Option<trajx_core::Timestamp>,
}

impl DetectorArgs {
    fn options<'a>(
        &'a self,
        input: &'a Path,
    ) -> Result<trajx_daemon::detect_file::DetectOptions<'a>> {
        let model = self
            .model
            .as_deref()
            .context("detection needs a model: give --model")?;
        Ok(trajx_daemon::detect_file::DetectOptions {
            model,
            names: self.names.as_deref(),
            format: match self.format {
                FormatArg::Fastestdet => trajx_detect::OutputFormat::FastestDet,
                FormatArg::Yolov8 => trajx_detect::OutputFormat::Yolov8,
                FormatArg::Yolov5 => trajx_detect::OutputFormat::Yolov5,
                FormatArg::Darknet => trajx_detect::OutputFormat::Darknet,
            },
            classes: self.classes.clone(),
            input,
            fps: self.fps,
            start: self.start,
            score_threshold: self.score_threshold,
        })
    }
}

/// Output layout of a detection model.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum FormatArg {
    /// FastestDet.
    Fastestdet,
    /// Ultralytics YOLOv8 / YOLO11.
    Yolov8,
    /// Ultralytics YOLOv5.
    Yolov5,
    /// Darknet-style YOLOv3 exports.
    Darknet,
}

/// Formats of `export`.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum ExportFormat {
    /// highD-style `tracks.csv`, `tracksMeta.csv`, `recordingMeta.csv` and `samples.csv`.
    Csv,
    /// The Parquet trajectory dataset (trajx-dataset).
    Parquet,
}

/// Which sensors the tracker uses.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum ModeArg {
    /// Camera and radar.
    Fused,
    /// Camera only.
    Camera,
    /// Radar only.
    Radar,
}

impl From<ModeArg> for trajx_track::SensorMode {
    fn from(m: ModeArg) -> Self {
        match m {
            ModeArg::Fused => Self::Fused,
            ModeArg::Camera => Self::CameraOnly,
            ModeArg::Radar => Self::RadarOnly,
        }
    }
}

fn runtime() -> Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|e| anyhow::anyhow!("cannot start the async runtime: {e}"))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging(&cli.log, cli.color);
    match run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error_chain(&e));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes, each cause once: a cause whose text the message already holds
/// (libraries that print their source and also return it as `source()`) is left out.
fn error_chain(e: &anyhow::Error) -> String {
    let mut msg = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !msg.contains(&c) {
            msg.push_str(": ");
            msg.push_str(&c);
        }
    }
    msg
}

fn init_logging(filter: &str, color: ColorChoice) {
    use std::io::IsTerminal as _;
    let filter = tracing_subscriber::EnvFilter::try_new(filter)
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let ansi = match color {
        ColorChoice::Always => true,
        ColorChoice::Never => false,
        ColorChoice::Auto => std::io::stderr().is_terminal(),
    };
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(ansi)
        .with_writer(std::io::stderr)
        .init();
}

fn run(command: Command) -> Result<()> {
    match command {
        Command::Run {
            config,
            duration_secs,
            ready_file,
            overrides,
        } => {
            let cfg = trajx_daemon::SiteConfig::load(&config)?.with_overrides(&overrides)?;
            runtime()?.block_on(runcmd::run_until_signal(cfg, duration_secs, ready_file))
        }
        Command::Demo {
            scenario,
            speed,
            out,
            offline,
        } => {
            if !(speed.is_finite() && speed > 0.0) {
                anyhow::bail!("--speed must be a positive number, got {speed}");
            }
            runtime()?.block_on(demo::demo(&trajx_daemon::demo::DemoOptions {
                scenario,
                speed,
                out,
                offline,
            }))
        }
        Command::Replay {
            recordings,
            config,
            mode,
            keep_alive_secs,
            overrides,
            out,
        } => trajx_daemon::export::check_recordings(&recordings)
            .map_err(Into::into)
            .and_then(|()| {
                replay::replay(
                    &recordings,
                    config.as_deref(),
                    mode.into(),
                    keep_alive_secs,
                    &overrides,
                    &out,
                )
                .map(|_| ())
            }),
        Command::Sim {
            command:
                SimCommand::Config {
                    scenario,
                    out,
                    mcap_dir,
                },
        } => simcmd::write_config(&scenario, &out, &mcap_dir),
        Command::Sim {
            command:
                SimCommand::Stream {
                    scenario,
                    ready,
                    speed,
                    truth,
                },
        } => {
            if !(speed.is_finite() && speed > 0.0) {
                anyhow::bail!("--speed must be a positive number, got {speed}");
            }
            runtime()?.block_on(simcmd::stream(&scenario, &ready, speed, truth.as_deref()))
        }
        Command::Sim {
            command:
                SimCommand::Record {
                    scenario,
                    out,
                    track,
                    site_id,
                },
        } => {
            let r = trajx_daemon::sim_record::record(&scenario, &out, track, site_id)?;
            for line in r.report() {
                println!("{line}");
            }
            Ok(())
        }
        Command::Eval {
            command:
                EvalCommand::Mot {
                    gt,
                    test,
                    distance_m,
                    min_iou,
                    json,
                },
        } => tools::eval_mot(&gt, &test, distance_m, min_iou, json),
        Command::Eval {
            command:
                EvalCommand::Table {
                    recording,
                    dgps,
                    pose,
                    antenna,
                    debias,
                    clock_offset_secs,
                    out,
                },
        } => {
            let [f, l] = antenna[..] else {
                anyhow::bail!("--antenna takes two numbers")
            };
            tools::eval_table(&trajx_daemon::demo::EvalTableOptions {
                recordings: &recording,
                dgps: &dgps,
                pose: &pose,
                antenna_m: [f, l],
                debias: debias.as_deref(),
                clock_offset_secs,
                out: &out,
            })
        }
        Command::Recover { input, output } => recover(&input, &output),
        Command::Export {
            recordings,
            out,
            frame_rate_hz,
            location_id,
            speed_limit_mps,
            upper_lane_markings,
            lower_lane_markings,
            month,
            week_day,
            start_time,
            format: ExportFormat::Csv,
        } => outputs::export_csv(
            &recordings,
            &out,
            trajx_log::export::HighDConfig {
                frame_rate_hz,
                location_id: location_id.unwrap_or(1),
                speed_limit_mps,
                upper_lane_markings_m: upper_lane_markings,
                lower_lane_markings_m: lower_lane_markings,
                month,
                week_day,
                start_time,
                ..trajx_log::export::HighDConfig::default()
            },
        ),
        Command::Export {
            recordings,
            out,
            frame_rate_hz,
            format: ExportFormat::Parquet,
            ..
        } => outputs::export_parquet(&recordings, &out, frame_rate_hz),
        Command::Plot { recordings, out } => outputs::plot(&recordings, &out),
        Command::Transform {
            homography,
            pairs,
            input,
            out,
            reverse,
        } => tools::transform(
            homography.as_deref(),
            pairs.as_deref(),
            &input,
            &out,
            reverse,
        ),
        Command::Calibrate {
            command: CalibrateCommand::Camera { corners, out },
        } => tools::calibrate_camera(&corners, &out),
        Command::Calibrate {
            command:
                CalibrateCommand::Map {
                    pairs,
                    similarity,
                    out,
                },
        } => tools::calibrate_map(&pairs, similarity, &out),
        Command::Calibrate {
            command:
                CalibrateCommand::Homography {
                    pairs,
                    holdout,
                    ransac_threshold,
                    out,
                },
        } => tools::calibrate_homography(&pairs, holdout.as_deref(), ransac_threshold, &out),
        Command::Track {
            input,
            video,
            detector,
            sigma_l,
            sigma_h,
            sigma_iou,
            t_min,
            t_miss_max,
            tracker,
            pairs,
            out,
        } => {
            let cfg = trajx_track::IouConfig {
                sigma_l,
                sigma_h,
                sigma_iou,
                t_min,
                t_miss_max,
            };
            let input = match (&video, &input) {
                (Some(v), _) => trackcmd::TrackInput::Video(detector.options(v)?),
                (None, Some(f)) => trackcmd::TrackInput::File(f),
                (None, None) => anyhow::bail!("give a detection file or --video"),
            };
            let tracker = match tracker {
                TrackerArg::Iou => trajx_daemon::track_file::TrackerKind::Iou,
                TrackerArg::Fusion => trajx_daemon::track_file::TrackerKind::Fusion,
            };
            trackcmd::track(&input, detector.fps, cfg, tracker, pairs.as_deref(), &out)
        }
        Command::Detect {
            input,
            detector,
            sensor,
            out,
        } => detectcmd::detect(&detector.options(&input)?, sensor, &out),
        Command::CheckConfig { config, overrides } => {
            let cfg = trajx_daemon::SiteConfig::load(&config)?.with_overrides(&overrides)?;
            let r = cfg.check()?;
            println!(
                "{}: ok ({} radar(s), {} camera(s), keep-alive {} s); {r}",
                config.display(),
                cfg.radar.len(),
                cfg.camera.len(),
                cfg.tracker.keep_alive_secs
            );
            Ok(())
        }
    }
}

/// `trajx-rs recover`: what was kept and lost, on standard output.
fn recover(input: &Path, output: &Path) -> Result<()> {
    let s = trajx_log::recover(input, output).with_context(|| {
        format!(
            "cannot recover {} into {}",
            input.display(),
            output.display()
        )
    })?;
    for line in s.report() {
        println!("{line}");
    }
    Ok(())
}
