//! ARCHITECTURE.md stays a map: at most 250 lines, and every file or folder it names exists.

use std::path::Path;

const MAX_LINES: usize = 250;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("the workspace root")
}

fn text() -> String {
    std::fs::read_to_string(root().join("ARCHITECTURE.md")).expect("ARCHITECTURE.md reads")
}

/// The paths the map names in backticks: a token with a `/` ending in a file extension or a `/`.
/// A token with `*` or an all-capitals file stem (`docs/figures/STUDY.json`) is a pattern.
fn named_paths(text: &str) -> Vec<&str> {
    let extensions = [".rs", ".md", ".json", ".sh", ".mjs", ".js", ".html", ".toml", ".conf"];
    text.split('`')
        .skip(1)
        .step_by(2)
        .filter(|t| !t.contains(char::is_whitespace) && t.contains('/') && !t.contains("://"))
        .filter(|t| t.ends_with('/') || extensions.iter().any(|e| t.ends_with(e)))
        .filter(|t| !t.contains('*'))
        .filter(|t| {
            let stem = t.trim_end_matches('/').rsplit('/').next().unwrap_or("");
            let stem = stem.split('.').next().unwrap_or("");
            !(stem.len() > 1 && stem.chars().all(|c| c.is_ascii_uppercase() || c == '_'))
        })
        .collect()
}

#[test]
fn the_map_is_at_most_250_lines() {
    let lines = text().lines().count();
    assert!(lines <= MAX_LINES, "ARCHITECTURE.md has {lines} lines; the map keeps to {MAX_LINES}");
}

#[test]
fn every_path_the_map_names_exists() {
    let text = text();
    let paths = named_paths(&text);
    assert!(paths.len() > 20, "the map names only {} paths: is the filter right?", paths.len());
    let missing: Vec<_> = paths.into_iter().filter(|p| !root().join(p).exists()).collect();
    assert!(missing.is_empty(), "ARCHITECTURE.md names paths that do not exist: {missing:?}");
}

#[test]
fn patterns_and_placeholders_are_not_taken_for_paths() {
    let named = named_paths("`a/b.rs` `docs/**/*.md` `docs/figures/STUDY.json` `x y/z.rs` `c/`");
    assert_eq!(named, ["a/b.rs", "c/"]);
}
