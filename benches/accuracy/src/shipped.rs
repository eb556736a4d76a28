//! The model as shipped: `core/src/quality_fit.rs`, the constants the core compiles into
//! `quality::MODEL`, and `docs/accuracy/fit.json`, the record of the fit they came from (what was
//! measured, where, at which commit). `accuracy --refit` writes both from one [`FitRecord`]; a test
//! (`tests/shipped.rs`) fails when the committed constants and the committed record disagree.
//!
//! Every number is rounded once, to the decimals the Rust prints ([`FitRecord::rounded`]), and both
//! files are written from the rounded model, so `MODEL` equals the record's model exactly.

use std::borrow::Cow;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use voxcast_core::Reconstruction;
use voxcast_core::quality::{MethodModel, Model};

/// The generated Rust, relative to the repository.
pub const RUST_PATH: &str = "core/src/quality_fit.rs";
/// The fit's record, relative to the repository.
pub const JSON_PATH: &str = "docs/accuracy/fit.json";
/// The command that writes both.
pub const COMMAND: &str = "cargo run --release -p voxcast-accuracy -- --refit";

/// The repository this package sits in.
#[must_use]
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// How a fit was measured.
#[derive(Clone, Debug, PartialEq)]
pub struct Provenance {
    /// `git rev-parse --short=12 HEAD` when the fit ran.
    pub commit: String,
    /// CPU model and core count, and the load average at the end of the run.
    pub machine: String,
    pub load_average: String,
    /// The scenes fitted on (slugs).
    pub scenes: Vec<String>,
    pub width: u32,
    pub height: u32,
    /// Sampling steps of the rows, and the analytic reference's step.
    pub steps: Vec<f32>,
    pub reference_step: f32,
    /// Frames timed per configuration (the median is fitted).
    pub frames: usize,
    /// What the frame times are.
    pub clock: String,
}

/// A fitted model and how it was measured.
#[derive(Clone, Debug, PartialEq)]
pub struct FitRecord {
    pub model: Model,
    pub provenance: Provenance,
}

/// Why a record cannot be read.
#[derive(Debug)]
pub struct RecordError(pub String);

impl std::fmt::Display for RecordError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)
    }
}

impl std::error::Error for RecordError {}

/// `x` rounded to `decimals` places, as Rust and JSON read the printed number back.
fn round(x: f64, decimals: usize) -> f64 {
    format!("{x:.decimals$}").parse().expect("a printed f64 parses")
}

/// `text` as comment lines starting with `prefix`, at most [`WRAP`] characters wide.
fn wrap(prefix: &str, text: &str) -> String {
    let mut out = String::new();
    let mut line = prefix.to_owned();
    for word in text.split_whitespace() {
        if line.len() > prefix.len() && line.len() + 1 + word.len() > WRAP {
            out.push_str(&line);
            out.push('\n');
            line = prefix.to_owned();
        }
        line.push(' ');
        line.push_str(word);
    }
    out.push_str(&line);
    out.push('\n');
    out
}

/// Width of the generated comments.
const WRAP: usize = 100;

/// A step as JSON prints it (`0.1`, not the f32's widened `0.10000000149011612`).
fn step_json(x: f32) -> f64 {
    x.to_string().parse().expect("a printed f32 parses")
}

/// The Rust name of a reconstruction (`Reconstruction::{name}`).
fn variant(r: Reconstruction) -> String {
    format!("{r:?}")
}

impl FitRecord {
    /// `model` with every term rounded to the decimals of the generated Rust (ln b and q to 4,
    /// floors to 5, margins and costs to 2).
    #[must_use]
    pub fn rounded(model: &Model, provenance: Provenance) -> Self {
        let methods = model
            .methods
            .iter()
            .map(|m| MethodModel {
                shading: round(m.shading, 5),
                position: round(m.position, 5),
                margin_db: round(m.margin_db, 2),
                cost: round(m.cost, 2),
                ..*m
            })
            .collect();
        Self {
            model: Model {
                ln_b: round(model.ln_b, 4),
                q: round(model.q, 4),
                min_step: model.min_step,
                max_step: model.max_step,
                methods: Cow::Owned(methods),
            },
            provenance,
        }
    }

