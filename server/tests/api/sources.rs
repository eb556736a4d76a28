//! The server's sources against the error table and the documents: every error code a source
//! file gives is in `voxcast_server::error::CODES` with the status it is given with, every code
//! there is given somewhere, and every `X-` header the server reads or sends is documented in
//! `server/openapi.json` and `docs/api.md`.

use crate::openapi::{deref, document};
use axum::http::StatusCode;
use std::collections::BTreeSet;
use voxcast_server::error::{CODES, status_of};

/// `(file name, text)` of every source file of the server and of the request crate.
fn sources() -> Vec<(String, String)> {
    // The server's sources and the request crate's (its errors are the server's 400s).
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut out: Vec<(String, String)> = [root.join("src"), root.join("../request/src")]
        .iter()
        .flat_map(|dir| std::fs::read_dir(dir).unwrap().flatten())
        .filter(|e| e.path().extension().is_some_and(|x| x == "rs"))
        .map(|e| (e.file_name().to_string_lossy().into_owned(), std::fs::read_to_string(e.path()).unwrap()))
        .collect();
    out.sort();
    out
}

/// The status `StatusCode::NAME` names.
fn named_status(name: &str) -> Option<StatusCode> {
    (100..600)
        .filter_map(|n| StatusCode::from_u16(n).ok())
        .find(|s| s.canonical_reason().is_some_and(|r| r.to_ascii_uppercase().replace([' ', '-'], "_") == name))
}

/// The status of an `AppError` built by `constructor` with a literal code (`new_status` and
/// `new` take theirs from the `StatusCode::NAME` after them, in `rest`).
fn constructor_status(constructor: &str, rest: &str) -> Option<StatusCode> {
    match constructor {
        "bad_request" | "invalid" => Some(StatusCode::BAD_REQUEST),
        "not_found" => Some(StatusCode::NOT_FOUND),
        "forbidden" => Some(StatusCode::FORBIDDEN),
        "unavailable" => Some(StatusCode::SERVICE_UNAVAILABLE),
        "too_large" => Some(StatusCode::PAYLOAD_TOO_LARGE),
        "new_status" | "new" => {
            let after = rest.split("StatusCode::").nth(1)?;
            named_status(after.split(|c: char| !(c.is_ascii_uppercase() || c == '_')).next()?)
        }
        _ => None,
    }
}

/// Every error code given in `text` as a literal, with the status it is given with (`None` when
/// the construction does not show it): `bad_request("code"`, `not_found(..)`, `forbidden(..)`,
/// `unavailable(..)`, `new_status(StatusCode::NAME, "code"` (and `Self::new`), and
/// `code: "code", ..AppError::constructor(..)`, whitespace and line breaks anywhere.
fn code_literals(text: &str) -> Vec<(String, Option<StatusCode>)> {
    let t: String = text.split_whitespace().collect();
    let literal = |s: &str| -> Option<String> {
        let s = s.strip_prefix('"')?;
        let end = s.find('"')?;
        let code = &s[..end];
        (!code.is_empty() && code.bytes().all(|b| b.is_ascii_lowercase() || b == b'_')).then(|| code.to_owned())
    };
    let mut out = Vec::new();
    for ctor in ["bad_request(", "not_found(", "forbidden(", "unavailable("] {
        for (at, _) in t.match_indices(ctor) {
            if let Some(code) = literal(&t[at + ctor.len()..]) {
                out.push((code, constructor_status(&ctor[..ctor.len() - 1], "")));
            }
        }
    }
    for ctor in ["new_status(", "Self::new("] {
        for (at, _) in t.match_indices(ctor) {
            let rest = &t[at + ctor.len()..];
            let Some(comma) = rest.find(',').filter(|&c| rest[..c].contains("StatusCode::")) else { continue };
            if let Some(code) = literal(&rest[comma + 1..]) {
                out.push((code, constructor_status("new_status", rest)));
            }
        }
    }
    for (at, _) in t.match_indices("code:\"") {
        let rest = &t[at + "code:".len()..];
        let Some(code) = literal(rest) else { continue };
        // The base of the struct update: `..AppError::ctor(` or `..Self::ctor(`.
        let status = rest.find("..").and_then(|d| {
            let base = &rest[d + 2..];
            let call = base.split('(').next()?;
            let ctor = call.rsplit("::").next()?;
            constructor_status(ctor, &base[call.len()..])
        });
        out.push((code, status));
    }
    out
}

#[test]
fn the_scan_reads_every_way_a_code_is_given() {
    let text = r#"
        AppError::bad_request("malformed_json", "m");
        AppError::unavailable(
            "memory_busy",
            format!("..."),
        );
        crate::AppError::new_status(
            StatusCode::INSUFFICIENT_STORAGE,
            "store_no_space",
            "m",
        );
        AppError { code: "preset_not_applicable", ..AppError::invalid("preset", m, a) };
        AppError { code: "deadline_unreachable", ..AppError::new_status(StatusCode::UNPROCESSABLE_ENTITY, "x", m) };
        AppError::not_found("no_such_code", "m");
        AppError::bad_request(code, "a variable, not a literal");
    "#;
    let found = code_literals(text);
    let s = |n| StatusCode::from_u16(n).ok();
    assert_eq!(
        found,
        [
            ("malformed_json".into(), s(400)),
            ("no_such_code".into(), s(404)),
            ("memory_busy".into(), s(503)),
            ("store_no_space".into(), s(507)),
            ("x".into(), s(422)),
            ("preset_not_applicable".into(), s(400)),
            ("deadline_unreachable".into(), s(422)),
        ]
    );
    // What the real test would say of the unknown one.
    assert_eq!(status_of("no_such_code"), None);
}

