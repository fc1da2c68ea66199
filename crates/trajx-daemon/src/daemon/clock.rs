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
//! # The first frames: an anchor only once frames agree
//!
//! [`ClockCheck`] takes its first frame as the anchor, and the rule trusts the anchor: a first
//! frame stamped a year ahead would be accepted, reach the ordering window (moving it a year
//! ahead and stretching the recording to match), and every later good frame would be older
//! than the anchor, so accepted as merely late and then dropped as late by the ordering
//! window, for the rest of the run. Nothing in one frame tells a good clock from a bad one,
//! but two frames that agree do: [`ClockGate`] holds a sensor's first frames until
//! `confirm_frames` of them (`pipeline.clock_confirm_frames`, default 2) agree, and only then
//! hands them to the check, the first of them as its anchor.
//!
//! Two frames agree when the later-received one, `b`, lies from the earlier one, `a`, within
//!
//! ```text
//! -tolerance <= t_b - t_a <= max(r_b - r_a, 0) + tolerance
//! ```
//!
//! the rule's bound ahead (the sensor's cycle is not known yet, and a paused test clock's
//! receipt time stands still, but the tolerance covers a few cycles of any sensor faster than
//! half a hertz) and the tolerance behind. Held frames form groups: a new frame joins the
//! largest group whose newest frame it agrees with, or starts a group of its own. The first
//! group to reach `confirm_frames` is released, in the order received; the frames of every
//! other group are refused ([`Verdict::Disagreed`]), counted like any refused frame. A year
//! ahead first frame followed by good frames is one group of one, refused when the good frames
//! have made theirs; a stale first frame far behind goes the same way.
//!
//! The cost: a sensor's first frame waits `confirm_frames - 1` frames (one cycle by default:
//! 50 ms for a 20 Hz radar), within the ordering window of a sensor faster than 7 Hz (the
//! default window is 0.15 s). At most [`HELD_PER_CONFIRM`] times `confirm_frames` frames are
//! held (a sensor whose frames never agree): beyond that the oldest is refused. A run that ends
//! while a sensor's frames are still held ([`ClockGate::finish`]) releases the largest group of
//! at least two frames (only possible when `confirm_frames` is above 2) and refuses the rest: a
//! lone frame is never trusted. `confirm_frames = 1` trusts the first frame, as before.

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
    /// One of a sensor's first frames that the others did not agree with, or that no other
    /// agreed with before the run ended ([`ClockGate`]): refuse it.
    Disagreed {
        /// Its time minus the first agreeing frame's, seconds (negative: behind; 0 when no
        /// frames agreed).
        off_secs: f64,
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

/// Frames a [`ClockGate`] holds at most, per confirming frame.
pub const HELD_PER_CONFIRM: usize = 4;

/// One frame held by a [`ClockGate`].
#[derive(Debug)]
struct Held<T> {
    t: Timestamp,
    received: Timestamp,
    /// Order received, to refuse the oldest.
    seq: u64,
    item: T,
}

/// Held frames that agree with each other.
#[derive(Debug)]
struct Group<T> {
    frames: Vec<Held<T>>,
    /// The newest frame's time and receipt time, ns (a frame must agree with it to join).
    last: (i64, i64),
}

/// A sensor's clock check with its first frames confirmed (the [module docs](self)): items
/// (`T`, the frames) are held until `confirm_frames` of them agree, then the check runs on
/// each; every item comes out through the caller's `out` with its verdict, once.
#[derive(Debug)]
pub struct ClockGate<T> {
    check: ClockCheck,
    confirm_frames: usize,
    tolerance_ns: i128,
    /// The held groups, until a group is confirmed (`None` afterwards).
    learning: Option<Vec<Group<T>>>,
    seq: u64,
}

impl<T> ClockGate<T> {
    /// As [`ClockCheck::new`], trusting a sensor's clock once `confirm_frames` frames agree
    /// (validated by the site configuration: 1 to 16; 0 is taken as 1).
    #[must_use]
    pub fn new(tolerance_secs: f64, relearn_secs: f64, confirm_frames: usize) -> Self {
        Self {
            check: ClockCheck::new(tolerance_secs, relearn_secs),
            confirm_frames: confirm_frames.max(1),
            // a validated tolerance of at most a day, in ns
            tolerance_ns: (tolerance_secs * 1e9) as i128,
            learning: Some(Vec::new()),
            seq: 0,
        }
    }

    /// Whether `(t, r)` agrees with a group whose newest frame is `last`.
    fn agrees(&self, last: (i64, i64), t: Timestamp, r: Timestamp) -> bool {
        let advance = i128::from(t.as_nanos()) - i128::from(last.0);
        let waited = (i128::from(r.as_nanos()) - i128::from(last.1)).max(0);
        (-self.tolerance_ns..=waited + self.tolerance_ns).contains(&advance)
    }

    /// Checks one frame (time `t`, received at `received`); `out` gets each frame decided now
    /// with its verdict: this one, or none while it is held, or the held frames it confirms
    /// (in the order received) and those it refuses.
    pub fn check(
        &mut self,
        t: Timestamp,
        received: Timestamp,
        item: T,
        out: &mut impl FnMut(T, Verdict),
    ) {
        let Some(mut groups) = self.learning.take() else {
            out(item, self.check.check(t, received));
            return;
        };
        let seq = self.seq;
        self.seq += 1;
        let frame = Held {
            t,
            received,
            seq,
            item,
        };
        let joined = groups
            .iter()
            .enumerate()
            .filter(|(_, g)| self.agrees(g.last, t, received))
            .max_by_key(|(i, g)| (g.frames.len(), std::cmp::Reverse(*i)))
            .map(|(i, _)| i);
        let i = match joined {
            Some(i) => {
                let g = &mut groups[i];
                if t.as_nanos() >= g.last.0 {
                    g.last = (t.as_nanos(), received.as_nanos());
                }
                g.frames.push(frame);
                i
            }
            None => {
                groups.push(Group {
                    frames: vec![frame],
                    last: (t.as_nanos(), received.as_nanos()),
                });
                groups.len() - 1
            }
        };
        if groups[i].frames.len() >= self.confirm_frames {
            let confirmed = groups.swap_remove(i);
            self.release(confirmed, groups, out);
            return;
        }
        // a sensor whose frames never agree: refuse the oldest beyond the bound
        let held: usize = groups.iter().map(|g| g.frames.len()).sum();
        if held > HELD_PER_CONFIRM * self.confirm_frames
            && let Some(oldest) = groups
                .iter()
                .enumerate()
                .min_by_key(|(_, g)| g.frames.first().map_or(u64::MAX, |f| f.seq))
                .map(|(i, _)| i)
        {
            let f = groups[oldest].frames.remove(0);
            out(f.item, Verdict::Disagreed { off_secs: 0.0 });
            groups.retain(|g| !g.frames.is_empty());
        }
        self.learning = Some(groups);
    }

    /// The end of the run: a sensor's frames still held are decided (the largest group of at
    /// least two frames released, every other frame refused).
    pub fn finish(&mut self, out: &mut impl FnMut(T, Verdict)) {
        let Some(mut groups) = self.learning.take() else {
            return;
        };
        let largest = groups
            .iter()
            .enumerate()
            .filter(|(_, g)| g.frames.len() >= 2)
            .max_by_key(|(i, g)| (g.frames.len(), std::cmp::Reverse(*i)))
            .map(|(i, _)| i);
        match largest {
            Some(i) => {
                let confirmed = groups.swap_remove(i);
                self.release(confirmed, groups, out);
            }
            None => {
                for f in groups.into_iter().flat_map(|g| g.frames) {
                    out(f.item, Verdict::Disagreed { off_secs: 0.0 });
                }
            }
        }
    }

    /// Ends the learning: the confirmed group's frames go through the check (the first of
    /// them its anchor), every other held frame is refused.
    fn release(
        &mut self,
        confirmed: Group<T>,
        others: Vec<Group<T>>,
        out: &mut impl FnMut(T, Verdict),
    ) {
        let first = confirmed.frames.first().map_or(0, |f| f.t.as_nanos());
        for f in confirmed.frames {
            out(f.item, self.check.check(f.t, f.received));
        }
        for f in others.into_iter().flat_map(|g| g.frames) {
            let off_secs = (i128::from(f.t.as_nanos()) - i128::from(first)) as f64 * 1e-9;
            out(f.item, Verdict::Disagreed { off_secs });
        }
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

    /// Every frame through a gate, finished at the end: the verdicts in the order the frames
    /// came out, with each frame's index.
    fn gated(confirm: usize, f: &[(Timestamp, Timestamp)]) -> Vec<(usize, Verdict)> {
        let mut g = ClockGate::new(2.0, 30.0, confirm);
        let mut out = Vec::new();
        for (i, (t, r)) in f.iter().enumerate() {
            g.check(*t, *r, i, &mut |i, v| out.push((i, v)));
        }
        g.finish(&mut |i, v| out.push((i, v)));
        out
    }

    fn accepted_indices(out: &[(usize, Verdict)]) -> Vec<usize> {
        out.iter()
            .filter(|(_, v)| matches!(v, Verdict::Accepted | Verdict::Relearned { .. }))
            .map(|(i, _)| *i)
            .collect()
    }

    #[test]
    fn a_first_frame_a_year_ahead_never_anchors_the_clock() {
        for receipt in [|t: i64| t + 30 * MS, |_| 5 * S] {
            for confirm in [2, 3] {
                let mut f = frames(100, receipt);
                f[0].0 = f[0].0.add_secs(365.0 * 86_400.0);
                let out = gated(confirm, &f);
                assert_eq!(out.len(), 100, "every frame decided once");
                assert!(
                    matches!(out.iter().find(|(i, _)| *i == 0), Some((_, Verdict::Disagreed { off_secs })) if *off_secs > 3e7),
                    "{out:?}"
                );
                // every good frame accepted, in the order received
                assert_eq!(accepted_indices(&out), (1..100).collect::<Vec<_>>());
            }
        }
        // trusting the first frame (the check before): it anchors, the good frames are
        // accepted only as older than it, and the year-ahead frame goes on
        let mut f = frames(10, |t| t + 30 * MS);
        f[0].0 = f[0].0.add_secs(365.0 * 86_400.0);
        assert_eq!(accepted_indices(&gated(1, &f)), (0..10).collect::<Vec<_>>());
    }

    #[test]
    fn good_first_frames_are_held_one_cycle_and_released_in_order() {
        for receipt in [|t: i64| t + 30 * MS, |_| 5 * S, |t: i64| t / 10] {
            let f = frames(200, receipt);
            let mut g = ClockGate::new(2.0, 30.0, 2);
            let mut out = Vec::new();
            g.check(f[0].0, f[0].1, 0, &mut |i, v| out.push((i, v)));
            assert!(out.is_empty(), "the first frame is held");
            for (i, (t, r)) in f.iter().enumerate().skip(1) {
                g.check(*t, *r, i, &mut |i, v| out.push((i, v)));
            }
            assert_eq!(accepted_indices(&out), (0..200).collect::<Vec<_>>());
        }
    }

    #[test]
    fn a_stale_first_frame_is_refused_and_disagreeing_frames_are_held_within_bounds() {
        let mut f = frames(20, |t| t + 30 * MS);
        f[0].0 = f[0].0.add_secs(-600.0);
        let out = gated(2, &f);
        assert!(
            matches!(out.iter().find(|(i, _)| *i == 0), Some((_, Verdict::Disagreed { off_secs })) if *off_secs < -500.0)
        );
        assert_eq!(accepted_indices(&out), (1..20).collect::<Vec<_>>());
        // frames a minute apart each: none agrees with another, at most 4 x 2 are held
        let wild: Vec<_> = (0..50)
            .map(|k| (ts(1_700_000_000 * S + k * 60 * S), ts(5 * S)))
            .collect();
        let mut g = ClockGate::new(2.0, 30.0, 2);
        let mut decided = 0;
        for (i, (t, r)) in wild.iter().enumerate() {
            g.check(*t, *r, i, &mut |_, v| {
                assert!(matches!(v, Verdict::Disagreed { .. }));
                decided += 1;
            });
            assert!(
                i + 1 - decided <= HELD_PER_CONFIRM * 2,
                "{} held",
                i + 1 - decided
            );
        }
        g.finish(&mut |_, _| decided += 1);
        assert_eq!(decided, 50);
    }

    #[test]
    fn at_the_end_a_lone_frame_is_refused_and_an_agreeing_pair_released() {
        let f = frames(2, |t| t + 30 * MS);
        let out = gated(2, &f[..1]);
        assert!(
            matches!(out[..], [(0, Verdict::Disagreed { .. })]),
            "{out:?}"
        );
        let out = gated(3, &f);
        assert_eq!(accepted_indices(&out), vec![0, 1]);
    }
}
