//! A time-ordering buffer with a bounded jitter window.
//!
//! Sensors deliver their frames with different latencies, so frames reach the daemon slightly out
//! of time order. The tracker must see them in order (each frame is applied at its own time). The
//! buffer holds every frame until the newest time seen has moved `window_secs` past it, then
//! releases frames in `(t, sensor, arrival)` order. A frame that arrives after a later frame was
//! already released is *late*: it is counted and handed back to the caller, never mis-applied.
//!
//! The release rule depends only on the data's own timestamps and arrival order, not on the wall
//! clock, so a live run and an offline replay of the released frames see exactly the same
//! sequence.

use std::collections::BTreeMap;

use trajx_core::{SensorId, Timestamp};

/// Something with its own timestamp and source.
pub trait Timed {
    /// The item's own time.
    fn t(&self) -> Timestamp;
    /// The sensor it came from (the tie-breaker between equal timestamps).
    fn sensor(&self) -> SensorId;
}

/// Errors of the buffer's configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReorderError {
    /// The window must be finite and non-negative.
    #[error("reorder window_secs must be finite and >= 0, got {window_secs}")]
    BadWindow {
        /// The rejected value.
        window_secs: f64,
    },
}

/// Counters of a [`ReorderBuffer`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct ReorderStats {
    /// Items accepted into the buffer.
    pub accepted: u64,
    /// Items released in order.
    pub released: u64,
    /// Items refused because a later item had already been released.
    pub late: u64,
}

/// The buffer. See the [module docs](self).
#[derive(Debug, Clone)]
pub struct ReorderBuffer<T> {
    window_ns: i64,
    newest: Option<Timestamp>,
    released_up_to: Option<(Timestamp, SensorId)>,
    seq: u64,
    held: BTreeMap<(Timestamp, SensorId, u64), T>,
    stats: ReorderStats,
}

impl<T: Timed> ReorderBuffer<T> {
    /// A buffer that holds items for `window_secs` of data time.
    ///
    /// # Errors
    /// [`ReorderError::BadWindow`] for a negative or non-finite window.
    pub fn new(window_secs: f64) -> Result<Self, ReorderError> {
        if !window_secs.is_finite() || window_secs < 0.0 {
            return Err(ReorderError::BadWindow { window_secs });
        }
        let window_ns = (window_secs * 1e9).round() as i64;
        Ok(Self {
            window_ns,
            newest: None,
            released_up_to: None,
            seq: 0,
            held: BTreeMap::new(),
            stats: ReorderStats::default(),
        })
    }

    /// Offers an item. Returns the items that are now due, in order; a late item is returned as
    /// `Err(item)` and counted.
    ///
    /// # Errors
    /// The item itself, when it is older than something already released.
    pub fn push(&mut self, item: T) -> Result<Vec<T>, T> {
        let key = (item.t(), item.sensor());
        if self.released_up_to.is_some_and(|r| key < r) {
            self.stats.late += 1;
            return Err(item);
        }
        self.stats.accepted += 1;
        self.newest = Some(self.newest.map_or(key.0, |n| n.max(key.0)));
        self.held.insert((key.0, key.1, self.seq), item);
        self.seq += 1;
        Ok(self.release_due())
    }

    fn release_due(&mut self) -> Vec<T> {
        let Some(newest) = self.newest else {
            return Vec::new();
        };
        let horizon = newest.add_nanos(-self.window_ns);
        let mut out = Vec::new();
        while let Some(entry) = self.held.first_entry() {
            if entry.key().0 > horizon {
                break;
            }
            let (t, s, _) = *entry.key();
            out.push(entry.remove());
            self.released_up_to = Some((t, s));
        }
        self.stats.released += out.len() as u64;
        out
    }

    /// Releases everything still held, in order (at shutdown or end of input).
    pub fn drain(&mut self) -> Vec<T> {
        let out: Vec<T> = std::mem::take(&mut self.held).into_values().collect();
        if let Some(last) = out.last() {
            self.released_up_to = Some((last.t(), last.sensor()));
        }
        self.stats.released += out.len() as u64;
        out
    }

    /// Number of items held.
    #[must_use]
    pub fn len(&self) -> usize {
        self.held.len()
    }

    /// True when nothing is held.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.held.is_empty()
    }

    /// The counters.
    #[must_use]
    pub fn stats(&self) -> ReorderStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[derive(Debug, Clone, PartialEq)]
    struct Item(i64, u16);
    impl Timed for Item {
        fn t(&self) -> Timestamp {
            Timestamp::from_nanos(self.0)
        }
        fn sensor(&self) -> SensorId {
            SensorId(self.1)
        }
    }

    #[test]
    fn rejects_bad_window() {
        assert!(ReorderBuffer::<Item>::new(-1.0).is_err());
        assert!(ReorderBuffer::<Item>::new(f64::NAN).is_err());
    }

    #[test]
    fn late_items_are_returned_and_counted() {
        let mut b = ReorderBuffer::new(1e-9 * 10.0).unwrap();
        assert!(b.push(Item(100, 0)).unwrap().is_empty());
        assert_eq!(b.push(Item(115, 0)).unwrap(), vec![Item(100, 0)]);
        assert_eq!(b.push(Item(99, 0)), Err(Item(99, 0)));
        assert_eq!(b.stats().late, 1);
        assert_eq!(b.drain(), vec![Item(115, 0)]);
    }

    proptest! {
        /// Any arrival order whose displacement stays inside the window comes out sorted and
        /// complete.
        #[test]
        fn sorts_within_window(mut times in proptest::collection::vec(0i64..1_000_000, 1..200), swaps in proptest::collection::vec(0usize..200, 0..50)) {
            times.sort_unstable();
            let mut arrivals: Vec<Item> = times.iter().enumerate().map(|(i, &t)| Item(t, (i % 3) as u16)).collect();
            for s in swaps { if s + 1 < arrivals.len() { arrivals.swap(s, s + 1); } }
            // the largest lateness in the arrival order: how far an item's time lies behind the
            // newest time seen before it
            let mut newest = 0;
            let mut lateness = 0;
            for a in &arrivals { lateness = lateness.max(newest - a.0); newest = newest.max(a.0); }
            let mut b = ReorderBuffer::new((lateness + 1) as f64 * 1e-9).unwrap();
            let mut out = Vec::new();
            for a in arrivals.clone() { out.extend(b.push(a).unwrap_or_default()); }
            out.extend(b.drain());
            let mut expected = arrivals;
            expected.sort_by_key(|i| (i.0, i.1));
            let got: Vec<(i64, u16)> = out.iter().map(|i| (i.0, i.1)).collect();
            let want: Vec<(i64, u16)> = expected.iter().map(|i| (i.0, i.1)).collect();
            prop_assert_eq!(got, want);
        }
    }
}
