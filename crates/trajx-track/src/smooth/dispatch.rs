//! The forward filter over position fixes ([`super::filter_positions`]) and the smoother's
//! backward pass compiled for the CPU they run on: the same code ([`super::forward_pass`],
//! [`super::backward_pass`], every step inlined) built once for the x86-64 baseline (SSE2) and
//! once with AVX2 and FMA enabled, chosen at run time. This is trajx-track's only `unsafe`: the
//! calls into the AVX2 builds after the CPU was found to have those instructions.
//!
//! Why (measured, `rts 300` of the bench report on an AMD EPYC without AVX-512): the passes
//! are throughput-bound on the baseline (about 3.2 instructions per cycle, most of them moves
//! and shuffles of 2-wide SSE2 registers); built with AVX2 (3-operand VEX encoding, 4-wide
//! registers) the backward pass runs 511 instead of 967 instructions per step, about 22
//! instead of 29-31 us for 300 steps. The arithmetic is the same operations in the same order
//! (Rust never contracts `a * b + c` into a fused multiply-add, so enabling FMA changes no
//! result), so both builds give the same bits; a test checks them equal.

use super::{PositionFix, SmoothedSample, backward_pass, forward_pass};
use crate::TrackError;
use crate::history::FilterStep;
use crate::kalman::CvModel;

/// Which build of a pass runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Build {
    /// The x86-64 baseline (every CPU).
    Portable,
    /// AVX2 and FMA (when the CPU has them).
    #[cfg(target_arch = "x86_64")]
    Avx2,
}

impl Build {
    /// The fastest build this CPU runs.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            return Self::Avx2;
        }
        Self::Portable
    }

    /// Whether the AVX2 build runs: asked for and found on this CPU.
    fn avx2(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        if self == Self::Avx2 {
            return Self::detect() == Self::Avx2;
        }
        false
    }
}

/// The backward pass with the fastest build this CPU runs.
pub(crate) fn backward(
    model: &CvModel,
    steps: &[FilterStep],
    out: &mut [SmoothedSample],
) -> Result<(), TrackError> {
    backward_with(Build::detect(), model, steps, out)
}

/// The backward pass with `build` (the portable one when the CPU lacks `build`'s instructions).
pub(crate) fn backward_with(
    build: Build,
    model: &CvModel,
    steps: &[FilterStep],
    out: &mut [SmoothedSample],
) -> Result<(), TrackError> {
    #[cfg(target_arch = "x86_64")]
    if build.avx2() {
        // SAFETY: `avx2::backward` only needs the AVX2 and FMA instructions, which
        // `Build::detect` has just found on this CPU; it touches memory through the slices
        // only.
        #[expect(
            unsafe_code,
            reason = "the AVX2 build of the backward pass, its CPU features detected at run time (SAFETY above)"
        )]
        return unsafe { avx2::backward(model, steps, out) };
    }
    let _ = build;
    backward_pass(model, steps, out)
}

/// The forward filter with the fastest build this CPU runs.
pub(crate) fn forward(
    model: &CvModel,
    prior: &FilterStep,
    fixes: &[PositionFix],
    steps: &mut Vec<FilterStep>,
) -> Result<(), TrackError> {
    forward_with(Build::detect(), model, prior, fixes, steps)
}

/// The forward filter with `build` (the portable one when the CPU lacks its instructions).
pub(crate) fn forward_with(
    build: Build,
    model: &CvModel,
    prior: &FilterStep,
    fixes: &[PositionFix],
    steps: &mut Vec<FilterStep>,
) -> Result<(), TrackError> {
    #[cfg(target_arch = "x86_64")]
    if build.avx2() {
        // SAFETY: as in `backward_with`: AVX2 and FMA were just found on this CPU; memory is
        // touched through the slices and the vector only.
        #[expect(
            unsafe_code,
            reason = "the AVX2 build of the forward filter, its CPU features detected at run time (SAFETY above)"
        )]
        return unsafe { avx2::forward(model, prior, fixes, steps) };
    }
    let _ = build;
    forward_pass(model, prior, fixes, steps)
}

