//! `accuracy --oracle FILE`: `quality = auto` against a brute-force oracle on one volume.
//!
//! **The budget** (as `docs/api.md` defines it): the PSNR over 8-bit R, G and B of the whole
//! frame, background pixels included, against the *converged render* of the same volume, transfer
//! function, view and settings, pooled over the views (the mean squared error of all their
//! pixels). The converged render is the fused pipeline's prefiltered cubic B-spline
//! (`bspline-prefiltered`) at the first step, halving from [`REFERENCE_START`], at which halving it
//! once more changes the PSNR of every frame that can decide a budget (every frame scored here
//! whose PSNR is at most the highest budget plus [`DECIDING_DB`]) by less than [`CONVERGED_DB`].
//! Halving stops at [`REFERENCE_FLOOR`]: its half is below the core's smallest step, so a
//! reference there cannot be checked and is reported as not converged.
//!
//! [`run`] renders every fused reconstruction at every step of [`STEPS`] in every view, each frame
//! on one thread (`parallel: false`), several times, timed by the thread's CPU clock (the
//! configurations run side by side, one per core of rayon's pool); a configuration's time is the
//! mean over the views of each view's median. Per budget the oracle is the fastest configuration
//! of that grid whose PSNR meets the budget, and auto is `quality::choose_with` on the volume's
//! features (`SceneFeatures::measure`, as the service measures them) with the shipped `MODEL`,
//! rendered and measured the same way.

use crate::measure::{self, Picture};
use crate::{Error, report};
use rayon::prelude::*;
use std::fmt::Write as _;
use voxcast_core::quality::{self, AutoChoice, SceneFeatures};
use voxcast_core::quality_probe::{self, ProbeConfig, Probed};
use voxcast_core::{OrbitCamera, Pipeline, Reconstruction, RenderSettings, STEP_RANGE, TransferFunction, Volume};

/// The steps of the grid, voxels.
pub const STEPS: [f32; 5] = [2.0, 1.0, 0.5, 0.25, 0.125];
/// The first step tried for the converged render.
pub const REFERENCE_START: f32 = 0.25;
/// The smallest halving of [`REFERENCE_START`] in the core's step range whose half is outside it.
pub const REFERENCE_FLOOR: f32 = 0.0625;
/// Largest change of a deciding frame's PSNR (dB) when the reference's step is halved, for the
/// reference to count as converged.
pub const CONVERGED_DB: f64 = 0.1;
/// Frames whose PSNR is more than this above the highest budget do not decide one (dB).
pub const DECIDING_DB: f64 = 10.0;
/// How far below the budget a measured PSNR may fall and still count as meeting it (dB).
pub const SLACK_DB: f64 = 0.5;
/// The reconstruction of the converged render.
pub const REFERENCE: Reconstruction = Reconstruction::CubicBSplinePrefiltered;
/// The time targets for auto over the oracle, its probes included: median and worst.
pub const TARGET_MEDIAN: f64 = 1.3;
/// See [`TARGET_MEDIAN`].
pub const TARGET_WORST: f64 = 2.0;
/// The most frames of a view bucket [`summary`] tries when it looks for the number of frames
/// that share a bucket's probes for the targets to hold.
pub const MOST_FRAMES: u32 = 64;

/// What to run.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    /// Image side, pixels (square frames).
    pub size: u32,
    /// The views ([`views`] of the base camera).
    pub views: usize,
    /// Budgets, dB (in `quality::BUDGET_RANGE_DB`).
    pub budgets: Vec<f32>,
    /// Frames timed per configuration and view (the median is kept).
    pub frames: usize,
    /// The grid's steps.
    pub steps: Vec<f32>,
    /// The orbit's up axis and base azimuth and elevation (zoom is the viewer's default for it).
    pub camera: OrbitCamera,
    /// The ways of probing compared (the shipped one first by default).
    pub probes: Vec<ProbeConfig>,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            size: 256,
            views: 3,
            budgets: vec![25.0, 30.0, 35.0],
            frames: 3,
            steps: STEPS.to_vec(),
            camera: OrbitCamera::default(),
            probes: vec![ProbeConfig::SHIPPED],
        }
    }
}

/// `n` views around `base`: azimuths `360 i / n` degrees apart from the base's, elevations
/// alternately the base's and its opposite, every one at the viewer's default zoom for `volume`
/// (the box fills 85 % of the frame).
#[must_use]
pub fn views(volume: &Volume, base: OrbitCamera, n: usize) -> Vec<OrbitCamera> {
    (0..n.max(1))
        .map(|i| {
            let cam = OrbitCamera {
                azimuth_deg: base.azimuth_deg + 360.0 * i as f32 / n.max(1) as f32,
                elevation_deg: if i % 2 == 0 { base.elevation_deg } else { -base.elevation_deg },
                ..base
            };
            OrbitCamera { zoom: voxcast_core::defaults::default_zoom(volume, &cam), ..cam }
        })
        .collect()
}

/// One configuration rendered in every view and measured against the converged render.
#[derive(Clone, Debug, PartialEq)]
pub struct Measured {
    pub reconstruction: Reconstruction,
    pub step: f32,
    /// Whole-frame PSNR over the views (dB).
    pub psnr: f64,
    /// Mean over the views of the median frame time (seconds, one thread).
    pub seconds: f64,
}

