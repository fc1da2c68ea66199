//! Evaluation of trajx-rs output: MOT metrics.
//!
//! ```
//! use trajx_eval::mot::{self, Matching, MotObject, MotSequence};
//!
//! let mut gt = MotSequence::new();
//! gt.push(0, MotObject { id: 1, bbox: None, point_m: Some([0.0, 0.0]), confidence: 1.0 });
//! let test = gt.clone();
//! let s = mot::evaluate(&gt, &test, Matching::Distance { max_distance_m: 1.0 }).unwrap();
//! assert_eq!(s.num_matches, 1);
//! assert!((s.mota - 1.0).abs() < 1e-12);
//! ```

pub mod assign;
pub mod gnss;
pub mod mot;
