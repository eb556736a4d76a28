//! The parts of a `multipart/related` body (RFC 2046 section 5.1.1), as WADO-RS answers a
//! series: the boundary from the Content-Type, each part's headers and bytes.
//!
//! Written here rather than taken from a crate: the crates for multipart (`multer` and the like)
//! parse `multipart/form-data` streams for servers and want a `Content-Disposition` per part,
//! which WADO-RS parts do not carry; this is a bounded split of a body already in memory.

/// One part: its headers (names lower-cased, values trimmed) and its bytes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Part<'a> {
    pub headers: Vec<(String, String)>,
    pub body: &'a [u8],
}

impl Part<'_> {
    /// The value of header `name` (lower case), if present.
    #[must_use]
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers.iter().find(|(n, _)| n == name).map(|(_, v)| v.as_str())
    }
}

/// The `boundary` parameter of a multipart Content-Type (quoted or not), or why there is none.
///
/// # Errors
/// When the media type is not `multipart/...` or names no usable boundary (1 to 70 characters).
pub fn boundary(content_type: &str) -> Result<String, String> {
    let mut params = content_type.split(';');
    let media = params.next().unwrap_or("").trim().to_ascii_lowercase();
    if !media.starts_with("multipart/") {
        return Err(format!("the answer is `{media}`, not multipart"));
    }
    for p in params {
        let Some((k, v)) = p.split_once('=') else { continue };
        if k.trim().eq_ignore_ascii_case("boundary") {
            let v = v.trim();
            let v = v.strip_prefix('"').and_then(|v| v.strip_suffix('"')).unwrap_or(v);
            if v.is_empty() || v.len() > 70 {
                return Err(format!("the multipart boundary `{v}` is not 1 to 70 characters"));
            }
            return Ok(v.to_owned());
        }
    }
    Err(format!("the multipart answer `{media}` names no boundary"))
}

/// Splits `body` on `--boundary` lines into at most `max_parts` parts.
///
/// # Errors
/// When no delimiter opens the body, the closing delimiter is missing, a part has no blank line
/// after its headers, or there are more than `max_parts` parts.
pub fn split<'a>(body: &'a [u8], boundary: &str, max_parts: usize) -> Result<Vec<Part<'a>>, String> {
    let delimiter = format!("--{boundary}");
    let finder = memchr::memmem::Finder::new(delimiter.as_bytes());
    let mut at = finder.find(body).ok_or("the multipart answer has no delimiter line")?;
    let mut parts = Vec::new();
    loop {
        let after = at + delimiter.len();
        let rest = &body[after..];
        if rest.starts_with(b"--") {
            return Ok(parts);
        }
        if rest.len() < 2 {
            return Err("the multipart answer ends without its closing delimiter".into());
        }
        // The delimiter line ends (after optional whitespace) with CRLF.
        let line_end = memchr::memmem::find(rest, b"\r\n").ok_or("a multipart delimiter line does not end")?;
        if rest[..line_end].iter().any(|b| !matches!(b, b' ' | b'\t')) {
            return Err("a multipart delimiter is followed by other text on its line".into());
        }
        let start = after + line_end + 2;
        // The next delimiter is preceded by CRLF, which belongs to it.
        let next = finder
            .find_iter(&body[start..])
            .map(|i| start + i)
            .find(|&i| (i >= start + 2 && &body[i - 2..i] == b"\r\n") || i == start)
            .ok_or("the multipart answer ends without its closing delimiter")?;
        let content_end = if next >= start + 2 && &body[next - 2..next] == b"\r\n" { next - 2 } else { next };
        let content = &body[start..content_end.max(start)];
        if parts.len() == max_parts {
            return Err(format!("the multipart answer has more than {max_parts} parts"));
        }
        parts.push(part(content)?);
        at = next;
    }
}

