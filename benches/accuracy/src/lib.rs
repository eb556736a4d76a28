//! The accuracy study (issues 6 and 11): each of voxcast's methods against ground truth, error
//! against time across sampling steps, the Pareto front marked.
//!
//! - **Analytic scenes** (noise-free f32 fields with closed-form value and gradient): the fit of
//!   `quality = auto` ([`fit`]) uses these only.
//! - **Unseen scenes**, never fitted on: real scans reduced by 2 against their full resolution,
//!   and the stability sweeps (noise, quantisation, anisotropic spacing, a label volume, a
//!   homogeneous region, transfer-function width), each with several views.
//!
//! For every scene, method and step, [`run`] renders with the core (single-threaded, median of
//! several frames with their range), renders a reference with the study's own renderer
//! ([`measure::reference`]: only the rays are the core's), and measures whole-frame and
//! foreground PSNR and SSIM, the normal error of every method at the same positions, and where
//! auto lands ([`auto`]), with `quality::MODEL` as shipped. [`run_volume`] does the real-scan
//! study on any file, [`oracle`] measures auto against a brute-force oracle on one, and [`refit`]
//! fits the model that [`shipped`] writes into the core.
//!
//! ```no_run
//! let report = voxcast_accuracy::run(&voxcast_accuracy::Options::quick("target/accuracy".into())).unwrap();
//! println!("{}", report.conclusions.most_accurate);
//! ```

pub mod analytic;
pub mod auto;
pub mod chart;
pub mod fit;
pub mod measure;
pub mod oracle;
pub mod passes;
pub mod picture;
pub mod report;
pub mod scenes;
pub mod shipped;
pub mod ssim;
pub mod variants;
pub mod volumes;

use indicatif::{ProgressBar, ProgressStyle};
use measure::{AngleStats, Picture};
use scenes::{Group, Method, Scene};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use voxcast_core::quality::{MODEL, Model, SceneFeatures};
use voxcast_core::{Preset, Reconstruction, TransferFunction, Volume};

/// Early ray termination of every render, the core's and the reference's: high enough that the
/// light it drops (at most 0.1 %) is no floor under the errors measured.
pub const EARLY_TERMINATION: f32 = 0.999;

/// Image size, steps and reference step of one class of scenes.
#[derive(Clone, Debug, PartialEq)]
pub struct Sweep {
    pub width: u32,
    pub height: u32,
    /// Sampling steps, voxels.
    pub steps: Vec<f32>,
    /// The reference's step (voxels of the methods' volume); its convergence is checked against
    /// twice this step.
    pub reference_step: f32,
    /// Views per scene.
    pub views: usize,
}

/// What to run and where to write.
#[derive(Clone, Debug)]
pub struct Options {
    /// The analytic scenes of the fit.
    pub analytic: Sweep,
    /// The stability sweeps.
    pub sweeps: Sweep,
    /// The real scans.
    pub scans: Sweep,
    /// Frames timed per configuration (median and range reported).
    pub frames: usize,
    /// The step of the picture grids (one of every sweep's steps).
    pub grid_step: f32,
    /// `accuracy.md` goes here, the charts and pictures in `accuracy/` below it.
    pub out: PathBuf,
    /// `../shared/data`, for the real scans (skipped, and said so, when `None`).
    pub data: Option<PathBuf>,
    /// Quick mode (noted in the report).
    pub quick: bool,
    /// Show a progress bar on a terminal.
    pub progress: bool,
}

/// `../shared/data` beside the repository, if present.
#[must_use]
pub fn shared_data() -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    dir.join("MANIFEST.md").is_file().then_some(dir)
}