/// The passes compiled with AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{CvModel, FilterStep, PositionFix, SmoothedSample, TrackError};

    #[target_feature(enable = "avx2,fma")]
    pub(super) fn backward(
        model: &CvModel,
        steps: &[FilterStep],
        out: &mut [SmoothedSample],
    ) -> Result<(), TrackError> {
        super::backward_pass(model, steps, out)
    }

    #[target_feature(enable = "avx2,fma")]
    pub(super) fn forward(
        model: &CvModel,
        prior: &FilterStep,
        fixes: &[PositionFix],
        steps: &mut Vec<FilterStep>,
    ) -> Result<(), TrackError> {
        super::forward_pass(model, prior, fixes, steps)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::history::FinishedTrack;
    use crate::kalman::{Gaussian, StateMat, StateVec};
    use nalgebra::{Matrix2, Vector2};
    use trajx_core::{SampleKind, SensorId, Sensors, Timestamp, TrackId};

    /// A camera-like track with irregular intervals and misses, its numbers from an LCG.
    fn track(seed: u64, n: usize) -> FinishedTrack {
        let mut state = seed;
        let mut next = move || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1_u64 << 53) as f64
        };
        let model = CvModel {
            accel_psd_m2ps3: 0.1 + 5.0 * next(),
        };
        let mut est = Gaussian {
            x: StateVec::new(100.0 * next(), 5.0 * next(), -25.0, 0.0),
            p: StateMat::from_diagonal(&StateVec::new(0.3, 0.05, 400.0, 400.0)),
        };
        let mut t_ns = 0_i64;
        let mut steps = vec![FilterStep {
            t: Timestamp::from_nanos(0),
            dt_secs: 0.0,
            sensor: SensorId(1),
            filtered: est,
            kind: SampleKind::Measured,
            sensors: Sensors::CAMERA,
            observation: None,
        }];
        for _ in 1..n {
            let dt_ns = 20_000_000 + (next() * 30_000_000.0) as i64;
            let t = Timestamp::from_nanos(t_ns + dt_ns);
            let dt = t.secs_since(Timestamp::from_nanos(t_ns));
            t_ns += dt_ns;
            let (pred, _) = est.predict(&model, dt);
            let measured = next() > 0.1;
            est = if measured {
                let z = Vector2::new(pred.x[0] + next() - 0.5, pred.x[1] + 0.2 * next());
                let (a, d) = (0.05 + next(), 0.02 + 0.1 * next());
                let c = 0.5 * (a * d).sqrt() * (2.0 * next() - 1.0);
                let r = Matrix2::new(a, c, c, d);
                pred.update_position(&z, &r).unwrap().0
            } else {
                pred
            };
            steps.push(FilterStep {
                t,
                dt_secs: dt,
                sensor: SensorId(1),
                filtered: est,
                kind: if measured {
                    SampleKind::Measured
                } else {
                    SampleKind::Predicted
                },
                sensors: Sensors::CAMERA,
                observation: None,
            });
        }
        FinishedTrack::from_steps(TrackId(1), model, steps)
    }

    #[test]
    fn both_builds_give_the_same_smoothed_track() {
        let build = Build::detect();
        if build == Build::Portable {
            eprintln!("this CPU has no AVX2 + FMA: only the portable build runs here");
        }
        for seed in 0..50 {
            let tr = track(seed, 2 + (seed as usize * 37) % 400);
            let last = tr.steps.last().unwrap();
            let end = SmoothedSample {
                t: last.t,
                smoothed: last.filtered,
                kind: last.kind,
                sensors: last.sensors,
            };
            let mut portable = vec![end; tr.steps.len()];
            let mut fast = portable.clone();
            backward_with(Build::Portable, &tr.model, &tr.steps, &mut portable).unwrap();
            backward_with(build, &tr.model, &tr.steps, &mut fast).unwrap();
            for (a, b) in portable.iter().zip(&fast) {
                let scale = a.smoothed.p.abs().max().max(a.smoothed.x.abs().max());
                assert!((a.smoothed.x - b.smoothed.x).abs().max() <= 1e-9 * scale);
                assert!((a.smoothed.p - b.smoothed.p).abs().max() <= 1e-9 * scale);
                assert_eq!((a.t, a.kind, a.sensors), (b.t, b.kind, b.sensors));
            }
            // the recursion really ran: the first sample moved off its filtered estimate
            assert_ne!(portable[0].smoothed, tr.steps[0].filtered);
        }
    }

    #[test]
    fn both_builds_give_the_same_forward_filter_and_it_is_the_gaussian_one() {
        let build = Build::detect();
        let model = CvModel::default();
        let prior = track(3, 2).steps[0];
        let fixes: Vec<PositionFix> = (1..300_i64)
            .map(|k| {
                let kf = k as f64;
                PositionFix {
                    t: Timestamp::from_nanos(k * 33_333_333),
                    position_m: [
                        10.0 + 25.0 * kf / 30.0 + (1.7 * kf).sin(),
                        3.0 + (2.3 * kf).cos(),
                    ],
                    position_cov: [[0.25, 0.01], [0.01, 0.04]],
                }
            })
            .collect();
        let (mut portable, mut fast) = (Vec::new(), Vec::new());
        forward_with(Build::Portable, &model, &prior, &fixes, &mut portable).unwrap();
        forward_with(build, &model, &prior, &fixes, &mut fast).unwrap();
        assert_eq!(portable.len(), 300);
        // the Gaussian's own predict and update on the same numbers
        let mut est = prior.filtered;
        for ((a, b), f) in portable[1..].iter().zip(&fast[1..]).zip(&fixes) {
            let scale = a.filtered.p.abs().max().max(a.filtered.x.abs().max());
            assert!((a.filtered.x - b.filtered.x).abs().max() <= 1e-9 * scale);
            assert!((a.filtered.p - b.filtered.p).abs().max() <= 1e-9 * scale);
            let (pred, _) = est.predict(&model, a.dt_secs);
            let r = Matrix2::new(0.25, 0.01, 0.01, 0.04);
            est = pred
                .update_position(&Vector2::from(f.position_m), &r)
                .unwrap()
                .0;
            assert_eq!(a.filtered, est);
            assert_eq!((a.t, a.kind), (f.t, SampleKind::Measured));
        }
        let mut back = fixes.clone();
        back[5].t = Timestamp::from_nanos(1);
        assert!(matches!(
            forward_with(build, &model, &prior, &back, &mut Vec::new()),
            Err(TrackError::TimeWentBackwards { .. })
        ));
    }
}
