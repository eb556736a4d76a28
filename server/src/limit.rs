//! Admission control for CPU-heavy work (renders, upload parsing): a fixed number of slots
//! (default: one per core) and a short bounded queue. A request that finds the slots and the
//! queue full is refused at once (503 with `Retry-After`) instead of queueing forever.
//!
//! A [`Slot`] is moved into the blocking task that does the work, so a slot stays taken until
//! the work really ends, even when the client has gone or the deadline answered it first: the
//! limit bounds CPU use, not just open requests.

use crate::error::AppError;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use tokio::sync::{OwnedSemaphorePermit, Semaphore};

#[derive(Debug)]
pub struct Limiter {
    slots: Arc<Semaphore>,
    /// Admitted requests: running plus waiting.
    admitted: Arc<AtomicUsize>,
    max_running: usize,
    max_waiting: usize,
    retry_after: u64,
}

/// Holds one admission (running or waiting); releases it on drop.
#[derive(Debug)]
struct Admission(Arc<AtomicUsize>);

impl Drop for Admission {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::AcqRel);
    }
}

/// A running slot.
#[derive(Debug)]
pub struct Slot {
    _permit: OwnedSemaphorePermit,
    _admission: Admission,
}

impl Limiter {
    /// `max_running` slots (at least 1) and room for `max_waiting` more requests to wait.
    #[must_use]
    pub fn new(max_running: usize, max_waiting: usize, retry_after: u64) -> Self {
        let max_running = max_running.max(1);
        Self {
            slots: Arc::new(Semaphore::new(max_running)),
            admitted: Arc::default(),
            max_running,
            max_waiting,
            retry_after,
        }
    }

    /// Waits for a slot, or refuses at once when all slots and queue places are taken. The wait
    /// itself is bounded by the caller's deadline.
    pub async fn acquire(&self) -> Result<Slot, AppError> {
        let limit = self.max_running + self.max_waiting;
        let admitted = self.admitted.fetch_add(1, Ordering::AcqRel);
        let admission = Admission(self.admitted.clone());
        if admitted >= limit {
            return Err(AppError::unavailable(
                "overloaded",
                format!(
                    "the server is busy: {} running and {} waiting (its limits); try again shortly",
                    self.max_running, self.max_waiting
                ),
                self.retry_after,
            ));
        }
        let permit = self.slots.clone().acquire_owned().await.map_err(AppError::internal)?;
        Ok(Slot { _permit: permit, _admission: admission })
    }

    /// Slots in use.
    #[must_use]
    pub fn running(&self) -> usize {
        self.max_running - self.slots.available_permits()
    }

    /// Requests admitted and waiting for a slot.
    #[must_use]
    pub fn waiting(&self) -> usize {
        self.admitted.load(Ordering::Acquire).saturating_sub(self.running())
    }

    #[must_use]
    pub fn max_running(&self) -> usize {
        self.max_running
    }

    #[must_use]
    pub fn retry_after(&self) -> u64 {
        self.retry_after
    }
}
