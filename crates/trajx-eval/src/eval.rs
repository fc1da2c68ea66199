//! Error against reference distance (paper IV, eqs. 1-3) and the paper's Table I.
//!
//! For each run `i` and each reference distance `d` of the grid (default 35 m to 135 m in 1 m
//! steps) the reference is taken where its front centre first reaches the range `d` from the
//! Setup origin ([`ReferenceTrack::at_range`]), at reference time `t_d`. The measured track is
//! linearly interpolated to `t_d + clock_offset_secs` (the infrastructure clock), and the error
//! is, as eq. 1, reference minus measurement:
//!
//! `p_er(d, i) = p_ref(d, i) - p_me(i)(t_d)`, `p` in `x, y, vx, vy, heading`,
//!
//! heading wrapped to `(-180, 180]` degrees. Eq. 2 is the mean over the runs that cover `d`,
//! eq. 3 the population standard deviation (`1/N`) over them. Table I is the mean of both over
//! the grid (distances no run covers are skipped and counted).
//!
//! **Association.** The paper picked the test vehicle's track by hand. Here, per run and mode,
//! every candidate trajectory in the Setup frame (others are ignored and noted) is compared with
//! the reference on the grid: its mean position
//! distance and its coverage (share of grid distances it spans in time). Candidates within
//! [`AssociationConfig::max_mean_distance_m`] and [`AssociationConfig::min_coverage`] are
//! admissible; the closest wins. Admissible candidates that do not overlap it in time are joined
//! to it as fragments of the same vehicle (a track lost and re-found); any other admissible
//! candidate within [`AssociationConfig::ambiguity_margin_m`] of it makes the association
//! ambiguous (reported, and the closest is still used).
//!
//! **Clock offset.** Either fixed ([`EvalConfig::clock_offset_secs`]) or estimated
//! ([`EvalConfig::clock_search`]): the offset that, over all runs of one mode, minimises the mean
//! squared position error after removing each run's own mean error (by default found as the
//! offset that leaves the demeaned errors uncorrelated with the reference velocity, see
//! [`ClockMethod`]). Removing the mean keeps a
//! constant bias from being mistaken for a time shift; with accelerating runs the two are
//! separable (at constant speed they are not: see [`ClockEstimate::std_error_secs`]).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use trajx_core::{Timestamp, TrackId, Trajectory, TrajectoryFrame};

use crate::reference::{ReferenceSample, ReferenceTrack, wrap_pi};

/// Which tracker output is evaluated: the three columns of Table I.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Camera-only tracks.
    Camera,
    /// Radar-only tracks.
    Radar,
    /// Fused camera and radar tracks.
    Fused,
}

impl std::str::FromStr for Mode {
    type Err = String;

    /// `camera`, `radar` or `fused` (case-insensitive).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "camera" => Ok(Self::Camera),
            "radar" => Ok(Self::Radar),
            "fused" => Ok(Self::Fused),
            other => Err(format!(
                "unknown mode {other:?}: expected camera, radar or fused"
            )),
        }
    }
}

impl Mode {
    /// All modes, in Table I order.
    pub const ALL: [Self; 3] = [Self::Camera, Self::Radar, Self::Fused];

    /// Column title.
    #[must_use]
    pub const fn title(self) -> &'static str {
        match self {
            Self::Camera => "Camera",
            Self::Radar => "Radar",
            Self::Fused => "Fused",
        }
    }
}

/// The evaluated quantities (rows of Table I).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    /// Position `x`, metres.
    X,
    /// Position `y`, metres.
    Y,
    /// Velocity `vx`, m/s.
    Vx,
    /// Velocity `vy`, m/s.
    Vy,
    /// Heading, degrees.
    Heading,
}

impl Quantity {
    /// All quantities, in Table I order.
    pub const ALL: [Self; 5] = [Self::X, Self::Y, Self::Vx, Self::Vy, Self::Heading];

    /// Index into [`Quantity::ALL`] and into [`Errors`] arrays.
    #[must_use]
    pub const fn index(self) -> usize {
        self as usize
    }

    /// Row title with unit, as in Table I.
    #[must_use]
    pub const fn title(self) -> &'static str {
        match self {
            Self::X => "x [m]",
            Self::Y => "y [m]",
            Self::Vx => "vx [m/s]",
            Self::Vy => "vy [m/s]",
            Self::Heading => "heading [deg]",
        }
    }

    /// Short name (used in file names and JSON).
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::X => "x",
            Self::Y => "y",
            Self::Vx => "vx",
            Self::Vy => "vy",
            Self::Heading => "heading",
        }
    }
}

/// Errors of `[x_m, y_m, vx_mps, vy_mps, heading_deg]`, reference minus measurement.
pub type Errors = [f64; 5];

