//! A small most-recently-used list behind a lock, the store of [`crate::FeatureCache`] and
//! [`crate::ProbeCache`]: a hit moves its entry to the back, an insertion into a full list drops
//! the front (the least recently used).

use std::collections::VecDeque;
use std::sync::{Mutex, PoisonError};

#[derive(Debug)]
pub(crate) struct Mru<K, V> {
    entries: Mutex<VecDeque<(K, V)>>,
    capacity: usize,
}

impl<K: PartialEq, V: Clone> Mru<K, V> {
    /// At most `capacity` entries (at least one).
    pub(crate) fn with_capacity(capacity: usize) -> Self {
        Self { entries: Mutex::default(), capacity: capacity.max(1) }
    }

    /// The value under `key`, now the most recently used.
    pub(crate) fn get(&self, key: &K) -> Option<V> {
        let mut entries = self.entries.lock().unwrap_or_else(PoisonError::into_inner);
        let i = entries.iter().position(|(k, _)| k == key)?;
        let entry = entries.remove(i)?;
        let value = entry.1.clone();
        entries.push_back(entry);
        Some(value)
    }

    /// Keeps `value` under `key` unless an entry is there already (computed meanwhile by
    /// another caller: the same value).
    pub(crate) fn insert(&self, key: K, value: V) {
        let mut entries = self.entries.lock().unwrap_or_else(PoisonError::into_inner);
        if entries.iter().any(|(k, _)| *k == key) {
            return;
        }
        if entries.len() >= self.capacity {
            entries.pop_front();
        }
        entries.push_back((key, value));
    }

    pub(crate) fn len(&self) -> usize {
        self.entries.lock().unwrap_or_else(PoisonError::into_inner).len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_hit_is_kept_longest_and_the_least_recent_goes_first() {
        let m = Mru::with_capacity(2);
        m.insert(1, "a");
        m.insert(2, "b");
        assert_eq!(m.get(&1), Some("a"));
        m.insert(3, "c");
        assert_eq!((m.get(&2), m.get(&1), m.get(&3)), (None, Some("a"), Some("c")));
        m.insert(3, "other");
        assert_eq!((m.get(&3), m.len()), (Some("c"), 2), "the first value stays");
        assert_eq!(Mru::<u8, u8>::with_capacity(0).capacity, 1);
    }
}
