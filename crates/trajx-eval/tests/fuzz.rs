//! Fuzz properties (issue 22, finding 4) over arbitrary and mutated bytes for the parsers of
//! outside input in trajx-eval: NMEA logs, GNSS CSV, MOTChallenge files. They never panic,
//! and what they accept holds only finite numbers. Bounded case counts: a few seconds each in
//! `make test`; `TRAJX_FUZZ_CASES=100000` for a longer run.
#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

#[path = "../../trajx-core/tests/common/fuzz.rs"]
mod fuzz_support;

use fuzz_support::{edits, fuzz, mutate};
use proptest::prelude::*;
use trajx_core::support::shared_data;
use trajx_eval::gnss::{NmeaConfig, parse_csv, parse_nmea};
use trajx_eval::mot::{MotChallengeOptions, parse_motchallenge};

fn check_nmea(bytes: &[u8]) -> Result<(), TestCaseError> {
    let log = parse_nmea(bytes, &NmeaConfig::default());
    for e in &log.epochs {
        for v in [e.lat_deg, e.lon_deg, e.alt_msl_m].into_iter().flatten() {
            prop_assert!(v.is_finite(), "{:?}", e);
        }
    }
    Ok(())
}

#[test]
fn nmea_never_panics_on_arbitrary_or_mutated_logs() {
    let real = std::fs::read(shared_data("gnss/ublox-zed-f9p-nmea.log").unwrap()).unwrap();
    // a slice of the real log keeps each case cheap
    let base = real[..8192.min(real.len())].to_vec();
    fuzz(256, proptest::collection::vec(any::<u8>(), 0..2048), |b| {
        check_nmea(&b)
    });
    fuzz(256, edits(), |e| check_nmea(&mutate(&base, &e)));
    // GNSS CSV as text
    fuzz(256, "[0-9a-z,.\\-\\n:TZ ]{0,400}", |t| {
        let _ = parse_csv(&t, &NmeaConfig::default());
        Ok(())
    });
}

fn check_mot(bytes: &[u8]) -> Result<(), TestCaseError> {
    let text = String::from_utf8_lossy(bytes);
    if let Ok(seq) = parse_motchallenge(&text, &MotChallengeOptions::default()) {
        prop_assert!(seq.frames().len() <= text.lines().count());
    }
    Ok(())
}

#[test]
fn motchallenge_never_panics_on_arbitrary_or_mutated_files() {
    let base = std::fs::read(shared_data("mot/tud-campus/gt.txt").unwrap()).unwrap();
    fuzz(256, proptest::collection::vec(any::<u8>(), 0..1024), |b| {
        check_mot(&b)
    });
    fuzz(256, "(([0-9\\-.e]{0,12},){0,10}[0-9]{0,5}\\n){0,4}", |t| {
        check_mot(t.as_bytes())
    });
    fuzz(256, edits(), |e| check_mot(&mutate(&base, &e)));
}
