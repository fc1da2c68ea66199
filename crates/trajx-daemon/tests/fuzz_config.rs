//! Fuzz properties (issue 22, finding 4): the site configuration (TOML, plus `--set`
//! overrides) over arbitrary and mutated text: parsing and validation never panic. Bounded case
//! counts; `TRAJX_FUZZ_CASES=N` for a longer run.
#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

#[path = "../../trajx-core/tests/common/fuzz.rs"]
mod fuzz_support;

use std::path::Path;

use fuzz_support::{edits, fuzz, mutate};
use proptest::prelude::*;
use trajx_daemon::SiteConfig;
use trajx_daemon::sim::site_config;
use trajx_sim::{Scenario, Simulation};

fn base_config() -> String {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/scenarios/merge_short.toml");
    let sim = Simulation::new(&Scenario::load(&path).unwrap()).unwrap();
    let cfg = site_config(sim.site(), Path::new("/tmp/trajx-fuzz-never-written"));
    toml::to_string(&cfg).unwrap()
}

fn check(bytes: &[u8]) -> Result<(), TestCaseError> {
    let text = String::from_utf8_lossy(bytes);
    let _ = SiteConfig::parse(&text);
    Ok(())
}

#[test]
fn site_config_never_panics_on_arbitrary_or_mutated_text() {
    let base = base_config();
    let cfg = SiteConfig::parse(&base).unwrap();
    fuzz(128, proptest::collection::vec(any::<u8>(), 0..512), |b| {
        check(&b)
    });
    fuzz(256, edits(), |e| check(&mutate(base.as_bytes(), &e)));
    // numbers of every kind through --set on the keys the issue names
    let keys = [
        "health_interval_secs",
        "tracker.keep_alive_secs",
        "channel_capacity",
        "log.rotate_bytes",
        "restart_backoff_initial_secs",
    ];
    fuzz(
        256,
        (
            0..keys.len(),
            prop_oneof![
                Just("nan".to_owned()),
                Just("inf".to_owned()),
                Just("1e300".to_owned()),
                Just("1e-300".to_owned()),
                Just("-1".to_owned()),
                Just("9223372036854775807".to_owned()),
                any::<f64>().prop_map(|v| format!("{v:?}")),
                any::<i64>().prop_map(|v| v.to_string()),
            ],
        ),
        |(k, v)| {
            let _ = cfg.with_overrides(&[format!("{}={v}", keys[k])]);
            Ok(())
        },
    );
}

/// Finding 5 of issue 22: numbers that `check-config` passed and `run` then panicked on (or
/// that wrote a file per record) are refused, naming the key.
#[test]
fn out_of_range_numbers_are_refused_naming_the_key() {
    let cfg = SiteConfig::parse(&base_config()).unwrap();
    for (key, value) in [
        ("pipeline.health_interval_secs", "1e300"),
        ("pipeline.health_interval_secs", "1e-300"),
        ("pipeline.restart_backoff_initial_secs", "1e300"),
        ("pipeline.channel_capacity", "9223372036854775807"),
        ("output.rotate_bytes", "0"),
        ("output.rotate_secs", "1e300"),
    ] {
        let e = cfg
            .with_overrides(&[format!("{key}={value}")])
            .map(|_| ())
            .unwrap_err();
        let text = format!("{e:#}");
        assert!(text.contains(key), "{key} = {value}: {text}");
    }
}
