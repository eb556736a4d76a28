//! One source for every figure the documents quote. Each study writes its report (the
//! reproduction `docs/paper-reproduction.md`, the accuracy study `docs/accuracy.md`, the
//! performance suite `docs/perf/report.md`, the reliability suite `docs/reliability.md`, the
//! scale bench `docs/scale-bench.md`); [`Study::extract`] reads the figures the documents quote
//! out of it, with the run's commit and date, into `docs/figures/STUDY.json`; and the generated
//! sections of README.md, ARCHITECTURE.md and `docs/**/*.md` ([`sections`]) are those figures
//! filled into prose.
//!
//! - `cargo run -p voxcast-figures` reads every report and rewrites the figures files and the
//!   sections ([`refresh`]); each study does the same at the end of a run that wrote its
//!   committed report ([`publish`]).
//! - `cargo run -p voxcast-figures -- --check` and the test `tests/tests/figures.rs` ([`check`])
//!   fail when a figures file differs from its report or a section from its figures, naming it.
//! - [`png`] writes the studies' pictures and reads PNGs back for the tests.
#![forbid(unsafe_code)]

mod extract;
pub mod md;
pub mod png;
pub mod sections;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// An error: what was expected and where.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Error(String);

impl Error {
    #[must_use]
    pub fn new(message: impl Into<String>) -> Self {
        Self(message.into())
    }

    #[must_use]
    fn context(self, what: impl std::fmt::Display) -> Self {
        Self(format!("{what}: {}", self.0))
    }
}

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Error {}

/// A study whose report the documents quote.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Study {
    Reproduction,
    Accuracy,
    Perf,
    Reliability,
    Scale,
    Oracle,
    BrowserMemory,
}

impl Study {
    pub const ALL: [Self; 7] = [
        Self::Reproduction,
        Self::Accuracy,
        Self::Perf,
        Self::Reliability,
        Self::Scale,
        Self::Oracle,
        Self::BrowserMemory,
    ];

    /// The name of its figures file and of its placeholders (`{perf.fps}`).
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Reproduction => "reproduction",
            Self::Accuracy => "accuracy",
            Self::Perf => "perf",
            Self::Reliability => "reliability",
            Self::Scale => "scale",
            Self::Oracle => "oracle",
            Self::BrowserMemory => "browser_memory",
        }
    }

    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    /// Its committed report, relative to the repository's root.
    #[must_use]
    pub const fn report(self) -> &'static str {
        match self {
            Self::Reproduction => "docs/paper-reproduction.md",
            Self::Accuracy => "docs/accuracy.md",
            Self::Perf => "docs/perf/report.md",
            Self::Reliability => "docs/reliability.md",
            Self::Scale => "docs/scale-bench.md",
            Self::Oracle => "docs/accuracy/oracle.md",
            Self::BrowserMemory => "docs/perf/browser-memory.md",
        }
    }

    /// The command that runs the study and writes its committed report.
    #[must_use]
    pub const fn command(self) -> &'static str {
        match self {
            Self::Reproduction => "cargo run --release -p voxcast-benches --bin reproduce",
            Self::Accuracy => "cargo run --release -p voxcast-accuracy -- --out docs",
            Self::Perf => "cargo run --release -p voxcast-perf",
            Self::Reliability => "scripts/reliability.sh",
            Self::Scale => "scripts/scale-bench.sh --doc",
            Self::Oracle => "scripts/oracle.sh --doc",
            Self::BrowserMemory => "scripts/browser-memory.sh --rounds 3 --out docs/perf/browser-memory.md",
        }
    }

    /// Its figures file, relative to the repository's root.
    #[must_use]
    pub fn figures_file(self) -> String {
        format!("docs/figures/{}.json", self.name())
    }

    /// The figures of a report of this study (the committed one or any other run's).
    ///
    /// # Errors
    /// When the report lacks a line or table the figures are read from.
    pub fn extract(self, report: &str) -> Result<Figures, Error> {
        let f = match self {
            Self::Reproduction => extract::reproduction::extract(report),
            Self::Accuracy => extract::accuracy::extract(report),
            Self::Perf => extract::perf::extract(report),
            Self::Reliability => extract::reliability::extract(report),
            Self::Scale => extract::scale::extract(report),
            Self::Oracle => extract::oracle::extract(report),
            Self::BrowserMemory => extract::browser_memory::extract(report),
        };
        f.map_err(|e| e.context(format!("{} report", self.name())))
    }
}

