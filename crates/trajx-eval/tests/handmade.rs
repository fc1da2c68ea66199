//! A hand-made case with known offsets: a constant bias, a known clock offset and a known
//! antenna offset are recovered exactly (to numerical precision).

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use std::collections::BTreeMap;

use trajx_core::{
    ObjectClass, SampleKind, Sensors, Timestamp, TrackId, Trajectory, TrajectoryFrame,
    TrajectoryPoint,
};
use trajx_eval::eval::{
    ClockMethod, ClockSearch, EvalConfig, Mode, Quantity, ReferenceInput, RunInput,
};
use trajx_eval::frames::{AntennaOffset, SetupPose};
use trajx_eval::gnss::{GnssEpoch, GnssLog};

const POSE: SetupPose = SetupPose {
    lat_deg: 48.137,
    lon_deg: 11.575,
    height_m: 520.0,
    boresight_heading_deg: 30.0,
    antenna_in_setup_m: [1.2, -0.7, 2.0],
};
const ANTENNA: AntennaOffset = AntennaOffset {
    forward_m: -2.0,
    left_m: 0.3,
};
const CLOCK_OFFSET_SECS: f64 = 0.12;
/// Error (reference minus measurement) we put in: x, y, vx, vy.
const BIAS: [f64; 4] = [0.3, -0.1, 0.05, -0.02];
/// Heading error we put in, radians.
const HEADING_BIAS_RAD: f64 = 0.01;

/// Front centre in Setup `tau` seconds after the start: driving towards the setup along -x,
/// accelerating at 2 m/s^2 (velocity linear in time, so interpolation is exact for it).
fn truth(tau: f64) -> ([f64; 2], [f64; 2]) {
    (
        [150.0 - (15.0 * tau + tau * tau), -3.0],
        [-(15.0 + 2.0 * tau), 0.0],
    )
}

fn t0() -> Timestamp {
    Timestamp::from_nanos(1_700_000_000_000_000_000)
}

const DUR_SECS: f64 = 6.0;

/// 1 kHz dGPS log of the antenna.
fn gnss_log() -> GnssLog {
    let epochs = (0..=6000)
        .map(|k| {
            let tau = f64::from(k) * 1e-3;
            let (p, v) = truth(tau);
            // heading pi: the antenna at p + R(pi) * offset = p - offset.
            let a = [p[0] - ANTENNA.forward_m, p[1] - ANTENNA.left_m];
            let llh = POSE.wgs84_from_setup(a, 1.4).unwrap();
            let en = POSE.enu_from_setup_vector(v);
            GnssEpoch {
                t: t0().add_nanos(i64::from(k) * 1_000_000),
                lat_deg: Some(llh.lat_deg),
                lon_deg: Some(llh.lon_deg),
                alt_msl_m: Some(llh.height_m),
                geoid_sep_m: Some(0.0),
                speed_mps: Some(v[0].hypot(v[1])),
                course_deg: Some(en[0].atan2(en[1]).to_degrees()),
                heading_deg: Some(POSE.compass_heading_deg(std::f64::consts::PI)),
                ..GnssEpoch::default()
            }
        })
        .collect();
    GnssLog {
        epochs,
        report: Default::default(),
    }
}

/// The measured track: the truth on the infrastructure clock, minus the bias, at 1 kHz;
/// `lateral_m` shifts it sideways (for decoys).
fn measured(id: u64, lateral_m: f64) -> Trajectory {
    measured_with_clock(id, lateral_m, CLOCK_OFFSET_SECS)
}

/// As [`measured`], with the infrastructure clock `clock_offset_secs` ahead of the dGPS's.
fn measured_with_clock(id: u64, lateral_m: f64, clock_offset_secs: f64) -> Trajectory {
    let points = (0..=6000)
        .filter_map(|k| {
            let t_infra = t0().add_nanos(i64::from(k) * 1_000_000);
            let tau = t_infra.secs_since(t0()) - clock_offset_secs;
            if !(0.0..=DUR_SECS).contains(&tau) {
                return None;
            }
            let (p, v) = truth(tau);
            Some(TrajectoryPoint {
                t: t_infra,
                position_m: [p[0] - BIAS[0], p[1] - BIAS[1] + lateral_m],
                velocity_mps: [v[0] - BIAS[2], v[1] - BIAS[3]],
                heading_rad: std::f64::consts::PI - HEADING_BIAS_RAD,
                covariance: [[0.0; 4]; 4],
                kind: SampleKind::Measured,
                sensors: Sensors::RADAR,
                lane: None,
            })
        })
        .collect();
    Trajectory {
        track_id: TrackId(id),
        class: ObjectClass::Car,
        class_votes: trajx_core::ClassVotes::default(),
        length_m: None,
        width_m: None,
        height_m: None,
        frame: TrajectoryFrame::Setup,
        points,
    }
}

