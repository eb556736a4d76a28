//! No import cycles between the files of a crate: a type two files need lives in a file below
//! both. Reads every workspace member's `src/` (each of `lib.rs`, `main.rs` and `bin/*` a crate
//! of its own), draws an arrow from a file to each file whose names its code uses (`crate::`,
//! `super::`, `self::` and child-module paths, in `use` or inline; items under `#[cfg(test)]`
//! may import freely) and fails on any circle, naming it and its arrows. A name reached through
//! a re-export points at the file that defines it; a name the crate root itself defines is the
//! crate's and makes no arrow.

mod cycles;
mod graph;
mod lex;
mod scan;

use cycles::{Graph, circles, cycle_through};
use graph::{Arrows, Crate};
use std::fs;
use std::path::{Path, PathBuf};

#[test]
fn no_crate_has_an_import_cycle_between_its_files() {
    let workspace = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut found = Vec::new();
    for member in members(&workspace) {
        let src = workspace.join(&member).join("src");
        for root in roots(&src) {
            let read = |file: &str| fs::read_to_string(src.join(file)).ok();
            let arrows = Crate::load(&root, &read).arrows();
            for circle in circles(&graph_of(&arrows)) {
                found.push(describe(&format!("{member}/src/{root}"), &circle, &arrows));
            }
        }
    }
    assert!(found.is_empty(), "import cycles between files:\n\n{}", found.join("\n"));
}

#[test]
fn a_circle_through_four_files_is_found_and_named() {
    let files = [
        ("lib.rs", "mod a;\nmod b;\nmod c;\npub use c::C;"),
        ("a.rs", "use crate::b::B;\npub struct A;"),
        ("b.rs", "pub struct B;\npub fn f() -> super::c::Other { todo!() }"),
        ("c/mod.rs", "pub struct C; pub struct Other(inner::X);\nmod inner;"),
        ("c/inner.rs", "pub struct X;\nuse crate::a::{self, A};"),
    ];
    let arrows = load(&files).arrows();
    let graph = graph_of(&arrows);
    assert_eq!(circles(&graph), [["a.rs", "b.rs", "c/inner.rs", "c/mod.rs"]]);
    assert_eq!(cycle_through(&graph, &circles(&graph)[0]).len(), 5, "{graph:?}");
    let text = describe("lib.rs", &circles(&graph)[0], &arrows);
    assert!(text.contains("a.rs -> b.rs (B)") && text.contains("b.rs -> c/mod.rs (Other)"), "{text}");
}

#[test]
fn tests_comments_strings_and_re_exports_make_no_arrow_back() {
    let files = [
        ("lib.rs", "pub mod a;\nmod b;\npub use b::{B, Deep as Renamed};\npub struct Root;"),
        ("a.rs", "use crate::{B, Renamed};\npub struct A;"),
        (
            "b.rs",
            "pub struct B; pub struct Deep(crate::Root);\n// crate::a::A\nconst S: &str = \"crate::a::A\";\n\
             const C: char = '\"'; fn f<'a>(x: &'a str) {}\n\
             #[cfg(test)]\n#[allow(unused)]\nmod tests { use crate::a::A; }\n\
             #[cfg(test)]\nuse crate::a::A;\n/* super::a::A /* nested */ */",
        ),
    ];
    let arrows = load(&files).arrows();
    assert!(circles(&graph_of(&arrows)).is_empty(), "{arrows:?}");
    let names: Vec<_> = arrows[&("a.rs".to_string(), "b.rs".to_string())].iter().cloned().collect();
    assert_eq!(names, ["B", "Deep"], "{arrows:?}");
    assert!(
        !arrows.keys().any(|(_, to)| to == "lib.rs"),
        "re-exports resolve to the defining file, the root's own items make none: {arrows:?}"
    );
}

