//! Sensor time stamps checked against receipt: each sensor's frames are compared with the
//! newest frame of that sensor the daemon accepted, and a frame whose time has run ahead of it
//! by more than the elapsed time plus a tolerance is refused before it reaches the ordering
//! window (issue 22, finding 3).
//!
//! # The rule
//!
//! For a frame with sensor time `t` received at `r`, and the newest accepted frame of the
//! same sensor (the *anchor*, `t_a`, `r_a`, `n` frames of the sensor received since it,
//! this one included), the time that has passed is
//!
//! ```text
//! elapsed = max(r - r_a, n * cycle)
//! ```
//!
//! where `cycle` is the sensor's typical interval between frames (a slowly adapting mean of
//! the accepted intervals, at most the tolerance). The frame is refused when
//! `t - t_a > elapsed + tolerance`: its time stamp lies further ahead than any clock could have
//! moved. With `r - r_a` alone this is the offset check (sensor time minus receipt time no more
//! than `tolerance` above the anchor's offset). The cadence term `n * cycle` keeps it right
//! where the two clocks run at different rates by design: under a paused tokio clock in tests
//! the receipt clock hardly moves while the data's time runs, and `trajx-rs sim stream --speed
//! N` sends N seconds of data per second. Such a sensor moves by one cycle per frame, which
//! the rule accepts; a frame that jumps seconds ahead of its predecessor does not pass either
//! term.
//!
//! Only time stamps *ahead* are refused: a frame cannot be received before it was measured,
//! while one that is behind is merely late (network, a busy host), and the ordering window
//! already counts frames that come too late for it. A frame older than the anchor is accepted
//! and leaves the anchor where it is, so one frame stamped far in the past cannot shift the
//! check either.
//!
//! # Re-learning
//!
//! Refused frames that agree with each other (each one passes the rule against the previous
//! refused one) form a streak. Once a streak has lasted `relearn_secs` (measured like
//! `elapsed`), its newest frame becomes the anchor: a sensor whose clock was re-synced to a
//! new offset is followed again after that long, instead of being refused for ever. A single
//! wild frame never starts more than a streak of one, which the next good frame ends.
//!
//! The first frame of a sensor sets its anchor.

use trajx_core::Timestamp;

/// Largest number of frames counted since the anchor (keeps `n * cycle` finite).
const MAX_FRAMES: u64 = 1 << 40;
/// Weight of a new interval in the mean cycle.
const CYCLE_WEIGHT: f64 = 0.05;

/// What [`ClockCheck::check`] decided for a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// The frame is in time.
    Accepted,
    /// The frame is ahead of the sensor's clock by more than the tolerance: refuse it.
    Refused {
        /// How far beyond the allowed time it lies, seconds.
        ahead_secs: f64,
    },
    /// The frame ends a streak of consistent refused frames that lasted the re-learning time:
    /// it is accepted, and the sensor's clock is followed from it.
    Relearned {
        /// How far the new anchor lies ahead of the old rule, seconds.
        step_secs: f64,
    },
}

/// A frame the rule is measured from.
#[derive(Debug, Clone, Copy)]
struct Anchor {
    t_ns: i64,
    r_ns: i64,
    /// Frames received since it (the one being checked included).
    frames: u64,
}

impl Anchor {
    fn new(t: Timestamp, r: Timestamp) -> Self {
        Self {
            t_ns: t.as_nanos(),
            r_ns: r.as_nanos(),
            frames: 0,
        }
    }
}

/// A run of refused frames that agree with each other.
#[derive(Debug, Clone, Copy)]
struct Streak {
    /// Its first frame (the streak's length is measured from it).
    first: Anchor,
    /// Its newest frame (the next refused frame is checked against it).
    last: Anchor,
}

/// The per-sensor check. See the [module docs](self).
#[derive(Debug, Clone)]
pub struct ClockCheck {
    tolerance_ns: f64,
    relearn_ns: f64,
    anchor: Option<Anchor>,
    streak: Option<Streak>,
    /// Mean interval between accepted frames, ns (0 before the second frame).
    cycle_ns: f64,
}

impl ClockCheck {
    /// A check refusing frames more than `tolerance_secs` ahead, re-learning a new offset
    /// after `relearn_secs` of consistent refused frames (both validated by the site
    /// configuration: finite and positive).
    #[must_use]
    pub fn new(tolerance_secs: f64, relearn_secs: f64) -> Self {
        Self {
            tolerance_ns: tolerance_secs * 1e9,
            relearn_ns: relearn_secs * 1e9,
            anchor: None,
            streak: None,
            cycle_ns: 0.0,
        }
    }

