//! The bounded queue in front of the writer thread, handing records over in batches.
//!
//! `std::sync::mpsc::sync_channel` hands records over one at a time: when the producer is
//! faster than the writer (replay, a burst) the queue is full, every record the writer takes
//! wakes the blocked producer for one slot, and on a shared or single core each record costs
//! two context switches (the writer ran at a sixth of the bare `mcap` crate's rate on small
//! messages). Here the writer takes up to half the capacity under one lock and wakes a
//! blocked producer once per batch; a producer wakes the writer only when it is waiting.
//! Records the writer has taken but not yet handled still count against the capacity, so
//! [`LogConfig::queue_capacity`](super::LogConfig::queue_capacity) bounds what is buffered,
//! as before.

use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

struct State<T> {
    items: VecDeque<T>,
    /// Records the receiver took in its current batch (still counted against the capacity).
    in_hand: usize,
    senders: usize,
    receiver_alive: bool,
    receiver_waiting: bool,
    senders_waiting: usize,
    /// Most items held at once (queued plus in hand).
    peak: usize,
}

struct Shared<T> {
    state: Mutex<State<T>>,
    not_empty: Condvar,
    not_full: Condvar,
    capacity: usize,
}

impl<T> Shared<T> {
    fn lock(&self) -> MutexGuard<'_, State<T>> {
        // A panic while holding the lock leaves the queue consistent (every update is a
        // single step), so a poisoned lock is used as it is.
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// Why a send failed; the item is handed back.
pub(super) enum SendError<T> {
    /// The queue is full (from [`Sender::try_send`], or [`Sender::send_timeout`] after its
    /// wait).
    Full(T),
    /// The receiver is gone.
    Disconnected(T),
}

/// Why a receive returned nothing.
#[derive(Debug, PartialEq, Eq)]
pub(super) enum RecvError {
    /// Nothing arrived in time.
    Timeout,
    /// Every sender is gone and the queue is empty.
    Disconnected,
}

/// The sending side (cloneable).
pub(super) struct Sender<T> {
    shared: Arc<Shared<T>>,
}

/// The receiving side.
pub(super) struct Receiver<T> {
    shared: Arc<Shared<T>>,
}

/// A queue holding at most `capacity` items (at least one).
pub(super) fn bounded<T>(capacity: usize) -> (Sender<T>, Receiver<T>) {
    let capacity = capacity.max(1);
    let shared = Arc::new(Shared {
        state: Mutex::new(State {
            items: VecDeque::with_capacity(capacity.min(1 << 16)),
            in_hand: 0,
            senders: 1,
            receiver_alive: true,
            receiver_waiting: false,
            senders_waiting: 0,
            peak: 0,
        }),
        not_empty: Condvar::new(),
        not_full: Condvar::new(),
        capacity,
    });
    (
        Sender {
            shared: Arc::clone(&shared),
        },
        Receiver { shared },
    )
}

impl<T> Sender<T> {
    fn push(&self, mut st: MutexGuard<'_, State<T>>, item: T) {
        st.items.push_back(item);
        st.peak = st.peak.max(st.items.len() + st.in_hand);
        let wake = st.receiver_waiting;
        drop(st);
        if wake {
            self.shared.not_empty.notify_one();
        }
    }

    /// Queues `item` unless the queue is full or the receiver is gone.
    pub(super) fn try_send(&self, item: T) -> Result<(), SendError<T>> {
        let st = self.shared.lock();
        if !st.receiver_alive {
            return Err(SendError::Disconnected(item));
        }
        if st.items.len() + st.in_hand >= self.shared.capacity {
            return Err(SendError::Full(item));
        }
        self.push(st, item);
        Ok(())
    }

    /// Queues `item`, waiting while the queue is full.
    pub(super) fn send(&self, item: T) -> Result<(), SendError<T>> {
        self.send_until(item, None)
    }

    /// Queues `item`, waiting at most `timeout` while the queue is full; then it is handed
    /// back as [`SendError::Full`].
    pub(super) fn send_timeout(&self, item: T, timeout: Duration) -> Result<(), SendError<T>> {
        // a timeout too large for the clock waits without limit
        self.send_until(item, Some(Instant::now().checked_add(timeout)))
    }

    /// `deadline`: `None` waits without limit, `Some(None)` too (a deadline past the clock's
    /// range).
    fn send_until(&self, item: T, deadline: Option<Option<Instant>>) -> Result<(), SendError<T>> {
        let mut st = self.shared.lock();
        loop {
            if !st.receiver_alive {
                return Err(SendError::Disconnected(item));
            }
            if st.items.len() + st.in_hand < self.shared.capacity {
                self.push(st, item);
                return Ok(());
            }
            st.senders_waiting += 1;
            st = match deadline.flatten() {
                None => self
                    .shared
                    .not_full
                    .wait(st)
                    .unwrap_or_else(PoisonError::into_inner),
                Some(at) => {
                    let left = at.saturating_duration_since(Instant::now());
                    if left.is_zero() {
                        st.senders_waiting -= 1;
                        return Err(SendError::Full(item));
                    }
                    self.shared
                        .not_full
                        .wait_timeout(st, left)
                        .unwrap_or_else(PoisonError::into_inner)
                        .0
                }
            };
            st.senders_waiting -= 1;
        }
    }

