//! The last few messages of a topic by stamp, so that a service can consume exactly
//! the stamps its rule says (lockstep: all inputs of cycle k; realtime: cycle k's
//! trigger with the newest other inputs).

use msgs::Stamped;
use std::collections::VecDeque;

/// The most recent messages of a topic an estimator keeps: a restarted or
/// hot-swapped one catches up over at most this many cycles, and publishes them at
/// once (the logger's queues hold such a burst).
pub const BACKLOG: usize = 256;

/// A bounded store of recent messages, newest last.
#[derive(Clone, Debug)]
pub struct Inbox<T> {
    items: VecDeque<T>,
    cap: usize,
}

impl<T: Stamped + Copy> Inbox<T> {
    /// Keeps up to `cap` messages.
    pub fn new(cap: usize) -> Self {
        Inbox {
            items: VecDeque::with_capacity(cap),
            cap: cap.max(1),
        }
    }

    /// Adds a message (drops the oldest when full).
    pub fn push(&mut self, m: T) {
        if self.items.len() == self.cap {
            self.items.pop_front();
        }
        self.items.push_back(m);
    }

    /// The message of cycle `k`, if it came.
    pub fn get(&self, k: u64) -> Option<T> {
        self.items.iter().rev().find(|m| m.stamp() == k).copied()
    }

    /// The oldest message with a stamp at least `k`.
    pub fn first_from(&self, k: u64) -> Option<T> {
        self.items
            .iter()
            .filter(|m| m.stamp() >= k)
            .min_by_key(|m| m.stamp())
            .copied()
    }

    /// The newest message with a stamp at most `k`.
    pub fn latest_up_to(&self, k: u64) -> Option<T> {
        self.items.iter().rev().find(|m| m.stamp() <= k).copied()
    }

    /// Forgets everything older than cycle `k`.
    pub fn drop_before(&mut self, k: u64) {
        while self.items.front().is_some_and(|m| m.stamp() < k) {
            self.items.pop_front();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::Sensor;

    fn s(k: u64) -> Sensor {
        Sensor {
            stamp: k,
            ..Sensor::default()
        }
    }

    #[test]
    fn finds_by_stamp_and_latest() {
        let mut b = Inbox::new(3);
        for k in [1, 2, 4, 5] {
            b.push(s(k));
        }
        assert!(b.get(1).is_none(), "dropped when full");
        assert_eq!(b.get(4).unwrap().stamp, 4);
        assert_eq!(b.latest_up_to(3).unwrap().stamp, 2);
        assert_eq!(b.first_from(3).unwrap().stamp, 4);
        b.drop_before(5);
        assert!(b.get(4).is_none());
        assert_eq!(b.latest_up_to(9).unwrap().stamp, 5);
    }
}
