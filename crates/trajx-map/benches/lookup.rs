//! Point-to-lane lookups on Town04.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]
fn main() {}