    /// How far `t`, received at `r`, lies ahead of what the anchor allows, ns (positive:
    /// beyond the tolerance).
    #[expect(
        clippy::cast_precision_loss,
        reason = "spans in ns as f64: exact to µs"
    )]
    fn beyond_ns(&self, a: &Anchor, t: Timestamp, r: Timestamp) -> f64 {
        let advance = (i128::from(t.as_nanos()) - i128::from(a.t_ns)) as f64;
        let waited = (i128::from(r.as_nanos()) - i128::from(a.r_ns)) as f64;
        let elapsed = waited.max(a.frames as f64 * self.cycle_ns);
        advance - elapsed - self.tolerance_ns
    }

    /// The streak's length so far, ns (measured like the rule's elapsed time).
    #[expect(
        clippy::cast_precision_loss,
        reason = "spans in ns as f64: exact to µs"
    )]
    fn streak_ns(&self, s: &Streak, r: Timestamp) -> f64 {
        let waited = (i128::from(r.as_nanos()) - i128::from(s.first.r_ns)) as f64;
        waited.max(s.first.frames as f64 * self.cycle_ns)
    }

    /// Checks one frame of the sensor: sensor time `t`, receipt time `received`.
    pub fn check(&mut self, t: Timestamp, received: Timestamp) -> Verdict {
        let Some(mut anchor) = self.anchor else {
            self.anchor = Some(Anchor::new(t, received));
            return Verdict::Accepted;
        };
        anchor.frames = (anchor.frames + 1).min(MAX_FRAMES);
        let beyond = self.beyond_ns(&anchor, t, received);
        if beyond <= 0.0 {
            self.streak = None;
            self.accept(anchor, t, received);
            return Verdict::Accepted;
        }
        self.anchor = Some(anchor);
        // refused: does it continue the streak of refused frames, or start one?
        let streak = match self.streak {
            Some(mut s) => {
                s.last.frames = (s.last.frames + 1).min(MAX_FRAMES);
                s.first.frames = (s.first.frames + 1).min(MAX_FRAMES);
                if self.beyond_ns(&s.last, t, received) <= 0.0 {
                    if t.as_nanos() >= s.last.t_ns {
                        s.last = Anchor {
                            frames: 0,
                            ..Anchor::new(t, received)
                        };
                    }
                    s
                } else {
                    Streak {
                        first: Anchor::new(t, received),
                        last: Anchor::new(t, received),
                    }
                }
            }
            None => Streak {
                first: Anchor::new(t, received),
                last: Anchor::new(t, received),
            },
        };
        if self.streak_ns(&streak, received) >= self.relearn_ns {
            self.streak = None;
            self.anchor = Some(Anchor::new(t, received));
            return Verdict::Relearned {
                step_secs: (beyond + self.tolerance_ns) * 1e-9,
            };
        }
        self.streak = Some(streak);
        Verdict::Refused {
            ahead_secs: beyond * 1e-9,
        }
    }

    /// Takes an accepted frame: a newer one becomes the anchor and teaches the cycle; an older
    /// one leaves both.
    fn accept(&mut self, anchor: Anchor, t: Timestamp, received: Timestamp) {
        if t.as_nanos() <= anchor.t_ns {
            self.anchor = Some(anchor);
            return;
        }
        #[expect(
            clippy::cast_precision_loss,
            reason = "spans in ns as f64: exact to µs"
        )]
        let interval = (i128::from(t.as_nanos()) - i128::from(anchor.t_ns)) as f64
            / anchor.frames.max(1) as f64;
        let interval = interval.min(self.tolerance_ns);
        self.cycle_ns = if self.cycle_ns == 0.0 {
            interval
        } else {
            self.cycle_ns + CYCLE_WEIGHT * (interval - self.cycle_ns)
        };
        self.anchor = Some(Anchor::new(t, received));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: i64 = 1_000_000;
    const S: i64 = 1_000_000_000;

    fn ts(ns: i64) -> Timestamp {
        Timestamp::from_nanos(ns)
    }

    /// A 20 Hz sensor whose frames are received `latency` after they are stamped; `receipt`
    /// maps the data time to the receipt clock (real time, or a frozen one).
    fn frames(n: i64, receipt: impl Fn(i64) -> i64) -> Vec<(Timestamp, Timestamp)> {
        (0..n)
            .map(|k| {
                let t = 1_700_000_000 * S + k * 50 * MS;
                (ts(t), ts(receipt(t)))
            })
            .collect()
    }

    fn verdicts(c: &mut ClockCheck, f: &[(Timestamp, Timestamp)]) -> Vec<Verdict> {
        f.iter().map(|(t, r)| c.check(*t, *r)).collect()
    }

    fn refused(v: &[Verdict]) -> usize {
        v.iter()
            .filter(|v| matches!(v, Verdict::Refused { .. }))
            .count()
    }

    #[test]
    fn in_time_frames_pass_in_real_time_and_under_a_frozen_receipt_clock() {
        let real = frames(2000, |t| t + 30 * MS);
        assert_eq!(
            refused(&verdicts(&mut ClockCheck::new(2.0, 30.0), &real)),
            0
        );
        // a paused test clock: receipt stands still for the whole 100 s
        let frozen = frames(2000, |_| 5 * S);
        assert_eq!(
            refused(&verdicts(&mut ClockCheck::new(2.0, 30.0), &frozen)),
            0
        );
        // ten times real time
        let fast = frames(2000, |t| t / 10);
        assert_eq!(
            refused(&verdicts(&mut ClockCheck::new(2.0, 30.0), &fast)),
            0
        );
    }

    #[test]
    fn a_frame_a_year_ahead_is_refused_and_the_next_one_accepted() {
        for receipt in [|t: i64| t + 30 * MS, |_| 5 * S] {
            let mut f = frames(100, receipt);
            f[50].0 = f[50].0.add_secs(365.0 * 86_400.0);
            let v = verdicts(&mut ClockCheck::new(2.0, 30.0), &f);
            assert!(matches!(v[50], Verdict::Refused { ahead_secs } if ahead_secs > 3e7));
            assert_eq!(refused(&v), 1, "{v:?}");
        }
    }

    #[test]
    fn five_seconds_ahead_for_ten_seconds_is_refused_throughout_then_followed_again() {
        for receipt in [|t: i64| t + 30 * MS, |_| 5 * S] {
            let mut f = frames(1000, receipt);
            // frames 200..400: 10 s at 20 Hz
            for x in &mut f[200..400] {
                x.0 = x.0.add_secs(5.0);
            }
            let v = verdicts(&mut ClockCheck::new(2.0, 30.0), &f);
            assert_eq!(refused(&v[200..400]), 200);
            assert_eq!(refused(&v), 200, "every other frame accepted");
        }
    }

    #[test]
    fn a_sustained_step_is_relearned_after_the_relearning_time() {
        let mut f = frames(1400, |t| t + 30 * MS);
        for x in &mut f[200..] {
            x.0 = x.0.add_secs(5.0);
        }
        let v = verdicts(&mut ClockCheck::new(2.0, 30.0), &f);
        // 30 s at 20 Hz refused, then followed
        let k = v
            .iter()
            .position(|v| matches!(v, Verdict::Relearned { .. }))
            .unwrap_or(usize::MAX);
        assert!((795..=805).contains(&k), "relearned at frame {k}");
        assert!(matches!(v[k], Verdict::Relearned { step_secs } if (step_secs - 5.0).abs() < 0.2));
        assert_eq!(refused(&v), k - 200);
    }

    #[test]
    fn late_frames_and_extreme_stamps_are_not_refused_and_never_panic() {
        let mut c = ClockCheck::new(2.0, 30.0);
        let f = frames(10, |t| t + 30 * MS);
        verdicts(&mut c, &f);
        // ten seconds late, and the epoch: late, not ahead
        assert_eq!(c.check(f[9].0.add_secs(-10.0), f[9].1), Verdict::Accepted);
        assert_eq!(c.check(ts(0), f[9].1), Verdict::Accepted);
        assert!(matches!(
            c.check(ts(i64::MAX), ts(i64::MIN)),
            Verdict::Refused { .. }
        ));
        assert!(matches!(
            c.check(ts(i64::MIN), ts(i64::MAX)),
            Verdict::Accepted
        ));
        assert_eq!(
            c.check(f[9].0.add_nanos(50 * MS), f[9].1),
            Verdict::Accepted
        );
    }
}
