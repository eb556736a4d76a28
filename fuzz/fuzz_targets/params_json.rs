//! The render request readers from a JSON body, as `POST /api/render` and the viewer's workers
//! decode it (`voxcast_request`).
#![no_main]
use voxcast_request::{Fields, Limits, RenderRequest};

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Ok(fields) = Fields::from_json(data) else { return };
    if let Ok(mut p) = RenderRequest::parse(fields, &Limits { max_pixels: 2048 * 2048 }) {
        let h = voxcast_core::histogram::Histogram::of(&voxcast_core::procedural::head_phantom([8, 8, 8]));
        let _ = p.resolve_transfer(voxcast_core::presets::NamedPreset::Range(voxcast_core::Preset::HeadPhantom), &h, false);
        let _ = p.canonical();
    }
});