/// One halving of the reference's step.
#[derive(Clone, Debug, PartialEq)]
pub struct Halving {
    pub step: f32,
    pub half: f32,
    /// PSNR of the render at `step` against the render at `half` (dB, over the views).
    pub psnr_between: f64,
    /// Largest change of a deciding frame's PSNR (dB), and that frame (`reconstruction at step`).
    pub max_change_db: f64,
    pub worst: String,
    pub converged: bool,
}

/// The converged render found.
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceInfo {
    pub step: f32,
    /// Whether its halving check passed (false at the floor).
    pub converged: bool,
    pub halvings: Vec<Halving>,
}

/// One budget: the oracle's pick and auto's.
#[derive(Clone, Debug, PartialEq)]
pub struct BudgetRow {
    pub budget_db: f32,
    /// The fastest grid configuration meeting the budget, if any does.
    pub oracle: Option<Measured>,
    pub choice: AutoChoice,
    pub auto: Measured,
}

impl BudgetRow {
    /// Whether auto's measured PSNR meets the budget.
    #[must_use]
    pub fn met(&self) -> bool {
        self.auto.psnr >= f64::from(self.budget_db)
    }

    /// Auto's time over the oracle's.
    #[must_use]
    pub fn ratio(&self) -> Option<f64> {
        self.oracle.as_ref().map(|o| self.auto.seconds / o.seconds)
    }
}

/// One view and budget: the oracle of that view, auto by probing (`quality_probe`) and auto by
/// the model alone (`quality::choose_with`), each measured in that view against the converged
/// render.
#[derive(Clone, Debug, PartialEq)]
pub struct Case {
    /// How it probed.
    pub probe: ProbeConfig,
    pub view: usize,
    pub budget_db: f32,
    /// The fastest grid configuration meeting the budget in this view, if any does.
    pub oracle: Option<Measured>,
    pub probed: Probed,
    /// The probed choice's frame in this view.
    pub probe_auto: Measured,
    /// The probes' own time (one thread, thread CPU time).
    pub probe_seconds: f64,
    pub model: AutoChoice,
    pub model_auto: Measured,
    /// The API's default frame (`RenderSettings::default()`'s reconstruction and step).
    pub default: Measured,
}

impl Case {
    /// Whether `m` meets the budget within the stated slack (dB).
    #[must_use]
    pub fn met(&self, m: &Measured, slack_db: f64) -> bool {
        m.psnr >= f64::from(self.budget_db) - slack_db
    }

    /// Probed auto's time, its probes included once, over the oracle's.
    #[must_use]
    pub fn probe_ratio(&self) -> Option<f64> {
        self.probes_over(1)
    }

    /// Probed auto's time per frame when `frames` frames of the view bucket share its probes,
    /// over the oracle's.
    #[must_use]
    pub fn probes_over(&self, frames: u32) -> Option<f64> {
        let per_frame = self.probe_auto.seconds + self.probe_seconds / f64::from(frames.max(1));
        self.oracle.as_ref().map(|o| per_frame / o.seconds)
    }

    /// Probed auto's frame alone over the oracle's (the probes amortised over many frames).
    #[must_use]
    pub fn frame_ratio(&self) -> Option<f64> {
        self.oracle.as_ref().map(|o| self.probe_auto.seconds / o.seconds)
    }

    /// The model's choice's time over the oracle's.
    #[must_use]
    pub fn model_ratio(&self) -> Option<f64> {
        self.oracle.as_ref().map(|o| self.model_auto.seconds / o.seconds)
    }
}

/// Everything [`run`] measured.
#[derive(Clone, Debug)]
pub struct Oracle {
    /// What was loaded (a name for the report) and how the transfer function was given.
    pub name: String,
    pub transfer: String,
    pub dims: [usize; 3],
    pub config: Config,
    pub views: Vec<OrbitCamera>,
    pub features: SceneFeatures,
    /// What is paid once per volume and transfer function, and kept by the service and the
    /// viewer (thread CPU seconds): measuring the features, and the prefiltered B-spline's
    /// coefficients (once per volume; probes and cubic frames use them).
    pub features_seconds: f64,
    pub prefilter_seconds: f64,
    pub reference: ReferenceInfo,
    /// The grid, in the order of `Reconstruction::ALL` then the steps.
    pub rows: Vec<Measured>,
    pub budgets: Vec<BudgetRow>,
    /// Every view and budget ([`Case`]).
    pub cases: Vec<Case>,
    /// Threads in rayon's pool (configurations timed side by side).
    pub pool: usize,
    pub machine: String,
    pub load_average: String,
    pub commit: String,
}

/// Settings of a frame: the API's defaults, the fused pipeline, one thread.
fn settings(size: u32, reconstruction: Reconstruction, step: f32, parallel: bool) -> RenderSettings {
    RenderSettings {
        width: size,
        height: size,
        pipeline: Pipeline::Fused,
        reconstruction,
        step,
        parallel,
        ..RenderSettings::default()
    }
}

/// A configuration's frames, one per view, and its time.
struct Rendered {
    reconstruction: Reconstruction,
    step: f32,
    pictures: Vec<Picture>,
    seconds: f64,
    /// Per view, the median frame time.
    view_seconds: Vec<f64>,
}

/// PSNR of `pictures` against `reference`, pooled over the views.
fn psnr_over(pictures: &[Picture], reference: &[Picture]) -> f64 {
    let mse = pictures.iter().zip(reference).map(|(p, r)| p.error(r).mse).sum::<f64>() / pictures.len() as f64;
    measure::psnr(mse.sqrt())
}