impl Options {
    /// The full study.
    #[must_use]
    pub fn full(out: PathBuf) -> Self {
        Self {
            analytic: Sweep {
                width: 128,
                height: 128,
                steps: vec![0.1, 0.25, 0.5, 1.0, 2.0],
                reference_step: 0.02,
                views: 1,
            },
            sweeps: Sweep { width: 96, height: 96, steps: vec![0.25, 0.5, 1.0, 2.0], reference_step: 0.05, views: 3 },
            scans: Sweep {
                width: 112,
                height: 112,
                steps: vec![0.1, 0.25, 0.5, 1.0, 2.0],
                reference_step: 0.05,
                views: 3,
            },
            frames: 5,
            grid_step: 0.5,
            out,
            data: shared_data(),
            quick: false,
            progress: true,
        }
    }

    /// Well under a minute: small images, two steps, coarse references, two frames each.
    #[must_use]
    pub fn quick(out: PathBuf) -> Self {
        let small = |w| Sweep { width: w, height: w, steps: vec![0.5, 2.0], reference_step: 0.2, views: 1 };
        Self {
            analytic: Sweep { views: 1, ..small(64) },
            sweeps: Sweep { views: 2, ..small(32) },
            scans: Sweep { views: 1, ..small(48) },
            frames: 2,
            grid_step: 0.5,
            out,
            data: shared_data(),
            quick: true,
            progress: false,
        }
    }
}

/// One method at one step in one scene, over its views.
#[derive(Clone, Debug)]
pub struct Row {
    pub method: Method,
    pub step: f32,
    /// Of the first view.
    pub timing: measure::Timing,
    /// Whole-frame RMSE over the views (root of the mean squared error).
    pub rmse: f64,
    pub psnr: f64,
    /// Over the pixels either image covers, pooled over the views.
    pub psnr_masked: f64,
    /// Mean SSIM over R, G, B and the views ([`ssim`]), whole frame and foreground.
    pub ssim: f64,
    pub ssim_masked: f64,
    /// Normal error at the samples the method itself shades (analytic scenes only).
    pub normals: AngleStats,
    /// On the Pareto front of (frame time, RMSE) of its scene.
    pub pareto: bool,
    /// The view with the lowest PSNR, its picture and PSNR (kept at the grid step only).
    pub worst: Option<(usize, Picture, f64)>,
}

/// Everything measured for one scene.
#[derive(Debug)]
pub struct SceneResult {
    pub scene: Scene,
    /// Per view.
    pub references: Vec<Picture>,
    /// The reference of the first view at twice the step, for the convergence check.
    pub coarse: Picture,
    /// RMSE between the references at `2 * reference_step` and `reference_step`.
    pub convergence_rmse: f64,
    pub reference_step: f32,
    pub size: (u32, u32),
    pub rows: Vec<Row>,
    /// Every method's normal error at the same positions (first view, grid step).
    pub normals_same: Vec<(Method, AngleStats)>,
    /// What `quality = auto` reads of the scene, and the feature pass's time (seconds, one
    /// thread).
    pub features: SceneFeatures,
    pub feature_seconds: f64,
    /// Auto's picks.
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
    /// Analytic scenes first (Marschner–Lobb 41³ the first), then the unseen ones.
    pub scenes: Vec<SceneResult>,
    pub conclusions: Conclusions,
    /// The model [`fit::fit`] makes of this run's analytic scenes, shown beside the shipped one
    /// (`quality::MODEL`, which auto's picks use) to show how far it has drifted; `--refit` ships a
    /// refit.
    pub fitted: Model,
    /// The reconstruction of the scans' references.
    pub scan_reference: Reconstruction,
    /// Why real scans are missing, if they are.
    pub scans_skipped: Option<String>,
    /// Eq. 6 with and without jitter on the sphere, at low rates.
    pub jitter: Vec<variants::Variant>,
    /// Marschner–Lobb 41³ with eq. 1 gradient opacity.
    pub eq1: variants::Eq1,
    /// Refinement passes against a smaller step: the sphere, and the CT head when present.
    pub passes: Vec<passes::Table>,
    /// Wall-clock seconds of the run.
    pub elapsed_seconds: f64,
    /// Files written.
    pub files: Vec<PathBuf>,
}

