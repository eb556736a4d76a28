//! Fits the error and cost model of `quality = auto` (`voxcast_core::quality`) to the study's
//! measurements of the fused methods.
//!
//! - **Floor** of each method, `floor^2 = (shading * turning * roughness)^2 + (position *
//!   curvature)^2`: linear least squares in `shading^2` and `position^2` (both kept non-negative)
//!   over the scenes, one point each, the method's RMSE at its finest step, each equation divided
//!   by that squared RMSE so that every scene counts by its relative error.
//! - **Step term**, `ln step_error = ln_b + q ln(slope * step)`, shared by the methods: least
//!   squares over every fused row whose RMSE exceeds its method's floor in that scene by a
//!   resolvable amount (`step_error^2 = rmse^2 - floor^2`, at least a quarter of the floor).
//! - **Margin** of each method: its largest PSNR over-prediction over its rows (0 if none).
//! - **Cost** per sample relative to eq. 6: the median over rows of `frame time * step /
//!   occupied`, divided by eq. 6's.
//!
//! To refit: `cargo run --release -p voxcast-accuracy -- --refit` measures the analytic scenes,
//! fits them, writes `core/src/quality_fit.rs` and `docs/accuracy/fit.json` ([`crate::shipped`])
//! and runs the study again, which scores the model as shipped.

use crate::scenes::Method;
use crate::{Row, SceneResult};
use std::borrow::Cow;
use voxcast_core::Reconstruction;
use voxcast_core::quality::{MethodModel, Model, SceneFeatures, psnr_of};

/// Least-squares line `y = c0 + c1 x`; a flat line through the mean when `x` does not vary.
fn line(points: &[(f64, f64)]) -> (f64, f64) {
    let n = points.len() as f64;
    let (mx, my) = (points.iter().map(|p| p.0).sum::<f64>() / n, points.iter().map(|p| p.1).sum::<f64>() / n);
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let c1 = if sxx > 1e-12 { sxy / sxx } else { 0.0 };
    (my - c1 * mx, c1)
}

