//! Finalisation of a finished track into a [`Trajectory`] (paper III-D): RTS smoothing, one
//! class, one set of dimensions, heading, optional resampling to a fixed rate.
//!
//! * **Class**: score-weighted vote over the track's camera detections; radar class guesses vote
//!   with `radar_class_weight` times their existence probability (1 when not reported).
//!   `Unknown` wins only when nothing else has a vote. The votes of every class go with the
//!   trajectory ([`Trajectory::class_votes`]).
//! * **Dimensions**: the width comes from the camera's `width_m` when the camera saw the track,
//!   else from the radar; length and height from the radar only. Each is a trimmed mean
//!   (`trim_fraction` of the values dropped at each end, by value) weighted by
//!   `1 / (1 + (range / range_half_weight_m)^2)`, the range being the measurement's distance
//!   from the Setup origin (the sensor mount), so that near measurements count more.
//! * **Heading**: `atan2(vy, vx)` of the smoothed velocity while the speed is at least
//!   `min_heading_speed_mps`; below, the previous heading is held (leading slow samples take the
//!   first heading of a moving sample; a track that never moves gets the radar's reported
//!   heading if any, else 0).
//! * **Samples**: one per smoothed step; steps sharing a timestamp (a camera frame and a radar
//!   cycle at the same instant) are merged into the later one, sensors united. With
//!   `resample_hz`, the samples are instead on a grid from the first step's time at that rate;
//!   grid points that coincide with a step keep its kind, the others are
//!   [`SampleKind::Interpolated`] with the exact RTS estimate at that time
//!   ([`crate::smooth::interpolate`]).
//!
//! Deterministic: the same track gives the same trajectory, bit for bit (no hashing, no
//! parallelism, fixed summation order).

use serde::{Deserialize, Serialize};
use trajx_core::{
    ClassVotes, ObjectClass, SampleKind, Sensors, Timestamp, Trajectory, TrajectoryFrame,
    TrajectoryPoint,
};

use crate::TrackError;
use crate::error::{check_positive, check_range};
use crate::history::{FinishedTrack, Observed, best_class};
use crate::kalman::{Gaussian, cov4_from};
use crate::smooth::{SmoothedSample, interpolate, smooth};

/// Weight of a measurement by its range: `1 / (1 + (range / half)^2)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeWeight {
    /// Range at which the weight is one half, metres.
    pub half_m: f64,
}

impl RangeWeight {
    /// With the given half-weight range.
    #[must_use]
    pub const fn new(half_m: f64) -> Self {
        Self { half_m }
    }

    /// The weight at `range_m`.
    #[must_use]
    pub fn weight(&self, range_m: f64) -> f64 {
        let q = range_m / self.half_m;
        1.0 / (1.0 + q * q)
    }
}

/// Parameters of [`finalise`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FinaliseConfig {
    /// Resample to this rate, Hz (`None`: one sample per filter step; default `None`).
    pub resample_hz: Option<f64>,
    /// Fraction of the dimension values dropped at each end, `[0, 0.5)` (default 0.1).
    pub trim_fraction: f64,
    /// Range at which a measurement's dimension weight halves, metres (default 50 m).
    pub range_half_weight_m: f64,
    /// Below this speed the heading is held, m/s (default 1.0).
    pub min_heading_speed_mps: f64,
    /// Weight of a radar class guess relative to a camera detection of score 1, `[0, 1]`
    /// (default 0.25: radars classify coarsely).
    pub radar_class_weight: f64,
}

impl Default for FinaliseConfig {
    fn default() -> Self {
        Self {
            resample_hz: None,
            trim_fraction: 0.1,
            range_half_weight_m: 50.0,
            min_heading_speed_mps: 1.0,
            radar_class_weight: 0.25,
        }
    }
}