/// Runs the oracle on `volume` under `transfer` (`name` and `transfer_name` label the report).
///
/// # Errors
/// If the configuration is out of range or the core rejects a render.
pub fn run(
    volume: &Volume,
    transfer: &TransferFunction,
    name: &str,
    transfer_name: &str,
    config: &Config,
) -> Result<Oracle, Error> {
    transfer.validate().map_err(|e| Error::Input(format!("transfer function: {e}")))?;
    if config.budgets.is_empty() || config.steps.is_empty() || config.frames == 0 || config.views == 0 {
        return Err(Error::Input("the oracle needs budgets, steps, frames and views".into()));
    }
    let views = views(volume, config.camera, config.views);
    let t0 = measure::thread_cpu_seconds();
    let features = SceneFeatures::measure(volume, transfer);
    let features_seconds = measure::thread_cpu_seconds() - t0;
    // Built once per volume and kept with it: timed here, so that no probe is charged for it.
    let t0 = measure::thread_cpu_seconds();
    let _built = volume.bspline();
    let prefilter_seconds = measure::thread_cpu_seconds() - t0;
    let choices = config
        .budgets
        .iter()
        .map(|&b| quality::choose_with(&features, b).map_err(|e| Error::Input(format!("budget {b}: {e}"))))
        .collect::<Result<Vec<AutoChoice>, Error>>()?;
    // The grid, then auto's picks that are not on it.
    let mut jobs: Vec<(Reconstruction, f32)> =
        Reconstruction::ALL.into_iter().flat_map(|r| config.steps.iter().map(move |&s| (r, s))).collect();
    let grid = jobs.len();
    let default = RenderSettings::default();
    let default_job = (default.reconstruction, default.step);
    for c in choices.iter().map(|c| (c.reconstruction, c.step)).chain([default_job]) {
        if !jobs.contains(&c) {
            jobs.push(c);
        }
    }
    // Probed auto, per view and budget (each on one thread, timed by its CPU clock: the median
    // of as many runs as frames are timed).
    let probe_jobs: Vec<(ProbeConfig, usize, f32)> = config
        .probes
        .iter()
        .flat_map(|&p| (0..views.len()).flat_map(move |v| config.budgets.iter().map(move |&b| (p, v, b))))
        .collect();
    let probes = probe_jobs
        .par_iter()
        .map(|&(probe, v, b)| {
            let s = settings(config.size, Reconstruction::default(), 1.0, false);
            let mut seconds = Vec::with_capacity(config.frames);
            let mut probed = None;
            for _ in 0..config.frames {
                let t0 = measure::thread_cpu_seconds();
                probed =
                    Some(quality_probe::choose_by_probe_with(&probe, volume, transfer, &views[v], &s, &features, b)?);
                seconds.push(measure::thread_cpu_seconds() - t0);
            }
            let (median, _) = median_max(seconds).expect("frames > 0");
            Ok((probed.expect("frames > 0"), median))
        })
        .collect::<Result<Vec<(Probed, f64)>, Error>>()?;
    for c in probes.iter().map(|(p, _)| (p.choice.reconstruction, p.choice.step)) {
        if !jobs.contains(&c) {
            jobs.push(c);
        }
    }
    let rendered = jobs
        .par_iter()
        .map(|&(reconstruction, step)| {
            let s = settings(config.size, reconstruction, step, false);
            let mut pictures = Vec::new();
            let (mut seconds, mut view_seconds) = (0.0, Vec::new());
            for camera in &views {
                let t = measure::time_render(volume, transfer, camera, &s, config.frames)?;
                seconds += t.frame_seconds / views.len() as f64;
                view_seconds.push(t.frame_seconds);
                pictures.push(Picture::from_image(&t.image));
            }
            Ok(Rendered { reconstruction, step, pictures, seconds, view_seconds })
        })
        .collect::<Result<Vec<Rendered>, Error>>()?;
    // References: taken from the grid where it has them (the core is deterministic whatever the
    // thread count), else rendered on the whole pool.
    let mut references: Vec<(f32, Vec<Picture>)> = Vec::new();
    let mut reference_at = |step: f32| -> Result<Vec<Picture>, Error> {
        if let Some((_, p)) = references.iter().find(|(s, _)| *s == step) {
            return Ok(p.clone());
        }
        let pictures = match rendered.iter().find(|r| r.reconstruction == REFERENCE && r.step == step) {
            Some(r) => r.pictures.clone(),
            None => views
                .iter()
                .map(|camera| {
                    let s = settings(config.size, REFERENCE, step, true);
                    voxcast_core::render(volume, transfer, camera, &s).map(|f| Picture::from_image(&f.image))
                })
                .collect::<Result<Vec<_>, _>>()?,
        };
        references.push((step, pictures.clone()));
        Ok(pictures)
    };
    let highest = config.budgets.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let mut halvings = Vec::new();
    let mut step = REFERENCE_START;
    let converged = loop {
        if step <= REFERENCE_FLOOR || step / 2.0 < STEP_RANGE.0 {
            break false;
        }
        let (coarse, fine) = (reference_at(step)?, reference_at(step / 2.0)?);
        let (mut max_change, mut worst) = (0.0f64, String::from("none"));
        for r in &rendered {
            let against_fine = psnr_over(&r.pictures, &fine);
            if against_fine > f64::from(highest) + DECIDING_DB {
                continue;
            }
            let change = (psnr_over(&r.pictures, &coarse) - against_fine).abs();
            if change > max_change {
                max_change = change;
                worst = format!("{} at {}", r.reconstruction.name(), r.step);
            }
        }
        let ok = max_change < CONVERGED_DB;
        halvings.push(Halving {
            step,
            half: step / 2.0,
            psnr_between: psnr_over(&coarse, &fine),
            max_change_db: max_change,
            worst,
            converged: ok,
        });
        if ok {
            break true;
        }
        step /= 2.0;
    };
    let reference = reference_at(step)?;
    let measured: Vec<Measured> = rendered
        .iter()
        .map(|r| Measured {
            reconstruction: r.reconstruction,
            step: r.step,
            psnr: psnr_over(&r.pictures, &reference),
            seconds: r.seconds,
        })
        .collect();
    let rows = measured[..grid].to_vec();
    // Per view: every configuration against that view's converged frame.
    let in_view = |r: &Rendered, v: usize| Measured {
        reconstruction: r.reconstruction,
        step: r.step,
        psnr: measure::psnr(r.pictures[v].error(&reference[v]).mse.sqrt()),
        seconds: r.view_seconds[v],
    };
    let find = |reconstruction: Reconstruction, step: f32| {
        rendered.iter().find(|r| r.reconstruction == reconstruction && r.step == step).expect("every pick was rendered")
    };
    let cases = probe_jobs
        .iter()
        .zip(&probes)
        .map(|(&(probe, v, budget_db), &(probed, probe_seconds))| {
            let oracle = rendered[..grid]
                .iter()
                .map(|r| in_view(r, v))
                .filter(|m| m.psnr >= f64::from(budget_db))
                .min_by(|a, b| a.seconds.total_cmp(&b.seconds));
            let model = choices[config.budgets.iter().position(|&b| b == budget_db).expect("a budget")];
            Case {
                probe,
                view: v,
                budget_db,
                oracle,
                probed,
                probe_auto: in_view(find(probed.choice.reconstruction, probed.choice.step), v),
                probe_seconds,
                model,
                model_auto: in_view(find(model.reconstruction, model.step), v),
                default: in_view(find(default_job.0, default_job.1), v),
            }
        })
        .collect();
    let budgets = config
        .budgets
        .iter()
        .zip(&choices)
        .map(|(&budget_db, choice)| {
            let oracle = rows
                .iter()
                .filter(|r| r.psnr >= f64::from(budget_db))
                .min_by(|a, b| a.seconds.total_cmp(&b.seconds))
                .cloned();
            let auto = measured
                .iter()
                .find(|m| m.reconstruction == choice.reconstruction && m.step == choice.step)
                .cloned()
                .expect("every pick was rendered");
            BudgetRow { budget_db, oracle, choice: *choice, auto }
        })
        .collect();
    Ok(Oracle {
        name: name.to_owned(),
        transfer: transfer_name.to_owned(),
        dims: volume.dims(),
        config: config.clone(),
        views,
        features,
        features_seconds,
        prefilter_seconds,
        reference: ReferenceInfo { step, converged, halvings },
        rows,
        budgets,
        cases,
        pool: rayon::current_num_threads(),
        machine: report::machine(),
        load_average: report::load(),
        commit: report::commit(),
    })
}

