//! Fuzz properties (issue 22, finding 4): OpenDRIVE parsing over arbitrary and mutated text
//! never panics (errors are typed), and a map that parses builds its index. Bounded case
//! counts; `TRAJX_FUZZ_CASES=N` for a longer run.
#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

#[path = "../../trajx-core/tests/common/fuzz.rs"]
mod fuzz_support;

use fuzz_support::{edits, fuzz, mutate};
use proptest::prelude::*;
use trajx_core::support::shared_data;
use trajx_map::parse_str;

fn check(bytes: &[u8]) -> Result<(), TestCaseError> {
    let text = String::from_utf8_lossy(bytes);
    if let Ok(od) = parse_str(&text) {
        let _ = trajx_map::Map::new(od);
    }
    Ok(())
}

#[test]
fn opendrive_never_panics_on_arbitrary_or_mutated_files() {
    let base =
        std::fs::read(shared_data("opendrive/straight_500m.xodr").expect("esmini's map")).unwrap();
    fuzz(128, proptest::collection::vec(any::<u8>(), 0..512), |b| {
        check(&b)
    });
    fuzz(
        128,
        "<OpenDRIVE>(<[a-zA-Z]{1,8}( [a-z]{1,5}=\"[0-9.e\\-]{0,8}\"){0,3}/?>){0,20}",
        |t| check(t.as_bytes()),
    );
    fuzz(128, edits(), |e| check(&mutate(&base, &e)));
}
