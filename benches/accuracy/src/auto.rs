//! Where `quality = auto` lands: for each scene and budget, the configuration a model (fitted on
//! the analytic scenes only) picks, rendered and measured like every other row in every view,
//! against the cheapest measured configuration of the sweep that meets the budget.

use crate::scenes::{Group, Method};
use crate::{Error, Row, SceneResult};
use voxcast_core::quality::{AutoChoice, Model};

/// Budgets evaluated: whole-frame PSNR in dB, the unit of the service's `budget_db`.
pub const BUDGETS_DB: [f32; 5] = [20.0, 25.0, 30.0, 35.0, 40.0];

/// One auto pick, measured.
#[derive(Clone, Debug)]
pub struct AutoRow {
    pub budget_db: f32,
    pub choice: AutoChoice,
    pub frame_seconds: f64,
    pub psnr: f64,
    pub psnr_masked: f64,
    pub ssim: f64,
    /// The cheapest row of the scene's sweep that meets the budget (on the Pareto front by
    /// construction), if any does: method, step, frame seconds.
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
pub fn cheapest_meeting<'a>(rows: impl Iterator<Item = &'a Row>, budget_db: f32) -> Option<&'a Row> {
    rows.filter(|r| r.psnr >= f64::from(budget_db))
        .min_by(|a, b| a.timing.frame_seconds.total_cmp(&b.timing.frame_seconds))
}

/// Renders and measures `model`'s pick for `result`'s scene at each budget (a pick the sweep
/// already measured is taken from it).
///
/// # Errors
/// If the core rejects the configuration.
pub fn evaluate(model: &Model, result: &SceneResult, frames: usize) -> Result<Vec<AutoRow>, Error> {
    let mut out = Vec::new();
    let mut measured: Vec<Row> = Vec::new();
    for budget_db in BUDGETS_DB {
        let choice = model.choose_for(&result.features, budget_db);
        let method = Method::Fused(choice.reconstruction);
        let same = |r: &&Row| r.method == method && (r.step - choice.step).abs() < 1e-6;
        let row = match result.rows.iter().chain(&measured).find(same) {
            Some(r) => r.clone(),
            None => {
                let r = crate::measure_row(
                    &result.scene,
                    &result.references,
                    result.size,
                    method,
                    choice.step,
                    frames,
                    false,
                )?;
                measured.push(r.clone());
                r
            }
        };
        let key = |r: &Row| (r.method, r.step, r.timing.frame_seconds);
        out.push(AutoRow {
            budget_db,
            choice,
            frame_seconds: row.timing.frame_seconds,
            psnr: row.psnr,
            psnr_masked: row.psnr_masked,
            ssim: row.ssim,
            cheapest: cheapest_meeting(result.rows.iter(), budget_db).map(key),
            cheapest_fused: cheapest_meeting(
                result.rows.iter().filter(|r| matches!(r.method, Method::Fused(_))),
                budget_db,
            )
            .map(key),
        });
    }
    Ok(out)
}

/// Budgets met and time ratios over a set of scenes: (met, meetable, ratios over the cheapest
/// meeting configuration, ratios over the cheapest meeting fused one).
#[must_use]
pub fn tally<'a>(scenes: impl Iterator<Item = &'a SceneResult>) -> (usize, usize, Vec<f64>, Vec<f64>) {
    let (mut met, mut meetable, mut ratios, mut fused) = (0, 0, Vec::new(), Vec::new());
    for s in scenes {
        for a in &s.auto {
            if a.cheapest.is_some() {
                meetable += 1;
                met += usize::from(a.met());
                ratios.extend(a.time_ratio());
                fused.extend(a.time_ratio_fused());
            }
        }
    }
    (met, meetable, ratios, fused)
}

/// Whether a scene is out of sample for a model fitted on the analytic group.
#[must_use]
pub fn unseen(s: &SceneResult) -> bool {
    s.scene.group != Group::Analytic
}
