//! Tracking for trajx-rs (placeholder doc, rewritten below).

mod error;
pub mod iou;

pub use error::TrackError;
pub use iou::{IouConfig, IouHit, IouTrack, IouTracker, track_iou};
