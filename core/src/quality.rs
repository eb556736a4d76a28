//! `quality = auto`: the fused reconstruction and step that meet an image-error budget at the
//! least cost, chosen from what the volume and the transfer function contain.
//!
//! A few numbers describe a scene ([`SceneFeatures::measure`], one pass over at most
//! [`FEATURE_VOXELS`] voxels): how thin the visible features are (transfer-function slope times
//! gradient magnitude over the opacity: what a coarse step misses), how much the
//! data bends where it is visible (slope times second differences: what trilinear or cubic
//! reconstruction gets wrong between voxels), and the data's roughness (second over first
//! differences: 0 for linear data, about 2 at the grid's Nyquist limit), and how fast the normal
//! turns from voxel to voxel (0 for planar data). A [`Model`] turns them
//! into a predicted image RMSE for every method and step,
//!
//! `rmse(m, s) = sqrt(floor_m^2 + (b * (slope * s)^q)^2)`,
//! `floor_m = sqrt((shading_m * turning * roughness)^2 + (position_m * curvature)^2)`,
//!
//! the floor being what the method gets wrong at a vanishing step: normals on data that is both
//! curved and rough (a smooth sphere and a flat sheet cost little there), and the place of a
//! surface where the data bends (a thin sheet).
//!
//! and a relative frame cost `cost_m * occupied_m / s` (samples per ray fall as the step grows;
//! empty-space skipping removes the transparent macrocells, except for Catmull–Rom, which never
//! leaps). [`choose`] solves the model for the largest step that meets the budget for each method
//! and takes the cheapest. The coefficients in [`MODEL`] are fitted by the accuracy study
//! (`benches/accuracy`, `fit.rs`) against analytic references and generated into
//! `quality_fit.rs` by its `--refit` command, beside the record of the fit
//! (`docs/accuracy/fit.json`); the study scores them as they are.
//!
//! Only the fused pipeline is chosen: Levoy's classifies voxels before resampling, so it loses any
//! feature thinner than a voxel whatever the step (the thin sheet of the study), which these
//! features cannot predict. Jitter is left as the caller set it.

use crate::pipeline::Pipeline;
use crate::reconstruction::Reconstruction;
use crate::render::{RenderError, RenderSettings, STEP_RANGE};
use crate::transfer::TransferFunction;
use crate::volume::Volume;

/// Budgets [`choose`] accepts, PSNR in dB over 8-bit R, G, B of the whole frame against the
/// converged render (`docs/api.md`, "The budget of `quality=auto`").
pub const BUDGET_RANGE_DB: (f32, f32) = (10.0, 60.0);
/// Most voxels [`SceneFeatures::measure`] visits; larger volumes are visited on a regular
/// sub-lattice (every `stride`-th voxel per axis, differences still over neighbours).
pub const FEATURE_VOXELS: usize = 1 << 21;
/// Steps [`choose`] returns are whole multiples of `1 / STEP_DIVISIONS` voxels, rounded down.
pub const STEP_DIVISIONS: f32 = 20.0;
/// When no configuration is predicted to meet the budget, [`choose`] takes the cheapest one
/// predicted within this many dB of the best prediction.
pub const KNEE_DB: f64 = 0.5;

/// What [`choose`] reads of a volume and transfer function.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SceneFeatures {
    /// Mean over visible voxels of `|d alpha / dx| * |grad x|`, over the transfer function's
    /// largest opacity: opacity gained or lost per voxel along the data relative to the peak, so
    /// about the inverse thickness (in voxels) of the visible features; `x` is the value
    /// normalised to the volume's range.
    pub slope: f32,
    /// Mean over visible voxels of `|d alpha / dx| * |second differences of x|`.
    pub curvature: f32,
    /// Sum of `|second differences|` over sum of `|first differences|` at visible voxels.
    pub roughness: f32,
    /// Mean over visible voxels of how far the normal turns per voxel: `|sin|` of the angle
    /// between the gradients of the two neighbours along each axis (sign-blind, as two-sided
    /// shading is), averaged over the axes. 0 for planar data.
    pub turning: f32,
    /// Fraction of 8x8x8 macrocells whose value range meets a visible opacity.
    pub occupied: f32,
    /// Voxels visited that the transfer function can make visible.
    pub visible: usize,
}

pub use crate::quality_model::{MethodModel, Model};