/// An f32 as JSON prints it (`1.6`, not the widened `1.600000023841858`).
fn j(x: f32) -> f64 {
    x.to_string().parse().expect("a printed f32 parses")
}

fn probe_name(p: &ProbeConfig) -> String {
    format!("{}, {}, {}, {}, {}", p.pixels, p.reference_step, p.margin_db, p.steps_per_octave, p.confidence_z)
}

fn at(r: Reconstruction, step: f32) -> String {
    format!("{} at {step}", r.name())
}

impl Oracle {
    /// The report as markdown tables.
    #[must_use]
    pub fn markdown(&self) -> String {
        let c = &self.config;
        let mut m = String::new();
        let _ = writeln!(m, "# `quality = auto` against the oracle: {}\n", self.name);
        let views: Vec<String> = self
            .views
            .iter()
            .map(|v| format!("azimuth {}°, elevation {}°, zoom {:.2}", v.azimuth_deg, v.elevation_deg, v.zoom))
            .collect();
        let f = &self.features;
        let _ = writeln!(
            m,
            "- **Volume** {:?} voxels; **transfer function** {}; {}x{} pixels; {} view(s): {}.\n\
             - **PSNR**: 8-bit R, G, B of the whole frame, background pixels included, pooled over the views, against \
             the converged render (`{}`, below).\n\
             - **Time**: per view the median of {} frames on one thread (thread CPU time), then the mean over the \
             views; configurations timed side by side, {} at a time. {}; load average {} at the end; commit `{}`.\n\
             - **Features** (`SceneFeatures::measure`): slope {:.4}, curvature {:.5}, roughness {:.3}, turning \
             {:.4}, occupied {:.2}, {} visible voxels.\n             - **Once per volume and transfer function** (thread CPU time, kept by the service and the viewer, in              no ratio below): the features {:.1} ms, the prefiltered B-spline's coefficients {:.1} ms.\n",
            self.dims,
            self.transfer,
            c.size,
            c.size,
            self.views.len(),
            views.join("; "),
            REFERENCE.name(),
            c.frames,
            self.pool,
            self.machine,
            self.load_average,
            self.commit,
            f.slope,
            f.curvature,
            f.roughness,
            f.turning,
            f.occupied,
            f.visible,
            self.features_seconds * 1e3,
            self.prefilter_seconds * 1e3,
        );
        let r = &self.reference;
        let _ = writeln!(
            m,
            "## Converged reference\n\n`{}` at step **{}**: {}.\n",
            REFERENCE.name(),
            r.step,
            if r.converged {
                format!(
                    "halving it changes no deciding frame's PSNR (at most {} dB above the highest budget) by {} dB or \
                     more",
                    DECIDING_DB, CONVERGED_DB
                )
            } else {
                format!(
                    "**not converged**: the floor ({REFERENCE_FLOOR}; its half is below the core's smallest step, {})",
                    STEP_RANGE.0
                )
            }
        );
        let _ = writeln!(
            m,
            "| step | half | PSNR of one against the other (dB) | largest change of a deciding frame's PSNR (dB) | that frame | under {CONVERGED_DB} dB |\n|--:|--:|--:|--:|---|:-:|"
        );
        for h in &r.halvings {
            let _ = writeln!(
                m,
                "| {} | {} | {:.2} | {:.3} | {} | {} |",
                h.step,
                h.half,
                h.psnr_between,
                h.max_change_db,
                h.worst,
                if h.converged { "yes" } else { "no" }
            );
        }
        let _ = writeln!(
            m,
            "\n## Every fused reconstruction and step\n\n| reconstruction | step | PSNR (dB) | ms / frame |\n|---|--:|--:|--:|"
        );
        for row in &self.rows {
            let _ = writeln!(
                m,
                "| {} | {} | {:.2} | {:.1} |",
                row.reconstruction.name(),
                row.step,
                row.psnr,
                row.seconds * 1e3
            );
        }
        let _ = writeln!(
            m,
            "\n## Per budget\n\n| budget (dB) | oracle | its PSNR | its ms | auto | predicted | measured PSNR | met | its ms | auto / oracle |\n|--:|---|--:|--:|---|--:|--:|:-:|--:|--:|"
        );
        for b in &self.budgets {
            let (o, o_psnr, o_ms) = match &b.oracle {
                Some(o) => (at(o.reconstruction, o.step), format!("{:.2}", o.psnr), format!("{:.1}", o.seconds * 1e3)),
                None => ("none in the grid".into(), "–".into(), "–".into()),
            };
            let _ = writeln!(
                m,
                "| {} | {o} | {o_psnr} | {o_ms} | {}{} | {:.2} | {:.2} | {} | {:.1} | {} |",
                b.budget_db,
                at(b.choice.reconstruction, b.choice.step),
                if b.choice.meets_budget { "" } else { " (knee)" },
                b.choice.predicted_psnr,
                b.auto.psnr,
                if b.met() { "yes" } else { "**no**" },
                b.auto.seconds * 1e3,
                b.ratio().map_or("–".into(), |x| format!("{x:.2}")),
            );
        }
        let _ = writeln!(
            m,
            "\n## Per view and budget: auto by probing, and by the model alone\n\n\
             Probed auto's time is its frame plus its probes (the median of as many runs as frames; counted once \
             here; `frame only` is the frame alone, the probes amortised over the frames that reuse them).\n\n\
             | probe (px, reference step, margin dB, steps an octave, z) | view | budget (dB) | oracle | its ms | probed | probe PSNR | measured PSNR | met | ms + probes | probed / oracle | frame only | model | measured PSNR | met | model / oracle | default PSNR | default ms |\n\
             |---|--:|--:|---|--:|---|--:|--:|:-:|--:|--:|--:|---|--:|:-:|--:|--:|--:|"
        );
        let ratio = |x: Option<f64>| x.map_or("–".into(), |x| format!("{x:.2}"));
        let yes = |b: bool| if b { "yes" } else { "**no**" };
        for c in &self.cases {
            let (o, o_ms) = match &c.oracle {
                Some(o) => (at(o.reconstruction, o.step), format!("{:.1}", o.seconds * 1e3)),
                None => ("none in the grid".into(), "–".into()),
            };
            let _ = writeln!(
                m,
                "| {} | {} | {} | {o} | {o_ms} | {}{} | {:.2} | {:.2} | {} | {:.1} | {} | {} | {}{} | {:.2} | {} | {} | {:.2} | {:.1} |",
                probe_name(&c.probe),
                c.view,
                c.budget_db,
                at(c.probed.choice.reconstruction, c.probed.choice.step),
                if c.probed.choice.meets_budget { "" } else { " (knee)" },
                c.probed.choice.predicted_psnr,
                c.probe_auto.psnr,
                yes(c.met(&c.probe_auto, SLACK_DB)),
                (c.probe_auto.seconds + c.probe_seconds) * 1e3,
                ratio(c.probe_ratio()),
                ratio(c.frame_ratio()),
                at(c.model.reconstruction, c.model.step),
                if c.model.meets_budget { "" } else { " (knee)" },
                c.model_auto.psnr,
                yes(c.met(&c.model_auto, SLACK_DB)),
                ratio(c.model_ratio()),
                c.default.psnr,
                c.default.seconds * 1e3,
            );
        }
        m
    }

