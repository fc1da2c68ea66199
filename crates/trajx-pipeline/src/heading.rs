//! Driving direction from a track's history (paper III-B: "we geometrically compensate for
//! this error by using driving direction information from the object's history"), for the
//! camera footpoint correction.
//!
//! **Why not the filter's velocity.** The correction moves the footpoint sideways by about
//! `(L / 2) sin(beta)` for a vehicle of length `L` seen at angle `beta` to its heading. A
//! heading taken from the velocity of a filter that the *corrected* footpoints drive closes a
//! loop: a heading error `d` shifts the next footpoints by `(L / 2) d` sideways, which the
//! filter reads as lateral velocity, which turns the heading further the same way. Its time
//! constant is about `L / (2 |v|)`, 0.3 s for a 12 m truck at 20 m/s, so camera-only tracks
//! of trucks swung 0.6 m from side to side about a steady raw footpoint and broke on the gate
//! (merge_short, vehicle 6), while the filter's heading standard deviation (0.02 rad) claimed
//! the heading was well known.
//!
//! **The chord.** [`TrackHistory`] keeps each live track's recent positions and gives the
//! direction of its displacement over a baseline of at least
//! [`crate::FootpointPolicy::min_baseline_lengths`] vehicle lengths (and at least
//! [`crate::FootpointPolicy::min_baseline_m`]). A heading error `d` that persists shifts the
//! newest position by `(L / 2) d` but the baseline of `b >= k L` turns the chord by only
//! `(L / 2) d / b <= d / (2 k)`: with `k = 2` the loop gain is at most 1/4 and an error dies
//! out instead of growing. The chord is the heading at the middle of the baseline (on a curving
//! ramp it lags by half the baseline); its standard deviation is the two positions' spread
//! across the chord over its length.

use std::collections::{BTreeMap, VecDeque};

use trajx_core::{Timestamp, TrackId, TrackState};

use crate::site::{FootpointPolicy, HeadingHint, nominal_length_m};

#[derive(Debug, Clone, Copy)]
struct Sample {
    t: Timestamp,
    position_m: [f64; 2],
    /// Position covariance (upper-left block of the state's).
    cov: [[f64; 2]; 2],
}

/// Recent positions of the live tracks (see the [module docs](self)).
#[derive(Debug, Clone, Default)]
pub struct TrackHistory {
    tracks: BTreeMap<TrackId, VecDeque<Sample>>,
}

impl TrackHistory {
    /// An empty history.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Records the states of one tracker step; forgets samples older than `keep_secs` before
    /// each state's time.
    pub fn record(&mut self, states: &[TrackState], keep_secs: f64) {
        for s in states {
            let h = self.tracks.entry(s.track_id).or_default();
            if h.back().is_some_and(|b| b.t >= s.t) {
                continue;
            }
            h.push_back(Sample {
                t: s.t,
                position_m: s.position_m,
                cov: [
                    [s.covariance[0][0], s.covariance[0][1]],
                    [s.covariance[1][0], s.covariance[1][1]],
                ],
            });
            while h.front().is_some_and(|f| s.t.secs_since(f.t) > keep_secs) {
                h.pop_front();
            }
        }
    }

    /// Forgets every track not in `live`.
    pub fn retain_live(&mut self, live: &[TrackState]) {
        if self.tracks.len() > live.len()
            || !live.iter().all(|s| self.tracks.contains_key(&s.track_id))
        {
            self.tracks
                .retain(|id, _| live.iter().any(|s| s.track_id == *id));
        }
    }

    /// Number of tracks with a history.
    #[must_use]
    pub fn len(&self) -> usize {
        self.tracks.len()
    }

