//! DICOM data elements: the Part 10 file meta information and a bounded walk over a data set
//! that keeps the top-level elements a caller asks for (as byte ranges) and skips the rest.
//!
//! Every length is checked against the bytes left before it is used; sequences of undefined
//! length are skipped item by item to a nesting depth of [`MAX_DEPTH`]; nothing is allocated
//! beyond one entry per kept element and one range per pixel-data fragment.

use std::ops::Range;

/// `(gggg,eeee)` packed as `gggg << 16 | eeee`.
pub(crate) type Tag = u32;

pub(crate) const ITEM: Tag = 0xFFFE_E000;
pub(crate) const ITEM_END: Tag = 0xFFFE_E00D;
pub(crate) const SEQUENCE_END: Tag = 0xFFFE_E0DD;
pub(crate) const PIXEL_DATA: Tag = 0x7FE0_0010;
pub(crate) const TRANSFER_SYNTAX: Tag = 0x0002_0010;
const UNDEFINED: u32 = 0xFFFF_FFFF;

/// Deepest nesting of sequences of undefined length that is walked.
pub(crate) const MAX_DEPTH: usize = 16;

/// Why an element could not be read: the tag it was in (if known) and what was wrong.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct ElementError {
    pub tag: Option<Tag>,
    pub message: String,
}

impl ElementError {
    fn new(tag: Option<Tag>, message: impl Into<String>) -> Self {
        Self { tag, message: message.into() }
    }
}

/// How the data set is encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Encoding {
    pub explicit: bool,
    pub big_endian: bool,
}

impl Encoding {
    pub(crate) const IMPLICIT_LE: Self = Self { explicit: false, big_endian: false };
    pub(crate) const EXPLICIT_LE: Self = Self { explicit: true, big_endian: false };
    pub(crate) const EXPLICIT_BE: Self = Self { explicit: true, big_endian: true };
}

/// A kept top-level element: its VR when the encoding states it, and where its value lies.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Found {
    pub tag: Tag,
    pub vr: Option<[u8; 2]>,
    pub value: Range<usize>,
}

/// The kept elements of a data set, and the fragments of encapsulated pixel data (after the
/// basic offset table) when the Pixel Data element had undefined length.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub(crate) struct Dataset {
    pub elements: Vec<Found>,
    pub fragments: Option<Vec<Range<usize>>>,
}

impl Dataset {
    pub(crate) fn get(&self, tag: Tag) -> Option<&Found> {
        self.elements.iter().find(|f| f.tag == tag)
    }
}

/// Where the file's data set starts and how it is encoded, from the Part 10 header (preamble,
/// `DICM`, group 0002) or, for files without one, from the first element.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Preamble {
    /// Transfer Syntax UID (0002,0010); `None` for a file without meta information.
    pub transfer_syntax: Option<String>,
    /// Offset of the first data-set element.
    pub start: usize,
    /// The encoding guessed for a file without meta information.
    pub guessed: Option<Encoding>,
}

/// Reads the file meta information. `Ok(None)`: the bytes are not DICOM (no `DICM` at 128, and
/// not a bare data set starting with a group 0002 or 0008 element).
pub(crate) fn preamble(bytes: &[u8]) -> Result<Option<Preamble>, ElementError> {
    let meta_start = if bytes.get(128..132) == Some(b"DICM") {
        132
    } else if bytes.get(0..2) == Some(&[0x02, 0x00]) && looks_explicit(bytes) {
        0
    } else if bytes.get(0..2) == Some(&[0x08, 0x00]) && bytes.len() >= 8 {
        let enc = if looks_explicit(bytes) { Encoding::EXPLICIT_LE } else { Encoding::IMPLICIT_LE };
        return Ok(Some(Preamble { transfer_syntax: None, start: 0, guessed: Some(enc) }));
    } else {
        return Ok(None);
    };
    let mut r = Reader { bytes, pos: meta_start, enc: Encoding::EXPLICIT_LE };
    let mut ts = None;
    while r.peek_group() == Some(0x0002) {
        let (tag, vr, len) = r.header()?;
        let value = r.value(tag, len)?;
        if tag == TRANSFER_SYNTAX {
            ts = Some(text(bytes.get(value).unwrap_or_default()));
        }
        let _ = vr;
    }
    Ok(Some(Preamble { transfer_syntax: ts, start: r.pos, guessed: None }))
}

/// Whether bytes 4..6 read as an explicit VR (two upper-case letters).
fn looks_explicit(bytes: &[u8]) -> bool {
    matches!(bytes.get(4..6), Some([a, b]) if a.is_ascii_uppercase() && b.is_ascii_uppercase())
}