/// What [`choose`] picked, and what the model expects of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AutoChoice {
    pub reconstruction: Reconstruction,
    /// Voxels, a multiple of `1 /` [`STEP_DIVISIONS`] in the core's step range.
    pub step: f32,
    /// Predicted PSNR (dB), margin included.
    pub predicted_psnr: f64,
    /// Whether the prediction meets the budget. When no configuration in the fitted step range
    /// is predicted to, the cheapest predicted within [`KNEE_DB`] of the best prediction is
    /// chosen (the knee), never a step outside the fitted range.
    pub meets_budget: bool,
    /// How far the prediction falls short of the budget (dB); 0 when it meets it.
    pub shortfall_db: f64,
    /// Predicted frame cost relative to eq. 6 at step 1 on a fully occupied volume.
    pub relative_cost: f64,
}

/// The fitted model (generated, with the record of its fit in `docs/accuracy/fit.json`).
pub use crate::quality_fit::MODEL;

/// PSNR in dB of an RMSE with channels in `[0, 1]`.
#[must_use]
pub fn psnr_of(rmse: f64) -> f64 {
    -20.0 * rmse.max(1e-9).log10()
}

/// The RMSE of a PSNR in dB.
#[must_use]
pub fn rmse_of(psnr_db: f64) -> f64 {
    10f64.powf(-psnr_db / 20.0)
}

/// Largest opacity and largest `|d alpha / dx|` of `tf` over normalised values `[a, b]`.
fn opacity_over(tf: &TransferFunction, a: f32, b: f32) -> (f32, f32) {
    let pts = &tf.opacity;
    let mut alpha = tf.opacity_at(a).max(tf.opacity_at(b));
    let mut slope = 0.0f32;
    for w in pts.windows(2) {
        let (p0, p1) = (w[0], w[1]);
        if p1.x < a || p0.x > b {
            continue;
        }
        alpha = alpha.max(if (a..=b).contains(&p0.x) { p0.alpha } else { 0.0 });
        alpha = alpha.max(if (a..=b).contains(&p1.x) { p1.alpha } else { 0.0 });
        if p1.x > p0.x {
            slope = slope.max((p1.alpha - p0.alpha).abs() / (p1.x - p0.x));
        }
    }
    (alpha, slope)
}

impl SceneFeatures {
    /// Measures `volume` under `tf` (assumed valid). Gradients and second differences are in
    /// normalised value units per voxel of the smallest spacing; a voxel is visible when the
    /// transfer function has opacity anywhere between its value minus and plus its gradient
    /// magnitude (the values rays see around it). With eq. 1 on, slopes are scaled by
    /// `min(1, |grad| / reference)` as the renderer scales opacity.
    #[must_use]
    pub fn measure(volume: &Volume, tf: &TransferFunction) -> Self {
        let dims = volume.dims();
        let (lo, hi) = volume.value_range();
        let width = if hi > lo { hi - lo } else { 1.0 };
        let x = |i: usize, j: usize, k: usize| (volume.voxel(i, j, k) - lo) / width;
        let spacing = volume.spacing();
        let per_voxel = spacing.min_element() / spacing;
        let total = dims[0] * dims[1] * dims[2];
        let mut stride = 1;
        while total / (stride * stride * stride) > FEATURE_VOXELS {
            stride += 1;
        }
        let clamp = |v: usize, d: isize, n: usize| (v as isize + d).clamp(0, n as isize - 1) as usize;
        // Central differences, one-sided at the borders (exact for linear data).
        let grad_at = |i: usize, j: usize, k: usize| {
            let idx = [i, j, k];
            glam::Vec3::from(std::array::from_fn::<f32, 3, _>(|axis| {
                let n = dims[axis];
                if n < 2 {
                    return 0.0;
                }
                let (mut m, mut p) = (idx, idx);
                m[axis] = clamp(idx[axis], -1, n);
                p[axis] = clamp(idx[axis], 1, n);
                (x(p[0], p[1], p[2]) - x(m[0], m[1], m[2])) / (p[axis] - m[axis]) as f32 * per_voxel[axis]
            }))
        };
        let (mut slope_sum, mut curv_sum, mut turn_sum) = (0.0f64, 0.0f64, 0.0f64);
        let (mut d1_sum, mut d2_sum, mut visible) = (0.0f64, 0.0f64, 0);
        for k in (0..dims[2]).step_by(stride) {
            for j in (0..dims[1]).step_by(stride) {
                for i in (0..dims[0]).step_by(stride) {
                    let c = x(i, j, k);
                    let g = grad_at(i, j, k).length();
                    let (alpha, mut slope) = opacity_over(tf, c - g, c + g);
                    if alpha <= 0.0 {
                        continue;
                    }
                    if let Some(g_ref) = tf.gradient_opacity {
                        slope *= (g / g_ref).min(1.0);
                    }
                    let (mut d2, mut turn, mut axes) = ([0.0f32; 3], 0.0f32, 0);
                    for axis in 0..3 {
                        let (n, at) = (dims[axis], [i, j, k][axis]);
                        if n < 3 {
                            continue;
                        }
                        let (mut m, mut p) = ([i, j, k], [i, j, k]);
                        m[axis] = clamp(at, -1, n);
                        p[axis] = clamp(at, 1, n);
                        if at > 0 && at < n - 1 {
                            d2[axis] = (x(p[0], p[1], p[2]) - 2.0 * c + x(m[0], m[1], m[2]))
                                * per_voxel[axis]
                                * per_voxel[axis];
                        }
                        let (ga, gb) = (grad_at(m[0], m[1], m[2]), grad_at(p[0], p[1], p[2]));
                        let norms = ga.length() * gb.length();
                        if norms > 0.0 {
                            turn += (ga.cross(gb).length() / norms).min(1.0);
                            axes += 1;
                        }
                    }
                    let curvature = glam::Vec3::from(d2).length();
                    visible += 1;
                    slope_sum += f64::from(slope * g);
                    curv_sum += f64::from(slope * curvature);
                    turn_sum += f64::from(if axes > 0 { turn / axes as f32 } else { 0.0 });
                    d1_sum += f64::from(g);
                    d2_sum += f64::from(curvature);
                }
            }
        }
        let n = visible.max(1) as f64;
        let peak = tf.opacity.iter().map(|p| p.alpha).fold(0.0f32, f32::max);
        let occupied = occupied_fraction(volume, tf, lo, width);
        Self {
            slope: (slope_sum / n / f64::from(peak.max(1e-6))) as f32,
            curvature: (curv_sum / n) as f32,
            roughness: if d1_sum > 0.0 { (d2_sum / d1_sum) as f32 } else { 0.0 },
            turning: (turn_sum / n) as f32,
            occupied,
            visible,
        }
    }
}

