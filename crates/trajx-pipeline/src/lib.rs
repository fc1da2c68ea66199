//! The composition shared by the trajx-rs daemon (`trajx-rs run`) and offline replay
//! (`trajx-rs replay`): it turns raw sensor records into tracker input in time order and drives
//! the tracker, so that a live run and a replay of its recording go through the same code.
//!
//! Camera detections become measurements in [`CameraSite::measure_with`]: the footpoint's
//! heading correction takes the driving direction from the track's history
//! ([`heading::TrackHistory`], the chord over two vehicle lengths) with its uncertainty in the
//! covariance, and the footpoint model's error depends on the class ([`FootpointPolicy`]).
//! The examples `camera_coverage` (which tracks cover each simulated vehicle and why each
//! stopped) and `mot_modes` (CLEAR-MOT per sensor mode) of the benches package (`trajx-benches`)
//! run the simulator's scenes through it.
//!
//! ```
//! use trajx_core::{RadarFrame, SensorId, Timestamp};
//! use trajx_pipeline::reorder::ReorderBuffer;
//!
//! let mut buffer = ReorderBuffer::new(0.1).unwrap();
//! let frame = |t_s: f64| RadarFrame { t: Timestamp::from_secs_f64(t_s), sensor: SensorId(1), objects: vec![] };
//! assert!(buffer.push(frame(1.00)).unwrap().is_empty());
//! assert!(buffer.push(frame(0.95)).unwrap().is_empty()); // a little out of order: held
//! let due = buffer.push(frame(1.20)).unwrap();           // 0.95 and 1.00 are now due, in order
//! assert_eq!(due.iter().map(|f| f.t.as_nanos()).collect::<Vec<_>>(), [950_000_000, 1_000_000_000]);
//! ```

pub mod heading;
pub mod pipeline;
pub mod reorder;
pub mod site;

pub use heading::TrackHistory;
pub use pipeline::{MapSite, Output, Pipeline, PipelineConfig, PipelineError, PipelineStats};
pub use site::{CameraSite, FootpointPolicy, HeadingHint, RadarSite, undistort_point};
pub use trajx_core::RawRecord;
pub use trajx_geometry::PixelNoise;

impl reorder::Timed for trajx_core::RadarFrame {
    fn t(&self) -> trajx_core::Timestamp {
        self.t
    }
    fn sensor(&self) -> trajx_core::SensorId {
        self.sensor
    }
}

impl reorder::Timed for trajx_core::DetectionFrame {
    fn t(&self) -> trajx_core::Timestamp {
        self.t
    }
    fn sensor(&self) -> trajx_core::SensorId {
        self.sensor
    }
}
