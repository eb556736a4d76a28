//! The accuracy study of issue 6: each of voxcast's gradient estimators and pipelines against
//! analytic ground truth, error against time across sampling steps, with the Pareto front marked.
//!
//! For every scene (analytic fields sampled on a grid), method and step, [`run`] renders with the
//! core (single-threaded, median of a few frames), renders a reference from the closed-form field
//! and gradient with a much smaller step (and checks that it has converged by halving that step),
//! measures image RMSE, PSNR and SSIM against it and the normal angular error at the samples the
//! method shades, and writes `accuracy.md`, SVG charts and PNG picture grids. It then fits the
//! model of `quality = auto` ([`fit`]), measures where the committed model's picks land
//! ([`auto`]), and compares jittered with unjittered rays and eq. 1 on and off ([`variants`]).
//!
//! ```no_run
//! let report = voxcast_accuracy::run(&voxcast_accuracy::Options::quick("target/accuracy".into())).unwrap();
//! println!("{}", report.conclusions.most_accurate);
//! ```

pub mod auto;
pub mod chart;
pub mod fit;
pub mod measure;
pub mod picture;
pub mod report;
pub mod scenes;
pub mod ssim;
pub mod variants;

use indicatif::{ProgressBar, ProgressStyle};
use measure::{AngleStats, Picture};
use scenes::{Method, Scene};
use std::path::PathBuf;
use voxcast_core::quality::{MODEL, Model, SceneFeatures};

/// Early ray termination of every render, the core's and the reference's: high enough that the
/// light it drops (at most 0.1 %) is no floor under the errors measured.
pub const EARLY_TERMINATION: f32 = 0.999;

/// What to run and where to write.
#[derive(Clone, Debug)]
pub struct Options {
    pub width: u32,
    pub height: u32,
    /// Sampling steps, voxels.
    pub steps: Vec<f32>,
    /// The reference's step (voxels); its convergence is checked against twice this step.
    pub reference_step: f32,
    /// Frames timed per configuration (the median is reported).
    pub frames: usize,
    /// The step of the picture grid (one of `steps`).
    pub grid_step: f32,
    /// `accuracy.md` goes here, the charts and pictures in `accuracy/` below it.
    pub out: PathBuf,
    /// Quick mode (noted in the report).
    pub quick: bool,
    /// Show a progress bar on a terminal.
    pub progress: bool,
}

impl Options {
    /// The full study: 256x256, steps 0.1 to 2, reference step 0.02, median of 3 frames.
    #[must_use]
    pub fn full(out: PathBuf) -> Self {
        Self {
            width: 256,
            height: 256,
            steps: vec![0.1, 0.25, 0.5, 1.0, 2.0],
            reference_step: 0.02,
            frames: 3,
            grid_step: 0.5,
            out,
            quick: false,
            progress: true,
        }
    }

    /// A few seconds: 96x96, three steps, a coarser reference, one frame each.
    #[must_use]
    pub fn quick(out: PathBuf) -> Self {
        Self {
            width: 96,
            height: 96,
            steps: vec![0.25, 0.5, 2.0],
            reference_step: 0.1,
            frames: 1,
            grid_step: 0.5,
            out,
            quick: true,
            progress: false,
        }
    }
}

/// One method at one step in one scene.
#[derive(Clone, Debug)]
pub struct Row {
    pub method: Method,
    pub step: f32,
    pub timing: measure::Timing,
    pub rmse: f64,
    pub psnr: f64,
    /// Mean SSIM over R, G, B against the reference ([`ssim`]).
    pub ssim: f64,
    pub normals: AngleStats,
    /// On the Pareto front of (frame time, RMSE) of its scene.
    pub pareto: bool,
}

/// Everything measured for one scene.
#[derive(Debug)]
pub struct SceneResult {
    pub scene: Scene,
    pub reference: Picture,
    /// The reference at twice the step, for the convergence check.
    pub coarse: Picture,
    /// RMSE between the references at `2 * reference_step` and `reference_step`.
    pub convergence_rmse: f64,
    pub rows: Vec<Row>,
    /// What `quality = auto` reads of the scene.
    pub features: SceneFeatures,
    /// Auto's picks, committed model then leave-one-scene-out.
    pub auto: Vec<auto::AutoRow>,
}

/// The study's answers for Marschner–Lobb 41³ (sentences with their numbers).
#[derive(Clone, Debug)]
pub struct Conclusions {
    pub most_accurate: String,
    pub fastest_within_1db: String,
    /// One sentence per other method.
    pub eq6_claim: Vec<String>,
}

/// The whole study.
#[derive(Debug)]
pub struct Report {
    pub options: Options,
    pub scenes: Vec<SceneResult>,
    pub conclusions: Conclusions,
    /// The model refitted on this run (compare with the committed `quality::MODEL`).
    pub fitted: Model,
    /// Eq. 6 with and without jitter on the sphere, at low rates.
    pub jitter: Vec<variants::Variant>,
    /// Marschner–Lobb 41³ with eq. 1 gradient opacity.
    pub eq1: variants::Eq1,
    /// Files written.
    pub files: Vec<PathBuf>,
}