    /// The report as JSON.
    #[must_use]
    pub fn json(&self) -> serde_json::Value {
        let measured = |r: &Measured| {
            serde_json::json!({
                "reconstruction": r.reconstruction.name(),
                "step": j(r.step),
                "psnr_db": r.psnr,
                "seconds": r.seconds,
            })
        };
        let f = &self.features;
        let c = &self.config;
        serde_json::json!({
            "volume": self.name,
            "dims": self.dims,
            "transfer_function": self.transfer,
            "size": [c.size, c.size],
            "frames": c.frames,
            "timing": format!("median of the frames of each view on one thread (thread CPU time), mean over the views; {} configurations at a time", self.pool),
            "psnr": "8-bit RGB, whole frame including the background, pooled over the views",
            "views": self.views.iter().map(|v| serde_json::json!({
                "azimuth_deg": j(v.azimuth_deg), "elevation_deg": j(v.elevation_deg), "zoom": j(v.zoom),
            })).collect::<Vec<_>>(),
            "features_seconds": self.features_seconds,
            "prefilter_seconds": self.prefilter_seconds,
            "features": {
                "slope": j(f.slope), "curvature": j(f.curvature), "roughness": j(f.roughness),
                "turning": j(f.turning), "occupied": j(f.occupied), "visible": f.visible,
            },
            "reference": {
                "reconstruction": REFERENCE.name(),
                "step": j(self.reference.step),
                "converged": self.reference.converged,
                "halvings": self.reference.halvings.iter().map(|h| serde_json::json!({
                    "step": j(h.step), "half": j(h.half), "psnr_between_db": h.psnr_between,
                    "max_change_db": h.max_change_db, "worst": h.worst, "converged": h.converged,
                })).collect::<Vec<_>>(),
            },
            "rows": self.rows.iter().map(measured).collect::<Vec<_>>(),
            "budgets": self.budgets.iter().map(|b| serde_json::json!({
                "budget_db": j(b.budget_db),
                "oracle": b.oracle.as_ref().map(measured),
                "auto": {
                    "reconstruction": b.choice.reconstruction.name(),
                    "step": j(b.choice.step),
                    "predicted_psnr_db": b.choice.predicted_psnr,
                    "meets_budget_predicted": b.choice.meets_budget,
                    "psnr_db": b.auto.psnr,
                    "seconds": b.auto.seconds,
                    "met": b.met(),
                },
                "auto_over_oracle": b.ratio(),
            })).collect::<Vec<_>>(),
            "cases": self.cases.iter().map(|c| serde_json::json!({
                "probe": {"pixels": c.probe.pixels, "reference_step": j(c.probe.reference_step), "margin_db": c.probe.margin_db, "steps_per_octave": c.probe.steps_per_octave, "confidence_z": c.probe.confidence_z},
                "view": c.view,
                "budget_db": j(c.budget_db),
                "oracle": c.oracle.as_ref().map(measured),
                "probed": {
                    "reconstruction": c.probed.choice.reconstruction.name(),
                    "step": j(c.probed.choice.step),
                    "probe_psnr_db": c.probed.choice.predicted_psnr,
                    "meets_budget_probed": c.probed.choice.meets_budget,
                    "probe_frames": c.probed.frames,
                    "probe_cost_samples": c.probed.cost_samples,
                    "probe_seconds": c.probe_seconds,
                    "frame": measured(&c.probe_auto),
                    "met": c.met(&c.probe_auto, SLACK_DB),
                    "over_oracle": c.probe_ratio(),
                    "frame_over_oracle": c.frame_ratio(),
                },
                "model": {
                    "reconstruction": c.model.reconstruction.name(),
                    "step": j(c.model.step),
                    "predicted_psnr_db": c.model.predicted_psnr,
                    "frame": measured(&c.model_auto),
                    "met": c.met(&c.model_auto, SLACK_DB),
                    "over_oracle": c.model_ratio(),
                },
                "default": measured(&c.default),
            })).collect::<Vec<_>>(),
            "machine": self.machine,
            "load_average": self.load_average,
            "commit": self.commit,
        })
    }
}