/// Error of [`run`].
#[derive(Debug)]
pub enum Error {
    Render(voxcast_core::RenderError),
    Io(std::io::Error),
    Chart(String),
    Image(voxcast_figures::png::Error),
    Input(String),
}

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Render(e) => write!(f, "render: {e}"),
            Self::Io(e) => write!(f, "i/o: {e}"),
            Self::Chart(e) => write!(f, "chart: {e}"),
            Self::Image(e) => write!(f, "{e}"),
            Self::Input(e) => write!(f, "{e}"),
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
impl From<voxcast_figures::png::Error> for Error {
    fn from(e: voxcast_figures::png::Error) -> Self {
        Self::Image(e)
    }
}

/// Marks the points not dominated in (time, error): no other point is at least as fast and at
/// least as accurate, and strictly better in one.
#[must_use]
pub fn pareto(points: &[(f64, f64)]) -> Vec<bool> {
    points.iter().map(|&(t, e)| !points.iter().any(|&(t2, e2)| t2 <= t && e2 <= e && (t2 < t || e2 < e))).collect()
}

/// Loads any file the formats crate reads; data files named by a header come from its folder.
///
/// # Errors
/// The file's I/O or parse error, naming the file.
pub fn load_volume(path: &Path) -> Result<Volume, Error> {
    load_file(path).map(|l| l.volume)
}

/// [`load_volume`] with what the reader says of the file, and a folder read as a DICOM series
/// (its files in name order, sub-folders to a depth of 8, hidden entries and symbolic links
/// skipped; the default series).
///
/// # Errors
/// The file's I/O or parse error, naming the file.
pub fn load_file(path: &Path) -> Result<voxcast_formats::Loaded, Error> {
    let named = |e: &dyn std::fmt::Display| Error::Input(format!("{}: {e}", path.display()));
    if path.is_dir() {
        let mut files = Vec::new();
        read_tree(path, path, 0, &mut files).map_err(|e| named(&e))?;
        files.sort_by(|a, b| a.0.cmp(&b.0));
        return voxcast_formats::parse_dicom_series(&files, None).map_err(|e| named(&e));
    }
    let bytes = std::fs::read(path).map_err(|e| named(&e))?;
    let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default().to_owned();
    voxcast_formats::detect_and_parse(&name, &bytes, |rel: &str| std::fs::read(dir.join(rel))).map_err(|e| named(&e))
}

/// The files under `dir` as (path relative to `root`, bytes).
fn read_tree(root: &Path, dir: &Path, depth: usize, out: &mut Vec<(String, Vec<u8>)>) -> std::io::Result<()> {
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        let kind = entry.file_type()?;
        if entry.file_name().to_string_lossy().starts_with('.') || kind.is_symlink() {
            continue;
        }
        let path = entry.path();
        if kind.is_dir() {
            if depth < 8 {
                read_tree(root, &path, depth + 1, out)?;
            }
        } else {
            let name = path.strip_prefix(root).unwrap_or(&path).to_string_lossy().into_owned();
            out.push((name, std::fs::read(&path)?));
        }
    }
    Ok(())
}

fn progress(on: bool, jobs: u64) -> ProgressBar {
    let bar = if on { ProgressBar::new(jobs) } else { ProgressBar::hidden() };
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} [{elapsed} < {eta}] {msg}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    bar
}

/// Combines per-view errors into a row.
fn combine(errors: &[(measure::ImageError, f64, f64)]) -> (f64, f64, f64, f64) {
    let n = errors.len() as f64;
    let mse = errors.iter().map(|e| e.0.mse).sum::<f64>() / n;
    let masked: usize = errors.iter().map(|e| e.0.masked).sum();
    let mse_m = if masked > 0 {
        errors.iter().map(|e| e.0.mse_masked * e.0.masked as f64).sum::<f64>() / masked as f64
    } else {
        0.0
    };
    let ssim = errors.iter().map(|e| e.1).sum::<f64>() / n;
    let ssim_m = errors.iter().map(|e| e.2).sum::<f64>() / n;
    (mse.sqrt(), mse_m.sqrt(), ssim, ssim_m)
}

