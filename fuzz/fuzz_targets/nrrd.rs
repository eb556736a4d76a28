//! NRRD, attached or detached: every data file a header names is the input itself.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = voxcast_formats::parse_nrrd(data, |_: &str| Ok::<_, String>(data.to_vec()));
});