/// The median and the largest of `xs` (`None` when empty).
fn median_max(mut xs: Vec<f64>) -> Option<(f64, f64)> {
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    (n > 0).then(|| (if n % 2 == 1 { xs[n / 2] } else { (xs[n / 2 - 1] + xs[n / 2]) / 2.0 }, xs[n - 1]))
}

/// The summary over several volumes' cases, per budget: how often each way of choosing met the
/// budget (within [`SLACK_DB`]) and its time over the oracle's and over the default frame's.
#[must_use]
pub fn summary(reports: &[Oracle]) -> String {
    let mut m = String::new();
    let cases: Vec<&Case> = reports.iter().flat_map(|r| &r.cases).collect();
    let mut budgets: Vec<f32> = cases.iter().map(|c| c.budget_db).collect();
    budgets.sort_by(f32::total_cmp);
    budgets.dedup();
    let mut configs: Vec<ProbeConfig> = Vec::new();
    for c in &cases {
        if !configs.contains(&c.probe) {
            configs.push(c.probe);
        }
    }
    let _ = writeln!(
        m,
        "# Summary over {} volumes, {} cases (view and budget)\n\n\
         Met: measured PSNR at least the budget less {SLACK_DB} dB. Ratios over the cases whose oracle exists \
         (median, worst). `probed` counts its probes once per case; `frame only` amortises them away. The \
         default frame is the API's default (central differences at step 0.5): auto's time over it, or over \
         the oracle's where the oracle needs more, is at most 3 in the target. `frames a bucket` is the fewest \
         frames of a view bucket sharing its probes (the service's and the viewer's caches keep them per \
         bucket) for auto's time per frame to be at most {TARGET_MEDIAN}x the oracle's at the median and \
         {TARGET_WORST}x at worst (`over {MOST_FRAMES}` when no number of frames is enough: the frame alone \
         misses).\n\n\
         {}\n\n\
         | probe (px, reference step, margin dB, steps an octave, z) | budget (dB) | cases | oracle exists | probed met | probed / oracle | frame only / oracle | probed / the default or the oracle, the slower (worst) | model met | model / oracle | default met | frames a bucket |\n\
         |---|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|",
        reports.len(),
        cases.len() / configs.len().max(1),
        once_per_volume(reports),
    );
    let frames_a_bucket = |here: &[&&Case]| -> String {
        if here.iter().all(|c| c.oracle.is_none()) {
            return "–".into();
        }
        let here: Vec<&Case> = here.iter().map(|c| **c).collect();
        frames_a_bucket(&here).map_or(format!("over {MOST_FRAMES}"), |k| k.to_string())
    };
    let mm = |xs: Vec<f64>| median_max(xs).map_or("–".into(), |(a, b)| format!("{a:.2}, {b:.2}"));
    for (p, b) in configs.iter().flat_map(|p| budgets.iter().map(move |b| (p, *b))) {
        let here: Vec<&&Case> = cases.iter().filter(|c| c.budget_db == b && c.probe == *p).collect();
        let n = here.len();
        let pct = |k: usize| format!("{k}/{n} ({:.0} %)", 100.0 * k as f64 / n.max(1) as f64);
        let _ = writeln!(
            m,
            "| {} | {b} | {n} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            probe_name(p),
            here.iter().filter(|c| c.oracle.is_some()).count(),
            pct(here.iter().filter(|c| c.met(&c.probe_auto, SLACK_DB)).count()),
            mm(here.iter().filter_map(|c| c.probe_ratio()).collect()),
            mm(here.iter().filter_map(|c| c.frame_ratio()).collect()),
            median_max(
                here.iter()
                    .map(|c| {
                        let needed = c.oracle.as_ref().map_or(c.default.seconds, |o| o.seconds.max(c.default.seconds));
                        (c.probe_auto.seconds + c.probe_seconds) / needed
                    })
                    .collect()
            )
            .map_or("–".into(), |(_, w)| format!("{w:.2}")),
            pct(here.iter().filter(|c| c.met(&c.model_auto, SLACK_DB)).count()),
            mm(here.iter().filter_map(|c| c.model_ratio()).collect()),
            pct(here.iter().filter(|c| c.met(&c.default, SLACK_DB)).count()),
            frames_a_bucket(&here),
        );
    }
    m.push_str(&held_apart(reports, &budgets));
    m
}

