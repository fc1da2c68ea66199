//! Placeholder until the evaluation benchmark lands.
fn main() {}
