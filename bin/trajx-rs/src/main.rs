//! `trajx-rs`: the daemon and its subcommands. It composes the trajx libraries and holds no
//! algorithm of its own.

mod config;
mod daemon;
mod demo;
mod replay;
mod shutdown;
mod simcmd;
mod site;

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand};

/// Naturalistic vehicle trajectories from roadside camera and radar.
#[derive(Debug, Parser)]
#[command(name = "trajx-rs", version, about, long_about = None)]
struct Cli {
    /// Log filter (tracing `EnvFilter` syntax), e.g. `info`, `trajx_track=debug`.
    #[arg(long, global = true, default_value = "info", env = "TRAJX_LOG")]
    log: String,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the daemon on a site: sensors, tracker, MCAP recording, until SIGINT / SIGTERM.
    Run {
        /// The site configuration (TOML).
        #[arg(long)]
        config: PathBuf,
        /// Stop by itself after this many seconds (default: run until a signal).
        #[arg(long)]
        duration_secs: Option<f64>,
        /// Once the sensors are bound, write their addresses here as JSON (for tools and tests
        /// that start the daemon with port 0).
        #[arg(long)]
        ready_file: Option<PathBuf>,
    },
    /// Run the simulator's highway-merge scene as live sensors on loopback through the daemon,
    /// then print vehicles, trajectories and accuracy against the simulator's ground truth.
    Demo {
        /// Scenario file (TOML).
        #[arg(long, default_value = "fixtures/scenarios/merge_short.toml")]
        scenario: PathBuf,
        /// Simulated seconds per wall-clock second.
        #[arg(long, default_value_t = 8.0)]
        speed: f64,
        /// Output folder (recording, configuration, table, plots).
        #[arg(long, default_value = "out/demo")]
        out: PathBuf,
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
        /// Output folder of the new recording.
        #[arg(long, default_value = "out/replay")]
        out: PathBuf,
    },
    /// The simulator as a tool: site configurations and live streams of simulated scenes.
    Sim {
        #[command(subcommand)]
        command: SimCommand,
    },
    /// Validate a site configuration without starting anything.
    CheckConfig {
        /// The site configuration (TOML).
        #[arg(long)]
        config: PathBuf,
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
        #[arg(long, default_value_t = 1.0)]
        speed: f64,
        /// Write the ground truth (JSON) here.
        #[arg(long)]
        truth: Option<PathBuf>,
    },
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
    init_logging(&cli.log);
    match run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn init_logging(filter: &str) {
    let filter = tracing_subscriber::EnvFilter::try_new(filter)
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
}

fn run(command: Command) -> Result<()> {
    match command {
        Command::Run {
            config,
            duration_secs,
            ready_file,
        } => {
            let cfg = config::SiteConfig::load(&config)?;
            runtime()?.block_on(daemon::run_until_signal(cfg, duration_secs, ready_file))
        }
        Command::Demo {
            scenario,
            speed,
            out,
        } => {
            if !(speed.is_finite() && speed > 0.0) {
                anyhow::bail!("--speed must be a positive number, got {speed}");
            }
            runtime()?.block_on(demo::demo(&demo::DemoOptions {
                scenario,
                speed,
                out,
            }))
        }
        Command::Replay {
            recordings,
            config,
            mode,
            keep_alive_secs,
            out,
        } => replay::replay(
            &recordings,
            config.as_deref(),
            mode.into(),
            keep_alive_secs,
            &out,
        )
        .map(|_| ()),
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
        Command::CheckConfig { config } => {
            let cfg = config::SiteConfig::load(&config)?;
            println!(
                "{}: ok ({} radar(s), {} camera(s), keep-alive {} s)",
                config.display(),
                cfg.radar.len(),
                cfg.camera.len(),
                cfg.tracker.keep_alive_secs
            );
            Ok(())
        }
    }
}