fn run(antenna: AntennaOffset, tracks: Vec<Trajectory>) -> RunInput {
    let mut m = BTreeMap::new();
    m.insert(Mode::Fused, tracks);
    RunInput {
        name: "handmade".into(),
        reference: ReferenceInput::Gnss {
            log: gnss_log(),
            pose: POSE,
            antenna,
        },
        tracks: m,
    }
}

fn cfg(search: bool) -> EvalConfig {
    EvalConfig {
        d_min_m: 40.0,
        d_max_m: 130.0,
        clock_offset_secs: if search { 0.0 } else { CLOCK_OFFSET_SECS },
        clock_search: search.then(ClockSearch::default),
        ..EvalConfig::default()
    }
}

fn assert_bias(report: &trajx_eval::EvalReport, want: [f64; 5], tol: f64) {
    for q in Quantity::ALL {
        let c = report.cell(Mode::Fused, q).unwrap();
        assert!(
            (c.mean_bias - want[q.index()]).abs() < tol,
            "{q:?}: bias {} want {}",
            c.mean_bias,
            want[q.index()]
        );
        assert!(c.mean_std < tol, "{q:?}: std {}", c.mean_std);
        assert_eq!(c.distances_used, 91);
    }
}

const WANT: [f64; 5] = [BIAS[0], BIAS[1], BIAS[2], BIAS[3], 0.572_957_795_130_823_2];

#[test]
fn known_clock_offset_is_estimated_and_bias_recovered() {
    let report = trajx_eval::evaluate(&[run(ANTENNA, vec![measured(7, 0.0)])], &cfg(true)).unwrap();
    let est = report.clock_estimate.as_ref().unwrap();
    assert!(
        (est.offset_secs - CLOCK_OFFSET_SECS).abs() < 1e-6,
        "estimated clock offset {} s",
        est.offset_secs
    );
    assert!(
        est.objective_m2 < 1e-10 && est.objective_at_zero_m2 > 1e-3,
        "{est:?}"
    );
    assert_bias(&report, WANT, 1e-6);
    // The other estimator finds it too.
    let mut c = cfg(true);
    c.clock_search = Some(ClockSearch {
        method: ClockMethod::MinimiseSpread,
        ..ClockSearch::default()
    });
    let report = trajx_eval::evaluate(&[run(ANTENNA, vec![measured(7, 0.0)])], &c).unwrap();
    assert!((report.clock_offset_secs - CLOCK_OFFSET_SECS).abs() < 1e-6);
    assert_bias(&report, WANT, 1e-6);
}

/// Runs whose errors are correlated within the run (here each run's clock is off by its own
/// amount, as a wandering dGPS error or a track's slow error would be) make the samples of a
/// run dependent: the standard error is the jackknife over runs, the spread of the mean of
/// the per-run offsets, not the much smaller per-sample figure.
#[test]
fn clock_standard_error_counts_runs_not_samples() {
    let per_run = [-0.02, -0.01, 0.0, 0.01, 0.02];
    let runs: Vec<RunInput> = per_run
        .iter()
        .map(|a| {
            run(
                ANTENNA,
                vec![measured_with_clock(7, 0.0, CLOCK_OFFSET_SECS + a)],
            )
        })
        .collect();
    let report = trajx_eval::evaluate(&runs, &cfg(true)).unwrap();
    let est = report.clock_estimate.as_ref().unwrap();
    assert!(
        (est.offset_secs - CLOCK_OFFSET_SECS).abs() < 1e-3,
        "{est:?}"
    );
    // Identical motion in every run: the estimate is the mean of the per-run offsets, and its
    // standard error the sample standard deviation over sqrt(n) = 7.07 ms.
    let n = 5.0;
    let s = (per_run.iter().map(|a: &f64| a * a).sum::<f64>() / (n - 1.0)).sqrt();
    let want = s / n.sqrt();
    let se = est.std_error_secs.unwrap();
    assert!(
        (se - want).abs() < 0.2 * want,
        "standard error {se} s, want about {want} s"
    );
}

