//! Reading the generated reports: their Markdown tables, and text between known words.

use crate::Error;

/// A Markdown table: its header cells and its rows' cells (the separator line dropped).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Table {
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

/// The cells of a table line, trimmed: split on `|` except where escaped (`\|`).
#[must_use]
pub fn cells(line: &str) -> Vec<String> {
    let inner = line.trim().trim_start_matches('|');
    let inner = inner.strip_suffix('|').filter(|s| !s.ends_with('\\')).unwrap_or(inner);
    let mut out = vec![String::new()];
    let mut chars = inner.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\\' if chars.peek() == Some(&'|') => {
                out.last_mut().expect("one cell at least").push_str("\\|");
                chars.next();
            }
            '|' => out.push(String::new()),
            c => out.last_mut().expect("one cell at least").push(c),
        }
    }
    out.iter().map(|c| c.trim().to_owned()).collect()
}

fn is_separator(line: &str) -> bool {
    let t = line.trim();
    t.starts_with('|') && t.chars().all(|c| matches!(c, '|' | '-' | ':' | ' '))
}

/// The first table that starts at or after line `from`, and the line after it.
fn table_from(lines: &[&str], from: usize) -> Option<(Table, usize)> {
    let start = (from..lines.len().saturating_sub(1))
        .find(|&i| lines[i].trim_start().starts_with('|') && is_separator(lines[i + 1]))?;
    let header = cells(lines[start]);
    let mut rows = Vec::new();
    let mut i = start + 2;
    while i < lines.len() && lines[i].trim_start().starts_with('|') {
        rows.push(cells(lines[i]));
        i += 1;
    }
    Some((Table { header, rows }, i))
}

/// The first table after the first line that starts with `line_start` (a heading, or a table's
/// own header line).
///
/// # Errors
/// When there is no such line or no table after it.
pub fn table_after(md: &str, line_start: &str) -> Result<Table, Error> {
    let lines: Vec<&str> = md.lines().collect();
    let at = lines
        .iter()
        .position(|l| l.starts_with(line_start))
        .ok_or_else(|| Error::new(format!("no line starting with {line_start:?}")))?;
    table_from(&lines, at).map(|(t, _)| t).ok_or_else(|| Error::new(format!("no table after {line_start:?}")))
}

/// Whether the report has a line starting with `line_start`.
#[must_use]
pub fn has_line(md: &str, line_start: &str) -> bool {
    md.lines().any(|l| l.starts_with(line_start))
}

/// The text from the first line starting with `line_start` up to the next blank line, its
/// lines joined by spaces (a paragraph or a list item wrapped over several lines).
///
/// # Errors
/// When there is no such line.
pub fn paragraph(md: &str, line_start: &str) -> Result<String, Error> {
    let lines: Vec<&str> = md.lines().collect();
    let at = lines
        .iter()
        .position(|l| l.starts_with(line_start))
        .ok_or_else(|| Error::new(format!("no line starting with {line_start:?}")))?;
    Ok(lines[at..].iter().take_while(|l| !l.trim().is_empty()).map(|l| l.trim()).collect::<Vec<_>>().join(" "))
}

impl Table {
    /// The index of the column headed exactly `name`.
    ///
    /// # Errors
    /// When no column has that header.
    pub fn col(&self, name: &str) -> Result<usize, Error> {
        self.header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| Error::new(format!("no column {name:?} in a table headed {:?}", self.header)))
    }

    /// The first row whose first cell starts with `prefix`.
    ///
    /// # Errors
    /// When no row does.
    pub fn row(&self, prefix: &str) -> Result<&[String], Error> {
        self.rows
            .iter()
            .find(|r| r.first().is_some_and(|c| c.starts_with(prefix)))
            .map(Vec::as_slice)
            .ok_or_else(|| Error::new(format!("no row starting with {prefix:?} in a table headed {:?}", self.header)))
    }

    /// The cell of column `col` in the first row starting with `prefix`.
    ///
    /// # Errors
    /// When the row or the column is missing.
    pub fn cell(&self, prefix: &str, col: &str) -> Result<&str, Error> {
        let c = self.col(col)?;
        let row = self.row(prefix)?;
        row.get(c).map(String::as_str).ok_or_else(|| Error::new(format!("row {prefix:?} has no column {col:?}")))
    }
}

/// The text after the first `start` in `s`.
///
/// # Errors
/// When `start` is not in `s`.
pub fn after<'a>(s: &'a str, start: &str) -> Result<&'a str, Error> {
    s.find(start).map(|i| &s[i + start.len()..]).ok_or_else(|| Error::new(format!("no {start:?} in {s:?}")))
}