/// Evaluation failures (bad configuration; data problems are reported, not fatal).
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// A distance grid that is empty or not finite.
    #[error("distance grid {d_min_m} m .. {d_max_m} m step {d_step_m} m is not usable")]
    BadGrid {
        /// Start, metres.
        d_min_m: f64,
        /// End, metres.
        d_max_m: f64,
        /// Step, metres.
        d_step_m: f64,
    },
    /// No runs were given.
    #[error("no runs to evaluate")]
    NoRuns,
    /// A reference could not be built from its dGPS log.
    #[error("run {run}: {source}")]
    Reference {
        /// The run.
        run: String,
        /// The cause.
        source: crate::frames::FrameError,
    },
    /// Writing an output failed.
    #[error("cannot write {path}: {detail}")]
    Write {
        /// The file.
        path: std::path::PathBuf,
        /// What went wrong.
        detail: String,
    },
}

/// Association gates (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct AssociationConfig {
    /// Largest mean position distance between a candidate and the reference, metres.
    /// Default 3.0 (a lane width; Table I errors are tenths of a metre).
    pub max_mean_distance_m: f64,
    /// Smallest share of the grid a candidate must cover. Default 0.3.
    pub min_coverage: f64,
    /// Another admissible candidate within this many metres of the best mean distance makes the
    /// association ambiguous. Default 1.0.
    pub ambiguity_margin_m: f64,
    /// Join fragments: admissible candidates whose time spans do not overlap the chosen track
    /// (or each other) are taken as further pieces of the test vehicle's track (a tracker that
    /// lost and re-found it), not as rivals. Default true.
    pub join_fragments: bool,
}

impl Default for AssociationConfig {
    fn default() -> Self {
        Self {
            max_mean_distance_m: 3.0,
            min_coverage: 0.3,
            ambiguity_margin_m: 1.0,
            join_fragments: true,
        }
    }
}

/// How the clock offset is estimated.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ClockMethod {
    /// Gauss-Newton on the linearised error model `e(d) = b_run - v_ref(d) * (offset - true)`:
    /// starting from the best grid point, the offset is moved by the least-squares slope of the
    /// run-demeaned position errors against the run-demeaned reference velocities until it
    /// settles. Uses the noise-free reference velocity, so measurement noise does not steer it
    /// (default).
    #[default]
    Regression,
    /// The offset minimising the objective itself (grid, then golden section). With noisy
    /// measurements the objective is wiggly at the scale of the sample period and this finds the
    /// deepest wiggle.
    MinimiseSpread,
}

/// Search for the clock offset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ClockSearch {
    /// Search `[-max_abs_secs, max_abs_secs]`. Default 0.5 s (NTP over the Internet is good to
    /// tens of milliseconds, paper IV).
    pub max_abs_secs: f64,
    /// Coarse grid step before the golden-section refinement, seconds. Default 0.01.
    pub grid_step_secs: f64,
    /// Mode whose tracks define the objective; when it has none, the first mode that does.
    /// Default fused.
    pub mode: Mode,
    /// Estimator. Default [`ClockMethod::Regression`].
    pub method: ClockMethod,
}

impl Default for ClockSearch {
    fn default() -> Self {
        Self {
            max_abs_secs: 0.5,
            grid_step_secs: 0.01,
            mode: Mode::Fused,
            method: ClockMethod::Regression,
        }
    }
}

/// Evaluation settings (paper defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct EvalConfig {
    /// First reference distance, metres. Default 35 (paper: the vehicle stops being fully
    /// visible just under 35 m).
    pub d_min_m: f64,
    /// Last reference distance, metres. Default 135 (visible from just over 135 m).
    pub d_max_m: f64,
    /// Grid step, metres. Default 1.
    pub d_step_m: f64,
    /// Offset added to reference times to get infrastructure times, seconds
    /// (`t_infra = t_ref + offset`). Default 0. Ignored when [`EvalConfig::clock_search`] is
    /// set.
    pub clock_offset_secs: f64,
    /// Estimate the clock offset from the data instead. Default none.
    pub clock_search: Option<ClockSearch>,
    /// Association gates.
    pub association: AssociationConfig,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            d_min_m: 35.0,
            d_max_m: 135.0,
            d_step_m: 1.0,
            clock_offset_secs: 0.0,
            clock_search: None,
            association: AssociationConfig::default(),
        }
    }
}

impl EvalConfig {
    /// The distance grid, metres.
    ///
    /// # Errors
    /// [`EvalError::BadGrid`] when empty or not finite.
    pub fn grid(&self) -> Result<Vec<f64>, EvalError> {
        let bad = || EvalError::BadGrid {
            d_min_m: self.d_min_m,
            d_max_m: self.d_max_m,
            d_step_m: self.d_step_m,
        };
        if !(self.d_min_m.is_finite() && self.d_max_m.is_finite() && self.d_step_m > 0.0)
            || self.d_max_m < self.d_min_m
        {
            return Err(bad());
        }
        let n = ((self.d_max_m - self.d_min_m) / self.d_step_m + 1e-9).floor();
        if n > 1e6 {
            return Err(bad());
        }
        let n = n as usize;
        Ok((0..=n)
            .map(|k| self.d_min_m + k as f64 * self.d_step_m)
            .collect())
    }
}

