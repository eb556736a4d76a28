//! Admission by bytes: the memory that renders and slices in flight allocate for their output
//! (image buffers, PNG bytes, refinement accumulators) is reserved from one budget before the
//! work starts, so a burst of large requests is refused with 503 and `Retry-After` instead of
//! allocating past it. A request that could never fit the whole budget is a 413 naming it.
//!
//! A [`Reservation`] moves into the blocking task with the work, like a [`crate::limit::Slot`],
//! and gives its bytes back when the work really ends.

use crate::error::AppError;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Bytes reserved by the work in flight, against a limit.
#[derive(Debug)]
pub struct WorkBudget {
    max: usize,
    used: AtomicUsize,
    retry_after: u64,
}

/// Bytes held by one request until it is dropped.
#[derive(Debug)]
pub struct Reservation {
    budget: Arc<WorkBudget>,
    bytes: usize,
}

impl Drop for Reservation {
    fn drop(&mut self) {
        self.budget.used.fetch_sub(self.bytes, Ordering::AcqRel);
    }
}

impl WorkBudget {
    #[must_use]
    pub fn new(max: usize, retry_after: u64) -> Self {
        Self { max, used: AtomicUsize::new(0), retry_after }
    }

    /// Reserves `bytes` for `what` (e.g. "a 2048 x 2048 render"): a 413 naming `field` when it is
    /// more than the whole budget, a 503 `overloaded` when the work in flight leaves too little.
    pub fn reserve(self: &Arc<Self>, bytes: usize, what: &str, field: &str) -> Result<Reservation, AppError> {
        if bytes > self.max {
            return Err(AppError::too_large(
                field,
                format!(
                    "{what} needs {bytes} bytes of output buffers, more than this server's work budget of {} bytes \
                     (--max-work-mb)",
                    self.max
                ),
                format!("at most {} bytes of output buffers a request", self.max),
            ));
        }
        let mut used = self.used.load(Ordering::Acquire);
        loop {
            let next = used.saturating_add(bytes);
            if next > self.max {
                return Err(AppError::unavailable(
                    "overloaded",
                    format!(
                        "the server is busy: {what} needs {bytes} bytes of output buffers and the work in flight holds \
                         {used} of its {} bytes (--max-work-mb); try again shortly",
                        self.max
                    ),
                    self.retry_after,
                ));
            }
            match self.used.compare_exchange_weak(used, next, Ordering::AcqRel, Ordering::Acquire) {
                Ok(_) => return Ok(Reservation { budget: self.clone(), bytes }),
                Err(now) => used = now,
            }
        }
    }

    /// Bytes reserved now.
    #[must_use]
    pub fn used(&self) -> usize {
        self.used.load(Ordering::Acquire)
    }

    #[must_use]
    pub fn max(&self) -> usize {
        self.max
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reservations_are_bounded_and_given_back() {
        let b = Arc::new(WorkBudget::new(100, 1));
        let a = b.reserve(60, "a", "width").unwrap();
        assert_eq!(b.reserve(50, "b", "width").unwrap_err().code, "overloaded");
        assert_eq!(b.reserve(101, "c", "width").unwrap_err().code, "too_large");
        drop(a);
        assert_eq!(b.used(), 0);
        let _b = b.reserve(100, "d", "width").unwrap();
        assert_eq!(b.used(), 100);
    }
}