#[test]
fn test_modules_and_inline_modules_are_read_as_written() {
    let files = [
        ("main.rs", "mod a;\nmod b;\n#[cfg(test)]\nmod tests;"),
        ("a.rs", "pub struct A;\nmod inner { pub fn f() -> super::super::b::B { todo!() } }"),
        ("b.rs", "pub struct B;"),
        ("tests.rs", "use crate::a::A; use crate::b::B;"),
    ];
    let arrows = load(&files).arrows();
    let keys: Vec<_> = arrows.keys().cloned().collect();
    assert_eq!(keys, [("a.rs".to_string(), "b.rs".to_string())], "{arrows:?}");
}

#[test]
fn circles_are_the_components_of_more_than_one_node() {
    let graph = |edges: &[(&str, &str)]| {
        let mut g = Graph::new();
        for (a, b) in edges {
            g.entry(a.to_string()).or_default().insert(b.to_string());
        }
        g
    };
    assert!(circles(&graph(&[("a", "b"), ("b", "c"), ("a", "c")])).is_empty());
    let g = graph(&[("a", "b"), ("b", "c"), ("c", "a"), ("c", "d"), ("d", "e"), ("e", "d"), ("f", "a")]);
    assert_eq!(circles(&g), [vec!["a", "b", "c"], vec!["d", "e"]]);
    assert_eq!(cycle_through(&g, &circles(&g)[0]), ["a", "b", "c", "a"]);
}

/// The crate of the in-memory `files` whose root is the first.
fn load(files: &[(&str, &str)]) -> Crate {
    let read = |path: &str| files.iter().find(|(p, _)| *p == path).map(|(_, text)| text.to_string());
    Crate::load(files[0].0, &read)
}

fn graph_of(arrows: &Arrows) -> Graph {
    let mut graph = Graph::new();
    for (from, to) in arrows.keys() {
        graph.entry(from.clone()).or_default().insert(to.clone());
    }
    graph
}

/// A circle for the failure message: one cycle through it, then every arrow inside it.
fn describe(krate: &str, circle: &[String], arrows: &Arrows) -> String {
    let graph = graph_of(arrows);
    let cycle = cycle_through(&graph, circle);
    let mut text = format!("{krate}: {}\n", cycle.join(" -> "));
    for ((from, to), names) in arrows {
        if circle.contains(from) && circle.contains(to) {
            let names: Vec<&str> = names.iter().map(String::as_str).collect();
            text.push_str(&format!("  {from} -> {to} ({})\n", names.join(", ")));
        }
    }
    text
}

/// The workspace's members, from its `Cargo.toml`.
fn members(workspace: &Path) -> Vec<String> {
    let manifest = fs::read_to_string(workspace.join("Cargo.toml")).expect("the workspace manifest");
    let from = manifest.find("\nmembers").expect("a members list");
    let rest = &manifest[from..];
    let list = &rest[rest.find('[').expect("a list") + 1..rest.find(']').expect("a list")];
    let members: Vec<String> =
        list.split(',').map(|m| m.trim().trim_matches('"').to_string()).filter(|m| !m.is_empty()).collect();
    assert!(members.iter().any(|m| m == "core"), "{members:?}");
    members
}

/// The crate roots in `src`: `lib.rs`, `main.rs`, `bin/*.rs` and `bin/*/main.rs`.
fn roots(src: &Path) -> Vec<String> {
    let mut roots: Vec<String> =
        ["lib.rs", "main.rs"].into_iter().filter(|r| src.join(r).is_file()).map(String::from).collect();
    let mut bins: Vec<PathBuf> =
        fs::read_dir(src.join("bin")).into_iter().flatten().flatten().map(|e| e.path()).collect();
    bins.sort();
    for bin in bins {
        let name = bin.file_name().and_then(|n| n.to_str()).unwrap_or_default().to_string();
        if name.ends_with(".rs") {
            roots.push(format!("bin/{name}"));
        } else if bin.join("main.rs").is_file() {
            roots.push(format!("bin/{name}/main.rs"));
        }
    }
    roots
}