/// The figures of one run of a study: its commit and date, and the quoted values by key, each as
/// the documents print it ("43 [42, 44]", "34.4 fps", "not measured").
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Figures {
    pub study: Study,
    /// The commit the run measured, 7 hex digits (or the report's word for it).
    pub commit: String,
    /// The run's date (UTC), `YYYY-MM-DD`.
    pub date: String,
    pub values: BTreeMap<String, String>,
}

impl Figures {
    #[must_use]
    pub fn new(study: Study, commit: String, date: String) -> Self {
        Self { study, commit, date, values: BTreeMap::new() }
    }

    /// Sets `key` to `value`.
    pub fn set(&mut self, key: impl Into<String>, value: impl Into<String>) {
        self.values.insert(key.into(), value.into());
    }

    /// The value of `key`; `commit`, `date` and `report` name the run's commit and date and the
    /// report's path.
    #[must_use]
    pub fn get(&self, key: &str) -> Option<String> {
        match key {
            "commit" => Some(self.commit.clone()),
            "date" => Some(self.date.clone()),
            "report" => Some(self.study.report().to_owned()),
            _ => self.values.get(key).cloned(),
        }
    }

    /// The figures file's text (JSON, keys sorted, a line end at the end).
    #[must_use]
    pub fn to_json(&self) -> String {
        let values: serde_json::Map<String, serde_json::Value> =
            self.values.iter().map(|(k, v)| (k.clone(), serde_json::Value::String(v.clone()))).collect();
        let doc = serde_json::json!({
            "study": self.study.name(),
            "report": self.study.report(),
            "command": self.study.command(),
            "commit": self.commit,
            "date": self.date,
            "figures": values,
        });
        serde_json::to_string_pretty(&doc).expect("strings only") + "\n"
    }

    /// Reads a figures file.
    ///
    /// # Errors
    /// When it is not a figures file.
    pub fn from_json(text: &str) -> Result<Self, Error> {
        let doc: serde_json::Value = serde_json::from_str(text).map_err(|e| Error::new(e.to_string()))?;
        let field = |name: &str| {
            doc.get(name).and_then(serde_json::Value::as_str).ok_or_else(|| Error::new(format!("no string {name:?}")))
        };
        let study = field("study")?;
        let study = Study::from_name(study).ok_or_else(|| Error::new(format!("unknown study {study:?}")))?;
        let mut f = Self::new(study, field("commit")?.to_owned(), field("date")?.to_owned());
        let values =
            doc.get("figures").and_then(serde_json::Value::as_object).ok_or_else(|| Error::new("no \"figures\""))?;
        for (k, v) in values {
            let v = v.as_str().ok_or_else(|| Error::new(format!("figure {k:?} is not a string")))?;
            f.set(k.clone(), v);
        }
        Ok(f)
    }
}

/// The current UTC time as `YYYY-MM-DD HH:MM`, the form the reports' dates are read in (civil
/// from days, no time-zone database).
#[must_use]
pub fn utc_now() -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    utc_from_unix(secs)
}

fn utc_from_unix(secs: u64) -> String {
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // Howard Hinnant's civil_from_days.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02} {:02}:{:02}", rem / 3600, (rem % 3600) / 60)
}

/// The repository's root (this crate's parent folder).
#[must_use]
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("the crate sits in the repository").to_path_buf()
}

fn read(path: &Path) -> Result<String, Error> {
    std::fs::read_to_string(path).map_err(|e| Error::new(format!("{}: {e}", path.display())))
}

fn write_if_changed(path: &Path, text: &str) -> Result<bool, Error> {
    if std::fs::read_to_string(path).is_ok_and(|old| old == text) {
        return Ok(false);
    }
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| Error::new(format!("{}: {e}", dir.display())))?;
    }
    std::fs::write(path, text).map_err(|e| Error::new(format!("{}: {e}", path.display())))?;
    Ok(true)
}

