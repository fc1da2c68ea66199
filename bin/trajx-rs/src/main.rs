//! `trajx-rs`: the daemon and its subcommands. It composes the trajx libraries and holds no
//! algorithm of its own.

mod config;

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
    /// Validate a site configuration without starting anything.
    CheckConfig {
        /// The site configuration (TOML).
        #[arg(long)]
        config: PathBuf,
    },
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
