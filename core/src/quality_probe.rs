//! `quality = auto` by measurement: a few small probe frames of the very view, volume, transfer
//! function and settings, rendered at candidate configurations and at the converged setting, and
//! the cheapest candidate whose measured PSNR meets the budget.
//!
//! A ray caster samples the image at points, so a probe frame of [`PROBE_PIXELS`] on its longer
//! side with the same camera and aspect samples the same continuous image as the full frame at
//! fewer points: the mean squared error over its pixels estimates the full frame's, background
//! included, without any model of the scene. The budget's reference, the converged render
//! (`docs/api.md`), is the prefiltered cubic B-spline at [`REFERENCE_STEP`].
//!
//! Candidates are every reconstruction of [`MODEL`] at the steps of [`ProbeConfig::steps`] (but the
//! reference's own configuration, which would measure as equal to itself), tried in the
//! order of the model's predicted cost (the scene features' occupancy, [`Model::cost`]); the
//! first that meets the budget plus [`MARGIN_DB`] is the choice, so the probes stop at the
//! cheapest that does. When none does, the choice is the cheapest within [`KNEE_DB`] of the best
//! measured, and the answer says how far it falls short. The probes' cost, in eq.-6 sample
//! equivalents, is reported with the choice so that callers can count it.

use crate::Pipeline;
use crate::camera::OrbitCamera;
use crate::quality::{AutoChoice, KNEE_DB, MODEL, Model, SceneFeatures};
use crate::reconstruction::Reconstruction;
use crate::render::{Image, Prepared, RenderError, RenderSettings, STEP_RANGE};
use crate::transfer::TransferFunction;
use crate::volume::Volume;

/// Probe frames are not timed: their cost is counted in samples.
fn no_clock() -> f64 {
    0.0
}

/// Pixels on the probe frame's longer side.
pub const PROBE_PIXELS: u32 = 56;
/// The candidate steps, voxels (the oracle's grid).
pub const STEPS: [f32; 5] = [2.0, 1.0, 0.5, 0.25, 0.125];
/// The reconstruction of the converged render.
pub const REFERENCE: Reconstruction = Reconstruction::CubicBSplinePrefiltered;
/// The reference's step: the oracle study's first converged step, halved once less than the
/// study's own reference (the probes' margin covers the difference; the study compares both).
pub const REFERENCE_STEP: f32 = 0.25;
/// A candidate is chosen when its probe PSNR is at least the budget plus this (dB): the probe's
/// pixels are a sample of the frame's.
pub const MARGIN_DB: f64 = 0.25;

/// Candidate steps to each halving of the step: the grid's coarsest step is [`STEPS`]' first,
/// its finest [`STEPS`]' last.
pub const STEPS_PER_OCTAVE: u32 = 2;
/// Standard errors of the probe's MSE the shipped comparison adds ([`ProbeConfig::confidence_z`]).
pub const CONFIDENCE_Z: f64 = 0.0;
/// The most steps per octave a [`ProbeConfig`] may ask for.
pub const MOST_STEPS_PER_OCTAVE: u32 = 8;

/// How to probe: the probe frame's size, the reference's step, the margin over the budget, the
/// candidates' step grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProbeConfig {
    /// Pixels on the probe frame's longer side.
    pub pixels: u32,
    /// The step of the converged render the probes are measured against.
    pub reference_step: f32,
    /// A candidate is chosen when its probe PSNR is at least the budget plus this (dB).
    pub margin_db: f64,
    /// Candidate steps to each halving (1: the steps of [`STEPS`]; 2 adds their geometric means).
    pub steps_per_octave: u32,
    /// Standard errors of the probe's mean squared error added before the comparison (0: the
    /// probe's PSNR as measured; `z`: the PSNR of the MSE's upper bound `mse + z se`, `se` from
    /// the spread of the probe's per-pixel squared errors).
    pub confidence_z: f64,
}

impl ProbeConfig {
    /// What the service and the viewer use.
    pub const SHIPPED: Self = Self {
        pixels: PROBE_PIXELS,
        reference_step: REFERENCE_STEP,
        margin_db: MARGIN_DB,
        steps_per_octave: STEPS_PER_OCTAVE,
        confidence_z: CONFIDENCE_Z,
    };

    /// The candidate steps, coarsest first: from [`STEPS`]' first to its last, `steps_per_octave`
    /// (clamped to `1..=`[`MOST_STEPS_PER_OCTAVE`]) to each halving; the steps of [`STEPS`] are
    /// among them exactly.
    #[must_use]
    pub fn steps(&self) -> Vec<f32> {
        let k = self.steps_per_octave.clamp(1, MOST_STEPS_PER_OCTAVE);
        let (coarsest, finest) = (STEPS[0], STEPS[STEPS.len() - 1]);
        let octaves = (coarsest / finest).log2().round() as u32;
        (0..=octaves * k)
            .map(|i| {
                let whole = coarsest / (1u32 << (i / k)) as f32;
                let part = (i % k) as f32 / k as f32;
                if i % k == 0 { whole } else { whole * (-part).exp2() }
            })
            .collect()
    }
}