/// Fraction of `volume`'s macrocells (their value range with a one-voxel apron) where `tf` has
/// visible opacity: the `occupied` of [`SceneFeatures`] without the rest of the pass, for a
/// caller that predicts a frame's cost ([`Model::cost`]) before rendering it.
#[must_use]
pub fn occupancy(volume: &Volume, tf: &TransferFunction) -> f32 {
    let (lo, hi) = volume.value_range();
    let width = if hi > lo { hi - lo } else { 1.0 };
    occupied_fraction(volume, tf, lo, width)
}

/// Fraction of macrocells whose value range (with its one-voxel apron) meets visible opacity.
fn occupied_fraction(volume: &Volume, tf: &TransferFunction, lo: f32, width: f32) -> f32 {
    let cells = &volume.macrocells().range_apron;
    if cells.is_empty() {
        return 1.0;
    }
    let hit = cells.iter().filter(|(a, b)| opacity_over(tf, (a - lo) / width, (b - lo) / width).0 > 0.0).count();
    hit as f32 / cells.len() as f32
}

impl Model {
    /// Predicted image RMSE (channels in `[0, 1]`) of `method` at `step` on a scene, margin
    /// included.
    #[must_use]
    pub fn predict(&self, method: &MethodModel, f: &SceneFeatures, step: f32) -> f64 {
        let floor = self.floor(method, f);
        let step_error = self.step_error(f, step);
        (floor * floor + step_error * step_error).sqrt() * 10f64.powf(method.margin_db / 20.0)
    }

    /// The method's error at vanishing step.
    #[must_use]
    pub fn floor(&self, method: &MethodModel, f: &SceneFeatures) -> f64 {
        let shading = method.shading * f64::from(f.turning) * f64::from(f.roughness);
        let position = method.position * f64::from(f.curvature);
        (shading * shading + position * position).sqrt()
    }

    /// The error a step adds, shared by all methods.
    #[must_use]
    pub fn step_error(&self, f: &SceneFeatures, step: f32) -> f64 {
        (self.ln_b + self.q * (f64::from(f.slope) * f64::from(step)).max(1e-12).ln()).exp()
    }

    /// Relative frame cost of `method` at `step`.
    #[must_use]
    pub fn cost(method: &MethodModel, f: &SceneFeatures, step: f32) -> f64 {
        let occupied = if method.leaps { f.occupied.max(0.01) } else { 1.0 };
        method.cost * f64::from(occupied) / f64::from(step)
    }

    /// The largest step (before quantisation) at which `method` meets `rmse`, or `None`.
    fn step_for(&self, method: &MethodModel, f: &SceneFeatures, rmse: f64) -> Option<f32> {
        let target = rmse / 10f64.powf(method.margin_db / 20.0);
        let floor = self.floor(method, f);
        if floor >= target {
            return None;
        }
        let allowed = (target * target - floor * floor).sqrt();
        let slope = f64::from(f.slope).max(1e-9);
        let step = ((allowed.ln() - self.ln_b) / self.q).exp() / slope;
        Some(step.min(f64::from(self.max_step)) as f32)
    }