/// Error of [`run`].
#[derive(Debug)]
pub enum Error {
    Render(voxcast_core::RenderError),
    Io(std::io::Error),
    Chart(String),
    Image(image::ImageError),
}

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Render(e) => write!(f, "render: {e}"),
            Self::Io(e) => write!(f, "i/o: {e}"),
            Self::Chart(e) => write!(f, "chart: {e}"),
            Self::Image(e) => write!(f, "png: {e}"),
        }
    }
}

impl std::error::Error for Error {}

impl From<voxcast_core::RenderError> for Error {
    fn from(e: voxcast_core::RenderError) -> Self {
        Self::Render(e)
    }
}
impl From<std::io::Error> for Error {
    fn from(e: std::io::Error) -> Self {
        Self::Io(e)
    }
}
impl From<image::ImageError> for Error {
    fn from(e: image::ImageError) -> Self {
        Self::Image(e)
    }
}

/// Marks the points not dominated in (time, error): no other point is at least as fast and at
/// least as accurate, and strictly better in one.
#[must_use]
pub fn pareto(points: &[(f64, f64)]) -> Vec<bool> {
    points.iter().map(|&(t, e)| !points.iter().any(|&(t2, e2)| t2 <= t && e2 <= e && (t2 < t || e2 < e))).collect()
}

/// Runs the study and writes the report, charts and pictures under `options.out`.
///
/// # Errors
/// If the core rejects a configuration or a file cannot be written.
pub fn run(options: &Options) -> Result<Report, Error> {
    let scenes = Scene::all();
    let (w, h) = (options.width, options.height);
    let jobs = scenes.len() * (2 + Method::ALL.len() * options.steps.len());
    let bar = if options.progress { ProgressBar::new(jobs as u64) } else { ProgressBar::hidden() };
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} [{elapsed} < {eta}] {msg}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    let mut results = Vec::new();
    for scene in scenes {
        // The per-volume macrocell ranges are computed on first use: not inside a timed frame.
        let _ = scene.volume.macrocells();
        bar.set_message(format!("{}: reference at step {}", scene.slug, 2.0 * options.reference_step));
        let coarse = measure::reference(&scene, w, h, 2.0 * options.reference_step);
        bar.inc(1);
        bar.set_message(format!("{}: reference at step {}", scene.slug, options.reference_step));
        let reference = measure::reference(&scene, w, h, options.reference_step);
        bar.inc(1);
        let convergence_rmse = coarse.rmse(&reference);
        let mut rows = Vec::new();
        for method in Method::ALL {
            for &step in &options.steps {
                bar.set_message(format!("{}: {} at step {step}", scene.slug, method.name()));
                let timing = measure::time_frames(&scene, &method.settings(w, h, step), options.frames)?;
                let picture = Picture::from_image(&timing.image);
                let rmse = picture.rmse(&reference);
                let ssim = ssim::ssim(&picture, &reference);
                let normals = measure::normal_errors(&scene, method, w, h, step)?;
                rows.push(Row { method, step, timing, rmse, psnr: measure::psnr(rmse), ssim, normals, pareto: false });
                bar.inc(1);
            }
        }
        let front = pareto(&rows.iter().map(|r| (r.timing.frame_seconds, r.rmse)).collect::<Vec<_>>());
        for (row, on) in rows.iter_mut().zip(front) {
            row.pareto = on;
        }
        let features = SceneFeatures::measure(&scene.volume, &scene.transfer);
        results.push(SceneResult { scene, reference, coarse, convergence_rmse, rows, features, auto: Vec::new() });
    }
    let size = (w, h, options.frames);
    let all: Vec<(&SceneResult, SceneFeatures)> = results.iter().map(|s| (s, s.features)).collect();
    let fitted = fit::fit(&all);
    let mut picks = Vec::new();
    for (i, s) in results.iter().enumerate() {
        bar.set_message(format!("{}: quality = auto", s.scene.slug));
        let others: Vec<(&SceneResult, SceneFeatures)> =
            all.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, x)| *x).collect();
        let mut rows = auto::evaluate(&MODEL, auto::Fit::Committed, &s.scene, s, &s.features, size)?;
        rows.extend(auto::evaluate(&fit::fit(&others), auto::Fit::LeaveOneOut, &s.scene, s, &s.features, size)?);
        picks.push(rows);
    }
    for (s, rows) in results.iter_mut().zip(picks) {
        s.auto = rows;
    }
    bar.set_message("jitter and eq. 1");
    let sphere = results.iter().find(|s| s.scene.slug == "sphere48").expect("the sphere scene");
    let jitter = variants::jitter(sphere, size)?;
    let eq1 = variants::eq1(Scene::marschner_lobb(41), options.grid_step, options.reference_step, size)?;
    bar.finish_and_clear();
    let conclusions = report::conclusions(&results[0]);
    let mut report =
        Report { options: options.clone(), scenes: results, conclusions, fitted, jitter, eq1, files: Vec::new() };
    report.files = report::write(&report)?;
    Ok(report)
}