/// What the probes chose and what they cost.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Probed {
    /// The configuration; its `predicted_psnr` is the probe's measured PSNR.
    pub choice: AutoChoice,
    /// The step of the reference the probes were measured against.
    pub reference_step: f32,
    /// Probe frames rendered (the reference's included).
    pub frames: u32,
    /// Their sample positions times the reconstruction's relative cost: eq.-6 sample equivalents.
    pub cost_samples: f64,
}

/// The PSNR reported for equal images (dB): above any budget, and finite.
pub const PSNR_EQUAL: f64 = 100.0;

/// PSNR (dB) over the 8-bit R, G and B of two images of one size, at most [`PSNR_EQUAL`].
#[must_use]
pub fn psnr_rgb(a: &Image, b: &Image) -> f64 {
    psnr_and_bound(a, b, 0.0).0
}

/// PSNR of a mean squared error (8-bit levels), at most [`PSNR_EQUAL`].
fn psnr_of(mse: f64) -> f64 {
    if mse <= 0.0 { PSNR_EQUAL } else { (10.0 * (255.0 * 255.0 / mse).log10()).min(PSNR_EQUAL) }
}

/// [`psnr_rgb`] of the upper bound `mse + z se` of the mean squared error, `se` the standard
/// error of the mean of the pixels' squared errors (each pixel's mean over R, G and B); `z = 0`
/// is [`psnr_rgb`] itself.
#[must_use]
pub fn psnr_rgb_bound(a: &Image, b: &Image, z: f64) -> f64 {
    psnr_and_bound(a, b, z).1
}

/// [`psnr_rgb`] and [`psnr_rgb_bound`] in one pass over the pixels.
fn psnr_and_bound(a: &Image, b: &Image, z: f64) -> (f64, f64) {
    let (mut sum, mut sum_sq, mut n) = (0.0f64, 0.0f64, 0usize);
    for (p, q) in a.rgba.chunks_exact(4).zip(b.rgba.chunks_exact(4)) {
        let mut e = 0.0;
        for c in 0..3 {
            let d = f64::from(p[c]) - f64::from(q[c]);
            e += d * d;
        }
        let e = e / 3.0;
        sum += e;
        sum_sq += e * e;
        n += 1;
    }
    let n = n.max(1) as f64;
    let mse = sum / n;
    let psnr = psnr_of(mse);
    if z == 0.0 {
        return (psnr, psnr);
    }
    let variance = (sum_sq / n - mse * mse).max(0.0);
    (psnr, psnr_of(mse + z * (variance / n).sqrt()))
}

/// The probe frame's settings: `settings` at [`PROBE_PIXELS`] on the longer side, same aspect.
#[must_use]
pub fn probe_settings(settings: &RenderSettings) -> RenderSettings {
    probe_settings_of(settings, PROBE_PIXELS)
}

/// `settings` at `pixels` on the longer side (never more than the frame's), same aspect.
#[must_use]
pub fn probe_settings_of(settings: &RenderSettings, pixels: u32) -> RenderSettings {
    let long = settings.width.max(settings.height).max(1);
    let k = f64::from(pixels.max(1).min(long)) / f64::from(long);
    let side = |n: u32| ((f64::from(n) * k).round() as u32).max(1);
    RenderSettings {
        width: side(settings.width),
        height: side(settings.height),
        pipeline: Pipeline::Fused,
        ..*settings
    }
}

/// Degrees between view buckets (azimuth and elevation).
pub const BUCKET_DEG: f32 = 10.0;
/// Zoom buckets per doubling.
pub const ZOOM_BUCKETS: f32 = 8.0;

/// The view the probes of `camera` are rendered from: azimuth and elevation to the nearest
/// [`BUCKET_DEG`], zoom to the nearest of [`ZOOM_BUCKETS`] a doubling, the rest as it is. Every
/// camera of a bucket gets the same choice, so a cache of choices by bucket answers exactly what
/// probing would.
#[must_use]
pub fn view_bucket(camera: &OrbitCamera) -> OrbitCamera {
    let deg = |a: f32| (a / BUCKET_DEG).round() * BUCKET_DEG;
    let zoom = if camera.zoom > 0.0 && camera.zoom.is_finite() {
        ((camera.zoom.log2() * ZOOM_BUCKETS).round() / ZOOM_BUCKETS).exp2()
    } else {
        camera.zoom
    };
    OrbitCamera { azimuth_deg: deg(camera.azimuth_deg), elevation_deg: deg(camera.elevation_deg), zoom, ..*camera }
}

