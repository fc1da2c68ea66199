//! The trajx-rs daemon as a library: the site configuration ([`SiteConfig`], `--set`
//! overrides, validation), the pipeline of a site ([`build_pipeline`]), the live run with its
//! sensor tasks and supervisor ([`run`], after mini-redis: configuration, a
//! [`CancellationToken`](tokio_util::sync::CancellationToken) and a ready channel in, a
//! [`RunSummary`] out), the offline run behind `replay` ([`offline::run_offline`]), and the one
//! mapping from pipeline output to log records that both call ([`log_record`]).

pub mod camera;
pub mod config;
pub mod daemon;
pub mod offline;
pub mod record;
pub mod shutdown;
pub mod sim;
pub mod site;

pub use config::SiteConfig;
pub use daemon::{Ready, RunSummary, run};
pub use record::{Mapped, log_record};
pub use site::build_pipeline;
