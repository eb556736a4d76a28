//! Every figure README.md and the docs quote from a study is that study's latest report's: each
//! figures file of `docs/figures/` equals what its report gives, and every generated section
//! (`<!-- figures: NAME` ... `<!-- /figures -->`) equals its template filled from them.
//! `cargo run -p voxcast-figures` rewrites both after a study or a template changes.

use std::path::{Path, PathBuf};
use voxcast_figures::{Problem, Study, check, refresh, repo_root};

fn listed(problems: &[Problem]) -> String {
    problems.iter().map(|p| format!("  {p}\n")).collect()
}

#[test]
fn every_quoted_figure_is_the_latest_reports() {
    let problems = check(&repo_root());
    assert!(
        problems.is_empty(),
        "figures differ from the latest reports (run `cargo run -p voxcast-figures`, or fix the template):\n{}",
        listed(&problems)
    );
}

/// A copy of the repository's documents, reports and figures files, removed on drop.
struct Copy(PathBuf);

impl Copy {
    fn new() -> Self {
        let dir = std::env::temp_dir().join(format!("voxcast-figures-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let root = repo_root();
        fn copy(from: &Path, to: &Path) {
            std::fs::create_dir_all(to).unwrap();
            for e in std::fs::read_dir(from).unwrap().flatten() {
                let p = e.path();
                if p.is_dir() {
                    copy(&p, &to.join(e.file_name()));
                } else if p.extension().is_some_and(|x| x == "md" || x == "json") {
                    std::fs::copy(&p, to.join(e.file_name())).unwrap();
                }
            }
        }
        copy(&root.join("docs"), &dir.join("docs"));
        for f in ["README.md", "ARCHITECTURE.md"] {
            std::fs::copy(root.join(f), dir.join(f)).unwrap();
        }
        Self(dir)
    }

    fn replace(&self, file: &str, old: &str, new: &str) {
        let path = self.0.join(file);
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains(old), "{file} has no {old:?}");
        std::fs::write(&path, text.replacen(old, new, 1)).unwrap();
    }
}

impl Drop for Copy {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[test]
fn a_changed_number_is_found_and_named() {
    let copy = Copy::new();
    assert_eq!(listed(&check(&copy.0)), "", "the copy agrees before any change");
    let figures = voxcast_figures::load_all(&copy.0).unwrap();
    let t3 = figures[&Study::Reproduction].get("a1_02.t3").unwrap();

    // A number typed into README's generated text instead of its figures.
    copy.replace("README.md", &format!("T3 = {t3} ns"), "T3 = 45 [44, 48] ns");
    let problems = check(&copy.0);
    assert_eq!(problems.len(), 1, "{}", listed(&problems));
    assert_eq!((problems[0].file.as_str(), problems[0].section.as_deref()), ("README.md", Some("reproduction")));
    assert!(problems[0].message.contains("45 [44, 48]"), "{}", problems[0]);

    // A report whose figures file was not refreshed: the figures file is named, and what differs.
    copy.replace(Study::Reproduction.report(), &format!("| {t3} |"), "| 46 [45, 47] |");
    let problems = check(&copy.0);
    let figures_file = problems.iter().find(|p| p.file == Study::Reproduction.figures_file());
    assert!(
        figures_file.is_some_and(|p| p.message.contains("a1_02.t3") && p.message.contains("46 [45, 47]")),
        "{}",
        listed(&problems)
    );

    // Refreshing rewrites the figures file and the section from the report: all agree again,
    // and README quotes the report's new number.
    refresh(&copy.0, &Study::ALL).unwrap();
    assert_eq!(listed(&check(&copy.0)), "");
    let readme = std::fs::read_to_string(copy.0.join("README.md")).unwrap();
    assert!(readme.contains("T3 = 46 [45, 47] ns") && !readme.contains(&format!("T3 = {t3} ns")));
}