    /// The fitted step range in whole twentieths of a voxel, inside the core's step range.
    fn step_bounds(&self) -> (f32, f32) {
        let lo = ((self.min_step * STEP_DIVISIONS - 1e-3).ceil() / STEP_DIVISIONS).max(STEP_RANGE.0);
        let hi = ((self.max_step * STEP_DIVISIONS + 1e-3).floor() / STEP_DIVISIONS).min(STEP_RANGE.1);
        (lo, hi.max(lo))
    }

    /// The cheapest method and step predicted to meet `budget_db` on `f`; when none is (in the
    /// fitted step range), the knee: the cheapest predicted within [`KNEE_DB`] of the best.
    #[must_use]
    pub fn choose_for(&self, f: &SceneFeatures, budget_db: f32) -> AutoChoice {
        let (lo, hi) = self.step_bounds();
        // Rounded down to a twentieth (divided last, so that a step prints as it reads: 0.9,
        // not 0.90000004), within the fitted range.
        let quantise = |s: f32| ((s * STEP_DIVISIONS + 1e-3).floor() / STEP_DIVISIONS).min(hi);
        let pick = |m: &MethodModel, step: f32| {
            let predicted_psnr = psnr_of(self.predict(m, f, step));
            AutoChoice {
                reconstruction: m.reconstruction,
                step,
                predicted_psnr,
                meets_budget: predicted_psnr >= f64::from(budget_db),
                shortfall_db: (f64::from(budget_db) - predicted_psnr).max(0.0),
                relative_cost: Self::cost(m, f, step),
            }
        };
        let cheapest = |target_db: f64| {
            self.methods
                .iter()
                .filter_map(|m| self.step_for(m, f, rmse_of(target_db)).map(|s| (m, quantise(s))))
                .filter(|&(_, s)| s >= lo)
                .map(|(m, s)| pick(m, s))
                .filter(|c| c.predicted_psnr >= target_db)
                .min_by(|a, b| a.relative_cost.total_cmp(&b.relative_cost))
        };
        if let Some(c) = cheapest(f64::from(budget_db)) {
            return c;
        }
        // Unreachable: every method's best is at the smallest fitted step.
        let best = self.methods.iter().map(|m| pick(m, lo).predicted_psnr).fold(f64::NEG_INFINITY, f64::max);
        cheapest(best - KNEE_DB)
            .or_else(|| {
                self.methods.iter().map(|m| pick(m, lo)).max_by(|a, b| a.predicted_psnr.total_cmp(&b.predicted_psnr))
            })
            .map(|c| AutoChoice {
                meets_budget: false,
                shortfall_db: (f64::from(budget_db) - c.predicted_psnr).max(0.0),
                ..c
            })
            .expect("the model has a method")
    }
}

/// The cheapest fused configuration [`MODEL`] predicts to meet `budget_db` (PSNR, dB) for
/// `volume` under `tf`.
///
/// # Errors
/// [`RenderError::OutOfRange`] when `budget_db` is outside [`BUDGET_RANGE_DB`] (or NaN).
pub fn choose(volume: &Volume, tf: &TransferFunction, budget_db: f32) -> Result<AutoChoice, RenderError> {
    check_budget(budget_db)?;
    choose_with(&SceneFeatures::measure(volume, tf), budget_db)
}

/// [`choose`] from features measured before (a caller may keep them per volume and transfer
/// function: they depend on nothing else).
///
/// # Errors
/// [`RenderError::OutOfRange`] when `budget_db` is outside [`BUDGET_RANGE_DB`] (or NaN).
pub fn choose_with(features: &SceneFeatures, budget_db: f32) -> Result<AutoChoice, RenderError> {
    check_budget(budget_db)?;
    Ok(MODEL.choose_for(features, budget_db))
}

fn check_budget(budget_db: f32) -> Result<(), RenderError> {
    let (min, max) = BUDGET_RANGE_DB;
    if (min..=max).contains(&budget_db) {
        Ok(())
    } else {
        Err(RenderError::OutOfRange {
            field: "budget_db",
            value: f64::from(budget_db),
            min: f64::from(min),
            max: f64::from(max),
        })
    }
}

impl AutoChoice {
    /// `settings` with this choice's pipeline (fused), reconstruction and step.
    #[must_use]
    pub fn apply(&self, settings: &RenderSettings) -> RenderSettings {
        RenderSettings { pipeline: Pipeline::Fused, reconstruction: self.reconstruction, step: self.step, ..*settings }
    }
}