fn part(content: &[u8]) -> Result<Part<'_>, String> {
    // A part with no headers starts with its blank line.
    let (head, body) = if let Some(body) = content.strip_prefix(b"\r\n") {
        (&content[..0], body)
    } else {
        let end =
            memchr::memmem::find(content, b"\r\n\r\n").ok_or("a multipart part has no blank line after its headers")?;
        (&content[..end], &content[end + 4..])
    };
    let headers = String::from_utf8_lossy(head)
        .split("\r\n")
        .filter_map(|line| line.split_once(':'))
        .map(|(n, v)| (n.trim().to_ascii_lowercase(), v.trim().to_owned()))
        .collect();
    Ok(Part { headers, body })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn body(boundary: &str, parts: &[(&str, &[u8])]) -> Vec<u8> {
        let mut out = b"preamble to ignore\r\n".to_vec();
        for (head, bytes) in parts {
            out.extend(format!("--{boundary}\r\n{head}\r\n\r\n").as_bytes());
            out.extend(*bytes);
            out.extend(b"\r\n");
        }
        out.extend(format!("--{boundary}--\r\nepilogue").as_bytes());
        out
    }

    #[test]
    fn the_boundary_comes_from_the_media_type_quoted_or_not() {
        let ct = r#"multipart/related; type="application/dicom"; boundary="a b:c""#;
        assert_eq!(boundary(ct).as_deref(), Ok("a b:c"));
        assert_eq!(boundary("Multipart/Related;boundary=xyz").as_deref(), Ok("xyz"));
        assert!(boundary("application/dicom").unwrap_err().contains("not multipart"));
        assert!(boundary("multipart/related; type=x").unwrap_err().contains("no boundary"));
        assert!(boundary(&format!("multipart/related; boundary={}", "b".repeat(71))).is_err());
    }

    #[test]
    fn parts_keep_their_bytes_exactly_even_when_they_hold_crlf_and_dashes() {
        let a: &[u8] = b"DICM\r\n--not-the-boundary\r\n\x00\xff";
        let b: &[u8] = b"";
        let c: &[u8] = b"--bound"; // the boundary's prefix, not preceded by CRLF
        let raw =
            body("bound-1", &[("Content-Type: application/dicom", a), ("Content-Type: x", b), ("Content-Id: <1>", c)]);
        let parts = split(&raw, "bound-1", 10).unwrap();
        assert_eq!(parts.iter().map(|p| p.body).collect::<Vec<_>>(), vec![a, b, c]);
        assert_eq!(parts[0].header("content-type"), Some("application/dicom"));
        assert_eq!(parts[2].header("content-id"), Some("<1>"));
    }

    /// Cut, flipped and spliced bodies (a fixed pseudo-random sequence): never a panic, and every
    /// part answered lies inside the body.
    #[test]
    fn damaged_bodies_never_panic_and_parts_stay_inside_the_body() {
        let good = body("b7", &[("Content-Type: application/dicom", b"DICM\r\n--b"), ("A: b", b"\r\n\r\n")]);
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        for _ in 0..20_000 {
            let mut b = good.clone();
            for _ in 0..(next() % 4) {
                let i = (next() as usize) % b.len();
                match next() % 3 {
                    0 => b[i] = next() as u8,
                    1 => b.truncate(i),
                    _ => b.insert(i, [b'-', b'\r', b'\n', b'b', b'7'][(next() % 5) as usize]),
                }
                if b.is_empty() {
                    break;
                }
            }
            if let Ok(parts) = split(&b, "b7", 8) {
                let range = b.as_ptr_range();
                for p in parts {
                    assert!(p.body.is_empty() || range.contains(&p.body.as_ptr()), "a part outside the body");
                }
            }
        }
    }

    #[test]
    fn malformed_bodies_are_errors_naming_the_fault() {
        let ok = body("q", &[("A: b", b"x")]);
        assert!(split(b"no delimiter at all", "q", 4).unwrap_err().contains("no delimiter"));
        let cut = &ok[..ok.len() - 12];
        assert!(split(cut, "q", 4).unwrap_err().contains("closing delimiter"), "{:?}", split(cut, "q", 4));
        let many = body("q", &[("A: b", b"1"), ("A: b", b"2"), ("A: b", b"3")]);
        assert!(split(&many, "q", 2).unwrap_err().contains("more than 2 parts"));
        assert_eq!(split(&many, "q", 3).map(|p| p.len()), Ok(3));
        let no_blank = b"--q\r\nA: b\r\n--q--".to_vec();
        assert!(split(&no_blank, "q", 4).is_err());
        assert_eq!(split(b"--q--\r\n", "q", 4), Ok(vec![]));
    }
}