/// Where the reference of a run comes from.
#[expect(
    clippy::large_enum_variant,
    reason = "one value per run, built once: the size difference between the variants does not matter"
)]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ReferenceInput {
    /// Already in the Setup frame, front centre, reference clock.
    Setup {
        /// The track.
        track: ReferenceTrack,
    },
    /// A dGPS log plus the setup's pose and the vehicle's antenna offset.
    Gnss {
        /// The decoded log.
        log: crate::gnss::GnssLog,
        /// The Setup frame's pose on the globe.
        pose: crate::frames::SetupPose,
        /// Where the antenna sits on the vehicle.
        antenna: crate::frames::AntennaOffset,
    },
}

/// One run: the reference and the candidate trajectories of each mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInput {
    /// A name for reports and plots.
    pub name: String,
    /// The reference.
    pub reference: ReferenceInput,
    /// All trajectories of the run per mode (the test vehicle's is found by association).
    pub tracks: BTreeMap<Mode, Vec<Trajectory>>,
}

/// One candidate's fit to the reference.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// The trajectory.
    pub track_id: TrackId,
    /// Mean position distance over the covered grid, metres.
    pub mean_distance_m: f64,
    /// Share of the grid covered.
    pub coverage: f64,
}

/// The association of one run and mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Association {
    /// The chosen trajectory, if any candidate was admissible.
    pub chosen: Option<Candidate>,
    /// Further pieces of the vehicle's track joined to the chosen one (see
    /// [`AssociationConfig::join_fragments`]).
    #[serde(default)]
    pub fragments: Vec<Candidate>,
    /// Other admissible candidates (overlapping the chosen track in time), closest first.
    pub others: Vec<Candidate>,
    /// True when another admissible candidate is within the ambiguity margin.
    pub ambiguous: bool,
    /// Trajectories considered.
    pub considered: usize,
}

/// One run's errors for one mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunModeResult {
    /// The association.
    pub association: Association,
    /// Per grid distance: the reference there (None if the reference never reaches it).
    pub reference: Vec<Option<ReferenceSample>>,
    /// Per grid distance: the interpolated measurement (Setup frame), if covered.
    pub measured: Vec<Option<ReferenceSample>>,
    /// Per grid distance: the errors, if covered.
    pub errors: Vec<Option<Errors>>,
}

/// One run's results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunReport {
    /// Run name.
    pub name: String,
    /// Per mode.
    pub modes: BTreeMap<Mode, RunModeResult>,
}

/// Mean and standard deviation of one quantity against distance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Profile {
    /// Eq. 2 per grid distance (None where no run covers it).
    pub mean: Vec<Option<f64>>,
    /// Eq. 3 per grid distance.
    pub std: Vec<Option<f64>>,
    /// Runs contributing per grid distance.
    pub n: Vec<usize>,
}

/// A Table I cell: the means over the grid of bias and standard deviation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TableCell {
    /// Mean of eq. 2 over the grid.
    pub mean_bias: f64,
    /// Mean of eq. 3 over the grid.
    pub mean_std: f64,
    /// Grid distances with data.
    pub distances_used: usize,
}

/// Aggregates of one mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeReport {
    /// Per quantity (Table I order).
    pub profiles: Vec<Profile>,
    /// Per quantity; None when no distance has data.
    pub table: Vec<Option<TableCell>>,
    /// Runs whose test vehicle was found.
    pub runs_associated: usize,
}

/// The estimated clock offset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClockEstimate {
    /// Offset, seconds (`t_infra = t_ref + offset`).
    pub offset_secs: f64,
    /// The objective there, square metres.
    pub objective_m2: f64,
    /// The objective at zero offset, square metres.
    pub objective_at_zero_m2: f64,
    /// Standard error of the offset: the jackknife over runs (leave one run out), which keeps
    /// the time correlation of each run's errors; with fewer than three runs the per-sample
    /// regression error (residual spread over the spread of the reference velocities). `None`
    /// when the velocities do not vary (unobservable).
    pub std_error_secs: Option<f64>,
    /// Mode used.
    pub mode: Mode,
}

/// Everything the evaluation found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    /// The configuration used.
    pub config: EvalConfig,
    /// The grid, metres.
    pub distances_m: Vec<f64>,
    /// Clock offset used, seconds.
    pub clock_offset_secs: f64,
    /// The estimate, when searched.
    pub clock_estimate: Option<ClockEstimate>,
    /// Per run.
    pub runs: Vec<RunReport>,
    /// Per mode (only modes some run has tracks for).
    pub modes: BTreeMap<Mode, ModeReport>,
    /// Human-readable notes: ambiguities, runs without association, uncovered distances.
    pub notes: Vec<String>,
}