/// Walks the data set in `bytes[start..]` and keeps the top-level elements for which `keep`
/// holds. Pixel Data of undefined length is split into its fragments.
pub(crate) fn read_dataset(
    bytes: &[u8],
    start: usize,
    enc: Encoding,
    keep: impl Fn(Tag) -> bool,
) -> Result<Dataset, ElementError> {
    let mut r = Reader { bytes, pos: start, enc };
    let mut out = Dataset::default();
    while r.pos < bytes.len() {
        let (tag, vr, len) = r.header()?;
        if tag == ITEM_END || tag == SEQUENCE_END || tag == ITEM {
            return Err(ElementError::new(Some(tag), "delimiter outside a sequence"));
        }
        if len == UNDEFINED {
            if tag == PIXEL_DATA {
                out.fragments = Some(r.fragments()?);
                continue;
            }
            // A sequence (SQ, or UN, whose undefined-length content is implicit VR LE).
            let inner = if vr == Some(*b"UN") { Encoding::IMPLICIT_LE } else { r.enc };
            let saved = r.enc;
            r.enc = inner;
            let start = r.pos;
            let skipped = r.skip_sequence(tag, 1);
            r.enc = saved;
            skipped?;
            // A kept sequence: its items and delimiter, for `items` to walk.
            if keep(tag) && vr != Some(*b"UN") {
                out.elements.push(Found { tag, vr: Some(*b"SQ"), value: start..r.pos });
            }
            continue;
        }
        let value = r.value(tag, len)?;
        if keep(tag) {
            out.elements.push(Found { tag, vr, value });
        }
    }
    Ok(out)
}

/// The elements of `bytes[range]` (an item's content) for which `keep` holds, as
/// [`read_dataset`] reads a data set (ranges stay offsets into `bytes`).
pub(crate) fn read_in(
    bytes: &[u8],
    range: Range<usize>,
    enc: Encoding,
    keep: impl Fn(Tag) -> bool,
) -> Result<Dataset, ElementError> {
    let within = bytes.get(..range.end).ok_or_else(|| ElementError::new(None, "an item past the end of the file"))?;
    read_dataset(within, range.start, enc, keep)
}

/// The content of each item of the sequence whose value is `bytes[range]` (defined or undefined
/// length items, up to the sequence's delimiter or the range's end), at most `max` of them.
pub(crate) fn items(
    bytes: &[u8],
    range: Range<usize>,
    enc: Encoding,
    tag: Tag,
    max: usize,
) -> Result<Vec<Range<usize>>, ElementError> {
    let within =
        bytes.get(..range.end).ok_or_else(|| ElementError::new(Some(tag), "a sequence past the end of the file"))?;
    let mut r = Reader { bytes: within, pos: range.start, enc };
    let mut out = Vec::new();
    while r.pos < within.len() {
        let (t, _, len) = r.header().map_err(|e| ElementError { tag: Some(tag), ..e })?;
        match t {
            SEQUENCE_END => break,
            ITEM if len == UNDEFINED => {
                let start = r.pos;
                r.skip_item(tag, 1)?;
                // The content ends before the 8-byte item delimiter.
                out.push(start..r.pos.saturating_sub(8));
            }
            ITEM => out.push(r.value(tag, len)?),
            _ => return Err(ElementError::new(Some(tag), format!("expected a sequence item, found {}", tag_name(t)))),
        }
        if out.len() > max {
            return Err(ElementError::new(Some(tag), format!("more than {max} items")));
        }
    }
    Ok(out)
}

/// A cursor over a data set.
struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
    enc: Encoding,
}

