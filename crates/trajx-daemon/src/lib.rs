//! The trajx-rs daemon as a library: the site configuration ([`SiteConfig`], `--set`
//! overrides, validation), the pipeline of a site ([`build_pipeline`]), the live run with its
//! sensor tasks and supervisor ([`run`], after mini-redis: configuration, a
//! [`CancellationToken`](tokio_util::sync::CancellationToken) and a ready channel in, a
//! [`RunSummary`] out), the offline run behind `replay` ([`offline::run_offline`]), and the one
//! mapping from pipeline output to log records that both call ([`log_record`]).
//!
//! Every fallible function returns its module's error type, an enum whose variants carry the
//! evidence (file, key path, value, the underlying error): [`config::ConfigError`],
//! [`check::CheckError`], [`site::SiteError`], [`RunError`], [`offline::OfflineError`],
//! [`camera::FramesError`], [`sim::SimInputError`], and those of the file tools
//! ([`export::ExportError`], [`demo::DemoError`], ...). A message holds its cause's text, so
//! printing the error prints the whole story.
//!
//! Embedding the daemon: load a site, run it until the token is cancelled (a signal, a
//! deadline, the end of every file source), read what it did.
//!
//! ```no_run
//! use std::path::Path;
//! use tokio_util::sync::CancellationToken;
//!
//! # async fn example() -> Result<(), Box<dyn std::error::Error>> {
//! let cfg = trajx_daemon::SiteConfig::load(Path::new("site.toml"))?;
//! let stop = CancellationToken::new();
//! let (ready_tx, ready_rx) = tokio::sync::oneshot::channel();
//! let daemon = tokio::spawn(trajx_daemon::run(cfg, stop.clone(), Some(ready_tx)));
//! let ready = ready_rx.await?; // every sensor listens: `ready.radars`, `ready.cameras`
//! println!("radars on {:?}", ready.radars);
//! stop.cancel();
//! let summary = daemon.await??;
//! println!("{} trajectories in {:?}", summary.stats.trajectories, summary.files);
//! # Ok(())
//! # }
//! ```

pub mod camera;
pub mod check;
pub mod config;
pub mod daemon;
pub mod demo;
pub mod detect_file;
pub mod export;
pub mod foxglove_ws;
pub mod offline;
pub mod ready_file;
pub mod record;
pub mod shutdown;
pub mod sim;
pub mod sim_record;
pub mod site;
pub mod track_file;

pub use config::SiteConfig;
pub use daemon::{Ready, RunError, RunSummary, UnfinishedRecording, run};
pub use record::{Mapped, log_record};
pub use site::build_pipeline;