/// Per-run prepared reference: the samples at the grid distances.
struct Prepared<'a> {
    name: &'a str,
    at_d: Vec<Option<ReferenceSample>>,
    tracks: &'a BTreeMap<Mode, Vec<Trajectory>>,
}

fn measured_at(tr: &Trajectory, t: Timestamp) -> Option<ReferenceSample> {
    let p = tr.interpolate(t)?;
    Some(ReferenceSample {
        t,
        position_m: p.position_m,
        velocity_mps: p.velocity_mps,
        heading_rad: p.heading_rad,
    })
}

fn error_of(r: &ReferenceSample, m: &ReferenceSample) -> Errors {
    [
        r.position_m[0] - m.position_m[0],
        r.position_m[1] - m.position_m[1],
        r.velocity_mps[0] - m.velocity_mps[0],
        r.velocity_mps[1] - m.velocity_mps[1],
        wrap_pi(r.heading_rad - m.heading_rad).to_degrees(),
    ]
}

/// Fit of one candidate (mean distance, coverage) at a clock offset.
fn fit(at_d: &[Option<ReferenceSample>], tr: &Trajectory, offset_ns: i64) -> (f64, f64, usize) {
    let mut sum = 0.0;
    let mut n = 0usize;
    for r in at_d.iter().flatten() {
        if let Some(m) = measured_at(tr, r.t.add_nanos(offset_ns)) {
            sum += (r.position_m[0] - m.position_m[0]).hypot(r.position_m[1] - m.position_m[1]);
            n += 1;
        }
    }
    let total = at_d.iter().flatten().count();
    let cov = if total == 0 {
        0.0
    } else {
        n as f64 / total as f64
    };
    let mean = if n == 0 {
        f64::INFINITY
    } else {
        sum / n as f64
    };
    (mean, cov, n)
}

/// The association and the indices of the chosen track and its fragments (best first).
fn associate(
    at_d: &[Option<ReferenceSample>],
    tracks: &[Trajectory],
    offset_ns: i64,
    cfg: &AssociationConfig,
) -> (Association, Vec<usize>) {
    let mut adm: Vec<(usize, Candidate)> = tracks
        .iter()
        .enumerate()
        .filter(|(_, tr)| tr.frame == TrajectoryFrame::Setup)
        .filter_map(|(i, tr)| {
            let (mean, cov, _) = fit(at_d, tr, offset_ns);
            (mean <= cfg.max_mean_distance_m && cov >= cfg.min_coverage).then_some((
                i,
                Candidate {
                    track_id: tr.track_id,
                    mean_distance_m: mean,
                    coverage: cov,
                },
            ))
        })
        .collect();
    adm.sort_by(|a, b| a.1.mean_distance_m.total_cmp(&b.1.mean_distance_m));
    let mut it = adm.into_iter();
    let Some((best_i, best)) = it.next() else {
        return (
            Association {
                chosen: None,
                fragments: Vec::new(),
                others: Vec::new(),
                ambiguous: false,
                considered: tracks.len(),
            },
            Vec::new(),
        );
    };
    let span = |i: usize| tracks[i].start().zip(tracks[i].end());
    let mut chosen = vec![best_i];
    let mut fragments = Vec::new();
    let mut others = Vec::new();
    for (i, c) in it {
        let disjoint = span(i).is_some_and(|(a0, a1)| {
            chosen
                .iter()
                .all(|&k| span(k).is_some_and(|(b0, b1)| a1 < b0 || b1 < a0))
        });
        if cfg.join_fragments && disjoint {
            chosen.push(i);
            fragments.push(c);
        } else {
            others.push(c);
        }
    }
    let ambiguous = others
        .iter()
        .any(|c| c.mean_distance_m <= best.mean_distance_m + cfg.ambiguity_margin_m);
    (
        Association {
            chosen: Some(best),
            fragments,
            others,
            ambiguous,
            considered: tracks.len(),
        },
        chosen,
    )
}

/// Clock objective: mean squared position error about each run's mean, over all runs.
fn clock_objective(chosen: &[(&[Option<ReferenceSample>], &Trajectory)], offset_secs: f64) -> f64 {
    let off = (offset_secs * 1e9).round() as i64;
    let mut total = 0.0;
    let mut n_total = 0usize;
    for (at_d, tr) in chosen {
        let errs: Vec<[f64; 2]> = at_d
            .iter()
            .flatten()
            .filter_map(|r| {
                measured_at(tr, r.t.add_nanos(off)).map(|m| {
                    [
                        r.position_m[0] - m.position_m[0],
                        r.position_m[1] - m.position_m[1],
                    ]
                })
            })
            .collect();
        if errs.is_empty() {
            continue;
        }
        let k = errs.len() as f64;
        let mx = errs.iter().map(|e| e[0]).sum::<f64>() / k;
        let my = errs.iter().map(|e| e[1]).sum::<f64>() / k;
        total += errs
            .iter()
            .map(|e| (e[0] - mx).powi(2) + (e[1] - my).powi(2))
            .sum::<f64>();
        n_total += errs.len();
    }
    if n_total == 0 {
        f64::INFINITY
    } else {
        total / n_total as f64
    }
}

