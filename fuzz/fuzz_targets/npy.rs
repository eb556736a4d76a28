//! NumPy .npy.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = voxcast_formats::parse_npy(data);
});
