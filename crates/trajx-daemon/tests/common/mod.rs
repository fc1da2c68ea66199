//! What the in-process daemon tests share.

use trajx_sim::{RadarOutput, Scenario};

/// The short merge scene (`fixtures/scenarios/merge_short.toml`), its radar sent over the wire
/// as real ARS548 datagrams.
///
/// # Panics
/// When the fixture does not load (a test should stop there).
#[must_use]
pub fn merge_short() -> Scenario {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/scenarios/merge_short.toml");
    let mut s =
        Scenario::load(&path).unwrap_or_else(|e| panic!("cannot load {}: {e}", path.display()));
    s.radar.output = RadarOutput::Both;
    s
}
