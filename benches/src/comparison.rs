//! The model tested and extended. For one run and thread mode, over both tables at once, each
//! pipeline's time is fitted by weighted least squares (weights `1/time²`, so residuals are
//! relative) with:
//!
//! - **M0**, eq. 7 to 11 as written: one cost per sample for both SRs (`T_Levoy - T1 = N T2`,
//!   `T_New = N T3`);
//! - **M1**, M0 plus a cost per ray (ray set-up: camera ray, box clipping, first cell);
//! - **M2**, a cost per sample for each SR (what fitting each table alone does).
//!
//! They are compared by relative residuals, AICc, leave-one-out prediction, and prediction of
//! the larger sizes from the smaller ones; M0 is also fitted to SR 0.2 alone and asked to
//! predict SR 0.8 (the paper's assumption that T2 and T3 do not depend on SR).
//!
//! With two SRs and one view, samples per ray are nearly constant within a table, so M1's
//! columns (samples, rays) span almost the same space as M2's (samples at SR 0.2, samples at
//! SR 0.8): the two tables alone cannot tell a per-ray cost from an SR-dependent per-sample cost.
//! The SR sweep ([`SweepPoint`]: one image size at SRs the tables do not have) can: M1 predicts
//! it, M2 has no cost for those SRs.

use crate::config::{Run, Threads};
use crate::measure::Summary;
use crate::model::{Coef, GroupFit, least_squares};
use voxcast_core::Pipeline;

/// The candidate models.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModelKind {
    M0,
    M1,
    M2,
}

impl ModelKind {
    pub const ALL: [Self; 3] = [Self::M0, Self::M1, Self::M2];

    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::M0 => "M0: eq. 7-11 as written (one cost per sample)",
            Self::M1 => "M1: M0 + a cost per ray",
            Self::M2 => "M2: a cost per sample for each SR",
        }
    }

    #[must_use]
    pub const fn short(self) -> &'static str {
        match self {
            Self::M0 => "M0",
            Self::M1 => "M1",
            Self::M2 => "M2",
        }
    }

    /// Parameters fitted (T1 is measured, not fitted).
    #[must_use]
    pub const fn params(self) -> usize {
        match self {
            Self::M0 => 1,
            Self::M1 | Self::M2 => 2,
        }
    }

    /// The regressors of a point.
    fn features(self, p: &Point) -> Vec<f64> {
        match self {
            Self::M0 => vec![p.samples],
            Self::M1 => vec![p.samples, p.rays],
            Self::M2 => {
                let first = p.table == 0;
                vec![if first { p.samples } else { 0.0 }, if first { 0.0 } else { p.samples }]
            }
        }
    }
}

/// One frame as the comparison sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point {
    pub table: usize,
    pub units: f64,
    pub samples: f64,
    pub rays: f64,
    /// Median time minus T1 (Levoy) or the median time (fused), seconds.
    pub y: f64,
}

/// One model fitted to one pipeline.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelFit {
    pub kind: ModelKind,
    pub coefs: Vec<Coef>,
    pub n: usize,
    /// RMS and worst relative residual in the fit.
    pub rms: f64,
    pub worst: f64,
    /// Small-sample AIC of the weighted fit: `n ln(RSS/n) + 2k + 2k(k+1)/(n-k-1)`.
    pub aicc: f64,
    /// RMS relative error predicting each row from a fit without it.
    pub loo_rms: f64,
    /// RMS and worst relative error predicting the larger half of the sizes (of both tables) from
    /// a fit to the smaller half.
    pub extrapolation_rms: f64,
    pub extrapolation_worst: f64,
}

/// The comparison for one pipeline of one run and thread mode.
#[derive(Clone, Debug, PartialEq)]
pub struct PipelineComparison {
    pub pipeline: Pipeline,
    pub fits: Vec<ModelFit>,
    /// The model kept: the one with fewest parameters whose AICc is within 2 of the lowest.
    pub kept: ModelKind,
    /// M0 fitted to SR 0.2 alone, predicting SR 0.8: RMS and worst relative error (signed).
    pub cross_sr_rms: f64,
    pub cross_sr_worst: f64,
}

impl PipelineComparison {
    #[must_use]
    pub fn fit(&self, kind: ModelKind) -> Option<&ModelFit> {
        self.fits.iter().find(|f| f.kind == kind)
    }
}

/// The comparison for one run and thread mode.
#[derive(Clone, Debug, PartialEq)]
pub struct Comparison {
    pub run: Run,
    pub threads: Threads,
    pub pipelines: Vec<PipelineComparison>,
}

