//! Lines of a text header at the front of a byte buffer, each with its 1-based number and the
//! offset just after it, so a parser can stop at any line and find where binary data begins.

/// A cursor over the lines of `bytes`; `\n` ends a line and a trailing `\r` is dropped.
#[derive(Clone, Debug)]
pub(crate) struct Lines<'a> {
    bytes: &'a [u8],
    /// Offset of the next line (just after the last one returned).
    pub pos: usize,
    /// 1-based number of the last line returned (0 before the first).
    pub line: usize,
}

impl<'a> Lines<'a> {
    pub fn new(bytes: &'a [u8]) -> Self {
        Self { bytes, pos: 0, line: 0 }
    }

    /// The next line (without `\r\n`), or `None` at the end of the buffer.
    pub fn next_line(&mut self) -> Option<&'a [u8]> {
        let rest = self.bytes.get(self.pos..).filter(|r| !r.is_empty())?;
        let (l, consumed) = match rest.iter().position(|&b| b == b'\n') {
            Some(i) => (rest.get(..i).unwrap_or_default(), i.saturating_add(1)),
            None => (rest, rest.len()),
        };
        self.pos = self.pos.saturating_add(consumed).min(self.bytes.len());
        self.line = self.line.saturating_add(1);
        Some(l.strip_suffix(b"\r").unwrap_or(l))
    }
}

#[cfg(test)]
mod tests {
    use super::Lines;

    #[test]
    fn numbers_lines_strips_cr_and_tracks_the_offset_after_each() {
        let mut lines = Lines::new(b"a\r\n\nbc\nd");
        assert_eq!((lines.next_line(), lines.line, lines.pos), (Some(&b"a"[..]), 1, 3));
        assert_eq!((lines.next_line(), lines.line, lines.pos), (Some(&b""[..]), 2, 4));
        assert_eq!((lines.next_line(), lines.line, lines.pos), (Some(&b"bc"[..]), 3, 7));
        assert_eq!((lines.next_line(), lines.line, lines.pos), (Some(&b"d"[..]), 4, 8));
        assert_eq!(lines.next_line(), None);
        assert_eq!(Lines::new(b"").next_line(), None);
    }
}
