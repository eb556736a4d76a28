//! The last classification of macrocells of one volume, kept for its next frames
//! ([`KeptClassification`]): what the web viewer's bands, the server's requests and the perf
//! suite's orbits share instead of each frame classifying (and building the reach map) anew.
//! Above [`crate::render`], whose keyed hand-over ([`Prepared::with_empty_space`]) it uses: a
//! frame leaps by a kept classification only under an equal key, so keeping one changes no pixel
//! and no counter.

use crate::render::{Classified, Prepared};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

/// The last classification made for one volume, and how many were made. Shared by reference
/// between threads (the lock is held only to look and to store, never while classifying).
#[derive(Debug, Default)]
pub struct KeptClassification {
    last: Mutex<Option<Classified>>,
    made: AtomicU64,
}

impl KeptClassification {
    /// `prepared` (a frame of the volume this keeper is for), leaping by the kept classification
    /// when its key is the frame's, else by a new one, which is kept instead. A frame that
    /// classifies nothing (leaping off, Levoy's pipeline, the other modes) is returned as it is.
    #[must_use]
    pub fn apply<'a>(&self, prepared: Prepared<'a>) -> Prepared<'a> {
        let Some(key) = prepared.class_key() else { return prepared };
        let lock = || self.last.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        let kept = lock().as_ref().filter(|c| c.0 == key).cloned();
        let classified = match kept {
            Some(c) => c,
            None => {
                let c = prepared.classify_under(key);
                self.made.fetch_add(1, Ordering::Relaxed);
                *lock() = Some(c.clone());
                c
            }
        };
        prepared.with_empty_space(classified)
    }

    /// How many classifications [`KeptClassification::apply`] has made.
    #[must_use]
    pub fn made(&self) -> u64 {
        self.made.load(Ordering::Relaxed)
    }

    /// Bytes held (the eight reach maps of the kept classification, a byte a macrocell each).
    #[must_use]
    pub fn byte_size(&self) -> usize {
        self.last.lock().unwrap_or_else(std::sync::PoisonError::into_inner).as_ref().map_or(0, |c| c.1.byte_size())
    }
}