/// Renders `method` at `step` in every view of `result.scene` (the first view timed `frames`
/// times) and measures it against the references.
///
/// # Errors
/// If the core rejects the configuration.
pub fn measure_row(
    scene: &Scene,
    references: &[Picture],
    size: (u32, u32),
    method: Method,
    step: f32,
    frames: usize,
    keep_worst: bool,
) -> Result<Row, Error> {
    let settings = method.settings(size.0, size.1, step);
    let mut timing = None;
    let mut errors = Vec::new();
    let mut worst: Option<(usize, Picture, f64)> = None;
    for (v, camera) in scene.views.iter().enumerate() {
        let t = measure::time_frames(scene, camera, &settings, if v == 0 { frames } else { 1 })?;
        let picture = Picture::from_image(&t.image);
        let e = picture.error(&references[v]);
        let mask = picture.union_mask(&references[v]);
        let s = ssim::ssim(&picture, &references[v]);
        let sm = ssim::ssim_masked(&picture, &references[v], Some(&mask));
        let p = measure::psnr(e.mse.sqrt());
        if keep_worst && worst.as_ref().is_none_or(|w| p < w.2) {
            worst = Some((v, picture, p));
        }
        errors.push((e, s, sm));
        if v == 0 {
            timing = Some(t);
        }
    }
    let (rmse, rmse_m, ssim, ssim_masked) = combine(&errors);
    Ok(Row {
        method,
        step,
        timing: timing.expect("a scene has a view"),
        rmse,
        psnr: measure::psnr(rmse),
        psnr_masked: measure::psnr(rmse_m),
        ssim,
        ssim_masked,
        normals: AngleStats::default(),
        pareto: false,
        worst,
    })
}

/// Measures one scene: references, every method at every step, normals, features.
///
/// # Errors
/// If the core rejects a configuration.
pub fn measure_scene(
    scene: Scene,
    sweep: &Sweep,
    frames: usize,
    grid_step: f32,
    own_normals: bool,
    bar: &ProgressBar,
    known: Option<(Vec<Picture>, Picture)>,
) -> Result<SceneResult, Error> {
    use rayon::prelude::*;
    let (w, h) = (sweep.width, sweep.height);
    let _ = scene.volume.macrocells();
    bar.set_message(format!("{}: references", scene.slug));
    let (references, coarse) = known.unwrap_or_else(|| {
        let references: Vec<Picture> =
            (0..scene.views.len()).map(|v| measure::reference(&scene, v, w, h, sweep.reference_step)).collect();
        (references, measure::reference(&scene, 0, w, h, 2.0 * sweep.reference_step))
    });
    let convergence_rmse = coarse.rmse(&references[0]);
    bar.inc(1);
    let methods = Method::all();
    bar.set_message(format!("{}: every method and step", scene.slug));
    // Configurations run in parallel, one per core (each timed on its own thread's CPU clock).
    let jobs: Vec<(Method, f32)> = methods.iter().flat_map(|&m| sweep.steps.iter().map(move |&s| (m, s))).collect();
    let mut rows = jobs
        .par_iter()
        .map(|&(method, step)| {
            let mut row = measure_row(&scene, &references, (w, h), method, step, frames, step == grid_step)?;
            if own_normals {
                row.normals = measure::normals_own_samples(&scene, method, w, h, step)?;
            }
            bar.inc(1);
            Ok(row)
        })
        .collect::<Result<Vec<Row>, Error>>()?;
    rows.sort_by_key(|r| jobs.iter().position(|j| *j == (r.method, r.step)));
    let front = pareto(&rows.iter().map(|r| (r.timing.frame_seconds, r.rmse)).collect::<Vec<_>>());
    for (row, on) in rows.iter_mut().zip(front) {
        row.pareto = on;
    }
    let same = measure::normals_same_positions(&scene, &methods, 0, w, h, grid_step);
    let t0 = measure::thread_cpu_seconds();
    let features = SceneFeatures::measure(&scene.volume, &scene.render_transfer);
    let feature_seconds = measure::thread_cpu_seconds() - t0;
    Ok(SceneResult {
        references,
        coarse,
        convergence_rmse,
        reference_step: sweep.reference_step,
        size: (w, h),
        rows,
        normals_same: methods.into_iter().zip(same).collect(),
        features,
        feature_seconds,
        auto: Vec::new(),
        scene,
    })
}