/// The fewest frames of a view bucket (at most [`MOST_FRAMES`]) that, sharing its probes, bring
/// auto's time per frame over the oracle's to at most [`TARGET_MEDIAN`] at the median and
/// [`TARGET_WORST`] at worst over those of `cases` whose oracle exists; `None` when no number of
/// frames is enough, or no case has an oracle.
#[must_use]
pub fn frames_a_bucket(cases: &[&Case]) -> Option<u32> {
    (1..=MOST_FRAMES).find(|&k| {
        median_max(cases.iter().filter_map(|c| c.probes_over(k)).collect())
            .is_some_and(|(median, worst)| median <= TARGET_MEDIAN && worst <= TARGET_WORST)
    })
}

/// The share of cases per budget that must meet it for a way of probing to be chosen.
pub const MET_SHARE: f64 = 0.9;

/// The way of probing the rule below picks from `cases` (of any volumes): among the ways that
/// meet every budget (within [`SLACK_DB`]) in at least [`MET_SHARE`] of their cases, the one that
/// meets the time targets with the fewest frames of a view bucket sharing its probes
/// ([`frames_a_bucket`], the most over the budgets; a way no number of frames brings there
/// comes last), then the higher share met at its worst budget, then the lowest worst time of
/// the frame alone over the oracle's (what
/// amortising the probes tends to), then the lowest median time over the oracle's, its probes
/// counted once; when
/// none meets the share, the one whose worst budget is met most often. The shipped way is this
/// rule on every volume; scored on a volume it was chosen without (leave one volume out), it is
/// out of sample.
#[must_use]
pub fn pick_probe(cases: &[&Case]) -> Option<ProbeConfig> {
    let mut configs: Vec<ProbeConfig> = Vec::new();
    for c in cases {
        if !configs.contains(&c.probe) {
            configs.push(c.probe);
        }
    }
    let of = |p: &ProbeConfig| cases.iter().filter(|c| c.probe == *p).copied().collect::<Vec<&Case>>();
    // A way's cases, budget by budget.
    let by_budget = |p: &ProbeConfig| -> Vec<Vec<&Case>> {
        let here = of(p);
        let mut budgets: Vec<f32> = here.iter().map(|c| c.budget_db).collect();
        budgets.sort_by(f32::total_cmp);
        budgets.dedup();
        budgets.iter().map(|&b| here.iter().copied().filter(|c| c.budget_db == b).collect()).collect()
    };
    let worst_share = |p: &ProbeConfig| {
        by_budget(p)
            .iter()
            .map(|at| at.iter().filter(|c| c.met(&c.probe_auto, SLACK_DB)).count() as f64 / at.len().max(1) as f64)
            .fold(1.0, f64::min)
    };
    let median = |p: &ProbeConfig| {
        median_max(of(p).iter().filter_map(|c| c.probe_ratio()).collect()).map_or(f64::INFINITY, |(m, _)| m)
    };
    // The most frames any budget needs; `MOST_FRAMES + 1` when some budget is never brought there
    // (a budget whose cases have no oracle asks for none).
    let frames =
        |p: &ProbeConfig| {
            by_budget(p)
                .iter()
                .map(|at| {
                    if at.iter().all(|c| c.oracle.is_none()) {
                        0
                    } else {
                        frames_a_bucket(at).unwrap_or(MOST_FRAMES + 1)
                    }
                })
                .max()
                .unwrap_or(0)
        };
    // The worst frame alone over the oracle's: what amortising the probes tends to.
    let frame_worst = |p: &ProbeConfig| of(p).iter().filter_map(|c| c.frame_ratio()).fold(0.0, f64::max);
    let eligible: Vec<&ProbeConfig> = configs.iter().filter(|p| worst_share(p) >= MET_SHARE).collect();
    if eligible.is_empty() {
        // The first of the most met (`min_by` keeps the first of equals).
        configs.iter().copied().min_by(|a, b| worst_share(b).total_cmp(&worst_share(a)))
    } else {
        eligible.into_iter().copied().min_by(|a, b| {
            frames(a)
                .cmp(&frames(b))
                .then_with(|| worst_share(b).total_cmp(&worst_share(a)))
                .then_with(|| frame_worst(a).total_cmp(&frame_worst(b)))
                .then_with(|| median(a).total_cmp(&median(b)))
        })
    }
}

