//! Markdown tables and number formatting for the report.

/// A Markdown table.
#[derive(Debug)]
pub struct Table {
    head: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    #[must_use]
    pub fn new(head: &[&str]) -> Self {
        Self { head: head.iter().map(|s| (*s).to_owned()).collect(), rows: Vec::new() }
    }

    /// Appends a row.
    ///
    /// # Panics
    /// If the row's length differs from the header's.
    pub fn row(&mut self, cells: Vec<String>) {
        assert_eq!(cells.len(), self.head.len(), "row width");
        self.rows.push(cells);
    }

    #[must_use]
    pub fn markdown(&self) -> String {
        let line = |cells: &[String]| format!("| {} |\n", cells.join(" | "));
        let mut out = line(&self.head);
        out += &line(&self.head.iter().map(|_| "---".to_owned()).collect::<Vec<_>>());
        for r in &self.rows {
            out += &line(r);
        }
        out
    }
}

/// Seconds as milliseconds with three significant digits.
#[must_use]
pub fn ms(seconds: f64) -> String {
    sig(seconds * 1e3)
}

/// Three significant digits (no exponent), "0" for zero.
#[must_use]
pub fn sig(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return if v.is_finite() { "0".to_owned() } else { "n/a".to_owned() };
    }
    let digits = (2 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.digits$}")
}

/// Millions, three significant digits.
#[must_use]
pub fn mega(v: f64) -> String {
    sig(v / 1e6)
}

/// A percentage with one decimal.
#[must_use]
pub fn pct(part: f64, whole: f64) -> String {
    if whole == 0.0 { "n/a".to_owned() } else { format!("{:.1}%", 100.0 * part / whole) }
}

/// Relative saving `(without - with) / without`, signed.
#[must_use]
pub fn saved(without: f64, with: f64) -> String {
    if without == 0.0 { "n/a".to_owned() } else { format!("{:+.1}%", 100.0 * (without - with) / without) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats() {
        assert_eq!(sig(1234.6), "1235");
        assert_eq!(sig(12.345), "12.3");
        assert_eq!(sig(0.012345), "0.0123");
        assert_eq!(ms(0.0215), "21.5");
        assert_eq!(pct(1.0, 4.0), "25.0%");
        assert_eq!(saved(10.0, 7.5), "+25.0%");
        let mut t = Table::new(&["a", "b"]);
        t.row(vec!["1".into(), "2".into()]);
        assert_eq!(t.markdown(), "| a | b |\n| --- | --- |\n| 1 | 2 |\n");
    }
}
