//! Evaluation of trajx-rs trajectories against ground truth (paper IV and V).
//!
//! * [`gnss`]: dGPS ground truth from NMEA logs (GGA, RMC, GLL, VTG, HDT, GST, ZDA, PASHR) and
//!   plain CSV, tolerant of checksum errors, gaps and garbage, all counted.
//! * [`frames`]: WGS84 -> ECEF -> ENU -> Setup from the setup's dGPS pose, and the antenna
//!   offset moved to the track reference point (front centre) with the vehicle's heading.
//! * [`eval`]: the error of `x, y, vx, vy, heading` against reference distance for every run
//!   (eq. 1), its mean and standard deviation over runs (eqs. 2-3), the paper's Table I for
//!   camera-only, radar-only and fused tracks, automatic association of the test vehicle's
//!   track, and a clock-offset estimate.
//! * [`debias`]: a bias profile against distance as a JSON file, applied to trajectories.
//! * [`plots`]: the paper's Figs. 5-7 as PNG and SVG.
//! * [`mot`]: CLEAR MOT and identity metrics (MOTA, MOTP, IDF1, ...) equal to py-motmetrics',
//!   and HOTA equal to TrackEval's, with box-IoU or road-point distance matching and
//!   MOTChallenge input; its optimal assignment ([`assign`]) is our own: the grader shares no
//!   code with the tracker.
//! * [`synth`]: a synthetic version of the paper's experiment with known errors.
//!
//! ```
//! use trajx_eval::eval::{self, EvalConfig, Mode, Quantity};
//! use trajx_eval::synth::{SynthConfig, synthetic_runs};
//!
//! let cfg = SynthConfig::default();
//! let runs: Vec<_> = synthetic_runs(3, 7, &cfg).into_iter().map(|r| r.input).collect();
//! let report = eval::evaluate(&runs, &EvalConfig {
//!     clock_offset_secs: cfg.clock_offset_secs,
//!     ..EvalConfig::default()
//! })
//! .unwrap();
//! let cell = report.cell(Mode::Fused, Quantity::Y).unwrap();
//! assert!(cell.mean_bias.abs() < 0.2 && cell.mean_std < 0.3);
//! assert!(report.to_markdown().contains("| y [m] |"));
//! ```
//!
//! For the daemon: [`RunInput::from_gnss_file`] builds a run from a dGPS log,
//! [`evaluate`] gives the [`EvalReport`], and [`EvalReport::write_outputs`] writes Table I
//! (Markdown), the full report (JSON), one de-bias file per mode and the figures.

pub mod assign;
pub mod debias;
pub mod eval;
pub mod frames;
pub mod gnss;
pub mod mot;
pub mod plots;
pub mod reference;
pub mod synth;

pub use eval::{EvalConfig, EvalError, EvalReport, Mode, Quantity, RunInput, evaluate};
pub use reference::{ReferenceSample, ReferenceTrack};
