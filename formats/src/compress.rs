//! Bounded gzip and zlib decompression (pure Rust, via `flate2`'s `miniz_oxide` backend).
//!
//! Nothing here inflates more than the caller's limit: a stream that would inflate past what the
//! header implies (plus [`SLACK`] bytes) is stopped and reported as
//! [`FormatError::DecompressedTooLarge`], so a decompression bomb costs at most that much memory.
//! The initial buffer is also capped at 1032 times the compressed size (DEFLATE's maximum
//! ratio), so a lying header over a tiny stream cannot make us reserve gigabytes up front.
//! Every byte a stream produces is also counted against the parse's [`Inflation`] budget.

use std::io::Read;

use flate2::read::{MultiGzDecoder, ZlibDecoder};

use crate::error::widen;
use crate::{Format, FormatError, Inflation};

/// Extra decompressed bytes tolerated after the data a header implies (padding some writers add).
pub const SLACK: usize = 4096;

/// DEFLATE cannot expand input by more than about 1032:1; used to cap up-front reservations.
const MAX_RATIO: usize = 1032;

/// Whether `bytes` start with the gzip magic `1f 8b`.
#[must_use]
pub fn is_gzip(bytes: &[u8]) -> bool {
    bytes.starts_with(&[0x1f, 0x8b])
}

/// A decompressing reader that reads exact amounts and checks what is left.
pub(crate) struct Inflate<R: Read> {
    inner: R,
    format: Format,
    codec: &'static str,
    compressed_len: usize,
    produced: usize,
    budget: Inflation,
}

/// A gzip stream over `bytes` (concatenated gzip members are read as one stream).
pub(crate) fn gzip<'b>(format: Format, bytes: &'b [u8], budget: &Inflation) -> Inflate<MultiGzDecoder<&'b [u8]>> {
    wrap(format, "gzip", bytes.len(), MultiGzDecoder::new(bytes), budget)
}

/// A zlib stream over `bytes`.
pub(crate) fn zlib<'b>(format: Format, bytes: &'b [u8], budget: &Inflation) -> Inflate<ZlibDecoder<&'b [u8]>> {
    wrap(format, "zlib", bytes.len(), ZlibDecoder::new(bytes), budget)
}

/// Wraps any decompressing reader (e.g. a zip entry) with the same checks.
pub(crate) fn wrap<R: Read>(
    format: Format,
    codec: &'static str,
    compressed_len: usize,
    inner: R,
    budget: &Inflation,
) -> Inflate<R> {
    Inflate { inner, format, codec, compressed_len, produced: 0, budget: budget.clone() }
}

impl<R: Read> Inflate<R> {
    /// Reads exactly `n` decompressed bytes; fewer is [`FormatError::Truncated`] naming `what`.
    pub(crate) fn read_exact_vec(&mut self, n: usize, what: &str) -> Result<Vec<u8>, FormatError> {
        self.budget.check(self.format, self.codec, what, widen(n))?;
        let mut out = Vec::with_capacity(n.min(self.compressed_len.saturating_mul(MAX_RATIO).max(64)));
        let got = (&mut self.inner).take(widen(n)).read_to_end(&mut out).map_err(|e| self.error(&e))?;
        self.budget.charge(self.format, self.codec, what, widen(got))?;
        self.produced = self.produced.saturating_add(got);
        if got < n {
            return Err(FormatError::truncated(
                self.format,
                format!("{what} after {} decompression", self.codec),
                n,
                got,
            ));
        }
        Ok(out)
    }

    /// Reads the whole rest of the stream, at most `limit` bytes: a stream that would inflate
    /// past it is [`FormatError::DecompressedTooLarge`] (for data whose size no header states).
    pub(crate) fn read_within(&mut self, limit: usize, what: &str) -> Result<Vec<u8>, FormatError> {
        let mut out = Vec::with_capacity(limit.min(self.compressed_len.saturating_mul(4)).min(1 << 20));
        let got =
            (&mut self.inner).take(widen(limit).saturating_add(1)).read_to_end(&mut out).map_err(|e| self.error(&e))?;
        if got > limit {
            return Err(FormatError::DecompressedTooLarge {
                format: self.format,
                codec: self.codec,
                limit: widen(limit),
            });
        }
        self.budget.charge(self.format, self.codec, what, widen(got))?;
        self.produced = self.produced.saturating_add(got);
        Ok(out)
    }

    /// Skips `n` decompressed bytes.
    pub(crate) fn skip(&mut self, n: usize, what: &str) -> Result<(), FormatError> {
        self.budget.check(self.format, self.codec, what, widen(n))?;
        let got =
            std::io::copy(&mut (&mut self.inner).take(widen(n)), &mut std::io::sink()).map_err(|e| self.error(&e))?;
        self.budget.charge(self.format, self.codec, what, got)?;
        let got = usize::try_from(got).unwrap_or(usize::MAX);
        self.produced = self.produced.saturating_add(got);
        if got < n {
            return Err(FormatError::truncated(
                self.format,
                format!("{what} after {} decompression", self.codec),
                n,
                got,
            ));
        }
        Ok(())
    }

    /// Checks the rest of the stream: up to [`SLACK`] trailing bytes are tolerated (and counted
    /// in the returned value); more is [`FormatError::DecompressedTooLarge`]. A corrupt tail
    /// (bad CRC, truncated member) is [`FormatError::Decompress`].
    pub(crate) fn finish(mut self) -> Result<usize, FormatError> {
        let limit = widen(self.produced).saturating_add(widen(SLACK));
        let rest = std::io::copy(&mut (&mut self.inner).take(widen(SLACK).saturating_add(1)), &mut std::io::sink())
            .map_err(|e| self.error(&e))?;
        if rest > widen(SLACK) {
            return Err(FormatError::DecompressedTooLarge { format: self.format, codec: self.codec, limit });
        }
        self.budget.charge(self.format, self.codec, "trailing bytes", rest)?;
        Ok(usize::try_from(rest).unwrap_or(SLACK))
    }

    fn error(&self, e: &std::io::Error) -> FormatError {
        FormatError::Decompress { format: self.format, codec: self.codec, detail: e.to_string() }
    }
}

/// Inflates `bytes` (gzip) to exactly `skip + n` bytes and returns the last `n`; pushes a note when
/// trailing bytes were ignored.
pub(crate) fn gunzip_exact(
    format: Format,
    bytes: &[u8],
    skip: usize,
    n: usize,
    what: &str,
    notes: &mut Vec<String>,
    budget: &Inflation,
) -> Result<Vec<u8>, FormatError> {
    let mut z = gzip(format, bytes, budget);
    z.skip(skip, what)?;
    let out = z.read_exact_vec(n, what)?;
    trailing_note(z.finish()?, what, notes);
    Ok(out)
}

/// Like [`gunzip_exact`] for a zlib stream.
pub(crate) fn unzlib_exact(
    format: Format,
    bytes: &[u8],
    n: usize,
    what: &str,
    notes: &mut Vec<String>,
    budget: &Inflation,
) -> Result<Vec<u8>, FormatError> {
    let mut z = zlib(format, bytes, budget);
    let out = z.read_exact_vec(n, what)?;
    trailing_note(z.finish()?, what, notes);
    Ok(out)
}

pub(crate) fn trailing_note(extra: usize, what: &str, notes: &mut Vec<String>) {
    if extra > 0 {
        notes.push(format!("{extra} bytes after the {what} were ignored"));
    }
}
