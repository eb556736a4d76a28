//! Where a file's data set is: the file's own bytes, or a deflated stream (Deflated Explicit VR
//! Little Endian) that is inflated when read and not kept inflated, so a series of deflated files
//! holds at most one of them inflated at a time.

use std::borrow::Cow;
use std::io::Read;

use crate::error::widen;
use crate::{Format, FormatError, Limits};

#[derive(Clone, Debug)]
pub(crate) enum Body<'a> {
    /// The data set is these bytes of the file.
    Plain(&'a [u8]),
    /// The data set is the inflation of `compressed`, `len` bytes long (measured when the header
    /// was read, and counted then against the request's inflation budget).
    Deflated { compressed: &'a [u8], len: usize },
}

/// Inflates the deflated data set `compressed` of `file` the first time, counting it against the
/// request's inflation budget: at most one volume's bytes, and never past what the request may
/// still inflate. Every deflated file of a request is counted, though only one is held at a time.
pub(crate) fn inflate_first(file: &str, compressed: &[u8], limits: &Limits) -> Result<Vec<u8>, FormatError> {
    let budget = &limits.inflation;
    let cap = limits.max_bytes.min(budget.left()).saturating_add(1);
    let mut out = Vec::new();
    flate2::read::DeflateDecoder::new(compressed)
        .take(cap)
        .read_to_end(&mut out)
        .map_err(|e| err(file, format!("deflated data set does not inflate: {e}")))?;
    if widen(out.len()) > limits.max_bytes {
        return Err(FormatError::DecompressedTooLarge {
            format: Format::Dicom,
            codec: "deflate",
            limit: limits.max_bytes,
        });
    }
    budget.charge(Format::Dicom, "deflate", &format!("the data set of `{file}`"), widen(out.len()))?;
    Ok(out)
}

/// An error of `file`'s data set as a whole (what the header's errors name as "data set").
fn err(file: &str, message: String) -> FormatError {
    FormatError::Dicom { file: file.to_owned(), tag: "data set".to_owned(), message }
}

impl<'a> Body<'a> {
    /// The data set's bytes: borrowed from the file, or inflated again (exactly the `len` bytes
    /// the first inflation gave and the budget counted, so not counted a second time).
    pub(crate) fn bytes(&self, file: &str) -> Result<Cow<'a, [u8]>, FormatError> {
        match *self {
            Body::Plain(b) => Ok(Cow::Borrowed(b)),
            Body::Deflated { compressed, len } => {
                let mut out = Vec::with_capacity(len);
                flate2::read::DeflateDecoder::new(compressed)
                    .take(widen(len).saturating_add(1))
                    .read_to_end(&mut out)
                    .map_err(|e| err(file, format!("deflated data set does not inflate: {e}")))?;
                if out.len() != len {
                    return Err(err(
                        file,
                        format!("deflated data set inflated to {} bytes, {len} when its header was read", out.len()),
                    ));
                }
                Ok(Cow::Owned(out))
            }
        }
    }
}
