//! Filter laws as property tests: covariances stay symmetric positive definite, a measurement
//! never increases the covariance, and the RTS covariance never exceeds the forward one.

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use nalgebra::{Matrix2, Vector2};
use proptest::prelude::*;
use trajx_core::{SampleKind, SensorId, Sensors, Timestamp, TrackId};
use trajx_track::{CvModel, FilterStep, FinishedTrack, Gaussian, StateMat, StateVec, smooth};

/// Smallest eigenvalue of a symmetric matrix.
fn min_eig(m: &StateMat) -> f64 {
    m.symmetric_eigen().eigenvalues.min()
}

/// Tolerance for Loewner comparisons, relative to the matrices' scale.
fn tol(a: &StateMat) -> f64 {
    1e-9 * a.abs().max().max(1e-12)
}

fn spd2(a: f64, b: f64, rho: f64) -> Matrix2<f64> {
    let c = rho * (a * b).sqrt();
    Matrix2::new(a, c, c, b)
}

fn spd4(d: [f64; 4], rho: f64) -> StateMat {
    let mut m = StateMat::from_diagonal(&StateVec::from(d));
    let c = rho * (d[0] * d[2]).sqrt();
    m[(0, 2)] = c;
    m[(2, 0)] = c;
    m
}

#[derive(Debug, Clone)]
enum Op {
    Position {
        z: [f64; 2],
        var: [f64; 2],
        rho: f64,
    },
    Full {
        z: [f64; 4],
        var: [f64; 4],
        rho: f64,
    },
    Predict,
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        (
            prop::array::uniform2(-200.0..200.0f64),
            prop::array::uniform2(1e-4..25.0f64),
            -0.95..0.95f64
        )
            .prop_map(|(z, var, rho)| Op::Position { z, var, rho }),
        (
            prop::array::uniform4(-200.0..200.0f64),
            prop::array::uniform4(1e-4..25.0f64),
            -0.95..0.95f64
        )
            .prop_map(|(z, var, rho)| Op::Full { z, var, rho }),
        Just(Op::Predict),
    ]
}

fn prior() -> impl Strategy<Value = Gaussian> {
    (
        prop::array::uniform4(-100.0..100.0f64),
        prop::array::uniform4(1e-3..400.0f64),
        -0.9..0.9f64,
    )
        .prop_map(|(x, d, rho)| Gaussian {
            x: StateVec::from(x),
            p: spd4(d, rho),
        })
}