/// The documents that may hold generated sections: README.md, ARCHITECTURE.md and every
/// `.md` file under `docs/`, sorted (relative to `root`).
#[must_use]
pub fn documents(root: &Path) -> Vec<PathBuf> {
    fn walk(dir: &Path, root: &Path, out: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else { return };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(&p, root, out);
            } else if p.extension().is_some_and(|x| x == "md") {
                out.push(p.strip_prefix(root).unwrap_or(&p).to_path_buf());
            }
        }
    }
    let mut out: Vec<PathBuf> =
        ["README.md", "ARCHITECTURE.md"].iter().map(PathBuf::from).filter(|p| root.join(p).is_file()).collect();
    let mut docs = Vec::new();
    walk(&root.join("docs"), root, &mut docs);
    docs.sort();
    out.extend(docs);
    out
}

/// Every study's figures file under `root`.
///
/// # Errors
/// When one is missing or unreadable.
pub fn load_all(root: &Path) -> Result<BTreeMap<Study, Figures>, Error> {
    Study::ALL
        .into_iter()
        .map(|s| {
            let path = root.join(s.figures_file());
            let f = Figures::from_json(&read(&path)?).map_err(|e| e.context(s.figures_file()))?;
            Ok((s, f))
        })
        .collect()
}

fn lookup(all: &BTreeMap<Study, Figures>) -> impl Fn(&str, &str) -> Option<String> + '_ {
    |study, key| Study::from_name(study).and_then(|s| all.get(&s)).and_then(|f| f.get(key))
}

const NAMES: [&str; 7] = [
    Study::ALL[0].name(),
    Study::ALL[1].name(),
    Study::ALL[2].name(),
    Study::ALL[3].name(),
    Study::ALL[4].name(),
    Study::ALL[5].name(),
    Study::ALL[6].name(),
];

/// Rewrites every generated section of the documents under `root` from the figures files;
/// returns the documents that changed.
///
/// # Errors
/// When a figures file is missing, a section malformed or a figure it names missing.
pub fn rewrite_sections(root: &Path) -> Result<Vec<PathBuf>, Error> {
    let all = load_all(root)?;
    let look = lookup(&all);
    let mut changed = Vec::new();
    for doc in documents(root) {
        let text = read(&root.join(&doc))?;
        let new = sections::rewrite(&text, &NAMES, &look).map_err(|e| e.context(doc.display()))?;
        if write_if_changed(&root.join(&doc), &new)? {
            changed.push(doc);
        }
    }
    Ok(changed)
}

/// Reads the committed reports of `studies` into their figures files, then rewrites every
/// generated section; returns the files that changed (relative to `root`).
///
/// # Errors
/// When a report cannot be read or lacks a figure, or [`rewrite_sections`] fails.
pub fn refresh(root: &Path, studies: &[Study]) -> Result<Vec<PathBuf>, Error> {
    let mut changed = Vec::new();
    for &s in studies {
        let figures = s.extract(&read(&root.join(s.report()))?)?;
        let file = PathBuf::from(s.figures_file());
        if write_if_changed(&root.join(&file), &figures.to_json())? {
            changed.push(file);
        }
    }
    changed.extend(rewrite_sections(root)?);
    Ok(changed)
}

/// What a study calls after writing its report to `report`: the figures are read from it (so a
/// report whose figures cannot be read fails its run, quick runs included), and when `report`
/// is the study's committed report in this repository, the figures file and the documents'
/// sections are rewritten. Returns the files that changed.
///
/// # Errors
/// When the figures cannot be read from the report, or [`refresh`] fails.
pub fn publish(study: Study, report: &Path) -> Result<Vec<PathBuf>, Error> {
    let text = read(report)?;
    study.extract(&text)?;
    let root = repo_root();
    let committed = root.join(study.report());
    let same = |a: &Path, b: &Path| a.canonicalize().ok().is_some_and(|a| b.canonicalize().ok() == Some(a));
    if same(report, &committed) { refresh(&root, &[study]) } else { Ok(Vec::new()) }
}

/// A figures file that differs from its report, or a section that differs from its figures.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Problem {
    /// The file, relative to the root.
    pub file: String,
    /// The section's name, for a document.
    pub section: Option<String>,
    pub message: String,
}