/// Weighted least squares of `points` under `kind`: coefficients, or `None` if singular.
fn fit_points(kind: ModelKind, points: &[Point]) -> Option<Vec<Coef>> {
    let x: Vec<Vec<f64>> = points.iter().map(|p| kind.features(p).into_iter().map(|v| v / p.y).collect()).collect();
    let y: Vec<f64> = points.iter().map(|_| 1.0).collect();
    least_squares(&x, &y)
}

fn predict(kind: ModelKind, coefs: &[Coef], p: &Point) -> f64 {
    kind.features(p).iter().zip(coefs).map(|(x, c)| x * c.value).sum()
}

fn rel(kind: ModelKind, coefs: &[Coef], p: &Point) -> f64 {
    (predict(kind, coefs, p) - p.y) / p.y
}

fn rms(v: &[f64]) -> f64 {
    if v.is_empty() { f64::NAN } else { (v.iter().map(|e| e * e).sum::<f64>() / v.len() as f64).sqrt() }
}

fn worst(v: &[f64]) -> f64 {
    v.iter().copied().fold(0.0, |w: f64, e| if e.abs() > w.abs() { e } else { w })
}

/// Fits `kind` to `points` with its checks; `None` when the data cannot determine it.
#[must_use]
pub fn fit_model(kind: ModelKind, points: &[Point]) -> Option<ModelFit> {
    let coefs = fit_points(kind, points)?;
    let res: Vec<f64> = points.iter().map(|p| rel(kind, &coefs, p)).collect();
    let (n, k) = (points.len(), kind.params());
    let rss: f64 = res.iter().map(|e| e * e).sum::<f64>().max(1e-300);
    let aicc = n as f64 * (rss / n as f64).ln()
        + 2.0 * k as f64
        + if n > k + 1 { 2.0 * (k * (k + 1)) as f64 / (n - k - 1) as f64 } else { f64::INFINITY };
    let loo: Vec<f64> = (0..n)
        .filter_map(|i| {
            let rest: Vec<Point> = points.iter().enumerate().filter(|&(j, _)| j != i).map(|(_, p)| *p).collect();
            fit_points(kind, &rest).map(|c| rel(kind, &c, &points[i]))
        })
        .collect();
    // The smaller half of each table's sizes predicts the larger half.
    let mut cut = [0.0; 2];
    for (t, c) in cut.iter_mut().enumerate() {
        let mut u: Vec<f64> = points.iter().filter(|p| p.table == t).map(|p| p.units).collect();
        u.sort_by(f64::total_cmp);
        *c = u.get(u.len().saturating_sub(1) / 2).copied().unwrap_or(0.0);
    }
    let (small, large): (Vec<Point>, Vec<Point>) = points.iter().partition(|p| p.units <= cut[p.table]);
    let extrapolation: Vec<f64> =
        fit_points(kind, &small).map_or_else(Vec::new, |c| large.iter().map(|p| rel(kind, &c, p)).collect());
    Some(ModelFit {
        kind,
        coefs,
        n,
        rms: rms(&res),
        worst: worst(&res),
        aicc,
        loo_rms: rms(&loo),
        extrapolation_rms: rms(&extrapolation),
        extrapolation_worst: worst(&extrapolation),
    })
}

/// The model kept among `fits`: fewest parameters with AICc within 2 of the lowest (ties: the
/// first listed).
#[must_use]
pub fn keep(fits: &[ModelFit]) -> Option<ModelKind> {
    let best = fits.iter().map(|f| f.aicc).fold(f64::INFINITY, f64::min);
    fits.iter().filter(|f| f.aicc <= best + 2.0).min_by_key(|f| f.kind.params()).map(|f| f.kind)
}

/// The points of one pipeline of one run and thread mode, from the summaries and the groups' T1.
#[must_use]
pub fn points(summaries: &[Summary], groups: &[GroupFit], run: Run, threads: Threads, p: Pipeline) -> Vec<Point> {
    summaries
        .iter()
        .filter(|s| s.key.run == run && s.key.threads == threads && s.key.pipeline == p && s.stats.samples > 0)
        .filter_map(|s| {
            let g = groups.iter().find(|g| g.run == run && g.threads == threads && g.table == s.key.table)?;
            let t1 = if p == Pipeline::Levoy { g.t1 } else { 0.0 };
            Some(Point {
                table: s.key.table,
                units: s.units,
                samples: s.stats.samples as f64,
                rays: s.stats.rays as f64,
                y: s.median_s - t1,
            })
        })
        .filter(|p| p.y > 0.0)
        .collect()
}