/// Least squares `x1 * u + x2 * v = 1` over `rows` with `u, v >= 0`.
fn non_negative_2(rows: &[(f64, f64)]) -> (f64, f64) {
    let (s11, s12, s22) = rows.iter().fold((0.0, 0.0, 0.0), |a, r| (a.0 + r.0 * r.0, a.1 + r.0 * r.1, a.2 + r.1 * r.1));
    let (b1, b2) = rows.iter().fold((0.0, 0.0), |a, r| (a.0 + r.0, a.1 + r.1));
    let det = s11 * s22 - s12 * s12;
    if det.abs() > 1e-12 * (s11 * s22).max(1e-300) {
        let (u, v) = ((b1 * s22 - b2 * s12) / det, (b2 * s11 - b1 * s12) / det);
        if u >= 0.0 && v >= 0.0 {
            return (u, v);
        }
    }
    // One term alone, whichever fits better.
    let only_u = if s11 > 0.0 { b1 / s11 } else { 0.0 };
    let only_v = if s22 > 0.0 { b2 / s22 } else { 0.0 };
    let residual = |u: f64, v: f64| rows.iter().map(|r| (r.0 * u + r.1 * v - 1.0).powi(2)).sum::<f64>();
    if residual(only_u, 0.0) <= residual(0.0, only_v) { (only_u, 0.0) } else { (0.0, only_v) }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn finest(rows: &[Row], method: Method) -> Option<&Row> {
    rows.iter().filter(|r| r.method == method).min_by(|a, b| a.step.total_cmp(&b.step))
}

/// Fits the model to `scenes` (with their features, in the same order): the analytic scenes
/// only, so that every other scene is out of sample. Every reconstruction of
/// `Reconstruction::ALL` with rows gets a [`MethodModel`].
///
/// # Panics
/// If `scenes` is empty or has no eq. 6 rows.
#[must_use]
pub fn fit(scenes: &[(&SceneResult, SceneFeatures)]) -> Model {
    assert!(!scenes.is_empty(), "nothing to fit");
    let steps = || scenes.iter().flat_map(|(s, _)| s.rows.iter().map(|r| r.step));
    let max_step = steps().fold(0.0, f32::max);
    let min_step = steps().fold(f32::INFINITY, f32::min);
    let fitted: Vec<Reconstruction> = Reconstruction::ALL
        .into_iter()
        .filter(|&r| scenes.iter().all(|(s, _)| finest(&s.rows, Method::Fused(r)).is_some()))
        .collect();
    // Step term: rows clearly above their floor.
    let mut step_points = Vec::new();
    for (s, f) in scenes {
        for &recon in &fitted {
            let method = Method::Fused(recon);
            let floor = finest(&s.rows, method).expect("every method ran").rmse;
            for r in s.rows.iter().filter(|r| r.method == method) {
                let excess2 = r.rmse * r.rmse - floor * floor;
                if excess2 > (0.25 * floor).powi(2) {
                    step_points.push(((f64::from(f.slope) * f64::from(r.step)).ln(), 0.5 * excess2.ln()));
                }
            }
        }
    }
    let (ln_b, q) = if step_points.len() >= 2 { line(&step_points) } else { (-10.0, 1.0) };
    let leaps = |method: Method| {
        scenes.iter().any(|(s, _)| s.rows.iter().any(|r| r.method == method && r.timing.samples_leapt > 0))
    };
    let per_sample = |method: Method| {
        let leap = leaps(method);
        median(
            scenes
                .iter()
                .flat_map(|(s, f)| {
                    let occupied = if leap { f.occupied } else { 1.0 };
                    s.rows
                        .iter()
                        .filter(move |r| r.method == method)
                        .map(move |r| r.timing.frame_seconds * f64::from(r.step) / f64::from(occupied.max(0.01)))
                })
                .collect(),
        )
    };
    let eq6_cost = per_sample(Method::EQ6);
    let mut methods: Vec<MethodModel> = Vec::new();
    for &recon in &fitted {
        let method = Method::Fused(recon);
        // Rows (x1, x2) of x1 * shading^2 + x2 * position^2 = 1.
        let eqs: Vec<(f64, f64)> = scenes
            .iter()
            .map(|(s, f)| {
                let floor2 = finest(&s.rows, method).expect("every method ran").rmse.powi(2).max(1e-18);
                let t = f64::from(f.turning) * f64::from(f.roughness);
                (t * t / floor2, f64::from(f.curvature).powi(2) / floor2)
            })
            .collect();
        let (u, v) = non_negative_2(&eqs);
        methods.push(MethodModel {
            reconstruction: recon,
            shading: u.sqrt(),
            position: v.sqrt(),
            margin_db: 0.0,
            cost: per_sample(method) / eq6_cost,
            leaps: leaps(method),
        });
    }
    let mut model = Model { ln_b, q, min_step, max_step, methods: Cow::Owned(methods) };
    // Margins last, from the fitted curves.
    let unmargined = model.clone();
    for (m, u) in model.methods.to_mut().iter_mut().zip(unmargined.methods.iter()) {
        let method = Method::Fused(m.reconstruction);
        m.margin_db = scenes
            .iter()
            .flat_map(|(s, f)| {
                s.rows
                    .iter()
                    .filter(move |r| r.method == method)
                    .map(|r| psnr_of(unmargined.predict(u, f, r.step)) - r.psnr)
            })
            .fold(0.0, f64::max);
    }
    model
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_non_negative_solutions_are_recovered_and_negative_ones_dropped() {
        // u = 2, v = 3: x1 * 2 + x2 * 3 = 1.
        let rows = [(0.5, 0.0), (0.0, 1.0 / 3.0), (0.2, 0.2)];
        let (u, v) = non_negative_2(&rows);
        assert!((u - 2.0).abs() < 1e-9 && (v - 3.0).abs() < 1e-9, "{u} {v}");
        // The unconstrained solution has v < 0; the constrained one keeps u alone.
        let (u, v) = non_negative_2(&[(1.0, 1.0), (1.0, 2.0), (0.5, 0.1)]);
        assert!(u > 0.0 && v == 0.0, "{u} {v}");
    }

    #[test]
    fn a_line_through_exact_points_is_recovered() {
        let pts: Vec<(f64, f64)> = (0..5).map(|i| (f64::from(i), 2.0 - 0.5 * f64::from(i))).collect();
        let (c0, c1) = line(&pts);
        assert!((c0 - 2.0).abs() < 1e-12 && (c1 + 0.5).abs() < 1e-12);
    }
}
