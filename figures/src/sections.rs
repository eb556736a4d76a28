//! Generated sections of a Markdown document. A section is a template in an HTML comment
//! (invisible once rendered) followed by that template with its figures filled in:
//!
//! ```text
//! <!-- figures: NAME
//! Run A's T3 is {reproduction.a1_02.t3} ns a sample (commit `{reproduction.commit}`).
//! -->
//! Run A's T3 is 43 [42, 44] ns a sample (commit `90ec390`).
//! <!-- /figures -->
//! ```
//!
//! A placeholder is `{STUDY.KEY}`, STUDY one of [`crate::Study::ALL`]'s names; braces around
//! anything else are left as they are. The template may not contain `-->`.

use crate::Error;

/// The marker line that opens a section; the section's name follows it on the same line.
pub const OPEN: &str = "<!-- figures:";
/// The line that ends the template.
pub const TEMPLATE_END: &str = "-->";
/// The line that closes a section.
pub const CLOSE: &str = "<!-- /figures -->";

/// One generated section of a document.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Section {
    /// Its name (unique in its document).
    pub name: String,
    /// The 1-based line of its opening marker.
    pub line: usize,
    /// The template's lines, each with its line end.
    pub template: String,
    /// The generated lines as the document has them, each with its line end.
    pub generated: String,
    /// Byte range of `generated` in the document.
    generated_at: std::ops::Range<usize>,
}

/// Every section of `doc`, in order.
///
/// # Errors
/// On a section without its end lines, a nested marker, a name given twice or no name.
pub fn parse(doc: &str) -> Result<Vec<Section>, Error> {
    #[derive(PartialEq)]
    enum State {
        Outside,
        Template,
        Generated,
    }
    let mut state = State::Outside;
    let mut sections: Vec<Section> = Vec::new();
    let mut offset = 0;
    for (i, line) in doc.split_inclusive('\n').enumerate() {
        let t = line.trim();
        let start = offset;
        offset += line.len();
        match state {
            State::Outside => {
                if let Some(rest) = t.strip_prefix(OPEN) {
                    let name = rest.trim();
                    if name.is_empty() || name.contains("-->") {
                        return Err(Error::new(format!(
                            "line {}: a section's marker is `{OPEN} NAME` alone on its line, the template on the \
                             lines after it",
                            i + 1
                        )));
                    }
                    if sections.iter().any(|s| s.name == name) {
                        return Err(Error::new(format!("line {}: a second section named {name:?}", i + 1)));
                    }
                    sections.push(Section {
                        name: name.to_owned(),
                        line: i + 1,
                        template: String::new(),
                        generated: String::new(),
                        generated_at: 0..0,
                    });
                    state = State::Template;
                } else if t == CLOSE {
                    return Err(Error::new(format!("line {}: `{CLOSE}` without a section", i + 1)));
                }
            }
            State::Template | State::Generated => {
                let s = sections.last_mut().expect("a section is open");
                if t.starts_with(OPEN) {
                    return Err(Error::new(format!(
                        "line {}: a section inside section {:?} (line {})",
                        i + 1,
                        s.name,
                        s.line
                    )));
                }
                if state == State::Template {
                    if t == TEMPLATE_END {
                        state = State::Generated;
                        s.generated_at = offset..offset;
                    } else {
                        s.template.push_str(line);
                    }
                } else if t == CLOSE {
                    s.generated_at.end = start;
                    state = State::Outside;
                } else {
                    s.generated.push_str(line);
                }
            }
        }
    }
    match (state, sections.last()) {
        (State::Outside, _) | (_, None) => Ok(sections),
        (State::Template, Some(s)) => Err(Error::new(format!(
            "section {:?} (line {}): no `{TEMPLATE_END}` line ends its template",
            s.name, s.line
        ))),
        (State::Generated, Some(s)) => {
            Err(Error::new(format!("section {:?} (line {}): no `{CLOSE}` line closes it", s.name, s.line)))
        }
    }
}