/// Per run, the demeaned `(position error, reference velocity)` pairs at `offset_secs`.
type Centred = Vec<([f64; 2], [f64; 2])>;

fn centred_pairs(
    chosen: &[(&[Option<ReferenceSample>], &Trajectory)],
    offset_secs: f64,
) -> Vec<Centred> {
    let off = (offset_secs * 1e9).round() as i64;
    chosen
        .iter()
        .filter_map(|(at_d, tr)| {
            let pairs: Centred = at_d
                .iter()
                .flatten()
                .filter_map(|r| {
                    measured_at(tr, r.t.add_nanos(off)).map(|m| {
                        (
                            [
                                r.position_m[0] - m.position_m[0],
                                r.position_m[1] - m.position_m[1],
                            ],
                            r.velocity_mps,
                        )
                    })
                })
                .collect();
            if pairs.len() < 2 {
                return None;
            }
            let k = pairs.len() as f64;
            let mut m = [0.0; 4];
            for (e, v) in &pairs {
                m[0] += e[0] / k;
                m[1] += e[1] / k;
                m[2] += v[0] / k;
                m[3] += v[1] / k;
            }
            Some(
                pairs
                    .into_iter()
                    .map(|(e, v)| ([e[0] - m[0], e[1] - m[1]], [v[0] - m[2], v[1] - m[3]]))
                    .collect(),
            )
        })
        .collect()
}

/// Least-squares slope of the run-demeaned position errors against the run-demeaned reference
/// velocities at clock offset `offset_secs`: the correction that makes them uncorrelated.
fn regression_step(
    chosen: &[(&[Option<ReferenceSample>], &Trajectory)],
    offset_secs: f64,
) -> Option<f64> {
    let (mut num, mut den) = (0.0, 0.0);
    for run in centred_pairs(chosen, offset_secs) {
        for (e, v) in run {
            num += e[0] * v[0] + e[1] * v[1];
            den += v[0] * v[0] + v[1] * v[1];
        }
    }
    (den > 1e-12).then(|| num / den)
}

/// The regression estimate: iterates [`regression_step`] from `x0` (at most 50 steps, within
/// `+-max`).
fn regress_from(chosen: &[(&[Option<ReferenceSample>], &Trajectory)], x0: f64, max: f64) -> f64 {
    let mut x = x0;
    for _ in 0..50 {
        let Some(step) = regression_step(chosen, x) else {
            break;
        };
        let next = (x + step).clamp(-max, max);
        let done = (next - x).abs() < 1e-10;
        x = next;
        if done {
            break;
        }
    }
    x
}

/// Standard error of a clock estimate: the jackknife over runs (each run left out in turn, the
/// estimate `estimate` repeated on the rest: `sqrt((n - 1) / n * sum (x_i - mean)^2)`). Each
/// run's errors are correlated in time (the dGPS error wanders over seconds, a track's error
/// too), so a per-sample standard error that takes the ~100 samples of a run as independent
/// understates the uncertainty many times over: on the simulator's paper experiment it
/// claimed about 2 ms while the estimates of six seeds spread by about 18 ms. Runs are
/// independent, so leaving out whole runs keeps that correlation. With fewer than three runs
/// the per-sample regression error is reported instead.
fn jackknife_std_error(
    chosen: &[(&[Option<ReferenceSample>], &Trajectory)],
    offset_secs: f64,
    estimate: impl Fn(&[(&[Option<ReferenceSample>], &Trajectory)]) -> f64,
) -> Option<f64> {
    if chosen.len() < 3 {
        return regression_std_error(chosen, offset_secs);
    }
    // Unobservable (no velocity variation) stays unobservable.
    regression_std_error(chosen, offset_secs)?;
    let leave_out: Vec<f64> = (0..chosen.len())
        .map(|i| {
            let rest: Vec<_> = chosen
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != i)
                .map(|(_, c)| *c)
                .collect();
            estimate(&rest)
        })
        .collect();
    let n = leave_out.len() as f64;
    let mean = leave_out.iter().sum::<f64>() / n;
    let ss = leave_out.iter().map(|x| (x - mean).powi(2)).sum::<f64>();
    Some(((n - 1.0) / n * ss).sqrt())
}

/// Per-sample standard error of the regression estimate at `offset_secs` (samples taken as
/// independent).
fn regression_std_error(
    chosen: &[(&[Option<ReferenceSample>], &Trajectory)],
    offset_secs: f64,
) -> Option<f64> {
    let (mut den, mut sq, mut n, mut groups) = (0.0, 0.0, 0usize, 0usize);
    for run in centred_pairs(chosen, offset_secs) {
        n += 2 * run.len();
        groups += 2;
        for (e, v) in run {
            den += v[0] * v[0] + v[1] * v[1];
            sq += e[0] * e[0] + e[1] * e[1];
        }
    }
    let dof = n.checked_sub(groups + 1).filter(|&d| d > 0)?;
    let sigma2 = sq / dof as f64;
    (den > 1e-12).then(|| (sigma2 / den).sqrt())
}