/// The text between the first `start` and the next `end` after it.
///
/// # Errors
/// When either is missing.
pub fn between<'a>(s: &'a str, start: &str, end: &str) -> Result<&'a str, Error> {
    let rest = after(s, start)?;
    rest.find(end).map(|i| &rest[..i]).ok_or_else(|| Error::new(format!("no {end:?} after {start:?} in {s:?}")))
}

/// The text before the first `end` (all of `s` when it is absent).
#[must_use]
pub fn before<'a>(s: &'a str, end: &str) -> &'a str {
    s.find(end).map_or(s, |i| &s[..i])
}

/// The number `s` starts with, as written ("8.6" of "8.6 ms", "-0.26", "1,234" as 1234).
///
/// # Errors
/// When `s` does not start with a number.
pub fn number_text(s: &str) -> Result<String, Error> {
    let s = s.trim_start();
    let text: String = s
        .char_indices()
        .take_while(|&(i, c)| c.is_ascii_digit() || c == '.' || c == ',' || (i == 0 && (c == '-' || c == '+')))
        .map(|(_, c)| c)
        .collect();
    let text = text.trim_end_matches([',', '.']).to_owned();
    if text.chars().any(|c| c.is_ascii_digit()) {
        Ok(text)
    } else {
        Err(Error::new(format!("no number at the start of {s:?}")))
    }
}

/// The value of the number `s` starts with.
///
/// # Errors
/// When `s` does not start with a number.
pub fn number(s: &str) -> Result<f64, Error> {
    let text = number_text(s)?;
    text.replace(',', "").parse().map_err(|e| Error::new(format!("{text:?}: {e}")))
}

/// The first `n` whitespace-separated words of `s` without the punctuation after them, joined
/// by spaces.
#[must_use]
pub fn words(s: &str, n: usize) -> String {
    s.split_whitespace().take(n).map(|w| w.trim_end_matches([';', ',', '.'])).collect::<Vec<_>>().join(" ")
}

/// The first line starting with `start`, without `start`.
///
/// # Errors
/// When there is no such line.
pub fn line<'a>(md: &'a str, start: &str) -> Result<&'a str, Error> {
    md.lines().find_map(|l| l.strip_prefix(start)).ok_or_else(|| Error::new(format!("no line starting with {start:?}")))
}

/// `HH:MM` at byte 11 of `s` (after a date and a space), or "".
#[must_use]
pub fn clock(s: &str) -> String {
    let t = s.get(11..16).unwrap_or("");
    let ok = t.len() == 5 && t.char_indices().all(|(i, c)| if i == 2 { c == ':' } else { c.is_ascii_digit() });
    if ok { t.to_owned() } else { String::new() }
}

/// A commit as the reports print it (`90ec390ceb85…`, `e8286b70a0ca`, `6cd5b8b`, with
/// `-dirty` or a note after it): its first 7 hex digits, or the word as written when it is not a
/// hash ("unknown").
#[must_use]
pub fn short_commit(s: &str) -> String {
    let word: String = s.trim().chars().take_while(char::is_ascii_hexdigit).collect();
    if word.len() >= 7 { word[..7].to_owned() } else { s.split_whitespace().next().unwrap_or("unknown").to_owned() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_keep_escaped_pipes() {
        assert_eq!(cells("| a | b \\| c | d |"), ["a", "b \\| c", "d"]);
        assert_eq!(cells("| | |"), ["", ""]);
    }

    #[test]
    fn tables_are_found_after_their_heading() {
        let md = "# T\n\n## S\n\ntext\n\n| x | y |\n|---|--:|\n| a | 1 |\n| b | 2 |\n\nafter\n";
        let t = table_after(md, "## S").unwrap();
        assert_eq!(t.header, ["x", "y"]);
        assert_eq!(t.cell("b", "y").unwrap(), "2");
        assert!(t.cell("c", "y").is_err());
        assert!(table_after(md, "## None").is_err());
    }

    #[test]
    fn numbers_and_words() {
        assert_eq!(number_text("8.6 ms").unwrap(), "8.6");
        assert_eq!(number("1,234 B").unwrap(), 1234.0);
        assert_eq!(number_text("-0.26, x").unwrap(), "-0.26");
        assert!(number("none").is_err());
        assert_eq!(between("a [1, 2] b", "[", "]").unwrap(), "1, 2");
        assert_eq!(short_commit("90ec390ceb85c5f07ee9e1f22405aa5d8c92bbf9 (uncommitted changes)"), "90ec390");
        assert_eq!(short_commit("unknown"), "unknown");
        assert_eq!(paragraph("x\n- a\n  b\n\nc", "- a").unwrap(), "- a b");
        assert_eq!(words("1.12 1.27 1.40; at end", 3), "1.12 1.27 1.40");
        assert_eq!(clock("2026-12-18 06:51 UTC"), "06:51");
        assert_eq!(clock("2026-12-18 UTC"), "");
    }
}