/// Leave one volume out: each volume's cases scored with the way of probing [`pick_probe`]
/// chooses from the other volumes, beside the way it chooses from all of them (in sample).
fn held_apart(reports: &[Oracle], budgets: &[f32]) -> String {
    let all: Vec<&Case> = reports.iter().flat_map(|r| &r.cases).collect();
    let mut m = String::new();
    let Some(shipped) = pick_probe(&all) else { return m };
    let mut outside: Vec<&Case> = Vec::new();
    let mut chosen: Vec<String> = Vec::new();
    for (i, r) in reports.iter().enumerate() {
        let others: Vec<&Case> =
            reports.iter().enumerate().filter(|(j, _)| *j != i).flat_map(|(_, o)| &o.cases).collect();
        let Some(way) = pick_probe(&others) else { continue };
        chosen.push(format!("{}: {}", r.name, probe_name(&way)));
        outside.extend(r.cases.iter().filter(|c| c.probe == way));
    }
    let inside: Vec<&Case> = all.iter().copied().filter(|c| c.probe == shipped).collect();
    let _ = writeln!(
        m,
        "\n## Held apart: the way of probing chosen without the volume it is scored on\n\n\
         The rule (`oracle::pick_probe`): among the ways above that meet every budget in at least {:.0} % of \
         their cases, the one with the fewest `frames a bucket` (the most over the budgets), then the higher \
         share met at its worst budget, then the lowest worst `frame only / oracle`, then the lowest median `probed / oracle`. In sample, it chooses from every volume's cases \
         ({}) and is scored on them; out of sample, each volume is scored with the way the rule chooses from \
         the other volumes ({}).{}\n\n\
         | cases scored | budget (dB) | cases | met | probed / oracle | frame only / oracle | frames a bucket |\n\
         |---|--:|--:|--:|--:|--:|--:|",
        MET_SHARE * 100.0,
        probe_name(&shipped),
        chosen.join("; "),
        if shipped == ProbeConfig::SHIPPED {
            " It is the shipped way (`ProbeConfig::SHIPPED`).".to_owned()
        } else {
            format!(" **It is not the shipped way** (`ProbeConfig::SHIPPED`: {}).", probe_name(&ProbeConfig::SHIPPED))
        },
    );
    for (label, set) in [("in sample", &inside), ("out of sample", &outside)] {
        for &b in budgets {
            let here: Vec<&Case> = set.iter().copied().filter(|c| c.budget_db == b).collect();
            let n = here.len();
            let met = here.iter().filter(|c| c.met(&c.probe_auto, SLACK_DB)).count();
            let mm = |xs: Vec<f64>| median_max(xs).map_or("–".into(), |(a, w)| format!("{a:.2}, {w:.2}"));
            let _ = writeln!(
                m,
                "| {label} | {b} | {n} | {met}/{n} ({:.0} %) | {} | {} | {} |",
                100.0 * met as f64 / n.max(1) as f64,
                mm(here.iter().filter_map(|c| c.probe_ratio()).collect()),
                mm(here.iter().filter_map(|c| c.frame_ratio()).collect()),
                if here.iter().all(|c| c.oracle.is_none()) {
                    "–".into()
                } else {
                    frames_a_bucket(&here).map_or(format!("over {MOST_FRAMES}"), |k| k.to_string())
                },
            );
        }
    }
    m
}

/// What every volume paid once (features and the prefiltered coefficients), as a sentence.
fn once_per_volume(reports: &[Oracle]) -> String {
    let ms = |xs: Vec<f64>| {
        median_max(xs.iter().map(|x| x * 1e3).collect()).map_or("–".into(), |(median, worst)| {
            let least = xs.iter().copied().fold(f64::INFINITY, f64::min) * 1e3;
            format!("median {median:.1} ms ({least:.1} to {worst:.1})")
        })
    };
    format!(
        "Paid once per volume and transfer function and kept by the service and the viewer, so in no ratio \
         below (thread CPU time): the scene features {}, the prefiltered B-spline's coefficients {}.",
        ms(reports.iter().map(|r| r.features_seconds).collect()),
        ms(reports.iter().map(|r| r.prefilter_seconds).collect()),
    )
}