impl FinaliseConfig {
    /// Checks every field.
    ///
    /// # Errors
    /// [`TrackError::InvalidConfig`] naming the first bad field.
    pub fn validate(&self) -> Result<(), TrackError> {
        if let Some(hz) = self.resample_hz {
            check_positive("resample_hz", hz)?;
        }
        check_range(
            "trim_fraction",
            self.trim_fraction,
            0.0,
            0.499,
            "must lie in [0, 0.5)",
        )?;
        check_positive("range_half_weight_m", self.range_half_weight_m)?;
        check_range(
            "min_heading_speed_mps",
            self.min_heading_speed_mps,
            0.0,
            f64::MAX,
            "must be finite and >= 0",
        )?;
        check_range(
            "radar_class_weight",
            self.radar_class_weight,
            0.0,
            1.0,
            "must lie in [0, 1]",
        )
    }
}

/// Trimmed, weighted mean of `(value, weight)` pairs; `None` when empty.
#[must_use]
pub fn trimmed_weighted_mean(values: &mut [(f64, f64)], trim_fraction: f64) -> Option<f64> {
    values.sort_by(|a, b| a.0.total_cmp(&b.0));
    let k = (values.len() as f64 * trim_fraction).floor() as usize;
    let kept = values.get(k..values.len().saturating_sub(k))?;
    let (mut sw, mut swx) = (0.0, 0.0);
    for &(x, w) in kept {
        sw += w;
        swx += w * x;
    }
    (sw > 0.0).then(|| swx / sw)
}

fn dims_and_class(
    track: &FinishedTrack,
    cfg: &FinaliseConfig,
) -> (
    ObjectClass,
    ClassVotes,
    Option<f64>,
    Option<f64>,
    Option<f64>,
    Option<f64>,
) {
    let rw = RangeWeight::new(cfg.range_half_weight_m);
    let mut votes = [0.0; 5];
    let (mut cam_w, mut rad_w, mut rad_l, mut rad_h) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut radar_heading = None;
    let ok = |v: f64| v.is_finite() && v > 0.0;
    for s in &track.steps {
        match track.observation(s) {
            Some(Observed::Camera { measurement: m, .. }) => {
                votes[m.detection.class.index()] += m.detection.score;
                let w = rw.weight(m.position_m[0].hypot(m.position_m[1]));
                if let Some(x) = m.width_m.filter(|&x| ok(x)) {
                    cam_w.push((x, w));
                }
            }
            Some(Observed::Radar { measurement: m, .. }) => {
                let o = &m.object;
                let p = o
                    .existence_probability
                    .filter(|p| p.is_finite())
                    .unwrap_or(1.0);
                votes[o.class.index()] += cfg.radar_class_weight * p;
                let w = rw.weight(m.position_m[0].hypot(m.position_m[1]));
                if let Some(x) = o.width_m.filter(|&x| ok(x)) {
                    rad_w.push((x, w));
                }
                if let Some(x) = o.length_m.filter(|&x| ok(x)) {
                    rad_l.push((x, w));
                }
                if let Some(x) = o.height_m.filter(|&x| ok(x)) {
                    rad_h.push((x, w));
                }
                if radar_heading.is_none() {
                    radar_heading = o.heading_rad.filter(|h| h.is_finite());
                }
            }
            None => {}
        }
    }
    let tf = cfg.trim_fraction;
    let width =
        trimmed_weighted_mean(&mut cam_w, tf).or_else(|| trimmed_weighted_mean(&mut rad_w, tf));
    (
        best_class(&votes),
        ClassVotes::from_array(votes),
        trimmed_weighted_mean(&mut rad_l, tf),
        width,
        trimmed_weighted_mean(&mut rad_h, tf),
        radar_heading,
    )
}

fn point(t: Timestamp, g: &Gaussian, kind: SampleKind, sensors: Sensors) -> TrajectoryPoint {
    TrajectoryPoint {
        t,
        position_m: [g.x[0], g.x[1]],
        velocity_mps: [g.x[2], g.x[3]],
        heading_rad: 0.0,
        covariance: cov4_from(&g.p),
        kind,
        sensors,
        lane: None,
    }
}

