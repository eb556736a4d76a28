//! The figures of each study's report. Each reader takes what the documents quote from the
//! tables and lines its study's writer prints, and fails naming the line or table it missed.

pub mod accuracy;
pub mod browser_memory;
pub mod oracle;
pub mod perf;
pub mod reliability;
pub mod reproduction;
pub mod scale;

use crate::Error;

/// `YYYY-MM-DD` at the start of `s`.
fn date(s: &str) -> Result<String, Error> {
    let d: String = s.trim().chars().take(10).collect();
    let ok =
        d.len() == 10 && d.char_indices().all(|(i, c)| if i == 4 || i == 7 { c == '-' } else { c.is_ascii_digit() });
    if ok { Ok(d) } else { Err(Error::new(format!("no date (YYYY-MM-DD) at the start of {s:?}"))) }
}

/// `v` with `decimals` decimals.
fn fixed(v: f64, decimals: usize) -> String {
    format!("{v:.decimals$}")
}

/// `a / b` as "1.43".
fn ratio(a: f64, b: f64) -> String {
    fixed(a / b, 2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_are_checked() {
        assert_eq!(date("2026-12-18 06:51 UTC").unwrap(), "2026-12-18");
        assert!(date("18.12.2026").is_err());
        assert_eq!(ratio(12.3, 8.6), "1.43");
    }
}
