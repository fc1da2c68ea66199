//! Dataset exports (highD-style CSV, per-sample CSV).
