//! Reference (ground-truth) trajectories in the Setup frame.
//!
//! A [`ReferenceTrack`] holds the test vehicle's track reference point (the front centre, the
//! point trajx-rs' tracks describe) in the Setup frame, on the reference clock. It is made
//! directly (simulation, already transformed data) or from a dGPS log with
//! [`crate::frames::reference_from_gnss`].

use serde::{Deserialize, Serialize};
use trajx_core::Timestamp;

/// One reference sample in the Setup frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReferenceSample {
    /// Time on the reference (dGPS) clock.
    pub t: Timestamp,
    /// Front-centre position `[x, y]` in the Setup frame, metres.
    pub position_m: [f64; 2],
    /// Front-centre velocity `[vx, vy]` in the Setup frame, m/s.
    pub velocity_mps: [f64; 2],
    /// Vehicle heading in the Setup frame, radians counter-clockwise from `x`.
    pub heading_rad: f64,
}

impl ReferenceSample {
    /// Horizontal distance from the Setup origin, metres: the paper's "reference distance" `d`.
    #[must_use]
    pub fn range_m(&self) -> f64 {
        self.position_m[0].hypot(self.position_m[1])
    }
}

/// A reference trajectory: samples in time order.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ReferenceTrack {
    /// The samples, sorted by time.
    pub samples: Vec<ReferenceSample>,
}

/// Wraps an angle to `(-pi, pi]` (trajx-core's [`trajx_core::wrap_angle`]).
pub use trajx_core::wrap_angle as wrap_pi;

fn lerp_sample(a: &ReferenceSample, b: &ReferenceSample, w: f64, t: Timestamp) -> ReferenceSample {
    ReferenceSample {
        t,
        position_m: trajx_core::lerp2(a.position_m, b.position_m, w),
        velocity_mps: trajx_core::lerp2(a.velocity_mps, b.velocity_mps, w),
        heading_rad: wrap_pi(trajx_core::lerp_heading_rad(
            a.heading_rad,
            b.heading_rad,
            w,
        )),
    }
}

impl ReferenceTrack {
    /// A track from samples (sorted by time here).
    #[must_use]
    pub fn new(mut samples: Vec<ReferenceSample>) -> Self {
        samples.sort_by_key(|s| s.t);
        Self { samples }
    }

    /// The sample linearly interpolated to `t` (heading on the shorter arc); `None` outside the
    /// track's time span.
    #[must_use]
    pub fn interpolate(&self, t: Timestamp) -> Option<ReferenceSample> {
        let s = &self.samples;
        let (first, last) = (s.first()?, s.last()?);
        if t < first.t || t > last.t {
            return None;
        }
        let i = s.partition_point(|p| p.t <= t);
        if i == 0 || i == s.len() {
            return Some(ReferenceSample {
                t,
                ..s[i.saturating_sub(1)]
            });
        }
        let (a, b) = (&s[i - 1], &s[i]);
        let span = b.t.secs_since(a.t);
        let w = if span > 0.0 {
            t.secs_since(a.t) / span
        } else {
            0.0
        };
        Some(lerp_sample(a, b, w, t))
    }

    /// The reference at the first time its range from the Setup origin equals `d_m` (linear
    /// interpolation of the range between consecutive samples); `None` when it never does.
    ///
    /// The first crossing is used, so a reference that passes a distance twice (turning back)
    /// is evaluated where it first reached it.
    #[must_use]
    pub fn at_range(&self, d_m: f64) -> Option<ReferenceSample> {
        for w in self.samples.windows(2) {
            let (ra, rb) = (w[0].range_m(), w[1].range_m());
            if (ra - d_m) * (rb - d_m) > 0.0 || (ra == rb && ra != d_m) {
                continue;
            }
            let f = if rb == ra {
                0.0
            } else {
                (d_m - ra) / (rb - ra)
            };
            let span_ns = w[1].t.nanos_since(w[0].t);
            let t = w[0].t.add_nanos((f * span_ns as f64).round() as i64);
            return Some(lerp_sample(&w[0], &w[1], f, t));
        }
        None
    }

    /// First and last sample times.
    #[must_use]
    pub fn span(&self) -> Option<(Timestamp, Timestamp)> {
        Some((self.samples.first()?.t, self.samples.last()?.t))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(t: f64, x: f64) -> ReferenceSample {
        ReferenceSample {
            t: Timestamp::from_secs_f64(t),
            position_m: [x, 0.0],
            velocity_mps: [-10.0, 0.0],
            heading_rad: std::f64::consts::PI,
        }
    }

    #[test]
    fn crossing_is_interpolated() {
        let r = ReferenceTrack::new(vec![s(0.0, 140.0), s(1.0, 130.0), s(2.0, 120.0)]);
        let c = r.at_range(135.0).unwrap();
        assert_eq!(c.t, Timestamp::from_secs_f64(0.5));
        assert!((c.position_m[0] - 135.0).abs() < 1e-12);
        assert!(r.at_range(100.0).is_none());
        let i = r.interpolate(Timestamp::from_secs_f64(1.25)).unwrap();
        assert!((i.position_m[0] - 127.5).abs() < 1e-12);
        assert!((wrap_pi(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
    }
}