/// The fused method with the highest mean PSNR at the finest step over `analytic`: the most
/// accurate, which reconstructs the scans' references.
#[must_use]
pub fn most_accurate(analytic: &[SceneResult]) -> Reconstruction {
    let score = |r: Reconstruction| {
        analytic
            .iter()
            .filter_map(|s| {
                s.rows
                    .iter()
                    .filter(|row| row.method == Method::Fused(r))
                    .min_by(|a, b| a.step.total_cmp(&b.step))
                    .map(|row| row.psnr)
            })
            .sum::<f64>()
    };
    Reconstruction::ALL.into_iter().max_by(|a, b| score(*a).total_cmp(&score(*b))).expect("reconstructions")
}

/// The real scans of `../shared/data` (the CT head with `ct-skin-bone`, the MRI head with
/// `ct-skin`) and the CT head's noise variants, or why not.
fn scan_scenes(options: &Options, reference: Reconstruction) -> Result<Vec<Scene>, String> {
    let dir = options.data.as_ref().ok_or("../shared/data not found")?;
    let views = options.scans.views;
    let ct = Arc::new(load_volume(&dir.join("ct-head/CThead.nhdr")).map_err(|e| format!("the CT head: {e}"))?);
    let mri =
        Arc::new(load_volume(&dir.join("mri-head-t1/chris_t1.nii.gz")).map_err(|e| format!("the MRI head: {e}"))?);
    let ct_tf = Preset::CtSkinBone.transfer_function();
    let mut out = vec![
        Scene::scan(
            "CT head (reduced by 2), ct-skin-bone",
            "scan-ct",
            ct.clone(),
            ct_tf.clone(),
            scenes::scan_camera(true),
            views,
            reference,
        ),
        Scene::scan(
            "MRI head T1 (reduced by 2), ct-skin",
            "scan-mri",
            mri,
            Preset::CtSkin.transfer_function(),
            scenes::scan_camera(false),
            views,
            reference,
        ),
    ];
    let reduced = volumes::reduce_by_2(&ct);
    for (i, sigma) in volumes::NOISE_LEVELS.into_iter().enumerate() {
        let noisy = volumes::add_noise(&reduced, sigma, 0xc7 + i as u64);
        out.push(Scene::scan_variant(
            &format!("CT head (reduced by 2) + noise {sigma}"),
            &format!("noise-ct-{i}"),
            Group::Noise,
            ct.clone(),
            noisy,
            ct_tf.clone(),
            scenes::scan_camera(true),
            views,
            reference,
        ));
    }
    Ok(out)
}

/// Measures the analytic scenes (the fit's) with `options.analytic`.
fn measure_analytic(
    scenes: Vec<Scene>,
    options: &Options,
    own_normals: bool,
    bar: &ProgressBar,
) -> Result<Vec<SceneResult>, Error> {
    scenes
        .into_iter()
        .map(|scene| measure_scene(scene, &options.analytic, options.frames, options.grid_step, own_normals, bar, None))
        .collect()
}

/// The model [`fit::fit`] makes of measured analytic scenes.
fn fit_of(analytic: &[SceneResult]) -> Model {
    let fit_set: Vec<(&SceneResult, SceneFeatures)> = analytic.iter().map(|s| (s, s.features)).collect();
    fit::fit(&fit_set)
}

