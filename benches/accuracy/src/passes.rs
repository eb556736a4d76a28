//! What refinement passes buy against a smaller step (issue 15): each configuration's error
//! against the scene's reference and its CPU time, for single frames at decreasing steps and for
//! `N` jittered passes (`voxcast_core::passes`) at coarse steps; on the CT head also a smoother
//! reconstruction, since its rings come from its 2 mm slices, not from the step.

use crate::Error;
use crate::measure::{self, Picture, thread_cpu_seconds};
use crate::scenes::{Method, Scene};
use voxcast_core::passes::render_passes;
use voxcast_core::{Reconstruction, RenderSettings};

/// One configuration's measurement.
#[derive(Clone, Debug)]
pub struct Row {
    pub method: Method,
    pub step: f32,
    pub jitter: bool,
    pub passes: u32,
    /// Thread CPU seconds of all passes (median over the repeats).
    pub seconds: f64,
    pub rmse: f64,
    pub psnr: f64,
    pub ssim: f64,
}

/// One scene's measurements, as the report shows them.
#[derive(Clone, Debug)]
pub struct Table {
    /// The scene, its image size and its reference.
    pub title: String,
    pub rows: Vec<Row>,
}

/// The configurations: `(method, step, jitter, passes)`.
#[must_use]
pub fn configurations(smoother: bool) -> Vec<(Method, f32, bool, u32)> {
    let central = Method::Fused(Reconstruction::TrilinearCentral);
    let mut out: Vec<_> = [2.0, 1.0, 0.5, 0.25, 0.125].into_iter().map(|s| (central, s, false, 1)).collect();
    for step in [2.0, 1.0] {
        for passes in [1, 4, 16, 32] {
            out.push((central, step, true, passes));
        }
        out.push((central, step, false, 16));
    }
    if smoother {
        let bspline = Method::Fused(Reconstruction::CubicBSpline);
        for step in [1.0, 0.5] {
            out.push((bspline, step, false, 1));
        }
        out.push((bspline, 1.0, true, 16));
    }
    out
}

/// Measures every configuration on view 0 of `scene` against `reference`, `repeats` times each.
///
/// # Errors
/// If the core rejects a configuration.
pub fn measure(
    scene: &Scene,
    reference: &Picture,
    smoother: bool,
    size: (u32, u32),
    repeats: usize,
) -> Result<Vec<Row>, Error> {
    let (w, h) = size;
    let mut rows = Vec::new();
    for (method, step, jitter, passes) in configurations(smoother) {
        let settings = RenderSettings { jitter, ..method.settings(w, h, step) };
        let mut times = Vec::new();
        let mut image = None;
        for _ in 0..repeats.max(1) {
            let frame = render_passes(
                &scene.volume,
                &scene.render_transfer,
                &scene.views[0],
                &settings,
                passes,
                thread_cpu_seconds,
            )?;
            times.push(frame.stats.total_seconds());
            image = Some(frame.image);
        }
        times.sort_by(f64::total_cmp);
        let picture = Picture::from_image(&image.expect("one repeat"));
        let rmse = picture.rmse(reference);
        rows.push(Row {
            method,
            step,
            jitter,
            passes,
            seconds: times[times.len() / 2],
            rmse,
            psnr: measure::psnr(rmse),
            ssim: crate::ssim::ssim(&picture, reference),
        });
    }
    Ok(rows)
}

/// The rows as a markdown table.
#[must_use]
pub fn table(rows: &[Row]) -> String {
    let mut out = String::from(
        "| method | step | jitter | passes | ms (CPU, all passes) | RMSE (/255) | PSNR (dB) | SSIM |\n|---|--:|:-:|--:|--:|--:|--:|--:|\n",
    );
    for r in rows {
        let name = match r.method {
            Method::Fused(rec) => rec.name().to_owned(),
            Method::Levoy(_) => "levoy".to_owned(),
        };
        out.push_str(&format!(
            "| {name} | {} | {} | {} | {:.1} | {:.2} | {:.2} | {:.4} |\n",
            r.step,
            if r.jitter { "on" } else { "off" },
            r.passes,
            r.seconds * 1000.0,
            r.rmse * 255.0,
            r.psnr,
            r.ssim
        ));
    }
    out
}

/// What the rows say, in sentences with their numbers: for each coarse step with passes, the
/// most passes measured against one frame at half the step.
#[must_use]
pub fn summary(rows: &[Row]) -> String {
    let mut out = String::new();
    let single = |step: f32| rows.iter().find(|r| r.step == step && r.passes == 1 && !r.jitter);
    for step in [2.0_f32, 1.0] {
        let Some(most) = rows.iter().filter(|r| r.step == step && r.jitter).max_by_key(|r| r.passes) else {
            continue;
        };
        let (Some(one), Some(half)) = (single(step), single(step / 2.0)) else { continue };
        out.push_str(&format!(
            "- Step {step}: one frame RMSE {:.2}/255 in {:.1} ms; {} jittered passes RMSE {:.2} in {:.1} ms \
             ({:.1}x the time); one frame at step {} RMSE {:.2} in {:.1} ms.\n",
            one.rmse * 255.0,
            one.seconds * 1e3,
            most.passes,
            most.rmse * 255.0,
            most.seconds * 1e3,
            most.seconds / one.seconds.max(1e-12),
            step / 2.0,
            half.rmse * 255.0,
            half.seconds * 1e3,
        ));
    }
    out
}