/// Compares the models for one pipeline's points.
#[must_use]
pub fn compare_pipeline(pipeline: Pipeline, pts: &[Point]) -> Option<PipelineComparison> {
    let fits: Vec<ModelFit> = ModelKind::ALL.iter().filter_map(|&k| fit_model(k, pts)).collect();
    let kept = keep(&fits)?;
    let first: Vec<Point> = pts.iter().filter(|p| p.table == 0).copied().collect();
    let second: Vec<f64> = fit_points(ModelKind::M0, &first)
        .map_or_else(Vec::new, |c| pts.iter().filter(|p| p.table == 1).map(|p| rel(ModelKind::M0, &c, p)).collect());
    Some(PipelineComparison { pipeline, fits, kept, cross_sr_rms: rms(&second), cross_sr_worst: worst(&second) })
}

/// Compares the models for every pipeline of `run` and `threads`.
#[must_use]
pub fn compare(summaries: &[Summary], groups: &[GroupFit], run: Run, threads: Threads) -> Option<Comparison> {
    let pipelines: Vec<PipelineComparison> = Pipeline::ALL
        .iter()
        .filter_map(|&p| compare_pipeline(p, &points(summaries, groups, run, threads, p)))
        .collect();
    (pipelines.len() == Pipeline::ALL.len()).then_some(Comparison { run, threads, pipelines })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Synthetic frames: two tables, 8 sizes each; samples per ray differ 4x between tables.
    fn synthetic(per_sample: [f64; 2], per_ray: f64, noise: f64) -> Vec<Point> {
        let mut rng = crate::bootstrap::Rng::new(3);
        let mut out = Vec::new();
        for (table, cost) in per_sample.into_iter().enumerate() {
            for i in 1..=8 {
                let rays = 20_000.0 * f64::from(i);
                let samples = rays * if table == 0 { 60.0 } else { 15.0 };
                let clean = samples * cost + rays * per_ray;
                let jitter = 1.0 + noise * ((rng.below(1000) as f64 / 1000.0) - 0.5);
                out.push(Point { table, units: rays, samples, rays, y: clean * jitter });
            }
        }
        out
    }

    #[test]
    fn a_per_ray_cost_is_found_and_kept_when_it_is_there() {
        let pts = synthetic([20e-9, 20e-9], 200e-9, 0.01);
        let c = compare_pipeline(Pipeline::Fused, &pts).unwrap();
        assert_eq!(c.kept, ModelKind::M1, "{c:#?}");
        let m1 = c.fit(ModelKind::M1).unwrap();
        assert!((m1.coefs[1].value / 200e-9 - 1.0).abs() < 0.1, "{m1:?}");
        assert!(c.fit(ModelKind::M0).unwrap().loo_rms > m1.loo_rms);
    }

    #[test]
    fn the_papers_model_is_kept_when_the_data_follow_it() {
        let pts = synthetic([20e-9, 20e-9], 0.0, 0.02);
        let c = compare_pipeline(Pipeline::Levoy, &pts).unwrap();
        assert_eq!(c.kept, ModelKind::M0, "{c:#?}");
        assert!(c.cross_sr_worst.abs() < 0.03, "{c:?}");
    }

    #[test]
    fn costs_that_change_with_sr_break_the_cross_sr_prediction() {
        let pts = synthetic([20e-9, 26e-9], 0.0, 0.005);
        let c = compare_pipeline(Pipeline::Levoy, &pts).unwrap();
        assert_ne!(c.kept, ModelKind::M0, "{c:#?}");
        assert!(c.cross_sr_worst < -0.2, "M0 from SR 0.2 under-predicts SR 0.8 by about 23 %: {c:?}");
    }
}

/// A frame of the SR sweep, not fitted: one image size at an SR the tables do not have.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepPoint {
    pub run: Run,
    pub pipeline: Pipeline,
    pub sr: f32,
    pub width: u32,
    pub height: u32,
    pub samples: u64,
    pub rays: u64,
    pub median_s: f64,
    /// Min and max over the repetitions.
    pub min_s: f64,
    pub max_s: f64,
    pub t1_median_s: f64,
}

/// A model's prediction of a sweep frame: `(predicted, measured)` seconds, or `None` when the
/// model has no cost for that SR (M2) or was not fitted.
#[must_use]
pub fn predict_sweep(c: &PipelineComparison, kind: ModelKind, p: &SweepPoint, t1: f64) -> Option<(f64, f64)> {
    if kind == ModelKind::M2 {
        return None;
    }
    let f = c.fit(kind)?;
    let pt = Point { table: 0, units: 0.0, samples: p.samples as f64, rays: p.rays as f64, y: 1.0 };
    let base = if p.pipeline == Pipeline::Levoy { t1 } else { 0.0 };
    Some((base + predict(kind, &f.coefs, &pt), p.median_s))
}
