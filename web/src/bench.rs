//! The benchmark scene, defined once for the browser's benchmark page and the native example
//! (`cargo run --release -p voxcast-web --example native_bench`), so both time the same work.

use crate::params::{ParamError, ViewFrame};
use crate::session::Session;
use crate::shared::Facts;
use voxcast_core::procedural::{HEAD_PHANTOM_DIMS, head_phantom};
use voxcast_request::TransferSource;

/// Image side of the benchmark.
pub const BENCH_SIDE: u32 = 512;
/// Step of the benchmark, in voxels (the paper's SR).
pub const BENCH_STEP: f32 = 0.5;

/// The 128x128x60 head phantom, as the page's embedded default.
#[must_use]
pub fn phantom_session() -> Session {
    let facts = Facts {
        stated_modality: Some(voxcast_core::Modality::Other),
        preset_override: Some(voxcast_core::presets::NamedPreset::Range(voxcast_core::Preset::HeadPhantom)),
        ..Facts::default()
    };
    Session::with_facts(head_phantom(HEAD_PHANTOM_DIMS), "head phantom (128x128x60, embedded)", facts)
}

/// The benchmark view: the default camera and head-phantom preset at 512x512, step 0.5, shading
/// on, with `pipeline` (`fused` or `levoy`; another name is the request's error).
pub fn bench_params(pipeline: &str) -> Result<ViewFrame, ParamError> {
    let tf = serde_json::to_string(&voxcast_core::Preset::HeadPhantom.transfer_function()).unwrap_or_default();
    ViewFrame::from_json(&format!(
        r#"{{"request": {{"width": {BENCH_SIDE}, "height": {BENCH_SIDE}, "step": {BENCH_STEP}, "pipeline": "{pipeline}",
            "transfer_function": {tf}}}}}"#
    ))
}

/// The variants of the perf suite's ceiling section (`voxcast-perf --only ceiling`) on the
/// benchmark scene, fused: the benchmark view itself; *rays only* (opacity 0, every macrocell
/// leapt: set-up and walk); *transparent* (opacity 0, leaping off: every sample skipped at the
/// first test); *shaded* (a faint uniform opacity, leaping off: every sample shaded and
/// composited, no ray terminates); and *shaded, no highlight* (the same with specular 0: no
/// `powf`). Timed in wasm and natively, they split the wasm-over-native
/// ratio into per-ray and per-sample parts.
#[must_use]
pub fn ceiling_params(side: u32) -> Vec<(&'static str, ViewFrame)> {
    let Ok(mut goal) = bench_params("fused") else { return Vec::new() };
    (goal.request.settings.width, goal.request.settings.height) = (side, side);
    let variant = |opacity: Option<f32>, leap: bool, specular: Option<f32>| {
        let mut f = goal.clone();
        if let Some(a) = opacity {
            f.request.transfer = Some((TransferSource::Custom, voxcast_core::TransferFunction::uniform(a)));
        }
        f.request.settings.empty_space_skipping = leap;
        if let Some(s) = specular {
            f.request.settings.lighting.material.specular = s;
        }
        f
    };
    vec![
        ("benchmark view", goal.clone()),
        ("rays only", variant(Some(0.0), true, None)),
        ("transparent samples", variant(Some(0.0), false, None)),
        ("shaded samples", variant(Some(1e-4), false, None)),
        ("shaded samples, no highlight", variant(Some(1e-4), false, Some(0.0))),
    ]
}

/// Best-of-`repeats` ray-casting seconds (the core's clock), rays and samples taken of each
/// [`ceiling_params`] variant (`side` pixels square) on `session`, after one warm-up frame each: what
/// `web/bench-node.cjs ... ceiling` prints in wasm and `native_bench ceiling` natively.
#[must_use]
pub fn ceiling_run(session: &mut Session, side: u32, repeats: usize, clock: voxcast_core::Clock) -> Vec<CeilingRow> {
    ceiling_params(side)
        .into_iter()
        .map(|(name, params)| {
            let height = params.request.settings.height;
            let mut frame = || session.render_rows(&params, 0, height, clock).map(|(_, s)| s.stats);
            let mut row = CeilingRow { name, seconds: f64::INFINITY, rays: 0, samples: 0, shaded: 0 };
            if frame().is_err() {
                return row;
            }
            for _ in 0..repeats.max(1) {
                if let Ok(s) = frame() {
                    row = CeilingRow {
                        seconds: row.seconds.min(s.render_seconds),
                        rays: s.rays,
                        samples: s.samples,
                        shaded: s.samples_shaded,
                        ..row
                    };
                }
            }
            row
        })
        .collect()
}

/// One variant's result of [`ceiling_run`].
#[derive(Clone, Debug, serde::Serialize)]
pub struct CeilingRow {
    pub name: &'static str,
    pub seconds: f64,
    pub rays: u64,
    pub samples: u64,
    pub shaded: u64,
}

impl CeilingRow {
    /// Nanoseconds a ray (for *rays only*) and a sample taken (for the dense variants).
    #[must_use]
    pub fn ns_per_ray(&self) -> f64 {
        self.seconds * 1e9 / self.rays.max(1) as f64
    }

    #[must_use]
    pub fn ns_per_sample(&self) -> f64 {
        self.seconds * 1e9 / self.samples.max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use voxcast_core::procedural::head_phantom;

    #[test]
    fn the_ceiling_variants_isolate_rays_transparent_samples_and_shaded_samples() {
        let mut session = Session::new(head_phantom([32, 32, 16]), "phantom", vec![]);
        let rows = ceiling_run(&mut session, 48, 1, voxcast_core::system_clock);
        let names: Vec<&str> = rows.iter().map(|r| r.name).collect();
        assert_eq!(
            names,
            ["benchmark view", "rays only", "transparent samples", "shaded samples", "shaded samples, no highlight"]
        );
        let [view, rays, transparent, shaded, plain] = &rows[..] else { unreachable!() };
        assert!(rows.iter().all(|r| r.seconds.is_finite() && r.rays == view.rays && r.rays > 0), "{rows:?}");
        assert!(view.shaded > 0 && view.samples > view.shaded, "{view:?}");
        assert_eq!((rays.samples, rays.shaded), (0, 0), "everything leapt");
        assert!(transparent.samples > view.samples && transparent.shaded == 0, "{transparent:?}");
        assert_eq!((shaded.samples, shaded.shaded), (transparent.samples, transparent.samples), "every sample shaded");
        assert_eq!((plain.samples, plain.shaded), (shaded.samples, shaded.shaded));
    }
}