/// `accuracy --refit`: measures the analytic scenes as [`run`] does (without the normal errors,
/// which the fit does not read) and fits the model to them, every term rounded as it is shipped.
/// The caller writes it ([`shipped::FitRecord::write`]) and runs the study again, which scores
/// the model the core then compiles.
///
/// # Errors
/// If the core rejects a configuration.
pub fn refit(options: &Options) -> Result<shipped::FitRecord, Error> {
    let analytic = Scene::analytic_all();
    let jobs = analytic.len() * (1 + Method::all().len() * options.analytic.steps.len());
    let bar = progress(options.progress, jobs as u64);
    let results = measure_analytic(analytic, options, false, &bar)?;
    bar.finish_and_clear();
    let a = &options.analytic;
    let provenance = shipped::Provenance {
        commit: report::commit(),
        machine: report::machine(),
        load_average: report::load(),
        scenes: results.iter().map(|s| s.scene.slug.clone()).collect(),
        width: a.width,
        height: a.height,
        steps: a.steps.clone(),
        reference_step: a.reference_step,
        frames: options.frames,
        clock: if measure::HAS_THREAD_CPU_CLOCK {
            "the rendering thread's CPU time".into()
        } else {
            "the wall clock".into()
        },
    };
    Ok(shipped::FitRecord::rounded(&fit_of(&results), provenance))
}

/// Runs the study and writes the report, charts and pictures under `options.out`.
///
/// # Errors
/// If the core rejects a configuration or a file cannot be written.
pub fn run(options: &Options) -> Result<Report, Error> {
    let start = std::time::Instant::now();
    let methods = Method::all().len();
    let analytic = Scene::analytic_all();
    let sweeps = Scene::sweeps(options.sweeps.views);
    let n_scans = if options.data.is_some() { 5 } else { 0 };
    let jobs = analytic.len() * (1 + methods * options.analytic.steps.len())
        + sweeps.len() * (1 + methods * options.sweeps.steps.len())
        + n_scans * (1 + methods * options.scans.steps.len());
    let bar = progress(options.progress, jobs as u64);
    let mut results = measure_analytic(analytic, options, true, &bar)?;
    let fitted = fit_of(&results);
    let scan_reference = most_accurate(&results);
    for scene in sweeps {
        results.push(measure_scene(scene, &options.sweeps, options.frames, options.grid_step, false, &bar, None)?);
    }
    let scans_skipped = match scan_scenes(options, scan_reference) {
        Ok(scans) => {
            // Scenes of the same truth and views (the CT head and its noisy variants) share the
            // reference renders.
            let mut known: Vec<(String, (Vec<Picture>, Picture))> = Vec::new();
            for scene in scans {
                let key = match &scene.truth {
                    scenes::Truth::Scan { name, .. } => format!("{name} {:?}", scene.views),
                    scenes::Truth::Analytic(a) => format!("{a:?}"),
                };
                let cached = known.iter().find(|(k, _)| *k == key).map(|(_, r)| r.clone());
                let r = measure_scene(scene, &options.scans, options.frames, options.grid_step, false, &bar, cached)?;
                if !known.iter().any(|(k, _)| *k == key) {
                    known.push((key, (r.references.clone(), r.coarse.clone())));
                }
                results.push(r);
            }
            None
        }
        Err(why) => {
            eprintln!("accuracy: SKIPPED the real scans: {why}");
            Some(why)
        }
    };
    bar.set_message("quality = auto");
    for s in &mut results {
        s.auto = auto::evaluate(&MODEL, s, options.frames)?;
    }
    bar.set_message("jitter and eq. 1");
    let sphere = results.iter().find(|s| s.scene.slug == "sphere48").expect("the sphere scene");
    let size = (options.analytic.width, options.analytic.height, options.frames);
    let jitter = variants::jitter(sphere, size)?;
    let eq1 = variants::eq1(Scene::marschner_lobb(41), options.grid_step, options.analytic.reference_step, size)?;
    bar.set_message("refinement passes");
    let repeats = options.frames.min(3);
    let mut passes_tables = Vec::new();
    let (w, h) = (options.analytic.width, options.analytic.height);
    passes_tables.push(passes::Table {
        title: format!("{} ({w}x{h}, the scene's reference)", sphere.scene.title),
        rows: passes::measure(&sphere.scene, &sphere.references[0], false, (w, h), repeats)?,
    });
    if let Some(ct) = results.iter().find(|s| s.scene.slug == "scan-ct") {
        let (w, h) = (options.scans.width, options.scans.height);
        passes_tables.push(passes::Table {
            title: format!(
                "{} ({w}x{h}, reference: the full-resolution scan, `{}`)",
                ct.scene.title,
                scan_reference.name()
            ),
            rows: passes::measure(&ct.scene, &ct.references[0], true, (w, h), repeats)?,
        });
    }
    bar.finish_and_clear();
    let conclusions = report::conclusions(&results[0]);
    let mut report = Report {
        options: options.clone(),
        scenes: results,
        conclusions,
        fitted,
        scan_reference,
        scans_skipped,
        jitter,
        eq1,
        passes: passes_tables,
        elapsed_seconds: start.elapsed().as_secs_f64(),
        files: Vec::new(),
    };
    report.files = report::write(&report)?;
    Ok(report)
}

