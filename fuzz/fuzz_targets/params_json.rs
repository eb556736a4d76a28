//! The render parameter readers from a JSON body, as `POST /api/render` decodes it.
#![no_main]
use voxcast_server::params::{Fields, Limits, RenderParams};

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Ok(fields) = Fields::from_json(data) else { return };
    if let Ok(mut p) = RenderParams::parse(fields, &Limits { max_pixels: 2048 * 2048 }) {
        p.resolve_transfer(voxcast_core::Preset::HeadPhantom);
        let _ = p.canonical();
    }
});
