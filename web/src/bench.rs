//! The benchmark scene, defined once for the browser's benchmark page and the native example
//! (`cargo run --release -p voxcast-web --example native_bench`), so both time the same work.

use crate::params::ViewParams;
use crate::session::Session;
use voxcast_core::procedural::{HEAD_PHANTOM_DIMS, head_phantom};

/// Image side of the benchmark.
pub const BENCH_SIDE: u32 = 512;
/// Step of the benchmark, in voxels (the paper's SR).
pub const BENCH_STEP: f32 = 0.5;

/// The 128x128x60 head phantom, as the page's embedded default.
#[must_use]
pub fn phantom_session() -> Session {
    let mut s = Session::new(head_phantom(HEAD_PHANTOM_DIMS), "head phantom (128x128x60, embedded)", vec![]);
    s.stated_modality = Some(voxcast_core::Modality::Other);
    s.preset_override = Some(voxcast_core::presets::NamedPreset::Range(voxcast_core::Preset::HeadPhantom));
    s
}

/// The benchmark view: the default camera and head-phantom preset at 512x512, step 0.5, shading
/// on, with `pipeline` (`fused` or `levoy`).
#[must_use]
pub fn bench_params(pipeline: &str) -> ViewParams {
    ViewParams {
        width: BENCH_SIDE,
        height: BENCH_SIDE,
        step: BENCH_STEP,
        pipeline: pipeline.into(),
        ..ViewParams::default()
    }
}