    /// Items held now (queued, and in the receiver's current batch), and the most held at
    /// once so far.
    pub(super) fn backlog(&self) -> (usize, usize) {
        let st = self.shared.lock();
        (st.items.len() + st.in_hand, st.peak)
    }
}

impl<T> Clone for Sender<T> {
    fn clone(&self) -> Self {
        self.shared.lock().senders += 1;
        Self {
            shared: Arc::clone(&self.shared),
        }
    }
}

impl<T> Drop for Sender<T> {
    fn drop(&mut self) {
        let mut st = self.shared.lock();
        st.senders -= 1;
        let wake = st.senders == 0 && st.receiver_waiting;
        drop(st);
        if wake {
            self.shared.not_empty.notify_one();
        }
    }
}

impl<T> std::fmt::Debug for Sender<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sender")
            .field("capacity", &self.shared.capacity)
            .finish_non_exhaustive()
    }
}

impl<T> Receiver<T> {
    /// Waits up to `timeout` for items, then moves up to half the capacity of them (at least
    /// one) into `batch`, which must be empty: the previous batch counts as handled.
    pub(super) fn recv_batch(
        &self,
        batch: &mut VecDeque<T>,
        timeout: Duration,
    ) -> Result<(), RecvError> {
        debug_assert!(batch.is_empty());
        let mut st = self.shared.lock();
        st.in_hand = 0;
        if st.items.is_empty() {
            if st.senders_waiting > 0 {
                self.shared.not_full.notify_all();
            }
            if st.senders == 0 {
                return Err(RecvError::Disconnected);
            }
            st.receiver_waiting = true;
            let (guard, _) = self
                .shared
                .not_empty
                .wait_timeout_while(st, timeout, |s| s.items.is_empty() && s.senders > 0)
                .unwrap_or_else(PoisonError::into_inner);
            st = guard;
            st.receiver_waiting = false;
            if st.items.is_empty() {
                return Err(if st.senders == 0 {
                    RecvError::Disconnected
                } else {
                    RecvError::Timeout
                });
            }
        }
        let take = st.items.len().min((self.shared.capacity / 2).max(1));
        if take == st.items.len() {
            std::mem::swap(&mut st.items, batch);
        } else {
            batch.extend(st.items.drain(..take));
        }
        st.in_hand = take;
        let wake = st.senders_waiting > 0;
        drop(st);
        if wake {
            self.shared.not_full.notify_all();
        }
        Ok(())
    }
}

impl<T> Drop for Receiver<T> {
    fn drop(&mut self) {
        let mut st = self.shared.lock();
        st.receiver_alive = false;
        let queued = std::mem::take(&mut st.items);
        st.in_hand = 0;
        drop(st);
        self.shared.not_full.notify_all();
        drop(queued);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batches_keep_order_and_count_against_the_capacity() {
        let (tx, rx) = bounded::<u32>(4);
        for i in 0..4 {
            assert!(tx.try_send(i).is_ok());
        }
        assert!(matches!(tx.try_send(9), Err(SendError::Full(9))));
        let mut batch = VecDeque::new();
        rx.recv_batch(&mut batch, Duration::ZERO).ok();
        assert_eq!(batch, [0, 1]);
        // the batch in hand still occupies its slots
        assert!(matches!(tx.try_send(9), Err(SendError::Full(9))));
        batch.clear();
        rx.recv_batch(&mut batch, Duration::ZERO).ok();
        assert_eq!(batch, [2, 3]);
        assert!(tx.try_send(4).is_ok());
        assert!(tx.try_send(5).is_ok());
        assert!(matches!(tx.try_send(9), Err(SendError::Full(9))));
        batch.clear();
        drop(tx);
        rx.recv_batch(&mut batch, Duration::ZERO).ok();
        assert_eq!(batch, [4, 5]);
        batch.clear();
        assert_eq!(
            rx.recv_batch(&mut batch, Duration::ZERO),
            Err(RecvError::Disconnected)
        );
    }

    #[test]
    fn a_blocked_sender_is_released_and_a_gone_receiver_refuses() {
        let (tx, rx) = bounded::<u32>(2);
        let tx2 = tx.clone();
        let producer = std::thread::spawn(move || (0..100).all(|i| tx2.send(i).is_ok()));
        let mut got = Vec::new();
        let mut batch = VecDeque::new();
        while got.len() < 100 {
            if rx.recv_batch(&mut batch, Duration::from_secs(60)).is_ok() {
                got.extend(batch.drain(..));
            }
        }
        assert!(producer.join().unwrap_or(false));
        assert_eq!(got, (0..100).collect::<Vec<_>>());
        drop(rx);
        assert!(matches!(tx.send(1), Err(SendError::Disconnected(1))));
        assert!(matches!(tx.try_send(2), Err(SendError::Disconnected(2))));
    }
}