    /// The record as `docs/accuracy/fit.json` (pretty, with a final newline).
    #[must_use]
    pub fn to_json(&self) -> String {
        let p = &self.provenance;
        let m = &self.model;
        let methods: Vec<serde_json::Value> = m
            .methods
            .iter()
            .map(|c| {
                serde_json::json!({
                    "reconstruction": c.reconstruction.name(),
                    "shading": c.shading,
                    "position": c.position,
                    "margin_db": c.margin_db,
                    "cost": c.cost,
                    "leaps": c.leaps,
                })
            })
            .collect();
        let value = serde_json::json!({
            "written_by": COMMAND,
            "rust": RUST_PATH,
            "fit": {
                "commit": p.commit,
                "machine": p.machine,
                "load_average": p.load_average,
                "scenes": p.scenes,
                "width": p.width,
                "height": p.height,
                "steps": p.steps.iter().map(|&x| step_json(x)).collect::<Vec<_>>(),
                "reference_step": step_json(p.reference_step),
                "frames": p.frames,
                "clock": p.clock,
            },
            "model": {
                "ln_b": m.ln_b,
                "q": m.q,
                "min_step": step_json(m.min_step),
                "max_step": step_json(m.max_step),
                "methods": methods,
            },
        });
        let mut s = serde_json::to_string_pretty(&value).expect("JSON of plain values");
        s.push('\n');
        s
    }

    /// Reads a record written by [`FitRecord::to_json`].
    ///
    /// # Errors
    /// A field missing or of the wrong type, or an unknown reconstruction.
    pub fn from_json(text: &str) -> Result<Self, RecordError> {
        let v: serde_json::Value = serde_json::from_str(text).map_err(|e| RecordError(e.to_string()))?;
        let at = |v: &serde_json::Value, path: &str| -> Result<serde_json::Value, RecordError> {
            v.pointer(path).cloned().ok_or_else(|| RecordError(format!("{path} is missing")))
        };
        let num = |v: &serde_json::Value, path: &str| -> Result<f64, RecordError> {
            at(v, path)?.as_f64().ok_or_else(|| RecordError(format!("{path} is not a number")))
        };
        let text_of = |v: &serde_json::Value, path: &str| -> Result<String, RecordError> {
            at(v, path)?.as_str().map(str::to_owned).ok_or_else(|| RecordError(format!("{path} is not a string")))
        };
        let list = |v: &serde_json::Value, path: &str| -> Result<Vec<serde_json::Value>, RecordError> {
            at(v, path)?.as_array().cloned().ok_or_else(|| RecordError(format!("{path} is not a list")))
        };
        let mut methods = Vec::new();
        for (i, c) in list(&v, "/model/methods")?.iter().enumerate() {
            let name = text_of(c, "/reconstruction")?;
            let reconstruction = Reconstruction::from_name(&name)
                .ok_or_else(|| RecordError(format!("/model/methods/{i}: unknown reconstruction {name:?}")))?;
            methods.push(MethodModel {
                reconstruction,
                shading: num(c, "/shading")?,
                position: num(c, "/position")?,
                margin_db: num(c, "/margin_db")?,
                cost: num(c, "/cost")?,
                leaps: at(c, "/leaps")?.as_bool().ok_or_else(|| RecordError(format!("/model/methods/{i}/leaps")))?,
            });
        }
        let model = Model {
            ln_b: num(&v, "/model/ln_b")?,
            q: num(&v, "/model/q")?,
            min_step: num(&v, "/model/min_step")? as f32,
            max_step: num(&v, "/model/max_step")? as f32,
            methods: Cow::Owned(methods),
        };
        let provenance = Provenance {
            commit: text_of(&v, "/fit/commit")?,
            machine: text_of(&v, "/fit/machine")?,
            load_average: text_of(&v, "/fit/load_average")?,
            scenes: list(&v, "/fit/scenes")?.iter().filter_map(|s| s.as_str().map(str::to_owned)).collect(),
            width: num(&v, "/fit/width")? as u32,
            height: num(&v, "/fit/height")? as u32,
            steps: list(&v, "/fit/steps")?.iter().filter_map(serde_json::Value::as_f64).map(|s| s as f32).collect(),
            reference_step: num(&v, "/fit/reference_step")? as f32,
            frames: num(&v, "/fit/frames")? as usize,
            clock: text_of(&v, "/fit/clock")?,
        };
        Ok(Self { model, provenance })
    }