/// The real-scan study of one file: the methods' Pareto front on the file reduced by 2 against
/// its full resolution, and auto's pick at each budget.
#[derive(Debug)]
pub struct VolumeReport {
    pub result: SceneResult,
    /// The committed model's picks.
    pub text: String,
}

/// Runs the real-scan study on `path` under `transfer` and writes `accuracy-volume.md` and its
/// chart under `out`. The reference is the full resolution reconstructed with the method the
/// committed model predicts most accurate on it.
///
/// # Errors
/// If the file cannot be read or the core rejects a configuration.
pub fn run_volume(
    path: &Path,
    transfer: TransferFunction,
    camera: voxcast_core::OrbitCamera,
    sweep: &Sweep,
    frames: usize,
    out: &Path,
) -> Result<VolumeReport, Error> {
    transfer.validate().map_err(|e| Error::Input(format!("transfer function: {e}")))?;
    let full = Arc::new(load_volume(path)?);
    if full.dims().iter().filter(|&&n| n >= 4).count() < 3 {
        return Err(Error::Input(format!(
            "{}: {:?} voxels is too small to reduce by 2 and still render (at least 4 per axis)",
            path.display(),
            full.dims()
        )));
    }
    let features_full = SceneFeatures::measure(&full, &transfer);
    let model = voxcast_core::quality::MODEL;
    let reference = model
        .methods
        .iter()
        .min_by(|a, b| model.floor(a, &features_full).total_cmp(&model.floor(b, &features_full)))
        .map_or(Reconstruction::CatmullRom, |m| m.reconstruction);
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("volume").to_owned();
    let scene = Scene::scan(&name, "volume", full, transfer, camera, sweep.views, reference);
    let bar = progress(false, 0);
    let mut result = measure_scene(scene, sweep, frames, sweep.steps[sweep.steps.len() / 2], false, &bar, None)?;
    result.auto = auto::evaluate(&model, &result, frames)?;
    std::fs::create_dir_all(out)?;
    let text = report::volume_markdown(&result, path, reference);
    std::fs::write(out.join("accuracy-volume.md"), &text)?;
    let chart_path = out.join("accuracy-volume-psnr.svg");
    chart::error_vs_time(&chart_path, &format!("{name}: image error against time"), &result.rows, chart::PSNR, &[])
        .map_err(Error::Chart)?;
    Ok(VolumeReport { result, text })
}
