//! Where `quality = auto` lands: for each scene and budget, the configuration the committed model
//! (`voxcast_core::quality::MODEL`) picks, rendered and measured like every other row, against the
//! cheapest measured configuration that meets the budget; and the same with a model refitted
//! without the scene (leave one scene out), which is the honest test of a model fitted on these
//! very scenes.

use crate::measure::{self, Picture};
use crate::scenes::{Method, Scene};
use crate::{Error, Row, SceneResult};
use voxcast_core::quality::{AutoChoice, Model, SceneFeatures};

/// Budgets evaluated, PSNR in dB.
pub const BUDGETS_DB: [f32; 3] = [20.0, 30.0, 40.0];

/// Which model picked a configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fit {
    /// `voxcast_core::quality::MODEL`, as committed.
    Committed,
    /// Refitted on the other scenes of this run.
    LeaveOneOut,
}

/// One auto pick, measured.
#[derive(Clone, Debug)]
pub struct AutoRow {
    pub budget_db: f32,
    pub fit: Fit,
    pub choice: AutoChoice,
    pub frame_seconds: f64,
    pub rmse: f64,
    pub psnr: f64,
    pub ssim: f64,
    /// The cheapest row of the scene's sweep that meets the budget (on the Pareto front by
    /// construction), if any does.
    pub cheapest: Option<(Method, f32, f64)>,
    /// The same among the fused methods only, the ones auto chooses from.
    pub cheapest_fused: Option<(Method, f32, f64)>,
}

impl AutoRow {
    /// Whether the measured PSNR meets the budget.
    #[must_use]
    pub fn met(&self) -> bool {
        self.psnr >= f64::from(self.budget_db)
    }

    /// Frame time over the cheapest meeting row's.
    #[must_use]
    pub fn time_ratio(&self) -> Option<f64> {
        self.cheapest.map(|(_, _, t)| self.frame_seconds / t)
    }

    /// Frame time over the cheapest meeting fused row's.
    #[must_use]
    pub fn time_ratio_fused(&self) -> Option<f64> {
        self.cheapest_fused.map(|(_, _, t)| self.frame_seconds / t)
    }
}

/// The cheapest row of `rows` with PSNR at or above `budget_db`.
#[must_use]
pub fn cheapest_meeting(rows: &[Row], budget_db: f32) -> Option<&Row> {
    rows.iter()
        .filter(|r| r.psnr >= f64::from(budget_db))
        .min_by(|a, b| a.timing.frame_seconds.total_cmp(&b.timing.frame_seconds))
}

/// Renders and measures `model`'s pick for `scene` at each budget.
///
/// # Errors
/// If the core rejects the configuration.
pub fn evaluate(
    model: &Model,
    fit: Fit,
    scene: &Scene,
    result: &SceneResult,
    features: &SceneFeatures,
    (width, height, frames): (u32, u32, usize),
) -> Result<Vec<AutoRow>, Error> {
    let mut out = Vec::new();
    for budget_db in BUDGETS_DB {
        let choice = model.choose_for(features, budget_db);
        let settings = Method::Fused(choice.reconstruction).settings(width, height, choice.step);
        let timing = measure::time_frames(scene, &settings, frames)?;
        let picture = Picture::from_image(&timing.image);
        let rmse = picture.rmse(&result.reference);
        let key = |r: &Row| (r.method, r.step, r.timing.frame_seconds);
        let cheapest = cheapest_meeting(&result.rows, budget_db).map(key);
        let fused: Vec<Row> = result.rows.iter().filter(|r| matches!(r.method, Method::Fused(_))).cloned().collect();
        let cheapest_fused = cheapest_meeting(&fused, budget_db).map(key);
        out.push(AutoRow {
            budget_db,
            fit,
            choice,
            frame_seconds: timing.frame_seconds,
            rmse,
            psnr: measure::psnr(rmse),
            ssim: crate::ssim::ssim(&picture, &result.reference),
            cheapest,
            cheapest_fused,
        });
    }
    Ok(out)
}