    /// `core/src/quality_fit.rs` for this record (formatted as `cargo fmt` leaves it).
    #[must_use]
    pub fn to_rust(&self) -> String {
        let p = &self.provenance;
        let steps: Vec<String> = p.steps.iter().map(ToString::to_string).collect();
        let mut s = wrap(
            "//!",
            &format!(
                "`quality::MODEL` as fitted: generated by `{COMMAND}`, which also writes the record of the fit, \
                 `{JSON_PATH}`. Do not edit by hand: refit. A test of the accuracy study fails when the two disagree."
            ),
        );
        s.push_str(
            "\nuse crate::quality_model::{MethodModel, Model};\nuse crate::reconstruction::Reconstruction;\nuse std::borrow::Cow;\n\n",
        );
        s.push_str(&wrap(
            "///",
            &format!(
                "Fitted by the accuracy study at commit `{}` on its analytic scenes only ({}; {}x{} pixels, steps {}, \
                 reference step {}; every fused reconstruction on the four-lane path with leaping): the error terms \
                 from their RMSEs, the costs from their single-threaded frame times ({}, median of {} frames). The \
                 study scores this model as it is on every other scene.",
                p.commit,
                p.scenes.join(", "),
                p.width,
                p.height,
                steps.join(", "),
                p.reference_step,
                p.clock,
                p.frames,
            ),
        ));
        let m = &self.model;
        let _ = writeln!(
            s,
            "pub const MODEL: Model = Model {{\n    ln_b: {:.4},\n    q: {:.4},\n    min_step: {:?},\n    max_step: {:?},\n    methods: Cow::Borrowed(&[",
            m.ln_b, m.q, m.min_step, m.max_step
        );
        for c in m.methods.iter() {
            let _ = writeln!(
                s,
                "        MethodModel {{\n            reconstruction: Reconstruction::{},\n            shading: {:.5},\n            \
                 position: {:.5},\n            margin_db: {:.2},\n            cost: {:.2},\n            leaps: {},\n        }},",
                variant(c.reconstruction),
                c.shading,
                c.position,
                c.margin_db,
                c.cost,
                c.leaps
            );
        }
        s.push_str("    ]),\n};\n");
        s
    }

    /// Writes both files under `root` (the repository); returns their paths.
    ///
    /// # Errors
    /// If a file cannot be written.
    pub fn write(&self, root: &Path) -> std::io::Result<Vec<PathBuf>> {
        let (rust, json) = (root.join(RUST_PATH), root.join(JSON_PATH));
        if let Some(dir) = json.parent() {
            std::fs::create_dir_all(dir)?;
        }
        std::fs::write(&rust, self.to_rust())?;
        std::fs::write(&json, self.to_json())?;
        Ok(vec![rust, json])
    }

    /// The committed record, `docs/accuracy/fit.json` of this repository.
    ///
    /// # Errors
    /// If the file cannot be read or parsed.
    pub fn committed() -> Result<Self, RecordError> {
        let path = repo_root().join(JSON_PATH);
        let text = std::fs::read_to_string(&path).map_err(|e| RecordError(format!("{JSON_PATH}: {e}")))?;
        Self::from_json(&text).map_err(|e| RecordError(format!("{JSON_PATH}: {e}")))
    }
}