#[test]
fn fixed_clock_offset_gives_the_bias_exactly() {
    let report =
        trajx_eval::evaluate(&[run(ANTENNA, vec![measured(7, 0.0)])], &cfg(false)).unwrap();
    assert!(report.clock_estimate.is_none());
    assert_bias(&report, WANT, 1e-6);
}

#[test]
fn antenna_offset_is_recovered_when_left_out() {
    // Evaluating with no antenna offset puts the antenna's lever arm into the bias: heading is
    // pi, so the error grows by R(pi) * offset = -offset.
    let report = trajx_eval::evaluate(
        &[run(AntennaOffset::default(), vec![measured(7, 0.0)])],
        &cfg(false),
    )
    .unwrap();
    let bx = report.cell(Mode::Fused, Quantity::X).unwrap().mean_bias;
    let by = report.cell(Mode::Fused, Quantity::Y).unwrap().mean_bias;
    let forward = -(bx - BIAS[0]);
    let left = -(by - BIAS[1]);
    assert!(
        (forward - ANTENNA.forward_m).abs() < 1e-6,
        "forward {forward}"
    );
    assert!((left - ANTENNA.left_m).abs() < 1e-6, "left {left}");
}

#[test]
fn association_rejects_decoys_and_reports_ambiguity() {
    // A car one lane over is rejected.
    let report = trajx_eval::evaluate(
        &[run(ANTENNA, vec![measured(1, 3.5), measured(7, 0.0)])],
        &cfg(false),
    )
    .unwrap();
    let a = &report.runs[0].modes[&Mode::Fused].association;
    assert_eq!(a.chosen.as_ref().unwrap().track_id, TrackId(7));
    assert!(!a.ambiguous, "{a:?}");
    assert_eq!(a.considered, 2);
    assert_bias(&report, WANT, 1e-6);
    // A second track 0.5 m beside the vehicle is an ambiguity, reported in the notes.
    let report = trajx_eval::evaluate(
        &[run(ANTENNA, vec![measured(7, 0.0), measured(8, 0.5)])],
        &cfg(false),
    )
    .unwrap();
    let a = &report.runs[0].modes[&Mode::Fused].association;
    assert!(a.ambiguous);
    assert_eq!(a.chosen.as_ref().unwrap().track_id, TrackId(7));
    assert!(
        report.notes.iter().any(|n| n.contains("ambiguous")),
        "{:?}",
        report.notes
    );
    assert!(report.to_markdown().contains("ambiguous"));
    // A track broken in two (lost and re-found) is joined, not reported as a rival.
    let whole = measured(7, 0.0);
    let cut = whole.points.len() / 2;
    let mut first = whole.clone();
    first.points.truncate(cut);
    let mut second = whole.clone();
    second.track_id = TrackId(70);
    second.points.drain(..cut + 5);
    let report = trajx_eval::evaluate(&[run(ANTENNA, vec![first, second])], &cfg(false)).unwrap();
    let a = &report.runs[0].modes[&Mode::Fused].association;
    assert!(!a.ambiguous, "{a:?}");
    assert_eq!(a.fragments.len(), 1, "{a:?}");
    assert_bias(&report, WANT, 1e-6);
    // A trajectory in another frame is never chosen, and the notes say so.
    let mut in_map = measured(9, 0.0);
    in_map.frame = TrajectoryFrame::Map;
    let report = trajx_eval::evaluate(&[run(ANTENNA, vec![in_map])], &cfg(false)).unwrap();
    let a = &report.runs[0].modes[&Mode::Fused].association;
    assert!(a.chosen.is_none());
    assert!(
        report
            .notes
            .iter()
            .any(|n| n.contains("not in the Setup frame")),
        "{:?}",
        report.notes
    );
    assert!(report.cell(Mode::Fused, Quantity::X).is_none());
}