    /// True when no track has a history.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.tracks.is_empty()
    }

    /// The heading of `state`'s track from its history, when `policy` trusts it: the track is
    /// confirmed, it has moved at least the baseline since a recorded sample, and the chord's
    /// standard deviation is at most [`FootpointPolicy::max_heading_std_rad`].
    #[must_use]
    pub fn heading_of(&self, state: &TrackState, policy: &FootpointPolicy) -> Option<HeadingHint> {
        if !state.confirmed {
            return None;
        }
        let h = self.tracks.get(&state.track_id)?;
        let new = h.back()?;
        let baseline_m = (policy.min_baseline_lengths * nominal_length_m(state.class))
            .max(policy.min_baseline_m);
        // the newest sample at least the baseline behind the newest
        let old = h.iter().rev().find(|o| {
            (new.position_m[0] - o.position_m[0]).hypot(new.position_m[1] - o.position_m[1])
                >= baseline_m
        })?;
        let d = [
            new.position_m[0] - old.position_m[0],
            new.position_m[1] - old.position_m[1],
        ];
        let len = d[0].hypot(d[1]);
        let n = [-d[1] / len, d[0] / len];
        let across = |c: &[[f64; 2]; 2]| {
            n[0] * n[0] * c[0][0] + 2.0 * n[0] * n[1] * c[0][1] + n[1] * n[1] * c[1][1]
        };
        let std = (across(&new.cov) + across(&old.cov)).max(0.0).sqrt() / len;
        (std.is_finite() && std <= policy.max_heading_std_rad).then(|| HeadingHint {
            heading_rad: d[1].atan2(d[0]),
            heading_std_rad: std,
            class: state.class,
        })
    }
}

#[cfg(test)]
mod tests {

    use super::*;
    use trajx_core::ObjectClass;
    use trajx_core::Sensors;

    fn state(t_secs: f64, x: f64, y: f64, class: ObjectClass) -> TrackState {
        let mut covariance = [[0.0; 4]; 4];
        covariance[0][0] = 1.0;
        covariance[1][1] = 0.01;
        covariance[2][2] = 1.0;
        covariance[3][3] = 1.0;
        TrackState {
            track_id: TrackId(1),
            t: Timestamp::from_secs_f64(t_secs),
            position_m: [x, y],
            velocity_mps: [-20.0, 0.0],
            covariance,
            bbox: None,
            class,
            confirmed: true,
            sensors: Sensors::CAMERA,
            length_m: None,
            width_m: None,
        }
    }

    #[test]
    fn the_chord_over_two_vehicle_lengths_gives_the_heading() {
        let p = FootpointPolicy::default();
        let mut h = TrackHistory::new();
        // a car approaching at 20 m/s drifting left at 1 m/s, 25 Hz
        for k in 0..10 {
            let t = f64::from(k) * 0.04;
            h.record(
                &[state(t, 120.0 - 20.0 * t, 1.0 * t, ObjectClass::Car)],
                5.0,
            );
        }
        // 0.36 s, 7.2 m: less than two car lengths
        let now = state(0.36, 112.8, 0.36, ObjectClass::Car);
        assert!(h.heading_of(&now, &p).is_none());
        for k in 10..20 {
            let t = f64::from(k) * 0.04;
            h.record(
                &[state(t, 120.0 - 20.0 * t, 1.0 * t, ObjectClass::Car)],
                5.0,
            );
        }
        let now = state(0.76, 104.8, 0.76, ObjectClass::Car);
        let hint = h.heading_of(&now, &p).unwrap();
        assert!((hint.heading_rad - 1f64.atan2(-20.0)).abs() < 1e-9);
        // across the chord (y, and x at 1/20 of it): sqrt(0.01 + 0.01 + 2 * 1.0 / 400) m over
        // a chord of 9.2-10 m
        assert!(
            (0.0155..0.0175).contains(&hint.heading_std_rad),
            "{}",
            hint.heading_std_rad
        );
        // a truck needs 24 m
        let truck = state(0.76, 104.8, 0.76, ObjectClass::Truck);
        assert!(h.heading_of(&truck, &p).is_none());
        // unconfirmed tracks lend nothing; forgotten tracks neither
        let mut tentative = now.clone();
        tentative.confirmed = false;
        assert!(h.heading_of(&tentative, &p).is_none());
        h.retain_live(&[]);
        assert!(h.is_empty());
        assert!(h.heading_of(&now, &p).is_none());
    }

    #[test]
    fn old_samples_are_forgotten() {
        let mut h = TrackHistory::new();
        for k in 0..200 {
            let t = f64::from(k) * 0.04;
            h.record(&[state(t, 200.0 - 20.0 * t, 0.0, ObjectClass::Car)], 2.0);
        }
        let samples = h.tracks.values().next().unwrap();
        assert!(samples.len() <= 51, "{}", samples.len());
    }
}