/// Smooths and finalises a finished track into a trajectory in the Setup frame.
///
/// # Errors
/// [`TrackError::InvalidConfig`] for a bad config, and the errors of [`smooth`].
pub fn finalise(track: &FinishedTrack, cfg: &FinaliseConfig) -> Result<Trajectory, TrackError> {
    cfg.validate()?;
    let samples = smooth(track)?;
    let mut points: Vec<TrajectoryPoint> = Vec::with_capacity(samples.len());
    match cfg.resample_hz {
        None => {
            for s in &samples {
                let p = point(s.t, &s.smoothed, s.kind, s.sensors);
                match points.last_mut() {
                    Some(last) if last.t == s.t => {
                        let sensors = last.sensors.union(p.sensors);
                        let measured = last.kind == SampleKind::Measured;
                        *last = p;
                        last.sensors = sensors;
                        if measured {
                            last.kind = SampleKind::Measured;
                        }
                    }
                    _ => points.push(p),
                }
            }
        }
        Some(hz) => resample(track, &samples, hz, &mut points)?,
    }
    let (class, class_votes, length_m, width_m, height_m, radar_heading) =
        dims_and_class(track, cfg);
    // heading
    let moving = |p: &TrajectoryPoint| {
        p.velocity_mps[0].hypot(p.velocity_mps[1]) >= cfg.min_heading_speed_mps
    };
    let mut held = points
        .iter()
        .find(|p| moving(p))
        .map(|p| p.velocity_mps[1].atan2(p.velocity_mps[0]))
        .or(radar_heading)
        .unwrap_or(0.0);
    for p in &mut points {
        if moving(p) {
            held = p.velocity_mps[1].atan2(p.velocity_mps[0]);
        }
        p.heading_rad = held;
    }
    Ok(Trajectory {
        track_id: track.track_id,
        class,
        class_votes,
        length_m,
        width_m,
        height_m,
        frame: TrajectoryFrame::Setup,
        points,
    })
}

fn resample(
    track: &FinishedTrack,
    samples: &[SmoothedSample],
    hz: f64,
    points: &mut Vec<TrajectoryPoint>,
) -> Result<(), TrackError> {
    let (Some(first), Some(last)) = (samples.first(), samples.last()) else {
        return Ok(());
    };
    let period_ns = ((1e9 / hz).round() as i64).max(1);
    let mut t = first.t;
    while t <= last.t {
        // the last sample at or before t
        let i = samples.partition_point(|s| s.t <= t).saturating_sub(1);
        let a = &samples[i];
        if a.t == t {
            points.push(point(t, &a.smoothed, a.kind, a.sensors));
        } else if let (Some(step), Some(b)) = (track.steps.get(i), samples.get(i + 1)) {
            let g = interpolate(&track.model, step, b, t)?;
            points.push(point(t, &g, SampleKind::Interpolated, Sensors::NONE));
        }
        t = t.add_nanos(period_ns);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trimmed_mean_drops_the_extremes_and_weights_the_rest() {
        let mut v: Vec<(f64, f64)> = (0..10).map(|i| (1.8, 1.0 + f64::from(i))).collect();
        v.push((10.0, 100.0));
        v.push((-5.0, 100.0));
        // 12 values, trim 0.1 -> one dropped at each end: the two outliers
        assert!((trimmed_weighted_mean(&mut v, 0.1).unwrap() - 1.8).abs() < 1e-12);
        let mut w = vec![(1.0, 3.0), (2.0, 1.0)];
        assert!((trimmed_weighted_mean(&mut w, 0.1).unwrap() - 1.25).abs() < 1e-12);
        assert!(trimmed_weighted_mean(&mut [], 0.1).is_none());
    }

    #[test]
    fn range_weight_halves_at_the_half_range() {
        let w = RangeWeight::new(50.0);
        assert!((w.weight(0.0) - 1.0).abs() < 1e-12);
        assert!((w.weight(50.0) - 0.5).abs() < 1e-12);
        assert!(w.weight(200.0) < w.weight(100.0));
    }
}
