//! Benchmarks: evaluating 10 runs against their dGPS reference logs (NMEA at 100 Hz, decoded,
//! put into the Setup frame, associated, errors against 101 distances, Table I), with a fixed
//! and with an estimated clock offset; and the MOT metrics and HOTA on TUD-Campus.

#![expect(
    clippy::unwrap_used,
    missing_docs,
    reason = "bench code: a failed set-up should stop the bench; criterion's macros make undocumented items"
)]

use criterion::{Criterion, criterion_group, criterion_main};
use trajx_eval::eval::{ClockSearch, EvalConfig, ReferenceInput, RunInput};
use trajx_eval::gnss::{NmeaConfig, parse_nmea};
use trajx_eval::mot::{self, Matching, MotChallengeOptions};
use trajx_eval::synth::{SynthConfig, synthetic_runs};

fn runs_from_logs(runs: &[(String, RunInput)]) -> Vec<RunInput> {
    runs.iter()
        .map(|(nmea, run)| {
            let mut run = run.clone();
            if let ReferenceInput::Gnss { log, .. } = &mut run.reference {
                *log = parse_nmea(nmea.as_bytes(), &NmeaConfig::default());
            }
            run
        })
        .collect()
}

fn bench_eval(c: &mut Criterion) {
    let synth = SynthConfig::default();
    let runs: Vec<(String, RunInput)> = synthetic_runs(10, 2021, &synth)
        .into_iter()
        .map(|r| (r.nmea, r.input))
        .collect();
    let fixed = EvalConfig {
        clock_offset_secs: synth.clock_offset_secs,
        ..EvalConfig::default()
    };
    let search = EvalConfig {
        clock_search: Some(ClockSearch::default()),
        ..EvalConfig::default()
    };
    let mut g = c.benchmark_group("eval_10_runs");
    g.sample_size(20);
    g.bench_function("parse_nmea_and_evaluate_fixed_clock", |b| {
        b.iter(|| {
            let inputs = runs_from_logs(&runs);
            trajx_eval::evaluate(&inputs, &fixed).unwrap()
        });
    });
    let decoded = runs_from_logs(&runs);
    g.bench_function("evaluate_decoded_fixed_clock", |b| {
        b.iter(|| trajx_eval::evaluate(&decoded, &fixed).unwrap());
    });
    g.bench_function("evaluate_decoded_clock_search", |b| {
        b.iter(|| trajx_eval::evaluate(&decoded, &search).unwrap());
    });
    g.finish();
}

fn bench_mot(c: &mut Criterion) {
    let load = |name: &str| {
        let p = trajx_core::support::shared_data(&format!("mot/tud-campus/{name}")).expect("data");
        mot::read_motchallenge(p, &MotChallengeOptions::default()).unwrap()
    };
    let (gt, ts) = (load("gt.txt"), load("test.txt"));
    c.bench_function("mot_tud_campus_iou", |b| {
        b.iter(|| mot::evaluate(&gt, &ts, Matching::Iou { min_iou: 0.5 }).unwrap());
    });
    c.bench_function("hota_tud_campus_iou", |b| {
        b.iter(|| mot::hota(&gt, &ts, Matching::Iou { min_iou: 0.5 }).unwrap());
    });
}

criterion_group!(benches, bench_eval, bench_mot);
criterion_main!(benches);
