//! The names (and colours) of a label map's labels, from the text file that comes with an atlas
//! or a segmentation: an ITK-SNAP label description (`IDX R G B A VIS MSH "LABEL"`), a FreeSurfer
//! colour table (`IDX NAME R G B A`), or a plain list (`IDX NAME [anything]`, as the AAL atlas's
//! `.txt`). Lines starting with `#` and blank lines are skipped; the format is told per line by
//! its fields, so one file's lines may differ.

/// One label's name and, when the file gives it, its colour.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LabelName {
    pub value: i64,
    pub name: String,
    pub rgb: Option<[u8; 3]>,
}

/// Most lines read (an atlas has hundreds of labels; FreeSurfer's table about 1,300).
pub const MAX_LABEL_LINES: usize = 20_000;
/// Longest label name kept, characters.
pub const MAX_LABEL_NAME: usize = 128;

fn bad(line: usize, why: impl Into<String>) -> String {
    if line == 0 { format!("label names: {}", why.into()) } else { format!("label names, line {line}: {}", why.into()) }
}

fn byte(s: &str) -> Option<u8> {
    s.parse::<u16>().ok().and_then(|v| u8::try_from(v).ok())
}

/// The labels `text` names, in the file's order; a value named twice keeps its first name.
///
/// # Errors
/// When a line that is not a comment does not start with a whole number, has no name, or the
/// file holds more than [`MAX_LABEL_LINES`] lines or no label at all.
pub fn parse_label_names(text: &str) -> Result<Vec<LabelName>, String> {
    let mut out: Vec<LabelName> = Vec::new();
    for (n, raw) in text.lines().enumerate() {
        let line_no = n.saturating_add(1);
        if n >= MAX_LABEL_LINES {
            return Err(bad(line_no, format!("more than {MAX_LABEL_LINES} lines")));
        }
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split_whitespace().collect();
        let value = fields.first().and_then(|f| f.parse::<i64>().ok()).ok_or_else(|| {
            bad(line_no, format!("`{}` does not start with a label value", line.chars().take(40).collect::<String>()))
        })?;
        let numbers: Vec<Option<u8>> = fields.iter().skip(1).map(|f| byte(f)).collect();
        let (name, rgb) = if let (Some(open), Some(close)) = (line.find('"'), line.rfind('"')) {
            // ITK-SNAP: IDX R G B A VIS MSH "LABEL".
            let name = line.get(open.saturating_add(1)..close).unwrap_or_default();
            let rgb = match numbers.get(..3) {
                Some([Some(r), Some(g), Some(b)]) => Some([*r, *g, *b]),
                _ => None,
            };
            (name.to_owned(), rgb)
        } else {
            // FreeSurfer (IDX NAME R G B A) or plain (IDX NAME ...).
            let name = fields.get(1).copied().unwrap_or_default();
            let rgb = match numbers.get(1..4) {
                Some([Some(r), Some(g), Some(b)]) if fields.len() >= 5 => Some([*r, *g, *b]),
                _ => None,
            };
            (name.to_owned(), rgb)
        };
        let name: String = name.chars().filter(|c| !c.is_control()).take(MAX_LABEL_NAME).collect();
        if name.trim().is_empty() {
            return Err(bad(line_no, format!("label {value} has no name")));
        }
        if !out.iter().any(|l| l.value == value) {
            out.push(LabelName { value, name, rgb });
        }
    }
    if out.is_empty() {
        return Err(bad(0, "the file names no label"));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn itk_snap_freesurfer_and_plain_lists_are_read() {
        let itk = "# ITK-SnAP Label Description File\n    0     0    0    0        0  0  0    \"Clear Label\"\n    \
                   1   255    0    0        1  1  1    \"Left hippocampus\"\n";
        let l = parse_label_names(itk).unwrap();
        assert_eq!(l[1], LabelName { value: 1, name: "Left hippocampus".into(), rgb: Some([255, 0, 0]) });
        assert_eq!(l[0].name, "Clear Label");
        let fs = "#$Id: FreeSurferColorLUT.txt\n0   Unknown                           0   0   0   0\n17  Left-Hippocampus              220 216  20   0\n";
        let l = parse_label_names(fs).unwrap();
        assert_eq!(l[1], LabelName { value: 17, name: "Left-Hippocampus".into(), rgb: Some([220, 216, 20]) });
        let aal = "1\tPrecentral_L\t2001\n2\tPrecentral_R\t2002\n";
        let l = parse_label_names(aal).unwrap();
        assert_eq!((l[0].value, l[0].name.as_str(), l[0].rgb), (1, "Precentral_L", None));
        assert_eq!(l.len(), 2);
    }

    #[test]
    fn bad_lists_are_errors_naming_the_line() {
        let e = parse_label_names("1 a\nnot a label\n").unwrap_err();
        assert!(e.contains("line 2") && e.contains("not a label"), "{e}");
        assert!(parse_label_names("# only a comment\n\n").unwrap_err().contains("no label"));
        assert!(parse_label_names("3\n").unwrap_err().contains("label 3 has no name"));
        let many = "1 a\n".repeat(MAX_LABEL_LINES + 1);
        assert!(parse_label_names(&many).unwrap_err().contains("more than"));
        let twice = parse_label_names("1 first\n1 second\n").unwrap();
        assert_eq!((twice.len(), twice[0].name.as_str()), (1, "first"));
        let long = parse_label_names(&format!("1 {}\n", "x".repeat(500))).unwrap();
        assert_eq!(long[0].name.len(), MAX_LABEL_NAME);
    }
}