/// `template` with every `{STUDY.KEY}` replaced by `lookup(STUDY, KEY)`, where STUDY is one of
/// `studies`.
///
/// # Errors
/// When `lookup` has no figure for a placeholder.
pub fn render(
    template: &str,
    studies: &[&str],
    lookup: &dyn Fn(&str, &str) -> Option<String>,
) -> Result<String, Error> {
    let mut out = String::with_capacity(template.len());
    let mut rest = template;
    while let Some(open) = rest.find('{') {
        out.push_str(&rest[..open]);
        let after = &rest[open + 1..];
        let close = after.find(['}', '{', '\n']).filter(|&i| after.as_bytes()[i] == b'}');
        let placeholder = close.map(|c| &after[..c]).and_then(|inner| {
            let (study, key) = inner.split_once('.')?;
            let key_ok =
                !key.is_empty() && key.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '-'));
            (studies.contains(&study) && key_ok).then_some((study, key))
        });
        match (placeholder, close) {
            (Some((study, key)), Some(c)) => {
                let value = lookup(study, key)
                    .ok_or_else(|| Error::new(format!("no figure {study}.{key} in docs/figures/{study}.json")))?;
                out.push_str(&value);
                rest = &after[c + 1..];
            }
            _ => {
                out.push('{');
                rest = after;
            }
        }
    }
    out.push_str(rest);
    Ok(out)
}

/// `doc` with every section's generated lines replaced by its rendered template.
///
/// # Errors
/// When the sections cannot be parsed or a template names a figure that is missing.
pub fn rewrite(doc: &str, studies: &[&str], lookup: &dyn Fn(&str, &str) -> Option<String>) -> Result<String, Error> {
    let mut out = String::with_capacity(doc.len());
    let mut at = 0;
    for s in parse(doc)? {
        let rendered = render(&s.template, studies, lookup)
            .map_err(|e| Error::new(format!("section {:?} (line {}): {e}", s.name, s.line)))?;
        out.push_str(&doc[at..s.generated_at.start]);
        out.push_str(&rendered);
        at = s.generated_at.end;
    }
    out.push_str(&doc[at..]);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lookup(study: &str, key: &str) -> Option<String> {
        match (study, key) {
            ("perf", "fps") => Some("34.4 fps".to_owned()),
            ("perf", "commit") => Some("90ec390".to_owned()),
            _ => None,
        }
    }

    const STUDIES: [&str; 2] = ["perf", "accuracy"];

    #[test]
    fn placeholders_are_filled_and_other_braces_kept() {
        let t = "at {perf.fps}, commit `{perf.commit}`; {\"a\": {...}} {x.y} {perf.fps";
        let r = render(t, &STUDIES, &lookup).unwrap();
        assert_eq!(r, "at 34.4 fps, commit `90ec390`; {\"a\": {...}} {x.y} {perf.fps");
        let err = render("{accuracy.nothing}", &STUDIES, &lookup).unwrap_err();
        assert!(err.to_string().contains("accuracy.nothing"), "{err}");
    }

    #[test]
    fn sections_are_parsed_and_rewritten() {
        let doc =
            "# D\n\n<!-- figures: goal\nwe run at {perf.fps}.\n-->\nwe run at 3 fps.\n<!-- /figures -->\n\nafter\n";
        let sections = parse(doc).unwrap();
        assert_eq!(sections.len(), 1);
        assert_eq!((sections[0].name.as_str(), sections[0].line), ("goal", 3));
        assert_eq!(sections[0].template, "we run at {perf.fps}.\n");
        assert_eq!(sections[0].generated, "we run at 3 fps.\n");
        let new = rewrite(doc, &STUDIES, &lookup).unwrap();
        assert_eq!(new, doc.replace("we run at 3 fps.", "we run at 34.4 fps."));
        // Rewriting again changes nothing; an empty generated part is filled.
        assert_eq!(rewrite(&new, &STUDIES, &lookup).unwrap(), new);
        let empty = "<!-- figures: g\n  {perf.fps}\n  -->\n  <!-- /figures -->\n";
        assert_eq!(
            rewrite(empty, &STUDIES, &lookup).unwrap(),
            "<!-- figures: g\n  {perf.fps}\n  -->\n  34.4 fps\n  <!-- /figures -->\n"
        );
    }

    #[test]
    fn malformed_sections_are_refused() {
        for bad in [
            "<!-- figures: a\nx\n",
            "<!-- figures: a\nx\n-->\ny\n",
            "<!-- figures: a\nx\n-->\n<!-- figures: b\n",
            "<!-- /figures -->\n",
            "<!-- figures:\nx\n-->\n<!-- /figures -->\n",
            "<!-- figures: a\n-->\n<!-- /figures -->\n<!-- figures: a\n-->\n<!-- /figures -->\n",
        ] {
            assert!(parse(bad).is_err(), "{bad:?}");
        }
    }
}