#[test]
fn every_error_code_in_the_sources_is_listed_with_its_status_and_every_listed_code_is_given() {
    let mut given = BTreeSet::new();
    let mut problems = Vec::new();
    for (file, text) in sources() {
        for (code, status) in code_literals(&text) {
            match (status_of(&code), status) {
                (None, _) => problems.push(format!("{file}: `{code}` is not in error::CODES")),
                (Some(listed), Some(given)) if listed != given => {
                    problems.push(format!("{file}: `{code}` is given with {given}, listed with {listed}"));
                }
                _ => {}
            }
            given.insert(code);
        }
    }
    for (code, _) in CODES {
        if !given.contains(code) {
            problems.push(format!("`{code}` is listed in error::CODES but no source gives it"));
        }
    }
    assert!(given.len() >= 30, "the scan found only {given:?}");
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// Every header name `X-...` in a string literal of `text`, lower-case.
fn x_headers(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for (at, _) in text.match_indices("\"x-").chain(text.match_indices("\"X-")) {
        let rest = &text[at + 1..];
        let end = rest.find(|c: char| !(c.is_ascii_alphanumeric() || c == '-')).unwrap_or(rest.len());
        if rest[end..].starts_with('"') && end > 2 {
            out.insert(rest[..end].to_ascii_lowercase());
        }
    }
    out
}

/// Every header name `openapi.json` documents, lower-case: request header parameters and
/// response headers.
fn documented_headers(doc: &serde_json::Value) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for item in doc["paths"].as_object().into_iter().flatten().map(|(_, v)| v) {
        for op in item.as_object().into_iter().flatten().map(|(_, v)| v) {
            for p in op["parameters"].as_array().into_iter().flatten().map(|p| deref(doc, p)) {
                if p["in"] == "header" {
                    out.extend(p["name"].as_str().map(str::to_ascii_lowercase));
                }
            }
            for r in op["responses"].as_object().into_iter().flatten().map(|(_, r)| deref(doc, r)) {
                out.extend(r["headers"].as_object().into_iter().flatten().map(|(k, _)| k.to_ascii_lowercase()));
            }
        }
    }
    out
}

#[test]
fn every_x_header_of_the_server_is_documented_in_openapi_json_and_api_md() {
    let found: BTreeSet<String> = sources().iter().flat_map(|(_, t)| x_headers(t)).collect();
    for h in ["x-auto-shortfall-db", "x-slice-plane", "x-voxcast-volume", "x-samples-shaded", "x-file-name"] {
        assert!(found.contains(h), "the scan missed {h}: {found:?}");
    }
    let documented = documented_headers(&document());
    let api_md = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/api.md")).unwrap();
    let api_md = api_md.to_ascii_lowercase();
    let mut problems = Vec::new();
    for h in &found {
        if !documented.contains(h) {
            problems.push(format!("{h} is not a header of server/openapi.json"));
        }
        if !api_md.contains(&format!("`{h}`")) && !api_md.contains(&format!("`{h}:")) {
            problems.push(format!("{h} is not named in docs/api.md"));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn the_header_scan_finds_literals_only() {
    let text = r#"h.insert(HeaderName::from_static("x-auto-step"), v); ("X-Window", w); // x-not-a-literal "x-" "#;
    assert_eq!(x_headers(text), ["x-auto-step", "x-window"].map(str::to_owned).into_iter().collect());
}

/// The rows of the table under `## Errors` in `text`: the statuses of the first cell and the
/// backticked names of the second.
fn error_rows(text: &str) -> Vec<(Vec<u16>, Vec<String>)> {
    let section = text.split("\n## Errors").nth(1).unwrap_or("").split("\n## ").next().unwrap_or("");
    section
        .lines()
        .filter_map(|l| {
            let cells: Vec<&str> = l.strip_prefix('|')?.split('|').map(str::trim).collect();
            let statuses: Vec<u16> = cells.first()?.split(',').filter_map(|s| s.trim().parse().ok()).collect();
            let names = cells.get(1)?.split('`').skip(1).step_by(2).map(str::to_owned).collect();
            (!statuses.is_empty()).then_some((statuses, names))
        })
        .collect()
}

/// The codes of [`CODES`] that `text`'s error table does not list under their status.
fn unexplained(text: &str) -> Vec<String> {
    let rows = error_rows(text);
    CODES
        .iter()
        .filter(|(code, status)| {
            !rows.iter().any(|(statuses, names)| statuses.contains(&status.as_u16()) && names.iter().any(|n| n == code))
        })
        .map(|(code, status)| format!("`{code}` ({}) is not in docs/api.md's error table", status.as_u16()))
        .collect()
}

#[test]
fn every_error_code_is_in_the_error_table_of_api_md_under_its_status() {
    let api_md = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/api.md")).unwrap();
    assert!(error_rows(&api_md).len() > 10, "the error table was not found");
    let missing = unexplained(&api_md);
    assert!(missing.is_empty(), "{}", missing.join("\n"));
    // A code under another status, or missing, is found.
    let drifted = api_md.replace("| 408 | `body_too_slow` |", "| 400 | `body_too_slow` |").replace("`cancelled`", "");
    assert_eq!(
        unexplained(&drifted),
        [
            "`body_too_slow` (408) is not in docs/api.md's error table",
            "`cancelled` (503) is not in docs/api.md's error table"
        ]
    );
}