impl Reader<'_> {
    fn take(&mut self, n: usize, tag: Option<Tag>, what: &str) -> Result<Range<usize>, ElementError> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.bytes.len()).ok_or_else(|| {
            ElementError::new(
                tag,
                format!(
                    "truncated {what}: needs {n} bytes at offset {}, the file has {} left",
                    self.pos,
                    self.bytes.len().saturating_sub(self.pos)
                ),
            )
        })?;
        let r = self.pos..end;
        self.pos = end;
        Ok(r)
    }

    fn u16(&mut self, tag: Option<Tag>, what: &str) -> Result<u16, ElementError> {
        let r = self.take(2, tag, what)?;
        let b: [u8; 2] = self.bytes.get(r).and_then(|s| s.try_into().ok()).unwrap_or_default();
        Ok(if self.enc.big_endian { u16::from_be_bytes(b) } else { u16::from_le_bytes(b) })
    }

    fn u32(&mut self, tag: Option<Tag>, what: &str) -> Result<u32, ElementError> {
        let r = self.take(4, tag, what)?;
        let b: [u8; 4] = self.bytes.get(r).and_then(|s| s.try_into().ok()).unwrap_or_default();
        Ok(if self.enc.big_endian { u32::from_be_bytes(b) } else { u32::from_le_bytes(b) })
    }

    fn peek_group(&self) -> Option<u16> {
        let b: [u8; 2] = self.bytes.get(self.pos..self.pos.checked_add(2)?)?.try_into().ok()?;
        Some(if self.enc.big_endian { u16::from_be_bytes(b) } else { u16::from_le_bytes(b) })
    }

    /// Tag, VR (explicit encodings, not for items and delimiters) and value length.
    fn header(&mut self) -> Result<(Tag, Option<[u8; 2]>, u32), ElementError> {
        let group = self.u16(None, "element tag")?;
        let element = self.u16(None, "element tag")?;
        let tag = (u32::from(group) << 16) | u32::from(element);
        if group == 0xFFFE || !self.enc.explicit {
            let len = self.u32(Some(tag), "value length")?;
            return Ok((tag, None, len));
        }
        let r = self.take(2, Some(tag), "value representation")?;
        let vr: [u8; 2] = self.bytes.get(r).and_then(|s| s.try_into().ok()).unwrap_or_default();
        if !vr.iter().all(u8::is_ascii_uppercase) {
            return Err(ElementError::new(Some(tag), format!("invalid value representation {vr:02x?}")));
        }
        let len = if matches!(
            &vr,
            b"OB" | b"OD" | b"OF" | b"OL" | b"OV" | b"OW" | b"SQ" | b"SV" | b"UC" | b"UN" | b"UR" | b"UT" | b"UV"
        ) {
            self.take(2, Some(tag), "reserved bytes")?;
            self.u32(Some(tag), "value length")?
        } else {
            u32::from(self.u16(Some(tag), "value length")?)
        };
        Ok((tag, Some(vr), len))
    }

    fn value(&mut self, tag: Tag, len: u32) -> Result<Range<usize>, ElementError> {
        let n = usize::try_from(len).map_err(|_| ElementError::new(Some(tag), "value length overflows"))?;
        self.take(n, Some(tag), "value")
    }

    /// Skips the items of a sequence of undefined length up to its delimiter.
    fn skip_sequence(&mut self, tag: Tag, depth: usize) -> Result<(), ElementError> {
        if depth > MAX_DEPTH {
            return Err(ElementError::new(Some(tag), format!("sequences nested deeper than {MAX_DEPTH}")));
        }
        loop {
            let (t, _, len) = self.header().map_err(|e| ElementError { tag: Some(tag), ..e })?;
            match t {
                SEQUENCE_END => return Ok(()),
                ITEM if len == UNDEFINED => self.skip_item(tag, depth)?,
                ITEM => {
                    self.value(tag, len)?;
                }
                _ => {
                    return Err(ElementError::new(
                        Some(tag),
                        format!("expected a sequence item, found {}", tag_name(t)),
                    ));
                }
            }
        }
    }

    /// Skips the elements of an item of undefined length up to its delimiter.
    fn skip_item(&mut self, tag: Tag, depth: usize) -> Result<(), ElementError> {
        loop {
            let (t, vr, len) = self.header().map_err(|e| ElementError { tag: Some(tag), ..e })?;
            if t == ITEM_END {
                return Ok(());
            }
            if t == ITEM || t == SEQUENCE_END {
                return Err(ElementError::new(Some(tag), "sequence delimiter inside an item"));
            }
            if len == UNDEFINED {
                let saved = self.enc;
                if vr == Some(*b"UN") {
                    self.enc = Encoding::IMPLICIT_LE;
                }
                let skipped = self.skip_sequence(tag, depth.saturating_add(1));
                self.enc = saved;
                skipped?;
            } else {
                self.value(t, len).map_err(|e| ElementError { tag: Some(tag), ..e })?;
            }
        }
    }

    /// The fragments of encapsulated Pixel Data, the basic offset table dropped.
    fn fragments(&mut self) -> Result<Vec<Range<usize>>, ElementError> {
        let mut out = Vec::new();
        let mut first = true;
        loop {
            let (t, _, len) = self.header().map_err(|e| ElementError { tag: Some(PIXEL_DATA), ..e })?;
            match t {
                SEQUENCE_END => return Ok(out),
                ITEM if len == UNDEFINED => {
                    return Err(ElementError::new(Some(PIXEL_DATA), "pixel data fragment of undefined length"));
                }
                ITEM => {
                    let r = self.value(PIXEL_DATA, len)?;
                    if !std::mem::take(&mut first) {
                        out.push(r);
                    }
                }
                _ => {
                    return Err(ElementError::new(
                        Some(PIXEL_DATA),
                        format!("expected a pixel data fragment, found {}", tag_name(t)),
                    ));
                }
            }
        }
    }
}

/// A string value: Latin-1/ASCII bytes, trailing spaces and NULs (padding) removed.
pub(crate) fn text(bytes: &[u8]) -> String {
    let end = bytes.iter().rposition(|&b| b != b' ' && b != 0).map_or(0, |p| p.saturating_add(1));
    bytes.get(..end).unwrap_or_default().iter().map(|&b| char::from(b)).collect::<String>().trim_start().to_owned()
}

/// `(gggg,eeee)`.
pub(crate) fn tag_name(tag: Tag) -> String {
    format!("({:04X},{:04X})", tag >> 16, tag & 0xFFFF)
}
