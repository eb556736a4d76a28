//! Legacy VTK STRUCTURED_POINTS.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = voxcast_formats::parse_vtk_legacy(data);
});