/// Runs a sequence of ops at the given time steps, recording filter steps.
fn run(
    model: &CvModel,
    start: Gaussian,
    ops: &[(Op, f64)],
    check_update: bool,
) -> Result<Vec<FilterStep>, TestCaseError> {
    let mut t = Timestamp::from_nanos(0);
    let mut est = start;
    let mut steps = vec![FilterStep {
        t,
        dt_secs: 0.0,
        sensor: SensorId(0),
        filtered: est,
        kind: SampleKind::Measured,
        sensors: Sensors::RADAR,
        observation: None,
    }];
    for (op, dt) in ops {
        let (pred, _) = est.predict(model, *dt);
        prop_assert_eq!(pred.p, pred.p.transpose(), "predicted covariance symmetric");
        prop_assert!(
            min_eig(&pred.p) > 0.0,
            "predicted covariance PD: {}",
            pred.p
        );
        let (post, kind) = match op {
            Op::Position { z, var, rho } => (
                pred.update_position(&Vector2::from(*z), &spd2(var[0], var[1], *rho))
                    .unwrap()
                    .0,
                SampleKind::Measured,
            ),
            Op::Full { z, var, rho } => (
                pred.update_full(&StateVec::from(*z), &spd4(*var, *rho))
                    .unwrap()
                    .0,
                SampleKind::Measured,
            ),
            Op::Predict => (pred, SampleKind::Predicted),
        };
        prop_assert_eq!(post.p, post.p.transpose(), "updated covariance symmetric");
        prop_assert!(min_eig(&post.p) > 0.0, "updated covariance PD: {}", post.p);
        if check_update {
            let diff = pred.p - post.p;
            prop_assert!(
                min_eig(&diff) >= -tol(&pred.p),
                "update increased the covariance: min eig {}",
                min_eig(&diff)
            );
        }
        t = t.add_secs(*dt);
        steps.push(FilterStep {
            t,
            dt_secs: *dt,
            sensor: SensorId(0),
            filtered: post,
            kind,
            sensors: Sensors::NONE,
            observation: None,
        });
        est = post;
    }
    Ok(steps)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn covariance_stays_spd_and_updates_never_increase_it(
        q in 0.01..20.0f64,
        start in prior(),
        ops in prop::collection::vec((op(), 0.0..1.0f64), 1..60),
    ) {
        let model = CvModel { accel_psd_m2ps3: q };
        run(&model, start, &ops, true)?;
    }

    #[test]
    fn rts_covariance_never_exceeds_the_forward_one(
        q in 0.01..20.0f64,
        start in prior(),
        ops in prop::collection::vec((op(), 0.0..0.5f64), 1..80),
    ) {
        let model = CvModel { accel_psd_m2ps3: q };
        let steps = run(&model, start, &ops, false)?;
        let track = FinishedTrack::from_steps(TrackId(1), model, steps.clone());
        let sm = smooth(&track).unwrap();
        prop_assert_eq!(sm.len(), steps.len());
        // the last sample is the filtered one
        prop_assert_eq!(sm.last().unwrap().smoothed, steps.last().unwrap().filtered);
        for (s, f) in sm.iter().zip(&steps) {
            prop_assert_eq!(s.smoothed.p, s.smoothed.p.transpose());
            prop_assert!(min_eig(&s.smoothed.p) > 0.0, "smoothed covariance PD");
            let diff = f.filtered.p - s.smoothed.p;
            prop_assert!(
                min_eig(&diff) >= -tol(&f.filtered.p),
                "smoothed covariance exceeds the filtered one: min eig {}",
                min_eig(&diff)
            );
        }
    }
}

#[test]
fn smoother_beats_the_filter_on_a_noisy_straight_line() {
    // a deterministic sanity check with a known answer: constant velocity, noisy positions
    let model = CvModel::default();
    let mut est = Gaussian {
        x: StateVec::new(0.0, 0.0, 0.0, 0.0),
        p: StateMat::from_diagonal(&StateVec::new(1.0, 1.0, 400.0, 400.0)),
    };
    let mut steps = vec![FilterStep {
        t: Timestamp::from_nanos(0),
        dt_secs: 0.0,
        sensor: SensorId(0),
        filtered: est,
        kind: SampleKind::Measured,
        sensors: Sensors::CAMERA,
        observation: None,
    }];
    // pseudo-noise from a fixed sequence
    let noise = |k: usize| ((k * 7919 % 101) as f64 / 50.0 - 1.0) * 0.8;
    let mut truth = vec![[0.0, 0.0]];
    for k in 1..200 {
        let t = k as f64 * 0.04;
        let x = 20.0 * t;
        truth.push([x, 3.0]);
        let (pred, _) = est.predict(&model, 0.04);
        let (post, _) = pred
            .update_position(
                &Vector2::new(x + noise(k), 3.0 + noise(k + 13)),
                &Matrix2::identity(),
            )
            .unwrap();
        steps.push(FilterStep {
            t: Timestamp::from_secs_f64(t),
            dt_secs: 0.04,
            sensor: SensorId(0),
            filtered: post,
            kind: SampleKind::Measured,
            sensors: Sensors::CAMERA,
            observation: None,
        });
        est = post;
    }
    let track = FinishedTrack::from_steps(TrackId(1), model, steps.clone());
    let sm = smooth(&track).unwrap();
    let rms = |f: &dyn Fn(usize) -> [f64; 2]| {
        let s: f64 = (20..200)
            .map(|k| {
                let p = f(k);
                (p[0] - truth[k][0]).powi(2) + (p[1] - truth[k][1]).powi(2)
            })
            .sum();
        (s / 180.0).sqrt()
    };
    let filtered = rms(&|k| [steps[k].filtered.x[0], steps[k].filtered.x[1]]);
    let smoothed = rms(&|k| [sm[k].smoothed.x[0], sm[k].smoothed.x[1]]);
    assert!(
        smoothed < 0.8 * filtered,
        "smoothed {smoothed} vs filtered {filtered}"
    );
}
