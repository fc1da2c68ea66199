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

/// What a clean CI run's fuzz case found (2026-12-24: "attempt to multiply with overflow" in
/// the date resolution): a date far beyond what a nanosecond time stamp holds drops its epoch
/// and is counted, in NMEA (a ZDA of year 9999) and in GNSS CSV (an RFC 3339 time).
#[test]
fn dates_beyond_a_time_stamp_are_counted_not_overflowed() {
    let log = "$GPZDA,120000.00,12,04,9999,00,00\r\n\
               $GPGGA,120000.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,\r\n\
               $GPZDA,120001.00,12,04,2019,00,00\r\n\
               $GPGGA,120001.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,\r\n";
    let g = parse_nmea(log.as_bytes(), &NmeaConfig::default());
    assert_eq!(g.report.out_of_range_epochs, 1, "{:?}", g.report);
    assert_eq!(g.epochs.len(), 1);
    // a CSV row whose time cannot be a time stamp is not read as one
    let csv = "time,lat,lon\n9999-04-12T12:00:00Z,48.1,11.5\n2019-04-12T12:00:01Z,48.1,11.5\n";
    if let Ok(g) = parse_csv(csv, &NmeaConfig::default()) {
        assert!(g.epochs.len() <= 1, "{:?}", g.epochs);
    }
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