/// One probe frame and its cost.
struct Probe {
    image: Image,
    cost: f64,
}

fn render_probe(
    volume: &Volume,
    tf: &TransferFunction,
    camera: &OrbitCamera,
    base: &RenderSettings,
    reconstruction: Reconstruction,
    step: f32,
) -> Result<Probe, RenderError> {
    let s = RenderSettings { reconstruction, step, ..*base };
    let frame = Prepared::new(volume, tf, camera, &s)?.render(None, no_clock)?;
    let relative = MODEL.methods.iter().find(|m| m.reconstruction == reconstruction).map_or(1.0, |m| m.cost);
    Ok(Probe { image: frame.image, cost: frame.stats.samples as f64 * relative })
}

/// Chooses by probing (module docs) for a frame of `settings` of `volume` under `tf` seen by
/// `camera` (probed from its [`view_bucket`]), with `features` ordering the candidates by
/// predicted cost.
///
/// # Errors
/// What the core's checks of the settings give (the budget is checked by the caller).
pub fn choose_by_probe(
    volume: &Volume,
    tf: &TransferFunction,
    camera: &OrbitCamera,
    settings: &RenderSettings,
    features: &SceneFeatures,
    budget_db: f32,
) -> Result<Probed, RenderError> {
    choose_by_probe_with(&ProbeConfig::SHIPPED, volume, tf, camera, settings, features, budget_db)
}

/// [`choose_by_probe`] probing as `config` says (the accuracy study compares configurations).
///
/// # Errors
/// What the core's checks of the settings give.
pub fn choose_by_probe_with(
    config: &ProbeConfig,
    volume: &Volume,
    tf: &TransferFunction,
    camera: &OrbitCamera,
    settings: &RenderSettings,
    features: &SceneFeatures,
    budget_db: f32,
) -> Result<Probed, RenderError> {
    let base = probe_settings_of(settings, config.pixels);
    let camera = &view_bucket(camera);
    let reference_step = config.reference_step.clamp(STEP_RANGE.0, STEP_RANGE.1);
    let reference = render_probe(volume, tf, camera, &base, REFERENCE, reference_step)?;
    let mut frames = 1;
    let mut cost_samples = reference.cost;
    let steps = config.steps();
    let mut candidates: Vec<(Reconstruction, f32, f64)> = MODEL
        .methods
        .iter()
        .flat_map(|m| {
            steps
                .iter()
                .copied()
                .filter(|s| (STEP_RANGE.0..=STEP_RANGE.1).contains(s))
                .map(move |s| (m.reconstruction, s, Model::cost(m, features, s)))
        })
        .collect();
    candidates.sort_by(|a, b| a.2.total_cmp(&b.2));
    let target = f64::from(budget_db) + config.margin_db;
    let mut measured: Vec<(Reconstruction, f32, f64, f64)> = Vec::new();
    let mut chosen = None;
    // The reference's own configuration (and finer ones) would measure as equal to it: not a
    // candidate, so that a budget beyond what the probes can tell apart is reported out of
    // reach rather than met.
    candidates.retain(|&(r, s, _)| !(r == REFERENCE && s <= reference_step));
    for &(reconstruction, step, relative_cost) in &candidates {
        let probe = render_probe(volume, tf, camera, &base, reconstruction, step)?;
        frames += 1;
        cost_samples += probe.cost;
        let (psnr, bound) = psnr_and_bound(&probe.image, &reference.image, config.confidence_z);
        measured.push((reconstruction, step, psnr, relative_cost));
        if bound >= target {
            chosen = Some(measured.len() - 1);
            break;
        }
    }
    let choice = |&(reconstruction, step, psnr, relative_cost): &(Reconstruction, f32, f64, f64)| AutoChoice {
        reconstruction,
        step,
        predicted_psnr: psnr,
        // What the probes measured: a knee at or above the budget (short only of the margin)
        // meets it.
        meets_budget: psnr >= f64::from(budget_db),
        shortfall_db: (f64::from(budget_db) - psnr).max(0.0),
        relative_cost,
    };
    let last = measured.last().copied().expect("the model has a method and a step");
    let picked = if let Some(i) = chosen {
        measured[i]
    } else {
        let best = measured.iter().map(|m| m.2).fold(f64::NEG_INFINITY, f64::max);
        measured.iter().copied().filter(|m| m.2 >= best - KNEE_DB).min_by(|a, b| a.3.total_cmp(&b.3)).unwrap_or(last)
    };
    Ok(Probed { choice: choice(&picked), reference_step, frames, cost_samples })
}
