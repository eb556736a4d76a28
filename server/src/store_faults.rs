//! Faults the volume store can be told to simulate, so its tests reach the failure paths of a
//! real disk without root or a small filesystem: a disk that fills after a number of bytes, and
//! a folder that refuses writes.
//!
//! A real store uses [`Faults::default`] (none). The store routes every byte it writes (objects
//! and names) through [`Faults::writer`], and asks [`Faults::read_only`] when it opens.

use std::io::{self, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

/// Which faults to simulate (none by default).
#[derive(Clone, Debug, Default)]
pub struct Faults {
    /// Bytes that may still be written before every write fails as a full disk (`ENOSPC`).
    space: Option<Arc<AtomicU64>>,
    /// Open the store as if its folder were not writable.
    read_only: bool,
}

impl Faults {
    /// The disk is full after `bytes` more bytes (shared by every writer of the store).
    #[must_use]
    pub fn disk_full_after(bytes: u64) -> Self {
        Self { space: Some(Arc::new(AtomicU64::new(bytes))), ..Self::default() }
    }

    /// The store's folder refuses writes (as a read-only mount or a folder of another user).
    #[must_use]
    pub fn read_only() -> Self {
        Self { read_only: true, ..Self::default() }
    }

    /// Whether the folder is to be taken as not writable.
    #[must_use]
    pub fn is_read_only(&self) -> bool {
        self.read_only
    }

    /// Sets the space left to `bytes` (for a test that fills the disk after some writes).
    pub fn set_space(&self, bytes: u64) {
        if let Some(s) = &self.space {
            s.store(bytes, Ordering::SeqCst);
        }
    }

    /// `out`, failing with [`io::ErrorKind::StorageFull`] once the space runs out.
    pub fn writer<W: Write>(&self, out: W) -> FaultyWriter<W> {
        FaultyWriter { out, space: self.space.clone() }
    }
}

/// A writer that runs out of space when its [`Faults`] say so (else it passes bytes through).
#[derive(Debug)]
pub struct FaultyWriter<W> {
    out: W,
    space: Option<Arc<AtomicU64>>,
}

impl<W> FaultyWriter<W> {
    pub fn into_inner(self) -> W {
        self.out
    }
}

impl<W: Write> Write for FaultyWriter<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let Some(space) = &self.space else { return self.out.write(buf) };
        let left = space.load(Ordering::SeqCst);
        if left == 0 && !buf.is_empty() {
            return Err(io::Error::new(io::ErrorKind::StorageFull, "No space left on device (simulated)"));
        }
        let take = buf.len().min(usize::try_from(left).unwrap_or(usize::MAX));
        let n = self.out.write(&buf[..take])?;
        space.fetch_sub(n as u64, Ordering::SeqCst);
        Ok(n)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_disk_takes_what_fits_then_fails() {
        let f = Faults::disk_full_after(5);
        let mut w = f.writer(Vec::new());
        let err = w.write_all(b"abcdefgh").unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::StorageFull);
        assert_eq!(w.into_inner(), b"abcde");
        let mut none = Faults::default().writer(Vec::new());
        none.write_all(b"abcdefgh").unwrap();
        assert_eq!(none.into_inner(), b"abcdefgh");
    }
}