impl std::fmt::Display for Problem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.section {
            Some(s) => write!(f, "{}, section `{s}`: {}", self.file, self.message),
            None => write!(f, "{}: {}", self.file, self.message),
        }
    }
}

/// The first line where `a` and `b` differ (1-based), with both versions.
fn first_difference(expected: &str, found: &str) -> String {
    let (e, f): (Vec<&str>, Vec<&str>) = (expected.lines().collect(), found.lines().collect());
    let i = (0..e.len().max(f.len())).find(|&i| e.get(i) != f.get(i)).unwrap_or(0);
    format!(
        "line {} of the section reads {:?}, the figures give {:?}",
        i + 1,
        f.get(i).copied().unwrap_or("(nothing)"),
        e.get(i).copied().unwrap_or("(nothing)")
    )
}

/// Every figures file that differs from what its committed report gives, and every generated
/// section that differs from what the figures files give.
#[must_use]
pub fn check(root: &Path) -> Vec<Problem> {
    let fix = "run `cargo run -p voxcast-figures`";
    let mut problems = Vec::new();
    let mut all = BTreeMap::new();
    for s in Study::ALL {
        let file = s.figures_file();
        let problem = |message: String| Problem { file: file.clone(), section: None, message };
        let stored = match read(&root.join(&file)).and_then(|t| Figures::from_json(&t)) {
            Ok(f) => f,
            Err(e) => {
                problems.push(problem(format!("{e} ({fix})")));
                continue;
            }
        };
        match read(&root.join(s.report())).and_then(|t| s.extract(&t)) {
            Ok(fresh) if fresh == stored => {}
            Ok(fresh) => {
                let mut diffs: Vec<String> = Vec::new();
                for key in ["commit", "date"].into_iter().map(str::to_owned).chain(
                    fresh.values.keys().chain(stored.values.keys()).cloned().collect::<std::collections::BTreeSet<_>>(),
                ) {
                    let (a, b) = (fresh.get(&key), stored.get(&key));
                    if a != b {
                        diffs.push(format!("{key}: the report gives {a:?}, the file has {b:?}"));
                    }
                }
                let more = if diffs.len() > 5 { format!(" (and {} more)", diffs.len() - 5) } else { String::new() };
                diffs.truncate(5);
                problems.push(problem(format!("differs from {}: {}{more} ({fix})", s.report(), diffs.join("; "))));
            }
            Err(e) => problems.push(problem(e.to_string())),
        }
        all.insert(s, stored);
    }
    let look = lookup(&all);
    for doc in documents(root) {
        let name = doc.display().to_string();
        let Ok(text) = read(&root.join(&doc)) else { continue };
        let parsed = match sections::parse(&text) {
            Ok(p) => p,
            Err(e) => {
                problems.push(Problem { file: name.clone(), section: None, message: e.to_string() });
                continue;
            }
        };
        for s in parsed {
            let problem = |message: String| Problem { file: name.clone(), section: Some(s.name.clone()), message };
            match sections::render(&s.template, &NAMES, &look) {
                Ok(r) if r == s.generated => {}
                Ok(r) => problems.push(problem(format!("{} ({fix})", first_difference(&r, &s.generated)))),
                Err(e) => problems.push(problem(e.to_string())),
            }
        }
    }
    problems
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_files_round_trip() {
        let mut f = Figures::new(Study::Perf, "90ec390".into(), "2026-12-18".into());
        f.set("fps", "34.4 fps");
        let back = Figures::from_json(&f.to_json()).unwrap();
        assert_eq!(back, f);
        assert_eq!(back.get("commit").as_deref(), Some("90ec390"));
        assert_eq!(back.get("report").as_deref(), Some("docs/perf/report.md"));
        assert_eq!(back.get("nothing"), None);
    }

    #[test]
    fn utc_dates() {
        assert_eq!(utc_from_unix(0), "1970-01-01 00:00");
        // 2026-12-18 06:51 UTC.
        assert_eq!(utc_from_unix(1_797_576_660), "2026-12-18 06:51");
    }

    #[test]
    fn placeholder_names_are_the_studies() {
        assert_eq!(NAMES.to_vec(), Study::ALL.map(Study::name).to_vec());
    }
}