fn estimate_clock(
    chosen: &[(&[Option<ReferenceSample>], &Trajectory)],
    search: &ClockSearch,
    mode: Mode,
) -> ClockEstimate {
    let f = |x: f64| clock_objective(chosen, x);
    let max = if search.max_abs_secs.is_finite() {
        search.max_abs_secs.abs()
    } else {
        0.0
    };
    // At most 20 001 grid points, whatever the configuration.
    let step = search.grid_step_secs.max(1e-6).max(max / 10_000.0);
    let n = (max / step).ceil() as i64;
    let mut best = (0.0, f(0.0));
    for k in -n..=n {
        let x = (k as f64 * step).clamp(-max, max);
        let v = f(x);
        if v < best.1 {
            best = (x, v);
        }
    }
    if search.method == ClockMethod::Regression {
        let x = regress_from(chosen, best.0, max);
        return ClockEstimate {
            offset_secs: x,
            objective_m2: f(x),
            objective_at_zero_m2: f(0.0),
            std_error_secs: jackknife_std_error(chosen, x, |rest| regress_from(rest, x, max)),
            mode,
        };
    }
    // Golden-section refinement in the bracket around the best grid point.
    let (mut a, mut b) = ((best.0 - step).max(-max), (best.0 + step).min(max));
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let mut c = b - g * (b - a);
    let mut d = a + g * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..200 {
        if (b - a).abs() < 1e-10 {
            break;
        }
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = f(d);
        }
    }
    let x = (a + b) / 2.0;
    let fx = f(x);
    let (x, fx) = if fx <= best.1 { (x, fx) } else { best };

    ClockEstimate {
        offset_secs: x,
        objective_m2: fx,
        objective_at_zero_m2: f(0.0),
        // The spread minimiser's own jackknife would repeat the grid search per run left out;
        // near its optimum it agrees with the regression, whose jackknife is used.
        std_error_secs: jackknife_std_error(chosen, x, |rest| regress_from(rest, x, max)),
        mode,
    }
}

