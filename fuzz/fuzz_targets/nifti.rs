//! NIfTI-1, plain and gzip (told by magic).
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = voxcast_formats::parse_nifti(data);
});
