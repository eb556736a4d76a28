//! NumPy .npz: zip framing (stored and deflated entries) around .npy.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = voxcast_formats::parse_npz(data);
});