/// Population mean and standard deviation.
fn mean_std(v: &[f64]) -> Option<(f64, f64)> {
    if v.is_empty() {
        return None;
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n;
    Some((m, var.sqrt()))
}

/// Evaluates runs: association, clock offset, errors against distance, Table I.
///
/// # Errors
/// [`EvalError::BadGrid`], [`EvalError::NoRuns`], or [`EvalError::Reference`] when a dGPS
/// reference cannot be put into the Setup frame.
pub fn evaluate(runs: &[RunInput], cfg: &EvalConfig) -> Result<EvalReport, EvalError> {
    let grid = cfg.grid()?;
    if runs.is_empty() {
        return Err(EvalError::NoRuns);
    }
    let mut notes = Vec::new();
    let mut refs: Vec<ReferenceTrack> = Vec::with_capacity(runs.len());
    for run in runs {
        let track = match &run.reference {
            ReferenceInput::Setup { track } => track.clone(),
            ReferenceInput::Gnss { log, pose, antenna } => {
                crate::frames::reference_from_gnss(log, pose, antenna).map_err(|source| {
                    EvalError::Reference {
                        run: run.name.clone(),
                        source,
                    }
                })?
            }
        };
        refs.push(track);
    }
    let prepared: Vec<Prepared<'_>> = runs
        .iter()
        .zip(&refs)
        .map(|(run, r)| Prepared {
            name: &run.name,
            at_d: grid.iter().map(|&d| r.at_range(d)).collect(),
            tracks: &run.tracks,
        })
        .collect();
    for p in &prepared {
        let missing = p.at_d.iter().filter(|s| s.is_none()).count();
        if missing > 0 {
            notes.push(format!(
                "run {}: the reference does not reach {missing} of {} grid distances",
                p.name,
                grid.len()
            ));
        }
    }
    let fixed_ns = (cfg.clock_offset_secs * 1e9).round() as i64;

    // Clock offset: associate at the configured offset, then search.
    let mut clock_estimate = None;
    let mut offset_secs = cfg.clock_offset_secs;
    if let Some(search) = &cfg.clock_search {
        let mode = std::iter::once(search.mode).chain(Mode::ALL).find(|m| {
            prepared
                .iter()
                .any(|p| p.tracks.get(m).is_some_and(|t| !t.is_empty()))
        });
        if let Some(mode) = mode {
            let chosen: Vec<(&[Option<ReferenceSample>], &Trajectory)> = prepared
                .iter()
                .flat_map(|p| {
                    let tracks = p.tracks.get(&mode).map_or(&[][..], Vec::as_slice);
                    let (_, idx) = associate(&p.at_d, tracks, fixed_ns, &cfg.association);
                    idx.into_iter()
                        .map(move |i| (p.at_d.as_slice(), &tracks[i]))
                })
                .collect();
            if chosen.is_empty() {
                notes.push("clock search: no associated track, offset left as configured".into());
            } else {
                let est = estimate_clock(&chosen, search, mode);
                tracing::info!(
                    offset_secs = est.offset_secs,
                    ?mode,
                    "estimated clock offset"
                );
                offset_secs = est.offset_secs;
                clock_estimate = Some(est);
            }
        }
    }
    let off_ns = (offset_secs * 1e9).round() as i64;

    let mut run_reports = Vec::with_capacity(runs.len());
    for p in &prepared {
        let mut modes = BTreeMap::new();
        for (&mode, tracks) in p.tracks {
            let other_frame = tracks
                .iter()
                .filter(|t| t.frame != TrajectoryFrame::Setup)
                .count();
            if other_frame > 0 {
                notes.push(format!(
                    "run {} {}: {other_frame} trajectories not in the Setup frame were ignored",
                    p.name,
                    mode.title()
                ));
            }
            let (association, idx) = associate(&p.at_d, tracks, off_ns, &cfg.association);
            if association.ambiguous {
                let others: Vec<String> = association
                    .others
                    .iter()
                    .map(|c| format!("{} ({:.2} m)", c.track_id, c.mean_distance_m))
                    .collect();
                notes.push(format!(
                    "run {} {}: ambiguous association, chose {} ({:.2} m) over {}",
                    p.name,
                    mode.title(),
                    association
                        .chosen
                        .as_ref()
                        .map_or_else(String::new, |c| c.track_id.to_string()),
                    association
                        .chosen
                        .as_ref()
                        .map_or(f64::NAN, |c| c.mean_distance_m),
                    others.join(", ")
                ));
            }
            if idx.is_empty() {
                notes.push(format!(
                    "run {} {}: no trajectory within {} m of the reference ({} considered)",
                    p.name,
                    mode.title(),
                    cfg.association.max_mean_distance_m,
                    tracks.len()
                ));
            }
            let mut measured = Vec::with_capacity(grid.len());
            let mut errors = Vec::with_capacity(grid.len());
            for r in &p.at_d {
                let m = r.as_ref().and_then(|r| {
                    idx.iter()
                        .find_map(|&i| measured_at(&tracks[i], r.t.add_nanos(off_ns)))
                });
                errors.push(match (r, &m) {
                    (Some(r), Some(m)) => Some(error_of(r, m)),
                    _ => None,
                });
                measured.push(m);
            }
            modes.insert(
                mode,
                RunModeResult {
                    association,
                    reference: p.at_d.clone(),
                    measured,
                    errors,
                },
            );
        }
        run_reports.push(RunReport {
            name: p.name.to_string(),
            modes,
        });
    }

    let mut mode_reports = BTreeMap::new();
    for mode in Mode::ALL {
        let per_run: Vec<&RunModeResult> = run_reports
            .iter()
            .filter_map(|r| r.modes.get(&mode))
            .collect();
        if per_run.is_empty() {
            continue;
        }
        let mut profiles = Vec::with_capacity(5);
        let mut table = Vec::with_capacity(5);
        for q in Quantity::ALL {
            let mut prof = Profile {
                mean: Vec::with_capacity(grid.len()),
                std: Vec::with_capacity(grid.len()),
                n: Vec::with_capacity(grid.len()),
            };
            for k in 0..grid.len() {
                let vals: Vec<f64> = per_run
                    .iter()
                    .filter_map(|r| r.errors[k].map(|e| e[q.index()]))
                    .collect();
                let ms = mean_std(&vals);
                prof.mean.push(ms.map(|x| x.0));
                prof.std.push(ms.map(|x| x.1));
                prof.n.push(vals.len());
            }
            let means: Vec<f64> = prof.mean.iter().flatten().copied().collect();
            let stds: Vec<f64> = prof.std.iter().flatten().copied().collect();
            table.push(
                mean_std(&means)
                    .zip(mean_std(&stds))
                    .map(|(m, s)| TableCell {
                        mean_bias: m.0,
                        mean_std: s.0,
                        distances_used: means.len(),
                    }),
            );
            profiles.push(prof);
        }
        mode_reports.insert(
            mode,
            ModeReport {
                profiles,
                table,
                runs_associated: per_run
                    .iter()
                    .filter(|r| r.association.chosen.is_some())
                    .count(),
            },
        );
    }
    for n in &notes {
        tracing::warn!("{n}");
    }
    Ok(EvalReport {
        config: cfg.clone(),
        distances_m: grid,
        clock_offset_secs: offset_secs,
        clock_estimate,
        runs: run_reports,
        modes: mode_reports,
        notes,
    })
}

impl RunInput {
    /// A run whose reference is a dGPS log file: CSV when the name ends in `.csv`, NMEA
    /// otherwise (see [`crate::gnss`]); the log's problems are in its report.
    ///
    /// # Errors
    /// [`crate::gnss::GnssError`] when the file cannot be read (or a CSV header is unusable).
    pub fn from_gnss_file(
        name: impl Into<String>,
        path: impl AsRef<std::path::Path>,
        pose: crate::frames::SetupPose,
        antenna: crate::frames::AntennaOffset,
        tracks: BTreeMap<Mode, Vec<Trajectory>>,
    ) -> Result<Self, crate::gnss::GnssError> {
        let path = path.as_ref();
        let cfg = crate::gnss::NmeaConfig::default();
        let is_csv = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
        let log = if is_csv {
            crate::gnss::read_csv(path, &cfg)?
        } else {
            crate::gnss::read_nmea(path, &cfg)?
        };
        Ok(Self {
            name: name.into(),
            reference: ReferenceInput::Gnss { log, pose, antenna },
            tracks,
        })
    }
}

impl EvalReport {
    /// The Table I cell of a mode and quantity.
    #[must_use]
    pub fn cell(&self, mode: Mode, q: Quantity) -> Option<TableCell> {
        self.modes
            .get(&mode)?
            .table
            .get(q.index())
            .copied()
            .flatten()
    }

    /// Table I (and the notes) as Markdown: "mean bias (mean standard deviation)" per
    /// quantity and mode over the distance interval.
    #[must_use]
    pub fn to_markdown(&self) -> String {
        use std::fmt::Write as _;
        let modes: Vec<Mode> = self.modes.keys().copied().collect();
        let mut s = String::new();
        let (d0, d1) = (
            self.distances_m.first().copied().unwrap_or(f64::NAN),
            self.distances_m.last().copied().unwrap_or(f64::NAN),
        );
        let _ = writeln!(
            s,
            "Mean bias (mean standard deviation) over the reference distance interval \
             [{d0} m, {d1} m], {} runs, clock offset {:.4} s{}.\n",
            self.runs.len(),
            self.clock_offset_secs,
            match &self.clock_estimate {
                Some(ClockEstimate {
                    std_error_secs: Some(se),
                    ..
                }) => format!(" (estimated, standard error {se:.4} s)"),
                Some(_) => " (estimated, not observable)".to_string(),
                None => String::new(),
            }
        );
        let _ = write!(s, "| |");
        for m in &modes {
            let _ = write!(s, " {} |", m.title());
        }
        let _ = write!(s, "\n|---|");
        for _ in &modes {
            let _ = write!(s, "---|");
        }
        s.push('\n');
        for q in Quantity::ALL {
            let _ = write!(s, "| {} |", q.title());
            for &m in &modes {
                match self.cell(m, q) {
                    Some(c) => {
                        let _ = write!(s, " {:.2} ({:.2}) |", c.mean_bias, c.mean_std);
                    }
                    None => s.push_str(" - |"),
                }
            }
            s.push('\n');
        }
        let _ = write!(s, "| runs associated |");
        for m in &modes {
            let _ = write!(
                s,
                " {}/{} |",
                self.modes[m].runs_associated,
                self.runs.len()
            );
        }
        s.push('\n');
        if !self.notes.is_empty() {
            s.push_str("\nNotes:\n\n");
            for n in &self.notes {
                let _ = writeln!(s, "- {n}");
            }
        }
        s
    }

    /// Writes everything into `dir` (created if needed): `table1.md`, `eval_report.json`, a
    /// de-bias profile `debias_<mode>.json` per mode and the plots ([`EvalReport::write_plots`]).
    /// Returns the files written.
    ///
    /// # Errors
    /// [`EvalError::Write`] naming the file that failed.
    pub fn write_outputs(
        &self,
        dir: impl AsRef<std::path::Path>,
    ) -> Result<Vec<std::path::PathBuf>, EvalError> {
        let dir = dir.as_ref();
        let werr = |path: &std::path::Path, e: &dyn std::fmt::Display| EvalError::Write {
            path: path.to_path_buf(),
            detail: e.to_string(),
        };
        std::fs::create_dir_all(dir).map_err(|e| werr(dir, &e))?;
        let mut files = Vec::new();
        for (name, text) in [
            ("table1.md", self.to_markdown()),
            ("eval_report.json", self.to_json()),
        ] {
            let p = dir.join(name);
            std::fs::write(&p, text).map_err(|e| werr(&p, &e))?;
            files.push(p);
        }
        for &mode in self.modes.keys() {
            let p = dir.join(format!("debias_{}.json", mode.title().to_lowercase()));
            crate::debias::BiasProfile::from_report(self, mode)
                .and_then(|b| b.save(&p))
                .map_err(|e| werr(&p, &e))?;
            files.push(p);
        }
        files.extend(self.write_plots(dir).map_err(|e| werr(dir, &e))?);
        Ok(files)
    }

    /// The whole report as pretty JSON (NaN and infinities become `null`).
    #[must_use]
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"))
    }
}
