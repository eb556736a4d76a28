//! The inflation budget: one count, per parse (a server passes one per request), of the bytes
//! every decompressing path produces: gzip and zlib streams, zip entries (DICOM archives and
//! `.npz`), deflated DICOM data sets, RLE and JPEG frames. Nested archives inflate through the
//! same paths, so they count against the same budget.
//!
//! A header's declared size is checked by [`crate::Limits`] before anything is inflated; this
//! budget bounds what a whole set of files inflates together (twelve deflated DICOM files, each
//! within the per-volume limit, still add up), counted as the bytes come out. Past it the parse
//! stops with [`FormatError::InflationBudget`], which names the budget and how to raise it.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::{Format, FormatError};

/// A shared count of inflated bytes against a limit. Clones share the count, so every parser a
/// request reaches through one [`crate::Limits`] charges the same budget.
#[derive(Clone, Debug)]
pub struct Inflation(Arc<Budget>);

#[derive(Debug)]
struct Budget {
    limit: u64,
    used: AtomicU64,
    /// How a caller raises the limit, quoted in the error (a server's flag, an API field).
    raise: String,
}

impl Inflation {
    /// A budget of `limit` inflated bytes; `raise` says how to raise it (e.g. a command-line
    /// flag), for the error message.
    #[must_use]
    pub fn new(limit: u64, raise: impl Into<String>) -> Self {
        Self(Arc::new(Budget { limit, used: AtomicU64::new(0), raise: raise.into() }))
    }

    /// The limit in bytes.
    #[must_use]
    pub fn limit(&self) -> u64 {
        self.0.limit
    }

    /// Bytes inflated so far.
    #[must_use]
    pub fn used(&self) -> u64 {
        self.0.used.load(Ordering::Acquire)
    }

    /// Bytes that may still be inflated.
    #[must_use]
    pub fn left(&self) -> u64 {
        self.limit().saturating_sub(self.used())
    }

    /// Counts `n` more inflated bytes of `what`; past the limit the count is left as it was and
    /// the parse is refused.
    pub(crate) fn charge(&self, format: Format, codec: &'static str, what: &str, n: u64) -> Result<(), FormatError> {
        let mut used = self.used();
        loop {
            let next = used.checked_add(n).filter(|&t| t <= self.limit());
            let Some(next) = next else {
                return Err(self.exceeded(format, codec, what, n));
            };
            match self.0.used.compare_exchange_weak(used, next, Ordering::AcqRel, Ordering::Acquire) {
                Ok(_) => return Ok(()),
                Err(now) => used = now,
            }
        }
    }

    /// Refuses up front when `n` bytes are known to be more than what is left.
    pub(crate) fn check(&self, format: Format, codec: &'static str, what: &str, n: u64) -> Result<(), FormatError> {
        if n > self.left() { Err(self.exceeded(format, codec, what, n)) } else { Ok(()) }
    }

    pub(crate) fn exceeded(&self, format: Format, codec: &'static str, what: &str, n: u64) -> FormatError {
        FormatError::InflationBudget {
            format,
            codec,
            what: what.to_owned(),
            needed: n,
            used: self.used(),
            limit: self.limit(),
            raise: self.0.raise.clone(),
        }
    }
}
