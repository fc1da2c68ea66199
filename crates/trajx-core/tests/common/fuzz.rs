//! Shared by the fuzz property tests of every crate (included with `#[path]`): byte mutation
//! of real inputs and a case runner with a bounded, overridable case count.

use proptest::prelude::*;

/// `base` with byte edits `(position, kind, value)`: kind 0 replaces, 1 inserts, 2 deletes.
pub fn mutate(base: &[u8], edits: &[(usize, u8, u8)]) -> Vec<u8> {
    let mut b = base.to_vec();
    for &(pos, kind, v) in edits {
        let at = pos % (b.len() + 1);
        match kind % 3 {
            0 if at < b.len() => b[at] = v,
            1 => b.insert(at, v),
            2 if at < b.len() => {
                b.remove(at);
            }
            _ => {}
        }
    }
    b
}

/// One to 24 byte edits.
pub fn edits() -> impl Strategy<Value = Vec<(usize, u8, u8)>> {
    proptest::collection::vec((any::<usize>(), any::<u8>(), any::<u8>()), 1..24)
}

/// Runs `test` on `cases` inputs of `strategy` (or `TRAJX_FUZZ_CASES` of them, for a longer
/// run) with a fresh runner, checks that every case ran, and returns how many did.
pub fn fuzz<S: Strategy>(
    cases: u32,
    strategy: S,
    test: impl Fn(S::Value) -> Result<(), TestCaseError>,
) -> u32
where
    S::Value: std::fmt::Debug,
{
    let cases = std::env::var("TRAJX_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(cases);
    let n = std::sync::atomic::AtomicU32::new(0);
    let mut r = proptest::test_runner::TestRunner::new(ProptestConfig::with_cases(cases));
    r.run(&strategy, |v| {
        n.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        test(v)
    })
    .unwrap();
    let n = n.into_inner();
    assert!(n >= cases, "{n} of {cases} cases ran");
    n
}
